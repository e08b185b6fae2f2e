"""Experiment YAML: every shipped config parses; a bad one fails before Ray starts, naming the key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rlpomcp.errors import UsageError
from rlpomcp.experiments.config import CONFIG_DIR, load_experiment, parse_experiment


@pytest.mark.parametrize("name", ["quickstart", "smoke", "paper", "ablations"])
def test_shipped_configs_parse(name):
    exp = load_experiment(name)
    assert exp.name == name and exp.methods


def test_paper_scale():
    exp = load_experiment("paper")
    assert (
        exp.scale.num_env_runners == 32 and exp.scale.train_batch_size == 1600 and exp.run.iterations == 250
    )
    assert exp.scale.rollout_fragment_length * exp.scale.num_env_runners == exp.scale.train_batch_size


def test_ablations_grid_covers_the_six_trainable_methods():
    exp = load_experiment("ablations")
    assert len(exp.methods) == 6 and len(exp.seeds) >= 2


@pytest.mark.parametrize(
    "raw,key",
    [
        ({"methods": ["gnn-rl-pomcpp"]}, "methods"),
        ({"methods": ["naive-pomcp"]}, "methods"),
        ({"scale": {"num_env_runners": -1}}, "scale.num_env_runners"),
        ({"scale": {"num_envs": 2}}, "scale.num_envs"),
        ({"run": {"iterations": 0}}, "run.iterations"),
        ({"run": {"iterations": 1.5}}, "run.iterations"),
        ({"run": {"iterations": float("inf")}}, "run.iterations=inf must be a finite number"),
        ({"run": {"checkpoint_every": float("nan")}}, "run.checkpoint_every=nan must be a finite number"),
        ({"run": {"time_budget_s": float("nan")}}, "run.time_budget_s=nan must be a finite number"),
        ({"scale": {"num_cpus_per_env_runner": float("inf")}}, "scale.num_cpus_per_env_runner=inf"),
        ({"run": {"sample_timeout_s": 0}}, "run.sample_timeout_s=0 must be > 0"),
        ({"run": {"sample_timeout_s": "60"}}, "run.sample_timeout_s='60' must be a number"),
        ({"evaluation": {"objectives": ["variance"]}}, "evaluation.objectives"),
        ({"env": {"encoder": "graph"}}, "env.encoder"),
        ({"env": {"world_pol": 3}}, "world_pol"),
        ({"seeds": ["a"]}, "seeds"),
        ({"lr": 0.1}, "lr"),
        ({"scale": {"minibatch_size": 500, "train_batch_size": 100}}, "scale.minibatch_size"),
        (
            {"scale": {"num_env_runners": 3, "rollout_fragment_length": 50, "train_batch_size": 200}},
            "scale.train_batch_size",
        ),
    ],
)
def test_bad_values_name_the_key(raw, key):
    with pytest.raises(UsageError, match=key.replace(".", r"\.")):
        parse_experiment(raw, "bad")


def test_bad_yaml_fails_before_ray_starts(tmp_path: Path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nmethods: [gnn-rl-pomcp]\nscale:\n  num_env_runners: -2\n")
    proc = subprocess.run(
        [sys.executable, "-m", "rlpomcp.cli", "experiment", str(bad)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "scale.num_env_runners=-2" in proc.stderr
    assert "Ray" not in proc.stderr and not (tmp_path / "runs").exists()
    assert "ray" not in proc.stdout.lower()


def test_unknown_experiment_lists_the_known_ones():
    with pytest.raises(UsageError, match="quickstart"):
        load_experiment("no-such-experiment")
    assert (CONFIG_DIR / "quickstart.yaml").exists()


def test_an_infinite_iteration_count_in_yaml_is_one_line_exit_2(tmp_path: Path):
    bad = tmp_path / "inf.yaml"
    bad.write_text("name: inf\nmethods: [gnn-rl-pomcp]\nrun:\n  iterations: .inf\n")
    proc = subprocess.run(
        [sys.executable, "-m", "rlpomcp.cli", "experiment", str(bad), "--check"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == ["rlpomcp: error: run.iterations=inf must be a finite number"]


def test_integral_floats_become_integers_and_the_sample_timeout_reaches_rllib():
    from rlpomcp.experiments.train import ppo_config

    scale = {"minibatch_size": 100}
    exp = parse_experiment({"run": {"iterations": 3.0, "sample_timeout_s": 7.5}, "scale": scale}, "ok")
    assert exp.run.iterations == 3 and isinstance(exp.run.iterations, int)
    assert ppo_config(exp, exp.methods[0]).sample_timeout_s == 7.5
