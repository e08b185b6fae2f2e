"""Paired comparison of methods on the same episodes, with a 95 % t confidence interval of the difference.

``python -m benchmarks.compare --scenario ocean-ctd --seeds 20`` runs every method on episodes
``0..seeds-1`` of the held-out split (world and episode seed as ``rlpomcp simulate --seed``) for each
objective, one Ray task per (method, objective), and prints, per objective and method, the mean
cumulative reward and the mean paired difference to the reference method (the first one) with its 95 %
t interval (:func:`rlpomcp.evaluation.stats.t_interval`) and how many episodes it won. Each (method,
objective) is logged as it finishes. This is the diagnosis behind the shipped parameters
(``assets/params/PROVENANCE.md``); ``rlpomcp evaluate`` is the project's full protocol.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from rlpomcp import cliflags
from rlpomcp.evaluation.stats import Interval, t_interval
from rlpomcp.ipp import EpisodeConfig, run_episode
from rlpomcp.methods import METHODS, make_policy
from rlpomcp.objectives import OBJECTIVES
from rlpomcp.scenarios import make_world

logger = logging.getLogger(__name__)


class PairedRow(NamedTuple):
    """One method against the reference on one objective.

    Attributes:
        objective: objective name.
        method: method name.
        reference: the reference method.
        n: paired episodes.
        mean: mean cumulative reward of ``method``.
        diff: mean of ``method - reference`` per episode.
        ci_low: lower end of the 95 % CI of ``diff``.
        ci_high: upper end.
        wins: episodes where ``method`` scored above the reference.
    """

    objective: str
    method: str
    reference: str
    n: int
    mean: float
    diff: float
    ci_low: float
    ci_high: float
    wins: int


def run_rewards(
    scenario: str, method: str, objective: str, seeds: Sequence[int], split: str, steps: int
) -> list[float]:
    """Cumulative reward of ``method`` on each seed's episode (world and episode seed the same)."""
    config = EpisodeConfig(steps=steps, objective=objective)
    out = []
    for seed in seeds:
        trace = run_episode(make_world(scenario, seed, split), make_policy(method), config, seed)
        out.append(float(trace.cumulative_reward))
    return out


def paired_rows(rewards: dict[str, dict[str, list[float]]], reference: str) -> list[PairedRow]:
    """``rewards[objective][method]`` (paired lists) to one row per (objective, method)."""
    rows = []
    for objective, by_method in rewards.items():
        ref = np.asarray(by_method[reference])
        for method, values in by_method.items():
            r = np.asarray(values)
            d = r - ref
            same = method == reference or np.allclose(d, 0.0)
            ci = Interval(float(d.mean()), float(d.mean()), float(d.mean())) if same else t_interval(d)
            rows.append(
                PairedRow(
                    objective,
                    method,
                    reference,
                    len(r),
                    float(r.mean()),
                    ci.value,
                    ci.low,
                    ci.high,
                    int((d > 0).sum()),
                )
            )
    return rows


def format_rows(rows: list[PairedRow]) -> str:
    """The rows as a fixed-width table."""
    ref = "diff vs " + rows[0].reference
    head = f"{'objective':<9} {'method':<16} {'n':>3} {'mean':>12} {ref:>16} {'95% CI':>26} {'wins':>5}"
    lines = [head]
    for r in rows:
        lines.append(
            f"{r.objective:<9} {r.method:<16} {r.n:>3} {r.mean:>12.5g} {r.diff:>+16.5g} "
            f"[{r.ci_low:>+11.4g}, {r.ci_high:>+11.4g}] {r.wins:>5}"
        )
    return "\n".join(lines)


def compare(
    scenario: str,
    methods: Sequence[str],
    objectives: Sequence[str],
    seeds: Sequence[int],
    split: str,
    steps: int,
) -> dict[str, dict[str, list[float]]]:
    """Run every (method, objective) as a Ray task; returns ``rewards[objective][method]``."""
    import ray

    from rlpomcp.experiments.session import init_ray

    for m in methods:
        METHODS.get(m)
    for o in objectives:
        OBJECTIVES.get(o)
    started = init_ray()
    try:
        task = ray.remote(num_cpus=1)(run_rewards)
        jobs = {
            (o, m): task.remote(scenario, m, o, list(seeds), split, steps)
            for o in objectives
            for m in methods
        }
        done: dict[tuple[str, str], list[float]] = {}
        pending = {ref: key for key, ref in jobs.items()}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            key = pending.pop(ready[0])
            done[key] = ray.get(ready[0])
            logger.info("%s %s: %s", key[0], key[1], done[key])
        return {o: {m: done[(o, m)] for m in methods} for o in objectives}
    finally:
        if started:
            ray.shutdown()


def main(argv: Sequence[str] | None = None) -> int:
    """Command line (see the module docstring)."""
    p = argparse.ArgumentParser(prog="python -m benchmarks.compare")
    cliflags.scenario(p, required=True)
    cliflags.methods(
        p,
        default="greedy,naive-pomcp,tuned-pomcp,searched-pomcp,random",
        help="methods, the first the reference",
    )
    cliflags.objectives(p, default="entropy,ei,pi")
    cliflags.seeds(p, default=20, help="episodes 0..N-1")
    p.add_argument("--first-seed", type=int, default=0)
    cliflags.split(p)
    cliflags.steps(p)
    p.add_argument("--json", default=None, help="also write the per-episode rewards here")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    methods = args.methods.split(",")
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    rewards = compare(args.scenario, methods, args.objectives.split(","), seeds, args.split, args.steps)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(
                {"scenario": args.scenario, "split": args.split, "seeds": seeds, "rewards": rewards}, fh
            )
    print(f"{args.scenario} split={args.split} seeds={seeds[0]}..{seeds[-1]} steps={args.steps}")
    print(format_rows(paired_rows(rewards, methods[0])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
