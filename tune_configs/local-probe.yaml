# local-probe: the diagnostic run of issue 9's learning curve -- tune_configs/local.yaml's GNN RL-POMCP with
# the policy's log-std bounded at -0.5 (std <= 0.61 in the [-1, 1] action space). In `local` the unbounded
# std grew from 1 to ~3.5, so nearly every sampled action was clipped to a range end; this run asks
# whether the return rises once exploration stays inside the ranges. 40 updates or 25 minutes of training.
name: local-probe
description: local.yaml's GNN RL-POMCP with the policy log-std bounded (a learning-curve diagnostic)
methods: [gnn-rl-pomcp]
seeds: [0]
env:
  scenario: ocean-ctd
  world_pool: 256
model:
  gnn-rl-pomcp:
    log_std_max: -0.5
ppo:
  lr: 0.0003
  gamma: 1.0
  lambda_: 0.95
  vf_clip_param: 100000.0
  vf_loss_coeff: 0.02
  entropy_coeff: 0.0
scale:
  num_env_runners: 1
  num_cpus_per_env_runner: 0.5
  num_cpus_for_main_process: 0.5
  rollout_fragment_length: 800
  train_batch_size: 800
  minibatch_size: 200
  num_epochs: 8
run:
  iterations: 40
  time_budget_s: 1500
  checkpoint_every: 10
evaluation:
  size: quick
  environments: [ocean-ctd]
  methods: [naive-pomcp]
