"""Tracker fusion experiment (Breuers et al., seed ``003_dfee718529244d9b.txt`` §5, Tables 1–3) on the data here.

Several trackkit trackers (SORT and LMOT in different configurations) run on the same detections:

* KITTI 2D (``--data`` laid out like ``../shared/data/kitti/train``): per class (Car, Pedestrian),
  boxes = the 2D boxes of the PointRCNN files, scores mapped to (0, 1) by a sigmoid (PointRCNN writes
  logits); ground truth = the 2D boxes of the label files, evaluated with TrackEval's Kitti2DBox rules
  (DontCare, neighbour classes, occlusion / truncation / height filters; ``trackkit.fusion.labels``).
* MOTChallenge (``--data`` laid out like ``../shared/data/mot15``): the public detections, sequences
  with ground truth, official MOT15 rules.

For each tracker an FP-SVM (context features, seed §3) is trained per class. When ``--data`` is the
training root, training is leave-one-sequence-out (seed §5); for any other root the classifier is
trained on all sequences of ``--train-data`` (default: the shared root of the same layout) and applied
to ``--data``. Reported (one JSON record per dataset, class, sequence, method, tracker, plus ``seq="mean"``
rows averaged over sequences like the seed's tables and ``seq="all"`` rows with pooled counts):

* Table 1: ``member`` vs ``fp-svm`` per tracker (MOTA, IDF1, FP, FN, IDs),
* Table 2: ``FP_removed_pct``, ``TP_lost_pct`` (mean over sequences) and MOTA better / worse / equal,
* Table 3: ``union``, ``intersection``, ``svm-union`` of all members against the members.

Operating points (``--max-tp-loss 0.02 --union-tp-loss 0.05`` by default, ``--svm-boundary`` for the SVM's
own boundary): the FP-SVM drops a box below the 2% quantile of the training TPs' out-of-fold decision values
(grouped 3-fold over the training sequences); inside SVM-Union the 5% quantile, since another member can
supply a box one member drops. Both were chosen on the training sequences' leave-one-sequence-out results
(KITTI Car and MOT15), so only held-out runs test them independently.

Options beyond the defaults (measured in ``benchmarks/RESULTS.md``, issue 6): ``--features relative+score+track``
(track length and mean track score from the result file), ``--union-rule mean|both`` (SVM-Union keeps a group
when its members' mean FP-SVM margin is positive; ``both`` adds ``svm-union-mean`` rows), and the members
``lmot-hi`` / ``lmot-xyah-hi`` (LMOT starting tracks at 0.5, SORT's score floor) via ``--members``.

Usage::

    python benchmarks/fusion.py --data ../shared/data/kitti/train --json kitti.json
    python benchmarks/fusion.py --data ../shared/data/mot15 --json mot15.json
    python benchmarks/fusion.py --data HELD_OUT_KITTI_ROOT --seqs 0001,0006 --json held.json
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from trackkit.core import Detections
from trackkit.eval import engine
from trackkit.eval.mot import mot_sequence
from trackkit.fusion import (
    FeatureConfig,
    FPConfig,
    ResultTable,
    combine,
    context_features,
    train_fp_classifier,
)
from trackkit.fusion.features import feature_names
from trackkit.fusion.labels import kitti2d_sequence, sequence_labels, sequence_scores
from trackkit.paths import data_root
from trackkit.trackers import make_tracker

# members: name -> (tracker, overrides, minimum detection score fed to it). Scores are MOT15's detector
# scores or the sigmoid of PointRCNN's logits; LMOT applies its own two thresholds (0.3 / 0.1).
MEMBERS = {
    "kitti": {"sort": ("sort", {}, 0.5), "sort-age3": ("sort", {"max_age": 3, "min_hits": 1}, 0.5),
              "lmot": ("lmot", {}, 0.0), "lmot-xyah": ("lmot", {"motion": "xyah"}, 0.0),
              # not default: LMOT starting / first-stage matching tracks at 0.5, the floor SORT gets
              "lmot-hi": ("lmot", {"high_thresh": 0.5, "new_track_thresh": 0.5}, 0.0),
              "lmot-xyah-hi": ("lmot", {"motion": "xyah", "high_thresh": 0.5, "new_track_thresh": 0.5}, 0.0)},
    "mot15": {"sort": ("sort", {}, -np.inf), "sort-age3": ("sort", {"max_age": 3, "min_hits": 1}, -np.inf),
              "lmot": ("lmot", {}, -np.inf), "lmot-xyah": ("lmot", {"motion": "xyah"}, -np.inf)},
}
FEATURE_SETS = {"seed": FeatureConfig(), "relative": FeatureConfig(height="relative"),
                "score": FeatureConfig(det_score=True),
                "relative+score": FeatureConfig(height="relative", det_score=True),
                "relative+score+track": FeatureConfig(height="relative", det_score=True, track=True)}


@dataclass
class Seq:
    """One evaluation unit: a sequence (and class, for KITTI) with its detections and gt."""

    dataset: str
    cls: str
    name: str
    det_frames: np.ndarray
    det_boxes: np.ndarray
    det_scores: np.ndarray
    n_frames: int
    first_frame: int
    gt: object
    runs: dict = field(default_factory=dict)     # tracker -> ResultTable


def layout(root: Path) -> str:
    if (root / "label").is_dir() and any(root.glob("pointrcnn_*")):
        return "kitti"
    return "mot15"


def load_sequences(root: Path, kind: str, seqs: list[str] | None, classes: list[str]) -> list[Seq]:
    out = []
    if kind == "kitti":
        from trackkit.io.kitti import (
            kitti_sequences,
            label_path,
            pointrcnn_path,
            read_kitti_labels,
            read_pointrcnn,
        )

        names = seqs or [s for s in kitti_sequences(root) if label_path(root, s).is_file()]
        for cls in classes:
            for s in names:
                gt = read_kitti_labels(label_path(root, s))
                det = read_pointrcnn(pointrcnn_path(root, cls, s))
                n = max(gt.n_frames, det.n_frames)
                prob = 1.0 / (1.0 + np.exp(-det.scores))
                out.append(Seq("kitti", cls, s, det.frames, det.boxes2d, prob, n, 0, gt))
    else:
        from trackkit.io.mot import find_sequences, read_mot

        found = find_sequences(root)
        names = seqs or [s for s, f in found.items() if f.gt is not None and f.det is not None]
        for s in names:
            f = found[s]
            if f.gt is None:
                raise SystemExit(f"{s}: no ground truth under {f.folder}")
            det = read_mot(f.det, "det")
            gt = read_mot(f.gt, "gt")
            n = f.length or int(max(det.frames.max(initial=0), gt.frames.max(initial=0)))
            out.append(Seq("mot15", "Pedestrian", s, det.frames, det.boxes, det.scores, n, 1, gt))
    return out


def run_tracker(seq: Seq, spec) -> ResultTable:
    name, overrides, min_score = spec
    tracker = make_tracker(name, **overrides)
    order = np.argsort(seq.det_frames, kind="stable")
    fr = seq.det_frames[order]
    bounds = np.searchsorted(fr, np.arange(seq.first_frame, seq.first_frame + seq.n_frames + 1))
    F, I, B, S = [], [], [], []
    for k in range(seq.n_frames):
        rows = order[bounds[k]:bounds[k + 1]]
        rows = rows[seq.det_scores[rows] >= min_score]
        dets = Detections(seq.det_boxes[rows], seq.det_scores[rows], index=rows) if len(rows) else Detections.empty()
        t = tracker.update(dets)
        F.append(np.full(len(t), seq.first_frame + k))
        I.append(t.ids)
        B.append(t.boxes)
        S.append(t.scores)
    return ResultTable(np.concatenate(F).astype(np.int64), np.concatenate(I).astype(np.int64),
                       np.concatenate(B).reshape(-1, 4), np.concatenate(S))


def evaluate(seq: Seq, res) -> tuple[dict, np.ndarray]:
    """Raw CLEAR/Identity results and per-row labels (1 TP, 0 FP, -1 ignored)."""
    ev = (kitti2d_sequence(seq.gt, res, seq.cls, num_frames=seq.n_frames) if seq.dataset == "kitti"
          else mot_sequence(seq.gt, res, num_frames=seq.n_frames))
    return sequence_scores(ev), sequence_labels(ev, len(np.asarray(res.ids)))


def features(seq: Seq, res, cfg: FeatureConfig) -> np.ndarray:
    return context_features(res.frames, res.boxes, seq.det_frames, seq.det_boxes, cfg, seq.det_scores,
                            res.ids, res.scores)


def record(seq: Seq, method: str, tracker: str, raw: dict, **extra) -> dict:
    s = engine.summary(raw)
    rec = {"dataset": seq.dataset, "class": seq.cls, "seq": seq.name, "method": method, "tracker": tracker,
           "MOTA": s["MOTA"], "IDF1": s["IDF1"], "MOTP": s["MOTP"], "Recall": s["Recall"],
           "Precision": s["Precision"], "FP": int(s["FP"]), "FN": int(s["FN"]), "IDs": int(s["IDs"]),
           "FP_removed_pct": None, "TP_lost_pct": None}
    rec.update(extra)
    rec["_raw"] = raw
    return rec


def experiment(test: list[Seq], train: list[Seq] | None, members: dict, fcfg: FeatureConfig,
               svm: FPConfig, union_tp_loss: float | None = None, log=print, union_rule: str = "any"
               ) -> list[dict]:
    """Run members, FP-SVMs and the three combinations; ``train=None`` means leave-one-sequence-out.

    ``union_tp_loss``: operating point of the FP-SVMs inside SVM-Union (default: the same as fp-svm).
    ``union_rule``: ``"any"`` (seed), ``"mean"`` (group-mean margin, ``combine(margins=...)``) or
    ``"both"`` (``svm-union`` with the seed's rule plus ``svm-union-mean`` records).
    """
    recs = []
    all_seqs = test + ([] if train is None else train)
    t0 = time.perf_counter()
    for seq in all_seqs:
        for tname, spec in members.items():
            seq.runs[tname] = run_tracker(seq, spec)
    log(f"  trackers ran in {time.perf_counter() - t0:.1f} s")
    cache = {}
    for seq in all_seqs:
        for tname, res in seq.runs.items():
            raw, lab = evaluate(seq, res)
            cache[id(seq), tname] = (raw, lab, features(seq, res, fcfg))
    t0 = time.perf_counter()
    keep, keep_union = {}, {}
    classes = sorted({s.cls for s in test})
    for cls in classes:
        tests = [s for s in test if s.cls == cls]
        pool = [s for s in (train if train is not None else test) if s.cls == cls]
        for tname in members:
            fitted = None
            for seq in tests:
                tr = [s for s in pool if s is not seq] if train is None else pool
                if fitted is None or train is None:
                    X = np.concatenate([cache[id(s), tname][2] for s in tr])
                    y = np.concatenate([cache[id(s), tname][1] for s in tr])
                    groups = np.concatenate([np.full(len(cache[id(s), tname][1]), i) for i, s in enumerate(tr)])
                    fitted = train_fp_classifier(X, y, svm, feature_names(fcfg, True), groups=groups)
                keep[id(seq), tname] = fitted.keep(cache[id(seq), tname][2])
                union_model = fitted if union_tp_loss is None else fitted.at_tp_loss(union_tp_loss)
                keep_union[id(seq), tname] = (union_model.decision_function(cache[id(seq), tname][2])
                                              - union_model.threshold)
    log(f"  FP-SVMs trained in {time.perf_counter() - t0:.1f} s")
    names = list(members)
    fused_name = "+".join(names)
    for seq in test:
        for tname in names:
            raw, lab, _ = cache[id(seq), tname]
            recs.append(record(seq, "member", tname, raw, n_tp=int((lab == 1).sum()), n_fp=int((lab == 0).sum())))
            k = keep[id(seq), tname]
            res = seq.runs[tname]
            raw_svm, _ = evaluate(seq, res.subset(k))
            n_fp, n_tp = int((lab == 0).sum()), int((lab == 1).sum())
            recs.append(record(seq, "fp-svm", tname, raw_svm, n_tp=n_tp, n_fp=n_fp,
                               FP_removed_pct=100.0 * float((~k[lab == 0]).sum()) / n_fp if n_fp else None,
                               TP_lost_pct=100.0 * float((~k[lab == 1]).sum()) / n_tp if n_tp else None))
        runs = [seq.runs[t] for t in names]
        methods = {"any": ("union", "intersection", "svm-union"), "mean": ("union", "intersection", "svm-union"),
                   "both": ("union", "intersection", "svm-union", "svm-union-mean")}[union_rule]
        for method in methods:
            margins = [keep_union[id(seq), t] for t in names]
            if method == "svm-union-mean" or (method == "svm-union" and union_rule == "mean"):
                fused = combine(runs, "svm-union", margins=margins)
            elif method == "svm-union":
                fused = combine(runs, method, keep=[m > 0 for m in margins])
            else:
                fused = combine(runs, method)
            raw, _ = evaluate(seq, fused)
            recs.append(record(seq, method, fused_name, raw))
    return recs


def aggregate(recs: list[dict]) -> list[dict]:
    """``seq="mean"`` rows (metrics averaged over sequences, seed Tables 1–3) and ``seq="all"`` rows
    (pooled counts), per dataset / class / method / tracker, plus MOTA better/worse/equal vs member."""
    out = []
    keys = sorted({(r["dataset"], r["class"], r["method"], r["tracker"]) for r in recs})
    member_mota = {(r["dataset"], r["class"], r["seq"], r["tracker"]): r["MOTA"] for r in recs
                   if r["method"] == "member"}
    for ds, cls, method, tracker in keys:
        rows = [r for r in recs if (r["dataset"], r["class"], r["method"], r["tracker"]) == (ds, cls, method, tracker)]
        mean = {"dataset": ds, "class": cls, "seq": "mean", "method": method, "tracker": tracker,
                "n_seqs": len(rows)}
        for k in ("MOTA", "IDF1", "MOTP", "Recall", "Precision", "FP", "FN", "IDs"):
            mean[k] = float(np.mean([r[k] for r in rows]))
        for k in ("FP_removed_pct", "TP_lost_pct"):
            vals = [r[k] for r in rows if r.get(k) is not None]
            mean[k] = float(np.mean(vals)) if vals else None
        if method == "fp-svm":
            d = np.array([r["MOTA"] - member_mota[ds, cls, r["seq"], tracker] for r in rows])
            mean["MOTA_better"], mean["MOTA_worse"] = int((d > 0.05).sum()), int((d < -0.05).sum())
            mean["MOTA_equal"] = len(rows) - mean["MOTA_better"] - mean["MOTA_worse"]
        if method in ("union", "intersection", "svm-union", "svm-union-mean"):
            best = np.array([max(member_mota[ds, cls, r["seq"], t] for t in tracker.split("+")) for r in rows])
            d = np.array([r["MOTA"] for r in rows]) - best
            mean["MOTA_vs_best_member_better"] = int((d > 0.05).sum())
        out.append(mean)
        pooled = engine.summary(engine.combine([r["_raw"] for r in rows]))
        allrec = {"dataset": ds, "class": cls, "seq": "all", "method": method, "tracker": tracker,
                  "n_seqs": len(rows), "MOTA": pooled["MOTA"], "IDF1": pooled["IDF1"], "MOTP": pooled["MOTP"],
                  "Recall": pooled["Recall"], "Precision": pooled["Precision"], "FP": int(pooled["FP"]),
                  "FN": int(pooled["FN"]), "IDs": int(pooled["IDs"])}
        if method == "fp-svm":
            n_fp = sum(r["n_fp"] for r in rows)
            n_tp = sum(r["n_tp"] for r in rows)
            rem = sum(r["FP_removed_pct"] * r["n_fp"] / 100 for r in rows if r["FP_removed_pct"] is not None)
            lost = sum(r["TP_lost_pct"] * r["n_tp"] / 100 for r in rows if r["TP_lost_pct"] is not None)
            allrec["FP_removed_pct"] = 100 * rem / n_fp if n_fp else None
            allrec["TP_lost_pct"] = 100 * lost / n_tp if n_tp else None
        out.append(allrec)
    return out


def print_tables(agg: list[dict], file=sys.stdout) -> None:
    def fmt(v, p=1):
        return "-" if v is None else f"{v:.{p}f}"

    groups = sorted({(r["dataset"], r["class"]) for r in agg})
    for ds, cls in groups:
        rows = [r for r in agg if r["dataset"] == ds and r["class"] == cls and r["seq"] == "mean"]
        pooled = {(r["method"], r["tracker"]): r for r in agg
                  if r["dataset"] == ds and r["class"] == cls and r["seq"] == "all"}
        n = rows[0]["n_seqs"]
        print(f"\n### {ds} {cls} ({n} sequences; mean over sequences, pooled MOTA in brackets)\n", file=file)
        print("| method | tracker | MOTA | IDF1 | FP | FN | IDs | -% FP | -% TP | MOTA +/-/= |", file=file)
        print("|---|---|---|---|---|---|---|---|---|---|", file=file)
        order = {"member": 0, "fp-svm": 1, "union": 2, "intersection": 3, "svm-union": 4, "svm-union-mean": 5}
        rows.sort(key=lambda r: (order[r["method"]] > 1, r["tracker"] if order[r["method"]] <= 1 else "",
                                 order[r["method"]]))
        for r in rows:
            p = pooled[r["method"], r["tracker"]]
            pm = ""
            if r["method"] == "fp-svm":
                pm = f"{r['MOTA_better']}/{r['MOTA_worse']}/{r['MOTA_equal']}"
            elif "MOTA_vs_best_member_better" in r:
                pm = f"{r['MOTA_vs_best_member_better']}/{n} > best member"
            print(f"| {r['method']} | {r['tracker']} | {fmt(r['MOTA'])} ({fmt(p['MOTA'])}) | {fmt(r['IDF1'])} | "
                  f"{fmt(r['FP'])} | {fmt(r['FN'])} | {fmt(r['IDs'])} | {fmt(r['FP_removed_pct'])} | "
                  f"{fmt(r['TP_lost_pct'])} | {pm} |", file=file)


def parse_seqs(items: list[str] | None) -> list[str] | None:
    """``--seqs A,B`` (every benchmark's form) or the older ``--seqs A B``; None for all."""
    seqs = [s for item in items or () for s in item.split(",") if s]
    return seqs or None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None, help="KITTI-like or MOT-like root (default: shared kitti/train)")
    ap.add_argument("--seqs", nargs="*", default=None,
                    help="sequences of --data, comma-separated like every benchmark (A,B); the older "
                         "space-separated form still works (default: all with gt)")
    ap.add_argument("--train-data", type=Path, default=None,
                    help="root the FP-SVMs are trained on when --data is another root (default: the shared "
                         "root of the same layout); equal to --data -> leave-one-sequence-out")
    ap.add_argument("--classes", default="Car,Pedestrian", help="KITTI classes")
    ap.add_argument("--features", choices=sorted(FEATURE_SETS), default="relative+score")
    ap.add_argument("--C", type=float, default=1.0)
    ap.add_argument("--max-train", type=int, default=4000)
    ap.add_argument("--union-tp-loss", type=float, default=0.05,
                    help="operating point of the FP-SVMs inside svm-union (default 0.05: the other members "
                         "make up for boxes one member drops)")
    ap.add_argument("--svm-boundary", action="store_true",
                    help="use the SVM's own decision boundary for both instead of the two operating points")
    ap.add_argument("--max-tp-loss", type=float, default=0.02,
                    help="FP-SVM operating point: threshold at this quantile of the out-of-fold decision values "
                         "of the training TPs (default 0.02)")
    ap.add_argument("--tp-loss-weight", choices=("box", "sequence"), default="box",
                    help="count the training TPs of the operating-point quantile per box (default) or give every "
                         "training sequence equal weight, so the loss is the mean over sequences (FPConfig)")
    ap.add_argument("--union-rule", choices=("any", "mean", "both"), default="any",
                    help="svm-union keeps a group if any member's FP-SVM keeps its box (seed, default), or if "
                         "the members' mean decision margin is positive (mean); both: report the mean rule as "
                         "extra svm-union-mean rows")
    ap.add_argument("--members", default=None,
                    help="comma list of member names (default: sort, sort-age3, lmot, lmot-xyah)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)

    shared = data_root()
    root = args.data or shared / "kitti" / "train"
    kind = layout(root)
    default_train = shared / "kitti" / "train" if kind == "kitti" else shared / "mot15"
    train_root = args.train_data or default_train
    classes = [c.strip() for c in args.classes.split(",") if c.strip()] if kind == "kitti" else ["Pedestrian"]
    members = {k: v for k, v in MEMBERS[kind].items() if not k.endswith("-hi")}
    if args.members:
        members = {k: MEMBERS[kind][k] for k in args.members.split(",")}
    loso = train_root.resolve() == root.resolve()
    fcfg = FEATURE_SETS[args.features]
    if args.svm_boundary:
        args.max_tp_loss = args.union_tp_loss = None
    svm = replace(FPConfig(), C=args.C, max_train=args.max_train, features=fcfg, max_tp_loss=args.max_tp_loss,
                  tp_loss_weight=args.tp_loss_weight)
    print(f"fusion benchmark: {kind} root {root}, classes {classes}, members {list(members)}, "
          f"features {args.features} {feature_names(fcfg)}, training "
          f"{'leave-one-sequence-out' if loso else f'on {train_root}'}")
    seqs = parse_seqs(args.seqs)
    test = load_sequences(root, kind, seqs, classes)
    train = None if loso else load_sequences(train_root, kind, None, classes)
    recs = experiment(test, train, members, fcfg, svm, args.union_tp_loss, union_rule=args.union_rule)
    agg = aggregate(recs)
    print_tables(agg)
    if args.json:
        flat = [{k: v for k, v in r.items() if k != "_raw"} for r in recs] + agg
        for r in flat:
            r.update(train_root=str(train_root), loso=loso, features=args.features, C=args.C,
                     max_tp_loss=args.max_tp_loss, union_tp_loss=args.union_tp_loss,
                     tp_loss_weight=args.tp_loss_weight, union_rule=args.union_rule)
        from trackkit._atomic import write_json

        write_json(args.json, flat)
        print(f"\nwrote {len(flat)} records to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
