"""Gaussian-process beliefs: the GP posterior and its ML-II hyperparameter schedule."""

from rlpomcp.belief.gp import GPBelief, SEKernel
from rlpomcp.belief.hyper import RefitSchedule, fit_kernel, oracle_belief

__all__ = ["GPBelief", "RefitSchedule", "SEKernel", "fit_kernel", "oracle_belief"]
