#!/usr/bin/env python
"""Per-frame time and peak memory of the trackers at 1,000 / 10,000 / 100,000 objects a frame.

    python benchmarks/scale.py --sizes 1000,10000,100000 --json out.json

Scenes (synthetic, deterministic per size and ``--seed``), at a *realistic density*: the scene
area grows with N, so every object has about the same number of neighbours at every size.

* 2D (``sort``, ``lmot``, ``amf``): :func:`trackkit.datasets.synthetic.crowd_scene` (pedestrian
  boxes 20-60 px wide covering 10% of the image, linear and random-walk motion, 10% misses,
  5% false positives, 10% low-score detections, 3% corner noise) over a pool of
  ``N / 0.8`` objects, each present in a window of frames that repeats with period 60 (alive
  ~80% of the time): births and deaths every frame, ~N true objects a frame. Every
  ``--jump-every`` frames the camera jumps (every box shifts by 3 mean box widths in a random
  direction, cumulative): the abrupt motion that makes ``amf`` switch to its relation filter
  (UAVMOT, seed ``004_1cca9724dae8e470.txt`` §3.3); 0 = static camera.
* 3D (``lmot3d``, ``ab3d``): car-sized boxes (``x, y, z, l, w, h, yaw`` in the camera frame,
  ground plane ``x``-``z``) covering 5% of the ground, driving along their heading at up to
  ~1.5 m/frame with turning, 0.1 m / 0.05 rad noise, the same misses, false positives, births
  and deaths; scores are logits (stage-1 split 0 = p 0.5, the default ``lmot3d`` setting).

Method: each (tracker, size) runs in a fresh subprocess. ``scene_rss_mb`` is the peak resident
memory while the scene was generated; then (Linux) the kernel's high-water mark is reset, so
``peak_rss_mb`` (``resource.getrusage``) and ``tracking_peak_rss_mb`` (``VmHWM``) are the peak
while tracking, the scene's frames still held (without the reset, or off Linux:
``tracking_peak_rss_mb`` is null and ``peak_rss_mb`` the whole run's peak). The scene is generated before timing; ``--warmup`` frames are run
untimed, then ``--frames`` frames, each ``update`` timed with the process CPU clock
(``time.process_time``: time other jobs on a shared machine take counts far less than with a wall
clock); ``sys_us_per_frame`` is the kernel's part of it and ``minflt_per_frame`` the page faults
(fresh pages for large temporaries: the allocator hands freed memory back to the OS and faults it
in again on the next frame). One BLAS thread. ``us_per_frame`` = mean over the timed frames; ``growth`` = the time
ratio to the previous size divided by the size ratio (1.0 = linear).

Trackers: ``make_tracker(name)`` / ``make_tracker_3d(name)`` with default settings.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import report_records

from trackkit.core import Detections

TRACKERS_2D = ("sort", "lmot", "amf")
TRACKERS_3D = ("lmot3d", "ab3d")
_PERIOD = 60  # frames of one alive/absent cycle of an object
_ALIVE = 0.8  # fraction of the cycle an object is present


def _windows(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per object: phase and alive length of its repeating presence window (births and deaths)."""
    phase = rng.integers(0, _PERIOD, n)
    alive = rng.integers(int(_PERIOD * (_ALIVE - 0.1)), int(_PERIOD * (_ALIVE + 0.1)) + 1, n)
    return phase, alive


def _present(t: int, phase: np.ndarray, alive: np.ndarray) -> np.ndarray:
    return (t + phase) % _PERIOD < alive


def scene_2d(n: int, frames: int, seed: int = 0, jump_every: int = 20) -> list[Detections]:
    """``frames`` frames of ~``n`` objects (see the module docstring), as :class:`Detections`."""
    from trackkit.datasets.synthetic import crowd_scene

    pool = int(np.ceil(n / _ALIVE))
    dets, truth = crowd_scene(pool, frames, seed, coverage=0.1 / _ALIVE, return_truth=True)
    rng = np.random.default_rng(seed + 1)
    phase, alive = _windows(rng, pool)
    mean_w = 40.0
    offset = np.zeros(2)
    out = []
    for t, (d, ids) in enumerate(zip(dets, truth.det_ids, strict=True)):
        if jump_every and t and t % jump_every == 0:
            ang = rng.uniform(0.0, 2.0 * np.pi)
            offset = offset + 3.0 * mean_w * np.array([np.cos(ang), np.sin(ang)])
        keep = (ids == 0) | _present(t, phase, alive)[np.maximum(ids - 1, 0)]
        d = d[keep]
        boxes = d[:, :4] + np.tile(offset, 2)
        out.append(Detections(boxes, d[:, 4], d[:, 5].astype(np.int64)))
    return out


