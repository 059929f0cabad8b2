"""Video -> detector -> tracker: :func:`track_video` and the ``trackkit track --video/--frames`` options.

``trackkit track --video IN | --frames DIR --detector KIND [--model PATH] -o OUT.txt`` runs a
detector (:mod:`trackkit.detectors.registry`) on every frame, feeds the detections to a tracker
(``trackkit.trackers.make_tracker``) and writes MOT result rows atomically. The lead's
``trackkit/cli/track.py`` calls :func:`add_detector_arguments` and, when ``--video``/``--frames``
is given, :func:`run_detector_tracking`.
"""
from __future__ import annotations

import argparse
import json
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..core import Detections, Tracks
from ..errors import InputError

__all__ = [
    "add_detector_arguments",
    "detect_frames",
    "parse_detector_options",
    "run_detector_tracking",
    "track_mot_frames",
    "track_video",
]


def detect_frames(source: Any, detector: Any, batch_size: int = 1) -> Iterator[tuple[int, Detections]]:
    """``(frame_number, Detections)`` for every frame of ``source`` (path or ``(frame, image)`` pairs)."""
    from ..io.video import iter_frames

    frames: Iterable[tuple[int, np.ndarray]] = iter_frames(source) if isinstance(source, (str, Path)) else source
    if batch_size <= 1:
        for num, img in frames:
            yield num, detector(img)
        return
    nums: list[int] = []
    imgs: list[np.ndarray] = []
    for num, img in frames:
        nums.append(num)
        imgs.append(img)
        if len(imgs) == batch_size:
            yield from zip(nums, detector(imgs))
            nums, imgs = [], []
    if imgs:
        yield from zip(nums, detector(imgs))


def track_video(source: Any, detector: Any, tracker: Any, progress: bool | None = None,
                batch_size: int = 1, reid: Any = None,
                frames_to_tracker: bool | None = None) -> list[tuple[int, Tracks]]:
    """Detect and track every frame of a video file or frames directory.

    Args:
        source: video path, image directory, or an iterable of ``(frame_number, BGR image)``.
        detector: any :class:`~trackkit.detectors.base.Detector` (``detector(image) -> Detections``).
        tracker: any tracker with ``update(Detections) -> Tracks`` (it is ``reset()`` first).
        progress: True / False, or None (default) for a bar only when stderr is a terminal.
        batch_size: frames per detector call.
        reid: embeddings for the detections (:func:`~.reid.load_reid`): a ReID model file
            (``.onnx``/``.pt``...), ``"histogram"``, a :class:`~.reid.ReIDModel` or any
            ``(frame, boxes) -> (N, D)`` callable. The tracker uses them with
            ``appearance_fusion`` set (``lmot``/``sort``; the ``botsort`` preset sets it).
        frames_to_tracker: also pass each image to ``tracker.update(dets, frame)`` (camera-motion
            compensation); None (default): when the tracker says it uses frames
            (``tracker.uses_frames``, e.g. ``botsort``).

    Returns:
        ``[(frame_number, Tracks), ...]`` in frame order (``write_mot_results`` writes it).
    """
    from ..trackers.run import run_frames

    total = None
    if isinstance(source, (str, Path)):
        from ..io.video import open_frames

        total = len(open_frames(source)) or None
    if hasattr(tracker, "reset"):
        tracker.reset()
    if hasattr(detector, "reset"):  # recurrent detectors (prev_image / prev_hm) start afresh
        detector.reset()
    if reid is not None:
        from .reid import with_reid

        detector = with_reid(detector, reid)
    if frames_to_tracker is None:
        frames_to_tracker = bool(getattr(tracker, "uses_frames", False))
    if not frames_to_tracker:
        pairs = detect_frames(source, detector, batch_size)
        return list(run_frames(tracker, pairs, progress=progress, total=total, desc="track"))
    from .._progress import progress_bar
    from ..io.video import iter_frames

    images: Iterable[tuple[int, np.ndarray]] = iter_frames(source) if isinstance(source, (str, Path)) else source
    kept: dict[int, np.ndarray] = {}

    def remember() -> Iterator[tuple[int, np.ndarray]]:
        for num, img in images:
            kept[num] = img
            yield num, img

    out = []
    for num, dets in progress_bar(detect_frames(remember(), detector, batch_size), progress, total=total,
                                  desc="track"):
        out.append((num, tracker.update(dets, kept.pop(num))))
    return out


