"""The pose lattice: transitions stay on the grid, never enter a masked pose, and follow the moves."""

from __future__ import annotations

import numpy as np
import pytest

from rlpomcp.world.lattice import MOVES_2D, MOVES_3D, Lattice


def _random_lattice(shape: tuple[int, ...], seed: int) -> Lattice:
    free = np.random.default_rng(seed).random(shape) < 0.7
    return Lattice(origin=np.zeros(len(shape)), spacing=2.0, free=free)


@pytest.mark.parametrize("shape", [(5, 4), (3, 4, 5)])
@pytest.mark.parametrize("seed", range(5))
def test_transitions_stay_on_the_grid_and_out_of_masked_poses(shape, seed):
    lattice = _random_lattice(shape, seed)
    grid = np.array(np.unravel_index(np.arange(lattice.n_poses), shape)).T
    flat_free = lattice.free.ravel()
    for pose in range(lattice.n_poses):
        for move, nxt in enumerate(lattice.transitions[pose]):
            target = grid[pose] + lattice.moves[move]
            on_grid = bool(np.all((target >= 0) & (target < shape)))
            if nxt >= 0:
                assert flat_free[pose] and flat_free[nxt] and on_grid
                assert np.array_equal(grid[nxt], target)
            else:
                target_free = on_grid and flat_free[np.ravel_multi_index(tuple(target), shape)]
                assert not (flat_free[pose] and target_free)


def test_masked_poses_have_no_moves_out():
    lattice = _random_lattice((6, 6), 3)
    assert np.all(lattice.transitions[~lattice.free.ravel()] == -1)


def test_a_two_by_two_lattice_has_the_hand_computed_transitions():
    lattice = Lattice(origin=np.zeros(2), spacing=1.0, free=np.array([[True, True], [True, False]]))
    # poses: 0=(0,0) 1=(0,1) 2=(1,0) 3=(1,1, masked); moves: left, right, forward, back
    expected = [[-1, 2, 1, -1], [-1, -1, -1, 0], [0, -1, -1, -1], [-1, -1, -1, -1]]
    assert lattice.transitions.tolist() == expected
    assert lattice.legal_moves(0).tolist() == [1, 2]


def test_step_raises_on_an_illegal_move_and_returns_the_neighbour_otherwise():
    lattice = Lattice(origin=np.zeros(2), spacing=1.0, free=np.ones((3, 3), dtype=bool))
    with pytest.raises(ValueError, match="not legal"):
        lattice.step(0, 0)
    assert lattice.step(0, 1) == 3


def test_positions_are_origin_plus_index_times_spacing():
    lattice = Lattice(
        origin=np.array([10.0, 20.0, 0.0]),
        spacing=np.array([25.0, 25.0, 5.0]),
        free=np.ones((2, 3, 4), dtype=bool),
    )
    pose = int(np.ravel_multi_index((1, 2, 3), (2, 3, 4)))
    assert np.allclose(lattice.positions(pose), [35.0, 70.0, 15.0])
    assert lattice.positions(np.array([0, pose])).shape == (2, 3)


def test_move_sets_have_the_papers_sizes():
    assert len(MOVES_3D) == 6 and len(MOVES_2D) == 4
    assert np.all(np.abs(MOVES_3D).sum(axis=1) == 1) and np.all(np.abs(MOVES_2D).sum(axis=1) == 1)


def test_nearest_free_never_returns_a_masked_pose():
    lattice = _random_lattice((7, 7), 11)
    for point in np.random.default_rng(0).uniform(-5, 20, size=(30, 2)):
        assert lattice.free.ravel()[lattice.nearest_free(point)]
