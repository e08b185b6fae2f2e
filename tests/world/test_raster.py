"""Raster worlds: bilinear field, clamped edges, the largest connected water component."""

from __future__ import annotations

import numpy as np
import pytest

from rlpomcp.world.raster import RasterField, largest_component, pose_mask, raster_to_xy, raster_world


def test_raster_to_xy_puts_north_up_rows_into_east_north_order():
    image = np.array([[1, 2, 3], [4, 5, 6]])  # row 0 is north
    xy = raster_to_xy(image)
    assert xy.shape == (3, 2)
    assert xy[0, 0] == 4 and xy[0, 1] == 1 and xy[2, 1] == 3


def test_field_is_exact_at_pixel_centres_and_bilinear_between():
    grid = np.array([[0.0, 1.0], [2.0, 3.0]])
    field = RasterField(grid, pixel_size=2.0)
    assert np.allclose(field(np.array([[0.0, 0.0], [2.0, 2.0], [0.0, 2.0]])), [0.0, 3.0, 1.0])
    assert field(np.array([[1.0, 1.0]]))[0] == pytest.approx(1.5)
    assert field(np.array([[1.0, 0.0]]))[0] == pytest.approx(1.0)


def test_field_clamps_points_outside_the_raster_to_its_edge():
    field = RasterField(np.array([[0.0, 1.0], [2.0, 3.0]]))
    assert np.allclose(field(np.array([[-5.0, -5.0], [9.0, 9.0], [0.5, 7.0]])), [0.0, 3.0, 2.0])


def test_largest_component_keeps_only_the_biggest_four_connected_region():
    mask = np.array([[1, 1, 0, 1], [1, 0, 0, 1], [0, 0, 1, 1], [1, 0, 1, 1]], dtype=bool)
    kept = largest_component(mask)
    assert kept.sum() == 6 and kept[0, 3] and kept[3, 3] and not kept[0, 0] and not kept[3, 0]


def test_diagonal_neighbours_are_not_connected():
    kept = largest_component(np.array([[1, 0], [0, 1]], dtype=bool))
    assert kept.sum() == 1


def test_pose_mask_samples_every_stride_pixels():
    water = np.zeros((10, 7), dtype=bool)
    water[:, :4] = True
    assert pose_mask(water, 3).shape == (4, 3)
    assert pose_mask(water, 3)[:, :2].all() and not pose_mask(water, 3)[:, 2].any()


def test_raster_world_has_a_camera_of_stride_pixels_and_a_free_start():
    grid = np.linspace(0, 1, 30 * 20).reshape(30, 20)
    water = np.ones_like(grid, dtype=bool)
    water[10:20, 5:] = False
    world = raster_world("toy", grid, water, 5, np.array([50.0, 50.0]))
    assert world.lattice.shape == (6, 4) and world.sensor.pixels == 5
    assert world.lattice.free.ravel()[world.start]
    assert not world.lattice.free[2:4, 1:].any()
