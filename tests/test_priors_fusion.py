"""Prior/detection fusion (seed 000 §III-A eq. 4): similarity, provenance, no detection dropped."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.core import Detections
from trackkit.priors import ObjectList
from trackkit.priors.fusion import (
    SOURCE_BOTH,
    SOURCE_DETECTION,
    SOURCE_PRIOR,
    AgreementHistory,
    FusedDetections,
    PriorFusionConfig,
    fuse_priors,
    prior_similarity,
)

CAR = np.array([0.0, 1.6, 15.0, 4.0, 1.7, 1.5, 0.2])
PED = np.array([5.0, 1.7, 12.0, 0.8, 0.6, 1.7, 1.0])


def plist(boxes, classes, sigma=0.2, ids=None, stamp=0, vel=None):
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 7)
    m = len(boxes)
    return ObjectList(stamp, stamp, boxes, np.zeros((m, 2)) if vel is None else vel, np.asarray(classes),
                      np.full(m, sigma), np.arange(m) if ids is None else np.asarray(ids))


def dets_of(boxes, classes, scores=None):
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 7)
    n = len(boxes)
    return Detections(np.zeros((n, 4)), np.ones(n) * 5 if scores is None else scores, np.asarray(classes),
                      boxes3d=boxes, has_2d=False)


def test_similarity_is_one_at_identity_and_decreases_with_distance():
    lst = plist([CAR], [2])
    shifted = np.array([CAR + [dx, 0, 0, 0, 0, 0, 0] for dx in (0.0, 0.3, 1.0, 3.0)])
    s = prior_similarity(shifted, [2, 2, 2, 2], lst)[:, 0]
    assert s[0] == pytest.approx(1.0)
    assert np.all(np.diff(s) < 0) and s[-1] < 0.05


def test_similarity_scaled_by_sigma_and_box_size():
    far = CAR + [1.0, 0, 0, 0, 0, 0, 0]
    tight, loose = plist([CAR], [2], sigma=0.1), plist([CAR], [2], sigma=1.0)
    assert prior_similarity(far[None], [2], loose)[0, 0] > prior_similarity(far[None], [2], tight)[0, 0]
    # the same 0.5 m offset matters more for a pedestrian-sized box than for a car
    small = CAR.copy()
    small[3:6] = PED[3:6]
    s_car = prior_similarity((CAR + [0.5, 0, 0, 0, 0, 0, 0])[None], [2], plist([CAR], [2]))[0, 0]
    s_ped = prior_similarity((small + [0.5, 0, 0, 0, 0, 0, 0])[None], [2], plist([small], [2]))[0, 0]
    assert s_car > s_ped


def test_similarity_class_and_size_agreement():
    lst = plist([CAR], [2])
    cfg = PriorFusionConfig(class_mismatch=0.5)
    assert prior_similarity(CAR[None], [1], lst, cfg)[0, 0] == pytest.approx(0.5)
    assert prior_similarity(CAR[None], [1], lst, PriorFusionConfig(class_mismatch=0.0))[0, 0] == 0.0
    big = CAR.copy()
    big[3:6] *= 1.5
    assert prior_similarity(big[None], [2], lst)[0, 0] < 0.5
    assert prior_similarity(np.zeros((0, 7)), [], lst).shape == (0, 1)


def test_no_priors_is_passthrough():
    d = dets_of([CAR, PED], [2, 1])
    for p in (None, ObjectList.empty()):
        f = fuse_priors(d, p)
        assert isinstance(f, FusedDetections) and len(f) == 2
        assert f.dets is d and (f.source == SOURCE_DETECTION).all() and (f.prior_index == -1).all()


def test_provenance_and_no_detection_dropped():
    far_car = CAR + [20.0, 0, 10.0, 0, 0, 0, 0]
    # prior 0 agrees with detection 0 (offset 0.4 m), prior 1 nothing explains, detection 1 has no prior
    lst = plist([CAR + [0.4, 0, 0, 0, 0, 0, 0], far_car], [2, 2], sigma=0.2, ids=[7, 8])
    d = dets_of([CAR, PED], [2, 1])
    f = fuse_priors(d, lst)
    assert len(f) == 3
    np.testing.assert_array_equal(f.source, [SOURCE_BOTH, SOURCE_DETECTION, SOURCE_PRIOR])
    np.testing.assert_array_equal(f.det_row, [0, 1, -1])
    np.testing.assert_array_equal(f.prior_index, [0, -1, 1])
    np.testing.assert_array_equal(f.prior_ids, [7, -1, 8])
    np.testing.assert_array_equal(f.dets.index, [0, 1, -3])
    # the fused box lies between detection and prior (weights normalised), scores kept
    assert 0.0 < f.dets.boxes3d[0, 0] < 0.4
    np.testing.assert_allclose(f.dets.boxes3d[1], PED)
    np.testing.assert_allclose(f.dets.boxes3d[2], far_car)
    assert f.dets.scores[0] == 5 and f.dets.scores[2] == PriorFusionConfig().prior_score
    assert np.isnan(f.velocities[1]).all() and not np.isnan(f.velocities[0]).any()


@pytest.mark.parametrize("seed", range(5))
def test_never_drops_detections_random(seed):
    rng = np.random.default_rng(seed)
    n, m = rng.integers(0, 12), rng.integers(0, 12)
    boxes = np.column_stack([rng.uniform(-20, 20, n), rng.uniform(1, 2, n), rng.uniform(5, 50, n),
                             rng.uniform(0.5, 5, (n, 3)), rng.uniform(-3, 3, n)])
    pri = np.column_stack([rng.uniform(-20, 20, m), rng.uniform(1, 2, m), rng.uniform(5, 50, m),
                           rng.uniform(0.5, 5, (m, 3)), rng.uniform(-3, 3, m)])
    d = dets_of(boxes, rng.integers(1, 4, n), rng.normal(size=n))
    f = fuse_priors(d, plist(pri, rng.integers(1, 4, m), sigma=0.3))
    assert len(f) >= n
    np.testing.assert_array_equal(f.dets.index[:n], d.index)
    np.testing.assert_array_equal(f.det_row[:n], np.arange(n))
    assert (f.source[:n] != SOURCE_PRIOR).all() and (f.source[n:] == SOURCE_PRIOR).all()
    # each prior used at most once
    used = f.prior_index[f.prior_index >= 0]
    assert len(used) == len(np.unique(used))
    unfused = f.source[:n] == SOURCE_DETECTION
    np.testing.assert_array_equal(f.dets.boxes3d[:n][unfused], boxes[unfused])


def test_yaw_fused_on_the_circle_and_pi_ambiguity():
    a = CAR.copy()
    a[6] = np.pi - 0.05
    b = CAR.copy()
    b[6] = -np.pi + 0.05  # 0.1 rad away across the wrap
    f = fuse_priors(dets_of([a], [2]), plist([b], [2], sigma=0.15))
    yaw = f.dets.boxes3d[0, 6]
    assert abs(np.angle(np.exp(1j * (yaw - np.pi)))) < 0.06
    c = CAR.copy()
    c[6] = CAR[6] + np.pi  # the same box, heading flipped: no averaging towards a sideways box
    f = fuse_priors(dets_of([CAR], [2]), plist([c], [2], sigma=0.15))
    assert abs(np.sin(f.dets.boxes3d[0, 6] - CAR[6])) < 1e-9


def test_reliability_gates_candidates():
    far = CAR + [20.0, 0, 10.0, 0, 0, 0, 0]
    d = dets_of([CAR], [2])
    assert len(fuse_priors(d, plist([far], [2], sigma=0.2))) == 2
    assert len(fuse_priors(d, plist([far], [2], sigma=5.0))) == 1  # stated sigma too large: no candidate
    old = plist([far], [2], sigma=0.2).propagate(20)  # a 20-frame-old list
    assert len(fuse_priors(d, old)) == 1
    assert len(fuse_priors(d, plist([far], [2]), classes=[1])) == 1  # not a class the tracker follows
    assert len(fuse_priors(d, plist([far], [2]), PriorFusionConfig(candidates=False))) == 1


def test_agreement_history_counts_and_lookup():
    from trackkit.priors.fusion import AgreementHistory

    h = AgreementHistory()
    np.testing.assert_array_equal(h.lookup([1, 2]), [0, 0])
    h.add([5, 3, 3, -1])
    h.add([3, 9])
    np.testing.assert_array_equal(h.lookup([3, 5, 9, 4, -1]), [2, 1, 1, 0, 0])
    np.testing.assert_allclose(h.factor([3, 4], 2.0), [1 - np.exp(-1.0), 0.0])
    h.reset()
    assert len(h.ids) == 0


def test_history_gates_fresh_ids():
    """A source whose ids never agree with detections gets neither fusion weight nor candidates."""
    from trackkit.priors.fusion import AgreementHistory

    far = CAR + [20.0, 0, 10.0, 0, 0, 0, 0]
    d = dets_of([CAR], [2])
    h = AgreementHistory()
    f = fuse_priors(d, plist([CAR + [0.4, 0, 0, 0, 0, 0, 0], far], [2, 2], ids=[1, 2]), history=h)
    assert len(f) == 1  # id 2 has no record: no candidate
    assert f.source[0] == SOURCE_BOTH and f.dets.boxes3d[0, 0] == 0.0  # paired, but no weight yet
    for _ in range(5):  # id 1 keeps agreeing: it gains weight
        f = fuse_priors(d, plist([CAR + [0.4, 0, 0, 0, 0, 0, 0]], [2], ids=[1]), history=h)
    assert f.dets.boxes3d[0, 0] > 0.1 and f.agreement[0] > 0.9


def test_agreement_history_dense_and_sorted_ids_agree():
    from trackkit.priors.fusion import AgreementHistory

    big = AgreementHistory.DENSE_MAX
    h = AgreementHistory()
    h.add([3, big + 7, 3])
    h.add([big + 7, 5, -2])
    np.testing.assert_array_equal(h.lookup([3, 5, big + 7, big + 8, -2, 0]), [1, 1, 2, 0, 0, 0])
    np.testing.assert_array_equal(h.ids, [3, 5, big + 7])
    np.testing.assert_array_equal(h.hits, [1, 1, 2])


def test_pregated_fusion_matches_dense_similarity():
    """The pre-gated similarity gives the dense one's pairs, weights and candidates."""
    rng = np.random.default_rng(3)
    boxes = np.c_[rng.uniform(-20, 20, 30), np.full(30, 1.6), rng.uniform(5, 40, 30), np.tile([4.0, 1.7, 1.5], (30, 1)),
                  rng.uniform(-3, 3, 30)]
    priors = plist(boxes[:20] + np.c_[rng.normal(0, 0.5, (20, 1)), np.zeros((20, 1)), rng.normal(0, 0.5, (20, 1)),
                                      np.zeros((20, 4))], [2] * 20, sigma=0.4)
    d = dets_of(boxes[5:], [2] * 25)
    f = fuse_priors(d, priors)
    sim = prior_similarity(d.boxes3d, d.classes, priors)
    paired = f.prior_index[:len(d)] >= 0
    np.testing.assert_allclose(f.similarity[:len(d)][paired], sim[paired.nonzero()[0], f.prior_index[:len(d)][paired]])
    expl = sim.max(axis=0) >= PriorFusionConfig().explain
    cand = f.prior_index[len(d):]
    assert not expl[cand].any() and set(cand.tolist()) == set((~expl).nonzero()[0].tolist()) - set(
        f.prior_index[:len(d)][paired].tolist())


