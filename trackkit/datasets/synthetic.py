"""Synthetic detection streams with known ground truth, for speed benchmarks and tests.

Every generator returns per-frame detection arrays in the common ``(N, 6)``
``x1, y1, x2, y2, score, class`` layout (float64, rows shuffled as a detector would emit them) and,
on request, the ground truth each frame was drawn from. Generators are deterministic given ``seed``.

* :func:`crowd_scene` — static camera, a crowd of pedestrian-shaped boxes moving linearly or by a
  random walk, with missed detections, false positives and low-confidence true detections (so
  two-stage trackers see their second stage exercised).

(Moving-camera scenes are added to this module separately.)
"""
from __future__ import annotations

import hashlib
import operator
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["CrowdTruth", "crowd_scene"]


@dataclass(frozen=True)
class CrowdTruth:
    """Ground truth of a :func:`crowd_scene`.

    Attributes:
        boxes: per frame, ``(n_objects, 5)`` ``x1, y1, x2, y2, id`` of every object (ids ``1..n``).
        det_ids: per frame, the object id behind each detection row (``0`` for a false positive).
        image_size: ``(width, height)`` of the scene.
    """

    boxes: list[np.ndarray]
    det_ids: list[np.ndarray]
    image_size: tuple[float, float]


def crowd_scene(
    n_objects: int,
    n_frames: int,
    seed: int = 0,
    *,
    image_size: tuple[float, float] | None = None,
    coverage: float = 0.1,
    motion: str = "mixed",
    speed: float = 2.0,
    walk_sigma: float = 0.5,
    width_range: tuple[float, float] = (20.0, 60.0),
    aspect_range: tuple[float, float] = (2.0, 3.0),
    miss_rate: float = 0.1,
    fp_rate: float = 0.05,
    low_score_rate: float = 0.1,
    box_noise: float = 0.03,
    return_truth: bool = False,
) -> list[np.ndarray] | tuple[list[np.ndarray], CrowdTruth]:
    """A static-camera crowd: ``n_frames`` frames of about ``n_objects`` detections each.

    Args:
        n_objects: objects present in every frame (they bounce off the image border, so the count
            is constant; detections per frame are ``n_objects * (1 - miss_rate) + FPs``).
        n_frames: number of frames.
        seed: RNG seed; the same arguments give the same stream.
        image_size: ``(width, height)``; by default a 16:9 scene whose area makes the boxes cover
            ``coverage`` of it, so object density (and thus IoU-matrix sparsity) stays the same
            for every ``n_objects``.
        coverage: mean fraction of the image covered by boxes when ``image_size`` is None.
        motion: ``"linear"`` (constant velocity), ``"random_walk"`` (velocity changes by
            ``N(0, walk_sigma)`` px/frame every frame) or ``"mixed"`` (half of each).
        speed: standard deviation of the initial velocity, px/frame per axis.
        width_range: uniform range of box widths in pixels; height is ``width * aspect``.
        aspect_range: uniform range of height / width.
        miss_rate: probability that an object is not detected in a frame.
        fp_rate: expected false positives per frame, as a fraction of ``n_objects`` (Poisson).
        low_score_rate: fraction of true detections with a low score in ``[0.1, 0.3)`` (occlusion).
        box_noise: detection corner noise, standard deviation as a fraction of the box size.
        return_truth: also return a :class:`CrowdTruth`.

    Returns:
        ``dets`` (list of ``(N_t, 6)`` float64 arrays, class 0), or ``(dets, truth)``.
        True detections score in ``[0.5, 1)`` (or ``[0.1, 0.3)`` when low), false positives in
        ``[0.05, 0.5)``.
    """
    if n_objects < 0 or n_frames < 0:
        raise ValueError("n_objects and n_frames must be >= 0")
    if motion not in ("linear", "random_walk", "mixed"):
        raise ValueError(f"motion must be 'linear', 'random_walk' or 'mixed', got {motion!r}")
    rng = np.random.default_rng(seed)
    widths = rng.uniform(*width_range, n_objects)
    heights = widths * rng.uniform(*aspect_range, n_objects)
    if image_size is None:
        area = max(float((widths * heights).sum()), float(np.mean(width_range) ** 2 * 5)) / coverage
        img_h = float(np.sqrt(area * 9.0 / 16.0))
        image_size = (img_h * 16.0 / 9.0, img_h)
    img_w, img_h = float(image_size[0]), float(image_size[1])
    lo = np.stack([widths / 2.0, heights / 2.0], axis=1)
    hi = np.stack([np.maximum(img_w - widths / 2.0, widths / 2.0),
                   np.maximum(img_h - heights / 2.0, heights / 2.0)], axis=1)
    centers = rng.uniform(lo, hi)
    velocity = rng.normal(0.0, speed, (n_objects, 2))
    if motion == "linear":
        walking = np.zeros(n_objects, dtype=bool)
    elif motion == "random_walk":
        walking = np.ones(n_objects, dtype=bool)
    else:
        walking = rng.random(n_objects) < 0.5
    ids = np.arange(1, n_objects + 1, dtype=np.float64)
    sizes = np.stack([widths, heights], axis=1)
    mean_w, mean_a = float(np.mean(width_range)), float(np.mean(aspect_range))

    dets_per_frame: list[np.ndarray] = []
    truth_boxes: list[np.ndarray] = []
    truth_det_ids: list[np.ndarray] = []
    for _ in range(n_frames):
        gt = np.concatenate([centers - sizes / 2.0, centers + sizes / 2.0], axis=1)
        truth_boxes.append(np.concatenate([gt, ids[:, None]], axis=1))

        seen = rng.random(n_objects) >= miss_rate
        k = int(seen.sum())
        noise = rng.normal(0.0, box_noise, (k, 4)) * np.tile(sizes[seen], 2)
        true_boxes = gt[seen] + noise
        low = rng.random(k) < low_score_rate
        true_scores = np.where(low, rng.uniform(0.1, 0.3, k), rng.uniform(0.5, 1.0, k))

        n_fp = int(rng.poisson(fp_rate * n_objects))
        fp_w = rng.uniform(0.5, 1.5, n_fp) * mean_w
        fp_h = fp_w * mean_a
        fp_c = rng.uniform([0.0, 0.0], [img_w, img_h], (n_fp, 2))
        fp_boxes = np.stack([fp_c[:, 0] - fp_w / 2, fp_c[:, 1] - fp_h / 2,
                             fp_c[:, 0] + fp_w / 2, fp_c[:, 1] + fp_h / 2], axis=1)
        fp_scores = rng.uniform(0.05, 0.5, n_fp)

        boxes = np.concatenate([true_boxes, fp_boxes.reshape(-1, 4)])
        # keep x2 >= x1, y2 >= y1 after noise (noise is a few % of the size, so this rarely bites)
        boxes = np.concatenate([np.minimum(boxes[:, :2], boxes[:, 2:]),
                                np.maximum(boxes[:, :2], boxes[:, 2:])], axis=1)
        scores = np.concatenate([true_scores, fp_scores])
        det_ids = np.concatenate([ids[seen], np.zeros(n_fp)]).astype(np.int64)
        order = rng.permutation(len(scores))
        frame = np.zeros((len(scores), 6))
        frame[:, :4] = boxes[order]
        frame[:, 4] = scores[order]
        dets_per_frame.append(frame)
        truth_det_ids.append(det_ids[order])

        # motion step, then reflect at the borders so every object stays in view
        velocity[walking] += rng.normal(0.0, walk_sigma, (int(walking.sum()), 2))
        centers = centers + velocity
        under, over = centers < lo, centers > hi
        centers = np.where(under, 2 * lo - centers, np.where(over, 2 * hi - centers, centers))
        centers = np.clip(centers, lo, hi)
        velocity = np.where(under | over, -velocity, velocity)

    if return_truth:
        return dets_per_frame, CrowdTruth(truth_boxes, truth_det_ids, (img_w, img_h))
    return dets_per_frame


