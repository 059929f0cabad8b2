"""End-to-end: trackkit fp-train and trackkit fuse on MOT15 sequences with trackkit trackers' results."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.cli import main
from trackkit.fusion import FPModel, combine
from trackkit.io.mot import read_mot

SEQS = ("TUD-Stadtmitte", "KITTI-13")


@pytest.fixture(scope="module")
def results(mot15_root, tmp_path_factory):
    from trackkit.trackers import make_tracker, track_mot_file

    out = tmp_path_factory.mktemp("fuse")
    paths = {}
    for seq in SEQS:
        for name, kw in (("sort", {}), ("lmot", {"motion": "xyah"})):
            p = out / f"{name}_{seq}.txt"
            track_mot_file(make_tracker(name, **kw), mot15_root / seq / "det.txt", p)
            paths[name, seq] = p
    return out, paths


def test_fp_train_then_svm_union(results, mot15_root, capsys):
    out, paths = results
    models = []
    for name in ("sort", "lmot"):
        model = out / f"{name}.npz"
        rc = main(["fp-train", "--pred", *[str(paths[name, s]) for s in SEQS],
                   "--gt", *[str(mot15_root / s / "gt.txt") for s in SEQS],
                   "--dets", *[str(mot15_root / s / "det.txt") for s in SEQS],
                   "--relative-height", "--det-score", "--loso", "-o", str(model)])
        assert rc == 0
        m = FPModel.load(model)
        assert m.feature_names == ("height", "overlap", "crowdedness", "support", "det_score")
        assert m.info["n_tp"] > 0 and m.info["n_fp"] > 0
        models.append(model)
    assert "held out" in capsys.readouterr().out
    seq = "TUD-Stadtmitte"
    fused_path = out / "svm_union.txt"
    rc = main(["fuse", str(paths["sort", seq]), str(paths["lmot", seq]), "-o", str(fused_path),
               "--method", "svm-union", "--model", str(models[0]), "--model", str(models[1]),
               "--dets", str(mot15_root / seq / "det.txt")])
    assert rc == 0
    fused = read_mot(fused_path, "result")
    # the same computation through the library
    preds = [read_mot(paths[n, seq], "result") for n in ("sort", "lmot")]
    det = read_mot(mot15_root / seq / "det.txt", "det")
    keep = [FPModel.load(m).keep(FPModel.load(m).features(p.frames, p.boxes, det.frames, det.boxes, det.scores))
            for m, p in zip(models, preds)]
    ref = combine(preds, "svm-union", keep=keep)
    assert len(fused) == len(ref) and len(fused) < sum(len(p) for p in preds)
    np.testing.assert_allclose(np.sort(fused.boxes[:, 0]), np.sort(ref.boxes[:, 0]), atol=1e-3)


def test_union_and_intersection_cli(results, mot15_root):
    out, paths = results
    seq = "KITTI-13"
    sizes = {}
    for method in ("union", "intersection"):
        p = out / f"{method}.txt"
        assert main(["fuse", str(paths["sort", seq]), str(paths["lmot", seq]), "-o", str(p),
                     "--method", method]) == 0
        t = read_mot(p, "result")
        sizes[method] = len(t)
        # one box per combined id per frame
        assert len(np.unique(t.frames * 100000 + t.ids)) == len(t)
    n_sort = len(read_mot(paths["sort", seq], "result"))
    n_lmot = len(read_mot(paths["lmot", seq], "result"))
    assert sizes["intersection"] <= min(n_sort, n_lmot) <= max(n_sort, n_lmot) <= sizes["union"]


def test_cli_errors(results, tmp_path, capsys):
    _, paths = results
    a, b = str(paths["sort", SEQS[0]]), str(paths["lmot", SEQS[0]])
    assert main(["fuse", a, b, "-o", str(tmp_path / "x.txt"), "--method", "svm-union"]) == 2
    assert "--model" in capsys.readouterr().err
    bad = tmp_path / "bad.txt"
    bad.write_text("1,1,10,10,5\n")
    assert main(["fuse", a, str(bad), "-o", str(tmp_path / "y.txt"), "--method", "union"]) == 2
    assert "bad.txt:1" in capsys.readouterr().err
    assert not (tmp_path / "y.txt").exists()
    assert main(["fp-train", "--pred", a, "--gt", a, b, "-o", str(tmp_path / "m.npz")]) == 2


def test_track_feature_model_through_cli(results, mot15_root):
    out, paths = results
    model = out / "sort_track.npz"
    assert main(["fp-train", "--pred", *[str(paths["sort", s]) for s in SEQS],
                 "--gt", *[str(mot15_root / s / "gt.txt") for s in SEQS],
                 "--track-features", "--max-train", "1500", "-o", str(model)]) == 0
    m = FPModel.load(model)
    assert m.feature_names == ("height", "overlap", "crowdedness", "track_length", "track_score")
    seq = "TUD-Stadtmitte"
    fused_path = out / "svm_union_track.txt"
    assert main(["fuse", str(paths["sort", seq]), str(paths["lmot", seq]), "-o", str(fused_path),
                 "--method", "svm-union", "--model", str(model)]) == 0
    preds = [read_mot(paths[n, seq], "result") for n in ("sort", "lmot")]
    keep = [m.keep(m.features(p.frames, p.boxes, ids=p.ids, scores=p.scores)) for p in preds]
    assert len(read_mot(fused_path, "result")) == len(combine(preds, "svm-union", keep=keep))
