# ablations-local-seed1: the second seed of LSTM RL-POMCP, and GNN RL on the paired-control reward, exactly as
# ablations-local.yaml trains the other Table I methods (its comments say how): 125 updates = 100,000 env
# steps per trial, two trials at once on one 2-core machine. With ablations-local and local (GNN RL-POMCP,
# seeds 0 and 1) this is every policy of the README's Table I. Ship each with
# `python scripts/ship_policy.py ablations-local-seed1 METHOD`.
name: ablations-local-seed1
description: LSTM RL-POMCP seed 1 and GNN RL seed 1, 100,000 env steps each, paired-control reward, one 2-core machine
methods: [lstm-rl-pomcp, gnn-rl]
seeds: [1]
env:
  scenario: ocean-ctd
  world_pool: 384
  world_sampling: balanced
  seeds_per_world: 1
  reward: {control: naive-pomcp}
model:
  lstm-rl-pomcp: {action_dist: beta}
ppo:
  lr: 0.0003
  gamma: 1.0
  lambda_: 0.95
  vf_clip_param: 100000.0    # effectively off (local.yaml says why)
  vf_loss_coeff: 0.0005
  entropy_coeff: 0.0
scale:
  num_env_runners: 1
  num_cpus_per_env_runner: 0.5
  num_cpus_for_main_process: 0.5   # one CPU per trial: two trials at once on 2 cores
  rollout_fragment_length: 800
  train_batch_size: 800
  minibatch_size: 200
  num_epochs: 4
  max_concurrent_trials: 2
run:
  iterations: 125
  time_budget_s: 3000
  checkpoint_every: 10
  max_failures: 2
validation:
  every: 10
  windows: 16
  seeds: 1
evaluation:                  # each method against naive-pomcp on held-out Ocean-CTD (the record's rows);
  size: paper                # the whole Table I is `make report NAME=ablations`
  environments: [ocean-ctd]
  objectives: [entropy, ei, pi]
  methods: [naive-pomcp]
  steps: 50
