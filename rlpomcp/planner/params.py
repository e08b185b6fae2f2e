"""Fixed planner parameters; the parameters, their ranges and the policy seam live in :mod:`rlpomcp.base`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from rlpomcp.base import PARAM_RANGES, ParameterPolicy, PlannerParams

if TYPE_CHECKING:
    from rlpomcp.ipp import Episode

__all__ = ["PARAM_RANGES", "FixedParameters", "ParameterPolicy", "PlannerParams"]


@dataclass
class FixedParameters:
    """The same parameters at every step."""

    value: PlannerParams

    def reset(self, episode: Episode) -> None:
        return None

    def params(self, episode: Episode) -> PlannerParams:
        return self.value
