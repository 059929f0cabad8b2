"""fp-train memory bounded in frames (issue 17): the FP-SVM's labels and context features are computed
in blocks of frames, bit-identical to the one-batch computation, with temporary memory that does not
grow with the number of frames (only the per-row features and labels do, which training needs)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests._memory import peak_mb
from trackkit.cli import main
from trackkit.eval.mot import match_predictions, mot_sequence
from trackkit.fusion import FeatureConfig, FPConfig, context_features, train_fp_classifier
from trackkit.fusion.features import feature_names, frame_blocks
from trackkit.fusion.labels import label_mot, sequence_labels
from trackkit.io.mot import mot_table, read_mot

ALL_AT_ONCE = 1 << 62  # max_pairs / block_frames large enough for one batch over every frame
CONFIGS = (FeatureConfig(), FeatureConfig(det_score=True, track=True, height="relative", sigma_scale=1.5))


def _stream(frames: int, objects: int = 5, seed: int = 0, mot17: bool = False):
    """gt, detections and a result of a synthetic ``frames``-long stream (ids replaced every 300
    frames, noisy result boxes with misses, id switches and false positives)."""
    rng = np.random.default_rng(seed)
    f = np.repeat(np.arange(1, frames + 1), objects)
    slot = np.tile(np.arange(objects), frames)
    t = (f - 1 + slot * 60) % 300
    gid = ((f - 1 + slot * 60) // 300) * objects + slot + 1
    x, y = 50.0 + slot * 120 + t * 0.5, 100.0 + 20 * np.sin(t / 40.0 + slot)
    n = len(f)
    cls = rng.choice([1, 1, 1, 2, 7], n) if mot17 else np.full(n, -1)
    vis = rng.uniform(0, 1, n) if mot17 else np.full(n, -1.0)
    flag = (rng.random(n) > 0.05).astype(float)
    gt = np.column_stack([f, gid, x, y, np.full(n, 40.0), np.full(n, 100.0), flag, cls, vis, np.full(n, -1)])

    def noisy(keep_p, sd, ids):
        keep = rng.random(n) > keep_p
        k = int(keep.sum())
        fp = rng.random(frames) < 0.3
        fpf = np.arange(1, frames + 1)[fp]
        rows = np.concatenate([
            np.column_stack([f[keep], ids[keep], x[keep] + rng.normal(0, sd, k), y[keep] + rng.normal(0, sd, k),
                             40 + rng.normal(0, sd, k), np.full(k, 100.0), rng.uniform(0.3, 1, k)]),
            np.column_stack([fpf, 10_000_000 + fpf, rng.uniform(0, 700, len(fpf)), rng.uniform(0, 300, len(fpf)),
                             np.full(len(fpf), 40.0), np.full(len(fpf), 100.0), rng.uniform(0, 0.6, len(fpf))])])
        return rows[np.argsort(rows[:, 0], kind="stable")]

    res = noisy(0.05, 3.0, gid * 2 + (t // 150) % 2)
    det = noisy(0.1, 4.0, np.full(n, -1))
    return mot_table(gt, "gt"), mot_table(det, "det"), mot_table(res, "result")


def _features(res, det, cfg, max_pairs):
    return context_features(res.frames, res.boxes, det.frames, det.boxes, cfg, det.scores, res.ids, res.scores,
                            max_pairs=max_pairs)


@pytest.mark.parametrize("mot17", [False, True])
def test_blocked_features_and_labels_equal_one_batch_synthetic(mot17):
    gt, det, res = _stream(700, mot17=mot17)
    for cfg in CONFIGS:
        one = _features(res, det, cfg, ALL_AT_ONCE)
        for max_pairs in (1, 37, 4096):
            assert _features(res, det, cfg, max_pairs).tobytes() == one.tobytes()
    ref = sequence_labels(mot_sequence(gt, res), len(res))
    assert set(np.unique(ref)) == ({-1, 0, 1} if mot17 else {0, 1})
    for block in (1, 5, 512, ALL_AT_ONCE):
        np.testing.assert_array_equal(label_mot(gt, res, block_frames=block), ref)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(1, 6), st.floats(0, 50), st.floats(0, 50), st.floats(0, 30),
                          st.floats(0, 30)), max_size=40),
       st.integers(1, 60))
def test_blocked_features_property(rows, max_pairs):
    """Any boxes (zero-size, coincident, unsorted frames): blocks change no bit of any feature."""
    a = np.array(rows, float).reshape(-1, 5)
    frames, boxes = a[:, 0].astype(int), np.column_stack([a[:, 1:3], a[:, 1:3] + a[:, 3:5]])
    dets = boxes[::2] + 1.0
    for cfg in CONFIGS:
        kw = {"config": cfg, "det_scores": np.linspace(0, 1, len(dets)), "ids": frames % 3,
              "scores": np.ones(len(frames))}
        one = context_features(frames, boxes, frames[::2], dets, max_pairs=ALL_AT_ONCE, **kw)
        assert context_features(frames, boxes, frames[::2], dets, max_pairs=max_pairs, **kw).tobytes() == one.tobytes()
    seen = [np.sort(r) for r, _ in frame_blocks(frames, frames[::2], max_pairs)]
    assert np.array_equal(np.sort(np.concatenate(seen + [np.zeros(0, int)])), np.arange(len(frames)))


def test_blocked_features_and_labels_mot15(mot15_root):
    from trackkit.trackers import make_tracker, track_mot_file

    seq = mot15_root / "ADL-Rundle-6"
    res = track_mot_file(make_tracker("sort"), seq / "det.txt")
    det, gt = read_mot(seq / "det.txt", "det"), read_mot(seq / "gt.txt", "gt")
    for cfg in CONFIGS:
        one = _features(res, det, cfg, ALL_AT_ONCE)
        for max_pairs in (1, 1000):
            assert _features(res, det, cfg, max_pairs).tobytes() == one.tobytes()
    ref = sequence_labels(mot_sequence(gt, res), len(res))
    assert (ref == 1).sum() > 1000 and (ref == 0).sum() > 500
    for block in (1, 64, 512):
        np.testing.assert_array_equal(label_mot(gt, res, block_frames=block), ref)
    lab = match_predictions(gt, res)
    np.testing.assert_array_equal(lab.is_tp, ref == 1)


def test_match_predictions_gt_ids_equal_in_memory_matching():
    """match_predictions (now blocked) gives the gt id of every match the in-memory CLEAR matching gives."""
    from trackkit.eval import engine

    gt, _, res = _stream(900, seed=3, mot17=True)
    seq = mot_sequence(gt, res)
    want = np.full(len(res), -1, np.int64)
    for (r, c), prow, g in zip(engine.clear_matches(seq.data), seq.pred_rows, seq.data.gt_ids):
        want[prow[c]] = seq.data.gt_id_values[g[r]]
    lab = match_predictions(gt, res)
    np.testing.assert_array_equal(lab.gt_id, want)
    np.testing.assert_array_equal(lab.ignored[seq.removed_rows], True)
    assert lab.ignored.sum() == len(seq.removed_rows)


def test_features_and_labels_memory_bounded_in_frames():
    """20,000 frames (~120,000 rows): temporary memory stays per row, not per frame pair or frame list.
    The one-batch code peaked at ~64 MB (features) and ~72 MB (labels) here; the bound is 12 MB plus
    100 bytes a row (the per-row arrays), i.e. ~24 MB."""
    gt, det, res = _stream(20_000)
    bound = 12 + 100 * len(res) / 2**20
    assert peak_mb(lambda: context_features(res.frames, res.boxes)) < bound
    assert peak_mb(lambda: context_features(res.frames, res.boxes, det.frames, det.boxes)) < bound
    assert peak_mb(lambda: label_mot(gt, res)) < bound


def test_fp_train_model_byte_identical_to_one_batch(tmp_path):
    """The model `trackkit fp-train` writes equals, byte for byte, one trained on the one-batch
    features and labels (same config, same groups, same info)."""
    paths = []
    for k, seed in enumerate((1, 2)):
        gt, det, res = _stream(400, seed=seed)
        for name, tab, kind in (("gt", gt, "gt"), ("det", det, "det"), ("res", res, "result")):
            p = tmp_path / f"{name}{k}.txt"
            rows = np.column_stack([tab.frames, tab.ids, tab.boxes[:, :2], tab.boxes[:, 2:] - tab.boxes[:, :2],
                                    tab.scores, np.full((len(tab), 3), -1)])
            np.savetxt(p, rows, fmt="%d,%d,%.6f,%.6f,%.6f,%.6f,%.6f,%d,%d,%d")
        paths.append({n: str(tmp_path / f"{n}{k}.txt") for n in ("gt", "det", "res")})
    out = tmp_path / "model.npz"
    assert main(["fp-train", "--pred", *[p["res"] for p in paths], "--gt", *[p["gt"] for p in paths],
                 "--dets", *[p["det"] for p in paths], "--det-score", "--track-features", "--max-train", "800",
                 "-o", str(out)]) == 0
    fcfg = FeatureConfig(det_score=True, track=True)
    X, y = [], []
    for p in paths:
        res, gt, det = read_mot(p["res"], "result"), read_mot(p["gt"], "gt"), read_mot(p["det"], "det")
        X.append(_features(res, det, fcfg, ALL_AT_ONCE))
        y.append(sequence_labels(mot_sequence(gt, res), len(res)))
    groups = np.concatenate([np.full(len(v), i) for i, v in enumerate(y)])
    model = train_fp_classifier(np.concatenate(X), np.concatenate(y), FPConfig(max_train=800, features=fcfg),
                                feature_names(fcfg, True), info={"trained_on": [p["res"] for p in paths]},
                                groups=groups)
    ref = tmp_path / "ref.npz"
    model.save(ref)
    assert out.read_bytes() == ref.read_bytes()
