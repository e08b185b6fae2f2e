"""Light-Field: the paper's field trial (a ground robot with a light sensor) as a simulation.

The trial: a 15 x 15 grid of poses 0.5 m apart, two 1440-lumen lights (one omnidirectional, one directed),
light reflected by the walls and the light already in the room, 50 steps. Here the room is the grid's own
7 m x 7 m square (wall reflectance 0.5), both lights stand 1.0 m above the floor, the directed one a 30
degree cone tilted 20 to 45 degrees from straight down, ambient light 30 lux; point sensing at floor level,
4 moves. The physics is :mod:`rlpomcp.world.light`; the field is the illuminance rescaled to [0, 1]
(``world.field.lux`` gives lux). The seed draws the lights' positions, the directed light's aim and the
start pose; ``train`` and ``test`` draw from disjoint seed streams, and the field trial itself is held out."""

from __future__ import annotations

import numpy as np

from rlpomcp.world.base import World
from rlpomcp.world.lattice import Lattice
from rlpomcp.world.light import LightField, Luminaire, aim_vector
from rlpomcp.world.sensors import Point

VARIANTS = ("two-lights",)
GRID_SIDE = 15
SPACING_M = 0.5
ROOM_M = (GRID_SIDE - 1) * SPACING_M
FLUX_LM = 1440.0
LIGHT_HEIGHT_M = 1.0
CONE_HALF_ANGLE_DEG = 30.0
TILT_RANGE_DEG = (20.0, 45.0)
WALL_REFLECTANCE = 0.5
AMBIENT_LUX = 30.0
WALL_CLEARANCE_M = 1.0
MIN_SEPARATION_M = 2.5
_SPLIT_ID = {"train": 0, "test": 1}


def place_lights(rng: np.random.Generator) -> tuple[Luminaire, Luminaire]:
    """Draw the omnidirectional and the directed luminaire of one room (rejection for the separation)."""
    lo, hi = WALL_CLEARANCE_M, ROOM_M - WALL_CLEARANCE_M
    omni_xy = rng.uniform(lo, hi, size=2)
    spot_xy = rng.uniform(lo, hi, size=2)
    while np.linalg.norm(spot_xy - omni_xy) < MIN_SEPARATION_M:
        spot_xy = rng.uniform(lo, hi, size=2)
    azimuth = float(rng.uniform(0.0, 360.0))
    tilt = float(rng.uniform(*TILT_RANGE_DEG))
    omni = Luminaire(np.r_[omni_xy, LIGHT_HEIGHT_M], FLUX_LM)
    spot = Luminaire(np.r_[spot_xy, LIGHT_HEIGHT_M], FLUX_LM, CONE_HALF_ANGLE_DEG, aim_vector(azimuth, tilt))
    return omni, spot


def build_light_field(variant: str | None, seed: int, split: str) -> World:
    """Build one Light-Field room (see the module docstring). Same arguments, same world."""
    if variant not in (None, *VARIANTS):
        raise ValueError(f"light-field has no variant {variant!r}; variants: {', '.join(VARIANTS)}")
    rng = np.random.default_rng([int(seed), _SPLIT_ID[split], 0x119])
    omni, spot = place_lights(rng)
    field = LightField((omni, spot), (ROOM_M, ROOM_M), WALL_REFLECTANCE, AMBIENT_LUX)
    lattice = Lattice(origin=np.zeros(2), spacing=SPACING_M, free=np.ones((GRID_SIDE, GRID_SIDE), dtype=bool))
    start = int(rng.integers(lattice.n_poses))
    info = {
        "scenario": "light-field",
        "variant": "two-lights",
        "split": split,
        "units": "lux, rescaled to [0, 1] over the room",
        "lux_min": field.lux_min,
        "lux_max": field.lux_max,
        "omni_xyh_m": ",".join(f"{v:.3f}" for v in omni.position),
        "spot_xyh_m": ",".join(f"{v:.3f}" for v in spot.position),
        "spot_aim": ",".join(f"{v:.3f}" for v in spot.aim),
        "spot_half_angle_deg": CONE_HALF_ANGLE_DEG,
        "flux_lm": FLUX_LM,
        "wall_reflectance": WALL_REFLECTANCE,
        "ambient_lux": AMBIENT_LUX,
    }
    return World(f"light-field/two-lights/s{seed}", field, lattice, Point(), start, info)