# ---------------------------------------------------------------------------------------------
# Moving-camera scenes (issue 5): a UAV-like camera over a ground plane of small moving objects.
# ---------------------------------------------------------------------------------------------
# The camera is a similarity transform world -> image per frame (position, yaw, scale = altitude);
# abrupt camera motion (UAVMOT, seed ``004_1cca9724dae8e470.txt`` §3.3 "the UAV rotates or
# accelerates suddenly") is what breaks constant-velocity Kalman + IoU association. Ground truth
# and detections are written in MOTChallenge format so ``trackkit eval`` scores trackers on them;
# frames can be rendered (textured ground, coloured objects, motion blur) for frame-based camera
# motion compensation and colour-histogram appearance.

from dataclasses import field as _field
from dataclasses import replace as _replace
from pathlib import Path as _Path
from typing import Literal as _Literal

CameraKind = _Literal["smooth", "hover", "climb", "turn", "mixed"]

# a few object colours (BGR), like the few car colours seen from above: appearance alone is ambiguous
PALETTE = np.array([[235, 235, 235], [30, 30, 30], [128, 128, 128], [40, 40, 200], [180, 90, 30],
                    [40, 170, 60], [30, 200, 230], [160, 60, 160]], dtype=np.uint8)


@dataclass(frozen=True)
class CameraMotion:
    """How the camera moves.

    ``kind``: ``smooth`` (steady flight: constant drift, slow yaw), ``hover`` (hovering with yaw
    rotation that starts, stops and reverses suddenly), ``climb`` (sudden climb / descent: the
    whole image rescales by ``scale_factor`` within ``event_frames``), ``turn`` (sudden left /
    right turns: a lateral jump of ``turn_shift`` image widths plus a yaw of ``turn_yaw_deg``,
    with motion blur that makes the detector miss ``blur_miss_rate`` of the objects), ``mixed``
    (all abrupt kinds). Events start every ``event_gap`` frames (uniform range).
    """

    kind: CameraKind = "smooth"
    drift: float = 1.5                                   # px/frame steady image drift
    drift_yaw_deg: float = 0.05                          # deg/frame steady yaw
    rotation_rate_deg: tuple[float, float] = (2.0, 4.0)  # hover: |yaw rate| when rotating
    scale_factor: tuple[float, float] = (1.3, 1.7)       # climb/descent: zoom per event
    turn_shift: tuple[float, float] = (0.08, 0.2)        # turn: lateral jump, fraction of width
    turn_yaw_deg: tuple[float, float] = (3.0, 12.0)
    event_gap: tuple[int, int] = (15, 35)
    event_frames: tuple[int, int] = (1, 3)
    blur_miss_rate: float = 0.4


