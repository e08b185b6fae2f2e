"""``python -m benchmarks approx``: does an approximate planning belief change decisions? Paired episodes
against exact ones.

For every scenario, objective and seed, the same ``naive-pomcp`` episode (same held-out world, start, seed
samples and episode RNG) runs planning on the exact belief and on the approximation (``--approx``:
``auto``, ``binned`` or ``local``), so the episodes diverge only through the planner's decisions. The
paired difference ``approx - exact`` of the cumulative reward (stored as ``binned_*`` fields, the
approximation named in ``approx``) is summarised per objective and per scenario x objective with
:mod:`rlpomcp.evaluation.stats` (mean, t-interval, percentile bootstrap, Wilcoxon p), beside both planners'
CPU time. ``--noise`` adds a reseeded exact run (``seed + 10000``) as the run-to-run yardstick;
``--world FILE --mask RULE`` compares a user's raster (label :func:`raster_label`); ``--exact-cache FILE``
reuses exact episodes (:class:`EpisodeRun`); ``--out FILE`` writes the pairs as JSON lines. What it
shows: docs/design/planner.md ("Planning beliefs")."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rlpomcp import cliflags
from rlpomcp.base import EPISODE_DEFAULTS
from rlpomcp.methods import REFERENCE_METHOD
from rlpomcp.objectives import OBJECTIVE_NAMES

if TYPE_CHECKING:
    from rlpomcp.world.base import World

DEFAULT_SCENARIOS = ("bay-camera:srtm", "bay-camera:topobathy")
OBJECTIVES = OBJECTIVE_NAMES
#: Prefix of a user raster's scenario label (:func:`raster_label`).
RASTER_PREFIX = "raster:"


def raster_label(path: str | Path, mask: str) -> str:
    """The scenario label of the user raster ``path`` with the mask rule ``mask``."""
    return f"{RASTER_PREFIX}{path}@{mask}"


def make_bench_world(scenario: str, seed: int, split: str = "test") -> World:
    """The world of a scenario name (``split``'s world of ``seed``) or of a :func:`raster_label` (the
    raster with its start pose drawn from ``seed``; a user raster has no split)."""
    if scenario.startswith(RASTER_PREFIX):
        from rlpomcp.scenarios.user_raster import build_user_raster_world

        path, _, mask = scenario[len(RASTER_PREFIX) :].rpartition("@")
        return build_user_raster_world(path, mask, seed)
    from rlpomcp.scenarios import make_world

    return make_world(scenario, seed, split)


@dataclass(frozen=True)
class PairedEpisode:
    """One scenario/objective/seed run with both planning beliefs."""

    scenario: str
    world: str
    objective: str
    seed: int
    exact_reward: float
    binned_reward: float
    exact_rmse: float | None
    binned_rmse: float | None
    exact_s: float
    binned_s: float
    same_moves: bool
    exact_reseeded_reward: float | None = None
    approx: str = "binned"


#: Offset of the episode seed of the ``--noise`` yardstick.
RESEED = 10_000


@dataclass(frozen=True)
class EpisodeRun:
    """One planner episode of the comparison: what ``--exact-cache`` stores (the exact planner is
    deterministic for a seed, so its long episodes are run once and reused)."""

    scenario: str
    world: str
    objective: str
    seed: int
    episode_seed: int
    mode: str
    steps: int
    reward: float
    rmse: float | None
    seconds: float
    poses: list[int]


def run_one(scenario: str, objective: str, seed: int, episode_seed: int, mode: str, steps: int) -> EpisodeRun:
    """The ``naive-pomcp`` episode of ``episode_seed`` on the held-out world of ``seed``, planning with
    ``POMCPConfig(belief=mode)``; thread CPU seconds."""
    from rlpomcp.ipp import EpisodeConfig, run_episode
    from rlpomcp.planner.params import FixedParameters
    from rlpomcp.planner.policies import NAIVE_PARAMS, PlannerPolicy
    from rlpomcp.planner.pomcp import POMCPConfig, POMCPPlanner

    world = make_bench_world(scenario, seed)
    policy = PlannerPolicy(
        POMCPPlanner(POMCPConfig(belief=mode)), FixedParameters(NAIVE_PARAMS), REFERENCE_METHOD
    )
    t0 = time.thread_time()
    trace = run_episode(world, policy, EpisodeConfig(steps=steps, objective=objective), episode_seed)
    seconds = round(time.thread_time() - t0, 3)
    poses = [int(p) for p in trace.poses]
    return EpisodeRun(
        scenario,
        world.name,
        objective,
        seed,
        episode_seed,
        mode,
        steps,
        trace.cumulative_reward,
        trace.rmse,
        seconds,
        poses,
    )


class ExactCache:
    """Exact-planner episodes read from and appended to a JSON-lines file (``--exact-cache``)."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.runs: dict[tuple[str, str, int, int, int], EpisodeRun] = {}
        if path is not None and path.exists():
            for line in path.read_text().splitlines():
                if line.strip():
                    run = EpisodeRun(**json.loads(line))
                    self.runs[_key(run)] = run

    def get(self, scenario: str, objective: str, seed: int, episode_seed: int, steps: int) -> EpisodeRun:
        """The cached exact episode, or run it (and append it to the file)."""
        key = (scenario, objective, seed, episode_seed, steps)
        if key not in self.runs:
            run = run_one(scenario, objective, seed, episode_seed, "exact", steps)
            self.runs[key] = run
            if self.path is not None:
                with self.path.open("a") as fh:
                    fh.write(json.dumps(asdict(run)) + "\n")
        return self.runs[key]


