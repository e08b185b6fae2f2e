"""``rlpomcp sim-robot`` answers a deploy command's requests from a scenario field, and the README's deploy
line runs the shipped policy with no ``--checkpoint``."""

from __future__ import annotations

import json
import subprocess
import sys

DEPLOY = [sys.executable, "-m", "rlpomcp", "deploy", "--area", "0,0,7,7", "--spacing", "0.5"]


def _sim(*deploy_args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "rlpomcp", "sim-robot", "--", *DEPLOY, *deploy_args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def test_readme_deploy_line_runs_the_shipped_policy_against_the_simulated_robot():
    proc = _sim("--measurements", "6", "--objective", "ei", "--method", "gnn-rl-pomcp")
    assert proc.returncode == 0, proc.stderr
    done = json.loads(proc.stdout.splitlines()[-1])
    assert done["type"] == "done" and done["method"] == "gnn-rl-pomcp" and done["steps"] == 6
    assert all(0 <= c <= 7 for pos in done["positions"] for c in pos)
    assert "sim-robot: request 1:" in proc.stderr


def test_sim_robot_passes_on_the_deploy_commands_usage_error():
    proc = _sim("--measurements", "0")
    assert proc.returncode == 2
    assert "rlpomcp: error:" in proc.stderr


def test_sim_robot_without_a_command_is_a_usage_error():
    proc = subprocess.run(
        [sys.executable, "-m", "rlpomcp", "sim-robot"], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2 and "after --" in proc.stderr


def test_a_bare_rlpomcp_child_is_this_interpreters_rlpomcp():
    from rlpomcp.deploy.simrobot import child_command

    assert child_command(["rlpomcp", "deploy", "--area", "0,0,7,7"]) == [
        sys.executable,
        "-m",
        "rlpomcp",
        "deploy",
        "--area",
        "0,0,7,7",
    ]


def test_a_child_command_that_cannot_be_found_is_one_line_naming_it(tmp_path):
    cmd = [sys.executable, "-m", "rlpomcp", "sim-robot", "--", "no-such-deploy-tool", "deploy"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "'no-such-deploy-tool' not found on PATH" in lines[0], proc.stderr
    missing = [sys.executable, "-m", "rlpomcp", "sim-robot", "--", str(tmp_path / "nowhere" / "rlpomcp")]
    proc = subprocess.run(missing, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "is not an executable file" in proc.stderr
