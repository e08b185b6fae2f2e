"""Raw glider logs: Slocum binaries (plain and compressed), DBD_ASC and SeaExplorer, on real trimmed files."""

from __future__ import annotations

import shutil
from pathlib import Path

import gsw
import numpy as np
import pytest

from rlpomcp.data.readers import detect_format, read_raw
from rlpomcp.data.seaexplorer import fixes
from rlpomcp.data.slocum import find_cache_dir, glider_name, nmea_to_degrees, positions
from rlpomcp.errors import DataError, UsageError

REAL = Path(__file__).resolve().parent / "real"
CPROOF = REAL / "cproof_rosie713_20190620"
OSU = REAL / "osu684_20250208"
RU28 = REAL / "rutgers_ru28_20170424"
SEA019 = REAL / "sea019_20180726"


def _data_files(folder: Path) -> list[Path]:
    return [f for f in sorted(folder.rglob("*")) if f.is_file() and f.suffix not in (".txt", ".cac")]


def test_nmea_positions_become_decimal_degrees_exactly():
    got = nmea_to_degrees(np.array([4019.6933, -7353.519, 4408.899, -6313.188, 0.0]))
    want = [40 + 19.6933 / 60, -(73 + 53.519 / 60), 44 + 8.899 / 60, -(63 + 13.188 / 60), 0.0]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_gps_fixes_are_interpolated_in_time_and_dead_reckoning_is_the_fallback():
    flight = {
        "m_gps_lat": (np.array([0.0, 100.0]), np.array([10.0, 11.0])),
        "m_gps_lon": (np.array([0.0, 100.0]), np.array([20.0, 22.0])),
        "m_lat": (np.array([0.0, 50.0, 100.0]), np.array([10.0, 10.9, 11.0])),
        "m_lon": (np.array([0.0, 50.0, 100.0]), np.array([20.0, 20.1, 22.0])),
    }
    lat, lon, how = positions(np.array([25.0, 50.0]), flight)
    np.testing.assert_allclose(lat, [10.25, 10.5])
    np.testing.assert_allclose(lon, [20.5, 21.0])
    assert how.startswith("GPS fixes")
    one_fix = {**flight, "m_gps_lat": (np.array([0.0]), np.array([10.0]))}
    lat, _, how = positions(np.array([50.0]), one_fix)
    assert lat[0] == pytest.approx(10.9) and how.startswith("dead reckoning")
    with pytest.raises(DataError, match="no position"):
        positions(np.array([1.0]), {"m_gps_lat": (np.array([0.0]), np.array([10.0]))})


def test_a_held_position_log_yields_only_the_rows_where_a_new_fix_arrived():
    t = np.array([0.0, 10.0, 20.0, 30.0, 40.0])
    lat = np.array([44.1, 44.1, 44.1, 44.2, 44.2])
    lon = np.array([-63.2, -63.2, -63.2, -63.3, -63.3])
    ft, flat, flon = fixes(t, lat, lon)
    assert ft.tolist() == [0.0, 30.0] and flat.tolist() == [44.1, 44.2] and flon.tolist() == [-63.2, -63.3]


def test_formats_are_known_by_content_and_a_misnamed_file_is_named():
    assert {detect_format(f) for f in _data_files(CPROOF)} == {"slocum-binary"}
    assert {detect_format(f) for f in _data_files(OSU)} == {"slocum-binary"}  # .dcd/.ecd are LZ4 blocks
    assert detect_format(next(CPROOF.glob("cac/*.cac"))) == "slocum-cache"
    assert {detect_format(f) for f in _data_files(RU28)} == {"slocum-ascii"}
    assert {detect_format(f) for f in _data_files(SEA019)} == {"seaexplorer"}


