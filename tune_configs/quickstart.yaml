# quickstart: GNN RL-POMCP on the embedded glider corpus, 2 env runners, a few PPO updates.
# Sized to finish (train + evaluate) in well under 15 minutes on a 2-core laptop.
# Run: make experiment NAME=quickstart   (or: rlpomcp experiment quickstart)
name: quickstart
description: GNN RL-POMCP, 2 env runners, a short run and a short held-out evaluation
methods: [gnn-rl-pomcp]
seeds: [0]
env:                         # rlpomcp.rl.envs.EnvConfig overrides
  scenario: ocean-ctd
  world_pool: 16             # training windows drawn per episode ...
  world_sampling: balanced   # ... taken in turn from each training deployment
  seeds_per_world: 1         # a finite episode pool (each control episode is played once and cached)
  reward: {control: naive-pomcp}   # the paired difference against naive-pomcp on the same episode
model:
  gnn-rl-pomcp: {action_dist: beta}  # a Beta on the action box: no sampled action is clipped
scale:
  num_env_runners: 2
  num_cpus_per_env_runner: 0.5
  num_cpus_for_main_process: 1
  rollout_fragment_length: 50
  train_batch_size: 200
  minibatch_size: 100
  num_epochs: 10
run:
  iterations: 10
  checkpoint_every: 5
  max_failures: 1
  sample_timeout_s: 60         # seconds an update waits for samples; an update that sampled nothing, or
  #                            # no healthy env runner left, fails the trial: raise it on a busy machine
  # storage: s3://bucket/rlpomcp   # Tune's storage_path (checkpoints, eval/); default runs/; RLPOMCP_STORAGE
  #                                # and --storage override it (README "On a cluster")
validation: {every: 5, windows: 4, seeds: 1}   # the validation curve (MLflow validation/...), picks the checkpoint
evaluation:                  # rlpomcp.evaluation.protocol.EvalConfig (see `rlpomcp evaluate --help`)
  size: quick                # named size: quick (3 held-out ocean windows ...) or paper (30 ...)
  environments: [ocean-ctd]  # the quickstart evaluates on held-out ocean windows only
  objectives: [entropy, ei, pi]
  methods: [lawnmower, random, greedy, naive-pomcp, tuned-pomcp, searched-pomcp]   # beside the trained policy
  steps: 50                  # the paper's 50 moves