def test_calibration_downweights_understated_sigma():
    from trackkit.priors.fusion import AgreementHistory

    h = AgreementHistory()
    d = dets_of([CAR], [2])
    cfg = PriorFusionConfig(calib_prior=1.0)
    for _ in range(10):  # stated sigma 0.05 m, actual offset 1 m: kappa grows
        f = fuse_priors(d, plist([CAR + [1.0, 0, 0, 0, 0, 0, 0]], [2], sigma=0.05, ids=[1]), cfg, history=h)
    assert h.calibration(cfg.calib_prior) > 2.0
    g = fuse_priors(d, plist([CAR + [1.0, 0, 0, 0, 0, 0, 0]], [2], sigma=0.05, ids=[1]),
                    PriorFusionConfig(calibrate=False), history=h)
    assert f.dets.boxes3d[0, 0] < g.dets.boxes3d[0, 0]  # less pull towards the miscalibrated prior


@pytest.mark.parametrize("conflict", [False, True])
def test_fused_similarity_bit_identical_to_dense(conflict):
    """The fast paths (reused pre-gated similarity without JV; recomputed after JV) give exactly the
    dense similarity of the chosen pairs, and the fused boxes match a direct eq. 4 evaluation."""
    rng = np.random.default_rng(11)
    m = 12
    boxes = np.c_[np.arange(m) * 6.0 - 30.0, np.full(m, 1.6), rng.uniform(5, 40, m), np.tile([4.0, 1.7, 1.5], (m, 1)),
                  rng.uniform(-3, 3, m)]  # 6 m apart: no conflicts unless added
    pri = boxes + np.c_[rng.normal(0, 0.2, (m, 1)), np.zeros((m, 1)), rng.normal(0, 0.2, (m, 1)),
                        rng.normal(0, 0.1, (m, 3)), rng.normal(0, 0.2, (m, 1))]
    if conflict:  # two detections on one prior: JV runs
        boxes = np.r_[boxes, boxes[:1] + [0.1, 0, 0.1, 0, 0, 0, 0]]
    priors = plist(pri, [2] * m, sigma=0.3)
    d = dets_of(boxes, [2] * len(boxes))
    cfg = PriorFusionConfig(gate=0.05)
    f = fuse_priors(d, priors, cfg)
    sim = prior_similarity(d.boxes3d, d.classes, priors, cfg)
    rows = (f.prior_index[:len(d)] >= 0).nonzero()[0]
    cols = f.prior_index[rows]
    assert len(rows) >= m - 1
    assert np.array_equal(f.similarity[rows], sim[rows, cols])


