"""Light physics against hand-computed values: inverse square, Lambert's cosine, cones, wall images."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rlpomcp.world.light import (
    LightField,
    Luminaire,
    aim_vector,
    cone_intensity,
    image_sources,
    omni_intensity,
)

PHI = 1440.0
I_OMNI = PHI / (4 * math.pi)  # 114.59 cd


def test_intensities_spread_the_flux_over_the_sphere_or_the_cone():
    assert omni_intensity(PHI) == pytest.approx(114.5916, rel=1e-6)
    assert cone_intensity(PHI, 30.0) == pytest.approx(PHI / (2 * math.pi * (1 - math.cos(math.pi / 6))))
    assert cone_intensity(PHI, 90.0) == pytest.approx(2 * omni_intensity(PHI))  # a hemisphere
    assert cone_intensity(PHI, 180.0) == pytest.approx(omni_intensity(PHI))  # the whole sphere


def test_directly_below_an_omni_light_without_walls_is_i_over_h_squared():
    light = Luminaire(np.array([2.0, 3.0, 1.5]), PHI)
    assert light.illuminance(np.array([[2.0, 3.0]]))[0] == pytest.approx(I_OMNI / 1.5**2)


def test_off_axis_illuminance_follows_inverse_square_with_lamberts_cosine():
    h, d = 1.0, 2.0
    light = Luminaire(np.array([0.0, 0.0, h]), PHI)
    expected = I_OMNI * h / (h * h + d * d) ** 1.5  # I cos(i) / r^2 with cos(i) = h / r
    assert light.illuminance(np.array([[d, 0.0], [0.0, -d]])) == pytest.approx([expected, expected])


def test_a_downward_cone_lights_inside_its_half_angle_and_nothing_outside():
    h = 1.0
    spot = Luminaire(np.array([0.0, 0.0, h]), PHI, 30.0, np.array([0.0, 0.0, -1.0]))
    i_cone = cone_intensity(PHI, 30.0)  # 1710.6 cd
    edge = h * math.tan(math.radians(30.0))
    lux = spot.illuminance(np.array([[0.0, 0.0], [0.5, 0.0], [edge + 0.01, 0.0]]))
    assert lux[0] == pytest.approx(i_cone / h**2) and lux[0] == pytest.approx(1710.6, rel=1e-3)
    assert lux[1] == pytest.approx(i_cone * h / (h * h + 0.25) ** 1.5)
    assert lux[2] == 0.0


def test_a_downward_cone_puts_all_its_flux_on_the_floor():
    spot = Luminaire(np.array([0.0, 0.0, 1.0]), PHI, 30.0)
    step = 0.005
    xs = np.arange(-0.7, 0.7, step) + step / 2
    xx, yy = np.meshgrid(xs, xs, indexing="ij")
    flux = spot.illuminance(np.column_stack([xx.ravel(), yy.ravel()])).sum() * step * step
    assert flux == pytest.approx(PHI, rel=0.01)


def test_a_tilted_cone_aims_where_it_says():
    aim = aim_vector(90.0, 45.0)
    assert np.allclose(aim, [0.0, math.sqrt(0.5), -math.sqrt(0.5)])
    spot = Luminaire(np.array([1.0, 1.0, 1.0]), PHI, 20.0, aim)
    lux = spot.illuminance(np.array([[1.0, 2.0], [1.0, 0.0], [1.0, 1.0]]))
    assert lux[0] > 0.0 and lux[1] == 0.0 and lux[2] == 0.0


def test_wall_images_mirror_position_and_aim_and_weaken_by_the_reflectance():
    spot = Luminaire(np.array([1.0, 2.0, 1.0]), PHI, 30.0, aim_vector(0.0, 40.0))
    images = image_sources((spot,), (7.0, 5.0), 0.5)
    assert len(images) == 5
    positions = sorted(tuple(np.round(s.position, 9)) for s in images[1:])
    assert positions == sorted([(-1.0, 2.0, 1.0), (13.0, 2.0, 1.0), (1.0, -2.0, 1.0), (1.0, 8.0, 1.0)])
    west = next(s for s in images[1:] if s.position[0] == -1.0)
    assert west.gain == 0.5 and west.aim[0] == pytest.approx(-spot.aim[0])


def test_one_bounce_in_a_room_matches_the_hand_computed_sum():
    room, rho, ambient = (7.0, 7.0), 0.5, 30.0
    field = LightField((Luminaire(np.array([1.0, 3.5, 1.0]), PHI),), room, rho, ambient)
    # at (1, 3.5): direct I/h^2; images at horizontal distances 2 (x=0 wall), 12 (x=7), 7 and 7 (y walls)
    direct = I_OMNI / 1.0
    images = sum(rho * I_OMNI * 1.0 / (1.0 + d * d) ** 1.5 for d in (2.0, 12.0, 7.0, 7.0))
    assert field.lux(np.array([[1.0, 3.5]]))[0] == pytest.approx(ambient + direct + images)
    assert images == pytest.approx(0.5 * I_OMNI * (5**-1.5 + 145**-1.5 + 2 * 50**-1.5))


def test_reflecting_walls_brighten_the_floor_near_them():
    light = (Luminaire(np.array([1.0, 3.5, 1.0]), PHI),)
    bare, walled = LightField(light, (7.0, 7.0), 0.0), LightField(light, (7.0, 7.0), 0.8)
    near_wall = np.array([[0.0, 3.5]])
    assert walled.lux(near_wall)[0] > bare.lux(near_wall)[0] * 1.5


def test_field_is_the_lux_rescaled_to_unit_range_over_the_room():
    field = LightField((Luminaire(np.array([3.0, 3.0, 1.0]), PHI),), (7.0, 7.0), 0.5, 30.0)
    pts = np.random.default_rng(0).uniform(0.0, 7.0, size=(200, 2))
    assert np.allclose(field(pts), (field.lux(pts) - field.lux_min) / (field.lux_max - field.lux_min))
    assert field(np.array([[3.0, 3.0]]))[0] == pytest.approx(1.0)
    assert field(pts).min() >= 0.0 and field(pts).max() <= 1.0


def test_a_light_outside_the_room_is_refused():
    with pytest.raises(ValueError, match="inside the room"):
        LightField((Luminaire(np.array([8.0, 3.0, 1.0]), PHI),), (7.0, 7.0))
