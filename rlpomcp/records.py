"""Records passed between layers: one executed move, one whole episode, one evaluation row.

:class:`~rlpomcp.base.Decision` lives in :mod:`rlpomcp.base` and is re-exported here.

Layer 4 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``); never a layer
above.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

import numpy as np

from rlpomcp.base import Decision

__all__ = ["Decision", "EpisodeTrace", "EvalEpisode", "StepRecord"]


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
    """The result of one episode, as printed by ``rlpomcp simulate --json`` and logged by evaluation.

    ``max_found`` is the largest true value the robot's moves sensed; ``world_max`` the largest true value
    over the free lattice poses (None without ground truth). A sensor that senses between poses (along a
    path, a camera footprint) can find slightly more than ``world_max``.
    """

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
    max_found: float | None = None
    world_max: float | None = None
    info: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; it holds no timings, so the same seed prints the same dict."""
        return asdict(self)


class EvalEpisode(NamedTuple):
    """One evaluation episode of one method: a row of ``episodes.parquet``.

    Attributes:
        method: the method's label in the tables (``gnn-rl-pomcp``, or ``method@trial`` for duplicates).
        env: environment spec (``bay-camera:srtm``).
        world_index: held-out world of the environment.
        world: the world's name (its provenance).
        objective: objective of the episode.
        seed: episode seed (belief seeding, policy sampling).
        steps: moves executed.
        cumulative_reward: environment reward summed over the episode.
        rewards: the per-move environment rewards. Length ``steps``.
        rmse: final map RMSE over the free lattice poses.
        max_found: largest true value sensed by the moves.
        world_max: largest true value over the free lattice poses.
        generator_calls: planner generator calls.
        rollouts_used: planner rollouts used of ``rollout_budget``.
        rollout_budget: the episode's rollout budget.
        plans: planning calls.
        plan_wall_s: wall time spent choosing moves (the policy's ``act``), seconds.
        rollouts: rollouts chosen at each plan (empty for methods without a planner).
        gamma: discount chosen at each plan.
        ttest_p: t-test threshold chosen at each plan.
        max_depth: depth limit chosen at each plan.
        plan_steps: move index at which each plan was made.
        poses: poses visited, in order.
        start_pose: the start pose.
        checkpoint: the checkpoint evaluated ("" for classical methods).
        deployment: the cluster the world belongs to, the unit the evaluation's bootstrap resamples: the
            glider deployment a window was cut from, the raster a camera world was cut from, the room of a
            light-field world ("": each world is then its own).
        rmse_moves: move indices at which the map RMSE was measured (every few moves and the last).
        rmse_curve: the map RMSE after those moves, over the free lattice poses. Same length as
            ``rmse_moves``; empty without ground truth.
    """

    method: str
    env: str
    world_index: int
    world: str
    objective: str
    seed: int
    steps: int
    cumulative_reward: float
    rewards: list[float]
    rmse: float | None
    max_found: float | None
    world_max: float | None
    generator_calls: int
    rollouts_used: int
    rollout_budget: int
    plans: int
    plan_wall_s: float
    rollouts: list[float]
    gamma: list[float]
    ttest_p: list[float]
    max_depth: list[float]
    plan_steps: list[int]
    poses: list[int]
    start_pose: int
    checkpoint: str = ""
    deployment: str = ""
    rmse_moves: Sequence[int] = ()
    rmse_curve: Sequence[float] = ()

    @property
    def key(self) -> tuple[str, str, int, str, int]:
        """What identifies the episode: (method, env, world, objective, seed)."""
        return (self.method, self.env, self.world_index, self.objective, self.seed)
