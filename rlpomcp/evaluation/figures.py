"""The evaluation's figures (PNG, matplotlib's object API on the Agg canvas; no pyplot state).

* ``rewards_<env>.png`` (the paper's Fig. 2-4): per objective, each method's mean cumulative reward (a
  point) with its 95 % CI as error bars;
* ``parameters.png`` (Fig. 5): each of the four planner parameters over the episode for each learned
  method (median and inter-quartile band over episodes), per objective;
* ``curves_<env>.png`` (Fig. 6): mean cumulative reward against the move index, per objective;
* ``paths_<env>.png``: each method's path on the first held-out world of the environment.
"""

from __future__ import annotations

import re
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rlpomcp.evaluation.stats import MethodSummary
from rlpomcp.records import EvalEpisode

PARAMETERS = ("rollouts", "gamma", "ttest_p", "max_depth")
_PARAM_LABELS = {
    "rollouts": "rollouts per plan",
    "gamma": "discount gamma",
    "ttest_p": "t-test threshold p",
    "max_depth": "max depth (moves)",
}


def _slug(env: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", env.lower()).strip("-")


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path


def _order(methods: Sequence[str], all_methods: Sequence[str]) -> list[str]:
    return [m for m in all_methods if m in set(methods)]


def _per_objective(cells: Sequence, width: float, height: float) -> tuple[Figure, list]:
    """A figure with one panel per objective of ``cells`` (in order); returns it and (axes, objective)."""
    objectives = list(dict.fromkeys(c.objective for c in cells))
    fig = Figure(figsize=(width * len(objectives), height), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(objectives)))
    return fig, list(zip(axes, objectives, strict=True))


def reward_bars(summary: Sequence[MethodSummary], env: str, methods: Sequence[str], out: Path) -> Path:
    """Methods x objectives: mean cumulative reward (points) with 95 % CI error bars, one environment."""
    cells = [s for s in summary if s.env == env]
    fig, panels = _per_objective(cells, 3.6, 3.8)
    for ax, objective in panels:
        by = {s.method: s for s in cells if s.objective == objective}
        names = _order(list(by), methods)
        means = np.array([by[m].reward.value for m in names])
        low = np.array([by[m].reward.low for m in names])
        high = np.array([by[m].reward.high for m in names])
        err = np.vstack([np.nan_to_num(means - low), np.nan_to_num(high - means)])
        ax.errorbar(range(len(names)), means, yerr=err, fmt="o", capsize=4, color="tab:blue", ms=6)
        ax.set_xticks(range(len(names)), names, rotation=35, ha="right", fontsize=8)
        ax.set_xlim(-0.5, len(names) - 0.5)
        ax.grid(axis="y", alpha=0.3)
        ax.set_title(f"{objective} (n = {by[names[0]].episodes} episodes)", fontsize=9)
        ax.set_ylabel("cumulative reward (objective units)")
    fig.suptitle(f"{env}: mean cumulative reward, 95 % CI", fontsize=10)
    return _save(fig, out / f"rewards_{_slug(env)}.png")


def reward_curves(rows: Sequence[EvalEpisode], env: str, methods: Sequence[str], out: Path) -> Path:
    """Mean cumulative reward against the move index, per objective, for one environment."""
    cells = [r for r in rows if r.env == env]
    fig, panels = _per_objective(cells, 3.8, 3.4)
    for ax, objective in panels:
        for method in _order({r.method for r in cells}, methods):
            curves = [np.cumsum(r.rewards) for r in cells if r.objective == objective and r.method == method]
            n = min(len(c) for c in curves)
            mean = np.mean([c[:n] for c in curves], axis=0)
            ax.plot(np.arange(1, n + 1), mean, label=method, lw=1.4)
        ax.set_title(objective, fontsize=9)
        ax.set_xlabel("move")
        ax.set_ylabel("cumulative reward")
    panels[-1][0].legend(fontsize=7, loc="best")
    fig.suptitle(f"{env}: mean cumulative reward over the episode", fontsize=10)
    return _save(fig, out / f"curves_{_slug(env)}.png")


