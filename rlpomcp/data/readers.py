"""Readers for real glider files: each gives one cleaned, tidy :class:`Trajectory`.

Formats are recognised by content (:func:`detect_format`), never by folder: netCDF in every glider layout
(:mod:`rlpomcp.data.netcdf`), ERDDAP tabledap ``.csvp`` / ``.csv`` (a path, bytes or a reply body, gzipped
or not), plain CSV with known or mapped column names (``columns=``, ``data ingest --columns``), and raw
glider logs read a deployment at a time (:func:`read_raw`: :mod:`rlpomcp.data.slocum`,
:mod:`rlpomcp.data.seaexplorer`; a defective file is skipped and named in a :class:`FileProblem`).
Every reader gives the canonical variables (``temperature, salinity, conductivity, chlorophyll``), depth
from pressure (``gsw.z_from_p``) when the file has none and normalised units, and runs
:func:`rlpomcp.data.clean.clean_table`. These readers are the only code that parses files; malformed
input is a one-line :class:`~rlpomcp.errors.DataError` naming the file. More: docs/design/data.md."""

from __future__ import annotations

import gzip
import io
import re
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, NamedTuple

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
    "mass_concentration_of_chlorophyll_a_in_sea_water": "chlorophyll", "chl_fluor": "chlorophyll",
    "time_utc": "time", "depth_m": "depth", "pressure_dbar": "pressure", "temperature_c": "temperature",
    "temp_c": "temperature", "salinity_psu": "salinity", "conductivity_s_m": "conductivity",
}  # fmt: skip
#: Unit spellings -> the one this package records.
UNIT_ALIASES = {
    "celsius": "degC", "degrees_celsius": "degC", "degree_celsius": "degC", "degc": "degC", "deg_c": "degC",
    "s.m-1": "S/m",
    "1": "PSU", "1e-3": "PSU", "psu": "PSU", "pss-78": "PSU",
    "s/m": "S/m", "s m-1": "S/m", "s m^-1": "S/m", "dbar": "dbar", "decibar": "dbar",
    "m": "m", "meters": "m", "metres": "m", "degrees_north": "degrees_north", "degrees_east": "degrees_east",
    "degree_north": "degrees_north", "degree_east": "degrees_east", "degree_c": "degC",
    "mg m-3": "mg m-3", "ug l-1": "mg m-3", "ug/l": "mg m-3", "mg/m^3": "mg m-3",
}  # fmt: skip
#: Units of a plain CSV column named ``<variable>_<suffix>`` (``temperature_C``, ``depth_m``).
SUFFIX_UNITS = {"temperature_c": "degC", "temp_c": "degC", "salinity_psu": "PSU", "depth_m": "m",
                "pressure_dbar": "dbar", "conductivity_s_m": "S/m"}  # fmt: skip
#: Units when a file gives none (Seaglider's raw fluorometer signal has no units attribute).
DEFAULT_UNITS = {"chlorophyll": "counts", "depth": "m", "latitude": "degrees_north",
                 "longitude": "degrees_east", "time": "UTC", "temperature": "degC", "salinity": "PSU",
                 "pressure": "dbar"}  # fmt: skip
#: Conductivity above this with no units is mS/cm (sea water is 2-7 S/m, 20-70 mS/cm).
CONDUCTIVITY_MS_CM_ABOVE = 10.0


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


class FileProblem(NamedTuple):
    """A file of a deployment that was skipped, or only partly read, and why (one line)."""

    path: str
    problem: str
    skipped: bool
    """True: nothing of the file was used; False: some of its records were dropped."""


class RawRead(NamedTuple):
    """A deployment read from its raw logs, and the problems met in its files."""

    trajectory: Trajectory
    problems: tuple[FileProblem, ...]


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
    if "conductivity" in columns and units.get("conductivity") in (None, "", "1"):
        c = np.asarray(columns["conductivity"], dtype=np.float64)
        finite = c[np.isfinite(c) & (c != 0)]
        if len(finite) and np.median(finite) > CONDUCTIVITY_MS_CM_ABOVE:
            columns["conductivity"] = c * 0.1
            attrs = {**(attrs or {}), "conductivity_units": "no units, values of mS/cm: converted to S/m"}
        units["conductivity"] = "S/m"
    units = {k: _canonical_units(v, k) for k, v in units.items()}
    table, units = _tidy(columns, units, source)
    table, report = clean_table(table, source)
    units = {c: units[c] for c in table.columns}
    return Trajectory(ident, table, units, source, report, dict(attrs or {}))