def track_mot_frames(det_path: Any, frames: Any, tracker: Any, reid: Any = None, progress: bool | None = None,
                     last_frame: int | None = None) -> list[tuple[int, Tracks]]:
    """Track a MOT detection file with its images: ReID embeddings on the crops, frames to the tracker.

    Args:
        det_path: MOT ``det.txt`` (or a sequence folder).
        frames: the sequence's images (``img1/`` directory or video; frame ``k`` = the k-th image).
        tracker: any 2D tracker; gets ``update(dets, frame)`` (``botsort`` compensates camera motion).
        reid: as for :func:`track_video` (None: no embeddings).
        last_frame: sequence length (default: the number of images).

    Returns ``[(frame_number, Tracks), ...]`` (``write_mot_results`` writes it).
    """
    from .._progress import progress_bar
    from ..io.mot import iter_frames as iter_mot_frames
    from ..io.mot import read_mot
    from ..io.video import iter_frames, open_frames
    from .reid import attach_embeddings, load_reid

    table = read_mot(det_path, "det")
    n_images = len(open_frames(frames))
    last = n_images if last_frame is None else last_frame
    if last > n_images or (len(table) and int(table.frames.max()) > n_images):
        raise InputError(f"detections / sequence up to frame {max(last, int(table.frames.max(initial=0)))} "
                         f"but {n_images} images", path=getattr(table, "path", None), field="frames")
    reid = load_reid(reid)
    if hasattr(tracker, "reset"):
        tracker.reset()
    images = iter_frames(frames)
    out = []
    for (num, part), (_, img) in progress_bar(zip(iter_mot_frames(table, 1, last), images), progress,
                                              total=last, desc=Path(str(det_path)).parent.name):
        dets = part.detections()
        if reid is not None and len(dets):
            dets = attach_embeddings(dets, reid(img, dets.boxes))
        out.append((num, tracker.update(dets, img)))
    return out


def parse_detector_options(items: Iterable[str] | None) -> dict[str, Any]:
    """``["top_k=50", "input_size=[608,1088]"]`` -> options (values parsed as JSON when they are)."""
    out: dict[str, Any] = {}
    for item in items or ():
        if "=" not in item:
            raise InputError(f"expected KEY=VALUE, got {item!r}", field="--det-set")
        key, value = item.split("=", 1)
        try:
            parsed = json.loads(value)
        except json.JSONDecodeError:
            parsed = value
        if isinstance(parsed, list):
            parsed = tuple(parsed)
        out[key.strip()] = parsed
    return out


