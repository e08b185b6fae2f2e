"""Gaussian-process beliefs."""

from rlpomcp.belief.gp import GPBelief, SEKernel

__all__ = ["GPBelief", "SEKernel"]
