"""Parity of trackkit.eval with trackeval 1.3.0 and motmetrics 1.4.0 on the MOT15 sequences with gt.

Predictions come from trackkit's own SORT on the public detections, plus a deterministic perturbation
of the gt (id switches, dropped boxes, jitter) so that IDSW / Frag / ID metrics are exercised hard.
TrackEval runs its own file loading and MOTChallenge preprocessing; motmetrics is fed distances
(``1 - IoU``, NaN below 0.5) because its ``iou_matrix`` breaks on NumPy 2.
"""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.eval import engine, mot

trackeval = pytest.importorskip("trackeval")
mm = pytest.importorskip("motmetrics")

SEQS = ["ADL-Rundle-6", "ETH-Bahnhof", "KITTI-13", "PETS09-S2L1", "TUD-Stadtmitte"]
TOL = 1e-9


def _write(path, frames, ids, boxes_xyxy, conf):
    with open(path, "w") as fh:
        fh.writelines(f"{int(f)},{int(i)},{b[0]:.3f},{b[1]:.3f},{b[2] - b[0]:.3f},{b[3] - b[1]:.3f},{c:.4f},-1,-1,-1\n" for f, i, b, c in zip(frames, ids, boxes_xyxy, conf))


def _sort_results(det_path, out_path):
    """trackkit SORT on a MOT det file, written in MOT result format."""
    from trackkit.trackers import make_tracker, track_mot_file

    track_mot_file(make_tracker("sort"), det_path, out_path=out_path)


