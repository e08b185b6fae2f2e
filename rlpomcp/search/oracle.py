"""Is there headroom to learn? A held-out oracle over a fixed grid of planner parameter settings.

Each setting of :data:`GRID` plays two seeds of every held-out world and objective. The **oracle** picks
per (world, objective) the setting that did best on one seed and is scored on the other (both ways,
averaged): what a policy that knew each world's best fixed setting could gain over ``naive-pomcp``, without
selecting on the noise it is scored on. Beside it stand the in-sample oracle, the best single setting per
objective (cross-fitted the same way) and every setting's paired difference; ``change %`` and its CI are
:mod:`rlpomcp.evaluation.stats`'s. ``rlpomcp oracle run --out DIR`` runs the episodes (resumable,
``DIR/episodes.jsonl``); ``rlpomcp oracle report DIR`` prints the table and writes ``DIR/oracle.md``.
What it shows: docs/design/learning.md ("Is there headroom to learn?")."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from rlpomcp import cliflags
from rlpomcp.errors import UsageError
from rlpomcp.evaluation.protocol import EpisodeKey, MethodEntry, episode_seed
from rlpomcp.methods import REFERENCE_METHOD
from rlpomcp.objectives import OBJECTIVE_NAMES
from rlpomcp.planner.params import PlannerParams
from rlpomcp.records import EvalEpisode

#: The fixed settings beside naive, tuned and searched: (label, rollouts, gamma, ttest_p, max_depth).
GRID: tuple[tuple[str, int, float, float, int], ...] = (
    ("cheap-myopic", 20, 0.5, 0.1, 3),
    ("cheap-deep", 20, 0.9, 0.01, 12),
    ("few-rollouts", 30, 0.9, 0.01, 10),
    ("shallow", 100, 0.9, 0.01, 4),
    ("short-horizon", 100, 0.3, 0.01, 10),
    ("long-horizon", 100, 0.99, 0.01, 10),
    ("eager-commit", 100, 0.9, 0.3, 10),
    ("mid", 200, 0.8, 0.02, 8),
    ("wide-short", 300, 0.5, 0.01, 5),
    ("wide-deep", 300, 0.95, 0.005, 15),
)
#: Methods every oracle run plays besides the grid: the three fixed baselines and the two references.
BASE_METHODS = (REFERENCE_METHOD, "tuned-pomcp", "searched-pomcp", "random", "greedy")
#: Methods the oracle may pick (the references are not parameter settings).
REFERENCES = ("random", "greedy")
ROWS_FILE = "episodes.jsonl"
SETTINGS_FILE = "oracle.json"


def grid_entries(out_dir: Path) -> list[MethodEntry]:
    """The methods of an oracle run: the base methods and one ``searched-pomcp@FILE`` per grid setting
    (the files are written into ``out_dir/grid/``)."""
    from rlpomcp.search.paramfile import write_params

    entries = [MethodEntry(m, m) for m in BASE_METHODS]
    for label, rollouts, gamma, p, depth in GRID:
        path = (Path(out_dir) / "grid" / f"{label}.json").resolve()
        params = PlannerParams(rollouts, gamma, p, depth)
        if not path.exists():
            write_params(path, params, {"oracle_grid": label})
        entries.append(MethodEntry(label, f"searched-pomcp@{path}"))
    return entries


class OracleSpec(NamedTuple):
    """Which episodes an oracle run plays.

    Attributes:
        env: the environment spec (a scenario of the held-out side).
        worlds: held-out world indices.
        objectives: objectives.
        seeds: seed indices per world (two: one to pick on, one to score on).
        steps: moves per episode.
        rollout_budget: the episode's rollout budget.
    """

    env: str
    worlds: tuple[int, ...]
    objectives: tuple[str, ...] = OBJECTIVE_NAMES
    seeds: tuple[int, ...] = (0, 1)
    steps: int = 50
    rollout_budget: int = 5000

    def keys(self) -> list[EpisodeKey]:
        """Every episode, in a fixed order."""
        return [
            EpisodeKey(self.env, w, o, episode_seed(w, s))
            for w in self.worlds
            for o in self.objectives
            for s in self.seeds
        ]


def held_out_worlds(env: str, count: int, stride: int = 1) -> tuple[int, ...]:
    """``count`` held-out worlds of ``env`` taken every ``stride`` (so that all deployments appear), or all
    of them with ``count=0``."""
    from rlpomcp.scenarios import list_windows

    total = len(list_windows(env, "test"))
    chosen = list(range(0, total, max(int(stride), 1)))
    return tuple(chosen[:count] if count else chosen)


def run_oracle(spec: OracleSpec, out_dir: Path, workers: int = 0, progress: bool = True) -> list[EvalEpisode]:
    """Play every (method, episode) of ``spec`` not yet in ``out_dir``; return all rows."""
    from tqdm import tqdm

    from rlpomcp.evaluation.run import _append, execute, read_rows

    if len(spec.seeds) < 2:
        raise UsageError("the oracle needs at least two seeds per world (one to pick on, one to score on)")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    record = json.loads(json.dumps(spec._asdict()))
    settings = out_dir / SETTINGS_FILE
    if settings.exists() and json.loads(settings.read_text()) != record:
        raise UsageError(f"{out_dir} holds an oracle run with other settings; pass another --out")
    settings.write_text(json.dumps(record, indent=2) + "\n")
    entries = grid_entries(out_dir)
    rows_path = out_dir / ROWS_FILE
    done = {r.key: r for r in read_rows(rows_path)}
    keys = spec.keys()
    tasks = [(e, k) for k in keys for e in entries if (e.label, *k) not in done]
    base = {"seed_samples": 5, "rollout_budget": spec.rollout_budget, "zscore": "textbook"}
    bar = tqdm(
        total=len(keys) * len(entries), initial=len(done), desc="oracle", unit="episode", disable=not progress
    )
    with rows_path.open("a") as fh:
        for row in execute(tasks, spec.steps, base, workers or os.cpu_count() or 1):
            _append(fh, row)
            done[row.key] = row
            bar.update()
    bar.close()
    return [done[(e.label, *k)] for e in entries for k in keys]


class OracleLine(NamedTuple):
    """One row of the oracle table: a contender's paired gain over naive on one (env, objective).

    Attributes:
        env: environment.
        objective: objective.
        contender: ``oracle``, ``in-sample oracle``, ``best single setting`` or a setting's label.
        worlds: worlds the figure rests on.
        change_pct: ``change %`` vs naive with its 95 % CI (resampling worlds).
        picked: for the oracles, how often each setting was picked (label -> share).
    """

    env: str
    objective: str
    contender: str
    worlds: int
    change_pct: tuple[float, float, float]
    picked: dict[str, float]


def _ci(per_world: np.ndarray, scale: np.ndarray) -> tuple[float, float, float]:
    """``100 x mean(diff) / mean(scale)`` with a paired percentile bootstrap over worlds (fixed seed)."""
    from scipy import stats

    value = 100.0 * per_world.mean() / scale.mean()
    if len(per_world) < 2:
        return (float(value), float("nan"), float("nan"))
    res = stats.bootstrap(
        (per_world, scale),
        lambda d, s, axis=-1: 100.0 * d.mean(axis=axis) / s.mean(axis=axis),
        paired=True,
        vectorized=True,
        n_resamples=10_000,
        confidence_level=0.95,
        method="percentile",
        random_state=0,
    )
    return (float(value), float(res.confidence_interval.low), float(res.confidence_interval.high))


def oracle_table(rows: Sequence[EvalEpisode]) -> list[OracleLine]:
    """The oracle's, the in-sample oracle's, the best single setting's and every setting's ``change %``.

    Shapes: per (env, objective), a ``(worlds, seeds, settings)`` reward cube built from ``rows``; worlds
    missing any (seed, setting) episode are dropped.
    """
    by_cell: dict[tuple[str, str], dict[tuple[int, int, str], float]] = {}
    for r in rows:
        by_cell.setdefault((r.env, r.objective), {})[(r.world_index, r.seed % 1000, r.method)] = (
            r.cumulative_reward
        )
    out: list[OracleLine] = []
    for (env, objective), cube_raw in sorted(by_cell.items()):
        methods = sorted({m for _, _, m in cube_raw})
        settings = [m for m in methods if m not in REFERENCES]
        seeds = sorted({s for _, s, _ in cube_raw})[:2]
        worlds = sorted(
            w
            for w in {w for w, _, _ in cube_raw}
            if all((w, s, m) in cube_raw for s in seeds for m in methods)
        )
        if len(seeds) < 2 or not worlds or REFERENCE_METHOD not in settings or "random" not in methods:
            continue
        cube = np.array([[[cube_raw[(w, s, m)] for m in methods] for s in seeds] for w in worlds])
        R = cube[:, :, [methods.index(m) for m in settings]]
        rand = cube[:, :, methods.index("random")]
        best = cube.max(axis=2)
        scale = (best - rand).mean(axis=1)  # per world, over both seeds
        naive = R[:, :, settings.index(REFERENCE_METHOD)]
        # cross-fitted oracle: pick on seed a, score on seed b (both ways)
        pick = R.argmax(axis=2)  # (worlds, seeds)
        other = 1 - np.arange(2)
        cross = np.stack([R[np.arange(len(worlds)), other[a], pick[:, a]] for a in range(2)], axis=1)
        insample = R.max(axis=2)
        means = R.mean(axis=0)  # (seeds, settings)
        single = np.stack([R[:, other[a], means[a].argmax()] for a in range(2)], axis=1)
        contenders: list[tuple[str, np.ndarray, dict[str, float]]] = [
            ("oracle", cross, _shares(pick, settings)),
            ("in-sample oracle", insample, _shares(pick, settings)),
            ("best single setting", single, {settings[means[a].argmax()]: 0.5 for a in range(2)}),
        ]
        contenders += [(m, R[:, :, i], {}) for i, m in enumerate(settings) if m != REFERENCE_METHOD]
        for name, scores, picked in contenders:
            diff = (scores - naive).mean(axis=1)
            out.append(OracleLine(env, objective, name, len(worlds), _ci(diff, scale), picked))
    return out


def _shares(pick: np.ndarray, settings: Sequence[str]) -> dict[str, float]:
    counts = np.bincount(pick.ravel(), minlength=len(settings)) / pick.size
    return {settings[i]: round(float(c), 3) for i, c in enumerate(counts) if c > 0}


def oracle_markdown(lines: Sequence[OracleLine]) -> str:
    """The table a paper could print: contender x (env, objective) ``change %`` [95 % CI]."""
    cells = list(dict.fromkeys((ln.env, ln.objective) for ln in lines))
    contenders = list(dict.fromkeys(ln.contender for ln in lines))
    index = {(ln.env, ln.objective, ln.contender): ln for ln in lines}
    head = (
        "| contender | "
        + " | ".join(f"{e} {o} (n={index[(e, o, 'oracle')].worlds})" for e, o in cells)
        + " |"
    )
    rows = [head, "|---|" + "---|" * len(cells)]
    for c in contenders:
        parts = []
        for e, o in cells:
            ln = index.get((e, o, c))
            if ln is None:
                parts.append("")
                continue
            v, lo, hi = ln.change_pct
            if math.isnan(lo) or math.isnan(hi):
                parts.append(f"{v:+.1f} [n/a]")
                continue
            star = "*" if lo > 0 or hi < 0 else ""
            parts.append(f"{v:+.1f} [{lo:+.1f}, {hi:+.1f}]{star}")
        rows.append(f"| {c} | " + " | ".join(parts) + " |")
    picks = [
        f"- {e} {o}: oracle picked "
        + ", ".join(
            f"{k} {v:.0%}" for k, v in sorted(index[(e, o, "oracle")].picked.items(), key=lambda kv: -kv[1])
        )
        for e, o in cells
    ]
    return "\n".join(rows) + "\n\n" + "\n".join(picks) + "\n"


def register(sub) -> None:
    """Add ``oracle run`` and ``oracle report``."""
    p = sub.add_parser("oracle", help="is there headroom to learn? the held-out oracle over fixed settings")
    osub = p.add_subparsers(dest="oracle_command", required=True)
    r = osub.add_parser("run", help="play the grid of fixed settings on held-out worlds, two seeds each")
    r.add_argument("--environment", default="ocean-ctd", help="environment spec (default ocean-ctd)")
    cliflags.worlds(r, default=0, help="held-out worlds (0: all corpus windows)")
    r.add_argument("--stride", type=int, default=1, help="take every STRIDE-th held-out world")
    cliflags.objectives(r, default=",".join(OBJECTIVE_NAMES))
    cliflags.steps(r)
    cliflags.rollout_budget(r)
    cliflags.workers(r, default=0, help="processes")
    cliflags.out(r, required=True, help="output folder (resumable)")
    cliflags.quiet(r)
    r.set_defaults(func=cmd_oracle)
    t = osub.add_parser("report", help="the oracle table of an oracle run's folder")
    t.add_argument("out", type=Path, help="an oracle run's folder")
    t.set_defaults(func=cmd_oracle)


def _spec(args) -> OracleSpec:
    from rlpomcp.objectives import OBJECTIVES

    objectives = tuple(o for o in str(args.objectives).split(",") if o)
    for o in objectives:
        OBJECTIVES.get(o)
    for name in ("worlds", "steps", "workers", "rollout_budget"):
        if getattr(args, name) < 0:
            raise UsageError(f"--{name.replace('_', '-')}={getattr(args, name)} must be >= 0")
    if args.steps < 1:
        raise UsageError(f"--steps={args.steps} must be >= 1")
    try:
        worlds = held_out_worlds(args.environment, args.worlds, args.stride)
    except UsageError:
        if not args.worlds:
            raise UsageError(f"{args.environment} draws its worlds by seed: give --worlds N") from None
        worlds = tuple(range(0, args.worlds * max(args.stride, 1), max(args.stride, 1)))
    return OracleSpec(args.environment, worlds, objectives, (0, 1), args.steps, args.rollout_budget)


def cmd_oracle(args) -> int:
    """``rlpomcp oracle run`` / ``report``."""
    from rlpomcp.evaluation.run import read_rows

    if args.oracle_command == "run":
        run_oracle(_spec(args), args.out, args.workers, progress=not args.quiet)
        out = args.out
    else:
        out = args.out
        if not (out / ROWS_FILE).exists():
            raise UsageError(
                f"{out} holds no oracle run ({ROWS_FILE} missing); run `rlpomcp oracle run --out {out}`"
            )
    text = oracle_markdown(oracle_table(read_rows(out / ROWS_FILE)))
    (out / "oracle.md").write_text(text)
    print(text)
    return 0
