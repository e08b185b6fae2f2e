"""``python -m benchmarks planner``: how fast the planner plans, against the reference path, in one run.

On an ``ocean-ctd`` world with a fixed-hyperparameter belief it times plans of 300 rollouts at depth 15
(thread CPU time, wall-clock medians beside), replays the first simulations on the reference path
(:mod:`rlpomcp.planner.reference`; the same rewards to 1e-8) for the ``speedup``, and plays one 50-step
``naive-pomcp`` episode. ``--belief`` picks the planning belief (the reference comparison applies to the
exact path only); ``--scenario all`` runs every scenario of :data:`ALL_SCENARIOS` at the belief size it
reaches after 50 moves, one table row each (with a short exact run beside an approximate default);
``--world FILE --mask RULE`` adds a user's raster as one more row. Imports nothing heavy until the command
runs. The figures it prints: docs/design/planner.md ("Benchmark figures")."""

from __future__ import annotations

import argparse
import json
import logging
import resource
import sys
import time
from dataclasses import asdict, dataclass
from typing import Any

from rlpomcp import cliflags
from rlpomcp.base import EPISODE_DEFAULTS
from rlpomcp.methods import REFERENCE_METHOD

log = logging.getLogger(__name__)


@dataclass
class PlannerBench:
    """The benchmark's figures (see the module docstring); ``to_dict`` is what ``--json`` prints."""

    world: str
    belief: str
    points_per_move: int
    samples: int
    rollouts: int
    depth: int
    plans: int
    lengthscale: list[float]
    episode_modes: dict[str, int] | None
    plan_s_p50: float
    plan_s_p50_wall: float
    plan_s_cold: float
    gen_calls_per_s: float
    gen_calls_per_s_wall: float
    reference_calls: int
    reference_calls_per_s: float | None
    speedup: float | None
    max_abs_reward_diff: float | None
    episode_s: float | None
    episode_generator_calls: int | None
    episode_belief_n: int | None
    peak_rss_mb: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``planner``."""
    q = sub.add_parser("planner", help="planner speed vs the reference path (gen_calls_per_s, speedup, ...)")
    cliflags.scenario(q, help="world to plan in, or 'all' (default ocean-ctd; none beside --world)")
    cliflags.world(q, help="your own raster (.npy, GeoTIFF, netCDF): one more table row")
    cliflags.mask(q)
    q.add_argument(
        "--belief",
        default="auto",
        choices=("auto", "exact", "binned", "local"),
        help="planning belief (auto)",
    )
    cliflags.seed(q, help="world and belief seed")
    q.add_argument(
        "--samples", type=int, default=None, help="samples in the belief (200; with 'all', 50 moves' worth)"
    )
    q.add_argument("--plans", type=int, default=7, help="timed plans after the cold one (default 7)")
    q.add_argument(
        "--reference-sims", type=int, default=20, help="simulations per plan the reference replays"
    )
    q.add_argument("--rollouts", type=int, default=300, help="rollouts per plan (default 300)")
    q.add_argument("--depth", type=int, default=15, help="planning depth (default 15)")
    q.add_argument(
        "--episode-steps",
        type=int,
        default=EPISODE_DEFAULTS.steps,
        help=f"steps of the naive-pomcp episode (default {EPISODE_DEFAULTS.steps}; 0: none)",
    )
    cliflags.json_output(q)
    q.set_defaults(func=cmd_planner)


def _world(scenario: str, seed: int):  # noqa: ANN202 (World, imported lazily)
    """The world of a scenario name (held-out split) or of a user raster's label."""
    from benchmarks.approx import make_bench_world

    return make_bench_world(scenario, seed)


def _belief_episode(world: Any, samples: int, seed: int, budget: int, refit: bool = False) -> Any:
    """An episode whose belief holds ``samples`` samples sensed along a random walk from the start
    (with ``refit``, its kernel then fit to them once, as an episode's refits would)."""
    import numpy as np

    from rlpomcp.belief.gp import GPBelief
    from rlpomcp.belief.hyper import RefitSchedule
    from rlpomcp.ipp import Episode, EpisodeConfig, default_kernel

    config = EpisodeConfig(steps=EPISODE_DEFAULTS.steps, seed_samples=1, rollout_budget=budget)
    schedule = RefitSchedule(first=samples, max_refits=1) if refit else None
    belief = GPBelief(default_kernel(world), world.ndim, 0.5, refit=schedule)
    episode = Episode(world, config, seed, belief=belief)
    rng = np.random.default_rng(seed + 1)
    pose = episode.pose
    while belief.n < samples:
        move = int(rng.choice(world.lattice.legal_moves(pose)))
        locs = world.move_locations(pose, move)
        belief.add(locs, world.sense(locs))
        pose = world.lattice.step(pose, move)
    belief.maybe_refit()
    return episode


