"""PC-Track's per-frame fast paths (issue 12 speed) equal their references bit for bit.

The fast paths run field-major (contiguous rows instead of strided column views), use Python sets
for the distinctness tests of a few pairs and a per-hit-count table for the agreement factor; every
one must give the same bits as the row-major formulas (``/tmp``-free references below).
"""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.association.prior import (
    FEATURES,
    AssociationHead,
    PairInputs,
    aligned_giou_pairs,
    box_pair_logits,
    default_head,
    pair_logits,
    row_softmax,
)
from trackkit.core import Detections
from trackkit.priors import ObjectList, ObjectListStream
from trackkit.priors.fusion import (
    SOURCE_BOTH,
    AgreementHistory,
    PriorFusionConfig,
    fuse_priors,
    prior_similarity,
    stream_tables,
)


def _aligned_giou_rowmajor(tracks, dets, rows, cols, frame="camera"):
    """The row-major form of :func:`aligned_giou_pairs` (its implementation before the field-major one)."""
    if len(rows) == 0:
        return np.zeros(0)
    t, d = tracks[rows], dets[cols]
    if frame == "camera":
        dx, dz, sgn = d[:, 0] - t[:, 0], d[:, 2] - t[:, 2], -1.0
        lo_t, hi_t, lo_d, hi_d = t[:, 1] - t[:, 5], t[:, 1], d[:, 1] - d[:, 5], d[:, 1]
    else:
        dx, dz, sgn = d[:, 0] - t[:, 0], d[:, 1] - t[:, 1], 1.0
        lo_t, hi_t, lo_d, hi_d = t[:, 2], t[:, 2] + t[:, 5], d[:, 2], d[:, 2] + d[:, 5]
    co, si = np.cos(t[:, 6]), np.sin(t[:, 6])
    u = np.abs(dx * co + sgn * dz * si)
    v = np.abs(dz * co - sgn * dx * si)

    def span(c, ht, hd):
        return np.maximum(0.0, np.minimum(c + hd, ht) - np.maximum(c - hd, -ht)), np.maximum(c + hd, ht) + np.maximum(
            ht, hd - c)

    ou, eu = span(u, 0.5 * t[:, 3], 0.5 * d[:, 3])
    ov, ev = span(v, 0.5 * t[:, 4], 0.5 * d[:, 4])
    oh = np.maximum(0.0, np.minimum(hi_t, hi_d) - np.maximum(lo_t, lo_d))
    eh = np.maximum(hi_t, hi_d) - np.minimum(lo_t, lo_d)
    inter = ou * ov * oh
    union = t[:, 3] * t[:, 4] * t[:, 5] + d[:, 3] * d[:, 4] * d[:, 5] - inter
    enc = np.maximum(eu * ev * eh, 1e-12)
    union = np.maximum(union, 1e-12)
    return inter / union - (enc - union) / enc


def _boxes(rng, n, spread=5.0):
    return np.column_stack([rng.normal(0, spread, (n, 3)), rng.uniform(0.4, 4.5, (n, 3)), rng.uniform(-4, 4, n)])


@pytest.mark.parametrize("frame", ["camera", "lidar"])
@pytest.mark.parametrize("seed", range(4))
def test_aligned_giou_field_major_equals_row_major(frame, seed):
    rng = np.random.default_rng(seed)
    tracks, dets = _boxes(rng, 9, 2.0), _boxes(rng, 12, 2.0)
    rows, cols = rng.integers(0, 9, 40), rng.integers(0, 12, 40)
    for tr in (tracks, np.asfortranarray(tracks), tracks.T.copy().T):  # any memory layout of the inputs
        assert np.array_equal(aligned_giou_pairs(tr, dets, rows, cols, frame),
                              _aligned_giou_rowmajor(tracks, dets, rows, cols, frame))
    assert aligned_giou_pairs(tracks, dets, rows[:0], cols[:0], frame).shape == (0,)


