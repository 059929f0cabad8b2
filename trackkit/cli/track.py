"""``trackkit track``: detections (file, sequence folder, dataset root, video) -> tracks."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .._atomic import check_target
from ..errors import InputError
from ..io.mot import check_mot_scan, find_sequences, scan_mot
from ..trackers import available_trackers, make_tracker
from ..trackers.run import track_mot_stream


def parse_settings(items: list[str] | None) -> dict[str, str]:
    """``["key=value", ...]`` -> dict (values stay strings; the config dataclass types them)."""
    out: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise InputError(f"expected key=value, got {item!r}", field="--set")
        out[key.strip()] = value.strip()
    return out


class _HelpSettings(argparse.Action):
    """``--help-settings [TRACKER]``: print the tracker's settings (:mod:`trackkit.trackers.settings`), exit."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from ..trackers.settings import describe_tracker

        name = values or getattr(namespace, "tracker", None)
        if not name:
            name = "lmot3d" if getattr(namespace, "format", "mot") == "kitti" else "lmot"
        try:
            print(describe_tracker(name, getattr(namespace, "preset", None)))
        except InputError as exc:
            parser.exit(1, f"trackkit track: error: {exc}\n")
        parser.exit(0)


def register(sub) -> None:
    p = sub.add_parser(
        "track", help="track detections from a MOT file, a dataset root, or a video",
        description="Track MOTChallenge detection files (one file, a sequence folder with det.txt or "
                    "det/det.txt, or a dataset root: one output file per sequence), KITTI detection "
                    "files (--format kitti), or frames/video through a detector (--video/--frames).")
    p.add_argument("dets", nargs="?", help="detection file, sequence folder or dataset root")
    p.add_argument("-o", "--output", required=True,
                   help="output file (single input file) or folder (one <SEQ>.txt per sequence)")
    p.add_argument("--tracker", default=None,
                   help=f"tracker name ({', '.join(available_trackers())}); default lmot (lmot3d for kitti)")
    p.add_argument("--set", dest="settings", action="append", metavar="KEY=VALUE",
                   help="override a tracker config field, e.g. --set max_age=10 (repeatable)")
    p.add_argument("--preset", default=None, metavar="NAME|FILE",
                   help="start from a config preset instead of the defaults: a named preset (paper; 2D "
                        "trackers) or a preset file written by `trackkit sweep` (--format kitti: the per-class "
                        "KITTI preset file a KITTI sweep writes; --set values apply on top)")
    p.add_argument("--help-settings", nargs="?", const="", default=None, metavar="TRACKER",
                   action=_HelpSettings,
                   help="list the settings of TRACKER (or of --tracker given before it) with defaults and exit")
    p.add_argument("--format", choices=("mot", "kitti"), default="mot", help="input format (default mot)")
    p.add_argument("--seqs", help="comma-separated sequence names to track (dataset root mode)")
    p.add_argument("--classes", default=None, help="KITTI classes to track (default Car,Pedestrian,Cyclist)")
    p.add_argument("--batch", action="store_true",
                   help="KITTI root: track each class's sequences side by side (same results, faster)")
    p.add_argument("--priors", default=None, metavar="PRIORS_ROOT",
                   help="KITTI: folder of object lists SEQ.csv / SEQ.json used as priors (implies --tracker pctrack)")
    p.add_argument("--prior-mode", default=None, choices=("motion", "appearance", "unified"),
                   help="prior-conditioned association mode (pctrack; default unified)")
    p.add_argument("--allow-empty", action="store_true",
                   help="accept detection files without rows (default: an error, usually a wrong file)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    try:
        from ..detectors.pipeline import add_detector_arguments
    except ImportError:
        add_detector_arguments = None
    if add_detector_arguments is not None:
        add_detector_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    settings = parse_settings(args.settings)
    if args.preset:
        _check_preset_format(args.preset, args.format)
        if args.format != "kitti":
            settings["preset"] = args.preset
    progress = not args.no_progress and sys.stderr.isatty()
    if getattr(args, "video", None) or getattr(args, "frames", None):
        if args.preset and args.format == "kitti":
            raise InputError("--preset with --format kitti is for KITTI detection files, not --video / --frames",
                             field="--preset")
        from ..detectors.pipeline import run_detector_tracking

        return int(run_detector_tracking(args) or 0)
    if not args.dets:
        raise InputError("give a detection file or folder (or --video / --frames)", field="DETS")
    if args.batch and args.format != "kitti":
        raise InputError("--batch is for KITTI roots (--format kitti)", field="--batch")
    if (getattr(args, "priors", None) or getattr(args, "prior_mode", None)) and args.format != "kitti":
        raise InputError("object-list priors (and --prior-mode) are for KITTI input only (--format kitti)", field="--priors")
    if args.format == "kitti":
        return _run_kitti(args, settings, progress)
    name = args.tracker or "lmot"
    src = Path(args.dets)
    out = Path(args.output)
    if not src.exists():
        raise InputError("detection file or folder not found", path=src, field="DETS")
    if src.is_file():
        jobs = [(src, out, None)]
    else:
        seqs = find_sequences(src)
        seqs = {k: v for k, v in seqs.items() if v.det is not None}
        if args.seqs:
            wanted = [s.strip() for s in args.seqs.split(",") if s.strip()]
            missing = [s for s in wanted if s not in seqs]
            if missing:
                raise InputError(f"no detections for sequence(s) {', '.join(missing)}", path=src)
            seqs = {k: seqs[k] for k in wanted}
        if not seqs:
            raise InputError("no sequences with det.txt or det/det.txt found", path=src)
        single = len(seqs) == 1 and next(iter(seqs.values())).folder == src
        if out.suffix == ".txt" and not single:
            raise InputError("with several sequences, -o must be a folder", path=out)
        jobs = [(sf.det, out if single and out.suffix == ".txt" else out / f"{seq}.txt", sf.length)
                for seq, sf in seqs.items()]
    tracker = make_tracker(name, **settings)
    # validate every input and output path before writing any output
    for _, dest, _ in jobs:
        check_target(dest)
    scans = []
    for det, _, last in jobs:
        scans.append(scan_mot(det, "det"))  # a streaming validating pass: no table held (issue 17 case 8)
        # empty file, rows beyond seqLength, a far-away frame number: errors before any output
        check_mot_scan(scans[-1], last, args.allow_empty)
    for (det, dest, last), scan in zip(jobs, scans):
        res = track_mot_stream(tracker, det, dest, progress=progress, last_frame=last, scan=scan)
        print(f"{det} -> {dest}: {res.rows} track boxes, {res.tracks} tracks")
    return 0


def _check_preset_format(preset: str, fmt: str) -> None:
    """Refuse a ``--preset`` that cannot mean anything for ``--format fmt``: a named preset (or a 2D
    preset file) for KITTI input, whose classes start from their KITTI presets; a per-class KITTI
    preset file for MOT input."""
    from ..trackers import is_kitti_preset, is_preset_file, read_preset_file

    if not is_preset_file(preset):
        if fmt == "kitti":
            raise InputError(f"--format kitti takes a KITTI preset file (written by `trackkit sweep --format "
                             f"kitti`), not the named preset {preset!r}: each class starts from its KITTI preset",
                             field="--preset")
        return
    try:
        spec = read_preset_file(preset)
    except InputError:
        return  # the loader reports the bad file with its own message
    if fmt == "kitti" and spec.get("base") not in ("kitti", None):
        raise InputError(f"--format kitti takes a per-class KITTI preset file (base 'kitti', written by "
                         f"`trackkit sweep --format kitti`); this one has base {spec.get('base')!r}, a 2D "
                         f"preset for tracker {spec.get('tracker')!r}", path=preset, field="--preset")
    if fmt != "kitti" and is_kitti_preset(spec):
        raise InputError("a per-class KITTI preset file (base 'kitti', Class.key settings) needs --format kitti",
                         path=preset, field="--preset")


def _run_kitti(args: argparse.Namespace, settings: dict[str, str], progress: bool) -> int:
    try:
        from ..trackers.kitti_run import track_kitti_path
    except ImportError as exc:  # pragma: no cover - depends on the 3D module
        raise InputError(f"KITTI tracking is not available: {exc}", field="--format") from None
    classes = [c.strip() for c in (args.classes or "Car,Pedestrian,Cyclist").split(",") if c.strip()]
    seqs = [s.strip() for s in args.seqs.split(",")] if args.seqs else None
    priors = getattr(args, "priors", None)
    prior_mode = getattr(args, "prior_mode", None)
    tracker = args.tracker or ("pctrack" if priors or prior_mode else "lmot3d")
    if prior_mode:
        settings = {**settings, "prior_mode": prior_mode}
    if args.preset:  # the preset file's settings under the explicit --set values, as `trackkit batch`
        from ..trackers.kitti_run import kitti_preset_settings

        settings = {**kitti_preset_settings(args.preset, tracker), **settings}
    if not args.allow_empty:
        _refuse_empty_kitti(Path(args.dets), classes, seqs)
    return int(track_kitti_path(args.dets, args.output, tracker=tracker,
                                classes=classes, seqs=seqs, settings=settings, progress=progress,
                                batch=args.batch, priors=priors) or 0)


def _has_rows(path: Path) -> bool:
    """Whether a detection file has a data line (not blank, not ``#``); stops at the first one."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return any(line.strip() and not line.lstrip().startswith("#") for line in fh)
    except OSError:
        return True  # unreadable: the reader reports it with its own message


def _refuse_empty_kitti(src: Path, classes: list[str], seqs: list[str] | None) -> None:
    """The MOT rule for KITTI input: a detection file without rows is an error unless --allow-empty
    (usually a wrong or truncated file; issue 17 case 9). Checked for every file before any output."""
    if src.is_file():
        files = [src]
    elif src.is_dir() and any((src / f"pointrcnn_{c}").is_dir() for c in classes):
        files = [f for c in classes for f in sorted((src / f"pointrcnn_{c}").glob("*.txt"))
                 if seqs is None or f.stem in seqs]
    elif src.is_dir():
        files = [f for f in sorted(src.glob("*.txt")) if seqs is None or f.stem in seqs]
    else:
        return
    for f in files:
        if not _has_rows(f):
            raise InputError("no detection rows (empty file); pass --allow-empty to track it anyway", path=f)
