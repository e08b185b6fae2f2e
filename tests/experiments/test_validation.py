"""The validation curve: its settings are checked, it picks the checkpoint with the best point, and its
episodes lie on the training side outside the training pool."""

from __future__ import annotations

import pytest

from rlpomcp.errors import UsageError
from rlpomcp.experiments.config import parse_experiment
from rlpomcp.experiments.validation import (
    ValidationConfig,
    ValidationPoint,
    best_checkpoint,
    validation_curve,
    validation_env_config,
    validation_keys,
)


def test_validation_settings_are_checked():
    with pytest.raises(UsageError, match="validation.every"):
        ValidationConfig(every=-1)
    with pytest.raises(UsageError, match="windows >= 2"):
        ValidationConfig(every=5, windows=1)
    exp = {
        "name": "x",
        "validation": {"every": 4},
        "run": {"checkpoint_every": 6},
        "scale": {"minibatch_size": 50},
    }
    with pytest.raises(UsageError, match="checkpoint_every=6 must be a multiple of validation.every=4"):
        parse_experiment(exp)
    assert parse_experiment(exp | {"run": {"checkpoint_every": 8}}).validation.every == 4


def test_the_checkpoint_with_the_best_validation_point_is_chosen_the_later_one_on_a_tie():
    pairs = [
        ("c1", {"validation": {"paired_change": -3.0}}),
        ("c2", {"validation/paired_change": 4.0}),
        ("c3", {"training_iteration": 3}),
        ("c4", {"validation": {"paired_change": 4.0}}),
    ]
    assert best_checkpoint(pairs)[0] == "c4"
    assert best_checkpoint([("c", {})]) is None


def test_the_curve_reads_every_result_row_that_has_a_point():
    point = ValidationPoint(1.5, -2.0, 5.0, 24, 8)
    rows = [
        {"training_iteration": 1, "num_env_steps_sampled_lifetime": 800},
        {"training_iteration": 2, "num_env_steps_sampled_lifetime": 1600, "validation": point.metrics()},
    ]
    assert validation_curve(rows) == [(2, 1600, point)]


def test_validation_episodes_are_training_side_windows_outside_the_training_pool():
    env_config = {"scenario": "ocean-ctd", "world_pool": 6, "world_sampling": "balanced"}
    env = validation_env_config(env_config, ValidationConfig(every=1, windows=4, seeds=2))
    keys = validation_keys(env, ValidationConfig(every=1, windows=4, seeds=2))
    assert env.split == "train" and env.reward.control == "naive-pomcp"
    assert not {k.world for k in keys} & set(env.windows())
    assert len(keys) == 4 * 3 * 2 and len({k.world for k in keys}) == 4
