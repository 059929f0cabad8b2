"""Sparse association gives exactly the dense answers."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from trackkit.association.matching import match
from trackkit.association.sparse import match_sparse, overlap_pairs, pair_iou
from trackkit.geometry.boxes2d import iou_matrix


def _boxes(rng, n, span=400.0):
    xy = rng.uniform(0, span, (n, 2))
    return np.column_stack([xy, xy + rng.uniform(1, 60, (n, 2))])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 40), st.integers(0, 40), st.integers(0, 10_000))
def test_overlap_pairs_are_exactly_the_positive_iou_pairs(n, m, seed):
    rng = np.random.default_rng(seed)
    a, b = _boxes(rng, n), _boxes(rng, m)
    rows, cols = overlap_pairs(a, b)
    dense = iou_matrix(a, b)
    got = np.zeros((n, m), dtype=bool)
    got[rows, cols] = True
    np.testing.assert_array_equal(got, dense > 0)
    assert len(set(zip(rows.tolist(), cols.tolist()))) == len(rows)  # no duplicates
    np.testing.assert_allclose(pair_iou(a, b, rows, cols), dense[rows, cols], atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 60), st.integers(1, 60), st.integers(0, 10_000), st.sampled_from([0.5, 0.8, 1.0]))
def test_match_sparse_equals_dense_jv(n, m, seed, limit):
    rng = np.random.default_rng(seed)
    a = _boxes(rng, n, 300)
    b = np.concatenate([a[: m // 2] + rng.normal(0, 4, (min(m // 2, n), 4)), _boxes(rng, m - min(m // 2, n), 300)])
    b[:, 2:] = np.maximum(b[:, 2:], b[:, :2] + 1)
    cost = 1.0 - iou_matrix(a, b)
    rows, cols = overlap_pairs(a, b)
    sp, sur, suc = match_sparse(rows, cols, cost[rows, cols], n, len(b), limit - 1e-9 if limit == 1.0 else limit)
    dense_cost = np.where(iou_matrix(a, b) > 0, cost, np.inf)
    dp, dur, duc = match(dense_cost, limit - 1e-9 if limit == 1.0 else limit, "jv")
    total = lambda p: cost[p[:, 0], p[:, 1]].sum() - len(p) * limit
    assert abs(total(sp) - total(dp)) < 1e-9
    assert len(sp) + len(sur) == n and len(sp) + len(suc) == len(b)
