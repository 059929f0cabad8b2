"""3D box geometry against shapely (rotated polygons) with hypothesis, plus frame conventions."""
from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from shapely.geometry import Polygon

from trackkit.geometry.boxes3d import (
    bev_aabb,
    bev_corners,
    bev_iou_matrix,
    box_volume,
    camera_to_lidar,
    candidate_pairs,
    corners3d,
    giou3d_candidates,
    giou3d_matrix,
    height_interval,
    iou3d_matrix,
    lidar_to_camera,
    wrap_angle,
)

FRAMES = ["camera", "lidar"]


def _box_strategy():
    coord = st.floats(-4, 4, allow_nan=False, width=64)
    size = st.floats(0.2, 5, allow_nan=False, width=64)
    # yaws include exact multiples of pi/2 (axis-aligned, collinear edges) and arbitrary angles
    yaw = st.one_of(st.sampled_from([0.0, np.pi / 2, np.pi, -np.pi / 2]), st.floats(-7, 7, width=64))
    return st.tuples(coord, coord, coord, size, size, size, yaw)


def _boxes(min_size=1, max_size=6):
    return st.lists(_box_strategy(), min_size=min_size, max_size=max_size).map(
        lambda rows: np.array(rows, dtype=np.float64).reshape(-1, 7))


@st.composite
def _box_sets(draw):
    """Two box sets where b often repeats, flips, touches or slightly shifts boxes of a."""
    a = draw(_boxes())
    b = draw(_boxes(0, 5))
    extra = []
    for k in range(a.shape[0]):
        kind = draw(st.sampled_from(["none", "same", "flip", "touch", "shift"]))
        r = a[k].copy()
        if kind == "flip":
            r[6] += np.pi
        elif kind == "touch":  # shift by exactly l along the heading when axis-aligned
            r[6] = 0.0
            a[k, 6] = 0.0
            r[0] += r[3]
        elif kind == "shift":
            r[:3] += draw(arrays(np.float64, 3, elements=st.floats(-0.5, 0.5, width=64)))
        if kind != "none":
            extra.append(r)
    if extra:
        b = np.vstack([b, np.array(extra)])
    return a, b


def _shapely_ref(a, b, frame):
    pa = [Polygon(c) for c in bev_corners(a, frame)]
    pb = [Polygon(c) for c in bev_corners(b, frame)]
    # snap-rounding overlay: GEOS's floating overlay (shapely 2.2.0) returns an empty intersection for
    # some coincident polygons, e.g. a box and the same box turned by pi
    inter = np.array([[shapely.intersection(p, q, grid_size=1e-12).area for q in pb] for p in pa]
                     ).reshape(len(pa), len(pb))
    hull = np.array([[p.union(q).convex_hull.area for q in pb] for p in pa]).reshape(len(pa), len(pb))
    alo, ahi = height_interval(a, frame)
    blo, bhi = height_interval(b, frame)
    hov = np.clip(np.minimum(ahi[:, None], bhi[None]) - np.maximum(alo[:, None], blo[None]), 0, None)
    span = np.maximum(ahi[:, None], bhi[None]) - np.minimum(alo[:, None], blo[None])
    area_a = a[:, 3] * a[:, 4]
    area_b = b[:, 3] * b[:, 4]
    bev_iou = inter / (area_a[:, None] + area_b[None] - inter)
    vol = inter * hov
    union = box_volume(a)[:, None] + box_volume(b)[None] - vol
    iou3d = vol / union
    enclose = hull * span
    giou = iou3d - (enclose - union) / enclose
    return bev_iou, iou3d, giou


