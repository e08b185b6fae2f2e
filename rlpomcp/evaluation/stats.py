"""Statistics of an evaluation: means with 95 % CIs, paired differences, Wilcoxon tests, win rates, and a
percentage that does not depend on an additive constant of the objective.

**Resampling unit.** Episodes on the same world are not independent, so CIs are a bootstrap over
*worlds* (each world's episodes averaged first) when an environment has two or more worlds, and over
episodes (seeds) when it has one (the field trial). The bootstrap is scipy's percentile bootstrap with
10,000 resamples and a fixed seed; with fewer than two units a CI is undefined (NaN).

**Paired difference** of method A against baseline B: per unit, mean(A - B) over the same episodes; its
mean, bootstrap CI, and the two-sided Wilcoxon signed-rank p-value over the units (scipy; NaN with fewer
than two non-zero differences). **Win rate**: the share of episodes where A > B (ties count one half).

**Normalised change** (``change %``): ``100 * mean(A - B) / mean(best - random)``, where for every episode
``best`` is the highest cumulative reward any evaluated method reached on it and ``random`` is the
``random`` method's. Cumulative entropy is negative and carries a log constant per sample, so the usual
``(A - B) / |B|`` changes with that constant; differences do not, and dividing by the spread between random
moves and the best method on the same episodes makes the figure comparable across objectives and
environments and invariant to adding a constant to (or positively scaling) one objective's reward.
Its CI is a paired bootstrap over the same units.
"""

from __future__ import annotations

import warnings
from collections import defaultdict
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from scipy import stats

from rlpomcp.records import EvalEpisode

CONFIDENCE = 0.95
RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
#: The method whose reward anchors the normalised change.
RANDOM = "random"


class Interval(NamedTuple):
    """A point estimate with its 95 % CI."""

    value: float
    low: float
    high: float


class MethodSummary(NamedTuple):
    """One (environment, objective, method) cell: its mean cumulative reward and spread."""

    env: str
    objective: str
    method: str
    episodes: int
    units: int
    reward: Interval
    rmse: float
    found_ratio: float
    generator_calls: float
    plan_wall_s: float


class PairedSummary(NamedTuple):
    """Method against a baseline on the same episodes of one (environment, objective)."""

    env: str
    objective: str
    method: str
    baseline: str
    episodes: int
    difference: Interval
    wilcoxon_p: float
    win_rate: float
    change_pct: Interval


def _bootstrap(samples: Sequence[np.ndarray], statistic, paired: bool = False) -> tuple[float, float]:
    """Percentile bootstrap CI of ``statistic`` over the samples (NaN with fewer than two units)."""
    if len(samples[0]) < 2:
        return float("nan"), float("nan")
    if all(np.ptp(s) == 0 for s in samples):  # every unit equal: the CI is the point itself
        v = float(statistic(*samples))
        return v, v
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        # a resample can be degenerate (every unit the same, a zero spread); its statistic is then NaN
        warnings.simplefilter("ignore")
        res = stats.bootstrap(
            tuple(samples),
            statistic,
            paired=paired,
            vectorized=False,
            n_resamples=RESAMPLES,
            confidence_level=CONFIDENCE,
            method="percentile",
            rng=np.random.default_rng(BOOTSTRAP_SEED),
        )
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def mean_ci(values: np.ndarray) -> Interval:
    """Mean and bootstrap 95 % CI of unit values. Shapes: ``values`` is ``(n_units,)``."""
    values = np.asarray(values, dtype=np.float64)
    low, high = _bootstrap([values], np.mean)
    return Interval(float(np.mean(values)), low, high)


def _unit(world: int, seed: int, one_world: bool) -> object:
    """The resampling unit of an episode: its world, or the episode itself when there is one world."""
    return (world, seed) if one_world else world


def _unit_means(rows: Sequence[EvalEpisode], value) -> dict[object, float]:
    """Per resampling unit, the mean of ``value(row)``: units are worlds, or episodes for one world."""
    one_world = len({r.world_index for r in rows}) == 1
    groups: dict[object, list[float]] = defaultdict(list)
    for r in rows:
        groups[_unit(r.world_index, r.seed, one_world)].append(float(value(r)))
    return {u: float(np.mean(v)) for u, v in sorted(groups.items(), key=lambda kv: str(kv[0]))}


def _cells(rows: Sequence[EvalEpisode]) -> dict[tuple[str, str], dict[str, dict[tuple, EvalEpisode]]]:
    """(env, objective) -> method -> episode key (world, seed) -> row."""
    out: dict[tuple[str, str], dict[str, dict[tuple, EvalEpisode]]] = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        out[(r.env, r.objective)][r.method][(r.world_index, r.seed)] = r
    return out


def _nanmean(values: list[float | None]) -> float:
    kept = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(kept)) if kept else float("nan")


