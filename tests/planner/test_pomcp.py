"""POMCP: exact counts on tiny trees, parameter validation, budgets, legality, fast path == reference path."""

from __future__ import annotations

import numpy as np
import pytest
from planner_worlds import analytic_field, make_episode

from rlpomcp.belief.gp import GPBelief, SEKernel
from rlpomcp.errors import UsageError
from rlpomcp.ipp import Episode, EpisodeConfig
from rlpomcp.planner.params import PlannerParams
from rlpomcp.planner.pomcp import POMCPConfig, POMCPPlanner
from rlpomcp.planner.reference import replay
from rlpomcp.world import Lattice, Point, World

KERNEL = SEKernel(signal_var=0.1, lengthscale=10.0, noise_var=1e-4)


def line_world(n: int = 3) -> World:
    """``n`` poses 10 m apart along x (2-D, one row): only left (0) and right (1) are ever legal."""
    lattice = Lattice(np.zeros(2), np.full(2, 10.0), np.ones((n, 1), dtype=bool))
    return World("test/line", lambda p: 0.1 * p[:, 0] / 10.0, lattice, Point(), n // 2, kernel=KERNEL)


def line_episode(world: World, steps: int = 10, budget: int = 1000, sample_at: float = 0.0) -> Episode:
    belief = GPBelief(KERNEL, 2, 0.5)
    ep = Episode(world, EpisodeConfig(steps=steps, seed_samples=1, rollout_budget=budget), 0, belief=belief)
    belief.add(np.array([[sample_at, 0.0]]), np.array([0.3]))
    return ep


def test_generator_calls_are_counted_exactly() -> None:
    world = line_world(5)
    ep = line_episode(world)
    planner = POMCPPlanner()
    d = planner.plan(ep, PlannerParams(rollouts=10, gamma=0.9, ttest_p=0.05, max_depth=3))
    assert d.generator_calls == 30 and d.rollouts == 10
    assert planner.last is not None and int(planner.last.lengths.sum()) == 30
    short = line_episode(world, steps=2)
    assert planner.plan(short, PlannerParams(10, 0.9, 0.05, 3)).generator_calls == 20


def test_tiny_tree_one_move_clearly_wins() -> None:
    # Pose 1 of 3; the belief has sampled pose 0 (left), so right is the unexplored, higher-entropy move.
    ep = line_episode(line_world(3))
    planner = POMCPPlanner()
    d = planner.plan(ep, PlannerParams(rollouts=10, gamma=0.9, ttest_p=0.05, max_depth=3))
    tree = planner.last.tree
    assert d.moves[0] == 1
    assert tree.visits[0] == 10 and tree.visits[tree.child[0, 0]] + tree.visits[tree.child[0, 1]] == 10
    assert np.all(tree.child[0, 2:] == -1)  # forward/back are illegal on a single row
    # UCB tries the unvisited legal moves first, in move order.
    assert list(planner.last.actions[:2, 0]) == [0, 1]
    # The first simulated reward is the entropy at the left pose under the belief.
    _, var = ep.belief.predict(world_pos(ep, 0))
    assert planner.last.rewards[0, 0] == pytest.approx(ep.objective.total(np.zeros(1), var, 0.0), abs=1e-12)


def world_pos(ep: Episode, pose: int) -> np.ndarray:
    return ep.world.lattice.positions(np.array([pose]))


def test_nodes_store_discounted_returns() -> None:
    ep = line_episode(line_world(5))
    planner = POMCPPlanner()
    gamma = 0.7
    planner.plan(ep, PlannerParams(rollouts=12, gamma=gamma, ttest_p=0.05, max_depth=3))
    tr = planner.last
    root_kids = [c for c in tr.tree.child[0] if c >= 0]
    stored = np.concatenate([tr.tree.returns(c) for c in root_kids])
    want = tr.rewards[:, 0] + gamma * tr.rewards[:, 1] + gamma**2 * tr.rewards[:, 2]
    np.testing.assert_allclose(np.sort(stored), np.sort(want), atol=1e-12)
    for c in root_kids:
        assert tr.tree.value_sum[c] == pytest.approx(tr.tree.returns(c).sum())


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rollouts": 5}, r"rollouts=5 is out of range; it must lie in \[10, 300\]"),
        ({"gamma": 0.995}, r"gamma=0.995 is out of range; it must lie in \[0.1, 0.99\]"),
        ({"ttest_p": 0.5}, r"ttest_p=0.5 is out of range"),
        ({"max_depth": 16}, r"max_depth=16 is out of range; it must lie in \[3, 15\]"),
        ({"gamma": float("nan")}, r"gamma=nan is not finite"),
        ({"rollouts": 10.5}, r"rollouts=10.5 must be an integer"),
    ],
)
def test_parameters_out_of_range_are_rejected(kwargs: dict, message: str) -> None:
    with pytest.raises(UsageError, match=message):
        PlannerParams(**kwargs)


