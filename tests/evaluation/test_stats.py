"""The evaluation statistics against hand-computed values and scipy on small fixed tables."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps

from rlpomcp.evaluation import stats
from rlpomcp.records import EvalEpisode


def _row(
    method: str, world: int, seed: int, reward: float, objective: str = "ei", env: str = "e"
) -> EvalEpisode:
    return EvalEpisode(
        method=method, env=env, world_index=world, world=f"w{world}", objective=objective, seed=seed, steps=1,
        cumulative_reward=reward, rewards=[reward], rmse=0.1, max_found=0.5, world_max=1.0, generator_calls=0,
        rollouts_used=0, rollout_budget=0, plans=1, plan_wall_s=0.0, rollouts=[], gamma=[], ttest_p=[],
        max_depth=[], plan_steps=[], poses=[1], start_pose=0,
    )  # fmt: skip


#: Four worlds, one seed each: rewards of three methods.
TABLE = {
    "random": [1.0, 2.0, 0.0, 1.0],
    "naive-pomcp": [3.0, 4.0, 2.0, 5.0],
    "gnn-rl-pomcp": [4.0, 4.5, 3.0, 5.0],
}


def _rows(shift: float = 0.0, scale: float = 1.0, objective: str = "ei") -> list[EvalEpisode]:
    return [
        _row(m, w, 0, scale * r + shift, objective)
        for m, values in TABLE.items()
        for w, r in enumerate(values)
    ]


def test_paired_difference_wilcoxon_and_win_rate_match_hand_and_scipy_values():
    s = stats.paired(_rows(), "gnn-rl-pomcp", "naive-pomcp", "e", "ei")
    d = np.array(TABLE["gnn-rl-pomcp"]) - np.array(TABLE["naive-pomcp"])  # 1, 0.5, 1, 0
    assert s.episodes == 4
    assert s.difference.value == pytest.approx(0.625)
    assert s.wilcoxon_p == pytest.approx(sps.wilcoxon(d).pvalue)
    assert s.win_rate == pytest.approx((1 + 1 + 1 + 0.5) / 4)  # one tie counts one half
    assert s.difference.low <= 0.625 <= s.difference.high
    # best on each world is gnn (4, 4.5, 3, 5); random (1, 2, 0, 1): spread mean 3.125
    assert s.change_pct.value == pytest.approx(100 * 0.625 / 3.125)


def test_change_pct_is_invariant_to_a_constant_added_to_the_objective():
    base = stats.paired(_rows(), "gnn-rl-pomcp", "naive-pomcp", "e", "ei").change_pct
    shifted = stats.paired(_rows(shift=-1000.0), "gnn-rl-pomcp", "naive-pomcp", "e", "ei").change_pct
    scaled = stats.paired(_rows(scale=7.5), "gnn-rl-pomcp", "naive-pomcp", "e", "ei").change_pct
    assert shifted.value == pytest.approx(base.value) and scaled.value == pytest.approx(base.value)
    assert shifted.low == pytest.approx(base.low) and shifted.high == pytest.approx(base.high)
    # the textbook ratio (m - b) / |b| is not: it changes with the constant
    naive = np.mean(TABLE["naive-pomcp"])
    assert (naive + 0.625 - naive) / abs(naive) != pytest.approx(0.625 / abs(naive - 1000.0))


def test_mean_ci_is_scipys_percentile_bootstrap_over_worlds():
    rows = _rows()
    (cell,) = [s for s in stats.summarise_methods(rows) if s.method == "naive-pomcp"]
    values = np.array(TABLE["naive-pomcp"])
    ref = sps.bootstrap(
        (values,), np.mean, n_resamples=stats.RESAMPLES, confidence_level=0.95, method="percentile",
        rng=np.random.default_rng(stats.BOOTSTRAP_SEED), vectorized=False,
    )  # fmt: skip
    assert cell.reward.value == pytest.approx(3.5) and cell.units == 4 and cell.episodes == 4
    assert cell.reward.low == pytest.approx(ref.confidence_interval.low)
    assert cell.reward.high == pytest.approx(ref.confidence_interval.high)
    assert cell.found_ratio == pytest.approx(0.5)


def test_seeds_of_one_world_are_averaged_before_resampling_worlds():
    rows = [_row("a", w, s, r) for w, s, r in [(0, 0, 1.0), (0, 1, 3.0), (1, 0, 10.0), (1, 1, 10.0)]]
    (cell,) = stats.summarise_methods(rows)
    assert cell.units == 2 and cell.reward.value == pytest.approx(6.0)  # mean of world means 2 and 10


def test_one_world_resamples_its_seeds_and_one_unit_has_no_interval():
    rows = [_row("a", 0, s, r) for s, r in enumerate([1.0, 2.0, 4.0])]
    (cell,) = stats.summarise_methods(rows)
    assert cell.units == 3 and cell.reward.low < cell.reward.high
    (single,) = stats.summarise_methods([_row("a", 0, 0, 1.0)])
    assert single.reward.value == 1.0 and np.isnan(single.reward.low)


def test_headlines_average_the_normalised_change_over_cells():
    rows = _rows(objective="ei") + _rows(shift=-50.0, objective="entropy")
    heads = {h.name: h for h in stats.headlines(rows)}
    h = heads["learned parameter selection vs naive POMCP"]
    assert h.cells == 2 and h.change_pct == pytest.approx(20.0) and h.paper_pct == 3.82
    assert "learned parameter selection vs end-to-end RL" not in heads  # gnn-rl was not evaluated
