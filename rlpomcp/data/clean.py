"""Cleaning of one parsed glider table: what is dropped, and how many rows each rule dropped.

:func:`clean_table` runs three rules in order on a table with columns ``time, latitude, longitude, depth,
<variables>``: **position** (a row with a missing or non-finite time, latitude, longitude or depth is
dropped), **readings** (a NaN, infinite or exactly zero reading becomes NaN; a row with no valid variable
left is dropped) and **duplicates** (a row repeating an earlier ``(time, latitude, longitude, depth)`` is
dropped). The kept rows are sorted by time (stably). No kept row is a :class:`~rlpomcp.errors.DataError`
naming the file and the rule that emptied it. Why each rule is what it is: docs/design/data.md
("Cleaning")."""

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
