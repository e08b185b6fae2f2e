"""A bay-camera world from the user's own raster: .npy / netCDF grid, mask rules, the CLI."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from matplotlib import cbook

from rlpomcp.cli import main
from rlpomcp.errors import UsageError
from rlpomcp.scenarios.user_raster import build_user_raster_world, free_pixels, parse_mask


@pytest.fixture(scope="module")
def topobathy(tmp_path_factory) -> Path:
    with cbook.get_sample_data("topobathy.npz") as data:
        topo = np.asarray(data["topo"], dtype=np.float64)[::-1]  # north-up
    path = tmp_path_factory.mktemp("raster") / "topobathy.npy"
    np.save(path, topo)
    return path


def test_mask_rules_parse_and_mask_land():
    assert parse_mask("land:>0") == ("land", ">", 0.0)
    grid = np.array([[-5.0, 2.0], [np.nan, -1.0]])
    assert free_pixels(grid, "land:>0").tolist() == [[True, False], [False, True]]
    assert free_pixels(grid, "water:<=-2").tolist() == [[True, False], [False, False]]
    with pytest.raises(UsageError, match="land:<op><number>"):
        parse_mask("sea>0")


def test_a_npy_raster_becomes_a_world_that_names_its_source(topobathy: Path):
    w = build_user_raster_world(topobathy, "land:>0", seed=3)
    assert w.info["source"] == str(topobathy) and w.info["mask_rule"] == "land:>0"
    assert w.lattice.free.sum() > 50 and w.lattice.free.ravel()[w.start]
    again = build_user_raster_world(topobathy, "land:>0", seed=3)
    assert again.start == w.start


def test_a_netcdf_grid_is_read_with_xarray(tmp_path: Path, topobathy: Path):
    import xarray as xr

    topo = np.load(topobathy)
    lat = np.linspace(50, 48, topo.shape[0])
    path = tmp_path / "grid.nc"
    xr.Dataset({"elevation": (("lat", "lon"), topo)}, coords={"lat": lat}).to_netcdf(path, engine="scipy")
    w = build_user_raster_world(path, "land:>0", seed=0)
    assert w.lattice.free.sum() == build_user_raster_world(topobathy, "land:>0", seed=0).lattice.free.sum()


def test_a_geotiff_is_read_with_rasterio(tmp_path: Path, topobathy: Path):
    rasterio = pytest.importorskip("rasterio")
    topo = np.load(topobathy)
    path = tmp_path / "topobathy.tif"
    profile = {
        "driver": "GTiff",
        "height": topo.shape[0],
        "width": topo.shape[1],
        "count": 1,
        "dtype": "float64",
    }
    with rasterio.open(path, "w", **profile) as dst:
        dst.write(topo, 1)
    w = build_user_raster_world(path, "land:>0", seed=0)
    assert w.lattice.free.sum() == build_user_raster_world(topobathy, "land:>0", seed=0).lattice.free.sum()


def test_simulate_runs_on_a_user_raster(topobathy: Path, capsys: pytest.CaptureFixture[str]):
    argv = [
        "simulate",
        "--world",
        str(topobathy),
        "--mask",
        "land:>0",
        "--method",
        "naive-pomcp",
        "--steps",
        "3",
        "--rollout-budget",
        "60",
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "bay-camera/user/topobathy" in out and f"source={topobathy}" in out
    assert main([*argv[:3], "--method", "naive-pomcp"]) == 2
    assert "--world needs --mask" in capsys.readouterr().err


def test_simulate_picks_exactly_the_named_window(capsys: pytest.CaptureFixture[str]):
    argv = [
        "simulate",
        "--scenario",
        "ocean-ctd:temperature",
        "--dataset",
        "sg005_isr_2008",
        "--window",
        "2",
        "--method",
        "naive-pomcp",
        "--steps",
        "3",
        "--rollout-budget",
        "60",
    ]
    assert main(argv) == 0
    assert "window=sg005_isr_2008/temperature/2" in capsys.readouterr().out


def test_windows_lists_the_split_in_seed_order(capsys: pytest.CaptureFixture[str]):
    assert main(["windows", "--scenario", "ocean-ctd", "--split", "test"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split()[0] == "0" and "distinct test windows of ocean-ctd" in lines[-1]
    assert int(lines[-1].split()[0]) >= 30


@pytest.mark.parametrize(
    "values, message",
    [
        (np.full((8, 8), "a"), "dtype <U1 is not a raster of numbers"),
        (np.arange(64).reshape(8, 8) + 1j, "complex values (dtype complex128)"),
        (np.ones((8, 8), bool), "dtype bool is not a raster of numbers"),
        (np.zeros((8, 8), dtype=[("a", "f4"), ("b", "f4")]), "is not a raster of numbers"),
        (np.full((8, 8), "2020-01-01", dtype="datetime64[D]"), "dtype datetime64[D]"),
    ],
)
def test_a_npy_that_is_not_real_numbers_is_one_line_exit_2(tmp_path, capsys, values, message):
    path = tmp_path / "bad.npy"
    np.save(path, values)
    rc = main(["simulate", "--world", str(path), "--mask", "land:>100", "--method", "random", "--steps", "2"])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert rc == 2 and out == ""
    assert len(lines) == 1 and lines[0].startswith(f"rlpomcp: error: {path}: ") and message in lines[0]


def test_a_complex_geotiff_is_refused_not_cast_to_its_real_part(tmp_path: Path):
    rasterio = pytest.importorskip("rasterio")
    from rlpomcp.errors import DataError

    path = tmp_path / "complex.tif"
    profile = {"driver": "GTiff", "height": 8, "width": 8, "count": 1, "dtype": "complex64"}
    with rasterio.open(path, "w", **profile) as dst:
        dst.write((np.arange(64).reshape(8, 8) + 1j).astype(np.complex64), 1)
    with pytest.raises(DataError, match="complex values"):
        build_user_raster_world(path, "land:>100", seed=0)


def _tile(tmp_path: Path, rows: slice = slice(None), cols: slice = slice(None)) -> Path:
    """The shipped SRTM tile (north-up, as a user would save it), or a crop of it, as a user's .npy."""
    from importlib.resources import files

    with (files("rlpomcp") / "assets" / "raster" / "N17E073.npy").open("rb") as fh:
        tile = np.load(fh)
    path = tmp_path / "N17E073.npy"
    np.save(path, tile[rows, cols])
    return path


