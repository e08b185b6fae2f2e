"""Draw one episode: the ground-truth field, the mask, the start and the robot's path.

Uses matplotlib's object API with the Agg canvas, so it never touches pyplot or the global backend.

2-D worlds get one plan view. 3-D worlds get a plan view (the horizontal slice at the path's median
depth, with the path projected onto it) and a depth section (the vertical slice at the path's median
``y``, with the path projected onto it). Masked poses are hatched grey; the start is a white circle,
the end a white square, and arrows follow the path in order.

Layer 9 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``, ``world``, ``belief``, ``scenarios``); never a layer above.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import QuadMesh
from matplotlib.colors import ListedColormap, Normalize, PowerNorm
from matplotlib.figure import Figure

from rlpomcp.records import EpisodeTrace
from rlpomcp.world.base import World

#: Field samples per axis of a drawn slice.
RESOLUTION = 160
#: Below this median value a field is drawn on a square-root colour scale so its faint parts show
#: (a spot light's peak or one deep trench would otherwise leave the rest of the map black).
SKEWED_MEDIAN = 0.15
_MASK_CMAP = ListedColormap([(0.55, 0.55, 0.55, 0.85), (0, 0, 0, 0)])


def _axis_range(world: World, axis: int) -> np.ndarray:
    """Metric coordinates spanning the lattice's cells along one axis. Shape ``(RESOLUTION,)``."""
    edges = _edges(world, axis)
    return np.linspace(edges[0], edges[-1], RESOLUTION)


def _edges(world: World, axis: int) -> np.ndarray:
    """Cell edges of the lattice poses along one axis (poses at cell centres). Shape ``(n + 1,)``."""
    lat = world.lattice
    n, s, o = lat.shape[axis], lat.spacing[axis], lat.origin[axis]
    return o + (np.arange(n + 1) - 0.5) * s


def colour_norm(world: World) -> Normalize:
    """Linear colours on [0, 1], or a square-root scale when most of the free workspace is faint."""
    _, truth = world.evaluation_points()
    if np.median(truth) < SKEWED_MEDIAN:
        return PowerNorm(gamma=0.5, vmin=0.0, vmax=1.0)
    return Normalize(vmin=0.0, vmax=1.0)


def _draw_slice(
    ax: Axes,
    world: World,
    axes: tuple[int, int],
    fixed: dict[int, float],
    mask: np.ndarray,
    path: np.ndarray,
    norm: Normalize,
) -> QuadMesh:
    """Field image over two metric axes with the others fixed; mask cells and the path on top.

    Arrows of a fixed size on screen mark the direction of each move (of every k-th when there are
    more than 60).

    Shapes: ``mask`` ``(n_a, n_b)`` bool (free poses of the slice); ``path`` ``(T, 2)`` in the two axes.
    """
    a, b = axes
    ga, gb = _axis_range(world, a), _axis_range(world, b)
    values = _slice_values(world, a, b, tuple(sorted(fixed.items())))
    image = ax.pcolormesh(ga, gb, values.T, shading="auto", cmap="viridis", norm=norm)
    ax.pcolormesh(_edges(world, a), _edges(world, b), mask.T.astype(float), cmap=_MASK_CMAP, vmin=0, vmax=1)
    _draw_path(ax, path)
    ax.set_xlim(_edges(world, a)[[0, -1]])
    ax.set_ylim(_edges(world, b)[[0, -1]])
    return image


@lru_cache(maxsize=16)
def _slice_values(world: World, a: int, b: int, fixed: tuple[tuple[int, float], ...]) -> np.ndarray:
    """The true field on the drawn grid of axes ``a``, ``b`` (cached: panels of one world share it).

    Shapes: returns ``(RESOLUTION, RESOLUTION)``.
    """
    ga, gb = _axis_range(world, a), _axis_range(world, b)
    mesh_a, mesh_b = np.meshgrid(ga, gb, indexing="ij")
    pts = np.zeros((mesh_a.size, world.ndim))
    pts[:, a], pts[:, b] = mesh_a.ravel(), mesh_b.ravel()
    for axis, value in fixed:
        pts[:, axis] = value
    return world.sense(pts).reshape(mesh_a.shape)


