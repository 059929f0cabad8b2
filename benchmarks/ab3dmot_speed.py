"""Tracker-only fps of AB3DMOT itself (the ``pure-ab-3d-mot`` package) on the KITTI PointRCNN files.

Runs in a venv that has ``pure-ab-3d-mot==2.2.0`` (not a trackkit dependency; like the 2D peers it is
kept out of trackkit's install), with AB3DMOT's published KITTI settings per class, on exactly the
files and frame counts ``benchmarks/kitti3d.py`` uses, timing only ``Ab3DMot.track``:

    python -m venv /tmp/ab3d && /tmp/ab3d/bin/pip install pure-ab-3d-mot==2.2.0
    /tmp/ab3d/bin/python benchmarks/ab3dmot_speed.py --data ../shared/data/kitti/train \
        --seqs 0000,0002,0003,0004,0005,0007,0009,0011,0017,0020 --json out.json
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def peer():
    """The peer's tracker class and its KITTI configuration; a clear message when it is not installed."""
    try:
        from pure_ab_3d_mot.dist_metrics import MetricKind
        from pure_ab_3d_mot.matching import MatchingAlgorithm
        from pure_ab_3d_mot.tracker import Ab3DMot
    except ImportError as exc:
        raise SystemExit(f"benchmarks/ab3dmot_speed.py needs pure-ab-3d-mot==2.2.0 ({exc}); "
                         "see the module docstring for the venv it runs in") from None
    # AB3DMOT's KITTI configuration: matcher, metric, threshold on the affinity, min_hits, max_age
    config = {"Car": (MatchingAlgorithm.HUNGARIAN, MetricKind.GIOU_3D, -0.2, 3, 2),
              "Pedestrian": (MatchingAlgorithm.GREEDY, MetricKind.GIOU_3D, -0.4, 1, 4),
              "Cyclist": (MatchingAlgorithm.HUNGARIAN, MetricKind.DIST_3D, -2, 3, 4)}  # affinity = -distance
    return Ab3DMot, config


def frames_of(root: Path, cls: str, seq: str) -> list[dict]:
    a = np.loadtxt(root / f"pointrcnn_{cls}" / f"{seq}.txt", delimiter=",", ndmin=2).reshape(-1, 15)
    lab = [int(line.split()[0]) for line in (root / "label" / f"{seq}.txt").read_text().splitlines() if line.strip()]
    n = max(int(a[:, 0].max()) + 1 if len(a) else 0, max(lab) + 1 if lab else 0)
    out = []
    for f in range(n):
        r = a[a[:, 0] == f]
        # dets: h, w, l, x, y, z, rot_y; info: alpha, type, 2D box, score (AB3DMOT's layout)
        out.append({"dets": r[:, 7:14], "info": np.column_stack([r[:, 14:15], r[:, 1:6], r[:, 6:7]])})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--seqs", required=True)
    ap.add_argument("--classes", default="Car,Pedestrian,Cyclist")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    root = Path(args.data)
    Ab3DMot, config = peer()
    records = []
    for cls in args.classes.split(","):
        alg, metric, thr, min_hits, max_age = config[cls]
        seconds, n = 0.0, 0
        for seq in args.seqs.split(","):
            frames = frames_of(root, cls, seq)
            tr = Ab3DMot()
            tr.algorithm, tr.metric, tr.threshold, tr.min_hits, tr.max_age = alg, metric, thr, min_hits, max_age
            t0 = time.perf_counter()
            for d in frames:
                tr.track(d)
            seconds += time.perf_counter() - t0
            n += len(frames)
        records.append({"tracker": "pure-ab-3d-mot 2.2.0", "class": cls, "frames": n, "fps": round(n / seconds, 1)})
        print(records[-1], flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
