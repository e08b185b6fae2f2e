"""``rlpomcp deploy``: run a method on a real robot over the JSON-lines protocol on stdin/stdout."""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path

from rlpomcp import argtypes, cliflags
from rlpomcp.base import EPISODE_DEFAULTS
from rlpomcp.deploy import MAX_MEASUREMENTS, MAX_POSES, PHYSICAL_BOUND
from rlpomcp.errors import RlpomcpError, UsageError

logger = logging.getLogger(__name__)


def _floats(text: str, n: int | tuple[int, ...], what: str) -> tuple[float, ...]:
    """Parse ``"a,b,c"`` into floats, with a usage error that names the option."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"{what} {text!r}: expected comma-separated numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise UsageError(f"{what} {text!r}: every number must be finite (no inf or nan)")
    allowed = (n,) if isinstance(n, int) else n
    if len(values) not in allowed:
        raise UsageError(f"{what} {text!r}: expected {' or '.join(map(str, allowed))} numbers")
    return values


def _optional_floats(text: str | None, n: int | tuple[int, ...], what: str) -> tuple[float, ...] | None:
    """:func:`_floats` of an option that may be left out (None stays None)."""
    return None if text is None else _floats(text, n, what)


class DeploymentAbortedError(RlpomcpError):
    """An internal error stopped a deployment mid-mission; the robot was told to abort (exit 1)."""

    exit_code = 1


def _abort(link, err: BaseException) -> None:
    """Send the final ``abort`` line; a link that is already gone is left alone."""
    reason = f"{type(err).__name__}: {err}".splitlines()[0] if str(err) else type(err).__name__
    try:
        link.send({"type": "abort", "reason": reason})
    except (OSError, ValueError):
        logger.debug("could not send the abort line", exc_info=True)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``deploy``."""
    p = sub.add_parser(
        "deploy",
        help="run a planner or a trained policy on a real robot (JSON lines on stdin/stdout)",
        description='The robot answers each {"type": "measure", "locations": [...]} line on stdout with '
        'a {"values": [...]} line on stdin (JSON numbers, finite, inside --value-range); the last line is '
        '{"type": "done", ...} or, if anything fails after the first request (a bad or late reply, the '
        'link closing), {"type": "abort", "reason": ...} (then exit non-zero). Every location lies inside '
        "--area. See rlpomcp/deploy/robot.py for the protocol.",
    )
    p.add_argument(
        "--area",
        required=True,
        help=f"x0,y0,x1,y1 in metres (negative values allowed: --area -5,0,5,10); at most "
        f"{MAX_POSES:,} poses at the spacing",
    )
    p.add_argument(
        "--spacing",
        type=argtypes.bounded_float(0.0, 1e6, low_open=True),
        required=True,
        help="metres between poses, > 0 (0.5 in the field trial)",
    )
    p.add_argument(
        "--measurements",
        type=argtypes.bounded_int(1, MAX_MEASUREMENTS),
        default=EPISODE_DEFAULTS.steps,
        help=f"the move budget, 1 to {MAX_MEASUREMENTS:,} (default {EPISODE_DEFAULTS.steps})",
    )
    cliflags.objective(p)
    cliflags.method(
        p, help="e.g. naive-pomcp (the default), gnn-rl-pomcp (read from --checkpoint when one is given)"
    )
    cliflags.checkpoint(p, help="trained checkpoint for a learned method")
    p.add_argument(
        "--start", default=None, help="x,y (or x,y,depth) start position; default the first corner"
    )
    p.add_argument("--sensor", default="point", help="point or along-path")
    p.add_argument("--depth", default=None, help="z0,z1,levels for an underwater robot (3-D lattice)")
    p.add_argument(
        "--value-range",
        default=None,
        help="low,high of the sensor, mapped to [0, 1]; a reading outside it aborts the mission (default: "
        f"readings used as they are, and one beyond +-{PHYSICAL_BOUND:g} aborts)",
    )
    p.add_argument(
        "--reply-timeout",
        type=argtypes.bounded_float(0.0, 1e6, low_open=True),
        default=None,
        help="seconds to wait for each reply of the robot; none in time aborts the mission (default: wait)",
    )
    cliflags.seed(p, help="seed of the random seed samples and the planner")
    p.add_argument("--log", type=Path, default=None, help="write the full trace as JSON here")
    p.set_defaults(func=cmd_deploy)


def cmd_deploy(args: argparse.Namespace) -> int:
    """Run the deployment; the protocol goes over stdin/stdout, the summary ends it."""
    from rlpomcp.deploy.robot import Deployment, JsonLinesLink, deploy
    from rlpomcp.methods import MethodOptions

    depth = _optional_floats(args.depth, 3, "--depth")
    spec = Deployment(
        area=_floats(args.area, 4, "--area"),  # type: ignore[arg-type]
        spacing=args.spacing,
        measurements=args.measurements,
        objective=args.objective,
        start=_optional_floats(args.start, (2, 3), "--start"),
        sensor=args.sensor,
        depth=None if depth is None else (depth[0], depth[1], int(depth[2])),
        value_range=_optional_floats(args.value_range, 2, "--value-range"),  # type: ignore[arg-type]
        seed=args.seed,
    )
    link = JsonLinesLink(sys.stdin, sys.stdout, reply_timeout=args.reply_timeout)
    try:
        trace = deploy(spec, link, args.method, MethodOptions(checkpoint=args.checkpoint))
    except BaseException as err:
        if link.sent:
            _abort(link, err)
        if isinstance(err, (RlpomcpError, KeyboardInterrupt, BrokenPipeError)) or not link.sent:
            raise
        logger.debug("deployment failed", exc_info=True)
        raise DeploymentAbortedError(
            f"internal error after {link.sent} request(s) to the robot, which was sent an abort: "
            f"{type(err).__name__}: {err}"
        ) from None
    if args.log is not None:
        args.log.write_text(json.dumps(trace.to_dict(), indent=2) + "\n")
    link.send(
        {
            "type": "done",
            "method": trace.method,
            "objective": trace.objective,
            "steps": trace.steps,
            "cumulative_reward": trace.cumulative_reward,
            "generator_calls": trace.generator_calls,
            "positions": trace.positions,
        }
    )
    return 0
