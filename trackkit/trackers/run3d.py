"""Run 3D trackers on KITTI-style detection files (per class) and write KITTI tracking results."""
from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core import Detections, Tracks
from ..errors import InputError
from ..io.kitti import (
    KITTI_CLASSES,
    KittiTable,
    iter_kitti_detections,
    kitti_sequences,
    label_path,
    pointrcnn_path,
    read_kitti_labels,
    read_pointrcnn,
    write_kitti_results,
)

__all__ = [
    "TRACKERS_3D",
    "KittiRun",
    "kitti_sequence_frames",
    "make_tracker_3d",
    "results_to_table",
    "track_batched",
    "track_kitti_batched",
    "track_kitti_file",
    "track_kitti_root",
]


def _registry() -> dict[str, tuple[type, type]]:
    from .ab3d import AB3D, AB3DConfig
    from .lmot3d import LMOT3D, LMOT3DConfig
    from .pctrack import PCTrack, PCTrackConfig

    return {"ab3d": (AB3D, AB3DConfig), "lmot3d": (LMOT3D, LMOT3DConfig), "pctrack": (PCTrack, PCTrackConfig)}


TRACKERS_3D = ("ab3d", "lmot3d", "pctrack")


def make_tracker_3d(name: str, class_name: str | None = None, **overrides: Any):
    """3D tracker ``name`` with the KITTI preset of ``class_name`` (if given) and ``overrides``."""
    from .base import apply_overrides

    reg = _registry()
    if name not in reg:
        raise InputError(f"unknown 3D tracker {name!r}; choose from {', '.join(sorted(reg))}", field="tracker")
    cls, cfg_cls = reg[name]
    cfg = cfg_cls.kitti(class_name) if class_name else cfg_cls()
    return cls(apply_overrides(cfg, overrides) if overrides else cfg)


def track_kitti_file(tracker, det_path: str | Path | KittiTable, n_frames: int | None = None,
                     out_path: str | Path | None = None,
                     timer: list[float] | None = None, priors=None) -> list[tuple[int, Tracks]]:
    """Track one KITTI detection file (PointRCNN format) from frame 0; ids restart at 1.

    ``priors`` (an :class:`~trackkit.priors.ObjectListStream`) is handed to the tracker's
    ``set_priors`` after the reset, with the file's frames (trackers that take priors: ``pctrack``,
    which then fuses every frame with the lists in one pass; its cost counts in ``timer``).

    Returns ``[(frame, Tracks)]`` for every frame; writes the KITTI result file atomically when
    ``out_path`` is given. ``timer`` (a list) receives the seconds spent inside ``tracker.update``
    and ``set_priors`` only (parsing and writing excluded: the "tracker-only" time).
    """
    table = det_path if isinstance(det_path, KittiTable) else read_pointrcnn(det_path)
    frames = list(iter_kitti_detections(table, n_frames=n_frames))
    tracker.reset()
    if priors is not None and not hasattr(tracker, "set_priors"):
        raise InputError(f"{type(tracker).__name__} takes no priors (use pctrack)", field="priors")
    out = []
    t0 = time.perf_counter()
    if priors is not None:  # the frames are known: the tracker may fuse them with the lists in one pass
        tracker.set_priors(priors, frames=[d for _, d in frames])
    for f, dets in frames:
        out.append((f, tracker.update(dets)))
    if timer is not None:
        timer.append(time.perf_counter() - t0)
    if out_path is not None:
        write_kitti_results(out_path, out)
    return out


