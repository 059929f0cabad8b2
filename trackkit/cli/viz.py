"""``trackkit viz``: draw tracks of a MOT result file on frames or a video, or 3D tracks in bird's-eye view.

Examples::

    trackkit viz result.txt --video in.mp4 -o overlay.mp4          # video out
    trackkit viz result.txt --frames seq/img1 -o overlay_frames/   # PNG frames out
    trackkit viz kitti_result.txt --bev -o bev/                    # KITTI tracking file, BEV PNGs
    trackkit viz 0000.txt --bev --priors priors/0000.csv -o bev/   # ... with the object lists (priors)
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .._atomic import check_target
from ..errors import InputError
from ..viz.overlay import MAX_THICKNESS
from ._args import number

if TYPE_CHECKING:
    from ..priors.objects import ObjectListStream
    from ..viz.bev import BevPriors

VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov")


def register(sub) -> None:
    p = sub.add_parser("viz", help="draw tracks on frames / video, or 3D boxes in BEV",
                       description=__doc__.splitlines()[0])
    p.add_argument("result", type=Path, help="MOT result file (frame,id,x,y,w,h,score,...) or, with --bev, "
                                            "a KITTI tracking label/result file")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--video", type=Path, help="input video")
    src.add_argument("--frames", type=Path, help="input frames directory")
    p.add_argument("-o", "--output", type=Path, required=True,
                   help=f"video file ({', '.join(VIDEO_SUFFIXES)}) or a directory for PNG frames")
    p.add_argument("--trail", type=number(int, 0, 10_000), default=30, help="trail length in frames (0: none)")
    p.add_argument("--thickness", type=number(int, 1, MAX_THICKNESS), default=2,
                   help=f"line thickness in pixels, 1 .. {MAX_THICKNESS} (default 2)")
    p.add_argument("--score", action="store_true", help="print the score next to the id")
    p.add_argument("--fps", type=number(float, 0, 1000, lo_open=True), default=None, help="output video fps (default: the input's, else 30)")
    p.add_argument("--bev", action="store_true", help="bird's-eye view of 3D boxes (KITTI tracking file)")
    p.add_argument("--bev-frame", choices=("camera", "lidar"), default="camera",
                   help="coordinate frame of the 3D boxes (KITTI files: camera)")
    p.add_argument("--range", type=number(float, -1e4, 1e4), nargs=4, metavar=("FWD_MIN", "FWD_MAX", "LAT_MIN", "LAT_MAX"),
                   default=None, help="BEV window in metres (default: fitted to every box of the file, "
                                      "5 m margin, the same for all frames)")
    p.add_argument("--priors", type=Path, default=None, metavar="LISTS",
                   help="with --bev: also draw external object lists (PC-Track priors), the list usable at "
                        "each frame (latest arrived, propagated), as dashed grey boxes with a sigma circle; "
                        "an object-list file (.csv / .json) or a priors folder holding RESULT_STEM.csv/.json")
    p.add_argument("--ppm", type=number(float, 0, 1000, lo_open=True), default=8.0, help="BEV pixels per metre (lowered by the automatic range "
                                                        "to keep the image within 1000 px)")
    p.set_defaults(func=run)


def _sink(out: Path, fps: float):
    """A writer of ``(frame, image)`` pairs: a video file or a PNG directory."""
    from ..io.video import VideoWriter, write_frames

    if out.suffix.lower() in VIDEO_SUFFIXES:
        check_target(out)

        def write(pairs) -> int:
            with VideoWriter(out, fps=fps) as w:
                for _, img in pairs:
                    w.write(img)
                return w.frames
        return write
    if out.suffix:
        raise InputError(f"output must be a video ({', '.join(VIDEO_SUFFIXES)}) or a directory", path=out,
                         field="output")
    return lambda pairs: write_frames(out, pairs)


def run(args: argparse.Namespace) -> int:
    if args.priors is not None and not args.bev:
        raise InputError("object lists are drawn in the bird's-eye view only: add --bev", field="--priors")
    if args.bev:
        return _run_bev(args)
    from ..io.mot import read_mot
    from ..io.video import open_frames
    from ..viz.overlay import render_tracks

    source = args.video or args.frames
    if source is None:
        raise InputError("give --video or --frames to draw on (or --bev for 3D results)", field="source")
    table = read_mot(args.result, kind="result")
    frames = open_frames(source)
    n = _sink(args.output, args.fps or frames.fps)(
        render_tracks(frames, table, trail=args.trail, thickness=args.thickness, show_score=args.score))
    print(f"{n} frames -> {args.output}")
    return 0


def _read_priors(path: Path, result: Path, frame: str) -> ObjectListStream:
    """The object-list stream of ``path``: a file, or a priors folder's ``RESULT_STEM.csv`` / ``.json``
    (the layout of ``trackkit track --priors``); its frame must be the boxes' ``frame``."""
    from ..priors.io import read_object_lists, read_priors_root

    stream = read_priors_root(path, result.stem) if path.is_dir() else read_object_lists(path)
    if stream.frame != frame:
        raise InputError(f"the object lists are in the {stream.frame} frame, the boxes in the {frame} frame "
                         "(--bev-frame)", path=path, field="frame")
    return stream


