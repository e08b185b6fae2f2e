"""The one dict -> dataclass loader: unknown keys are a one-line UsageError everywhere, never dropped."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from rlpomcp.errors import UsageError
from rlpomcp.planner.pomcp import POMCPConfig
from rlpomcp.registry import load_dataclass
from rlpomcp.rl.envs import EnvConfig


@dataclass(frozen=True)
class _Settings:
    name: str
    size: int = 3


def test_known_keys_build_the_record_and_none_means_every_default():
    assert load_dataclass(_Settings, {"name": "a", "size": 5}, "s") == _Settings("a", 5)
    assert load_dataclass(POMCPConfig, None, "planner") == POMCPConfig()


def test_an_unknown_key_names_where_it_was_and_the_known_keys():
    with pytest.raises(UsageError, match=r"unknown key s\.colour; known keys of s: name, size"):
        load_dataclass(_Settings, {"name": "a", "colour": "red"}, "s")


def test_ignored_keys_are_skipped_only_when_the_record_lacks_them():
    assert load_dataclass(_Settings, {"name": "a", "extra": 1}, "s", ignore={"extra"}) == _Settings("a")
    assert load_dataclass(_Settings, {"name": "a", "size": 9}, "s", ignore={"size"}).size == 9


def test_a_missing_key_or_a_non_mapping_is_a_usage_error():
    with pytest.raises(UsageError, match="s: "):
        load_dataclass(_Settings, {}, "s")
    with pytest.raises(UsageError, match="expected a mapping, got list"):
        load_dataclass(_Settings, [1, 2], "s")  # type: ignore[arg-type]


def test_the_environment_and_the_planner_settings_go_through_it():
    with pytest.raises(UsageError, match=r"unknown key env\.stepz"):
        EnvConfig.from_dict({"stepz": 3})
    cfg = EnvConfig.from_dict({"steps": 7, "zscore": "paper"})
    episode = cfg.episode_config("ei")
    assert (episode.steps, episode.zscore, episode.objective, episode.rollout_budget) == (
        7,
        "paper",
        "ei",
        5000,
    )
