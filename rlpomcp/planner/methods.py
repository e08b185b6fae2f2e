"""Former name of :mod:`rlpomcp.planner.policies`, kept importable for branches written against it."""

from rlpomcp.planner.policies import (
    NAIVE_PARAMS,
    TUNED_PARAMS,
    BetaRolloutSchedule,
    PlannerPolicy,
    make_naive_pomcp,
    make_tuned_pomcp,
)

__all__ = [
    "NAIVE_PARAMS",
    "TUNED_PARAMS",
    "BetaRolloutSchedule",
    "PlannerPolicy",
    "make_naive_pomcp",
    "make_tuned_pomcp",
]
