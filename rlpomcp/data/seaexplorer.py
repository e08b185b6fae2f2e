"""SeaExplorer (Alseamar) raw logs: navigation ``*.gli.sub.N`` and payload ``*.pld1.raw.N`` (or ``.sub.N``).

Both are semicolon-separated text (often gzipped) with one header line, recognised by content
(:func:`seaexplorer_kind`). The payload rows carry the science (``GPCTD_*`` / ``LEGATO_*``, chlorophyll
``FLBBCD_CHL_SCALED``); rows of every file are joined, sorted by time, and a repeated time is dropped.
A sample's position is the GPS fixes (a navigation row whose position differs from the row before it)
linearly interpolated in time, the IOOS Glider DAC convention; depth comes from the CTD pressure, else
``NAV_DEPTH``; salinity is derived with ``gsw.SP_from_C`` where the log has none. Why fixes are found this
way, and the column names: docs/design/data.md ("Raw glider logs"; oceglider's notes, Kelley et al.)."""

from __future__ import annotations

import gzip
import io
import zlib
from collections.abc import Sequence
from pathlib import Path

import gsw
import numpy as np
import pandas as pd

from rlpomcp.data.readers import FileProblem, RawRead, finish_columns
from rlpomcp.data.slocum import nmea_to_degrees
from rlpomcp.errors import DataError

#: Payload columns -> canonical names and units, first present wins.
PAYLOAD = {
    "temperature": (("GPCTD_TEMPERATURE", "LEGATO_TEMPERATURE"), "degC"),
    "conductivity": (("GPCTD_CONDUCTIVITY", "LEGATO_CONDUCTIVITY"), "S/m"),
    "pressure": (("GPCTD_PRESSURE", "LEGATO_PRESSURE"), "dbar"),
    "salinity": (("LEGATO_SALINITY",), "PSU"),
    "chlorophyll": (("FLBBCD_CHL_SCALED", "FLNTU_CHL_SCALED", "FLBBCD_CHL"), "mg m-3"),
}


def _text(raw: bytes) -> str:
    body = gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw
    return body.decode("latin-1")


def seaexplorer_kind(head: bytes) -> str | None:
    """``navigation`` or ``payload`` from a file's first bytes (gunzipped), else None."""
    first = head.split(b"\n", 1)[0].strip().split(b";")
    names = [f.strip() for f in first]
    if names[:1] == [b"Timestamp"] and b"NavState" in names:
        return "navigation"
    if names[:1] == [b"PLD_REALTIMECLOCK"]:
        return "payload"
    return None


def _frame(path: Path) -> pd.DataFrame:
    try:
        text = _text(path.read_bytes())
    except (OSError, EOFError, zlib.error) as exc:
        raise DataError(f"a damaged gzip file ({type(exc).__name__})") from None
    try:
        frame = pd.read_csv(io.StringIO(text), sep=";", skipinitialspace=True, dtype=str)
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise DataError(f"not a semicolon-separated log ({str(exc).splitlines()[0][:80]})") from None
    frame.columns = [str(c).strip() for c in frame.columns]
    frame = frame.loc[:, [c for c in frame.columns if c and not c.startswith("Unnamed")]]
    if frame.empty:
        raise DataError("a log with a header and no rows")
    return frame


def _seconds(col: pd.Series) -> np.ndarray:
    """``DD/MM/YYYY HH:MM:SS[.fff]`` texts as epoch seconds (NaN where unreadable)."""
    text = col.astype(str).str.strip()
    t = pd.to_datetime(text, format="%d/%m/%Y %H:%M:%S.%f", errors="coerce", utc=True)
    t = t.fillna(pd.to_datetime(text, format="%d/%m/%Y %H:%M:%S", errors="coerce", utc=True))
    return (t - pd.Timestamp(0, tz="UTC")).dt.total_seconds().to_numpy(np.float64)


def _num(frame: pd.DataFrame, name: str) -> np.ndarray:
    return pd.to_numeric(frame[name], errors="coerce").to_numpy(np.float64)


