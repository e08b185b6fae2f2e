"""Baselines that need no planner: the lawnmower survey, uniform random moves, one-step greedy.

* ``lawnmower``: the boustrophedon survey field teams run, parallel legs along the workspace's longer
  horizontal axis (a yo-yo in depth in 3-D), as many as fit the move budget; each waypoint is reached by a
  breadth-first shortest path of legal moves, so a leg broken by the mask resumes on its far side. When the
  survey is done, the next pass doubles the line density and flies only the new in-fill lines.
* ``random``: a uniform legal move from ``episode.rng``.
* ``greedy``: the legal move whose sensed locations score best by the objective under the current belief,
  with the GP mean in place of the true value (it never reads the truth); ties broken from ``episode.rng``.

Layer 10 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below; never a layer
above."""

from __future__ import annotations

from collections import deque

import numpy as np

from rlpomcp.base import MethodOptions
from rlpomcp.ipp import Episode, MovePolicy
from rlpomcp.methods import MethodSpec
from rlpomcp.records import Decision
from rlpomcp.world.lattice import Lattice


def _only_move(episode: Episode) -> np.ndarray:
    """Legal moves from the current pose; a pose with none is an error (a policy must move).

    Shapes: returns ``(k,)`` with ``k >= 1``.
    """
    legal = episode.legal_moves()
    if len(legal) == 0:
        raise ValueError(f"world {episode.world.name}: pose {episode.pose} has no legal move")
    return legal


def shortest_moves(lattice: Lattice, start: int, goal: int) -> list[int] | None:
    """Moves of a shortest legal path from ``start`` to ``goal`` (breadth-first); None if unreachable."""
    if start == goal:
        return []
    parent: dict[int, tuple[int, int]] = {start: (-1, -1)}
    queue = deque([start])
    trans = lattice.transitions
    while queue:
        pose = queue.popleft()
        for move, nxt in enumerate(trans[pose]):
            nxt = int(nxt)
            if nxt < 0 or nxt in parent:
                continue
            parent[nxt] = (pose, move)
            if nxt == goal:
                moves: list[int] = []
                while nxt != start:
                    nxt, move = parent[nxt]
                    moves.append(move)
                return moves[::-1]
            queue.append(nxt)
    return None


def survey_lines(breadth: int, length: int, per_step: int, budget: int) -> int:
    """Number of survey lines that fit the budget: the largest ``L`` with
    ``L * length * per_step + (L - 1) * breadth / L <= budget`` (at least 1).
    """
    lines = 1
    while lines < breadth:
        nxt = lines + 1
        if nxt * length * per_step + (nxt - 1) * breadth / nxt > budget:
            break
        lines = nxt
    return lines


def survey_waypoints(lattice: Lattice, start: int, lines: int) -> list[int]:
    """The lawnmower's waypoints (flat pose indices) for ``lines`` legs, in survey order.

    Legs run along the longer horizontal axis of the free poses' bounding box; across it the box is
    cut into ``lines`` equal strips and a leg runs down the middle of each (a survey's first line lies
    half a line spacing from the edge). The first leg is the one nearest the start, the sweep heads for
    the farther side and starts each leg from the end nearer the robot. In 3-D the depth index of
    successive waypoints on a leg follows a triangle wave between the shallowest and deepest layer.
    """
    free = lattice.free
    idx = np.argwhere(free)
    lo, hi = idx.min(axis=0), idx.max(axis=0)
    width = hi - lo + 1
    along = 0 if width[0] >= width[1] else 1
    cross = 1 - along
    breadth = int(width[cross])
    rows = sorted({int(lo[cross] + np.floor((k + 0.5) * breadth / lines)) for k in range(lines)})
    start_grid = np.array(np.unravel_index(start, free.shape))
    if abs(rows[-1] - start_grid[cross]) < abs(rows[0] - start_grid[cross]):
        rows = rows[::-1]
    forward = start_grid[along] - lo[along] <= hi[along] - start_grid[along]
    ndepth = free.shape[2] if free.ndim == 3 else 1
    period = max(2 * (ndepth - 1), 1)
    out: list[int] = []
    phase = 0
    for row in rows:
        cols = range(int(lo[along]), int(hi[along]) + 1)
        for col in cols if forward else reversed(cols):
            grid = [0] * free.ndim
            grid[along], grid[cross] = col, row
            if free.ndim == 3:
                k = phase % period
                grid[2] = k if k < ndepth else period - k
                phase += 1
            if free[tuple(grid)]:
                out.append(int(np.ravel_multi_index(tuple(grid), free.shape)))
        forward = not forward
    return out


