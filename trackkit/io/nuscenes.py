"""nuScenes-style CenterPoint detection files (``nuscenes_centerpoint/val/scene-NNNN.txt``).

Same comma format as the KITTI PointRCNN files (:func:`trackkit.io.kitti.read_pointrcnn`) with
the 2D box columns set to -1 (no image box: ``has_2d=False``), 40 key frames per scene and all
classes. Codes 1-3 are named as in the KITTI files (their box sizes agree: pedestrian, car,
two-wheeler); the other codes are not documented with the data and are named ``class<k>``.
The boxes use the KITTI camera-frame convention of the PointRCNN files.
"""
from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from ..core import Detections
from ..errors import InputError
from .kitti import KITTI_CLASS_NAMES, KittiTable, iter_kitti_detections, read_pointrcnn

__all__ = ["CENTERPOINT_CLASS_NAMES", "centerpoint_scenes", "iter_centerpoint", "read_centerpoint"]

CENTERPOINT_CLASS_NAMES: dict[int, str] = {**KITTI_CLASS_NAMES, **{k: f"class{k}" for k in range(4, 11)}}


def read_centerpoint(path: str | Path) -> KittiTable:
    """One scene file as a :class:`~trackkit.io.kitti.KittiTable` (strict parsing)."""
    return read_pointrcnn(path, CENTERPOINT_CLASS_NAMES)


def iter_centerpoint(path: str | Path | KittiTable) -> Iterator[tuple[int, Detections]]:
    """``(frame, Detections)`` for every key frame of a scene (3D boxes only)."""
    table = path if isinstance(path, KittiTable) else read_centerpoint(path)
    return iter_kitti_detections(table, has_2d=False)


def centerpoint_scenes(root: str | Path) -> list[Path]:
    """The ``scene-*.txt`` files under ``root`` (a folder such as ``nuscenes_centerpoint/val``)."""
    root = Path(root)
    files = sorted(root.glob("scene-*.txt"))
    if not files:
        raise InputError("no scene-*.txt files", path=root)
    return files