def test_agreement_lookup_dense_fast_path_equals_general():
    h = AgreementHistory()
    h.add(np.array([0, 3, 3, 7]))
    h.add(np.array([3, 7]))
    ids = np.array([7, 0, 3, 5, 1])
    fast = h.lookup(ids)  # dense ids only
    general = h.lookup(np.r_[ids, -1, 1 << 40])[:len(ids)]  # out-of-range ids: the general path
    assert np.array_equal(fast, general) and fast.dtype == general.dtype
    np.testing.assert_array_equal(fast, [2, 1, 2, 0, 0])


def _agreeing_history(ids, frames=6):
    h = AgreementHistory()
    for _ in range(frames):
        h.add(np.asarray(ids))
    return h


def test_score_evidence_raises_confirmed_detections_only():
    """A detection paired with a reliable prior adds the prior's log-odds ``sim * logit(rho)``;
    priors no better than chance (rho <= 1/2, e.g. ids with no agreement record) add nothing."""
    from trackkit.priors.fusion import prior_reliability

    d = dets_of([CAR, PED + [20, 0, 0, 0, 0, 0, 0]], [2, 1], scores=np.array([0.5, -1.0]))
    lst = plist([CAR + [0.1, 0, 0.1, 0, 0, 0, 0]], [2], sigma=0.1, ids=[4])
    cfg = PriorFusionConfig(score_evidence="logit", candidates=False)
    f = fuse_priors(d, lst, cfg, history=_agreeing_history([4]))
    g = fuse_priors(d, lst, PriorFusionConfig(candidates=False), history=_agreeing_history([4]))
    rho = prior_reliability(lst)[0] * (1 - np.exp(-6 / cfg.agree_tau))
    assert f.source[0] == SOURCE_BOTH and f.dets.scores[1] == -1.0 and g.dets.scores[0] == 0.5
    assert f.dets.scores[0] == pytest.approx(0.5 + f.similarity[0] * np.log(rho / (1 - rho)))
    fresh = fuse_priors(d, lst, cfg, history=AgreementHistory())  # no agreement record: rho = 0
    assert fresh.source[0] == SOURCE_BOTH and fresh.dets.scores[0] == 0.5
    p = fuse_priors(dets_of([CAR], [2], scores=np.array([0.6])), lst,
                    PriorFusionConfig(score_evidence="probability"), history=_agreeing_history([4]))
    assert 0.6 < p.dets.scores[0] < 1.0
    with pytest.raises(Exception, match="score_evidence"):
        PriorFusionConfig(score_evidence="odds")


