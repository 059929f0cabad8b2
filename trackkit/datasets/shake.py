"""Platform shake simulation for 3D single-object tracking (seed ``001_f8dfbac51ce42990.txt`` §III-D, §IV-B).

The seed evaluates its anti-shake refinement on a quadruped robot whose sensors sway violently
("Strong Shaking", Table I; the refinement ablation, Table II). KITTI was recorded from a smoothly
driving car, so this module shakes the *sensor frame* of a KITTI sequence: every frame ``t`` gets a
rigid transform ``p' = R_t p + d_t`` (about the sensor origin, KITTI camera frame: x right, y down,
z forward) that is applied to everything the sensor reports in that frame - the candidate boxes and
the ground truth alike - so the target appears to jump while its true motion is unchanged.

Model (:class:`ShakeConfig`, levels ``none`` and ``strong``):

* **Bursts**: a two-state Markov chain per frame. Calm -> burst with probability ``p_burst_start``,
  burst -> calm with ``p_burst_stop``; the first ``calm_frames`` frames (the initialisation frame of
  a one-pass run) are calm. Calm frames are untransformed.
* **Rotation / translation during a burst**: yaw (about the camera's vertical y axis), pitch (about x)
  and roll (about z) in degrees, and a translation (metres, camera x/y/z), each a zero-mean
  stationary AR(1) process with per-axis standard deviation ``rot_std_deg`` / ``trans_std_m`` and
  frame-to-frame correlation ``correlation``; it restarts from a fresh stationary draw at every burst
  start. This is a *mean-reverting sway*, neither of the two extremes: independent per-frame offsets
  (``correlation=0``) ignore that consecutive 10 Hz frames of a ~2 Hz gait are correlated, and a
  random walk drifts without bound (that is odometry drift, not shaking: a legged robot sways about
  its nominal pose). With ``correlation=0.5`` the frame-to-frame jump has the same standard deviation
  as the offset itself.
* **Boxes stay upright**: the box centre (geometric centre, i.e. the KITTI bottom centre raised by
  h/2) is moved by the full rotation + translation; the box's yaw (``rotation_y``) is rotated by the
  yaw component only; pitch and roll only move centres (KITTI boxes have no pitch/roll).
* **Dropouts**: during a burst each candidate is dropped independently with probability ``dropout``
  (motion blur / points smeared out of the detector's reach). Ground truth is never dropped.
* 2D image boxes of the candidates are left unchanged (no image is simulated).

``strong`` (like the seed's quadruped): bursts start with p=0.15 and stop with p=0.25 per frame
(mean burst 4 frames = 0.4 s at 10 Hz, ~37 % of frames shaken), rotation std yaw 3 / pitch 2 / roll
2 degrees (3 degrees of yaw moves a target at 20 m by ~1 m), translation std 0.3 / 0.15 / 0.3 m
(x / y / z), correlation 0.5, dropout 0.2.

Seeding: :func:`derive_seed` hashes ``(seed, *parts)`` with BLAKE2b (stable across runs and Python
versions, unlike ``hash()``); the benchmark and CLI use ``parts = (sequence, class, track id)``.
The transforms draw from one child stream, the dropouts from another, so the shaken ground truth of a
tracklet can be recomputed from ``(seed, n_frames)`` alone (:func:`shake_boxes`).
"""
from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core import Detections
from ..errors import InputError
from ..geometry.boxes3d import wrap_angle

__all__ = ["SHAKE_LEVELS", "ShakeConfig", "ShakeTransforms", "apply_transform", "derive_seed",
           "replace_boxes3d", "shake_boxes", "shake_detections", "shake_sequence", "shake_transforms"]


