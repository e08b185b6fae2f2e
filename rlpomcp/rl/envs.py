"""The episode loop as two gymnasium environments, registered with Ray Tune for remote env runners.

:class:`ParameterSelectionEnv` (``"ParameterSelection"``): the action is the planner's four parameters (a
Box ``[-1, 1]^4``, :mod:`rlpomcp.rl.actions`); one step is one POMCP planning call whose committed moves are
executed. :class:`EndToEndEnv` (``"EndToEnd"``): the action is the move, ``Discrete(6)``, with an
``action_mask``; an illegal action becomes the first legal move (:func:`rlpomcp.base.legal_or_first`) and
is reported in ``info["illegal_action"]``. Per episode the objective is drawn from ``objectives`` and the
window from ``world_pool`` training windows (``world_sampling``: ``first`` or ``balanced``,
:func:`pool_windows`); ``seeds_per_world: k`` makes the episodes a finite pool, which the paired-control
reward needs (:mod:`rlpomcp.rl.control`). The episode ends when the move budget is spent."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import gymnasium as gym
import numpy as np

from rlpomcp.base import EpisodeConfig, legal_or_first
from rlpomcp.errors import UsageError
from rlpomcp.ipp import Episode
from rlpomcp.objectives import OBJECTIVE_NAMES, OBJECTIVES
from rlpomcp.registry import load_dataclass, setting
from rlpomcp.rl.actions import action_to_params
from rlpomcp.rl.encoders import ENCODERS, GRAPH_MAX_POINTS, make_encoder
from rlpomcp.rl.reward import RewardConfig, RewardStats, paired_reward, shaped_reward

#: Size of the EndToEnd action space: the 6 moves of a 3-D lattice (2-D lattices use the first 4).
MAX_MOVES = 6
#: How the training windows are chosen from the split.
WORLD_SAMPLING = ("first", "balanced")
#: A sampled action coordinate this close to a range end (in ``[-1, 1]`` units) counts as at the end.
AT_BOUND = 0.98


def pool_windows(
    scenario: str, split: str, count: int, sampling: str = "first", exclude: Sequence[int] = ()
) -> tuple[int, ...]:
    """``count`` window indices of ``split``: the first ones, or (``balanced``) taken in turn from each
    deployment, in the split's order within a deployment; indices in ``exclude`` are skipped. Worlds that
    are drawn by seed (rasters, the light field) have no deployments: their first ``count`` seeds."""
    from rlpomcp.scenarios import list_windows

    skip = {int(i) for i in exclude}
    try:
        refs = list_windows(scenario, split)
    except UsageError:
        refs = None
    if refs is None or sampling == "first":
        total = len(refs) if refs is not None else count + len(skip)
        return tuple([i for i in range(total) if i not in skip][:count])
    by_deployment: dict[str, list[int]] = {}
    for ref in refs:
        if ref.seed not in skip:
            by_deployment.setdefault(ref.dataset, []).append(ref.seed)
    out: list[int] = []
    queues = [list(v) for _, v in sorted(by_deployment.items())]
    while len(out) < count and any(queues):
        for queue in queues:
            if queue and len(out) < count:
                out.append(queue.pop(0))
    return tuple(out)


#: The :class:`~rlpomcp.base.EpisodeConfig` fields an environment dict holds as flat keys.
EPISODE_KEYS = ("steps", "seed_samples", "rollout_budget", "zscore")


def _episode(raw: Any, where: str, typed: bool = True) -> EpisodeConfig:
    """The :class:`~rlpomcp.base.EpisodeConfig` of an environment from its settings (a mapping of
    :data:`EPISODE_KEYS`, or one already built); errors name ``env.<key>`` as the flat keys do."""
    if isinstance(raw, EpisodeConfig):
        return raw
    where = where.removesuffix(".episode")
    if isinstance(raw, Mapping):
        for key in ("steps", "seed_samples"):
            value = raw.get(key, 1)
            if isinstance(value, (int, float)) and not isinstance(value, bool) and value < 1:
                raise UsageError(f"{where} {key}={value} must be >= 1")
        if "objective" in raw:
            raise UsageError(
                f"{where}.episode.objective: an environment draws its objectives; set env.objectives"
            )
    return load_dataclass(EpisodeConfig, raw, where, typed=typed)


@dataclass(frozen=True)
class EnvConfig:
    """What both environments are built from (the RLlib ``env_config``).

    Attributes:
        scenario: scenario spec the windows are drawn from.
        split: ``train`` (training) or ``test``.
        objectives: objectives drawn uniformly per episode (all three trained at once).
        encoder: observation encoder name (``metadata``, ``fixed-length``, ``graph``, ``last-sample``).
        max_points: maximum samples of a ``graph`` observation.
        episode: the episodes' settings (:class:`~rlpomcp.base.EpisodeConfig`: move budget, seed samples,
            rollout budget, z-score); its ``objective`` is the first of ``objectives`` (each episode runs
            the one drawn for it, :meth:`episode_config`). In a dict (:meth:`from_dict`, :meth:`to_dict`)
            its fields are the flat keys ``steps``, ``seed_samples``, ``rollout_budget`` and ``zscore``.
        world_pool: how many windows of the split episodes are drawn from.
        world_sampling: ``first`` (windows ``0 .. world_pool - 1``) or ``balanced`` (in turn from each
            deployment, :func:`pool_windows`).
        seeds_per_world: 0 for a fresh episode seed every episode; ``k >= 1`` for the fixed seeds
            ``1000 * window + s``, ``s < k`` (a finite pool of episodes, needed by ``reward.control``).
        reward_stats: path of the reward statistics file (the shipped one when empty).
        reward: the reward paid (:class:`~rlpomcp.rl.reward.RewardConfig`: the paper's shaped reward, or the
            paired difference against ``reward.control``).
        planner: overrides of the planner's ``POMCPConfig`` fields (checked against it when built).
        method: the Table I method the environment trains (recorded, not used by the environment).
    """

    scenario: str = "ocean-ctd"
    split: str = "train"
    objectives: tuple[str, ...] = OBJECTIVE_NAMES
    encoder: str = "graph"
    max_points: int = GRAPH_MAX_POINTS
    episode: EpisodeConfig = setting(default_factory=EpisodeConfig, parse=_episode)
    world_pool: int = 64
    world_sampling: str = "first"
    seeds_per_world: int = 0
    reward_stats: str = ""
    reward: RewardConfig = field(default_factory=RewardConfig)
    planner: dict[str, Any] = field(default_factory=dict)
    method: str = ""

    def __post_init__(self) -> None:
        from rlpomcp.planner.pomcp import POMCPConfig
        from rlpomcp.registry import choose

        object.__setattr__(self, "objectives", tuple(self.objectives))
        if not self.objectives:
            raise UsageError("env objectives: give at least one objective")
        for name in self.objectives:
            OBJECTIVES.get(name)
        episode = _episode(self.episode, "env", False)
        object.__setattr__(self, "episode", replace(episode, objective=self.objectives[0]))
        load_dataclass(POMCPConfig, self.planner, "env.planner")
        if isinstance(self.reward, Mapping):
            object.__setattr__(self, "reward", load_dataclass(RewardConfig, self.reward, "env.reward"))
        elif not isinstance(self.reward, RewardConfig):
            raise UsageError(f"env.reward: expected a mapping, got {type(self.reward).__name__}")
        choose("env.world_sampling", self.world_sampling, WORLD_SAMPLING)
        if isinstance(self.seeds_per_world, bool) or not isinstance(self.seeds_per_world, int):
            raise UsageError(f"env.seeds_per_world={self.seeds_per_world!r} must be an integer >= 0")
        if self.seeds_per_world < 0 or self.seeds_per_world > 999:
            raise UsageError(f"env.seeds_per_world={self.seeds_per_world} must lie in [0, 999]")
        if self.reward.control and self.seeds_per_world < 1:
            raise UsageError(
                "env.reward.control needs a finite episode pool: set env.seeds_per_world >= 1 (each control "
                "episode is then played once and cached)"
            )
        ENCODERS.get(self.encoder)
        for key in ("max_points", "world_pool"):
            if int(getattr(self, key)) < 1:
                raise UsageError(f"env {key}={getattr(self, key)} must be >= 1")

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any] | None, typed: bool = False) -> EnvConfig:
        """Build from a plain dict (an RLlib ``EnvContext`` too) whose episode settings are flat keys
        (``steps``, ``seed_samples``, ``rollout_budget``, ``zscore``, as :meth:`to_dict` writes them) or an
        ``episode`` mapping; unknown keys raise a UsageError. ``typed``: each value's type is checked (a
        file read from disk, :func:`~rlpomcp.registry.load_dataclass`)."""
        values = dict(raw or {})
        known = [
            k for f in fields(cls) for k in ((*EPISODE_KEYS, "episode") if f.name == "episode" else (f.name,))
        ]
        unknown = [k for k in values if k not in known]
        if unknown:
            keys = ", ".join(f"env.{k}" for k in unknown)
            raise UsageError(f"unknown key {keys}; known keys of env: {', '.join(known)}")
        flat = {k: values.pop(k) for k in EPISODE_KEYS if k in values}
        if flat:
            if "episode" in values:
                raise UsageError(
                    f"env: give the episode settings as env.{next(iter(flat))} or under env.episode, not both"
                )
            values["episode"] = flat
        return load_dataclass(cls, values, "env", typed=typed)

    def episode_config(self, objective: str) -> EpisodeConfig:
        """The settings of this environment's episodes of ``objective``."""
        return replace(self.episode, objective=objective)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict for RLlib's ``env_config``, MLflow and the run settings: the episode settings as the
        flat keys :meth:`from_dict` reads."""
        d = asdict(self)
        episode = d.pop("episode")
        d.update({k: episode[k] for k in EPISODE_KEYS})
        d["objectives"] = list(self.objectives)
        return d

    def windows(self) -> tuple[int, ...]:
        """The window indices episodes are drawn from (:func:`pool_windows`)."""
        return pool_windows(self.scenario, self.split, self.world_pool, self.world_sampling)

    def episode_keys(self, windows: Sequence[int] | None = None):
        """The finite episode pool (``seeds_per_world >= 1``): every (window, objective, seed).

        Returns :class:`~rlpomcp.rl.control.ControlKey` tuples, windows as :meth:`windows` unless given.
        """
        from rlpomcp.rl.control import ControlKey

        if self.seeds_per_world < 1:
            raise UsageError("env.seeds_per_world is 0: the episodes are not a finite pool")
        return [
            ControlKey(int(w), o, 1000 * int(w) + s)
            for w in (self.windows() if windows is None else windows)
            for o in self.objectives
            for s in range(self.seeds_per_world)
        ]

    def control_spec(self):
        """The :class:`~rlpomcp.rl.control.ControlSpec` of ``reward.control`` (None for the shaped reward)."""
        from rlpomcp.rl.control import ControlSpec

        if not self.reward.control:
            return None
        return ControlSpec(
            self.reward.control, self.scenario, self.split, self.episode.steps, self.episode.seed_samples,
            self.episode.rollout_budget, self.episode.zscore,
        )  # fmt: skip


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
        self._windows = self.cfg.windows()
        if not self._windows:
            raise UsageError(
                f"env: {self.cfg.scenario} has no {self.cfg.split} windows to draw episodes from"
            )
        self.control = None
        self.scales: dict[str, float] = {}
        if self.cfg.reward.control:
            from rlpomcp.rl.control import ControlCache

            self.control = ControlCache(self.cfg.control_spec(), self.cfg.reward.cache or None)
            self.scales = dict(self.cfg.reward.scales) or self.control.scales(
                self.cfg.episode_keys(self._windows)
            )
            missing = sorted(set(self.cfg.objectives) - set(self.scales))
            if missing:
                raise UsageError(f"env.reward.scales has no scale for {', '.join(missing)}")
        self._control_episode = None
        self.episode: Episode | None = None
        self.observation_space = self.encoder.space()

    def _world(self, seed: int):
        from rlpomcp.scenarios import make_world

        if seed not in self._worlds:
            self._worlds[seed] = make_world(self.cfg.scenario, seed, self.cfg.split)
        return self._worlds[seed]

    def _new_episode(self, options: dict[str, Any] | None) -> Episode:
        options = options or {}
        window = int(options.get("window", self._windows[self.np_random.integers(len(self._windows))]))
        objective = str(
            options.get("objective", self.cfg.objectives[self.np_random.integers(len(self.cfg.objectives))])
        )
        if "seed" in options:
            seed = int(options["seed"])
        elif self.cfg.seeds_per_world:
            seed = 1000 * window + int(self.np_random.integers(self.cfg.seeds_per_world))
        else:
            seed = int(self.np_random.integers(2**31 - 1))
        self._control_episode = None
        if self.control is not None:
            from rlpomcp.rl.control import ControlKey

            self._control_episode = self.control.get(ControlKey(window, objective, seed))
        return Episode(self._world(window), self.cfg.episode_config(objective), seed=seed)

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
        """Start an episode; ``options`` may fix ``window`` (of the split), ``objective`` and ``seed``."""
        super().reset(seed=seed)
        self.episode = self._new_episode(options)
        return self._obs(), self._info()

    def _finish_step(self, moves_before: int, generator_calls: int, extra: dict[str, Any]):
        assert self.episode is not None
        move_rewards = [r.reward for r in self.episode.records[moves_before:]]
        objective = self.episode.objective.name
        info = self._info() | extra | {"env_reward": float(np.sum(move_rewards))}
        if self._control_episode is not None:
            control = self._control_episode.rewards
            reward = paired_reward(move_rewards, control, moves_before, self.scales[objective])
            info["control_reward"] = float(np.sum(control[moves_before : moves_before + len(move_rewards)]))
            if self.episode.done:
                learned = math.fsum(r.reward for r in self.episode.records)
                info["paired_change"] = 100.0 * (learned - math.fsum(control)) / self.scales[objective]
        else:
            reward = shaped_reward(move_rewards, generator_calls, self.stats.get(objective))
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
        raw = np.nan_to_num(np.asarray(action, dtype=np.float64).reshape(-1), nan=0.0)
        extra = {
            "generator_calls": int(decision.generator_calls),
            "committed": len(decision.moves),
            "action_at_bound": float(np.mean(np.abs(raw) >= AT_BOUND)),
        } | {f"param_{k}": float(v) for k, v in params.as_dict().items()}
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
