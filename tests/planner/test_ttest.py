"""Welch's t-test against scipy, and the t-test commitment walk on hand-built trees."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import ttest_ind

from rlpomcp.planner.ttest import SearchTree, commit_moves, welch_pvalue


@pytest.mark.parametrize("seed", range(6))
def test_welch_equals_scipy(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = rng.normal(0.0, rng.uniform(0.1, 2), size=rng.integers(2, 40))
    b = rng.normal(rng.uniform(-1, 1), rng.uniform(0.1, 2), size=rng.integers(2, 40))
    assert welch_pvalue(a, b) == pytest.approx(ttest_ind(a, b, equal_var=False).pvalue, rel=1e-10, abs=1e-15)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize(
    ("a", "b"),
    [([1.0], [1.0, 2.0]), ([1.0, 1.0], [1.0, 1.0]), ([1.0, 1.0], [2.0, 2.0]), ([1.0, 2.0], [1.0, 2.0])],
)
def test_welch_edge_cases_equal_scipy(a: list[float], b: list[float]) -> None:
    want = ttest_ind(a, b, equal_var=False).pvalue
    got = welch_pvalue(np.array(a), np.array(b))
    assert (math.isnan(got) and math.isnan(want)) or got == pytest.approx(want)


def build_tree(
    edges: dict[int, list[tuple[int, int]]], returns: dict[int, list[float]], n_moves: int
) -> SearchTree:
    """A tree from ``{node: [(move, child), ...]}`` and each node's stored returns (visits = their count;
    the root's visits = its children's)."""
    n = 1 + max(c for kids in edges.values() for _, c in kids)
    child = np.full((n, n_moves), -1)
    for node, kids in edges.items():
        for move, c in kids:
            child[node, move] = c
    visits = np.array([len(returns.get(i, [])) for i in range(n)])
    visits[0] = sum(visits[c] for _, c in edges[0])
    value_sum = np.array([sum(returns.get(i, [])) for i in range(n)], dtype=float)
    ret_node = np.array([i for i in range(n) for _ in returns.get(i, [])], dtype=int)
    ret_val = np.array([v for i in range(n) for v in returns.get(i, [])], dtype=float)
    return SearchTree(child, visits, value_sum, ret_node, ret_val)


def _separated_tree() -> SearchTree:
    """Root -> move 1 (node 2, best) -> its children 3 (move 0, clearly best) and 4 (move 1) -> 5, 6."""
    edges = {0: [(0, 1), (1, 2)], 2: [(0, 3), (1, 4)], 3: [(0, 5), (1, 6)]}
    returns = {
        1: [0.0, 0.1, -0.1],
        2: [1.0] * 4 + [1.1] * 4,
        3: [2.0, 2.1, 1.9, 2.0],
        4: [0.0, 0.1, -0.1],
        5: [1.0, 1.2],
        6: [1.1, 0.9],
    }
    return build_tree(edges, returns, 2)


def test_commits_while_the_best_child_is_significantly_better() -> None:
    tree = _separated_tree()
    out = commit_moves(tree, n_moves=2, threshold=0.05, max_moves=10)
    # root best = move 1; node 2 (8 visits >= 3) tests 3 vs 4: p tiny -> commit move 0;
    # node 3 (4 visits) tests 5 vs 6: means 1.1 vs 1.0, p large -> stop.
    assert out.moves == (1, 0)
    assert out.pvalues[0] == pytest.approx(
        ttest_ind(tree.returns(3), tree.returns(4), equal_var=False).pvalue
    )
    assert out.pvalues[1] == pytest.approx(
        ttest_ind(tree.returns(5), tree.returns(6), equal_var=False).pvalue
    )
    assert out.pvalues[1] > 0.05


def test_the_first_move_is_always_committed() -> None:
    out = commit_moves(_separated_tree(), n_moves=2, threshold=1e-30, max_moves=10)
    assert out.moves == (1,)


def test_stops_at_the_visit_count() -> None:
    # With |A| = 8, node 2 needs 9 visits; it has 8: stop before any test.
    out = commit_moves(_separated_tree(), n_moves=8 - 0, threshold=0.4, max_moves=10)
    assert out.moves == (1,) and out.pvalues == ()
    assert commit_moves(_separated_tree(), n_moves=7, threshold=0.05, max_moves=10).moves == (1, 0)


def test_stops_at_nan() -> None:
    edges = {0: [(0, 1)], 1: [(0, 2), (1, 3)], 2: [(0, 4), (1, 5)]}
    returns = {1: [1.0] * 5, 2: [3.0, 3.0, 3.0], 3: [1.0, 1.0], 4: [2.0], 5: [1.0]}
    # node 1: children 2, 3 with zero variance and different means -> p = 0 (as scipy) -> commit;
    # node 2 (3 visits >= 3): children with one return each -> NaN -> stop.
    out = commit_moves(build_tree(edges, returns, 2), n_moves=2, threshold=0.05, max_moves=10)
    assert out.moves == (0, 0)
    assert out.pvalues[0] == 0.0 and math.isnan(out.pvalues[1])


def test_respects_max_moves() -> None:
    assert commit_moves(_separated_tree(), n_moves=2, threshold=0.05, max_moves=1).moves == (1,)
