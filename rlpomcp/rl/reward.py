"""The RL rewards: the paper's shaped reward with its per-objective statistics, and the paired-control
reward (:func:`paired_reward`, chosen by :class:`RewardConfig`).

Shaped: ``R = clip((r - mu_obj) / sigma_obj, -3, 3) + b_survival - p_gen * generator_calls`` with
``b_survival = 1``, ``p_gen = 1e-5`` and ``r`` one executed move's environment reward; several committed
moves are each normalised, clipped and given the bonus, then summed, and the penalty is charged once per
planning call. ``mu_obj, sigma_obj`` come from ``rlpomcp rl reward-stats`` (random legal moves on the
training windows) in :data:`DEFAULT_STATS_PATH`. Paired (``reward.control: naive-pomcp``):
``R = 100 * (sum r[k:k+m] - sum c[k:k+m]) / scale_obj`` against the control's moves on the same (world,
objective, seed), so the return is the paired difference ``100 * (G - C) / scale_obj`` exactly. Why:
docs/design/learning.md ("The reward")."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from rlpomcp.base import EPISODE_DEFAULTS
from rlpomcp.errors import UsageError
from rlpomcp.objectives import OBJECTIVE_NAMES

#: The versioned statistics shipped with the package.
DEFAULT_STATS_PATH = Path(__file__).resolve().parent.parent / "assets" / "reward_stats.json"
STATS_FORMAT = 1
CLIP = 3.0
SURVIVAL_BONUS = 1.0
GENERATOR_PENALTY = 1e-5


#: Reward kinds: the paper's shaped reward, or the paired difference against a control.
REWARD_KINDS = ("shaped", "paired")


@dataclass(frozen=True)
class RewardConfig:
    """Which reward the environment pays (the ``env.reward`` section of an experiment).

    Attributes:
        control: ``""`` for the paper's shaped reward; a fixed-parameter method (``naive-pomcp``) for the
            paired-control reward. The paired reward needs a finite episode pool
            (``env.seeds_per_world >= 1``) so that each control episode is played once.
        scales: per objective, the control's mean gain over random moves on the training pool (the
            paired reward's unit); empty: measured on the pool when the environment is built (the
            experiment runner measures it once, before training, and records it here).
        cache: folder of the control-episode cache (empty: memory only; the experiment runner sets
            ``<storage>/control-cache``).
    """

    control: str = ""
    scales: dict[str, float] = field(default_factory=dict)
    cache: str = ""

    def __post_init__(self) -> None:
        for name, value in self.scales.items():
            if name not in OBJECTIVE_NAMES:
                raise UsageError(
                    f"env.reward.scales: unknown objective {name!r}; known: {', '.join(OBJECTIVE_NAMES)}"
                )
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise UsageError(f"env.reward.scales.{name}={value!r} must be a finite number > 0")

    @property
    def kind(self) -> str:
        """``shaped`` or ``paired``."""
        return "paired" if self.control else "shaped"


@dataclass(frozen=True)
class ObjectiveStats:
    """Mean and standard deviation of the per-move environment reward of one objective."""

    mu: float
    sigma: float
    n: int = 0


@dataclass(frozen=True)
class RewardStats:
    """``mu_obj, sigma_obj`` for every objective and how they were measured."""

    objectives: dict[str, ObjectiveStats]
    measured_with: dict[str, object] = field(default_factory=dict)
    version: int = STATS_FORMAT

    def get(self, objective: str) -> ObjectiveStats:
        """Statistics of ``objective`` (UsageError naming the measured ones if absent)."""
        if objective not in self.objectives:
            raise UsageError(
                f"reward stats have no objective {objective!r}; measured: {', '.join(self.objectives)}; "
                "rerun `rlpomcp rl reward-stats`"
            )
        return self.objectives[objective]

    def to_json(self) -> str:
        """The file's text."""
        return json.dumps(asdict(self), indent=2, sort_keys=True) + "\n"

    @classmethod
    def load(cls, path: Path | str | None = None) -> RewardStats:
        """Read the statistics file (the shipped one by default)."""
        path = Path(path) if path is not None else DEFAULT_STATS_PATH
        if not path.exists():
            raise UsageError(f"reward stats file {path} does not exist; run `rlpomcp rl reward-stats`")
        raw = json.loads(path.read_text())
        if raw.get("version") != STATS_FORMAT:
            raise UsageError(f"reward stats file {path}: version {raw.get('version')} != {STATS_FORMAT}")
        objectives = {k: ObjectiveStats(**v) for k, v in raw["objectives"].items()}
        return cls(objectives=objectives, measured_with=raw.get("measured_with", {}))


def shaped_reward(
    move_rewards: list[float] | np.ndarray, generator_calls: int, stats: ObjectiveStats
) -> float:
    """The RL reward of one planning step. Shapes: ``move_rewards`` is ``(moves,)``."""
    r = np.asarray(move_rewards, dtype=np.float64)
    z = np.clip((r - stats.mu) / max(stats.sigma, 1e-12), -CLIP, CLIP) + SURVIVAL_BONUS
    return float(np.sum(z) - GENERATOR_PENALTY * generator_calls)


def paired_reward(
    move_rewards: Sequence[float], control_rewards: Sequence[float], start: int, scale: float
) -> float:
    """The paired-control reward of one planning step that committed the moves ``start ..
    start + len(move_rewards) - 1``: ``100 * (their sum - the control's over the same indices) / scale``.

    Shapes: ``move_rewards`` ``(m,)``, ``control_rewards`` ``(steps,)`` (the control's whole episode).
    """
    end = start + len(move_rewards)
    if end > len(control_rewards):
        raise ValueError(f"moves {start}..{end - 1} lie beyond the control episode's {len(control_rewards)}")
    learned = math.fsum(float(r) for r in move_rewards)
    control = math.fsum(float(r) for r in control_rewards[start:end])
    return 100.0 * (learned - control) / scale


def measure_reward_stats(
    scenario: str = "ocean-ctd",
    windows: int = 20,
    steps: int = EPISODE_DEFAULTS.steps,
    objectives: tuple[str, ...] = OBJECTIVE_NAMES,
    seed: int = 0,
) -> RewardStats:
    """Measure ``mu_obj, sigma_obj`` from random legal moves on ``windows`` training windows."""
    from rlpomcp.ipp import Episode, EpisodeConfig
    from rlpomcp.scenarios import make_world

    if windows < 1:
        raise UsageError(f"windows={windows} must be >= 1")
    rewards: dict[str, list[float]] = {o: [] for o in objectives}
    for w in range(windows):
        world = make_world(scenario, seed + w, "train")
        for objective in objectives:
            episode = Episode(world, EpisodeConfig(steps=steps, objective=objective), seed=seed + w)
            while not episode.done:
                move = int(episode.rng.choice(episode.legal_moves()))
                episode.execute([move])
            rewards[objective].extend(float(r.reward) for r in episode.records)
    stats = {}
    for objective, values in rewards.items():
        arr = np.asarray(values)
        sigma = float(arr.std())
        stats[objective] = ObjectiveStats(
            float(arr.mean()), sigma if math.isfinite(sigma) and sigma > 0 else 1.0, len(arr)
        )
    measured = {
        "scenario": scenario,
        "split": "train",
        "windows": windows,
        "steps": steps,
        "seed": seed,
        "policy": "uniform random legal moves",
        "unit": "per-move environment reward",
    }
    return RewardStats(objectives=stats, measured_with=measured)
