#!/usr/bin/env python
"""Per-frame ``update()`` time of trackkit's 2D trackers and the peer trackers, side by side.

Workloads: the MOTChallenge 2015 public detections (every frame of every sequence under
``--data``/mot15, empty frames included; dataset ``mot15``) and the static-camera synthetic crowd
(:func:`trackkit.datasets.synthetic.crowd_scene`) at N objects per frame (``synthetic-N``).

Method: every tracker runs in this one process on the same pre-converted inputs (each peer's
native input is built before timing, see ``benchmarks/peers``); a fresh tracker per sequence; a
warm-up pass on a prefix of the first sequence of each workload; then ``--repeat`` timed passes,
interleaved across trackers so that load on the (shared) machine hits all of them alike. Each
``update()`` call is timed with the process CPU clock (``--clock cpu``, default: time the process
spends running, so other jobs on a shared machine count far less than with a wall clock; ``--clock
wall`` for ``perf_counter``), minus the clock's own measured overhead; a pass's time is the sum over its frames; the
reported ``us_per_frame`` is the best pass (total time / frames); ``p50_us``/``p95_us`` are per-frame
percentiles of that pass. ``ratio_to_fastest_peer`` = us_per_frame / that of the fastest non-trackkit
tracker on the same dataset (< 1 means faster than every peer).

Run it in the benchmark venv (``bash benchmarks/make_bench_venv.sh``)::

    benchmarks/.venv-bench/bin/python benchmarks/speed_2d.py --json benchmarks/out/speed_2d.json

Trackers that cannot be imported are reported as skipped with the reason.
``--check-sort-parity`` also compares trackkit.sort with the SORT reference frame by frame (boxes to
1e-6 and the id partition) on every workload.
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

# one BLAS/OpenMP thread: the trackers are single-threaded designs and the machine is shared
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peers import adapter_names, make_adapter, package_version

from trackkit.datasets.synthetic import crowd_scene
from trackkit.paths import data_root


@dataclass
class Workload:
    """One dataset: named sequences of per-frame ``(N, 6)`` arrays."""

    name: str
    sequences: dict[str, list[np.ndarray]]

    @property
    def frames(self) -> int:
        return sum(len(s) for s in self.sequences.values())

    @property
    def detections(self) -> int:
        return sum(len(d) for s in self.sequences.values() for d in s)


def load_mot_sequences(root: Path, seqs: list[str] | None) -> dict[str, list[np.ndarray]]:
    """Every frame (1 .. last, empty frames included) of each sequence's det file as ``(N, 6)``."""
    from trackkit.io.mot import find_sequences, iter_frames, read_mot

    found = find_sequences(root)
    names = sorted(n for n, s in found.items() if s.det is not None) if seqs is None else seqs
    missing = [n for n in names if n not in found or found[n].det is None]
    if missing:
        raise SystemExit(f"no det file for {', '.join(missing)} under {root}")
    out: dict[str, list[np.ndarray]] = {}
    for name in names:
        table = read_mot(found[name].det, "det")
        frames = []
        for _, part in iter_frames(table):
            arr = np.zeros((len(part), 6))
            arr[:, :4] = part.boxes
            arr[:, 4] = part.scores
            frames.append(arr)
        out[name] = frames
    return out


@dataclass
class Timing:
    """Accumulated passes of one tracker on one workload."""

    passes: list[np.ndarray] = field(default_factory=list)  # per pass: per-frame ns over all seqs
    out_rows: list[int] = field(default_factory=list)
    truncated: bool = False
    error: str | None = None


CLOCKS = {"cpu": time.process_time_ns, "wall": time.perf_counter_ns}


def clock_overhead_ns(clock, n: int = 20000) -> int:
    """Median cost of one timed empty call with ``clock`` (subtracted from every sample)."""
    noop = int
    samples = np.empty(n, dtype=np.int64)
    for i in range(n):
        t0 = clock()
        noop()
        samples[i] = clock() - t0
    return int(np.median(samples))


