"""Sensors: which metric locations a move senses.

* :class:`AlongPath` -- gliders and AUVs sample while moving: ``n`` points evenly along the move,
  the end point included and the start point excluded (it was sensed by the previous move).
* :class:`Point` -- one sample at the pose reached.
* :class:`CameraFootprint` -- a drone at fixed height sees a square of pixels under it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


class Sensor(Protocol):
    """Maps a move (start and end metric positions) to the locations it senses."""

    name: str

    def locations(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """Sensed locations of the move from ``start`` to ``end``. Shapes: ``(d,), (d,) -> (k, d)``."""
        ...


@dataclass(frozen=True)
class AlongPath:
    """``n_points`` evenly spaced along the segment, end point included, start excluded."""

    n_points: int = 4
    name: str = "along-path"

    def locations(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        t = np.arange(1, self.n_points + 1, dtype=np.float64)[:, None] / self.n_points
        return start[None, :] + t * (end - start)[None, :]


@dataclass(frozen=True)
class Point:
    """One sample at the end pose."""

    name: str = "point"

    def locations(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        return np.asarray(end, dtype=np.float64)[None, :].copy()


@dataclass(frozen=True)
class CameraFootprint:
    """A ``pixels x pixels`` square of sensed locations centred under the end pose (2-D only).

    ``pixel_spacing`` is the ground distance between pixel centres in metres.
    """

    pixels: int = 5
    pixel_spacing: float = 1.0
    name: str = "camera"

    def locations(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        offs = (np.arange(self.pixels) - (self.pixels - 1) / 2.0) * self.pixel_spacing
        gx, gy = np.meshgrid(offs, offs, indexing="ij")
        return np.asarray(end, np.float64)[None, :2] + np.stack([gx.ravel(), gy.ravel()], axis=1)
