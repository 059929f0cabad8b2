"""``trackkit batch``: track every sequence of a dataset root in parallel (process pool or Dask).

One task per sequence (MOT) or per sequence x class (KITTI); the output files are byte-identical
to ``trackkit track ROOT -o OUTDIR`` run serially, each written atomically. A failing sequence is
reported on stderr and the other sequences' files are still written; the exit status is 1 when some
sequences failed, 2 (``EXIT_FAULT``, as for any bad input) when every one failed.
``--side-by-side``: one task per group of sequences (``--groups G``, default one per worker), each
group tracked side by side by one tracker (:mod:`trackkit.trackers.batched`), the same files.
``--priors PRIORS_ROOT`` (KITTI, pctrack): each task reads its sequence's object-list file where it
runs and tracks as ``trackkit track --priors`` does; a sequence whose file is missing or bad fails
alone, as a sequence with a bad detection file does.
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..errors import InputError
from . import EXIT_FAULT
from ._args import number

PRIORS_HELP = ("KITTI (--format kitti) with a tracker that takes priors (pctrack, the default with "
               "--priors): folder of object lists <SEQ>.csv / <SEQ>.json (`trackkit priors generate`), "
               "each sequence tracked with its lists as `trackkit track --priors` tracks it (the same files). "
               "Each task reads its sequence's file where it runs. A sequence without its file, or with "
               "a bad one, is never tracked without priors: it fails with the file:line: field error of "
               "`trackkit track --priors` and is reported like any failing sequence, the others are "
               "written. Not with --format mot or --side-by-side")


def add_engine_arguments(p: argparse.ArgumentParser) -> None:
    """``--workers`` / ``--scheduler`` / ``--progress`` (shared by batch and sweep)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=number(int, 1, 1024), default=None, metavar="N",
                   help="local worker processes (default: one per core; 1 = serial, in this process)")
    g.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the tasks on a Dask distributed scheduler (pip install 'trackkit[dist]')")
    b = p.add_mutually_exclusive_group()
    b.add_argument("--progress", dest="progress", action="store_true", default=None,
                   help="progress bar over tasks (default: only when stderr is a terminal)")
    b.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def register(sub) -> None:
    p = sub.add_parser(
        "batch", help="track every sequence of a dataset root in parallel (process pool or Dask)",
        description="Track every sequence of a MOT dataset root (one task per sequence) or of a KITTI root "
                    "(--format kitti: one task per sequence and class) on a local process pool or a Dask "
                    "scheduler. Outputs are byte-identical to `trackkit track ROOT -o OUTDIR`; each file is "
                    "written atomically. A failing sequence is reported and the others are still written. "
                    "Exit status: 0 all written, 1 some sequences failed, 2 every sequence failed (or bad "
                    "arguments).")
    p.add_argument("root", help="dataset root (MOT: <SEQ>/det.txt or <SEQ>/det/det.txt; KITTI: pointrcnn_<Class>/)")
    p.add_argument("-o", "--output", required=True, help="output folder (one <SEQ>.txt per sequence)")
    p.add_argument("--tracker", default=None,
                   help="tracker name (default lmot; lmot3d for kitti, pctrack with --priors)")
    p.add_argument("--format", choices=("mot", "kitti"), default="mot", help="input format (default mot)")
    p.add_argument("--set", dest="settings", action="append", metavar="KEY=VALUE",
                   help="override a tracker config field (repeatable; KITTI: Class.key=value for one class)")
    p.add_argument("--preset", default=None, metavar="NAME|FILE",
                   help="start from a named preset (paper) or a preset file written by `trackkit sweep`")
    p.add_argument("--priors", default=None, metavar="PRIORS_ROOT", help=PRIORS_HELP)
    p.add_argument("--seqs", help="comma-separated sequence names (default: all)")
    p.add_argument("--classes", default=None, help="KITTI classes (default Car,Pedestrian,Cyclist)")
    p.add_argument("--allow-empty", action="store_true", help="accept detection files without rows")
    p.add_argument("--side-by-side", action="store_true",
                   help="track the sequences side by side, one tracker per group of sequences (step t of "
                        "every sequence as one frame): same files, faster on small frames (sort, lmot, and "
                        "the 3D trackers with --format kitti; refused for trackers with scene-wide state "
                        "such as amf and camera-motion compensation)")
    p.add_argument("--groups", type=number(int, 1, 1024), default=None, metavar="G",
                   help="with --side-by-side: split the sequences into G groups, one task each (default: "
                        "--workers N, else one per core)")
    add_engine_arguments(p)
    p.set_defaults(func=run)


