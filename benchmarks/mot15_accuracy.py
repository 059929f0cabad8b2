"""MOTA / IDF1 / HOTA of trackkit's 2D trackers on MOTChallenge sequences with ground truth.

    python benchmarks/mot15_accuracy.py [--data ROOT] [--seqs A,B,...] [--trackers sort,lmot] [--json OUT]
    python benchmarks/mot15_accuracy.py --trackers sort,lmot,lmot:paper   # NAME:PRESET (issue 15)

ROOT is laid out like ``$TRACKKIT_DATA/mot15`` (``<SEQ>/det.txt`` + ``<SEQ>/gt.txt``, or the
MOTChallenge ``det/det.txt`` + ``gt/gt.txt`` layout). Default: every sequence of ROOT that has
ground truth. Records: ``{tracker, sequence, MOTA, IDF1, HOTA, MOTP, IDs, FP, FN, MT, ML, Frag}``,
with ``sequence == "COMBINED"`` for the devkit-style combination over the sequences.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import fields
from pathlib import Path

from trackkit.eval import combine, summary
from trackkit.eval.mot import evaluate_sequence
from trackkit.io.mot import find_sequences
from trackkit.paths import data_root
from trackkit.trackers import make_tracker, track_mot_file

FIELDS = ("MOTA", "IDF1", "HOTA", "MOTP", "IDs", "FP", "FN", "MT", "ML", "Frag")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="MOT root (default $TRACKKIT_DATA/mot15)")
    ap.add_argument("--seqs", default=None, help="comma-separated sequences (default: all with gt)")
    ap.add_argument("--trackers", default="sort,lmot",
                    help="comma-separated NAME or NAME:PRESET (e.g. lmot:paper)")
    ap.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                    help="config override applied to every tracker that has the field")
    ap.add_argument("--json", default=None, help="write the records here")
    args = ap.parse_args(argv)
    root = Path(args.data) if args.data else data_root() / "mot15"
    seqs = {k: v for k, v in find_sequences(root).items() if v.gt is not None and v.det is not None}
    if args.seqs:
        wanted = [s.strip() for s in args.seqs.split(",") if s.strip()]
        missing = [s for s in wanted if s not in seqs]
        if missing:
            print(f"no det + gt for: {', '.join(missing)} under {root}", file=sys.stderr)
            return 2
        seqs = {k: seqs[k] for k in wanted}
    overrides = dict(item.split("=", 1) for item in args.settings)
    records = []
    for name in [t.strip() for t in args.trackers.split(",") if t.strip()]:
        known = {f.name for f in fields(make_tracker(name).config)}
        mine = {k: v for k, v in overrides.items() if k in known}
        raws = []
        for seq, files in seqs.items():
            res = track_mot_file(make_tracker(name, **mine), files.det, last_frame=files.length)
            raw = evaluate_sequence(files.gt, res, raw=True, num_frames=files.length)
            raws.append(raw)
            records.append({"tracker": f"trackkit.{name}", "sequence": seq,
                            **{k: summary(raw)[k] for k in FIELDS}})
        if raws:
            records.append({"tracker": f"trackkit.{name}", "sequence": "COMBINED",
                            **{k: summary(combine(raws))[k] for k in FIELDS}})
    header = f"{'tracker':<22}{'sequence':<18}" + "".join(f"{f:>8}" for f in FIELDS)
    print(header)
    print("-" * len(header))
    for r in records:
        cells = "".join(f"{r[f]:8.1f}" if isinstance(r[f], float) else f"{r[f]:8d}" for f in FIELDS)
        print(f"{r['tracker']:<22}{r['sequence']:<18}{cells}")
    if args.json:
        from trackkit._atomic import write_json

        write_json(args.json, records)
    return 0


if __name__ == "__main__":
    sys.exit(main())
