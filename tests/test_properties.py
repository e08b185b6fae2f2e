"""Property: no move of any policy ever enters a masked pose or leaves the workspace.

Checked on random small lattices with random masks (2-D and 3-D) and on the shipped scenarios; the
episode loop itself raises on an illegal move, and the trace is checked pose by pose as well.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rlpomcp.baselines import Greedy, Lawnmower, RandomMoves
from rlpomcp.belief.gp import GPBelief
from rlpomcp.ipp import Episode, EpisodeConfig, default_kernel
from rlpomcp.scenarios import make_world
from rlpomcp.world.base import World
from rlpomcp.world.lattice import Lattice
from rlpomcp.world.raster import largest_component
from rlpomcp.world.sensors import AlongPath, Point

POLICIES = {"lawnmower": Lawnmower, "random": RandomMoves, "greedy": Greedy}


def _run(world: World, name: str, config: EpisodeConfig, seed: int) -> list[int]:
    """The episode loop with fixed GP hyperparameters (no refits: the property is about moves)."""
    episode = Episode(world, config, seed, belief_factory=lambda w: GPBelief(default_kernel(w), w.ndim, 0.5))
    policy = POLICIES[name]()
    policy.reset(episode)
    while not episode.done:
        episode.execute(policy.act(episode))
    return [r.pose for r in episode.records]


def _field(points: np.ndarray) -> np.ndarray:
    return 0.5 + 0.5 * np.sin(points[:, 0]) * np.cos(0.7 * points[:, 1])


@st.composite
def small_worlds(draw) -> World:
    ndim = draw(st.sampled_from([2, 3]))
    shape = tuple(draw(st.integers(2, 6)) for _ in range(ndim))
    bits = draw(st.lists(st.booleans(), min_size=int(np.prod(shape)), max_size=int(np.prod(shape))))
    free = np.array(bits, dtype=bool).reshape(shape)
    if ndim == 2:
        free = largest_component(free)
    spacing = draw(st.sampled_from([0.5, 3.0, 25.0]))
    lattice = Lattice(origin=np.zeros(ndim), spacing=spacing, free=free)
    if free.sum() < 2 or not any(len(lattice.legal_moves(p)) for p in lattice.free_indices()):
        free = np.zeros(shape, dtype=bool)
        free.flat[:2] = True  # two neighbours along the last axis (isolated free poses have no move)
        lattice = Lattice(origin=np.zeros(ndim), spacing=spacing, free=free)
    start = int(draw(st.sampled_from(lattice.free_indices().tolist())))
    if len(lattice.legal_moves(start)) == 0:
        start = int(next(p for p in lattice.free_indices() if len(lattice.legal_moves(p))))
    sensor = Point() if ndim == 2 else AlongPath(3)
    return World("prop", _field, lattice, sensor, start)


def _assert_stays_in_the_workspace(world: World, poses: list[int]) -> None:
    lattice = world.lattice
    grid = np.array(np.unravel_index([world.start, *poses], lattice.shape)).T
    assert np.all((grid >= 0) & (grid < np.array(lattice.shape)))
    assert all(lattice.free.ravel()[p] for p in poses)
    steps = np.abs(np.diff(grid, axis=0)).sum(axis=1)
    assert np.all(steps == 1)  # one lattice move at a time: never a jump through the mask


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    world=small_worlds(),
    name=st.sampled_from(sorted(POLICIES)),
    seed=st.integers(0, 1000),
    steps=st.integers(1, 25),
    objective=st.sampled_from(["entropy", "ei", "pi"]),
)
def test_no_policy_leaves_a_random_small_lattice_or_enters_its_mask(world, name, seed, steps, objective):
    if all(len(world.lattice.legal_moves(p)) == 0 for p in world.lattice.free_indices()):
        return
    config = EpisodeConfig(steps=steps, seed_samples=2, objective=objective)
    poses = _run(world, name, config, seed)
    assert len(poses) == steps
    _assert_stays_in_the_workspace(world, poses)


_WORLDS: dict[tuple[str, int], World] = {}


def _scenario_world(spec: str, seed: int) -> World:
    if (spec, seed) not in _WORLDS:
        _WORLDS[(spec, seed)] = make_world(spec, seed)
    return _WORLDS[(spec, seed)]


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    spec=st.sampled_from(["bay-camera:srtm", "bay-camera:topobathy", "light-field"]),
    world_seed=st.integers(0, 2),
    name=st.sampled_from(sorted(POLICIES)),
    seed=st.integers(0, 1000),
)
def test_no_policy_leaves_a_scenario_workspace_or_enters_its_mask(spec, world_seed, name, seed):
    world = _scenario_world(spec, world_seed)
    _assert_stays_in_the_workspace(world, _run(world, name, EpisodeConfig(steps=12, seed_samples=2), seed))
