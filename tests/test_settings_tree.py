"""One typed settings tree: each setting is a field of one settings dataclass, the others hold that one.

An environment holds its episodes' :class:`~rlpomcp.base.EpisodeConfig` rather than copies of its fields,
and so does a search's episode set; the experiment file's ``env`` section is one parsed
:class:`~rlpomcp.rl.envs.EnvConfig`. The dict forms (RLlib's ``env_config``, MLflow's parameters, a
checkpoint's run settings, a search record) keep the flat keys ``steps``, ``rollout_budget`` ... so
every file written before still loads.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import typing
from collections import defaultdict

import pytest

from rlpomcp.base import EPISODE_DEFAULTS, EpisodeConfig
from rlpomcp.errors import UsageError
from rlpomcp.evaluation.protocol import EvalConfig
from rlpomcp.experiments.config import (
    CONFIG_DIR,
    ExperimentConfig,
    RunConfigSpec,
    ScaleConfig,
    load_experiment,
    parse_experiment,
)
from rlpomcp.experiments.validation import ValidationConfig
from rlpomcp.planner.pomcp import POMCPConfig
from rlpomcp.rl.envs import EnvConfig
from rlpomcp.rl.policies import MODULE_DIRNAME, SHIPPED_DIR
from rlpomcp.rl.reward import RewardConfig
from rlpomcp.rl.settings import SETTINGS_FILE, RunSettings, read_settings
from rlpomcp.search.episodes import EpisodeSet

#: The settings dataclasses of the package.
SETTINGS = (
    EpisodeConfig,
    POMCPConfig,
    RewardConfig,
    EnvConfig,
    EpisodeSet,
    RunSettings,
    EvalConfig,
    ValidationConfig,
    ScaleConfig,
    RunConfigSpec,
    ExperimentConfig,
)

#: Field names that two or more settings dataclasses declare, each with the classes that do and why the
#: name is not one setting copied: a field that holds another settings dataclass (``EnvConfig.episode``)
#: is the tree itself and is not counted.
SHARED_NAMES: dict[str, tuple[frozenset[str], str]] = {
    "scenario": (
        frozenset({"EnvConfig", "EpisodeSet"}),
        "what a training environment and a parameter search each draw their windows from",
    ),
    "split": (
        frozenset({"EnvConfig", "EpisodeSet", "RunSettings"}),
        "the split name of an environment or a search; RunSettings.split is the provenance record of the "
        "windows trained on (scenario, split, pool, the corpus's split record)",
    ),
    "objectives": (
        frozenset({"EnvConfig", "EpisodeSet", "EvalConfig"}),
        "the objectives drawn in training, run by a search, run by the evaluation protocol",
    ),
    "seeds": (
        frozenset({"EpisodeSet", "EvalConfig", "ExperimentConfig", "ValidationConfig"}),
        "a search's episode seeds, the protocol's seeds per world (0: the size's), the training seeds of "
        "the Tune grid, the validation episodes' seeds per window",
    ),
    "windows": (
        frozenset({"EpisodeSet", "ValidationConfig"}),
        "a search's world seeds (a tuple), the number of validation windows outside the training pool",
    ),
    "methods": (
        frozenset({"EvalConfig", "ExperimentConfig"}),
        "the classical methods evaluated, the learned methods trained",
    ),
    "steps": (
        frozenset({"EpisodeConfig", "EvalConfig"}),
        "EvalConfig.steps is the protocol's override of the size's budget (0: the size's), not an episode's",
    ),
    "control": (
        frozenset({"RewardConfig", "ValidationConfig"}),
        "the training reward's control method, the validation curve's (empty: the reward's)",
    ),
    "method": (
        frozenset({"EnvConfig", "RunSettings"}),
        "the method an environment trains (recorded in it), the method of a checkpoint (checked to agree)",
    ),
    "planner": (
        frozenset({"EnvConfig", "RunSettings"}),
        "an environment's overrides of POMCPConfig, a checkpoint's full resolved POMCPConfig",
    ),
    "reward_stats": (
        frozenset({"EnvConfig", "RunSettings"}),
        "the path of the statistics file, the checkpoint's record of it (path, sha256, version)",
    ),
}


def _shared_names() -> dict[str, frozenset[str]]:
    settings = set(SETTINGS)
    where: dict[str, set[str]] = defaultdict(set)
    hints = {cls: typing.get_type_hints(cls) for cls in SETTINGS}
    for cls in SETTINGS:
        for f in dataclasses.fields(cls):
            if hints[cls].get(f.name) in settings:
                continue  # a settings dataclass held by another: the tree, not a copy
            where[f.name].add(cls.__name__)
    return {name: frozenset(classes) for name, classes in where.items() if len(classes) > 1}


def test_no_setting_is_a_field_of_two_settings_dataclasses():
    assert _shared_names() == {
        name: classes for name, (classes, _) in SHARED_NAMES.items() if len(classes) > 1
    }


def test_the_episode_fields_are_declared_by_episode_config_alone():
    episode = {f.name for f in dataclasses.fields(EpisodeConfig)}
    for cls in (EnvConfig, EpisodeSet, ExperimentConfig):
        assert not episode & {f.name for f in dataclasses.fields(cls)}, cls


def test_an_environment_holds_its_episode_settings_and_writes_them_as_flat_keys():
    env = EnvConfig.from_dict({"steps": 7, "zscore": "paper", "objectives": ["ei", "pi"]})
    assert env.episode == EpisodeConfig(steps=7, zscore="paper", objective="ei")
    assert env.episode_config("pi") == EpisodeConfig(steps=7, zscore="paper", objective="pi")
    raw = env.to_dict()
    assert "episode" not in raw
    assert (raw["steps"], raw["seed_samples"], raw["rollout_budget"], raw["zscore"]) == (7, 5, 5000, "paper")
    assert EnvConfig.from_dict(raw) == env
    assert (
        EnvConfig.from_dict({"episode": {"steps": 7, "zscore": "paper"}, "objectives": ["ei", "pi"]}) == env
    )


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        ({"steps": 0}, "env steps=0 must be >= 1"),
        ({"seed_samples": 0}, "env seed_samples=0 must be >= 1"),
        ({"rollout_budget": -1}, "rollout_budget=-1 must be >= 0"),
        ({"zscore": "wrong"}, "z-score convention"),
        ({"steps": 3, "episode": {"steps": 3}}, "env.steps or under env.episode, not both"),
        ({"planner": {"nope": 1}}, "unknown key env.planner.nope"),
        (
            {"stepz": 3},
            r"unknown key env\.stepz; known keys of env: .*max_points, steps, seed_samples, "
            r"rollout_budget, zscore, episode, world_pool",
        ),
    ],
)
def test_a_bad_episode_or_planner_setting_of_an_environment_names_its_key(raw: dict, message: str):
    with pytest.raises(UsageError, match=message):
        EnvConfig.from_dict(raw)


def test_a_typed_environment_dict_names_the_flat_key_of_a_wrong_type():
    with pytest.raises(UsageError, match=r"env\.steps='50' must be a number"):
        EnvConfig.from_dict({"steps": "50"}, typed=True)


def test_an_experiment_file_env_section_is_parsed_once_into_an_environment():
    exp = parse_experiment({"env": {"steps": 9, "world_pool": 3}, "scale": {"minibatch_size": 100}}, "tiny")
    assert isinstance(exp.env, EnvConfig)
    assert (exp.env.episode.steps, exp.env.world_pool) == (9, 3)
    assert exp.to_dict()["env"]["steps"] == 9  # MLflow's env.steps, as before
    assert parse_experiment(exp.to_dict(), "tiny") == exp  # `experiment --check` prints a file that loads


@pytest.mark.parametrize("path", sorted(CONFIG_DIR.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_shipped_experiment_file_still_loads(path):
    exp = load_experiment(path)
    assert isinstance(exp.env, EnvConfig) and exp.env.episode.steps >= 1


@pytest.mark.parametrize("policy", sorted(p.name for p in SHIPPED_DIR.iterdir() if p.is_dir()))
def test_every_shipped_policy_settings_file_still_loads_and_agrees_with_its_environment(policy):
    folder = SHIPPED_DIR / policy / MODULE_DIRNAME
    raw = json.loads((folder / SETTINGS_FILE).read_text())
    settings = read_settings(folder)
    env = EnvConfig.from_dict(settings.env, typed=True)
    written = env.to_dict()
    assert {k: written[k] for k in raw["env"]} == raw["env"]  # the file's flat keys, read and written back
    assert settings.episode_config(env.objectives[0]) == env.episode
    assert RunSettings.from_dict(settings.to_dict()) == settings


def test_a_search_episode_set_holds_its_episode_settings_and_keeps_its_digest():
    episodes = EpisodeSet.build("light-field", "ei", 2, 1, steps=3, rollout_budget=30)
    assert episodes.episode == EpisodeConfig(steps=3, rollout_budget=30, objective="ei")
    flat = {
        "scenario": "light-field",
        "objectives": ("ei",),
        "windows": (0, 1),
        "seeds": (0,),
        "split": "train",
        "steps": 3,
        "rollout_budget": 30,
    }
    assert episodes.to_dict() == flat
    # the digest of the same episodes as records written before the episode settings were nested
    assert episodes.digest() == hashlib.sha256(json.dumps(flat, sort_keys=True).encode()).hexdigest()[:16]
    assert EpisodeSet.build("light-field", "ei", 2, 1).episode.steps == EPISODE_DEFAULTS.steps
