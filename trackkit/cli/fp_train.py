"""``trackkit fp-train``: train a tracker's FP-SVM on its MOT results labelled against ground truth.

Breuers et al., seed ``003_dfee718529244d9b.txt`` §3: the classifier is trained per tracker, on boxes
labelled TP / FP by the CLEAR matching at IoU 0.5 (:mod:`trackkit.fusion.labels`).

Memory: the features and labels of every training row are held (the SVM, its subsample and the
out-of-fold operating point need them all: ``8 F + 16`` bytes a row with the sequence index); the files
are read a block of frames at a time (:mod:`trackkit.fusion.stream`, issue 17), so nothing else grows
with the length of a sequence (no table of the files is built unless a file's frames go backwards).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .._atomic import check_target
from ..errors import InputError
from ..fusion import FeatureConfig, FPConfig, context_features, loso_cross_validate, train_fp_classifier
from ..fusion.features import feature_names
from ..fusion.labels import label_mot
from ..fusion.stream import stream_training_rows
from ..io.mot import read_mot
from ._args import number


def _gamma(text: str) -> float | str:
    """``--gamma``: ``scale`` or a finite number in (0, 1e6]."""
    return text if text == "scale" else number(float, 0, 1e6, lo_open=True)(text)


def _sequence_rows(pred: str, gt: str, dets: str | None, fcfg: FeatureConfig) -> tuple[np.ndarray, np.ndarray]:
    """Features and TP / FP labels of one sequence's result rows. Streamed (:func:`stream_training_rows`:
    the files a block of frames at a time, only the ``(N, F)`` features and ``(N,)`` labels held); files
    whose frames go backwards, or any input error, take the in-memory path (which raises the error with
    ``read_mot``'s message), whose tables are freed on return."""
    rows = stream_training_rows(pred, gt, dets, fcfg)
    if rows is not None:
        return rows
    res = read_mot(pred, "result")
    det = read_mot(dets, "det") if dets is not None else None
    x = context_features(res.frames, res.boxes, None if det is None else det.frames,
                         None if det is None else det.boxes, fcfg, None if det is None else det.scores,
                         res.ids, res.scores)
    del det
    return x, label_mot(read_mot(gt, "gt"), res)


def register(sub) -> None:
    p = sub.add_parser(
        "fp-train", help="train a tracker's false-positive classifier (FP-SVM) for svm-union",
        description="Train the bounding-box-context FP-SVM of one tracker from its MOT result files on "
                    "sequences with ground truth (one --pred, --gt and optional --dets per sequence, in "
                    "the same order). Writes a pickle-free .npz model for trackkit fuse --model.")
    p.add_argument("--pred", nargs="+", required=True, help="the tracker's MOT result files")
    p.add_argument("--gt", nargs="+", required=True, help="ground-truth files (MOTChallenge gt format)")
    p.add_argument("--dets", nargs="+", default=None,
                   help="detection files the tracker ran on (adds the detection-support feature)")
    p.add_argument("-o", "--output", required=True, help="model file to write (.npz)")
    p.add_argument("--C", type=number(float, 0, 1e6, lo_open=True), default=1.0,
                   help="SVM regularisation, in (0, 1e6] (default 1)")
    p.add_argument("--gamma", type=_gamma, default="scale", help="RBF gamma: a number > 0 or 'scale' (default)")
    p.add_argument("--relative-height", action="store_true",
                   help="height feature relative to the sequence's median box height (transfers across cameras)")
    p.add_argument("--det-score", action="store_true",
                   help="add the best supporting detection's score as a feature (needs --dets)")
    p.add_argument("--track-features", action="store_true",
                   help="add the track context of the result file (log track length, mean track score)")
    p.add_argument("--max-tp-loss", type=number(float, 0, 1, hi_open=True), default=None,
                   help="operating point: drop a box only below the decision value that loses this fraction of "
                        "training TPs, measured out-of-fold over the sequences (e.g. 0.03; default: SVM boundary)")
    p.add_argument("--max-train", type=number(int, 2, 1_000_000), default=6000,
                   help="subsample larger training sets, 2 .. 1e6 (default 6000)")
    p.add_argument("--loso", action="store_true",
                   help="also report leave-one-sequence-out FP removal / TP loss per sequence")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_target(args.output)  # a bad -o (directory, symlink, read-only) fails before training
    n = len(args.pred)
    if len(args.gt) != n:
        raise InputError(f"{n} --pred files but {len(args.gt)} --gt files (one per sequence)", field="--gt")
    if args.dets is not None and len(args.dets) != n:
        raise InputError(f"{n} --pred files but {len(args.dets)} --dets files", field="--dets")
    if args.det_score and args.dets is None:
        raise InputError("--det-score needs --dets", field="--det-score")
    gamma = args.gamma
    fcfg = FeatureConfig(height="relative" if args.relative_height else "pixels", det_score=args.det_score,
                         track=args.track_features)
    if args.max_tp_loss is not None and not 0.0 <= args.max_tp_loss < 1.0:
        raise InputError(f"--max-tp-loss must be in [0, 1), got {args.max_tp_loss}", field="--max-tp-loss")
    cfg = FPConfig(C=args.C, gamma=gamma, max_train=args.max_train, features=fcfg, max_tp_loss=args.max_tp_loss)
    names = feature_names(fcfg, args.dets is not None)
    feats, labels = {}, {}
    for k in range(n):
        key = f"{k}:{args.pred[k]}"
        feats[key], labels[key] = _sequence_rows(args.pred[k], args.gt[k],
                                                 None if args.dets is None else args.dets[k], fcfg)
        print(f"{args.pred[k]}: {int((labels[key] == 1).sum())} TP, {int((labels[key] == 0).sum())} FP, "
              f"{int((labels[key] == -1).sum())} ignored")
    if args.loso:
        if n < 2:
            raise InputError("--loso needs at least two sequences", field="--loso")
        cv = loso_cross_validate(feats, labels, cfg, names)
        for key, r in cv.items():
            print(f"  held out {key.split(':', 1)[1]}: FP removed {r['fp_removed_pct']:.1f}%, "
                  f"TP lost {r['tp_lost_pct']:.1f}%")
        print(f"  mean: FP removed {np.mean([r['fp_removed_pct'] for r in cv.values()]):.1f}%, "
              f"TP lost {np.mean([r['tp_lost_pct'] for r in cv.values()]):.1f}%")
    # one sequence: its arrays as they are (no (N, F) copy next to them); several: concatenated, the parts freed
    X = next(iter(feats.values())) if n == 1 else np.concatenate(list(feats.values()))
    y = next(iter(labels.values())) if n == 1 else np.concatenate(list(labels.values()))
    groups = np.concatenate([np.full(len(v), i) for i, v in enumerate(labels.values())])
    feats.clear()
    labels.clear()
    model = train_fp_classifier(X, y, cfg, names, info={"trained_on": list(args.pred)}, groups=groups)
    model.save(Path(args.output))
    print(f"model ({', '.join(names)}; {model.support_vectors.shape[0]} support vectors): training FP removed "
          f"{model.info['train_fp_removed_pct']:.1f}%, TP lost {model.info['train_tp_lost_pct']:.1f}% "
          f"-> {args.output}")
    return 0
