#!/usr/bin/env python
"""Accuracy of trackkit's ``bytetrack``/``botsort`` presets beside the peers' trackers of the same names.

Every tracker runs on the same MOTChallenge public detections (every frame 1 .. last of each
sequence with ground truth under ``--data``, default ``$TRACKKIT_DATA/mot15``), a fresh tracker
per sequence, each peer at its own constructor defaults (no tuning). The MOT15 files here have no
images: no tracker gets frames (no camera-motion compensation, no ReID; BoT-SORT runs as the
originals do with ReID off and no image). Results are scored with ``trackkit.eval`` (equal to
TrackEval): per sequence and COMBINED (devkit-style combination).

Run it in the benchmark venv (``bash benchmarks/make_bench_venv.sh``) for the peers::

    benchmarks/.venv-bench/bin/python benchmarks/peers_accuracy.py --json benchmarks/out/peers_accuracy.json

Peers that cannot be imported are reported as skipped with the reason.
"""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peers import Adapter, BoxmotAdapter, RoboflowAdapter, TrackkitAdapter, package_version

from trackkit.eval import combine, summary
from trackkit.eval.mot import evaluate_sequence
from trackkit.io.mot import find_sequences
from trackkit.paths import data_root

FIELDS = ("MOTA", "IDF1", "HOTA", "IDs", "FP", "FN", "MOTP")


class RoboflowBoTSORT(RoboflowAdapter):
    """Roboflow ``trackers.BoTSORTTracker`` at its defaults (``update(detections, frame=None)``)."""

    def __init__(self) -> None:
        import supervision as sv
        import trackers

        self._sv = sv
        self.name = "trackers.botsort"
        self.tracker = trackers.BoTSORTTracker()


class BoxmotBoTSORT(BoxmotAdapter):
    """boxmot ``BotSort`` at its defaults, without a ReID model (``use_embeddings=False``) and,
    as there are no images, without camera-motion compensation (``use_cmc=False``: boxmot
    refuses ``frame=None`` with CMC on; the Roboflow BoT-SORT skips CMC without a frame)."""

    def __init__(self) -> None:
        import boxmot

        logging.getLogger("boxmot").disabled = True
        self.name = "boxmot.botsort"
        self.tracker = boxmot.BotSort(use_embeddings=False, reid_weights=None, use_cmc=False)


ADAPTERS = {
    "trackkit.bytetrack": lambda: TrackkitAdapter("bytetrack"),
    "trackers.bytetrack": lambda: RoboflowAdapter("bytetrack"),
    "boxmot.bytetrack": lambda: BoxmotAdapter("bytetrack"),
    "trackkit.botsort": lambda: TrackkitAdapter("botsort"),
    "trackers.botsort": RoboflowBoTSORT,
    "boxmot.botsort": BoxmotBoTSORT,
    "trackkit.lmot": lambda: TrackkitAdapter("lmot"),
    "trackkit.sort": lambda: TrackkitAdapter("sort"),
}
DEFAULT = "trackkit.bytetrack,trackers.bytetrack,boxmot.bytetrack,trackkit.botsort,trackers.botsort,boxmot.botsort"


def load_sequences(root: Path, seqs: list[str] | None):
    """``{name: (frames, gt path)}``: every frame 1 .. last of the det file as ``(N, 6)`` arrays."""
    from trackkit.io.mot import iter_frames, read_mot

    found = {k: v for k, v in find_sequences(root).items() if v.gt is not None and v.det is not None}
    names = sorted(found) if seqs is None else seqs
    missing = [n for n in names if n not in found]
    if missing:
        raise SystemExit(f"no det + gt for {', '.join(missing)} under {root}")
    out = {}
    for name in names:
        frames = []
        for _, part in iter_frames(read_mot(found[name].det, "det"), None, found[name].length):
            arr = np.zeros((len(part), 6))
            arr[:, :4] = part.boxes
            arr[:, 4] = part.scores
            frames.append(arr)
        out[name] = (frames, found[name].gt, found[name].length)
    return out


def run_sequence(adapter: Adapter, frames: list[np.ndarray]) -> np.ndarray:
    """MOT result rows ``frame, id, x, y, w, h, 1, -1, -1, -1`` of one sequence."""
    rows = []
    for f, dets in enumerate(frames, start=1):
        out = adapter.update(dets)
        if len(out):
            r = np.empty((len(out), 10))
            r[:, 0] = f
            r[:, 1] = out[:, 4]
            r[:, 2:4] = out[:, :2]
            r[:, 4:6] = out[:, 2:4] - out[:, :2]
            r[:, 6] = 1.0
            r[:, 7:] = -1.0
            rows.append(r)
    return np.concatenate(rows) if rows else np.zeros((0, 10))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="MOT root (default $TRACKKIT_DATA/mot15)")
    ap.add_argument("--seqs", default=None, help="comma-separated sequences (default: all with gt)")
    ap.add_argument("--trackers", default=DEFAULT, help=f"comma-separated, from {', '.join(ADAPTERS)}")
    ap.add_argument("--json", type=Path, default=None, help="write the records here")
    args = ap.parse_args(argv)
    names = [t.strip() for t in args.trackers.split(",") if t.strip()]
    unknown = [n for n in names if n not in ADAPTERS]
    if unknown:
        ap.error(f"unknown tracker(s) {', '.join(unknown)}; choose from {', '.join(ADAPTERS)}")
    root = Path(args.data) if args.data else data_root() / "mot15"
    seqs = load_sequences(root, [s.strip() for s in args.seqs.split(",")] if args.seqs else None)
    records: list[dict] = []
    for name in names:
        try:
            ADAPTERS[name]().update(np.zeros((0, 6)))
        except Exception as exc:  # noqa: BLE001 - not installed / fails to build: reported, not fatal
            records.append({"tracker": name, "status": "skipped", "reason": f"{type(exc).__name__}: {exc}"})
            print(f"{name}: skipped ({type(exc).__name__}: {exc})", file=sys.stderr)
            continue
        raws = []
        for seq, (frames, gt, length) in seqs.items():
            res = run_sequence(ADAPTERS[name](), frames)
            raw = evaluate_sequence(gt, res, raw=True, num_frames=length)
            raws.append(raw)
            records.append({"tracker": name, "version": package_version(name), "sequence": seq,
                            **{k: summary(raw)[k] for k in FIELDS}})
        records.append({"tracker": name, "version": package_version(name), "sequence": "COMBINED",
                        **{k: summary(combine(raws))[k] for k in FIELDS}})
        print(f"  done {name}", file=sys.stderr)
    print(f"MOT15 public detections, {len(seqs)} sequences with ground truth: {', '.join(seqs)}")
    print(f"{'tracker':20s} {'version':9s} {'MOTA':>6s} {'IDF1':>6s} {'HOTA':>6s} {'IDs':>5s} {'FP':>6s} {'FN':>6s}")
    for r in records:
        if r.get("sequence") == "COMBINED":
            print(f"{r['tracker']:20s} {r['version'] or '-':9s} {r['MOTA']:6.1f} {r['IDF1']:6.1f} "
                  f"{r['HOTA']:6.1f} {int(r['IDs']):5d} {int(r['FP']):6d} {int(r['FN']):6d}")
    for r in records:
        if r.get("status") == "skipped":
            print(f"{r['tracker']:20s} skipped: {r['reason']}")
    if args.json is not None:
        from trackkit._atomic import write_json

        write_json(args.json, records)
    return 0


if __name__ == "__main__":
    sys.exit(main())
