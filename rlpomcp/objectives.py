"""The three IPP objectives of the paper, summed over the locations a move senses.

With ``I = mu(x) - max mu(X#)`` (``X#`` the locations sampled so far) and ``Z = I / sigma``: entropy
``0.5 * log(2 pi e sigma^2)``, probability of improvement (``pi``) ``Phi(Z)`` and expected improvement
(``ei``) ``I Phi(Z) + sigma phi(Z)``. The paper writes ``Z = I / sigma^2`` (``zscore="paper"``); the
textbook ``I / sigma`` (``zscore="textbook"``) is the default. During planning ``mu(x)`` is the GP mean;
for the environment reward it is the true value at the sample, while ``sigma`` and ``max mu(X#)`` come
from the belief before the sample is added.

Layer 2 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below; never a layer
above."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from rlpomcp.registry import Registry, choose

ZSCORES = ("textbook", "paper")
#: Variance floor: keeps log and division finite where the GP is certain.
VAR_FLOOR = 1e-12
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
_LOG_2PIE = math.log(2.0 * math.pi * math.e)


def entropy(mean: np.ndarray, var: np.ndarray, best: float, zscore: str = "textbook") -> np.ndarray:
    """Differential entropy of the Gaussian at each location. Shapes: ``(k,), (k,) -> (k,)``."""
    return 0.5 * (_LOG_2PIE + np.log(np.maximum(var, VAR_FLOOR)))


def _z(mean: np.ndarray, var: np.ndarray, best: float, zscore: str) -> tuple[np.ndarray, np.ndarray]:
    var = np.maximum(var, VAR_FLOOR)
    improvement = mean - best
    denom = var if zscore == "paper" else np.sqrt(var)
    return improvement, improvement / denom


def probability_of_improvement(
    mean: np.ndarray, var: np.ndarray, best: float, zscore: str = "textbook"
) -> np.ndarray:
    """``Phi(Z)``. Shapes: ``(k,), (k,) -> (k,)``."""
    _, z = _z(mean, var, best, zscore)
    return ndtr(z)


def expected_improvement(
    mean: np.ndarray, var: np.ndarray, best: float, zscore: str = "textbook"
) -> np.ndarray:
    """``I Phi(Z) + sigma phi(Z)``. Shapes: ``(k,), (k,) -> (k,)``."""
    improvement, z = _z(mean, var, best, zscore)
    sigma = np.sqrt(np.maximum(var, VAR_FLOOR))
    return improvement * ndtr(z) + sigma * _INV_SQRT_2PI * np.exp(-0.5 * z * z)


OBJECTIVES: Registry = Registry("objective")
OBJECTIVES.register("entropy", entropy, "differential entropy of the belief at the sample")
OBJECTIVES.register("ei", expected_improvement, "expected improvement over the best mean sampled so far")
OBJECTIVES.register("pi", probability_of_improvement, "probability of improvement over the best mean so far")
#: The objective names, in registry order (the order of :meth:`Objective.one_hot` and the kernels' codes).
OBJECTIVE_NAMES: tuple[str, ...] = tuple(OBJECTIVES.names())


@dataclass(frozen=True)
class Objective:
    """An objective by name with its z-score convention; ``one_hot`` feeds the RL metadata."""

    name: str = "entropy"
    zscore: str = "textbook"

    def __post_init__(self) -> None:
        OBJECTIVES.get(self.name)
        choose("z-score convention", self.zscore, ZSCORES)

    def values(self, mean: np.ndarray, var: np.ndarray, best: float) -> np.ndarray:
        """Per-location objective values. Shapes: ``(k,), (k,) -> (k,)``."""
        return OBJECTIVES.get(self.name)(np.asarray(mean), np.asarray(var), float(best), self.zscore)

    def total(self, mean: np.ndarray, var: np.ndarray, best: float) -> float:
        """The move's reward: the sum over its sensed locations."""
        return float(np.sum(self.values(mean, var, best)))

    @property
    def code(self) -> int:
        """The objective's position in :data:`OBJECTIVE_NAMES`: the code the compiled planner switches on."""
        return OBJECTIVE_NAMES.index(self.name)

    @property
    def zscore_code(self) -> int:
        """The convention's position in :data:`ZSCORES` (0 ``I / sigma``, 1 ``I / sigma^2``)."""
        return ZSCORES.index(self.zscore)

    @property
    def uses_best(self) -> bool:
        """Whether the objective depends on ``max mu(X#)`` (EI and PI do; entropy does not)."""
        return self.name != "entropy"

    def one_hot(self) -> np.ndarray:
        """One-hot over the registered objectives, in registry order. Shape ``(3,)``."""
        names = OBJECTIVES.names()
        out = np.zeros(len(names), dtype=np.float32)
        out[names.index(self.name)] = 1.0
        return out
