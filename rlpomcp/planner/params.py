"""The four planner parameters the agent sets, their ranges (the paper's Table), and the policy seam."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Protocol

from rlpomcp.errors import UsageError

if TYPE_CHECKING:
    from rlpomcp.ipp import Episode

#: Closed ranges of the four parameters: rollouts, gamma, t-test p-value threshold, max depth.
PARAM_RANGES: dict[str, tuple[float, float]] = {
    "rollouts": (10, 300),
    "gamma": (0.1, 0.99),
    "ttest_p": (0.001, 0.4),
    "max_depth": (3, 15),
}


@dataclass(frozen=True)
class PlannerParams:
    """One planning call's parameters, validated against :data:`PARAM_RANGES`.

    Attributes:
        rollouts: simulations from the root node, in [10, 300].
        gamma: discount of future rewards, in [0.1, 0.99].
        ttest_p: Welch t-test p-value below which further moves of the plan are committed, in [0.001, 0.4].
        max_depth: generator calls from the root before a simulation stops, in [3, 15].
    """

    rollouts: int = 100
    gamma: float = 0.9
    ttest_p: float = 0.05
    max_depth: int = 7

    def __post_init__(self) -> None:
        for name, (lo, hi) in PARAM_RANGES.items():
            value = getattr(self, name)
            if isinstance(value, float) and not math.isfinite(value):
                raise UsageError(
                    f"planner parameter {name}={value} is not finite; it must lie in [{lo}, {hi}]"
                )
            if not lo <= value <= hi:
                raise UsageError(
                    f"planner parameter {name}={value} is out of range; it must lie in [{lo}, {hi}]"
                )
        for name in ("rollouts", "max_depth"):
            if int(getattr(self, name)) != getattr(self, name):
                raise UsageError(f"planner parameter {name}={getattr(self, name)} must be an integer")
            object.__setattr__(self, name, int(getattr(self, name)))

    def as_dict(self) -> dict[str, float]:
        """Plain dict, as logged and printed."""
        return asdict(self)


class ParameterPolicy(Protocol):
    """Chooses the planner's parameters at each planning step (fixed, scheduled, or learned)."""

    def reset(self, episode: Episode) -> None:
        """Called once at the start of an episode."""
        ...

    def params(self, episode: Episode) -> PlannerParams:
        """Parameters for the next planning call, given the episode so far."""
        ...


@dataclass
class FixedParameters:
    """The same parameters at every step."""

    value: PlannerParams

    def reset(self, episode: Episode) -> None:
        return None

    def params(self, episode: Episode) -> PlannerParams:
        return self.value