def track_batched(tracker, sequences: Sequence[Sequence[Detections]],
                  timer: list[float] | None = None) -> list[list[Tracks]]:
    """Track several independent sequences side by side with one tracker; per sequence, the
    same ``[Tracks]`` as tracking it alone from a fresh tracker.

    Offline throughput: at a few boxes per frame a 3D frame costs NumPy's fixed per-call
    overhead, so step ``t`` of every sequence goes through the tracker as one frame, each
    detection's class replaced by ``sequence * stride + class``. Association never pairs
    different classes (:meth:`Tracker3D._pairs`, one class-aware search), motion and life cycle
    are per track, so the sequences do not interact; ids are renumbered per sequence in birth
    order, as a fresh tracker numbers them (``tests/test_tracking3d.py`` checks the outputs
    against one run per sequence). The 3D form of
    :func:`trackkit.trackers.batched.track_side_by_side` (which also takes ``sort`` and ``lmot``).
    ``tracker`` must start empty (as after ``reset()``) and be a
    :class:`~trackkit.trackers.ab3d.Tracker3D`; ``sequences[s][t]`` are the detections of frame
    ``t`` of sequence ``s``. ``timer`` receives the seconds spent tracking and splitting the
    outputs (building the merged inputs is excluded, like file parsing in :func:`track_kitti_file`).
    """
    from .ab3d import Tracker3D
    from .batched import track_side_by_side

    if not isinstance(tracker, Tracker3D):
        raise InputError("batched tracking needs a 3D tracker (ab3d or lmot3d)", field="tracker")
    return track_side_by_side(tracker, sequences, timer)


@dataclass
class KittiRun:
    """Results of :func:`track_kitti_root`: per sequence the tracks of all classes, and timing."""

    results: dict[str, list[tuple[int, Tracks]]] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)  # per class, tracker-only
    frames: dict[str, int] = field(default_factory=dict)  # per class
    per_class: dict[tuple[str, str], list[Tracks]] = field(default_factory=dict)  # (seq, class): ids from 1


def _sequence_length(root: Path, seq: str, table: KittiTable) -> int:
    """Frames of a sequence: the label file's when present, else the detection file's."""
    lp = label_path(root, seq)
    return max(read_kitti_labels(lp).n_frames if lp.is_file() else 0, table.n_frames)


def kitti_sequence_frames(root: str | Path, seq: str, class_name: str) -> list[Detections]:
    """One class's detections of a KITTI-style sequence, one :class:`Detections` per frame from 0,
    over the frames :func:`track_kitti_root` tracks (the label file's, else the detection file's)."""
    root = Path(root)
    table = read_pointrcnn(pointrcnn_path(root, class_name, seq))
    return [d for _, d in iter_kitti_detections(table, n_frames=_sequence_length(root, seq, table))]


def track_kitti_batched(tracker_factory: Callable[[str], Any], root: str | Path, seqs: Sequence[str],
                        class_name: str) -> tuple[dict[str, list[Tracks]], float, int]:
    """One class of several KITTI sequences tracked side by side (:func:`track_batched`).

    Returns ``({seq: [Tracks per frame]}, tracker-only seconds, frames)``; the frames are the ones
    :func:`track_kitti_root` tracks, and the outputs equal its per-class ones.
    """
    frames = [kitti_sequence_frames(root, seq, class_name) for seq in seqs]
    timer: list[float] = []
    out = track_batched(tracker_factory(class_name), frames, timer)
    return dict(zip(seqs, out)), timer[0], sum(len(f) for f in frames)


