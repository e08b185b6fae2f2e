"""Slocum glider files as the glider writes them: Dinkum binaries (through ``dbdreader``) and DBD_ASC text.

Formats, recognised by content (:func:`slocum_kind`): binary ``.sbd/.tbd``, ``.dbd/.ebd``, ``.mbd/.nbd``
(each needs its sensor-list cache, found with :func:`find_cache_dir`), LZ4-compressed ``.dcd/.ecd`` (and
``.scd/.tcd``), and DBD_ASC text from ``dbd2asc`` (NMEA coordinates converted by :func:`nmea_to_degrees`).
Flight files give positions (and ``m_depth``), science files the CTD and chlorophyll
(:data:`CHLOROPHYLL_SENSORS`): one row per science time, depth from the CTD pressure, salinity from
``gsw.SP_from_C``. Positions are the valid GPS fixes linearly interpolated in time (the IOOS Glider DAC
convention, as GUTILS' ``interpolate_gps``); dead-reckoned ``m_lat`` / ``m_lon`` only with fewer than two
fixes. A defective file or corrupt timestamps never stop the rest: each is one :class:`FileProblem`.
Sensor names, units and the reasons: docs/design/data.md ("Raw glider logs")."""

from __future__ import annotations

import logging
import re
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path

import gsw
import numpy as np

from rlpomcp.data.readers import FileProblem, RawRead, Trajectory, finish_columns
from rlpomcp.errors import DataError, UsageError

log = logging.getLogger(__name__)

ASCII_LABEL = b"dbd_label: DBD_ASC(dinkum_binary_data_ascii)file"
#: Chlorophyll sensors of the Slocum science bay, in the order they are preferred.
CHLOROPHYLL_SENSORS = ("sci_flbbcd_chlor_units", "sci_bbfl2s_chlor_scaled", "sci_flbb_chlor_units",
                       "sci_flntu_chlor_units", "sci_flur_chlor_units")  # fmt: skip
SCIENCE_SENSORS = ("sci_water_temp", "sci_water_cond", "sci_water_pressure", *CHLOROPHYLL_SENSORS)
FLIGHT_SENSORS = ("m_gps_lat", "m_gps_lon", "m_lat", "m_lon", "m_depth")
#: Records timed this long before their file was opened, or after, are corrupt timestamps (seconds).
BEFORE_OPEN_S = 86_400.0
AFTER_OPEN_S = 30 * 86_400.0
_NAME = re.compile(r"^(.*?)[-_](\d{4})[-_](\d{1,3})[-_]\d+[-_]\d+")

Records = dict[str, tuple[np.ndarray, np.ndarray]]


def slocum_kind(head: bytes, path: Path | None = None) -> str | None:
    """``binary``, ``compressed`` or ``ascii`` from a file's first bytes (and, for a compressed file
    whose first block is longer than ``head``, that block read from ``path``), else None."""
    if head.startswith(b"dbd_label:") and b"DBD(dinkum_binary_data)" in head[:64]:
        return "binary"
    if head.startswith(ASCII_LABEL):
        return "ascii"
    if len(head) > 2:
        import lz4.block

        size = int.from_bytes(head[:2], "big")
        if len(head) < 2 + size and path is not None:
            with path.open("rb") as f:
                head = f.read(2 + size)
        try:
            block = lz4.block.decompress(head[2 : 2 + size], uncompressed_size=1 << 16)
        except (lz4.block.LZ4BlockError, ValueError):
            return None
        if block.startswith(b"dbd_label:") and b"DBD(dinkum_binary_data)" in block[:64]:
            return "compressed"
    return None


def nmea_to_degrees(value: np.ndarray) -> np.ndarray:
    """NMEA ``[-]DDMM.mmmm`` (degrees * 100 + minutes) to decimal degrees. Shapes: ``(n,) -> (n,)``."""
    v = np.asarray(value, dtype=np.float64)
    a = np.abs(v)
    return np.sign(v) * (np.floor(a / 100.0) + np.mod(a, 100.0) / 60.0)


def find_cache_dir(files: Sequence[Path], given: Path | None = None) -> Path | None:
    """The sensor-list cache folder: ``given``, else the first of the files' folder, its ``cac/`` or
    ``cache/``, or those beside it (``../cac``, ``../cache``) that holds ``.cac`` files."""
    if given is not None:
        if not given.is_dir():
            raise UsageError(f"--cache {given}: no such folder; give the folder of the .cac files")
        return given
    for folder in sorted({f.parent for f in files}):
        for d in (folder, folder / "cac", folder / "cache", folder.parent / "cac", folder.parent / "cache"):
            if d.is_dir() and any(p.suffix.lower() == ".cac" for p in d.iterdir()):
                return d
    return None


