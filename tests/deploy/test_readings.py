"""Readings a robot could have sent: a reply value must be a JSON number, finite, and inside --value-range
(or the physical bound without one); a reply that never comes aborts with --reply-timeout. Each bad reply
ends the mission with the abort line on stdout, exit 2 and one error line."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import time

import pytest
from scripted_robot import ScriptedRobot

from rlpomcp.cli import main
from rlpomcp.deploy import PHYSICAL_BOUND
from rlpomcp.deploy.robot import reply_values
from rlpomcp.errors import DataError

AREA = ["deploy", "--area", "0,0,3,3", "--spacing", "1", "--measurements", "3", "--method", "greedy"]


def _good(k: int, locations: list) -> str:
    return json.dumps({"values": [0.5] * len(locations)}) + "\n"


def _run(monkeypatch, capsys, reply, *extra: str) -> tuple[int, list[dict], list[str]]:
    robot = ScriptedRobot(reply)
    monkeypatch.setattr(sys, "stdin", robot)
    monkeypatch.setattr(sys, "stdout", robot)
    rc = main([*AREA, *extra])
    return rc, robot.lines, capsys.readouterr().err.strip().splitlines()


def _second_reply(text: str):
    return lambda k, locations: _good(k, locations) if k == 1 else text + "\n"


@pytest.mark.parametrize(
    "reply, extra, message",
    [
        ('{"values": [1e300]}', (), "outside the physical bound"),
        ('{"values": [-1e300]}', (), "outside the physical bound"),
        ('{"values": [1e300]}', ("--value-range", "0,30"), "outside --value-range 0,30"),
        ('{"values": [31]}', ("--value-range", "0,30"), "the robot sent 31.0, outside --value-range 0,30"),
        ('{"values": [-0.5]}', ("--value-range", "0,30"), "outside --value-range"),
        ('{"values": ["0.5"]}', (), "sent '0.5' as a reading; each value must be a JSON number"),
        ('{"values": [true]}', (), "sent True as a reading"),
        ('{"values": [null]}', (), "sent None as a reading"),
        ('{"values": [[0.5]]}', (), "sent [0.5] as a reading"),
        ('{"values": [NaN]}', (), "not finite"),
        ('{"values": [Infinity]}', (), "not finite"),
        ('{"values": [1e400]}', (), "not finite"),
        ('{"values": [' + "9" * 400 + "]}", (), "not finite"),
        ('{"values": [' + "9" * 5000 + "]}", (), "not JSON"),
        ('{"values": 0.5}', (), 'expected {"values": [...]}'),
        ("[0.5]", (), 'expected {"values": [...]}'),
        ('{"values": [0.5, 0.5]}', (), "2 values for 1 locations"),
        ("garbage", (), "not JSON"),
        ("", (), "closed the link"),
    ],
)
def test_a_reading_no_robot_could_send_aborts_with_exit_2(monkeypatch, capsys, reply, extra, message):
    rc, lines, err = _run(monkeypatch, capsys, _second_reply(reply) if reply else lambda k, loc: "", *extra)
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("rlpomcp: error: ") and message in err[0], err
    assert lines[-1]["type"] == "abort" and message in lines[-1]["reason"]
    assert [m["type"] for m in lines[:-1]] == ["measure"] * len(lines[:-1])


def test_readings_inside_the_range_or_the_physical_bound_are_measurements(monkeypatch, capsys):
    def large(k: int, locations: list) -> str:
        return json.dumps({"values": [1e8 + x for x, _ in locations]}) + "\n"

    def in_range(k: int, locations: list) -> str:
        return json.dumps({"values": [30 * (x + y) / 6 for x, y in locations]}) + "\n"

    rc, lines, err = _run(monkeypatch, capsys, large)
    assert rc == 0 and err == [] and lines[-1]["type"] == "done"
    rc, lines, err = _run(monkeypatch, capsys, in_range, "--value-range", "0,30")
    assert rc == 0 and err == [] and lines[-1]["type"] == "done"


def test_reply_values_parses_exactly_one_flat_list_of_numbers():
    assert reply_values('{"values": [1, 2.5, -3e2]}', 3).tolist() == [1.0, 2.5, -300.0]
    with pytest.raises(DataError, match="JSON number"):
        reply_values('{"values": [1, false]}', 2)
    assert PHYSICAL_BOUND == 1e9


def test_a_robot_that_never_answers_aborts_after_the_reply_timeout(monkeypatch, capsys):
    read_end, write_end = os.pipe()
    silent = os.fdopen(read_end, "r")
    out = io.StringIO()
    monkeypatch.setattr(sys, "stdin", silent)
    monkeypatch.setattr(sys, "stdout", out)
    start = time.monotonic()
    try:
        rc = main([*AREA, "--reply-timeout", "0.5"])
    finally:
        os.close(write_end)  # the reader thread sees end-of-stream and stops
    waited = time.monotonic() - start
    err = capsys.readouterr().err.strip().splitlines()
    lines = [json.loads(line) for line in out.getvalue().splitlines()]
    assert rc == 2 and 0.5 <= waited < 30
    assert err == ["rlpomcp: error: the robot did not answer within --reply-timeout 0.5 s"]
    assert [m["type"] for m in lines] == ["measure", "abort"]
    assert "--reply-timeout 0.5 s" in lines[-1]["reason"]


def test_a_robot_that_answers_in_time_runs_the_mission_with_a_reply_timeout(monkeypatch, capsys):
    rc, lines, err = _run(monkeypatch, capsys, _good, "--reply-timeout", "30")
    assert rc == 0 and err == [] and lines[-1]["type"] == "done" and lines[-1]["steps"] == 3


def test_the_console_command_aborts_a_silent_robot_too():
    cmd = [sys.executable, "-m", "rlpomcp", *AREA, "--reply-timeout", "1"]
    proc = subprocess.Popen(
        cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        rc = proc.wait(timeout=120)  # stdin stays open: the robot never answers
        out, err = proc.stdout.read(), proc.stderr.read()
    finally:
        proc.kill()
        proc.stdin.close()
    assert rc == 2
    assert json.loads(out.splitlines()[-1])["type"] == "abort"
    assert err.strip().splitlines() == ["rlpomcp: error: the robot did not answer within --reply-timeout 1 s"]
