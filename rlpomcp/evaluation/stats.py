"""Statistics of an evaluation: means with 95 % CIs from a bootstrap by deployment, paired differences,
Wilcoxon tests, win rates, and a percentage that does not depend on an additive constant of the objective.

A world's episodes are averaged into one *unit*; units are grouped into *clusters* by deployment
(:func:`rlpomcp.evaluation.run.deployment_of`). CIs come from a two-stage cluster bootstrap
(:data:`RESAMPLES` resamples, seed :data:`BOOTSTRAP_SEED`; below :data:`MIN_UNITS` units: NaN). Paired
differences of method A against baseline B carry a bootstrap CI and a Wilcoxon signed-rank p-value
(:func:`wilcoxon_p`); independent pairs use :func:`t_interval` or :func:`percentile_bootstrap`. The
normalised change is ``100 * mean(A - B) / mean(best - random)`` per episode; headline aggregates average
it over cells, resampling clusters jointly. Why each choice: docs/design/evaluation.md ("Statistics")."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Hashable, Sequence
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from scipy import stats

from rlpomcp.methods import REFERENCE_METHOD
from rlpomcp.records import EvalEpisode

CONFIDENCE = 0.95
RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
#: Fewest resampling units (worlds, or episodes of a one-world cell) a CI is given for.
MIN_UNITS = 5
#: The method whose reward anchors the normalised change.
RANDOM = "random"

_NAN3 = (float("nan"), float("nan"))


class Interval(NamedTuple):
    """A point estimate with its 95 % CI."""

    value: float
    low: float
    high: float

    @property
    def half_width(self) -> float:
        """Half the CI's width (NaN without a CI)."""
        return (self.high - self.low) / 2.0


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
    deployments: int = 0


class PairedSummary(NamedTuple):
    """Method against a baseline on the same episodes of one (environment, objective).

    ``units`` are the worlds (episodes for a one-world cell) and ``deployments`` the clusters the CIs
    resample.
    """

    env: str
    objective: str
    method: str
    baseline: str
    episodes: int
    difference: Interval
    wilcoxon_p: float
    win_rate: float
    change_pct: Interval
    units: int = 0
    deployments: int = 0


class Unit(NamedTuple):
    """One resampling unit: its key (environment and world, or world and seed) and its cluster."""

    key: tuple
    cluster: str


def cluster_of(row: EvalEpisode) -> str:
    """The cluster of a row: its deployment, or its world for rows written without one."""
    return row.deployment or f"world:{row.world}"


def cluster_weights(
    units: Sequence[Unit], strata: Callable[[Unit], Hashable] | None = None, resamples: int = RESAMPLES
) -> np.ndarray:
    """Draw counts of the two-stage cluster bootstrap (module docstring) for ``units``.

    Clusters are drawn within each stratum (``strata(unit)``; one stratum by default), then units within
    each drawn cluster, separately per ``unit.key[0]`` (an environment keeps its own units' count). The
    same units give the same draws (fixed seed; cached).

    Shapes: returns ``(resamples, len(units))`` int, row ``b`` the times each unit was drawn in resample b.
    """
    labels = tuple(strata(u) if strata else 0 for u in units)
    return _cluster_weights(tuple(units), labels, resamples)


@lru_cache(maxsize=256)
def _cluster_weights(units: tuple[Unit, ...], labels: tuple[Hashable, ...], resamples: int) -> np.ndarray:
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    weights = np.zeros((resamples, len(units)), dtype=np.int64)
    by_stratum: dict[Hashable, list[str]] = defaultdict(list)
    for u, s in zip(units, labels, strict=True):
        if u.cluster not in by_stratum[s]:
            by_stratum[s].append(u.cluster)
    groups: dict[tuple[str, Hashable], list[int]] = defaultdict(list)
    for i, u in enumerate(units):
        groups[(u.cluster, u.key[0])].append(i)
    drawn: dict[str, np.ndarray] = {}
    for s in sorted(by_stratum, key=str):
        clusters = sorted(by_stratum[s])
        counts = rng.multinomial(len(clusters), np.full(len(clusters), 1.0 / len(clusters)), size=resamples)
        drawn.update({c: counts[:, j] for j, c in enumerate(clusters)})
    for (cluster, _), idx in sorted(groups.items(), key=lambda kv: str(kv[0])):
        n = len(idx)
        weights[:, idx] = rng.multinomial(drawn[cluster] * n, np.full(n, 1.0 / n))
    weights.setflags(write=False)
    return weights


def _percentiles(values: np.ndarray) -> tuple[float, float]:
    """The CI of bootstrap statistics (resamples where it is undefined are left out)."""
    kept = values[np.isfinite(values)]
    if not len(kept):
        return _NAN3
    tail = 100.0 * (1.0 - CONFIDENCE) / 2.0
    low, high = np.percentile(kept, [tail, 100.0 - tail])
    return float(low), float(high)


