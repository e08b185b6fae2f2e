"""What the planner caches between generator calls: the sensed locations of every edge, and kernel rows.

* :class:`EdgeTable` -- the locations sensed by each legal ``(pose, move)`` edge of a world, deduplicated
  (with along-path sensing, neighbouring edges share points), built once per world from
  ``world.move_locations``. Translation-invariant sensors (all of :mod:`rlpomcp.world.sensors`) are
  detected and built vectorised; any other sensor is asked edge by edge.
* :class:`RowCache` -- for each location the planner has touched, the row ``L^-1 k(X, u)`` against the
  belief's samples, extended lazily as the belief grows (the compiled loop does the arithmetic, see
  :mod:`rlpomcp.planner._kernels`). It is tied to one belief object and its ``generation``; a new belief
  or a refit starts it afresh.
* :class:`SummaryTable` -- the same edges with each edge's locations binned into cells
  (:mod:`rlpomcp.belief.summary`): one location per cell at the centroid, weighted by its point count,
  for the planner's ``belief="binned"`` mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rlpomcp.belief.gp import GPBelief, SEKernel
from rlpomcp.belief.summary import BinnedBelief, aggregation_variance, bin_keys
from rlpomcp.world.base import World


@dataclass(eq=False)
class EdgeTable:
    """Sensed locations per edge of one world.

    Attributes:
        transitions: next pose per (pose, move), -1 if illegal. Shape ``(P, A)``.
        edge_loc: location index of each sensed point of edge ``pose * A + move``, -1 if illegal.
            Shape ``(P * A, k)`` int64.
        loc_xyz: the distinct sensed locations in metres. Shape ``(U, d)``.
    """

    transitions: np.ndarray
    edge_loc: np.ndarray
    loc_xyz: np.ndarray

    @property
    def k(self) -> int:
        """Locations sensed per move."""
        return int(self.edge_loc.shape[1])

    @classmethod
    def build(cls, world: World) -> EdgeTable:
        """Enumerate every legal edge's sensed locations and deduplicate them."""
        lat = world.lattice
        trans = np.ascontiguousarray(lat.transitions, dtype=np.int64)
        P, A = trans.shape
        pos = lat.positions()
        legal = np.argwhere(trans >= 0)
        if len(legal) == 0:
            raise ValueError(f"world {world.name}: the lattice has no legal move")
        first = world.move_locations(int(legal[0, 0]), int(legal[0, 1]))
        k, d = first.shape
        locs = np.full((P, A, k, d), np.nan)
        offsets = _translation_offsets(world, legal, pos, k)
        if offsets is not None:
            locs[legal[:, 0], legal[:, 1]] = pos[legal[:, 0]][:, None, :] + offsets[legal[:, 1]]
        else:
            for p, a in legal:
                locs[p, a] = world.move_locations(int(p), int(a))
        flat = locs[legal[:, 0], legal[:, 1]].reshape(-1, d)
        keys = np.round(flat / 1e-6).astype(np.int64)
        _, first_idx, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        edge_loc = np.full((P * A, k), -1, dtype=np.int64)
        edge_loc[legal[:, 0] * A + legal[:, 1]] = inverse.reshape(-1, k)
        return cls(trans, edge_loc, np.ascontiguousarray(flat[first_idx]))


#: Noise variance, in units of the signal variance, of the padding location of an edge with fewer cells.
_PAD_NOISE = 1e6