@dataclass(frozen=True)
class SceneConfig:
    """A moving-camera scene; the defaults give ~40 small objects in a 960 x 540 view."""

    name: str = "smooth_flight"
    camera: CameraMotion = _field(default_factory=CameraMotion)
    n_frames: int = 200
    width: int = 960
    height: int = 540
    n_objects: int = 40                                 # expected objects in view at scale 1
    size_range: tuple[float, float] = (18.0, 40.0)      # object length in px at scale 1
    aspect_range: tuple[float, float] = (1.6, 2.4)      # length / width (vehicles seen from above)
    moving_fraction: float = 0.6
    speed_range: tuple[float, float] = (0.5, 2.5)       # px/frame at scale 1
    turn_sigma_deg: float = 2.0                         # object heading random walk per frame
    miss_rate: float = 0.05
    fp_rate: float = 1.0                                # expected false positives per frame
    box_noise: float = 0.04                             # sd of corner noise, fraction of size
    low_score_rate: float = 0.05                        # true detections scored in [0.1, 0.3)


def _scenarios() -> dict[str, SceneConfig]:
    s = SceneConfig
    return {
        "smooth_flight": s("smooth_flight", CameraMotion("smooth")),
        "hover_rotation": s("hover_rotation", CameraMotion("hover")),
        "sudden_climb": s("sudden_climb", CameraMotion("climb")),
        "sudden_turn": s("sudden_turn", CameraMotion("turn")),
        "mixed_small": s("mixed_small", CameraMotion("mixed"), size_range=(8.0, 16.0), n_objects=60),
    }