def glider_name(label: str) -> str:
    """The glider's name from a segment name (``usf-bass-2016-252-1-0`` -> ``usf-bass``)."""
    m = _NAME.match(label)
    return m.group(1) if m else label


def _plausible(t: np.ndarray, opened: float | None) -> np.ndarray:
    ok = np.isfinite(t) & (t > 0)
    if opened:
        ok &= (t >= opened - BEFORE_OPEN_S) & (t <= opened + AFTER_OPEN_S)
    else:
        ok &= (t > 6.3e8) & (t < datetime.now(UTC).timestamp() + 86_400.0)
    return ok


def _add(records: Records, name: str, t: np.ndarray, v: np.ndarray) -> None:
    t, v = np.asarray(t, np.float64), np.asarray(v, np.float64)
    if name in records:
        t0, v0 = records[name]
        t, v = np.concatenate([t0, t]), np.concatenate([v0, v])
    records[name] = (t, v)


def _read_binary_file(path: Path, cache: Path | None, flight: Records, science: Records) -> tuple[str, str]:
    """Add one binary file's records; returns (segment label, problem or '')."""
    import dbdreader

    try:
        dbd = dbdreader.DBD(str(path), cacheDir=str(cache) if cache is not None else None)
    except dbdreader.DbdError as err:
        text = " ".join(str(err).split()).replace(str(path), path.name)
        if "Cache file" in text:
            where = cache if cache is not None else "beside the files"
            text = f"its sensor-list cache file is not in {where}; give the .cac files' folder with --cache"
        raise DataError(text[:200]) from None
    except (OSError, ValueError, IndexError) as err:
        raise DataError(f"not a readable Slocum file ({type(err).__name__})") from None
    try:
        label = str(dbd.headerInfo.get("full_filename") or dbd.headerInfo.get("filename") or path.stem)
        is_science = dbd.timeVariable == "sci_m_present_time"
        wanted = [s for s in (SCIENCE_SENSORS if is_science else FLIGHT_SENSORS) if s in dbd.parameterNames]
        if not wanted:
            raise DataError("no record of a wanted sensor (" + ", ".join(SCIENCE_SENSORS if is_science
                            else FLIGHT_SENSORS) + ")")  # fmt: skip
        try:
            got = dbd.get(*wanted) if len(wanted) > 1 else [dbd.get(*wanted)]
            opened = float(dbd.get_fileopen_time())
        except (dbdreader.DbdError, OSError, ValueError, IndexError) as err:
            raise DataError(f"records unreadable ({' '.join(str(err).split())[:120]})") from None
    finally:
        dbd.close()
    return label, _keep_records(wanted, got, opened, science if is_science else flight)


def _keep_records(names: Sequence[str], got: Sequence[tuple], opened: float | None, into: Records) -> str:
    """Add plausible-time records to ``into``; the problem text ('' if none). Empty is a DataError."""
    n_bad = n_ok = 0
    for name, (t, v) in zip(names, got, strict=True):
        t, v = np.asarray(t, np.float64), np.asarray(v, np.float64)
        plausible = _plausible(t, opened)
        ok = plausible & np.isfinite(v)
        n_bad = max(n_bad, int((~plausible & np.isfinite(t) & np.isfinite(v)).sum()))
        n_ok += int(ok.sum())
        if ok.any():
            _add(into, name, t[ok], v[ok])
    if n_ok == 0:
        raise DataError("holds no record of a wanted sensor (an empty or surface-only segment?)")
    return f"{n_bad} record{'s' if n_bad > 1 else ''} with corrupt timestamps dropped" if n_bad else ""


def _read_files(
    files: list[Path],
    read_one: Callable[[Path, Records, Records], tuple[str, str]],
    ident: str | None,
    kind: str,
) -> RawRead:
    """One deployment from its files: ``read_one`` adds a file's records and returns (segment label, note);
    a file it refuses (DataError) is skipped and listed, a note is listed beside the kept file."""
    flight: Records = {}
    science: Records = {}
    problems: list[FileProblem] = []
    labels = []
    for f in files:
        try:
            label, note = read_one(f, flight, science)
        except DataError as err:
            problems.append(FileProblem(str(f), str(err), skipped=True))
            continue
        labels.append(label)
        if note:
            problems.append(FileProblem(str(f), note, skipped=False))
    return _assemble(files, flight, science, problems, labels, ident, kind)


