"""Streamed fp-train rows and svm-union (issue 17 case 8, trackkit/fusion/stream.py): bit-identical to the
in-memory paths on synthetic streams (MOT15 and MOT17 rules, every feature option, block boundaries
everywhere) and on MOT15 data, atomic output, in-memory fallback for unsorted files, memory per block."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests._memory import peak_mb
from tests.test_fp_memory import _stream
from trackkit.cli import main
from trackkit.fusion import FeatureConfig, FPConfig, FPModel, context_features, svm_union, train_fp_classifier
from trackkit.fusion.features import SequenceContextBuilder, feature_names
from trackkit.fusion.labels import label_mot
from trackkit.fusion.stream import stream_svm_union, stream_training_rows
from trackkit.io.mot import read_mot, write_mot_results

CONFIGS = (FeatureConfig(), FeatureConfig(det_score=True, track=True, height="relative", sigma_scale=1.5),
           FeatureConfig(track=True), FeatureConfig(height="relative"))


def _write(path, tab, order=None):
    rows = np.column_stack([tab.frames, tab.ids, tab.boxes[:, :2], tab.boxes[:, 2:] - tab.boxes[:, :2], tab.scores,
                            tab.classes, tab.visibility, np.full(len(tab), -1)])
    if order is not None:
        rows = rows[order]
    np.savetxt(path, rows, fmt="%d,%d,%.3f,%.3f,%.3f,%.3f,%.4f,%d,%.4f,%d")
    return str(path)


def _files(tmp_path, frames=600, seed=0, mot17=False, name="s"):
    gt, det, res = _stream(frames, seed=seed, mot17=mot17)
    return {k: _write(tmp_path / f"{name}_{k}.txt", t) for k, t in (("gt", gt), ("det", det), ("res", res))}


def _in_memory_rows(p, cfg, with_dets):
    res, gt = read_mot(p["res"], "result"), read_mot(p["gt"], "gt")
    det = read_mot(p["det"], "det") if with_dets else None
    x = context_features(res.frames, res.boxes, None if det is None else det.frames, None if det is None else det.boxes,
                         cfg, None if det is None else det.scores, res.ids, res.scores)
    return x, label_mot(gt, res)


@pytest.mark.parametrize("mot17", [False, True])
def test_training_rows_equal_in_memory(tmp_path, mot17):
    p = _files(tmp_path, 700, seed=4, mot17=mot17)
    for cfg in CONFIGS:
        for with_dets in (False, True):
            if cfg.det_score and not with_dets:
                continue
            want_x, want_y = _in_memory_rows(p, cfg, with_dets)
            assert set(np.unique(want_y)) == ({-1, 0, 1} if mot17 else {0, 1})
            for block in (1, 7, 512):
                x, y = stream_training_rows(p["res"], p["gt"], p["det"] if with_dets else None, cfg, block_frames=block)
                assert x.tobytes() == want_x.tobytes() and y.tobytes() == want_y.tobytes()


def test_training_rows_fall_back_when_unsorted_or_bad(tmp_path):
    gt, _, res = _stream(200, seed=1)
    p = {"res": _write(tmp_path / "res.txt", res, order=np.argsort(-res.frames, kind="stable")),
         "gt": _write(tmp_path / "gt.txt", gt)}
    assert stream_training_rows(p["res"], p["gt"], None, FeatureConfig()) is None
    dup = np.column_stack([res.frames, res.ids, res.boxes[:, :2], res.boxes[:, 2:] - res.boxes[:, :2], res.scores])
    dup = np.concatenate([dup, dup[5:6]])
    dup = dup[np.argsort(dup[:, 0], kind="stable")]
    np.savetxt(tmp_path / "dup.txt", dup, fmt="%d,%d,%.3f,%.3f,%.3f,%.3f,%.4f")
    assert stream_training_rows(tmp_path / "dup.txt", p["gt"], None, FeatureConfig()) is None


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 40), st.floats(0, 1)), min_size=1, max_size=80), st.integers(1, 9))
def test_sequence_context_property(rows, block):
    """Any ids / scores cut into any blocks: the track features and relative height equal the one-batch ones."""
    ids = np.array([r[0] for r in rows])
    scores = np.array([r[1] for r in rows])
    frames = np.arange(len(rows)) // 3 + 1
    boxes = np.column_stack([ids * 3.0, scores * 7, ids * 3.0 + 5 + scores, scores * 7 + 10 + ids % 5])
    cfg = FeatureConfig(track=True, height="relative")
    one = context_features(frames, boxes, config=cfg, ids=ids, scores=scores)
    b = SequenceContextBuilder(cfg)
    for s in range(0, len(rows), block):
        b.add(boxes[s:s + block], ids[s:s + block], scores[s:s + block])
    ctx = b.build()
    cuts = list(range(0, len(rows), 3 * block)) + [len(rows)]  # blocks of whole frames
    parts = [context_features(frames[s:e], boxes[s:e], config=cfg, ids=ids[s:e], context=ctx)
             for s, e in itertools.pairwise(cuts)]
    assert np.concatenate(parts).tobytes() == one.tobytes()


def test_fp_train_cli_model_bytes_equal_in_memory(tmp_path):
    """Two sequences, detection support, every option: the model file equals one trained in memory."""
    seqs = [_files(tmp_path, 500, seed=s, mot17=s == 2, name=f"q{s}") for s in (1, 2)]
    out = tmp_path / "m.npz"
    assert main(["fp-train", "--pred", *[p["res"] for p in seqs], "--gt", *[p["gt"] for p in seqs],
                 "--dets", *[p["det"] for p in seqs], "--det-score", "--track-features", "--relative-height",
                 "--max-tp-loss", "0.05", "--max-train", "700", "-o", str(out)]) == 0
    fcfg = FeatureConfig(det_score=True, track=True, height="relative")
    rows = [_in_memory_rows(p, fcfg, True) for p in seqs]
    groups = np.concatenate([np.full(len(y), i) for i, (_, y) in enumerate(rows)])
    model = train_fp_classifier(np.concatenate([x for x, _ in rows]), np.concatenate([y for _, y in rows]),
                                FPConfig(max_train=700, features=fcfg, max_tp_loss=0.05), feature_names(fcfg, True),
                                info={"trained_on": [p["res"] for p in seqs]}, groups=groups)
    model.save(tmp_path / "ref.npz")
    assert out.read_bytes() == (tmp_path / "ref.npz").read_bytes()


def _models(tmp_path, p, cfg_args, name):
    out = tmp_path / f"{name}.npz"
    assert main(["fp-train", "--pred", p["res"], "--gt", p["gt"], "--dets", p["det"], *cfg_args, "-o", str(out)]) == 0
    return out


def _reference_svm_union(tmp_path, res_paths, models, det_path):
    results = [read_mot(r, "result") for r in res_paths]
    det = read_mot(det_path, "det")
    fused = svm_union(results, [FPModel.load(m) for m in models], [(det.frames, det.boxes, det.scores)] * len(results))
    from trackkit.cli.fuse import fused_frames

    ref = tmp_path / "ref_fused.txt"
    write_mot_results(ref, fused_frames(fused))
    return ref.read_bytes()


@pytest.mark.parametrize("cfg_args", [[], ["--track-features", "--relative-height", "--det-score"], ["--track-features"]])
def test_svm_union_cli_byte_identical(tmp_path, cfg_args):
    a = _files(tmp_path, 900, seed=5, name="a")
    b = _files(tmp_path, 900, seed=6, name="b")
    models = [_models(tmp_path, a, cfg_args, "ma"), _models(tmp_path, b, cfg_args, "mb")]
    want = _reference_svm_union(tmp_path, [a["res"], b["res"]], models, a["det"])
    out = tmp_path / "fused.txt"
    assert main(["fuse", a["res"], b["res"], "--method", "svm-union", "--model", str(models[0]), "--model",
                 str(models[1]), "--dets", a["det"], "-o", str(out)]) == 0
    assert out.read_bytes() == want
    fused_rows = read_mot(out, "result")
    assert 0 < len(fused_rows) < len(read_mot(a["res"], "result")) + len(read_mot(b["res"], "result"))
    # small blocks: block boundaries everywhere, same rows
    gen, kept, _ = stream_svm_union([a["res"], b["res"]], [FPModel.load(m) for m in models], [a["det"]] * 2,
                                    block_frames=3)
    from trackkit.core import Tracks

    small = tmp_path / "small_blocks.txt"
    write_mot_results(small, ((f, Tracks(i, bx, sc, np.zeros(len(i), np.int64), np.ones(len(i), np.int8),
                                         np.full(len(i), -1, np.int64))) for f, i, bx, sc in gen))
    assert small.read_bytes() == want and 0 < kept[0] < len(read_mot(a["res"], "result"))


def test_svm_union_unsorted_member_falls_back(tmp_path):
    a = _files(tmp_path, 300, seed=7, name="a")
    res = _stream(300, seed=8)[2]
    b_sorted = _write(tmp_path / "b_sorted.txt", res)
    b = _write(tmp_path / "b.txt", res, order=np.argsort(-res.frames, kind="stable"))
    m = _models(tmp_path, a, ["--track-features"], "m")
    out, ref = tmp_path / "o.txt", tmp_path / "r.txt"
    assert main(["fuse", a["res"], b, "--method", "svm-union", "--model", str(m), "--dets", a["det"],
                 "-o", str(out)]) == 0
    assert main(["fuse", a["res"], b_sorted, "--method", "svm-union", "--model", str(m), "--dets", a["det"],
                 "-o", str(ref)]) == 0
    assert out.read_bytes() == ref.read_bytes()


def test_svm_union_error_mid_stream_leaves_no_output(tmp_path, monkeypatch):
    a = _files(tmp_path, 1200, seed=9, name="a")
    m = _models(tmp_path, a, [], "m")
    out = tmp_path / "o.txt"
    out.write_text("old\n")
    calls = {"n": 0}
    keep = FPModel.keep

    def failing(self, X):
        calls["n"] += 1
        if calls["n"] == 3:
            raise OSError("disk gone")
        return keep(self, X)

    monkeypatch.setattr(FPModel, "keep", failing)
    assert main(["fuse", a["res"], a["res"], "--method", "svm-union", "--model", str(m), "--dets", a["det"],
                 "-o", str(out)]) == 2
    assert calls["n"] == 3  # failed in the second block, after the first block's rows were written
    assert out.read_text() == "old\n"
    assert sorted(x.name for x in tmp_path.iterdir() if x.name.startswith(".")) == []


def test_svm_union_and_fp_train_mot15(tmp_path, mot15_root):
    """MOT15: SORT and LMOT outputs of two sequences, models with every feature; streamed == in memory."""
    from trackkit.trackers import make_tracker, track_mot_file

    seq = mot15_root / "ADL-Rundle-6"
    det_path, gt_path = str(seq / "det.txt"), str(seq / "gt.txt")
    paths = []
    for name in ("sort", "lmot"):
        res = track_mot_file(make_tracker(name), det_path)
        paths.append(_write(tmp_path / f"{name}.txt", res))
    fcfg = FeatureConfig(det_score=True, track=True, height="relative")
    x, y = stream_training_rows(paths[0], gt_path, det_path, fcfg)
    wx, wy = _in_memory_rows({"res": paths[0], "gt": gt_path, "det": det_path}, fcfg, True)
    assert x.tobytes() == wx.tobytes() and y.tobytes() == wy.tobytes() and (y == 1).sum() > 1000
    models = []
    for k, pth in enumerate(paths):
        out = tmp_path / f"m{k}.npz"
        assert main(["fp-train", "--pred", pth, "--gt", gt_path, "--dets", det_path, "--det-score",
                     "--track-features", "--relative-height", "-o", str(out)]) == 0
        models.append(out)
    want = _reference_svm_union(tmp_path, paths, models, det_path)
    out = tmp_path / "fused.txt"
    assert main(["fuse", *paths, "--method", "svm-union", "--model", str(models[0]), "--model", str(models[1]),
                 "--dets", det_path, "-o", str(out)]) == 0
    assert out.read_bytes() == want and len(want) > 10_000


def test_streamed_memory_flat_in_frames(tmp_path):
    """3,000 vs 12,000 frames (~15,000 vs ~60,000 rows a file; both above one 256 Ki-character read block of
    each file, the reader's constant): beyond the output (the (N, F) features and
    labels) and one height per row (relative height's median), the streamed training rows' peak does not
    grow (~14 MB: one block of each of the three files); svm-union's peak neither. Read whole, the tables
    alone would grow by ~13 MB (fp-train: result, gt, detections) and ~8 MB (svm-union: two results)."""
    cfg = FeatureConfig(track=True, height="relative")
    model = FPModel.load(_models(tmp_path, _files(tmp_path, 300, seed=3, name="small"), ["--track-features"], "m"))
    fp_rest, svm_peak = [], []
    for frames in (3_000, 12_000):
        p = _files(tmp_path, frames, seed=2, name=f"f{frames}")
        out: list = []
        peak = peak_mb(lambda p=p, out=out: out.append(stream_training_rows(p["res"], p["gt"], p["det"], cfg)))
        x, y = out[0]
        fp_rest.append(peak - (x.nbytes + y.nbytes + 16 * len(y)) / 2**20)

        def run(p=p):
            gen, _, _ = stream_svm_union([p["res"], p["res"]], [model, model], [p["det"], p["det"]])
            for _ in gen:
                pass

        svm_peak.append(peak_mb(run))
    assert fp_rest[1] < fp_rest[0] + 1.5, fp_rest
    assert svm_peak[1] < svm_peak[0] + 1.5, svm_peak


def test_decision_stream_bit_identical_to_one_call(tmp_path):
    """Rows fed in any pieces (1 row, odd sizes, more than a chunk): the keep masks equal keep() on all rows
    and the decisions are taken on the same row chunks (BLAS rounding can depend on a chunk's shape)."""
    model = FPModel.load(_models(tmp_path, _files(tmp_path, 300, seed=3, name="small"), [], "m"))
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(80, 120, 9000), rng.uniform(0, 1, 9000), rng.uniform(0, 2, 9000),
                         rng.integers(0, 2, 9000)])
    want = model.keep(X)
    for sizes in ([1] * 30 + [4100, 3], [4096, 4096], [9000], [2600, 2600, 1, 3799]):
        stream, got, s = model.decision_stream(), [], 0
        for k in sizes:
            got += stream.push(X[s:s + k])
            s += k
        got += stream.push(X[s:]) + stream.finish()
        assert [len(g) for g in got] == [4096, 4096, 808]
        np.testing.assert_array_equal(np.concatenate(got), want)