def run_pass(name: str, sequences: dict[str, list[np.ndarray]], budget_s: float = np.inf,
             clock=time.process_time_ns, overhead_ns: int = 0) -> tuple[np.ndarray, int, bool]:
    """One timed pass over all sequences (fresh tracker each): per-frame ns, output rows, and
    whether the pass was cut short because the tracker's own update time exceeded ``budget_s``."""
    times = []
    rows = 0
    budget_ns = budget_s * 1e9
    spent = 0
    for frames in sequences.values():
        adapter = make_adapter(name)
        native = [adapter.prepare(f) for f in frames]
        step = adapter.step
        ns = np.empty(len(native), dtype=np.int64)
        raw = []
        for i, x in enumerate(native):
            t0 = clock()
            r = step(x)
            ns[i] = clock() - t0
            raw.append(r)
            spent += ns[i]
            if spent > budget_ns:
                break
        rows += sum(len(adapter.to_array(r)) for r in raw)
        times.append(np.maximum(ns[:len(raw)] - overhead_ns, 0))
        if spent > budget_ns:
            return np.concatenate(times), rows, True
    return np.concatenate(times) if times else np.zeros(0, dtype=np.int64), rows, False


def warm_up(name: str, workload: Workload, frames: int) -> None:
    first = next(iter(workload.sequences.values()), [])
    adapter = make_adapter(name)
    for f in first[:frames]:
        adapter.update(f)


def source_revision() -> str | None:
    """``git describe --always --dirty`` of the checkout being measured (None outside git)."""
    import subprocess

    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty"], check=False,
                             cwd=Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def check_import(name: str) -> str | None:
    """None if the tracker can be built, else the reason."""
    try:
        adapter = make_adapter(name)
        adapter.update(np.zeros((0, 6)))
        adapter.update(np.array([[10.0, 10.0, 50.0, 100.0, 0.9, 0.0]]))
    except Exception as exc:  # noqa: BLE001 - any failure of a peer means "skipped"
        return f"{type(exc).__name__}: {exc}".strip()
    return None


