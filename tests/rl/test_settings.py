"""A checkpoint's run settings are read through the same typed, validating loaders as an experiment file:
a tampered ``rlpomcp_settings.json`` is one line naming the file and the key, exit 2, never a run."""

from __future__ import annotations

import json
import shutil

import pytest

from rlpomcp.cli import main
from rlpomcp.errors import UsageError
from rlpomcp.rl.policies import MODULE_DIRNAME, SHIPPED_DIR
from rlpomcp.rl.settings import SETTINGS_FILE, RunSettings, read_settings

SHIPPED = SHIPPED_DIR / "gnn-rl-pomcp" / MODULE_DIRNAME


def _shipped_raw() -> dict:
    return json.loads((SHIPPED / SETTINGS_FILE).read_text())


def test_the_shipped_settings_pass_the_validation():
    assert read_settings(SHIPPED).method == "gnn-rl-pomcp"


def _set(raw: dict, path: str, value) -> dict:
    *parents, last = path.split(".")
    node = raw
    for key in parents:
        node = node[key]
    node[last] = value
    return raw


@pytest.mark.parametrize(
    "path, value, message",
    [
        ("env.scenario", "mars", "env.scenario: unknown scenario 'mars'"),
        ("env.scenario", "bay-camera:moon", "no variant 'moon'"),
        ("env.split", "validation", "env.split='validation'"),
        ("env.max_points", 0, "max_points=0 must be >= 1"),
        ("env.max_points", 12.5, "env.max_points=12.5 must be an integer"),
        ("env.objectives", ["entropy", 3], "list of strings"),
        ("env.encoder", "metadata", "uses 'graph'"),
        ("env.method", "gnn-rl", "contradicts method"),
        ("episode.steps", -7, "an episode needs at least 1 step"),
        ("episode.steps", "50", "episode.steps='50' must be a number"),
        ("episode.steps", True, "must be a number"),
        ("episode.rollout_budget", 4000, "contradicts env.rollout_budget"),
        ("episode.seed_samples", float("inf"), "must be a finite number"),
        ("episode.zscore", "wrong", "z-score convention"),
        ("planner.exploration", float("nan"), "planner.exploration=nan must be a finite number"),
        ("planner.belief", "psychic", "planning belief"),
        ("planner.early_stop", 1, "must be true or false"),
        ("planner.nope", 1, "unknown key planner.nope"),
        ("method", "naive-pomcp", "has no trained model"),
        ("method", "mars-rl", "unknown method"),
        ("experiment.seed", "0", "experiment.seed='0' must be an integer"),
        ("format", 99, "newer than this rlpomcp"),
        ("format", "1", "format='1' must be a positive integer"),
        ("env", [], "must be a mapping"),
    ],
)
def test_a_tampered_setting_is_one_usage_error_naming_the_key(path, value, message):
    raw = _set(_shipped_raw(), path, value)
    with pytest.raises(UsageError, match=r"settings\.json[:.]") as caught:
        RunSettings.from_dict(raw, f"x/{SETTINGS_FILE}")
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("path, value", [("env.scenario", "mars"), ("episode.steps", -7)])
def test_simulate_with_tampered_settings_exits_2_with_one_line(tmp_path, capsys, path, value):
    checkpoint = tmp_path / "policy"
    shutil.copytree(SHIPPED, checkpoint)
    raw = _set(_shipped_raw(), path, value)
    (checkpoint / SETTINGS_FILE).write_text(json.dumps(raw))
    rc = main(["simulate", "--scenario", "light-field", "--checkpoint", str(checkpoint), "--steps", "2"])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"rlpomcp: error: {checkpoint / SETTINGS_FILE}: ")
    assert path in lines[0] or "steps=-7" in lines[0]
