"""The shipped GNN RL-POMCP policy plans one held-out episode in every evaluation environment, the same
episode for the same seed."""

from __future__ import annotations

import pytest

from rlpomcp.evaluation.protocol import SIZES
from rlpomcp.simulate import simulate

ENVIRONMENTS = [e.spec for e in SIZES["paper"][0]]


@pytest.mark.slow
@pytest.mark.parametrize("env", ENVIRONMENTS)
def test_shipped_policy_runs_a_held_out_episode_deterministically(env):
    runs = [simulate(env, "gnn-rl-pomcp", "ei", steps=50, seed=7, split="test")[0] for _ in range(2)]
    first, second = (r.to_dict() for r in runs)
    assert first["method"] == "gnn-rl-pomcp" and len(first["rewards"]) == 50
    assert first["params"], "the policy chose the planner's parameters at each plan"
    assert first == second
