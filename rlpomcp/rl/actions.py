"""The ParameterSelection action: a Box ``[-1, 1]^4`` mapped onto the paper's four parameter ranges.

Each coordinate ``a`` becomes ``u = (a + 1) / 2`` in ``[0, 1]`` (clipped) and then:

* ``rollouts`` in [10, 300]: **log scale** (the range spans 1.5 decades), rounded to an integer;
* ``gamma`` in [0.1, 0.99]: linear;
* ``ttest_p`` in [0.001, 0.4]: **log scale** (2.6 decades);
* ``max_depth`` in [3, 15]: linear, rounded to an integer.

``a = -1`` gives the low end and ``a = +1`` the high end of every range exactly.
"""

from __future__ import annotations

import math

import numpy as np

from rlpomcp.planner.params import PARAM_RANGES, PlannerParams

#: Parameter order of the action vector.
PARAM_ORDER: tuple[str, ...] = ("rollouts", "gamma", "ttest_p", "max_depth")
#: Parameters mapped on a log scale.
LOG_SCALED: frozenset[str] = frozenset({"rollouts", "ttest_p"})
_INTEGER = frozenset({"rollouts", "max_depth"})


def action_to_params(action: np.ndarray) -> PlannerParams:
    """Map an action in ``[-1, 1]^4`` (values outside are clipped) onto planner parameters.

    Shapes: ``action`` is ``(4,)``.
    """
    a = np.clip(np.nan_to_num(np.asarray(action, dtype=np.float64).reshape(4), nan=0.0), -1.0, 1.0)
    values: dict[str, float] = {}
    for name, x in zip(PARAM_ORDER, a, strict=True):
        lo, hi = PARAM_RANGES[name]
        u = (float(x) + 1.0) / 2.0
        if u <= 0.0 or u >= 1.0:
            v = lo if u <= 0.0 else hi
        elif name in LOG_SCALED:
            v = math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))
        else:
            v = lo + u * (hi - lo)
        v = min(max(v, lo), hi)
        values[name] = int(round(v)) if name in _INTEGER else v
    return PlannerParams(**values)


def params_to_action(params: PlannerParams) -> np.ndarray:
    """Inverse of :func:`action_to_params` (up to integer rounding). Shapes: returns ``(4,)`` float32."""
    out = np.zeros(4, dtype=np.float32)
    for i, name in enumerate(PARAM_ORDER):
        lo, hi = PARAM_RANGES[name]
        v = float(getattr(params, name))
        if name in LOG_SCALED:
            u = (math.log(v) - math.log(lo)) / (math.log(hi) - math.log(lo))
        else:
            u = (v - lo) / (hi - lo)
        out[i] = 2.0 * u - 1.0
    return out
