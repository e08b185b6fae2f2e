"""What the glider scenarios share: the train/held-out split, the window pools and window -> World.

The split is :mod:`rlpomcp.data.split`'s (whole deployments, every variable); :func:`describe_split`
prints it. :func:`list_windows` enumerates a split's windows: deployments in corpus order
(:func:`~rlpomcp.data.corpus.corpus_order`), each one's windows in along-track order, each with a stable id
``<dataset>/<variable>/<index>``; when the variable is drawn the variables' lists are interleaved, so
shipping more deployments never renumbers an existing window. Seed ``k`` builds window ``k mod n`` of the
pool of ``n`` (``info["pass"] = k // n``); ``make_world(..., dataset=..., window=...)`` names one.
:func:`world_from_window` builds the lattice, mask, start pose and
:class:`~rlpomcp.world.scattered.ScatteredField` of a window. The rules in full:
docs/design/scenarios.md ("Glider worlds")."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from rlpomcp.data.corpus import DEFAULT_SPLIT_SEED, corpus_entries, corpus_order, corpus_trajectories
from rlpomcp.data.quality import QualityConfig
from rlpomcp.data.store import ManifestEntry
from rlpomcp.data.windows import Window, WindowConfig, cut_windows
from rlpomcp.errors import DataError, UsageError
from rlpomcp.world.base import World
from rlpomcp.world.lattice import Lattice
from rlpomcp.world.scattered import ScatteredField
from rlpomcp.world.sensors import AlongPath

__all__ = [
    "DEFAULT_SPLIT_SEED",
    "GliderScenario",
    "WindowRef",
    "build_glider_world",
    "describe_split",
    "list_glider_windows",
    "plan_split",
]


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


def _carriers(variable: str) -> list[ManifestEntry]:
    return sorted(
        (e for e in corpus_entries() if variable in e.variables), key=lambda e: corpus_order(e.dataset_id)
    )


def plan_split(scenario: GliderScenario, variable: str, split_seed: int = DEFAULT_SPLIT_SEED) -> SplitPlan:
    """The split of ``variable``: whole deployments, on the side recorded in the manifest."""
    carriers = _carriers(variable)
    if not carriers:
        raise DataError(f"no trajectory in the corpus carries {variable!r}; add one with `rlpomcp data`")
    train = tuple(Piece(e.dataset_id, 0, e.rows) for e in carriers if not e.held_out)
    test = tuple(Piece(e.dataset_id, 0, e.rows) for e in carriers if e.held_out)
    return SplitPlan(variable, split_seed, "deployment", train, test)


def window_config(scenario: GliderScenario, variable: str) -> WindowConfig:
    """The scenario's window settings with the quality thresholds (value range, gaps) of ``variable``."""
    from dataclasses import replace

    q = quality_config()
    return replace(
        scenario.window,
        min_range=q.min_range(variable),
        max_time_gap_h=q.max_time_gap_h,
        max_distance_gap_km=q.max_distance_gap_km,
    )


def quality_config() -> QualityConfig:
    """The store's quality thresholds (as ``data review --set`` recorded them), else the defaults."""
    from rlpomcp.data.store import CorpusStore, default_store_path

    return QualityConfig(**CorpusStore(default_store_path()).load_manifest().quality_config)


def window_pool(
    scenario: GliderScenario, variable: str, split: str, split_seed: int = DEFAULT_SPLIT_SEED
) -> tuple[Window, ...]:
    """All windows of ``variable`` on one side of the split, deployments in corpus order.

    Cached per process and per corpus content (ids, sides and file hashes), so a corpus that changes
    (a new ingest) is cut again.
    """
    key = tuple((e.dataset_id, e.held_out, e.sha256) for e in corpus_entries())
    return _window_pool(scenario, variable, split, split_seed, key, window_config(scenario, variable))


@lru_cache(maxsize=64)
def _window_pool(
    scenario: GliderScenario,
    variable: str,
    split: str,
    split_seed: int,
    corpus_key: tuple,
    config: WindowConfig,
) -> tuple[Window, ...]:
    plan = plan_split(scenario, variable, split_seed)
    corpus = corpus_trajectories()
    pieces = plan.train if split == "train" else plan.test
    out: list[Window] = []
    for p in pieces:
        trajectory = corpus.get(p.trajectory_id)
        out.extend(cut_windows(trajectory, variable, config, split_seed, (p.start, p.stop)))
    return tuple(out)


