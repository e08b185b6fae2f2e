"""Quality filtering of trajectories: the automated form of the paper's manual review.

Three levels, every threshold in :class:`QualityConfig`: :func:`filter_rows` drops rows shallower than
``min_depth_m`` or with salinity below ``min_salinity`` when a dataset lands; :func:`assess` keeps a
trajectory that is big enough (rows, duration, extent) and cuts it into segments at long gaps in time or
distance instead of rejecting it; a window whose value range is below ``min_range_<variable>`` is
rejected (:mod:`rlpomcp.data.windows`). Every measured value and every reason is in a
:class:`QualityVerdict`; a person's reject list (one dataset id a line, ``#`` starts a comment) overrules
the filter. Why each rule: docs/design/data.md ("Quality")."""

from __future__ import annotations

import hashlib
import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

log = logging.getLogger(__name__)

#: Mean Earth radius used for great-circle distances, km.
EARTH_RADIUS_KM = 6371.0088

REJECT_LIST_HEADER = (
    "# Datasets rejected by a person after `rlpomcp data review`; the quality filter honours this list.\n"
    "# One dataset id a line; text after '#' is a comment (say why).\n"
)


@dataclass(frozen=True)
class QualityConfig:
    """Thresholds a trajectory must meet to enter the training corpus."""

    min_rows: int = 500
    """Fewest valid samples (rows with time, position and at least one variable)."""
    min_duration_h: float = 2.0
    """Shortest span from first to last sample, hours."""
    min_extent_km: float = 1.0
    """Smallest diagonal of the track's latitude/longitude bounding box, km (a window is about 1 km)."""
    max_time_gap_h: float = 12.0
    """A longer time between consecutive samples starts a new segment, hours."""
    max_distance_gap_km: float = 10.0
    """A longer great-circle jump between consecutive samples starts a new segment, km."""
    min_depth_m: float = 0.5
    """Rows shallower than this are dropped (in air or at the surface), metres."""
    min_salinity: float = 2.0
    """Rows with a salinity below this are dropped (cell out of the water); 0 keeps them (fresh water)."""
    min_range_temperature: float = 0.1
    """Smallest value range of a temperature window, degC."""
    min_range_salinity: float = 0.02
    """Smallest value range of a salinity window, PSU."""
    min_range_conductivity: float = 0.01
    """Smallest value range of a conductivity window, S/m."""
    min_range_chlorophyll: float = 0.05
    """Smallest value range of a chlorophyll window, in the deployment's units."""

    def min_range(self, variable: str) -> float:
        """The smallest window value range of ``variable`` (0 for an unknown variable)."""
        return float(getattr(self, f"min_range_{variable}", 0.0))

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if value < 0 and name != "min_depth_m":
                raise ValueError(f"quality threshold {name} must be >= 0, got {value}")


