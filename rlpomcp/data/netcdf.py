"""Every netCDF glider layout as one reader: open, recognise the layout by content, pull the samples.

Layouts, recognised by dimensions, variable names and attributes (never by folder or file name):
``seaglider-ctd`` / ``seaglider-sg`` (Seaglider basestation dives on ``ctd_data_point`` or the older
``sg_data_point``), ``og1`` (OceanGliders OG1, and Spray's lower-case variant), ``erddap-row`` (ERDDAP
tabledap ``.nc`` replies; the per-sample ``precise_*`` coordinates preferred), ``ngdac`` (IOOS NGDAC v2
profiles) and ``timeseries`` (pyglider / VOTO and bare timeseries, including a MATLAB datenum time).
A reading flagged 3 (suspect) or 4 (fail) by ``qartod_<var>_primary_flag`` or ``<VAR>_qc`` / ``<VAR>_QC``
is blanked and counted. Units are normalised to ``degC, PSU, S/m, dbar, m``. More: docs/design/data.md
("Readers")."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rlpomcp.errors import DataError

HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
#: QARTOD / IOOS / basestation flag values that blank a reading (3 suspect, 4 fail).
BAD_FLAGS = (3, 4)
#: Canonical column -> file names, most preferred first (matched case-insensitively).
NAMES: dict[str, tuple[str, ...]] = {
    "time": ("ctd_time", "precise_time", "time"),
    "latitude": ("precise_lat", "latitude", "lat"),
    "longitude": ("precise_lon", "longitude", "lon"),
    "depth": ("ctd_depth", "depth"),
    "pressure": ("ctd_pressure", "pressure", "pres"),
    "temperature": ("temperature", "temp"),
    "salinity": ("salinity", "psal"),
    "conductivity": ("conductivity", "cndc"),
    "chlorophyll": ("chlorophyll", "chla", "chlorophyll_a", "eng_wlbb2flvmt_chlsig", "eng_wlbb2f_fluorcount",
                    "wlbb2fl_sig695nm_adjusted", "wlbb2fl_sig695nm"),
}  # fmt: skip
#: CF standard names -> canonical column (used when no name matches).
STANDARD_NAMES = {
    "time": "time", "latitude": "latitude", "longitude": "longitude", "depth": "depth",
    "sea_water_pressure": "pressure", "sea_water_temperature": "temperature",
    "sea_water_practical_salinity": "salinity", "sea_water_salinity": "salinity",
    "sea_water_electrical_conductivity": "conductivity",
    "mass_concentration_of_chlorophyll_a_in_sea_water": "chlorophyll",
}  # fmt: skip
#: Sample dimensions in order of preference.
SAMPLE_DIMS = ("ctd_data_point", "sg_data_point", "n_measurements", "row", "obs", "time")
#: Unit spellings -> (canonical unit, factor to multiply by).
UNIT_FACTORS = {"ms cm-1": ("S/m", 0.1), "ms/cm": ("S/m", 0.1), "ms cm^-1": ("S/m", 0.1),
                "bar": ("dbar", 10.0), "mbar": ("dbar", 0.01), "pa": ("dbar", 1e-4)}  # fmt: skip
#: MATLAB datenum of 1970-01-01.
DATENUM_EPOCH = 719529.0


@dataclass(frozen=True)
class NcVar:
    """One variable of a netCDF file: its dimensions, attributes and a loader of its values."""

    name: str
    dims: tuple[str, ...]
    attrs: dict[str, Any]
    load: Callable[[], np.ndarray]


@dataclass(frozen=True)
class NcContent:
    """What a netCDF file holds (values loaded on demand)."""

    dims: dict[str, int]
    variables: dict[str, NcVar]
    attrs: dict[str, str]


@dataclass(frozen=True)
class NcSamples:
    """The samples pulled from one file: canonical arrays, their units and what was done to them."""

    layout: str
    ident: str
    columns: dict[str, np.ndarray]
    units: dict[str, str]
    flagged: dict[str, int]
    attrs: dict[str, str]


def text(value: Any) -> str:
    """An attribute value as text (bytes decoded, arrays joined)."""
    if isinstance(value, bytes | np.bytes_):
        return bytes(value).decode("utf-8", "replace").strip()
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "S":
            return b"".join(value.ravel().tolist()).decode("utf-8", "replace").strip()
        return " ".join(str(v) for v in value.ravel())
    return "" if value is None else str(value).strip()


def _open_classic(path: Path) -> NcContent:
    from scipy.io import netcdf_file

    nc = netcdf_file(path, "r", mmap=False)
    # scipy stores global attributes as instance attributes, so a global named "mode" would break close()
    nc.__dict__["mode"] = "r"
    try:
        dims = {k: int(v or 0) for k, v in nc.dimensions.items()}
        variables = {}
        for name, var in nc.variables.items():
            data = np.array(var.data, copy=True)
            variables[name] = NcVar(name, tuple(var.dimensions), dict(var._attributes), lambda d=data: d)
        attrs = {k: text(v) for k, v in nc._attributes.items()}
    finally:
        nc.close()
    return NcContent(dims, variables, attrs)


def _open_hdf5(path: Path) -> NcContent:
    import h5netcdf

    nc = h5netcdf.File(path, "r")
    try:
        dims = {k: int(v.size) for k, v in nc.dimensions.items()}
        variables = {}
        for name, var in nc.variables.items():
            data = np.array(var[...])
            attrs = {k: v for k, v in var.attrs.items() if not str(k).startswith("_Netcdf4")}
            variables[name] = NcVar(name, tuple(var.dimensions), attrs, lambda d=data: d)
        attrs = {k: text(v) for k, v in nc.attrs.items()}
    finally:
        nc.close()
    return NcContent(dims, variables, attrs)


def open_netcdf(path: Path) -> NcContent:
    """Read a netCDF3 (classic / 64-bit offset) or netCDF4 (HDF5) file; DataError if it is neither."""
    with path.open("rb") as f:
        magic = f.read(8)
    try:
        if magic[:3] == b"CDF":
            return _open_classic(path)
        if magic == HDF5_MAGIC:
            return _open_hdf5(path)
    except DataError:
        raise
    except Exception as exc:  # noqa: BLE001 - a damaged file may fail anywhere inside the parsers
        raise DataError(f"{path}: damaged or unreadable netCDF ({type(exc).__name__}: {exc})") from exc
    raise DataError(f"{path}: not a netCDF file (no CDF or HDF5 signature)")


def _sample_dim(nc: NcContent) -> str:
    lower = {d.lower(): d for d in nc.dims}
    named = {c for names in NAMES.values() for c in names}
    for d in SAMPLE_DIMS:
        real = lower.get(d)
        if real and any(v.dims == (real,) and v.name.lower() in named for v in nc.variables.values()):
            return real
    counts: dict[str, int] = {}
    for v in nc.variables.values():
        if len(v.dims) == 1 and v.name.lower() in named:
            counts[v.dims[0]] = counts.get(v.dims[0], 0) + 1
    if not counts:
        raise DataError("no glider variables (time, latitude, longitude, temperature...) in the file")
    return max(counts, key=lambda d: (counts[d], nc.dims.get(d, 0)))


def layout_of(nc: NcContent, dim: str) -> str:
    """Name of the layout (see the module docstring) of ``nc`` sampled along ``dim``."""
    d = dim.lower()
    if d in ("ctd_data_point", "sg_data_point"):
        return "seaglider-ctd" if d == "ctd_data_point" else "seaglider-sg"
    if d == "n_measurements":
        return "og1"
    if d == "row":
        return "erddap-row"
    if "profile_id" in nc.variables:
        return "ngdac"
    return "timeseries"


def _float(var: NcVar) -> np.ndarray:
    """Values as float64 with fill / missing values and out-of-valid-range values as NaN."""
    raw = var.load()
    if raw.dtype.kind not in "biuf":
        raise DataError(f"variable {var.name} is not numeric ({raw.dtype})")
    data = raw.astype(np.float64).ravel()
    for key in ("_FillValue", "missing_value"):
        fill = var.attrs.get(key)
        if fill is not None:
            for f in np.atleast_1d(np.asarray(fill, dtype=np.float64)):
                if np.isfinite(f):
                    data[data == f] = np.nan
    return data


def _flags(var: NcVar) -> np.ndarray:
    raw = var.load()
    if raw.dtype.kind == "S":
        out = np.full(raw.shape[0], np.nan)
        for i, b in enumerate(raw.reshape(raw.shape[0], -1)):
            s = b"".join(b.tolist()).strip()
            if s.isdigit():
                out[i] = float(s)
        return out
    return raw.astype(np.float64).ravel()


_SINCE = re.compile(r"^\s*(\w+)\s+since\s+(.+?)\s*$", re.IGNORECASE)
_UNIT_SECONDS = {"seconds": 1.0, "second": 1.0, "secs": 1.0, "s": 1.0, "minutes": 60.0,
                 "hours": 3600.0, "days": 86400.0, "milliseconds": 1e-3, "microseconds": 1e-6,
                 "nanoseconds": 1e-9}  # fmt: skip


def decode_time(values: np.ndarray, units: str, label: str) -> pd.DatetimeIndex:
    """Numeric times as UTC datetimes: CF ``<unit> since <date>``, else epoch seconds or MATLAB datenum.

    Without units, values between 500,000 and 1,000,000 are MATLAB datenums (days since year 0),
    values above 1e8 are seconds since 1970. Shapes: ``(n,) -> (n,)``.
    """
    v = np.asarray(values, dtype=np.float64)
    m = _SINCE.match(units or "")
    if m:
        scale = _UNIT_SECONDS.get(m.group(1).lower())
        if scale is None:
            raise DataError(f"{label}: time units {units!r} not understood")
        try:
            epoch = pd.Timestamp(m.group(2).replace("T", " ").replace("Z", "").strip())
        except ValueError as exc:
            raise DataError(f"{label}: time units {units!r}: bad reference date") from exc
        epoch = epoch.tz_convert("UTC") if epoch.tzinfo else epoch.tz_localize("UTC")
        seconds = v * scale + epoch.value / 1e9
    else:
        finite = v[np.isfinite(v)]
        median = float(np.median(finite)) if len(finite) else 0.0
        if 5e5 < median < 1e6:
            seconds = (v - DATENUM_EPOCH) * 86400.0
        elif median > 1e8:
            seconds = v
        else:
            raise DataError(
                f"{label}: time has no units and is neither epoch seconds nor a MATLAB datenum; "
                "add CF units (e.g. 'seconds since 1970-01-01')"
            )
    seconds = np.where(np.abs(seconds) < 1e11, seconds, np.nan)
    return pd.to_datetime(seconds, unit="s", utc=True, errors="coerce")


def _pick(nc: NcContent, dim: str) -> dict[str, NcVar]:
    """Canonical column -> the file's variable for it (preferred names, then standard names)."""
    on_dim = [v for v in nc.variables.values() if v.dims == (dim,)]
    by_lower = {v.name.lower(): v for v in on_dim}
    chosen: dict[str, NcVar] = {}
    for canon, names in NAMES.items():
        for n in names:
            if n in by_lower and by_lower[n].load().dtype.kind in "biuf":
                chosen[canon] = by_lower[n]
                break
    for v in on_dim:
        canon = STANDARD_NAMES.get(text(v.attrs.get("standard_name")).lower())
        if canon and canon not in chosen and v.load().dtype.kind in "biuf" and "qc" not in v.name.lower():
            chosen[canon] = v
    return chosen


