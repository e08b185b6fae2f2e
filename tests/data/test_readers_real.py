"""Every reader on a real file of its format (tests/data/real/, PROVENANCE beside each), and a fuzz test."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from rlpomcp.data.readers import detect_format, parse_column_map, read_csv_mapped, read_trajectory
from rlpomcp.errors import DataError, UsageError

REAL = Path(__file__).parent / "real"
ASSETS = REAL


def test_og1_netcdf4_reads_upper_case_names_and_units():
    t = read_trajectory(REAL / "sg015_labsea_2004" / "sg015_20050213T230253_delayed.nc")
    assert t.attrs["layout"] == "og1" and len(t.table) == 1200
    assert t.variables == ("temperature", "salinity", "conductivity")
    assert (
        t.units["temperature"] == "degC" and t.units["salinity"] == "PSU" and t.units["conductivity"] == "S/m"
    )
    assert str(t.table["time"].iloc[0]).startswith("2005-02-13")


def test_erddap_row_reply_honours_qartod_and_treats_zero_filled_ctd_as_missing():
    t = read_trajectory(REAL / "ooi_ga538_2016" / "ga_538-20151124T1730-delayed.nc")
    assert t.attrs["layout"] == "erddap-row" and t.id == "ga_538-20151124T1730"
    assert set(t.variables) == {"temperature", "salinity", "conductivity", "chlorophyll"}
    assert t.units["chlorophyll"] == "mg m-3"
    assert (t.table["temperature"].dropna() != 0).all() and (t.table["salinity"].dropna() > 1).all()
    assert t.table["time"].is_unique or t.table["time"].nunique() > 0.9 * len(t.table)  # precise_time


def test_ngdac_profile_reads_lat_lon_and_converts_bar_to_dbar():
    t = read_trajectory(REAL / "ru29_challenger_2017" / "ru29_20170129T223716Z_delayed.nc")
    assert t.attrs["layout"] == "ngdac" and t.id == "ru29-20161105T0131"
    assert t.variables == ("temperature", "conductivity") and 1000 < len(t.table) < 2832
    assert 900 < t.table["depth"].max() < 1000


def test_seaglider_newer_ctd_data_point_layout(tmp_path: Path):
    # a real SG005 dive relaid as the newer basestation writes it: CTD samples on ctd_data_point
    from scipy.io import netcdf_file

    src = netcdf_file(REAL / "sg005_isr_2008" / "p0050002_20080606.nc", "r", mmap=False)
    src.__dict__["mode"] = "r"
    dst_path = tmp_path / "p0050002.nc"
    dst = netcdf_file(dst_path, "w")
    dst.platform_id = b"SG005"
    dst.createDimension("ctd_data_point", src.dimensions["sg_data_point"])
    dst.createDimension("sg_data_point", src.dimensions["sg_data_point"])
    for name in ("ctd_time", "latitude", "longitude", "ctd_depth", "temperature", "salinity", "conductivity"):
        var = src.variables[name]
        out = dst.createVariable(name, var.data.dtype.newbyteorder("="), ("ctd_data_point",))
        out[:] = var.data
        for k, v in var._attributes.items():
            setattr(out, k, v)
    eng = dst.createVariable("time", "f8", ("sg_data_point",))
    eng[:] = src.variables["time"].data
    dst.close()
    src.close()
    t = read_trajectory(dst_path)
    assert t.attrs["layout"] == "seaglider-ctd" and t.id == "SG005" and len(t.table) == 266
    assert t.variables == ("temperature", "salinity", "conductivity")


def test_seaglider_older_layout_dives_merge_into_one_deployment():
    folder = REAL / "sg005_isr_2008"
    t = read_trajectory(folder)
    assert t.id == "SG005" and t.attrs["layout"] == "seaglider-sg"
    assert len(t.table) == 53 + 266 and "chlorophyll" in t.variables and t.units["chlorophyll"] == "counts"


def test_pyglider_timeseries_converts_ms_per_cm_to_s_per_m():
    t = read_trajectory(REAL / "voto_sea067_m37_2022" / "nrt_SEA067_M37.nc")
    assert t.attrs["layout"] == "timeseries" and t.id == "Marviol67-20221113T0854"
    c = t.table["conductivity"].dropna()
    assert 0.5 < c.median() < 1.5 and t.units["conductivity"] == "S/m"  # Baltic, ~8 mS/cm in the file


def test_spray_og1_lower_case_reads_chlorophyll_in_mg_m3():
    t = read_trajectory(REAL / "spray_sp028_cugn_2023" / "sp028_20230202T1637_R.nc")
    assert t.attrs["layout"] == "og1" and t.units["chlorophyll"] == "mg m-3" and len(t.table) == 600


def test_bare_timeseries_with_matlab_datenum_time_and_no_units():
    t = read_trajectory(REAL / "sg637_oban_2018" / "637_timeseries.nc")
    assert str(t.table["time"].iloc[0]).startswith("2018-11-20 10:57")
    assert t.units["temperature"] == "degC" and 2.5 < t.table["conductivity"].median() < 4.5
    assert "mS/cm" in t.attrs["conductivity_units"]


def test_plain_csv_with_known_column_names_and_with_a_column_map():
    auto = read_trajectory(REAL / "sg249_nanoos_2024" / "sg249_first1499rows.csv")
    assert (
        auto.variables == ("temperature", "salinity", "conductivity", "chlorophyll")
        and len(auto.table) > 1400
    )
    cols = parse_column_map(
        "time=time_unix,latitude=latitude,longitude=longitude,depth=depth_m,temperature=temperature_C"
    )
    mapped = read_csv_mapped(REAL / "sg561_lofoten_2016" / "sg561_dives2-9_merged.csv.gz", cols)
    assert mapped.variables == ("temperature",) and len(mapped.table) == 1741
    assert str(mapped.table["time"].iloc[0]).startswith("2016-05-04 17:17:35")
    with pytest.raises(UsageError, match="NAME=COLUMN"):
        parse_column_map("when=t")
    with pytest.raises(UsageError, match="no column nope"):
        read_csv_mapped(REAL / "sg561_lofoten_2016" / "sg561_dives2-9_merged.csv.gz", {"time": "nope"})


def test_erddap_csv_with_a_units_row(tmp_path: Path):
    # the real whoi_406 reply re-laid in ERDDAP's .csv form: names in row 1, units in row 2
    import gzip

    lines = read_trajectory(ASSETS / "whoi_406-20160902T1700.csvp.gz").table
    text = gzip.decompress((ASSETS / "whoi_406-20160902T1700.csvp.gz").read_bytes()).decode().splitlines()
    header = [h.split(" (")[0] for h in text[0].split(",")]
    units = [h.split(" (")[1].rstrip(")") if " (" in h else "" for h in text[0].split(",")]
    path = tmp_path / "reply.csv"
    path.write_text("\n".join([",".join(header), ",".join(units), *text[1:]]) + "\n")
    assert detect_format(path) == "erddap-csv"
    t = read_trajectory(path)
    assert len(t.table) == len(lines) and t.units["temperature"] == "degC"


def test_format_is_detected_by_content_not_by_name(tmp_path: Path):
    disguised = tmp_path / "notes.txt"
    shutil.copyfile(REAL / "sg637_oban_2018" / "637_timeseries.nc", disguised)
    assert detect_format(disguised) == "netcdf"
    assert read_trajectory(disguised).attrs["layout"] == "timeseries"


FUZZ_FILES = [
    REAL / "ooi_ga538_2016" / "ga_538-20151124T1730-delayed.nc",
    REAL / "ru29_challenger_2017" / "ru29_20170129T223716Z_delayed.nc",
    REAL / "spray_sp028_cugn_2023" / "sp028_20230202T1637_R.nc",
    REAL / "sg561_lofoten_2016" / "sg561_dives2-9_merged.csv.gz",
    REAL / "sg637_oban_2018" / "637_timeseries.nc",
    REAL / "sg005_isr_2008" / "p0050001_20080606.nc",
    REAL / "sg015_labsea_2004" / "sg015_20050213T230253_delayed.nc",
    REAL / "sg249_nanoos_2024" / "sg249_first1499rows.csv",
    ASSETS / "whoi_406-20160902T1700.csvp.gz",
]
_BYTES = {p: p.read_bytes() for p in FUZZ_FILES}


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    which=st.integers(0, len(FUZZ_FILES) - 1),
    cut=st.floats(0.0, 1.0),
    flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 255)), max_size=20),
)
def test_mutated_files_are_read_or_refused_in_one_line(tmp_path_factory, which, cut, flips):
    src = FUZZ_FILES[which]
    data = bytearray(_BYTES[src])
    for where, value in flips:
        data[int(where * (len(data) - 1))] = value
    data = data[: max(1, int(cut * len(data)))] if cut < 0.95 else data
    path = tmp_path_factory.mktemp("fuzz") / src.name
    path.write_bytes(bytes(data))
    try:
        t = read_trajectory(path)
    except (DataError, UsageError) as err:
        assert "\n" not in str(err).strip() and str(err)
        event("refused with a one-line error")
        return
    event("read")
    assert len(t.table) > 0 and np.isfinite(t.table["depth"]).all()
