"""Cleaning of one parsed glider table: what is dropped, and how many rows each rule dropped.

The rules run in this order on a table with columns ``time, latitude, longitude, depth, <variables>``:

1. **position**: a row whose time, latitude, longitude or depth is missing (NaN / NaT) or not finite
   is dropped: a sample with no place or time cannot be put in a window.
2. **readings**: per variable, a NaN, infinite or exactly zero reading is set to NaN (zero is the
   fill value some glider pipelines write for "no reading"). A row is kept when at least one
   variable is still valid, so a row with a good temperature and a missing salinity keeps its
   temperature and carries NaN for salinity. Rows with no valid variable are dropped.
3. **duplicates**: a row that repeats an earlier row's ``(time, latitude, longitude, depth)`` is
   dropped (the first is kept). The key includes position and depth because ERDDAP profile datasets
   (IOOS Glider DAC) stamp every sample of a profile with the *profile* time: a timestamp alone is
   shared by ~100 distinct samples there, while a repeated (time, place, depth) is the same sample
   sent twice.

The kept rows are then sorted by time (stable, so a profile's samples keep their order). No kept row
is a :class:`~rlpomcp.errors.DataError` naming the file and which rule emptied it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pandas as pd

from rlpomcp.errors import DataError

log = logging.getLogger(__name__)

#: Position and time columns every cleaned table starts with, in this order.
COORDS = ("time", "latitude", "longitude", "depth")
#: Variables a table may carry, in this column order.
VARIABLES = ("temperature", "salinity", "conductivity", "chlorophyll")


@dataclass(frozen=True)
class CleaningReport:
    """How many rows each cleaning rule dropped (and readings it blanked), for one source.

    Attributes:
        rows_in: rows parsed from the source.
        dropped_position: rows without a finite time, latitude, longitude and depth.
        dropped_no_reading: rows left with no valid variable after blanking NaN/zero readings.
        dropped_duplicate: rows repeating an earlier (time, latitude, longitude, depth).
        rows_out: rows kept.
        blanked: per variable, readings set to NaN (NaN, infinite or zero) on rows that were kept
            or dropped by a later rule, as ``((variable, count), ...)``.
    """

    rows_in: int
    dropped_position: int
    dropped_no_reading: int
    dropped_duplicate: int
    rows_out: int
    blanked: tuple[tuple[str, int], ...] = ()

    def summary(self) -> str:
        """One line for logs and reports."""
        blank = ", ".join(f"{v} {n}" for v, n in self.blanked if n) or "none"
        return (
            f"{self.rows_in} rows in, {self.rows_out} kept; dropped {self.dropped_position} without "
            f"time/position/depth, {self.dropped_no_reading} without a valid reading, "
            f"{self.dropped_duplicate} duplicated samples; readings blanked: {blank}"
        )


def clean_table(table: pd.DataFrame, source: str) -> tuple[pd.DataFrame, CleaningReport]:
    """Apply the three rules of this module to ``table`` and report what each dropped.

    ``table`` must have the :data:`COORDS` columns and at least one of :data:`VARIABLES`; the result has
    those columns only, in that order, a fresh ``RangeIndex``, and rows sorted by time.
    Raises DataError (naming ``source``) when no row survives.
    """
    variables = [v for v in VARIABLES if v in table.columns]
    missing = [c for c in COORDS if c not in table.columns]
    if missing or not variables:
        what = f"columns {', '.join(missing)}" if missing else f"any of the variables {', '.join(VARIABLES)}"
        raise DataError(f"{source}: the table has no {what}; is this a glider trajectory file?")
    df = table.loc[:, [*COORDS, *variables]].copy()
    rows_in = len(df)

    coords_ok = df["time"].notna().to_numpy().copy()
    for c in COORDS[1:]:
        coords_ok &= np.isfinite(df[c].to_numpy(dtype=np.float64))
    df = df.loc[coords_ok]
    dropped_position = rows_in - len(df)

    blanked = []
    any_valid = np.zeros(len(df), dtype=bool)
    for v in variables:
        values = df[v].to_numpy(dtype=np.float64)
        bad = ~np.isfinite(values) | (values == 0.0)
        blanked.append((v, int(bad.sum())))
        df[v] = np.where(bad, np.nan, values)
        any_valid |= ~bad
    before = len(df)
    df = df.loc[any_valid]
    dropped_no_reading = before - len(df)

    before = len(df)
    df = df.loc[~df.duplicated(subset=list(COORDS), keep="first")]
    dropped_duplicate = before - len(df)

    df = df.sort_values("time", kind="stable").reset_index(drop=True)
    report = CleaningReport(
        rows_in, dropped_position, dropped_no_reading, dropped_duplicate, len(df), tuple(blanked)
    )
    if len(df) == 0:
        if rows_in == 0:
            reason = "it holds no data rows"
        elif dropped_position == rows_in:
            reason = "no row has a finite time, latitude, longitude and depth"
        else:
            reason = f"no row has a valid (finite, non-zero) reading of {', '.join(variables)}"
        raise DataError(f"{source}: no usable rows: {reason}; check the file or pick another dataset")
    log.info("cleaned %s: %s", source, report.summary())
    return df, report
