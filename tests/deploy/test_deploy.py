"""Deployment runs the one episode loop against a robot link, and speaks its JSON-lines protocol."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from rlpomcp.deploy.robot import Deployment, deploy
from rlpomcp.errors import UsageError
from rlpomcp.scenarios import make_world


class SimulatedRobot:
    """A robot link that measures a simulated field and remembers every request."""

    def __init__(self, field) -> None:
        self.field = field
        self.requests: list[np.ndarray] = []

    def measure(self, locations: np.ndarray) -> np.ndarray:
        self.requests.append(np.array(locations))
        return self.field(locations)


def _light_robot() -> SimulatedRobot:
    return SimulatedRobot(make_world("light-field", 0).field)


def test_deploy_runs_the_budget_inside_the_area_and_is_reproducible():
    spec = Deployment(area=(0.0, 0.0, 7.0, 7.0), spacing=0.5, measurements=8, objective="ei", seed=3)
    robot = _light_robot()
    trace = deploy(spec, robot, "naive-pomcp")
    assert trace.steps == 8
    assert trace.generator_calls > 0
    assert np.isfinite(trace.cumulative_reward)
    assert trace.rmse is None  # a real robot has no ground truth to score the map against
    asked = np.vstack(robot.requests)
    assert asked.shape[1] == 2
    assert np.all((asked >= 0.0) & (asked <= 7.0))
    # the seed samples come first, in one request, then one point measurement per move
    assert [len(r) for r in robot.requests] == [5] + [1] * 8
    again = deploy(spec, _light_robot(), "naive-pomcp")
    assert again.poses == trace.poses
    assert again.cumulative_reward == trace.cumulative_reward


def test_deploy_rejects_a_start_outside_the_area():
    spec = Deployment(area=(0.0, 0.0, 2.0, 2.0), spacing=0.5, start=(5.0, 5.0))
    with pytest.raises(UsageError, match="not inside the area"):
        deploy(spec, _light_robot(), "random")


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"area": (1.0, 0.0, 0.0, 1.0), "spacing": 0.5}, "x1 > x0"),
        ({"area": (0.0, 0.0, 1.0, 1.0), "spacing": -1.0}, "positive"),
        ({"area": (0.0, 0.0, 1.0, 1.0), "spacing": 0.5, "sensor": "sonar"}, "unknown sensor"),
    ],
)
def test_deployment_spec_errors_name_the_problem(kwargs, message):
    with pytest.raises(UsageError, match=message):
        Deployment(**kwargs)


def _start_cli(*extra: str) -> subprocess.Popen:
    cmd = [
        sys.executable,
        "-m",
        "rlpomcp.cli",
        "deploy",
        "--area",
        "0,0,3,3",
        "--spacing",
        "1",
        "--measurements",
        "4",
        "--method",
        "greedy",
        "--value-range",
        "0,40",
        *extra,
    ]
    return subprocess.Popen(
        cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def test_deploy_cli_speaks_json_lines_and_ends_with_a_summary():
    proc = _start_cli("--objective", "entropy")
    done = None
    requests = 0
    for line in proc.stdout:
        msg = json.loads(line)
        if msg["type"] == "done":
            done = msg
            break
        assert msg["type"] == "measure"
        requests += 1
        values = [10.0 * x + y for x, y in msg["locations"]]
        proc.stdin.write(json.dumps({"values": values}) + "\n")
        proc.stdin.flush()
    proc.stdin.close()
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    assert done is not None and done["steps"] == 4
    assert requests == 1 + 4
    assert all(0 <= c <= 3 for pos in done["positions"] for c in pos)


def test_deploy_cli_bad_robot_reply_sends_abort_then_one_line_and_exit_2():
    proc = _start_cli()
    first = json.loads(proc.stdout.readline())
    reply = json.dumps({"values": [float("nan")] * len(first["locations"])})
    out, err = proc.communicate(reply + "\n", timeout=60)
    assert proc.returncode == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "not finite" in lines[0]
    last = json.loads(out.strip().splitlines()[-1])
    assert last["type"] == "abort" and "not finite" in last["reason"]
