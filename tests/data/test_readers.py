"""Readers on every shipped real file: row counts, units, NaN handling, depth from pressure."""

from __future__ import annotations

import gzip
from pathlib import Path

import gsw
import numpy as np
import pandas as pd
import pytest
import yaml

from rlpomcp.data.readers import read_erddap_csv, read_netcdf4, read_seaglider_nc, read_trajectory
from rlpomcp.errors import UsageError

ASSETS = Path(__file__).resolve().parent / "real"
ERDDAP = ASSETS / "whoi_406-20160902T1700.csvp.gz"
CASSETTE = Path(__file__).resolve().parents[1] / "cassettes" / "whoi_406-20160902T1700.cassette.yaml"


@pytest.fixture(scope="module")
def whoi():
    return read_erddap_csv(ERDDAP)


def test_erddap_reply_keeps_52238_of_54245_rows_and_says_why(whoi):
    r = whoi.cleaning
    assert (r.rows_in, r.rows_out) == (54245, 52238)
    assert (r.dropped_position, r.dropped_no_reading, r.dropped_duplicate) == (1947, 41, 19)
    assert dict(r.blanked) == {"temperature": 41, "salinity": 58}
    assert len(whoi.table) == 52238
    assert whoi.id == "whoi_406-20160902T1700"


def test_erddap_table_is_tidy_with_units_and_utc_time(whoi):
    t = whoi.table
    assert list(t.columns) == ["time", "latitude", "longitude", "depth", "temperature", "salinity"]
    assert str(t["time"].dtype) == "datetime64[ns, UTC]"
    assert t["time"].is_monotonic_increasing
    assert t["time"].iloc[0] == pd.Timestamp("2016-09-02T17:05:38Z")
    assert (
        whoi.units["temperature"] == "degC" and whoi.units["salinity"] == "PSU" and whoi.units["depth"] == "m"
    )
    assert t[["time", "latitude", "longitude", "depth"]].notna().all().all()
    assert (t[["temperature", "salinity"]].notna().sum(axis=1) >= 1).all()
    assert whoi.variables == ("temperature", "salinity")


def test_erddap_depth_comes_from_pressure_with_gsw(whoi):
    first = whoi.table.iloc[0]
    assert first["depth"] == pytest.approx(-gsw.z_from_p(6.43, first["latitude"]), rel=1e-9)
    assert 0.0 < whoi.table["depth"].min() < 10.0 and 90.0 < whoi.table["depth"].max() < 100.0


def test_erddap_reader_takes_the_server_reply_as_bytes_or_text():
    body = yaml.safe_load(CASSETTE.read_text())["interactions"][0]["response"]["body"]["string"]
    from_gzip = read_erddap_csv(body, dataset_id="whoi_406-20160902T1700")
    text = gzip.decompress(body).decode()
    from_text = read_erddap_csv(text[: text.index("\n", 20000)], dataset_id="x")
    assert len(from_gzip.table) == 52238
    assert from_text.source == "<text>" and 0 < len(from_text.table) < 1000


def test_seaglider_dives_are_one_deployment_with_raw_chlorophyll():
    sg = read_seaglider_nc(sorted((ASSETS / "sg542").glob("*.nc")))
    t = sg.table
    assert sg.id == "SG542"
    assert sg.cleaning.rows_in == sg.cleaning.rows_out == 6225
    assert sg.variables == ("temperature", "salinity", "conductivity", "chlorophyll")
    assert sg.units == {
        "time": "UTC", "latitude": "degrees_north", "longitude": "degrees_east", "depth": "m",
        "temperature": "degC", "salinity": "PSU", "conductivity": "S/m", "chlorophyll": "counts",
    }  # fmt: skip
    assert int(t["chlorophyll"].notna().sum()) == 6225 - 4892
    assert int(t["salinity"].isna().sum()) == 116
    # rows without salinity (near the surface and at the dive's turn) are kept for their temperature
    assert t.loc[t["salinity"].isna(), "temperature"].notna().all()
    # ctd_depth (the CTD sample depth) is preferred over the engineering depth (max 1010.4065)
    assert t["depth"].max() == pytest.approx(1010.5992, abs=1e-3)


def test_voto_netcdf4_reads_2868_samples_and_blanks_5_salinities():
    voto = read_netcdf4(ASSETS / "voto_nrt.nc")
    assert voto.id == "Smilla77-20221208T1145"
    assert len(voto.table) == 2868
    assert int(voto.table["salinity"].isna().sum()) == 5
    assert voto.units["temperature"] == "degC" and voto.units["salinity"] == "PSU"
    assert 80.0 < voto.table["depth"].max() < 83.0


def test_read_trajectory_chooses_the_reader_from_the_content():
    assert read_trajectory(ERDDAP).id == "whoi_406-20160902T1700"
    assert read_trajectory(ASSETS / "voto_nrt.nc").id == "Smilla77-20221208T1145"
    one_dive = read_trajectory(ASSETS / "sg542" / "p5420304.nc")
    assert one_dive.id == "SG542" and len(one_dive.table) == 1098
    assert np.isfinite(one_dive.table["temperature"]).all()


def test_a_missing_file_is_a_usage_error_naming_it(tmp_path):
    with pytest.raises(UsageError, match="nowhere.nc"):
        read_trajectory(tmp_path / "nowhere.nc")


def test_erddap_depth_column_is_used_when_present(tmp_path):
    path = tmp_path / "with_depth.csvp"
    path.write_text(
        "time (UTC),latitude (degrees_north),longitude (degrees_east),depth (m),pressure (dbar),"
        "temperature (Celsius),conductivity (S m-1)\n"
        "2020-01-01T00:00:00Z,41.0,-71.0,12.5,99.0,10.0,3.5\n"
        "2020-01-01T00:00:10Z,41.0,-71.0,13.5,99.0,10.1,3.6\n"
    )
    traj = read_erddap_csv(path)
    assert traj.id == "with_depth" and list(traj.table["depth"]) == [12.5, 13.5]
    assert traj.units["conductivity"] == "S/m" and traj.variables == ("temperature", "conductivity")