def test_a_large_raster_is_read_by_a_camera_of_at_most_5_x_5_points(tmp_path: Path):
    """360 x 360 pixels: poses every 12 pixels, and the 12 x 12-pixel footprint is read as 5 x 5 points
    2.4 pixels apart (not 144), which abut the neighbouring footprints' points."""
    from rlpomcp.planner.rows import EdgeTable

    w = build_user_raster_world(_tile(tmp_path), "land:<0", seed=0)
    assert w.info["stride_px"] == 12 and w.info["camera_points"] == 5 and w.info["camera_spacing_px"] == 2.4
    assert w.lattice.free.shape == (30, 30) and EdgeTable.build(w).k == 25
    pose = int(np.flatnonzero(w.lattice.free.ravel())[0])
    move = int(w.lattice.legal_moves(pose)[0])
    pts = w.move_locations(pose, move)
    end = w.lattice.positions(np.array([w.lattice.step(pose, move)]))[0]
    np.testing.assert_allclose(np.unique(pts[:, 0] - end[0]), [-4.8, -2.4, 0.0, 2.4, 4.8], atol=1e-12)
    np.testing.assert_allclose(np.unique(pts[:, 1] - end[1]), [-4.8, -2.4, 0.0, 2.4, 4.8], atol=1e-12)


def test_a_small_raster_keeps_one_point_per_pixel(topobathy: Path):
    from rlpomcp.planner.rows import EdgeTable

    w = build_user_raster_world(topobathy, "land:>0", seed=0)
    assert w.info["stride_px"] == 4 and w.info["camera_points"] == 4 and EdgeTable.build(w).k == 16


def test_auto_plans_a_user_raster_on_the_fast_belief(tmp_path: Path):
    """The rule of ``POMCPConfig(belief="auto")`` on user rasters: a camera of more than 8 points plans
    binned at the raster's starting kernel (2 pose spacings), locally once a kernel's lengthscale is at
    most one spacing; a camera of at most 8 points plans on the exact belief."""
    from rlpomcp.belief.gp import GPBelief, SEKernel
    from rlpomcp.planner.pomcp import POMCPPlanner

    w = build_user_raster_world(_tile(tmp_path), "land:<0", seed=0)
    spacing = float(w.lattice.spacing[0])
    assert spacing == 12.0 and w.kernel.scales(2)[0] == 2 * spacing

    def mode(world, lengthscale: float) -> str:
        kernel = SEKernel(w.kernel.signal_var, lengthscale, w.kernel.noise_var)
        return POMCPPlanner().planning_belief(world, GPBelief(kernel, 2, 0.5))

    assert POMCPPlanner().planning_belief(w, GPBelief(w.kernel, 2, 0.5)) == "binned"
    assert mode(w, spacing) == "local" and mode(w, 0.5 * spacing) == "local"
    assert mode(w, 1.01 * spacing) == "binned"
    tiny = build_user_raster_world(_tile(tmp_path, slice(0, 40), slice(100, 140)), "land:<0", 0, stride=2)
    assert tiny.info["camera_points"] == 2 and mode(tiny, 1.0) == "exact" and mode(tiny, 100.0) == "exact"