def fixes(t: np.ndarray, lat: np.ndarray, lon: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The GPS fixes of a held-position log: rows whose (lat, lon) differ from the row before (and the
    first valid row). Shapes: ``(n,)`` each -> ``(k,)`` each."""
    ok = np.isfinite(t) & np.isfinite(lat) & np.isfinite(lon) & (lat != 0) & (np.abs(lat) <= 90)
    t, lat, lon = t[ok], lat[ok], lon[ok]
    order = np.argsort(t, kind="stable")
    t, lat, lon = t[order], lat[order], lon[order]
    new = np.concatenate([[True], (np.diff(lat) != 0) | (np.diff(lon) != 0)]) if len(t) else np.zeros(0, bool)
    return t[new], lat[new], lon[new]


def read_seaexplorer(paths: Sequence[Path], ident: str | None = None) -> RawRead:
    """SeaExplorer navigation and payload logs of one deployment as one trajectory (module docstring)."""
    files = sorted(Path(p) for p in paths)
    nav, pld, problems = [], [], []
    for f in files:
        try:
            with f.open("rb") as fh:
                head = fh.read(4096)
            kind = seaexplorer_kind(
                gzip.decompress(f.read_bytes())[:4096] if head[:2] == b"\x1f\x8b" else head
            )
            frame = _frame(f)
            if kind == "navigation":
                t = _seconds(frame["Timestamp"])
                nav.append((t, nmea_to_degrees(_num(frame, "Lat")), nmea_to_degrees(_num(frame, "Lon"))))
            elif kind == "payload":
                frame["_t"] = _seconds(frame["PLD_REALTIMECLOCK"])
                bad = int(frame["_t"].isna().sum())
                pld.append(frame.loc[frame["_t"].notna()])
                if bad:
                    problems.append(FileProblem(str(f), f"{bad} rows with an unreadable time dropped", False))
            else:
                raise DataError("not a SeaExplorer navigation or payload log")
        except (DataError, KeyError, OSError, EOFError, zlib.error) as err:
            reason = f"no column {err}" if isinstance(err, KeyError) else str(err)
            problems.append(FileProblem(str(f), reason, skipped=True))
    folder = ", ".join(sorted({str(f.parent) for f in files}))
    if not pld:
        raise DataError(f"{folder}: no readable SeaExplorer payload log (*.pld1.raw.N / *.pld1.sub.N)")
    table = pd.concat(pld, ignore_index=True).sort_values("_t", kind="stable")
    dup = int(table["_t"].duplicated().sum())
    table = table.loc[~table["_t"].duplicated(keep="first")].reset_index(drop=True)
    t = table["_t"].to_numpy(np.float64)
    columns: dict[str, np.ndarray] = {"time": t}
    units: dict[str, str] = {}
    for canon, (names, unit) in PAYLOAD.items():
        name = next((n for n in names if n in table.columns), None)
        if name is not None:
            columns[canon], units[canon] = _num(table, name), unit
    if not any(v in columns for v in ("temperature", "conductivity", "chlorophyll", "salinity")):
        raise DataError(f"{folder}: the payload logs hold no CTD or chlorophyll column")
    if nav:
        ft, flat, flon = fixes(*(np.concatenate(x) for x in zip(*nav, strict=True)))
        how = "GPS fixes of the navigation logs (Lat/Lon changes) interpolated in time"
    else:
        ft, flat, flon = fixes(t, nmea_to_degrees(_num(table, "NAV_LATITUDE")),
                               nmea_to_degrees(_num(table, "NAV_LONGITUDE")))  # fmt: skip
        how = "GPS fixes of the payload's NAV_LATITUDE/NAV_LONGITUDE interpolated in time"
    if len(ft) == 0:
        raise DataError(f"{folder}: no valid position in the SeaExplorer logs")
    columns["latitude"], columns["longitude"] = np.interp(t, ft, flat), np.interp(t, ft, flon)
    attrs = {"positions": how, "format": "SeaExplorer raw logs"}
    if "pressure" in columns:
        p = columns["pressure"]
        ok = np.isfinite(p) & (p != 0)
        if ok.sum() >= 2:  # chlorophyll rows take the CTD pressure interpolated in time
            columns["pressure"] = np.interp(t, t[ok], p[ok])
    elif "NAV_DEPTH" in table.columns:
        columns["depth"], units["depth"] = _num(table, "NAV_DEPTH"), "m"
        columns.pop("pressure", None)
    if "salinity" not in columns and {"temperature", "conductivity", "pressure"} <= set(columns):
        c, temp, p = columns["conductivity"], columns["temperature"], columns["pressure"]
        ok = np.isfinite(c) & np.isfinite(temp) & np.isfinite(p) & (c > 0)
        sal = np.full(len(t), np.nan)
        sal[ok] = gsw.SP_from_C(c[ok] * 10.0, temp[ok], p[ok])
        columns["salinity"], units["salinity"] = sal, "PSU"
        attrs["salinity"] = "derived: gsw.SP_from_C(conductivity * 10, temperature, pressure)"
    if dup:
        attrs["duplicates"] = f"{dup} payload rows repeating an earlier time dropped"
    first = files[0].name.split(".")
    name = first[0] if len(first) > 1 else files[0].stem
    mission = first[1] if len(first) > 2 and first[1].isdigit() else ""
    source = ";".join(str(f) for f in files if not any(p.skipped and p.path == str(f) for p in problems))
    traj = finish_columns(ident or (f"{name}-M{mission}" if mission else name), columns, units, source, attrs)
    return RawRead(traj, tuple(problems))
