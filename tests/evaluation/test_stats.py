"""The evaluation statistics against hand-computed values and scipy on small fixed tables, and the bootstrap
by deployment on cases whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps

from rlpomcp.evaluation import stats
from rlpomcp.records import EvalEpisode


def _row(
    method: str,
    world: int,
    seed: int,
    reward: float,
    objective: str = "ei",
    env: str = "e",
    deployment: str = "",
) -> EvalEpisode:
    return EvalEpisode(
        method=method, env=env, world_index=world, world=f"w{world}", objective=objective, seed=seed, steps=1,
        cumulative_reward=reward, rewards=[reward], rmse=0.1, max_found=0.5, world_max=1.0, generator_calls=0,
        rollouts_used=0, rollout_budget=0, plans=1, plan_wall_s=0.0, rollouts=[], gamma=[], ttest_p=[],
        max_depth=[], plan_steps=[], poses=[1], start_pose=0, deployment=deployment,
    )  # fmt: skip


#: Four worlds, one seed each: rewards of three methods.
TABLE = {
    "random": [1.0, 2.0, 0.0, 1.0],
    "naive-pomcp": [3.0, 4.0, 2.0, 5.0],
    "gnn-rl-pomcp": [4.0, 4.5, 3.0, 5.0],
}


def _rows(shift: float = 0.0, scale: float = 1.0, objective: str = "ei", repeat: int = 1) -> list:
    """TABLE's worlds, ``repeat`` times over (world ``w + 4 k`` repeats world ``w``)."""
    return [
        _row(m, w + 4 * k, 0, scale * r + shift, objective)
        for m, values in TABLE.items()
        for k in range(repeat)
        for w, r in enumerate(values)
    ]


def test_paired_difference_wilcoxon_and_win_rate_match_hand_and_scipy_values():
    s = stats.paired(_rows(), "gnn-rl-pomcp", "naive-pomcp", "e", "ei")
    d = np.array(TABLE["gnn-rl-pomcp"]) - np.array(TABLE["naive-pomcp"])  # 1, 0.5, 1, 0
    assert s.episodes == 4 and s.units == 4 and s.deployments == 4
    assert s.difference.value == pytest.approx(0.625)
    assert s.wilcoxon_p == pytest.approx(sps.wilcoxon(d).pvalue)
    assert s.win_rate == pytest.approx((1 + 1 + 1 + 0.5) / 4)  # one tie counts one half
    # best on each world is gnn (4, 4.5, 3, 5); random (1, 2, 0, 1): spread mean 3.125
    assert s.change_pct.value == pytest.approx(100 * 0.625 / 3.125)


def test_fewer_than_five_units_have_no_interval_and_five_do():
    four = stats.paired(_rows(), "gnn-rl-pomcp", "naive-pomcp", "e", "ei")
    assert stats.MIN_UNITS == 5
    assert np.isnan(four.difference.low) and np.isnan(four.change_pct.low)
    assert np.isnan(four.change_pct.half_width)
    eight = stats.paired(_rows(repeat=2), "gnn-rl-pomcp", "naive-pomcp", "e", "ei")
    assert eight.units == 8 and eight.difference.low <= 0.625 <= eight.difference.high
    assert eight.change_pct.low <= 20.0 <= eight.change_pct.high
    assert eight.change_pct.half_width == pytest.approx((eight.change_pct.high - eight.change_pct.low) / 2)


def _change(rows: list[EvalEpisode]) -> stats.Interval:
    return stats.paired(rows, "gnn-rl-pomcp", "naive-pomcp", "e", "ei").change_pct


def test_change_pct_is_invariant_to_a_constant_added_to_the_objective():
    base = _change(_rows(repeat=2))
    shifted = _change(_rows(shift=-1000.0, repeat=2))
    scaled = _change(_rows(scale=7.5, repeat=2))
    assert shifted.value == pytest.approx(base.value) and scaled.value == pytest.approx(base.value)
    assert shifted.low == pytest.approx(base.low) and shifted.high == pytest.approx(base.high)
    assert scaled.low == pytest.approx(base.low) and scaled.high == pytest.approx(base.high)
    # the textbook ratio (m - b) / |b| is not: it changes with the constant
    naive = np.mean(TABLE["naive-pomcp"])
    assert (naive + 0.625 - naive) / abs(naive) != pytest.approx(0.625 / abs(naive - 1000.0))


