"""POMCP over the GP belief: UCB1 tree search with fantasy conditioning, then t-test plan commitment.

Silver & Veness, "Monte-Carlo Planning in Large POMDPs", NeurIPS 2010 (POMCP); plan commitment by
Welch's t-test from Denniston et al., ICRA 2021 (see :mod:`rlpomcp.planner.ttest`).

A simulated move senses the edge's locations; its reward is the objective there under the belief
conditioned on the simulation's earlier fantasised observations, and its observations are the posterior
mean (the default) or a posterior-predictive draw (``observations="sample"``), so the tree branches on
moves only. UCB1 runs over legal moves (unvisited first, in move order), a new node gets a uniformly random
legal rollout to depth ``min(max_depth, remaining steps)``, and every simulated move is one generator call.
The UCB constant is ``exploration`` times the spread of this plan's returns. The planner never reads the
truth. ``POMCPConfig.belief`` picks the planning belief (``exact``, ``binned``, ``local`` or ``auto``, the
default: exact unless a move senses more than :data:`AUTO_BINNED_POINTS` points); why, and the measured
effect on decisions: ``docs/design/planner.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from rlpomcp.belief.summary import BinnedBelief
from rlpomcp.errors import UsageError
from rlpomcp.planner import _kernels
from rlpomcp.planner.local import CellTable, LocalBelief, local_applies, reachable_cells
from rlpomcp.planner.params import PlannerParams
from rlpomcp.planner.rows import EdgeTable, RowCache, SummaryTable
from rlpomcp.planner.ttest import Commitment, SearchTree, commit_moves
from rlpomcp.records import Decision
from rlpomcp.registry import choose

if TYPE_CHECKING:
    from rlpomcp.ipp import Episode
    from rlpomcp.world.base import World

OBSERVATIONS = ("mean", "sample")
BELIEFS = ("auto", "exact", "binned", "local")
#: ``belief="auto"`` plans on the binned belief when a move senses more points than this.
AUTO_BINNED_POINTS = 8
#: ``belief="auto"`` plans a camera world on the local belief (else binned) when every lengthscale is at
#: most this fraction of the lattice spacing and observations are the posterior mean.
AUTO_LOCAL_FRACTION = 1.0
#: Sub-cells per cell side of the binned belief: its samples and a move's scored points are binned at
#: ``cell / SCORE_SPLIT``, a move's fantasies at ``cell``.
SCORE_SPLIT = 3
#: Placeholders the kernel takes where a plan uses no pixel table or no local belief (never written to).
_NO_PIXELS = _kernels.PixelArrays(np.zeros((1, 0), np.int64), np.zeros((1, 0), np.int64))
_I1, _F1 = np.zeros(1, np.int64), np.zeros(1)
_NO_LOCAL = _kernels.LocalArrays(
    np.zeros(0, np.int64), np.zeros((1, 4), np.int64), np.zeros((1, 1)), _F1, np.zeros((1, 1, 1)),
    _I1, np.zeros((1, 1, 1, 1)), np.zeros((1, 1, 1), np.int64), _I1, _I1, _I1, np.zeros(3),
)  # fmt: skip


@dataclass(frozen=True)
class POMCPConfig:
    """Planner settings that are not among the four learned parameters.

    Attributes:
        exploration: UCB1 constant, in units of the spread of returns seen so far in the plan.
        observations: ``mean`` (simulated observations are the posterior mean, the paper's choice) or
            ``sample`` (drawn from the posterior predictive).
        early_stop: stop simulating once the most-visited root move can no longer be overtaken in visits
            (the best-arm early stop of ``tuned-pomcp``); unused rollouts stay in the episode budget.
        belief: the belief the planner reasons with: ``exact``, ``binned``, ``local`` or ``auto`` (module
            docstring).
        cell: side of a ``binned`` cell in lattice spacings (1: one cell per pose).
    """

    exploration: float = 1.0
    observations: str = "mean"
    early_stop: bool = False
    belief: str = "auto"
    cell: float = 1.0

    def __post_init__(self) -> None:
        choose("observation model", self.observations, OBSERVATIONS)
        choose("planning belief", self.belief, BELIEFS)
        if self.belief == "local" and self.observations != "mean":
            raise UsageError("belief=local plans with mean observations only (observations=mean)")
        if not np.isfinite(self.cell) or self.cell <= 0:
            raise UsageError(f"cell={self.cell} must be a finite number of lattice spacings > 0")
        if not np.isfinite(self.exploration) or self.exploration < 0:
            raise UsageError(f"exploration={self.exploration} must be a finite number >= 0")


class PlanTrace(NamedTuple):
    """Everything one plan did, for the t-test, the reference path and the benchmark.

    Attributes:
        root: pose planned from.
        depth: generator calls per simulation at most.
        simulations: simulations run (0 counted as rollouts when the budget was spent, see ``plan``).
        generator_calls: simulated moves made.
        tree: the search tree.
        actions: move of each simulation's step. Shape ``(S, depth)``, valid up to ``lengths``.
        rewards: reward of each simulated move. Shape ``(S, depth)``.
        lengths: moves per simulation. Shape ``(S,)``.
        noise: standard normals of sampled observations (zeros for mean ones). Shape ``(S, depth, k)``.
        best: ``max mu(X#)`` at the root (0 for entropy).
        commitment: committed moves and the p-values behind them.
        belief: the planning belief used, ``exact``, ``binned`` or ``local``.
    """

    root: int
    depth: int
    simulations: int
    generator_calls: int
    tree: SearchTree
    actions: np.ndarray
    rewards: np.ndarray
    lengths: np.ndarray
    noise: np.ndarray
    best: float
    commitment: Commitment
    belief: str = "exact"


class POMCPPlanner:
    """POMCP with fantasy-conditioned GP rewards and t-test commitment; ``plan`` is one planning call."""

    def __init__(self, config: POMCPConfig = POMCPConfig()) -> None:  # noqa: B008 (frozen dataclass)
        self.config = config
        self.last: PlanTrace | None = None
        #: Plans made per planning belief (``auto`` resolves per plan).
        self.beliefs_used: dict[str, int] = {}
        self._world: World | None = None
        self._table: EdgeTable | None = None
        self._cache: RowCache | None = None
        self._binned: tuple[SummaryTable, RowCache] | None = None
        self._noise: tuple[object, np.ndarray] | None = None
        self._local: LocalBelief | None = None

    def edge_table(self, world: World) -> EdgeTable:
        """The world's edge table (built once per world object)."""
        if world is not self._world or self._table is None:
            self._table = EdgeTable.build(world)
            self._cache = RowCache(len(self._table.loc_xyz))
            self._binned = None
            self._local = None
            self._world = world
        return self._table

    def planning_belief(self, world: World, belief: object | None = None) -> str:
        """``exact``, ``binned`` or ``local``: what ``config.belief`` resolves to on ``world`` (for
        ``auto`` on a camera world, with ``belief`` given, ``local`` where its kernel allows)."""
        if self.config.belief != "auto":
            return self.config.belief
        if self.edge_table(world).k <= AUTO_BINNED_POINTS:
            return "exact"
        if belief is not None and self.config.observations == "mean":
            spacing = np.asarray(world.lattice.spacing, np.float64)
            if local_applies(belief.kernel, belief.dim, spacing, AUTO_LOCAL_FRACTION):
                return "local"
        return "binned"

    def _planning(
        self, episode: Episode, depth: int
    ) -> tuple[object, EdgeTable, RowCache, tuple, tuple, _kernels.LocalArrays, str]:
        """The belief, edge table, row cache, ``(loc_w, loc_noise)``, ``(edge_px, px_cell)``, the local
        arrays and the mode."""
        table = self.edge_table(episode.world)
        assert self._cache is not None
        belief = episode.belief
        kern = belief.kernel
        mode = self.planning_belief(episode.world, belief)
        if mode in ("exact", "local"):
            U = len(table.loc_xyz)
            pixels = _NO_PIXELS
            weights = (np.ones(U), np.full(U, kern.noise_var))
            if mode == "exact":
                return belief, table, self._cache, weights, pixels, _NO_LOCAL, "exact"
            if self._local is None:
                spacing = np.asarray(episode.world.lattice.spacing, np.float64)
                self._local = LocalBelief(CellTable.build(table, spacing))
            cells = reachable_cells(table.transitions, self._local.cells.edge_cell, int(episode.pose), depth)
            self._local.update(belief, table, weights[0], cells)
            return belief, table, RowCache(0), weights, pixels, self._local.arrays(depth), "local"
        lattice = episode.world.lattice
        origin = np.asarray(lattice.origin, np.float64)
        cell = self.config.cell * np.broadcast_to(np.asarray(lattice.spacing, np.float64), origin.shape)
        if self._binned is None:
            summary = SummaryTable.build(table, origin, cell, SCORE_SPLIT)
            self._binned = (summary, RowCache(len(summary.table.loc_xyz)))
            self._noise = None
        summary, cache = self._binned
        if self._noise is None or self._noise[0] != kern:
            self._noise = (kern, summary.noise(kern))
        binned = BinnedBelief.from_belief(belief, origin, cell / SCORE_SPLIT)
        pixels = _kernels.PixelArrays(summary.edge_px, summary.px_cell)
        return binned, summary.table, cache, (summary.weight, self._noise[1]), pixels, _NO_LOCAL, "binned"

    @property
    def cache_bytes(self) -> int:
        """Bytes held by the kernel-row cache."""
        return 0 if self._cache is None else self._cache.nbytes

    def plan(self, episode: Episode, params: PlannerParams) -> Decision:
        """Search from the episode's pose and return the committed moves.

        Runs ``min(params.rollouts, episode.remaining_rollouts)`` simulations. With no rollouts left it
        evaluates each legal move once (depth 1: those generator calls are counted, no rollouts are) and
        takes the best.
        """
        if not isinstance(params, PlannerParams):
            raise UsageError(f"planner parameters must be a PlannerParams, got {type(params).__name__}")
        if episode.remaining_steps <= 0:
            raise ValueError("the episode's move budget is spent: nothing to plan")
        table = self.edge_table(episode.world)
        legal = episode.world.lattice.legal_moves(episode.pose)
        if len(legal) == 0:
            raise ValueError(f"pose {episode.pose} has no legal move")
        sims = min(params.rollouts, episode.remaining_rollouts)
        depth = min(params.max_depth, episode.remaining_steps)
        counted = sims
        if sims == 0:
            sims, depth = len(legal), 1
        trace = self._search(episode, sims, depth, params)
        commitment = commit_moves(trace.tree, table.transitions.shape[1], params.ttest_p, depth)
        self.last = trace._replace(commitment=commitment)
        self.beliefs_used[trace.belief] = self.beliefs_used.get(trace.belief, 0) + 1
        return Decision(commitment.moves, trace.generator_calls, min(trace.simulations, counted), params)

    def _search(self, episode: Episode, sims: int, depth: int, params: PlannerParams) -> PlanTrace:
        belief, table, cache, (loc_w, loc_noise), pixels, local, mode = self._planning(episode, depth)
        k = table.k
        if mode != "local":
            cache.prepare(belief, sims * depth * (k + pixels.edge_px.shape[1]))
        objective = episode.objective
        sampling = self.config.observations == "sample"
        u_roll = episode.rng.random((sims, depth))
        xi = episode.rng.standard_normal((sims, depth, k)) if sampling else np.zeros((sims, depth, k))
        # The incumbent is the exact belief's on either path: the one the episode's own EI/PI scores against.
        best = episode.belief.best_mean() if objective.uses_best else 0.0
        kern = belief.kernel
        theta = np.array([kern.signal_var, kern.noise_var, belief.prior_mean], dtype=np.float64)
        inv_ls = 1.0 / kern.scales(belief.dim)
        A = table.transitions.shape[1]
        cap = sims + 1
        child = np.empty((cap, A), np.int64)
        npose = np.empty(cap, np.int64)
        nvis = np.empty(cap, np.int64)
        nW = np.empty(cap, np.float64)
        expanded = np.empty(cap, np.bool_)
        ret_node = np.empty(sims * depth, np.int64)
        ret_val = np.empty(sims * depth, np.float64)
        path_act = np.full((sims, depth), -1, np.int64)
        path_rew = np.zeros((sims, depth))
        path_len = np.zeros(sims, np.int64)
        gp = _kernels.GPArrays(
            np.ascontiguousarray(belief.X),
            np.ascontiguousarray(belief.L),
            np.ascontiguousarray(belief.beta),
            theta,
            inv_ls,
        )
        rows = _kernels.RowArrays(
            cache.slot_of, cache.V, cache.V_len, cache.pmu, cache.pvar, cache.pstamp, cache.ctr
        )
        settings = _kernels.SearchSettings(
            root=int(episode.pose),
            depth=int(depth),
            sims=int(sims),
            gamma=float(params.gamma),
            explore=float(self.config.exploration),
            objective=objective.code,
            zcode=objective.zscore_code,
            sampling=bool(sampling),
            best0=float(best),
            early_stop=bool(self.config.early_stop),
        )
        done, calls, n_nodes, n_ret = _kernels.search(
            settings,
            table.transitions,
            _kernels.EdgeArrays(table.edge_loc, table.loc_xyz, loc_w, loc_noise),
            pixels,
            local,
            gp,
            rows,
            u_roll,
            xi,
            _kernels.TreeArrays(child, npose, nvis, nW, expanded, ret_node, ret_val),
            _kernels.PathArrays(path_act, path_rew, path_len),
        )
        tree = SearchTree(child[:n_nodes], nvis[:n_nodes], nW[:n_nodes], ret_node[:n_ret], ret_val[:n_ret])
        return PlanTrace(
            int(episode.pose),
            depth,
            int(done),
            int(calls),
            tree,
            path_act[:done],
            path_rew[:done],
            path_len[:done],
            xi[:done],
            float(best),
            Commitment((), ()),
            mode,
        )