def _key(run: EpisodeRun) -> tuple[str, str, int, int, int]:
    return (run.scenario, run.objective, run.seed, run.episode_seed, run.steps)


def run_pair(
    scenario: str,
    objective: str,
    seed: int,
    steps: int = EPISODE_DEFAULTS.steps,
    noise: bool = False,
    exact: ExactCache | None = None,
    approx: str = "auto",
) -> PairedEpisode:
    """Run the paired episode (module docstring) on the held-out world of ``seed`` (and the yardstick);
    the exact ones come from ``exact`` when it holds them."""
    exact = exact or ExactCache(None)
    ex = exact.get(scenario, objective, seed, seed, steps)
    bi = run_one(scenario, objective, seed, seed, approx, steps)
    again = exact.get(scenario, objective, seed, seed + RESEED, steps) if noise else None
    return PairedEpisode(
        scenario, ex.world, objective, int(seed), ex.reward, bi.reward,
        ex.rmse, bi.rmse, ex.seconds, bi.seconds, ex.poses == bi.poses,
        None if again is None else again.reward, approx,
    )  # fmt: skip


def paired_summary(diff: np.ndarray, exact: np.ndarray, seed: int = 0) -> dict[str, Any]:
    """Mean, 95 % t and bootstrap intervals and Wilcoxon p of paired differences, from the evaluation's
    statistics (:func:`~rlpomcp.evaluation.stats.t_interval`,
    :func:`~rlpomcp.evaluation.stats.percentile_bootstrap`, :func:`~rlpomcp.evaluation.stats.wilcoxon_p`
    with the ties of episodes that made the same moves ranked).

    Shapes: ``diff`` and ``exact`` ``(n,)`` (``exact`` only scales the relative mean).
    """
    from rlpomcp.evaluation.stats import percentile_bootstrap, t_interval, wilcoxon_p

    diff = np.asarray(diff, np.float64)
    t = t_interval(diff)
    boot = percentile_bootstrap(diff, seed)
    out: dict[str, Any] = {"n": len(diff), "mean_diff": t.value}
    out["rel_mean_diff"] = t.value / float(np.mean(np.abs(exact))) if np.any(exact) else 0.0
    out["t_ci95"] = [t.low, t.high]
    out["bootstrap_ci95"] = [boot.low, boot.high]
    out["wilcoxon_p"] = wilcoxon_p(diff, zero_method="zsplit")
    out["ci_contains_0"] = bool(t.low <= 0.0 <= t.high)
    return out


