"""The run settings that travel with a checkpoint, so that every later use rebuilds the trained episodes.

A policy's inputs include the remaining rollouts and steps, and its actions only mean something with the
planner it was trained with; evaluating or deploying it with other episode or planner settings silently
measures something else. Training therefore writes :data:`SETTINGS_FILE` into every checkpoint directory
(:class:`RunSettings`), and ``simulate``, ``evaluate``, ``deploy`` and inference rebuild the episode
(:meth:`RunSettings.episode_config`) and the planner (:meth:`RunSettings.planner_config`) from it, through
:class:`rlpomcp.rl.runner.MethodRunner`.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import tempfile
from dataclasses import asdict, dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from rlpomcp import __version__
from rlpomcp.base import EpisodeConfig
from rlpomcp.errors import UsageError
from rlpomcp.registry import load_dataclass

#: The file written into each checkpoint directory.
SETTINGS_FILE = "rlpomcp_settings.json"
#: Format of the file; a newer file than the package understands is refused.
SETTINGS_FORMAT = 1
#: Episode fields a checkpoint fixes (the move budget may differ: a field team picks its measurements).
FIXED_EPISODE_FIELDS = ("rollout_budget", "seed_samples", "zscore")


def git_commit() -> str:
    """The commit of the package's checkout (``unknown`` when installed without one)."""
    root = Path(__file__).resolve().parent.parent.parent
    if not (root / "pyproject.toml").is_file():  # installed: site-packages may sit inside another repo
        return "unknown"
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"