#: The scenarios of ``--scenario all``.
ALL_SCENARIOS = ("ocean-ctd", "lake-chlorophyll", "bay-camera:srtm", "bay-camera:topobathy", "light-field")
#: Moves whose belief size ``--scenario all`` plans against.
ALL_MOVES = EPISODE_DEFAULTS.steps
#: The paper's bar for the planner's speed, generator calls per second on one core.
TARGET_CALLS_PER_S = 50_000


def run_planner_bench(
    scenario: str = "ocean-ctd",
    seed: int = 0,
    samples: int = 200,
    plans: int = 7,
    reference_sims: int = 20,
    rollouts: int = 300,
    depth: int = 15,
    episode_steps: int = EPISODE_DEFAULTS.steps,
    belief: str = "auto",
    refit: bool = False,
) -> PlannerBench:
    """Run the benchmark (module docstring) and return its figures (smaller settings for tests)."""
    import numpy as np

    from rlpomcp.ipp import EpisodeConfig, run_episode
    from rlpomcp.planner.params import FixedParameters, PlannerParams
    from rlpomcp.planner.policies import NAIVE_PARAMS, PlannerPolicy
    from rlpomcp.planner.pomcp import POMCPConfig, POMCPPlanner
    from rlpomcp.planner.reference import replay

    world = _world(scenario, seed)
    params = PlannerParams(rollouts=rollouts, gamma=0.9, ttest_p=0.05, max_depth=depth)
    config = POMCPConfig(belief=belief)
    planner = POMCPPlanner(config)
    # Compile (cached on disk after the first run) on a throwaway episode.
    planner.plan(_belief_episode(world, 20, seed + 7, 10**9), PlannerParams(10, 0.9, 0.05, 3))
    episode = _belief_episode(world, samples, seed, 10**9, refit)
    mode = planner.planning_belief(world, episode.belief)
    times, walls, n_calls, ref_calls, ref_time, diff = [], [], [], 0, 0.0, 0.0
    for i in range(plans + 1):
        belief_before = episode.belief.copy_fixed()
        w0, t0 = time.perf_counter(), time.thread_time()
        decision = planner.plan(episode, params)
        dt, wall = time.thread_time() - t0, time.perf_counter() - w0
        trace = planner.last
        assert trace is not None
        if i > 0:
            times.append(dt)
            walls.append(wall)
            n_calls.append(decision.generator_calls)
            if mode != "exact" or reference_sims <= 0:
                continue
            t0 = time.thread_time()
            ref = replay(trace, belief_before, world, episode.objective, simulations=reference_sims)
            ref_time += time.thread_time() - t0
            ref_calls += int(trace.lengths[: len(ref)].sum())
            diff = max(diff, float(np.max(np.abs(ref - trace.rewards[: len(ref)]))))
        else:
            cold = dt
        episode.execute(decision.moves[:1])
    fast_per_call = float(np.median(np.array(times) / np.array(n_calls)))
    wall_per_call = float(np.median(np.array(walls) / np.array(n_calls)))
    ref_per_call = ref_time / ref_calls if ref_calls else None
    episode_s = trace = modes = None
    if episode_steps > 0:
        policy = PlannerPolicy(POMCPPlanner(config), FixedParameters(NAIVE_PARAMS), REFERENCE_METHOD)
        t0 = time.thread_time()
        trace = run_episode(world, policy, EpisodeConfig(steps=episode_steps), seed)
        episode_s = round(time.thread_time() - t0, 4)
        modes = dict(sorted(policy.planner.beliefs_used.items()))
    return PlannerBench(
        world=world.name,
        belief=mode,
        points_per_move=planner.edge_table(world).k,
        samples=samples,
        rollouts=params.rollouts,
        depth=params.max_depth,
        plans=plans,
        lengthscale=[round(float(v), 4) for v in episode.belief.kernel.scales(world.ndim)],
        episode_modes=modes,
        plan_s_p50=round(float(np.median(times)), 5),
        plan_s_p50_wall=round(float(np.median(walls)), 5),
        plan_s_cold=round(cold, 5),
        gen_calls_per_s=round(1.0 / fast_per_call, 1),
        gen_calls_per_s_wall=round(1.0 / wall_per_call, 1),
        reference_calls=ref_calls,
        reference_calls_per_s=None if ref_per_call is None else round(1.0 / ref_per_call, 1),
        speedup=None if ref_per_call is None else round(ref_per_call / fast_per_call, 1),
        max_abs_reward_diff=diff if ref_calls else None,
        episode_s=episode_s,
        episode_generator_calls=None if trace is None else int(trace.generator_calls),
        episode_belief_n=None if trace is None else int(trace.n_samples),
        peak_rss_mb=round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
    )


