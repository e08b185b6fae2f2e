"""The pose lattice: regular grid of poses in metres, its moves, and a mask of poses that may be entered.

Poses are addressed by a flat integer index (``np.ravel_multi_index`` of the grid index), so that tree
keys and transition tables are plain integers. Axes are ``(x, y)`` in 2-D and ``(x, y, z)`` in 3-D with
``z`` the depth in metres, positive down.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: The 6 moves in 3-D: up (shallower), down (deeper), left, right, forward, back.
MOVES_3D = np.array([[0, 0, -1], [0, 0, 1], [-1, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0]], dtype=np.int64)
MOVE_NAMES_3D = ("up", "down", "left", "right", "forward", "back")
#: The 4 moves in 2-D: left, right, forward, back.
MOVES_2D = np.array([[-1, 0], [1, 0], [0, 1], [0, -1]], dtype=np.int64)
MOVE_NAMES_2D = ("left", "right", "forward", "back")


@dataclass(frozen=True, eq=False)
class Lattice:
    """A regular grid of poses with a free-space mask.

    Attributes:
        origin: metric position of grid index ``(0, ..., 0)``. Shape ``(d,)``.
        spacing: metres between neighbouring poses along each axis. Shape ``(d,)``.
        free: ``True`` where a pose may be entered. Shape ``grid shape`` (``(nx, ny)`` or ``(nx, ny, nz)``).
    """

    origin: np.ndarray
    spacing: np.ndarray
    free: np.ndarray
    moves: np.ndarray = field(init=False)
    move_names: tuple[str, ...] = field(init=False)
    transitions: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        free = np.asarray(self.free, dtype=bool)
        d = free.ndim
        if d not in (2, 3):
            raise ValueError(f"a lattice is 2-D or 3-D, got a mask of {d} dimensions")
        object.__setattr__(self, "free", free)
        object.__setattr__(self, "origin", np.asarray(self.origin, dtype=np.float64).reshape(d))
        spacing = np.broadcast_to(np.asarray(self.spacing, np.float64), (d,)).copy()
        object.__setattr__(self, "spacing", spacing)
        object.__setattr__(self, "moves", MOVES_3D if d == 3 else MOVES_2D)
        object.__setattr__(self, "move_names", MOVE_NAMES_3D if d == 3 else MOVE_NAMES_2D)
        object.__setattr__(self, "transitions", self._build_transitions())

    @property
    def ndim(self) -> int:
        """2 or 3."""
        return self.free.ndim

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape."""
        return self.free.shape

    @property
    def n_poses(self) -> int:
        """Number of grid poses, free or not."""
        return int(self.free.size)

    @property
    def n_moves(self) -> int:
        """|A|: 6 in 3-D, 4 in 2-D."""
        return int(self.moves.shape[0])

    def _build_transitions(self) -> np.ndarray:
        """Next pose index for every (pose, move); -1 where the move leaves the grid or enters a masked pose.

        Shapes: returns ``(n_poses, n_moves)`` int64.
        """
        grid = np.stack(np.unravel_index(np.arange(self.free.size), self.free.shape), axis=1)
        out = np.full((self.free.size, len(self.moves)), -1, dtype=np.int64)
        shape = np.array(self.free.shape)
        flat_free = self.free.ravel()
        for a, delta in enumerate(self.moves):
            nxt = grid + delta
            inside = np.all((nxt >= 0) & (nxt < shape), axis=1)
            idx = np.full(len(grid), -1, dtype=np.int64)
            idx[inside] = np.ravel_multi_index(tuple(nxt[inside].T), self.free.shape)
            ok = inside & flat_free & (idx >= 0)
            ok[inside] &= flat_free[idx[inside]]
            out[ok, a] = idx[ok]
        out[~flat_free] = -1
        return out

    def positions(self, idx: np.ndarray | int | None = None) -> np.ndarray:
        """Metric positions of pose indices (all poses when ``idx`` is None).

        Shapes: ``idx`` ``(M,)`` -> ``(M, d)``; a scalar index gives ``(d,)``.
        """
        if idx is None:
            idx = np.arange(self.n_poses)
        grid = np.stack(np.unravel_index(np.asarray(idx), self.free.shape), axis=-1)
        return self.origin + grid * self.spacing

    def free_indices(self) -> np.ndarray:
        """Flat indices of the poses that may be entered. Shape ``(n_free,)``."""
        return np.flatnonzero(self.free.ravel())

    def legal_moves(self, pose: int) -> np.ndarray:
        """Move indices that keep the robot inside the grid and out of masked poses. Shape ``(k,)``."""
        return np.flatnonzero(self.transitions[pose] >= 0)

    def step(self, pose: int, move: int) -> int:
        """Pose reached by ``move`` from ``pose``; raises ValueError on an illegal move."""
        nxt = int(self.transitions[pose, move])
        if nxt < 0:
            raise ValueError(f"move {self.move_names[move]!r} from pose {pose} is not legal")
        return nxt

    def nearest_free(self, point: np.ndarray) -> int:
        """Free pose nearest to a metric point (used to place the start pose)."""
        free = self.free_indices()
        d2 = np.sum((self.positions(free) - np.asarray(point)) ** 2, axis=1)
        return int(free[np.argmin(d2)])

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Whether metric points lie inside the grid's bounding box. Shapes: ``(M, d)`` -> ``(M,)``."""
        lo = self.origin - 1e-9
        hi = self.origin + (np.array(self.shape) - 1) * self.spacing + 1e-9
        return np.all((points >= lo) & (points <= hi), axis=1)