def _flag_var(nc: NcContent, var: NcVar, dim: str) -> NcVar | None:
    for cand in (f"qartod_{var.name}_primary_flag", f"{var.name}_qc", f"{var.name}_QC"):
        flag = nc.variables.get(cand)
        if flag is not None and flag.dims[:1] == (dim,):
            return flag
    return None


def read_samples(path: Path) -> NcSamples:
    """Pull the glider samples of one netCDF file in any layout of the module docstring."""
    nc = open_netcdf(path)
    try:
        dim = _sample_dim(nc)
    except DataError as exc:
        raise DataError(f"{path}: {exc}; is this a glider file?") from exc
    layout = layout_of(nc, dim)
    chosen = _pick(nc, dim)
    columns: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    flagged: dict[str, int] = {}
    for canon, var in chosen.items():
        unit = text(var.attrs.get("units"))
        if canon == "time":
            values = _float(var)
            columns["time"] = decode_time(values, unit, f"{path}: {var.name}")
            units["time"] = "UTC"
            continue
        data = _float(var)
        factor = UNIT_FACTORS.get(unit.lower())
        if factor is not None:
            unit, k = factor
            data = data * k
        flag = _flag_var(nc, var, dim)
        if flag is not None and canon not in ("latitude", "longitude", "time"):
            bad = np.isin(_flags(flag), BAD_FLAGS) & np.isfinite(data)
            if bad.any():
                data = np.where(bad, np.nan, data)
                flagged[canon] = int(bad.sum())
        columns[canon] = data
        units[canon] = unit
    if "time" not in columns:
        raise DataError(f"{path}: no time variable on the sample dimension {dim!r} ({layout} layout)")
    if layout.startswith("seaglider"):
        m = re.match(r"p(\d{3})\d{4}", path.name)
        ident = nc.attrs.get("platform_id") or (f"SG{m.group(1)}" if m else "")
    else:
        ident = nc.attrs.get("id") or nc.attrs.get("dataset_id") or ""
    keep = ("title", "platform", "glider_name", "institution", "license", "source", "format_version")
    attrs = {k: nc.attrs[k][:200] for k in keep if nc.attrs.get(k)}
    attrs["layout"] = layout
    return NcSamples(layout, ident, columns, units, flagged, attrs)