def _run(args: argparse.Namespace) -> PlannerBench:
    return run_planner_bench(
        args.scenario,
        args.seed,
        200 if args.samples is None else args.samples,
        args.plans,
        args.reference_sims,
        args.rollouts,
        args.depth,
        args.episode_steps,
        args.belief,
    )


def run_all(args: argparse.Namespace, scenarios: tuple[str, ...] = ALL_SCENARIOS) -> dict[str, Any]:
    """``--scenario all``: one row per scenario (module docstring)."""
    from rlpomcp.planner.pomcp import AUTO_BINNED_POINTS
    from rlpomcp.planner.rows import EdgeTable

    seed_samples = EPISODE_DEFAULTS.seed_samples
    table: dict[str, Any] = {}
    for scenario in scenarios:
        k = EdgeTable.build(_world(scenario, args.seed)).k
        samples = args.samples or seed_samples + ALL_MOVES * k
        row = run_planner_bench(
            scenario, args.seed, samples, args.plans, args.reference_sims, args.rollouts, args.depth,
            args.episode_steps, args.belief,
        ).to_dict()  # fmt: skip
        if row["belief"] != "exact":
            exact = run_planner_bench(
                scenario, args.seed, samples, 2, 3, args.rollouts, args.depth, 0, "exact"
            ).to_dict()
            for key in ("gen_calls_per_s", "plan_s_p50", "max_abs_reward_diff", "speedup"):
                row[f"exact_{key}"] = exact[key]
        if k > AUTO_BINNED_POINTS:
            # The local belief on the same samples with the kernel fit to them (what auto picks on a
            # short fitted lengthscale, as srtm's episodes reach after their first refits).
            local = run_planner_bench(
                scenario, args.seed, samples, args.plans, 0, args.rollouts, args.depth, 0, "local", True
            ).to_dict()
            for key in ("gen_calls_per_s", "plan_s_p50", "plan_s_cold", "lengthscale"):
                row[f"local_{key}"] = local[key]
        row["meets_target"] = row["gen_calls_per_s"] >= TARGET_CALLS_PER_S
        table[scenario] = row
    return {"target_gen_calls_per_s": TARGET_CALLS_PER_S, "moves": ALL_MOVES, "scenarios": table}


def table_scenarios(args: argparse.Namespace) -> tuple[str, ...] | None:
    """The rows of a table run (``--scenario all`` and/or ``--world``), or None for one scenario's run."""
    from benchmarks.approx import bench_scenarios

    if args.world is None and args.scenario != "all":
        bench_scenarios(None, None, args.mask, ())
        return None
    named = {None: None, "all": list(ALL_SCENARIOS)}.get(args.scenario, [args.scenario])
    return tuple(bench_scenarios(named, args.world, args.mask, ()))


def cmd_planner(args: argparse.Namespace) -> int:
    """Run the planner benchmark on one core and print its figures."""
    from threadpoolctl import threadpool_limits

    scenarios = table_scenarios(args)
    args.scenario = args.scenario or "ocean-ctd"
    # One core for both paths: the reference's BLAS would otherwise use every core and skew the speedup.
    with threadpool_limits(1):
        result = _run(args).to_dict() if scenarios is None else run_all(args, scenarios)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    elif scenarios is not None:
        keys = ("belief", "samples", "episode_belief_n", "gen_calls_per_s", "plan_s_p50", "episode_s")
        print(f"{'scenario':<22} " + " ".join(f"{k:>17}" for k in (*keys, "exact_reward_diff")))
        for name, row in result["scenarios"].items():
            diff = row.get("exact_max_abs_reward_diff", row["max_abs_reward_diff"])
            print(f"{name:<22} " + " ".join(f"{row[k]!s:>17}" for k in keys) + f" {diff!s:>17}")
    else:
        for key, value in result.items():
            print(f"{key:<24} {value}")
    return 0