@pytest.mark.parametrize("frame", FRAMES)
@settings(max_examples=100, deadline=None)
@given(sets=_box_sets())
def test_iou_family_matches_shapely(frame, sets):
    a, b = sets
    bev_ref, iou_ref, giou_ref = _shapely_ref(a, b, frame)
    np.testing.assert_allclose(bev_iou_matrix(a, b, frame), bev_ref, atol=1e-9)
    np.testing.assert_allclose(iou3d_matrix(a, b, frame), iou_ref, atol=1e-9)
    np.testing.assert_allclose(giou3d_matrix(a, b, frame), giou_ref, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(a=_boxes(1, 5))
def test_self_iou_is_one_and_symmetric(a):
    b = a[::-1].copy()
    m = iou3d_matrix(a, b)
    np.testing.assert_allclose(np.diag(iou3d_matrix(a, a)), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.diag(giou3d_matrix(a, a)), 1.0, atol=1e-9)
    np.testing.assert_allclose(m, iou3d_matrix(b, a).T, atol=1e-12)
    g = giou3d_matrix(a, b)
    assert (g <= m + 1e-12).all() and (g >= -1 - 1e-12).all()


def test_kitti_camera_convention():
    # a car 4 m long heading along +x (rotation_y = 0), bottom at y = 1.5 (y points down)
    box = np.array([[1.0, 1.5, 10.0, 4.0, 2.0, 1.5, 0.0]])
    c = corners3d(box, "camera")[0]
    assert np.allclose(sorted(set(np.round(c[:, 0], 9))), [-1.0, 3.0])
    assert np.allclose(sorted(set(np.round(c[:, 2], 9))), [9.0, 11.0])
    assert np.allclose(c[:4, 1], 1.5) and np.allclose(c[4:, 1], 0.0)  # top is at y - h
    # rotation_y = pi/2: heading turns from +x to -z (KITTI's rotation about +y)
    rot = box.copy()
    rot[0, 6] = np.pi / 2
    front = bev_corners(rot, "camera")[0][[0, 3]].mean(axis=0)  # the two corners at +l/2
    assert np.allclose(front, [1.0, 8.0])
    # iou with itself rotated by pi (same footprint) is 1
    flip = box.copy()
    flip[0, 6] = np.pi
    assert iou3d_matrix(box, flip)[0, 0] == pytest.approx(1.0)


def test_frame_conversion_round_trip_and_iou_invariance():
    rng = np.random.default_rng(3)
    cam = np.column_stack([rng.uniform(-5, 5, (20, 3)), rng.uniform(0.5, 4, (20, 3)),
                           rng.uniform(-np.pi, np.pi, 20)])
    lid = camera_to_lidar(cam)
    back = lidar_to_camera(lid)
    np.testing.assert_allclose(back[:, :6], cam[:, :6], atol=1e-12)
    np.testing.assert_allclose(wrap_angle(back[:, 6] - cam[:, 6]), 0.0, atol=1e-12)
    np.testing.assert_allclose(iou3d_matrix(cam, cam[::-1], "camera"),
                               iou3d_matrix(lid, lid[::-1], "lidar"), atol=1e-9)
    # the same corners in both frames (camera x,y,z -> lidar z,-x,-y)
    cc = corners3d(cam, "camera")
    cl = corners3d(lid, "lidar")
    mapped = np.stack([cc[..., 2], -cc[..., 0], -cc[..., 1]], axis=-1)
    assert np.allclose(np.sort(mapped.reshape(-1, 3), axis=0), np.sort(cl.reshape(-1, 3), axis=0))


def test_wrap_angle():
    a = np.array([0.0, np.pi, -np.pi, 3 * np.pi, 7.0, -7.0])
    w = wrap_angle(a)
    assert ((w >= -np.pi) & (w < np.pi)).all()
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)


def test_sweep_prefilter_equals_dense_test():
    rng = np.random.default_rng(1)
    lo = rng.uniform(0, 100, (300, 2))
    a = np.column_stack([lo, lo + rng.uniform(0.1, 6, (300, 2))])
    lo = rng.uniform(0, 100, (250, 2))
    b = np.column_stack([lo, lo + rng.uniform(0.1, 6, (250, 2))])
    i, j = candidate_pairs(a, b)
    dense = ((a[:, None, 0] <= b[None, :, 2]) & (b[None, :, 0] <= a[:, None, 2])
             & (a[:, None, 1] <= b[None, :, 3]) & (b[None, :, 1] <= a[:, None, 3]))
    assert set(zip(i.tolist(), j.tolist())) == set(zip(*np.nonzero(dense)))


def test_empty_inputs():
    z = np.zeros((0, 7))
    one = np.array([[0, 0, 0, 1, 1, 1, 0.0]])
    assert iou3d_matrix(z, one).shape == (0, 1)
    assert bev_iou_matrix(one, z).shape == (1, 0)
    assert giou3d_matrix(z, z).shape == (0, 0)