@dataclass(eq=False)
class SummaryTable:
    """An :class:`EdgeTable` whose locations are cells: each edge senses ``q`` cell centroids.

    ``table.loc_xyz`` holds the ``U_c`` cell centroids (a move conditions on its cells, see
    :func:`rlpomcp.planner._kernels.generate_binned`) followed by the sub-cell centroids it is scored at.
    An edge whose points fall in fewer than ``q`` cells (a sensor that is not translation invariant) is
    padded with one location of weight 0 and a noise of ``1e6`` signal variances, which simulates nothing.

    Attributes:
        table: the cell-level edge table. ``edge_loc`` ``(P * A, q)``, ``loc_xyz`` ``(U_c + U_s, d)``.
        weight: points of the exact table in each location (0 for a padding). Shape ``(U_c + U_s,)``.
        members: exact location indices of each location, padded with -1. Shape ``(U_c + U_s, g)``.
        points: the exact table's locations. Shape ``(U, d)``.
        edge_px: each edge's scored points (the centroids of its ``cell / score_split`` sub-cells) as
            locations of ``table`` (-1 if illegal). Shape ``(P * A, q_s)``.
        px_cell: position in the edge's cell list of each scored point's cell. Shape ``(P * A, q_s)``.
    """

    table: EdgeTable
    weight: np.ndarray
    members: np.ndarray
    points: np.ndarray
    edge_px: np.ndarray
    px_cell: np.ndarray

    @classmethod
    def build(
        cls, exact: EdgeTable, origin: np.ndarray, cell: np.ndarray, score_split: int = 3
    ) -> SummaryTable:
        """Bin each edge's sensed locations on the grid ``(origin, cell)`` (its fantasies) and on the grid
        ``cell / score_split`` nested in it (the points its reward is scored at, weighted by their counts).

        Shapes: ``origin`` and ``cell`` ``(d,)``. ``score_split`` must be odd (nested grids).
        """
        if score_split < 1 or score_split % 2 == 0:
            raise ValueError(f"score_split={score_split} must be an odd number >= 1")
        E, k = exact.edge_loc.shape
        c_loc, c_xyz, c_w, c_mem = _cells(exact, origin, cell)
        f_loc, f_xyz, f_w, f_mem = _cells(exact, origin, cell / score_split)
        U_c = len(c_xyz)
        legal = exact.edge_loc[:, 0] >= 0
        # The cell (position in the edge's cell list) of each scored point: the one sharing its coarse key.
        kf = bin_keys(f_xyz, origin, cell)[np.maximum(f_loc, 0)]  # (E, q_s, d)
        kc = bin_keys(c_xyz, origin, cell)[np.maximum(c_loc, 0)]  # (E, q, d)
        px_cell = np.argmax(np.all(kf[:, :, None, :] == kc[:, None, :, :], axis=-1), axis=-1)
        px_cell[~legal] = 0
        g = max(c_mem.shape[1], f_mem.shape[1])
        members = np.full((U_c + len(f_xyz), g), -1, dtype=np.int64)
        members[:U_c, : c_mem.shape[1]] = c_mem
        members[U_c:, : f_mem.shape[1]] = f_mem
        edge_px = np.where(f_loc >= 0, f_loc + U_c, -1)
        xyz = np.ascontiguousarray(np.vstack([c_xyz, f_xyz]))
        table = EdgeTable(exact.transitions, c_loc, xyz)
        weight = np.concatenate([c_w, f_w])
        return cls(table, weight, members, exact.loc_xyz, edge_px, px_cell.astype(np.int64))

    def noise(self, kernel: SEKernel) -> np.ndarray:
        """Noise variance of each cell location: ``noise / count + aggregation variance``. Shape ``(U,)``."""
        real = self.weight > 0
        out = np.full(len(self.weight), _PAD_NOISE * kernel.signal_var)
        delta = aggregation_variance(self.points, self.members[real], kernel)
        out[real] = kernel.noise_var / self.weight[real] + delta
        return out


