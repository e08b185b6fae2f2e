"""Both environments pass gymnasium's checker; masking, padding, dropping and the reward are exact."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from rlpomcp.base import legal_or_first
from rlpomcp.rl.encoders import ENCODERS, GRAPH_MAX_POINTS, GraphEncoder, thin_indices
from rlpomcp.rl.envs import EndToEndEnv, ParameterSelectionEnv
from rlpomcp.rl.reward import ObjectiveStats, RewardStats, shaped_reward


def _cfg(stats, **kw):
    return {"scenario": "ocean-ctd", "steps": 10, "world_pool": 2, "reward_stats": str(stats)} | kw


@pytest.mark.parametrize("encoder", ENCODERS.names())
def test_end_to_end_env_checks(reward_stats, encoder):
    check_env(EndToEndEnv(_cfg(reward_stats, encoder=encoder)), skip_render_check=True)


@pytest.mark.parametrize("encoder", ["graph", "last-sample"])
def test_parameter_selection_env_checks(reward_stats, encoder):
    check_env(ParameterSelectionEnv(_cfg(reward_stats, encoder=encoder)), skip_render_check=True)


def test_2d_world_masks_the_vertical_moves(reward_stats):
    env = EndToEndEnv(_cfg(reward_stats, scenario="light-field", encoder="metadata"))
    obs, _ = env.reset(seed=0)
    for _ in range(10):
        assert obs["action_mask"][4:].sum() == 0
        legal = np.flatnonzero(obs["action_mask"])
        obs, _, done, _, info = env.step(int(legal[0]))
        assert not info["illegal_action"]
        if done:
            break


def test_illegal_action_is_replaced_and_reported(reward_stats):
    env = EndToEndEnv(_cfg(reward_stats, scenario="light-field", encoder="metadata"))
    env.reset(seed=0)
    start, first_legal = env.episode.pose, int(env.episode.legal_moves()[0])
    _, _, _, _, info = env.step(5)
    assert info["illegal_action"] and env.episode.step_index == 1
    assert env.episode.pose == env.episode.world.lattice.step(start, first_legal)


def test_the_illegal_move_rule_keeps_legal_moves_and_replaces_others_by_the_first_legal():
    legal = np.array([2, 0, 3])
    assert legal_or_first(3, legal) == (3, False)
    assert legal_or_first(5, legal) == (2, True)


def test_parameter_selection_episode_ends_at_the_move_budget(reward_stats):
    env = ParameterSelectionEnv(_cfg(reward_stats, encoder="metadata"))
    env.reset(seed=3)
    done, steps = False, 0
    while not done:
        _, _, done, _, info = env.step(np.ones(4, dtype=np.float32))
        steps += 1
    assert env.episode.step_index == 10 and 1 <= steps <= 10 and info["param_rollouts"] == 300


def test_graph_encoder_thins_the_whole_history_beyond_the_cap_and_says_so(reward_stats, caplog):
    env = EndToEndEnv(_cfg(reward_stats, encoder="graph", max_points=8))
    env.reset(seed=0)
    with caplog.at_level(logging.WARNING, logger="rlpomcp.rl.encoders"):
        for _ in range(3):
            obs, *_ = env.step(int(np.flatnonzero(env.action_mask())[0]))
    y = env.episode.belief.y
    assert len(y) > 8 and obs["mask"].sum() == 8
    assert obs["points"][0, 3] == pytest.approx(y[0], abs=1e-6)
    assert obs["points"][7, 3] == pytest.approx(y[-1], abs=1e-6)
    assert "whole history" in caplog.text


def test_thin_indices_spread_over_the_history_in_order():
    idx = thin_indices(1255, 256)
    assert len(idx) == 256 and idx[0] == 0 and idx[-1] == 1254 and np.all(np.diff(idx) > 0)
    assert np.array_equal(thin_indices(5, 8), np.arange(5))


def test_default_graph_cap_holds_every_shipped_scenario_after_50_moves():
    assert GRAPH_MAX_POINTS >= 5 + 50 * 25  # bay-camera srtm: 25 pixels a move, the largest footprint


def test_graph_padding_is_zero(reward_stats):
    env = EndToEndEnv(_cfg(reward_stats, encoder="graph"))
    obs, _ = env.reset(seed=0)
    n = int(obs["mask"].sum())
    assert n == 5 and not obs["points"][n:].any()
    assert isinstance(env.encoder, GraphEncoder)


def test_shaped_reward_exact():
    stats = ObjectiveStats(mu=1.0, sigma=2.0)
    assert shaped_reward([3.0], 0, stats) == pytest.approx(2.0)
    assert shaped_reward([100.0, -100.0], 1000, stats) == pytest.approx((3 + 1) + (-3 + 1) - 0.01)


def test_shipped_stats_cover_every_objective():
    stats = RewardStats.load()
    for name in ("entropy", "ei", "pi"):
        assert stats.get(name).sigma > 0 and stats.get(name).n > 0
    assert stats.measured_with["split"] == "train"
