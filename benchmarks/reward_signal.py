"""What does the paired-control reward buy? The training signal of fixed parameter settings on training
episodes, with the paper's shaped reward and with the paired-control reward.

``python -m benchmarks.reward_signal --windows 20`` plays a few fixed settings of
:data:`rlpomcp.search.oracle.GRID` on the same training episodes (a balanced pool of windows x the three
objectives, one seed) and prints, per reward, ``spread`` (the SD of the episode return per setting),
``corr`` (the correlation of the training return with the paired difference ``100 x (G - C) / scale``) and
``episodes needed`` (the median over pairs of settings of ``4 (var_A + var_B) / (mean_A - mean_B)^2``, the
episodes per setting an unpaired comparison needs to reach two standard errors). ``--cache`` points at a
training run's control cache. What it shows: docs/design/learning.md ("The reward")."""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path

import numpy as np

from rlpomcp import cliflags
from rlpomcp.methods import REFERENCE_METHOD
from rlpomcp.objectives import OBJECTIVE_NAMES


def play_setting(label: str, params: dict | None, scenario: str, key: tuple, steps: int) -> dict:
    """One episode of a fixed setting on a training key: its per-move rewards and generator calls."""
    from rlpomcp.base import EpisodeConfig, MethodOptions, PlannerParams
    from rlpomcp.ipp import run_episode
    from rlpomcp.methods import make_policy
    from rlpomcp.scenarios import make_world

    world, objective, seed = key
    options = MethodOptions(params=PlannerParams(**params)) if params else MethodOptions()
    policy = make_policy(REFERENCE_METHOD, options)
    trace = run_episode(
        make_world(scenario, int(world), "train"),
        policy,
        EpisodeConfig(steps=steps, objective=objective),
        int(seed),
    )
    return {"label": label, "key": list(key), "rewards": trace.rewards, "calls": trace.generator_calls}


def measure(
    settings: dict[str, dict | None],
    scenario: str,
    windows: int,
    steps: int,
    cache: Path | None,
    workers: int,
) -> dict:
    """Play every setting on every key; the three statistics of each reward (module docstring)."""
    from tqdm import tqdm

    from rlpomcp.pool import imap_unordered
    from rlpomcp.rl.control import ControlCache, ControlSpec
    from rlpomcp.rl.envs import EnvConfig
    from rlpomcp.rl.reward import RewardStats, shaped_reward

    env = EnvConfig.from_dict(
        {"scenario": scenario, "steps": steps, "world_pool": windows, "world_sampling": "balanced",
         "seeds_per_world": 1, "reward": {"control": REFERENCE_METHOD}}
    )  # fmt: skip
    keys = env.episode_keys()
    spec = ControlSpec(REFERENCE_METHOD, scenario, "train", steps, 5, 5000, "textbook")
    control = ControlCache(spec, cache)
    control.fill(keys, progress=True)
    scales = control.scales(keys)
    stats = RewardStats.load()
    tasks = [(label, params, scenario, tuple(k), steps) for label, params in settings.items() for k in keys]
    returns: dict[str, dict[str, list[float]]] = {"shaped": {}, "paired": {}, "difference": {}}
    for row in tqdm(
        imap_unordered(play_setting, tasks, workers), total=len(tasks), desc="settings", unit="episode"
    ):
        w, objective, seed = row["key"]
        ctrl = control.get((w, objective, seed))
        diff = 100.0 * (math.fsum(row["rewards"]) - math.fsum(ctrl.rewards)) / scales[objective]
        # the shaped return of a one-move-per-step episode: each move normalised, clipped, +1; calls charged
        shaped = shaped_reward(row["rewards"], row["calls"], stats.get(objective))
        for kind, value in (("shaped", shaped), ("paired", diff), ("difference", diff)):
            returns[kind].setdefault(row["label"], []).append(value)
    out: dict = {"episodes": len(keys), "settings": list(settings), "scales": scales, "rewards": {}}
    for kind in ("shaped", "paired"):
        by = {k: np.asarray(v) for k, v in returns[kind].items()}
        allr = np.concatenate([by[s] for s in settings])
        alld = np.concatenate([np.asarray(returns["difference"][s]) for s in settings])
        needed = []
        for a, b in itertools.combinations(settings, 2):
            gap = by[a].mean() - by[b].mean()
            needed.append(4 * (by[a].var(ddof=1) + by[b].var(ddof=1)) / gap**2 if gap else math.inf)
        out["rewards"][kind] = {
            "mean": {s: round(float(by[s].mean()), 3) for s in settings},
            "spread": {s: round(float(by[s].std(ddof=1)), 3) for s in settings},
            "corr_with_paired_difference": round(float(np.corrcoef(allr, alld)[0, 1]), 3),
            "episodes_needed_median": round(float(np.median(needed)), 1),
            "episodes_needed": [round(float(n), 1) for n in needed],
        }
    return out


def main(argv: list[str] | None = None) -> int:
    """Command line."""
    from rlpomcp.search.oracle import GRID

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    cliflags.scenario(p, default="ocean-ctd")
    cliflags.windows(p, default=20, help="training windows (balanced over deployments)")
    cliflags.steps(p)
    p.add_argument("--settings", default="naive,cheap-myopic,eager-commit,wide-deep",
                   help="naive and labels of rlpomcp.search.oracle.GRID")  # fmt: skip
    p.add_argument(
        "--cache", type=Path, default=None, help="control-episode cache folder (a run's runs/.control-cache)"
    )
    cliflags.workers(p, default=0)
    args = p.parse_args(argv)
    grid = {
        label: dict(zip(("rollouts", "gamma", "ttest_p", "max_depth"), v, strict=True)) for label, *v in GRID
    }
    settings: dict[str, dict | None] = {}
    for label in args.settings.split(","):
        if label != "naive" and label not in grid:
            print(
                f"reward_signal: error: unknown setting {label!r}; known: naive, {', '.join(grid)}",
                file=sys.stderr,
            )
            return 2
        settings[label] = None if label == "naive" else grid[label]
    import os

    result = measure(
        settings, args.scenario, args.windows, args.steps, args.cache, args.workers or os.cpu_count() or 1
    )
    result["objectives"] = list(OBJECTIVE_NAMES)
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
