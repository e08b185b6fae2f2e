"""The episode loop as two gymnasium environments, registered with Ray Tune for remote env runners.

* :class:`ParameterSelectionEnv` (``"ParameterSelection"``): the action is the planner's four parameters
  (a Box ``[-1, 1]^4``, see :mod:`rlpomcp.rl.actions`); one env step is one POMCP planning call whose
  committed moves are executed.
* :class:`EndToEndEnv` (``"EndToEnd"``): the action is the move itself, ``Discrete(6)`` (the 3-D moves;
  in 2-D worlds moves 4 and 5 are always masked); the observation adds ``action_mask`` (1 for a legal
  move). An illegal action (a caller that ignores the mask) is replaced by the first legal move (the rule
  inference and deploy apply too, :func:`rlpomcp.base.legal_or_first`) and reported in
  ``info["illegal_action"]``.

Per episode the objective is drawn from ``objectives`` and the window from ``world_pool`` training
windows of ``scenario`` (built once per env and cached). The episode ends when the move budget is spent.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from rlpomcp.base import EPISODE_DEFAULTS, EpisodeConfig, legal_or_first
from rlpomcp.errors import UsageError
from rlpomcp.ipp import Episode
from rlpomcp.objectives import OBJECTIVE_NAMES, OBJECTIVES
from rlpomcp.registry import load_dataclass
from rlpomcp.rl.actions import action_to_params
from rlpomcp.rl.encoders import ENCODERS, GRAPH_MAX_POINTS, make_encoder
from rlpomcp.rl.reward import RewardStats, shaped_reward

#: Size of the EndToEnd action space: the 6 moves of a 3-D lattice (2-D lattices use the first 4).
MAX_MOVES = 6


@dataclass(frozen=True)
class EnvConfig:
    """What both environments are built from (the RLlib ``env_config``).

    Attributes:
        scenario: scenario spec the windows are drawn from.
        split: ``train`` (training) or ``test``.
        objectives: objectives drawn uniformly per episode (all three trained at once).
        encoder: observation encoder name (``metadata``, ``fixed-length``, ``graph``, ``last-sample``).
        max_points: maximum samples of a ``graph`` observation.
        steps: move budget per episode (the paper's 50).
        rollout_budget: planner rollouts for the whole episode.
        seed_samples: random samples that seed the belief.
        world_pool: windows are seeds ``0 .. world_pool - 1`` of the split.
        zscore: z-score convention of EI and PI.
        reward_stats: path of the reward statistics file (the shipped one when empty).
        planner: overrides of the planner's ``POMCPConfig`` fields.
        method: the Table I method the environment trains (recorded, not used by the environment).
    """

    scenario: str = "ocean-ctd"
    split: str = "train"
    objectives: tuple[str, ...] = OBJECTIVE_NAMES
    encoder: str = "graph"
    max_points: int = GRAPH_MAX_POINTS
    steps: int = EPISODE_DEFAULTS.steps
    rollout_budget: int = EPISODE_DEFAULTS.rollout_budget
    seed_samples: int = EPISODE_DEFAULTS.seed_samples
    world_pool: int = 64
    zscore: str = EPISODE_DEFAULTS.zscore
    reward_stats: str = ""
    planner: dict[str, Any] = field(default_factory=dict)
    method: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "objectives", tuple(self.objectives))
        if not self.objectives:
            raise UsageError("env objectives: give at least one objective")
        for name in self.objectives:
            OBJECTIVES.get(name)
        ENCODERS.get(self.encoder)
        for key in ("max_points", "steps", "world_pool", "seed_samples"):
            if int(getattr(self, key)) < 1:
                raise UsageError(f"env {key}={getattr(self, key)} must be >= 1")

    @classmethod
    def from_dict(cls, raw: dict[str, Any] | None) -> EnvConfig:
        """Build from a plain dict (an RLlib ``EnvContext`` too); unknown keys raise a UsageError."""
        return load_dataclass(cls, dict(raw or {}), "env")

    def episode_config(self, objective: str) -> EpisodeConfig:
        """The settings of this environment's episodes of ``objective``."""
        return EpisodeConfig(self.steps, self.seed_samples, self.rollout_budget, objective, self.zscore)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for RLlib's ``env_config`` and MLflow."""
        d = asdict(self)
        d["objectives"] = list(self.objectives)
        return d


class _IPPEnv(gym.Env):
    """Shared part: drawing windows and objectives, building the episode, encoding observations."""

    metadata = {"render_modes": []}

    def __init__(self, config: dict[str, Any] | EnvConfig | None = None):
        self.cfg = config if isinstance(config, EnvConfig) else EnvConfig.from_dict(config)
        self.encoder = make_encoder(self.cfg.encoder, self.cfg.max_points)
        self.stats = RewardStats.load(self.cfg.reward_stats or None)
        for name in self.cfg.objectives:
            self.stats.get(name)
        self._worlds: dict[int, Any] = {}
        self.episode: Episode | None = None
        self.observation_space = self.encoder.space()

    def _world(self, seed: int):
        from rlpomcp.scenarios import make_world

        if seed not in self._worlds:
            self._worlds[seed] = make_world(self.cfg.scenario, seed, self.cfg.split)
        return self._worlds[seed]

    def _new_episode(self, options: dict[str, Any] | None) -> Episode:
        options = options or {}
        window = int(options.get("window", self.np_random.integers(self.cfg.world_pool)))
        objective = str(
            options.get("objective", self.cfg.objectives[self.np_random.integers(len(self.cfg.objectives))])
        )
        return Episode(
            self._world(window),
            self.cfg.episode_config(objective),
            seed=int(self.np_random.integers(2**31 - 1)),
        )

    def _obs(self) -> dict[str, np.ndarray]:
        assert self.episode is not None
        return self.encoder.encode(self.episode)

    def _info(self) -> dict[str, Any]:
        assert self.episode is not None
        return {
            "world": self.episode.world.name,
            "objective": self.episode.objective.name,
            "moves": self.episode.step_index,
        }

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode; ``options`` may fix ``window`` (a seed of the split) and ``objective``."""
        super().reset(seed=seed)
        self.episode = self._new_episode(options)
        return self._obs(), self._info()

    def _finish_step(self, moves_before: int, generator_calls: int, extra: dict[str, Any]):
        assert self.episode is not None
        move_rewards = [r.reward for r in self.episode.records[moves_before:]]
        reward = shaped_reward(move_rewards, generator_calls, self.stats.get(self.episode.objective.name))
        info = self._info() | extra | {"env_reward": float(np.sum(move_rewards))}
        return self._obs(), reward, bool(self.episode.done), False, info


class ParameterSelectionEnv(_IPPEnv):
    """Action: the four planner parameters; step: one planning call and its committed moves."""

    def __init__(self, config: dict[str, Any] | EnvConfig | None = None):
        super().__init__(config)
        from rlpomcp.planner.pomcp import POMCPConfig, POMCPPlanner

        self.planner = POMCPPlanner(POMCPConfig(**self.cfg.planner))
        self.action_space = gym.spaces.Box(-1.0, 1.0, (4,), np.float32)

    def step(self, action: np.ndarray):
        """Plan with the parameters the action maps to, then execute the committed moves."""
        assert self.episode is not None, "call reset() first"
        params = action_to_params(action)
        decision = self.planner.plan(self.episode, params)
        before = self.episode.step_index
        self.episode.execute(decision)
        extra = {"generator_calls": int(decision.generator_calls), "committed": len(decision.moves)} | {
            f"param_{k}": float(v) for k, v in params.as_dict().items()
        }
        return self._finish_step(before, int(decision.generator_calls), extra)


class EndToEndEnv(_IPPEnv):
    """Action: the move itself (no planner); the observation carries the legal-move mask."""

    def __init__(self, config: dict[str, Any] | EnvConfig | None = None):
        super().__init__(config)
        spaces = dict(self.observation_space.spaces)
        spaces["action_mask"] = gym.spaces.Box(0.0, 1.0, (MAX_MOVES,), np.float32)
        self.observation_space = gym.spaces.Dict(spaces)
        self.action_space = gym.spaces.Discrete(MAX_MOVES)

    def action_mask(self) -> np.ndarray:
        """1 for each legal move from the current pose. Shapes: returns ``(6,)`` float32."""
        assert self.episode is not None
        mask = np.zeros(MAX_MOVES, dtype=np.float32)
        mask[self.episode.legal_moves()] = 1.0
        return mask

    def _obs(self) -> dict[str, np.ndarray]:
        return super()._obs() | {"action_mask": self.action_mask()}

    def step(self, action: int):
        """Execute the chosen move (the first legal one if it is illegal: the rule of ``legal_or_first``)."""
        assert self.episode is not None, "call reset() first"
        move, illegal = legal_or_first(int(action), self.episode.legal_moves())
        before = self.episode.step_index
        self.episode.execute([move])
        return self._finish_step(before, 0, {"illegal_action": illegal})


#: Registered environment names and their classes.
ENVS: dict[str, type[_IPPEnv]] = {"ParameterSelection": ParameterSelectionEnv, "EndToEnd": EndToEndEnv}


def register_envs() -> None:
    """Register both environments with Ray Tune (visible to remote env runners)."""
    from ray.tune.registry import register_env

    for name, cls in ENVS.items():
        register_env(name, cls)