@settings(max_examples=40, deadline=None)
@given(a=_boxes(1, 8), b=_boxes(1, 8), t=st.sampled_from([-0.9, -0.5, -0.2, 0.0, 0.3]))
def test_giou_candidates_never_miss_a_pair_above_threshold(a, b, t):
    from trackkit.geometry.boxes3d import giou3d_candidates

    a = a * np.array([4, 1, 4, 1, 1, 1, 1])  # spread the boxes out so some pairs are pruned
    dense = giou3d_matrix(a, b)
    i, j, g = giou3d_candidates(a, b, t)
    np.testing.assert_allclose(g, dense[i, j], atol=1e-12)
    kept = np.zeros_like(dense, dtype=bool)
    kept[i, j] = True
    assert not (dense >= t)[~kept].any()


def _kitti_like_scene(rng, n, spread=60.0):
    """Car-sized boxes on a road, and noisy copies of most of them (tracks vs detections); some copies keep
    the exact yaw (parallel edges) or the exact box (shared corners): the tie-rule paths."""
    a = np.column_stack([rng.uniform(-spread / 4, spread / 4, n), rng.uniform(1.0, 2.0, n),
                         rng.uniform(5, spread, n), rng.uniform(3.2, 4.8, n), rng.uniform(1.5, 1.9, n),
                         rng.uniform(1.3, 1.7, n), rng.uniform(-np.pi, np.pi, n)])
    b = a + rng.normal(0, 1, a.shape) * [0.4, 0.05, 0.4, 0.1, 0.05, 0.05, 0.1]
    b[::3, 6] = a[::3, 6]
    b[::7] = a[::7]
    return a, b[rng.permutation(n)][: max(1, n - 3)]


@pytest.mark.parametrize("frame", FRAMES)
def test_giou_blocking_does_not_change_results(frame, monkeypatch):
    """The block sizes (gather vs broadcast operands, sub-blocks, chunks) change no bit of the results,
    also when only a later sub-block needs the tie rules."""
    import trackkit.geometry.boxes3d as b3

    rng = np.random.default_rng(7)
    a, b = _kitti_like_scene(rng, 40)
    i, j = np.divmod(np.arange(len(a) * len(b)), len(b))
    ref = b3.giou3d_pairs(a, b, i, j, frame)
    ref_inter = b3.bev_intersection_pairs(a, b, i, j, frame)
    # ties only in the last pair (an exact copy)
    c, d = _kitti_like_scene(rng, 12)[0], _kitti_like_scene(rng, 9)[0]
    a2, b2 = np.vstack([c, c[:1]]), np.vstack([d, c[:1]])
    i2, j2 = np.divmod(np.arange(len(c) * len(d)), len(d))
    i2, j2 = np.r_[i2, len(c)], np.r_[j2, len(d)]
    ref2 = b3.giou3d_pairs(a2, b2, i2, j2, frame)
    for gather_max, sub in [(0, 64), (8, 5), (0, 7)]:
        monkeypatch.setattr(b3, "_GATHER_MAX", gather_max)
        monkeypatch.setattr(b3, "_SUB", sub)
        assert np.array_equal(b3.giou3d_pairs(a, b, i, j, frame), ref)
        assert np.array_equal(b3.bev_intersection_pairs(a, b, i, j, frame), ref_inter)
        assert np.array_equal(b3.giou3d_pairs(a2, b2, i2, j2, frame), ref2)
    monkeypatch.setattr(b3, "_CHUNK", 46)  # the intersection has no all-or-none rule: any chunking
    assert np.array_equal(b3.bev_intersection_pairs(a, b, i, j, frame), ref_inter)


