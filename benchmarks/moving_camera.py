"""Moving-camera benchmark (issue 5): LMOT vs AMF vs AMF + camera-motion compensation.

For every scenario of :mod:`trackkit.datasets.synthetic` and every seed, a scene is generated and
written in MOTChallenge layout (``gt/gt.txt``, ``det/det.txt``); every tracker reads the same
``det.txt`` (AMF variants also get the rendered frames: colour-histogram appearance, frame-based
CMC); results are written as MOT files and scored with ``trackkit.eval`` (CLEAR / Identity).
Also times the local relation filter alone (``relation_association``: vectors, ``M_L``, fusion
with ``M_F``, JV) at 100 and 1,000 objects per frame.

    python benchmarks/moving_camera.py --seeds 1,2,3 --json moving_camera.json

Records: ``{tracker, scenario, seed, MOTA, IDF1, IDs, HOTA, FP, FN, frames, abnormal_frames,
fps}``; timing records ``{tracker: "relation_filter", objects, ms_per_frame, ms_similarity}``
(``ms_similarity``: without the JV matching). ``fps`` times ``tracker.update`` only (histogram
embeddings and CMC included, frame rendering and file I/O excluded).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from trackkit.association.adaptive import MotionMode
from trackkit.association.appearance import cosine_similarity
from trackkit.association.relation import (
    RelationConfig,
    fuse_similarity,
    relation_association,
    relation_similarity,
)
from trackkit.datasets.synthetic import SCENARIOS, moving_camera_scene, scenario
from trackkit.eval.mot import evaluate_mot
from trackkit.io.mot import iter_mot_detections, write_mot_results
from trackkit.trackers import make_tracker
from trackkit.trackers.amf import AMF, AMFConfig

# name -> (registered tracker, overrides or config factory, needs frames)
TRACKERS = {
    "lmot": ("lmot", {}, False),
    "amf": ("amf", {}, True),
    "amf+cmc": ("amf", {"cmc": "ecc"}, True),
    "amf-seed": ("amf", {"consistency": False, "refine_motion": False}, True),  # the paper's decision path
    "amf-paper": ("amf", AMFConfig.paper, True),  # AMFConfig.paper(): the seed as written (issue 15)
    "amf-eager": ("amf", {"lazy_appearance": False}, True),  # histograms every frame (before issue 15)
    "amf-noapp": ("amf", {"appearance": "none"}, False),    # relation filter without appearance
    "amf+cmc-dets": ("amf", {"cmc": "detections"}, False),  # CMC from detections only, no frames
}
DEFAULT_TRACKERS = "lmot,amf,amf+cmc,amf-seed,amf-paper"


def _parse_settings(items: list[str]) -> dict:
    """``key=value`` scene overrides; ``camera__key`` for camera fields; tuples as ``a:b``."""
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        parts = [float(v) for v in value.split(":")]
        out[key] = tuple(parts) if len(parts) > 1 else (int(parts[0]) if parts[0].is_integer()
                                                         and key in ("n_frames", "n_objects", "width",
                                                                     "height") else parts[0])
    return out


def _build(name: str):
    """A tracker of ``TRACKERS``: overrides are keyword settings or a config factory."""
    reg, over, _ = TRACKERS[name]
    return AMF(over()) if callable(over) else make_tracker(reg, **over)


def run_scene(name: str, seed: int, trackers: list[str], workdir: Path, frames: int | None,
              settings: dict | None = None) -> list[dict]:
    over = dict(settings or {})
    if frames is not None:
        over["n_frames"] = frames
    cfg = scenario(name, **over)
    scene = moving_camera_scene(cfg, seed)
    seq = scene.write(workdir, f"{name}-{seed}")
    built = {t: _build(t) for t in trackers}
    results: dict[str, list] = {t: [] for t in trackers}
    abnormal = dict.fromkeys(trackers, 0)
    elapsed = dict.fromkeys(trackers, 0.0)
    need_frames = any(TRACKERS[t][2] for t in trackers)
    for frame, dets in iter_mot_detections(seq / "det" / "det.txt", last=scene.n_frames):
        image = scene.render(frame) if need_frames else None
        for t, tracker in built.items():
            t0 = time.perf_counter()
            out = tracker.update(dets, image if TRACKERS[t][2] else None)
            elapsed[t] += time.perf_counter() - t0
            results[t].append((frame, out))
            if getattr(tracker, "last_mode", MotionMode.NORMAL) == MotionMode.ABNORMAL:
                abnormal[t] += 1
    records = []
    for t in trackers:
        pred = seq / f"{t}.txt"
        write_mot_results(pred, results[t])
        m = evaluate_mot(seq / "gt" / "gt.txt", pred, num_frames=scene.n_frames)
        records.append({"tracker": t, "scenario": name, "seed": seed, "MOTA": round(m["MOTA"], 2),
                        "IDF1": round(m["IDF1"], 2), "IDs": m["IDs"], "HOTA": round(m["HOTA"], 2),
                        "FP": m["FP"], "FN": m["FN"], "frames": scene.n_frames,
                        "abnormal_frames": abnormal[t],
                        "fps": round(scene.n_frames / max(elapsed[t], 1e-9), 1)})
    return records


def time_relation(n_objects: int, repeats: int, seed: int = 0) -> dict:
    """Per-frame time of the relation filter with ``n_objects`` detections and tracks."""
    rng = np.random.default_rng(seed)
    side = 30.0 * np.sqrt(n_objects) * 4  # constant density: ~16 boxes of 30 px per 120 x 120 px
    c = rng.uniform(0, side, (n_objects, 2))
    wh = rng.uniform(20, 40, (n_objects, 2))
    trk = np.concatenate([c - wh / 2, c + wh / 2], 1)
    det = trk + rng.normal(0, 2, trk.shape) + np.array([40.0, -25.0, 40.0, -25.0])  # camera jump
    det = np.concatenate([np.minimum(det[:, :2], det[:, 2:]), np.maximum(det[:, :2], det[:, 2:])], 1)
    emb_t = rng.random((n_objects, 16))
    emb_d = emb_t + rng.normal(0, 0.05, emb_t.shape)
    cfg = RelationConfig()
    relation_association(det, trk, emb_d, emb_t, config=cfg)  # warm-up
    t0 = time.perf_counter()
    for _ in range(repeats):
        pairs, *_ = relation_association(det, trk, emb_d, emb_t, config=cfg)
    ms = (time.perf_counter() - t0) / repeats * 1e3
    t0 = time.perf_counter()
    for _ in range(repeats):  # the filter without the JV matching: vectors, M_L, M_F, fusion
        fuse_similarity(relation_similarity(det, trk, cfg), cosine_similarity(emb_d, emb_t), cfg.relation_weight)
    ms_sim = (time.perf_counter() - t0) / repeats * 1e3
    return {"tracker": "relation_filter", "objects": n_objects, "ms_per_frame": round(ms, 2),
            "ms_similarity": round(ms_sim, 2),
            "matched_correctly": round(float((pairs[:, 0] == pairs[:, 1]).mean()) if len(pairs) else 0.0, 3)}


def _mean(rows: list[dict], key: str) -> float:
    return float(np.mean([r[key] for r in rows]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="1,2,3", help="comma-separated scene seeds")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS), help=f"from {', '.join(SCENARIOS)}")
    ap.add_argument("--trackers", default=DEFAULT_TRACKERS, help=f"from {', '.join(TRACKERS)}")
    ap.add_argument("--frames", type=int, default=None, help="override the scenes' frame count")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="scene setting override, e.g. miss_rate=0.1, n_objects=80, size_range=8:16, "
                         "camera__scale_factor=1.5:2.0 (repeatable)")
    ap.add_argument("--timing", default="100,1000", help="object counts for the relation-filter timing ('' = skip)")
    ap.add_argument("--keep", type=Path, default=None, help="keep the generated sequences and results here")
    ap.add_argument("--json", type=Path, default=None, help="write the records here")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",") if s]
    names = [s for s in args.scenarios.split(",") if s]
    trackers = [t for t in args.trackers.split(",") if t]
    for t in trackers:
        if t not in TRACKERS:
            ap.error(f"unknown tracker {t!r}")
    for n in names:
        if n not in SCENARIOS:
            ap.error(f"unknown scenario {n!r}")
    records: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep or Path(tmp)
        for name in names:
            for seed in seeds:
                records += run_scene(name, seed, trackers, work, args.frames, _parse_settings(args.set))
                print(f"  done {name} seed {seed}", file=sys.stderr)
    print(f"seeds {seeds}; settings {args.set or 'default'}; mean over seeds (IDs summed)")
    print(f"{'scenario':16s} {'tracker':14s} {'MOTA':>6s} {'IDF1':>6s} {'IDs':>5s} {'HOTA':>6s} {'abn.fr':>6s} {'fps':>7s}")
    for name in names:
        for t in trackers:
            rows = [r for r in records if r["scenario"] == name and r["tracker"] == t]
            print(f"{name:16s} {t:14s} {_mean(rows, 'MOTA'):6.1f} {_mean(rows, 'IDF1'):6.1f} "
                  f"{sum(r['IDs'] for r in rows):5d} {_mean(rows, 'HOTA'):6.1f} "
                  f"{_mean(rows, 'abnormal_frames'):6.1f} {_mean(rows, 'fps'):7.1f}")
    for n in [int(x) for x in args.timing.split(",") if x]:
        rec = time_relation(n, repeats=20 if n <= 200 else 3)
        records.append(rec)
        print(f"relation filter, {n} objects: {rec['ms_per_frame']:.2f} ms/frame "
              f"({rec['ms_similarity']:.2f} ms without the JV matching)")
    if args.json is not None:
        from trackkit._atomic import write_json

        write_json(args.json, records)
    return 0


if __name__ == "__main__":
    sys.exit(main())
