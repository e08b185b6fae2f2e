"""The binned planning belief: cells of camera footprints, exactness when every cell holds one point, auto."""

from __future__ import annotations

import numpy as np
import pytest

from rlpomcp.belief.gp import GPBelief, SEKernel
from rlpomcp.belief.summary import BinnedBelief, aggregation_variance, group
from rlpomcp.errors import UsageError
from rlpomcp.ipp import Episode, EpisodeConfig
from rlpomcp.planner.params import PlannerParams
from rlpomcp.planner.pomcp import POMCPConfig, POMCPPlanner
from rlpomcp.planner.rows import EdgeTable, SummaryTable
from rlpomcp.world import CameraFootprint, Lattice, Point, World

KERNEL = SEKernel(signal_var=0.1, lengthscale=10.0, noise_var=1e-3)


def _field(p: np.ndarray) -> np.ndarray:
    return 0.5 + 0.3 * np.sin(p[:, 0] / 7.0) * np.cos(p[:, 1] / 9.0)


def camera_world(pixels: int = 5) -> World:
    lattice = Lattice(np.zeros(2), np.full(2, float(pixels)), np.ones((8, 8), dtype=bool))
    return World("test/camera", _field, lattice, CameraFootprint(pixels, 1.0), 27, kernel=KERNEL)


def point_world() -> World:
    lattice = Lattice(np.zeros(2), np.full(2, 5.0), np.ones((8, 8), dtype=bool))
    return World("test/points", _field, lattice, Point(), 27, kernel=KERNEL)


def test_group_keeps_first_appearance_order() -> None:
    label, members, counts = group(np.array([[3], [1], [3], [2], [1]]))
    assert label.tolist() == [0, 1, 0, 2, 1]
    assert counts.tolist() == [2, 2, 1]
    assert members.tolist() == [[0, 2], [1, 4], [3, -1]]


def test_aggregation_variance_is_zero_for_one_point_and_grows_with_the_cell() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 4.0], [4.0, 4.0]])
    var = aggregation_variance(pts, np.array([[0, -1], [0, 1], [2, 3]]), KERNEL)
    assert var[0] == 0.0 and 0 < var[1] < var[2] < KERNEL.signal_var


def test_camera_footprints_become_one_cell_of_their_pixel_count() -> None:
    world = camera_world()
    exact = EdgeTable.build(world)
    summary = SummaryTable.build(exact, world.lattice.origin, world.lattice.spacing)
    assert exact.k == 25 and summary.table.k == 1
    legal = np.flatnonzero(exact.edge_loc[:, 0] >= 0)
    np.testing.assert_array_equal(summary.weight[summary.table.edge_loc[legal, 0]], 25.0)
    # Each cell's centroid is the pose the camera moved to (its footprint is centred there).
    A = world.lattice.n_moves
    for e in legal[:20]:
        dest = world.lattice.step(int(e // A), int(e % A))
        centroid = summary.table.loc_xyz[summary.table.edge_loc[e, 0]]
        np.testing.assert_allclose(centroid, world.lattice.positions(np.array([dest]))[0], atol=1e-9)
    noise = summary.noise(KERNEL)
    assert np.all(noise > KERNEL.noise_var / 25)


def _episode(world: World, samples: int, objective: str = "entropy") -> Episode:
    belief = GPBelief(KERNEL, 2, 0.5)
    ep = Episode(world, EpisodeConfig(steps=20, seed_samples=1, objective=objective), 0, belief=belief)
    rng = np.random.default_rng(3)
    pose = ep.pose
    for _ in range(samples):
        move = int(rng.choice(world.lattice.legal_moves(pose)))
        locs = world.move_locations(pose, move)
        belief.add(locs, world.sense(locs))
        pose = world.lattice.step(pose, move)
    return ep


def test_binned_belief_is_the_exact_gp_when_every_cell_holds_one_sample() -> None:
    world = point_world()
    ep = _episode(world, 0)
    X = world.lattice.positions(np.array([0, 9, 18, 40]))
    ep.belief.add(X, world.sense(X))
    binned = BinnedBelief.from_belief(ep.belief, world.lattice.origin, np.full(2, 5.0))
    q = np.random.default_rng(0).uniform(0, 35, (30, 2))
    for got, want in zip(binned.predict(q), ep.belief.predict(q), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)


@pytest.mark.parametrize("objective", ["entropy", "ei", "pi"])
def test_binned_planning_equals_exact_with_one_point_per_cell(objective: str) -> None:
    world = point_world()
    rewards = {}
    for mode in ("exact", "binned"):
        ep = _episode(world, 0, objective)
        planner = POMCPPlanner(POMCPConfig(belief=mode))
        planner.plan(ep, PlannerParams(rollouts=30, gamma=0.9, ttest_p=0.2, max_depth=5))
        assert planner.last.belief == mode
        rewards[mode] = planner.last.rewards
    np.testing.assert_allclose(rewards["binned"], rewards["exact"], atol=1e-10, rtol=0)


def test_auto_bins_camera_worlds_only_and_plans_legal_moves() -> None:
    camera = camera_world()
    planner = POMCPPlanner()
    assert planner.planning_belief(camera) == "binned"
    assert POMCPPlanner().planning_belief(point_world()) == "exact"
    ep = _episode(camera, 6, "ei")
    d = planner.plan(ep, PlannerParams(rollouts=40, gamma=0.9, ttest_p=0.2, max_depth=6))
    assert planner.last.belief == "binned" and d.moves[0] in camera.lattice.legal_moves(ep.pose)
    assert np.all(np.isfinite(planner.last.rewards)) and np.any(planner.last.rewards != 0)


def test_bad_cell_is_rejected() -> None:
    with pytest.raises(UsageError, match="cell=0"):
        POMCPConfig(cell=0.0)
    with pytest.raises(UsageError, match="exact, binned"):
        POMCPConfig(belief="sparse")
