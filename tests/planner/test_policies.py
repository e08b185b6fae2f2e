"""The planner-backed methods: the parameter seam, the baselines' schedules, and a real planning signal."""

from __future__ import annotations

import numpy as np
import pytest
from planner_worlds import make_episode

from rlpomcp.ipp import Episode, EpisodeConfig, run_episode
from rlpomcp.methods import MethodOptions, make_policy
from rlpomcp.planner.params import PlannerParams
from rlpomcp.planner.policies import NAIVE_PARAMS, BetaRolloutSchedule, PlannerPolicy
from rlpomcp.planner.pomcp import POMCPPlanner
from rlpomcp.world import World


class Recording:
    """A parameter policy that hands out a fixed schedule and records when it was asked."""

    def __init__(self) -> None:
        self.asked: list[int] = []
        self.resets = 0

    def reset(self, episode: Episode) -> None:
        self.resets += 1

    def params(self, episode: Episode) -> PlannerParams:
        self.asked.append(episode.step_index)
        return PlannerParams(rollouts=10 + len(self.asked), gamma=0.5, ttest_p=0.001, max_depth=3)


def test_planner_policy_asks_the_parameter_policy_at_every_plan(world: World) -> None:
    seam = Recording()
    policy = PlannerPolicy(POMCPPlanner(), seam, "recorded")
    ep = Episode(world, EpisodeConfig(steps=4, rollout_budget=1000), 0)
    policy.reset(ep)
    while not ep.done:
        remaining = ep.remaining_steps
        decision = policy.act(ep)
        assert decision.params == PlannerParams(10 + len(seam.asked), 0.5, 0.001, 3)
        assert decision.generator_calls == decision.rollouts * min(3, remaining)
        ep.execute(decision)
    assert seam.resets == 1 and len(seam.asked) == len(ep.decisions)
    trace = ep.trace("recorded")
    assert [p["rollouts"] for p in trace.params] == [10 + i for i in range(1, trace.plans + 1)]
    assert trace.rollouts_used == sum(p["rollouts"] for p in trace.params)


def test_beta_schedule_allocates_by_the_cumulative_curve_and_carries_unused_rollouts(world: World) -> None:
    ep = make_episode(world, n_samples=5, budget=5000)
    sched = BetaRolloutSchedule()
    assert sched.rollouts(ep) == 10  # 5000 * (1/50)^6 is ~0: the range's floor
    ep.records.extend([None] * 40)  # type: ignore[list-item]  # pretend 40 moves were made
    ep.rollouts_used = 100
    # 5000 * (41/50)^6 - 100 = 1420.5... -> capped at 300
    assert sched.rollouts(ep) == 300
    ep.rollouts_used = 1500
    assert sched.rollouts(ep) == int(5000 * (41 / 50) ** 6 - 1500)
    ep.rollouts_used = 5000
    assert sched.rollouts(ep) == 10
    assert sched.params(ep).ttest_p == 0.05


@pytest.mark.parametrize("method", ["naive-pomcp", "tuned-pomcp"])
def test_registered_methods_run_and_record_their_parameters(world: World, method: str) -> None:
    trace = run_episode(world, make_policy(method), EpisodeConfig(steps=5, rollout_budget=300), 1)
    assert trace.method == method and trace.steps == 5
    assert trace.generator_calls > 0 and trace.rollouts_used <= 300
    assert len(trace.params) == trace.plans and trace.params[0].keys() == NAIVE_PARAMS.as_dict().keys()


def test_method_options_override_the_naive_parameters(world: World) -> None:
    params = PlannerParams(rollouts=12, gamma=0.3, ttest_p=0.001, max_depth=3)
    trace = run_episode(
        world, make_policy("naive-pomcp", MethodOptions(params=params)), EpisodeConfig(steps=2), 0
    )
    assert all(p == params.as_dict() for p in trace.params)


def test_pomcp_beats_random_on_cumulative_entropy_on_ocean_ctd() -> None:
    from rlpomcp.scenarios import make_world

    pomcp, rand = [], []
    for seed in range(3):
        w = make_world("ocean-ctd", seed)
        config = EpisodeConfig(steps=20, objective="entropy")
        pomcp.append(run_episode(w, make_policy("naive-pomcp"), config, seed).cumulative_reward)
        rand.append(run_episode(w, make_policy("random"), config, seed).cumulative_reward)
    assert np.mean(pomcp) > np.mean(rand)
    assert sum(p > r for p, r in zip(pomcp, rand, strict=True)) >= 2
