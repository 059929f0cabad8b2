"""POLG: pseudo object lists from ground-truth tracks (seed ``000_cfec5edbbe82154e.txt`` §IV-B1).

The seed emulates black-box sensors by perturbing ground-truth boxes: "we independently perturb
its position, velocity, and size with Gaussian noise whose standard deviation is randomly sampled
from [0, 0.06]", plus an object drop rate 0.2, a false-positive rate 0.1 and a label change rate
0.3 (§IV-B1). The entries are those of eq. 1 (§III-A): ``o = (p, s, yaw, v, class, sigma)``.

**Metric reading of the noise** (the seed inherits MMDetection3D's normalised box coordinates,
which have no single metric meaning). Per object three levels ``u_p, u_v, u_s ~ U[0, noise]``
are drawn independently, then

* position: ``p + N(0, (u_p * position_scale)^2)`` on each of ``x, y, z``, ``position_scale = 10 m``
  by default, i.e. std up to 0.6 m (mean 0.3 m) at ``noise = 0.06``. Why a fixed metric scale: the
  DETR-style normalisation over the nuScenes range (102.4 m) would give up to 6 m, worse than any
  object-list sensor; a size-relative reading would give a pedestrian 5 cm, better than any. 0.3-0.6 m
  is the accuracy class of automotive radar / V2X object lists;
* velocity: ``v + N(0, (u_v * velocity_scale)^2)`` per ground-plane axis, ``velocity_scale = 1 m/frame``
  (10 m/s at KITTI's 10 Hz, a fast urban car), i.e. std up to 0.06 m/frame = 0.6 m/s;
* size: ``s * (1 + N(0, u_s^2))`` per ``l, w, h`` — relative to the object's own size (std up to 6 %),
  floored at 10 % of the true size so boxes stay valid;
* yaw is not perturbed (the seed names position, velocity and size only).

The stated uncertainty is the drawn position std: ``sigma = u_p * position_scale`` metres, also for
false positives (a source does not know which of its objects are false). Velocities are the ground
truth tracks' finite differences (:func:`track_velocities`). Randomness is seeded per sequence
from ``(seed, key)`` with CRC-32 (stable across runs and Python versions), with independent streams
for noise, drops, label changes and false positives, so e.g. a drop-rate sweep keeps the same noise.
"""
from __future__ import annotations

import zlib
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..io.kitti import KittiTable
from .objects import PRIOR_CLASSES, ObjectList, ObjectListStream, ground_axes

__all__ = ["LABEL_CHANGE_CLASSES", "POLGConfig", "generate_object_lists", "sequence_seed", "track_velocities",
           "uninformative_object_lists"]

# a label change picks uniformly among these (minus the object's own class), seed §IV-B1
LABEL_CHANGE_CLASSES: tuple[int, ...] = tuple(PRIOR_CLASSES[c] for c in ("Car", "Pedestrian", "Cyclist"))
_MIN_SIZE_FACTOR = 0.1
_KNOWN_IDS = frozenset(PRIOR_CLASSES.values())