class Lawnmower:
    """Boustrophedon survey over the free poses (see the module docstring)."""

    name = "lawnmower"

    def __init__(self) -> None:
        self._waypoints: deque[int] = deque()
        self._path: deque[int] = deque()
        self._visited: set[int] = set()
        self._lines = 1

    def reset(self, episode: Episode) -> None:
        """Lay out the first pass: as many lines as the move budget allows, from the start pose."""
        lattice = episode.world.lattice
        idx = np.argwhere(lattice.free)
        width = idx.max(axis=0) - idx.min(axis=0) + 1
        length, breadth = int(max(width[0], width[1])), int(min(width[0], width[1]))
        per_step = 2 if lattice.ndim == 3 else 1
        self._lines = survey_lines(breadth, length, per_step, episode.config.steps)
        self._waypoints = deque(survey_waypoints(lattice, episode.pose, self._lines))
        self._path = deque()
        self._visited = {episode.pose}

    def _next_pass(self, episode: Episode) -> None:
        """Start the next pass: twice as many lines (visited poses skipped), or afresh once all are flown."""
        lattice = episode.world.lattice
        breadth = int(np.ptp(np.argwhere(lattice.free)[:, :2], axis=0).min()) + 1
        if self._lines >= breadth:
            self._visited = {episode.pose}
        self._lines = min(2 * self._lines, breadth)
        self._waypoints = deque(survey_waypoints(lattice, episode.pose, self._lines))

    def _plan(self, episode: Episode) -> None:
        """Set ``_path`` to the moves towards the next unvisited, reachable waypoint."""
        lattice = episode.world.lattice
        for _ in range(8):
            while self._waypoints:
                goal = self._waypoints.popleft()
                if goal in self._visited:
                    continue
                path = shortest_moves(lattice, episode.pose, goal)
                if path:
                    self._path = deque(path)
                    return
            self._next_pass(episode)

    def act(self, episode: Episode) -> Decision:
        """The next move along the survey (one move per decision)."""
        legal = _only_move(episode)
        if not self._path:
            self._plan(episode)
        if not self._path:
            return Decision((int(legal[0]),))
        move = self._path.popleft()
        nxt = int(episode.world.lattice.transitions[episode.pose, move])
        if nxt < 0:
            self._path.clear()
            return Decision((int(legal[0]),))
        self._visited.add(nxt)
        return Decision((int(move),))


class RandomMoves:
    """Uniform random legal moves drawn from the episode's generator."""

    name = "random"

    def reset(self, episode: Episode) -> None:
        """Nothing to prepare: all randomness comes from ``episode.rng``."""

    def act(self, episode: Episode) -> Decision:
        """One uniformly drawn legal move."""
        legal = _only_move(episode)
        return Decision((int(episode.rng.choice(legal)),))


class Greedy:
    """Best one-step move by the objective under the belief (GP mean in place of the truth)."""

    name = "greedy"

    def reset(self, episode: Episode) -> None:
        """Nothing to prepare: the belief and the objective live on the episode."""

    def scores(self, episode: Episode) -> tuple[np.ndarray, np.ndarray]:
        """Legal moves and their predicted objective values. Shapes: returns ``(k,)``, ``(k,)``."""
        legal = _only_move(episode)
        best = episode.belief.best_mean() if episode.objective.uses_best else 0.0
        values = np.empty(len(legal))
        for i, move in enumerate(legal):
            locs = episode.world.move_locations(episode.pose, int(move))
            mean, var = episode.belief.predict(locs)
            values[i] = episode.objective.total(mean, var, best)
        return legal, values

    def act(self, episode: Episode) -> Decision:
        """The legal move of the highest predicted objective (ties drawn from ``episode.rng``)."""
        legal, values = self.scores(episode)
        top = np.flatnonzero(values >= values.max() - 1e-12 * max(1.0, abs(values.max())))
        return Decision((int(legal[episode.rng.choice(top)]),))


def make_lawnmower(options: MethodOptions) -> MovePolicy:
    """Factory registered as ``lawnmower``."""
    return Lawnmower()


def make_random(options: MethodOptions) -> MovePolicy:
    """Factory registered as ``random``."""
    return RandomMoves()


def make_greedy(options: MethodOptions) -> MovePolicy:
    """Factory registered as ``greedy``."""
    return Greedy()


#: The methods this module provides, registered in :data:`rlpomcp.methods.METHODS` through the
#: ``rlpomcp.methods`` entry point.
METHOD_SPECS: tuple[MethodSpec, ...] = (
    MethodSpec(
        "lawnmower",
        "Lawnmower",
        "baseline",
        "rlpomcp.baselines:make_lawnmower",
        "boustrophedon survey, as field teams run",
    ),
    MethodSpec("random", "Random", "baseline", "rlpomcp.baselines:make_random", "uniform random legal moves"),
    MethodSpec(
        "greedy", "Greedy", "baseline", "rlpomcp.baselines:make_greedy", "best one-step move by the objective"
    ),
)
