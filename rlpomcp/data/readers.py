"""Readers for real glider files: each gives one cleaned, tidy :class:`Trajectory`.

Three formats, as the servers and instruments write them:

* ERDDAP tabledap ``.csvp`` (IOOS Glider DAC and regional ERDDAPs): header ``name (units)``, ISO UTC
  time; given as a path (``.gz`` or not), raw bytes (gzipped or not) or text (a server reply body).
* Seaglider per-dive netCDF3 files (``p<glider><dive>.nc``), read with ``scipy.io.netcdf_file``;
  several dives of one deployment are read into one trajectory.
* netCDF4/HDF5 glider files (VOTO, OceanGliders-style), read with ``h5netcdf``.

Every reader renames variables to the canonical ``temperature, salinity, conductivity, chlorophyll``,
turns pressure into depth with ``gsw.z_from_p`` when the file has no depth, normalises units and
runs :func:`rlpomcp.data.clean.clean_table`. These readers are the only code that parses files.
"""

from __future__ import annotations

import gzip
import io
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import gsw
import numpy as np
import pandas as pd

from rlpomcp.data.clean import COORDS, VARIABLES, CleaningReport, clean_table
from rlpomcp.errors import DataError, UsageError

#: Names (or CF standard names) in files -> canonical column names.
ALIASES = {
    "time": "time", "latitude": "latitude", "lat": "latitude", "longitude": "longitude", "lon": "longitude",
    "depth": "depth", "pressure": "pressure", "pres": "pressure", "sea_water_pressure": "pressure",
    "temperature": "temperature", "temp": "temperature", "sea_water_temperature": "temperature",
    "salinity": "salinity", "psal": "salinity", "sea_water_practical_salinity": "salinity",
    "sea_water_salinity": "salinity", "conductivity": "conductivity", "cndc": "conductivity",
    "sea_water_electrical_conductivity": "conductivity", "chlorophyll": "chlorophyll",
    "chlorophyll_a": "chlorophyll", "chla": "chlorophyll", "eng_wlbb2flvmt_chlsig": "chlorophyll",
    "mass_concentration_of_chlorophyll_a_in_sea_water": "chlorophyll",
}  # fmt: skip
#: Unit spellings -> the one this package records.
UNIT_ALIASES = {
    "celsius": "degC", "degrees_celsius": "degC", "degc": "degC", "deg_c": "degC",
    "1": "PSU", "1e-3": "PSU", "psu": "PSU", "pss-78": "PSU",
    "s/m": "S/m", "s m-1": "S/m", "s m^-1": "S/m", "dbar": "dbar", "decibar": "dbar",
    "m": "m", "meters": "m", "metres": "m", "degrees_north": "degrees_north", "degrees_east": "degrees_east",
}  # fmt: skip
#: Units when a file gives none (Seaglider's raw fluorometer signal has no units attribute).
DEFAULT_UNITS = {"chlorophyll": "counts", "depth": "m", "latitude": "degrees_north",
                 "longitude": "degrees_east", "time": "UTC"}  # fmt: skip


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One deployment's cleaned samples.

    Attributes:
        id: deployment or dataset id (``whoi_406-20160902T1700``, ``SG542``...).
        table: columns ``time`` (datetime64[ns, UTC]), ``latitude``, ``longitude``, ``depth`` (m,
            positive down), then those of ``temperature, salinity, conductivity, chlorophyll`` the
            source carries (NaN where a reading was invalid); sorted by time.
        units: column -> units (``degC``, ``PSU``, ``S/m``, ``counts``, ``m``...).
        source: where it came from (a path, several paths joined by ``;``, or ``<bytes>``).
        cleaning: what cleaning dropped.
    """

    id: str
    table: pd.DataFrame
    units: dict[str, str]
    source: str
    cleaning: CleaningReport
    attrs: dict[str, str] = field(default_factory=dict)

    @cached_property
    def variables(self) -> tuple[str, ...]:
        """Variables present with at least one valid reading, in canonical order (computed once)."""
        return tuple(v for v in VARIABLES if v in self.table.columns and self.table[v].notna().any())


def _canonical_units(units: str | bytes | None, column: str) -> str:
    if isinstance(units, bytes | np.bytes_):
        units = bytes(units).decode("utf-8", "replace")
    if not units:
        return DEFAULT_UNITS.get(column, "1")
    return UNIT_ALIASES.get(str(units).strip().lower(), str(units).strip())


def _tidy(columns: dict[str, np.ndarray], units: dict[str, str], source: str) -> tuple[pd.DataFrame, dict]:
    """Canonical table from canonical-named arrays: depth from pressure, time as UTC datetimes."""
    if "depth" not in columns:
        if "pressure" not in columns or "latitude" not in columns:
            raise DataError(f"{source}: no depth and no pressure variable; cannot place samples in depth")
        p = np.asarray(columns["pressure"], dtype=np.float64)
        columns["depth"] = -gsw.z_from_p(p, np.asarray(columns["latitude"], dtype=np.float64))
        units["depth"] = "m"
    table = pd.DataFrame({k: v for k, v in columns.items() if k in (*COORDS, *VARIABLES)})
    if not pd.api.types.is_datetime64_any_dtype(table.get("time")):
        if "time" not in table:
            raise DataError(f"{source}: no time variable")
        seconds = np.asarray(table["time"], np.float64)
        table["time"] = pd.to_datetime(seconds, unit="s", utc=True, errors="coerce")
    elif table["time"].dt.tz is None:
        table["time"] = table["time"].dt.tz_localize("UTC")
    table["time"] = table["time"].astype("datetime64[ns, UTC]")
    kept = {c: units.get(c, DEFAULT_UNITS.get(c, "1")) for c in table.columns}
    kept["time"] = "UTC"
    return table, kept


def _finish(ident: str, columns: dict, units: dict, source: str, attrs: dict | None = None) -> Trajectory:
    table, units = _tidy(columns, units, source)
    table, report = clean_table(table, source)
    units = {c: units[c] for c in table.columns}
    return Trajectory(ident, table, units, source, report, dict(attrs or {}))


def _text_of(source: str | Path | bytes) -> tuple[str, str]:
    """Text of an ERDDAP reply given as a path, bytes (gzip or plain) or text; and a label for it."""
    if isinstance(source, bytes | bytearray):
        raw = bytes(source)
        return (gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw).decode("utf-8"), "<bytes>"
    if isinstance(source, Path) or ("\n" not in source and len(source) < 4096):
        path = Path(source)
        if not path.is_file():
            raise UsageError(f"{path}: no such file; give an ERDDAP .csvp file, or the reply text or bytes")
        raw = path.read_bytes()
        return (gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw).decode("utf-8"), str(path)
    return source, "<text>"


_HEADER = re.compile(r"^\s*(.*?)\s*\((.*)\)\s*$")


def read_erddap_csv(source: str | Path | bytes, dataset_id: str | None = None) -> Trajectory:
    """Read an ERDDAP tabledap ``.csvp`` reply (header ``name (units)``) into a cleaned trajectory.

    ``dataset_id`` names the trajectory; by default the file name up to its first ``.``.
    """
    text, label = _text_of(source)
    try:
        frame = pd.read_csv(io.StringIO(text), na_values=["NaN", "nan", ""])
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise DataError(f"{label}: not an ERDDAP .csvp table ({exc}); ask the server for .csvp") from exc
    columns: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for header in frame.columns:
        m = _HEADER.match(str(header))
        name, unit = (m.group(1), m.group(2)) if m else (str(header).strip(), "")
        canon = ALIASES.get(name.lower())
        if canon is None or canon in columns:
            continue
        if canon == "time":
            columns[canon] = pd.to_datetime(frame[header], utc=True, errors="coerce")
        else:
            columns[canon] = pd.to_numeric(frame[header], errors="coerce").to_numpy(dtype=np.float64)
        units[canon] = _canonical_units(unit, canon)
    if dataset_id is None:
        dataset_id = Path(label).name.split(".")[0] if label not in ("<bytes>", "<text>") else "erddap"
    return _finish(dataset_id, columns, units, label)


def _nc3_array(var: Any) -> np.ndarray:
    """A netCDF3 variable as float64 with its fill value as NaN. Shapes: returns ``(n,)``."""
    data = np.array(var[:], dtype=np.float64)
    fill = var._attributes.get("_FillValue", var._attributes.get("missing_value"))
    if fill is not None and np.isfinite(fill):
        data[data == float(fill)] = np.nan
    return data


def read_seaglider_nc(paths: str | Path | Sequence[str | Path]) -> Trajectory:
    """Read one or several Seaglider dive files (netCDF3) of one deployment into one trajectory.

    Uses ``latitude, longitude, depth, time, temperature, salinity, conductivity`` and the chlorophyll
    fluorescence signal ``eng_wlbb2flvmt_Chlsig`` (raw counts). The id is the ``platform_id`` attribute.
    """
    from scipy.io import netcdf_file

    path_list = [Path(paths)] if isinstance(paths, str | Path) else [Path(p) for p in paths]
    if not path_list:
        raise UsageError("read_seaglider_nc needs at least one dive file")
    dives: list[pd.DataFrame] = []
    units: dict[str, str] = {}
    ident = ""
    for path in sorted(path_list):
        if not path.is_file():
            raise UsageError(f"{path}: no such Seaglider dive file")
        try:
            nc = netcdf_file(path, "r", mmap=False)
        except (TypeError, ValueError, OSError) as exc:
            raise DataError(f"{path}: not a netCDF3 Seaglider file ({exc})") from exc
        with nc:
            ident = ident or _decode(nc._attributes.get("platform_id")) or path.stem[:4]
            dive = {}
            for name, var in nc.variables.items():
                canon = ALIASES.get(name.lower())
                if canon is None or canon in dive or var.dimensions != ("sg_data_point",):
                    continue
                dive[canon] = _nc3_array(var)
                units.setdefault(canon, _canonical_units(var._attributes.get("units"), canon))
        dives.append(pd.DataFrame(dive))
    merged = pd.concat(dives, ignore_index=True)
    columns = {c: merged[c].to_numpy() for c in merged.columns}
    return _finish(ident, columns, units, ";".join(str(p) for p in sorted(path_list)))


def _decode(value: Any) -> str:
    if isinstance(value, bytes | np.bytes_):
        return bytes(value).decode("utf-8", "replace").strip()
    return str(value).strip() if value is not None else ""


def read_netcdf4(path: str | Path) -> Trajectory:
    """Read a netCDF4/HDF5 glider file (one ``time`` dimension, VOTO / OceanGliders style).

    The id is the ``id`` global attribute (``dataset_id`` if absent, else the file stem).
    """
    import h5netcdf

    path = Path(path)
    if not path.is_file():
        raise UsageError(f"{path}: no such netCDF4 file")
    try:
        nc = h5netcdf.File(path, "r")
    except OSError as exc:
        raise DataError(f"{path}: not a netCDF4/HDF5 file ({exc})") from exc
    columns: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    with nc:
        ident = _decode(nc.attrs.get("id")) or _decode(nc.attrs.get("dataset_id")) or path.stem
        candidates = []
        for name, var in nc.variables.items():
            canon = ALIASES.get(name.lower()) or ALIASES.get(_decode(var.attrs.get("standard_name")).lower())
            if canon is not None and var.ndim == 1:
                candidates.append((canon != ALIASES.get(name.lower()), canon, name, var))
        for _, canon, _name, var in sorted(candidates, key=lambda c: c[0]):
            if canon in columns:
                continue
            data = np.array(var[:], dtype=np.float64)
            fill = var.attrs.get("_FillValue")
            if fill is not None and np.isfinite(fill):
                data[data == float(fill)] = np.nan
            columns[canon] = data
            units[canon] = _canonical_units(var.attrs.get("units"), canon)
        attrs = {k: _decode(nc.attrs[k]) for k in ("title", "platform", "glider_name") if k in nc.attrs}
    return _finish(ident, columns, units, str(path), attrs)


def read_trajectory(path: str | Path) -> Trajectory:
    """Read any supported file (or a folder of Seaglider dives), choosing the reader from its content."""
    path = Path(path)
    if path.is_dir():
        dives = sorted(path.glob("*.nc"))
        if not dives:
            raise UsageError(f"{path}: a folder of Seaglider dives needs .nc files in it")
        return read_seaglider_nc(dives)
    if not path.is_file():
        raise UsageError(f"{path}: no such file")
    with path.open("rb") as f:
        magic = f.read(8)
    if magic[:3] == b"CDF":
        return read_seaglider_nc(path)
    if magic[:8] == b"\x89HDF\r\n\x1a\n":
        return read_netcdf4(path)
    if magic[:2] == b"\x1f\x8b" or path.suffix.lower() in (".csv", ".csvp", ".txt"):
        return read_erddap_csv(path)
    raise UsageError(f"{path}: unknown format; give an ERDDAP .csvp(.gz), a Seaglider .nc or a netCDF4 file")