def add_detector_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--video/--frames/--detector/--model/...`` to a ``trackkit track`` parser."""
    from ..cli._args import number
    from .registry import available_detectors

    _size, _batch = number(int, 1, 16384), number(int, 1, 1024)
    g = parser.add_argument_group("detector input (instead of a detection file)")
    src = g.add_mutually_exclusive_group()
    src.add_argument("--video", type=Path, help="input video file")
    src.add_argument("--frames", type=Path, help="directory of frame images (numbered names)")
    g.add_argument("--detector", default=None, choices=available_detectors(),
                   help="detector kind (default: centernet with --model, hog without)")
    g.add_argument("--model", type=Path, default=None,
                   help="model file; the suffix picks the runtime: .onnx onnxruntime, .pt/.ts torch")
    g.add_argument("--input-size", type=_size, nargs=2, metavar=("H", "W"), default=None,
                   help="network input size (default: the ONNX model's static size, else the frame's)")
    g.add_argument("--device", default="auto", choices=("cpu", "gpu", "auto"),
                   help="runtime device: auto (default) uses GPU execution providers / CUDA when the "
                        "installed onnxruntime / torch has them, else the CPU; cpu forces the CPU")
    g.add_argument("--det-set", action="append", default=[], metavar="KEY=VALUE",
                   help="detector config option, e.g. score_threshold=0.2, stride=4, top_k=100 (repeatable)")
    g.add_argument("--batch-size", type=_batch, default=1, help="frames per detector call (1 .. 1024)")
    g.add_argument("--reid", default=None, metavar="MODEL",
                   help="ReID embedding model run on the detection crops (.onnx / .pt / .ts; or "
                        "'histogram' for colour histograms); the tracker fuses the embeddings with "
                        "IoU (sets appearance_fusion=min unless --set appearance_fusion=... is given)")


def _build_detector(args: argparse.Namespace):
    from .registry import make_detector

    kind = args.detector or ("centernet" if args.model is not None else "hog")
    options = parse_detector_options(getattr(args, "det_set", None))
    if args.input_size is not None and kind != "hog":
        options["input_size"] = tuple(args.input_size)
    if kind != "hog":
        options["device"] = args.device
    given = set(options)
    try:
        return make_detector(kind, None if args.model is None else str(args.model), **options)
    except (InputError, TypeError) as exc:
        if isinstance(exc, TypeError):  # a value of the wrong kind where the config computes with it
            raise InputError(f"bad detector option value ({exc})", field="--det-set") from None
        if (exc.field in given or exc.field == "size") and exc.path is None:  # name the option the user wrote
            opt = "--input-size" if exc.field in ("size", "input_size") else f"--det-set {exc.field}"
            raise InputError(exc.message, field=opt) from None
        raise


def run_detector_tracking(args: argparse.Namespace) -> int:
    """The ``trackkit track --video|--frames`` action: detect, track, write MOT results to ``-o``.

    Reads ``args.video``/``args.frames``, ``args.detector``, ``args.model``, ``args.input_size``,
    ``args.device``, ``args.det_set``, ``args.batch_size`` (from :func:`add_detector_arguments`),
    ``args.tracker`` (default ``lmot``), ``args.settings`` or ``args.set`` (tracker overrides
    ``KEY=VALUE``, optional), ``args.output`` (or ``args.o``), ``args.no_progress``/``args.quiet``.
    """
    from ..io.mot import write_mot_results
    from ..trackers import make_tracker

    source = args.video if getattr(args, "video", None) is not None else getattr(args, "frames", None)
    if source is None:
        raise InputError("give --video FILE or --frames DIR", field="source")
    out = getattr(args, "output", None) or getattr(args, "o", None)
    if out is None:
        raise InputError("give -o OUT.txt for the MOT result file", field="output")
    from ..io.video import open_frames

    open_frames(source)  # a missing or unreadable source is reported before any model is loaded
    detector = _build_detector(args)
    overrides = {}
    for item in getattr(args, "settings", None) or getattr(args, "set", None) or []:
        if "=" not in item:
            raise InputError(f"expected KEY=VALUE, got {item!r}", field="--set")
        key, value = item.split("=", 1)
        overrides[key.strip()] = value  # make_tracker coerces strings to the config field types
    reid = getattr(args, "reid", None)
    tracker_name = getattr(args, "tracker", None) or "lmot"
    if reid is not None:
        from .reid import load_reid

        reid = load_reid(reid, device=getattr(args, "device", "auto"))
        if "appearance_fusion" not in overrides and _has_setting(tracker_name, "appearance_fusion"):
            overrides["appearance_fusion"] = "min"
    tracker = make_tracker(tracker_name, **overrides)
    quiet = getattr(args, "quiet", False) or getattr(args, "no_progress", False)
    results = track_video(source, detector, tracker, progress=False if quiet else None,
                          batch_size=max(1, int(getattr(args, "batch_size", 1) or 1)), reid=reid)
    rows = write_mot_results(out, results)
    if not getattr(args, "quiet", False):
        print(f"{len(results)} frames, {rows} track rows -> {out}")
    return 0


def _has_setting(tracker: str, name: str) -> bool:
    """Whether tracker ``tracker`` (``name[:preset]``) has config field ``name``."""
    import dataclasses

    from ..trackers import TRACKERS, _load_optional

    _load_optional()
    entry = TRACKERS.get(tracker.partition(":")[0])
    return entry is not None and any(f.name == name for f in dataclasses.fields(entry[1]))
