"""Planner-free baselines: lawnmower coverage and re-routing, random draws, greedy's one-step choice."""

from __future__ import annotations

import numpy as np
import pytest

from rlpomcp.baselines import Greedy, Lawnmower, RandomMoves, shortest_moves, survey_lines, survey_waypoints
from rlpomcp.belief.gp import GPBelief, SEKernel
from rlpomcp.ipp import Episode, EpisodeConfig, run_episode
from rlpomcp.methods import make_policy
from rlpomcp.records import Decision
from rlpomcp.world.base import World
from rlpomcp.world.lattice import Lattice
from rlpomcp.world.sensors import AlongPath, Point


def _world(free: np.ndarray, start: int = 0, spacing: float = 1.0) -> World:
    lattice = Lattice(origin=np.zeros(free.ndim), spacing=spacing, free=free)
    sensor = Point() if free.ndim == 2 else AlongPath(2)
    return World("toy", lambda p: np.sin(p[:, 0]) + np.cos(p[:, 1]), lattice, sensor, start)


def _grid(world: World, poses: list[int]) -> np.ndarray:
    return np.array(np.unravel_index(poses, world.lattice.shape)).T


def test_factories_build_the_registered_policies():
    assert isinstance(make_policy("lawnmower"), Lawnmower)
    assert isinstance(make_policy("random"), RandomMoves)
    assert isinstance(make_policy("greedy"), Greedy)


def test_shortest_moves_goes_around_a_wall():
    free = np.ones((3, 3), dtype=bool)
    free[1, :2] = False  # wall from x=1 across y=0..1
    lattice = Lattice(np.zeros(2), 1.0, free)
    moves = shortest_moves(lattice, 0, int(np.ravel_multi_index((2, 0), (3, 3))))
    assert moves is not None and len(moves) == 6
    pose = 0
    for move in moves:
        pose = lattice.step(pose, move)
    assert pose == np.ravel_multi_index((2, 0), (3, 3))


def test_shortest_moves_is_none_when_unreachable():
    free = np.array([[True, False, True]])
    assert shortest_moves(Lattice(np.zeros(2), 1.0, free), 0, 2) is None


def test_survey_lines_fit_the_budget():
    assert survey_lines(breadth=15, length=15, per_step=1, budget=50) == 2
    assert survey_lines(breadth=4, length=5, per_step=1, budget=30) == 4
    assert survey_lines(breadth=30, length=30, per_step=1, budget=10) == 1


def test_lawnmower_on_an_open_grid_is_a_boustrophedon_that_visits_every_pose_once():
    world = _world(np.ones((5, 4), dtype=bool))
    trace = run_episode(world, Lawnmower(), EpisodeConfig(steps=30), seed=0)  # budget for 4 full rows
    first = trace.poses[:19]
    assert len(set(first) | {0}) == 20  # every pose in n - 1 moves: no revisits
    rows = _grid(world, first)[:, 1]
    assert np.all(np.diff(rows) >= 0)  # rows are swept in order, turning at the edge


def test_lawnmower_turns_at_the_mask_edge_and_resumes_a_blocked_row():
    free = np.ones((7, 5), dtype=bool)
    free[3, 1:4] = False  # a pier splitting the middle rows
    world = _world(free)
    trace = run_episode(world, Lawnmower(), EpisodeConfig(steps=60), seed=0)
    visited = set(trace.poses) | {world.start}
    assert visited == set(world.lattice.free_indices().tolist())


def test_lawnmower_keeps_moving_after_the_survey_is_done():
    world = _world(np.ones((3, 3), dtype=bool))
    trace = run_episode(world, Lawnmower(), EpisodeConfig(steps=40), seed=0)
    assert trace.steps == 40 and len(set(trace.poses[20:])) > 2


def test_lawnmower_undulates_in_depth_in_3d():
    world = _world(np.ones((8, 3, 4), dtype=bool), spacing=10.0)
    trace = run_episode(world, Lawnmower(), EpisodeConfig(steps=24), seed=0)
    grid = _grid(world, trace.poses)
    assert {0, 3} <= set(grid[:, 2].tolist())  # touches the surface and the deepest layer
    z = np.r_[0, grid[:, 2]]
    assert np.sum(np.diff(np.sign(np.diff(z))[np.diff(z) != 0]) != 0) >= 2  # turns in depth: a yo-yo


def test_survey_waypoints_are_free_poses_only():
    free = np.random.default_rng(0).random((6, 6)) < 0.6
    free[0, 0] = True
    waypoints = survey_waypoints(Lattice(np.zeros(2), 1.0, free), 0, 3)
    assert all(free.ravel()[w] for w in waypoints)


def test_random_draws_every_legal_move_from_the_episode_rng():
    world = _world(np.ones((3, 3), dtype=bool), start=4)
    episode = Episode(world, EpisodeConfig(steps=5), seed=0)
    policy = RandomMoves()
    policy.reset(episode)
    picks = {policy.act(episode).moves[0] for _ in range(60)}
    assert picks == {0, 1, 2, 3}
    again = Episode(world, EpisodeConfig(steps=5), seed=0)
    first = [policy.act(again).moves[0] for _ in range(5)]
    again = Episode(world, EpisodeConfig(steps=5), seed=0)
    assert first == [policy.act(again).moves[0] for _ in range(5)]


def _greedy_episode(objective: str, samples: np.ndarray, values: np.ndarray) -> Episode:
    world = _world(np.ones((3, 1), dtype=bool), start=1)
    episode = Episode(world, EpisodeConfig(steps=3, objective=objective), seed=0)
    episode.belief = GPBelief(SEKernel(0.1, 1.0, 1e-4), 2, 0.5)
    episode.belief.add(samples, values)
    return episode


def test_greedy_entropy_moves_away_from_what_it_has_sampled():
    episode = _greedy_episode("entropy", np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.3, 0.3]))
    assert Greedy().act(episode) == Decision((1,))  # right, towards the unsampled pose


def test_greedy_ei_moves_towards_the_higher_predicted_mean():
    samples = np.array([[-0.5, 0.0], [1.0, 0.0], [2.5, 0.0]])
    episode = _greedy_episode("ei", samples, np.array([0.1, 0.5, 0.9]))
    assert Greedy().act(episode) == Decision((1,))


def test_greedy_never_reads_the_truth():
    world = _world(np.ones((4, 4), dtype=bool))
    episode = Episode(world, EpisodeConfig(steps=3, objective="pi"), seed=0)

    def forbidden(points: np.ndarray) -> np.ndarray:
        raise AssertionError("greedy peeked at the ground truth")

    world.field = forbidden
    decision = Greedy().act(episode)
    assert decision.moves[0] in episode.legal_moves().tolist()


@pytest.mark.parametrize("policy", [Lawnmower, RandomMoves, Greedy])
def test_a_pose_without_legal_moves_is_an_error_not_a_silent_stay(policy):
    world = _world(np.array([[True, False], [False, False]]))
    episode = Episode(world, EpisodeConfig(steps=2), seed=0)
    pol = policy()
    pol.reset(episode)
    with pytest.raises(ValueError, match="no legal move"):
        pol.act(episode)
