"""A local planning belief for camera worlds whose lengthscale is at most about one footprint.

At such lengthscales (``bay-camera:srtm``) the binned belief (:mod:`rlpomcp.belief.summary`) averages away
the pixel-scale structure EI and PI look for, so :class:`LocalBelief` keeps the real data exact and makes
the fantasies local. A *cell* is a pose's footprint (:class:`CellTable` maps each edge to its cell and its
four neighbours); a cell's mean is the full GP's, its covariance a GP on the samples within
:data:`LOCAL_RADIUS` lengthscales, recomputed only when a sample lands within :data:`SIG_RADIUS`
lengthscales. A simulated move conditions its own cell exactly and reaches its neighbours through their
:data:`STRIP_POINTS` nearest points (:func:`rlpomcp.planner._kernels.local_variance`); farther fantasies
are neglected. Mean observations only. Why this is accurate enough: docs/design/planner.md ("The local
belief")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlpomcp.belief.gp import GPBelief, SEKernel
from rlpomcp.planner import _kernels
from rlpomcp.planner.rows import EdgeTable

#: Samples within this many lengthscales of a cell's points condition its local posterior.
LOCAL_RADIUS = 4.0
#: A cell is recomputed when a sample lands within this many lengthscales (its mean is the full GP's,
#: so this bounds how stale it may get: the effect of samples beyond it, ~1e-3 of the signal s.d.).
SIG_RADIUS = 5.0
#: Self-fantasy counts told apart per cell (the last one stands for any more).
LOCAL_FANTASIES = 4
#: Points of each neighbour through which its fantasy conditions a cell (the ones nearest to it).
STRIP_POINTS = 10


@dataclass(eq=False)
class CellTable:
    """The distinct point sets the edges of an :class:`EdgeTable` sense, and their neighbours.

    Attributes:
        edge_cell: cell of each edge, -1 if illegal. Shape ``(P * A,)``.
        cell_px: the table's location indices of each cell's points, in the order of the cell's first
            edge. Shape ``(C, k)``.
        nbr: the cells one lattice spacing away along each of the first two axes (-x, +x, -y, +y),
            -1 where none. Shape ``(C, 4)``.
        strip: the ``s`` points of each neighbour nearest to the cell (its fantasies condition the cell
            through them), -1 where no neighbour. Shape ``(C, 4, s)``.
    """

    edge_cell: np.ndarray
    cell_px: np.ndarray
    nbr: np.ndarray
    strip: np.ndarray

    @classmethod
    def build(cls, table: EdgeTable, spacing: np.ndarray) -> CellTable:
        """Group the legal edges by the set of locations they sense; neighbours ``spacing`` apart."""
        legal = np.flatnonzero(table.edge_loc[:, 0] >= 0)
        rows = np.sort(table.edge_loc[legal], axis=1)
        _, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
        edge_cell = np.full(len(table.edge_loc), -1, dtype=np.int64)
        edge_cell[legal] = inverse.reshape(-1)
        cell_px = np.ascontiguousarray(table.edge_loc[legal[first]])
        C, k = cell_px.shape
        pts = table.loc_xyz[cell_px]  # (C, k, d)
        centre = pts.mean(1)
        d = centre.shape[1]
        spacing = np.broadcast_to(np.asarray(spacing, np.float64), (d,))
        keys = {tuple(np.round(c / 1e-6).astype(np.int64)): i for i, c in enumerate(centre)}
        nbr = np.full((C, 4), -1, dtype=np.int64)
        s = min(k, STRIP_POINTS)
        strip = np.full((C, 4, s), -1, dtype=np.int64)
        lo, hi = pts.min(1), pts.max(1)
        for b, (axis, sign) in enumerate([(0, -1), (0, 1), (1, -1), (1, 1)][: 2 * min(d, 2)]):
            step = np.zeros(d)
            step[axis] = sign * spacing[axis]
            for c in range(C):
                other = keys.get(tuple(np.round((centre[c] + step) / 1e-6).astype(np.int64)))
                if other is None:
                    continue
                nbr[c, b] = other
                gap = np.maximum(np.maximum(lo[c] - pts[other], pts[other] - hi[c]), 0.0)
                near = np.argsort(np.sum(gap * gap, 1), kind="stable")[:s]
                strip[c, b] = cell_px[other, near]
        return cls(edge_cell, cell_px, nbr, strip)

    @property
    def n_cells(self) -> int:
        """Number of cells."""
        return int(self.cell_px.shape[0])


def merge_duplicates(
    X: np.ndarray, y: np.ndarray, alpha: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Samples at one location merged: their mean, count (one observation of ``noise / count``) and
    summed ``alpha`` (the mean weights).

    Shapes: ``X (n, d)``, ``y``/``alpha (n,)`` -> ``(u, d)``, ``(u,)``, ``(u,)`` int64, ``(u,)``.
    """
    keys = np.round(np.asarray(X, np.float64) / 1e-9).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    count = np.bincount(inverse, minlength=len(first))
    mean = np.bincount(inverse, weights=y, minlength=len(first)) / count
    a = np.bincount(inverse, weights=alpha, minlength=len(first))
    return np.ascontiguousarray(X[first], dtype=np.float64), mean, count.astype(np.int64), a


