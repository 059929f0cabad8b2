"""3D tracking throughput on the nuScenes-style CenterPoint scenes, and how it scales with boxes/frame.

    python benchmarks/throughput_3d.py --data ../shared/data/nuscenes_centerpoint/val \
        --scenes 5 --scales 1,1000,10000 --json out.json

Each scene (40 key frames, ~160 detections a frame, all classes) is tracked as is, then with
every frame replicated side by side until it holds about 1,000 / 10,000 boxes (copies shifted
by 250 m along x so they do not interact: the same problem repeated, which isolates how the
cost grows with size). Trackers are class-aware (pairs of different classes are never scored);
``lmot3d`` uses LMOT's 0.3 cascade split on these [0, 1] scores. Time is tracker-only (inside
``update``), reported as microseconds per frame and per box.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _report import report_records

from trackkit.core import Detections
from trackkit.io.nuscenes import centerpoint_scenes, iter_centerpoint
from trackkit.paths import data_root
from trackkit.trackers.ab3d import AB3D, AB3DConfig
from trackkit.trackers.lmot3d import LMOT3D, LMOT3DConfig

TRACKERS = {
    "ab3d": lambda: AB3D(AB3DConfig(min_hits=1)),
    "lmot3d": lambda: LMOT3D(LMOT3DConfig(high_score=0.3)),
}


def replicate(d: Detections, copies: int, shift: float = 250.0) -> Detections:
    if copies <= 1 or len(d) == 0:
        return d
    b3 = np.concatenate([d.boxes3d + [k * shift, 0, 0, 0, 0, 0, 0] for k in range(copies)])
    n = len(d)
    return Detections(np.zeros((n * copies, 4)), np.tile(d.scores, copies), np.tile(d.classes, copies),
                      boxes3d=b3, index=np.arange(n * copies), has_2d=False, validate=False)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="folder of scene-*.txt (default <data>/nuscenes_centerpoint/val)")
    ap.add_argument("--scenes", type=int, default=5, help="number of scenes (sorted by name)")
    ap.add_argument("--scales", default="1,1000,10000", help="1 = as is; N = replicate to ~N boxes/frame")
    ap.add_argument("--trackers", default="ab3d,lmot3d")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    root = Path(args.data) if args.data else data_root() / "nuscenes_centerpoint" / "val"
    scenes = [list(iter_centerpoint(p)) for p in centerpoint_scenes(root)[: args.scenes]]
    mean_boxes = float(np.mean([len(d) for s in scenes for _, d in s]))
    records = []
    for name in [t for t in args.trackers.split(",") if t]:
        for scale in [int(s) for s in args.scales.split(",") if s]:
            copies = 1 if scale <= 1 else max(1, round(scale / mean_boxes))
            frames = seconds = boxes = 0.0
            tracks = 0
            for scene in scenes:
                data = [replicate(d, copies) for _, d in scene]
                tr = TRACKERS[name]()
                t0 = time.perf_counter()
                for d in data:
                    tracks += len(tr.update(d))
                seconds += time.perf_counter() - t0
                frames += len(data)
                boxes += sum(len(d) for d in data)
            records.append({"tracker": name, "boxes_per_frame": round(boxes / frames, 1), "copies": copies,
                            "us_per_frame": round(seconds / frames * 1e6, 1),
                            "us_per_box": round(seconds / boxes * 1e6, 2),
                            "tracks_per_frame": round(tracks / frames, 1), "frames": int(frames)})
            print(records[-1], flush=True)
    cols = ("tracker", "boxes_per_frame", "us_per_frame", "us_per_box", "tracks_per_frame", "frames")
    report_records(records, cols, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
