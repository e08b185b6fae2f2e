"""Cleaning rules: what each drops, and the error for a file with no usable row."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rlpomcp.data.clean import clean_table
from rlpomcp.data.readers import read_erddap_csv
from rlpomcp.errors import DataError

HEADER = (
    "latitude (degrees_north),longitude (degrees_east),pressure (dbar),salinity (1),"
    "temperature (Celsius),time (UTC)"
)


def test_a_file_of_only_nan_is_a_data_error_naming_the_file(tmp_path):
    path = tmp_path / "all_nan.csvp"
    rows = ["NaN,NaN,NaN,NaN,NaN,2016-09-02T17:05:38Z"] * 4
    path.write_text("\n".join([HEADER, *rows]) + "\n")
    with pytest.raises(DataError, match=r"all_nan\.csvp: no usable rows: no row has a finite time"):
        read_erddap_csv(path)


def test_a_file_with_positions_but_no_reading_says_so(tmp_path):
    path = tmp_path / "no_reading.csvp"
    path.write_text(
        HEADER + "\n41.1,-71.0,5.0,NaN,0,2016-09-02T17:05:38Z\n41.1,-71.0,6.0,0,NaN,2016-09-02T17:05:38Z\n"
    )
    with pytest.raises(DataError, match=r"no_reading\.csvp: .*valid \(finite, non-zero\) reading"):
        read_erddap_csv(path)


def test_rules_blank_bad_readings_keep_partial_rows_and_drop_repeated_samples():
    t0 = pd.Timestamp("2020-01-01", tz="UTC")
    table = pd.DataFrame(
        {
            "time": [t0, t0, t0, t0, pd.NaT, t0 - pd.Timedelta("1s")],
            "latitude": [1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
            "longitude": [2.0, 2.0, 2.0, 2.0, 2.0, 2.0],
            "depth": [5.0, 6.0, 6.0, 7.0, 8.0, 4.0],
            "temperature": [10.0, 11.0, 11.0, 0.0, 12.0, np.nan],
            "salinity": [np.nan, 34.0, 34.0, 0.0, 35.0, 33.0],
        }
    )
    out, report = clean_table(table, "<test>")
    assert (report.rows_in, report.dropped_position, report.dropped_no_reading) == (6, 1, 1)
    assert (report.dropped_duplicate, report.rows_out) == (1, 3)
    assert list(out["depth"]) == [4.0, 5.0, 6.0]  # sorted by time, profile order kept
    assert np.isnan(out["temperature"].iloc[0]) and out["salinity"].iloc[0] == 33.0
    assert np.isnan(out["salinity"].iloc[1]) and out["temperature"].iloc[1] == 10.0
    assert dict(report.blanked) == {"temperature": 2, "salinity": 2}
