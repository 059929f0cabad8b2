"""``trackkit demo``: track the bundled TUD-Stadtmitte sample with SORT and LMOT and score it."""
from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from ..errors import InputError
from ..io.mot import check_mot_scan, scan_mot
from ..paths import PACKAGE_DATA
from ..trackers import make_tracker
from ..trackers.run import track_mot_stream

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
    from .._atomic import check_target, discard_temp, new_temp_dir
    from ..eval.mot import evaluate_mot

    names = [t.strip() for t in args.trackers.split(",") if t.strip()]
    if not names:
        raise InputError("no tracker names given", field="--trackers")
    # every name is checked (and every tracker built) before anything is written (issue 17 case 7)
    trackers = {name: make_tracker(name) for name in names}
    out = Path(args.output) if args.output else Path(tempfile.mkdtemp(prefix="trackkit-demo-"))
    if out.exists() and not out.is_dir():
        raise InputError("-o must be a folder", path=out, field="--output")
    dests = {name: out / name / f"{SAMPLE.name}.txt" for name in names}
    for dest in dests.values():
        check_target(dest)
    det, gt = SAMPLE / "det.txt", SAMPLE / "gt.txt"
    scan = scan_mot(det, "det")  # one streaming validating pass, shared by every tracker
    check_mot_scan(scan)
    print(f"trackkit demo: {SAMPLE.name} ({det})")
    # track and score in a staging folder beside OUT; the result files move in only when all succeeded
    stage = new_temp_dir(out / ".demo")
    try:
        rows = []
        for name, tracker in trackers.items():
            staged = stage / name / f"{SAMPLE.name}.txt"
            run = track_mot_stream(tracker, det, staged, scan=scan)  # rows written as tracked
            metrics = evaluate_mot(gt, staged)
            rows.append((name, metrics, dests[name], run.tracks))
        for name, dest in dests.items():
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / name / f"{SAMPLE.name}.txt", dest)
    finally:
        discard_temp(stage)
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
