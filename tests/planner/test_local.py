"""The local planning belief: footprint cells, the exact posterior per cell, exact one-step rewards."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_triangular

from rlpomcp.belief.gp import GPBelief, SEKernel
from rlpomcp.errors import UsageError
from rlpomcp.ipp import Episode, EpisodeConfig
from rlpomcp.planner.local import (
    LOCAL_FANTASIES,
    CellTable,
    LocalBelief,
    merge_duplicates,
    reachable_cells,
)
from rlpomcp.planner.params import PlannerParams
from rlpomcp.planner.pomcp import POMCPConfig, POMCPPlanner
from rlpomcp.planner.rows import EdgeTable
from rlpomcp.world import CameraFootprint, Lattice, World

#: Short enough for ``auto`` to pick the local belief on a lattice of spacing 5 (at most one spacing).
SHORT = SEKernel(signal_var=0.1, lengthscale=2.0, noise_var=1e-3)
LONG = SEKernel(signal_var=0.1, lengthscale=10.0, noise_var=1e-3)


def _field(p: np.ndarray) -> np.ndarray:
    return 0.5 + 0.3 * np.sin(p[:, 0] / 3.0) * np.cos(p[:, 1] / 4.0)


def camera_world(kernel: SEKernel, side: int = 6) -> World:
    lattice = Lattice(np.zeros(2), np.full(2, 5.0), np.ones((side, side), dtype=bool))
    return World("test/camera", _field, lattice, CameraFootprint(5, 1.0), 7, kernel=kernel)


def _episode(
    world: World, kernel: SEKernel, moves: int, objective: str = "entropy", steps: int = 20
) -> Episode:
    belief = GPBelief(kernel, 2, 0.5)
    ep = Episode(world, EpisodeConfig(steps=steps, seed_samples=1, objective=objective), 0, belief=belief)
    rng = np.random.default_rng(5)
    pose = ep.pose
    for _ in range(moves):
        move = int(rng.choice(world.lattice.legal_moves(pose)))
        locs = world.move_locations(pose, move)
        belief.add(locs, world.sense(locs))
        pose = world.lattice.step(pose, move)
    ep.pose = pose
    return ep


def test_cells_are_the_footprints_edges_into_one_pose_share() -> None:
    world = camera_world(SHORT)
    table = EdgeTable.build(world)
    cells = CellTable.build(table, world.lattice.spacing)
    A = world.lattice.n_moves
    legal = np.flatnonzero(table.edge_loc[:, 0] >= 0)
    dest = np.array([world.lattice.step(int(e // A), int(e % A)) for e in legal])
    # One cell per destination pose, and a cell's points are the edge's sensed points.
    for pose in np.unique(dest):
        assert len(np.unique(cells.edge_cell[legal[dest == pose]])) == 1
    assert cells.n_cells == len(np.unique(dest))
    for e in legal[:10]:
        got = np.sort(cells.cell_px[cells.edge_cell[e]])
        np.testing.assert_array_equal(got, np.sort(table.edge_loc[e]))
    # Neighbours one spacing away (-x, +x, -y, +y); a strip is the neighbour's two rows nearest the cell.
    centre = table.loc_xyz[cells.cell_px].mean(1)
    steps = np.array([[-5.0, 0.0], [5.0, 0.0], [0.0, -5.0], [0.0, 5.0]])
    for c in range(cells.n_cells):
        for b in range(4):
            want = np.flatnonzero(np.all(np.abs(centre - (centre[c] + steps[b])) < 1e-9, axis=1))
            assert cells.nbr[c, b] == (want[0] if len(want) else -1)
            if cells.nbr[c, b] >= 0:
                gap = np.abs(table.loc_xyz[cells.strip[c, b]] - centre[c])[:, b // 2]
                np.testing.assert_array_equal(np.sort(gap), [3.0] * 5 + [4.0] * 5)


def test_merged_duplicates_are_one_observation_of_the_mean() -> None:
    X = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    y = np.array([1.0, 2.0, 3.0])
    Xd, yd, nd, ad = merge_duplicates(X, y, np.array([0.5, 1.0, 0.25]))
    order = np.argsort(Xd[:, 0])
    np.testing.assert_array_equal(Xd[order], [[0.0, 0.0], [1.0, 0.0]])
    np.testing.assert_array_equal(yd[order], [2.0, 2.0])
    np.testing.assert_array_equal(nd[order], [2, 1])
    np.testing.assert_array_equal(ad[order], [0.75, 1.0])


@pytest.mark.parametrize("kernel", [SHORT, LONG], ids=["short", "long"])
def test_cell_posterior_is_the_exact_gp_and_its_self_fantasies(kernel: SEKernel) -> None:
    """The mean is the full GP's; the variance too where every sample is within the radius (the long
    lengthscale on a small world), else to 0.3 % (samples beyond four lengthscales dropped); the variance
    after j fantasies of the cell is conditioning on j noisy looks at its points."""
    world = camera_world(kernel, side=4)
    ep = _episode(world, kernel, 6)
    belief = ep.belief
    # Revisit a cell: duplicates must merge without changing the posterior.
    locs = world.move_locations(ep.pose, int(world.lattice.legal_moves(ep.pose)[0]))
    belief.add(locs, world.sense(locs))
    table = EdgeTable.build(world)
    local = LocalBelief(CellTable.build(table, world.lattice.spacing))
    cells = np.arange(local.cells.n_cells)
    assert local.update(belief, table, np.ones(len(table.loc_xyz)), cells) == len(cells)
    s2, noise = kernel.signal_var, kernel.noise_var
    tol = {"atol": 1e-9 * s2, "rtol": 0} if kernel is LONG else {"atol": 0, "rtol": 3e-3}
    for c in cells:
        P = table.loc_xyz[local.cells.cell_px[c]]
        mu, var = belief.predict(P)
        np.testing.assert_allclose(local.cell_mu[c], mu, atol=1e-9, rtol=0)
        np.testing.assert_allclose(local.variance(c, 0), var, **tol)
        V = solve_triangular(belief.L, kernel(belief.X, P), lower=True)
        S = kernel(P, P) - V.T @ V
        for j in range(1, LOCAL_FANTASIES):
            after = S - S @ np.linalg.solve(S + noise / j * np.eye(len(P)), S)
            np.testing.assert_allclose(local.variance(c, j), np.diag(after), **tol)
        # One fantasy of the cell and of its neighbours in a mask: conditioning on the cell's points and
        # on each neighbour's strip, all with the observation noise.
        for mask in (1, 2, 5, 15):
            obs = [local.cells.cell_px[c]] + [
                local.cells.strip[c, b] for b in range(4) if mask >> b & 1 and local.cells.nbr[c, b] >= 0
            ]
            Q = table.loc_xyz[np.concatenate(obs)]
            R = np.vstack([P, Q])
            VR = solve_triangular(belief.L, kernel(belief.X, R), lower=True)
            SR = kernel(R, R) - VR.T @ VR
            n_p = len(P)
            after = SR[:n_p, :n_p] - SR[:n_p, n_p:] @ np.linalg.solve(
                SR[n_p:, n_p:] + noise * np.eye(len(Q)), SR[n_p:, :n_p]
            )
            np.testing.assert_allclose(local.variance(c, 1, mask), np.diag(after), **tol)
        assert local.cell_best[c] == pytest.approx(mu.max(), abs=1e-9)
    # Nothing new within any cell's radius: the next update recomputes nothing; another belief object
    # (even with the same samples) starts afresh.
    assert local.update(belief, table, np.ones(len(table.loc_xyz)), cells) == 0
    other = GPBelief(kernel, 2, 0.5)
    other.add(belief.X, belief.y)
    assert local.update(other, table, np.ones(len(table.loc_xyz)), cells) == len(cells)


@pytest.mark.parametrize("objective", ["entropy", "ei", "pi"])
def test_one_step_local_rewards_are_the_exact_planners(objective: str) -> None:
    """Depth 1 (one step left): no earlier fantasy, so the local belief's reward of each move is exact
    (a small world: every sample within the radius)."""
    world = camera_world(LONG, side=4)
    rewards = {}
    for mode in ("exact", "local"):
        ep = _episode(world, LONG, 5, objective, steps=1)
        planner = POMCPPlanner(POMCPConfig(belief=mode))
        planner.plan(ep, PlannerParams(rollouts=10, gamma=0.9, ttest_p=0.2, max_depth=3))
        assert planner.last.depth == 1
        assert planner.last.belief == mode
        rewards[mode] = planner.last.rewards
    np.testing.assert_allclose(rewards["local"], rewards["exact"], atol=1e-9, rtol=1e-9)


def test_a_revisit_in_a_simulation_is_scored_after_its_self_fantasy() -> None:
    """Depth 3 on a 1 x 3 strip, where simulations go back and forth over the same cells: each move's
    entropy is that of its cell after as many fantasies of it, and of its neighbours, as the
    simulation made before."""
    lattice = Lattice(np.zeros(2), np.full(2, 5.0), np.ones((1, 3), dtype=bool))
    world = World("test/strip", _field, lattice, CameraFootprint(5, 1.0), 0, kernel=SHORT)
    ep = _episode(world, SHORT, 0, "entropy")
    planner = POMCPPlanner(POMCPConfig(belief="local"))
    params = PlannerParams(rollouts=10, gamma=0.9, ttest_p=0.2, max_depth=3)
    planner.plan(ep, params)
    local = planner._local
    table = planner.edge_table(world)
    trace = planner.last
    A = lattice.n_moves
    for sim in range(trace.simulations):
        pose, seen = ep.pose, {}
        for t in range(trace.lengths[sim]):
            e = pose * A + int(trace.actions[sim, t])
            c = local.cells.edge_cell[e]
            mask = sum(1 << b for b in range(4) if seen.get(local.cells.nbr[c, b], 0) > 0)
            var = local.variance(c, seen.get(c, 0), mask)
            want = float(np.sum(0.5 * (np.log(2 * np.pi * np.e) + np.log(var))))
            assert trace.rewards[sim, t] == pytest.approx(want, abs=1e-9)
            seen[c] = seen.get(c, 0) + 1
            pose = table.transitions[pose, int(trace.actions[sim, t])]


def test_reachable_cells_are_those_within_the_depth() -> None:
    world = camera_world(SHORT, side=6)
    table = EdgeTable.build(world)
    cells = CellTable.build(table, world.lattice.spacing)
    root = 0
    one = reachable_cells(table.transitions, cells.edge_cell, root, 1)
    two = reachable_cells(table.transitions, cells.edge_cell, root, 2)
    assert set(one) <= set(two) and len(two) > len(one)
    assert len(reachable_cells(table.transitions, cells.edge_cell, root, 50)) == cells.n_cells


def test_auto_plans_short_lengthscale_camera_worlds_locally() -> None:
    short, long = camera_world(SHORT), camera_world(LONG)
    planner = POMCPPlanner()
    assert planner.planning_belief(short, _episode(short, SHORT, 1).belief) == "local"
    assert POMCPPlanner().planning_belief(long, _episode(long, LONG, 1).belief) == "binned"
    sampled = POMCPPlanner(POMCPConfig(observations="sample"))
    assert sampled.planning_belief(short, _episode(short, SHORT, 1).belief) == "binned"
    ep = _episode(short, SHORT, 4, "ei")
    d = planner.plan(ep, PlannerParams(rollouts=40, gamma=0.9, ttest_p=0.2, max_depth=6))
    assert planner.last.belief == "local" and d.moves[0] in short.lattice.legal_moves(ep.pose)
    assert np.all(np.isfinite(planner.last.rewards)) and np.any(planner.last.rewards != 0)


def test_local_belief_with_sampled_observations_is_rejected() -> None:
    with pytest.raises(UsageError, match="mean observations"):
        POMCPConfig(belief="local", observations="sample")
