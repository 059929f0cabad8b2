"""KITTI 3D MOT with external object lists as priors (PC-Track, seed 000 §III, §IV-B; issue 12).

    python benchmarks/kitti_priors.py --data ../shared/data/kitti/train --seqs 0000,0002 \
        --classes Car,Pedestrian,Cyclist --json out.json [--detectors pointrcnn,weak] [--sweeps noise,drop,delay] \
        [--head default|loso] [--switches preset|loso] [--fps-only --fps-repeats 3] [--fixed-means]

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
evaluated sequences: PointRCNN ``det_sigma 0.1 m + 0.5% of range`` in every direction (the KITTI preset),
weak: ``depth_std0 + depth_std_rel * range`` along the viewing ray and ``lateral_std`` across it
(``det_sigma_lateral``) of its :class:`WeakDetectorConfig`. The
association head is the hand-set default (:func:`trackkit.association.prior.default_head`) or, with
``--head loso``, a logistic head per mode fitted leave-one-sequence-out: each evaluated sequence
is tracked with a head fitted (:func:`~trackkit.trackers.pctrack.training_pairs` +
:func:`~trackkit.association.prior.fit_head`) on the other sequences' pairs (same detector, POLG
default lists); the sweeps and the uninformative lists use those same heads. ``--switches loso``
chooses the prior-only-candidates switch per class the same way (``switch_candidates`` records
list the per-fold choice and the two sAMOTAs on the other sequences). Nothing is chosen on all
sequences at once or per sequence. Lists are generated with ``key = SEQ`` (reproducible).

``--fixed-means`` adds ``sAMOTA_fixed_means`` (and ``FIXED_MEANS_METRICS``: the best-threshold
``MOTA`` / ``IDS`` / ``FP`` / ``FN`` of the same evaluation) to each record: the evaluator with each
track's mean score computed once instead of AB3DMOT's per-pass recomputation, whose ulp drift can
drop a long track at its own threshold; a diagnostic, sAMOTA stays the reported metric. The drift
also moves the best-MOTA threshold, hence MOTA and its counts: PointRCNN Cyclist (POLG default)
reported MOTA 40.12 / FN 279 against LMOT3D's 45.40 / 216 because one 96-frame track of 0002 (mean
score 2.8140232708333333, a recall point's threshold) drifted below its own mean; with the means
fixed, 46.18 / 216 (issue 12 Cyclist diagnosis, ``benchmarks/RESULTS.md``).

``fps`` is tracker-only (frames / seconds inside ``set_priors`` and ``update``, including the prior
look-up and fusion). The machine may be shared, so a separate ``fps_check`` record per class and
detector times ``lmot3d`` and ``pctrack`` (POLG default) alternately per sequence, ``--fps-repeats``
times, in CPU time, and keeps the best of each (``ratio`` = pctrack fps / lmot3d fps). ``pctrack`` is
given the sequence's frames (``set_priors(stream, frames=...)``, as ``trackkit track`` does: every
frame fused with the lists in one pass, :mod:`trackkit.priors.sequence`); ``fps_pctrack_online`` /
``ratio_online`` time the frame-by-frame fusion of a live feed (no ``frames``). Outputs are identical.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from trackkit._atomic import write_json
from trackkit.association.prior import FEATURES, fit_head
from trackkit.core import Tracks
from trackkit.datasets.weak_detector import WeakDetectorConfig, weaken_detections
from trackkit.eval.kitti import KittiConfig, evaluate_kitti
from trackkit.io.kitti import (
    KITTI_CLASSES,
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
from trackkit.trackers.pctrack import PCTrack, PCTrackConfig, detection_gt_ids, training_pairs
from trackkit.trackers.run3d import _concat, track_kitti_file

METRICS = ("sAMOTA", "AMOTA", "MOTA", "IDS", "FP", "FN")
FIXED_MEANS_METRICS = ("MOTA", "IDS", "FP", "FN")  # with --fixed-means, also reported as KEY_fixed_means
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


def _config(c: str, mode: str, detector: str) -> PCTrackConfig:
    weak = WeakDetectorConfig()
    cfg = PCTrackConfig.kitti(c)
    cfg.prior_mode = mode
    if detector == "weak":  # its noise model: depth error along the viewing ray, a small one across it
        cfg.fusion = dataclasses.replace(cfg.fusion, det_sigma=weak.depth_std0, det_sigma_rel=weak.depth_std_rel,
                                         det_sigma_lateral=weak.lateral_std)
    return cfg


def _factory(priors: str, mode: str, detector: str, heads: dict | None = None, switches: dict | None = None,
             candidates: bool | None = None):
    """``make(class, seq)``; ``heads[(class, seq)]``: path of the head fitted without ``seq`` (LOSO);
    ``switches[(class, seq)]``: the candidates switch chosen without ``seq``; ``candidates``: force it."""

    def make(c: str, seq: str | None = None):
        if priors == "none":
            return LMOT3D(LMOT3DConfig.kitti(c))
        cfg = _config(c, mode, detector)
        if heads is not None:
            cfg.head_path = str(heads[(c, seq)])
        cand = switches[(c, seq)] if switches is not None else candidates
        if cand is not None:
            cfg.fusion = dataclasses.replace(cfg.fusion, candidates=bool(cand))
        return PCTrack(cfg)

    return make


def loso_switches(root: Path, seqs, classes, tables, streams, detector: str, out_dir: Path, log=None) -> dict:
    """Leave-one-sequence-out choice of the prior-only-candidates switch: per class and evaluated
    sequence ``s``, candidates on or off, whichever gives the higher combined sAMOTA on the other
    sequences (POLG default lists, unified mode, hand-set head). Returns ``{(class, seq): bool}``."""
    scores = {}
    for on in (True, False):
        out = out_dir / f"switch_{detector}_{int(on)}"
        out.mkdir()
        run_one(root, seqs, classes, tables, streams, _factory("polg", "unified", detector, candidates=on), out)
        for s in seqs:
            others = [o for o in seqs if o != s]
            for c, m in evaluate(root, out, others, classes).items():
                scores[(c, s, on)] = m["sAMOTA"]
    choice = {}
    for c in classes:
        for s in seqs:
            choice[(c, s)] = scores[(c, s, True)] > scores[(c, s, False)]
        if log is not None:
            log({"class": c, "detector": detector, "mode": "switch_candidates",
                 "per_fold": {s: choice[(c, s)] for s in seqs},
                 "sAMOTA_others": {s: [round(scores[(c, s, True)], 2), round(scores[(c, s, False)], 2)] for s in seqs}})
    return choice


def loso_heads(root: Path, seqs, classes, tables, labels, streams, mode: str, detector: str, out_dir: Path,
               log=None) -> dict:
    """Leave-one-sequence-out association heads: per class and evaluated sequence ``s``, the logistic head
    of ``mode`` fitted on the training pairs of every other sequence (:func:`training_pairs`, collected
    once per sequence with the hand-set head and the same detector and POLG default lists). Returns
    ``{(class, seq): path}``; ``log`` receives one summary record per fold."""
    heads = {}
    for c in classes:
        pairs = {}
        for s in seqs:
            cfg = _config(c, mode, detector)
            frames = iter_list(tables[(s, c)])
            gt = detection_gt_ids(frames, labels[s], KITTI_CLASSES[c], frame=cfg.frame)
            pairs[s] = training_pairs(cfg, frames, gt, streams[s])
        for s in seqs:
            others = [o for o in seqs if o != s]
            x = np.concatenate([pairs[o][0] for o in others])
            y = np.concatenate([pairs[o][1] for o in others])
            head = fit_head(x, y, mode, info={"class": c, "detector": detector, "seqs": others})
            path = out_dir / f"head_{detector}_{mode}_{c}_{s}.npz"
            head.save(path)
            heads[(c, s)] = path
            if log is not None:
                log({"class": c, "detector": detector, "mode": f"head_{mode}", "held_out": s, "pairs": len(y),
                     "positives": int(y.sum()), "coef": {k: round(float(v), 3) for k, v in
                                                          zip(FEATURES, head.coef) if v != 0},
                     "intercept": round(head.intercept, 3)})
    return heads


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
            res = track_kitti_file(make(c, seq), table, n, timer=timer, priors=None if streams is None else streams[seq])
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


def evaluate(root: Path, pred: Path, seqs, classes, fixed_means: bool = False) -> dict:
    """The METRICS per class; ``fixed_means`` adds ``sAMOTA_fixed_means`` and the FIXED_MEANS_METRICS
    (``MOTA_fixed_means``, ...; best threshold of the same evaluation): the evaluator with each
    track's mean score computed once (``KittiConfig(track_means="exact")``) instead of AB3DMOT's
    per-pass recomputation, whose ulp drift can drop a long track at its own threshold (quirk 7 of
    :mod:`trackkit.eval.kitti`). A diagnostic, reported beside sAMOTA, never instead of it."""
    def run(means: str):
        return evaluate_kitti(root / "label", pred, classes=",".join(classes), seqs=seqs,
                              config=KittiConfig(similarity="iou3d", threshold=0.25, track_means=means),
                              per_sequence=False)

    res = run("ab3dmot")
    out = {c: {k: res["combined"][c].get(_KEYS.get(k, k)) for k in METRICS} for c in classes}
    if fixed_means:
        fixed = run("exact")
        for c in classes:
            out[c]["sAMOTA_fixed_means"] = fixed["combined"][c]["sAMOTA"]
            for k in FIXED_MEANS_METRICS:
                out[c][f"{k}_fixed_means"] = fixed["combined"][c].get(_KEYS.get(k, k))
    return out


def fps_check(tables, seqs, c, streams, detector, repeats: int, heads=None) -> dict:
    """``lmot3d`` and ``pctrack`` (POLG default) timed alternately per sequence in CPU time
    (``time.process_time``: a shared machine's other processes do not count), the best of
    ``repeats`` per sequence and tracker, summed over the sequences."""
    data = [(iter_list(tables[(s, c)]), streams[s], s) for s in seqs]
    best: dict = {}
    kinds = ("none", "polg", "online")
    for _ in range(repeats):
        for frames, stream, seq in data:
            for kind in kinds:
                tr = _factory("polg" if kind == "online" else kind, "unified", detector, heads)(c, seq)
                t0 = time.process_time()
                if kind != "none":
                    tr.set_priors(stream, frames=frames if kind == "polg" else None)
                for d in frames:
                    tr.update(d)
                dt = time.process_time() - t0
                best[(seq, kind)] = min(best.get((seq, kind), np.inf), dt)
    n = sum(len(frames) for frames, _, _ in data)
    t = {kind: sum(v for (_, k), v in best.items() if k == kind) for kind in kinds}
    return {"class": c, "detector": detector, "priors": "polg", "mode": "fps_check",
            "fps_lmot3d": round(n / t["none"], 1), "fps_pctrack": round(n / t["polg"], 1),
            "ratio": round(t["none"] / t["polg"], 3), "fps_pctrack_online": round(n / t["online"], 1),
            "ratio_online": round(t["none"] / t["online"], 3)}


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
    ap.add_argument("--head", choices=("default", "loso"), default="default",
                    help="association head: the hand-set default, or fitted leave-one-sequence-out per mode "
                         "(each evaluated sequence's head fitted on the other sequences)")
    ap.add_argument("--switches", choices=("preset", "loso"), default="preset",
                    help="prior-only candidates per class: the PCTrackConfig.kitti preset, or chosen "
                         "leave-one-sequence-out per evaluated sequence")
    ap.add_argument("--fixed-means", action="store_true",
                    help="also report sAMOTA_fixed_means (and MOTA/IDS/FP/FN_fixed_means): the evaluator without "
                         "AB3DMOT's drifting track means "
                         "(a diagnostic of the recall sweep's sensitivity; sAMOTA stays the reported metric)")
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
            cache: dict = {(None, default): polg(default)}
            heads: dict = {}
            switches = None
            if args.switches == "loso" and not args.fps_only:
                switches = loso_switches(root, seqs, classes, tables, cache[(None, default)], detector, Path(tmp),
                                         records.append)
                print({k: sum(v for (c, _), v in switches.items() if c == k) for k in classes}, "folds with candidates",
                      flush=True)
            if args.head == "loso":
                for mode in modes if not args.fps_only else ["unified"]:
                    heads[mode] = loso_heads(root, seqs, classes, tables, labels, cache[(None, default)], mode,
                                             detector, Path(tmp), records.append)
            for k, (priors, mode, cfg, kind) in enumerate([] if args.fps_only else runs):
                key = (kind, cfg)
                if priors != "none" and key not in cache:
                    cache[key] = ({s: uninformative_object_lists(labels[s], cfg, key=s) for s in seqs}
                                  if kind == "noise" else polg(cfg))
                streams = None if priors == "none" else cache[key]
                out = Path(tmp) / f"{detector}_{k}"
                out.mkdir()
                fps = run_one(root, seqs, classes, tables, streams,
                              _factory(priors, mode, detector, heads.get(mode), switches), out)
                for c, m in evaluate(root, out, seqs, classes, args.fixed_means).items():
                    rec = {"class": c, "detector": detector, "priors": priors,
                           "mode": None if priors == "none" else mode,
                           "noise": None if priors == "none" else cfg.noise,
                           "drop": None if priors == "none" else cfg.drop,
                           "delay": None if priors == "none" else cfg.delay,
                           **m, "fps": round(fps[c], 1)}
                    records.append(rec)
                    print(" | ".join(str(rec[x]) for x in ("class", "detector", "priors", "mode", "noise", "drop",
                                                             "delay", *METRICS, "fps") + (
                        ("sAMOTA_fixed_means", "MOTA_fixed_means", "FN_fixed_means") if args.fixed_means else ())),
                          flush=True)
            if args.fps_repeats > 0:
                for c in classes:
                    rec = fps_check(tables, seqs, c, cache[(None, default)], detector, args.fps_repeats,
                                    heads.get("unified"))
                    records.append(rec)
                    print(rec, flush=True)
    if args.json:
        write_json(args.json, records)
    return 0


if __name__ == "__main__":
    sys.exit(main())
