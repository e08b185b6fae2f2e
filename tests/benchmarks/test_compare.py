"""``python -m benchmarks.compare``: the paired held-out comparison behind the searched-pomcp diagnosis."""

from __future__ import annotations

import pytest

from benchmarks.compare import compare, format_rows, paired_rows


def test_paired_rows_give_the_mean_difference_its_t_interval_and_wins():
    rewards = {"ei": {"greedy": [1.0, 2.0, 3.0, 4.0], "naive-pomcp": [1.3, 2.4, 3.35, 4.35]}}
    ref, row = paired_rows(rewards, "greedy")
    assert ref.diff == 0.0 and ref.wins == 0
    assert row.diff == pytest.approx(0.35)
    # differences 0.3, 0.4, 0.35, 0.35: sd sqrt(0.005 / 3), t(0.975, 3) = 3.182446305 -> half-width 0.0649616
    assert (row.ci_low, row.ci_high) == pytest.approx((0.35 - 0.0649616, 0.35 + 0.0649616), abs=1e-6)
    assert row.wins == 4 and row.n == 4
    assert "naive-pomcp" in format_rows([ref, row])


def test_compare_runs_every_method_on_the_same_episodes(ray_session):
    rewards = compare("light-field", ["greedy", "greedy", "random"], ["pi"], [0, 1], "test", 3)
    assert set(rewards) == {"pi"} and len(rewards["pi"]["random"]) == 2
    again = compare("light-field", ["greedy"], ["pi"], [0, 1], "test", 3)
    assert again["pi"]["greedy"] == rewards["pi"]["greedy"]