def _priors_at(stream: ObjectListStream, frames: range) -> dict[int, BevPriors]:
    """Per frame the list ``stream.at(t)`` as :class:`BevPriors` with its note; frames before the
    first arrival get no priors (and a note saying so)."""
    from ..viz.bev import BevPriors

    out = {}
    for t in frames:
        if stream.latest(t) is None:
            out[t] = BevPriors(np.zeros((0, 7)), np.zeros(0), "priors: none arrived yet")
            continue
        lst = stream.at(t)
        n, age = len(lst), lst.age
        note = f"priors: {n} object{'' if n == 1 else 's'}, age {age} frame{'' if age == 1 else 's'}"
        out[t] = BevPriors(lst.boxes3d, lst.sigma, note)
    return out


def _run_bev(args: argparse.Namespace) -> int:
    from ..io.kitti import read_kitti_labels
    from ..viz.bev import BevView, draw_bev

    # every input is read (and checked) before the sink exists: a bad file leaves no output
    table = read_kitti_labels(args.result)
    table = table.subset(table.ids >= 0)  # DontCare rows have no box to draw
    stream = None if args.priors is None else _read_priors(args.priors, args.result, args.bev_frame)
    by_frame = table.by_frame()
    first, last = (min(by_frame), max(by_frame)) if by_frame else (0, -1)
    if by_frame:  # one PNG per frame: a far-away frame number is an error, not 10^5 images (issue 17 case 2)
        from ..io.mot import check_span

        check_span(len(by_frame), first, last, table.path, int(by_frame[last].lines[0]))
    priors = {} if stream is None else _priors_at(stream, range(first, last + 1))
    if args.range is None:
        drawn = [p for p in priors.values() if len(p)]
        boxes = np.vstack([table.boxes3d, *(p.boxes3d for p in drawn)])
        circles = np.vstack([np.zeros((0, 2)), *(p.extent(args.bev_frame) for p in drawn)])
        view = BevView.fit(boxes, args.bev_frame, pixels_per_metre=args.ppm, points=circles)
    else:
        fmin, fmax, lmin, lmax = args.range
        if not (fmin < fmax and lmin < lmax):
            raise InputError(f"expected FWD_MIN < FWD_MAX and LAT_MIN < LAT_MAX, got {args.range}", field="--range")
        try:
            view = BevView(forward=(fmin, fmax), lateral=(lmin, lmax), pixels_per_metre=args.ppm)
        except InputError as exc:
            raise InputError(exc.message, field="--range / --ppm") from None

    def pairs():
        for f in range(first, last + 1):
            part = by_frame.get(f)
            boxes = np.zeros((0, 7)) if part is None else part.boxes3d
            ids = np.zeros(0, np.int64) if part is None else part.ids
            types = None if part is None else part.types
            yield f, draw_bev(boxes, ids, frame=args.bev_frame, view=view, thickness=args.thickness,
                              classes=types, title=f"frame {f}", priors=priors.get(f))

    n = _sink(args.output, args.fps or 10.0)(pairs())
    print(f"{n} BEV frames -> {args.output}")
    return 0