def test_giou_candidates_sweep_path_matches_dense_path():
    """Above 4096 pairs the candidates come from the sweep; row by row they are the dense test's
    minus the far pairs the chord bound drops (each below the threshold), with the same values."""
    rng = np.random.default_rng(11)
    a, b = _kitti_like_scene(rng, 90, spread=150.0)
    assert len(a) * len(b) > 4096
    dense = giou3d_matrix(a, b)
    dropped = 0
    for t in (-0.5, -0.2, 0.0):
        i, j, g = giou3d_candidates(a, b, t)
        assert np.array_equal(g, dense[i, j])
        rows = np.arange(0, len(a), 2)  # a subset small enough for the dense test
        assert len(rows) * len(b) <= 4096
        si, sj, sg = giou3d_candidates(a[rows], b, t)
        sel = np.isin(i, rows)
        big = np.lexsort((j[sel], i[sel]))  # the sweep lists a row's pairs in its own order
        sweep = np.stack([i[sel][big], j[sel][big]])
        small = np.stack([rows[si], sj])
        kept = (small[:, None, :] == sweep[:, :, None]).all(axis=0).any(axis=0)  # small pairs in the sweep's
        assert kept.sum() == sweep.shape[1]  # the sweep's pairs are a subset, in the same order
        assert np.array_equal(small[:, kept], sweep) and np.array_equal(sg[kept], g[sel][big])
        assert (sg[~kept] < t).all()  # every dropped pair is below the threshold
        dropped += int((~kept).sum())
    assert dropped > 0  # the chord bound did drop pairs


def _chord_scene(rng, n, side_by_side):
    """Car-sized boxes spread so many pairs are near but AABB-disjoint; ``side_by_side``: pairs offset
    across their common heading (the chord through the centre is the box length, not its width)."""
    yaw = rng.uniform(-np.pi, np.pi, n)
    a = np.column_stack([rng.uniform(0, 40, n), rng.uniform(1.0, 2.0, n), rng.uniform(0, 40, n),
                         rng.uniform(3.2, 4.8, n), rng.uniform(1.5, 1.9, n), rng.uniform(1.3, 1.7, n), yaw])
    b = a.copy()
    if side_by_side:  # across the heading (BEV normal of the heading in the camera frame: (sin, cos))
        off = rng.uniform(1.0, 8.0, n) * rng.choice([-1.0, 1.0], n)
        b[:, 0] += off * np.sin(yaw)
        b[:, 2] += off * np.cos(yaw)
        b[:, 6] += rng.normal(0, 0.05, n)
    else:
        b[:, [0, 2]] += rng.uniform(-8, 8, (n, 2))
        b[:, 6] = rng.uniform(-np.pi, np.pi, n)
    return a, b


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), t=st.sampled_from([-0.9, -0.5, -0.2, 0.0, 0.3]),
       side_by_side=st.booleans(), frame=st.sampled_from(FRAMES))
def test_chord_bound_drops_only_pairs_below_the_threshold(seed, t, side_by_side, frame):
    """The chord filter of the large-input paths: every AABB-disjoint pair it drops has a GIoU below
    the threshold (the dense kernel, all pairs); the pairs it keeps keep their order."""
    import trackkit.geometry.boxes3d as b3

    rng = np.random.default_rng(seed)
    a, b = _chord_scene(rng, 30, side_by_side)
    n = len(a)
    F = b3._features(np.concatenate([a, b]), frame)
    fa, fb = F[:, :n], F[:, n:]
    i, j = np.divmod(np.arange(n * len(b)), len(b))
    box_a, box_b = fa[b3._BOX].take(i, axis=1), fb[b3._BOX].take(j, axis=1)
    ov = (box_a[0] <= box_b[2]) & (box_b[0] <= box_a[2]) & (box_a[1] <= box_b[3]) & (box_b[1] <= box_a[3])
    k = max(1.0 / (1.0 + t) - 0.5, 0.0)
    keep = b3._chord_filter(fa, fb, i, j, k, np.arange(len(i)), ov)
    assert np.all(np.diff(keep) > 0) and ov[keep].sum() == ov.sum()  # in order; overlapping pairs all kept
    drop = np.ones(len(i), dtype=bool)
    drop[keep] = False
    g = giou3d_matrix(a, b, frame)[i, j]
    assert (g[drop] < t).all()


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), t=st.sampled_from([-0.5, -0.2, 0.0]), grid=st.booleans())
def test_large_input_candidates_never_miss_a_pair_above_threshold(seed, t, grid):
    """The sweep (above 4096 pairs) and the grid (above ``_GRID_MIN_BOXES`` boxes) paths, with the
    chord filter: no pair at or above the threshold is missed, and the values are the dense kernel's."""
    import trackkit.geometry.boxes3d as b3

    rng = np.random.default_rng(seed)
    n = 560 if grid else 80
    a, b = _chord_scene(rng, n, bool(seed % 2))
    offset = b[:, [0, 2]] - a[:, [0, 2]]
    a[:, [0, 2]] *= np.sqrt(n / 30.0)  # the density of _chord_scene(30): a few neighbours each
    b[:, [0, 2]] = a[:, [0, 2]] + offset
    assert len(a) * len(b) > 4096 and (len(a) + len(b) > b3._GRID_MIN_BOXES) == grid
    i, j, g = giou3d_candidates(a, b, t)
    dense = giou3d_matrix(a, b)
    assert np.array_equal(g, dense[i, j])
    kept = np.zeros_like(dense, dtype=bool)
    kept[i, j] = True
    assert not (dense >= t)[~kept].any()


