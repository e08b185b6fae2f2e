"""``python -m benchmarks approx``'s paired summary: the evaluation's statistics, the figures of the
bench's own formulas."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps

from benchmarks.approx import paired_summary


def test_the_paired_summary_gives_the_t_interval_bootstrap_and_ranked_wilcoxon_of_its_formulas():
    diff = np.array([0.0, 0.0, 0.12, -0.03, 0.3, 0.05, 0.0, -0.1])  # three pairs made the same moves
    exact = np.array([2.0, 1.5, 3.0, 2.5, 1.0, 2.0, 4.0, 3.0])
    out = paired_summary(diff, exact, seed=0)
    mean, n = float(diff.mean()), len(diff)
    half = sps.t.ppf(0.975, n - 1) * np.std(diff, ddof=1) / np.sqrt(n)
    assert out["n"] == 8 and out["mean_diff"] == mean
    assert out["t_ci95"] == pytest.approx([mean - half, mean + half], rel=1e-12)
    boot = sps.bootstrap(
        (diff,), np.mean, confidence_level=0.95, method="percentile", random_state=0, n_resamples=9999
    ).confidence_interval
    assert out["bootstrap_ci95"] == [boot.low, boot.high]
    assert out["wilcoxon_p"] == sps.wilcoxon(diff, zero_method="zsplit").pvalue
    assert out["rel_mean_diff"] == pytest.approx(mean / np.mean(np.abs(exact)))
    assert out["ci_contains_0"] is True


def test_a_summary_of_identical_episodes_is_a_zero_difference_with_p_one():
    out = paired_summary(np.zeros(4), np.ones(4))
    assert out["t_ci95"] == out["bootstrap_ci95"] == [0.0, 0.0]
    assert out["wilcoxon_p"] == 1.0 and out["ci_contains_0"] is True and out["rel_mean_diff"] == 0.0
