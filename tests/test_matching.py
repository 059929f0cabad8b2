"""Matching: JV / Hungarian optimal under the cost limit (brute force), greedy is greedy."""
import itertools

import numpy as np
import pytest

from trackkit.association.matching import match


def brute_force(cost, limit):
    """Min of sum(matched costs) + (unmatched rows + cols) * limit / 2 over all matchings."""
    r, c = cost.shape
    best = np.inf
    for k in range(min(r, c) + 1):
        for rows in itertools.combinations(range(r), k):
            for cols in itertools.permutations(range(c), k):
                vals = cost[list(rows), list(cols)] if k else np.zeros(0)
                if (vals > limit).any():
                    continue
                best = min(best, vals.sum() + (r + c - 2 * k) * limit / 2)
    return best


@pytest.mark.parametrize("method", ["jv", "hungarian"])
def test_optimal_against_brute_force(method):
    rng = np.random.default_rng(11)
    for _ in range(200):
        r, c = rng.integers(1, 5, 2)
        cost = rng.random((r, c))
        limit = float(rng.choice([0.2, 0.5, 0.8, 1.0]))
        pairs, ur, uc = match(cost, limit, method)
        assert (cost[pairs[:, 0], pairs[:, 1]] <= limit).all()
        assert len(pairs) + len(ur) == r and len(pairs) + len(uc) == c
        got = cost[pairs[:, 0], pairs[:, 1]].sum() + (r + c - 2 * len(pairs)) * limit / 2
        assert abs(got - brute_force(cost, limit)) < 1e-9


@pytest.mark.parametrize("method", ["jv", "hungarian", "greedy"])
def test_infinite_entries_never_matched(method):
    cost = np.array([[np.inf, 0.1], [0.2, np.inf]])
    pairs, _, _ = match(cost, 1.0, method)
    assert sorted(map(tuple, pairs.tolist())) == [(0, 1), (1, 0)]
    pairs, ur, uc = match(np.full((2, 3), np.inf), 1.0, method)
    assert len(pairs) == 0 and list(ur) == [0, 1] and list(uc) == [0, 1, 2]


def test_unlimited_jv_is_full_assignment():
    rng = np.random.default_rng(2)
    cost = rng.random((4, 6))
    pairs, _, _ = match(cost, np.inf, "jv")
    from scipy.optimize import linear_sum_assignment

    r, c = linear_sum_assignment(cost)
    assert len(pairs) == 4
    assert abs(cost[pairs[:, 0], pairs[:, 1]].sum() - cost[r, c].sum()) < 1e-12


def test_greedy_takes_cheapest_first():
    cost = np.array([[0.1, 0.2], [0.15, 0.9]])
    pairs, _, _ = match(cost, 1.0, "greedy")
    assert pairs.tolist() == [[0, 0], [1, 1]]  # greedy: (0,0) first, leaving the 0.9 pair
    pairs, _, _ = match(cost, 1.0, "jv")
    assert sorted(pairs.tolist()) == [[0, 1], [1, 0]]  # optimal: 0.2 + 0.15


def test_empty():
    pairs, ur, uc = match(np.zeros((0, 3)), 0.5)
    assert pairs.shape == (0, 2) and len(ur) == 0 and list(uc) == [0, 1, 2]


def test_distinct_minima_shortcut_equals_the_solver():
    """When every row's (or column's) cheapest admissible partner differs, match() skips the
    solver; the pairs must be the ones lap.lapjv finds (random costs: no ties)."""
    import lap

    from trackkit.association import matching

    rng = np.random.default_rng(5)
    taken = 0
    for _ in range(300):
        r, c = rng.integers(2, 7, 2)
        cost = np.where(rng.random((r, c)) < 0.45, rng.random((r, c)), np.inf)
        limit = 0.8
        admissible = np.isfinite(cost) & (cost <= limit)
        if matching._distinct_minima(cost, admissible) is None:
            continue
        taken += 1
        pairs, _, _ = match(cost, limit, "jv")
        _, x, _ = lap.lapjv(np.where(admissible, cost, limit + 1.0), extend_cost=True,
                            cost_limit=limit + 1e-12)
        ref = [(i, j) for i, j in enumerate(x.tolist()) if j >= 0 and admissible[i, j]]
        assert sorted(map(tuple, pairs.tolist())) == ref
    assert taken > 50
