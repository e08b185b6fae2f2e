"""The smallest experiment settings the Ray-backed tests train with (one place, so they stay alike)."""

#: Five-move episodes on one training window.
TINY_ENV = {"world_pool": 1, "steps": 5}
#: No remote env runners, two 5-step fragments per update, one epoch.
TINY_SCALE = {
    "num_env_runners": 0,
    "rollout_fragment_length": 5,
    "train_batch_size": 10,
    "minibatch_size": 10,
    "num_epochs": 1,
}