def _weighted_mean(weights: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Per resample, the weighted mean of ``x``. Shapes: ``(B, n), (n,) -> (B,)``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return (weights @ x) / weights.sum(axis=1)


def _ratio(weights: np.ndarray, d: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Per resample, ``100 * sum(w d) / sum(w s)`` (NaN where the spread is not positive)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        den = weights @ s
        return np.where(den > 0, 100.0 * (weights @ d) / den, np.nan)


def clustered_mean_ci(values: Sequence[float], clusters: Sequence[str]) -> Interval:
    """Mean of unit values and its CI from the bootstrap by cluster (NaN CI below :data:`MIN_UNITS`).

    Shapes: ``values`` and ``clusters`` are ``(n_units,)``.
    """
    x = np.asarray(values, dtype=np.float64)
    point = float(np.mean(x))
    if len(x) < MIN_UNITS:
        return Interval(point, *_NAN3)
    if np.ptp(x) == 0:
        return Interval(point, point, point)
    w = cluster_weights([Unit(("", i), str(c)) for i, c in enumerate(clusters)])
    return Interval(point, *_percentiles(_weighted_mean(w, x)))


def mean_ci(values: Sequence[float]) -> Interval:
    """Mean and bootstrap 95 % CI of independent unit values (each its own cluster).

    Shapes: ``values`` is ``(n_units,)``.
    """
    values = np.asarray(values, dtype=np.float64)
    return clustered_mean_ci(values, [str(i) for i in range(len(values))])


def t_interval(diff: Sequence[float]) -> Interval:
    """Mean of paired differences and its 95 % Student t interval (``scipy.stats.ttest_1samp``, which is
    ``ttest_rel`` on ``a - b``); a zero-width interval at the mean with fewer than two values or no spread.

    Shapes: ``diff`` is ``(n,)``.
    """
    d = np.asarray(diff, dtype=np.float64)
    mean = float(np.mean(d))
    if len(d) < 2 or np.ptp(d) == 0:
        return Interval(mean, mean, mean)
    ci = stats.ttest_1samp(d, 0.0).confidence_interval(CONFIDENCE)
    return Interval(mean, float(ci.low), float(ci.high))


#: Resamples of :func:`percentile_bootstrap`.
PERCENTILE_RESAMPLES = 9_999


def percentile_bootstrap(
    values: Sequence[float], seed: int = BOOTSTRAP_SEED, resamples: int = PERCENTILE_RESAMPLES
) -> Interval:
    """Mean of independent values and its 95 % percentile bootstrap interval (``scipy.stats.bootstrap``,
    ``resamples`` draws from ``seed``); a zero-width interval at the mean with fewer than two values or no
    spread. No :data:`MIN_UNITS` floor: the caller says how many values it rests on.

    Shapes: ``values`` is ``(n,)``.
    """
    x = np.asarray(values, dtype=np.float64)
    mean = float(np.mean(x))
    if len(x) < 2 or np.ptp(x) == 0:
        return Interval(mean, mean, mean)
    boot = stats.bootstrap(
        (x,),
        np.mean,
        confidence_level=CONFIDENCE,
        method="percentile",
        random_state=seed,
        n_resamples=resamples,
    )
    return Interval(mean, float(boot.confidence_interval.low), float(boot.confidence_interval.high))


def wilcoxon_p(diff: Sequence[float], zero_method: str = "wilcox") -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired differences (``scipy.stats.wilcoxon``).

    ``zero_method="wilcox"`` (the evaluation's) drops the zero differences and is NaN with fewer than two
    non-zero ones (``|d| > 1e-12``). ``"zsplit"`` ranks the zeros, half on each side, for comparisons where
    many pairs tie exactly (episodes that made the same moves); it is 1.0 when every difference is zero.

    Shapes: ``diff`` is ``(n,)``.
    """
    d = np.asarray(diff, dtype=np.float64)
    if zero_method == "zsplit":
        return 1.0 if not np.any(d) else float(stats.wilcoxon(d, zero_method="zsplit").pvalue)
    if zero_method != "wilcox":
        raise ValueError(f"zero_method {zero_method!r}: choose one of wilcox, zsplit")
    return float(stats.wilcoxon(d).pvalue) if np.sum(np.abs(d) > 1e-12) >= 2 else float("nan")


def _unit_key(env: str, world: int, seed: int, one_world: bool) -> tuple:
    """The resampling unit of an episode: its world, or the episode itself when there is one world."""
    return (env, world, seed) if one_world else (env, world)


def _cells(rows: Sequence[EvalEpisode]) -> dict[tuple[str, str], dict[str, dict[tuple, EvalEpisode]]]:
    """(env, objective) -> method -> episode key (world, seed) -> row."""
    out: dict[tuple[str, str], dict[str, dict[tuple, EvalEpisode]]] = defaultdict(lambda: defaultdict(dict))
    for r in rows:
        out[(r.env, r.objective)][r.method][(r.world_index, r.seed)] = r
    return out


def _nanmean(values: list[float | None]) -> float:
    kept = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(kept)) if kept else float("nan")


def _by_unit(
    env: str, episodes: dict[tuple, EvalEpisode], value: Callable[[tuple], float | None]
) -> tuple[list[Unit], dict[tuple, list[float]]]:
    """Units of a cell's episodes (sorted) and, per unit key, the values ``value(episode key)``."""
    one_world = len({k[0] for k in episodes}) == 1
    values: dict[tuple, list[float]] = defaultdict(list)
    clusters: dict[tuple, str] = {}
    for k, row in episodes.items():
        u = _unit_key(env, k[0], k[1], one_world)
        clusters[u] = cluster_of(row)
        v = value(k)
        if v is not None:
            values[u].append(float(v))
    units = sorted((Unit(u, clusters[u]) for u in clusters), key=lambda u: str(u.key))
    return units, values


def summarise_methods(rows: Sequence[EvalEpisode]) -> list[MethodSummary]:
    """Mean cumulative reward with its CI, and the secondary figures, per (env, objective, method)."""
    out = []
    for (env, objective), methods in _cells(rows).items():
        for method, episodes in methods.items():
            group = list(episodes.values())
            units, values = _by_unit(env, episodes, lambda k, e=episodes: e[k].cumulative_reward)
            means = [float(np.mean(values[u.key])) for u in units]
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
                    clustered_mean_ci(means, [u.cluster for u in units]),
                    _nanmean([r.rmse for r in group]),
                    _nanmean(ratios),
                    float(np.mean([r.generator_calls for r in group])),
                    float(np.mean([r.plan_wall_s for r in group])),
                    len({u.cluster for u in units}),
                )
            )
    return out


class _PairedCell(NamedTuple):
    """What a paired comparison of one cell rests on: its units and per-unit mean difference and spread
    (the spread NaN where ``random`` did not run every episode of the unit)."""

    units: list[Unit]
    d: np.ndarray
    s: np.ndarray
    pairs: list[tuple[EvalEpisode, EvalEpisode]]


def _paired_cell(
    cell: dict[str, dict[tuple, EvalEpisode]], env: str, method: str, baseline: str
) -> _PairedCell | None:
    a, b = cell.get(method, {}), cell.get(baseline, {})
    common = sorted(set(a) & set(b))
    if not common:
        return None
    everyone = [m for m in cell.values() if all(k in m for k in common)]
    rand = cell.get(RANDOM, {})
    mine = {k: a[k] for k in common}
    units, d_by = _by_unit(env, mine, lambda k: a[k].cumulative_reward - b[k].cumulative_reward)
    _, s_by = _by_unit(
        env,
        mine,
        lambda k: (
            max(m[k].cumulative_reward for m in everyone) - rand[k].cumulative_reward if k in rand else None
        ),
    )
    d = np.array([np.mean(d_by[u.key]) for u in units])
    s = np.array(
        [np.mean(s_by[u.key]) if len(s_by.get(u.key, ())) == len(d_by[u.key]) else np.nan for u in units]
    )
    return _PairedCell(units, d, s, [(a[k], b[k]) for k in common])


def _summarise_pair(pc: _PairedCell, env: str, objective: str, method: str, baseline: str) -> PairedSummary:
    d, s, units = pc.d, pc.s, pc.units
    enough = len(units) >= MIN_UNITS
    w = cluster_weights(units) if enough else None
    diff = Interval(float(np.mean(d)), *_NAN3)
    if enough and np.ptp(d) == 0:
        diff = Interval(diff.value, diff.value, diff.value)
    elif w is not None:
        diff = Interval(diff.value, *_percentiles(_weighted_mean(w, d)))
    p = wilcoxon_p(d)
    wins = np.mean([np.sign(x.cumulative_reward - y.cumulative_reward) / 2 + 0.5 for x, y in pc.pairs])
    change = Interval(*(float("nan"),) * 3)
    if np.all(np.isfinite(s)) and np.mean(s) > 0:
        point = float(100.0 * np.mean(d) / np.mean(s))
        change = Interval(point, *(_percentiles(_ratio(w, d, s)) if w is not None else _NAN3))
    return PairedSummary(
        env,
        objective,
        method,
        baseline,
        len(pc.pairs),
        diff,
        p,
        float(wins),
        change,
        len(units),
        len({u.cluster for u in units}),
    )


def paired(
    rows: Sequence[EvalEpisode], method: str, baseline: str, env: str, objective: str
) -> PairedSummary | None:
    """``method`` against ``baseline`` on their common episodes of (env, objective); None if none."""
    pc = _paired_cell(_cells(rows).get((env, objective), {}), env, method, baseline)
    return None if pc is None else _summarise_pair(pc, env, objective, method, baseline)


def paired_table(rows: Sequence[EvalEpisode], baselines: Sequence[str]) -> list[PairedSummary]:
    """Every method against every baseline present, per (env, objective)."""
    out = []
    for (env, objective), methods in _cells(rows).items():
        for baseline in baselines:
            if baseline not in methods:
                continue
            for method in methods:
                if method != baseline and (pc := _paired_cell(methods, env, method, baseline)) is not None:
                    out.append(_summarise_pair(pc, env, objective, method, baseline))
    return out


class Headline(NamedTuple):
    """One of the paper's aggregates: the mean normalised change of ``method`` against ``baseline`` over every
    (environment, objective) cell where both ran, with its CI from the joint bootstrap by deployment.

    ``units`` counts the distinct worlds (or one-world episodes) and ``deployments`` the distinct clusters
    under the cells.
    """

    name: str
    method: str
    baseline: str
    cells: int
    change_pct: float
    paper_pct: float | None
    ci: Interval = Interval(float("nan"), float("nan"), float("nan"))
    units: int = 0
    deployments: int = 0


#: The paper's three headline comparisons (its figures for reference), and two against the searched baseline.
HEADLINES = (
    ("learned parameter selection vs end-to-end RL", "gnn-rl-pomcp", "gnn-rl", 9.53),
    ("learned parameter selection vs naive POMCP", "gnn-rl-pomcp", REFERENCE_METHOD, 3.82),
    ("empirically tuned vs naive POMCP", "tuned-pomcp", REFERENCE_METHOD, 0.3),
    ("learned parameter selection vs searched fixed parameters", "gnn-rl-pomcp", "searched-pomcp", None),
    ("searched fixed parameters vs naive POMCP", "searched-pomcp", REFERENCE_METHOD, None),
)


def _strata(units: Sequence[Unit]) -> Callable[[Unit], Hashable]:
    """Stratum of a unit: environments linked by a shared cluster form one (union-find over envs)."""
    parent: dict[str, str] = {}

    def find(x: str) -> str:
        while parent.setdefault(x, x) != x:
            x = parent[x]
        return x

    first_env: dict[str, str] = {}
    for u in units:
        env = str(u.key[0])
        other = first_env.setdefault(u.cluster, env)
        parent[find(env)] = find(other)
    return lambda u: find(str(u.key[0]))


def aggregate_change(cells: Sequence[_PairedCell]) -> tuple[Interval, int, int]:
    """Mean change % over ``cells`` with its joint-bootstrap CI (module docstring), the number of distinct
    units and of distinct clusters. The CI is NaN when the cells rest on fewer than :data:`MIN_UNITS`
    units."""
    points = [100.0 * np.mean(c.d) / np.mean(c.s) for c in cells]
    index: dict[tuple, int] = {}
    units: list[Unit] = []
    for c in cells:
        for u in c.units:
            if u.key not in index:
                index[u.key] = len(units)
                units.append(u)
    value = float(np.mean(points))
    deployments = len({u.cluster for u in units})
    if len(units) < MIN_UNITS:
        return Interval(value, *_NAN3), len(units), deployments
    w = cluster_weights(units, _strata(units))
    per_cell = np.column_stack([_ratio(w[:, [index[u.key] for u in c.units]], c.d, c.s) for c in cells])
    with np.errstate(invalid="ignore"):
        agg = np.where(np.all(np.isfinite(per_cell), axis=1), per_cell.mean(axis=1), np.nan)
    return Interval(value, *_percentiles(agg)), len(units), deployments


def headlines(
    rows: Sequence[EvalEpisode], extra: Sequence[tuple[str, str, str, float | None]] = ()
) -> list[Headline]:
    """The paper's aggregates (and ``extra`` ones) measured the same documented way; cells without the
    normalised change (no ``random`` run) are left out of the mean."""
    table = _cells(rows)
    out = []
    for name, method, baseline, paper in (*HEADLINES, *extra):
        cells = [
            pc
            for (env, _), cell in table.items()
            if (pc := _paired_cell(cell, env, method, baseline)) is not None
            and np.all(np.isfinite(pc.s))
            and np.mean(pc.s) > 0
        ]
        if cells:
            ci, n_units, n_clusters = aggregate_change(cells)
            out.append(Headline(name, method, baseline, len(cells), ci.value, paper, ci, n_units, n_clusters))
    return out