def finish_columns(
    ident: str, columns: dict, units: dict, source: str, attrs: dict | None = None
) -> Trajectory:
    """A cleaned trajectory from canonical-named arrays (``time`` as epoch seconds or datetimes).

    Shapes: every column ``(n,)``.
    """
    return _finish(ident, columns, units, source, attrs)


def _text_of(source: str | Path | bytes) -> tuple[str, str]:
    """Text of a CSV given as a path, bytes (gzip or plain) or text; and a label for it."""
    if isinstance(source, bytes | bytearray):
        return _decode_bytes(bytes(source), "<bytes>"), "<bytes>"
    if isinstance(source, Path) or ("\n" not in source and len(source) < 4096):
        path = Path(source)
        if not path.is_file():
            raise UsageError(f"{path}: no such file; give an ERDDAP .csvp file, or the reply text or bytes")
        return _decode_bytes(path.read_bytes(), str(path)), str(path)
    return source, "<text>"


def _decode_bytes(raw: bytes, label: str) -> str:
    try:
        body = gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw
        return body.decode("utf-8")
    except (OSError, EOFError, UnicodeDecodeError, zlib.error) as exc:
        raise DataError(f"{label}: not a readable text table ({type(exc).__name__}); give CSV text") from exc


_HEADER = re.compile(r"^\s*(.*?)\s*\((.*)\)\s*$")


def _frame(text: str, label: str, header: int | list[int] = 0) -> pd.DataFrame:
    try:
        return pd.read_csv(io.StringIO(text), na_values=["NaN", "nan", ""], header=header, low_memory=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError, IndexError) as exc:
        raise DataError(f"{label}: not a CSV table ({str(exc).splitlines()[0][:120]})") from exc


def _columns_from(frame: pd.DataFrame, named: list[tuple[str, str, str]], label: str) -> tuple[dict, dict]:
    """Canonical arrays from ``(frame column, canonical name, units)`` triples."""
    columns: dict[str, Any] = {}
    units: dict[str, str] = {}
    for header, canon, unit in named:
        if canon in columns:
            continue
        col = frame[header]
        if canon == "time":
            numeric = pd.to_numeric(col, errors="coerce")
            if numeric.notna().mean() > 0.9:
                from rlpomcp.data.netcdf import decode_time

                since = unit if "since" in unit else ""
                columns[canon] = decode_time(numeric.to_numpy(np.float64), since, label)
            else:
                columns[canon] = pd.to_datetime(col, utc=True, errors="coerce", format="mixed")
        else:
            columns[canon] = pd.to_numeric(col, errors="coerce").to_numpy(dtype=np.float64)
        units[canon] = unit
    return columns, units


def read_erddap_csv(source: str | Path | bytes, dataset_id: str | None = None) -> Trajectory:
    """Read an ERDDAP tabledap ``.csvp`` (``name (units)``) or ``.csv`` (a units row) reply.

    ``dataset_id`` names the trajectory; by default the file name up to its first ``.``.
    """
    text, label = _text_of(source)
    first = text.split("\n", 2)
    frame = _frame(text, label)
    named = []
    if len(first) > 1 and not any(_HEADER.match(str(h)) for h in frame.columns) and _is_units_row(frame):
        unit_row = frame.iloc[0]
        frame = frame.iloc[1:].reset_index(drop=True)
        for header in frame.columns:
            canon = ALIASES.get(str(header).strip().lower())
            if canon is not None:
                named.append((header, canon, "" if pd.isna(unit_row[header]) else str(unit_row[header])))
    else:
        for header in frame.columns:
            m = _HEADER.match(str(header))
            name, unit = (m.group(1), m.group(2)) if m else (str(header).strip(), "")
            canon = ALIASES.get(name.lower())
            if canon is not None:
                named.append((header, canon, SUFFIX_UNITS.get(name.lower(), unit)))
    columns, units = _columns_from(frame, named, label)
    if dataset_id is None:
        dataset_id = Path(label).name.split(".")[0] if label not in ("<bytes>", "<text>") else "erddap"
    return _finish(dataset_id, columns, units, label)


