"""The state-dependence check: hand-built policies whose answer is known, and the shipped policy."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from rlpomcp.evaluation.dependence import PARAMETERS, r2_by_move, state_dependence
from rlpomcp.evaluation.protocol import method_entries
from rlpomcp.evaluation.run import episode_base
from rlpomcp.ipp import EpisodeConfig
from rlpomcp.methods import make_policy
from rlpomcp.planner.policies import PlannerPolicy
from rlpomcp.planner.pomcp import POMCPPlanner
from rlpomcp.rl.encoders import FixedLengthEncoder, MetadataEncoder
from rlpomcp.scenarios import make_world


class RemainingStepsActor:
    """Reads only the metadata's remaining-steps entry (a clock): every parameter a function of it."""

    encoder = MetadataEncoder()

    def reset(self) -> None:
        return None

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        r = float(obs["meta"][2]) * 5.0  # remaining steps / 10
        return np.array([2.0 * r - 1.0, 1.0 - 2.0 * r, r - 0.5, 0.5 - r])


class MeasuredValueActor:
    """Reads only the latest sensed value: its parameters follow what the robot measured."""

    encoder = FixedLengthEncoder()

    def reset(self) -> None:
        return None

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        v = float(obs["recent"][-1, 3])
        return np.array([2.0 * v - 1.0, 1.0 - 2.0 * v, v - 0.5, 0.5 - v])


def _episodes(n: int, steps: int, objective: str = "ei", spec: str = "light-field", **base) -> list:
    config = EpisodeConfig(steps=steps, objective=objective, **base)
    return [(make_world(spec, w), config, 1000 * w) for w in range(n)]


def _policy(actor) -> PlannerPolicy:  # noqa: ANN001
    return PlannerPolicy(POMCPPlanner(), SimpleNamespace(actor=actor), "hand-built")


def test_r2_by_move_is_one_for_a_schedule_and_zero_for_noise_about_equal_means():
    assert r2_by_move([0, 0, 1, 1], [1.0, 1.0, 3.0, 3.0]) == pytest.approx(1.0)
    assert r2_by_move([0, 0, 1, 1], [1.0, 3.0, 3.0, 1.0]) == pytest.approx(0.0)
    assert r2_by_move([0, 0, 1, 1], [1.0, 2.0, 3.0, 4.0]) == pytest.approx(1 - 1.0 / 5.0)
    assert np.isnan(r2_by_move([0, 1], [2.0, 2.0]))


def test_a_policy_that_reads_only_the_remaining_steps_is_a_clock():
    res = state_dependence(_policy(RemainingStepsActor()), _episodes(3, 8))
    assert res.episodes == 3 and res.decisions >= 3 and res.swaps > 0
    assert [p.parameter for p in res.parameters] == list(PARAMETERS)
    for p in res.parameters:
        assert p.r2_move == pytest.approx(1.0) and p.swap_change == 0.0


def test_a_policy_that_reads_the_measurements_changes_with_the_observation():
    res = state_dependence(_policy(MeasuredValueActor()), _episodes(3, 8))
    gamma = dict(zip(PARAMETERS, res.parameters, strict=True))["gamma"]
    assert gamma.swap_change > 0.1 and gamma.r2_move < 1.0


def test_the_shipped_policy_state_dependence_is_measured_on_short_episodes():
    (entry,) = method_entries(("gnn-rl-pomcp",), [])
    base = episode_base([entry])
    policy = make_policy("gnn-rl-pomcp")
    res = state_dependence(policy, _episodes(2, 4, "ei", "ocean-ctd", **base))
    assert res.method == "gnn-rl-pomcp" and res.episodes == 2 and res.swaps > 0
    for p in res.parameters:
        assert np.isnan(p.r2_move) or -1e-9 <= p.r2_move <= 1.0 + 1e-9
        assert np.isnan(p.swap_change) or p.swap_change >= 0.0
