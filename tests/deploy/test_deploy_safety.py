"""Deploy safety as a property: every location requested of the robot lies inside the area, exactly.

Areas are drawn as the CLI reads them (decimal strings parsed with ``float``), anywhere up to 1e7 m from
the origin, with any number of decimals, spacing, sensor and depth; the simulated robot receives each
request through a JSON round trip, as over the wire, and checks it against the area's floats.
"""

from __future__ import annotations

import io
import json
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rlpomcp.cli import main
from rlpomcp.deploy.robot import DECIMALS, Deployment, deploy, safe_locations

#: Episodes the property tests ran (asserted at the end, reported in the issue note).
EPISODES: list[str] = []


class CheckingRobot:
    """A simulated robot that measures a smooth field and records every request outside its area."""

    def __init__(self, low: list[float], high: list[float]) -> None:
        self.low, self.high = low, high
        self.requests = 0
        self.outside: list[list[float]] = []

    def measure(self, locations: np.ndarray) -> np.ndarray:
        wire = json.loads(json.dumps({"locations": np.asarray(locations).tolist()}))["locations"]
        for loc in wire:
            self.requests += 1
            if not all(lo <= v <= hi for v, lo, hi in zip(loc, self.low, self.high, strict=True)):
                self.outside.append(loc)
        rel = np.asarray(wire, dtype=np.float64) - np.asarray(self.low)
        return 0.5 + 0.4 * np.sin(rel.sum(axis=1))


def _decimal(value: float, decimals: int) -> float:
    """The float a user gets by typing ``value`` with ``decimals`` decimals."""
    return float(f"{value:.{decimals}f}")


@st.composite
def deployments(draw, methods: list[str]) -> tuple[Deployment, str]:
    decimals = draw(st.integers(0, 9))
    offset_x = draw(st.floats(-1e7, 1e7, allow_nan=False))
    offset_y = draw(st.floats(-1e7, 1e7, allow_nan=False))
    spacing = _decimal(draw(st.floats(0.05, 5.0)), draw(st.integers(1, 7)))
    if spacing <= 0:
        spacing = 0.5
    nx, ny = draw(st.integers(1, 5)), draw(st.integers(1, 5))
    slack_x, slack_y = draw(st.floats(0, 0.999)), draw(st.floats(0, 0.999))
    x0, y0 = _decimal(offset_x, decimals), _decimal(offset_y, decimals)
    x1 = _decimal(x0 + (nx + slack_x) * spacing, decimals)
    y1 = _decimal(y0 + (ny + slack_y) * spacing, decimals)
    if x1 - x0 < spacing or y1 - y0 < spacing:
        x1, y1 = x0 + 2 * spacing, y0 + 2 * spacing
    depth = None
    if draw(st.booleans()) and draw(st.booleans()):
        z0 = _decimal(draw(st.floats(0, 100)), decimals)
        depth = (z0, _decimal(z0 + draw(st.floats(0.5, 20)), decimals) or z0 + 1.0, draw(st.integers(2, 3)))
        if not depth[1] > depth[0]:
            depth = (z0, z0 + 1.0, depth[2])
    spec = Deployment(
        area=(x0, y0, x1, y1),
        spacing=spacing,
        measurements=draw(st.integers(1, 4)),
        objective=draw(st.sampled_from(["entropy", "ei", "pi"])),
        sensor=draw(st.sampled_from(["point", "along-path"])),
        depth=depth,
        seed=draw(st.integers(0, 2**16)),
    )
    return spec, draw(st.sampled_from(methods))


def _check(spec: Deployment, method: str) -> None:
    low, high = (b.tolist() for b in spec.bounds())
    robot = CheckingRobot(low, high)
    trace = deploy(spec, robot, method)
    EPISODES.append(method)
    assert trace.steps == spec.measurements
    assert robot.requests > 0
    assert robot.outside == [], f"{method} on {spec} asked for {robot.outside[:3]}"


_HEALTH = [HealthCheck.too_slow, HealthCheck.filter_too_much]


@settings(max_examples=1500, deadline=None, suppress_health_check=_HEALTH)
@given(case=deployments(["random", "greedy", "lawnmower"]))
def test_cheap_methods_never_leave_the_area(case):
    _check(*case)


@settings(max_examples=150, deadline=None, suppress_health_check=_HEALTH)
@given(case=deployments(["naive-pomcp", "tuned-pomcp"]))
def test_planners_never_leave_the_area(case):
    _check(*case)


def test_the_property_ran_thousands_of_episodes():
    if not EPISODES:
        pytest.skip("run together with the two property tests above")
    assert len(EPISODES) >= 1650
    assert {"naive-pomcp", "greedy"} <= set(EPISODES)


def test_rounding_never_pushes_a_location_out_of_the_area():
    spec = Deployment(area=(0.0000004, 0.0, 1.0000004, 1.0), spacing=0.5, measurements=6, seed=1)
    robot = CheckingRobot(*(b.tolist() for b in spec.bounds()))
    deploy(spec, robot, "greedy")
    assert robot.outside == [] and robot.requests == 5 + 6
    low, high = spec.bounds()
    assert safe_locations(np.array([[4e-7, 1.0]]), low, high).tolist() == [[4e-7, 1.0]]
    assert np.round(4e-7, DECIMALS) < 4e-7  # what used to be sent


class ScriptedSerialPort(io.TextIOBase):
    """A robot on a serial line: answers ``good`` measure requests, then the port fails (an OSError)."""

    def __init__(self, good: int) -> None:
        self.good = good
        self.lines: list[dict] = []

    def write(self, text: str) -> int:
        self.lines += [json.loads(line) for line in text.splitlines() if line.strip()]
        return len(text)

    def readline(self) -> str:
        if self.good <= 0:
            raise OSError(5, "Input/output error on the serial port")
        self.good -= 1
        return json.dumps({"values": [0.5] * len(self.lines[-1]["locations"])}) + "\n"


def test_an_internal_error_mid_mission_sends_abort_then_one_error_line(monkeypatch, capsys):
    port = ScriptedSerialPort(good=3)
    monkeypatch.setattr(sys, "stdin", port)
    monkeypatch.setattr(sys, "stdout", port)
    rc = main(["deploy", "--area", "0,0,3,3", "--spacing", "1", "--measurements", "5", "--method", "greedy"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert len(err) == 1 and err[0].startswith("rlpomcp: error: internal error after 4 request")
    assert [m["type"] for m in port.lines] == ["measure"] * 4 + ["abort"]
    assert "Input/output error" in port.lines[-1]["reason"]
