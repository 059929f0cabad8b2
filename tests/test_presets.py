"""The ``bytetrack`` and ``botsort`` presets (issue 16, point 4)."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.core import Detections
from trackkit.errors import InputError
from trackkit.trackers import available_trackers, make_tracker
from trackkit.trackers.presets import BoTSORTConfig, ByteTrackConfig


def _d(boxes, scores, emb=None):
    return Detections(np.asarray(boxes, float).reshape(-1, 4), np.asarray(scores, float), embeddings=emb)


BOX = [100, 100, 140, 200]


def test_registered_with_published_defaults():
    assert {"bytetrack", "botsort"} <= set(available_trackers())
    b = make_tracker("bytetrack").config
    assert (b.high_thresh, b.low_thresh, b.new_track_thresh, b.match_thresh_high, b.match_thresh_low,
            b.match_thresh_unconfirmed, b.max_age, b.motion, b.fuse_score, b.duplicate_iou) == \
        (0.5, 0.1, 0.6, 0.8, 0.5, 0.7, 30, "xyah", True, 0.85)
    s = make_tracker("botsort").config
    assert (s.high_thresh, s.new_track_thresh, s.appearance_fusion, s.appearance_max_distance,
            s.appearance_iou_gate, s.embedding_momentum, s.cmc) == (0.6, 0.7, "min", 0.25, 0.5, 0.9, "ecc")
    for cls in (ByteTrackConfig, BoTSORTConfig):
        assert "original" in cls.__doc__ and "=====" in cls.__doc__  # the differences table
    with pytest.raises(InputError):
        make_tracker("botsort", cmc="sift")


def test_first_frame_reported_then_second_match_confirms():
    t = make_tracker("bytetrack")
    assert t.update(_d([BOX], [0.9])).ids.tolist() == [1]  # frame 1: at once
    out = t.update(_d([BOX, [400, 100, 440, 200]], [0.9, 0.9]))
    assert out.ids.tolist() == [1]  # the newborn is not reported in its birth frame
    assert sorted(t.update(_d([BOX, [400, 100, 440, 200]], [0.9, 0.9])).ids.tolist()) == [1, 2]


def test_birth_needs_new_track_thresh():
    t = make_tracker("bytetrack")
    t.update(_d([BOX], [0.55]))  # high (>= 0.5) but below 0.6: no track
    assert len(t.bank) == 0


def test_low_detections_do_not_revive_lost_tracks():
    frames = [_d([BOX], [0.9])] * 3 + [_d([], [])] + [_d([BOX], [0.3])]
    bt, lm = make_tracker("bytetrack"), make_tracker("lmot", min_hits=1, match_thresh_low=0.5,
                                                     high_thresh=0.5)
    for f in frames:
        out_bt, out_lm = bt.update(f), lm.update(f)
    assert len(out_bt) == 0  # ByteTrack: stage 2 offers only tracks tracked in the previous frame
    assert out_lm.ids.tolist() == [1]  # LMOT's stage 2 takes every remaining track


def test_unconfirmed_tracks_match_after_confirmed_ones():
    t = make_tracker("bytetrack")
    t.update(_d([], []))
    t.update(_d([BOX], [0.9]))  # a tentative track
    assert t.update(_d([[102, 101, 142, 201]], [0.9])).ids.tolist() == [1]
    t2 = make_tracker("bytetrack", match_thresh_unconfirmed=0.01)
    t2.update(_d([], []))
    t2.update(_d([BOX], [0.9]))
    out = t2.update(_d([[110, 100, 150, 200]], [0.9]))  # too far for the 0.01 limit: the track dies
    assert len(out) == 0 and t2.bank.ids.tolist() == [2]


def test_duplicate_lost_and_tracked_tracks_keep_the_older():
    t = make_tracker("bytetrack")
    for _ in range(5):
        t.update(_d([BOX], [0.9]))  # track 1, 5 frames old
    t.update(_d([[300, 100, 340, 200]], [0.9]))  # 1 lost; 2 born far away
    # a new track 3 born on top of the lost 1 (stage 1 cost limit 0.01 stops the match)
    t.config.match_thresh_high = 0.001
    t.update(_d([[300, 100, 340, 200], [100.5, 100, 140.5, 200]], [0.9, 0.9]))
    assert 1 in t.bank.ids.tolist() and 3 not in t.bank.ids.tolist()


def test_no_duplicate_removal_when_disabled():
    t = make_tracker("bytetrack", duplicate_iou="1")  # as --set duplicate_iou=1
    for _ in range(5):
        t.update(_d([BOX], [0.9]))
    t.update(_d([[300, 100, 340, 200]], [0.9]))
    t.config.match_thresh_high = 0.001
    t.update(_d([[300, 100, 340, 200], [100.5, 100, 140.5, 200]], [0.9, 0.9]))
    assert {1, 3} <= set(t.bank.ids.tolist())


def _textured(shift):
    """A smooth random texture seen by a camera panned ``shift`` px to the left."""
    import cv2

    rng = np.random.default_rng(0)
    big = cv2.GaussianBlur((rng.random((300, 400)) * 255).astype(np.uint8), (0, 0), 4)
    big = cv2.normalize(big, None, 0, 255, cv2.NORM_MINMAX)
    return np.dstack([big[20:260, 40 - shift:360 - shift]] * 3)


def test_botsort_compensates_camera_motion_with_frames_only():
    t = make_tracker("botsort")
    box = np.array([[100, 80, 140, 180]], float)
    t.update(_d(box, [0.9]), _textured(0))
    t.update(_d(box + [12, 0, 12, 0], [0.9]), _textured(12))
    assert abs(t.last_warp[0, 2] - 12) < 1.5  # ECC found the 12 px pan
    nf = make_tracker("botsort")
    nf.update(_d(box, [0.9]))
    nf.update(_d(box + [12, 0, 12, 0], [0.9]))
    np.testing.assert_array_equal(nf.last_warp, np.eye(2, 3))  # no frame: no compensation


def test_botsort_uses_embeddings_bytetrack_ignores_them():
    t = make_tracker("botsort")
    t.update(_d([BOX], [0.9], [[1.0, 0.0]]))
    assert t.bank.embeddings is not None and t.bank.embeddings.shape == (1, 2)
    b = make_tracker("bytetrack")
    b.update(_d([BOX], [0.9], [[1.0, 0.0]]))
    assert b.bank.embeddings is None


def test_botsort_without_frames_or_embeddings_is_bytetrack_with_its_thresholds():
    rng = np.random.default_rng(3)
    seq = []
    for t in range(40):
        c = np.array([[50 + 3 * t, 60], [300 - 2 * t, 80], [200, 200 + t]], float)
        boxes = np.concatenate([c, c + [30, 70]], 1) + rng.normal(0, 1.5, (3, 4))
        keep = rng.random(3) > 0.15
        seq.append(_d(boxes[keep], rng.uniform(0.3, 1.0, keep.sum())))
    a = make_tracker("botsort")
    b = make_tracker("bytetrack", high_thresh=0.6, new_track_thresh=0.7)
    for d in seq:
        oa, ob = a.update(d), b.update(d)
        assert oa.ids.tolist() == ob.ids.tolist()
        np.testing.assert_allclose(oa.boxes, ob.boxes, atol=1e-9)