def scene_3d(n: int, frames: int, seed: int = 0) -> list[Detections]:
    """``frames`` frames of ~``n`` cars on a ground plane (5% covered), as 3D :class:`Detections`."""
    rng = np.random.default_rng(seed)
    pool = int(np.ceil(n / _ALIVE))
    length = rng.uniform(3.5, 5.0, pool)
    width = rng.uniform(1.6, 2.0, pool)
    height = rng.uniform(1.4, 1.7, pool)
    side = float(np.sqrt((length * width).sum() * _ALIVE / 0.05))
    pos = rng.uniform(0.0, side, (pool, 2))  # ground (x, z)
    yaw = rng.uniform(-np.pi, np.pi, pool)
    speed = rng.uniform(0.0, 1.5, pool)
    phase, alive = _windows(rng, pool)
    miss, fp_rate, low_rate = 0.1, 0.05, 0.1
    out = []
    for t in range(frames):
        seen = _present(t, phase, alive) & (rng.random(pool) >= miss)
        k = int(seen.sum())
        b = np.column_stack([pos[seen, 0], np.full(k, 1.0), pos[seen, 1], length[seen], width[seen],
                             height[seen], yaw[seen]])
        b[:, [0, 2]] += rng.normal(0.0, 0.1, (k, 2))
        b[:, 6] += rng.normal(0.0, 0.05, k)
        scores = np.where(rng.random(k) < low_rate, rng.normal(-1.0, 0.5, k), rng.normal(2.0, 1.0, k))
        n_fp = int(rng.poisson(fp_rate * n))
        fp = np.column_stack([rng.uniform(0.0, side, n_fp), np.full(n_fp, 1.0), rng.uniform(0.0, side, n_fp),
                              rng.uniform(3.5, 5.0, n_fp), rng.uniform(1.6, 2.0, n_fp),
                              rng.uniform(1.4, 1.7, n_fp), rng.uniform(-np.pi, np.pi, n_fp)])
        boxes3d = np.concatenate([b, fp])
        s = np.concatenate([scores, rng.normal(-1.5, 1.0, n_fp)])
        order = rng.permutation(len(s))
        m = len(s)
        out.append(Detections(np.zeros((m, 4)), s[order], np.zeros(m, dtype=np.int64), boxes3d=boxes3d[order],
                              has_2d=False))
        # motion: along the heading, with slow turning; wrap around the square (a torus)
        yaw = yaw + rng.normal(0.0, 0.03, pool)
        pos = (pos + speed[:, None] * np.column_stack([np.cos(yaw), np.sin(yaw)])) % side
    return out


def _make(name: str):
    if name in TRACKERS_3D:
        from trackkit.trackers.run3d import make_tracker_3d

        return make_tracker_3d(name)
    from trackkit.trackers import make_tracker

    return make_tracker(name)