def test_with_every_world_its_own_deployment_the_bootstrap_is_the_ordinary_one_over_worlds():
    values = np.array([3.0, 4.0, 2.0, 5.0, 3.5, 6.0, 1.0, 4.5])
    ours = stats.mean_ci(values)
    ref = sps.bootstrap(
        (values,), np.mean, n_resamples=stats.RESAMPLES, confidence_level=0.95, method="percentile",
        rng=np.random.default_rng(1), vectorized=True,
    ).confidence_interval  # fmt: skip
    assert ours.value == pytest.approx(values.mean())
    # two Monte Carlo estimates of the same percentiles: equal to within a few per cent of the spread
    assert ours.low == pytest.approx(ref.low, abs=0.05 * np.ptp(values))
    assert ours.high == pytest.approx(ref.high, abs=0.05 * np.ptp(values))


def test_window_level_bootstrap_is_too_narrow_when_two_deployments_differ():
    """Two deployments of ten windows each, alike within a deployment (+1 and -1): resampling windows
    treats twenty independent windows and finds a CI of about +-0.45; resampling deployments finds
    that the data hold two places, one of each sign (CI about [-1, 1])."""
    rng = np.random.default_rng(3)
    rows = []
    for w in range(20):
        deployment, effect = ("A", 1.0) if w < 10 else ("B", -1.0)
        noise = 0.01 * rng.standard_normal()
        rows += [
            _row("random", w, 0, 0.0, deployment=deployment),
            _row("naive-pomcp", w, 0, 5.0, deployment=deployment),
            _row("gnn-rl-pomcp", w, 0, 5.0 + effect + noise, deployment=deployment),
        ]
    by_deployment = stats.paired(rows, "gnn-rl-pomcp", "naive-pomcp", "e", "ei")
    by_window = stats.paired(
        [r._replace(deployment=f"own{r.world_index}") for r in rows], "gnn-rl-pomcp", "naive-pomcp", "e", "ei"
    )
    assert by_deployment.deployments == 2 and by_deployment.units == 20
    assert by_window.deployments == 20
    narrow = by_window.difference.high - by_window.difference.low
    wide = by_deployment.difference.high - by_deployment.difference.low
    assert 0.6 < narrow < 1.2  # about 2 x 1.96 x 1 / sqrt(20)
    assert wide > 1.9 and by_deployment.difference.low < -0.95 and by_deployment.difference.high > 0.95
    assert by_deployment.change_pct.half_width > 2 * by_window.change_pct.half_width


def test_cluster_weights_draw_whole_deployments_then_their_worlds():
    units = [stats.Unit(("e", w), "A" if w < 3 else "B") for w in range(7)]  # 3 worlds in A, 4 in B
    w = stats.cluster_weights(units, resamples=2000)
    assert w.shape == (2000, 7) and (w.sum(axis=1) % 1 == 0).all()
    in_a, in_b = w[:, :3].sum(axis=1), w[:, 3:].sum(axis=1)
    # each resample draws two deployments: A twice (6 worlds), B twice (8) or one of each (7)
    assert set(zip(in_a.tolist(), in_b.tolist(), strict=True)) == {(6, 0), (0, 8), (3, 4)}
    assert abs(np.mean(in_a == 6) - 0.25) < 0.04 and abs(np.mean(in_a == 3) - 0.5) < 0.04
    assert np.array_equal(w, stats.cluster_weights(units, resamples=2000))  # fixed seed


def test_rows_without_a_deployment_count_each_world_as_its_own():
    old = _row("a", 3, 0, 1.0)
    assert old.deployment == "" and stats.cluster_of(old) == "world:w3"
    assert stats.cluster_of(old._replace(deployment="SG542")) == "SG542"


def test_seeds_of_one_world_are_averaged_before_resampling_worlds():
    rows = [_row("a", w, s, r) for w, s, r in [(0, 0, 1.0), (0, 1, 3.0), (1, 0, 10.0), (1, 1, 10.0)]]
    (cell,) = stats.summarise_methods(rows)
    assert cell.units == 2 and cell.reward.value == pytest.approx(6.0)  # mean of world means 2 and 10


def test_one_world_resamples_its_seeds_and_one_unit_has_no_interval():
    rows = [_row("a", 0, s, r) for s, r in enumerate([1.0, 2.0, 4.0, 3.0, 5.0])]
    (cell,) = stats.summarise_methods(rows)
    assert cell.units == 5 and cell.deployments == 1 and cell.reward.low < cell.reward.high
    (single,) = stats.summarise_methods([_row("a", 0, 0, 1.0)])
    assert single.reward.value == 1.0 and np.isnan(single.reward.low)


