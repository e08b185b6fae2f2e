"""The issues' acceptance runs at full length (50 steps, every scenario, planner method and objective).

Deselected by default; run with ``make test-slow`` (about 5 minutes on 2 cores).
"""

from __future__ import annotations

import json
import math

import pytest

from rlpomcp.cli import main
from rlpomcp.scenarios import SCENARIOS

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("objective", ["entropy", "ei", "pi"])
@pytest.mark.parametrize("method", ["naive-pomcp", "tuned-pomcp"])
@pytest.mark.parametrize("scenario", SCENARIOS.names())
def test_fifty_step_planner_episode_on_every_scenario(capsys, scenario, method, objective):
    argv = [
        "simulate",
        "--scenario",
        scenario,
        "--method",
        method,
        "--objective",
        objective,
        "--steps",
        "50",
        "--seed",
        "0",
        "--json",
    ]
    assert main(argv) == 0
    trace = json.loads(capsys.readouterr().out)
    assert trace["steps"] == 50
    assert math.isfinite(trace["cumulative_reward"])
    assert trace["generator_calls"] > 0
    assert len(trace["params"]) == trace["plans"] >= 1
    assert trace["rollouts_used"] <= trace["rollout_budget"] + 10 * trace["plans"]


def test_lawnmower_on_ocean_ctd_prints_the_same_twice(capsys):
    argv = [
        "simulate",
        "--scenario",
        "ocean-ctd",
        "--method",
        "lawnmower",
        "--objective",
        "entropy",
        "--steps",
        "50",
        "--seed",
        "0",
        "--json",
    ]
    assert main(argv) == 0
    first = capsys.readouterr().out
    assert main(argv) == 0
    assert capsys.readouterr().out == first
    assert math.isfinite(json.loads(first)["cumulative_reward"])
