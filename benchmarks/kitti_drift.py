#!/usr/bin/env python
"""How much of a KITTI sAMOTA is AB3DMOT's drifting track means (quirk 7 of ``trackkit/eval/kitti.py``)?

AB3DMOT's evaluator recomputes each track's mean score in every recall pass from the previous pass's
means (``sum([m] * n) / n``), so the mean drifts by a few ulps, and every recall threshold *is* some
track's mean: a track whose mean drifts below its own value is dropped at its own threshold, with all
its matches. This script evaluates result files twice, with AB3DMOT's drifting means and with exact
means (``KittiConfig(track_means="exact")``; the thresholds, taken from the first pass, are the same
in both), and reports per class the passes in which drift dropped a track, the true positives lost
summed over those passes, and the dropped tracks' lengths. Long tracks lose the most: a tracker that
keeps objects together longer (PC-Track with priors) is more exposed, which is how PointRCNN
Pedestrian loses 12 sAMOTA to drift with priors against 3 without (issue 12, ``benchmarks/RESULTS.md``).

    python benchmarks/kitti_drift.py --pred RESULTS_DIR [--data ROOT] [--seqs A,B] [--classes Pedestrian,Cyclist]
        [--json OUT]

``--pred``: a folder of ``<SEQ>.txt`` KITTI tracking results (``trackkit track --format kitti``).
``--json`` records: ``{class, sAMOTA, sAMOTA_exact_means, passes, drift_passes, tp_lost, tracks_dropped,
longest_dropped}``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

import trackkit.eval.kitti as ek
from trackkit._atomic import write_json
from trackkit.eval.kitti import KittiConfig, evaluate_kitti
from trackkit.io.kitti import kitti_sequences
from trackkit.paths import data_root

FIELDS = ("class", "sAMOTA", "sAMOTA_exact_means", "passes", "drift_passes", "tp_lost", "tracks_dropped",
          "longest_dropped")


def drift_report(label_dir: Path, pred: Path, seqs, cls: str) -> dict:
    """One class's record (module docstring)."""
    log: list[tuple[float, int, list]] = []
    run_pass = ek._run_pass

    def logged(seqs_, valid, cfg, threshold, state):
        r = run_pass(seqs_, valid, cfg, threshold, state)
        dropped = []
        if cfg.track_means == "ab3dmot" and np.isfinite(threshold):
            for seq in seqs_:
                cur = state[seq.name]
                for t, v in seq.tr_track_rows.items():
                    if sum(v) / float(len(v)) >= threshold > cur[t]:  # kept with its exact mean, dropped drifted
                        dropped.append((seq.name, t, len(v)))
        log.append((threshold, r.tp, dropped))
        return r

    out = {}
    ek._run_pass = logged
    try:
        for means in ("ab3dmot", "exact"):
            log.clear()
            res = evaluate_kitti(label_dir, pred, classes=cls, seqs=seqs, per_sequence=False,
                                 config=KittiConfig(similarity="iou3d", threshold=0.25, track_means=means))
            out[means] = (res["combined"][cls]["sAMOTA"], list(log))
    finally:
        ek._run_pass = run_pass
    (s_a, log_a), (s_e, log_e) = out["ab3dmot"], out["exact"]
    passes = drift = lost = 0
    tracks: dict[tuple, int] = {}
    # the recall passes (between the unthresholded first pass and the best-threshold last one) share thresholds
    for (thr, tp_a, dropped), (thr_e, tp_e, _) in zip(log_a[1:-1], log_e[1:-1]):
        if thr != thr_e:
            raise RuntimeError(f"{cls}: recall thresholds differ between the two evaluations ({thr} vs {thr_e})")
        passes += 1
        if dropped:
            drift += 1
            lost += tp_e - tp_a
            tracks.update({d[:2]: d[2] for d in dropped})
    return {"class": cls, "sAMOTA": s_a, "sAMOTA_exact_means": s_e, "passes": passes, "drift_passes": drift,
            "tp_lost": lost, "tracks_dropped": len(tracks), "longest_dropped": sorted(tracks.values(), reverse=True)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pred", required=True, help="folder of <SEQ>.txt KITTI tracking results")
    ap.add_argument("--data", default=None, help="KITTI-style root with label/ (default: <data>/kitti/train)")
    ap.add_argument("--seqs", default=None, help="comma-separated sequence names (default: all in ROOT)")
    ap.add_argument("--classes", default="Car,Pedestrian,Cyclist")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    root = Path(args.data) if args.data else data_root() / "kitti" / "train"
    seqs = args.seqs.split(",") if args.seqs else kitti_sequences(root)
    records = [drift_report(root / "label", Path(args.pred), seqs, c) for c in args.classes.split(",") if c]
    print(" | ".join(FIELDS))
    for r in records:
        print(" | ".join(f"{r[k]:.2f}" if isinstance(r[k], float) else str(r[k][:8] if isinstance(r[k], list) else r[k])
                         for k in FIELDS))
    if args.json:
        write_json(args.json, records)
    return 0


if __name__ == "__main__":
    sys.exit(main())
