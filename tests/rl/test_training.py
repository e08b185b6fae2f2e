"""Each trainable Table I method trains two PPO updates with a real local Ray; checkpoints restore exactly
(from the safe form training writes beside RLlib's files)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from rlpomcp.experiments.config import parse_experiment
from rlpomcp.experiments.train import ppo_config
from rlpomcp.methods import METHODS, classical_methods, trainable_methods


def _tiny(stats, method: str):
    exp = parse_experiment(
        {
            "methods": [method],
            "env": {"scenario": "ocean-ctd", "steps": 10, "world_pool": 2, "reward_stats": str(stats)},
            "model": {method: {"max_seq_len": 10} if "lstm" in method else {}},
            "scale": {
                "num_env_runners": 0,
                "rollout_fragment_length": 10,
                "train_batch_size": 20,
                "minibatch_size": 20,
                "num_epochs": 1,
            },
            "run": {"iterations": 2},
            "evaluation": {"enabled": False},
        },
        "tiny",
    )
    return ppo_config(exp, method, seed=0)


def test_one_registry_holds_table_one_with_six_trainable_methods_and_the_baselines():
    table_one = {"naive-pomcp", "tuned-pomcp", *trainable_methods()}
    assert len(table_one) == 8 and table_one <= set(METHODS.names())
    assert classical_methods() == (
        "lawnmower", "random", "greedy", "naive-pomcp", "tuned-pomcp", "searched-pomcp"
    )  # fmt: skip
    assert sorted(trainable_methods()) == sorted(
        ["gnn-rl", "lstm-rl", "metadata-rl-pomcp", "fixed-length-rl-pomcp", "gnn-rl-pomcp", "lstm-rl-pomcp"]
    )
    assert {METHODS.get(m).env for m in trainable_methods()} == {"ParameterSelection", "EndToEnd"}


@pytest.mark.parametrize("method", ["naive-pomcp", "tuned-pomcp"])
def test_classical_methods_run_without_training(method):
    from rlpomcp.ipp import EpisodeConfig, run_episode
    from rlpomcp.methods import make_policy
    from rlpomcp.scenarios import make_world

    world = make_world("ocean-ctd", 0, "test")
    trace = run_episode(world, make_policy(method), EpisodeConfig(steps=5), seed=0)
    assert trace.steps == 5


@pytest.mark.parametrize("method", trainable_methods())
def test_two_ppo_updates(ray_session, reward_stats, method):
    algo = _tiny(reward_stats, method).build_algo()
    try:
        for _ in range(2):
            result = algo.train()
        assert result["training_iteration"] == 2
        assert result["num_env_steps_sampled_lifetime"] >= 40
        assert "train" in result and "env_steps" in result["train"]
    finally:
        algo.stop()


@pytest.mark.parametrize("method", ["gnn-rl-pomcp", "lstm-rl"])
def test_checkpoint_restores_identical_actions(ray_session, reward_stats, tmp_path, method):
    from rlpomcp.ipp import Episode, EpisodeConfig
    from rlpomcp.rl.inference import ModuleActor, load_module
    from rlpomcp.scenarios import make_world

    algo = _tiny(reward_stats, method).build_algo()
    try:
        algo.train()
        path = algo.save(str(tmp_path / "ckpt")).checkpoint.path
        live = algo.get_module()
    finally:
        algo.stop()
    spec = METHODS.get(method)
    shutil.rmtree(Path(path) / "learner_group")  # the loader reads the safe form only, never RLlib's pickles
    restored = ModuleActor(load_module(path), spec)
    trained = ModuleActor(live, spec)
    assert restored.module.model_config == live.model_config
    episode = Episode(make_world("ocean-ctd", 1, "test"), EpisodeConfig(steps=10), seed=1)
    extra = {"action_mask": np.ones(6, np.float32)} if spec.env == "EndToEnd" else {}
    for _ in range(3):
        obs = restored.encoder.encode(episode) | extra
        a, b = restored.act(obs), trained.act(obs)
        np.testing.assert_array_equal(a, b)
        episode.execute([int(episode.legal_moves()[0])])


def test_gnn_learner_searches_neighbours_once_per_train_batch(ray_session, reward_stats, monkeypatch):
    """3 epochs of 2 minibatches: one batched k-NN search per update (the connector's), none per minibatch."""
    from rlpomcp.rl.modules import gnn

    batched = []
    real = gnn.knn_local

    def counting(pos, mask, k):
        if pos.shape[0] > 1:  # the env runner's inference searches single observations
            batched.append(pos.shape[0])
        return real(pos, mask, k)

    monkeypatch.setattr(gnn, "knn_local", counting)
    config = _tiny(reward_stats, "gnn-rl-pomcp").training(minibatch_size=10, num_epochs=3)
    algo = config.build_algo()
    try:
        learner = algo.learner_group._learner
        assert any(isinstance(c, gnn.KNNColumn) for c in learner._learner_connector.connectors)
        batched.clear()
        algo.train()
        assert len(batched) == 1 and batched[0] >= 20
    finally:
        algo.stop()