SCENARIOS: dict[str, SceneConfig] = _scenarios()


def scenario(name: str, **overrides) -> SceneConfig:
    """A named scenario (:data:`SCENARIOS`) with field overrides; ``camera__x=`` sets camera fields."""
    if name not in SCENARIOS:
        raise KeyError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    cfg = SCENARIOS[name]
    cam = {k[len("camera__"):]: v for k, v in overrides.items() if k.startswith("camera__")}
    rest = {k: v for k, v in overrides.items() if not k.startswith("camera__")}
    if cam:
        rest["camera"] = _replace(cfg.camera, **cam)
    return _replace(cfg, **rest)


def _camera_path(cfg: SceneConfig, rng: np.random.Generator):
    """Per-frame camera ``(tx, ty, yaw, scale)`` in image units, plus the blur (event) flags.

    Image point = ``scale * R(yaw) @ world + (tx, ty)`` with the world origin at the first frame's
    image centre; increments are accumulated about the image centre so rotation and zoom act
    around it (as a camera yawing or climbing in place).
    """
    cam, T = cfg.camera, cfg.n_frames
    heading = rng.uniform(0, 2 * np.pi)
    # per-frame increments about the image centre: translation (dx, dy), dyaw, log-scale
    dx = np.full(T, cam.drift * np.cos(heading))
    dy = np.full(T, cam.drift * np.sin(heading))
    dyaw = np.full(T, np.deg2rad(cam.drift_yaw_deg) * rng.choice([-1.0, 1.0]))
    dlog = np.zeros(T)
    blur = np.zeros(T, dtype=bool)
    kinds = {"smooth": (), "hover": ("hover",), "climb": ("climb",), "turn": ("turn",),
             "mixed": ("hover", "climb", "turn")}[cam.kind]
    if cam.kind == "hover":
        dx[:] = dy[:] = 0.0
        dyaw[:] = 0.0
    log_scale = 0.0
    t = int(rng.integers(cam.event_gap[0] // 2 + 1, cam.event_gap[1] // 2 + 2))
    rate = 0.0
    while kinds and t < T:
        kind = kinds[int(rng.integers(len(kinds)))]
        d = int(rng.integers(cam.event_frames[0], cam.event_frames[1] + 1))
        sl = slice(t, min(T, t + d))
        if kind == "hover":  # yaw rate switches (start / stop / reverse) and holds until the next event
            new = 0.0 if rate != 0.0 and rng.random() < 0.35 else (
                np.deg2rad(rng.uniform(*cam.rotation_rate_deg)) * rng.choice([-1.0, 1.0]))
            rate = new
            dyaw[t:] = rate
        elif kind == "climb":
            f = np.log(rng.uniform(*cam.scale_factor))
            sign = -1.0 if log_scale > 0.35 else 1.0 if log_scale < -0.35 else rng.choice([-1.0, 1.0])
            dlog[sl] = sign * f / d
            log_scale += sign * f
        else:  # turn: lateral jump + yaw, blurred
            side = rng.choice([-1.0, 1.0])
            shift = rng.uniform(*cam.turn_shift) * cfg.width * side
            ang = rng.uniform(0, 2 * np.pi)
            dx[sl] += shift * np.cos(ang) / d
            dy[sl] += shift * np.sin(ang) / d
            dyaw[sl] += np.deg2rad(rng.uniform(*cam.turn_yaw_deg)) * side / d
            blur[sl] = True
        t += d + int(rng.integers(cam.event_gap[0], cam.event_gap[1] + 1))
    dx[0] = dy[0] = dyaw[0] = dlog[0] = 0.0
    blur[0] = False
    return dx, dy, dyaw, dlog, blur


def _step_affines(cfg: SceneConfig, dx, dy, dyaw, dlog) -> np.ndarray:
    """``(T, 2, 3)`` frame-to-frame image affines (previous -> current), about the image centre."""
    T = cfg.n_frames
    c = np.array([cfg.width / 2.0, cfg.height / 2.0])
    s = np.exp(dlog)
    cos, sin = np.cos(dyaw) * s, np.sin(dyaw) * s
    M = np.stack([np.stack([cos, -sin], -1), np.stack([sin, cos], -1)], -2)  # (T, 2, 2)
    t = c[None, :] - M @ c + np.stack([dx, dy], -1)
    return np.concatenate([M, t[:, :, None]], axis=2).reshape(T, 2, 3)


def _chain(steps: np.ndarray) -> np.ndarray:
    """World (= frame-1 image) -> frame-t image affines from the per-frame steps (frames, not objects)."""
    out = np.zeros_like(steps)
    acc = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    for t in range(steps.shape[0]):
        S = steps[t]
        acc = np.column_stack([S[:, :2] @ acc[:, :2], S[:, :2] @ acc[:, 2] + S[:, 2]])
        out[t] = acc
    return out


@dataclass
class MovingCameraScene:
    """A generated scene: camera, ground truth, detections; renders frames and writes MOT files.

    Attributes:
        config, seed: what generated it.
        world_to_image: ``(T, 2, 3)`` affine of frame ``t`` (index ``t - 1``).
        steps: ``(T, 2, 3)`` true previous -> current image affine of each frame (identity first).
        blur: ``(T,)`` frames with motion blur (detector misses more).
        gt: ``(K, 7)`` ``frame, id, x1, y1, x2, y2, visibility`` of objects in view.
        dets: ``(D, 7)`` ``frame, x1, y1, x2, y2, score, gt_id`` (``gt_id`` 0 = false positive).
        colour_index: ``(n_ids + 1,)`` palette row of each object id (row 0 unused).
        corners / corner_ids: per frame, rotated-rectangle corners ``(n, 4, 2)`` of the objects
            in view and their ids (what :meth:`render` draws).
    """

    config: SceneConfig
    seed: int
    world_to_image: np.ndarray
    steps: np.ndarray
    blur: np.ndarray
    gt: np.ndarray
    dets: np.ndarray
    colour_index: np.ndarray
    corners: list[np.ndarray]
    corner_ids: list[np.ndarray]
    _texture: np.ndarray | None = None
    _tex_affine: np.ndarray | None = None

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def n_frames(self) -> int:
        return self.config.n_frames

    def frame_detections(self, frame: int):
        """:class:`~trackkit.core.Detections` of 1-based ``frame`` (index = row in :attr:`dets`)."""
        from ..core import Detections

        rows = np.nonzero(self.dets[:, 0] == frame)[0]
        return Detections(self.dets[rows, 1:5], self.dets[rows, 5], np.ones(len(rows), np.int64),
                          index=rows)

    def write(self, root: str | _Path, name: str | None = None) -> _Path:
        """Write ``<root>/<name>/{gt/gt.txt, det/det.txt, seqinfo.ini}`` (MOTChallenge layout)."""
        from .._atomic import atomic_write

        seq = _Path(root) / (name or self.name)
        (seq / "gt").mkdir(parents=True, exist_ok=True)
        (seq / "det").mkdir(parents=True, exist_ok=True)
        g = self.gt
        with atomic_write(seq / "gt" / "gt.txt") as fh:
            fh.write("".join(f"{int(r[0])},{int(r[1])},{r[2]:.3f},{r[3]:.3f},{r[4] - r[2]:.3f},"
                             f"{r[5] - r[3]:.3f},1,1,{r[6]:.4f}\n" for r in g))
        d = self.dets
        with atomic_write(seq / "det" / "det.txt") as fh:
            fh.write("".join(f"{int(r[0])},-1,{r[1]:.3f},{r[2]:.3f},{r[3] - r[1]:.3f},"
                             f"{r[4] - r[2]:.3f},{r[5]:.4f},-1,-1,-1\n" for r in d))
        with atomic_write(seq / "seqinfo.ini") as fh:
            fh.write(f"[Sequence]\nname={name or self.name}\nimDir=img1\nframeRate=30\n"
                     f"seqLength={self.n_frames}\nimWidth={self.config.width}\n"
                     f"imHeight={self.config.height}\nimExt=.jpg\n")
        return seq

    # -- rendering ---------------------------------------------------------------------------
    def _ground(self) -> tuple[np.ndarray, np.ndarray]:
        """Ground texture covering everything the camera sees, and world -> texture affine."""
        if self._texture is None:
            import cv2

            cfg = self.config
            inv = [np.linalg.inv(np.vstack([A, [0, 0, 1]]))[:2] for A in self.world_to_image]
            box = np.array([[0, 0], [cfg.width, 0], [0, cfg.height], [cfg.width, cfg.height]], float)
            pts = np.concatenate([box @ A[:, :2].T + A[:, 2] for A in inv])
            lo, hi = pts.min(axis=0) - 50, pts.max(axis=0) + 50
            res = 0.5  # texture pixels per world unit (world units = frame-1 pixels)
            size = np.ceil((hi - lo) * res).astype(int) + 1
            rng = np.random.default_rng(self.seed + 7919)
            tex = np.zeros((size[1], size[0]), np.float32)
            for k, amp in ((64, 60.0), (16, 35.0), (4, 20.0)):  # multi-scale smooth noise
                small = rng.normal(0, 1, (max(2, size[1] // k), max(2, size[0] // k))).astype(np.float32)
                tex += amp * cv2.resize(small, (size[0], size[1]), interpolation=cv2.INTER_CUBIC)
            tex = np.clip(110 + tex, 20, 235).astype(np.uint8)
            tex = cv2.cvtColor(tex, cv2.COLOR_GRAY2BGR)
            tex[..., 1] = np.clip(tex[..., 1].astype(int) + 15, 0, 255)  # greenish ground
            self._texture = tex
            self._tex_affine = np.array([[res, 0, -lo[0] * res], [0, res, -lo[1] * res]])
        return self._texture, self._tex_affine

    def render(self, frame: int) -> np.ndarray:
        """BGR uint8 image of 1-based ``frame``: warped ground, objects, blur on event frames."""
        import cv2

        cfg = self.config
        tex, W2T = self._ground()
        A = self.world_to_image[frame - 1]
        # image -> world -> texture
        inv = np.linalg.inv(np.vstack([A, [0, 0, 1]]))
        I2T = W2T @ inv
        img = cv2.warpAffine(tex, I2T, (cfg.width, cfg.height), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                             borderMode=cv2.BORDER_REFLECT)
        corners, ids = self.corners[frame - 1], self.corner_ids[frame - 1]
        if len(ids):
            col_idx = self.colour_index[ids]
            for k in np.unique(col_idx):  # one fillPoly per palette colour, not per object
                polys = np.round(corners[col_idx == k]).astype(np.int32)
                cv2.fillPoly(img, list(polys), PALETTE[k].tolist())
        if self.blur[frame - 1]:
            k = 9
            img = cv2.blur(img, (k, 1))
        noise = np.empty(img.shape[:2], np.int8)
        cv2.setRNGSeed(render_noise_seed(self.seed, frame))
        cv2.randu(noise, -6, 7)
        return cv2.add(img, noise[..., None].repeat(3, 2), dtype=cv2.CV_8U)


_C_INT_MAX = 2**31 - 1


def render_noise_seed(seed: int, frame: int) -> int:
    """The C-int seed of OpenCV's RNG for the pixel noise of ``frame`` (any ``seed >= 0``).

    ``seed * 100003 + frame`` while it fits a C int (every frame of seeds up to 21,473, frames
    up to 19,225 of seed 21,474: the mapping every published number was rendered with, kept
    unchanged); beyond, a stable hash of
    ``(seed, frame)`` mapped to the negative C ints, which the first rule never produces (OpenCV
    casts the seed to uint64, so they are distinct streams). Deterministic across runs and
    platforms (BLAKE2b, not Python's salted ``hash``). Issue 15.
    """
    seed, frame = operator.index(seed), operator.index(frame)
    if seed < 0 or frame < 0:
        raise InputError(f"seed and frame must be >= 0, got {seed}, {frame}", field="seed")
    legacy = seed * 100003 + frame
    if legacy <= _C_INT_MAX:
        return legacy
    digest = hashlib.blake2b(f"trackkit-render:{seed}:{frame}".encode(), digest_size=8).digest()
    return -1 - int.from_bytes(digest, "little") % _C_INT_MAX  # in [-2**31 + 1, -1]


def moving_camera_scene(config: SceneConfig | str = "smooth_flight", seed: int = 0) -> MovingCameraScene:
    """Generate a moving-camera scene (deterministic given ``config`` and ``seed``).

    Objects live on a ground plane (world units = frame-1 pixels), move at constant speed with a
    slowly wandering heading (``moving_fraction`` of them; the rest are parked) and are drawn as
    rotated rectangles; their ground-truth box is the axis-aligned bound of the rectangle in the
    image. Each frame every object in view (centre inside, >= half visible) is detected with
    probability ``1 - miss_rate`` (``1 - blur_miss_rate`` on blurred frames), with corner noise;
    ``fp_rate`` false positives per frame (Poisson) of plausible size land anywhere.
    """
    try:
        seed = operator.index(seed)
    except TypeError:
        raise InputError(f"seed must be an integer, got {seed!r}", field="seed") from None
    if seed < 0:
        raise InputError(f"seed must be >= 0, got {seed}", field="seed")
    cfg = SCENARIOS[config] if isinstance(config, str) else config
    rng = np.random.default_rng(seed)
    T, W, H = cfg.n_frames, cfg.width, cfg.height
    dx, dy, dyaw, dlog, blur = _camera_path(cfg, rng)
    steps = _step_affines(cfg, dx, dy, dyaw, dlog)
    world_to_image = _chain(steps)
    # world region seen over the sequence
    inv = np.linalg.inv(np.concatenate([world_to_image, np.tile([[[0, 0, 1]]], (T, 1, 1))], axis=1))[:, :2]
    img_corners = np.array([[0, 0], [W, 0], [0, H], [W, H]], float)
    pts = (img_corners[None] @ np.swapaxes(inv[:, :, :2], 1, 2) + inv[:, None, :, 2]).reshape(-1, 2)
    margin = 3 * cfg.size_range[1] + cfg.speed_range[1] * T * 0.5
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    density = cfg.n_objects / float(W * H)
    n = int(min(20000, rng.poisson(density * np.prod(hi - lo))))
    pos = rng.uniform(lo, hi, (n, 2))
    length = rng.uniform(*cfg.size_range, n)
    width = length / rng.uniform(*cfg.aspect_range, n)
    heading = rng.uniform(0, 2 * np.pi, n)
    speed = np.where(rng.random(n) < cfg.moving_fraction, rng.uniform(*cfg.speed_range, n), 0.0)
    colour_idx = np.concatenate([[0], rng.integers(0, len(PALETTE), n)])
    ids = np.arange(1, n + 1)
    gt_rows, det_rows, corners_all, corner_ids = [], [], [], []
    half = np.stack([length, width], 1) / 2.0
    unit_corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    for t in range(T):  # loop over frames; objects are arrays
        A = world_to_image[t]
        cos, sin = np.cos(heading), np.sin(heading)
        R = np.stack([np.stack([cos, -sin], -1), np.stack([sin, cos], -1)], -2)  # (n, 2, 2)
        local = unit_corners[None] * half[:, None, :]                            # (n, 4, 2)
        wc = pos[:, None, :] + local @ np.swapaxes(R, 1, 2)
        ic = wc @ A[:, :2].T + A[:, 2]                                           # (n, 4, 2)
        bmin, bmax = ic.min(axis=1), ic.max(axis=1)
        centre = (bmin + bmax) / 2.0
        inside = (centre[:, 0] >= 0) & (centre[:, 0] < W) & (centre[:, 1] >= 0) & (centre[:, 1] < H)
        clip_min = np.clip(bmin, 0, [W, H])
        clip_max = np.clip(bmax, 0, [W, H])
        area = np.prod(bmax - bmin, axis=1)
        vis = np.prod(np.clip(clip_max - clip_min, 0, None), axis=1) / np.maximum(area, 1e-9)
        sel = np.nonzero(inside & (vis > 0))[0]
        corners_all.append(ic[sel])
        corner_ids.append(ids[sel])
        gt_rows.append(np.column_stack([np.full(len(sel), t + 1), ids[sel], clip_min[sel], clip_max[sel],
                                        vis[sel]]))
        # detections
        p_miss = cfg.camera.blur_miss_rate if blur[t] else cfg.miss_rate
        det = sel[(vis[sel] >= 0.5) & (rng.random(len(sel)) >= p_miss)]
        size = bmax[det] - bmin[det]
        box = np.concatenate([bmin[det], bmax[det]], 1) + rng.normal(0, cfg.box_noise, (len(det), 4)) * np.tile(size, 2)
        low = rng.random(len(det)) < cfg.low_score_rate
        score = np.where(low, rng.uniform(0.1, 0.3, len(det)), np.clip(rng.normal(0.8, 0.1, len(det)), 0.35, 1.0))
        n_fp = int(rng.poisson(cfg.fp_rate))
        scale = float(np.sqrt(abs(np.linalg.det(A[:, :2]))))
        fl = rng.uniform(*cfg.size_range, n_fp) * scale
        fw = fl / rng.uniform(*cfg.aspect_range, n_fp)
        swap = rng.random(n_fp) < 0.5
        fsz = np.where(swap[:, None], np.stack([fw, fl], 1), np.stack([fl, fw], 1))
        fc = rng.uniform([0, 0], [W, H], (n_fp, 2))
        fbox = np.concatenate([fc - fsz / 2, fc + fsz / 2], 1)
        fscore = rng.uniform(0.1, 0.6, n_fp)
        boxes = np.concatenate([box, fbox])
        boxes = np.concatenate([np.minimum(boxes[:, :2], boxes[:, 2:]), np.maximum(boxes[:, :2], boxes[:, 2:])], 1)
        boxes = np.concatenate([np.clip(boxes[:, :2], 0, [W, H]), np.clip(boxes[:, 2:], 0, [W, H])], 1)
        keep = ((boxes[:, 2:] - boxes[:, :2]) > 1.0).all(axis=1)
        gid = np.concatenate([ids[det], np.zeros(n_fp, int)])
        sc = np.concatenate([score, fscore])
        order = rng.permutation(int(keep.sum()))
        det_rows.append(np.column_stack([np.full(int(keep.sum()), t + 1), boxes[keep], sc[keep],
                                         gid[keep]])[order])
        # object motion (world), heading random walk
        heading = heading + np.deg2rad(cfg.turn_sigma_deg) * rng.normal(0, 1, n) * (speed > 0)
        pos = pos + speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], 1)
    scene = MovingCameraScene(cfg, seed, world_to_image, steps, blur,
                              np.concatenate(gt_rows) if gt_rows else np.zeros((0, 7)),
                              np.concatenate(det_rows) if det_rows else np.zeros((0, 7)),
                              colour_idx, corners_all, corner_ids)
    return scene


__all__ += ["PALETTE", "SCENARIOS", "CameraMotion", "MovingCameraScene", "SceneConfig", "moving_camera_scene",
            "scenario"]
