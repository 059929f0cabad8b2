"""A seeded "weak detector": degrade good 3D detections into camera-only-like ones.

PC-Track (``000_cfec5edbbe82154e.txt`` §III, §IV) adds object-list priors to a *camera-only*
detector (PETRv2 on nuScenes), whose main weaknesses are depth along the viewing ray and recall.
The KITTI files here carry PointRCNN (LiDAR) detections, already close to the ground truth, so
priors have little left to add. :func:`weaken_detections` turns such a table into one that
resembles a camera detector, with documented, seeded corruptions (:class:`WeakDetectorConfig`):

* **depth error growing with distance**: every box centre is moved along its viewing ray (from the
  camera origin, in the ground plane; camera frame: ``x``, ``z``) by a Gaussian error of standard
  deviation ``depth_std0 + depth_std_rel * r`` metres, ``r`` the range of the box. Image-based
  depth is a monocular / multi-view estimate whose error grows roughly linearly with range
  (``depth_std_rel = 0.05``: 1 m at 20 m, 2 m at 40 m). A small lateral error
  (``lateral_std`` metres, perpendicular to the ray) and size noise (relative, ``size_std``) are
  added. The 2D image box is kept (a camera sees the object where it is; only depth is wrong).
* **recall drop**: each detection is removed with probability ``drop`` (independently per row).
* **score perturbation**: Gaussian noise of ``score_std`` added to the score (PointRCNN scores are
  logits), so the ranking is less reliable too.

The random stream is seeded by ``(seed, sequence key)``: the same call gives the same table.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..io.kitti import KittiTable

__all__ = ["WeakDetectorConfig", "weaken_boxes", "weaken_detections"]


@dataclass(frozen=True)
class WeakDetectorConfig:
    """Corruptions of :func:`weaken_detections` (defaults: the benchmark's "weak" detector).

    Attributes:
        depth_std0: depth error std at range 0 (metres).
        depth_std_rel: depth error std per metre of range (dimensionless).
        lateral_std: error std perpendicular to the viewing ray (metres).
        size_std: relative std of the l, w, h noise (multiplicative, ``exp(N(0, size_std))``).
        drop: probability that a detection is removed.
        score_std: std of the Gaussian noise added to the score.
        frame: ``"camera"`` (KITTI: ground plane ``x, z``) or ``"lidar"`` (``x, y``).
        seed: base seed; combined with the sequence key.
    """

    depth_std0: float = 0.1
    depth_std_rel: float = 0.05
    lateral_std: float = 0.1
    size_std: float = 0.05
    drop: float = 0.3
    score_std: float = 1.0
    frame: str = "camera"
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("depth_std0", "depth_std_rel", "lateral_std", "size_std", "score_std"):
            if not getattr(self, name) >= 0:
                raise InputError(f"must be >= 0, got {getattr(self, name)}", field=name)
        if not 0.0 <= self.drop <= 1.0:
            raise InputError(f"must be in [0, 1], got {self.drop}", field="drop")
        if self.frame not in ("camera", "lidar"):
            raise InputError(f"frame must be camera or lidar, not {self.frame!r}", field="frame")


def _rng(config: WeakDetectorConfig, key: str) -> np.random.Generator:
    return np.random.default_rng([int(config.seed), zlib.crc32(key.encode())])


def weaken_boxes(boxes3d: np.ndarray, rng: np.random.Generator,
                 config: WeakDetectorConfig = WeakDetectorConfig()) -> np.ndarray:
    """Boxes ``(N, 7)`` with the depth / lateral / size errors of ``config`` applied (a copy)."""
    b = np.array(boxes3d, dtype=np.float64, copy=True).reshape(-1, 7)
    n = len(b)
    u, v = (0, 2) if config.frame == "camera" else (0, 1)
    r = np.hypot(b[:, u], b[:, v])
    safe = np.where(r > 1e-6, r, 1.0)
    ray = np.stack([b[:, u] / safe, b[:, v] / safe], axis=1)  # unit ground-plane direction
    ray[r <= 1e-6] = (0.0, 1.0)
    depth = rng.standard_normal(n) * (config.depth_std0 + config.depth_std_rel * r)
    lateral = rng.standard_normal(n) * config.lateral_std
    b[:, u] += depth * ray[:, 0] - lateral * ray[:, 1]
    b[:, v] += depth * ray[:, 1] + lateral * ray[:, 0]
    b[:, 3:6] *= np.exp(rng.standard_normal((n, 3)) * config.size_std)
    return b


def weaken_detections(table: KittiTable, config: WeakDetectorConfig = WeakDetectorConfig(),
                      key: str = "") -> KittiTable:
    """The rows of ``table`` (PointRCNN detections) corrupted as described in the module docstring.

    ``key`` (e.g. ``"0003/Car"``) selects the random stream together with ``config.seed``; rows
    that survive the recall drop keep their ``rows`` / ``lines`` (detection ``index``).
    """
    rng = _rng(config, key)
    n = len(table)
    keep = rng.random(n) >= config.drop
    boxes = weaken_boxes(table.boxes3d, rng, config)
    scores = table.scores + rng.standard_normal(n) * config.score_std
    t = KittiTable(table.frames, table.ids, table.types, table.classes, table.truncated, table.occluded,
                   table.alpha, table.boxes2d, boxes, scores, table.lines, table.rows, table.path)
    return t.subset(keep)
