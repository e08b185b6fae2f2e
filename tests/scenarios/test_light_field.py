"""Light-Field worlds: the field trial's grid, lights and sensor, deterministic per seed."""

from __future__ import annotations

import numpy as np
import pytest

from rlpomcp.scenarios import make_world
from rlpomcp.scenarios.light import FLUX_LM, MIN_SEPARATION_M, WALL_CLEARANCE_M
from rlpomcp.world.light import omni_intensity
from rlpomcp.world.sensors import Point


def test_the_grid_is_15_by_15_poses_half_a_metre_apart_with_a_point_sensor():
    world = make_world("light-field", 0)
    assert world.lattice.shape == (15, 15) and np.allclose(world.lattice.spacing, 0.5)
    assert world.lattice.free.all() and world.lattice.n_moves == 4
    assert isinstance(world.sensor, Point)
    assert np.allclose(world.lattice.positions(world.lattice.n_poses - 1), [7.0, 7.0])


def test_two_1440_lumen_lights_one_omni_one_directed():
    field = make_world("light-field", 0).field
    omni, spot = field.sources
    assert omni.flux_lm == spot.flux_lm == FLUX_LM
    assert omni.half_angle_deg is None and spot.half_angle_deg is not None
    assert spot.aim[2] < 0.0


@pytest.mark.parametrize("seed", range(4))
def test_lights_are_placed_apart_and_clear_of_the_walls(seed):
    omni, spot = make_world("light-field", seed).field.sources
    assert np.linalg.norm(omni.position[:2] - spot.position[:2]) >= MIN_SEPARATION_M
    for light in (omni, spot):
        xy = light.position[:2]
        assert np.all(xy >= WALL_CLEARANCE_M) and np.all(xy <= 7.0 - WALL_CLEARANCE_M)


def test_same_seed_same_room_and_splits_differ():
    a, b = make_world("light-field", 5), make_world("light-field", 5)
    assert a.info == b.info and a.start == b.start
    assert make_world("light-field", 5, "train").info["omni_xyh_m"] != a.info["omni_xyh_m"]


def test_lux_stays_available_and_the_field_is_it_rescaled():
    world = make_world("light-field", 1)
    points, truth = world.evaluation_points()
    lux = world.field.lux(points)
    lo, hi = world.info["lux_min"], world.info["lux_max"]
    assert np.allclose(truth, (lux - lo) / (hi - lo))
    assert lo >= world.info["ambient_lux"]
    omni = world.field.sources[0]
    below = world.field.lux(omni.position[None, :2])[0]
    assert below > omni_intensity(FLUX_LM) / omni.position[2] ** 2 + world.info["ambient_lux"]
