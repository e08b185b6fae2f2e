"""``rlpomcp search-params``: search the four planner parameters with Ray Tune on training episodes.

Example (the search behind the shipped ``searched-pomcp`` parameters is in ``assets/params/README.md``)::

    rlpomcp search-params --scenario ocean-ctd --objective ei --budget 40

writes ``searched_params/ocean-ctd.ei.json`` (``--out``), logs to MLflow (``mlruns/mlflow.db`` under
``--root``, or ``MLFLOW_TRACKING_URI``: experiment ``rlpomcp/search-params``) and prints one line per trial.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from rlpomcp import cliflags
from rlpomcp.errors import UsageError


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``search-params``."""
    p = sub.add_parser(
        "search-params",
        help="search fixed planner parameters with Ray Tune (the searched-pomcp baseline)",
        description="Ray Tune search over rollouts, gamma, t-test p and max depth on a fixed, paired set "
        "of training episodes; the best parameters go to <out>/<scenario>.<objective>.json.",
    )
    cliflags.scenario(p, required=True)
    cliflags.objective(p, required=True, pooled=True)
    p.add_argument("--budget", type=int, default=40, help="trials (default 40)")
    p.add_argument("--algo", default="optuna", help="optuna (TPE, default), hyperopt or grid")
    cliflags.windows(p, default=4, help="training windows (world seeds 0..K-1, default 4)")
    cliflags.seeds(p, default=2, help="episode seeds per window (0..M-1)")
    cliflags.steps(p)
    cliflags.rollout_budget(p)
    cliflags.split(p, default="train", help="split the episodes come from (default train)")
    cliflags.seed(p, help="seed of the search algorithm")
    cliflags.out(p, default=Path("searched_params"), help="directory of the params file")
    cliflags.quiet(p, help="no per-trial lines")
    p.set_defaults(func=cmd_search_params)


def cmd_search_params(args: argparse.Namespace) -> int:
    """Run the search and print the best parameters and the file."""
    from rlpomcp.search.episodes import EpisodeSet
    from rlpomcp.search.tune_search import SearchSpec, run_search

    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {args.out} is a file; give a directory for the parameters file")
    episodes = EpisodeSet.build(
        args.scenario,
        args.objective,
        args.windows,
        args.seeds,
        split=args.split,
        steps=args.steps,
        rollout_budget=args.rollout_budget,
    )
    spec = SearchSpec(episodes, args.algo, args.budget, args.seed)
    result = run_search(spec, args.out, args.root, progress=not args.quiet)
    print(json.dumps(result.params.as_dict()))
    print(
        f"best score {result.score:.6g} (gain over greedy {result.record['best_gain_vs_greedy']:+.3f}) "
        f"over {result.record['trials']} trials in {result.record['wall_s']:.0f}s; wrote {result.path}; "
        f"MLflow run {result.parent_run_id} at {result.tracking_uri}"
    )
    return 0
