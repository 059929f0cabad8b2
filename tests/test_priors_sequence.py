"""Fusion of a whole sequence in one pass (:mod:`trackkit.priors.sequence`) equals frame-by-frame
:func:`fuse_priors` bit for bit, and PC-Track given its frames (``set_priors(stream, frames=...)``)
tracks exactly as without them, including the frames it must fuse alone (source calibration above
1, detections other than the announced ones, explicit lists)."""
from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from trackkit.core import Detections
from trackkit.io.kitti import label_path, read_kitti_labels
from trackkit.priors import ObjectList, ObjectListStream, sequence
from trackkit.priors.fusion import AgreementHistory, PriorFusionConfig, fuse_priors
from trackkit.priors.polg import POLGConfig, generate_object_lists, uninformative_object_lists
from trackkit.priors.sequence import fuse_sequence
from trackkit.trackers.pctrack import PCTrack, PCTrackConfig
from trackkit.trackers.run3d import kitti_sequence_frames

FUSED = ("source", "det_row", "prior_index", "prior_ids", "similarity", "reliability", "velocities", "agreement")
DETS = ("boxes", "scores", "classes", "boxes3d", "index")
TRACKS = ("ids", "boxes", "scores", "classes", "states", "det_index", "boxes3d", "velocities")
CAR = 2