@dataclass(frozen=True)
class ShakeConfig:
    """Parameters of the platform shake (see the module docstring). Defaults are level ``none``."""

    name: str = "none"
    p_burst_start: float = 0.0                      # P(calm -> burst) per frame
    p_burst_stop: float = 1.0                       # P(burst -> calm) per frame
    rot_std_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)    # yaw, pitch, roll std during bursts
    trans_std_m: tuple[float, float, float] = (0.0, 0.0, 0.0)    # camera x, y, z std during bursts
    correlation: float = 0.5                        # AR(1) coefficient between consecutive burst frames
    dropout: float = 0.0                            # P(each candidate dropped) during a burst
    calm_frames: int = 1                            # leading frames forced calm (the init frame)

    def __post_init__(self) -> None:
        for name in ("p_burst_start", "p_burst_stop", "dropout"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise InputError(f"must be in [0, 1], got {v}", field=name)
        if not 0.0 <= self.correlation < 1.0:
            raise InputError(f"must be in [0, 1), got {self.correlation}", field="correlation")
        if len(self.rot_std_deg) != 3 or len(self.trans_std_m) != 3 or min(self.rot_std_deg) < 0 \
                or min(self.trans_std_m) < 0:
            raise InputError("rot_std_deg / trans_std_m must be three non-negative numbers", field="std")
        if self.calm_frames < 0:
            raise InputError(f"must be >= 0, got {self.calm_frames}", field="calm_frames")

    @property
    def is_none(self) -> bool:
        """True when no frame can ever be transformed or dropped."""
        return self.p_burst_start == 0.0 or (max(self.rot_std_deg) == 0 and max(self.trans_std_m) == 0
                                              and self.dropout == 0)

    @classmethod
    def level(cls, name: str) -> ShakeConfig:
        """The named level: ``none`` or ``strong``."""
        try:
            return SHAKE_LEVELS[name]
        except KeyError:
            raise InputError(f"unknown shake level {name!r} (choose from {', '.join(SHAKE_LEVELS)})",
                             field="shake") from None


SHAKE_LEVELS: dict[str, ShakeConfig] = {
    "none": ShakeConfig(),
    "strong": ShakeConfig(name="strong", p_burst_start=0.15, p_burst_stop=0.25, rot_std_deg=(3.0, 2.0, 2.0),
                          trans_std_m=(0.3, 0.15, 0.3), correlation=0.5, dropout=0.2),
}


def derive_seed(seed: int, *parts: object) -> int:
    """A stable 63-bit seed from ``seed`` and e.g. ``(sequence, class, track_id)`` (BLAKE2b, not ``hash()``)."""
    text = "\x1f".join([str(int(seed)), *(str(p) for p in parts)])
    return int.from_bytes(hashlib.blake2b(text.encode(), digest_size=8).digest(), "little") >> 1


def _rotation(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """``(T, 3, 3)`` ``R_y(yaw) @ R_x(pitch) @ R_z(roll)``; ``R_y`` is KITTI's ``rotation_y`` convention."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    one, zero = np.ones_like(yaw), np.zeros_like(yaw)
    ry = np.stack([np.stack([cy, zero, sy], -1), np.stack([zero, one, zero], -1),
                   np.stack([-sy, zero, cy], -1)], -2)
    rx = np.stack([np.stack([one, zero, zero], -1), np.stack([zero, cp, -sp], -1),
                   np.stack([zero, sp, cp], -1)], -2)
    rz = np.stack([np.stack([cr, -sr, zero], -1), np.stack([sr, cr, zero], -1),
                   np.stack([zero, zero, one], -1)], -2)
    return ry @ rx @ rz


@dataclass(frozen=True)
class ShakeTransforms:
    """Per-frame sensor transforms: ``burst`` (T,), ``angles`` (T, 3) yaw/pitch/roll in radians,
    ``translations`` (T, 3) metres, ``rotations`` (T, 3, 3)."""

    burst: np.ndarray
    angles: np.ndarray
    translations: np.ndarray
    rotations: np.ndarray = field(repr=False)

    def __len__(self) -> int:
        return int(self.burst.shape[0])


def _streams(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    motion, drop = np.random.SeedSequence(int(seed)).spawn(2)
    return np.random.default_rng(motion), np.random.default_rng(drop)


def shake_transforms(n_frames: int, config: ShakeConfig, seed: int) -> ShakeTransforms:
    """The burst states and rigid transforms of ``n_frames`` frames (deterministic in ``seed``)."""
    n = int(n_frames)
    rng, _ = _streams(seed)
    u = rng.random(n)
    e = rng.standard_normal((n, 6))
    burst = np.zeros(n, bool)
    state = False
    for t in range(n):
        if t < config.calm_frames:
            state = False
        else:
            state = (u[t] >= config.p_burst_stop) if state else (u[t] < config.p_burst_start)
        burst[t] = state
    std = np.concatenate([np.radians(config.rot_std_deg), config.trans_std_m])
    rho = config.correlation
    innov = np.sqrt(1.0 - rho * rho)
    x = np.zeros((n, 6))
    prev = np.zeros(6)
    for t in range(n):
        if not burst[t]:
            prev = np.zeros(6)
            continue
        start = t == 0 or not burst[t - 1]
        prev = std * e[t] if start else rho * prev + innov * std * e[t]
        x[t] = prev
    return ShakeTransforms(burst, x[:, :3].copy(), x[:, 3:].copy(), _rotation(x[:, 0], x[:, 1], x[:, 2]))


def apply_transform(boxes: np.ndarray, rotation: np.ndarray, translation: np.ndarray, yaw: float) -> np.ndarray:
    """Move ``(N, 7)`` camera-frame boxes by ``p' = R p + d``; the box yaw turns by ``yaw`` only (upright)."""
    b = np.array(boxes, dtype=np.float64, copy=True).reshape(-1, 7)
    if not len(b):
        return b
    centre = b[:, :3].copy()
    centre[:, 1] -= b[:, 5] / 2.0                      # bottom centre -> geometric centre
    centre = centre @ np.asarray(rotation).T + np.asarray(translation)
    centre[:, 1] += b[:, 5] / 2.0
    b[:, :3] = centre
    b[:, 6] = wrap_angle(b[:, 6] + yaw)
    return b


def shake_boxes(boxes: np.ndarray, transforms: ShakeTransforms) -> np.ndarray:
    """Shake a ``(T, 7)`` trajectory (one box per frame), e.g. a ground-truth tracklet."""
    boxes = np.asarray(boxes, np.float64)
    if boxes.ndim != 2 or boxes.shape[1] != 7 or len(boxes) != len(transforms):
        raise InputError(f"expected ({len(transforms)}, 7) boxes, got {boxes.shape}", field="boxes")
    out = boxes.copy()
    for t in np.nonzero(transforms.burst)[0]:
        out[t] = apply_transform(boxes[t], transforms.rotations[t], transforms.translations[t],
                                 transforms.angles[t, 0])[0]
    return out


def _subset(det: Detections, keep: np.ndarray) -> Detections:
    emb = None if det.embeddings is None else det.embeddings[keep]
    b3 = None if det.boxes3d is None else det.boxes3d[keep]
    return Detections(det.boxes[keep], det.scores[keep], det.classes[keep], embeddings=emb, boxes3d=b3,
                      index=det.index[keep], has_2d=det.has_2d, validate=False)


def shake_detections(candidates: Sequence[Detections], transforms: ShakeTransforms, config: ShakeConfig,
                     seed: int) -> list[Detections]:
    """Transform and (during bursts) randomly drop the candidates of each frame."""
    if len(candidates) != len(transforms):
        raise InputError(f"{len(candidates)} candidate frames for {len(transforms)} transforms",
                         field="candidates")
    _, rng = _streams(seed)
    out: list[Detections] = []
    for t, det in enumerate(candidates):
        if not transforms.burst[t] or len(det) == 0:
            out.append(det)
            continue
        if det.boxes3d is None:
            raise InputError(f"frame {t}: candidates have no 3D boxes", field="boxes3d")
        keep = rng.random(len(det)) >= config.dropout
        moved = replace_boxes3d(_subset(det, keep), apply_transform(
            det.boxes3d[keep], transforms.rotations[t], transforms.translations[t], transforms.angles[t, 0]))
        out.append(moved)
    return out


def replace_boxes3d(det: Detections, boxes3d: np.ndarray) -> Detections:
    """``det`` with new 3D boxes (all other fields shared)."""
    return Detections(det.boxes, det.scores, det.classes, embeddings=det.embeddings, boxes3d=boxes3d,
                      index=det.index, has_2d=det.has_2d, validate=False)


def shake_sequence(gt_boxes_by_frame, candidates_by_frame: Sequence[Detections], config: ShakeConfig,
                   seed: int):
    """Apply the same per-frame sensor transform to ground truth and candidates.

    ``gt_boxes_by_frame``: a ``(T, 7)`` array (one target) or a length-T sequence of ``(N_t, 7)`` /
    ``(7,)`` arrays. Returns ``(gt', candidates')`` in the same structure; candidates are also
    dropped during bursts (``config.dropout``). Level ``none`` returns the inputs unchanged.
    """
    n = len(candidates_by_frame)
    if len(gt_boxes_by_frame) != n:
        raise InputError(f"{len(gt_boxes_by_frame)} ground-truth frames but {n} candidate frames",
                         field="gt_boxes_by_frame")
    if config.is_none:
        return gt_boxes_by_frame, list(candidates_by_frame)
    tr = shake_transforms(n, config, seed)
    if isinstance(gt_boxes_by_frame, np.ndarray) and gt_boxes_by_frame.ndim == 2:
        gt_out = shake_boxes(gt_boxes_by_frame, tr)
    else:
        gt_out = []
        for t, g in enumerate(gt_boxes_by_frame):
            g = np.asarray(g, np.float64)
            moved = apply_transform(g, tr.rotations[t], tr.translations[t], tr.angles[t, 0]) \
                if tr.burst[t] else g.reshape(-1, 7).copy()
            gt_out.append(moved.reshape(g.shape))
    return gt_out, shake_detections(candidates_by_frame, tr, config, seed)

