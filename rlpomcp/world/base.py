"""A simulated world: a ground-truth field, the pose lattice, a sensor and a start pose.

Every scenario family builds one of these from real data (or, for ``light-field``, from physics).
The episode loop only ever talks to a :class:`World`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from rlpomcp.base import SEKernel
from rlpomcp.world.lattice import Lattice
from rlpomcp.world.sensors import Sensor


class Field(Protocol):
    """A ground-truth scalar field defined everywhere in the workspace (vectorised)."""

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Values at metric points. Shapes: ``(M, d) -> (M,)``."""
        ...


@dataclass(eq=False)
class World:
    """Everything the episode loop needs to simulate one robot in one place.

    Attributes:
        name: a readable id, e.g. ``"ocean-ctd/whoi_406-20160902T1700/temperature/w3"``.
        field: the ground truth, values rescaled to about [0, 1].
        lattice: poses, moves and mask.
        sensor: which locations a move senses.
        start: flat index of the start pose (free).
        info: provenance and facts worth recording (scenario, variable, units, source file, split...);
            scalar entries are copied into each episode's trace.
        kernel: the belief's starting kernel when the world knows a better one than the default scaled to
            its lattice (:func:`rlpomcp.belief.default_kernel`); None for the default.
        has_truth: whether ``field`` is a ground truth (False for a real deployment, whose field is the
            robot's sensor: no map error or world maximum can be computed).
    """

    name: str
    field: Field
    lattice: Lattice
    sensor: Sensor
    start: int
    info: dict[str, Any] = field(default_factory=dict)
    kernel: SEKernel | None = None
    has_truth: bool = True
    _eval_points: np.ndarray | None = field(default=None, repr=False)
    _eval_truth: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not self.lattice.free.ravel()[self.start]:
            raise ValueError(f"world {self.name}: start pose {self.start} is masked")

    @property
    def ndim(self) -> int:
        """Workspace dimension (2 or 3)."""
        return self.lattice.ndim

    def move_locations(self, pose: int, move: int) -> np.ndarray:
        """Locations sensed by ``move`` from ``pose``. Shape ``(k, d)``."""
        nxt = self.lattice.step(pose, move)
        return self.sensor.locations(self.lattice.positions(pose), self.lattice.positions(nxt))

    def sense(self, locations: np.ndarray) -> np.ndarray:
        """True field values at sensed locations (noise-free). Shapes: ``(k, d) -> (k,)``."""
        return np.asarray(self.field(np.asarray(locations, dtype=np.float64)), dtype=np.float64)

    def evaluation_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Free lattice positions and their true values, where the map error is measured (cached).

        Shapes: returns ``(n_free, d)`` and ``(n_free,)``.
        """
        if self._eval_points is None:
            self._eval_points = self.lattice.positions(self.lattice.free_indices())
            self._eval_truth = self.sense(self._eval_points)
        return self._eval_points, self._eval_truth  # type: ignore[return-value]
