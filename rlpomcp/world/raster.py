"""2-D raster worlds: a gridded image as a continuous field, a pose lattice over its free pixels.

Any 2-D raster plays the paper's bay orthomosaic. The **field** is the raster's bilinear interpolation
(scipy ``RegularGridInterpolator``), clamped to the edge outside it; the **lattice** puts a pose every
``stride`` pixels, free when the pixel under it is water, keeping only the largest 4-connected free
component (:func:`largest_component`); the **sensor** is a
:class:`~rlpomcp.world.sensors.CameraFootprint` over ``stride x stride`` pixels, so neighbouring
footprints abut: one point per pixel, or with ``camera_points = c`` a ``c x c`` grid ``stride / c``
pixels apart. Raster axes are ``(row, col)`` with row 0 at the north edge; metric axes are ``(x, y)`` =
(east, north) in ``pixel_size`` metres, ``(0, 0)`` at the centre of the south-west pixel."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage
from scipy.interpolate import RegularGridInterpolator

from rlpomcp.base import SEKernel
from rlpomcp.world.base import World
from rlpomcp.world.lattice import Lattice
from rlpomcp.world.sensors import CameraFootprint


def raster_to_xy(raster: np.ndarray) -> np.ndarray:
    """Reorder a north-up image so that ``out[i, j]`` is the pixel at east index i, north index j.

    Shapes: ``(rows, cols) -> (cols, rows)``.
    """
    return np.ascontiguousarray(np.flipud(np.asarray(raster)).T)


@dataclass(eq=False)
class RasterField:
    """Bilinear interpolation of a grid given in ``(x, y)`` order, clamped at the grid's edge.

    Attributes:
        grid: values at pixel centres, ``grid[i, j]`` at ``(i, j) * pixel_size``. Shape ``(nx, ny)``.
        pixel_size: metres between pixel centres.
    """

    grid: np.ndarray
    pixel_size: float = 1.0
    _interp: RegularGridInterpolator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.grid = np.asarray(self.grid, dtype=np.float64)
        if self.grid.ndim != 2 or min(self.grid.shape) < 2:
            raise ValueError(f"a raster field needs a 2-D grid of at least 2 x 2, not {self.grid.shape}")
        nx, ny = self.grid.shape
        axes = (np.arange(nx) * self.pixel_size, np.arange(ny) * self.pixel_size)
        self._interp = RegularGridInterpolator(axes, self.grid, method="linear")

    @property
    def extent(self) -> np.ndarray:
        """Largest metric coordinate along each axis. Shape ``(2,)``."""
        return (np.array(self.grid.shape) - 1) * self.pixel_size

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Field values at metric points. Shapes: ``(M, 2) -> (M,)``."""
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))[:, :2]
        return self._interp(np.clip(pts, 0.0, self.extent))


def largest_component(free: np.ndarray) -> np.ndarray:
    """Keep the largest 4-connected component of a boolean mask (ties: the first found).

    Shapes: ``(nx, ny) -> (nx, ny)`` bool.
    """
    labels, n = ndimage.label(np.asarray(free, dtype=bool))
    if n == 0:
        return np.zeros_like(free, dtype=bool)
    sizes = np.bincount(labels.ravel())[1:]
    return labels == (int(np.argmax(sizes)) + 1)


def pose_mask(water: np.ndarray, stride: int) -> np.ndarray:
    """Free poses of a lattice with one pose every ``stride`` pixels: the pixel under the pose is water,
    reduced to the largest 4-connected component.

    Shapes: ``water`` ``(nx, ny)`` bool -> ``(ceil(nx / stride), ceil(ny / stride))`` bool.
    """
    return largest_component(np.asarray(water, dtype=bool)[::stride, ::stride])


def raster_world(
    name: str,
    grid: np.ndarray,
    water: np.ndarray,
    stride: int,
    start_point: np.ndarray,
    pixel_size: float = 1.0,
    info: dict[str, Any] | None = None,
    kernel: SEKernel | None = None,
    camera_points: int | None = None,
) -> World:
    """A camera world over a raster: field from ``grid``, poses every ``stride`` pixels over ``water``.

    ``start_point`` is a metric point; the start is the free pose nearest to it. ``camera_points``
    (default ``stride``) is the camera's points per footprint side (module docstring).

    Shapes: ``grid`` and ``water`` ``(nx, ny)`` in ``(x, y)`` order; ``start_point`` ``(2,)``.
    """
    grid = np.asarray(grid, dtype=np.float64)
    water = np.asarray(water, dtype=bool)
    if grid.shape != water.shape:
        raise ValueError(f"grid {grid.shape} and water mask {water.shape} differ in shape")
    free = pose_mask(water, stride)
    if free.sum() < 2:
        raise ValueError(f"world {name}: fewer than 2 connected water poses at stride {stride}")
    lattice = Lattice(origin=np.zeros(2), spacing=stride * pixel_size, free=free)
    if camera_points is None or camera_points == stride:
        sensor = CameraFootprint(pixels=stride, pixel_spacing=pixel_size)
    elif not 1 <= camera_points <= stride:
        raise ValueError(f"camera_points={camera_points} must be between 1 and the stride ({stride})")
    else:
        sensor = CameraFootprint(pixels=camera_points, pixel_spacing=stride * pixel_size / camera_points)
    meta = {
        "stride_px": int(stride),
        "pixel_size_m": float(pixel_size),
        "footprint_px": int(stride),
        "lattice_shape": f"{free.shape[0]}x{free.shape[1]}",
        "free_poses": int(free.sum()),
    }
    meta.update(info or {})
    return World(
        name=name,
        field=RasterField(grid, pixel_size),
        lattice=lattice,
        sensor=sensor,
        start=lattice.nearest_free(np.asarray(start_point, dtype=np.float64)),
        info=meta,
        kernel=kernel,
    )
