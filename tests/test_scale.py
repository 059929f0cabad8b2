"""Crowd paths (issue 14, large frames): grid candidates, sparse assignment and the relation filter
on candidate pairs give the dense answers; benchmarks/scale.py writes its records."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trackkit.association import adaptive, sparse
from trackkit.association.matching import match
from trackkit.association.relation import RelationConfig, relation_association, relation_vectors_sparse
from trackkit.core import Detections
from trackkit.geometry import boxes3d
from trackkit.geometry.layout import relation_vectors

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _boxes(rng, n, span):
    xy = rng.uniform(0, span, (n, 2))
    return np.column_stack([xy, xy + rng.uniform(1, 60, (n, 2))])


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 300), st.integers(0, 300), st.sampled_from([30.0, 400.0, 5000.0]), st.integers(0, 10_000))
def test_grid_overlap_pairs_equal_the_sweep(n, m, span, seed):
    rng = np.random.default_rng(seed)
    a, b = _boxes(rng, n, span), _boxes(rng, m, span)
    sweep = sparse.overlap_pairs(a, b)
    old = sparse.GRID_MIN_BOXES
    try:
        sparse.GRID_MIN_BOXES = 0
        grid = sparse.overlap_pairs(a, b)
    finally:
        sparse.GRID_MIN_BOXES = old
    np.testing.assert_array_equal(grid[0], sweep[0])  # same pairs, same order
    np.testing.assert_array_equal(grid[1], sweep[1])


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 200), st.integers(0, 200), st.floats(0.5, 300.0), st.integers(0, 10_000))
def test_radius_pairs_are_the_pairs_within_the_radius(n, m, radius, seed):
    rng = np.random.default_rng(seed)
    a = np.round(rng.uniform(0, 500, (n, 2)))  # integer lattice: many pairs exactly at the radius
    b = np.round(rng.uniform(0, 500, (m, 2)))
    rows, cols = sparse.radius_pairs(a, b, radius)
    d2 = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)
    er, ec = np.nonzero(d2 <= radius ** 2 * (1 + 1e-9) + 1e-9)
    np.testing.assert_array_equal(rows, er)
    np.testing.assert_array_equal(cols, ec)


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 400), st.integers(1, 400), st.booleans(), st.integers(0, 10_000))
def test_grid_candidate_pairs_3d_equal_the_sweep(n, m, grouped, seed):
    rng = np.random.default_rng(seed)
    a, b = _boxes(rng, n, 3000.0) / 10.0, _boxes(rng, m, 3000.0) / 10.0
    margin = rng.uniform(0, 5, n)
    groups = (rng.integers(0, 3, n), rng.integers(0, 3, m)) if grouped else None
    sweep = boxes3d.candidate_pairs(a, b, margin, groups)
    old = boxes3d._GRID_MIN_BOXES
    try:
        boxes3d._GRID_MIN_BOXES = 0
        grid = boxes3d.candidate_pairs(a, b, margin, groups)
    finally:
        boxes3d._GRID_MIN_BOXES = old
    np.testing.assert_array_equal(grid[0], sweep[0])
    np.testing.assert_array_equal(grid[1], sweep[1])


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 30), st.integers(1, 30), st.floats(0.05, 1.0), st.booleans(), st.integers(0, 10_000))
def test_sparse_assignment_reaches_the_dense_optimum(n, m, density, finite_limit, seed):
    rng = np.random.default_rng(seed)
    cost = np.round(rng.random((n, m)), 1)  # coarse values: many ties
    cost[rng.random((n, m)) > density] = np.inf
    limit = 0.6 if finite_limit else np.inf
    rows, cols = np.nonzero(np.isfinite(cost))
    old = sparse.DENSE_BLOCK_CELLS
    try:
        sparse.DENSE_BLOCK_CELLS = 0
        pairs, ur, uc = sparse.match_sparse(rows, cols, cost[rows, cols], n, m, limit)
    finally:
        sparse.DENSE_BLOCK_CELLS = old
    ref, _, _ = match(cost, limit)
    assert len(set(pairs[:, 0].tolist())) == len(pairs) == len(set(pairs[:, 1].tolist()))
    assert np.all(cost[pairs[:, 0], pairs[:, 1]] <= limit)
    lim = limit if np.isfinite(limit) else 0.0
    if not np.isfinite(limit):
        assert len(pairs) == len(ref)  # maximum cardinality first
    assert (cost[pairs[:, 0], pairs[:, 1]] - lim).sum() == pytest.approx((cost[ref[:, 0], ref[:, 1]] - lim).sum(),
                                                                         abs=1e-9)
    assert sorted(set(range(n)) - set(pairs[:, 0].tolist())) == ur.tolist()
    assert sorted(set(range(m)) - set(pairs[:, 1].tolist())) == uc.tolist()


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 300), st.floats(1.0, 120.0), st.booleans(), st.booleans(), st.integers(0, 10_000))
def test_sparse_relation_vectors_equal_the_dense_ones(n, radius, lattice, normalize, seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 400, (n, 2))
    if lattice:
        pts = np.round(pts / 10.0)  # ties in distance and duplicate points
    mask = rng.random(n) < 0.8
    v, ok = relation_vectors(pts, radius, mask, normalize)
    vs, oks = relation_vectors_sparse(pts, radius, mask, normalize)
    np.testing.assert_array_equal(oks, ok)
    np.testing.assert_array_equal(vs, v)


def _crowd(rng, n, shift):
    """A crowd at constant density and the same crowd moved by ``shift`` px with some noise."""
    side = 40.0 * np.sqrt(n) * 3.0
    c = rng.uniform(0, side, (n, 2))
    wh = rng.uniform(20, 40, (n, 2))
    trk = np.column_stack([c - wh / 2, c + wh / 2])
    perm = rng.permutation(n)
    c2 = c[perm] + shift + rng.normal(0, 1.0, (n, 2))
    det = np.column_stack([c2 - wh[perm] / 2, c2 + wh[perm] / 2])
    return det, trk, perm


def test_relation_association_on_candidate_pairs_matches_dense_when_the_gate_covers_everything():
    """Parity on a moderate crowd: with every pair a candidate, the crowd path is the dense one."""
    rng = np.random.default_rng(4)
    det, trk, _ = _crowd(rng, 400, np.array([35.0, -20.0]))
    emb_t = rng.random((400, 8))
    emb_d = emb_t[rng.permutation(400)] + rng.normal(0, 0.05, (400, 8))
    dense = RelationConfig(dense_max_pairs=10 ** 9)
    crowd = RelationConfig(dense_max_pairs=0, pair_gate=1e6, pair_top_k=None)
    for ed, et in ((None, None), (emb_d, emb_t)):
        p1, ud1, ut1, m1 = relation_association(det, trk, ed, et, config=dense)
        p2, ud2, ut2, m2 = relation_association(det, trk, ed, et, config=crowd)
        assert not isinstance(m1, np.ndarray) or m1.shape == (400, 400)
        np.testing.assert_allclose(m2.toarray(), m1, atol=1e-12)
        cost = 1.0 - m1
        # the same optimum (ties aside), and here the same pairs
        assert (cost[p2[:, 0], p2[:, 1]] - 0.7).sum() == pytest.approx((cost[p1[:, 0], p1[:, 1]] - 0.7).sum(),
                                                                       abs=1e-9)
        np.testing.assert_array_equal(p2, p1)
        np.testing.assert_array_equal(ud2, ud1)
        np.testing.assert_array_equal(ut2, ut1)


def test_crowd_relation_filter_follows_a_camera_jump():
    """Default crowd path (gate R, 5 candidates a detection): a 2,000-object frame shifted by two
    box sizes, where IoU finds nothing, is mostly matched to the right tracks (74% here; the dense
    filter over all 4 million pairs gets 18% right, in 11 s instead of 0.06 s: in a crowd many
    far-apart objects share a layout, and the gate removes them)."""
    rng = np.random.default_rng(5)
    det, trk, perm = _crowd(rng, 2000, np.array([60.0, 45.0]))
    cfg = RelationConfig()
    assert 2000 * 2000 > cfg.dense_max_pairs
    pairs, _, _, m = relation_association(det, trk, config=cfg)
    assert not isinstance(m, np.ndarray)  # the candidate-pair path ran
    correct = np.count_nonzero(perm[pairs[:, 0]] == pairs[:, 1])
    assert correct >= 0.65 * 2000, correct


def test_reacquire_stage_on_candidate_pairs_equals_dense():
    rng = np.random.default_rng(6)
    n = 600
    pred = _boxes(rng, n, 4000.0)
    boxes = pred + rng.normal(0, 15.0, (n, 4))
    boxes = np.column_stack([np.minimum(boxes[:, :2], boxes[:, 2:]) - 1, np.maximum(boxes[:, :2], boxes[:, 2:]) + 1])
    dets = Detections(boxes, rng.uniform(0.5, 1, n), np.zeros(n, dtype=np.int64), rng.random((n, 6)))
    emb = rng.random((n, 6))
    tr, dr = np.arange(0, n, 2), np.arange(1, n)
    dense = adaptive.reacquire_stage(pred, dets, tr, dr, 1.5, emb, 0.5)
    old = adaptive.REACQUIRE_DENSE_MAX_PAIRS
    try:
        adaptive.REACQUIRE_DENSE_MAX_PAIRS = 0
        crowd = adaptive.reacquire_stage(pred, dets, tr, dr, 1.5, emb, 0.5)
    finally:
        adaptive.REACQUIRE_DENSE_MAX_PAIRS = old
    assert len(dense.pairs) > 50
    np.testing.assert_array_equal(crowd.pairs, dense.pairs)
    np.testing.assert_array_equal(crowd.unmatched_tracks, dense.unmatched_tracks)
    np.testing.assert_array_equal(crowd.unmatched_dets, dense.unmatched_dets)


def test_scale_benchmark_writes_records(tmp_path):
    out = tmp_path / "scale.json"
    r = subprocess.run([sys.executable, str(BENCH / "scale.py"), "--sizes", "60,120", "--frames", "3", "--warmup",
                        "2", "--jump-every", "2", "--json", str(out)], capture_output=True, text=True, timeout=600,
                       check=False)
    assert r.returncode == 0, r.stderr
    recs = json.loads(out.read_text())
    assert [(x["tracker"], x["n_objects"]) for x in recs] == [
        (t, n) for t in ("sort", "lmot", "amf", "lmot3d", "ab3d") for n in (60, 120)]
    for x in recs:
        assert {"tracker", "n_objects", "us_per_frame", "peak_rss_mb", "growth", "dets_per_frame",
                "sys_us_per_frame", "minflt_per_frame"} <= set(x)
        assert 0 <= x["sys_us_per_frame"] and 0 <= x["minflt_per_frame"]
        assert x["us_per_frame"] > 0 and x["peak_rss_mb"] > 0 and x["scene_rss_mb"] > 0
        assert x["tracking_peak_rss_mb"] is None or 0 < x["tracking_peak_rss_mb"] <= x["peak_rss_mb"] + 1
        assert 0.5 * x["n_objects"] < x["dets_per_frame"] < 1.5 * x["n_objects"]  # realistic counts
        assert (x["growth"] is None) == (x["n_objects"] == 60)
    amf = [x for x in recs if x["tracker"] == "amf"]
    assert all(x["abnormal_frames"] >= 1 for x in amf)  # the camera jumps reach the relation filter
    assert "| tracker | n_objects |" in r.stdout
