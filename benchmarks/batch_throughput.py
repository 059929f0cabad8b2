"""Dataset throughput of side-by-side tracking against the one-sequence-at-a-time run (MOT files).

    python benchmarks/batch_throughput.py --data ../shared/data/mot15 --trackers sort,lmot \
        --repeats 5 --cli --json out.json

``serial``: every sequence by a fresh tracker, one after the other (what ``trackkit track`` and
``trackkit batch --workers 1`` do); ``side_by_side``: all sequences through one tracker, step ``t``
of every sequence as one frame (:func:`trackkit.trackers.batched.track_side_by_side`, what
``trackkit batch --side-by-side --workers 1`` does). The outputs are checked equal first. Times
are CPU seconds (``time.process_time``) of the tracking: ``seconds`` excludes file parsing (the
side-by-side figure includes merging the frames and splitting the outputs), ``seconds_with_parsing``
adds the parsing of the detection files (the same for both modes). The modes alternate within
each repeat and the median is reported, so a loaded machine slows both alike. ``--cli`` also
times ``trackkit batch ROOT -o TMP --workers 1 [--side-by-side]`` in this process (parsing,
tracking and writing the files; ``cli_seconds``).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _report import report_records

from trackkit.batch import mot_sequence_frames
from trackkit.io.mot import find_sequences
from trackkit.paths import data_root
from trackkit.trackers import make_tracker
from trackkit.trackers.batched import track_side_by_side

_FIELDS = ("ids", "boxes", "scores", "classes", "states", "det_index")


def _parse(found, seqs):
    t0 = time.process_time()
    frames = [[d for _, d in mot_sequence_frames(str(found[s].det), found[s].length)] for s in seqs]
    return frames, time.process_time() - t0


def _serial(name, seqs):
    out = []
    for frames in seqs:
        tr = make_tracker(name)
        out.append([tr.update(d) for d in frames])
    return out


def _side_by_side(name, seqs):
    return track_side_by_side(make_tracker(name), seqs)


def _timed(fn, *args):
    t0 = time.process_time()
    res = fn(*args)
    return res, time.process_time() - t0


def _cli_seconds(root: Path, seqs, tracker: str, side_by_side: bool) -> float:
    from trackkit.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        argv = ["batch", str(root), "-o", tmp, "--tracker", tracker, "--seqs", ",".join(seqs), "--workers", "1",
                "--no-progress"] + (["--side-by-side"] if side_by_side else [])
        t0 = time.process_time()
        with contextlib.redirect_stdout(io.StringIO()):
            rc = main(argv)
        seconds = time.process_time() - t0
    if rc != 0:
        raise SystemExit(f"trackkit batch failed ({rc})")
    return seconds


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="MOT dataset root (default <data>/mot15)")
    ap.add_argument("--seqs", default=None, help="comma-separated sequences (default: all with detections)")
    ap.add_argument("--trackers", default="sort,lmot")
    ap.add_argument("--repeats", type=int, default=3, help="alternating repeats per mode (median reported)")
    ap.add_argument("--cli", action="store_true", help="also time `trackkit batch --workers 1` per mode")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    root = Path(args.data) if args.data else data_root() / "mot15"
    found = {k: v for k, v in find_sequences(root).items() if v.det is not None}
    seqs = [s.strip() for s in args.seqs.split(",") if s.strip()] if args.seqs else list(found)
    missing = [s for s in seqs if s not in found]
    if missing:
        raise SystemExit(f"no detections for {', '.join(missing)} under {root}")
    frames, parse_seconds = _parse(found, seqs)
    n_frames = sum(len(f) for f in frames)
    records = []
    for name in [t for t in args.trackers.split(",") if t]:
        serial, sbs = _serial(name, frames), _side_by_side(name, frames)
        for a, b in zip(serial, sbs):  # the claim being timed: identical outputs
            assert len(a) == len(b) and all(np.array_equal(getattr(x, f), getattr(y, f))
                                            for x, y in zip(a, b) for f in _FIELDS), name
        times: dict[str, list[float]] = {"serial": [], "side_by_side": []}
        cli: dict[str, list[float]] = {"serial": [], "side_by_side": []}
        for _ in range(args.repeats):
            times["serial"].append(_timed(_serial, name, frames)[1])
            times["side_by_side"].append(_timed(_side_by_side, name, frames)[1])
            if args.cli:
                for mode in ("serial", "side_by_side"):
                    cli[mode].append(_cli_seconds(root, seqs, name, mode == "side_by_side"))
        med = {m: statistics.median(v) for m, v in times.items()}
        cli_med = {m: statistics.median(v) for m, v in cli.items() if v}
        for mode in ("serial", "side_by_side"):
            rec = {"tracker": name, "mode": mode, "sequences": len(seqs), "frames": n_frames,
                   "seconds": round(med[mode], 4), "fps": round(n_frames / med[mode], 1),
                   "speedup": round(med["serial"] / med[mode], 2),
                   "seconds_with_parsing": round(med[mode] + parse_seconds, 4),
                   "fps_with_parsing": round(n_frames / (med[mode] + parse_seconds), 1),
                   "speedup_with_parsing": round((med["serial"] + parse_seconds) / (med[mode] + parse_seconds), 2),
                   "repeats": args.repeats}
            if cli_med:
                rec["cli_seconds"] = round(cli_med[mode], 4)
                rec["cli_speedup"] = round(cli_med["serial"] / cli_med[mode], 2)
            records.append(rec)
            print(rec, flush=True)
    cols = ["tracker", "mode", "sequences", "frames", "seconds", "fps", "speedup", "seconds_with_parsing",
            "fps_with_parsing", "speedup_with_parsing"] + (["cli_seconds", "cli_speedup"] if args.cli else [])
    report_records(records, cols, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
