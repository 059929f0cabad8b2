"""Speed of the 3D box kernels on the calls the KITTI trackers make (µs per call).

    python benchmarks/geometry3d_speed.py --data ../shared/data/kitti/train --seqs 0000,0002 \
        [--scales 160,1000,10000] [--baseline old_boxes3d.py] [--passes 5] --json out.json

Runs ``lmot3d`` and ``ab3d`` with their KITTI presets over the sequences (Car and Pedestrian use
3D GIoU; Cyclist's preset uses centre distance, so Cyclist is run with ``metric=giou3d``,
threshold -0.2) and records every ``giou3d_candidates`` call (tracks x detections of one frame);
``iou3d_pairs`` is timed on the same Car inputs. Each recorded call is then replayed ``--passes``
times and the best pass is reported. ``--scales`` adds workloads where each Car call is
replicated side by side (copies 250 m apart, as ``benchmarks/throughput_3d.py`` does) until the
larger side holds about N boxes (an evenly spaced subset of the calls, ~200k boxes a pass). ``--baseline FILE`` times a copy of an older
``trackkit/geometry/boxes3d.py`` too, interleaved with the current one, and checks that both give
identical outputs on every recorded call.
"""
from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np
from _report import report_records

import trackkit.geometry.boxes3d as current
from trackkit.io.kitti import kitti_sequences
from trackkit.paths import data_root
from trackkit.trackers.run3d import make_tracker_3d, track_kitti_root

RUNS = (("lmot3d", "Car", {}), ("ab3d", "Car", {}), ("lmot3d", "Pedestrian", {}), ("ab3d", "Pedestrian", {}),
        ("lmot3d", "Cyclist", {"metric": "giou3d", "threshold_high": -0.2, "threshold_low": -0.2}),
        ("ab3d", "Cyclist", {"metric": "giou3d", "threshold": -0.2}))


def record_calls(root: Path, seqs: list[str]) -> dict[str, list[tuple]]:
    """``{class: [(a, b, threshold, frame)]}`` of the ``giou3d_candidates`` calls of the trackers."""
    calls: dict[str, list[tuple]] = {}
    cls_now = [""]
    real = current.giou3d_candidates

    def spy(a, b, threshold, frame="camera", groups=None):
        calls.setdefault(cls_now[0], []).append((np.array(a, dtype=np.float64), np.array(b, dtype=np.float64),
                                                 float(threshold), frame))
        return real(a, b, threshold, frame, groups)

    for tracker, _, _ in RUNS:  # import the tracker modules, so that their references can be patched
        make_tracker_3d(tracker)
    patched = [m for name, m in list(sys.modules.items())
               if name.startswith("trackkit.trackers") and getattr(m, "giou3d_candidates", None) is real]
    for m in patched:
        m.giou3d_candidates = spy
    try:
        for tracker, cls, overrides in RUNS:
            cls_now[0] = cls
            track_kitti_root(lambda c, t=tracker, o=overrides: make_tracker_3d(t, c, **o), root, seqs=seqs,
                             classes=[cls])
    finally:
        for m in patched:
            m.giou3d_candidates = real
    if not calls:
        raise SystemExit("no giou3d_candidates calls were recorded (did the trackers change their imports?)")
    return calls


def replicate(calls: list[tuple], boxes: int, shift: float = 250.0) -> list[tuple]:
    """Each call with both box sets copied side by side until the larger side holds ~``boxes``."""
    out = []
    for a, b, t, fr in calls:
        copies = max(1, round(boxes / max(len(a), len(b), 1)))
        off = np.zeros((copies, 1, 7))
        off[:, 0, 0] = shift * np.arange(copies)
        out.append((np.concatenate(a[None] + off), np.concatenate(b[None] + off), t, fr))
    return out


def _load(path: str):
    spec = importlib.util.spec_from_file_location("boxes3d_baseline", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def _run(mod, function: str, calls: list[tuple]) -> float:
    f = getattr(mod, function)
    t0 = time.perf_counter()
    if function == "giou3d_candidates":
        for a, b, t, fr in calls:
            f(a, b, t, fr)
    else:
        for a, b, _, fr in calls:
            f(a, b, fr)
    return (time.perf_counter() - t0) / len(calls) * 1e6


def _same(mod_a, mod_b, function: str, calls: list[tuple]) -> bool:
    for a, b, t, fr in calls:
        args = (a, b, t, fr) if function == "giou3d_candidates" else (a, b, fr)
        ra, rb = getattr(mod_a, function)(*args), getattr(mod_b, function)(*args)
        if not all(np.array_equal(x, y) for x, y in zip(ra, rb)):
            return False
    return True


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="KITTI-style root (default: <data>/kitti/train)")
    ap.add_argument("--seqs", default=None, help="comma-separated sequence names (default: all in ROOT)")
    ap.add_argument("--scales", default="", help="also time Car calls replicated to ~N boxes a side, e.g. 160,1000")
    ap.add_argument("--passes", type=int, default=5, help="timed passes over the calls (best is reported)")
    ap.add_argument("--baseline", default=None, help="an older boxes3d.py to time against (and check outputs)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    root = Path(args.data) if args.data else data_root() / "kitti" / "train"
    seqs = args.seqs.split(",") if args.seqs else kitti_sequences(root)
    calls = record_calls(root, seqs)
    workloads = [("giou3d_candidates", f"KITTI {c}", v) for c, v in calls.items()]
    workloads.append(("iou3d_pairs", "KITTI Car", calls.get("Car", [])))
    for s in [int(x) for x in args.scales.split(",") if x]:
        car = calls.get("Car", [])
        step = -(-len(car) // max(20, 200_000 // s))  # about 200k boxes a pass
        rep = replicate(car[::step], s)
        workloads += [("giou3d_candidates", f"KITTI Car x~{s} boxes", rep), ("iou3d_pairs", f"KITTI Car x~{s} boxes", rep)]
    base = _load(args.baseline) if args.baseline else None
    records = []
    for function, workload, wl in workloads:
        if not wl:
            continue
        best, best_old = np.inf, np.inf
        for _ in range(args.passes):
            best = min(best, _run(current, function, wl))
            if base is not None:
                best_old = min(best_old, _run(base, function, wl))
        rec = {"function": function, "workload": workload, "calls": len(wl),
               "boxes_per_call": round(float(np.mean([len(a) + len(b) for a, b, _, _ in wl])), 1),
               "us_per_call": round(best, 1)}
        if base is not None:
            rec.update(us_per_call_old=round(best_old, 1), speedup=round(best_old / best, 2),
                       identical=_same(base, current, function, wl))
        records.append(rec)
        print(rec, flush=True)
    cols = ["function", "workload", "calls", "boxes_per_call", "us_per_call"]
    if base is not None:
        cols += ["us_per_call_old", "speedup", "identical"]
    report_records(records, cols, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