@pytest.mark.parametrize("seed", range(3))
def test_box_pair_logits_all_velocities_and_layouts(seed):
    """Every pair with a prior velocity (no masking), transposed-view inputs, ids >= 0 and < 0: bitwise
    equal to :func:`pair_logits` for the default heads and a random head with every feature."""
    rng = np.random.default_rng(seed)
    t, n, k = 5, 7, 25
    tracks, dets = _boxes(rng, t), _boxes(rng, n)
    rows, cols = rng.integers(0, t, k), rng.integers(0, n, k)
    giou = rng.uniform(-1, 1, k)
    tvel = rng.normal(size=(t, 2))
    dvel = rng.normal(size=(2, n)).T  # a transposed view, as PCTrack passes it
    tpid, dpid = rng.integers(-1, 3, t).astype(np.float64), rng.integers(-1, 3, n)
    psim, ponly, sc = rng.random(n), (rng.random(n) < 0.3).astype(np.float64), rng.normal(size=n)
    inp = PairInputs(tracks[:, [0, 2]], tvel, tracks[:, 3:6], tracks[:, 6], tpid, dets[:, [0, 2]], dvel,
                     dets[:, 3:6], dets[:, 6], dpid, psim, ponly, sc, giou)
    heads = [default_head(m) for m in ("unified", "motion", "appearance")]
    heads.append(AssociationHead(rng.normal(size=len(FEATURES)), -0.2, "unified", 0.7))
    for head in heads:
        got = box_pair_logits(rows, cols, tracks, dets, giou, head, "camera", track_vel=tvel, det_vel=dvel,
                              track_prior_id=tpid, det_prior_id=dpid, det_prior_sim=psim, det_prior_only=ponly,
                              det_scores=sc)
        assert np.array_equal(got, pair_logits(rows, cols, inp, head))


def _row_softmax_ref(logits, det_rows, n, null):
    out = np.empty(len(logits))
    for i in range(n):
        sel = det_rows == i
        if sel.any():
            top = max(null, logits[sel].max())
            e = np.exp(logits[sel] - top)
            out[sel] = e / (np.exp(null - top) + e.sum())
    return out


