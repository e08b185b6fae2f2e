"""The one dict -> dataclass loader: unknown keys are a one-line UsageError everywhere, never dropped."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from rlpomcp.errors import UsageError
from rlpomcp.planner.pomcp import POMCPConfig
from rlpomcp.registry import load_dataclass, setting
from rlpomcp.rl.envs import EnvConfig


@dataclass(frozen=True)
class _Settings:
    name: str
    size: int = 3


def _upper(value: object, where: str) -> str:
    if not isinstance(value, str):
        raise UsageError(f"{where}={value!r} must be a word")
    return value.upper()


@dataclass(frozen=True)
class _Bounded:
    count: int = setting(1, minimum=1)
    timeout: float = setting(1.0, above=0)
    names: tuple[str, ...] = ()
    code: str = setting("A", parse=_upper)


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


def test_typed_loading_puts_each_value_in_its_fields_type():
    got = load_dataclass(_Bounded, {"count": 2.0, "names": ["a", "b"], "code": "x"}, "b", typed=True)
    assert got == _Bounded(count=2, names=("a", "b"), code="X")
    assert type(got.count) is int
    assert load_dataclass(_Bounded, {"names": "a"}, "b", typed=True).names == ("a",)  # YAML's `names: a`


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        ({"count": 0}, r"^b\.count=0 must be >= 1$"),
        ({"timeout": 0}, r"^b\.timeout=0 must be > 0$"),
        ({"count": 1.5}, r"^b\.count=1\.5 must be an integer$"),
        ({"count": True}, r"^b\.count=True must be a number$"),
        ({"names": {"a": 1}}, r"^b\.names=\{'a': 1\} must be a list$"),
        ({"code": 3}, r"^b\.code=3 must be a word$"),
    ],
)
def test_typed_loading_names_the_key_of_a_value_out_of_its_fields_bounds(raw: dict, message: str):
    with pytest.raises(UsageError, match=message):
        load_dataclass(_Bounded, raw, "b", typed=True)
