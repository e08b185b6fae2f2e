"""Deployment on a real robot: the user gives the area, the number of measurements and the objective.

The robot is reached through a :class:`RobotLink`. The deployment world's field *is* the robot: sensing a
location asks the robot to go there and measure, so the one episode loop (:mod:`rlpomcp.ipp`) runs
unchanged and the reward is computed from the values the robot measured. :class:`JsonLinesLink` speaks
one JSON object a line: ``{"type": "measure", "locations": [...]}`` out, ``{"values": [...]}`` back (one
finite number per location, inside ``--value-range`` or :data:`~rlpomcp.deploy.PHYSICAL_BOUND`, within
``--reply-timeout``), then ``{"type": "done", ...}``, or ``{"type": "abort", "reason": ...}`` as the last
line when anything goes wrong (exit 2 for a bad reply, 1 for an internal error). Every requested location
is rounded to :data:`DECIMALS` decimals and then clipped to the area, so the robot never leaves it. The
protocol in full: docs/design/deployment.md."""

from __future__ import annotations

import json
import math
import queue
import threading
from dataclasses import dataclass, field
from typing import IO, Any, Protocol

import numpy as np

from rlpomcp.base import EPISODE_DEFAULTS
from rlpomcp.deploy import MAX_MEASUREMENTS, MAX_POSES, PHYSICAL_BOUND
from rlpomcp.errors import DataError, UsageError
from rlpomcp.ipp import run_episode
from rlpomcp.methods import REFERENCE_METHOD, MethodOptions
from rlpomcp.records import EpisodeTrace
from rlpomcp.rl.runner import MethodRunner
from rlpomcp.world.base import World
from rlpomcp.world.lattice import Lattice
from rlpomcp.world.sensors import AlongPath, Point

SENSORS = ("point", "along-path")

#: Decimals of the locations sent to the robot (micrometres); clipping to the area follows the rounding.
DECIMALS = 6


class RobotLink(Protocol):
    """Sends sensing requests to a robot and returns what it measured."""

    def measure(self, locations: np.ndarray) -> np.ndarray:
        """Visit and measure. Shapes: ``(k, d) -> (k,)``."""
        ...


def reply_values(line: str, expected: int) -> np.ndarray:
    """The readings of one reply line, which must be ``{"values": [v, ...]}`` with ``expected`` JSON numbers,
    all finite (DataError naming what is wrong otherwise). Shapes: returns ``(expected,)``."""
    shown = line.strip()[:200]
    try:
        message = json.loads(line)
    except (ValueError, RecursionError) as err:
        raise DataError(
            f'bad reply from the robot (not JSON: {err}); expected {{"values": [...]}}: {shown!r}'
        ) from None
    if not isinstance(message, dict) or not isinstance(message.get("values"), list):
        raise DataError(f'bad reply from the robot; expected {{"values": [...]}}: {shown!r}')
    raw = message["values"]
    if len(raw) != expected:
        raise DataError(f"the robot sent {len(raw)} values for {expected} locations")
    for value in raw:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise DataError(f"the robot sent {value!r} as a reading; each value must be a JSON number")
    try:
        values = np.array([float(v) for v in raw], dtype=np.float64)
    except OverflowError:
        values = np.full(expected, np.inf)
    if not np.all(np.isfinite(values)):
        raise DataError("the robot sent a value that is not finite (NaN or inf)")
    return values


class _LineReader:
    """Reads lines from ``reader`` on a daemon thread so that a reply can be waited for with a timeout (a
    blocking ``readline`` cannot be interrupted, and ``select`` misses lines already buffered)."""

    def __init__(self, reader: IO[str]) -> None:
        self._lines: queue.Queue[tuple[str, BaseException | None]] = queue.Queue()
        self._thread = threading.Thread(target=self._pump, args=(reader,), daemon=True)
        self._thread.start()

    def _pump(self, reader: IO[str]) -> None:
        while True:
            try:
                line = reader.readline()
            except BaseException as err:  # noqa: BLE001 - handed to the waiting caller
                self._lines.put(("", err))
                return
            self._lines.put((line, None))
            if not line:
                return

    def readline(self, timeout: float) -> str:
        """The next line ('' at end of stream); DataError when none comes within ``timeout`` seconds."""
        try:
            line, err = self._lines.get(timeout=timeout)
        except queue.Empty:
            raise DataError(f"the robot did not answer within --reply-timeout {timeout:g} s") from None
        if err is not None:
            raise err
        return line


