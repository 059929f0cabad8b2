"""An LMOT sweep over the MOT15 files: serial, a local process pool, and a Dask ``LocalCluster``
started here on loopback; checks the three give identical outputs and reports wall times.

    python benchmarks/sweep_dask.py --data ../shared/data/mot15 --workers 2 --json sweep_dask.json

The grid (12 points by default) is tracked on every sequence with ground truth, each point
evaluated, and selected by leave-one-sequence-out (``trackkit sweep``); the report gives the
cross-validated HOTA next to the best in-sample HOTA.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

DEFAULT_GRID = ["max_age=10,30", "min_hits=1,3", "high_thresh=0.5,0.6,0.7"]


def outputs(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.txt"))}


def _spin(n: int = 4_000_000) -> float:
    t0 = time.perf_counter()
    s = 0
    for i in range(n):
        s += i
    return time.perf_counter() - t0


def parallel_capacity(workers: int) -> float:
    """How many cores' worth this machine gives ``workers`` processes right now: a pure-Python loop
    alone vs ``workers`` copies at once (2.0 on an idle 2-core machine, ~1.0 on a saturated one)."""
    from concurrent.futures import ProcessPoolExecutor

    alone = _spin()
    with ProcessPoolExecutor(workers) as pool:
        together = list(pool.map(_spin, [4_000_000] * workers))
    return workers * alone / max(together)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=None, help="MOT15 root (default: TRACKKIT_DATA/mot15)")
    ap.add_argument("--grid", action="append", default=None, help=f"grid (default {' '.join(DEFAULT_GRID)})")
    ap.add_argument("--metric", default="HOTA", choices=("HOTA", "MOTA", "IDF1"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--modes", default="serial,pool,dask", help="comma-separated: serial, pool, dask")
    ap.add_argument("--json", default=None, help="write the numbers here")
    args = ap.parse_args(argv)

    from trackkit.batch import parse_grid, point_label, sweep_mot
    from trackkit.paths import data_root

    root = Path(args.data) if args.data else data_root() / "mot15"
    grid = parse_grid(args.grid or DEFAULT_GRID)
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    tmp = Path(tempfile.mkdtemp(prefix="sweep_dask_"))
    report: dict = {"grid": args.grid or DEFAULT_GRID, "metric": args.metric, "workers": args.workers,
                    "cpus": os.cpu_count(), "load_avg_1min_before": os.getloadavg()[0], "wall_s": {},
                    "task_cpu_s": {}, "parallel_capacity_cores": round(parallel_capacity(args.workers), 2)}
    print(f"parallel capacity now: {report['parallel_capacity_cores']} cores' worth for {args.workers} processes "
          f"(load average {report['load_avg_1min_before']:.1f})", flush=True)
    results = {}
    for mode in modes:
        kw: dict = {}
        cluster = client = None
        if mode == "serial":
            kw["workers"] = 1
        elif mode == "pool":
            kw["workers"] = args.workers
        elif mode == "dask":
            import dask
            from distributed import Client, LocalCluster

            # the workers' statistical profiler samples the task thread every 10 ms: off for timing
            dask.config.set({"distributed.worker.profile.enabled": False})
            cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None)
            client = Client(cluster)
            client.run(lambda: __import__("trackkit.batch"))  # warm the workers, as a long-lived cluster is
            kw["client"] = client
        else:
            ap.error(f"unknown mode {mode!r}")
        task_s = []
        t0 = time.perf_counter()
        res = sweep_mot(root, None, tmp / mode, "lmot", grid, args.metric, progress=False,
                        on_result=lambda r: task_s.append(r.seconds), **kw)  # noqa: B023
        wall = time.perf_counter() - t0
        if client is not None:
            client.close()
            cluster.close()
        results[mode] = res
        report["wall_s"][mode] = round(wall, 2)
        report["task_cpu_s"][mode] = round(sum(task_s), 2)
        print(f"{mode:>6}: {len(res.points)} points x {len(res.sequences)} sequences in {wall:.2f} s "
              f"(sum of task times {sum(task_s):.2f} s)", flush=True)
    first = modes[0]
    ref = outputs(tmp / first)
    report["identical_outputs"] = all(outputs(tmp / m) == ref for m in modes)
    report["identical_records"] = all(results[m].records() == results[first].records() for m in modes)
    r = results[first]
    report.update(points=len(r.points), sequences=r.sequences, files_per_run=len(ref),
                  cv_estimate=r.cv_estimate, in_sample=r.in_sample, chosen=r.points[r.best],
                  heldout={s: {"point": point_label(r.points[i]), "value": v} for s, (i, v) in r.heldout.items()},
                  load_avg_1min_after=os.getloadavg()[0])
    print(f"identical outputs across {', '.join(modes)}: {report['identical_outputs']} "
          f"({len(ref)} files each); records identical: {report['identical_records']}")
    print(f"{args.metric}: LOSO cross-validated {r.cv_estimate:.2f} vs best in-sample {r.in_sample:.2f} "
          f"({point_label(r.points[r.best])})")
    for s, (i, v) in r.heldout.items():
        print(f"  held out {s:<16} chosen on the others: {point_label(r.points[i])} -> {v:.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    return 0 if report["identical_outputs"] else 1


if __name__ == "__main__":
    sys.exit(main())
