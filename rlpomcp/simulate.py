"""``rlpomcp scenarios``, ``rlpomcp windows`` and ``rlpomcp simulate``: list the scenario families and a
split's windows, run one episode (on a seed's window, a named ``--dataset`` / ``--window``, or the user's
raster with ``--world PATH --mask RULE``).

Layer 15 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``, ``world``, ``belief``, ``scenarios``, ``ipp``, ``plot``, ``planner``, ``baselines``,
``rl``, ``evaluation``, ``experiments``, ``search``); never a layer above.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rlpomcp import cliflags
from rlpomcp.base import EPISODE_DEFAULTS
from rlpomcp.errors import UsageError
from rlpomcp.ipp import run_episode
from rlpomcp.methods import METHODS, fixed_params
from rlpomcp.planner.params import PARAM_RANGES, PlannerParams
from rlpomcp.records import EpisodeTrace
from rlpomcp.rl.runner import MethodRunner
from rlpomcp.scenarios import SCENARIOS, SPLITS, list_windows, make_world


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``scenarios`` and ``simulate``."""
    p = sub.add_parser("scenarios", help="list the scenario families and their variants")
    cliflags.json_output(p)
    # a switch, not the name of a split as cliflags.split takes it (listed in tests/test_cliflags.py)
    p.add_argument("--split", action="store_true", help="also print each family's train/held-out split")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("windows", help="list a glider scenario's windows of a split (seed k builds the k-th)")
    cliflags.scenario(p, required=True, help="ocean-ctd[:variable] or lake-chlorophyll")
    cliflags.split(p)
    cliflags.json_output(p)
    p.set_defaults(func=cmd_windows)

    p = sub.add_parser("simulate", help="run one IPP episode and print its result")
    cliflags.scenario(p, help="family[:variant], see `rlpomcp scenarios` (bay-camera with --world)")
    cliflags.method(
        p,
        help=f"one of: {', '.join(METHODS.names())} (read from --checkpoint when one is given); "
        "searched-pomcp@SCENARIO or searched-pomcp@FILE.json take another search's parameters",
    )
    cliflags.objective(p)
    cliflags.zscore(p)
    cliflags.steps(p, default=None, default_help=f"{EPISODE_DEFAULTS.steps}, or the checkpoint's")
    cliflags.seed(p, help="seed of the world, the belief and the policy")
    cliflags.split(p)
    cliflags.rollout_budget(
        p, default=None, default_help=f"{EPISODE_DEFAULTS.rollout_budget}, or the checkpoint's"
    )
    cliflags.checkpoint(p, help="trained checkpoint (learned methods)")
    p.add_argument(
        "--params",
        default=None,
        help="fixed planner parameters for naive-pomcp / tuned-pomcp, e.g. "
        "rollouts=200,gamma=0.95,ttest_p=0.05,max_depth=12 (unnamed ones keep the method's defaults)",
    )
    p.add_argument(
        "--params-file",
        type=Path,
        default=None,
        help="searched-pomcp: read its parameters from this searched-parameters file "
        "(written by `rlpomcp search-params`; same as --method searched-pomcp@FILE)",
    )
    cliflags.world_args(p)
    cliflags.json_output(p, help="print the full result as JSON")
    p.add_argument("--plot", type=Path, default=None, help="draw the field, mask and path to this PNG")
    p.set_defaults(func=cmd_simulate)


def world_for(
    scenario: str | None,
    seed: int,
    split: str,
    *,
    dataset: str | None = None,
    window: int | None = None,
    world_path: Path | None = None,
    mask: str | None = None,
) -> object:
    """The world a command runs on: the user's raster, a named glider window, or the seed's window."""
    if world_path is not None:
        if dataset is not None or window is not None:
            raise UsageError("--world is a raster of your own; it does not take --dataset / --window")
        if scenario is not None and not scenario.startswith("bay-camera"):
            raise UsageError(f"--world builds a bay-camera world, not {scenario!r}; drop --scenario")
        if mask is None:
            raise UsageError("--world needs --mask, e.g. --mask 'land:>0' (values above 0 are masked)")
        from rlpomcp.scenarios.user_raster import build_user_raster_world

        return build_user_raster_world(world_path, mask, seed)
    if mask is not None:
        raise UsageError("--mask applies to --world only")
    if scenario is None:
        raise UsageError("give --scenario (see `rlpomcp scenarios`) or --world PATH --mask RULE")
    return make_world(scenario, seed, split, dataset=dataset, window=window)