def parameter_traces(rows: Sequence[EvalEpisode], learned: Sequence[str], out: Path) -> Path | None:
    """Each planner parameter over the episode for each learned method (median, IQR band), per objective.

    None when no learned parameter-selection method was evaluated.
    """
    chosen = [r for r in rows if r.method in set(learned) and r.plan_steps]
    if not chosen:
        return None
    objectives = list(dict.fromkeys(r.objective for r in chosen))
    fig = Figure(figsize=(3.4 * len(PARAMETERS), 2.8 * len(objectives)), layout="constrained")
    grid = np.atleast_2d(fig.subplots(len(objectives), len(PARAMETERS), squeeze=False))
    for i, objective in enumerate(objectives):
        for j, name in enumerate(PARAMETERS):
            ax = grid[i, j]
            for method in learned:
                by_step: dict[int, list[float]] = defaultdict(list)
                for r in chosen:
                    if r.method == method and r.objective == objective:
                        for step, value in zip(r.plan_steps, getattr(r, name), strict=True):
                            by_step[int(step)].append(float(value))
                if not by_step:
                    continue
                steps = np.array(sorted(by_step))
                q = np.array([np.percentile(by_step[s], [25, 50, 75]) for s in steps])
                ax.plot(steps, q[:, 1], label=method, lw=1.4)
                ax.fill_between(steps, q[:, 0], q[:, 2], alpha=0.25)
            ax.set_title(f"{objective}: {_PARAM_LABELS[name]}", fontsize=8)
            ax.set_xlabel("move at which the plan was made")
            if name in ("rollouts", "ttest_p"):
                ax.set_yscale("log")
    grid[0, -1].legend(fontsize=7)
    fig.suptitle("planner parameters chosen over the episode (median, inter-quartile band)", fontsize=10)
    return _save(fig, out / "parameters.png")


def example_paths(rows: Sequence[EvalEpisode], env: str, methods: Sequence[str], out: Path) -> Path | None:
    """Each method's path on the environment's first world (first objective and seed run there)."""
    from rlpomcp.evaluation.run import _world
    from rlpomcp.plot import draw_plan_view

    cells = [r for r in rows if r.env == env]
    if not cells:
        return None
    first = min(cells, key=lambda r: (r.world_index, r.seed))
    objective = "ei" if any(r.objective == "ei" for r in cells) else first.objective
    picks = {
        r.method: r
        for r in cells
        if r.world_index == first.world_index and r.seed == first.seed and r.objective == objective
    }
    names = _order(list(picks), methods)
    world = _world(env, first.world_index)
    extent = np.asarray(world.lattice.shape[:2]) * world.lattice.spacing[:2]
    aspect = float(extent[0] / max(extent[1], 1e-9))
    if aspect > 2.5:  # a long glider window: one wide panel per row
        cols, nrows = 1, len(names)
        fig = Figure(figsize=(10.0, nrows * max(1.6, 9.0 / aspect + 1.0)), layout="constrained")
    else:
        cols = min(4, len(names))
        nrows = int(np.ceil(len(names) / cols))
        fig = Figure(figsize=(4.2 * cols, 3.8 * nrows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(nrows, cols, squeeze=False)).ravel()
    image = None
    for ax, name in zip(axes, names, strict=False):
        r = picks[name]
        image = draw_plan_view(ax, world, r.start_pose, r.poses)
        ax.set_title(f"{name}: reward {r.cumulative_reward:.3g}", fontsize=8)
    for ax in axes[len(names) :]:
        ax.set_axis_off()
    if image is not None:
        fig.colorbar(image, ax=list(axes[: len(names)]), label="field (rescaled to [0, 1])", shrink=0.7)
    fig.suptitle(f"{first.world} ({objective}, seed {first.seed})", fontsize=9)
    return _save(fig, out / f"paths_{_slug(env)}.png")


def all_figures(
    rows: Sequence[EvalEpisode],
    summary: Sequence[MethodSummary],
    methods: Sequence[str],
    learned: Sequence[str],
    out: Path,
) -> list[Path]:
    """Every figure of the report; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for env in dict.fromkeys(r.env for r in rows):
        paths.append(reward_bars(summary, env, methods, out))
        paths.append(reward_curves(rows, env, methods, out))
        if (p := example_paths(rows, env, methods, out)) is not None:
            paths.append(p)
    if (p := parameter_traces(rows, learned, out)) is not None:
        paths.append(p)
    return paths
