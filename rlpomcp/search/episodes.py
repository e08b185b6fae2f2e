"""The fixed set of training episodes a parameter search scores every trial on, and the trial's score.

Every trial runs the same ``windows`` (world seeds on the ``train`` side) times the same ``seeds`` (episode
seeds), so two trials differ only in their parameters; a trial's planner is ``naive-pomcp``'s with the
trial's fixed parameters. Scores (higher is better): for one objective the mean cumulative reward
(``reward/<objective>``); for ``all`` the mean over objectives of the gain over greedy,
``gain_o = mean_e [R(e) - G(e)] / mean_e |G(e) - U(e)|`` (``G``, ``U``: ``greedy``'s and ``random``'s
cumulative rewards on episode ``e``; the denominator floored at ``1e-12`` times the mean ``|G|``).
``gain_vs_greedy`` is reported for single-objective searches too. Why this score:
docs/design/learning.md ("The parameter search's score")."""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np

from rlpomcp.errors import UsageError
from rlpomcp.ipp import EpisodeConfig, run_episode
from rlpomcp.methods import REFERENCE_METHOD
from rlpomcp.objectives import OBJECTIVES
from rlpomcp.planner.params import PlannerParams
from rlpomcp.rl.runner import MethodRunner
from rlpomcp.scenarios import SPLITS, make_world, parse_spec

#: The planner a trial's parameters run in (``searched-pomcp`` runs the same one).
TRIAL_METHOD = REFERENCE_METHOD
#: The references of the pooled score.
REFERENCE_METHODS = ("greedy", "random")
#: ``--objective`` value of a search pooled over every objective.
POOLED = "all"


class EpisodeKey(NamedTuple):
    """One paired episode: the world seed (its window) and the episode seed."""

    window: int
    seed: int


@dataclass(frozen=True)
class EpisodeSet:
    """The episodes every trial of a search runs (see the module docstring).

    Attributes:
        scenario: ``family[:variant]``.
        objectives: objectives each episode is run for.
        windows: world seeds.
        seeds: episode seeds (each window is run with each).
        split: ``train`` (searches tune on training windows) or ``test``.
        episode: the episodes' settings (:class:`~rlpomcp.base.EpisodeConfig`: move budget, rollout
            budget ...); its ``objective`` is the first of ``objectives`` (each run replaces it).
    """

    scenario: str
    objectives: tuple[str, ...]
    windows: tuple[int, ...]
    seeds: tuple[int, ...]
    split: str = "train"
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)

    def __post_init__(self) -> None:
        parse_spec(self.scenario)
        for name in self.objectives:
            OBJECTIVES.get(name)
        if self.split not in SPLITS:
            raise UsageError(f"unknown split {self.split!r}; choose one of: {', '.join(SPLITS)}")
        if not self.windows or not self.seeds:
            raise UsageError("a search needs at least one window and one seed (--windows/--seeds >= 1)")
        object.__setattr__(self, "episode", replace(self.episode, objective=self.objectives[0]))

    @classmethod
    def build(
        cls,
        scenario: str,
        objective: str,
        windows: int,
        seeds: int,
        split: str = "train",
        **episode: int | str,
    ) -> EpisodeSet:
        """Windows ``0..windows-1`` times seeds ``0..seeds-1``; ``objective`` may be ``all``; ``episode``:
        the :class:`~rlpomcp.base.EpisodeConfig` fields that differ from the defaults (``steps=20``)."""
        if windows < 1 or seeds < 1:
            raise UsageError(f"--windows {windows} --seeds {seeds}: both must be >= 1")
        if objective != POOLED:
            OBJECTIVES.get(objective)
        objectives = tuple(OBJECTIVES.names()) if objective == POOLED else (objective,)
        config = EpisodeConfig(objective=objectives[0], **episode)  # type: ignore[arg-type]
        return cls(scenario, objectives, tuple(range(windows)), tuple(range(seeds)), split, config)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain dict (the search record's ``episodes``), the episode's move and rollout
        budgets as the flat keys ``steps`` and ``rollout_budget``."""
        return {
            "scenario": self.scenario,
            "objectives": self.objectives,
            "windows": self.windows,
            "seeds": self.seeds,
            "split": self.split,
            "steps": self.episode.steps,
            "rollout_budget": self.episode.rollout_budget,
        }

    @property
    def objective(self) -> str:
        """The search's objective name: the one objective, or ``all``."""
        return self.objectives[0] if len(self.objectives) == 1 else POOLED

    def keys(self) -> list[EpisodeKey]:
        """The episodes in the order every trial runs them."""
        return [EpisodeKey(w, s) for w in self.windows for s in self.seeds]

    def world_names(self) -> list[str]:
        """Name of each window's world (for the search record)."""
        return [make_world(self.scenario, w, self.split).name for w in self.windows]

    def digest(self) -> str:
        """A short hash of everything that defines the episodes (equal digests: paired trials)."""
        text = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def run(self, method: str, params: PlannerParams | None = None) -> dict[str, list[float]]:
        """Cumulative reward of ``method`` on every episode, per objective (in :meth:`keys` order)."""
        out: dict[str, list[float]] = {o: [] for o in self.objectives}
        worlds = {w: make_world(self.scenario, w, self.split) for w in self.windows}
        overrides = {k: v for k, v in asdict(self.episode).items() if k != "objective"}
        runner = MethodRunner.resolve(method, None, overrides, params=params)
        for objective in self.objectives:
            config = runner.episode_config(objective)
            for key in self.keys():
                policy = runner.policy()
                trace = run_episode(worlds[key.window], policy, config, key.seed)
                out[objective].append(float(trace.cumulative_reward))
        return out


class TrialScore(NamedTuple):
    """A trial's score and its parts.

    Attributes:
        score: the search's target (see the module docstring).
        gain_vs_greedy: mean over objectives of the gain over greedy (0: greedy, -1: about random).
        reward: mean cumulative reward per objective.
        gain: gain over greedy per objective.
    """

    score: float
    gain_vs_greedy: float
    reward: dict[str, float]
    gain: dict[str, float]


def gain_over_greedy(rewards: list[float], greedy: list[float], random: list[float]) -> float:
    """``mean(R - G) / mean|G - U|`` over paired episodes (see the module docstring).

    Shapes: three equal-length lists, one value per episode.
    """
    r, g, u = (np.asarray(x, dtype=float) for x in (rewards, greedy, random))
    if not r.shape == g.shape == u.shape:
        raise ValueError(f"unpaired episodes: {r.shape}, {g.shape}, {u.shape}")
    scale = max(float(np.mean(np.abs(g - u))), 1e-12 * max(float(np.mean(np.abs(g))), 1.0))
    return float(np.mean(r - g) / scale)


def score_trial(
    rewards: dict[str, list[float]], references: dict[str, dict[str, list[float]]], pooled: bool
) -> TrialScore:
    """Score one trial's rewards against the references (``references[method][objective]``)."""
    reward = {o: float(np.mean(v)) for o, v in rewards.items()}
    gain = {
        o: gain_over_greedy(v, references["greedy"][o], references["random"][o]) for o, v in rewards.items()
    }
    mean_gain = float(np.mean(list(gain.values())))
    score = mean_gain if pooled else next(iter(reward.values()))
    return TrialScore(score, mean_gain, reward, gain)
