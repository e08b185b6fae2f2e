"""Illuminance on the floor of a room lit by point luminaires, from first principles (units: lux).

Omnidirectional luminaires have ``I = Phi / (4 pi)``; directed ones fill a cone of half-angle ``theta``
uniformly, ``I = Phi / (2 pi (1 - cos theta))`` inside and 0 outside. A floor point receives
``E = I(u) cos(i) / r^2`` (the inverse-square law with Lambert's cosine). Each of the four walls reflects
once as a mirror of reflectance ``rho`` (an image source); later bounces, the ceiling and the robot's
shadow are ignored; a constant ambient illuminance stands for the light already in the room.
:class:`LightField` is a :class:`~rlpomcp.world.base.Field`: ``lux(points)`` gives lux, and calling it
gives lux rescaled to [0, 1] by the extremes over a fine grid of the room. Units and the reasons for each
simplification: docs/design/scenarios.md ("Light-Field physics")."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np


def omni_intensity(flux_lm: float) -> float:
    """Luminous intensity (cd) of an omnidirectional source of ``flux_lm`` lumen: ``Phi / (4 pi)``."""
    return flux_lm / (4.0 * math.pi)


def cone_intensity(flux_lm: float, half_angle_deg: float) -> float:
    """Luminous intensity (cd) inside a uniform cone of half-angle ``theta``.

    ``I = Phi / (2 pi (1 - cos theta))``: the flux over the cone's solid angle.
    """
    if not 0.0 < half_angle_deg <= 180.0:
        raise ValueError(f"cone half-angle {half_angle_deg} deg must be in (0, 180]")
    return flux_lm / (2.0 * math.pi * (1.0 - math.cos(math.radians(half_angle_deg))))


def aim_vector(azimuth_deg: float, tilt_deg: float) -> np.ndarray:
    """Unit aim of a luminaire tilted ``tilt`` from straight down towards compass ``azimuth`` (0 = +x).

    Shapes: returns ``(3,)``.
    """
    t, a = math.radians(tilt_deg), math.radians(azimuth_deg)
    return np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), -math.cos(t)])


@dataclass(frozen=True, eq=False)
class Luminaire:
    """A point source of light.

    Attributes:
        position: ``(x, y, h)`` in metres, ``h`` the height above the floor. Shape ``(3,)``.
        flux_lm: luminous flux in lumen.
        half_angle_deg: cone half-angle of a directed source; ``None`` for an omnidirectional one.
        aim: unit vector of the cone's axis (ignored when omnidirectional). Shape ``(3,)``.
        gain: factor on the intensity (the product of wall reflectances for an image source).
    """

    position: np.ndarray
    flux_lm: float
    half_angle_deg: float | None = None
    aim: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    gain: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", np.asarray(self.position, dtype=np.float64).reshape(3))
        aim = np.asarray(self.aim, dtype=np.float64).reshape(3)
        object.__setattr__(self, "aim", aim / np.linalg.norm(aim))

    @property
    def peak_cd(self) -> float:
        """Intensity in candela in any direction the source lights (before ``gain``)."""
        if self.half_angle_deg is None:
            return omni_intensity(self.flux_lm)
        return cone_intensity(self.flux_lm, self.half_angle_deg)

    def intensity(self, directions: np.ndarray) -> np.ndarray:
        """Intensity in candela towards unit ``directions``. Shapes: ``(M, 3) -> (M,)``."""
        out = np.full(len(directions), self.gain * self.peak_cd)
        if self.half_angle_deg is not None:
            inside = directions @ self.aim >= math.cos(math.radians(self.half_angle_deg)) - 1e-12
            out[~inside] = 0.0
        return out

    def illuminance(self, floor_xy: np.ndarray) -> np.ndarray:
        """Illuminance in lux on the floor: ``I(u) cos(i) / r^2``. Shapes: ``(M, 2) -> (M,)``."""
        q = np.column_stack([np.asarray(floor_xy, dtype=np.float64)[:, :2], np.zeros(len(floor_xy))])
        v = q - self.position
        r = np.linalg.norm(v, axis=1)
        cos_inc = self.position[2] / r
        return self.intensity(v / r[:, None]) * cos_inc / r**2

    def mirrored(self, axis: int, wall: float, reflectance: float) -> Luminaire:
        """The image of this source in the wall ``coordinate[axis] = wall``, weakened by ``reflectance``."""
        pos = self.position.copy()
        pos[axis] = 2.0 * wall - pos[axis]
        aim = self.aim.copy()
        aim[axis] = -aim[axis]
        return replace(self, position=pos, aim=aim, gain=self.gain * reflectance)


def image_sources(
    sources: tuple[Luminaire, ...], room: tuple[float, float], reflectance: float
) -> list[Luminaire]:
    """The real sources and their first images in the four walls of ``[0, Lx] x [0, Ly]``."""
    out = list(sources)
    if reflectance > 0.0:
        for src in sources:
            for axis in (0, 1):
                for wall in (0.0, room[axis]):
                    out.append(src.mirrored(axis, wall, reflectance))
    return out


@dataclass(eq=False)
class LightField:
    """Floor illuminance of a room: direct light, one wall bounce and ambient light.

    Attributes:
        sources: the luminaires (real sources only; images are derived).
        room: ``(Lx, Ly)`` in metres, walls at 0 and ``L`` on each axis.
        reflectance: wall reflectance ``rho`` in [0, 1].
        ambient_lux: uniform illuminance already in the room.
        grid_step: metres between points of the grid that sets the [0, 1] rescaling.
    """

    sources: tuple[Luminaire, ...]
    room: tuple[float, float]
    reflectance: float = 0.5
    ambient_lux: float = 0.0
    grid_step: float = 0.05
    lux_min: float = field(init=False)
    lux_max: float = field(init=False)
    _all: list[Luminaire] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not 0.0 <= self.reflectance <= 1.0:
            raise ValueError(f"wall reflectance {self.reflectance} must be in [0, 1]")
        for src in self.sources:
            x, y, h = src.position
            if not (0.0 <= x <= self.room[0] and 0.0 <= y <= self.room[1] and h > 0.0):
                raise ValueError(f"light at {src.position.tolist()} is not inside the room above the floor")
        self._all = image_sources(tuple(self.sources), self.room, self.reflectance)
        gx = np.linspace(0.0, self.room[0], int(round(self.room[0] / self.grid_step)) + 1)
        gy = np.linspace(0.0, self.room[1], int(round(self.room[1] / self.grid_step)) + 1)
        xx, yy = np.meshgrid(gx, gy, indexing="ij")
        lux = self.lux(np.column_stack([xx.ravel(), yy.ravel()]))
        self.lux_min, self.lux_max = float(lux.min()), float(lux.max())

    def lux(self, points: np.ndarray) -> np.ndarray:
        """Illuminance in lux at floor points. Shapes: ``(M, 2) -> (M,)``."""
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))[:, :2]
        total = np.full(len(pts), float(self.ambient_lux))
        for src in self._all:
            total += src.illuminance(pts)
        return total

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Illuminance rescaled to [0, 1] over the room grid. Shapes: ``(M, 2) -> (M,)``."""
        span = max(self.lux_max - self.lux_min, 1e-12)
        return (self.lux(points) - self.lux_min) / span