def sort_parity(sequences: dict[str, list[np.ndarray]]) -> list[dict]:
    """Frame-by-frame comparison of trackkit.sort with sort.reference: max box difference and whether
    the id partitions agree (one consistent bijection between the two id sets per sequence)."""
    report = []
    for seq, frames in sequences.items():
        a, b = make_adapter("trackkit.sort"), make_adapter("sort.reference")
        max_diff, rows_equal, fwd, bwd, consistent = 0.0, True, {}, {}, True
        for f in frames:
            oa, ob = a.update(f), b.update(f)
            if len(oa) != len(ob):
                rows_equal = False
                continue
            ia = np.lexsort(oa[:, :4].T[::-1])
            ib = np.lexsort(ob[:, :4].T[::-1])
            oa, ob = oa[ia], ob[ib]
            if len(oa):
                max_diff = max(max_diff, float(np.abs(oa[:, :4] - ob[:, :4]).max()))
            for ida, idb in zip(oa[:, 4].astype(int), ob[:, 4].astype(int)):
                if fwd.setdefault(ida, idb) != idb or bwd.setdefault(idb, ida) != ida:
                    consistent = False
        report.append({"sequence": seq, "frames": len(frames), "same_rows": rows_equal,
                       "max_box_diff": max_diff, "same_id_partition": consistent and rows_equal,
                       "identical": rows_equal and consistent and max_diff <= 1e-6})
    return report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=None, help="data root holding mot15/ (default: trackkit.paths.data_root)")
    ap.add_argument("--seqs", default=None, help="comma-separated MOT15 sequences (default: all found)")
    ap.add_argument("--sizes", default="10,100,1000", help="synthetic objects per frame ('' for none)")
    ap.add_argument("--synthetic-frames", type=int, default=100, help="frames per synthetic scene")
    ap.add_argument("--seed", type=int, default=0, help="synthetic scene seed")
    ap.add_argument("--no-mot15", action="store_true", help="skip the MOT15 workload")
    ap.add_argument("--trackers", default=",".join(adapter_names()),
                    help=f"comma-separated (default all: {','.join(adapter_names())})")
    ap.add_argument("--repeat", type=int, default=3, help="timed passes per tracker and dataset (best kept)")
    ap.add_argument("--warmup", type=int, default=50, help="untimed warm-up frames")
    ap.add_argument("--max-seconds", type=float, default=60.0,
                    help="per-pass budget of a tracker's update time on a dataset: a pass over it is cut "
                         "there (record 'truncated', frames = frames timed) and not repeated")
    ap.add_argument("--clock", choices=sorted(CLOCKS), default="cpu",
                    help="cpu: process CPU time (robust on a shared machine, default); wall: perf_counter")
    ap.add_argument("--check-sort-parity", action="store_true",
                    help="also compare trackkit.sort with sort.reference frame by frame on every workload")
    ap.add_argument("--json", default=None, help="write the records here (JSON list)")
    args = ap.parse_args(argv)

    names = [n.strip() for n in args.trackers.split(",") if n.strip()]
    unknown = [n for n in names if n not in adapter_names()]
    if unknown:
        ap.error(f"unknown tracker(s) {', '.join(unknown)}; choose from {', '.join(adapter_names())}")

    workloads: list[Workload] = []
    if not args.no_mot15:
        # ROOT is the data root holding mot15/, or a MOT-style dataset folder itself
        base = data_root(args.data)
        root = base / "mot15" if (base / "mot15").is_dir() else base
        seqs = [s.strip() for s in args.seqs.split(",")] if args.seqs else None
        workloads.append(Workload("mot15", load_mot_sequences(root, seqs)))
    for n in [int(s) for s in args.sizes.split(",") if s.strip()]:
        workloads.append(Workload(f"synthetic-{n}",
                                  {f"crowd-{n}": crowd_scene(n, args.synthetic_frames, seed=args.seed)}))

    skipped = {n: r for n in names if (r := check_import(n)) is not None}
    active = [n for n in names if n not in skipped]
    for n, reason in skipped.items():
        print(f"skipped {n}: {reason}", file=sys.stderr)

    revision = source_revision()
    clock = CLOCKS[args.clock]
    overhead = clock_overhead_ns(clock)
    print(f"clock {args.clock}: {overhead} ns per timed call subtracted", file=sys.stderr)
    results: dict[tuple[str, str], Timing] = {(n, w.name): Timing() for n in active for w in workloads}
    for w in workloads:
        print(f"[{w.name}] {len(w.sequences)} sequence(s), {w.frames} frames, "
              f"{w.detections / max(w.frames, 1):.1f} dets/frame", file=sys.stderr)
        for n in active:
            try:
                warm_up(n, w, args.warmup)
            except Exception as exc:  # noqa: BLE001
                results[(n, w.name)].error = f"{type(exc).__name__}: {exc}"
        for rep in range(args.repeat):
            for n in active:
                t = results[(n, w.name)]
                if t.error or t.truncated:  # a tracker over budget is timed once
                    continue
                gc.collect()
                try:
                    ns, rows, cut = run_pass(n, w.sequences, args.max_seconds, clock, overhead)
                except Exception as exc:  # noqa: BLE001
                    t.error = f"{type(exc).__name__}: {exc}"
                    continue
                t.passes.append(ns)
                t.out_rows.append(rows)
                t.truncated = cut
                print(f"  pass {rep + 1} {n:20s} {ns.sum() / max(len(ns), 1) / 1e3:10.1f} us/frame",
                      file=sys.stderr)

    records = []
    for w in workloads:
        best, best_rows = {}, {}
        for n in active:
            t = results[(n, w.name)]
            if t.passes:
                k = int(np.argmin([p.sum() / max(len(p), 1) for p in t.passes]))
                best[n], best_rows[n] = t.passes[k], t.out_rows[k]
        peers = {n: p.sum() / len(p) / 1e3 for n, p in best.items() if not n.startswith("trackkit.")}
        fastest = min(peers, key=peers.get) if peers else None
        for n in names:
            rec = {"tracker": n, "dataset": w.name, "us_per_frame": None, "frames": w.frames,
                   "ratio_to_fastest_peer": None, "fastest_peer": fastest,
                   "dets_per_frame": round(w.detections / max(w.frames, 1), 2),
                   "sequences": len(w.sequences), "version": package_version(n), "clock": args.clock,
                   "clock_overhead_ns": overhead, "revision": revision}
            if n in skipped:
                rec.update(status="skipped", reason=skipped[n])
            elif n not in best:
                rec.update(status="failed", reason=results[(n, w.name)].error)
            else:
                p = best[n]
                us = p.sum() / len(p) / 1e3
                rec.update(status="ok", us_per_frame=round(us, 2), frames=len(p),
                           ratio_to_fastest_peer=round(us / peers[fastest], 4) if fastest else None,
                           p50_us=round(float(np.percentile(p, 50)) / 1e3, 2),
                           p95_us=round(float(np.percentile(p, 95)) / 1e3, 2),
                           tracks_per_frame=round(best_rows[n] / max(len(p), 1), 2),
                           repeats=len(results[(n, w.name)].passes),
                           truncated=results[(n, w.name)].truncated)
            records.append(rec)

    print_table(records, [w.name for w in workloads], names)

    if args.check_sort_parity:
        if check_import("trackkit.sort") or check_import("sort.reference"):
            print("sort parity: trackkit.sort or sort.reference unavailable", file=sys.stderr)
        else:
            print("\ntrackkit.sort vs sort.reference, frame by frame:")
            for w in workloads:
                for r in sort_parity(w.sequences):
                    print(f"  {w.name:15s} {r['sequence']:16s} frames {r['frames']:5d}  identical "
                          f"{r['identical']!s:5s} max |box diff| {r['max_box_diff']:.2e}  "
                          f"same id partition {r['same_id_partition']}")
                    records.append({"check": "sort_parity", "dataset": w.name, **r})

    if args.json:
        from trackkit._atomic import atomic_write

        with atomic_write(args.json) as fh:
            json.dump(records, fh, indent=1)
    return 0


