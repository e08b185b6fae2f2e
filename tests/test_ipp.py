"""The episode loop: reproducible per seed, honest rewards, and every method runs on every scenario."""

from __future__ import annotations

import numpy as np
import pytest

from rlpomcp.baselines import Greedy, Lawnmower, RandomMoves
from rlpomcp.ipp import Episode, EpisodeConfig, run_episode
from rlpomcp.methods import METHODS, make_policy
from rlpomcp.records import Decision
from rlpomcp.scenarios import SCENARIOS, make_world

#: Methods that run without a trained checkpoint: the paper's learned methods all carry "rl" in their name.
PLANNER_FREE_OR_FIXED = [name for name in METHODS.names() if "rl" not in name.split("-")]


@pytest.mark.parametrize("policy", [Lawnmower, RandomMoves, Greedy])
def test_same_seed_same_episode(policy):
    world = make_world("light-field", 2)
    config = EpisodeConfig(steps=12, objective="ei")
    first = run_episode(world, policy(), config, seed=7).to_dict()
    again = run_episode(make_world("light-field", 2), policy(), config, seed=7).to_dict()
    assert first == again


def test_different_seeds_give_different_random_walks():
    world = make_world("light-field", 0)
    a = run_episode(world, RandomMoves(), EpisodeConfig(steps=15), seed=1)
    b = run_episode(world, RandomMoves(), EpisodeConfig(steps=15), seed=2)
    assert a.poses != b.poses


def test_trace_adds_up():
    world = make_world("bay-camera:topobathy", 0)
    trace = run_episode(world, Lawnmower(), EpisodeConfig(steps=4), seed=0)
    assert trace.steps == 4 == len(trace.poses) == len(trace.rewards)
    assert trace.cumulative_reward == pytest.approx(sum(trace.rewards))
    assert np.allclose(trace.positions, world.lattice.positions(np.array(trace.poses)))
    assert trace.n_samples == 5 + 4 * world.info["footprint_px"] ** 2
    assert np.isfinite(trace.rmse) and trace.rmse >= 0.0


def test_the_reward_scores_the_true_values_under_the_belief_before_the_sample():
    world = make_world("light-field", 0)
    episode = Episode(world, EpisodeConfig(steps=3, objective="ei"), seed=0)
    move = int(episode.legal_moves()[0])
    locs = world.move_locations(episode.pose, move)
    _, var = episode.belief.predict(locs)
    expected = episode.objective.total(world.sense(locs), var, episode.belief.best_mean())
    assert episode.execute([move]) == pytest.approx(expected)


def test_execute_refuses_illegal_and_empty_decisions():
    world = make_world("light-field", 0)
    episode = Episode(world, EpisodeConfig(steps=3), seed=0)
    corner = Episode(world, EpisodeConfig(steps=3), seed=0)
    corner.pose = 0  # (0, 0): left and back leave the room
    with pytest.raises(ValueError, match="not legal"):
        corner.execute([0])
    with pytest.raises(ValueError, match="at least one move"):
        episode.execute(Decision(()))


def test_a_multi_move_decision_stops_at_the_budget():
    world = make_world("light-field", 0)
    episode = Episode(world, EpisodeConfig(steps=2), seed=0)
    episode.pose = 0
    episode.execute(Decision((1, 1, 1)))
    assert episode.step_index == 2 and episode.done


@pytest.mark.parametrize("method", PLANNER_FREE_OR_FIXED)
@pytest.mark.parametrize("scenario", SCENARIOS.names())
def test_every_method_runs_on_every_scenario(scenario, method):
    world = make_world(scenario, 0)
    trace = run_episode(world, make_policy(method), EpisodeConfig(steps=5, rollout_budget=200), seed=0)
    assert trace.steps == 5 and np.isfinite(trace.cumulative_reward)
    assert all(world.lattice.free.ravel()[p] for p in trace.poses)
