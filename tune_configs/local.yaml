# local: the trained policy that ships (rlpomcp/assets/policies/gnn-rl-pomcp/), sized for one 2-core machine.
# GNN RL-POMCP, two training seeds side by side (one core each): 1 env runner x 800 env steps per update,
# 4 epochs of minibatch 200, 190 updates per seed (152,000 env steps each, 304,000 in all); a time guard of
# 4 h of training per trial only cuts a run short on a slower machine (MLflow and each trial's result.json say
# how many updates were done). Resumable: `make experiment NAME=local` again (or `rlpomcp experiment local
# --resume`) continues from the last checkpoint (every 10 updates).
#
# The reward is the paired difference against naive-pomcp on the same (window, objective, seed): each env
# step pays 100 x (what its committed moves earned - what naive-pomcp earned over the same move indices) /
# scale, scale = naive-pomcp's mean gain over random moves on the training pool, so an episode's return is
# the evaluation's paired difference in percent (rlpomcp/rl/reward.py). The training pool is 384 windows taken
# in turn from each training deployment (world_sampling: balanced; the split's own order would give 82 % of
# the first 256 windows to one deployment), one seed each, three objectives: 1,152 control episodes, played
# once before training into runs/.control-cache/. The policy's action distribution is a Beta on the action
# box (nothing sampled is clipped; rlpomcp/rl/distributions.py). Every 10 updates the deterministic policy
# plays 16 training-side windows outside the pool x 3 objectives against naive-pomcp: the validation curve
# (MLflow validation/paired_change with its 95 % CI), which picks the checkpoint that ships.
#
# PPO settings, and why not RLlib's defaults (lr 5e-5, 30 epochs, vf_clip_param 10): RLlib's vf_clip_param
# clamps the *squared* value error at 10, and these returns are tens of percent, so with the default the
# value head gets no gradient; the clip is lifted and the value loss weighted down (its squared errors are
# ~10^3 in these units and the value head shares the GNN embedding with the policy). gamma 1: the episode is
# finite (50 moves) and a discount per env step would favour committing more moves per plan. PPO standardises
# the advantages per batch, so the reward's unit does not change the policy's step.
name: local
description: GNN RL-POMCP with the paired-control reward and a Beta policy, two seeds on one 2-core machine, validation-selected
methods: [gnn-rl-pomcp]
seeds: [0, 1]
env:
  scenario: ocean-ctd
  world_pool: 384
  world_sampling: balanced
  seeds_per_world: 1
  reward: {control: naive-pomcp}
model:
  gnn-rl-pomcp: {action_dist: beta}
ppo:
  lr: 0.0003
  gamma: 1.0
  lambda_: 0.95
  vf_clip_param: 100000.0    # effectively off (see above)
  vf_loss_coeff: 0.0005
  entropy_coeff: 0.0
scale:
  num_env_runners: 1
  num_cpus_per_env_runner: 0.5
  num_cpus_for_main_process: 0.5   # one CPU per trial: both seeds at once on 2 cores
  rollout_fragment_length: 800
  train_batch_size: 800
  minibatch_size: 200
  num_epochs: 4
  max_concurrent_trials: 2
run:
  iterations: 190
  time_budget_s: 14400
  checkpoint_every: 10
  max_failures: 2
validation:
  every: 10
  windows: 16
  seeds: 1
evaluation:                  # the protocol on every environment (rlpomcp.evaluation.protocol)
  size: paper
  objectives: [entropy, ei, pi]
  methods: [lawnmower, random, greedy, naive-pomcp, tuned-pomcp, searched-pomcp]
  steps: 50
