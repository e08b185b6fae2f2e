"""Windows: a trajectory cut into contiguous, non-overlapping sub-trajectories at one spatial scale.

The paper's pipeline for one variable of one trajectory: keep the valid rows (optionally only those no
deeper than ``max_depth``, or rows ``[start, stop)``), project to UTM metres (``pyproj``), cut contiguous
blocks by along-track distance with a seeded phase (and at long gaps), rotate each block to its
minimum-area bounding box, reject blocks too small, too short or too flat (thresholds from
:class:`~rlpomcp.data.quality.QualityConfig`) and rescale the value to [0, 1] within the window. Depth
stays metres below the surface. The same seed always gives the same windows. The steps in detail:
docs/design/data.md ("Windows")."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pandas as pd
from pyproj import Transformer
from scipy.spatial import ConvexHull, QhullError

from rlpomcp.data.readers import Trajectory
from rlpomcp.errors import UsageError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class WindowConfig:
    """How a trajectory is cut into windows."""

    extent: float = 1000.0
    """Horizontal size of a window in metres (the paper: about 1 km for Ocean-CTD)."""
    min_points: int = 200
    """Fewest valid samples a window must hold."""
    min_span: float = 250.0
    """Shortest long side of a window's bounding box, metres."""
    max_depth: float | None = None
    """Samples deeper than this (metres) are left out before cutting; None keeps every depth."""
    min_range: float = 0.0
    """Smallest value range (max - min, original units) of a window; a flatter one is rejected."""
    max_time_gap_h: float = 12.0
    """A longer time between consecutive samples ends a window, hours."""
    max_distance_gap_km: float = 10.0
    """A longer jump between consecutive samples ends a window, km."""

    def __post_init__(self) -> None:
        if self.extent <= 0 or self.min_points < 2 or self.min_span < 0 or self.min_span > self.extent:
            raise UsageError(
                f"window config {self}: need extent > 0, min_points >= 2 and 0 <= min_span <= extent"
            )


@dataclass(frozen=True, eq=False)
class Window:
    """One sub-trajectory of one variable, in a local metric frame.

    Attributes:
        trajectory_id: the deployment it was cut from.
        variable: ``temperature``, ``salinity``, ``conductivity`` or ``chlorophyll``.
        units: units of the original values.
        index: position of this window in its cut (0, 1, ...).
        points: ``(n, 3)`` x, y along and across the rotated box (origin at its corner) and depth, metres.
        values: ``(n,)`` the variable rescaled to [0, 1] in this window.
        value_range: ``(lo, hi)`` original values mapped to 0 and 1.
        time_range: first and last sample times.
        rows: ``(first, last + 1)`` row numbers of the window in the trajectory table.
        crs: the UTM projection used (``EPSG:326xx``).
        angle: rotation from UTM east to the box's ``x`` axis, radians.
        corner: UTM easting/northing of the box corner (the local origin).
    """

    trajectory_id: str
    variable: str
    units: str
    index: int
    points: np.ndarray
    values: np.ndarray
    value_range: tuple[float, float]
    time_range: tuple[pd.Timestamp, pd.Timestamp]
    rows: tuple[int, int]
    crs: str
    angle: float
    corner: tuple[float, float]

    @property
    def size(self) -> np.ndarray:
        """Extent of the points along x, y and the deepest depth, metres. Shape ``(3,)``."""
        return self.points.max(axis=0)

    def to_original(self, values: np.ndarray) -> np.ndarray:
        """Rescaled values back in the original units. Shapes: ``(m,) -> (m,)``."""
        lo, hi = self.value_range
        return lo + np.asarray(values, dtype=np.float64) * (hi - lo)


