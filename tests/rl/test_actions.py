"""The action mapping: both ends of every range, monotone, log scale where the range spans decades."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rlpomcp.planner.params import PARAM_RANGES, PlannerParams
from rlpomcp.rl.actions import LOG_SCALED, PARAM_ORDER, action_to_params, params_to_action


def test_both_ends_of_every_range():
    low, high = action_to_params(-np.ones(4)), action_to_params(np.ones(4))
    for name in PARAM_ORDER:
        assert getattr(low, name) == PARAM_RANGES[name][0]
        assert getattr(high, name) == PARAM_RANGES[name][1]


def test_out_of_box_actions_are_clipped():
    assert action_to_params(np.full(4, -7.0)) == action_to_params(-np.ones(4))
    assert action_to_params(np.full(4, 7.0)) == action_to_params(np.ones(4))
    assert isinstance(action_to_params(np.full(4, np.nan)), PlannerParams)


@pytest.mark.parametrize("i,name", list(enumerate(PARAM_ORDER)))
def test_monotone(i, name):
    values = []
    for x in np.linspace(-1, 1, 41):
        a = np.zeros(4)
        a[i] = x
        values.append(getattr(action_to_params(a), name))
    assert all(b >= a for a, b in zip(values, values[1:], strict=False))


def test_log_scale_midpoint_is_the_geometric_mean():
    mid = action_to_params(np.zeros(4))
    for name in PARAM_ORDER:
        lo, hi = PARAM_RANGES[name]
        expected = math.sqrt(lo * hi) if name in LOG_SCALED else (lo + hi) / 2
        assert getattr(mid, name) == pytest.approx(
            expected, abs=0.5 if name in ("rollouts", "max_depth") else 1e-9
        )


def test_roundtrip():
    p = PlannerParams(rollouts=120, gamma=0.8, ttest_p=0.05, max_depth=9)
    back = action_to_params(params_to_action(p))
    for name in PARAM_ORDER:
        assert getattr(back, name) == pytest.approx(getattr(p, name), rel=1e-6)