def cmd_windows(args: argparse.Namespace) -> int:
    """Print the windows of a split, in seed order."""
    refs = list_windows(args.scenario, args.split)
    if args.json:
        from dataclasses import asdict

        print(json.dumps([asdict(r) for r in refs], indent=1))
        return 0
    print(f"{'seed':>5} {'window_id':<44} {'samples':>7} {'range':>22} units")
    for r in refs:
        span = f"{r.value_range[0]:.4g}..{r.value_range[1]:.4g}"
        print(f"{r.seed:>5} {r.window_id:<44} {r.n_samples:>7} {span:>22} {r.units}")
    n = len(refs)
    print(f"{n} distinct {args.split} windows of {args.scenario}; seed k >= {n} wraps to k mod {n}")
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    """Print the scenario families."""
    rows = [
        {"name": n, "variants": list(SCENARIOS.get(n).variants), "description": SCENARIOS.get(n).description}
        for n in SCENARIOS.names()
    ]
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    for row in rows:
        print(f"{row['name']:<18} variants: {', '.join(row['variants'])}")
        print(f"{'':<18} {row['description']}")
    if args.split:
        for name in SCENARIOS.names():
            print()
            print(SCENARIOS.get(name).describe_split())
    return 0


def simulate(
    scenario: str | None,
    method: str | None,
    objective: str = "entropy",
    steps: int | None = None,
    seed: int = 0,
    *,
    split: str = "test",
    zscore: str | None = None,
    rollout_budget: int | None = None,
    checkpoint: Path | None = None,
    params: PlannerParams | None = None,
    params_file: Path | None = None,
    dataset: str | None = None,
    window: int | None = None,
    world_path: Path | None = None,
    mask: str | None = None,
) -> tuple[EpisodeTrace, object]:
    """Build the world and the policy, run one episode; returns the trace and the world.

    The method, its checkpoint and the episode settings are resolved by
    :meth:`~rlpomcp.rl.runner.MethodRunner.resolve` (``None`` settings take the checkpoint's or the
    defaults); a ``test`` world must be held out from the checkpoint's training. ``params_file`` is
    searched-pomcp's parameters file.
    """
    if split not in SPLITS:
        raise UsageError(f"unknown split {split!r}; choose one of: {', '.join(SPLITS)}")
    overrides = {"steps": steps, "zscore": zscore, "rollout_budget": rollout_budget}
    runner = MethodRunner.resolve(method, checkpoint, overrides, params=params, params_file=params_file)
    config = runner.episode_config(objective)
    policy = runner.policy()
    world = world_for(scenario, seed, split, dataset=dataset, window=window, world_path=world_path, mask=mask)
    if split == "test":
        runner.check_world(world)
    return run_episode(world, policy, config, seed), world


def parse_params(text: str | None, method: str) -> PlannerParams | None:
    """``name=value,...`` over the planner's defaults (the method's own defaults stay where unnamed)."""
    if text is None:
        return None
    values = fixed_params(method).as_dict()
    for item in text.split(","):
        name, _, raw = item.partition("=")
        name = name.strip()
        if name not in PARAM_RANGES or not raw:
            known = ", ".join(PARAM_RANGES)
            raise UsageError(f"--params {item!r}: expected name=value with name one of {known}")
        try:
            value = float(raw)
        except ValueError:
            raise UsageError(f"--params {item!r}: {raw!r} is not a number") from None
        values[name] = int(value) if value.is_integer() and name in ("rollouts", "max_depth") else value
    return PlannerParams(**values)


def cmd_simulate(args: argparse.Namespace) -> int:
    """Run one episode and print it."""
    trace, world = simulate(
        args.scenario,
        args.method,
        args.objective,
        args.steps,
        args.seed,
        split=args.split,
        zscore=args.zscore,
        rollout_budget=args.rollout_budget,
        checkpoint=args.checkpoint,
        params=parse_params(args.params, args.method or ""),
        params_file=args.params_file,
        dataset=args.dataset,
        window=args.window,
        world_path=args.world,
        mask=args.mask,
    )
    if args.plot is not None:
        from rlpomcp.plot import plot_episode

        plot_episode(world, trace, args.plot)
    if args.json:
        json.dump(trace.to_dict(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(
            f"{trace.world}  method={trace.method}  objective={trace.objective}  steps={trace.steps}  "
            f"cumulative_reward={trace.cumulative_reward:.4f}  rmse={trace.rmse:.4f}  "
            f"generator_calls={trace.generator_calls}  "
            f"window={world.info.get('window_id', '-')}  "
            f"source={world.info.get('source', world.info.get('source_id', '-'))}"
        )
    return 0