def preset_settings(tracker: str, preset: str | None, settings: dict[str, str], kitti: bool) -> tuple[str | None, dict]:
    """Split ``--preset``: a MOT tracker takes it as is (named preset or file); for KITTI a preset
    file's settings become ``--set`` values (explicit ``--set`` wins)."""
    if not preset or not kitti:
        return preset, settings
    from ..trackers.kitti_run import kitti_preset_settings

    return None, {**kitti_preset_settings(preset, tracker), **settings}


def run(args: argparse.Namespace) -> int:
    from ..batch import (
        clean_stale_temps,
        expand_side_by_side,
        kitti_root_tasks,
        mot_tasks,
        run_tasks,
        side_by_side_tasks,
        write_kitti_sequence,
    )
    from .track import parse_settings

    settings = parse_settings(args.settings)
    root, out = Path(args.root), Path(args.output)
    if not root.is_dir():
        raise InputError("dataset root is not a folder", path=root)
    if out.suffix == ".txt" or out.is_file():
        raise InputError("-o must be a folder (one <SEQ>.txt per sequence)", path=out)
    seqs = [s.strip() for s in args.seqs.split(",") if s.strip()] if args.seqs else None
    kitti = args.format == "kitti"
    priors = getattr(args, "priors", None)
    side_by_side = getattr(args, "side_by_side", False)
    check_priors_option(priors, kitti)
    if priors is not None and side_by_side:
        raise InputError("cannot be combined with --side-by-side (pctrack tracks each sequence alone)",
                         field="--priors")
    tracker = args.tracker or (("pctrack" if priors is not None else "lmot3d") if kitti else "lmot")
    preset, settings = preset_settings(tracker, args.preset, settings, kitti)
    kitti_files = False
    if kitti:
        classes = [c.strip() for c in (args.classes or "Car,Pedestrian,Cyclist").split(",") if c.strip()]
        if any((root / f"pointrcnn_{c}").is_dir() for c in classes):
            tasks, seqs, present = kitti_root_tasks(root, tracker, classes, settings, seqs, priors=priors)
        else:  # a folder of multi-class detection files: one task per file, written by the task
            tasks, present = _kitti_file_tasks(root, out, tracker, classes, settings, seqs, priors), classes
            kitti, kitti_files = False, True
        _check_kitti_tracker(tracker, present, settings, priors is not None)
    else:
        tasks = mot_tasks(root, out, tracker, settings, preset, seqs, args.allow_empty)
        _check_mot_tracker(tracker, preset, settings)
    if side_by_side:
        if kitti_files:
            raise InputError("--side-by-side takes MOT roots and KITTI roots with pointrcnn_<Class>/ folders",
                             path=root, field="--side-by-side")
        _check_side_by_side(tracker, preset, settings, kitti, present if kitti else None)
    elif args.groups is not None:
        raise InputError("--groups goes with --side-by-side", field="--groups")
    out.mkdir(parents=True, exist_ok=True)
    if side_by_side:
        groups = side_by_side_tasks(tasks, args.groups or args.workers or os.cpu_count() or 1)
        workers = args.workers if args.workers is not None else (None if args.scheduler else len(groups))
        results = expand_side_by_side(groups, run_tasks(groups, workers=workers, scheduler=args.scheduler,
                                                        progress=args.progress, desc="batch"))
    else:
        results = run_tasks(tasks, workers=args.workers, scheduler=args.scheduler, progress=args.progress,
                            desc="batch")
    failed = 0
    if kitti:
        for seq in seqs:
            parts = [results[f"{seq}/{c}"] for c in present]
            bad = [r for r in parts if not r.ok]
            if bad:
                failed += 1
                for r in bad:
                    print(f"trackkit batch: error: {r.key}: {r.error}", file=sys.stderr)
                continue
            n = write_kitti_sequence(out / f"{seq}.txt", [r.value for r in parts])
            print(f"{root / seq} -> {out / (seq + '.txt')}: {n} track boxes")
    else:
        clean_stale_temps(t.kwargs["out"] for t in tasks)
        for t in tasks:
            r = results[t.key]
            if r.ok:
                tail = "" if kitti_files else f", {r.value['tracks']} tracks"
                print(f"{t.kwargs['det']} -> {r.value['out']}: {r.value['rows']} track boxes{tail}")
            else:
                failed += 1
                print(f"trackkit batch: error: {t.key}: {r.error}", file=sys.stderr)
    if failed:
        total = len(seqs) if kitti else len(tasks)
        if failed == total:
            print(f"trackkit batch: all {total} sequence(s) failed; nothing was written", file=sys.stderr)
            return EXIT_FAULT
        print(f"trackkit batch: {failed} of {total} sequence(s) failed; the others were written",
              file=sys.stderr)
        return 1
    return 0


