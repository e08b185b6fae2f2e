"""Sensors return the locations they should: along-path end point, one point, the camera footprint."""

from __future__ import annotations

import numpy as np
import pytest

from rlpomcp.scenarios import make_world
from rlpomcp.world.sensors import AlongPath, CameraFootprint, Point


def test_along_path_samples_evenly_including_the_end_and_excluding_the_start():
    start, end = np.array([0.0, 0.0, 10.0]), np.array([25.0, 0.0, 10.0])
    locs = AlongPath(n_points=4).locations(start, end)
    assert locs.shape == (4, 3)
    assert np.allclose(locs[-1], end)
    assert np.allclose(locs[:, 0], [6.25, 12.5, 18.75, 25.0])
    assert not np.any(np.all(np.isclose(locs, start), axis=1))


def test_point_senses_only_the_end_pose():
    locs = Point().locations(np.array([0.0, 0.0]), np.array([0.5, 1.0]))
    assert locs.shape == (1, 2) and np.allclose(locs, [[0.5, 1.0]])


@pytest.mark.parametrize("pixels", [1, 3, 5])
def test_camera_footprint_is_a_centred_square_of_pixels(pixels):
    end = np.array([10.0, 20.0])
    locs = CameraFootprint(pixels=pixels, pixel_spacing=2.0).locations(np.zeros(2), end)
    assert locs.shape == (pixels * pixels, 2)
    assert np.allclose(locs.mean(axis=0), end)
    assert np.allclose(locs.max(axis=0) - locs.min(axis=0), (pixels - 1) * 2.0)
    assert len({tuple(p) for p in np.round(locs, 9)}) == pixels * pixels


@pytest.mark.parametrize("variant", ["srtm", "topobathy"])
def test_bay_camera_footprints_of_neighbouring_poses_abut_without_overlap(variant):
    world = make_world(f"bay-camera:{variant}", 0)
    stride = world.info["stride_px"]
    pose = world.start
    move = int(world.lattice.legal_moves(pose)[0])
    here = world.sensor.locations(np.zeros(2), world.lattice.positions(pose))
    there = world.move_locations(pose, move)
    assert there.shape == (stride * stride, 2)
    assert np.allclose(there.mean(axis=0), world.lattice.positions(world.lattice.step(pose, move)))
    assert not {tuple(p) for p in np.round(here, 6)} & {tuple(p) for p in np.round(there, 6)}
    gap = np.min(np.linalg.norm(here[:, None, :] - there[None, :, :], axis=2))
    assert gap == pytest.approx(world.info["pixel_size_m"])


def test_light_field_senses_one_point_per_move():
    world = make_world("light-field", 0)
    move = int(world.lattice.legal_moves(world.start)[0])
    assert world.move_locations(world.start, move).shape == (1, 2)
