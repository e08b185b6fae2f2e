"""The one IPP episode loop, used by simulation, evaluation, the RL environments and deployment.

An :class:`Episode` holds the world, the belief, the pose and the budgets. A move policy looks at it
and returns a :class:`~rlpomcp.base.Decision`; :meth:`Episode.execute` moves, senses, scores the
samples with the objective (computed with the *true* value at each sample: the reward is what the robot
really found) and adds them to the belief. :func:`run_episode` is the plain loop; the RL environment
calls ``execute`` one planning step at a time.

Layer 9 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``, ``registry``, ``argtypes``, ``tracking``, ``objectives``, ``base``, ``records``,
``methods``, ``data``, ``world``, ``belief``, ``scenarios``); never a layer above.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from rlpomcp.base import Decision, EpisodeConfig
from rlpomcp.base import MovePolicy as _MovePolicy
from rlpomcp.belief.gp import GPBelief
from rlpomcp.belief.hyper import RefitSchedule, default_kernel
from rlpomcp.objectives import Objective
from rlpomcp.records import EpisodeTrace, StepRecord
from rlpomcp.world.base import World

__all__ = ["Episode", "EpisodeConfig", "MovePolicy", "default_kernel", "run_episode"]


class Episode:
    """State of one IPP episode: pose, belief, samples, budgets and the executed moves."""

    def __init__(
        self,
        world: World,
        config: EpisodeConfig,
        seed: int,
        belief: GPBelief | None = None,
        belief_factory: Callable[[World], GPBelief] | None = None,
    ):
        self.world = world
        self.config = config
        self.seed = int(seed)
        self.objective = Objective(config.objective, config.zscore)
        self.rng = np.random.default_rng(self.seed)
        if belief is None and belief_factory is not None:
            belief = belief_factory(world)
        if belief is None:
            belief = GPBelief(default_kernel(world), world.ndim, 0.5, refit=RefitSchedule())
        self.belief = belief
        self.pose = world.start
        self.records: list[StepRecord] = []
        self.decisions: list[Decision] = []
        self.generator_calls = 0
        self.rollouts_used = 0
        self._seed_belief()

    def _seed_belief(self) -> None:
        free = self.world.lattice.free_indices()
        k = min(self.config.seed_samples, len(free))
        picks = self.rng.choice(free, size=k, replace=False)
        locs = self.world.lattice.positions(picks)
        self.belief.add(locs, self.world.sense(locs))

    @property
    def step_index(self) -> int:
        """Moves executed so far."""
        return len(self.records)

    @property
    def remaining_steps(self) -> int:
        """Moves left in the budget."""
        return self.config.steps - len(self.records)

    @property
    def remaining_rollouts(self) -> int:
        """Planner rollouts left in the episode's budget."""
        return max(self.config.rollout_budget - self.rollouts_used, 0)

    @property
    def done(self) -> bool:
        """Whether the move budget is spent."""
        return self.remaining_steps <= 0

    def legal_moves(self, pose: int | None = None) -> np.ndarray:
        """Legal move indices from ``pose`` (the current pose by default). Shape ``(k,)``."""
        return self.world.lattice.legal_moves(self.pose if pose is None else pose)

    def metadata(self) -> np.ndarray:
        """The paper's metadata: remaining rollouts and fraction, remaining iterations and fraction,
        one-hot objective. Shape ``(7,)`` float32.
        """
        budget = max(self.config.rollout_budget, 1)
        head = np.array(
            [
                self.remaining_rollouts,
                self.remaining_rollouts / budget,
                self.remaining_steps,
                self.remaining_steps / self.config.steps,
            ],
            dtype=np.float32,
        )
        return np.concatenate([head, self.objective.one_hot()])

    def score(self, locations: np.ndarray, values: np.ndarray) -> float:
        """Environment reward of sensing ``values`` at ``locations`` given the current belief."""
        _, var = self.belief.predict(locations)
        best = self.belief.best_mean() if self.objective.uses_best else 0.0
        return self.objective.total(values, var, best)

    def execute(self, decision: Decision | Sequence[int]) -> float:
        """Execute a decision's moves (stopping at the budget); return the summed environment reward.

        Raises ValueError if a move is illegal: policies must only propose legal moves.
        """
        if not isinstance(decision, Decision):
            decision = Decision(tuple(int(m) for m in decision))
        if not decision.moves:
            raise ValueError("a decision must contain at least one move")
        plan = len(self.decisions)
        self.decisions.append(decision)
        self.generator_calls += int(decision.generator_calls)
        self.rollouts_used += int(decision.rollouts)
        total = 0.0
        for move in decision.moves:
            if self.done:
                break
            nxt = self.world.lattice.step(self.pose, int(move))
            locs = self.world.move_locations(self.pose, int(move))
            values = self.world.sense(locs)
            reward = self.score(locs, values)
            self.belief.add(locs, values)
            self.pose = nxt
            self.records.append(StepRecord(len(self.records), nxt, int(move), locs, values, reward, plan))
            total += reward
        self.belief.maybe_refit()
        return total

    def rmse(self) -> float | None:
        """Root-mean-square error of the belief mean against the truth over the free lattice poses.

        None for a world without ground truth (a real deployment: ``world.has_truth`` is False).
        """
        if not self.world.has_truth:
            return None
        points, truth = self.world.evaluation_points()
        mean, _ = self.belief.predict(points)
        return float(np.sqrt(np.mean((mean - truth) ** 2)))

    def world_max(self) -> float | None:
        """The largest true value over the free lattice poses (None without ground truth)."""
        if not self.world.has_truth:
            return None
        return float(np.max(self.world.evaluation_points()[1]))

    def trace(self, method: str) -> EpisodeTrace:
        """The episode's record (call when done, or at any time for a partial one)."""
        rewards = [float(r.reward) for r in self.records]
        found = max((float(np.max(r.values)) for r in self.records if len(r.values)), default=None)
        return EpisodeTrace(
            world=self.world.name,
            scenario=str(self.world.info.get("scenario", self.world.name.split("/")[0])),
            method=method,
            objective=self.objective.name,
            zscore=self.objective.zscore,
            seed=self.seed,
            steps=len(self.records),
            start_pose=int(self.world.start),
            poses=[int(r.pose) for r in self.records],
            positions=[
                [round(float(v), 6) for v in self.world.lattice.positions(r.pose)] for r in self.records
            ],
            rewards=[round(r, 10) for r in rewards],
            cumulative_reward=round(float(np.sum(rewards)), 10),
            rmse=None if (rmse := self.rmse()) is None else round(rmse, 10),
            generator_calls=int(self.generator_calls),
            rollouts_used=int(self.rollouts_used),
            rollout_budget=int(self.config.rollout_budget),
            plans=len(self.decisions),
            params=[d.params.as_dict() for d in self.decisions if d.params is not None],
            n_samples=int(self.belief.n),
            max_found=None if found is None else round(found, 10),
            world_max=None if (top := self.world_max()) is None else round(top, 10),
            info=self._info(),
        )

    def _info(self) -> dict[str, Any]:
        """The world's scalar info, plus ``cholesky_jitter_retries`` when the belief needed jitter."""
        info = {k: v for k, v in self.world.info.items() if isinstance(v, (str, int, float, bool))}
        retries = int(getattr(self.belief, "jitter_retries", 0))
        if retries:
            info["cholesky_jitter_retries"] = retries
        return info


#: A move policy of this episode (the protocol is in :mod:`rlpomcp.base`, below this layer).
MovePolicy = _MovePolicy[Episode]


def run_episode(world: World, policy: MovePolicy, config: EpisodeConfig, seed: int) -> EpisodeTrace:
    """Run ``policy`` on ``world`` for the move budget and return the trace. Same seed, same episode."""
    episode = Episode(world, config, seed)
    policy.reset(episode)
    while not episode.done:
        episode.execute(policy.act(episode))
    return episode.trace(policy.name)