def read_slocum_binary(
    paths: Sequence[Path], cache_dir: Path | None = None, ident: str | None = None
) -> RawRead:
    """Slocum binaries (flight and science, compressed or not) of one deployment as one trajectory."""
    files = sorted(Path(p) for p in paths)
    cache = find_cache_dir(files, cache_dir)
    return _read_files(
        files, lambda f, flight, science: _read_binary_file(f, cache, flight, science), ident, "Slocum binary"
    )


def _ascii_table(path: Path) -> tuple[list[str], list[str], np.ndarray, dict[str, str]]:
    """Sensor names, units, rows and header of one DBD_ASC file."""
    with path.open("rb") as f:
        raw = f.read()
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise DataError("not a DBD_ASC text file (non-ASCII bytes)") from None
    lines = text.splitlines()
    header: dict[str, str] = {}
    try:
        n_tags = next(int(ln.split(":", 1)[1]) for ln in lines[:20] if ln.startswith("num_ascii_tags:"))
        for ln in lines[:n_tags]:
            k, _, v = ln.partition(":")
            header[k.strip()] = v.strip()
        names, units = lines[n_tags].split(), lines[n_tags + 1].split()
    except (StopIteration, ValueError, IndexError):
        raise DataError("a DBD_ASC file whose header is cut short") from None
    body = lines[n_tags + 3 :]
    rows = [ln.split() for ln in body if ln.strip()]
    rows = [r for r in rows if len(r) == len(names)]
    if not rows:
        raise DataError("a DBD_ASC file with no data rows")
    try:
        data = np.array(rows, dtype=np.float64)
    except ValueError:
        raise DataError("a DBD_ASC file with a non-numeric value") from None
    return names, units, data, header


def _ascii_open_time(header: dict[str, str]) -> float | None:
    try:
        return (
            datetime.strptime(header["fileopen_time"], "%a_%b_%d_%H:%M:%S_%Y").replace(tzinfo=UTC).timestamp()
        )
    except (KeyError, ValueError):
        return None


def _read_ascii_file(f: Path, flight: Records, science: Records) -> tuple[str, str]:
    """Add one DBD_ASC file's records; returns (segment label, problem or '')."""
    names, units, data, header = _ascii_table(f)
    col = {n: i for i, n in enumerate(names)}
    opened = _ascii_open_time(header)
    got_names, got = [], []
    for base, sensors, into in (("m_present_time", FLIGHT_SENSORS, flight),
                                ("sci_m_present_time", SCIENCE_SENSORS, science)):  # fmt: skip
        if base not in col:
            continue
        for s in sensors:
            if s in col:
                v = data[:, col[s]]
                if units[col[s]] in ("lat", "lon"):
                    v = nmea_to_degrees(v)
                    lim = 90.0 if units[col[s]] == "lat" else 180.0
                    v = np.where(np.abs(v) <= lim, v, np.nan)
                got_names.append((s, into))
                got.append((data[:, col[base]], v))
    if not got:
        raise DataError("no m_present_time / sci_m_present_time column with a wanted sensor")
    notes = []
    for (s, into), rec in zip(got_names, got, strict=True):
        try:
            notes.append(_keep_records([s], [rec], opened, into))
        except DataError:
            continue
    if not any(s in flight or s in science for s, _ in got_names):
        raise DataError("holds no record of a wanted sensor (an empty or surface-only segment?)")
    label = header.get("segment_filename_0") or header.get("filename") or f.stem
    return label, next((n for n in notes if n), "")


def read_dbd_ascii(paths: Sequence[Path], ident: str | None = None) -> RawRead:
    """DBD_ASC files (``dbd2asc`` output, flight and science merged or apart) of one deployment."""
    return _read_files(sorted(Path(p) for p in paths), _read_ascii_file, ident, "Slocum DBD_ASC")