@pytest.mark.parametrize("frame", FRAMES)
def test_kitti_like_scenes_match_shapely(frame):
    rng = np.random.default_rng(5)
    for n in (1, 3, 12):
        a, b = _kitti_like_scene(rng, n, spread=15.0)
        bev_ref, iou_ref, giou_ref = _shapely_ref(a, b, frame)
        np.testing.assert_allclose(bev_iou_matrix(a, b, frame), bev_ref, atol=1e-9)
        np.testing.assert_allclose(iou3d_matrix(a, b, frame), iou_ref, atol=1e-9)
        np.testing.assert_allclose(giou3d_matrix(a, b, frame), giou_ref, atol=1e-9)


def test_giou_of_a_pair_does_not_depend_on_the_other_pairs():
    """Regression (found by hypothesis): an identical pair in the same call used to switch the hull's tie
    rules on for every pair, which dropped the 1e-7-wide hull bridges of a box turned by 2e-7 rad."""
    a = np.array([[0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0]] * 2)
    b = a.copy()
    b[1, 6] = 2.001152931920252e-07
    g = giou3d_matrix(a, b)
    assert g[0, 1] == giou3d_matrix(a[:1], b[1:])[0, 0]
    np.testing.assert_allclose(g, _shapely_ref(a, b, "camera")[2], atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(n=st.integers(1, 80), m=st.integers(1, 80), k=st.integers(1, 5), seed=st.integers(0, 2**31 - 1))
def test_grouped_candidates_are_the_same_group_subset(n, m, k, seed):
    """``groups``: exactly the ungrouped candidates whose labels agree, on the dense and the sweep path
    (above 4096 pairs) alike, for AABB pairs, 3D GIoU candidates and 3D IoU pairs."""
    _check_grouped(n, m, k, seed)


@pytest.mark.parametrize("n, m, k", [(90, 95, 10), (100, 70, 1), (5, 5, 3)])
def test_grouped_candidates_on_both_paths(n, m, k):
    _check_grouped(n, m, k, n * m + k)  # 90 x 95 and 100 x 70 take the sweep, 5 x 5 the all-pairs path


def _check_grouped(n, m, k, seed):
    from trackkit.geometry.boxes3d import iou3d_pairs

    rng = np.random.default_rng(seed)
    a, b = _kitti_like_scene(rng, n, spread=40.0)[0], _kitti_like_scene(rng, m, spread=40.0)[0]
    ga, gb = rng.integers(0, k, n), rng.integers(0, k, m)

    def same_group(i, j):
        return (ga[i] == gb[j]).nonzero()[0]

    ab, bb = bev_aabb(a), bev_aabb(b)
    for margin in (0.0, 2.5):
        i, j = candidate_pairs(ab, bb, margin=margin)
        gi, gj = candidate_pairs(ab, bb, margin=margin, groups=(ga, gb))
        s = same_group(i, j)
        assert set(zip(gi.tolist(), gj.tolist())) == set(zip(i[s].tolist(), j[s].tolist()))
    for t in (-0.5, -0.2):
        i, j, g = giou3d_candidates(a, b, t)
        gi, gj, gg = giou3d_candidates(a, b, t, groups=(ga, gb))
        assert (ga[gi] == gb[gj]).all()
        full = dict(zip(zip(i.tolist(), j.tolist()), g.tolist()))
        for p, v in zip(zip(gi.tolist(), gj.tolist()), gg.tolist()):
            if p in full:  # the same value bit for bit (a pair's GIoU is independent of the call)
                assert full[p] == v
        # no same-group pair above the threshold is missed
        above = {p for p, v in full.items() if v >= t and ga[p[0]] == gb[p[1]]}
        assert above <= set(zip(gi.tolist(), gj.tolist()))
    i, j, v = iou3d_pairs(a, b)
    gi, gj, gv = iou3d_pairs(a, b, groups=(ga, gb))
    s = same_group(i, j)
    assert sorted(zip(gi.tolist(), gj.tolist(), gv.tolist())) == sorted(zip(i[s].tolist(), j[s].tolist(), v[s].tolist()))


@pytest.mark.parametrize("frame", FRAMES)
def test_a_pair_alone_gets_the_same_giou_bits(frame):
    """Regression: with one pair the hull's edge sum ran over a contiguous column, where NumPy sums
    pairwise, and differed from the same pair's value in a larger call in the last bit."""
    import trackkit.geometry.boxes3d as b3

    rng = np.random.default_rng(3)
    a, b = _kitti_like_scene(rng, 30, spread=10.0)
    i, j = np.divmod(np.arange(len(a) * len(b)), len(b))
    together = b3.giou3d_pairs(a, b, i, j, frame)
    alone = np.array([b3.giou3d_pairs(a, b, i[k:k + 1], j[k:k + 1], frame)[0] for k in range(len(i))])
    assert np.array_equal(alone, together)


def _rel_pairs(a, b, frame):
    """The :func:`_rel_corners` array of all pairs of ``a`` x ``b`` and its pair count."""
    import trackkit.geometry.boxes3d as b3

    i, j = np.divmod(np.arange(len(a) * len(b)), len(b))
    G = b3._gather(b3._features(np.concatenate([a, b]), frame), len(a), i, j)
    return b3._rel_corners(G, len(i)), len(i)


@pytest.mark.parametrize("frame", FRAMES)
@settings(max_examples=60, deadline=None)
@given(sets=_box_sets())
def test_broadcast_kernels_equal_the_gathered_reference_bit_for_bit(frame, sets):
    """The large-block kernels (96 distinct hull tests; clipping operands by broadcasting) give the
    reference kernels' bits on every pair, also with touching, flipped and repeated boxes (the tie rules)."""
    import trackkit.geometry.boxes3d as b3

    a, b = sets
    if len(b) == 0:
        return
    S, k = _rel_pairs(a, b, frame)
    SA, SB = S[..., :k], S[..., k:]
    assert np.array_equal(b3._hull_pairs(SA, SB), b3._hull_part(S, k))
    clip = np.maximum(b3._clip_half(SA, SB, True) + b3._clip_half(SB, SA, False), 0.0)
    assert np.array_equal(clip, b3._clip_area(S, k) if k <= b3._GATHER_MAX else clip)
    old = b3._GATHER_MAX
    try:
        b3._GATHER_MAX = 10**9  # every block through the gathered-operand kernels
        assert np.array_equal(clip, b3._clip_area(S, k))
        assert np.array_equal(b3._hull_pairs(SA, SB), b3._hull_area(S, k))
    finally:
        b3._GATHER_MAX = old


@pytest.mark.parametrize("frame", FRAMES)
def test_broadcast_kernels_on_kitti_like_scenes(frame):
    import trackkit.geometry.boxes3d as b3

    rng = np.random.default_rng(17)
    a, b = _kitti_like_scene(rng, 70, spread=40.0)
    S, k = _rel_pairs(a, b, frame)
    SA, SB = S[..., :k], S[..., k:]
    hull = b3._hull_pairs(SA, SB)
    assert np.array_equal(hull, b3._hull_part(S, k))
    old = b3._GATHER_MAX
    try:
        b3._GATHER_MAX = 10**9
        assert np.array_equal(np.maximum(b3._clip_half(SA, SB, True) + b3._clip_half(SB, SA, False), 0.0),
                              b3._clip_area(S, k))
    finally:
        b3._GATHER_MAX = old


@pytest.mark.parametrize("grouped", [False, True])
def test_giou_candidates_grid_path_equals_the_sweep(grouped):
    """Above ``_GRID_MIN_BOXES`` boxes the GIoU candidates come from a grid over the corner means with the smaller
    windows; the pairs, their order and their values equal the AABB sweep's, for several thresholds."""
    import trackkit.geometry.boxes3d as b3

    rng = np.random.default_rng(23)
    n = 2600
    side = float(np.sqrt(n * 7.7 / 0.05))  # cars covering 5% of the ground, as benchmarks/scale.py
    a = np.column_stack([rng.uniform(0, side, n), np.full(n, 1.0), rng.uniform(0, side, n),
                         rng.uniform(3.5, 5.0, n), rng.uniform(1.6, 2.0, n), rng.uniform(1.4, 1.7, n),
                         rng.uniform(-np.pi, np.pi, n)])
    b = a + rng.normal(0, 1, a.shape) * [0.8, 0.05, 0.8, 0.1, 0.05, 0.05, 0.1]
    b[::5] = a[::5]  # exact copies: the tie rules
    b = b[rng.permutation(n)][:-7]
    groups = (rng.integers(0, 3, len(a)), rng.integers(0, 3, len(b))) if grouped else None
    assert len(a) + len(b) > b3._GRID_MIN_BOXES
    for t in (-0.6, -0.2, 0.3):
        got = b3.giou3d_candidates(a, b, t, groups=groups)
        old = b3._GRID_MIN_BOXES
        try:
            b3._GRID_MIN_BOXES = 10**9  # the sweep, and the AABB-window candidate search
            ref = b3.giou3d_candidates(a, b, t, groups=groups)
        finally:
            b3._GRID_MIN_BOXES = old
        assert len(got[0]) > len(a) // (6 if grouped else 2)  # enough pairs to compare (3 groups: fewer)
        for x, y in zip(got, ref, strict=True):
            assert np.array_equal(x, y)


@pytest.mark.parametrize("frame", FRAMES)
def test_overlap_first_layout_gives_the_same_bits(frame, monkeypatch):
    """With the AABB overlaps known (the large-input paths), the pairs are regrouped overlap-first,
    gathered straight from the table (:func:`_pairs_direct`) and the overlapping ones clipped on views
    of the corner array; the values equal the reference layout's (:func:`_gather`, overlaps found in
    the block, clipped pairs copied out) bit for bit, also for pairs whose AABBs overlap but heights
    do not, for exact copies (tie rules) and across chunks."""
    import trackkit.geometry.boxes3d as b3

    rng = np.random.default_rng(29)
    a, b = _kitti_like_scene(rng, 60, spread=40.0)
    b[::4, 1] += 5.0 if frame == "camera" else 0.0  # height-disjoint partners (camera: y is the height axis)
    if frame == "lidar":
        b[::4, 2] += 5.0
    n = len(a)
    i, j = np.divmod(np.arange(n * len(b)), len(b))
    F = b3._features(np.concatenate([a, b]), frame)
    box_a, box_b = F[b3._BOX, :n].take(i, axis=1), F[b3._BOX, n:].take(j, axis=1)
    ov = (box_a[0] <= box_b[2]) & (box_b[0] <= box_a[2]) & (box_a[1] <= box_b[3]) & (box_b[1] <= box_a[3])
    assert 256 < ov.sum() < len(i) and (ov & (j % 4 == 0)).any()
    ref = b3._giou_table(F, n, i, j)  # ov found per block: the compress path
    seen = []
    kernel = b3._giou_kernel

    def spy(h, vol, S, k, ov):
        seen.append(not np.any(np.diff(ov.astype(np.int8)) > 0))  # the overlapping pairs are a prefix
        return kernel(h, vol, S, k, ov)

    monkeypatch.setattr(b3, "_giou_kernel", spy)
    assert np.array_equal(b3._giou_table(F, n, i, j, ov), ref)
    assert seen and all(seen)
    for chunk, sub in [(1000, 64), (600, 100), (1 << 15, 2048)]:
        monkeypatch.setattr(b3, "_CHUNK", chunk)
        monkeypatch.setattr(b3, "_SUB", sub)
        assert np.array_equal(b3._giou_table(F, n, i, j, ov), ref)
    np.testing.assert_allclose(ref, giou3d_matrix(a, b, frame).ravel(), rtol=0, atol=0)
