#!/usr/bin/env python
"""Time CLEAR + Identity + HOTA over the MOT15 sequences with ground truth: trackkit vs trackeval vs
motmetrics, in one run, on the same files.

Workload: ``--data``/mot15/<SEQ>/gt.txt against trackkit SORT's results on ``<SEQ>/det.txt``
(written once to a temporary folder before any timing; ``--seqs`` default: every sequence with gt).

What each evaluator's time covers, from result files on disk to combined metrics:

* ``trackkit``: :func:`trackkit.eval.evaluate_mot_root` — read gt + results, MOT15 rules, IoU,
  CLEAR + Identity + HOTA per sequence, combine.
* ``trackeval``: ``trackeval.Evaluator`` with ``MotChallenge2DBox`` (BENCHMARK MOT15) and the
  CLEAR, Identity, HOTA metric classes; printing, plots and output files off; single process.
* ``motmetrics``: ``motmetrics.io.loadtxt`` of both files, per frame ``1 - IoU`` distances
  (NaN below 0.5; computed with NumPy because ``motmetrics.distances.iou_matrix`` breaks on NumPy
  2) fed to ``MOTAccumulator.update``, then ``compute_many`` of the CLEAR + IDF1 metrics. It has no
  HOTA, so its time covers less work than the others.

Each evaluator runs ``--repeat`` times, interleaved; the best process CPU time is reported (the
machine is shared: CPU time is what the evaluator itself spent, wall time would add other jobs).
``ratio_to_trackkit`` = seconds / trackkit's seconds (> 1: slower than trackkit). The combined MOTA
and IDF1 of each evaluator are recorded as a check that all three evaluated the same thing.

    .venv/bin/python benchmarks/eval_speed.py --json benchmarks/out/eval_speed.json
"""
from __future__ import annotations

import argparse
import io
import os
import sys
import tempfile
import time
from contextlib import redirect_stdout
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np

from trackkit.eval import evaluate_mot_root
from trackkit.eval.mot import box_iou
from trackkit.io.mot import find_sequences
from trackkit.paths import data_root


def _num_frames(*files: Path) -> int:
    n = 0
    for f in files:
        a = np.loadtxt(f, delimiter=",", ndmin=2)
        if a.size:
            n = max(n, int(a[:, 0].max()))
    return n


def prepare(mot15: Path, seqs: list[str], work: Path) -> dict:
    """SORT results + the trackeval folder layout (gt symlinked, never copied)."""
    from trackkit.trackers import make_tracker, track_mot_file

    res = work / "trackers" / "sort" / "data"
    res.mkdir(parents=True)
    lengths = {}
    for seq in seqs:
        sf = find_sequences(mot15)[seq]
        (work / "gt" / seq / "gt").mkdir(parents=True)
        (work / "gt" / seq / "gt" / "gt.txt").symlink_to(sf.gt.resolve())
        track_mot_file(make_tracker("sort"), sf.det, out_path=res / f"{seq}.txt")
        lengths[seq] = _num_frames(sf.gt, res / f"{seq}.txt")
    return {"results": res, "gt": work / "gt", "trackers": work / "trackers", "lengths": lengths}


def run_trackkit(mot15: Path, seqs, prep) -> dict:
    out = evaluate_mot_root(mot15, prep["results"], seqs=seqs, benchmark="MOT15")
    return {"MOTA": out["combined"]["MOTA"], "IDF1": out["combined"]["IDF1"]}


def run_trackeval(mot15: Path, seqs, prep) -> dict:
    import trackeval

    ev_cfg = trackeval.Evaluator.get_default_eval_config()
    ev_cfg.update(USE_PARALLEL=False, PRINT_RESULTS=False, PRINT_CONFIG=False, TIME_PROGRESS=False,
                  DISPLAY_LESS_PROGRESS=True, OUTPUT_SUMMARY=False, OUTPUT_EMPTY_CLASSES=False,
                  OUTPUT_DETAILED=False, PLOT_CURVES=False, PRINT_ONLY_COMBINED=True)
    ds_cfg = trackeval.datasets.MotChallenge2DBox.get_default_dataset_config()
    ds_cfg.update(GT_FOLDER=str(prep["gt"]), TRACKERS_FOLDER=str(prep["trackers"]), TRACKERS_TO_EVAL=["sort"],
                  BENCHMARK="MOT15", SKIP_SPLIT_FOL=True, PRINT_CONFIG=False,
                  SEQ_INFO={s: prep["lengths"][s] for s in seqs})
    metrics = [trackeval.metrics.HOTA(), trackeval.metrics.CLEAR({"PRINT_CONFIG": False}),
               trackeval.metrics.Identity({"PRINT_CONFIG": False})]
    with redirect_stdout(io.StringIO()):
        res, _ = trackeval.Evaluator(ev_cfg).evaluate([trackeval.datasets.MotChallenge2DBox(ds_cfg)], metrics)
    comb = res["MotChallenge2DBox"]["sort"]["COMBINED_SEQ"]["pedestrian"]
    return {"MOTA": 100 * comb["CLEAR"]["MOTA"], "IDF1": 100 * comb["Identity"]["IDF1"]}


