"""Plan commitment by Welch's t-test, as the predecessor planner did it.

Denniston et al., "Adaptive Sampling using POMDPs with Domain-Specific Considerations", ICRA 2021
(public code: uscresl/AdaptiveSamplingPOMCP, ``plan_commitment_algorithm == "tTest"``):

1. the best root move (highest mean return) is always committed;
2. then, at the node it leads to, if the node has at least ``|A| + 1`` visits, Welch's t-test between
   the stored discounted returns of its best and second-best children (by mean return) is run; the best
   child's move is committed while ``p < threshold``, and the walk continues down from it;
3. the walk stops at the first node with too few visits, a NaN p-value (too few returns, no variance,
   no second child), or ``p >= threshold``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.special import stdtr


class SearchTree(NamedTuple):
    """The tree one plan grew, as flat arrays (node 0 is the root).

    Attributes:
        child: child node per (node, move), -1 where absent. Shape ``(N, A)``.
        visits: simulations through each node (the root: all of them). Shape ``(N,)``.
        value_sum: sum of the discounted returns stored at each node. Shape ``(N,)``.
        ret_node: node of each stored return. Shape ``(R,)``.
        ret_val: the stored discounted return from that node's move onward. Shape ``(R,)``.
    """

    child: np.ndarray
    visits: np.ndarray
    value_sum: np.ndarray
    ret_node: np.ndarray
    ret_val: np.ndarray

    def returns(self, node: int) -> np.ndarray:
        """Stored returns of ``node``. Shape ``(visits,)``."""
        return self.ret_val[self.ret_node == node]

    def ranked_children(self, node: int) -> list[tuple[int, int]]:
        """``(move, child)`` of the visited children, best mean return first (ties: lower move first)."""
        kids = [(a, int(c)) for a, c in enumerate(self.child[node]) if c >= 0 and self.visits[c] > 0]
        return sorted(kids, key=lambda ac: -self.value_sum[ac[1]] / self.visits[ac[1]])


def welch_pvalue(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided p-value of Welch's t-test; equals ``scipy.stats.ttest_ind(a, b, equal_var=False).pvalue``.

    NaN when a sample has fewer than 2 values or both variances are 0 with equal means; 0 when both
    variances are 0 and the means differ (as scipy).
    Shapes: ``(n1,), (n2,) -> float``.
    """
    n1, n2 = len(a), len(b)
    if n1 < 2 or n2 < 2:
        return math.nan
    v1 = float(np.var(a, ddof=1)) / n1
    v2 = float(np.var(b, ddof=1)) / n2
    se2 = v1 + v2
    diff = float(np.mean(a)) - float(np.mean(b))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.float64(diff) / np.sqrt(np.float64(se2))
        dof = np.float64(se2) ** 2 / (np.float64(v1) ** 2 / (n1 - 1) + np.float64(v2) ** 2 / (n2 - 1))
    if math.isnan(t):
        return math.nan
    if math.isinf(t):
        return 0.0
    return float(2.0 * stdtr(dof, -abs(t)))


class Commitment(NamedTuple):
    """The committed moves and the p-values the walk computed (one per test run)."""

    moves: tuple[int, ...]
    pvalues: tuple[float, ...]


def commit_moves(tree: SearchTree, n_moves: int, threshold: float, max_moves: int) -> Commitment:
    """Walk down from the root committing moves by the t-test (module docstring); at most ``max_moves``.

    ``n_moves`` is ``|A|``, the lattice's number of moves.
    """
    ranked = tree.ranked_children(0)
    if not ranked:
        raise ValueError("the search tree has no visited root child: nothing to commit")
    move, node = ranked[0]
    moves = [move]
    pvalues: list[float] = []
    while len(moves) < max_moves:
        if tree.visits[node] < n_moves + 1:
            break
        ranked = tree.ranked_children(node)
        if len(ranked) < 2:
            break
        (best_move, best_node), (_, second_node) = ranked[0], ranked[1]
        p = welch_pvalue(tree.returns(best_node), tree.returns(second_node))
        pvalues.append(p)
        if math.isnan(p) or p >= threshold:
            break
        moves.append(best_move)
        node = best_node
    return Commitment(tuple(moves), tuple(pvalues))
