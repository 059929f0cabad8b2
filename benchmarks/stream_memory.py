#!/usr/bin/env python
"""Peak memory of ``trackkit track`` / ``eval`` / ``fuse`` / ``fp-train`` / ``fuse --method svm-union`` on long
synthetic MOT streams (issue 17).

    python benchmarks/stream_memory.py --frames 1000,100000 --json out.json

Stream (deterministic, ``--seed``): ``--objects`` (default 5) pedestrians in view every frame, each living
~``--life`` frames (new ids as they are replaced), moving linearly; ground truth ``gt.txt`` (MOT15 style);
detections ``det.txt`` = gt boxes with 2 px noise, 10 % misses and one false positive every 4 frames;
results ``res_a.txt`` / ``res_b.txt`` = gt boxes with 1.5 px noise, 5 % misses, an id switch every
~``--life`` / 2 frames and a false positive every 3 frames. Frames in order, 1-based.

Each command runs in a fresh ``python -m trackkit`` subprocess under ``/usr/bin/time -v``; ``peak_rss_mb`` is
its "Maximum resident set size". ``ratio`` is the peak over the same command's peak at the smallest size.
Commands (``D`` = the stream folder)::

    track    python -m trackkit track D/det.txt -o D/out.txt
    eval     python -m trackkit eval --gt D/gt.txt --pred D/res_a.txt
    fuse     python -m trackkit fuse D/res_a.txt D/res_b.txt -o D/fused.txt
    fp-train python -m trackkit fp-train --pred D/res_a.txt --gt D/gt.txt -o D/fp.npz
    svm-union python -m trackkit fuse D/res_a.txt D/res_b.txt --method svm-union --model D/fp.npz -o D/svm.txt

``svm-union`` uses the ``fp-train`` model of the same stream (trained first, unmeasured, when ``fp-train`` is
not among the commands run before it).
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def write_stream(folder: Path, frames: int, objects: int = 5, life: int = 300, seed: int = 0) -> None:
    """Write ``gt.txt``, ``det.txt``, ``res_a.txt``, ``res_b.txt`` of a ``frames``-long stream."""
    rng = np.random.default_rng(seed)
    f = np.repeat(np.arange(1, frames + 1), objects)
    slot = np.tile(np.arange(objects), frames)
    phase = (f - 1 + slot * (life // objects)) // life             # which object occupies the slot
    gid = phase * objects + slot + 1
    t = (f - 1 + slot * (life // objects)) % life
    x = 50.0 + slot * 180 + t * 0.8
    y = 100.0 + 20 * np.sin(t / 40.0 + slot)
    w, h = np.full_like(x, 40.0), np.full_like(x, 100.0)
    n = len(f)

    def rows(fr, ids, xx, yy, ww, hh, score, extra):
        cols = [fr, ids, xx, yy, ww, hh, score] + extra
        return np.column_stack(cols)

    gt = rows(f, gid, x, y, w, h, np.ones(n), [np.full(n, -1.0)] * 3)
    fmt = "%d,%d,%.2f,%.2f,%.2f,%.2f,%g,%d,%d,%d"
    np.savetxt(folder / "gt.txt", gt, fmt=fmt)
    keep = rng.random(n) > 0.1
    fp_f = np.arange(1, frames + 1, 4)
    det = np.concatenate([
        rows(f[keep], np.full(keep.sum(), -1), x[keep] + rng.normal(0, 2, keep.sum()),
             y[keep] + rng.normal(0, 2, keep.sum()), w[keep], h[keep], rng.uniform(0.5, 1, keep.sum()),
             [np.full(keep.sum(), -1.0)] * 3),
        rows(fp_f, np.full(len(fp_f), -1), rng.uniform(0, 900, len(fp_f)), rng.uniform(0, 400, len(fp_f)),
             np.full(len(fp_f), 40.0), np.full(len(fp_f), 100.0), rng.uniform(0, 0.6, len(fp_f)),
             [np.full(len(fp_f), -1.0)] * 3)])
    det = det[np.argsort(det[:, 0], kind="stable")]
    np.savetxt(folder / "det.txt", det, fmt="%d,%d,%.2f,%.2f,%.2f,%.2f,%.3f,%d,%d,%d")
    for name, off in (("res_a.txt", 0), ("res_b.txt", 7)):
        keep = rng.random(n) > 0.05
        switch = (t + off) // (life // 2)
        rid = gid * 2 + (switch % 2)
        fp_f = np.arange(1, frames + 1, 3)
        res = np.concatenate([
            rows(f[keep], rid[keep], x[keep] + rng.normal(0, 1.5, keep.sum()),
                 y[keep] + rng.normal(0, 1.5, keep.sum()), w[keep], h[keep], rng.uniform(0.5, 1, keep.sum()),
                 [np.full(keep.sum(), -1.0)] * 3),
            rows(fp_f, 10_000_000 + fp_f // 50, rng.uniform(0, 900, len(fp_f)), rng.uniform(0, 400, len(fp_f)),
                 np.full(len(fp_f), 40.0), np.full(len(fp_f), 100.0), rng.uniform(0, 0.6, len(fp_f)),
                 [np.full(len(fp_f), -1.0)] * 3)])
        res = res[np.lexsort((res[:, 1], res[:, 0]))]
        np.savetxt(folder / name, res, fmt="%d,%d,%.2f,%.2f,%.2f,%.2f,%.3f,%d,%d,%d")


COMMANDS = {
    "track": ["track", "{D}/det.txt", "-o", "{D}/out.txt"],
    "eval": ["eval", "--gt", "{D}/gt.txt", "--pred", "{D}/res_a.txt"],
    "fuse": ["fuse", "{D}/res_a.txt", "{D}/res_b.txt", "-o", "{D}/fused.txt"],
    "fp-train": ["fp-train", "--pred", "{D}/res_a.txt", "--gt", "{D}/gt.txt", "-o", "{D}/fp.npz"],
    "svm-union": ["fuse", "{D}/res_a.txt", "{D}/res_b.txt", "--method", "svm-union", "--model", "{D}/fp.npz",
                  "-o", "{D}/svm.txt"],
}


def peak_rss_mb(argv: list[str]) -> tuple[float, int, str]:
    """``/usr/bin/time -v`` peak RSS (MB), exit status and stderr tail of one command."""
    proc = subprocess.run(["/usr/bin/time", "-v", *argv], capture_output=True, text=True, check=False)
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr)
    rc = re.search(r"Exit status: (\d+)", proc.stderr)
    return (int(m.group(1)) / 1024.0 if m else float("nan"), int(rc.group(1)) if rc else proc.returncode,
            proc.stderr.strip().splitlines()[0] if proc.returncode else "")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", default="1000,100000", help="stream lengths (comma separated)")
    ap.add_argument("--commands", default=",".join(COMMANDS), help="subset of " + ",".join(COMMANDS))
    ap.add_argument("--objects", type=int, default=5)
    ap.add_argument("--life", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", default=None, help="write the streams below this folder (default: a temp folder)")
    ap.add_argument("--json", default=None, help="write the records to this file")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.frames.split(",") if s.strip()]
    commands = [c.strip() for c in args.commands.split(",") if c.strip()]
    root = Path(args.keep or tempfile.mkdtemp(prefix="trackkit-stream-"))
    records = []
    base: dict[str, float] = {}
    print(f"{'command':<11}{'frames':>9}{'peak_rss_mb':>13}{'ratio':>8}  status")
    for size in sizes:
        folder = root / f"f{size}"
        folder.mkdir(parents=True, exist_ok=True)
        if not (folder / "res_b.txt").exists():
            write_stream(folder, size, args.objects, args.life, args.seed)
        for cmd in commands:
            if cmd == "svm-union" and "fp-train" not in commands[:commands.index(cmd)]:
                subprocess.run([sys.executable, "-m", "trackkit"] + [a.format(D=folder) for a in COMMANDS["fp-train"]],
                               capture_output=True, check=True)  # the model it needs, not measured
            argv_c = [sys.executable, "-m", "trackkit"] + [a.format(D=folder) for a in COMMANDS[cmd]]
            rss, rc, err = peak_rss_mb(argv_c)
            base.setdefault(cmd, rss)
            rec = {"command": cmd, "frames": size, "peak_rss_mb": round(rss, 1),
                   "ratio": round(rss / base[cmd], 3), "exit": rc}
            records.append(rec)
            print(f"{cmd:<11}{size:>9}{rss:>13.1f}{rec['ratio']:>8.2f}  {rc} {err}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(records, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