@dataclass(frozen=True)
class WindowRef:
    """One window of a split, as :func:`list_windows` enumerates it."""

    window_id: str
    """``<dataset>/<variable>/<index>``, stable while the deployment and the settings do not change."""
    dataset: str
    variable: str
    index: int
    """The window's index among its deployment's windows of that variable (``--window``)."""
    seed: int
    """The seed that builds exactly this window (its position in the split's pool)."""
    rows: tuple[int, int]
    n_samples: int
    units: str
    value_range: tuple[float, float]
    time_range: tuple[str, str]


def window_id(window: Window) -> str:
    """The stable id of a window: ``<dataset>/<variable>/<index>``."""
    return f"{window.trajectory_id}/{window.variable}/{window.index}"


def _drawable(scenario: GliderScenario, split: str, split_seed: int) -> list[str]:
    return [v for v in scenario.variables if _carriers(v) and window_pool(scenario, v, split, split_seed)]


def seed_pool(
    scenario: GliderScenario, variant: str | None, split: str, split_seed: int = DEFAULT_SPLIT_SEED
) -> list[Window]:
    """The windows seeds pick from, in seed order (round-robin over variables when ``variant`` is None)."""
    if variant is not None:
        return list(window_pool(scenario, variant, split, split_seed))
    lists = [window_pool(scenario, v, split, split_seed) for v in _drawable(scenario, split, split_seed)]
    out: list[Window] = []
    generations = sorted({corpus_order(w.trajectory_id)[0] for x in lists for w in x})
    for g in generations:
        part = [[w for w in x if corpus_order(w.trajectory_id)[0] == g] for x in lists]
        for i in range(max((len(x) for x in part), default=0)):
            out.extend(x[i] for x in part if i < len(x))
    return out


def list_glider_windows(
    scenario: GliderScenario, variant: str | None, split: str, split_seed: int = DEFAULT_SPLIT_SEED
) -> list[WindowRef]:
    """Every window of the split, in seed order (seed ``k`` builds entry ``k``)."""
    return [
        WindowRef(
            window_id(w),
            w.trajectory_id,
            w.variable,
            w.index,
            k,
            w.rows,
            len(w.values),
            w.units,
            w.value_range,
            (str(w.time_range[0]), str(w.time_range[1])),
        )
        for k, w in enumerate(seed_pool(scenario, variant, split, split_seed))
    ]


def describe_split(scenario: GliderScenario, split_seed: int = DEFAULT_SPLIT_SEED) -> str:
    """A printable account of the split: per variable, its deployments per side and window counts."""
    entries = {e.dataset_id: e for e in corpus_entries()}
    lines = [f"{scenario.name}: split by deployment (rule: rlpomcp.data.split)"]
    distinct = 0
    for variable in scenario.variables:
        try:
            plan = plan_split(scenario, variable, split_seed)
        except DataError as err:
            lines.append(f"  {variable}: {err}")
            continue
        lines.append(f"  {variable} (split by {plan.mode}):")
        for side, pieces in (("train", plan.train), ("test", plan.test)):
            pool = window_pool(scenario, variable, side, split_seed)
            distinct += len(pool) if side == "test" else 0
            lines.append(f"    {side}: {len(pool)} windows from {len(pieces)} deployments")
            by_units: dict[str, list[tuple[str, int]]] = {}
            for p in pieces:
                e = entries[p.trajectory_id]
                n = sum(w.trajectory_id == p.trajectory_id for w in pool)
                units = e.units.get(variable, "?")
                by_units.setdefault(units, []).append((p.trajectory_id, n))
                why = f"; 0 windows: {_why_no_windows(scenario, variable, p)}" if n == 0 else ""
                lines.append(
                    f"      {p.trajectory_id}: {n} windows, {units}, "
                    f"{e.time_start[:16]} to {e.time_end[:16]} UTC ({e.held_out_why}){why}"
                )
            if len(by_units) > 1 or variable == "chlorophyll":
                lines.append("      " + _units_line(by_units))
    lines.append(f"  held-out windows in all: {distinct} distinct")
    return "\n".join(lines)


#: What a unit of a glider variable means, where it needs saying.
UNIT_NOTES = {
    "counts": "raw fluorometer counts, no calibration applied",
    "mg m-3": "calibrated chlorophyll-a",
}


