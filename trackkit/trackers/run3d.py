"""Run 3D trackers on KITTI-style detection files (per class) and write KITTI tracking results."""
from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core import Tracks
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
    "make_tracker_3d",
    "results_to_table",
    "track_kitti_file",
    "track_kitti_root",
]


def _registry() -> dict[str, tuple[type, type]]:
    from .ab3d import AB3D, AB3DConfig
    from .lmot3d import LMOT3D, LMOT3DConfig

    return {"ab3d": (AB3D, AB3DConfig), "lmot3d": (LMOT3D, LMOT3DConfig)}


TRACKERS_3D = ("ab3d", "lmot3d")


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
                     timer: list[float] | None = None) -> list[tuple[int, Tracks]]:
    """Track one KITTI detection file (PointRCNN format) from frame 0; ids restart at 1.

    Returns ``[(frame, Tracks)]`` for every frame; writes the KITTI result file atomically when
    ``out_path`` is given. ``timer`` (a list) receives the seconds spent inside ``tracker.update``
    only (parsing and writing excluded: the "tracker-only" time).
    """
    table = det_path if isinstance(det_path, KittiTable) else read_pointrcnn(det_path)
    frames = list(iter_kitti_detections(table, n_frames=n_frames))
    tracker.reset()
    out = []
    t0 = time.perf_counter()
    for f, dets in frames:
        out.append((f, tracker.update(dets)))
    if timer is not None:
        timer.append(time.perf_counter() - t0)
    if out_path is not None:
        write_kitti_results(out_path, out)
    return out


@dataclass
class KittiRun:
    """Results of :func:`track_kitti_root`: per sequence the tracks of all classes, and timing."""

    results: dict[str, list[tuple[int, Tracks]]] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)  # per class, tracker-only
    frames: dict[str, int] = field(default_factory=dict)  # per class


def track_kitti_root(tracker_factory: Callable[[str], Any], root: str | Path, seqs: Sequence[str] | None = None,
                     classes: Iterable[str] = ("Car", "Pedestrian", "Cyclist"),
                     out_dir: str | Path | None = None) -> KittiRun:
    """Track every sequence and class of a KITTI-style root (``label/``, ``pointrcnn_<Class>/``).

    ``tracker_factory(class_name)`` builds a fresh tracker per class (per-class constants).
    Sequence length: the label file's frames when present, else the detection file's. Ids are
    made unique across the classes of a sequence (each class's ids follow the previous class's).
    With ``out_dir``, one result file per sequence (all classes) is written atomically.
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
    for seq in seqs:
        lp = label_path(root, seq)
        n_lab = read_kitti_labels(lp).n_frames if lp.is_file() else 0
        merged: dict[int, list[Tracks]] = {}
        id_offset = 0  # ids unique across the classes of one sequence file
        for c in classes:
            table = read_pointrcnn(pointrcnn_path(root, c, seq))
            timer: list[float] = []
            res = track_kitti_file(tracker_factory(c), table, max(n_lab, table.n_frames), timer=timer)
            run.seconds[c] = run.seconds.get(c, 0.0) + timer[0]
            run.frames[c] = run.frames.get(c, 0) + len(res)
            top = 0
            for f, t in res:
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
