"""The short evaluation protocol: every trained policy against the baseline on held-out windows.

Each method runs one 50-step episode per (held-out window, objective) of ``evaluation`` with the same
world and seed as the baseline, so the comparison is paired. The table reports the mean cumulative
reward per method and objective and its change against the baseline in percent.
"""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple

import numpy as np

from rlpomcp.experiments.config import EvalConfig


class EvalRow(NamedTuple):
    """One evaluation episode.

    Attributes:
        method: method evaluated (the baseline too).
        seed: training seed of the policy (-1 for the baseline).
        objective: objective of the episode.
        window: held-out window (test-split seed).
        cumulative_reward: environment reward summed over the episode.
        generator_calls: planner generator calls of the episode.
    """

    method: str
    seed: int
    objective: str
    window: int
    cumulative_reward: float
    generator_calls: int


class SummaryRow(NamedTuple):
    """Mean cumulative reward of one method on one objective, and its change against the baseline."""

    method: str
    objective: str
    episodes: int
    mean_reward: float
    baseline_reward: float
    change_pct: float


def run_method(
    name: str, checkpoint: Path | None, seed: int, cfg: EvalConfig, progress: bool = False
) -> list[EvalRow]:
    """Evaluate one method (a trained checkpoint, or a classical method without one) on the held-out
    windows; ``progress`` shows a bar of episodes done on stderr."""
    from tqdm import tqdm

    from rlpomcp.ipp import EpisodeConfig, run_episode
    from rlpomcp.methods import MethodOptions, make_policy
    from rlpomcp.scenarios import make_world

    policy = make_policy(name, MethodOptions(checkpoint=checkpoint))
    rows = []
    episodes = cfg.windows * len(cfg.objectives)
    bar = tqdm(total=episodes, desc=f"eval {name}", unit="episode", disable=not progress)
    for window in range(cfg.windows):
        world = make_world(cfg.scenario, window, "test")
        for objective in cfg.objectives:
            trace = run_episode(
                world, policy, EpisodeConfig(steps=cfg.steps, objective=objective), seed=window
            )
            rows.append(
                EvalRow(name, seed, objective, window, float(trace.cumulative_reward), trace.generator_calls)
            )
            bar.update()
    bar.close()
    return rows


def summarise(rows: list[EvalRow], baseline: str) -> list[SummaryRow]:
    """Mean cumulative reward per (method, objective) against the baseline's on the same episodes."""
    base = {(r.objective, r.window): r.cumulative_reward for r in rows if r.method == baseline}
    groups: dict[tuple[str, str], list[EvalRow]] = defaultdict(list)
    for r in rows:
        groups[(r.method, r.objective)].append(r)
    out = []
    for (method, objective), group in sorted(groups.items(), key=lambda kv: (kv[0][0] != baseline, kv[0])):
        mean = float(np.mean([g.cumulative_reward for g in group]))
        ref = float(
            np.mean(
                [base[(g.objective, g.window)] for g in group if (g.objective, g.window) in base] or [np.nan]
            )
        )
        change = 100.0 * (mean - ref) / abs(ref) if np.isfinite(ref) and ref != 0 else float("nan")
        out.append(SummaryRow(method, objective, len(group), mean, ref, change))
    return out


def format_table(summary: list[SummaryRow], baseline: str) -> str:
    """The results table as aligned text."""
    head = f"{'method':<24}{'objective':<10}{'episodes':>9}{'mean reward':>14}{baseline:>14}{'change %':>10}"
    lines = [head, "-" * len(head)]
    for s in summary:
        lines.append(
            f"{s.method:<24}{s.objective:<10}{s.episodes:>9}{s.mean_reward:>14.4f}{s.baseline_reward:>14.4f}"
            f"{s.change_pct:>10.2f}"
        )
    return "\n".join(lines)


def write_outputs(rows: list[EvalRow], summary: list[SummaryRow], out_dir: Path) -> list[Path]:
    """Write ``eval_episodes.csv``, ``eval_summary.json`` and ``eval_rewards.png``; return their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    episodes = out_dir / "eval_episodes.csv"
    with episodes.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(EvalRow._fields)
        writer.writerows(rows)
    summary_path = out_dir / "eval_summary.json"
    summary_path.write_text(json.dumps([s._asdict() for s in summary], indent=2) + "\n")
    plot = out_dir / "eval_rewards.png"
    _plot(summary, plot)
    return [episodes, summary_path, plot]


def _plot(summary: list[SummaryRow], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objectives = sorted({s.objective for s in summary})
    methods = list(dict.fromkeys(s.method for s in summary))
    fig, axes = plt.subplots(1, len(objectives), figsize=(4 * len(objectives), 3.2), squeeze=False)
    for ax, objective in zip(axes[0], objectives, strict=True):
        vals = {s.method: s.mean_reward for s in summary if s.objective == objective}
        ax.bar(range(len(methods)), [vals.get(m, np.nan) for m in methods])
        ax.set_xticks(range(len(methods)), methods, rotation=30, ha="right", fontsize=7)
        ax.set_title(objective)
        ax.set_ylabel("mean cumulative reward")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
