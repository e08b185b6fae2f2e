"""A binned GP belief for planning only: each cell's samples become one averaged pseudo-observation.

A camera move senses a whole footprint of nearly redundant pixels, so an exact fantasy is a rank-25 update
against a belief of about a thousand samples. :class:`BinnedBelief` bins the samples on a grid of ``cell``
metres centred on the lattice poses; a bin of ``c`` samples becomes one pseudo-observation at their
centroid with their mean value and noise ``noise / c + delta_b``, where ``delta_b``
(:func:`aggregation_variance`) is the prior variance of standing the cell's average in for the field at its
centroid. It is rebuilt from the exact belief at every plan and never replaces it: the episode scores and
updates the exact belief. The same binning summarises the planner's simulated moves
(:mod:`rlpomcp.planner.rows`). When it is chosen and what it costs: docs/design/planner.md ("Planning
beliefs")."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_triangular

from rlpomcp.belief.gp import GPBelief, SEKernel


def bin_keys(points: np.ndarray, origin: np.ndarray, cell: np.ndarray) -> np.ndarray:
    """Integer bin of each point on the grid of ``cell`` metres centred on ``origin + i * cell``.

    Shapes: ``points`` ``(n, d)``, ``origin`` and ``cell`` ``(d,)`` -> ``(n, d)`` int64.
    """
    return np.floor((np.asarray(points, np.float64) - origin) / cell + 0.5).astype(np.int64)


def group(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Group rows with equal keys, in order of first appearance.

    Shapes: ``keys`` ``(n, d)`` -> ``label`` ``(n,)`` group of each row, ``members`` ``(G, g_max)`` row
    indices of each group padded with -1, ``counts`` ``(G,)``.
    """
    _, first, label = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    label = label.reshape(-1)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    label = rank[label]
    counts = np.bincount(label, minlength=len(first))
    members = np.full((len(first), int(counts.max())), -1, dtype=np.int64)
    sort = np.argsort(label, kind="stable")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(label)) - np.repeat(starts, counts)
    members[label[sort], slot] = sort
    return label, members, counts


def aggregation_variance(points: np.ndarray, members: np.ndarray, kernel: SEKernel) -> np.ndarray:
    """``Var(mean_i f(x_i) - f(centroid))`` of each group under the prior (0 for a single point).

    Shapes: ``points`` ``(n, d)``, ``members`` ``(G, g)`` row indices padded with -1 -> ``(G,)``.
    """
    valid = members >= 0
    counts = valid.sum(1)
    pts = points[np.where(valid, members, 0)]  # (G, g, d)
    inv_ls = 1.0 / kernel.scales(points.shape[1])
    centroid = (pts * valid[..., None]).sum(1) / counts[:, None]
    a = pts * inv_ls
    c = centroid * inv_ls
    pair = np.exp(-0.5 * np.sum((a[:, :, None, :] - a[:, None, :, :]) ** 2, -1))
    pair = pair * (valid[:, :, None] & valid[:, None, :])
    cross = np.exp(-0.5 * np.sum((a - c[:, None, :]) ** 2, -1)) * valid
    mean_pair = pair.sum((1, 2)) / counts**2
    mean_cross = cross.sum(1) / counts
    return np.maximum(kernel.signal_var * (mean_pair - 2.0 * mean_cross + 1.0), 0.0)


@dataclass(eq=False)
class BinnedBelief:
    """GP posterior over binned pseudo-observations (module docstring): what the planner reads.

    It has the arrays of :class:`~rlpomcp.belief.gp.GPBelief` that the planner uses (``X``, ``L``,
    ``beta``, ``kernel``, ``prior_mean``), with ``L L^T = k(X, X) + diag(noise)``.

    Shapes: ``X`` ``(B, d)``, ``y`` ``(B,)`` bin means, ``noise`` ``(B,)``, ``counts`` ``(B,)``.
    """

    kernel: SEKernel
    dim: int
    prior_mean: float
    X: np.ndarray
    y: np.ndarray
    noise: np.ndarray
    counts: np.ndarray
    L: np.ndarray = field(repr=False)
    beta: np.ndarray = field(repr=False)
    generation: int = 0
    n_fantasies: int = 0

    @property
    def n(self) -> int:
        """Number of pseudo-observations."""
        return int(self.y.shape[0])

    @classmethod
    def from_belief(cls, belief: GPBelief, origin: np.ndarray, cell: np.ndarray) -> BinnedBelief:
        """Bin ``belief``'s samples on the grid ``(origin, cell)``. Shapes: ``origin``, ``cell`` ``(d,)``."""
        kernel = belief.kernel
        X = np.asarray(belief.X, np.float64)
        _, members, counts = group(bin_keys(X, origin, cell))
        valid = members >= 0
        idx = np.where(valid, members, 0)
        Xb = (X[idx] * valid[..., None]).sum(1) / counts[:, None]
        yb = (belief.y[idx] * valid).sum(1) / counts
        noise = kernel.noise_var / counts + aggregation_variance(X, members, kernel)
        L = np.linalg.cholesky(kernel(Xb, Xb) + np.diag(noise))
        beta = solve_triangular(L, yb - belief.prior_mean, lower=True)
        return cls(kernel, belief.dim, belief.prior_mean, Xb, yb, noise, counts, L, beta, belief.generation)

    def predict(self, Xq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and (noise-free) variance. Shapes: ``(m, d) -> (m,), (m,)``."""
        Xq = np.atleast_2d(np.asarray(Xq, np.float64))
        v = solve_triangular(self.L, self.kernel(self.X, Xq), lower=True)
        return self.prior_mean + v.T @ self.beta, np.maximum(self.kernel.signal_var - np.sum(v * v, 0), 0.0)

    def best_mean(self) -> float:
        """``max mu`` over the bin centroids (the summary's analogue of ``GPBelief.best_mean``)."""
        return float(np.max(self.predict(self.X)[0]))
