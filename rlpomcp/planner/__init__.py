"""POMCP planner over the GP belief, its four parameters, and the parameter-policy seam."""

from rlpomcp.planner.params import PARAM_RANGES, FixedParameters, ParameterPolicy, PlannerParams

__all__ = ["PARAM_RANGES", "FixedParameters", "ParameterPolicy", "PlannerParams"]