@pytest.mark.parametrize("k", [1, 5, 64, 65, 300])
def test_row_softmax_paths(k):
    """Distinct detection rows (the set test up to 64 pairs, bincount above) and repeated rows agree with
    a per-row reference; distinct rows bit for bit with the closed form."""
    rng = np.random.default_rng(k)
    logits = rng.normal(0, 3, k)
    distinct = rng.permutation(k + 3)[:k]
    p = row_softmax(logits, distinct, k + 3, -4.0)
    top = np.maximum(logits, -4.0)
    e = np.exp(logits - top)
    assert np.array_equal(p, e / (np.exp(-4.0 - top) + e))
    rep = rng.integers(0, max(k // 3, 1), k)
    np.testing.assert_allclose(row_softmax(logits, rep, k, -4.0), _row_softmax_ref(logits, rep, k, -4.0),
                               rtol=1e-12, atol=0)


def test_agreement_factor_table_equals_formula_for_long_histories():
    """Hit counts far beyond the per-count table (clipped at the first count whose factor is 1.0)."""
    for tau in (0.7, 2.0, 9.0):
        h = AgreementHistory()
        h.reserve(10)
        ids = np.arange(8)
        h.factor(ids, tau)  # build the cached factor table first: add keeps it in step
        for f in range(400):
            h.add(ids[: 1 + f % 8])
            if f % 37 == 0:
                h.add(np.array([3, 3, 5]))  # a repeated id counts once
        q = np.r_[ids, -1, 9, 10]
        assert np.array_equal(h.factor(q, tau), 1.0 - np.exp(-h.lookup(q) / tau))


def _frames(seed, n_frames=10):
    rng = np.random.default_rng(seed)
    lists, dets = [], []
    for t in range(n_frames):
        m, n = int(rng.integers(0, 9)), int(rng.integers(0, 9))
        base = np.c_[rng.uniform(-10, 10, m), np.full(m, 1.6), rng.uniform(5, 30, m),
                     rng.uniform(0.5, 4.5, (m, 3)), rng.uniform(-3, 3, m)]
        ids = rng.choice([1, 2, 3, 4, 5, 6, 50], m, replace=m > 7)
        lists.append(ObjectList(t, t, base, rng.normal(0, 0.3, (m, 2)), rng.integers(1, 4, m),
                                rng.uniform(0, 0.8, m), ids))
        near = base[rng.permutation(m)[: n // 2]] + rng.normal(0, 0.4, (min(n // 2, m), 7)) * [1, 0, 1, .1, .1, .1, .3]
        near = np.r_[near, near[:1] + [0.3, 0, 0.2, 0, 0, 0, 0]]  # conflicting pairs: JV
        far = np.c_[rng.uniform(-10, 10, n), np.full(n, 1.6), rng.uniform(5, 30, n), rng.uniform(0.5, 4.5, (n, 3)),
                    rng.uniform(-3, 3, n)]
        d = np.r_[near, far][:n]
        dets.append(Detections(np.zeros((len(d), 4)), rng.normal(0, 2, len(d)), rng.integers(1, 4, len(d)),
                               boxes3d=d, has_2d=False))
    return ObjectListStream(lists), dets


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("cfg", [PriorFusionConfig(score_evidence="logit", gate=0.3),
                                 PriorFusionConfig(gate=0.05, candidates=False, class_mismatch=1.0),
                                 PriorFusionConfig(gate=0.02, explain=0.2, size_scale=2.0, beta=0.7)])
def test_fuse_priors_equals_row_major_formulas(seed, cfg):
    """The field-major fusion against the definitions: the paired similarity is :func:`prior_similarity`'s
    (dense, row-major) bit for bit, the fused box is ``det + w (prior - det)`` with the row-major
    inverse-variance weight and yaw handling, provenance rows carry the prior's velocity and id."""
    stream, frames = _frames(seed)
    tables = stream_tables(stream, cfg)
    h = AgreementHistory()
    for t, d in enumerate(frames):
        lst = stream[t]
        factor = h.factor(lst.ids, cfg.agree_tau) if len(lst) else np.zeros(0)
        kappa = max(1.0, h.calibration(cfg.calib_prior))
        f = fuse_priors(d, lst, cfg, classes=[2], history=h, table=tables[t])
        assert np.array_equal(f.dets.boxes3d.shape, (len(f), 7))
        rows = np.nonzero(f.source == SOURCE_BOTH)[0]
        if not len(rows):
            continue
        c = f.prior_index[rows]
        sim = prior_similarity(d.boxes3d, d.classes, lst, cfg)[rows, c]
        assert np.array_equal(f.similarity[rows], sim)
        db, pb = d.boxes3d[rows], lst.boxes3d[c]
        sdet = (cfg.det_sigma + cfg.det_sigma_rel * np.hypot(db[:, 0], db[:, 2])) ** 2
        wp = cfg.beta * sim if cfg.beta != 1.0 else sim
        wp = wp / (np.maximum(lst.sigma[c], cfg.sigma_floor) ** 2 * (kappa if kappa != 1.0 else 1.0)) * factor[c]
        w = wp / (cfg.alpha / sdet + wp)
        step = pb - db
        step[:, 6] = (step[:, 6] + np.pi / 2) % np.pi - np.pi / 2
        want = db + w[:, None] * step
        want[:, 6] = (want[:, 6] + np.pi) % (2.0 * np.pi) - np.pi
        assert np.array_equal(f.dets.boxes3d[rows], want)
        assert np.array_equal(f.velocities[rows], lst.velocities[c])
        assert np.array_equal(f.prior_ids[rows], lst.ids[c]) and np.array_equal(f.agreement[rows], factor[c])
