"""Deploy as a property over scripted robot episodes, end to end through the command line (in-process):
random areas in frames up to UTM scale, spacings, depths, value ranges, methods, and robots that fail at a
random request in a random way (a bad or absurd reading, a wrong count, garbage, end of stream, a failed
port, silence past ``--reply-timeout``).

For every episode: every requested location lies inside the area given on the command line; stdout is
measure requests and exactly one final line, ``done`` (exit 0) when the robot never failed, else ``abort``
(exit 2 for a bad or missing reply, 1 for a failed port) right after the failing request, with one
``rlpomcp: error:`` line on stderr; nothing else.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scripted_robot import ScriptedRobot

from rlpomcp.cli import main

#: Episodes each variant ran (checked by the last test of the file).
EPISODES: dict[str, int] = {"fast": 0, "slow": 0, "fixed": 0}

#: How a robot fails at its failing request: the reply line (or the raised error / silence).
FAILURES = (
    "above_range",
    "below_range",
    "absurd",
    "string",
    "bool",
    "null",
    "nested",
    "nan",
    "infinity",
    "too_few",
    "too_many",
    "garbage",
    "not_an_object",
    "eof",
    "port_error",
    "silent",
)
#: ``--reply-timeout`` of the episodes with a silent robot: long enough for every good reply on a loaded
#: machine (0.05 s was not, at a load average of 16 on 2 cores), since it applies to every reply.
REPLY_TIMEOUT_S = 1.0
#: Exit code of each failure: 1 for a port that fails (an internal error), 2 for the robot's bad reply.
EXIT = {name: 1 if name == "port_error" else 2 for name in FAILURES}


def _decimal(value: float, decimals: int) -> str:
    return f"{value:.{decimals}f}"


@st.composite
def episodes(draw) -> dict:
    decimals = draw(st.integers(0, 6))
    spacing = float(_decimal(draw(st.floats(0.05, 5.0)), max(decimals, 2))) or 0.5
    x0 = float(_decimal(draw(st.floats(-1e7, 1e7, allow_nan=False)), decimals))
    y0 = float(_decimal(draw(st.floats(-1e7, 1e7, allow_nan=False)), decimals))
    nx, ny = draw(st.integers(1, 4)), draw(st.integers(1, 4))
    x1 = float(_decimal(x0 + (nx + draw(st.floats(0, 0.99))) * spacing, decimals))
    y1 = float(_decimal(y0 + (ny + draw(st.floats(0, 0.99))) * spacing, decimals))
    if x1 - x0 < spacing or y1 - y0 < spacing:
        x1, y1 = x0 + 2 * spacing, y0 + 2 * spacing
    area = [repr(x0), repr(y0), repr(x1), repr(y1)]
    depth = None
    if draw(st.integers(0, 3)) == 0:
        z0 = float(_decimal(draw(st.floats(0, 200)), decimals))
        depth = [repr(z0), repr(z0 + float(draw(st.integers(1, 40)))), str(draw(st.integers(2, 3)))]
    value_range = None
    if draw(st.booleans()):
        lo = draw(st.floats(-1e4, 1e4, allow_nan=False))
        value_range = (lo, lo + draw(st.floats(0.01, 1e4)))
    failure = None
    if draw(st.integers(0, 3)) > 0:
        kind = draw(st.sampled_from(FAILURES))
        if kind == "silent" and draw(st.integers(0, 3)) > 0:
            kind = "eof"  # a silent robot costs REPLY_TIMEOUT_S of waiting: draw it less often
        failure = (draw(st.integers(1, 7)), kind)
    return {
        "area": area,
        "spacing": repr(spacing),
        "depth": depth,
        "value_range": value_range,
        "measurements": draw(st.integers(1, 5)),
        "method": draw(st.sampled_from(["random", "greedy", "lawnmower"])),
        "sensor": draw(st.sampled_from(["point", "along-path"])),
        "objective": draw(st.sampled_from(["entropy", "ei", "pi"])),
        "seed": draw(st.integers(0, 2**16)),
        "failure": failure,
    }


def _reply_line(kind: str, n: int, good: list[float], value_range: tuple[float, float] | None) -> str:
    lo, hi = value_range if value_range is not None else (-1e9, 1e9)
    values: list = list(good)
    if kind == "above_range":
        values[-1] = hi + max(1.0, abs(hi))
    elif kind == "below_range":
        values[0] = lo - max(1.0, abs(lo))
    elif kind == "absurd":
        values[0] = -1e300 if n % 2 else 1e300
    elif kind == "string":
        values[0] = str(values[0])
    elif kind == "bool":
        values[0] = True
    elif kind == "null":
        values[0] = None
    elif kind == "nested":
        values = [values]
    elif kind == "nan":
        values[0] = float("nan")
    elif kind == "infinity":
        values[-1] = float("-inf")
    elif kind == "too_few":
        values = values[:-1]
    elif kind == "too_many":
        values = [*values, values[0]]
    elif kind == "garbage":
        return "ok, measured\n"
    elif kind == "not_an_object":
        return json.dumps(values) + "\n"
    return json.dumps({"values": values}) + "\n"


class _Robot:
    """The scripted robot of one episode: smooth readings inside the value range until its failure."""

    def __init__(self, case: dict) -> None:
        self.case = case
        self.silence = threading.Event()

    def reply(self, k: int, locations: list) -> str:
        rel = np.asarray(locations, dtype=np.float64)[:, :2] - np.asarray(
            [float(v) for v in self.case["area"][:2]]
        )
        unit = 0.5 + 0.4 * np.sin(rel.sum(axis=1))
        lo, hi = self.case["value_range"] or (0.0, 1.0)
        good = (lo + unit * (hi - lo)).tolist()
        failure = self.case["failure"]
        if failure is None or failure[0] != k:
            return json.dumps({"values": good}) + "\n"
        kind = failure[1]
        if kind == "eof":
            return ""
        if kind == "port_error":
            raise OSError(5, "Input/output error on the serial port")
        if kind == "silent":
            self.silence.wait(30)
            return json.dumps({"values": good}) + "\n"
        return _reply_line(kind, k, good, self.case["value_range"])


def _argv(case: dict) -> list[str]:
    argv = ["deploy", "--area", ",".join(case["area"]), "--spacing", case["spacing"]]
    argv += ["--measurements", str(case["measurements"]), "--method", case["method"]]
    argv += ["--sensor", case["sensor"], "--objective", case["objective"], "--seed", str(case["seed"])]
    if case["depth"] is not None:
        argv += ["--depth", ",".join(case["depth"])]
    if case["value_range"] is not None:
        argv += ["--value-range", f"{case['value_range'][0]!r},{case['value_range'][1]!r}"]
    if case["failure"] is not None and case["failure"][1] == "silent":
        argv += ["--reply-timeout", str(REPLY_TIMEOUT_S)]
    return argv


def _run_episode(case: dict, variant: str) -> None:
    robot = _Robot(case)
    link = ScriptedRobot(robot.reply)
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        saved = sys.stdin, sys.stdout
        sys.stdin, sys.stdout = link, link
        try:
            rc = main(_argv(case))
        finally:
            sys.stdin, sys.stdout = saved
            robot.silence.set()
    EPISODES[variant] += 1
    lines, measures = link.lines, link.measures()
    x0, y0, x1, y1 = (float(v) for v in case["area"])
    low, high = [x0, y0], [x1, y1]
    if case["depth"] is not None:
        low.append(float(case["depth"][0]))
        high.append(float(case["depth"][1]))
    for request in measures:
        for loc in request["locations"]:
            assert len(loc) == len(low)
            assert all(lo <= v <= hi for v, lo, hi in zip(loc, low, high, strict=True)), (case, loc)
    assert [m["type"] for m in lines[:-1]] == ["measure"] * (len(lines) - 1), case
    errors = stderr.getvalue().strip().splitlines()
    failure = case["failure"]
    if failure is None or failure[0] > len(measures):
        assert rc == 0 and lines[-1]["type"] == "done" and errors == [], (case, errors)
        assert lines[-1]["steps"] == case["measurements"]
        return
    assert lines[-1]["type"] == "abort" and lines[-1]["reason"], case
    assert len(measures) == failure[0], case  # nothing is asked after the failing request
    assert rc == EXIT[failure[1]], (case, rc, errors)
    assert len(errors) == 1 and errors[0].startswith("rlpomcp: error: "), (case, errors)


_HEALTH = [HealthCheck.too_slow, HealthCheck.filter_too_much]


@settings(max_examples=300, deadline=None, suppress_health_check=_HEALTH)
@given(case=episodes())
def test_scripted_robot_episodes_stay_inside_and_every_failure_ends_with_abort(case):
    _run_episode(case, "fast")


@pytest.mark.slow
@pytest.mark.timeout(3600)  # about 8 min on a quiet 2-core machine, past the suite's 600 s when it is loaded
@settings(max_examples=3000, deadline=None, suppress_health_check=_HEALTH)
@given(case=episodes())
def test_thousands_of_scripted_robot_episodes_stay_inside_and_every_failure_ends_with_abort(case):
    _run_episode(case, "slow")


@pytest.mark.parametrize("kind", FAILURES)
@pytest.mark.parametrize("value_range", [None, (-3.5, 40.0)])
def test_each_way_of_failing_ends_with_abort_in_a_utm_scale_frame(kind, value_range):
    case = {
        "area": ["512300.25", "4612100.5", "512303.75", "4612104.0"],
        "spacing": "0.5",
        "depth": None,
        "value_range": value_range,
        "measurements": 4,
        "method": "greedy",
        "sensor": "point",
        "objective": "ei",
        "seed": 3,
        "failure": (2, kind),
    }
    _run_episode(case, "fixed")


def test_the_property_ran_its_episodes():
    if not any(EPISODES.values()):
        pytest.skip("run together with the property tests above")
    assert EPISODES["fast"] in (0, 300) and EPISODES["slow"] in (0, 3000)