def utm_crs(latitude: float, longitude: float) -> str:
    """EPSG code of the UTM zone holding a point (``EPSG:326zz`` north, ``EPSG:327zz`` south)."""
    zone = int(np.clip((longitude + 180.0) // 6.0 + 1, 1, 60))
    return f"EPSG:{32600 + zone if latitude >= 0 else 32700 + zone}"


@lru_cache(maxsize=16)
def _transformer(crs: str) -> Transformer:
    return Transformer.from_crs("EPSG:4326", crs, always_xy=True)


def min_area_box(xy: np.ndarray) -> float:
    """Angle (radians) that turns ``xy`` into its minimum-area bounding box, long side along x.

    Rotating calipers over the convex hull edges; collinear or single-point sets fall back to the
    principal direction. Shapes: ``xy`` ``(n, 2)``.
    """
    centred = xy - xy.mean(axis=0)
    try:
        hull = centred[ConvexHull(centred).vertices]
    except (QhullError, ValueError):
        if len(centred) < 2 or not np.any(centred):
            return 0.0
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        return float(np.arctan2(vt[0, 1], vt[0, 0]))
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.unique(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2))
    best, best_area, best_dims = 0.0, np.inf, (0.0, 0.0)
    for a in angles:
        r = _rotate(hull, a)
        dims = np.ptp(r, axis=0)
        if dims[0] * dims[1] < best_area - 1e-9:
            best, best_area, best_dims = float(a), float(dims[0] * dims[1]), (dims[0], dims[1])
    return best + np.pi / 2 if best_dims[1] > best_dims[0] else best


def _rotate(xy: np.ndarray, angle: float) -> np.ndarray:
    """Coordinates of ``xy`` in axes turned by ``angle``. Shapes: ``(n, 2) -> (n, 2)``."""
    c, s = np.cos(angle), np.sin(angle)
    return xy @ np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class CutReport:
    """What cutting one variable of one trajectory gave, and what it rejected.

    Attributes:
        windows: the windows kept.
        valid_rows: rows with a valid reading (and within ``max_depth``).
        rejected: blocks rejected per rule: ``points`` (too few samples), ``span`` (long side under
            ``min_span``), ``constant``, ``range`` (value range under ``min_range``).
        positions: distinct horizontal positions among the valid rows (rounded to 1 m).
        spacing_m: median distance between consecutive distinct positions, metres (0 with fewer than 2).
    """

    windows: tuple[Window, ...]
    valid_rows: int
    rejected: dict[str, int]
    positions: int = 0
    spacing_m: float = 0.0

    def why_none(self, config: WindowConfig) -> str:
        """One phrase saying why no window came out (empty when some did)."""
        if self.windows:
            return ""
        depth = f" above {config.max_depth:g} m" if config.max_depth is not None else ""
        if self.valid_rows < config.min_points:
            return f"only {self.valid_rows} valid samples{depth}; a window needs {config.min_points}"
        names = {
            "points": f"fewer than {config.min_points} samples",
            "span": f"a long side under {config.min_span:g} m",
            "constant": "a constant value",
            "range": f"a value range under {config.min_range:g}",
        }
        total = sum(self.rejected.values())
        parts = [f"{n} with {names[k]}" for k, n in self.rejected.items() if n]
        text = f"all {total} blocks of up to {config.extent:g} m rejected: {', '.join(parts)}"
        if self.rejected.get("span") and self.spacing_m > config.extent:
            text += (
                f"; its {self.valid_rows} samples sit at only {self.positions} distinct positions a median "
                f"{self.spacing_m:.0f} m apart (profiles stamped with one position each, e.g. bin-averaged), "
                f"farther apart than the {config.extent:g} m window, so a block holds one vertical profile"
            )
        return text


def cut_windows(
    trajectory: Trajectory,
    variable: str,
    config: WindowConfig = WindowConfig(),  # noqa: B008 (frozen, immutable)
    seed: int = 0,
    rows: tuple[int, int] | None = None,
) -> list[Window]:
    """Cut one variable of ``trajectory`` (rows ``[start, stop)`` when given) into windows.

    Deterministic per ``seed`` (it sets the phase of the window boundaries); see the module docstring.
    """
    return list(cut_report(trajectory, variable, config, seed, rows).windows)


def cut_report(
    trajectory: Trajectory,
    variable: str,
    config: WindowConfig = WindowConfig(),  # noqa: B008 (frozen, immutable)
    seed: int = 0,
    rows: tuple[int, int] | None = None,
) -> CutReport:
    """:func:`cut_windows` with what it rejected and why (:class:`CutReport`)."""
    table = trajectory.table
    if variable not in table.columns:
        raise UsageError(
            f"trajectory {trajectory.id} has no {variable!r}; it has {', '.join(trajectory.variables)}"
        )
    start, stop = rows if rows is not None else (0, len(table))
    part = table.iloc[start:stop]
    ok = part[variable].notna().to_numpy().copy()
    if config.max_depth is not None:
        ok &= part["depth"].to_numpy() <= config.max_depth
    valid = np.flatnonzero(ok)
    if len(valid) < config.min_points:
        return CutReport((), len(valid), {})
    row_ids = start + valid
    sub = part.iloc[valid]
    lat, lon = sub["latitude"].to_numpy(), sub["longitude"].to_numpy()
    crs = utm_crs(float(np.median(lat)), float(np.median(lon)))
    east, north = _transformer(crs).transform(lon, lat)
    xy = np.stack([east, north], axis=1)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    phase = np.random.default_rng(seed).uniform(0.0, config.extent)
    labels = np.floor((s + phase) / config.extent).astype(np.int64)
    secs = (sub["time"] - sub["time"].iloc[0]).dt.total_seconds().to_numpy()
    steps = np.hypot(*np.diff(xy, axis=0).T)
    gap = (np.diff(secs) > 3600.0 * config.max_time_gap_h) | (steps > 1000.0 * config.max_distance_gap_km)
    labels = labels + np.concatenate([[0], np.cumsum(gap)]) * (int(labels.max()) + 1)
    bounds = np.flatnonzero(np.diff(labels)) + 1
    depth, value, times = sub["depth"].to_numpy(), sub[variable].to_numpy(), sub["time"]
    windows: list[Window] = []
    rejected = {"points": 0, "span": 0, "constant": 0, "range": 0}
    for lo, hi in zip(np.concatenate([[0], bounds]), np.concatenate([bounds, [len(s)]]), strict=True):
        if hi - lo < config.min_points:
            rejected["points"] += 1
            continue
        angle = min_area_box(xy[lo:hi])
        local = _rotate(xy[lo:hi], angle)
        corner = local.min(axis=0)
        local = local - corner
        keep = np.all(local <= config.extent + 1e-6, axis=1)
        if keep.sum() < config.min_points:
            rejected["points"] += 1
            continue
        if np.ptp(local[keep, 0]) < config.min_span:
            rejected["span"] += 1
            continue
        v = value[lo:hi][keep]
        vlo, vhi = float(v.min()), float(v.max())
        if vhi - vlo <= 1e-12 * max(1.0, abs(vhi)):
            rejected["constant"] += 1
            continue
        if vhi - vlo < config.min_range:
            rejected["range"] += 1
            continue
        idx = np.flatnonzero(keep) + lo
        origin = _rotate(corner[None, :], -angle)[0]
        windows.append(
            Window(
                trajectory_id=trajectory.id,
                variable=variable,
                units=trajectory.units.get(variable, "1"),
                index=len(windows),
                points=np.column_stack([local[keep], depth[lo:hi][keep]]),
                values=(v - vlo) / (vhi - vlo),
                value_range=(vlo, vhi),
                time_range=(times.iloc[idx[0]], times.iloc[idx[-1]]),
                rows=(int(row_ids[idx[0]]), int(row_ids[idx[-1]]) + 1),
                crs=crs,
                angle=float(angle),
                corner=(float(origin[0]), float(origin[1])),
            )
        )
    log.info(
        "%s/%s rows %d-%d: %d windows of %.0f m, rejected %s",
        trajectory.id, variable, start, stop, len(windows), config.extent, rejected,
    )  # fmt: skip
    distinct = np.unique(np.round(xy), axis=0, return_index=True)[1]
    places = xy[np.sort(distinct)]
    gaps = np.hypot(*np.diff(places, axis=0).T) if len(places) > 1 else np.zeros(0)
    spacing = float(np.median(gaps)) if len(gaps) else 0.0
    return CutReport(tuple(windows), len(valid), rejected, len(places), spacing)