def _is_units_row(frame: pd.DataFrame) -> bool:
    """True when the first data row is ERDDAP's units row (``UTC``, ``degrees_north``...)."""
    if frame.empty:
        return False
    row = [str(v).strip() for v in frame.iloc[0].tolist()]
    return any(v in ("UTC", "degrees_north", "degrees_east") for v in row)


def parse_column_map(text: str) -> dict[str, str]:
    """``canonical=file_column,...`` (``data ingest --columns``) as a dict; UsageError naming bad items."""
    known = (*COORDS, "pressure", *VARIABLES)
    out = {}
    for item in text.split(","):
        canon, sep, col = (p.strip() for p in item.partition("="))
        if not sep or not col or canon not in known:
            raise UsageError(f"--columns {item!r}: want NAME=COLUMN with NAME one of {', '.join(known)}")
        out[canon] = col
    return out


def read_csv_mapped(path: str | Path, columns: dict[str, str], dataset_id: str | None = None) -> Trajectory:
    """Read a plain CSV whose columns ``columns`` names (canonical -> file column).

    Time may be ISO text, epoch seconds or a MATLAB datenum; depth comes from pressure if not mapped.
    """
    text, label = _text_of(Path(path))
    frame = _frame(text, label)
    missing = [c for c in columns.values() if c not in frame.columns]
    if missing:
        have = ", ".join(map(str, frame.columns))
        raise UsageError(f"{label}: no column {', '.join(missing)}; it has {have}")
    named = [(col, canon, DEFAULT_UNITS.get(canon, "")) for canon, col in columns.items()]
    cols, units = _columns_from(frame, named, label)
    return _finish(dataset_id or Path(label).name.split(".")[0], cols, units, label)


def read_netcdf(paths: str | Path | Sequence[str | Path]) -> Trajectory:
    """Read one or several netCDF files of one platform (any layout of :mod:`.netcdf`) into one trajectory.

    The id is the file's ``id`` attribute (Seaglider: ``platform_id``, else ``SG<NNN>`` from the name).
    """
    from rlpomcp.data.netcdf import read_samples

    path_list = [Path(paths)] if isinstance(paths, str | Path) else [Path(p) for p in paths]
    if not path_list:
        raise UsageError("reading netCDF needs at least one file")
    parts, units, flagged, attrs, ident = [], {}, {}, {}, ""
    for path in sorted(path_list):
        if not path.is_file():
            raise UsageError(f"{path}: no such file")
        s = read_samples(path)
        ident = ident or s.ident
        frame = pd.DataFrame({k: v for k, v in s.columns.items() if k != "time"})
        frame.insert(0, "time", pd.DatetimeIndex(s.columns["time"]).astype("datetime64[ns, UTC]"))
        parts.append(frame)
        for k, u in s.units.items():
            units.setdefault(k, u)
        for k, n in s.flagged.items():
            flagged[k] = flagged.get(k, 0) + n
        attrs = attrs or dict(s.attrs)
    merged = pd.concat(parts, ignore_index=True)
    if flagged:
        attrs["qartod_blanked"] = ", ".join(f"{k} {n}" for k, n in sorted(flagged.items()))
    columns = {c: merged[c] if c == "time" else merged[c].to_numpy() for c in merged.columns}
    label = ";".join(str(p) for p in sorted(path_list))
    return _finish(ident or path_list[0].stem, columns, units, label, attrs)


def read_seaglider_nc(paths: str | Path | Sequence[str | Path]) -> Trajectory:
    """Seaglider basestation dive files of one deployment as one trajectory (see :func:`read_netcdf`)."""
    return read_netcdf(paths)


def read_netcdf4(path: str | Path) -> Trajectory:
    """A netCDF4/HDF5 glider file (VOTO, OG1...) as one trajectory (see :func:`read_netcdf`)."""
    return read_netcdf(path)


#: Format names :func:`detect_format` returns.
FORMATS = ("netcdf", "erddap-csv", "csv", "slocum-binary", "slocum-ascii", "seaexplorer", "slocum-cache")
#: Formats whose files are read a deployment at a time (:func:`read_raw`).
RAW_FORMATS = ("slocum-binary", "slocum-ascii", "seaexplorer")
_UNKNOWN = ("unknown format; give a netCDF, ERDDAP .csvp/.csv, CSV, Slocum (.sbd/.tbd/.dbd/.ebd/.dcd/.ecd, "
            "DBD_ASC) or SeaExplorer log file")  # fmt: skip