def _cells(
    exact: EdgeTable, origin: np.ndarray, cell: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each legal edge's sensed locations binned on the grid ``(origin, cell)``, cells deduplicated.

    Shapes: returns ``edge_loc`` ``(P * A, q)`` (-1 if illegal; a padding location of weight 0 where an
    edge has fewer than ``q`` cells), ``centroid`` ``(C, d)``, ``weight`` ``(C,)``, ``members`` ``(C, g)``.
    """
    E, k = exact.edge_loc.shape
    legal = np.flatnonzero(exact.edge_loc[:, 0] >= 0)
    locs = exact.edge_loc[legal]  # (El, k)
    keys = bin_keys(exact.loc_xyz, origin, cell)[locs]  # (El, k, d)
    edge_id = np.repeat(np.arange(len(legal)), k)
    rows = np.column_stack([edge_id, keys.reshape(len(legal) * k, -1)])
    _, first, grp = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    grp = grp.reshape(-1)
    # Members of each (edge, cell) group, sorted, padded with -1 (deduplicated across edges below).
    counts = np.bincount(grp)
    g_max = int(counts.max())
    order = np.lexsort((locs.reshape(-1), grp))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(order)) - np.repeat(starts, counts)
    members = np.full((len(counts), g_max), -1, dtype=np.int64)
    members[grp[order], slot] = locs.reshape(-1)[order]
    uniq, cell_of_group = np.unique(members, axis=0, return_inverse=True)
    cell_of_group = cell_of_group.reshape(-1)
    # Each edge's cells in order of first appearance among its points.
    group_edge = edge_id[first]
    per_edge = np.bincount(group_edge, minlength=len(legal))
    q = int(per_edge.max())
    valid = uniq >= 0
    centroid = (exact.loc_xyz[np.where(valid, uniq, 0)] * valid[..., None]).sum(1) / valid.sum(1)[:, None]
    weight = valid.sum(1).astype(np.float64)
    pad = len(uniq)
    if np.any(per_edge < q):
        centroid = np.vstack([centroid, exact.loc_xyz[:1]])
        weight = np.append(weight, 0.0)
        uniq = np.vstack([uniq, np.full((1, g_max), -1, dtype=np.int64)])
    edge_loc = np.full((E, q), -1, dtype=np.int64)
    sub = np.full((len(legal), q), pad, dtype=np.int64)
    by_first = np.lexsort((first, group_edge))
    gstart = np.concatenate([[0], np.cumsum(per_edge)[:-1]])
    gslot = np.arange(len(by_first)) - np.repeat(gstart, per_edge)
    sub[group_edge[by_first], gslot] = cell_of_group[by_first]
    edge_loc[legal] = sub
    return edge_loc, np.ascontiguousarray(centroid), weight, uniq


def _translation_offsets(world: World, legal: np.ndarray, pos: np.ndarray, k: int) -> np.ndarray | None:
    """Per-move offsets of the sensed points from the start pose, if the sensor is translation invariant.

    Checked on up to 16 random edges per move. Shapes: returns ``(A, k, d)`` or None.
    """
    A = world.lattice.n_moves
    rng = np.random.default_rng(0)
    offsets = np.zeros((A, k, pos.shape[1]))
    for a in range(A):
        rows = legal[legal[:, 1] == a, 0]
        if len(rows) == 0:
            continue
        picks = np.concatenate([rows[:1], rng.choice(rows, size=min(15, len(rows)), replace=False)])
        offsets[a] = world.move_locations(int(picks[0]), a) - pos[picks[0]]
        for p in picks[1:]:
            got = world.move_locations(int(p), a)
            if got.shape != (k, pos.shape[1]) or not np.allclose(got, pos[p] + offsets[a], rtol=0, atol=1e-9):
                return None
    return offsets


class RowCache:
    """Cached kernel rows ``L^-1 k(X, u)`` for the locations of one :class:`EdgeTable`, for one belief.

    Shapes: ``V`` ``(slots, n_cap)``; ``V_len``, ``pmu``, ``pvar``, ``pstamp`` ``(slots,)``;
    ``slot_of`` ``(U,)``; ``ctr`` ``[slots used, plan id]``.
    """

    def __init__(self, n_locations: int) -> None:
        self.n_locations = int(n_locations)
        self.slot_of = np.full(self.n_locations, -1, dtype=np.int64)
        self.ctr = np.zeros(2, dtype=np.int64)
        self.V = np.empty((0, 0))
        self.V_len = np.zeros(0, dtype=np.int64)
        self.pmu = np.zeros(0)
        self.pvar = np.zeros(0)
        self.pstamp = np.zeros(0, dtype=np.int64)
        self._belief: GPBelief | BinnedBelief | None = None
        self._generation = -1
        self._n_seen = 0
        self._last_row: np.ndarray | None = None

    @property
    def slots_used(self) -> int:
        """Locations with a cached row."""
        return int(self.ctr[0])

    @property
    def nbytes(self) -> int:
        """Bytes held by the row storage."""
        return int(self.V.nbytes)

    def prepare(self, belief: GPBelief | BinnedBelief, new_locations: int) -> None:
        """Make the cache valid for ``belief`` with room for ``new_locations`` more rows; start a plan."""
        if (
            belief is not self._belief
            or belief.generation != self._generation
            or belief.n < self._n_seen
            or (self._last_row is not None and not np.array_equal(belief.X[self._n_seen - 1], self._last_row))
        ):
            self.slot_of.fill(-1)
            self.ctr[0] = 0
            self._belief, self._generation = belief, belief.generation
        if belief.n_fantasies:
            self._belief = None
        self._n_seen = belief.n
        self._last_row = belief.X[-1].copy() if belief.n else None
        need_slots = min(self.slots_used + int(new_locations), self.n_locations)
        need_n = belief.n
        slots, n_cap = self.V.shape
        if need_slots > slots or need_n > n_cap:
            new_slots = max(need_slots, min(self.n_locations, 2 * slots)) if need_slots > slots else slots
            new_cap = max(need_n, 2 * n_cap, 64) if need_n > n_cap else n_cap
            V = np.empty((new_slots, new_cap))
            used = self.slots_used
            V[:used, :n_cap] = self.V[:used]
            self.V = V
            self.V_len = _grow(self.V_len, new_slots, 0)
            self.pmu = _grow(self.pmu, new_slots, 0.0)
            self.pvar = _grow(self.pvar, new_slots, 0.0)
            self.pstamp = _grow(self.pstamp, new_slots, -1)
        self.ctr[1] += 1


def _grow(a: np.ndarray, size: int, fill: float) -> np.ndarray:
    out = np.full(size, fill, dtype=a.dtype)
    out[: len(a)] = a
    return out
