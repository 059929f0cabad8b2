"""``trackkit priors generate``: POLG (or uninformative) object lists from KITTI ground truth.

Seed ``000_cfec5edbbe82154e.txt`` §IV-B1; generation in :mod:`trackkit.priors.polg`, file layout in
:mod:`trackkit.priors.io`. Every input is read and every list generated before anything is
written, and each file is written atomically, so an error leaves no partial output.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

from .._atomic import check_target, discard_temp, new_temp_dir
from ..errors import InputError
from ..io.kitti import read_kitti_labels
from ..priors.io import write_object_lists
from ..priors.polg import POLGConfig, generate_object_lists, uninformative_object_lists
from ._args import number

_FORMATS = ("csv", "json")


def register(sub) -> None:
    p = sub.add_parser("priors", help="external object lists (PC-Track priors): generate POLG lists",
                       description="Object lists as tracking priors (PC-Track, seed 000).")
    psub = p.add_subparsers(dest="priors_command", metavar="ACTION")
    g = psub.add_parser(
        "generate", help="pseudo object lists from KITTI labels (POLG, seed §IV-B1)",
        description="Perturb KITTI ground truth into object lists: Gaussian position/velocity/size noise "
                    "with std drawn from [0, noise] (position std = u * position-scale metres, velocity "
                    "u * velocity-scale m/frame, size relative), object drops, false positives, label "
                    "changes, delay. --kind noise writes lists with no information (random boxes, "
                    "same counts).")
    g.add_argument("--gt", required=True, metavar="LABELS",
                   help="a KITTI label file (then -o is a file) or a label folder / KITTI root with label/ "
                        "(then -o is a folder, one SEQ.csv or SEQ.json per sequence)")
    g.add_argument("-o", "--output", required=True, metavar="OUT", help="output file or folder")
    d = POLGConfig()
    g.add_argument("--noise", type=number(float, 0, 10), default=d.noise, help=f"noise level bound (default {d.noise})")
    g.add_argument("--drop", type=number(float, 0, 1), default=d.drop, help=f"object drop rate (default {d.drop})")
    g.add_argument("--fp", type=number(float, 0, 100), default=d.fp, help=f"false positives per object (default {d.fp})")
    g.add_argument("--label-change", type=number(float, 0, 1), default=d.label_change,
                   help=f"label change rate (default {d.label_change})")
    g.add_argument("--delay", type=number(int, 0, 100_000), default=d.delay, help="frames between stamp and arrival (default 0)")
    g.add_argument("--period", type=number(int, 1, 100_000), default=d.period, help="a list every K frames (default 1)")
    g.add_argument("--seed", type=number(int, 0, 2**63 - 1), default=d.seed, help="random seed (default 0)")
    g.add_argument("--position-scale", type=number(float, 0, 1e4), default=d.position_scale,
                   help=f"metres of position std per unit of noise (default {d.position_scale})")
    g.add_argument("--velocity-scale", type=number(float, 0, 1e4), default=d.velocity_scale,
                   help=f"m/frame of velocity std per unit of noise (default {d.velocity_scale})")
    g.add_argument("--classes", default=None,
                   help="comma-separated label types to keep (default all but DontCare)")
    g.add_argument("--seqs", default=None, help="comma-separated sequences (folder mode)")
    g.add_argument("--format", choices=_FORMATS, default=None,
                   help="output format (default: the -o extension, else csv)")
    g.add_argument("--kind", choices=("polg", "noise"), default="polg",
                   help="polg (default) or noise: lists with no information")
    g.set_defaults(func=run_generate)
    p.set_defaults(func=lambda args: _usage(p))


def _usage(parser: argparse.ArgumentParser) -> int:
    parser.print_help()
    return 2


def _label_jobs(src: Path, out: Path, fmt: str | None, seqs: str | None) -> list[tuple[str, Path, Path]]:
    """``(sequence, label file, output file)`` for a label file or folder."""
    if src.is_file():
        if seqs:
            raise InputError("--seqs is for a label folder", field="--seqs")
        suffix = out.suffix.lower().lstrip(".")
        if suffix not in _FORMATS:
            raise InputError("with one label file, -o must be a .csv or .json file", path=out, field="-o")
        if fmt and fmt != suffix:
            raise InputError(f"--format {fmt} disagrees with the extension of {out.name}", field="--format")
        return [(src.stem, src, out)]
    if not src.is_dir():
        raise InputError("label file or folder not found", path=src, field="--gt")
    folder = src / "label" if (src / "label").is_dir() else src
    found = {p.stem: p for p in sorted(folder.glob("*.txt"))}
    if seqs:
        wanted = [s.strip() for s in seqs.split(",") if s.strip()]
        missing = [s for s in wanted if s not in found]
        if missing:
            raise InputError(f"no label file for sequence(s) {', '.join(missing)}", path=folder,
                             field="--seqs")
        found = {s: found[s] for s in wanted}
    if not found:
        raise InputError("no label files (*.txt)", path=folder, field="--gt")
    if out.suffix.lower() in (".csv", ".json", ".txt"):
        raise InputError("with a label folder, -o must be a folder", path=out, field="-o")
    ext = fmt or "csv"
    return [(seq, path, out / f"{seq}.{ext}") for seq, path in found.items()]


def run_generate(args: argparse.Namespace) -> int:
    config = POLGConfig(noise=args.noise, drop=args.drop, fp=args.fp, label_change=args.label_change,
                        delay=args.delay, period=args.period, seed=args.seed,
                        position_scale=args.position_scale, velocity_scale=args.velocity_scale)
    classes = [c.strip() for c in args.classes.split(",") if c.strip()] if args.classes else None
    make = generate_object_lists if args.kind == "polg" else uninformative_object_lists
    jobs = _label_jobs(Path(args.gt), Path(args.output), args.format, args.seqs)
    for _, _, dest in jobs:
        check_target(dest)
    # read and generate everything first: a bad label file or setting writes nothing
    streams = [(seq, dest, make(read_kitti_labels(path), config, classes=classes, key=seq))
               for seq, path, dest in jobs]
    if len(streams) == 1:
        seq, dest, stream = streams[0]
        n = write_object_lists(dest, stream)
        print(f"{seq}: {len(stream)} {args.kind} lists, {n} objects -> {dest}")
        return 0
    # several files: written into a staging folder beside OUT, moved in only when all were written
    out = Path(args.output)
    stage = new_temp_dir(out)
    try:
        counts = [write_object_lists(stage / dest.name, stream, fmt=dest.suffix.lstrip(".")) for _, dest, stream
                  in streams]
        out.mkdir(parents=True, exist_ok=True)
        for (seq, dest, stream), n in zip(streams, counts):
            os.replace(stage / dest.name, dest)
            print(f"{seq}: {len(stream)} {args.kind} lists, {n} objects -> {dest}")
    finally:
        discard_temp(stage)
    return 0