def run_motmetrics(mot15: Path, seqs, prep) -> dict:
    import motmetrics as mm

    accs = []
    for seq in seqs:
        gt = mm.io.loadtxt(str(prep["gt"] / seq / "gt" / "gt.txt"), fmt="mot15-2D", min_confidence=1)
        ts = mm.io.loadtxt(str(prep["results"] / f"{seq}.txt"), fmt="mot15-2D")
        acc = mm.MOTAccumulator(auto_id=False)
        frames = sorted(set(gt.index.get_level_values(0)) | set(ts.index.get_level_values(0)))
        for f in frames:
            g = gt.loc[f] if f in gt.index.get_level_values(0) else gt.iloc[:0]
            t = ts.loc[f] if f in ts.index.get_level_values(0) else ts.iloc[:0]
            gb = g[["X", "Y", "Width", "Height"]].to_numpy(float)
            tb = t[["X", "Y", "Width", "Height"]].to_numpy(float)
            gb[:, 2:] += gb[:, :2]
            tb[:, 2:] += tb[:, :2]
            iou = box_iou(gb, tb)
            dist = np.where(iou >= 0.5, 1.0 - iou, np.nan)
            acc.update(g.index.to_numpy(), t.index.to_numpy(), dist, frameid=f)
        accs.append(acc)
    mh = mm.metrics.create()
    summ = mh.compute_many(accs, names=list(seqs), generate_overall=True,
                           metrics=["mota", "motp", "idf1", "idp", "idr", "num_switches", "num_false_positives",
                                    "num_misses", "mostly_tracked", "mostly_lost", "num_fragmentations"])
    return {"MOTA": 100 * float(summ.loc["OVERALL", "mota"]), "IDF1": 100 * float(summ.loc["OVERALL", "idf1"])}


EVALUATORS = {"trackkit": run_trackkit, "trackeval": run_trackeval, "motmetrics": run_motmetrics}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="data root (default: TRACKKIT_DATA or ../shared/data)")
    ap.add_argument("--seqs", default=None, help="comma-separated MOT15 sequences (default: all with gt)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--evaluators", default=",".join(EVALUATORS))
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    mot15 = data_root(args.data) / "mot15"
    found = {n: sf for n, sf in find_sequences(mot15).items() if sf.gt is not None and sf.det is not None}
    seqs = [s.strip() for s in args.seqs.split(",")] if args.seqs else sorted(found)
    names = [e.strip() for e in args.evaluators.split(",")]
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        prep = prepare(mot15, seqs, Path(tmp))
        n_gt = sum(len(np.loadtxt(found[s].gt, delimiter=",", ndmin=2)) for s in seqs)
        n_pred = sum(len(np.loadtxt(prep["results"] / f"{s}.txt", delimiter=",", ndmin=2)) for s in seqs)
        best = {n: float("inf") for n in names}
        check = {}
        for _ in range(args.repeat):
            for n in names:
                t0 = time.process_time()
                check[n] = EVALUATORS[n](mot15, seqs, prep)
                best[n] = min(best[n], time.process_time() - t0)
    base = best.get("trackkit")
    for n in names:
        records.append({"evaluator": n, "dataset": "mot15", "sequences": len(seqs),
                        "frames": int(sum(prep["lengths"].values())), "gt_boxes": int(n_gt),
                        "pred_boxes": int(n_pred), "metrics": "CLEAR+Identity" + ("" if n == "motmetrics" else "+HOTA"),
                        "seconds": round(best[n], 4),
                        "ratio_to_trackkit": round(best[n] / base, 2) if base else None,
                        "MOTA": round(check[n]["MOTA"], 4), "IDF1": round(check[n]["IDF1"], 4)})
    print(f"{'evaluator':<11} {'metrics':<21} {'seconds':>8} {'x trackkit':>10} {'MOTA':>8} {'IDF1':>8}")
    for r in records:
        print(f"{r['evaluator']:<11} {r['metrics']:<21} {r['seconds']:>8.3f} {r['ratio_to_trackkit']:>10.2f} "
              f"{r['MOTA']:>8.3f} {r['IDF1']:>8.3f}")
    print(f"({len(seqs)} sequences, {records[0]['frames']} frames, {records[0]['gt_boxes']} gt boxes, "
          f"{records[0]['pred_boxes']} predicted boxes; best of {args.repeat})")
    if args.json:
        from trackkit._atomic import write_json

        write_json(args.json, records)
    return 0


if __name__ == "__main__":
    sys.exit(main())