def _rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def _reset_peak() -> bool:
    """Reset the kernel's resident high-water mark (Linux ``clear_refs``); False when unavailable."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _hwm_mb() -> float | None:
    """``VmHWM`` (peak resident set since the last reset), MB; None when unavailable."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def measure(name: str, n: int, frames: int, warmup: int, seed: int, jump_every: int) -> dict:
    """One record: build the scene, warm up, time ``frames`` updates (CPU clock)."""
    import gc

    total = warmup + frames
    scene = scene_3d(n, total, seed) if name in TRACKERS_3D else scene_2d(n, total, seed, jump_every)
    gc.collect()
    scene_rss = _rss_mb()
    reset = _reset_peak()  # from here VmHWM is the peak while tracking (scene held + tracker)
    import resource

    tracker = _make(name)
    times = []
    reported = abnormal = 0
    ru0 = resource.getrusage(resource.RUSAGE_SELF)
    for t, dets in enumerate(scene):
        if t == warmup:
            ru0 = resource.getrusage(resource.RUSAGE_SELF)
        t0 = time.process_time()
        tracks = tracker.update(dets)
        dt = time.process_time() - t0
        if t >= warmup:
            times.append(dt)
            reported += len(tracks)
            abnormal += int(getattr(tracker, "last_mode", 0))  # amf: MotionMode.ABNORMAL == 1
    ru1 = resource.getrusage(resource.RUSAGE_SELF)
    times_us = np.asarray(times) * 1e6
    rec = {"tracker": name, "n_objects": n, "us_per_frame": round(float(times_us.mean()), 1),
           "peak_rss_mb": round(_rss_mb(), 1), "scene_rss_mb": round(scene_rss, 1),
           "tracking_peak_rss_mb": round(_hwm_mb(), 1) if reset and _hwm_mb() is not None else None,
           "p50_us": round(float(np.median(times_us)), 1), "max_us": round(float(times_us.max()), 1),
           "sys_us_per_frame": round((ru1.ru_stime - ru0.ru_stime) * 1e6 / max(frames, 1), 1),
           "minflt_per_frame": round((ru1.ru_minflt - ru0.ru_minflt) / max(frames, 1), 1),
           "dets_per_frame": round(float(np.mean([len(d) for d in scene[warmup:]])), 1),
           "tracks_per_frame": round(reported / max(frames, 1), 1),
           "frames": frames, "warmup": warmup, "dim": "3d" if name in TRACKERS_3D else "2d"}
    if hasattr(tracker, "last_mode"):
        rec["abnormal_frames"] = abnormal
    return rec


def _worker(args) -> int:
    rec = measure(args.worker, args.worker_size, args.frames, args.warmup, args.seed, args.jump_every)
    print(json.dumps(rec))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000,10000,100000", help="objects per frame, comma-separated")
    ap.add_argument("--trackers", default=",".join(TRACKERS_2D + TRACKERS_3D))
    ap.add_argument("--frames", type=int, default=30, help="timed frames per run")
    ap.add_argument("--warmup", type=int, default=10, help="untimed frames before them")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jump-every", type=int, default=20, help="2D camera jump period in frames (0: none)")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds per (tracker, size) run")
    ap.add_argument("--json", default=None, help="write the records here")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--worker-size", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return _worker(args)
    sizes = [int(s) for s in args.sizes.split(",") if s]
    names = [t for t in args.trackers.split(",") if t]
    unknown = [t for t in names if t not in TRACKERS_2D + TRACKERS_3D]
    if unknown:
        ap.error(f"unknown tracker(s) {', '.join(unknown)}; choose from {', '.join(TRACKERS_2D + TRACKERS_3D)}")
    records = []
    for name in names:
        prev = None
        for n in sizes:
            cmd = [sys.executable, __file__, "--worker", name, "--worker-size", str(n), "--frames",
                   str(args.frames), "--warmup", str(args.warmup), "--seed", str(args.seed),
                   "--jump-every", str(args.jump_every)]
            try:
                r = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout, check=False)
            except subprocess.TimeoutExpired:
                print(f"  {name} n={n}: timed out after {args.timeout:.0f} s", file=sys.stderr)
                records.append({"tracker": name, "n_objects": n, "us_per_frame": None, "peak_rss_mb": None,
                                "growth": None, "error": f"timeout {args.timeout:.0f} s"})
                prev = None
                continue
            if r.returncode != 0:
                print(r.stderr, file=sys.stderr)
                return r.returncode
            rec = json.loads(r.stdout.strip().splitlines()[-1])
            rec["growth"] = (None if prev is None else
                             round((rec["us_per_frame"] / prev["us_per_frame"]) / (n / prev["n_objects"]), 2))
            records.append(rec)
            prev = rec
            print(f"  {name} n={n}: {rec['us_per_frame'] / 1000:.1f} ms/frame, {rec['peak_rss_mb']:.0f} MB",
                  file=sys.stderr, flush=True)
    print(f"scale: {args.frames} timed frames after {args.warmup} warm-up, CPU time, seed {args.seed}, "
          f"2D camera jump every {args.jump_every} frames; load average {os.getloadavg()[0]:.1f}")
    cols = ["tracker", "n_objects", "dets_per_frame", "us_per_frame", "p50_us", "sys_us_per_frame", "minflt_per_frame",
            "growth", "peak_rss_mb", "scene_rss_mb", "tracking_peak_rss_mb", "abnormal_frames"]
    report_records(records, cols, args.json, table=[{c: r.get(c) for c in cols} for r in records])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
