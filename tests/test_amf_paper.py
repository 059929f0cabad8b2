"""AMF's paper-path options (issue 15; seed ``004_1cca9724dae8e470.txt`` §3.3, Alg. 1, §4.2), one by one."""
from __future__ import annotations

import numpy as np

from trackkit.association.adaptive import MotionMode
from trackkit.association.relation import RelationConfig, relation_similarity, relation_vectors
from trackkit.core import Detections
from trackkit.datasets.synthetic import moving_camera_scene, scenario
from trackkit.trackers.amf import AMF, AMFConfig


def _grid(shift: float, n: int = 40, seed: int = 0):
    rng = np.random.default_rng(seed)
    c = rng.uniform(50, 900, (n, 2))
    wh = rng.uniform(18, 30, (n, 2))
    base = np.concatenate([c - wh / 2, c + wh / 2], 1)
    frames = [base + rng.normal(0, 0.5, base.shape) for _ in range(6)]
    frames.append(base + np.array([shift, shift / 2, shift, shift / 2]))
    return frames


def test_raw_vectors_and_plain_cosine():
    pts = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 5.0], [100.0, 100.0]])
    v, ok = relation_vectors(pts, radius=10.0, normalize=False)
    np.testing.assert_allclose(v[0], [np.pi / 2, 5.0, 3.0])  # [theta rad, l_max px, l_min px]
    boxes = np.concatenate([pts - 2, pts + 2], 1)
    cfg = RelationConfig(radius=10.0, center=False, normalize=False)
    sim = relation_similarity(boxes, boxes, cfg)
    vv = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
    expect = vv @ vv.T
    expect[~ok] = 0
    expect[:, ~ok] = 0
    np.testing.assert_allclose(sim, expect, atol=1e-12)
    amf = AMF(AMFConfig(relation_center=False, relation_normalize=False))
    assert not amf.relation.center and not amf.relation.normalize


def test_relation_filter_decisive_in_abnormal_mode():
    """consistency/refine_motion off: no global warp, the relation filter's matches restart at
    their detections (the tracker's box is the detection's)."""
    frames = _grid(120.0)
    amf = AMF(AMFConfig(consistency=False, refine_motion=False, appearance="none"))
    for boxes in frames:
        out = amf.update(Detections(boxes, np.full(len(boxes), 0.9)))
    assert amf.last_mode == MotionMode.ABNORMAL
    np.testing.assert_array_equal(amf.last_warp, np.eye(2, 3))
    assert len(out) >= 30
    np.testing.assert_allclose(out.boxes, frames[-1][out.det_index], atol=1e-6)


def _swap_scene():
    """Five still objects with one-hot embeddings; in the last frame 0 and 1 trade places."""
    c = np.array([[100.0, 100], [130, 100], [400, 300], [600, 100], [800, 400]])
    boxes = np.concatenate([c - 15, c + 15], 1)
    emb = np.eye(5)
    frames = [(boxes, emb)] * 5
    swapped = boxes[[1, 0, 2, 3, 4]]
    frames.append((swapped, emb))  # det 0 (embedding 0) now at object 1's place
    return frames


def test_appearance_association_before_mode_check():
    def ids(cfg):
        t = AMF(cfg)
        for b, e in _swap_scene():
            out = t.update(Detections(b, np.full(5, 0.9), embeddings=e))
            if t.frame_count == 5:
                first = dict(zip(out.det_index.tolist(), out.ids.tolist()))
        return first, dict(zip(out.det_index.tolist(), out.ids.tolist()))

    base = {"appearance": "detector", "refine_motion": False, "mode_min_tracks": 99, "match_thresh_high": 0.99}
    before, after = ids(AMFConfig(appearance_first=True, **base))
    assert after == before  # identities follow the embeddings
    before, after = ids(AMFConfig(appearance_first=False, **base))
    assert after[0] == before[1] and after[1] == before[0]  # IoU alone follows the places


def test_appearance_stage_counts_for_the_mode():
    """A frame where the feature stage matches everything is normal, not abnormal."""
    t = AMF(AMFConfig(appearance="detector", appearance_first=True))
    for b, e in _swap_scene()[:5]:
        t.update(Detections(b + [300, 0, 300, 0], np.full(5, 0.9), embeddings=e) if t.frame_count == 4
                 else Detections(b, np.full(5, 0.9), embeddings=e))
    assert t.last_mode == MotionMode.NORMAL


def test_detection_threshold():
    cfg = AMFConfig(detection_thresh=0.4)
    assert cfg.high_thresh == cfg.low_thresh == cfg.new_track_thresh == 0.4
    boxes = np.array([[0.0, 0, 20, 20], [100, 100, 120, 120]])
    t = AMF(cfg)
    for _ in range(4):
        out = t.update(Detections(boxes, np.array([0.9, 0.35])))
    assert len(t.bank) == 1 and out.det_index.tolist() == [0]


def test_paper_preset_combines_them():
    c = AMFConfig.paper()
    assert (c.detection_thresh, c.mode_threshold, c.appearance_first, c.consistency, c.refine_motion,
            c.relation_center, c.relation_normalize, c.cmc) == (0.4, 0.6, True, False, False, False, False, "none")
    assert c.appearance_gate == 2.0
    assert AMFConfig.paper(max_age=5).max_age == 5
    s = moving_camera_scene(scenario("sudden_turn", n_frames=30), seed=4)
    t = AMF(c)
    modes = []
    for f in range(1, 31):
        out = t.update(s.frame_detections(f), s.render(f))
        modes.append(t.last_mode)
    assert len(out) > 0 and t.bank.embeddings is not None


def test_reacquire_stage_takes_back_a_lost_track_off_by_a_box():
    from trackkit.association.adaptive import reacquire_stage

    pred = np.array([[0.0, 0, 10, 10], [100, 100, 110, 110]])
    dets = Detections(np.array([[12.0, 0, 22, 10], [300, 300, 310, 310]]), np.full(2, 0.9))
    a = reacquire_stage(pred, dets, np.arange(2), np.arange(2), gate=1.5)
    assert a.pairs.tolist() == [[0, 0]] and a.unmatched_tracks.tolist() == [1]
    assert not len(reacquire_stage(pred, dets, np.arange(2), np.arange(2), gate=1.0).pairs)


def test_out_of_view_tracks_do_not_age():
    """A lost track predicted outside the frame survives past max_age (the warps carry it)."""
    img = np.zeros((200, 300, 3), np.uint8)
    box = np.array([[140.0, 90, 160, 110]])
    others = np.array([[20.0, 20, 40, 40], [250, 150, 270, 170], [20, 150, 40, 170]])

    def run(hold):
        t = AMF(AMFConfig(max_age=5, appearance="none", out_of_view_hold=hold, mode_min_tracks=99,
                          refine_motion=False, reacquire_gate=None))
        for _ in range(5):
            out = t.update(Detections(np.concatenate([box, others]), np.full(4, 0.9)), img)
        tid = int(out.ids[out.det_index == 0][0])
        row = t.bank.ids == tid
        t.bank.x[row, 0] = 400.0  # the camera carried it out of view (centre x 400 > width 300)
        t.bank.x[row, 4:] = 0.0
        for _ in range(10):  # unseen for 10 > max_age frames, the camera moving abruptly meanwhile
            t._last_abnormal = t.frame_count  # (as if the previous frame had been abnormal)
            t.update(Detections(others, np.full(3, 0.9)), img)
        return (t.bank.ids == tid).any()

    assert not run(False)
    assert run(True)
