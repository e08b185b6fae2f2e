"""The paired-control reward: its per-step rewards sum to the paired difference, the control cache gives
the episode a fresh run gives, and the episode pool is finite and balanced over deployments."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rlpomcp.errors import UsageError
from rlpomcp.rl.control import ControlCache, ControlKey, ControlSpec, play_control
from rlpomcp.rl.envs import EnvConfig, ParameterSelectionEnv, pool_windows
from rlpomcp.rl.reward import paired_reward

SPEC = ControlSpec("naive-pomcp", "ocean-ctd", "train", 6, 5, 5000, "textbook")


def _env(tmp_path, **kw):
    cfg = {
        "scenario": "ocean-ctd",
        "steps": 6,
        "world_pool": 2,
        "seeds_per_world": 1,
        "encoder": "metadata",
        "reward": {"control": "naive-pomcp", "cache": str(tmp_path / "cache")},
    }
    return ParameterSelectionEnv(cfg | kw)


def test_paired_reward_of_a_step_is_its_moves_gain_over_the_control_on_the_same_indices():
    control = [1.0, 2.0, 3.0, 4.0]
    assert paired_reward([5.0, 1.0], control, 1, scale=2.0) == pytest.approx(100.0 * (6.0 - 5.0) / 2.0)
    with pytest.raises(ValueError, match="beyond the control episode"):
        paired_reward([1.0, 1.0], control, 3, scale=1.0)


def test_the_per_step_rewards_sum_exactly_to_the_episode_paired_difference(tmp_path):
    env = _env(tmp_path)
    rng = np.random.default_rng(0)
    for episode in range(3):
        env.reset(seed=episode)
        key = ControlKey(env._windows[0], env.episode.objective.name, env.episode.seed)
        total, done, info = 0.0, False, {}
        while not done:
            _, reward, done, _, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
            total += reward
        learned = math.fsum(r.reward for r in env.episode.records)
        fresh = play_control(SPEC, ControlKey(env._control_episode.key.world, key.objective, key.seed))
        expected = 100.0 * (learned - math.fsum(fresh.rewards)) / env.scales[key.objective]
        assert total == pytest.approx(expected, rel=1e-12, abs=1e-9)
        assert info["paired_change"] == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_the_cache_returns_the_episode_a_fresh_run_gives_and_finds_it_on_disk_again(tmp_path):
    key = ControlKey(1, "ei", 1001)
    cache = ControlCache(SPEC, tmp_path)
    first = cache.get(key)
    assert cache.computed == 1
    assert first == play_control(SPEC, key)
    again = ControlCache(SPEC, tmp_path)
    assert again.get(key) == first and again.computed == 0
    other = ControlCache(SPEC.__class__(**{**SPEC.__dict__, "steps": 5}), tmp_path)
    assert other.missing([key]) == [key]  # another spec never reads this spec's episodes


def test_scales_are_the_control_gain_over_random_and_refuse_a_control_that_does_not_beat_it(tmp_path):
    cache = ControlCache(SPEC, tmp_path)
    keys = [ControlKey(0, "pi", 0), ControlKey(1, "pi", 1000)]
    scales = cache.scales(keys)
    eps = [cache.get(k) for k in keys]
    assert scales["pi"] == pytest.approx(np.mean([e.cumulative - e.random_cumulative for e in eps]))
    bad = ControlCache(ControlSpec("random", "ocean-ctd", "train", 6, 5, 5000, "textbook"), tmp_path)
    with pytest.raises(UsageError, match="does not beat random moves"):
        bad.scales(keys)


def test_a_control_reward_needs_a_finite_pool_and_a_fixed_parameter_control():
    with pytest.raises(UsageError, match="seeds_per_world >= 1"):
        EnvConfig.from_dict({"reward": {"control": "naive-pomcp"}})
    with pytest.raises(UsageError, match="learned method"):
        EnvConfig.from_dict({"seeds_per_world": 1, "reward": {"control": "gnn-rl-pomcp"}}).control_spec()
    with pytest.raises(UsageError, match="env.reward"):
        EnvConfig.from_dict({"reward": {"contrl": "naive-pomcp"}})
    with pytest.raises(UsageError, match="must be a finite number > 0"):
        EnvConfig.from_dict({"reward": {"scales": {"ei": -1.0}}})


def test_the_episode_pool_is_every_window_objective_and_seed():
    cfg = EnvConfig.from_dict({"world_pool": 3, "seeds_per_world": 2, "objectives": ["ei", "pi"]})
    keys = cfg.episode_keys()
    assert len(keys) == 3 * 2 * 2 and len(set(keys)) == len(keys)
    assert {k.seed for k in keys if k.world == 2} == {2000, 2001}


def test_a_balanced_pool_takes_windows_in_turn_from_every_deployment():
    from rlpomcp.scenarios import list_windows

    refs = {r.seed: r.dataset for r in list_windows("ocean-ctd", "train")}
    deployments = sorted(set(refs.values()))
    first = pool_windows("ocean-ctd", "train", len(deployments), "first")
    balanced = pool_windows("ocean-ctd", "train", len(deployments), "balanced")
    assert {refs[w] for w in balanced} == set(deployments)
    assert len({refs[w] for w in first}) < len(
        deployments
    )  # the split's order lists deployment by deployment
    rest = pool_windows("ocean-ctd", "train", 4, "balanced", exclude=balanced)
    assert not set(rest) & set(balanced)