def test_headlines_average_the_normalised_change_over_cells():
    rows = _rows(objective="ei") + _rows(shift=-50.0, objective="entropy")
    heads = {h.name: h for h in stats.headlines(rows)}
    h = heads["learned parameter selection vs naive POMCP"]
    assert h.cells == 2 and h.change_pct == pytest.approx(20.0) and h.paper_pct == 3.82
    assert h.units == 4 and np.isnan(h.ci.low)  # four worlds: no interval
    assert "learned parameter selection vs end-to-end RL" not in heads  # gnn-rl was not evaluated


def test_a_headline_resamples_the_worlds_its_cells_share_jointly():
    """Two objectives on the same eight worlds with the same (shifted) rewards: resampled jointly, every
    resample gives both cells the same ratio, so the aggregate's CI is the cell's; resampled apart, the
    mean of two independent draws would be narrower."""
    rows = _rows(objective="ei", repeat=2) + _rows(shift=-50.0, objective="entropy", repeat=2)
    (cell,) = [p for p in stats.paired_table(rows, ["naive-pomcp"]) if p.method == "gnn-rl-pomcp"][:1]
    h = {h.method + h.baseline: h for h in stats.headlines(rows)}["gnn-rl-pomcpnaive-pomcp"]
    assert h.units == 8 and h.deployments == 8
    assert h.ci.low == pytest.approx(cell.change_pct.low) and h.ci.high == pytest.approx(cell.change_pct.high)


def test_environments_sharing_deployments_are_one_stratum():
    units = [stats.Unit(("ocean", 0), "A"), stats.Unit(("lake", 0), "A"), stats.Unit(("lake", 1), "B")]
    units += [stats.Unit(("light", 0), "room0"), stats.Unit(("light", 1), "room1")]
    stratum = stats._strata(units)
    assert stratum(units[0]) == stratum(units[1]) == stratum(units[2]) != stratum(units[3])
    assert stratum(units[3]) == stratum(units[4])


def test_the_t_interval_of_paired_differences_is_students_by_hand():
    # mean 2.5, sd sqrt(5/3), se sd/2; t(0.975, 3) = 3.182446305 -> half-width 2.0542602
    t = stats.t_interval([1.0, 2.0, 3.0, 4.0])
    assert t.value == 2.5
    assert (t.low, t.high) == pytest.approx((2.5 - 2.0542602, 2.5 + 2.0542602), abs=1e-6)
    ci = sps.ttest_rel([2.0, 4.0, 6.0, 8.0], [1.0, 2.0, 3.0, 4.0]).confidence_interval(0.95)
    assert (t.low, t.high) == (ci.low, ci.high)  # the paired t-test's own interval
    assert stats.t_interval([0.5, 0.5, 0.5]) == (0.5, 0.5, 0.5)  # no spread
    assert stats.t_interval([3.0]) == (3.0, 3.0, 3.0)


def test_the_wilcoxon_p_drops_or_ranks_zero_differences():
    assert stats.wilcoxon_p([1.0, 2.0, 3.0, 4.0]) == pytest.approx(2 / 16)  # every sign +: 2 of 2**4
    with_zeros = [0.0, 0.0, 1.0, 2.0, -0.5, 3.0]
    assert stats.wilcoxon_p(with_zeros) == sps.wilcoxon([1.0, 2.0, -0.5, 3.0]).pvalue
    assert stats.wilcoxon_p(with_zeros, "zsplit") == sps.wilcoxon(with_zeros, zero_method="zsplit").pvalue
    assert np.isnan(stats.wilcoxon_p([0.0, 0.0, 1.0]))  # one non-zero difference: no test
    assert stats.wilcoxon_p([0.0, 0.0, 0.0], "zsplit") == 1.0
    with pytest.raises(ValueError, match="wilcox, zsplit"):
        stats.wilcoxon_p([1.0, 2.0], "pratt")


def test_the_percentile_bootstrap_is_scipys_with_a_fixed_seed():
    x = [0.0, 0.0, 1.0, 2.0, -0.5, 3.0]
    b = stats.percentile_bootstrap(x, seed=3)
    ref = sps.bootstrap(
        (np.array(x),), np.mean, confidence_level=0.95, method="percentile", random_state=3, n_resamples=9999
    ).confidence_interval
    assert b == (np.mean(x), ref.low, ref.high)
    assert b == stats.percentile_bootstrap(x, seed=3)  # the same seed, the same interval
    assert min(x) <= b.low < np.mean(x) < b.high <= max(x)
    assert stats.percentile_bootstrap([2.0, 2.0]) == (2.0, 2.0, 2.0)
