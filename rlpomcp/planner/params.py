"""Fixed planner parameters; the parameters, their ranges and the policy seam live in :mod:`rlpomcp.base`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from rlpomcp.base import PARAM_RANGES, ParameterPolicy, PlannerParams

if TYPE_CHECKING:
    from rlpomcp.ipp import Episode

__all__ = [
    "NAIVE_PARAMS",
    "PARAM_RANGES",
    "TUNED_PARAMS",
    "FixedParameters",
    "ParameterPolicy",
    "PlannerParams",
]

#: ``naive-pomcp``'s fixed parameters: 100 rollouts (the default 5,000-rollout budget over 50 moves), a
#: middle discount, a medium horizon, and a strict t-test (p < 0.01) so that only clearly separated moves
#: are committed.
NAIVE_PARAMS = PlannerParams(rollouts=100, gamma=0.9, ttest_p=0.01, max_depth=10)
#: ``tuned-pomcp``'s fixed parameters (the predecessor's gamma 0.8 and t-test 0.05; its rollouts come from
#: the Beta curve).
TUNED_PARAMS = PlannerParams(rollouts=100, gamma=0.8, ttest_p=0.05, max_depth=10)


@dataclass
class FixedParameters:
    """The same parameters at every step."""

    value: PlannerParams

    def reset(self, episode: Episode) -> None:
        return None

    def params(self, episode: Episode) -> PlannerParams:
        return self.value
