"""``trackkit demo``: track the bundled TUD-Stadtmitte sample with SORT and LMOT and score it."""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from ..paths import PACKAGE_DATA
from ..trackers import make_tracker, track_mot_file

SAMPLE = PACKAGE_DATA / "TUD-Stadtmitte"
COLUMNS = ("MOTA", "IDF1", "HOTA", "MOTP", "IDs", "FP", "FN", "MT", "ML")


def register(sub) -> None:
    p = sub.add_parser("demo", help="track the bundled sample sequence and print its metrics",
                       description="Tracks the TUD-Stadtmitte sample (MOT15 public detections + ground "
                                   "truth shipped with the package) with SORT and LMOT, writes the "
                                   "results and prints CLEAR / Identity / HOTA metrics.")
    p.add_argument("-o", "--output", default=None, help="folder for the result files (default: a temp dir)")
    p.add_argument("--trackers", default="sort,lmot", help="comma-separated trackers (default sort,lmot)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..eval.mot import evaluate_mot

    out = Path(args.output) if args.output else Path(tempfile.mkdtemp(prefix="trackkit-demo-"))
    det, gt = SAMPLE / "det.txt", SAMPLE / "gt.txt"
    print(f"trackkit demo: {SAMPLE.name} ({det})")
    rows = []
    for name in [t.strip() for t in args.trackers.split(",") if t.strip()]:
        dest = out / f"{name}" / f"{SAMPLE.name}.txt"
        res = track_mot_file(make_tracker(name), det, dest)
        metrics = evaluate_mot(gt, dest)
        rows.append((name, metrics, dest, len(set(res.ids.tolist()))))
    header = f"{'tracker':<8}" + "".join(f"{c:>8}" for c in COLUMNS) + f"{'tracks':>8}"
    print(header)
    print("-" * len(header))
    for name, m, _, n_tracks in rows:
        cells = "".join(f"{m[c]:8.1f}" if isinstance(m[c], float) and c not in ("IDs", "FP", "FN", "MT", "ML")
                        else f"{int(m[c]):8d}" for c in COLUMNS)
        print(f"{name:<8}{cells}{n_tracks:>8}")
    for name, _, dest, _ in rows:
        print(f"results of {name}: {dest}")
    return 0