def _unique(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Records sorted by time, one per time (the first)."""
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    keep = np.concatenate([[True], np.diff(t) > 0]) if len(t) else np.zeros(0, bool)
    return t[keep], v[keep]


def _interp(t: np.ndarray, rec: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray | None:
    if rec is None or len(rec[0]) == 0:
        return None
    tt, vv = _unique(*rec)
    return np.interp(t, tt, vv)


def positions(t: np.ndarray, flight: Records) -> tuple[np.ndarray, np.ndarray, str]:
    """Latitude and longitude at times ``t`` (module docstring: GPS fixes interpolated, else dead
    reckoning) and which was used. Shapes: ``t`` ``(n,)`` -> ``(n,)``, ``(n,)``."""
    for lat_name, lon_name, what in (("m_gps_lat", "m_gps_lon", "GPS fixes (m_gps_lat/lon) interpolated "
                                      "in time"), ("m_lat", "m_lon", "dead reckoning (m_lat/lon): fewer "
                                      "than two GPS fixes")):  # fmt: skip
        if lat_name not in flight or lon_name not in flight:
            continue
        lat_t, lat = _unique(*flight[lat_name])
        lon_t, lon = _unique(*flight[lon_name])
        both, ia, ib = np.intersect1d(lat_t, lon_t, return_indices=True)
        ok = (np.abs(lat[ia]) <= 90.0) & (np.abs(lon[ib]) <= 180.0) & (lat[ia] != 0.0)
        if ok.sum() >= 2:
            return np.interp(t, both[ok], lat[ia][ok]), np.interp(t, both[ok], lon[ib][ok]), what
    raise DataError("no position: fewer than two GPS fixes and no dead-reckoned m_lat/m_lon")


def _assemble(
    files: Sequence[Path],
    flight: Records,
    science: Records,
    problems: list[FileProblem],
    labels: list[str],
    ident: str | None,
    kind: str,
) -> RawRead:
    folder = ", ".join(sorted({str(f.parent) for f in files}))
    if not science:
        reasons = "; ".join(f"{Path(p.path).name}: {p.problem}" for p in problems[:3])
        raise DataError(f"{folder}: no readable Slocum science record in {len(files)} files ({reasons})")
    if not flight:
        raise DataError(f"{folder}: Slocum science files without their flight files (.sbd/.dbd/.dcd): "
                        "positions come from the flight files; add them")  # fmt: skip
    chl = next((s for s in CHLOROPHYLL_SENSORS if s in science), None)
    wanted = {"temperature": "sci_water_temp", "conductivity": "sci_water_cond", "chlorophyll": chl}
    series = {k: _unique(*science[s]) for k, s in wanted.items() if s is not None and s in science}
    if not series:
        raise DataError(f"{folder}: no CTD or chlorophyll record in the science files")
    t = np.unique(np.concatenate([tt for tt, _ in series.values()]))
    columns: dict[str, np.ndarray] = {}
    for k, (tt, vv) in series.items():
        out = np.full(len(t), np.nan)
        out[np.searchsorted(t, tt)] = vv
        columns[k] = out
    units = {"temperature": "degC", "conductivity": "S/m", "chlorophyll": "mg m-3"}
    lat, lon, how = positions(t, flight)
    columns["latitude"], columns["longitude"] = lat, lon
    pressure = _interp(t, science.get("sci_water_pressure"))
    attrs = {"positions": how, "format": kind}
    if pressure is not None:
        columns["pressure"] = pressure * 10.0
        units["pressure"] = "dbar"
    else:
        depth = _interp(t, flight.get("m_depth"))
        if depth is None:
            raise DataError(f"{folder}: no depth: neither sci_water_pressure nor m_depth was recorded")
        columns["depth"] = depth
        units["depth"] = "m"
        attrs["depth"] = "m_depth (flight) interpolated in time"
    if "temperature" in columns and "conductivity" in columns and pressure is not None:
        c, temp, p = columns["conductivity"], columns["temperature"], columns["pressure"]
        ok = np.isfinite(c) & np.isfinite(temp) & (c > 0) & (temp != 0)
        sal = np.full(len(t), np.nan)
        sal[ok] = gsw.SP_from_C(c[ok] * 10.0, temp[ok], p[ok])
        columns["salinity"] = sal
        units["salinity"] = "PSU"
        attrs["salinity"] = (
            "derived: gsw.SP_from_C(sci_water_cond * 10, sci_water_temp, sci_water_pressure * 10)"
        )
    if chl is not None:
        attrs["chlorophyll"] = f"{chl} (ug/l = mg m-3)"
    columns["time"] = t
    glider = glider_name(labels[0]) if labels else files[0].stem
    start = datetime.fromtimestamp(float(t[0]), UTC).strftime("%Y%m%dT%H%M")
    source = ";".join(str(f) for f in files if not any(p.skipped and p.path == str(f) for p in problems))
    traj: Trajectory = finish_columns(ident or f"{glider}-{start}", columns, units, source, attrs)
    log.info("%s: %s from %d files (%d problems)", traj.id, kind, len(files), len(problems))
    return RawRead(traj, tuple(problems))