def _kitti_file_tasks(root: Path, out: Path, tracker: str, classes: list[str], settings: dict,
                      seqs: list[str] | None, priors: str | None = None) -> list:
    from ..batch import Task, kitti_file_task
    from ..io.kitti import KITTI_CLASSES

    for c in classes:
        if c not in KITTI_CLASSES:
            raise InputError(f"unknown KITTI class {c!r}; choose from {', '.join(KITTI_CLASSES)}", field="--classes")
    files = sorted(root.glob("*.txt"))
    if seqs is not None:
        files = [f for f in files if f.stem in set(seqs)]
    if not files:
        raise InputError("no detection files (*.txt) or pointrcnn_<Class>/ folders", path=root)
    extra = {} if priors is None else {"priors": str(priors)}
    return [Task(f.stem, kitti_file_task, {"tracker": tracker, "det": str(f), "out": str(out / f.name),
                                           "classes": classes, "settings": settings, **extra}) for f in files]


def _check_mot_tracker(tracker: str, preset: str | None, settings: dict) -> None:
    """Fail fast (before any task) on an unknown tracker, preset or setting."""
    from ..trackers import make_tracker

    make_tracker(tracker, preset=preset, **settings)


def _check_side_by_side(tracker: str, preset: str | None, settings: dict, kitti: bool,
                        classes: list[str] | None) -> None:
    """Fail fast when the tracker cannot track sequences side by side (scene-wide state)."""
    from ..trackers.batched import check_side_by_side

    if kitti:
        from ..trackers.kitti_run import _factory

        make = _factory(tracker, settings)
        for c in classes or []:
            check_side_by_side(make(c))
    else:
        from ..trackers import make_tracker

        check_side_by_side(make_tracker(tracker, preset=preset, **settings))


def check_priors_option(priors: str | None, kitti: bool) -> None:
    """``--priors``: KITTI input only, and an existing folder (one error before any task, rather
    than every sequence failing on the same wrong path)."""
    if priors is None:
        return
    if not kitti:
        raise InputError("object-list priors are for KITTI input only (--format kitti)", field="--priors")
    if not Path(priors).is_dir():
        raise InputError("priors folder not found (a folder of <SEQ>.csv / <SEQ>.json object lists)",
                         path=priors, field="--priors")


def _check_kitti_tracker(tracker: str, classes: list[str], settings: dict, priors: bool = False) -> None:
    """Fail fast on an unknown tracker or setting, and (``priors``) on a tracker that takes no priors."""
    from ..trackers.kitti_run import _factory

    make = _factory(tracker, settings)
    for c in classes:
        tr = make(c)
        if priors and not hasattr(tr, "set_priors"):
            raise InputError(f"tracker {tracker!r} takes no priors (use pctrack)", field="--priors")