def track_kitti_root(tracker_factory: Callable[[str], Any], root: str | Path, seqs: Sequence[str] | None = None,
                     classes: Iterable[str] = ("Car", "Pedestrian", "Cyclist"),
                     out_dir: str | Path | None = None, batch: bool = False,
                     priors: Mapping[str, Any] | str | Path | None = None) -> KittiRun:
    """Track every sequence and class of a KITTI-style root (``label/``, ``pointrcnn_<Class>/``).

    ``tracker_factory(class_name)`` builds a fresh tracker per class (per-class constants).
    Sequence length: the label file's frames when present, else the detection file's. Ids are
    made unique across the classes of a sequence (each class's ids follow the previous class's).
    With ``out_dir``, one result file per sequence (all classes) is written atomically. With
    ``batch``, each class's sequences are tracked side by side by one tracker
    (:func:`track_kitti_batched`): the same results, faster offline. ``priors``: object lists
    per sequence, ``{seq: ObjectListStream}`` or a priors folder (``SEQ.csv`` / ``SEQ.json``,
    :func:`trackkit.priors.io.read_priors_root`), given to each tracker (online mode only).
    """
    root = Path(root)
    seqs = list(seqs) if seqs is not None else kitti_sequences(root)
    if not seqs:
        raise InputError("no sequences found", path=root)
    run = KittiRun()
    classes = list(classes)
    for c in classes:
        if c not in KITTI_CLASSES:
            raise InputError(f"unknown KITTI class {c!r}", field="classes")
    streams: Mapping[str, Any] = {}
    if priors is not None:
        if batch:
            raise InputError("priors are not supported with batch tracking", field="priors")
        if isinstance(priors, (str, Path)):
            from ..priors.io import read_priors_root

            streams = {seq: read_priors_root(priors, seq) for seq in seqs}  # all read before tracking
        else:
            streams = priors
    if batch:
        for c in classes:
            results, seconds, frames = track_kitti_batched(tracker_factory, root, seqs, c)
            run.seconds[c], run.frames[c] = seconds, frames
            for seq in seqs:
                run.per_class[(seq, c)] = results[seq]
    else:
        for seq in seqs:
            for c in classes:
                table = read_pointrcnn(pointrcnn_path(root, c, seq))
                timer: list[float] = []
                res = track_kitti_file(tracker_factory(c), table, _sequence_length(root, seq, table), timer=timer,
                                       priors=streams.get(seq))
                run.seconds[c] = run.seconds.get(c, 0.0) + timer[0]
                run.frames[c] = run.frames.get(c, 0) + len(res)
                run.per_class[(seq, c)] = [t for _, t in res]
    for seq in seqs:
        merged: dict[int, list[Tracks]] = {}
        id_offset = 0  # ids unique across the classes of one sequence file
        for c in classes:
            top = 0
            for f, t in enumerate(run.per_class[(seq, c)]):
                if len(t):
                    top = max(top, int(t.ids.max()))
                    t = Tracks(t.ids + id_offset, t.boxes, t.scores, t.classes, t.states, t.det_index,
                               t.boxes3d, t.velocities)
                merged.setdefault(f, []).append(t)
            id_offset += top
        per_frame = [(f, _concat(ts)) for f, ts in sorted(merged.items())]
        run.results[seq] = per_frame
        if out_dir is not None:
            write_kitti_results(Path(out_dir) / f"{seq}.txt", per_frame)
    return run


def _concat(ts: list[Tracks]) -> Tracks:
    if len(ts) == 1:
        return ts[0]
    names = ("ids", "boxes", "scores", "classes", "states", "det_index", "boxes3d", "velocities")
    return Tracks(*(np.concatenate([getattr(t, n) for t in ts]) for n in names))


def results_to_table(results: list[tuple[int, Tracks]]) -> KittiTable:
    """``[(frame, Tracks)]`` -> :class:`KittiTable` (types from :data:`KITTI_CLASSES`)."""
    from ..io.kitti import KITTI_CLASS_NAMES, alpha_from_box

    rows = [(f, t) for f, t in results if len(t)]
    if not rows:
        z = np.zeros(0)
        return KittiTable(z.astype(np.int64), z.astype(np.int64), np.zeros(0, dtype=object),
                          z.astype(np.int64), z, z.astype(np.int64), z, np.zeros((0, 4)), np.zeros((0, 7)), z,
                          z.astype(np.int64), z.astype(np.int64))
    t = _concat([r[1] for r in rows])
    frames = np.concatenate([np.full(len(r[1]), r[0], dtype=np.int64) for r in rows])
    n = len(frames)
    types = np.array([KITTI_CLASS_NAMES.get(int(c), f"class{int(c)}") for c in t.classes], dtype=object)
    return KittiTable(frames, t.ids, types, t.classes, np.zeros(n), np.zeros(n, dtype=np.int64),
                      alpha_from_box(t.boxes3d), t.boxes, t.boxes3d, t.scores, np.zeros(n, dtype=np.int64),
                      np.arange(n, dtype=np.int64))