def file_sha256(path: Path) -> str:
    """Hex sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@dataclass(frozen=True)
class RunSettings:
    """Everything that defines the episodes and the planner a policy was trained with.

    Attributes:
        method: the Table I method trained (``gnn-rl-pomcp``).
        env: the environment's full ``EnvConfig`` as a dict (scenario, split, objectives, encoder, caps ...).
        episode: the episode settings (``steps``, ``seed_samples``, ``rollout_budget``, ``zscore``).
        planner: the planner's full ``POMCPConfig`` as a dict (the env's overrides applied).
        reward_stats: the reward-normalisation file used (``path``, ``sha256``, ``version``).
        split: the corpus split trained on (scenario, split name, training windows used, and ``record``:
            the corpus's split record, :func:`rlpomcp.data.corpus.split_record`).
        experiment: experiment name and training seed.
        version: rlpomcp version that trained it.
        commit: git commit that trained it.
        created: UTC time the settings were written.
        format: file format version.
    """

    method: str
    env: dict[str, Any]
    episode: dict[str, Any]
    planner: dict[str, Any]
    reward_stats: dict[str, Any] = field(default_factory=dict)
    split: dict[str, Any] = field(default_factory=dict)
    experiment: dict[str, Any] = field(default_factory=dict)
    version: str = __version__
    commit: str = "unknown"
    created: str = ""
    format: int = SETTINGS_FORMAT

    @classmethod
    def from_env_config(cls, env_config: dict[str, Any], experiment: str = "", seed: int = 0) -> RunSettings:
        """The settings of a trial whose RLlib ``env_config`` is ``env_config``."""
        from rlpomcp.data.corpus import split_record
        from rlpomcp.planner.pomcp import POMCPConfig
        from rlpomcp.rl.envs import EnvConfig
        from rlpomcp.rl.reward import DEFAULT_STATS_PATH, RewardStats

        env = EnvConfig.from_dict(dict(env_config))
        # the control cache is where this machine kept control episodes, not a setting of the episodes
        env = replace(env, reward=replace(env.reward, cache=""))
        stats_path = Path(env.reward_stats) if env.reward_stats else DEFAULT_STATS_PATH
        stats = RewardStats.load(env.reward_stats or None)
        return cls(
            method=env.method,
            env=env.to_dict(),
            episode={
                k: v for k, v in asdict(env.episode_config(env.objectives[0])).items() if k != "objective"
            },
            planner=asdict(load_dataclass(POMCPConfig, env.planner, "env planner")),
            reward_stats={
                "path": "shipped" if stats_path == DEFAULT_STATS_PATH else str(stats_path),
                "sha256": file_sha256(stats_path),
                "version": stats.version,
            },
            split={
                "scenario": env.scenario,
                "split": env.split,
                "world_pool": env.world_pool,
                "record": split_record(),
            },
            experiment={"name": experiment, "seed": int(seed)},
            commit=git_commit(),
            created=datetime.now(UTC).isoformat(timespec="seconds"),
        )

    @classmethod
    def from_dict(cls, raw: dict[str, Any], source: str = "settings") -> RunSettings:
        """Build from the file's dict, validated as the experiment file's values are (:meth:`validate`);
        a missing or unknown key, a value of the wrong type or out of range, a newer format, or settings
        that contradict each other are a one-line UsageError naming ``source``."""
        missing = sorted({"method", "env", "episode", "planner"} - set(raw))
        if missing:
            raise UsageError(f"{source}: not an rlpomcp settings file (missing {missing})")
        fmt = raw.get("format", SETTINGS_FORMAT)
        if isinstance(fmt, bool) or not isinstance(fmt, int) or fmt < 1:
            raise UsageError(f"{source}: format={fmt!r} must be a positive integer")
        if fmt > SETTINGS_FORMAT:
            raise UsageError(
                f"{source}: settings format {fmt} is newer than this rlpomcp understands "
                f"({SETTINGS_FORMAT}); upgrade rlpomcp"
            )
        settings = load_dataclass(cls, raw, source, typed=True)
        try:
            settings.validate()
        except UsageError as err:
            raise UsageError(
                f"{source}: {err} (the run settings were edited or damaged: copy the checkpoint again)"
            ) from None
        return settings

    def validate(self) -> None:
        """Each section through the loader of its own settings (the environment's, the episode's, the
        planner's, with their types), the scenario by its registry, and the sections against each other:
        the settings a checkpoint carries are refused on the same terms as an experiment file's."""
        from rlpomcp.methods import METHODS
        from rlpomcp.planner.pomcp import POMCPConfig
        from rlpomcp.rl.envs import EnvConfig
        from rlpomcp.scenarios import SPLITS, parse_spec

        method = METHODS.get(self.method)
        if not method.trainable:
            raise UsageError(f"method {self.method!r} has no trained model")
        env = EnvConfig.from_dict(self.env, typed=True)
        try:
            family, variant = parse_spec(env.scenario)
        except UsageError as err:
            raise UsageError(f"env.scenario: {err}") from None
        if variant is not None and variant not in family.variants:
            raise UsageError(
                f"env.scenario={env.scenario!r}: {family.name} has no variant {variant!r} "
                f"(variants: {', '.join(family.variants)})"
            )
        if env.split not in SPLITS:
            raise UsageError(f"env.split={env.split!r} must be one of {', '.join(SPLITS)}")
        if env.method and env.method != self.method:
            raise UsageError(f"env.method={env.method!r} contradicts method={self.method!r}")
        if env.encoder != method.encoder:
            raise UsageError(f"env.encoder={env.encoder!r} but {self.method} uses {method.encoder!r}")
        episode = load_dataclass(
            EpisodeConfig, {**self.episode, "objective": env.objectives[0]}, "episode", typed=True
        )
        for key in ("steps", *FIXED_EPISODE_FIELDS):
            if getattr(episode, key) != getattr(env.episode, key):
                raise UsageError(
                    f"episode.{key}={getattr(episode, key)!r} contradicts "
                    f"env.{key}={getattr(env.episode, key)!r}"
                )
        load_dataclass(POMCPConfig, self.planner, "planner", typed=True)
        seed = self.experiment.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise UsageError(f"experiment.seed={seed!r} must be an integer")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)

    def episode_config(self, objective: str, steps: int | None = None) -> EpisodeConfig:
        """The :class:`~rlpomcp.base.EpisodeConfig` the policy was trained with, for ``objective``.

        ``steps`` overrides the move budget (deploy's ``--measurements``); the rest is as trained.
        """
        trained = {**self.episode, "objective": objective} | ({} if steps is None else {"steps": int(steps)})
        return load_dataclass(EpisodeConfig, trained, "settings episode")

    def planner_config(self):
        """The :class:`~rlpomcp.planner.pomcp.POMCPConfig` the policy was trained with."""
        from rlpomcp.planner.pomcp import POMCPConfig

        return load_dataclass(POMCPConfig, self.planner, "settings planner")

    def check_world(self, world: Any) -> None:
        """UsageError (one line) if ``world`` comes from a deployment the policy was trained on."""
        from rlpomcp.data.split import check_not_trained_on

        if "record" in self.split:
            check_not_trained_on(world, self.split["record"])

    def check_episode(self, episode_config: Any, what: str = "the evaluation") -> None:
        """UsageError (one line) if ``episode_config`` differs from the training episodes in a fixed field."""
        for key in FIXED_EPISODE_FIELDS:
            want, got = self.episode[key], getattr(episode_config, key)
            if want != got:
                raise UsageError(
                    f"the checkpoint of {self.method} was trained with {key}={want}, but {what} uses "
                    f"{key}={got}; drop the override or pass {key.replace('_', '-')} {want}"
                )


def write_settings(directory: Path | str, settings: RunSettings) -> Path:
    """Write ``settings`` into ``directory`` atomically (a reader never sees half a file)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    target = directory / SETTINGS_FILE
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=".settings-", suffix=".json")
    with os.fdopen(fd, "w") as fh:
        json.dump(settings.to_dict(), fh, indent=2, sort_keys=True)
        fh.write("\n")
    os.replace(tmp, target)
    return target


def find_settings_file(checkpoint: Path | str) -> Path | None:
    """The settings file of ``checkpoint``: in it, or in one of its parents up to the algorithm checkpoint
    (a module directory lies four levels below it)."""
    path = Path(checkpoint).resolve()
    for candidate in [path, *list(path.parents)[:5]]:
        if (candidate / SETTINGS_FILE).is_file():
            return candidate / SETTINGS_FILE
    return None


def read_settings(checkpoint: Path | str) -> RunSettings:
    """The run settings of ``checkpoint`` (UsageError if it has none or they are unreadable)."""
    found = find_settings_file(checkpoint)
    if found is None:
        raise UsageError(
            f"checkpoint {checkpoint} has no {SETTINGS_FILE} (trained before run settings were recorded?); "
            "retrain it with this version of rlpomcp"
        )
    try:
        raw = json.loads(found.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise UsageError(f"{found}: unreadable run settings ({err})") from err
    if not isinstance(raw, dict):
        raise UsageError(f"{found}: not an rlpomcp settings file")
    return RunSettings.from_dict(raw, str(found))