def _perturbed(gt_path, out_path, seed):
    rng = np.random.default_rng(seed)
    a = np.loadtxt(gt_path, delimiter=",", ndmin=2)
    a = a[a[:, 6] != 0]
    keep = rng.random(len(a)) > 0.15
    a = a[keep]
    ids = a[:, 1].astype(int)
    switch = rng.random(len(a)) < 0.03
    ids[switch] += 5000 + (a[switch, 0].astype(int) // 40)   # id switches that persist for a while
    boxes = a[:, 2:6].copy()
    boxes[:, 2:] += boxes[:, :2]
    boxes += rng.normal(0.0, 0.06, boxes.shape) * (a[:, 4:6].repeat(2, axis=0).reshape(-1, 4))
    extra = rng.random(len(a)) < 0.05                          # false positives
    fp = boxes[extra] + 400.0
    frames = np.concatenate([a[:, 0], a[extra, 0]])
    ids = np.concatenate([ids, 90000 + np.arange(extra.sum())])
    _write(out_path, frames, ids, np.vstack([boxes, fp]), np.ones(len(frames)))


@pytest.fixture(scope="module")
def runs(mot15_root, tmp_path_factory):
    """{kind: {seq: (gt_file, result_file)}} with the trackeval folder layout prepared."""
    base = tmp_path_factory.mktemp("parity")
    out = {}
    for kind in ("sort", "perturbed"):
        gt_dir, tr_dir = base / kind / "gt", base / kind / "trackers" / "tk" / "data"
        tr_dir.mkdir(parents=True)
        out[kind] = {}
        for k, seq in enumerate(SEQS):
            src = mot15_root / seq
            (gt_dir / seq / "gt").mkdir(parents=True)
            gt_file = gt_dir / seq / "gt" / "gt.txt"
            gt_file.symlink_to(src / "gt.txt")
            res = tr_dir / f"{seq}.txt"
            if kind == "sort":
                _sort_results(src / "det.txt", res)
            else:
                _perturbed(src / "gt.txt", res, seed=k)
            out[kind][seq] = (gt_file, res)
    return base, out


def _num_frames(gt_file, res_file):
    n = 0
    for f in (gt_file, res_file):
        a = np.loadtxt(f, delimiter=",", ndmin=2)
        if a.size:
            n = max(n, int(a[:, 0].max()))
    return n


def _trackeval(base, kind, seq_files):
    cfg = trackeval.datasets.MotChallenge2DBox.get_default_dataset_config()
    cfg.update(GT_FOLDER=str(base / kind / "gt"), TRACKERS_FOLDER=str(base / kind / "trackers"),
               TRACKERS_TO_EVAL=["tk"], BENCHMARK="MOT15", SKIP_SPLIT_FOL=True, PRINT_CONFIG=False,
               SEQ_INFO={s: _num_frames(*f) for s, f in seq_files.items()})
    ds = trackeval.datasets.MotChallenge2DBox(cfg)
    metrics = {"clear": trackeval.metrics.CLEAR({"PRINT_CONFIG": False}),
               "identity": trackeval.metrics.Identity({"PRINT_CONFIG": False}),
               "hota": trackeval.metrics.HOTA()}
    per_seq = {}
    for seq in seq_files:
        data = ds.get_preprocessed_seq_data(ds.get_raw_seq_data("tk", seq), "pedestrian")
        per_seq[seq] = {fam: m.eval_sequence(data) for fam, m in metrics.items()}
    combined = {fam: m.combine_sequences({s: r[fam] for s, r in per_seq.items()}) for fam, m in metrics.items()}
    return per_seq, combined


def _assert_close(ours, ref, where):
    checked = 0
    for fam, ref_res in ref.items():
        for key, val in ref_res.items():
            if key not in ours[fam]:
                continue
            np.testing.assert_allclose(np.asarray(ours[fam][key], float), np.asarray(val, float),
                                       rtol=0, atol=TOL, err_msg=f"{where} {fam}.{key}")
            checked += 1
    assert checked > 40


@pytest.mark.parametrize("kind", ["sort", "perturbed"])
def test_parity_with_trackeval(runs, kind):
    base, files = runs
    ref_seq, ref_comb = _trackeval(base, kind, files[kind])
    ours = {seq: mot.evaluate_sequence(g, r, benchmark="MOT15", num_frames=_num_frames(g, r), raw=True)
            for seq, (g, r) in files[kind].items()}
    for seq in SEQS:
        _assert_close(ours[seq], ref_seq[seq], f"{kind}/{seq}")
    _assert_close(engine.combine(ours.values()), ref_comb, f"{kind}/combined")
    # the run is not degenerate: switches, fragments and misses all happen
    comb = engine.summary(engine.combine(ours.values()))
    assert comb["IDs"] > 10 and comb["Frag"] > 10 and comb["FP"] > 100 and comb["FN"] > 100


def _mot17_gt(src, dst, seed):
    """MOT15 gt rewritten in MOT17 layout with distractor classes, zero flags and visibilities."""
    rng = np.random.default_rng(seed)
    a = np.loadtxt(src, delimiter=",", ndmin=2)
    ids = a[:, 1].astype(int)
    cls = np.ones(len(a), int)
    cls[ids % 5 == 0] = 7                      # static person (distractor)
    cls[ids % 7 == 0] = 2                      # person on vehicle (distractor)
    cls[ids % 11 == 0] = 3                     # car: neither pedestrian nor distractor
    flag = (rng.random(len(a)) > 0.05).astype(int)
    vis = rng.random(len(a))
    with open(dst, "w") as fh:
        fh.writelines(f"{int(r[0])},{int(r[1])},{r[2]:.2f},{r[3]:.2f},{r[4]:.2f},{r[5]:.2f},{f},{c},{v:.3f}\n"
                      for r, f, c, v in zip(a, flag, cls, vis))


def test_mot17_rules_parity_with_trackeval(runs, tmp_path):
    """MOT17 preprocessing (distractor removal, pedestrian class, zero flags) equals TrackEval's."""
    _base, files = runs
    root = tmp_path / "mot17"
    sub = {}
    for k, seq in enumerate(["ADL-Rundle-6", "KITTI-13"]):
        gt_src, res = files["sort"][seq]
        (root / "gt" / seq / "gt").mkdir(parents=True)
        gt = root / "gt" / seq / "gt" / "gt.txt"
        _mot17_gt(gt_src, gt, k)
        (root / "trackers" / "tk" / "data").mkdir(parents=True, exist_ok=True)
        (root / "trackers" / "tk" / "data" / f"{seq}.txt").symlink_to(res)
        sub[seq] = (gt, res)
    cfg = trackeval.datasets.MotChallenge2DBox.get_default_dataset_config()
    cfg.update(GT_FOLDER=str(root / "gt"), TRACKERS_FOLDER=str(root / "trackers"), TRACKERS_TO_EVAL=["tk"],
               BENCHMARK="MOT17", SKIP_SPLIT_FOL=True, PRINT_CONFIG=False,
               SEQ_INFO={s: _num_frames(*f) for s, f in sub.items()})
    ds = trackeval.datasets.MotChallenge2DBox(cfg)
    removed = 0
    for seq, (g, r) in sub.items():
        data = ds.get_preprocessed_seq_data(ds.get_raw_seq_data("tk", seq), "pedestrian")
        ref = {"clear": trackeval.metrics.CLEAR({"PRINT_CONFIG": False}).eval_sequence(data),
               "identity": trackeval.metrics.Identity({"PRINT_CONFIG": False}).eval_sequence(data),
               "hota": trackeval.metrics.HOTA().eval_sequence(data)}
        seq_in = mot.mot_sequence(mot.read_table(g, "gt"), mot.read_table(r, "result"), benchmark="auto",
                                  num_frames=_num_frames(g, r))
        assert mot.detect_benchmark(mot.read_table(g, "gt")) == "MOT17"
        assert seq_in.data.num_pred_dets == data["num_tracker_dets"]
        assert seq_in.data.num_gt_dets == data["num_gt_dets"]
        _assert_close(engine.evaluate_data(seq_in.data), ref, f"mot17/{seq}")
        removed += len(seq_in.removed_rows)
    assert removed > 50          # the distractor rule really removed predictions


@pytest.mark.parametrize("kind", ["sort", "perturbed"])
def test_parity_with_motmetrics(runs, kind):
    _, files = runs
    for seq, (g, r) in files[kind].items():
        seq_in = mot.mot_sequence(mot.read_table(g, "gt"), mot.read_table(r, "result"), benchmark="MOT15")
        data = seq_in.data
        acc = mm.MOTAccumulator(auto_id=True)
        with mm.lap.set_default_solver("scipy"):     # the matching runs in update()
            for gi, pi, sim in zip(data.gt_ids, data.pred_ids, data.similarity):
                dist = np.where(sim >= 0.5 - np.finfo(float).eps, 1.0 - sim, np.nan)
                acc.update(gi, pi, dist)
            ref = mm.metrics.create().compute(
                acc, metrics=["mota", "motp", "num_switches", "num_false_positives", "num_misses",
                              "num_detections", "mostly_tracked", "partially_tracked", "mostly_lost",
                              "num_fragmentations", "idf1", "idp", "idr", "recall", "precision"])
        c = engine.clear_metrics(data, rule="motmetrics")
        i = engine.identity_metrics(data)
        pairs = [(c["MOTA"], ref["mota"]), (1.0 - c["MOTP"], ref["motp"]), (c["IDSW"], ref["num_switches"]),
                 (c["CLR_FP"], ref["num_false_positives"]), (c["CLR_FN"], ref["num_misses"]),
                 (c["CLR_TP"], ref["num_detections"]), (c["MT"], ref["mostly_tracked"]),
                 (c["PT"], ref["partially_tracked"]), (c["ML"], ref["mostly_lost"]),
                 (c["Frag"], ref["num_fragmentations"]), (i["IDF1"], ref["idf1"]), (i["IDP"], ref["idp"]),
                 (i["IDR"], ref["idr"]), (c["CLR_Re"], ref["recall"]), (c["CLR_Pr"], ref["precision"])]
        for k, (a, b) in enumerate(pairs):
            assert abs(float(a) - float(b.iloc[0])) <= TOL, f"{kind}/{seq} metric #{k}: {a} vs {b.iloc[0]}"