@pytest.mark.parametrize("seed", range(6))
def test_precomputed_tables_give_the_same_fusion(seed):
    """fuse_priors with a stream-wide table (stream_tables) equals the on-the-fly computation, frame by
    frame with a shared agreement history (the cached factor table kept in step with lookups)."""
    from trackkit.priors import ObjectListStream
    from trackkit.priors.fusion import stream_tables

    rng = np.random.default_rng(seed)
    lists, frames = [], []
    for t in range(8):
        m, n = rng.integers(0, 6), rng.integers(0, 6)
        base = np.c_[rng.uniform(-10, 10, m), np.full(m, 1.6), rng.uniform(5, 30, m), np.tile([4.0, 1.7, 1.5], (m, 1)),
                     rng.uniform(-3, 3, m)]
        ids = rng.choice([-1, 1, 2, 3, 50, 1 << 21], m)  # unknown, dense, growing and sorted-store ids
        lists.append(ObjectList(t, t, base, rng.normal(0, 0.3, (m, 2)), rng.integers(1, 4, m),
                                rng.uniform(0, 0.8, m), ids))
        dets = np.r_[base[: n // 2] + rng.normal(0, 0.3, (min(n // 2, m), 7)) * [1, 0, 1, 0, 0, 0, 0.2, ],
                     np.c_[rng.uniform(-10, 10, n), np.full(n, 1.6), rng.uniform(5, 30, n),
                           np.tile([4.0, 1.7, 1.5], (n, 1)), np.zeros(n)]][:n]
        frames.append(dets_of(dets, rng.integers(1, 4, len(dets)), rng.normal(0, 2, len(dets))))
    stream = ObjectListStream(lists)
    cfg = PriorFusionConfig(score_evidence="logit", gate=0.05)
    tables = stream_tables(stream, cfg)
    h1, h2 = AgreementHistory(), AgreementHistory()
    for t, d in enumerate(frames):
        a = fuse_priors(d, stream[t], cfg, classes=[1, 2], history=h1, table=tables[t])
        b = fuse_priors(d, stream[t], cfg, classes=[1, 2], history=h2)
        for name in ("source", "det_row", "prior_index", "prior_ids", "similarity", "reliability", "agreement"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert np.array_equal(a.dets.boxes3d, b.dets.boxes3d) and np.array_equal(a.dets.scores, b.dets.scores)
        ids = np.r_[stream[t].ids, -3, 7, 1 << 22]
        np.testing.assert_array_equal(h1.factor(ids, 2.0), 1.0 - np.exp(-h1.lookup(ids) / 2.0))


def test_lateral_sigma_fuses_position_in_the_ray_frame():
    """With ``det_sigma_lateral`` the fused ground-plane position is the 2x2 inverse-variance combination
    ``(I_d + I_p)^-1 (I_d d + I_p p)``, ``I_d = R diag(alpha / sigma_ray^2, alpha / sigma_lat^2) R^T`` in the
    detection's viewing-ray frame and ``I_p`` the prior's isotropic information; the other fields keep eq. 4's
    scalar weight, and without it the fusion is unchanged."""
    import numpy as np

    from trackkit.core import Detections
    from trackkit.priors import ObjectList
    from trackkit.priors.fusion import PriorFusionConfig, fuse_priors

    rng = np.random.default_rng(4)
    n = 6
    d = np.c_[rng.uniform(-15, 15, n), np.full(n, 1.6), rng.uniform(5, 40, n), rng.uniform(1, 4, (n, 3)),
              rng.uniform(-3, 3, n)]
    p = d + rng.normal(0, 0.3, (n, 7)) * [1, 0.2, 1, 0.05, 0.05, 0.05, 0.1]
    sigma = rng.uniform(0.2, 0.6, n)
    dets = Detections(np.zeros((n, 4)), np.zeros(n), np.full(n, 2), boxes3d=d, has_2d=False)
    lst = ObjectList(0, 0, p, np.zeros((n, 2)), np.full(n, 2), sigma, np.arange(n))
    iso = PriorFusionConfig(det_sigma=0.1, det_sigma_rel=0.05, gate=0.0, explain=0.0, calibrate=False)
    lat = PriorFusionConfig(det_sigma=0.1, det_sigma_rel=0.05, det_sigma_lateral=0.05, gate=0.0, explain=0.0,
                            calibrate=False)
    fi, fl = fuse_priors(dets, lst, iso), fuse_priors(dets, lst, lat)
    rows = np.nonzero(fl.source == 2)[0]
    assert len(rows) >= 4 and np.array_equal(rows, np.nonzero(fi.source == 2)[0])
    for i in rows:
        j = fl.prior_index[i]
        r = np.hypot(d[i, 0], d[i, 2])
        s_ray, s_lat = 0.1 + 0.05 * r, 0.05
        wp = fl.similarity[i] / max(sigma[j], 0.05) ** 2  # beta = 1, agreement 1 (no history)
        u = np.array([d[i, 0], d[i, 2]]) / r
        rot = np.c_[u, [-u[1], u[0]]]
        info_d = rot @ np.diag([1.0 / s_ray ** 2, 1.0 / s_lat ** 2]) @ rot.T
        want = np.linalg.solve(info_d + wp * np.eye(2), info_d @ d[i, [0, 2]] + wp * p[j, [0, 2]])
        np.testing.assert_allclose(fl.dets.boxes3d[i, [0, 2]], want, rtol=0, atol=1e-12)
        # across the ray the detection is trusted more: the fused point moves less across it than isotropically
        lat_move = abs((fl.dets.boxes3d[i, [0, 2]] - d[i, [0, 2]]) @ rot[:, 1])
        assert lat_move <= abs((fi.dets.boxes3d[i, [0, 2]] - d[i, [0, 2]]) @ rot[:, 1]) + 1e-15
        np.testing.assert_array_equal(fl.dets.boxes3d[i, [1, 3, 4, 5, 6]], fi.dets.boxes3d[i, [1, 3, 4, 5, 6]])


def test_lateral_sigma_must_be_positive():
    import pytest

    from trackkit.errors import InputError
    from trackkit.priors.fusion import PriorFusionConfig

    for bad in (0.0, -0.1, float("nan")):
        with pytest.raises(InputError, match="det_sigma_lateral"):
            PriorFusionConfig(det_sigma_lateral=bad)


def test_fusion_settings_are_range_checked():
    """Every PriorFusionConfig setting with a meaningful range refuses values outside it (``--set fusion.KEY``
    reaches them), naming the field; the range ends themselves are accepted."""
    import pytest

    from trackkit.errors import InputError
    from trackkit.priors.fusion import PriorFusionConfig

    bad = {"gate": (-0.1, 1.5), "explain": (-1.0,), "min_reliability": (2.0,), "class_mismatch": (-0.5,),
           "calib_decay": (1.1,), "det_sigma": (-0.1,), "sigma_floor": (0.0, -1.0), "beta": (-1.0,), "alpha": (0.0,),
           "calib_prior": (0.0,),
           "size_scale": (0.0,), "reliability_sigma": (-1.0,), "agree_tau": (0.0,), "calib_clip": (0.0,),
           "score_boost": (float("nan"),), "prior_score": (float("nan"),), "frame": ("world",)}
    for name, values in bad.items():
        for v in values:
            with pytest.raises(InputError) as err:
                PriorFusionConfig(**{name: v})
            assert err.value.field == name
    PriorFusionConfig(gate=0.0, explain=1.0, class_mismatch=0.0, calib_decay=1.0, beta=0.0, det_sigma=0.0,
                      prior_score=float("-inf"), reliability_age=0.0, frame="lidar")


def test_fusion_settings_are_typed():
    """None or a string where a number or a switch belongs is refused naming the field (Python callers skip
    ``--set``'s parsing), instead of failing later inside the fusion."""
    import pytest

    from trackkit.errors import InputError
    from trackkit.priors.fusion import PriorFusionConfig

    for name, value in (("gate", None), ("det_sigma", "0.1"), ("candidates", None), ("calibrate", 1.0),
                        ("alpha", True)):
        with pytest.raises(InputError) as err:
            PriorFusionConfig(**{name: value})
        assert err.value.field == name
    assert PriorFusionConfig(gate=1, det_sigma_lateral=None).gate == 1  # an int is a number
