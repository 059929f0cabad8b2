"""Leave-one-sequence-out choice of the SOT constants (issue 13; seed 001_f8dfbac51ce42990.txt §III-D, §IV).

For every configuration of a small grid, every KITTI tracklet of the classes is run one-pass (with
and without shake). Then, for each held-out sequence, the configuration with the best mean Success
over the *other* sequences (classes x shake levels, frames pooled per class) is chosen and its runs
of the held-out sequence are kept; the pooled held-out runs give the LOSO Success / Precision.
Optionally (``--selector``) the step-5 MLP of each fold is fitted on the other sequences only.
Constants are never chosen on all sequences at once nor per sequence; ``SOTConfig.kitti`` holds the
configuration chosen most often across the folds.

    python benchmarks/sot_loso.py --data ../shared/data/kitti/train --json /tmp/loso.json [--selector]
"""
from __future__ import annotations

import argparse
import collections
import itertools
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from trackkit.eval.sot import OPEResult, frame_scores
from trackkit.sot import ProposalSelector, SingleObjectTracker3D, SOTConfig, track_tracklet
from trackkit.sot.run import iter_kitti_tracklets
from trackkit.sot.selector import proposal_examples

SEQS = ["0000", "0002", "0003", "0004", "0005", "0007", "0009", "0011", "0017", "0020"]
GRID = {"w_score": [1.0, 2.0], "w_motion": [1.0, 2.0, 4.0], "motion_sigma": [0.25, 0.4, 0.6],
        "search_sigma_max": [2.0, 4.0], "trend_floor": [2.0, 3.0, 5.0], "kal_velocity_uncertainty": [100.0, 400.0]}
FIXED = {"w_size": 0.25, "size_sigma": 0.4, "search_sigma_gain": 0.25, "kal_process_noise": 0.05,
         "kal_process_velocity": 0.2}
SHAKES = ("none", "strong")


def make_config(cls: str, kw: dict) -> SOTConfig:
    kw = dict(kw)
    kal = {k[4:]: kw.pop(k) for k in list(kw) if k.startswith("kal_")}
    base = SOTConfig.kitti(cls)
    if kal:
        kw["kalman"] = replace(base.kalman, **kal)
    return replace(base, **kw)


def run_all(data, kw, selectors=None):
    """{shake: {(seq, cls): (overlaps, errors)}} (initialisation frames skipped) and frames/seconds."""
    out, frames, secs = {}, 0, 0.0
    for shake, items in data.items():
        d = collections.defaultdict(list)
        for tl, gt, cands in items:
            sel = None if selectors is None else selectors[tl.seq]
            run = track_tracklet(SingleObjectTracker3D(make_config(tl.class_name, kw), sel), gt[0], cands, tl.frames)
            i, e = frame_scores(gt, run.boxes)
            d[(tl.seq, tl.class_name)].append((i[1:], e[1:]))
            frames += len(tl)
            secs += run.seconds
        out[shake] = {k: (np.concatenate([a for a, _ in v]), np.concatenate([b for _, b in v])) for k, v in d.items()}
    return out, frames, secs


def pooled(rec, seqs, cls, shake):
    ks = [k for k in rec[shake] if k[0] in seqs and k[1] == cls]
    if not ks:
        return None
    return OPEResult(np.concatenate([rec[shake][k][0] for k in ks]), np.concatenate([rec[shake][k][1] for k in ks]))


def objective(rec, seqs, classes):
    v = [r.success for c in classes for s in SHAKES if (r := pooled(rec, seqs, c, s)) is not None]
    return float(np.mean(v)) if v else -1.0


def fit_fold_selector(data, train_seqs, kw):
    items = [it for items in data.values() for it in items if it[0].seq in train_seqs]
    X, y = proposal_examples(items, lambda cls: make_config(cls, kw))
    return ProposalSelector.fit(np.concatenate(X), np.concatenate(y), seed=0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="KITTI tracking root (label/, pointrcnn_<Class>/)")
    ap.add_argument("--seqs", default=",".join(SEQS))
    ap.add_argument("--classes", default="Pedestrian,Cyclist")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--selector", action="store_true", help="also report LOSO with the per-fold MLP selector")
    ap.add_argument("--json", help="write the results here")
    a = ap.parse_args(argv)
    seqs, classes = a.seqs.split(","), a.classes.split(",")
    data = {s: list(iter_kitti_tracklets(a.data, seqs, classes, s, a.seed)) for s in SHAKES}
    configs = [dict(zip(GRID, v), **FIXED) for v in itertools.product(*GRID.values())]
    t0 = time.time()
    recs = [run_all(data, kw)[0] for kw in configs]
    choice = {}
    for s in seqs:
        train = [x for x in seqs if x != s]
        choice[s] = max(range(len(configs)), key=lambda i: objective(recs[i], train, classes))
    chosen = collections.Counter(choice.values()).most_common(1)[0][0]
    report = {"grid": GRID, "fixed": FIXED, "n_configs": len(configs), "choices": {s: configs[i] for s, i in choice.items()},
              "kitti_config": configs[chosen], "grid_seconds": time.time() - t0, "results": []}

    def held_out(variant, refinement, with_selector):
        pieces = {sh: collections.defaultdict(list) for sh in SHAKES}
        frames = secs = 0
        for s in seqs:
            kw = dict(configs[choice[s]], refinement=refinement)
            if not any(tl.seq == s for tl, _, _ in data["none"]):
                continue
            sels = None
            if with_selector:
                sels = {s: fit_fold_selector(data, [x for x in seqs if x != s], kw)}
            sub = {sh: [it for it in data[sh] if it[0].seq == s] for sh in SHAKES}
            rec, n, t = run_all(sub, kw, sels)
            frames, secs = frames + n, secs + t
            for sh in SHAKES:
                for k, v in rec[sh].items():
                    pieces[sh][k[1]].append(v)
        for sh in SHAKES:
            for c in classes:
                if not pieces[sh][c]:
                    continue
                r = OPEResult(np.concatenate([x for x, _ in pieces[sh][c]]), np.concatenate([y for _, y in pieces[sh][c]]))
                row = {"class": c, "shake": sh, "refinement": refinement, "selector": with_selector, "variant": variant,
                       "Success": round(r.success, 2), "Precision": round(r.precision, 2), "frames": int(r.overlaps.size),
                       "fps": round(frames / secs)}
                report["results"].append(row)
                print(json.dumps(row), flush=True)

    held_out("loso", True, False)
    held_out("loso", False, False)
    if a.selector:
        held_out("loso+mlp", True, True)
    if a.json:
        Path(a.json).write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
