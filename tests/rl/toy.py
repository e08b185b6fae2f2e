"""A tiny hand-built 3-D world and a 2-D one for fast RL tests (no data files, no planner cost)."""

from __future__ import annotations

import numpy as np

from rlpomcp.world.base import World
from rlpomcp.world.lattice import Lattice
from rlpomcp.world.sensors import AlongPath, Point


def _field(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    return 0.5 + 0.4 * np.sin(p[:, 0] / 40.0) * np.cos(p[:, 1] / 55.0)


def build_toy(variant: str | None, seed: int, split: str) -> World:
    """A 6 x 6 x 3 lattice 25 m apart (``variant="2d"``: a 7 x 7 grid with point sensing)."""
    rng = np.random.default_rng(seed + (1000 if split == "test" else 0))
    if variant == "2d":
        free = np.ones((7, 7), dtype=bool)
        free[3, 3] = False
        lattice = Lattice(np.zeros(2), np.full(2, 10.0), free)
        start = int(rng.choice(lattice.free_indices()))
        return World(f"toy/2d/{seed}", _field, lattice, Point(), start, {"scenario": "toy"})
    lattice = Lattice(np.zeros(3), np.full(3, 25.0), np.ones((6, 6, 3), dtype=bool))
    start = int(rng.choice(lattice.free_indices()))
    return World(f"toy/3d/{seed}", _field, lattice, AlongPath(4), start, {"scenario": "toy"})
