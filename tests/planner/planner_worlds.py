"""Hand-built worlds for the planner tests: a 3-D lattice with an analytic field and along-path sensing."""

from __future__ import annotations

import numpy as np

from rlpomcp.belief.gp import GPBelief, SEKernel
from rlpomcp.ipp import Episode, EpisodeConfig
from rlpomcp.world import AlongPath, Lattice, World


def analytic_field(points: np.ndarray) -> np.ndarray:
    """A smooth field on about [0, 1]: two bumps over a depth gradient."""
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    bump = np.exp(-((x - 150) ** 2 + (y - 300) ** 2) / 2e4) + 0.6 * np.exp(
        -((x - 400) ** 2 + (y - 100) ** 2) / 1e4
    )
    return 0.2 + 0.6 * bump + 0.1 * z / 250.0


def make_world(shape: tuple[int, int, int] = (20, 20, 10), spacing: float = 25.0, n_points: int = 4) -> World:
    """A ``shape`` lattice ``spacing`` m apart sensing ``n_points`` along each move."""
    lattice = Lattice(np.zeros(3), np.full(3, spacing), np.ones(shape, dtype=bool))
    start = lattice.nearest_free(np.array([250.0, 250.0, 100.0]))
    kernel = SEKernel(signal_var=1.0 / 12.0, lengthscale=(100.0, 100.0, 100.0), noise_var=1e-4)
    return World("test/analytic", analytic_field, lattice, AlongPath(n_points), start, kernel=kernel)


def make_episode(
    world: World,
    n_samples: int = 200,
    seed: int = 0,
    objective: str = "entropy",
    zscore: str = "textbook",
    steps: int = 50,
    budget: int = 100_000,
) -> Episode:
    """An episode whose fixed-hyperparameter belief holds ``n_samples`` samples along a random walk."""
    config = EpisodeConfig(
        steps=steps, seed_samples=min(n_samples, 5), rollout_budget=budget, objective=objective, zscore=zscore
    )
    belief = GPBelief(world.kernel, world.ndim, 0.5)
    ep = Episode(world, config, seed, belief=belief)
    rng = np.random.default_rng(seed + 1000)
    pose = ep.pose
    while belief.n < n_samples:
        moves = world.lattice.legal_moves(pose)
        a = int(rng.choice(moves))
        locs = world.move_locations(pose, a)
        belief.add(locs, world.sense(locs))
        pose = world.lattice.step(pose, a)
    return ep