def _draw_path(ax: Axes, path: np.ndarray) -> None:
    """The path with direction arrows, its start (white circle) and end (white square).

    Shapes: ``path`` ``(T, 2)`` in the two drawn axes.
    """
    if len(path) > 1:
        ax.plot(path[:, 0], path[:, 1], color="white", lw=2.6, alpha=0.9)
        ax.plot(path[:, 0], path[:, 1], color="crimson", lw=1.4)
        step = path[1:] - path[:-1]
        moved = np.linalg.norm(step, axis=1) > 0
        every = max(1, int(moved.sum()) // 60)
        mid = ((path[1:] + path[:-1]) / 2.0)[moved][::every]
        unit = (step[moved] / np.linalg.norm(step[moved], axis=1, keepdims=True))[::every]
        ax.quiver(
            mid[:, 0],
            mid[:, 1],
            unit[:, 0],
            unit[:, 1],
            color="crimson",
            angles="xy",
            pivot="middle",
            scale_units="inches",
            scale=6.0,
            width=0.004,
            headwidth=4.5,
            headlength=5,
            headaxislength=4.5,
            zorder=3,
        )
    ax.plot(*path[0], "o", ms=10, mfc="white", mec="black", zorder=4, label="start")
    ax.plot(*path[-1], "s", ms=9, mfc="white", mec="crimson", mew=2, zorder=4, label="end")


def _path(world: World, trace: EpisodeTrace) -> np.ndarray:
    """Start position then every position reached. Shape ``(steps + 1, d)``."""
    start = world.lattice.positions(trace.start_pose)[None, :]
    rest = np.asarray(trace.positions, dtype=np.float64).reshape(-1, world.ndim)
    return np.vstack([start, rest])


def plot_episode(world: World, trace: EpisodeTrace, path: str | Path) -> Path:
    """Write a PNG of the field, the mask, the start and the path of ``trace`` to ``path``."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    route = _path(world, trace)
    free = world.lattice.free
    title = (
        f"{trace.world}\n{trace.method} / {trace.objective}: {trace.steps} steps, "
        f"reward {trace.cumulative_reward:.3g}, RMSE {trace.rmse:.3f}"
    )
    norm = colour_norm(world)
    label = "field (rescaled to [0, 1])" + (", square-root scale" if isinstance(norm, PowerNorm) else "")
    if world.ndim == 2:
        fig = Figure(figsize=(7.0, 6.2), layout="constrained")
        ax = fig.subplots()
        image = _draw_slice(ax, world, (0, 1), {}, free, route, norm)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_aspect("equal")
        ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
        fig.colorbar(image, ax=ax, label=label, shrink=0.85)
    else:
        lat = world.lattice
        grid = np.rint((np.median(route, axis=0) - lat.origin) / lat.spacing).astype(int)
        yi, zi = np.clip(grid[1:], 0, np.array(lat.shape[1:]) - 1)
        y, z = lat.origin[1:] + np.array([yi, zi]) * lat.spacing[1:]
        fig = Figure(figsize=(7.5, 9.0), layout="constrained")
        top, side = fig.subplots(2, 1)
        image = _draw_slice(top, world, (0, 1), {2: z}, free[:, :, zi], route[:, [0, 1]], norm)
        top.set_title(f"plan view at depth {z:.0f} m (path projected)", fontsize=9)
        top.set_xlabel("x (m)")
        top.set_ylabel("y (m)")
        top.legend(loc="upper right", fontsize=8, framealpha=0.8)
        _draw_slice(side, world, (0, 2), {1: y}, free[:, yi, :], route[:, [0, 2]], norm)
        side.invert_yaxis()
        side.set_title(f"depth section at y = {y:.0f} m (path projected)", fontsize=9)
        side.set_xlabel("x (m)")
        side.set_ylabel("depth (m)")
        fig.colorbar(image, ax=[top, side], label=label, shrink=0.6)
    fig.suptitle(title, fontsize=10)
    FigureCanvasAgg(fig)
    fig.savefig(out, dpi=110)
    return out


def draw_plan_view(ax: Axes, world: World, start_pose: int, poses: list[int]) -> QuadMesh:
    """Draw a path of lattice poses on the field's plan view (3-D: the slice at the path's median depth).

    Used by the evaluation's example-path figure, one panel per method.
    """
    route = world.lattice.positions(np.asarray([start_pose, *poses], dtype=np.int64)).reshape(-1, world.ndim)
    norm = colour_norm(world)
    free = world.lattice.free
    zi = _plan_slice(world, route)
    if zi is None:
        image = _draw_slice(ax, world, (0, 1), {}, free, route, norm)
    else:
        lat = world.lattice
        z = float(lat.origin[2] + zi * lat.spacing[2])
        image = _draw_slice(ax, world, (0, 1), {2: z}, free[:, :, zi], route[:, [0, 1]], norm)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    return image


def _plan_slice(world: World, route: np.ndarray) -> int | None:
    """The depth level of a 3-D plan view (the path's median depth); None for a 2-D world."""
    if world.ndim == 2:
        return None
    lat = world.lattice
    level = np.rint((np.median(route[:, 2]) - lat.origin[2]) / lat.spacing[2])
    return int(np.clip(level, 0, lat.shape[2] - 1))


def draw_pose_map(
    ax: Axes,
    world: World,
    values: np.ndarray,
    start_pose: int,
    poses: list[int],
    cmap: str = "viridis",
    norm: Normalize | None = None,
) -> QuadMesh:
    """Draw values given at the free poses (a posterior mean or standard deviation) as a map of lattice
    cells, with the path on top; a 3-D world shows the plan-view level of :func:`draw_plan_view`.

    Shapes: ``values`` ``(n_free,)`` in :meth:`~rlpomcp.world.lattice.Lattice.free_indices` order.
    """
    lat = world.lattice
    route = lat.positions(np.asarray([start_pose, *poses], dtype=np.int64)).reshape(-1, world.ndim)
    grid = np.full(lat.n_poses, np.nan)
    grid[lat.free_indices()] = np.asarray(values, dtype=np.float64)
    grid = grid.reshape(lat.shape)
    level = _plan_slice(world, route)
    if level is not None:
        grid = grid[:, :, level]
    image = ax.pcolormesh(_edges(world, 0), _edges(world, 1), grid.T, cmap=cmap, norm=norm)
    ax.set_facecolor((0.55, 0.55, 0.55))
    _draw_path(ax, route[:, :2])
    ax.set_xlim(_edges(world, 0)[[0, -1]])
    ax.set_ylim(_edges(world, 1)[[0, -1]])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    return image
