"""The planner methods this package provides: ``naive-pomcp`` and ``tuned-pomcp`` (their fixed parameters).

Registered in :data:`rlpomcp.methods.METHODS` through the ``rlpomcp.methods`` entry point; light to
import (the factories in :mod:`rlpomcp.planner.policies` are imported when a policy is built).
"""

from __future__ import annotations

from rlpomcp.methods import REFERENCE_METHOD, MethodSpec
from rlpomcp.planner.params import NAIVE_PARAMS, TUNED_PARAMS

METHOD_SPECS: tuple[MethodSpec, ...] = (
    MethodSpec(
        REFERENCE_METHOD,
        "Naive POMCP",
        "planner",
        "rlpomcp.planner.policies:make_naive_pomcp",
        "POMCP with fixed conservative parameters + t-test",
        params=NAIVE_PARAMS,
    ),
    MethodSpec(
        "tuned-pomcp",
        "Empirically Tuned POMCP",
        "planner",
        "rlpomcp.planner.policies:make_tuned_pomcp",
        "POMCP with Beta(6,1) rollout allocation, t-test 0.05, best-arm early stop",
        params=TUNED_PARAMS,
    ),
)