def detect_format(path: Path) -> str:
    """The format of a file from its bytes: one of :data:`FORMATS` (``slocum-cache``: a sensor-list
    ``.cac`` file, read with the binaries it describes). DataError for anything else."""
    from rlpomcp.data.seaexplorer import seaexplorer_kind
    from rlpomcp.data.slocum import slocum_kind

    with path.open("rb") as f:
        head = f.read(4096)
    if not head:
        raise DataError(f"{path}: an empty file")
    if head[:3] == b"CDF" or head[:8] == b"\x89HDF\r\n\x1a\n":
        return "netcdf"
    kind = slocum_kind(head, path)
    if kind is not None:
        return "slocum-ascii" if kind == "ascii" else "slocum-binary"
    if head[:2] == b"\x1f\x8b":
        try:
            with gzip.open(path, "rb") as g:
                head = g.read(4096)
        except (OSError, EOFError, zlib.error) as exc:
            raise DataError(f"{path}: damaged gzip file ({exc})") from exc
    if seaexplorer_kind(head) is not None:
        return "seaexplorer"
    if re.fullmatch(r"\.[a-z][bc]d", path.suffix.lower()):
        raise DataError(f"{path}: named like a Slocum file but not a valid DBD file (no dbd_label header)")
    if head.startswith(b"s: T ") or head.startswith(b"s: F "):
        return "slocum-cache"
    try:
        lines = head.decode("utf-8").splitlines()
    except UnicodeDecodeError:
        raise DataError(f"{path}: {_UNKNOWN}") from None
    if not lines or "," not in lines[0] or (len(lines) > 2 and not _same_width(lines[0], lines[1])):
        raise DataError(f"{path}: {_UNKNOWN}")
    if _HEADER.match(lines[0].split(",")[0]) or (len(lines) > 1 and "UTC" in lines[1].split(",")):
        return "erddap-csv"
    return "csv"


def _same_width(header: str, row: str) -> bool:
    """True when a CSV header and its next line have as many fields (prose with a comma has not)."""
    import csv

    a, b = (next(csv.reader([line]), []) for line in (header, row))
    return len(a) == len(b)


def _is_netcdf(path: Path) -> bool:
    with path.open("rb") as f:
        head = f.read(8)
    return head[:3] == b"CDF" or head == b"\x89HDF\r\n\x1a\n"


def read_raw(
    fmt: str, paths: Sequence[Path], *, cache_dir: Path | None = None, dataset_id: str | None = None
) -> RawRead:
    """A deployment's raw logs of one format of :data:`RAW_FORMATS` read together (flight and science
    files joined, navigation and payload joined); ``cache_dir`` is the Slocum sensor-list cache folder
    (default: found beside the files, :func:`rlpomcp.data.slocum.find_cache_dir`)."""
    from rlpomcp.data.seaexplorer import read_seaexplorer
    from rlpomcp.data.slocum import read_dbd_ascii, read_slocum_binary

    if fmt == "slocum-binary":
        return read_slocum_binary(paths, cache_dir, dataset_id)
    if fmt == "slocum-ascii":
        return read_dbd_ascii(paths, dataset_id)
    if fmt == "seaexplorer":
        return read_seaexplorer(paths, dataset_id)
    raise UsageError(f"read_raw: format {fmt!r} is not one of {', '.join(RAW_FORMATS)}")


def read_trajectory(path: str | Path, columns: dict[str, str] | None = None) -> Trajectory:
    """Read any supported file (or a folder of one platform's files), choosing the reader from its content."""
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.is_file() and not p.name.startswith("."))
        ncs = [p for p in files if _is_netcdf(p)]
        if not ncs:
            raise UsageError(f"{path}: a folder of dives needs netCDF files in it")
        return read_netcdf(ncs)
    if not path.is_file():
        raise UsageError(f"{path}: no such file")
    if columns:
        return read_csv_mapped(path, columns)
    fmt = detect_format(path)
    if fmt == "netcdf":
        return read_netcdf(path)
    if fmt in RAW_FORMATS:
        return read_raw(fmt, [path]).trajectory
    if fmt == "slocum-cache":
        raise DataError(
            f"{path}: a Slocum sensor-list cache file; ingest the .sbd/.tbd/... files it describes"
        )
    return read_erddap_csv(path)
