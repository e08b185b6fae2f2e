# local: the trained policy that ships (rlpomcp/assets/policies/), sized for one 2-core machine.
# GNN RL-POMCP and GNN RL (the end-to-end comparison) train side by side, one core each: 1 env runner
# x 800 env steps per update, 8 epochs of minibatch 200, stopped at 300 updates or 65 minutes of training
# time per trial, whichever comes first (the time guard is what stops both here; each checkpoint's
# rlpomcp_settings.json and MLflow say how many updates were done). Resumable: make experiment NAME=local
# again (or rlpomcp experiment local --resume) continues from the last checkpoint (every 5 updates).
#
# Why these PPO settings and not RLlib's defaults (lr 5e-5, 30 epochs, vf_clip_param 10): RLlib's
# vf_clip_param clamps the *squared* value error at 10, and this reward's episode returns are 60-95 (the
# survival bonus alone is 50), so with the default the value head gets no gradient at all (the quickstart
# logs vf_loss 9 clipped vs 500-2,700 unclipped and vf_explained_var <= 0 for all 10 updates). The clip is
# lifted and the value loss weighted down (the value head shares the GNN embedding with the policy).
# gamma 1 (not 0.99): one RL-POMCP env step commits one to many moves (the t-test), and each move earns
# the survival bonus, so with any discount per env step a policy gains return by committing more moves per
# plan (a higher ttest_p) whatever that does to the map -- a first 6-update run drifted that way (mean p
# 0.129 -> 0.152). The episode is finite (the move budget), so no discount is needed.
# lr 3e-4 / lambda 0.95 / 8 epochs are the usual PPO settings for a run of tens of updates, not hundreds.
name: local
description: GNN RL-POMCP and GNN RL trained on one 2-core machine (~65 min each, side by side), paper-size evaluation
methods: [gnn-rl-pomcp, gnn-rl]
seeds: [0]
env:
  scenario: ocean-ctd
  world_pool: 256            # training windows drawn per episode
ppo:
  lr: 0.0003
  gamma: 1.0
  lambda_: 0.95
  vf_clip_param: 100000.0    # effectively off (see above)
  vf_loss_coeff: 0.02
  entropy_coeff: 0.0
scale:
  num_env_runners: 1
  num_cpus_per_env_runner: 0.5
  num_cpus_for_main_process: 0.5   # one CPU per trial: both trials at once on 2 cores
  rollout_fragment_length: 800
  train_batch_size: 800
  minibatch_size: 200
  num_epochs: 8
  max_concurrent_trials: 2
run:
  iterations: 300
  time_budget_s: 3900
  checkpoint_every: 5
  max_failures: 2
evaluation:                  # the paper's protocol on every environment (rlpomcp.evaluation.protocol)
  size: paper
  objectives: [entropy, ei, pi]
  methods: [lawnmower, random, greedy, naive-pomcp, tuned-pomcp, searched-pomcp]
  steps: 50
