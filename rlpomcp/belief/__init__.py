"""Gaussian-process beliefs: the GP posterior, its starting kernel and its ML-II hyperparameter schedule.

Layer 7 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``, ``world``); never a layer above.
"""

from rlpomcp.belief.gp import GPBelief, SEKernel, oracle_belief
from rlpomcp.belief.hyper import RefitSchedule, default_kernel, fit_kernel

__all__ = ["GPBelief", "RefitSchedule", "SEKernel", "default_kernel", "fit_kernel", "oracle_belief"]
