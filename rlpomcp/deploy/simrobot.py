"""``rlpomcp sim-robot -- rlpomcp deploy ...``: a simulated robot on the other end of the deploy protocol.

A dry run of a deployment before the water: the command after ``--`` (a ``rlpomcp deploy`` line) is
started as a child process, and every ``{"type": "measure", "locations": ...}`` line it writes is answered
with the field of a scenario world at those locations (``--field``, default the light-field world whose
domain is ``0..7 x 0..7`` m, the README's deploy area), plus optional Gaussian sensor noise. The robot's
side of the conversation goes to stderr as one line per request; the child's ``done`` (or ``abort``) line
is printed on stdout, and the child's exit code is returned, so the deploy command fails here as it would
on a robot.

The child is found as a shell would, except that a bare ``rlpomcp`` is this rlpomcp, run by this
interpreter (``python -m rlpomcp``), so the README's line works whether or not the virtual environment is
on ``PATH``; a command that cannot be found is a one-line error saying what to give instead.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
from typing import Any

import numpy as np

from rlpomcp import cliflags
from rlpomcp.errors import UsageError


def _field(spec: str, seed: int):
    """The ground-truth field of world ``seed`` of scenario ``spec`` (its test split)."""
    from rlpomcp.scenarios import make_world

    return make_world(spec, seed, "test").field


def child_command(command: list[str]) -> list[str]:
    """``command`` ready to start: a bare ``rlpomcp`` becomes this interpreter running this rlpomcp, any
    other program must be on ``PATH`` or an executable file (a :class:`UsageError` says which is missing)."""
    program, rest = command[0], command[1:]
    if program == "rlpomcp":
        return [sys.executable, "-m", "rlpomcp", *rest]
    if os.sep in program or (os.altsep and os.altsep in program):
        if not (os.path.isfile(program) and os.access(program, os.X_OK)):
            raise UsageError(
                f"sim-robot: {program} is not an executable file; give the deploy command's path"
            )
        return command
    if shutil.which(program) is None:
        raise UsageError(
            f"sim-robot: command {program!r} not found on PATH; give its path (e.g. .venv/bin/{program}) "
            "or start the deploy command as `rlpomcp deploy ...`"
        )
    return command


def drive(
    command: list[str],
    field,
    noise: float = 0.0,
    seed: int = 0,
    log=sys.stderr,
    cwd: str | os.PathLike | None = None,
    env: dict[str, str] | None = None,
) -> tuple[int, dict]:
    """Run ``command`` (in ``cwd`` with ``env`` when given) and answer its measure requests from ``field``;
    return its exit code and last line."""
    rng = np.random.default_rng(seed)
    proc = subprocess.Popen(
        command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1, cwd=cwd, env=env
    )
    assert proc.stdin is not None and proc.stdout is not None
    last: dict[str, Any] = {}
    for request, line in enumerate(proc.stdout, start=1):
        msg = json.loads(line)
        last = msg
        if msg.get("type") != "measure":
            break
        locations = np.asarray(msg["locations"], dtype=np.float64)
        values = np.asarray(field(locations), dtype=np.float64)
        if noise > 0:
            values = values + rng.normal(0.0, noise, values.shape)
        first = locations[0].tolist()
        print(f"sim-robot: request {request}: {len(locations)} location(s) from {first}", file=log)
        proc.stdin.write(json.dumps({"values": values.tolist()}) + "\n")
        proc.stdin.flush()
    proc.stdin.close()
    return proc.wait(), last


def _cmd_sim_robot(args: argparse.Namespace) -> int:
    command = list(args.command)
    if command[:1] == ["--"]:
        command = command[1:]
    if not command:
        raise UsageError("give the deploy command after --: rlpomcp sim-robot -- rlpomcp deploy --area ...")
    if args.noise < 0:
        raise UsageError(f"--noise {args.noise} must be >= 0")
    code, last = drive(child_command(command), _field(args.field, args.world), args.noise, args.seed)
    if last:
        print(json.dumps(last))
    return code


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``sim-robot``."""
    p = sub.add_parser(
        "sim-robot",
        help="dry-run a deploy command against a simulated robot (a scenario world's field)",
        description="Starts the command after -- and answers its measure requests from a scenario world.",
    )
    p.add_argument("--field", default="light-field", help="scenario whose test world is measured")
    p.add_argument("--world", type=int, default=0, help="world seed of the scenario's test split")
    p.add_argument("--noise", type=float, default=0.0, help="sensor noise standard deviation (default 0)")
    cliflags.seed(p, help="seed of the sensor noise")
    p.add_argument("command", nargs=argparse.REMAINDER, help="-- rlpomcp deploy ...")
    p.set_defaults(func=_cmd_sim_robot)
