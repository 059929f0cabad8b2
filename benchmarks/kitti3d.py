"""KITTI 3D MOT benchmark: track PointRCNN detections per class, evaluate with trackkit.eval.kitti.

    python benchmarks/kitti3d.py --data ../shared/data/kitti/train --seqs 0000,0002 \
        --classes Car,Pedestrian,Cyclist --trackers ab3d,lmot3d --json out.json \
        [--reference ../shared/data/kitti/reference/ab3dmot_train]

ROOT has ``label/NNNN.txt`` (KITTI label_02) and ``pointrcnn_<Class>/NNNN.txt``. Every tracker
runs with its per-class KITTI preset (``--set Class.key=value`` or ``--set key=value`` to
override). Evaluation: 3D IoU 0.25 and 0.5 and 2D IoU 0.5 (AB3DMOT's sAMOTA recall sweep plus
the devkit's CLEAR counts). ``fps`` is tracker-only: frames / seconds inside ``tracker.update``
(file parsing, writing and evaluation excluded), per class over all sequences, tracking one
sequence after the other (online). ``fps_batch`` is the same for the offline mode that tracks
all sequences side by side with one tracker (``trackkit.trackers.run3d.track_batched``); its
outputs are checked to equal the online ones (the script fails otherwise), so the metrics are
the same (``--no-batch`` skips it). A reference
result folder (e.g. AB3DMOT's own output) is evaluated by the same evaluator and listed as
tracker ``reference``.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from trackkit._atomic import write_json
from trackkit.eval.kitti import KittiConfig, evaluate_kitti
from trackkit.io.kitti import kitti_sequences
from trackkit.paths import data_root
from trackkit.trackers.run3d import make_tracker_3d, track_kitti_batched, track_kitti_root

METRICS = ("sAMOTA", "AMOTA", "MOTA", "MOTP", "IDS", "FRAG", "FP", "FN")
_KEYS = {"IDS": "IDs", "FRAG": "Frag"}
EVALS = (("iou3d", 0.25), ("iou3d", 0.5), ("iou2d", 0.5))


def _overrides(items: list[str]) -> dict[str, dict[str, str]]:
    out: dict[str, dict[str, str]] = {}
    for item in items:
        key, _, value = item.partition("=")
        cls, _, name = key.rpartition(".")
        out.setdefault(cls or "*", {})[name] = value
    return out


def evaluate(label_dir: Path, pred_dir: Path, seqs, classes, evals=EVALS) -> list[dict]:
    rows = []
    for sim, thr in evals:
        res = evaluate_kitti(label_dir, pred_dir, classes=",".join(classes), seqs=seqs,
                             config=KittiConfig(similarity=sim, threshold=thr), per_sequence=False)
        for cls, m in res["combined"].items():
            rows.append({"class": cls, "iou": f"{'3d' if sim == 'iou3d' else '2d'}@{thr}",
                         **{k: m.get(_KEYS.get(k, k)) for k in METRICS}})
    return rows


def batched_fps(factory, root: Path, seqs, class_name: str, run) -> float:
    """Tracker-only fps of the side-by-side run; raises if any output differs from the online run."""
    fields = ("ids", "boxes", "scores", "classes", "states", "det_index", "boxes3d", "velocities")
    results, seconds, frames = track_kitti_batched(factory, root, seqs, class_name)
    for seq, tracks in results.items():
        online = run.per_class[(seq, class_name)]
        if len(tracks) != len(online) or any(not np.array_equal(getattr(a, f), getattr(b, f))
                                             for a, b in zip(tracks, online) for f in fields):
            raise RuntimeError(f"batched tracking differs from online tracking: {class_name} {seq}")
    return frames / max(seconds, 1e-12)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="KITTI-style root (default: <data>/kitti/train)")
    ap.add_argument("--seqs", default=None, help="comma-separated sequence names (default: all in ROOT)")
    ap.add_argument("--classes", default="Car,Pedestrian,Cyclist")
    ap.add_argument("--trackers", default="ab3d,lmot3d")
    ap.add_argument("--reference", default=None, help="folder of reference result files to evaluate too")
    ap.add_argument("--set", action="append", default=[], metavar="[CLASS.]KEY=VALUE")
    ap.add_argument("--out", default=None, help="keep result files in OUT/<tracker>/")
    ap.add_argument("--evals", default="3d@0.25,3d@0.5,2d@0.5", help="similarity@threshold list")
    ap.add_argument("--no-batch", action="store_true", help="skip the side-by-side (offline) fps run")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    evals = [("iou3d" if e.split("@")[0] == "3d" else "iou2d", float(e.split("@")[1]))
             for e in args.evals.split(",") if e]
    root = Path(args.data) if args.data else data_root() / "kitti" / "train"
    seqs = args.seqs.split(",") if args.seqs else kitti_sequences(root)
    classes = [c for c in args.classes.split(",") if c]
    overrides = _overrides(args.set)
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in [t for t in args.trackers.split(",") if t]:
            out_dir = Path(args.out) / name if args.out else Path(tmp) / name

            def factory(cls, name=name):
                return make_tracker_3d(name, cls, **{**overrides.get("*", {}), **overrides.get(cls, {})})

            run = track_kitti_root(factory, root, seqs, classes, out_dir)
            fps = {c: run.frames[c] / max(run.seconds[c], 1e-12) for c in classes}
            fps_batch = {c: None for c in classes}
            if not args.no_batch:
                for c in classes:
                    fps_batch[c] = round(batched_fps(factory, root, seqs, c, run), 1)
            for row in evaluate(root / "label", out_dir, seqs, classes, evals):
                records.append({"tracker": name, **row, "fps": round(fps[row["class"]], 1),
                                "fps_batch": fps_batch[row["class"]]})
        if args.reference:
            for row in evaluate(root / "label", Path(args.reference), seqs, classes, evals):
                records.append({"tracker": "reference", **row, "fps": None, "fps_batch": None})
    cols = ("tracker", "class", "iou", *METRICS, "fps", "fps_batch")
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in records:
        cells = [f"{r[c]:.2f}" if isinstance(r[c], float) and c not in ("fps", "fps_batch") else str(r[c])
                 for c in cols]
        print("| " + " | ".join(cells) + " |")
    if args.json:
        write_json(args.json, records)
    return 0


if __name__ == "__main__":
    sys.exit(main())
