"""Track a nuScenes detection results JSON and write a nuScenes tracking results JSON.

Each scene (from the sample order, :func:`trackkit.io.nuscenes_json.read_sample_order`) and each
tracked class gets its own tracker built with the class's nuScenes preset
(:meth:`~trackkit.trackers.lmot3d.LMOT3DConfig.nuscenes` / :meth:`~trackkit.trackers.ab3d.AB3DConfig.nuscenes`,
lidar frame: the results' global coordinates). Track ids are renumbered per scene so that they are
unique across classes (``tracking_id`` must identify one object in a scene). Boxes of classes the
tracking benchmark does not score (cones, barriers, construction vehicles) are not tracked unless
``classes`` asks for them.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..core import Tracks
from ..errors import InputError
from ..io.nuscenes_json import (
    NUSCENES_CLASS_IDS,
    NUSCENES_TRACKING_CLASSES,
    NuScenesFrame,
    read_nuscenes_detections,
    read_sample_order,
    write_nuscenes_tracking,
)
from .ab3d import AB3D, AB3DConfig
from .lmot3d import LMOT3D, LMOT3DConfig

__all__ = ["NUSCENES_TRACKERS", "track_nuscenes_frames", "track_nuscenes_json"]

NUSCENES_TRACKERS = {"lmot3d": (LMOT3D, LMOT3DConfig), "ab3d": (AB3D, AB3DConfig)}


def _concat(parts: list[Tracks]) -> Tracks:
    if not parts:
        return Tracks.empty(with_3d=True)
    cat = np.concatenate
    return Tracks(cat([p.ids for p in parts]), cat([p.boxes for p in parts]), cat([p.scores for p in parts]),
                  cat([p.classes for p in parts]), cat([p.states for p in parts]),
                  cat([p.det_index for p in parts]), cat([p.boxes3d for p in parts]),
                  cat([p.velocities for p in parts]) if all(p.velocities is not None for p in parts) else None)


def track_nuscenes_frames(frames: Sequence[NuScenesFrame], tracker: str = "lmot3d",
                          classes: Sequence[str] = NUSCENES_TRACKING_CLASSES) -> list[tuple[str, Tracks]]:
    """``(sample_token, Tracks)`` for every frame, scene by scene; ids unique within a scene."""
    if tracker not in NUSCENES_TRACKERS:
        raise InputError(f"unknown tracker {tracker!r} for nuScenes; choose from {', '.join(NUSCENES_TRACKERS)}",
                         field="tracker")
    cls, cfg_cls = NUSCENES_TRACKERS[tracker]
    for c in classes:
        if c not in NUSCENES_CLASS_IDS:
            raise InputError(f"unknown nuScenes class {c!r}", field="classes")
    out: list[tuple[str, Tracks]] = []
    scenes: dict[str, list[NuScenesFrame]] = {}
    for fr in frames:
        scenes.setdefault(fr.scene, []).append(fr)
    for scene_frames in scenes.values():
        trackers = {c: cls(cfg_cls.nuscenes(c)) for c in classes}
        renumber: dict[tuple[int, int], int] = {}
        for fr in scene_frames:
            parts = []
            for c, trk in trackers.items():
                det = fr.detections
                sel = np.nonzero(det.classes == NUSCENES_CLASS_IDS[c])[0]
                t = trk.update(det.subset(sel))
                code = NUSCENES_CLASS_IDS[c]
                ids = np.array([renumber.setdefault((code, int(i)), len(renumber) + 1) for i in t.ids],
                               dtype=np.int64)
                parts.append(dataclasses.replace(t, ids=ids))
            out.append((fr.sample_token, _concat(parts)))
    return out


def track_nuscenes_json(det_json: str | Path, out_json: str | Path, order: str | Path | Mapping | None = None,
                        tracker: str = "lmot3d", classes: Sequence[str] = NUSCENES_TRACKING_CLASSES,
                        min_score: float = 0.0) -> Path:
    """Read ``det_json``, track every scene, write ``out_json`` atomically (module docstring).

    ``order``: the devkit's ``sample.json``, a ``{scene: [tokens]}`` file or mapping; None treats
    the file as one scene in its own order.
    """
    if order is not None and not isinstance(order, Mapping):
        order = read_sample_order(order)
    frames = read_nuscenes_detections(det_json, order, min_score=min_score)
    names = {NUSCENES_CLASS_IDS[c]: c for c in NUSCENES_CLASS_IDS}
    return write_nuscenes_tracking(out_json, track_nuscenes_frames(frames, tracker, classes), names)
