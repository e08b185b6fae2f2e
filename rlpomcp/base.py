"""What several layers share: the planner's parameters, a policy's decision, the episode settings, a
method's options, the kernel record, and the two policy protocols.

Everything from ``records`` up may import it and it imports nothing of theirs, which is what breaks the
old ``records -> planner -> ipp -> records`` cycle.

Layer 3 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``); never a layer above.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import NamedTuple, Protocol, TypeVar

import numpy as np
from scipy.spatial.distance import cdist

from rlpomcp.errors import UsageError
from rlpomcp.objectives import Objective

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


class Decision(NamedTuple):
    """What a move policy returns for one planning step.

    Attributes:
        moves: move indices to execute in order (at least one; the t-test may commit several).
        generator_calls: simulated moves the planner made (0 for policies that do not simulate).
        rollouts: simulations from the root that the planner ran.
        params: the planner parameters used, if a planner was called.
    """

    moves: tuple[int, ...]
    generator_calls: int = 0
    rollouts: int = 0
    params: PlannerParams | None = None


@dataclass(frozen=True)
class EpisodeConfig:
    """How one episode runs; its defaults are the project's episode defaults (:data:`EPISODE_DEFAULTS`).

    Attributes:
        steps: move budget B (the paper's 50 IPP iterations).
        seed_samples: random free poses sensed before the episode to seed the belief.
        rollout_budget: total planner rollouts for the episode (the metadata counts it down).
        objective: ``entropy``, ``ei`` or ``pi``.
        zscore: ``textbook`` (``I / sigma``) or ``paper`` (``I / sigma^2``).
    """

    steps: int = 50
    seed_samples: int = 5
    rollout_budget: int = 5000
    objective: str = "entropy"
    zscore: str = "textbook"

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise UsageError(f"steps={self.steps}: an episode needs at least 1 step")
        if self.seed_samples < 1:
            raise UsageError(f"seed_samples={self.seed_samples}: the belief needs at least 1 seed sample")
        if self.rollout_budget < 0:
            raise UsageError(f"rollout_budget={self.rollout_budget} must be >= 0")
        Objective(self.objective, self.zscore)


#: The episode defaults every caller builds from (CLI defaults, environment and evaluation configs).
EPISODE_DEFAULTS = EpisodeConfig()


@dataclass(frozen=True)
class MethodOptions:
    """Options a method may use.

    Attributes:
        checkpoint: a trained checkpoint (a learned method without one runs its shipped policy).
        params: fixed planner parameters overriding a planner method's defaults.
        params_source: where ``searched-pomcp`` reads its parameters: a searched-parameters file
            (``*.json``) or a scenario whose shipped files it uses (None: the shipped ocean-ctd ones).
    """

    checkpoint: Path | None = None
    params: PlannerParams | None = None
    params_source: str | None = None


@dataclass(frozen=True)
class SEKernel:
    """Squared-exponential kernel ``s2 * exp(-0.5 * |(x - x') / l|^2)`` plus observation noise.

    A world may declare one (:attr:`rlpomcp.world.base.World.kernel`) as the belief's starting kernel,
    which is why the record lives here and not in :mod:`rlpomcp.belief` (re-exported there).

    Attributes:
        signal_var: ``s2``, the prior variance of the field.
        lengthscale: ``l`` in metres, one per axis (or a scalar for all axes).
        noise_var: observation noise variance added on the diagonal.
    """

    signal_var: float = 0.1
    lengthscale: tuple[float, ...] | float = 100.0
    noise_var: float = 1e-4

    def scales(self, dim: int) -> np.ndarray:
        """Lengthscales broadcast to ``dim`` axes. Shape ``(dim,)``."""
        return np.broadcast_to(np.asarray(self.lengthscale, dtype=np.float64), (dim,)).copy()

    def __call__(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Cross-covariance (noise-free). Shapes: ``(n, d), (m, d) -> (n, m)``.

        Squared distances come from coordinate differences (``cdist``) after centring on ``a``'s first
        point, never from ``|a|^2 + |b|^2 - 2ab``, which cancels catastrophically in real-world frames
        (UTM eastings of 5e5 m lose all precision at metre spacings).
        """
        a = np.asarray(a, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        if len(a) == 0 or len(b) == 0:
            return np.zeros((len(a), len(b)))
        ls = self.scales(a.shape[1])
        centre = a[0]
        d2 = cdist((a - centre) / ls, (b - centre) / ls, "sqeuclidean")
        return self.signal_var * np.exp(-0.5 * d2)


#: The episode type a policy reads (:class:`rlpomcp.ipp.Episode`); a type variable because the episode
#: lives two layers up and this module may not import it.
EpisodeT = TypeVar("EpisodeT", contravariant=True)


class MovePolicy(Protocol[EpisodeT]):
    """Chooses the next move(s). Implemented by the baselines, the planner policies and learned policies."""

    name: str

    def reset(self, episode: EpisodeT) -> None:
        """Called once before the first ``act`` of an episode; draw randomness from ``episode.rng``."""
        ...

    def act(self, episode: EpisodeT) -> Decision:
        """The next move(s) from the current pose; every move must be legal."""
        ...


class ParameterPolicy(Protocol[EpisodeT]):
    """Chooses the planner's parameters at each planning step (fixed, scheduled, or learned)."""

    def reset(self, episode: EpisodeT) -> None:
        """Called once at the start of an episode."""
        ...

    def params(self, episode: EpisodeT) -> PlannerParams:
        """Parameters for the next planning call, given the episode so far."""
        ...


def legal_or_first(move: int, legal: np.ndarray) -> tuple[int, bool]:
    """The one illegal-move rule (training, inference and deploy): an illegal ``move`` becomes the first
    legal move. Returns ``(move, was_illegal)``. Deterministic, so it draws nothing from an episode's RNG
    and the same seed gives the same episode whether or not a move was replaced. Shapes: ``legal (k,)``.
    """
    allowed = {int(m) for m in legal}
    if int(move) in allowed:
        return int(move), False
    return int(legal[0]), True