@dataclass
class JsonLinesLink:
    """The JSON-lines protocol over a pair of text streams (stdin/stdout, a socket file, a serial port).

    ``reply_timeout``: seconds to wait for each reply (None: as long as it takes).
    """

    reader: IO[str]
    writer: IO[str]
    sent: int = 0
    reply_timeout: float | None = None
    _lines: _LineReader | None = field(default=None, repr=False)

    def _readline(self) -> str:
        if self.reply_timeout is None:
            return self.reader.readline()
        if self._lines is None:
            self._lines = _LineReader(self.reader)
        return self._lines.readline(self.reply_timeout)

    def send(self, message: dict[str, Any]) -> None:
        """Write one message and flush (``sent`` counts the measure requests)."""
        self.writer.write(json.dumps(message) + "\n")
        self.writer.flush()
        if message.get("type") == "measure":
            self.sent += 1

    def measure(self, locations: np.ndarray) -> np.ndarray:
        self.send({"type": "measure", "locations": np.asarray(locations, dtype=np.float64).tolist()})
        line = self._readline()
        if not line:
            raise DataError("the robot closed the link before answering a measure request")
        return reply_values(line, len(locations))


@dataclass(frozen=True)
class Deployment:
    """What a field team chooses.

    Attributes:
        area: ``(x0, y0, x1, y1)`` in metres, the rectangle the robot may visit.
        spacing: metres between neighbouring poses (0.5 m in the paper's field trial).
        measurements: the move budget (the paper's 50 IPP iterations).
        objective: ``entropy``, ``ei`` or ``pi``.
        start: the start position in metres (default: the area's first corner).
        sensor: ``point`` (a measurement at each pose) or ``along-path`` (also while moving).
        depth: ``(z0, z1, levels)`` for an underwater robot (3-D, 6 moves); None for a 2-D robot.
        value_range: the ``(low, high)`` of the sensor, mapped to [0, 1] as in training; a reading outside
            it is a bad reply. None: readings are used as they are (the [0, 1] of training) and only one
            beyond :data:`~rlpomcp.deploy.PHYSICAL_BOUND` in magnitude is refused.
        seed: seed of the random seed samples and the planner.
    """

    area: tuple[float, float, float, float]
    spacing: float
    measurements: int = EPISODE_DEFAULTS.steps
    objective: str = "entropy"
    start: tuple[float, ...] | None = None
    sensor: str = "point"
    depth: tuple[float, float, int] | None = None
    value_range: tuple[float, float] | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        for what, values in (
            ("area", self.area),
            ("value_range", self.value_range or ()),
            ("start", self.start or ()),
            ("depth", self.depth or ()),
        ):
            if not all(math.isfinite(float(v)) for v in values):
                raise UsageError(f"{what} {tuple(values)}: every number must be finite (no inf or nan)")
        if not 1 <= self.measurements <= MAX_MEASUREMENTS:
            raise UsageError(f"measurements={self.measurements} must be between 1 and {MAX_MEASUREMENTS}")
        x0, y0, x1, y1 = self.area
        if not (x1 > x0 and y1 > y0):
            raise UsageError(f"area {self.area}: need x1 > x0 and y1 > y0")
        if not (self.spacing > 0 and math.isfinite(self.spacing)):
            raise UsageError(f"spacing={self.spacing} must be a positive number of metres")
        if min(x1 - x0, y1 - y0) < self.spacing:
            raise UsageError(f"area {self.area} is smaller than one spacing ({self.spacing} m)")
        if self.sensor not in SENSORS:
            raise UsageError(f"unknown sensor {self.sensor!r}; choose one of: {', '.join(SENSORS)}")
        if self.value_range is not None and not self.value_range[1] > self.value_range[0]:
            raise UsageError(f"value_range {self.value_range}: need high > low")
        if self.depth is not None and not (self.depth[1] > self.depth[0] and int(self.depth[2]) >= 2):
            raise UsageError(f"depth {self.depth}: need z1 > z0 and at least 2 levels")
        levels = 1 if self.depth is None else int(self.depth[2])
        poses = ((x1 - x0) / self.spacing + 1) * ((y1 - y0) / self.spacing + 1) * levels
        if poses > MAX_POSES:
            raise UsageError(
                f"area {self.area} at spacing {self.spacing} m has ~{poses:.3g} poses, more than "
                f"{MAX_POSES:,}; use a larger --spacing or a smaller --area"
            )

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The area's low and high corners (with the depth range in 3-D). Shapes: ``(d,), (d,)``."""
        x0, y0, x1, y1 = self.area
        if self.depth is None:
            return np.array([x0, y0]), np.array([x1, y1])
        return np.array([x0, y0, self.depth[0]]), np.array([x1, y1, self.depth[1]])

    def lattice(self) -> Lattice:
        """The pose lattice covering the area (all poses free)."""
        x0, y0, x1, y1 = self.area
        nx = int(math.floor((x1 - x0) / self.spacing + 1e-9)) + 1
        ny = int(math.floor((y1 - y0) / self.spacing + 1e-9)) + 1
        if self.depth is None:
            return Lattice(
                origin=[x0, y0], spacing=[self.spacing, self.spacing], free=np.ones((nx, ny), bool)
            )
        z0, z1, levels = self.depth
        dz = (z1 - z0) / (int(levels) - 1)
        return Lattice(
            origin=[x0, y0, z0],
            spacing=[self.spacing, self.spacing, dz],
            free=np.ones((nx, ny, int(levels)), bool),
        )


