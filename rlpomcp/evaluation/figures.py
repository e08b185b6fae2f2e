"""The evaluation's figures (PNG, matplotlib's object API on the Agg canvas; no pyplot state).

``rewards_<env>.png`` (the paper's Fig. 2-4: per objective, each method's mean cumulative reward with its
95 % CI), ``parameters.png`` (Fig. 5: the four planner parameters over the episode for every learned
RL-POMCP method, median and inter-quartile band) and ``parameters_<method>.png`` (one method on the
parameters' full ranges), ``curves_<env>.png`` (Fig. 6: mean cumulative reward and map RMSE against the
move index) and ``paths_<env>.png`` (each method's path on the example episode over the true field, beside
the final posterior mean and standard deviation). The PNGs are palette-quantised at 80 dpi so that a
report ships with its figures. Entry point: :func:`all_figures`."""

from __future__ import annotations

import re
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from rlpomcp.base import PARAM_RANGES
from rlpomcp.evaluation.stats import MethodSummary
from rlpomcp.records import EvalEpisode

if TYPE_CHECKING:
    from rlpomcp.evaluation.protocol import EpisodeKey
    from rlpomcp.world.base import World

PARAMETERS = ("rollouts", "gamma", "ttest_p", "max_depth")
_PARAM_LABELS = {
    "rollouts": "rollouts per plan",
    "gamma": "discount gamma",
    "ttest_p": "t-test threshold p",
    "max_depth": "max depth (moves)",
}