def summarise_methods(rows: Sequence[EvalEpisode]) -> list[MethodSummary]:
    """Mean cumulative reward with its CI, and the secondary figures, per (env, objective, method)."""
    out = []
    for (env, objective), methods in _cells(rows).items():
        for method, episodes in methods.items():
            group = list(episodes.values())
            units = _unit_means(group, lambda r: r.cumulative_reward)
            ratios = [
                r.max_found / r.world_max
                for r in group
                if r.max_found is not None and r.world_max not in (None, 0)
            ]
            out.append(
                MethodSummary(
                    env,
                    objective,
                    method,
                    len(group),
                    len(units),
                    mean_ci(np.array(list(units.values()))),
                    _nanmean([r.rmse for r in group]),
                    _nanmean(ratios),
                    float(np.mean([r.generator_calls for r in group])),
                    float(np.mean([r.plan_wall_s for r in group])),
                )
            )
    return out


def paired(
    rows: Sequence[EvalEpisode], method: str, baseline: str, env: str, objective: str
) -> PairedSummary | None:
    """``method`` against ``baseline`` on their common episodes of (env, objective); None if none."""
    cell = _cells(rows).get((env, objective), {})
    a, b = cell.get(method, {}), cell.get(baseline, {})
    common = sorted(set(a) & set(b))
    if not common:
        return None
    everyone = [m for m in cell.values() if all(k in m for k in common)]
    best = {k: max(m[k].cumulative_reward for m in everyone) for k in common}
    rand = cell.get(RANDOM, {})
    pairs = [(a[k], b[k]) for k in common]
    d_by_unit: dict[object, list[float]] = defaultdict(list)
    s_by_unit: dict[object, list[float]] = defaultdict(list)
    one_world = len({k[0] for k in common}) == 1
    for k in common:
        unit = _unit(k[0], k[1], one_world)
        d_by_unit[unit].append(a[k].cumulative_reward - b[k].cumulative_reward)
        if k in rand:
            s_by_unit[unit].append(best[k] - rand[k].cumulative_reward)
    units = sorted(d_by_unit, key=str)
    d = np.array([np.mean(d_by_unit[u]) for u in units])
    low, high = _bootstrap([d], np.mean)
    nonzero = d[np.abs(d) > 1e-12]
    p = float(stats.wilcoxon(d).pvalue) if len(nonzero) >= 2 else float("nan")
    wins = np.mean([np.sign(x.cumulative_reward - y.cumulative_reward) / 2 + 0.5 for x, y in pairs])
    change = Interval(float("nan"), float("nan"), float("nan"))
    if all(s_by_unit.get(u) for u in units):
        s = np.array([np.mean(s_by_unit[u]) for u in units])
        if np.mean(s) > 0:
            ratio = lambda dd, ss: 100.0 * np.mean(dd) / np.mean(ss)  # noqa: E731
            lo, hi = _bootstrap([d, s], ratio, paired=True)
            change = Interval(float(ratio(d, s)), lo, hi)
    return PairedSummary(
        env,
        objective,
        method,
        baseline,
        len(common),
        Interval(float(np.mean(d)), low, high),
        p,
        float(wins),
        change,
    )


def paired_table(rows: Sequence[EvalEpisode], baselines: Sequence[str]) -> list[PairedSummary]:
    """Every method against every baseline present, per (env, objective)."""
    out = []
    for (env, objective), methods in _cells(rows).items():
        for baseline in baselines:
            if baseline not in methods:
                continue
            for method in methods:
                if method != baseline and (s := paired(rows, method, baseline, env, objective)) is not None:
                    out.append(s)
    return out


class Headline(NamedTuple):
    """One of the paper's aggregates: the mean normalised change of ``method`` against ``baseline`` over every
    (environment, objective) cell where both ran."""

    name: str
    method: str
    baseline: str
    cells: int
    change_pct: float
    paper_pct: float | None


#: The paper's three headline comparisons (its figures for reference), and two against the searched baseline.
HEADLINES = (
    ("learned parameter selection vs end-to-end RL", "gnn-rl-pomcp", "gnn-rl", 9.53),
    ("learned parameter selection vs naive POMCP", "gnn-rl-pomcp", "naive-pomcp", 3.82),
    ("empirically tuned vs naive POMCP", "tuned-pomcp", "naive-pomcp", 0.3),
    ("learned parameter selection vs searched fixed parameters", "gnn-rl-pomcp", "searched-pomcp", None),
    ("searched fixed parameters vs naive POMCP", "searched-pomcp", "naive-pomcp", None),
)


def headlines(
    rows: Sequence[EvalEpisode], extra: Sequence[tuple[str, str, str, float | None]] = ()
) -> list[Headline]:
    """The paper's aggregates (and ``extra`` ones) measured the same documented way; cells without the
    normalised change (no ``random`` run) are left out of the mean."""
    out = []
    for name, method, baseline, paper in (*HEADLINES, *extra):
        cells = [
            s.change_pct.value
            for (env, objective) in _cells(rows)
            if (s := paired(rows, method, baseline, env, objective)) is not None
            and np.isfinite(s.change_pct.value)
        ]
        if cells:
            out.append(Headline(name, method, baseline, len(cells), float(np.mean(cells)), paper))
    return out
