"""Quality filter: thresholds on real glider tracks, the reject list."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from rlpomcp.data.quality import (
    QualityConfig,
    QualityVerdict,
    assess,
    filter_rows,
    haversine_km,
    honour_reject_list,
    read_reject_list,
    segment_starts,
    write_reject_list,
)
from rlpomcp.data.readers import read_erddap_csv

ASSETS = Path(__file__).resolve().parent / "real"
WHOI_GZ = ASSETS / "whoi_406-20160902T1700.csvp.gz"


@pytest.fixture(scope="module")
def whoi() -> pd.DataFrame:
    return read_erddap_csv(WHOI_GZ).table


def test_the_real_whoi_track_is_kept(whoi: pd.DataFrame) -> None:
    verdict = assess(whoi)
    assert verdict.kept and verdict.reasons == []
    assert verdict.metrics["rows"] == len(whoi)
    assert 400 < verdict.metrics["duration_h"] < 450
    assert verdict.metrics["max_time_gap_h"] < QualityConfig().max_time_gap_h


def test_a_gap_cut_into_the_real_track_segments_it_instead_of_rejecting(whoi: pd.DataFrame) -> None:
    t0 = whoi["time"].min()
    gap = (whoi["time"] > t0 + pd.Timedelta(days=5)) & (whoi["time"] < t0 + pd.Timedelta(days=8))
    verdict = assess(whoi[~gap])
    assert verdict.kept and verdict.metrics["segments"] == 2
    assert verdict.metrics["max_time_gap_h"] > 70
    starts = segment_starts(whoi[~gap].reset_index(drop=True))
    assert len(starts) == 2 and starts[0] == 0


def test_in_air_and_surface_rows_are_dropped_with_a_count_per_rule(whoi: pd.DataFrame) -> None:
    probe = whoi.iloc[:1000].copy()
    probe.loc[probe.index[:10], "depth"] = -0.2
    probe.loc[probe.index[10:14], "salinity"] = 0.3
    kept, counts = filter_rows(probe)
    assert counts == {"shallower_than_min_depth": 10, "salinity_below_min": 4} and len(kept) == 986
    kept, counts = filter_rows(probe, QualityConfig(min_depth_m=-1.0, min_salinity=0.0))
    assert counts == {"shallower_than_min_depth": 0, "salinity_below_min": 0} and len(kept) == 1000


def test_a_short_piece_of_the_real_track_is_too_small(whoi: pd.DataFrame) -> None:
    verdict = assess(whoi.iloc[:300])
    assert not verdict.kept
    assert {r.split()[0] for r in verdict.reasons} >= {"rows", "duration"}


def test_thresholds_come_from_the_config(whoi: pd.DataFrame) -> None:
    assert not assess(whoi, QualityConfig(min_rows=10**6)).kept
    assert assess(whoi, QualityConfig(max_time_gap_h=1.0)).metrics["segments"] > 1
    assert assess(whoi.iloc[:300], QualityConfig(min_rows=10, min_duration_h=0, min_extent_km=0)).kept
    with pytest.raises(ValueError, match="min_rows"):
        QualityConfig(min_rows=-1)


def test_the_reject_list_overrules_the_thresholds(whoi: pd.DataFrame, tmp_path: Path) -> None:
    path = tmp_path / "reject.txt"
    write_reject_list(path, {"whoi_406-20160902T1700": "wobbly salinity", "other": ""})
    path.write_text(path.read_text() + "\n# a note\nthird   # why not\n")
    reject = read_reject_list(path)
    assert reject == {"whoi_406-20160902T1700": "wobbly salinity", "other": "", "third": "why not"}
    verdict = assess(whoi, dataset_id="whoi_406-20160902T1700", reject_list=reject)
    assert not verdict.kept and verdict.reasons == ["on the reject list: wobbly salinity"]
    assert honour_reject_list(verdict, "whoi_406-20160902T1700", {}).kept
    assert QualityVerdict.from_dict(verdict.to_dict()) == verdict
    assert read_reject_list(tmp_path / "missing.txt") == {}


def test_one_degree_of_latitude_is_111_km() -> None:
    d = haversine_km(np.array([0.0]), np.array([0.0]), np.array([1.0]), np.array([0.0]))
    assert d[0] == pytest.approx(111.195, abs=0.01)