def _slug(env: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", env.lower()).strip("-")


#: Resolution of the figures.
DPI = 80


def _save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as a palette PNG (a few times smaller than full colour, the same to the eye)."""
    from io import BytesIO

    from PIL import Image

    FigureCanvasAgg(fig)
    buffer = BytesIO()
    fig.savefig(buffer, dpi=DPI, format="png")
    buffer.seek(0)
    with Image.open(buffer) as image:
        small = image.convert("RGB").quantize(256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
        small.save(path, optimize=True)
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
    """Mean cumulative reward against the move index, per objective, for one environment; below it the
    mean map RMSE against the move (rows that recorded it)."""
    cells = [r for r in rows if r.env == env]
    objectives = list(dict.fromkeys(r.objective for r in cells))
    with_rmse = any(r.rmse_curve for r in cells)
    nrows = 2 if with_rmse else 1
    fig = Figure(figsize=(3.8 * len(objectives), 3.1 * nrows), layout="constrained")
    grid = fig.subplots(nrows, len(objectives), squeeze=False)
    for j, objective in enumerate(objectives):
        ax = grid[0, j]
        for method in _order({r.method for r in cells}, methods):
            mine = [r for r in cells if r.objective == objective and r.method == method]
            curves = [np.cumsum(r.rewards) for r in mine]
            if not curves:
                continue
            n = min(len(c) for c in curves)
            mean = np.mean([c[:n] for c in curves], axis=0)
            ax.plot(np.arange(1, n + 1), mean, label=method, lw=1.4)
            if with_rmse:
                _rmse_curve(grid[1, j], [r for r in mine if r.rmse_curve], method)
        ax.set_title(objective, fontsize=9)
        ax.set_xlabel("move")
        ax.set_ylabel("cumulative reward")
        if with_rmse:
            grid[1, j].set_xlabel("move")
            grid[1, j].set_ylabel("map RMSE (field units)")
    grid[0, -1].legend(fontsize=7, loc="best")
    title = "mean cumulative reward" + (" and map RMSE" if with_rmse else "") + " over the episode"
    fig.suptitle(f"{env}: {title}", fontsize=10)
    return _save(fig, out / f"curves_{_slug(env)}.png")


def _rmse_curve(ax, rows: Sequence[EvalEpisode], method: str) -> None:  # noqa: ANN001 - matplotlib Axes
    """The mean map RMSE of ``rows`` at each move index they share."""
    if not rows:
        return
    by_move: dict[int, list[float]] = defaultdict(list)
    for r in rows:
        for move, value in zip(r.rmse_moves, r.rmse_curve, strict=True):
            by_move[int(move)].append(float(value))
    moves = sorted(m for m, v in by_move.items() if len(v) == len(rows))
    ax.plot(moves, [np.mean(by_move[m]) for m in moves], label=method, lw=1.4)


def parameters_in_force(row: EvalEpisode, name: str) -> np.ndarray:
    """The value of planner parameter ``name`` in force at each move of ``row``: the one the last plan
    made at or before that move chose (NaN before the first plan). A plan whose t-test commits several
    moves keeps its parameters for all of them, so every episode has a value at every move.

    Shapes: returns ``(row.steps,)``.
    """
    values = np.asarray(getattr(row, name), dtype=np.float64)
    made = np.asarray(row.plan_steps, dtype=np.int64)
    plan = np.searchsorted(made, np.arange(row.steps), side="right") - 1
    out = np.full(row.steps, np.nan)
    out[plan >= 0] = values[plan[plan >= 0]]
    return out


def parameter_bands(rows: Sequence[EvalEpisode], name: str) -> tuple[np.ndarray, np.ndarray]:
    """The 25th, 50th and 75th percentiles over ``rows`` of parameter ``name`` in force at each move (the
    episodes that reached it and had planned by then).

    Shapes: returns moves ``(n,)`` and percentiles ``(n, 3)``; ``n`` the moves some episode has a value at.
    """
    if not rows:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    longest = max(r.steps for r in rows)
    grid = np.full((len(rows), longest), np.nan)
    for i, r in enumerate(rows):
        grid[i, : r.steps] = parameters_in_force(r, name)
    moves = np.flatnonzero(np.any(np.isfinite(grid), axis=0))
    q = np.nanpercentile(grid[:, moves], [25, 50, 75], axis=0).T if len(moves) else np.zeros((0, 3))
    return moves, q


def _band(ax, rows: Sequence[EvalEpisode], name: str, label: str) -> None:  # noqa: ANN001 - matplotlib Axes
    moves, q = parameter_bands(rows, name)
    if not len(moves):
        return
    ax.plot(moves, q[:, 1], label=label, lw=1.4)
    ax.fill_between(moves, q[:, 0], q[:, 2], alpha=0.25)


def _parameter_grid(
    chosen: Sequence[EvalEpisode], methods: Sequence[str], title: str, full_range: bool
) -> Figure:
    """Objectives (rows) x parameters (columns): each method's median and inter-quartile band per move."""
    objectives = list(dict.fromkeys(r.objective for r in chosen))
    fig = Figure(figsize=(3.4 * len(PARAMETERS), 2.8 * len(objectives)), layout="constrained")
    grid = np.atleast_2d(fig.subplots(len(objectives), len(PARAMETERS), squeeze=False))
    for i, objective in enumerate(objectives):
        for j, name in enumerate(PARAMETERS):
            ax = grid[i, j]
            for method in methods:
                mine = [r for r in chosen if r.method == method and r.objective == objective]
                _band(ax, mine, name, method)
            ax.set_title(f"{objective}: {_PARAM_LABELS[name]}", fontsize=8)
            ax.set_xlabel("move")
            if name in ("rollouts", "ttest_p"):
                ax.set_yscale("log")
            if full_range:
                low, high = PARAM_RANGES[name]
                pad = 0.05 * (high - low) if name not in ("rollouts", "ttest_p") else 0.0
                ax.set_ylim(low - pad, high + pad)
    grid[0, -1].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig


def parameter_traces(rows: Sequence[EvalEpisode], learned: Sequence[str], out: Path) -> Path | None:
    """Each planner parameter over the episode for every learned method together (median and
    inter-quartile band over episodes at each move), per objective.

    None when no learned parameter-selection method was evaluated.
    """
    chosen = [r for r in rows if r.method in set(learned) and r.plan_steps]
    if not chosen:
        return None
    methods = [m for m in learned if any(r.method == m for r in chosen)]
    title = "planner parameters in force at each move (median, inter-quartile band over episodes)"
    return _save(_parameter_grid(chosen, methods, title, full_range=False), out / "parameters.png")


def method_parameter_traces(rows: Sequence[EvalEpisode], method: str, out: Path) -> Path | None:
    """:func:`parameter_traces` for ``method`` alone, each parameter on its full range
    (:data:`~rlpomcp.base.PARAM_RANGES`): ``parameters_<method>.png``. None when it chose no parameters."""
    chosen = [r for r in rows if r.method == method and r.plan_steps]
    if not chosen:
        return None
    episodes = len({(r.env, r.world_index, r.seed) for r in chosen})
    title = (
        f"{method}: planner parameters in force at each move (median, inter-quartile band over "
        f"{episodes} held-out (world, seed) pairs per objective)"
    )
    fig = _parameter_grid(chosen, [method], title, full_range=True)
    return _save(fig, out / f"parameters_{_slug(method)}.png")


def example_paths(
    rows: Sequence[EvalEpisode],
    env: str,
    methods: Sequence[str],
    out: Path,
    world: World,
    example: EpisodeKey,
    eval_dir: Path | None = None,
) -> Path | None:
    """Each method's path on ``world`` in its example episode ``example``: over the true field, and beside
    it the final GP posterior mean and standard deviation (when evaluation folder ``eval_dir`` kept them:
    :func:`~rlpomcp.evaluation.run.map_file`)."""
    from rlpomcp.evaluation.run import map_file
    from rlpomcp.plot import colour_norm, draw_plan_view, draw_pose_map

    picks = {
        r.method: r
        for r in rows
        if r.env == env
        and (r.world_index, r.objective, r.seed) == (example.world, example.objective, example.seed)
    }
    names = _order(list(picks), methods)
    if not names:
        return None
    maps = {}
    for name in names:
        path = map_file(eval_dir, env, name) if eval_dir is not None else None
        if path is not None and path.is_file():
            with np.load(path) as data:
                maps[name] = (data["mean"], data["std"])
    cols = 3 if maps else 1
    extent = np.asarray(world.lattice.shape[:2]) * world.lattice.spacing[:2]
    aspect = float(extent[0] / max(extent[1], 1e-9))
    width = 13.0 if cols == 3 else 9.0
    panel_h = max(1.2, width / cols / aspect + 0.7) if aspect > 1.0 else 3.2
    fig = Figure(figsize=(width, panel_h * len(names) + 0.6), layout="constrained")
    axes = fig.subplots(len(names), cols, squeeze=False)
    norm = colour_norm(world)
    std_top = max((float(np.max(v[1])) for v in maps.values()), default=1.0) or 1.0
    truth = std_image = None
    for row_axes, name in zip(axes, names, strict=True):
        r = picks[name]
        truth = draw_plan_view(row_axes[0], world, r.start_pose, r.poses)
        row_axes[0].set_title(f"{name}: path on the truth, reward {r.cumulative_reward:.3g}", fontsize=8)
        if cols == 1:
            continue
        if name not in maps:
            for ax in row_axes[1:]:
                ax.set_axis_off()
            continue
        mean, std = maps[name]
        draw_pose_map(row_axes[1], world, mean, r.start_pose, r.poses, norm=norm)
        rmse = "n/a" if r.rmse is None else f"{r.rmse:.3f}"
        row_axes[1].set_title(f"{name}: final GP mean (RMSE {rmse})", fontsize=8)
        std_image = draw_pose_map(
            row_axes[2], world, std, r.start_pose, r.poses, cmap="magma", norm=Normalize(0.0, std_top)
        )
        row_axes[2].set_title(f"{name}: final GP standard deviation", fontsize=8)
    if truth is not None:
        shared = list(axes[:, : min(cols, 2)].ravel())
        fig.colorbar(truth, ax=shared, label="field / GP mean ([0, 1])", shrink=0.6)
    if std_image is not None:
        fig.colorbar(std_image, ax=list(axes[:, 2]), label="GP standard deviation", shrink=0.6)
    first = picks[names[0]]
    fig.suptitle(f"{first.world} ({example.objective}, seed {example.seed})", fontsize=9)
    return _save(fig, out / f"paths_{_slug(env)}.png")


def all_figures(
    rows: Sequence[EvalEpisode],
    summary: Sequence[MethodSummary],
    methods: Sequence[str],
    learned: Sequence[str],
    out: Path,
    worlds: Mapping[str, Callable[[int], World]] | None = None,
    progress: bool = False,
) -> list[Path]:
    """Every figure of the report, with a progress bar when ``progress``; returns their paths.

    ``worlds`` builds an environment's world from its index (the example-path figure needs it; without
    it, or for an environment it lacks, that figure is left out).
    """
    from tqdm import tqdm

    from rlpomcp.evaluation.protocol import EpisodeKey
    from rlpomcp.evaluation.run import example_keys

    out.mkdir(parents=True, exist_ok=True)
    keys = list(dict.fromkeys(EpisodeKey(r.env, r.world_index, r.objective, r.seed) for r in rows))
    examples = example_keys(keys) if keys else {}
    jobs: list[tuple[str, Callable[[], Path | None]]] = []
    for env in dict.fromkeys(r.env for r in rows):
        jobs.append((f"rewards_{_slug(env)}", lambda env=env: reward_bars(summary, env, methods, out)))
        jobs.append((f"curves_{_slug(env)}", lambda env=env: reward_curves(rows, env, methods, out)))
        if worlds is not None and env in worlds:
            key = examples[env]

            def paths(env: str = env, key: EpisodeKey = key) -> Path | None:
                world = worlds[env](key.world)
                return example_paths(rows, env, methods, out, world, key, out)

            jobs.append((f"paths_{_slug(env)}", paths))
    jobs.append(("parameters", lambda: parameter_traces(rows, learned, out)))
    for method in learned:
        if any(r.method == method and r.plan_steps for r in rows):
            name = f"parameters_{_slug(method)}"
            jobs.append((name, lambda method=method: method_parameter_traces(rows, method, out)))
    paths_out: list[Path] = []
    bar = tqdm(jobs, desc="figures", unit="figure", disable=not progress)
    for name, draw in bar:
        bar.set_postfix_str(name)
        if (p := draw()) is not None:
            paths_out.append(p)
    bar.close()
    return paths_out
