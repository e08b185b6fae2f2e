"""Windows: fixed extent, contiguous and disjoint, rescaled, deterministic per seed."""

from __future__ import annotations

import numpy as np
import pytest

from rlpomcp.data.corpus import corpus_trajectories
from rlpomcp.data.windows import WindowConfig, cut_windows, min_area_box

CFG = WindowConfig(extent=1000.0, min_points=50, min_span=250.0)


@pytest.fixture(scope="module")
def trajectories():
    return {t.id: t for t in corpus_trajectories()}


@pytest.mark.parametrize("tid", ["whoi_406-20160902T1700", "Smilla77-20221208T1145", "SG542"])
def test_windows_fit_the_extent_and_are_rescaled(trajectories, tid):
    windows = cut_windows(trajectories[tid], "temperature", CFG, seed=0)
    assert len(windows) >= 5
    for w in windows:
        assert w.points.shape == (len(w.values), 3) and len(w.values) >= CFG.min_points
        assert np.all(w.points[:, :2] >= -1e-6) and np.all(w.points[:, :2] <= CFG.extent + 1e-6)
        assert np.ptp(w.points[:, 0]) >= CFG.min_span
        assert np.ptp(w.points[:, 0]) >= np.ptp(w.points[:, 1]) - 1e-6  # long side along x
        assert w.values.min() == 0.0 and w.values.max() == 1.0
        lo, hi = w.value_range
        table = trajectories[tid].table
        assert lo == pytest.approx(table["temperature"].iloc[w.rows[0] : w.rows[1]].min())
        assert w.units == "degC" and w.time_range[0] <= w.time_range[1]


def test_windows_are_contiguous_and_never_share_a_row(trajectories):
    windows = cut_windows(trajectories["whoi_406-20160902T1700"], "salinity", CFG, seed=3)
    rows = [w.rows for w in windows]
    assert all(a[1] <= b[0] for a, b in zip(rows, rows[1:], strict=False))
    assert [w.index for w in windows] == list(range(len(windows)))


def test_windows_are_deterministic_per_seed(trajectories):
    sg = trajectories["SG542"]
    a, b = cut_windows(sg, "temperature", CFG, seed=7), cut_windows(sg, "temperature", CFG, seed=7)
    assert [w.rows for w in a] == [w.rows for w in b]
    assert all(
        np.array_equal(x.points, y.points) and np.array_equal(x.values, y.values)
        for x, y in zip(a, b, strict=True)
    )
    other = cut_windows(sg, "temperature", CFG, seed=8)
    assert [w.rows for w in other] != [w.rows for w in a]


def test_windows_respect_a_row_range(trajectories):
    sg = trajectories["SG542"]
    windows = cut_windows(sg, "temperature", CFG, seed=0, rows=(1000, 3000))
    assert windows and all(w.rows[0] >= 1000 and w.rows[1] <= 3000 for w in windows)


def test_min_area_box_finds_the_angle_of_a_rotated_rectangle():
    rng = np.random.default_rng(0)
    local = rng.uniform([0, 0], [800, 100], size=(400, 2))
    theta = 0.6
    c, s = np.cos(theta), np.sin(theta)
    xy = local @ np.array([[c, s], [-s, c]]) + [5e5, 4e6]
    angle = min_area_box(xy)
    assert np.mod(angle - theta, np.pi) == pytest.approx(0.0, abs=0.02) or np.mod(
        angle - theta, np.pi
    ) == pytest.approx(np.pi, abs=0.02)


def test_windows_flatter_than_the_minimum_range_are_rejected(trajectories):
    from dataclasses import replace

    traj = trajectories["voto_sea067_m37_2022"]
    every = cut_windows(traj, "temperature", CFG, seed=0)
    spans = sorted(w.value_range[1] - w.value_range[0] for w in every)
    cut = spans[len(spans) // 2]
    kept = cut_windows(traj, "temperature", replace(CFG, min_range=cut), seed=0)
    assert 0 < len(kept) < len(every)
    assert all(w.value_range[1] - w.value_range[0] >= cut for w in kept)


def test_no_window_straddles_a_gap_in_time(trajectories):
    from dataclasses import replace

    traj = trajectories["sg015_labsea_2004"]  # two files, 2004-09 and 2005-02: one gap of months
    for w in cut_windows(traj, "temperature", replace(CFG, max_time_gap_h=12.0), seed=0):
        assert not (w.time_range[0].year == 2004 and w.time_range[1].year == 2005)
