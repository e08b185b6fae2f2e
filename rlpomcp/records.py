"""Records passed between layers: a policy's decision, one executed move, one whole episode."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np

from rlpomcp.planner.params import PlannerParams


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


class StepRecord(NamedTuple):
    """One executed move.

    Attributes:
        step: 0-based index of the move in the episode.
        pose: flat pose index reached.
        move: move index taken.
        locations: sensed locations, shape ``(k, d)``.
        values: true values sensed, shape ``(k,)``.
        reward: environment reward of the move (objective with the true values, summed over k).
        plan: index of the planning call that committed the move.
    """

    step: int
    pose: int
    move: int
    locations: np.ndarray
    values: np.ndarray
    reward: float
    plan: int


@dataclass
class EpisodeTrace:
    """The result of one episode, as printed by ``rlpomcp simulate --json`` and logged by evaluation."""

    world: str
    scenario: str
    method: str
    objective: str
    zscore: str
    seed: int
    steps: int
    start_pose: int
    poses: list[int]
    positions: list[list[float]]
    rewards: list[float]
    cumulative_reward: float
    rmse: float | None
    generator_calls: int
    rollouts_used: int
    rollout_budget: int
    plans: int
    params: list[dict[str, float]] = field(default_factory=list)
    n_samples: int = 0
    info: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; it holds no timings, so the same seed prints the same dict."""
        return asdict(self)
