"""``rlpomcp scenarios`` and ``rlpomcp simulate``: list the scenario families, run one episode."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rlpomcp import argtypes
from rlpomcp.errors import UsageError
from rlpomcp.ipp import EpisodeConfig, run_episode
from rlpomcp.methods import METHODS, MethodOptions, make_policy
from rlpomcp.objectives import OBJECTIVES, ZSCORES
from rlpomcp.planner.params import PARAM_RANGES, PlannerParams
from rlpomcp.records import EpisodeTrace
from rlpomcp.scenarios import SCENARIOS, SPLITS, make_world

#: Bounds of ``simulate`` (stated in its ``--help``).
MAX_STEPS = 10_000
MAX_ROLLOUT_BUDGET = 100_000_000


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``scenarios`` and ``simulate``."""
    p = sub.add_parser("scenarios", help="list the scenario families and their variants")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--split", action="store_true", help="also print each family's train/held-out split")
    p.set_defaults(func=cmd_scenarios)

    p = sub.add_parser("simulate", help="run one IPP episode and print its result")
    p.add_argument("--scenario", required=True, help="family[:variant], see `rlpomcp scenarios`")
    p.add_argument("--method", required=True, help=f"one of: {', '.join(METHODS.names())}")
    p.add_argument("--objective", default="entropy", help=f"one of: {', '.join(OBJECTIVES.names())}")
    p.add_argument("--zscore", default="textbook", help=f"z-score of EI/PI: {' or '.join(ZSCORES)}")
    p.add_argument(
        "--steps",
        type=argtypes.bounded_int(1, MAX_STEPS),
        default=50,
        help=f"move budget, 1 to {MAX_STEPS:,} (default 50)",
    )
    p.add_argument(
        "--seed",
        type=argtypes.seed,
        default=0,
        help=f"seed of the world, the belief and the policy, 0 to {argtypes.MAX_SEED:,} (default 0)",
    )
    p.add_argument("--split", default="test", help="train or test (held-out) windows (default test)")
    p.add_argument(
        "--rollout-budget",
        type=argtypes.bounded_int(0, MAX_ROLLOUT_BUDGET),
        default=5000,
        help=f"planner rollouts for the whole episode, 0 to {MAX_ROLLOUT_BUDGET:,} (default 5000)",
    )
    p.add_argument("--checkpoint", type=Path, default=None, help="trained checkpoint (learned methods)")
    p.add_argument(
        "--params",
        default=None,
        help="fixed planner parameters for naive-pomcp / tuned-pomcp, e.g. "
        "rollouts=200,gamma=0.95,ttest_p=0.05,max_depth=12 (unnamed ones keep the method's defaults)",
    )
    p.add_argument("--json", action="store_true", help="print the full result as JSON")
    p.add_argument("--plot", type=Path, default=None, help="draw the field, mask and path to this PNG")
    p.set_defaults(func=cmd_simulate)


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
    scenario: str,
    method: str,
    objective: str = "entropy",
    steps: int = 50,
    seed: int = 0,
    *,
    split: str = "test",
    zscore: str = "textbook",
    rollout_budget: int = 5000,
    checkpoint: Path | None = None,
    params: PlannerParams | None = None,
) -> tuple[EpisodeTrace, object]:
    """Build the world and the policy, run one episode; returns the trace and the world."""
    if split not in SPLITS:
        raise UsageError(f"unknown split {split!r}; choose one of: {', '.join(SPLITS)}")
    if checkpoint is not None and not Path(checkpoint).exists():
        raise UsageError(f"checkpoint {checkpoint} does not exist")
    config = EpisodeConfig(steps=steps, objective=objective, zscore=zscore, rollout_budget=rollout_budget)
    policy = make_policy(method, MethodOptions(checkpoint=checkpoint, params=params))
    world = make_world(scenario, seed, split)
    return run_episode(world, policy, config, seed), world


def parse_params(text: str | None, method: str) -> PlannerParams | None:
    """``name=value,...`` over the planner's defaults (the method's own defaults stay where unnamed)."""
    if text is None:
        return None
    from rlpomcp.planner.methods import NAIVE_PARAMS, TUNED_PARAMS

    if method not in ("naive-pomcp", "tuned-pomcp"):
        raise UsageError(f"--params applies to naive-pomcp and tuned-pomcp, not {method!r}")
    values = (TUNED_PARAMS if method == "tuned-pomcp" else NAIVE_PARAMS).as_dict()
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
        params=parse_params(args.params, args.method),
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
            f"generator_calls={trace.generator_calls}"
        )
    return 0