@dataclass
class QualityVerdict:
    """The filter's decision on one trajectory, with what it measured."""

    kept: bool
    """True when every threshold is met and no person rejected the dataset."""
    reasons: list[str] = field(default_factory=list)
    """Why it was rejected (empty when kept), one short phrase per failed check."""
    metrics: dict[str, float] = field(default_factory=dict)
    """rows, duration_h, extent_km, max_time_gap_h, max_distance_gap_km, segments."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (as stored in the manifest)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> QualityVerdict:
        """Inverse of :meth:`to_dict`."""
        return cls(
            kept=bool(d["kept"]), reasons=list(d.get("reasons", [])), metrics=dict(d.get("metrics", {}))
        )


def haversine_km(lat1: np.ndarray, lon1: np.ndarray, lat2: np.ndarray, lon2: np.ndarray) -> np.ndarray:
    """Great-circle distance between point pairs, km.

    Shapes:
        lat1, lon1, lat2, lon2: ``(n,)`` degrees (broadcastable); returns ``(n,)``.
    """
    p1, p2 = np.radians(lat1), np.radians(lat2)
    dphi, dlam = p2 - p1, np.radians(np.asarray(lon2) - np.asarray(lon1))
    a = np.sin(dphi / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dlam / 2) ** 2
    return 2 * EARTH_RADIUS_KM * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))


def track_metrics(table: pd.DataFrame) -> dict[str, float]:
    """Measure the size and continuity of one trajectory table.

    Rows lacking time or position are ignored; the rest are ordered by time.

    Shapes:
        table: ``(n, k)`` with columns ``time`` (UTC), ``latitude``, ``longitude``.
    """
    t = table.dropna(subset=["time", "latitude", "longitude"]).sort_values("time", kind="stable")
    n = len(t)
    if n < 2:
        return {
            "rows": float(n),
            "duration_h": 0.0,
            "extent_km": 0.0,
            "max_time_gap_h": 0.0,
            "max_distance_gap_km": 0.0,
        }
    times = pd.to_datetime(t["time"], utc=True)
    secs = (times - times.iloc[0]).dt.total_seconds().to_numpy()
    lat, lon = t["latitude"].to_numpy(float), t["longitude"].to_numpy(float)
    steps = haversine_km(lat[:-1], lon[:-1], lat[1:], lon[1:])
    extent = haversine_km(
        np.array([lat.min()]), np.array([lon.min()]), np.array([lat.max()]), np.array([lon.max()])
    )
    return {
        "rows": float(n),
        "duration_h": float((secs[-1] - secs[0]) / 3600.0),
        "extent_km": float(extent[0]),
        "max_time_gap_h": float(np.max(np.diff(secs)) / 3600.0),
        "max_distance_gap_km": float(np.max(steps)),
    }


def rules_fingerprint() -> str:
    """Fingerprint of the rules that decide what lands in a store (this module's source, sha256, 16 hex).

    Any edit of the module changes it, which lands the shipped datasets of an existing store again
    (seconds); a missed rebuild would silently plan on what older rules kept.
    """
    return hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]


def assess(
    table: pd.DataFrame,
    config: QualityConfig | None = None,
    *,
    dataset_id: str | None = None,
    reject_list: dict[str, str] | None = None,
) -> QualityVerdict:
    """Apply the thresholds of ``config`` (and the person's reject list) to one trajectory table.

    Shapes:
        table: ``(n, k)`` with columns ``time``, ``latitude``, ``longitude``.
    """
    cfg = config or QualityConfig()
    m = track_metrics(table)
    reasons: list[str] = []
    if m["rows"] < cfg.min_rows:
        reasons.append(f"rows {m['rows']:.0f} < {cfg.min_rows}")
    if m["duration_h"] < cfg.min_duration_h:
        reasons.append(f"duration {m['duration_h']:.2f} h < {cfg.min_duration_h:g} h")
    if m["extent_km"] < cfg.min_extent_km:
        reasons.append(f"extent {m['extent_km']:.2f} km < {cfg.min_extent_km:g} km")
    m["segments"] = float(count_segments(table, cfg))
    if dataset_id is not None and reject_list and dataset_id in reject_list:
        why = reject_list[dataset_id]
        reasons.append(f"on the reject list{': ' + why if why else ''}")
    return QualityVerdict(kept=not reasons, reasons=reasons, metrics=m)


def segment_starts(table: pd.DataFrame, config: QualityConfig | None = None) -> np.ndarray:
    """Row numbers where a new segment begins (0 first): after a gap in time or distance.

    Shapes: ``table`` ``(n, k)`` sorted by time with ``time, latitude, longitude``; returns ``(s,)``.
    """
    cfg = config or QualityConfig()
    if len(table) < 2:
        return np.array([0], dtype=np.int64)
    t = pd.to_datetime(table["time"], utc=True)
    dt_h = np.diff((t - t.iloc[0]).dt.total_seconds().to_numpy()) / 3600.0
    lat, lon = table["latitude"].to_numpy(float), table["longitude"].to_numpy(float)
    step = haversine_km(lat[:-1], lon[:-1], lat[1:], lon[1:])
    gaps = np.flatnonzero((dt_h > cfg.max_time_gap_h) | (step > cfg.max_distance_gap_km)) + 1
    return np.concatenate([[0], gaps]).astype(np.int64)


def count_segments(table: pd.DataFrame, config: QualityConfig | None = None) -> int:
    """How many segments the gaps cut ``table`` into (see :func:`segment_starts`)."""
    return len(segment_starts(table.sort_values("time", kind="stable"), config))


def filter_rows(
    table: pd.DataFrame, config: QualityConfig | None = None
) -> tuple[pd.DataFrame, dict[str, int]]:
    """Drop in-air and surface rows (module docstring); returns the kept rows and a count per rule.

    Shapes: ``table`` ``(n, k)`` with ``depth`` and optionally ``salinity``; returns ``(m, k)``.
    """
    cfg = config or QualityConfig()
    depth = table["depth"].to_numpy(dtype=np.float64)
    shallow = depth < cfg.min_depth_m
    fresh = np.zeros(len(table), dtype=bool)
    if "salinity" in table.columns and cfg.min_salinity > 0:
        sal = table["salinity"].to_numpy(dtype=np.float64)
        fresh = np.isfinite(sal) & (sal < cfg.min_salinity) & ~shallow
    drop = shallow | fresh
    counts = {"shallower_than_min_depth": int(shallow.sum()), "salinity_below_min": int(fresh.sum())}
    return table.loc[~drop].reset_index(drop=True), counts


def honour_reject_list(
    verdict: QualityVerdict, dataset_id: str, reject_list: dict[str, str]
) -> QualityVerdict:
    """Re-decide a stored verdict against the current reject list (metrics and thresholds unchanged)."""
    reasons = [r for r in verdict.reasons if not r.startswith("on the reject list")]
    if dataset_id in reject_list:
        why = reject_list[dataset_id]
        reasons.append(f"on the reject list{': ' + why if why else ''}")
    return QualityVerdict(kept=not reasons, reasons=reasons, metrics=dict(verdict.metrics))


def read_reject_list(path: Path) -> dict[str, str]:
    """Parse a reject list file into ``{dataset_id: reason}``; a missing file is an empty list."""
    if not path.exists():
        return {}
    out: dict[str, str] = {}
    for lineno, raw in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        body, _, comment = raw.partition("#")
        words = body.split()
        if not words:
            continue
        if len(words) > 1:
            log.warning(
                "%s:%d: more than one word before '#', taking %r as the dataset id", path, lineno, words[0]
            )
        out[words[0]] = comment.strip()
    return out


def write_reject_list(path: Path, entries: dict[str, str]) -> None:
    """Write ``{dataset_id: reason}`` as a reject list (header comment first), atomically."""
    lines = [REJECT_LIST_HEADER]
    lines += [f"{ds}  # {why}\n" if why else f"{ds}\n" for ds, why in sorted(entries.items())]
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(lines), encoding="utf-8")
    tmp.replace(path)