def test_planner_rejects_bad_inputs() -> None:
    ep = line_episode(line_world(3))
    with pytest.raises(UsageError, match="PlannerParams"):
        POMCPPlanner().plan(ep, {"rollouts": 10})  # type: ignore[arg-type]
    with pytest.raises(UsageError, match="mean, sample"):
        POMCPConfig(observations="mode")
    with pytest.raises(UsageError, match="exploration"):
        POMCPConfig(exploration=-1.0)


def test_the_episode_rollout_budget_is_respected() -> None:
    world = line_world(5)
    ep = line_episode(world, budget=25)
    d = POMCPPlanner().plan(ep, PlannerParams(rollouts=100, gamma=0.9, ttest_p=0.05, max_depth=4))
    assert d.rollouts == 25 and d.generator_calls == 100
    ep.execute(d)
    assert ep.remaining_rollouts == 0
    d = POMCPPlanner().plan(ep, PlannerParams(rollouts=100, gamma=0.9, ttest_p=0.05, max_depth=4))
    assert d.rollouts == 0 and d.generator_calls == len(world.lattice.legal_moves(ep.pose))


def test_only_legal_moves_are_simulated() -> None:
    free = np.ones((6, 6, 3), dtype=bool)
    free[2:4, 2:4, :] = False
    lattice = Lattice(np.zeros(3), np.full(3, 25.0), free)
    from rlpomcp.world import AlongPath

    kernel = SEKernel(1 / 12, 100.0, 1e-4)
    world = World("test/masked", analytic_field, lattice, AlongPath(3), 0, kernel=kernel)
    ep = make_episode(world, n_samples=20)
    planner = POMCPPlanner()
    d = planner.plan(ep, PlannerParams(rollouts=50, gamma=0.9, ttest_p=0.2, max_depth=8))
    tr = planner.last
    assert tr.simulations == 50 and int(np.max(tr.lengths[: tr.simulations])) >= 2
    for s in range(tr.simulations):
        pose = tr.root
        for t in range(tr.lengths[s]):
            pose = lattice.step(pose, int(tr.actions[s, t]))  # raises on an illegal move
    pose = ep.pose  # the committed plan is a legal path from the pose it was planned at
    for move in d.moves:
        assert move in lattice.legal_moves(pose).tolist()
        pose = lattice.step(pose, int(move))


@pytest.mark.parametrize(
    ("objective", "zscore", "observations"),
    [
        ("entropy", "textbook", "mean"),
        ("ei", "textbook", "mean"),
        ("ei", "paper", "mean"),
        ("pi", "textbook", "mean"),
        ("pi", "paper", "sample"),
        ("ei", "textbook", "sample"),
    ],
)
def test_fast_path_equals_reference_path(
    world: World, objective: str, zscore: str, observations: str
) -> None:
    ep = make_episode(world, n_samples=40, objective=objective, zscore=zscore)
    planner = POMCPPlanner(POMCPConfig(observations=observations))
    planner.plan(ep, PlannerParams(rollouts=10, gamma=0.9, ttest_p=0.2, max_depth=6))
    tr = planner.last
    ref = replay(tr, ep.belief, world, ep.objective, sampled=observations == "sample")
    np.testing.assert_allclose(tr.rewards, ref, atol=1e-8, rtol=0)
    assert np.any(tr.rewards != 0)


def _rewards(planner: POMCPPlanner, ep: Episode, seed: int) -> np.ndarray:
    ep.rng = np.random.default_rng(seed)
    planner.plan(ep, PlannerParams(rollouts=30, gamma=0.9, ttest_p=0.2, max_depth=8))
    return planner.last.rewards


def test_cached_rows_stay_exact_as_the_belief_grows_and_refits(world: World) -> None:
    ep = make_episode(world, n_samples=40, objective="ei")
    warm = POMCPPlanner()
    for step in range(3):
        got = _rewards(warm, ep, step)
        np.testing.assert_allclose(got, _rewards(POMCPPlanner(), ep, step), atol=1e-10, rtol=0)
        ep.execute(warm.plan(ep, PlannerParams(10, 0.9, 0.2, 3)).moves[:1])
    ep.belief.set_kernel(SEKernel(0.05, 60.0, 1e-4))
    np.testing.assert_allclose(_rewards(warm, ep, 9), _rewards(POMCPPlanner(), ep, 9), atol=1e-10, rtol=0)


def test_same_seed_same_plan(world: World) -> None:
    a = POMCPPlanner().plan(make_episode(world, 30, seed=3), PlannerParams(40, 0.9, 0.2, 6))
    b = POMCPPlanner().plan(make_episode(world, 30, seed=3), PlannerParams(40, 0.9, 0.2, 6))
    assert a == b


def test_early_stop_reports_the_rollouts_it_ran(world: World) -> None:
    ep = make_episode(world, 30)
    planner = POMCPPlanner(POMCPConfig(early_stop=True))
    d = planner.plan(ep, PlannerParams(rollouts=300, gamma=0.9, ttest_p=0.05, max_depth=5))
    assert d.rollouts == planner.last.simulations <= 300
    assert d.generator_calls == int(planner.last.lengths.sum())
