"""`rlpomcp scenarios` and `rlpomcp simulate` through the real entry point, with tiny budgets."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rlpomcp.cli import main


def test_scenarios_lists_the_four_families(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for family in ("ocean-ctd", "lake-chlorophyll", "bay-camera", "light-field"):
        assert family in out
    assert main(["scenarios", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["name"] for r in rows} == {"ocean-ctd", "lake-chlorophyll", "bay-camera", "light-field"}
    assert next(r for r in rows if r["name"] == "bay-camera")["variants"] == ["srtm", "topobathy"]


def test_an_unknown_scenario_exits_2_with_one_line_naming_the_known_ones(capsys):
    assert main(["simulate", "--scenario", "nowhere", "--method", "random", "--steps", "2"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    for family in ("ocean-ctd", "lake-chlorophyll", "bay-camera", "light-field"):
        assert family in err


@pytest.mark.parametrize(
    ("flag", "value", "names"),
    [
        ("--method", "teleport", "lawnmower"),
        ("--objective", "fun", "entropy"),
        ("--zscore", "odd", "textbook"),
        ("--split", "dev", "train"),
        ("--scenario", "bay-camera:mars", "topobathy"),
    ],
)
def test_unknown_names_exit_2_with_the_choices(capsys, flag, value, names):
    argv = ["simulate", "--scenario", "light-field", "--method", "random", "--steps", "2", flag, value]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and names in err


@pytest.mark.parametrize("steps", ["0", "-3"])
def test_a_non_positive_budget_exits_2(capsys, steps):
    assert main(["simulate", "--scenario", "light-field", "--method", "random", "--steps", steps]) == 2
    assert "steps" in capsys.readouterr().err


def test_a_missing_checkpoint_exits_2(capsys, tmp_path):
    argv = ["simulate", "--scenario", "light-field", "--method", "random", "--checkpoint"]
    assert main([*argv, str(tmp_path / "no")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_json_output_is_identical_twice_in_a_row(capsys):
    argv = [
        "simulate",
        "--scenario",
        "light-field",
        "--method",
        "greedy",
        "--objective",
        "ei",
        "--steps",
        "6",
        "--seed",
        "3",
        "--json",
    ]
    assert main(argv) == 0
    first = capsys.readouterr().out
    assert main(argv) == 0
    assert capsys.readouterr().out == first
    result = json.loads(first)
    assert result["steps"] == 6 and result["seed"] == 3 and len(result["poses"]) == 6
    assert np.isfinite(result["cumulative_reward"]) and np.isfinite(result["rmse"])


def test_plain_output_is_one_line_with_the_reward(capsys):
    assert main(["simulate", "--scenario", "light-field", "--method", "lawnmower", "--steps", "3"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and "cumulative_reward=" in out[0] and "light-field" in out[0]


def test_plot_writes_a_png(tmp_path, capsys):
    path = tmp_path / "sub" / "episode.png"
    argv = ["simulate", "--scenario", "light-field", "--method", "random", "--steps", "5"]
    assert main([*argv, "--plot", str(path)]) == 0
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ("rollouts=500", "must lie in [10, 300]"),
        ("gamma=1.5", "must lie in [0.1, 0.99]"),
        ("ttest_p=0", "must lie in [0.001, 0.4]"),
        ("max_depth=2", "must lie in [3, 15]"),
        ("depth=5", "name one of rollouts, gamma, ttest_p, max_depth"),
        ("gamma=high", "is not a number"),
    ],
)
def test_planner_parameters_out_of_range_exit_2_with_one_line(capsys, params, message):
    argv = [
        "simulate",
        "--scenario",
        "light-field",
        "--method",
        "naive-pomcp",
        "--steps",
        "2",
        "--params",
        params,
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_planner_parameters_given_on_the_command_line_are_used(capsys):
    argv = [
        "simulate",
        "--scenario",
        "light-field",
        "--method",
        "naive-pomcp",
        "--steps",
        "3",
        "--json",
        "--params",
        "rollouts=20,gamma=0.5",
    ]
    assert main(argv) == 0
    trace = json.loads(capsys.readouterr().out)
    assert trace["params"] and all(p["rollouts"] == 20 and p["gamma"] == 0.5 for p in trace["params"])
    assert all(p["max_depth"] == 10 for p in trace["params"])  # naive-pomcp's default where unnamed