def _units_line(by_units: dict[str, list[tuple[str, int]]]) -> str:
    """Which units the windows of one side were rescaled to [0, 1] from, with their windows."""
    parts = []
    for units, items in sorted(by_units.items()):
        note = f" ({UNIT_NOTES[units]})" if units in UNIT_NOTES else ""
        n = sum(k for _, k in items)
        parts.append(f"{units}{note}: {n} windows of {', '.join(ds for ds, _ in items)}")
    return "each window rescaled to [0, 1] from its own range, in " + "; ".join(parts)


def _why_no_windows(scenario: GliderScenario, variable: str, piece: Piece) -> str:
    """Why a deployment gave no window of ``variable`` (:meth:`~rlpomcp.data.windows.CutReport.why_none`)."""
    from rlpomcp.data.windows import cut_report

    config = window_config(scenario, variable)
    trajectory = corpus_trajectories().get(piece.trajectory_id)
    return cut_report(trajectory, variable, config, DEFAULT_SPLIT_SEED, (piece.start, piece.stop)).why_none(
        config
    )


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
        "window_id": window_id(window),
        "window_index": pool_index,
        "rescaled": f"values rescaled to [0, 1] within the window from {window.units} "
        f"{window.value_range[0]:.4g}..{window.value_range[1]:.4g}",
        "n_samples": len(window.values),
        "crs": window.crs,
        "corner": window.corner,
        "angle": window.angle,
    }
    name = f"{scenario.name}/{window.trajectory_id}/{window.variable}/{split}/w{pool_index}"
    return World(name, field, lattice, AlongPath(scenario.sensor_points), start, info)


def build_glider_world(
    scenario: GliderScenario,
    variant: str | None,
    seed: int,
    split: str,
    split_seed: int = DEFAULT_SPLIT_SEED,
    *,
    dataset: str | None = None,
    window: int | None = None,
) -> World:
    """Build the world of seed ``seed`` (window ``seed mod n`` of the split's pool, module docstring),
    or of the named ``dataset`` / ``window`` (its index among that deployment's windows)."""
    if variant is not None and variant not in scenario.variables:
        raise UsageError(f"{scenario.name} has no variable {variant!r}; choose one of {scenario.variables}")
    if dataset is None and window is not None:
        raise UsageError("--window needs --dataset (a window index counts within one deployment)")
    pool = seed_pool(scenario, variant, split, split_seed)
    if not pool:
        what = f"{scenario.name}:{variant}" if variant else scenario.name
        raise DataError(f"{what} has no {split} windows; try another variable or split")
    if dataset is not None:
        return _named_world(scenario, pool, variant, seed, split, split_seed, dataset, window)
    k = int(seed) % len(pool)
    world = world_from_window(scenario, pool[k], k, split, split_seed)
    world.info["pass"] = int(seed) // len(pool)
    return world


def _named_world(
    scenario: GliderScenario,
    pool: list[Window],
    variant: str | None,
    seed: int,
    split: str,
    split_seed: int,
    dataset: str,
    window: int | None,
) -> World:
    mine = [(k, w) for k, w in enumerate(pool) if w.trajectory_id == dataset]
    if not mine:
        sides = dataset_side(dataset)
        have = sorted({w.trajectory_id for w in pool})
        raise UsageError(
            f"dataset {dataset!r} has no {split} windows of {scenario.name}"
            f"{':' + variant if variant else ''} ({sides}); those with some: {', '.join(have)}"
        )
    variables = sorted({w.variable for _, w in mine})
    if variant is None and len(variables) > 1 and window is not None:
        raise UsageError(
            f"{dataset} has windows of {', '.join(variables)}; name one, e.g. "
            f"--scenario {scenario.name}:{variables[0]}"
        )
    if window is None:
        k, w = mine[int(seed) % len(mine)]
    else:
        match = [(k, w) for k, w in mine if w.index == window]
        if not match:
            n = len(mine)
            raise UsageError(
                f"{dataset} has {n} {split} windows of {mine[0][1].variable} (0..{n - 1}), "
                f"not {window}; list them with `rlpomcp windows`"
            )
        k, w = match[0]
    return world_from_window(scenario, w, k, split, split_seed)


def dataset_side(dataset: str) -> str:
    """Where ``dataset`` is in the corpus: its side of the split, or that it is not a kept dataset."""
    for e in corpus_entries():
        if e.dataset_id == dataset:
            return f"it is {'held out' if e.held_out else 'a training deployment'} and carries " + (
                ", ".join(e.variables)
            )
    return "it is not a kept dataset of the corpus; see `rlpomcp data list`"
