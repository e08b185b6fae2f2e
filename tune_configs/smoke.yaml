# smoke: the tiniest end-to-end run (tests): 0 env runners, 2 updates of 20 env steps, 1 held-out window.
name: smoke
description: tiny run for tests
methods: [gnn-rl-pomcp]
seeds: [0]
env:
  scenario: ocean-ctd
  world_pool: 2
  steps: 10
  rollout_budget: 1200         # non-default episode and planner settings: the tests check that
  seed_samples: 4              # evaluation and inference rebuild them from the checkpoint
  zscore: paper
  planner: {exploration: 0.7}
  seeds_per_world: 1           # a finite episode pool: the paired-control reward plays each control once
  reward: {control: naive-pomcp}
model:
  gnn-rl-pomcp: {action_dist: beta}
scale:
  num_env_runners: 0
  num_cpus_per_env_runner: 0.5
  num_cpus_for_main_process: 1
  rollout_fragment_length: 20
  train_batch_size: 20
  minibatch_size: 10
  num_epochs: 1
run:
  iterations: 2
  checkpoint_every: 1
  max_failures: 0
validation: {every: 1, windows: 2, seeds: 1}   # the validation curve at every update; it picks the checkpoint
evaluation:                  # rlpomcp.evaluation.protocol.EvalConfig
  size: quick
  environments: [ocean-ctd]
  worlds: 1
  objectives: [ei]
  methods: [random, naive-pomcp]
  steps: 10
  workers: 1
