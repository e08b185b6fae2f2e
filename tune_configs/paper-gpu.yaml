# paper-gpu: paper.yaml with the trial's learner on one GPU (cluster/raycluster-gpu.yaml, the -gpu image):
# 32 env runners x 50 env steps
# per update (train batch 1,600), 250 updates, RLlib's default PPO settings otherwise
# (minibatch 128, 30 epochs, lr 5e-5) -- 400,000 planning steps per trial.
name: paper-gpu
description: GNN RL-POMCP at the paper's scale, GPU learner
methods: [gnn-rl-pomcp]
seeds: [0]
env:
  scenario: ocean-ctd
  world_pool: 256
scale:
  num_env_runners: 32
  num_cpus_per_env_runner: 1
  num_cpus_for_main_process: 1
  num_learners: 0
  num_gpus_per_learner: 1
  rollout_fragment_length: 50
  train_batch_size: 1600
  minibatch_size: 128
  num_epochs: 30
run:
  iterations: 250
  checkpoint_every: 25
  max_failures: 3
evaluation:                  # the paper's protocol: every environment, 50 moves (rlpomcp.evaluation.protocol)
  size: paper
  objectives: [entropy, ei, pi]
  methods: [lawnmower, random, greedy, naive-pomcp, tuned-pomcp, searched-pomcp]