def safe_locations(points: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """``points`` rounded to :data:`DECIMALS` decimals, then clipped into ``[low, high]`` (in that order,
    so the result is inside the box exactly). Shapes: ``(k, d), (d,), (d,) -> (k, d)``."""
    return np.clip(np.round(np.asarray(points, dtype=np.float64), DECIMALS), low, high)


@dataclass
class RobotField:
    """A field whose values come from the robot, rescaled to [0, 1] by the deployment's value range.

    Every location is made safe (:func:`safe_locations`) before it reaches the link, and every reading is
    checked before it reaches the belief: finite, and inside the value range (within
    :data:`~rlpomcp.deploy.PHYSICAL_BOUND` without one); a DataError otherwise.
    """

    link: RobotLink
    value_range: tuple[float, float] | None
    low: np.ndarray
    high: np.ndarray

    def __call__(self, points: np.ndarray) -> np.ndarray:
        values = np.asarray(self.link.measure(safe_locations(points, self.low, self.high)), dtype=np.float64)
        if not np.all(np.isfinite(values)):
            raise DataError("the robot sent a value that is not finite (NaN or inf)")
        if self.value_range is None:
            lo, hi = -PHYSICAL_BOUND, PHYSICAL_BOUND
            where = f"the physical bound +-{PHYSICAL_BOUND:g} (give --value-range LO,HI for your sensor)"
        else:
            lo, hi = self.value_range
            where = f"--value-range {lo:g},{hi:g}"
        outside = values[(values < lo) | (values > hi)]
        if outside.size:
            raise DataError(f"the robot sent {float(outside[0])!r}, outside {where}")
        if self.value_range is None:
            return values
        return (values - lo) / (hi - lo)


def deployment_world(spec: Deployment, link: RobotLink) -> World:
    """The world of a real deployment: the area's lattice, the robot as the field, no ground truth."""
    lattice = spec.lattice()
    start_point = spec.start if spec.start is not None else lattice.origin
    if len(start_point) != lattice.ndim or not lattice.contains(np.asarray([start_point], float))[0]:
        raise UsageError(f"start {tuple(start_point)} is not inside the area {spec.area}")
    sensor = Point() if spec.sensor == "point" else AlongPath()
    info = {"scenario": "deployment", "spacing": spec.spacing}
    return World(
        "deployment",
        RobotField(link, spec.value_range, *spec.bounds()),
        lattice,
        sensor,
        lattice.nearest_free(np.asarray(start_point, float)),
        info,
        has_truth=False,
    )


def deployment_runner(
    spec: Deployment, method: str | None, options: MethodOptions | None = None
) -> MethodRunner:
    """The method a deployment runs (:meth:`MethodRunner.resolve` with ``options``' checkpoint and
    parameters): the move budget is ``spec.measurements``, and the method
    :data:`~rlpomcp.methods.REFERENCE_METHOD` when neither ``method`` nor a checkpoint names one."""
    options = options or MethodOptions()
    return MethodRunner.resolve(
        method,
        options.checkpoint,
        {"steps": spec.measurements},
        params=options.params,
        params_file=options.params_source,
        default=REFERENCE_METHOD,
    )


def deploy(
    spec: Deployment, link: RobotLink, method: str | None, options: MethodOptions | None = None
) -> EpisodeTrace:
    """Run ``method`` (the checkpoint's when None) on the robot for ``spec.measurements`` moves and
    return the trace."""
    runner = deployment_runner(spec, method, options)
    config = runner.episode_config(spec.objective)
    policy = runner.policy()
    world = deployment_world(spec, link)
    runner.check_world(world)
    return run_episode(world, policy, config, spec.seed)
