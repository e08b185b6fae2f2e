"""The shipped reward statistics are what the current code measures (they go stale when the belief,
the worlds or the objectives change: rerun `rlpomcp rl reward-stats` then)."""

from __future__ import annotations

import pytest

from rlpomcp.rl.reward import RewardStats, measure_reward_stats

pytestmark = pytest.mark.slow


def test_shipped_reward_stats_match_a_fresh_measurement():
    shipped = RewardStats.load()
    how = shipped.measured_with
    fresh = measure_reward_stats(
        str(how["scenario"]), int(how["windows"]), int(how["steps"]), seed=int(how["seed"])
    )
    for name, stats in shipped.objectives.items():
        assert fresh.objectives[name].mu == pytest.approx(stats.mu, rel=1e-9, abs=1e-12)
        assert fresh.objectives[name].sigma == pytest.approx(stats.sigma, rel=1e-9, abs=1e-12)
        assert fresh.objectives[name].n == stats.n