def print_table(records: list[dict], datasets: list[str], names: list[str]) -> None:
    """Trackers x datasets: ``us/frame (ratio to fastest peer)``."""
    cell = {(r["tracker"], r["dataset"]): r for r in records}
    width = 24
    print(f"{'tracker':20s}" + "".join(f"{d:>{width}s}" for d in datasets))
    for n in names:
        row = f"{n:20s}"
        for d in datasets:
            r = cell[(n, d)]
            if r["status"] != "ok":
                txt = r["status"]
            else:
                ratio = r["ratio_to_fastest_peer"]
                txt = f"{r['us_per_frame']:.1f} ({ratio:.3f}x)" if ratio is not None else f"{r['us_per_frame']:.1f}"
                txt += "*" if r.get("truncated") else ""
            row += f"{txt:>{width}s}"
        print(row)
    fastest = {d: cell[(names[0], d)]["fastest_peer"] for d in datasets} if names else {}
    print("us/frame (ratio to the fastest peer); fastest peer: "
          + ", ".join(f"{d}: {p}" for d, p in fastest.items()))
    if any(r.get("truncated") for r in records):
        print("* pass cut at the --max-seconds budget: timed on the first frames only, once")
    for r in records:
        if r["status"] != "ok" and r["dataset"] == datasets[0]:
            print(f"{r['tracker']}: {r['status']}: {r['reason']}")


if __name__ == "__main__":
    raise SystemExit(main())
