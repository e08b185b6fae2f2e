"""What the glider scenarios share: the train/held-out split, the window pools and window -> World.

**The split** (a function of a split seed, ``rlpomcp.data.corpus.DEFAULT_SPLIT_SEED`` = 0 unless given),
per variable:

* when two or more deployments carry the variable, whole deployments are held out: the deployment ids
  (sorted) are permuted by ``numpy.random.default_rng(split_seed)`` and the first
  ``max(1, round(test_fraction * n))`` are the held-out set;
* when one deployment carries it, its rows (sorted by time) are cut into ``time_blocks`` contiguous
  blocks of equal row count; block ``rng.integers(time_blocks)`` is held out and the rest (at most two
  contiguous pieces, before and after it) is for training.

Either way a piece is a contiguous row range of one trajectory, train and held-out pieces never share a
row, and windows are cut inside each piece (with the split seed as their phase), so no window straddles
the split and no two windows share a row. :func:`describe_split` prints it.

**A world from a window** (:func:`world_from_window`):

* lattice: ``spacing`` metres horizontally; ``nx = min(max_shape[0], floor(Lx / spacing) + 1)`` poses
  along the box's long side, ``ny`` likewise across it but at least 3 (a narrow track gets lateral room),
  both centred on the box; ``nz <= max_shape[2]`` depth levels covering the window's sample depths
  (centred on them), with vertical spacing ``max(min_dz, depth range / (max_shape[2] - 1))`` rounded
  up to 0.5 m;
* mask: a pose may be entered when some sample lies within ``reach`` horizontal spacings of it
  horizontally, and its depth lies within the depth range of those nearby samples widened by one vertical
  spacing (so poses below the deepest nearby sample, e.g. the sea floor or the glider's turn depth, and
  poses far from every profile are masked); then only the largest 6-connected set of free poses is kept,
  so every free pose can be reached;
* start: the free pose nearest to the window's first sample (where the glider entered the window);
* field: :class:`~rlpomcp.world.scattered.ScatteredField` with axis scale ``spacing * (4, 4, 1)`` in
  the horizontal and the vertical spacing in depth.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from rlpomcp.data.corpus import DEFAULT_SPLIT_SEED, corpus_trajectories, split_variable
from rlpomcp.data.readers import Trajectory
from rlpomcp.data.windows import Window, WindowConfig, cut_windows
from rlpomcp.errors import DataError, UsageError
from rlpomcp.world.base import World
from rlpomcp.world.lattice import Lattice
from rlpomcp.world.scattered import ScatteredField
from rlpomcp.world.sensors import AlongPath

__all__ = ["DEFAULT_SPLIT_SEED", "GliderScenario", "build_glider_world", "describe_split", "plan_split"]


@dataclass(frozen=True)
class GliderScenario:
    """The fixed settings of one glider scenario family."""

    name: str
    """Family name (``ocean-ctd``)."""
    variables: tuple[str, ...]
    """Variables it may draw."""
    spacing: float
    """Horizontal lattice spacing, metres."""
    window: WindowConfig
    """How trajectories are cut into windows."""
    max_shape: tuple[int, int, int] = (40, 8, 8)
    """Most poses along x, y and depth."""
    min_dz: float = 1.0
    """Smallest vertical spacing, metres."""
    reach: float = 8.0
    """Horizontal distance, in spacings, from a pose to the nearest sample beyond which it is masked."""
    sensor_points: int = 4
    """Along-path samples per move."""
    time_blocks: int = 5
    """Contiguous blocks of a single deployment; one is held out."""
    test_fraction: float = 0.2
    """Share of deployments held out when several carry the variable."""


@dataclass(frozen=True)
class Piece:
    """A contiguous row range ``[start, stop)`` of one trajectory on one side of the split."""

    trajectory_id: str
    start: int
    stop: int


@dataclass(frozen=True)
class SplitPlan:
    """The train/held-out split of one variable."""

    variable: str
    split_seed: int
    mode: str
    """``deployment`` or ``time-blocks``."""
    train: tuple[Piece, ...]
    test: tuple[Piece, ...]


def _carriers(variable: str) -> list[Trajectory]:
    return sorted((t for t in corpus_trajectories() if variable in t.variables), key=lambda t: t.id)


def plan_split(scenario: GliderScenario, variable: str, split_seed: int = DEFAULT_SPLIT_SEED) -> SplitPlan:
    """The split of ``variable`` for ``split_seed`` (:func:`rlpomcp.data.corpus.split_variable`'s rule)."""
    carriers = {t.id: len(t.table) for t in _carriers(variable)}
    if not carriers:
        raise DataError(f"no trajectory in the corpus carries {variable!r}; add one with `rlpomcp data`")
    plan = split_variable(list(carriers.items()), split_seed, scenario.test_fraction, scenario.time_blocks)
    if plan["mode"] == "deployment":
        train = tuple(Piece(ds, 0, carriers[ds]) for ds in plan["train"])
        test = tuple(Piece(ds, 0, carriers[ds]) for ds in plan["test"])
        return SplitPlan(variable, split_seed, "deployment", train, test)
    (ds,) = plan["test"]
    lo, hi = plan["held_out_rows"]
    train = tuple(Piece(ds, a, b) for a, b in ((0, lo), (hi, carriers[ds])) if b > a)
    return SplitPlan(variable, split_seed, "time-blocks", train, (Piece(ds, lo, hi),))


def window_pool(
    scenario: GliderScenario, variable: str, split: str, split_seed: int = DEFAULT_SPLIT_SEED
) -> tuple[Window, ...]:
    """All windows of ``variable`` on one side of the split, in piece order.

    Cached per process and per corpus content (ids, row counts and sources), so a corpus that changes
    (a new ingest) is cut again.
    """
    key = tuple((t.id, len(t.table), t.source) for t in corpus_trajectories())
    return _window_pool(scenario, variable, split, split_seed, key)


@lru_cache(maxsize=64)
def _window_pool(
    scenario: GliderScenario, variable: str, split: str, split_seed: int, corpus_key: tuple
) -> tuple[Window, ...]:
    plan = plan_split(scenario, variable, split_seed)
    by_id = {t.id: t for t in corpus_trajectories()}
    pieces = plan.train if split == "train" else plan.test
    out: list[Window] = []
    for p in pieces:
        trajectory = by_id[p.trajectory_id]
        out.extend(cut_windows(trajectory, variable, scenario.window, split_seed, (p.start, p.stop)))
    return tuple(out)


def describe_split(scenario: GliderScenario, split_seed: int = DEFAULT_SPLIT_SEED) -> str:
    """A printable account of the split: per variable, its mode, pieces (rows, times) and window counts."""
    by_id = {t.id: t for t in corpus_trajectories()}
    lines = [f"{scenario.name}: split seed {split_seed}"]
    for variable in scenario.variables:
        try:
            plan = plan_split(scenario, variable, split_seed)
        except DataError as err:
            lines.append(f"  {variable}: {err}")
            continue
        lines.append(f"  {variable} (split by {plan.mode}):")
        for side, pieces in (("train", plan.train), ("test", plan.test)):
            n = len(window_pool(scenario, variable, side, split_seed))
            lines.append(f"    {side}: {n} windows")
            for p in pieces:
                t = by_id[p.trajectory_id].table["time"]
                lines.append(
                    f"      {p.trajectory_id} rows {p.start}-{p.stop} "
                    f"({t.iloc[p.start]:%Y-%m-%d %H:%M} to {t.iloc[p.stop - 1]:%Y-%m-%d %H:%M} UTC)"
                )
    return "\n".join(lines)


def _axis(length: float, spacing: float, n_max: int, n_min: int, cover: bool = False) -> tuple[float, int]:
    """Origin and pose count of one lattice axis centred on ``[0, length]``.

    With ``cover`` the poses span at least ``length`` (depth levels reach the shallowest and deepest
    samples); without, they stay inside it (horizontal poses stay inside the window's box).
    """
    steps = np.ceil(length / spacing - 1e-9) if cover else np.floor(length / spacing + 1e-9)
    n = int(np.clip(steps + 1, n_min, n_max))
    return (length - (n - 1) * spacing) / 2.0, n


def lattice_for(scenario: GliderScenario, window: Window) -> Lattice:
    """The pose lattice and mask of ``window`` (see the module docstring)."""
    pts = window.points
    s = scenario.spacing
    nx_max, ny_max, nz_max = scenario.max_shape
    x0, nx = _axis(float(pts[:, 0].max()), s, nx_max, 2)
    y0, ny = _axis(float(pts[:, 1].max()), s, ny_max, min(3, ny_max))
    zlo, zhi = float(pts[:, 2].min()), float(pts[:, 2].max())
    dz = max(scenario.min_dz, np.ceil(2.0 * (zhi - zlo) / max(nz_max - 1, 1)) / 2.0)
    z0, nz = _axis(zhi - zlo, dz, nz_max, 1, cover=True)
    origin = np.array([x0, y0, zlo + z0])
    spacing = np.array([s, s, dz])
    grid = origin + np.stack(np.meshgrid(*(np.arange(n) for n in (nx, ny, nz)), indexing="ij"), -1) * spacing
    columns = grid[:, :, 0, :2].reshape(-1, 2)
    tree = cKDTree(pts[:, :2])
    radius = scenario.reach * s
    free_cols = np.zeros((len(columns), nz), dtype=bool)
    for c, near in enumerate(tree.query_ball_point(columns, radius)):
        if near:
            d = pts[near, 2]
            z = grid[0, 0, :, 2]
            free_cols[c] = (z >= d.min() - dz) & (z <= d.max() + dz)
    free = free_cols.reshape(nx, ny, nz)
    labels, n = ndimage.label(free)
    if n == 0:
        raise DataError(f"window {window.trajectory_id}/{window.variable}/{window.index}: no free pose")
    sizes = ndimage.sum(free, labels, index=np.arange(1, n + 1))
    return Lattice(origin=origin, spacing=spacing, free=labels == 1 + int(np.argmax(sizes)))


def world_from_window(
    scenario: GliderScenario, window: Window, pool_index: int, split: str, split_seed: int
) -> World:
    """A world from one window: lattice and mask, along-path sensor, start pose, field and provenance."""
    lattice = lattice_for(scenario, window)
    field = ScatteredField(window.points, window.values, scale=lattice.spacing * np.array([4.0, 4.0, 1.0]))
    start = lattice.nearest_free(window.points[0])
    info = {
        "scenario": scenario.name,
        "variable": window.variable,
        "units": window.units,
        "value_range": window.value_range,
        "source_id": window.trajectory_id,
        "rows": window.rows,
        "time_range": tuple(str(t) for t in window.time_range),
        "split": split,
        "split_seed": split_seed,
        "window_index": pool_index,
        "n_samples": len(window.values),
        "crs": window.crs,
        "corner": window.corner,
        "angle": window.angle,
    }
    name = f"{scenario.name}/{window.trajectory_id}/{window.variable}/{split}/w{pool_index}"
    return World(name, field, lattice, AlongPath(scenario.sensor_points), start, info)


def build_glider_world(
    scenario: GliderScenario, variant: str | None, seed: int, split: str, split_seed: int = DEFAULT_SPLIT_SEED
) -> World:
    """Draw the variable (when ``variant`` is None) and a window from the seed, and build its world."""
    rng = np.random.default_rng(seed)
    if variant is None:
        drawable = [
            v for v in scenario.variables if _carriers(v) and window_pool(scenario, v, split, split_seed)
        ]
        if not drawable:
            raise DataError(f"{scenario.name}: the corpus gives no {split} windows for any variable")
        variant = drawable[int(rng.integers(len(drawable)))]
    elif variant not in scenario.variables:
        raise UsageError(f"{scenario.name} has no variable {variant!r}; choose one of {scenario.variables}")
    pool = window_pool(scenario, variant, split, split_seed)
    if not pool:
        raise DataError(
            f"{scenario.name}:{variant} has no {split} windows under split seed {split_seed}; "
            f"try another variable or split"
        )
    k = int(rng.integers(len(pool)))
    return world_from_window(scenario, pool[k], k, split, split_seed)
