"""Planner-backed move policies and the classical baselines ``naive-pomcp`` and ``tuned-pomcp``.

:class:`PlannerPolicy` is the seam the learned agent plugs into: at each planning step it asks a
:class:`~rlpomcp.base.ParameterPolicy` for the four parameters and runs the planner with them.

* ``naive-pomcp``: fixed conservative parameters (:data:`NAIVE_PARAMS`) with the t-test.
* ``tuned-pomcp``: the predecessor paper's best configuration (Denniston et al., ICRA 2021): the
  episode's rollout budget spread over the moves by a cumulative Beta(6, 1) curve (rollouts left unused
  by a plan are carried forward), t-test at p < 0.05, and the best-arm early stop at the root.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from scipy.special import betainc

from rlpomcp.base import PARAM_RANGES, Decision, MethodOptions, ParameterPolicy, PlannerParams
from rlpomcp.methods import REFERENCE_METHOD
from rlpomcp.planner.params import NAIVE_PARAMS, TUNED_PARAMS, FixedParameters
from rlpomcp.planner.pomcp import POMCPConfig, POMCPPlanner

if TYPE_CHECKING:
    from rlpomcp.ipp import Episode

__all__ = [
    "NAIVE_PARAMS",
    "TUNED_PARAMS",
    "BetaRolloutSchedule",
    "PlannerPolicy",
    "make_naive_pomcp",
    "make_tuned_pomcp",
]


class PlannerPolicy:
    """A move policy that plans with ``planner`` using the parameters ``parameter_policy`` gives."""

    def __init__(self, planner: POMCPPlanner, parameter_policy: ParameterPolicy, name: str) -> None:
        self.planner = planner
        self.parameter_policy = parameter_policy
        self.name = name

    def reset(self, episode: Episode) -> None:
        """Reset the parameter policy for a new episode."""
        self.parameter_policy.reset(episode)

    def act(self, episode: Episode) -> Decision:
        """Ask for this step's parameters, then plan."""
        return self.planner.plan(episode, self.parameter_policy.params(episode))


@dataclass
class BetaRolloutSchedule:
    """Rollouts per plan from a cumulative Beta(alpha, beta) curve over the episode's moves.

    Before move ``i`` of ``B`` the planner should have used ``cdf((i + 1) / B) * budget`` rollouts in all;
    a plan gets the difference to what was used (so unused rollouts carry forward), clipped to the
    rollout range [10, 300]. The predecessor's allocator (``CumulativeBetaDistributions``) does the same.

    Attributes:
        base: the other three parameters.
        alpha: first Beta shape parameter.
        beta: second Beta shape parameter.
    """

    base: PlannerParams = TUNED_PARAMS
    alpha: float = 6.0
    beta: float = 1.0

    def reset(self, episode: Episode) -> None:
        return None

    def rollouts(self, episode: Episode) -> int:
        """This plan's rollout allocation."""
        fraction = (episode.step_index + 1) / episode.config.steps
        target = float(betainc(self.alpha, self.beta, min(fraction, 1.0))) * episode.config.rollout_budget
        lo, hi = PARAM_RANGES["rollouts"]
        return int(min(max(target - episode.rollouts_used, lo), hi))

    def params(self, episode: Episode) -> PlannerParams:
        return PlannerParams(self.rollouts(episode), self.base.gamma, self.base.ttest_p, self.base.max_depth)


def make_naive_pomcp(options: MethodOptions) -> PlannerPolicy:
    """``naive-pomcp``: :data:`NAIVE_PARAMS` (or ``options.params``) at every step, t-test commitment."""
    return PlannerPolicy(POMCPPlanner(), FixedParameters(options.params or NAIVE_PARAMS), REFERENCE_METHOD)


def make_tuned_pomcp(options: MethodOptions) -> PlannerPolicy:
    """``tuned-pomcp``: Beta(6, 1) rollout allocation, t-test 0.05, best-arm early stop at the root."""
    schedule = BetaRolloutSchedule(options.params or TUNED_PARAMS)
    return PlannerPolicy(POMCPPlanner(POMCPConfig(early_stop=True)), schedule, "tuned-pomcp")
