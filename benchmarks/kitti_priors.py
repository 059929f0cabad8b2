"""KITTI 3D MOT with external object lists as priors (PC-Track, seed 000 §III, §IV-B; issue 12).

    python benchmarks/kitti_priors.py --data ../shared/data/kitti/train --seqs 0000,0002 \
        --classes Car,Pedestrian,Cyclist --json out.json [--detectors pointrcnn,weak] [--sweeps noise,drop,delay]

Per class and detector, one record per run ``{class, detector, priors, mode, noise, drop, delay,
sAMOTA, AMOTA, MOTA, IDS, FP, FN, fps}`` (3D IoU 0.25, :func:`trackkit.eval.kitti.evaluate_kitti`):

* ``priors: none`` — detections alone (``lmot3d``, the tracker PC-Track extends);
* ``priors: polg`` — ``pctrack`` with POLG lists from the ground truth (:mod:`trackkit.priors.polg`,
  seed defaults noise 0.06, drop 0.2, fp 0.1, label change 0.3), modes ``unified`` (default),
  ``motion``, ``appearance``; sweeps of noise, drop and delay (unified);
* ``priors: noise`` — ``pctrack`` with lists that carry no information
  (:func:`trackkit.priors.polg.uninformative_object_lists`).

Detectors: ``pointrcnn`` (the files) and ``weak`` (:func:`trackkit.datasets.weak_detector.weaken_detections`,
seeded by ``SEQ/Class``: depth error growing with range, recall drop, score noise). PC-Track's
detector-noise constants for fusion come from the detector's noise model, never from the
evaluated sequences: PointRCNN ``det_sigma 0.1 m + 0.5% of range`` (the KITTI preset), weak:
``depth_std0 + lateral_std`` and ``depth_std_rel`` of its :class:`WeakDetectorConfig`. The
association head is the hand-set default (:func:`trackkit.association.prior.default_head`);
nothing is fitted, so nothing can be tuned on the evaluated sequences. Lists are generated with
``key = SEQ`` (reproducible).

``fps`` is tracker-only (frames / seconds inside ``update``, including the prior look-up and
fusion). The machine may be shared, so a separate ``fps_check`` record per class and detector times
``lmot3d`` and ``pctrack`` (POLG default) alternately ``--fps-repeats`` times on the same frames and
keeps the best of each (``ratio`` = pctrack / lmot3d).
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

from trackkit._atomic import write_json
from trackkit.core import Tracks
from trackkit.datasets.weak_detector import WeakDetectorConfig, weaken_detections
from trackkit.eval.kitti import KittiConfig, evaluate_kitti
from trackkit.io.kitti import (
    iter_kitti_detections,
    kitti_sequences,
    label_path,
    pointrcnn_path,
    read_kitti_labels,
    read_pointrcnn,
    write_kitti_results,
)
from trackkit.paths import data_root
from trackkit.priors.polg import POLGConfig, generate_object_lists, uninformative_object_lists
from trackkit.trackers.lmot3d import LMOT3D, LMOT3DConfig
from trackkit.trackers.pctrack import PCTrack, PCTrackConfig
from trackkit.trackers.run3d import _concat, track_kitti_file

METRICS = ("sAMOTA", "AMOTA", "MOTA", "IDS", "FP", "FN")
_KEYS = {"IDS": "IDs"}
SWEEPS = {"noise": (0.12, 0.24), "drop": (0.5, 0.8), "delay": (2, 5)}


def _tables(root: Path, seqs, classes, detector: str) -> dict:
    weak = WeakDetectorConfig()
    out = {}
    for seq in seqs:
        n = read_kitti_labels(label_path(root, seq)).n_frames
        for c in classes:
            t = read_pointrcnn(pointrcnn_path(root, c, seq))
            if detector == "weak":
                t = weaken_detections(t, weak, f"{seq}/{c}")
            out[(seq, c)] = (t, max(n, t.n_frames))
    return out


def _factory(priors: str, mode: str, detector: str):
    weak = WeakDetectorConfig()

    def make(c: str):
        if priors == "none":
            return LMOT3D(LMOT3DConfig.kitti(c))
        cfg = PCTrackConfig.kitti(c)
        cfg.prior_mode = mode
        if detector == "weak":
            cfg.fusion = dataclasses.replace(cfg.fusion, det_sigma=weak.depth_std0 + weak.lateral_std,
                                             det_sigma_rel=weak.depth_std_rel)
        return PCTrack(cfg)

    return make


def run_one(root: Path, seqs, classes, tables, streams, make, out_dir: Path):
    """Track every (seq, class); write one result file per sequence. Returns per-class fps."""
    seconds = dict.fromkeys(classes, 0.0)
    frames = dict.fromkeys(classes, 0)
    for seq in seqs:
        merged: dict[int, list[Tracks]] = {}
        offset = 0
        for c in classes:
            table, n = tables[(seq, c)]
            timer: list[float] = []
            res = track_kitti_file(make(c), table, n, timer=timer, priors=None if streams is None else streams[seq])
            seconds[c] += timer[0]
            frames[c] += len(res)
            top = 0
            for f, t in res:
                if len(t):
                    top = max(top, int(t.ids.max()))
                    t = Tracks(t.ids + offset, t.boxes, t.scores, t.classes, t.states, t.det_index, t.boxes3d,
                               t.velocities)
                merged.setdefault(f, []).append(t)
            offset += top
        write_kitti_results(out_dir / f"{seq}.txt", [(f, _concat(ts)) for f, ts in sorted(merged.items())])
    return {c: frames[c] / max(seconds[c], 1e-12) for c in classes}


def evaluate(root: Path, pred: Path, seqs, classes) -> dict:
    res = evaluate_kitti(root / "label", pred, classes=",".join(classes), seqs=seqs,
                         config=KittiConfig(similarity="iou3d", threshold=0.25), per_sequence=False)
    return {c: {k: res["combined"][c].get(_KEYS.get(k, k)) for k in METRICS} for c in classes}


def fps_check(tables, seqs, c, streams, detector, repeats: int) -> dict:
    data = [(iter_list(tables[(s, c)]), streams[s]) for s in seqs]
    best = {"none": 0.0, "polg": 0.0}
    for _ in range(repeats):
        for kind in ("none", "polg"):
            make = _factory(kind, "unified", detector)
            n, t0 = 0, time.perf_counter()
            for frames, stream in data:
                tr = make(c)
                if kind == "polg":
                    tr.set_priors(stream)
                for d in frames:
                    tr.update(d)
                n += len(frames)
            best[kind] = max(best[kind], n / (time.perf_counter() - t0))
    return {"class": c, "detector": detector, "priors": "polg", "mode": "fps_check",
            "fps_lmot3d": round(best["none"], 1), "fps_pctrack": round(best["polg"], 1),
            "ratio": round(best["polg"] / best["none"], 3)}


def iter_list(entry):
    table, n = entry
    return [d for _, d in iter_kitti_detections(table, n_frames=n)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="KITTI-style root (default: <data>/kitti/train)")
    ap.add_argument("--seqs", default=None, help="comma-separated sequence names (default: all in ROOT)")
    ap.add_argument("--classes", default="Car,Pedestrian,Cyclist")
    ap.add_argument("--detectors", default="pointrcnn,weak")
    ap.add_argument("--modes", default="unified,motion,appearance")
    ap.add_argument("--sweeps", default="noise,drop,delay", help="subset of noise,drop,delay ('' for none)")
    ap.add_argument("--fps-repeats", type=int, default=3)
    ap.add_argument("--fps-only", action="store_true", help="only the fps_check records")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    root = Path(args.data) if args.data else data_root() / "kitti" / "train"
    seqs = args.seqs.split(",") if args.seqs else kitti_sequences(root)
    classes = [c for c in args.classes.split(",") if c]
    modes = [m for m in args.modes.split(",") if m]
    sweeps = [s for s in args.sweeps.split(",") if s]
    labels = {s: read_kitti_labels(label_path(root, s)) for s in seqs}
    default = POLGConfig()

    def polg(cfg):
        return {s: generate_object_lists(labels[s], cfg, key=s) for s in seqs}

    runs = [("none", "none", default, None)]
    runs += [("polg", m, default, None) for m in modes]
    runs.append(("noise", "unified", default, "noise"))
    for name in sweeps:
        runs += [("polg", "unified", dataclasses.replace(default, **{name: v}), None) for v in SWEEPS[name]]
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        for detector in [d for d in args.detectors.split(",") if d]:
            tables = _tables(root, seqs, classes, detector)
            cache: dict = {}
            for k, (priors, mode, cfg, kind) in enumerate([] if args.fps_only else runs):
                key = (kind, cfg)
                if priors != "none" and key not in cache:
                    cache[key] = ({s: uninformative_object_lists(labels[s], cfg, key=s) for s in seqs}
                                  if kind == "noise" else polg(cfg))
                streams = None if priors == "none" else cache[key]
                out = Path(tmp) / f"{detector}_{k}"
                out.mkdir()
                fps = run_one(root, seqs, classes, tables, streams, _factory(priors, mode, detector), out)
                for c, m in evaluate(root, out, seqs, classes).items():
                    rec = {"class": c, "detector": detector, "priors": priors,
                           "mode": None if priors == "none" else mode,
                           "noise": None if priors == "none" else cfg.noise,
                           "drop": None if priors == "none" else cfg.drop,
                           "delay": None if priors == "none" else cfg.delay,
                           **m, "fps": round(fps[c], 1)}
                    records.append(rec)
                    print(" | ".join(str(rec[x]) for x in ("class", "detector", "priors", "mode", "noise", "drop",
                                                             "delay", *METRICS, "fps")), flush=True)
            if args.fps_repeats > 0:
                if (None, default) not in cache:
                    cache[(None, default)] = polg(default)
                for c in classes:
                    rec = fps_check(tables, seqs, c, cache[(None, default)], detector, args.fps_repeats)
                    records.append(rec)
                    print(rec, flush=True)
    if args.json:
        write_json(args.json, records)
    return 0


if __name__ == "__main__":
    sys.exit(main())