def test_slocum_sbd_tbd_join_flight_and_science_with_the_cache_found_beside_them():
    files = _data_files(CPROOF)
    assert find_cache_dir(files) == CPROOF / "cac"
    read = read_raw("slocum-binary", files)
    traj = read.trajectory
    t = traj.table
    assert traj.id == "rosie_713-20190620T0623" and glider_name("rosie_713-2019-166-0-157") == "rosie_713"
    assert traj.variables == ("temperature", "salinity", "conductivity", "chlorophyll")
    assert traj.units["conductivity"] == "S/m" and traj.units["chlorophyll"] == "mg m-3"
    # the PROVENANCE's ranges: lat 51.588..51.665, lon -128.314..-128.290, CTD to ~142 dbar
    assert 51.588 <= t.latitude.min() < t.latitude.max() <= 51.665
    assert -128.314 <= t.longitude.min() < t.longitude.max() <= -128.290
    assert 100 < t.depth.max() < 145 and t.time.is_monotonic_increasing
    assert traj.attrs["positions"].startswith("GPS fixes")
    ctd = t.dropna(subset=["temperature", "conductivity", "salinity"])
    assert 5 < ctd.temperature.median() < 14 and 30 < ctd.salinity.median() < 35
    row = ctd.iloc[len(ctd) // 2]
    p = gsw.p_from_z(-row.depth, row.latitude)
    assert row.salinity == pytest.approx(gsw.SP_from_C(row.conductivity * 10, row.temperature, p), abs=1e-9)


def test_a_wrong_cache_folder_skips_each_file_and_says_how_to_fix_it(tmp_path: Path):
    with pytest.raises(UsageError, match="--cache"):
        read_raw("slocum-binary", _data_files(CPROOF), cache_dir=tmp_path / "nowhere")
    with pytest.raises(DataError, match="--cache") as err:
        read_raw("slocum-binary", _data_files(CPROOF), cache_dir=tmp_path)
    assert "no readable Slocum science record in 6 files" in str(err.value)


def test_compressed_dcd_ecd_read_and_defective_files_are_reported_not_fatal():
    read = read_raw("slocum-binary", _data_files(OSU))
    t = read.trajectory.table
    assert read.trajectory.id == "osu684-20250208T0615" and len(t) > 1000
    assert 20.276 <= t.latitude.min() <= t.latitude.max() <= 20.357 and t.longitude.min() >= 129.83
    assert set(read.trajectory.variables) == {"temperature", "salinity", "conductivity"}
    problems = {Path(p.path).name: p for p in read.problems}
    assert problems["01330012.ecd"].skipped and "no record" in problems["01330012.ecd"].problem
    assert not problems["01330000.dcd"].skipped and "corrupt timestamps" in problems["01330000.dcd"].problem
    assert t.time.min().year == 2025 and t.time.max().year == 2025


def test_an_invalid_slocum_file_is_named_and_the_rest_still_read(tmp_path: Path):
    folder = tmp_path / "osu"
    shutil.copytree(OSU, folder)
    (folder / "01330013.ecd").write_bytes((OSU / "01330000.ecd").read_bytes()[:40])
    with pytest.raises(DataError, match="not a valid DBD file"):
        detect_format(folder / "01330013.ecd")
    read = read_raw("slocum-binary", _data_files(folder))
    assert len(read.trajectory.table) > 1000
    assert any(Path(p.path).name == "01330013.ecd" and p.skipped for p in read.problems)


def test_dbd_ascii_converts_ddmm_positions_and_joins_science():
    read = read_raw("slocum-ascii", _data_files(RU28))
    t = read.trajectory.table
    assert read.trajectory.id.startswith("ru28-20170424T")
    # PROVENANCE: lat 40.251..40.329, lon -73.898..-73.844 (converted from DDMM.mmmm)
    assert 40.251 <= t.latitude.min() <= t.latitude.max() <= 40.329
    assert -73.898 <= t.longitude.min() <= t.longitude.max() <= -73.844
    assert read.trajectory.variables == ("temperature", "salinity", "conductivity", "chlorophyll")
    assert 0 < t.depth.max() < 24


def test_seaexplorer_navigation_and_payload_join_with_duplicates_dropped(tmp_path: Path):
    files = _data_files(SEA019)
    one = read_raw("seaexplorer", files).trajectory
    t = one.table
    assert one.id == "sea019-M54" and one.variables == (
        "temperature",
        "salinity",
        "conductivity",
        "chlorophyll",
    )
    assert 44.126 <= t.latitude.min() <= t.latitude.max() <= 44.149
    assert -63.221 <= t.longitude.min() <= t.longitude.max() <= -63.211
    dive = t[(t.depth > 50)]
    assert dive.latitude.nunique() > 10, "under water the position is interpolated between fixes, not held"
    assert 100 < t.depth.max() < 160
    copy = tmp_path / "sea019.54.pld1.raw.100.copy.gz"
    shutil.copyfile(SEA019 / "raw" / "sea019.54.pld1.raw.100.gz", copy)
    again = read_raw("seaexplorer", [*files, copy]).trajectory
    assert len(again.table) == len(t) and "repeating an earlier time" in again.attrs["duplicates"]


def test_payload_logs_alone_use_their_own_position_copy():
    pld = [f for f in _data_files(SEA019) if ".pld1." in f.name]
    traj = read_raw("seaexplorer", pld).trajectory
    assert "payload's NAV_LATITUDE" in traj.attrs["positions"] and len(traj.table) > 500