def summarise(pairs: list[PairedEpisode]) -> dict[str, Any]:
    """Per objective (scenarios pooled) and per scenario x objective: :func:`paired_summary` and times."""
    groups: dict[str, list[PairedEpisode]] = {}
    for p in pairs:
        groups.setdefault(p.objective, []).append(p)
        groups.setdefault(f"{p.scenario}/{p.objective}", []).append(p)
    table = {}
    for key, group in groups.items():
        ex = np.array([p.exact_reward for p in group])
        bi = np.array([p.binned_reward for p in group])
        row = paired_summary(bi - ex, ex)
        row["exact_s_mean"] = float(np.mean([p.exact_s for p in group]))
        row["binned_s_mean"] = float(np.mean([p.binned_s for p in group]))
        row["same_moves"] = int(sum(p.same_moves for p in group))
        row["sd_binned_minus_exact"] = float(np.std(bi - ex, ddof=1)) if len(group) > 1 else 0.0
        again = [
            (p.exact_reseeded_reward, p.exact_reward) for p in group if p.exact_reseeded_reward is not None
        ]
        if len(again) > 1:
            spread = np.array([a - b for a, b in again])
            row["sd_exact_reseeded_minus_exact"] = float(np.std(spread, ddof=1))
            row["n_reseeded"] = len(again)
        table[key] = row
    return table


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``approx``."""
    p = sub.add_parser("approx", help="paired episodes: approximate vs exact planning belief (CI, Wilcoxon)")
    p.add_argument("--scenario", action="append", help=f"scenario (repeatable; default {DEFAULT_SCENARIOS})")
    cliflags.world(
        p, help="your own raster (.npy, GeoTIFF, netCDF grid), after the --scenario ones (alone if none)"
    )
    cliflags.mask(p)
    p.add_argument("--objective", action="append", choices=OBJECTIVES, help="objective (repeatable; all)")
    cliflags.seeds(p, default=4, help="held-out seeds 0..N-1 per scenario")
    cliflags.steps(p)
    p.add_argument("--noise", action="store_true", help="also run the reseeded exact yardstick")
    p.add_argument(
        "--approx",
        default="auto",
        choices=("auto", "binned", "local"),
        help="the approximate planning belief (default auto: the planner's default)",
    )
    p.add_argument("--exact-cache", type=Path, help="JSON-lines file of exact episodes to reuse and extend")
    cliflags.out(p, help="append each paired episode to this JSON-lines file")
    cliflags.json_output(p)
    p.set_defaults(func=cmd_approx)


def cmd_approx(args: argparse.Namespace) -> int:
    """Run the paired episodes on one core and print the summary."""
    from threadpoolctl import threadpool_limits

    from rlpomcp.errors import UsageError

    if args.seeds < 2 or args.steps < 1:
        raise UsageError(f"--seeds {args.seeds} --steps {args.steps}: need >= 2 seeds and >= 1 step")
    scenarios = bench_scenarios(args.scenario, args.world, args.mask, DEFAULT_SCENARIOS)
    pairs: list[PairedEpisode] = []
    exact = ExactCache(args.exact_cache)
    with threadpool_limits(1):
        for scenario in scenarios:
            for seed in range(args.seeds):
                for objective in args.objective or OBJECTIVES:
                    pair = run_pair(scenario, objective, seed, args.steps, args.noise, exact, args.approx)
                    pairs.append(pair)
                    if args.out is not None:
                        with args.out.open("a") as fh:
                            fh.write(json.dumps(asdict(pair)) + "\n")
    return _report(pairs, args.json)


def bench_scenarios(
    scenarios: list[str] | None, world: Path | None, mask: str | None, default: tuple[str, ...]
) -> list[str]:
    """The scenarios a bench runs: those named (else ``default``, or none beside a raster), then the
    user raster ``world`` (checked here, so a bad file or rule stops the run before it starts)."""
    from rlpomcp.errors import UsageError

    if world is None:
        if mask is not None:
            raise UsageError("--mask applies to --world only")
        return list(scenarios or default)
    if mask is None:
        raise UsageError("--world needs --mask, e.g. --mask 'land:>0' (values above 0 are masked)")
    label = raster_label(world, mask)
    make_bench_world(label, 0)
    return [*(scenarios or ()), label]


def summary_from_file(path: Path) -> dict[str, Any]:
    """:func:`summarise` of the paired episodes in a ``--out`` JSON-lines file (to re-print a long run)."""
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return summarise([PairedEpisode(**row) for row in rows])


def _report(pairs: list[PairedEpisode], as_json: bool) -> int:
    table = summarise(pairs)
    if as_json:
        json.dump({"pairs": [asdict(p) for p in pairs], "summary": table}, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        for key, row in table.items():
            ci = row["t_ci95"]
            rel = 100 * row["rel_mean_diff"]
            noise = row.get("sd_exact_reseeded_minus_exact")
            print(
                f"{key:<34} n={row['n']:<3} diff={row['mean_diff']:+.4f} ({rel:+.2f} %) "
                f"CI95=[{ci[0]:+.4f}, {ci[1]:+.4f}] wilcoxon p={row['wilcoxon_p']:.3f} "
                f"sd={row['sd_binned_minus_exact']:.3f}"
                + ("" if noise is None else f" sd(exact'-exact)={noise:.3f}")
                + f" exact {row['exact_s_mean']:.1f} s, binned {row['binned_s_mean']:.2f} s"
            )
    return 0
