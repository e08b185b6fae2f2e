"""POMCP planner over the GP belief, its four parameters, and the parameter-policy seam.

Layer 10 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``, ``world``, ``belief``, ``scenarios``, ``ipp``, ``plot``); never a layer above.
"""

from rlpomcp.planner.params import PARAM_RANGES, FixedParameters, ParameterPolicy, PlannerParams

__all__ = ["PARAM_RANGES", "FixedParameters", "ParameterPolicy", "PlannerParams"]