@dataclass(frozen=True)
class POLGConfig:
    """POLG settings; defaults are the seed's (§IV-B1). See the module docstring for the scales.

    Attributes:
        noise: upper bound of the per-object noise level ``u ~ U[0, noise]`` (seed 0.06).
        drop: probability that a ground-truth object is missing from a list (seed 0.2).
        fp: expected false positives per ground-truth object of the frame (Poisson; seed 0.1).
        label_change: probability that a kept object reports another class (seed 0.3).
        delay: frames between a list's stamp and its arrival (``arrival = stamp + delay``).
        period: a list every ``period`` frames (stamps ``0, period, ...``): a slower source.
        seed: base seed; the sequence key is mixed in (:func:`sequence_seed`).
        position_scale: metres of position std per unit of ``u`` (default 10: std <= 0.6 m).
        velocity_scale: metres/frame of velocity std per unit of ``u`` (default 1).
    """

    noise: float = 0.06
    drop: float = 0.2
    fp: float = 0.1
    label_change: float = 0.3
    delay: int = 0
    period: int = 1
    seed: int = 0
    position_scale: float = 10.0
    velocity_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("noise", "fp", "position_scale", "velocity_scale"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0:
                raise InputError(f"expected a finite value >= 0, got {getattr(self, name)!r}", field=name)
        for name in ("drop", "label_change"):
            value = float(getattr(self, name))
            if not 0.0 <= value <= 1.0:
                raise InputError(f"expected a probability in [0, 1], got {value!r}", field=name)
        for name, low in (("delay", 0), ("period", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < low:
                raise InputError(f"expected an integer >= {low}, got {value!r}", field=name)
        if isinstance(self.seed, bool) or int(self.seed) != self.seed:
            raise InputError(f"expected an integer, got {self.seed!r}", field="seed")

    @property
    def max_position_std(self) -> float:
        """Largest position std (and reported sigma), metres: ``noise * position_scale``."""
        return self.noise * self.position_scale


def sequence_seed(seed: int, key: str = "", salt: str = "polg") -> np.random.SeedSequence:
    """A seed sequence from ``(seed, key)``, stable across processes (CRC-32, not ``hash()``)."""
    return np.random.SeedSequence([int(seed) & 0xFFFFFFFF, zlib.crc32(f"{salt}:{key}".encode())])


def track_velocities(frames: np.ndarray, ids: np.ndarray, boxes3d: np.ndarray,
                     frame: str = "camera") -> np.ndarray:
    """``(N, 2)`` ground-plane velocities, metres/frame, by finite differences along each track.

    Central difference ``(p_next - p_prev) / (f_next - f_prev)`` inside a track (gaps use the real
    frame distance), forward at a track's first frame, backward at its last; 0 for single-frame
    tracks, rows with id ``-1`` and duplicate (id, frame) rows.
    """
    frames = np.asarray(frames, dtype=np.int64)
    ids = np.asarray(ids, dtype=np.int64)
    a, b = ground_axes(frame)
    pos = np.asarray(boxes3d, dtype=np.float64)[:, [a, b]]
    n = len(frames)
    vel = np.zeros((n, 2))
    if n == 0:
        return vel
    order = np.lexsort((frames, ids))
    sid = ids[order]
    has_prev = np.r_[False, sid[1:] == sid[:-1]] & (sid >= 0)
    has_next = np.r_[sid[1:] == sid[:-1], False] & (sid >= 0)
    k = np.arange(n)
    prev = np.where(has_prev, k - 1, k)
    nxt = np.where(has_next, k + 1, k)
    f = frames[order]
    p = pos[order]
    dt = (f[nxt] - f[prev]).astype(np.float64)
    ok = dt > 0
    v = np.zeros((n, 2))
    v[ok] = (p[nxt[ok]] - p[prev[ok]]) / dt[ok, None]
    vel[order] = v
    return vel


def _class_ids(classes: Iterable[str | int] | None) -> np.ndarray:
    if classes is None:
        return np.array(sorted(PRIOR_CLASSES.values()), dtype=np.int64)
    out = []
    for c in classes:
        if isinstance(c, str) and c in PRIOR_CLASSES:
            out.append(PRIOR_CLASSES[c])
        elif isinstance(c, (int, np.integer)) and not isinstance(c, bool) and int(c) in _KNOWN_IDS:
            out.append(int(c))
        else:
            raise InputError(f"unknown class {c!r}, expected one of {', '.join(PRIOR_CLASSES)}",
                             field="classes")
    return np.array(sorted(set(out)), dtype=np.int64)


class _GroundTruth:
    """The labels' objects of the wanted classes (DontCare excluded), sorted by frame."""

    def __init__(self, labels: KittiTable, classes: Iterable[str | int] | None) -> None:
        types = np.asarray(labels.types, dtype=object)
        cls = np.array([PRIOR_CLASSES.get(str(t), 0) for t in types], dtype=np.int64)
        keep = np.isin(cls, _class_ids(classes))
        order = np.argsort(labels.frames[keep], kind="stable")
        self.n_frames = labels.n_frames
        self.frames = labels.frames[keep][order]
        self.ids = labels.ids[keep][order]
        self.classes = cls[keep][order]
        self.boxes3d = labels.boxes3d[keep][order]
        self.velocities = track_velocities(self.frames, self.ids, self.boxes3d, "camera")
        self.bounds = np.searchsorted(self.frames, np.arange(self.n_frames + 1))
        self.counts = np.diff(self.bounds)
        if len(self.frames):
            self.low, self.high = self.boxes3d[:, :3].min(axis=0), self.boxes3d[:, :3].max(axis=0)
        else:  # nothing to imitate: a KITTI-like field of view (x right, y down, z forward)
            self.low, self.high = np.array([-20.0, 1.0, 5.0]), np.array([20.0, 2.0, 60.0])
        self.next_id = int(self.ids.max()) + 1 if len(self.ids) else 0


def _random_objects(gt: _GroundTruth, n: int, rng: np.random.Generator, config: POLGConfig,
                    noise_rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``n`` boxes carrying no per-object information: uniform positions over the scene's range,
    class, size and velocity of a random ground-truth object (size jittered), uniform yaw, and a
    sigma drawn like a real entry's. Returns boxes, velocities, classes, sigma."""
    boxes = np.empty((n, 7))
    boxes[:, :3] = rng.uniform(gt.low, gt.high, size=(n, 3))
    if len(gt.frames):
        donor = rng.integers(0, len(gt.frames), n)
        size, vel, cls = gt.boxes3d[donor, 3:6], gt.velocities[donor], gt.classes[donor]
    else:
        size = np.tile([3.9, 1.6, 1.5], (n, 1))
        vel, cls = np.zeros((n, 2)), np.full(n, PRIOR_CLASSES["Car"], dtype=np.int64)
    u_s = noise_rng.uniform(0, config.noise, n)
    boxes[:, 3:6] = size * np.maximum(1 + noise_rng.standard_normal((n, 3)) * u_s[:, None], _MIN_SIZE_FACTOR)
    boxes[:, 6] = rng.uniform(-np.pi, np.pi, n)
    sigma = noise_rng.uniform(0, config.noise, n) * config.position_scale
    return boxes, vel.copy(), cls.copy(), sigma


def _assemble(gt: _GroundTruth, config: POLGConfig, per_frame) -> ObjectListStream:
    lists = []
    for f in range(0, gt.n_frames, config.period):
        boxes, vel, cls, sigma, ids = per_frame(f)
        lists.append(ObjectList(f, f + config.delay, boxes, vel, cls, sigma, ids, "camera"))
    return ObjectListStream(lists, frame="camera")


def generate_object_lists(labels: KittiTable, config: POLGConfig = POLGConfig(),
                          classes: Iterable[str | int] | None = None, key: str = "") -> ObjectListStream:
    """POLG object lists from KITTI labels: one list per frame ``0 .. n_frames-1`` (every ``period``).

    Per ground-truth object of ``classes`` (names or ids of ``PRIOR_CLASSES``; default all types
    but DontCare): Gaussian noise on position, velocity and size (module docstring), dropped with
    probability ``drop``, class changed with probability ``label_change`` to another of Car /
    Pedestrian / Cyclist; plus ``Poisson(fp * n_frame_objects)`` false positives
    (:func:`_random_objects`) with fresh ids never reused. Kept objects keep their track id.
    ``stamp = frame``, ``arrival = frame + delay``; ``key`` (e.g. the sequence name) varies the
    random stream per sequence. With ``noise = drop = fp = label_change = 0`` the lists are the
    ground-truth boxes with finite-difference velocities and ``sigma = 0``.
    """
    gt = _GroundTruth(labels, classes)
    noise_rng, drop_rng, label_rng, fp_rng, fp_noise_rng = (
        np.random.default_rng(s) for s in sequence_seed(config.seed, key).spawn(5))
    n = len(gt.frames)
    u = noise_rng.uniform(0, config.noise, size=(n, 3))  # position, velocity, size levels
    boxes = gt.boxes3d.copy()
    boxes[:, :3] += noise_rng.standard_normal((n, 3)) * (u[:, :1] * config.position_scale)
    vel = gt.velocities + noise_rng.standard_normal((n, 2)) * (u[:, 1:2] * config.velocity_scale)
    boxes[:, 3:6] *= np.maximum(1 + noise_rng.standard_normal((n, 3)) * u[:, 2:3], _MIN_SIZE_FACTOR)
    sigma = u[:, 0] * config.position_scale
    keep = drop_rng.random(n) >= config.drop
    cls = gt.classes.copy()
    change = label_rng.random(n) < config.label_change
    pick = label_rng.random(n)
    for k in np.flatnonzero(change):
        others = [c for c in LABEL_CHANGE_CLASSES if c != cls[k]]
        cls[k] = others[min(int(pick[k] * len(others)), len(others) - 1)]
    n_fp = fp_rng.poisson(config.fp * gt.counts) if config.fp > 0 else np.zeros(gt.n_frames, dtype=np.int64)
    fp_bounds = np.r_[0, np.cumsum(n_fp)]
    fp_boxes, fp_vel, fp_cls, fp_sigma = _random_objects(gt, int(fp_bounds[-1]), fp_rng, config, fp_noise_rng)
    fp_ids = gt.next_id + np.arange(int(fp_bounds[-1]), dtype=np.int64)

    def per_frame(f: int):
        s, e = gt.bounds[f], gt.bounds[f + 1]
        sel = np.arange(s, e)[keep[s:e]]
        a, b = fp_bounds[f], fp_bounds[f + 1]
        return (np.concatenate([boxes[sel], fp_boxes[a:b]]), np.concatenate([vel[sel], fp_vel[a:b]]),
                np.concatenate([cls[sel], fp_cls[a:b]]), np.concatenate([sigma[sel], fp_sigma[a:b]]),
                np.concatenate([gt.ids[sel], fp_ids[a:b]]))

    return _assemble(gt, config, per_frame)


def uninformative_object_lists(labels: KittiTable, config: POLGConfig = POLGConfig(),
                               classes: Iterable[str | int] | None = None, key: str = "") -> ObjectListStream:
    """Object lists that carry no information about the scene's objects (the benchmark's ``priors: "noise"``).

    Each frame's list has as many entries as the frame has ground-truth objects of ``classes``
    (the count statistics of the ground truth, and so the same cost to the consumer as real lists),
    but every entry is random: position uniform over the sequence's ground-truth range, class, size
    and velocity of a random ground-truth object of the sequence, uniform yaw, fresh ids, and
    ``sigma`` drawn as in POLG (``U[0, noise] * position_scale``) so that the stated confidence does not
    give them away. Uses ``config.noise``, ``position_scale``, ``delay``, ``period`` and ``seed``; the
    rates (drop, fp, label change) do not apply.
    """
    gt = _GroundTruth(labels, classes)
    rng, noise_rng = (np.random.default_rng(s) for s in sequence_seed(config.seed, key, "noise").spawn(2))
    total = int(gt.counts.sum())
    boxes, vel, cls, sigma = _random_objects(gt, total, rng, config, noise_rng)
    ids = gt.next_id + np.arange(total, dtype=np.int64)
    bounds = gt.bounds

    def per_frame(f: int):
        s, e = bounds[f], bounds[f + 1]
        return boxes[s:e], vel[s:e], cls[s:e], sigma[s:e], ids[s:e]

    return _assemble(gt, config, per_frame)