def _sequence(seed: int, n_frames: int = 40, sigma_hi: float = 0.8, embed: bool = False):
    """Random frames of one detection class (CAR) near random object lists of three classes: repeated
    and negative ids, an id beyond the dense history store, conflicting pairs (two detections near one
    prior), frames without detections, without a list, with an empty list, and late lists (used
    propagated)."""
    rng = np.random.default_rng(seed)
    lists, dets = [], []
    objects = np.c_[rng.uniform(-10, 10, 8), np.full(8, 1.6), rng.uniform(5, 30, 8), rng.uniform(0.5, 4.5, (8, 3)),
                    rng.uniform(-3, 3, 8)]
    vel = rng.normal(0, 0.3, (8, 2))
    for t in range(n_frames):
        objects[:, 0] += vel[:, 0]
        objects[:, 2] += vel[:, 1]
        m = int(rng.integers(0, 9)) if t % 11 != 5 else 0
        pick = rng.permutation(8)[:m]
        ids = np.array([1, 2, 3, -1, 5, 6, 1 << 21, 50])[pick]
        if m >= 4:
            ids[1] = ids[0]  # a repeated id within a list
        boxes = objects[pick] + rng.normal(0, 0.2, (m, 7)) * [1, 0, 1, .05, .05, .05, .2]
        delay = 2 if t % 7 == 3 else 0
        if t % 13 != 8:  # some frames get no list of their own (the previous one is propagated)
            lists.append(ObjectList(t, t + delay, boxes, vel[pick], rng.choice([1, 2, 2, 3], m),
                                    rng.uniform(0, sigma_hi, m), ids))
        n = int(rng.integers(0, 7)) if t % 9 != 4 else 0
        near = objects[rng.permutation(8)[: n // 2]] + rng.normal(0, 0.4, (n // 2, 7)) * [1, 0, 1, .1, .1, .1, .3]
        if len(near):
            near = np.r_[near, near[:1] + [0.3, 0, 0.2, 0, 0, 0, 0]]  # two detections for one prior: JV
        far = np.c_[rng.uniform(-10, 10, n), np.full(n, 1.6), rng.uniform(5, 30, n), rng.uniform(0.5, 4.5, (n, 3)),
                    rng.uniform(-3, 3, n)]
        d = np.r_[near, far][:n]
        dets.append(Detections(rng.uniform(0, 100, (len(d), 4)).cumsum(axis=1), rng.normal(0.5, 2, len(d)),
                               np.full(len(d), CAR), rng.normal(0, 1, (len(d), 4)) if embed else None, boxes3d=d))
    return ObjectListStream(lists), dets


CONFIGS = [
    PriorFusionConfig(score_evidence="logit", gate=0.3),
    PriorFusionConfig(gate=0.05, explain=0.2, size_scale=2.0, beta=0.7, score_boost=0.5, fuse_stale=False),
    PriorFusionConfig(gate=0.02, candidates=False, class_mismatch=1.0, calibrate=False),
    PriorFusionConfig(score_evidence="logit", det_sigma=0.1, det_sigma_rel=0.05, det_sigma_lateral=0.1),  # camera-like
    PriorFusionConfig(score_evidence="probability", det_sigma=0.0, det_sigma_rel=0.01, min_reliability=0.1,
                      calibrate=False),  # (sigma 0 detections: every calibration would exceed 1)
]


def _assert_fused_equal(a, b, where):
    for f in FUSED:
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), (where, f)
    for f in DETS:
        assert np.array_equal(getattr(a.dets, f), getattr(b.dets, f), equal_nan=True), (where, f)
    assert (a.dets.embeddings is None) == (b.dets.embeddings is None), where
    if a.dets.embeddings is not None:
        assert np.array_equal(a.dets.embeddings, b.dets.embeddings), where


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("cfg", CONFIGS)
@pytest.mark.parametrize("chunked", [False, True])
def test_sequence_pass_equals_frame_by_frame(seed, cfg, chunked, monkeypatch):
    """Every field of every frame; ``chunked``: at most 60 pairs a chunk (each chunk starting from the
    history of the earlier ones), with embeddings on the detections."""
    if chunked:
        monkeypatch.setattr(sequence, "MAX_PAIRS", 60)
    stream, frames = _sequence(seed, embed=chunked)
    lists = [None if stream.latest(t) is None else stream.at(t) for t in range(len(frames))]
    seq = fuse_sequence(frames, lists, [None] * len(frames), cfg)
    assert seq is not None
    h = AgreementHistory()
    checked = 0
    for t, d in enumerate(frames):
        s = seq.slot[t]
        lst = lists[t]
        assert (s < 0) == (lst is None or len(lst) == 0)
        if s < 0:
            continue
        kappa_one = not cfg.calibrate or h.calibration(cfg.calib_prior) <= 1.0
        bare = fuse_priors(d, lst, cfg, classes=np.zeros(0, dtype=np.int64), history=copy.deepcopy(h))
        before = (h.res_sum, h.res_n)
        ref = fuse_priors(d, lst, cfg, classes=[CAR], history=h)
        if kappa_one:
            _assert_fused_equal(seq.frame(s, True), ref, (t, "with candidates"))
            _assert_fused_equal(seq.frame(s, False), bare, (t, "without candidates"))
            checked += 1
        if cfg.calibrate and seq.pairs[s]:  # the running sums the tracker keeps from the pass's residuals
            assert h.res_sum == cfg.calib_decay * before[0] + seq.residual_sum[s]
            assert h.res_n == cfg.calib_decay * before[1] + seq.pairs[s]
        assert seq.u[s] >= seq.k[s]
    assert checked >= 5
    replayed = AgreementHistory()
    seq.replay(replayed, 0, len(seq.frames_of_slot))
    assert np.array_equal(replayed.ids, h.ids) and np.array_equal(replayed.hits, h.hits)


def test_sequence_pass_refuses_what_it_cannot_reproduce():
    stream, frames = _sequence(0)
    lists = [None if stream.latest(t) is None else stream.at(t) for t in range(len(frames))]
    mixed = [Detections(d.boxes, d.scores, np.arange(len(d)) % 3 + 1, boxes3d=d.boxes3d) for d in frames]
    assert fuse_sequence(mixed, lists, [None] * len(frames), PriorFusionConfig()) is None  # candidates of 3 classes
    assert fuse_sequence(mixed, lists, [None] * len(frames), PriorFusionConfig(candidates=False)) is not None
    lidar = PriorFusionConfig(frame="lidar")
    assert fuse_sequence(frames, lists, [None] * len(frames), lidar) is None  # fuse_priors raises at the frame
    empty = fuse_sequence(frames, [None] * len(frames), [None] * len(frames), PriorFusionConfig())
    assert empty is not None and set(empty.slot) == {-1}


def _track(cfg, stream, frames, with_frames, feed=None):
    tr = PCTrack(cfg)
    tr.set_priors(stream, frames=frames if with_frames else None)
    out = [tr.update(d if feed is None else feed(t, d)) for t, d in enumerate(frames)]
    return out, tr


def _assert_tracks_equal(a, b):
    assert len(a) == len(b)
    for t, (x, y) in enumerate(zip(a, b)):
        for f in TRACKS:
            assert np.array_equal(getattr(x, f), getattr(y, f), equal_nan=True), (t, f)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("sigma_hi", [0.8, 0.0])  # 0.0: the source states sigma 0, its calibration exceeds 1
@pytest.mark.parametrize("chunked", [False, True])
def test_pctrack_with_frames_tracks_identically(seed, sigma_hi, chunked, monkeypatch):
    from trackkit.trackers import pctrack

    if chunked:
        monkeypatch.setattr(sequence, "MAX_PAIRS", 60)
    stream, frames = _sequence(seed, 60, sigma_hi)
    cfg = PCTrackConfig.kitti("Car")
    cfg.min_hits = 1
    ref, tr_ref = _track(cfg, stream, frames, False)
    alone = []
    monkeypatch.setattr(pctrack, "fuse_priors", lambda *a, **k: alone.append(1) or fuse_priors(*a, **k))
    out, tr = _track(cfg, stream, frames, True)
    assert tr._seq is not None  # the pass served the sequence to the end
    _assert_tracks_equal(ref, out)
    assert sum(len(t) for t in out) > 20
    h, g = tr.history, tr_ref.history
    assert np.array_equal(h.ids, g.ids) and np.array_equal(h.hits, g.hits)
    assert (h.res_sum, h.res_n) == (g.res_sum, g.res_n)
    if sigma_hi == 0.0:  # a source stating sigma 0 under-states its error: kappa > 1, frames fused alone
        assert len(alone) > 0
    assert len(alone) < sum(s >= 0 for s in tr._seq.slot)  # ... and the pass served the others


def test_pctrack_falls_back_when_the_updates_differ_from_the_frames():
    stream, frames = _sequence(3, 50)
    cfg = PCTrackConfig.kitti("Car")
    ref, _ = _track(cfg, stream, frames, False)
    copies, tr = _track(cfg, stream, frames, True, feed=lambda t, d: copy.copy(d) if t == 20 else d)
    assert tr._seq is None  # an update with other detections: fused frame by frame from there on
    _assert_tracks_equal(ref, copies)
    # an explicit list mid-sequence (fused alone, and the pass is dropped)
    a, b = PCTrack(cfg), PCTrack(cfg)
    a.set_priors(stream)
    b.set_priors(stream, frames=frames)
    for t, d in enumerate(frames):
        lst = stream.at(t) if t == 30 else None
        _assert_tracks_equal([a.update(d, priors=lst)], [b.update(d, priors=lst)])
    assert b._seq is None
    # a replaced fusion config mid-sequence
    a, b = PCTrack(cfg), PCTrack(dataclasses.replace(cfg))
    a.set_priors(stream)
    b.set_priors(stream, frames=frames)
    for t, d in enumerate(frames):
        if t == 25:
            a.config.fusion = b.config.fusion = dataclasses.replace(cfg.fusion, gate=0.5)
        _assert_tracks_equal([a.update(d)], [b.update(d)])


@pytest.mark.parametrize("cls", ["Car", "Pedestrian", "Cyclist"])
@pytest.mark.parametrize("lists", ["polg", "delay", "noise"])
def test_pctrack_kitti_identical_with_frames(kitti_root, cls, lists):
    root = kitti_root / "train"
    labels = read_kitti_labels(label_path(root, "0000"))
    if lists == "noise":
        stream = uninformative_object_lists(labels, POLGConfig(), key="0000")
    else:
        stream = generate_object_lists(labels, POLGConfig(delay=2 if lists == "delay" else 0), key="0000")
    frames = kitti_sequence_frames(root, "0000", cls)
    ref, _ = _track(PCTrackConfig.kitti(cls), stream, frames, False)
    out, tr = _track(PCTrackConfig.kitti(cls), stream, frames, True)
    assert tr._seq is not None
    _assert_tracks_equal(ref, out)


@pytest.mark.parametrize("candidates", [True, False])
def test_pctrack_drops_the_pass_on_empty_updates_it_did_not_announce(candidates):
    """``update(None)`` or other empty detections than ``frames[t]`` (frames skipped before any fusion: no track
    yet, or candidates off) stop the pass there: the tracks and the history equal frame-by-frame fusion's."""
    stream, frames = _sequence(2, 50)
    cfg = PCTrackConfig.kitti("Car")
    cfg.fusion = dataclasses.replace(cfg.fusion, candidates=candidates)
    empty = Detections.empty(with_3d=True)
    for feed in (lambda t, d: None if t < 3 else d, lambda t, d: empty if 10 <= t < 13 else d):
        ref, tr_ref = _track(cfg, stream, frames, False, feed=feed)
        out, tr = _track(cfg, stream, frames, True, feed=feed)
        _assert_tracks_equal(ref, out)
        h, g = tr.history, tr_ref.history
        assert np.array_equal(h.ids, g.ids) and np.array_equal(h.hits, g.hits)
        assert tr._seq is None
