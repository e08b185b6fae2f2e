# ablations: a Tune grid over the six trainable methods of Table I x 3 seeds (18 trials) at the paper's scale.
# Each trial is a paper-scale run; run it on a cluster. Set scale.max_concurrent_trials to what it holds.
# On one 2-core machine the shipped policies of these six methods were trained by ablations-local.yaml and
# ablations-local-seed1.yaml (100,000 env steps per trial) and local.yaml (GNN RL-POMCP: 152,000, its chosen
# checkpoint at 32,000); `make report NAME=ablations` evaluates them (no trained trial here: the shipped
# policies) and writes the paper's Table I.
name: ablations
description: Table I methods x seeds
methods: [gnn-rl-pomcp, lstm-rl-pomcp, metadata-rl-pomcp, fixed-length-rl-pomcp, gnn-rl, lstm-rl]
seeds: [0, 1, 2]
env:
  scenario: ocean-ctd
  world_pool: 256
scale:
  num_env_runners: 32
  num_cpus_per_env_runner: 1
  num_cpus_for_main_process: 1
  rollout_fragment_length: 50
  train_batch_size: 1600
  minibatch_size: 128
  num_epochs: 30
  max_concurrent_trials: 0
run:
  iterations: 250
  checkpoint_every: 25
  max_failures: 3
evaluation:                  # the paper's protocol: every environment, 50 moves (rlpomcp.evaluation.protocol)
  size: paper
  objectives: [entropy, ei, pi]
  methods: [lawnmower, random, greedy, naive-pomcp, tuned-pomcp, searched-pomcp]