def reachable_cells(transitions: np.ndarray, edge_cell: np.ndarray, root: int, depth: int) -> np.ndarray:
    """Cells of every legal edge leaving a pose within ``depth - 1`` moves of ``root``. Shape ``(q,)``."""
    P, A = transitions.shape
    seen = np.zeros(P, dtype=bool)
    seen[root] = True
    frontier = np.array([root])
    for _ in range(max(depth - 1, 0)):
        nxt = transitions[frontier].reshape(-1)
        nxt = np.unique(nxt[nxt >= 0])
        nxt = nxt[~seen[nxt]]
        if len(nxt) == 0:
            break
        seen[nxt] = True
        frontier = nxt
    poses = np.flatnonzero(seen)
    cells = edge_cell[(poses[:, None] * A + np.arange(A)).reshape(-1)]
    return np.unique(cells[cells >= 0])


class LocalBelief:
    """Per-cell posterior of one world's cells for one belief, kept across plans (module docstring).

    The arrays are :class:`~rlpomcp.planner._kernels.LocalArrays`' (shapes there).
    """

    def __init__(self, cells: CellTable) -> None:
        self.cells = cells
        C, k = cells.cell_px.shape
        npt = k + 4 * cells.strip.shape[2]
        self.cell_mu = np.zeros((C, k))
        self.cell_best = np.zeros(C)
        self.patch = np.zeros((C, npt, npt))
        self.version = np.zeros(C, dtype=np.int64)
        self.entry_var = np.zeros((C, LOCAL_FANTASIES, 16, k))
        self.entry_ver = np.full((C, LOCAL_FANTASIES, 16), -1, dtype=np.int64)
        self.sig = np.full(C, -1, dtype=np.int64)
        self.count = np.zeros(C, dtype=np.int64)
        self.theta = np.zeros(3)
        self._belief: GPBelief | None = None
        self._key: tuple[int, SEKernel] | None = None
        self._n = 0
        self.recomputed = 0

    def update(self, belief: GPBelief, table: EdgeTable, loc_w: np.ndarray, cells: np.ndarray) -> int:
        """Bring ``cells`` up to date with ``belief``; returns how many were recomputed."""
        # Held by reference (as RowCache does), so a new belief never passes for the old one.
        key = (belief.generation, belief.kernel)
        if belief is not self._belief or key != self._key or belief.n < self._n:
            self.sig.fill(-1)
            self._belief, self._key = belief, key
        self._n = belief.n
        kern = belief.kernel
        self.theta[:] = (kern.signal_var, kern.noise_var, belief.prior_mean)
        inv_ls = 1.0 / kern.scales(belief.dim)
        Xd, yd, nd, ad = merge_duplicates(belief.X, belief.y, belief.alpha)
        done = _kernels.cell_posteriors(
            np.ascontiguousarray(cells, dtype=np.int64),
            self.cells.cell_px,
            self.cells.strip,
            table.loc_xyz,
            loc_w,
            Xd,
            yd,
            nd,
            ad,
            self.theta,
            inv_ls,
            LOCAL_RADIUS,
            SIG_RADIUS,
            self.cell_mu,
            self.cell_best,
            self.patch,
            self.version,
            self.sig,
        )
        self.recomputed += int(done)
        return int(done)

    def arrays(self, depth: int) -> _kernels.LocalArrays:
        """The compiled search's view (the fantasy counts are zero between simulations)."""
        self.count.fill(0)
        return _kernels.LocalArrays(
            self.cells.edge_cell,
            self.cells.nbr,
            self.cell_mu,
            self.cell_best,
            self.patch,
            self.version,
            self.entry_var,
            self.entry_ver,
            self.count,
            np.zeros(max(depth, 1), dtype=np.int64),
            np.zeros(1, dtype=np.int64),
            self.theta,
        )

    def variance(self, cell: int, fantasies: int, neighbours: int = 0) -> np.ndarray:
        """The variance of ``cell``'s points after ``fantasies`` of itself and one of each neighbour in the
        bit mask ``neighbours`` (what the search reads). Shape ``(k,)``."""
        j = min(int(fantasies), LOCAL_FANTASIES - 1)
        return _kernels.local_variance(int(cell), j, int(neighbours), self.arrays(1)).copy()


def local_applies(kernel: SEKernel, dim: int, spacing: np.ndarray, max_fraction: float) -> bool:
    """Whether every lengthscale is at most ``max_fraction`` of the lattice spacing (where neglecting the
    other cells' fantasies is small)."""
    return bool(np.all(kernel.scales(dim) <= max_fraction * np.min(spacing)))
