"""A ground-truth field from scattered samples: a polyharmonic (linear-kernel) RBF of a window's data.

Glider samples are dense along each profile and sparse across profiles, so direct interpolation is
ill-conditioned and a nearest-neighbour RBF sees collinear neighbours. :class:`ScatteredField` therefore
**scales** the axes by ``scale`` (the scenarios pass the lattice spacing times ``(4, 4, 1)``: the ocean is
stratified), **thins** the samples by averaging them in voxels of ``voxel`` scaled units (enlarged until at
most ``max_centres`` remain) and **interpolates** the voxel means with one global
``scipy.interpolate.RBFInterpolator`` (kernel ``-r``, constant term, a small ``smoothing``); values are
clipped to [0, 1]. Why this kernel and scaling: docs/design/data.md ("Ground-truth fields from glider
samples")."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import RBFInterpolator


def voxel_means(points: np.ndarray, values: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Average points and values falling in the same cubic voxel of side ``voxel``.

    Shapes: ``(n, d), (n,) -> (m, d), (m,)`` with ``m <= n``; rows ordered by voxel key.
    """
    keys = np.floor(points / voxel).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.ravel()
    m = len(counts)
    centres = np.zeros((m, points.shape[1]))
    for k in range(points.shape[1]):
        centres[:, k] = np.bincount(inverse, weights=points[:, k], minlength=m) / counts
    means = np.bincount(inverse, weights=values, minlength=m) / counts
    return centres, means


@dataclass(eq=False)
class ScatteredField:
    """Ground truth interpolated from scattered samples (see the module docstring).

    Attributes:
        points: metric sample positions. Shape ``(n, d)``.
        values: samples, already in [0, 1]. Shape ``(n,)``.
        scale: metres per scaled unit along each axis (e.g. the lattice spacing). Shape ``(d,)``.
        voxel: thinning voxel side in scaled units.
        max_centres: most RBF centres kept.
        smoothing: RBF smoothing (0 interpolates the voxel means exactly).
        kernel: ``RBFInterpolator`` kernel; ``linear`` (``-r``) by default, see the module docstring.
    """

    points: np.ndarray
    values: np.ndarray
    scale: np.ndarray
    voxel: float = 0.5
    max_centres: int = 1500
    smoothing: float = 1e-3
    kernel: str = "linear"
    centres: np.ndarray = field(init=False, repr=False)
    _rbf: RBFInterpolator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=np.float64)
        vals = np.asarray(self.values, dtype=np.float64)
        if pts.ndim != 2 or len(pts) != len(vals) or len(vals) < 2:
            raise ValueError(f"need (n, d) points and (n,) values with n >= 2; got {pts.shape}, {vals.shape}")
        self.scale = np.broadcast_to(np.asarray(self.scale, np.float64), (pts.shape[1],)).copy()
        scaled = pts / self.scale
        voxel = self.voxel
        centres, means = voxel_means(scaled, vals, voxel)
        while len(centres) > self.max_centres:
            voxel *= 1.25
            centres, means = voxel_means(scaled, vals, voxel)
        self.voxel = voxel
        self.centres = centres
        full_rank = np.linalg.matrix_rank(centres - centres.mean(axis=0)) == pts.shape[1]
        degree = 1 if self.kernel in ("thin_plate_spline", "cubic") and full_rank else 0
        kernel = self.kernel if degree == 1 or self.kernel not in ("thin_plate_spline", "cubic") else "linear"
        self._rbf = RBFInterpolator(
            centres, means, kernel=kernel, degree=degree, smoothing=self.smoothing, epsilon=1.0
        )

    @property
    def ndim(self) -> int:
        """Workspace dimension."""
        return int(self.scale.shape[0])

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Field values at metric points, clipped to [0, 1]. Shapes: ``(M, d) -> (M,)``."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, self.ndim)
        out = np.empty(len(pts))
        for lo in range(0, len(pts), 4096):
            out[lo : lo + 4096] = self._rbf(pts[lo : lo + 4096] / self.scale)
        return np.clip(out, 0.0, 1.0)
