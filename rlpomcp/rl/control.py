"""Control episodes of the paired-control reward: a fixed-parameter planner on a training episode's own
(world, objective, seed), computed once and cached in memory and on disk.

The paired-control reward (:func:`rlpomcp.rl.reward.paired_reward`) scores each RL step against what the
control earned over the same move indices. A control episode depends only on its :class:`ControlSpec` and
:class:`ControlKey`, so :class:`ControlCache` computes it once, keeps it in memory and appends it to its
process's file in the cache folder, where every later run with the same spec finds it. The per-objective
scale is the mean of ``control - random`` over at most :data:`SCALE_EPISODES` keys per objective of the
training pool. Why: docs/design/learning.md ("The reward")."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from rlpomcp.errors import UsageError

#: Bumped when what a control episode is changes (so old cache files are not read for new episodes).
CONTROL_FORMAT = 1
#: Keys per objective whose ``random`` episode the scale is the mean over (evenly spread over the pool).
SCALE_EPISODES = 100


class ControlKey(NamedTuple):
    """One training episode: world index of the split, objective, episode seed."""

    world: int
    objective: str
    seed: int


@dataclass(frozen=True)
class ControlSpec:
    """Everything a control episode depends on besides its key.

    Attributes:
        method: the fixed-parameter control (a classical method: ``naive-pomcp``, ``tuned-pomcp``,
            ``searched-pomcp``, ...).
        scenario: scenario spec of the worlds.
        split: split the world indices refer to.
        steps: moves per episode.
        seed_samples: random samples that seed the belief.
        rollout_budget: planner rollouts per episode.
        zscore: z-score convention of EI and PI.
    """

    method: str
    scenario: str
    split: str
    steps: int
    seed_samples: int
    rollout_budget: int
    zscore: str

    def __post_init__(self) -> None:
        from rlpomcp.methods import METHODS

        spec = METHODS.get(self.method.partition("@")[0])
        if spec.kind == "learned":
            raise UsageError(
                f"reward.control={self.method!r} is a learned method; the control must be a fixed-parameter "
                "method (e.g. naive-pomcp)"
            )

    def digest(self) -> str:
        """Short hash of the spec and :data:`CONTROL_FORMAT` (the cache file's folder name)."""
        text = json.dumps(asdict(self) | {"format": CONTROL_FORMAT}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


class ControlEpisode(NamedTuple):
    """One control episode.

    Attributes:
        key: its key.
        world: the world's name.
        rewards: the control's per-move environment rewards. Length ``steps``.
        cumulative: their sum.
        random_cumulative: the ``random`` method's cumulative reward on the same key (None unless the key
            is one the scale is measured on).
    """

    key: ControlKey
    world: str
    rewards: tuple[float, ...]
    cumulative: float
    random_cumulative: float | None = None


def play_control(
    spec: ControlSpec, key: ControlKey, with_random: bool = False, known: ControlEpisode | None = None
) -> ControlEpisode:
    """Run the control on ``key`` (the one episode loop; same seed, same episode), and ``random`` too with
    ``with_random``; a ``known`` control episode of the key is reused rather than played again."""
    from rlpomcp.base import EpisodeConfig
    from rlpomcp.ipp import run_episode
    from rlpomcp.methods import MethodOptions, make_policy
    from rlpomcp.scenarios import make_world

    world = make_world(spec.scenario, int(key.world), spec.split)
    config = EpisodeConfig(spec.steps, spec.seed_samples, spec.rollout_budget, key.objective, spec.zscore)
    if known is None:
        trace = run_episode(world, make_policy(spec.method, MethodOptions()), config, int(key.seed))
        known = ControlEpisode(
            key, world.name, tuple(float(r) for r in trace.rewards), float(trace.cumulative_reward)
        )
    if with_random and known.random_cumulative is None:
        rand = run_episode(world, make_policy("random", MethodOptions()), config, int(key.seed))
        known = known._replace(random_cumulative=float(rand.cumulative_reward))
    return known


def scale_keys(keys: Sequence[ControlKey], per_objective: int = SCALE_EPISODES) -> list[ControlKey]:
    """The keys the scale is measured on: at most ``per_objective`` per objective, evenly spread."""
    out: list[ControlKey] = []
    by_objective: dict[str, list[ControlKey]] = {}
    for key in keys:
        by_objective.setdefault(key[1], []).append(ControlKey(*key))
    for group in by_objective.values():
        step = max(len(group) / per_objective, 1.0)
        out.extend(group[int(i * step)] for i in range(min(per_objective, len(group))))
    return out


def _as_json(ep: ControlEpisode) -> str:
    return json.dumps({"key": list(ep.key), **{k: v for k, v in ep._asdict().items() if k != "key"}})


def _from_json(raw: dict) -> ControlEpisode:
    w, o, s = raw["key"]
    rand = raw.get("random_cumulative")
    return ControlEpisode(
        ControlKey(int(w), str(o), int(s)), str(raw["world"]), tuple(float(r) for r in raw["rewards"]),
        float(raw["cumulative"]), None if rand is None else float(rand),
    )  # fmt: skip


class ControlCache:
    """Control episodes of one spec: in memory, and on disk under ``directory/<spec digest>/``.

    Each process appends to its own ``<pid>.jsonl`` (one line per episode, flushed), so env runners and
    pool workers never write the same file; reading merges every file of the folder (a line cut short by a
    kill is skipped). ``directory=None`` keeps episodes in memory only.
    """

    def __init__(self, spec: ControlSpec, directory: Path | str | None = None):
        self.spec = spec
        self.folder = Path(directory) / spec.digest() if directory else None
        self._episodes: dict[ControlKey, ControlEpisode] = {}
        self._loaded = False
        self.computed = 0

    def _load(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        if self.folder is None or not self.folder.exists():
            return
        for path in sorted(self.folder.glob("*.jsonl")):
            for line in path.read_text().splitlines():
                try:
                    ep = _from_json(json.loads(line))
                except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                    continue
                old = self._episodes.get(ep.key)
                if old is None or (old.random_cumulative is None and ep.random_cumulative is not None):
                    self._episodes[ep.key] = ep

    def _write_spec(self) -> None:
        assert self.folder is not None
        self.folder.mkdir(parents=True, exist_ok=True)
        spec_file = self.folder / "spec.json"
        if not spec_file.exists():
            spec_file.write_text(json.dumps(asdict(self.spec) | {"format": CONTROL_FORMAT}, indent=2) + "\n")

    def add(self, episodes: Iterable[ControlEpisode]) -> None:
        """Keep ``episodes`` and append the new ones to this process's file."""
        self._load()
        new = [ep for ep in episodes if self._episodes.get(ep.key) != ep]
        for ep in new:
            self._episodes[ep.key] = ep
        if new and self.folder is not None:
            self._write_spec()
            with (self.folder / f"{os.getpid()}.jsonl").open("a") as fh:
                fh.write("".join(_as_json(ep) + "\n" for ep in new))
                fh.flush()

    def get(self, key: ControlKey, with_random: bool = False) -> ControlEpisode:
        """The control episode of ``key`` (with its ``random`` return if asked): cached, or played now (and
        cached)."""
        key = ControlKey(int(key[0]), str(key[1]), int(key[2]))
        self._load()
        known = self._episodes.get(key)
        if known is None or (with_random and known.random_cumulative is None):
            self.add([play_control(self.spec, key, with_random, known)])
            self.computed += 1
        return self._episodes[key]

    def missing(self, keys: Sequence[ControlKey], with_random: bool = False) -> list[ControlKey]:
        """The keys not cached yet (or cached without their ``random`` return, with ``with_random``)."""
        self._load()
        out = []
        for k in (ControlKey(*key) for key in keys):
            ep = self._episodes.get(k)
            if ep is None or (with_random and ep.random_cumulative is None):
                out.append(k)
        return out

    def fill(self, keys: Sequence[ControlKey], workers: int = 0, progress: bool = True) -> int:
        """Play every missing key, and the ``random`` episodes of its :func:`scale_keys`, in a pool of
        ``workers`` processes (0: one per core). Returns how many episodes were played."""
        scaled = set(self.missing(scale_keys(keys), with_random=True))
        todo = list(dict.fromkeys([*self.missing(keys), *scaled]))
        if not todo:
            return 0
        from tqdm import tqdm

        from rlpomcp.pool import imap_unordered

        workers = workers or os.cpu_count() or 1
        bar = tqdm(total=len(todo), desc=f"control episodes ({self.spec.method})", unit="episode",
                   disable=not progress)  # fmt: skip
        tasks = [(self.spec, k, k in scaled, self._episodes.get(k)) for k in todo]
        for ep in imap_unordered(play_control, tasks, workers):
            self.add([ep])
            bar.update()
        bar.close()
        self.computed += len(todo)
        return len(todo)

    def scales(self, keys: Sequence[ControlKey]) -> dict[str, float]:
        """Per objective, the mean of ``control - random`` over the :func:`scale_keys` of ``keys`` (played
        where missing): the reward's scale. UsageError if the control does not beat random on average."""
        by_objective: dict[str, list[float]] = {}
        for key in scale_keys(keys):
            ep = self.get(key, with_random=True)
            by_objective.setdefault(ep.key.objective, []).append(ep.cumulative - ep.random_cumulative)
        out = {}
        for objective, gains in sorted(by_objective.items()):
            scale = float(np.mean(gains))
            if not np.isfinite(scale) or scale <= 0:
                raise UsageError(
                    f"the control {self.spec.method} does not beat random moves on {objective} over the "
                    f"{len(gains)} training episodes (mean gain {scale:.4g}): choose another control"
                )
            out[objective] = scale
        return out
