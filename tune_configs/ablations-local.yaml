# ablations-local: the four Table I methods that had no trained policy, at one budget on one 2-core machine.
# LSTM RL-POMCP, Metadata RL-POMCP, Fixed-Length RL-POMCP and LSTM RL, one seed each, trained exactly as the
# shipped GNN RL-POMCP was (local.yaml: the paired-control reward against naive-pomcp, a Beta policy on the
# planner's parameters, the same PPO settings, 800 env steps per update, validation every 10 updates picks the
# checkpoint) for 125 updates = 100,000 env steps each; two trials at once, one core each. A time guard of
# 50 min of training per trial only cuts a run short on a slower machine (MLflow and each trial's result.json
# say how many updates were done). Resumable: `rlpomcp experiment ablations-local --resume`. Each trained
# policy ships with `python scripts/ship_policy.py ablations-local METHOD`; `make report NAME=ablations`
# then fills the paper's Table I from the shipped policies (README "Results").
name: ablations-local
description: the four untrained Table I methods, 100,000 env steps each, paired-control reward, one 2-core machine
methods: [lstm-rl-pomcp, metadata-rl-pomcp, fixed-length-rl-pomcp, lstm-rl]
seeds: [0]
env:
  scenario: ocean-ctd
  world_pool: 384
  world_sampling: balanced
  seeds_per_world: 1
  reward: {control: naive-pomcp}
model:
  lstm-rl-pomcp: {action_dist: beta}
  metadata-rl-pomcp: {action_dist: beta}
  fixed-length-rl-pomcp: {action_dist: beta}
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
