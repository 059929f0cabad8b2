"""CenterNet / DLA-34 heads (LMOT, UAVMOT, FairMOT): decode heatmap, size, offset, displacement, ID heads.

Model contract (CenterNet/FairMOT, all names configurable in :class:`CenterNetConfig`): input
``image`` float32 ``(B, 3, H, W)`` RGB in ``[0, 1]``; outputs at stride ``s`` (4):

* ``hm`` ``(B, C, H/s, W/s)`` centre heatmap *logits* (the sigmoid is applied here; LMOT
  ``002_4e0012e449358679.txt`` §III-D "we apply a sigmoid function to the output of the heatmap head");
* ``wh`` ``(B, 2, H/s, W/s)`` box width/height (or ``(B, 4, ...)`` left/top/right/bottom distances,
  FairMOT's ``ltrb``) in output-stride units;
* ``reg`` ``(B, 2, H/s, W/s)`` sub-pixel centre offset in output-stride units (optional);
* ``tracking`` ``(B, 2, H/s, W/s)`` LMOT's displacement head, §III-D: the object's centre
  displacement between the previous and the current frame (optional);
* ``id`` ``(B, D, H/s, W/s)`` the ID-embedding head of FairMOT/UAVMOT (``004_1cca9724dae8e470.txt``
  §3.2, ``F_ID``) gathered at the peaks and L2-normalised (optional).

Optional recurrent inputs (LMOT §III-B/Fig. 2 "the previous image frame and its corresponding
heatmap of detections' centres", as CenterTrack): when the model declares an input named
``prev_image`` and/or ``prev_hm`` (names configurable), the detector feeds the previous frame's
preprocessed image (the current one on the first frame, as CenterTrack) and a heatmap rendered
from the previous frame's detections (:func:`render_prev_heatmap`: CornerNet/CenterTrack Gaussian
peaks of value 1 at their centres, zero on the first frame). Frames are then run one at a time,
in order; :meth:`CenterNetDetector.reset` starts a new sequence and
:meth:`CenterNetDetector.set_previous` lets a tracker feed its tracks instead (CenterTrack renders
the previous *tracks*). The ``tracking`` head's displacement is returned per detection in
``extras`` (``displacement``, ``previous_centers``, ``previous_boxes``: frame pixels) and as
``Detections.previous_boxes``, which ``LMOTConfig(motion_cue="displacement")`` associates with.

Decoding (:func:`decode_centernet`) is vectorized: 3x3 max-pool peak extraction on the logits
(the sigmoid is monotone, so peaks and ranking are the same and it is applied to the K survivors
only), top-K over all classes and positions, gather of the other heads at the peaks, boxes in
network-input pixels; :class:`CenterNetDetector` then inverts the letterbox.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..core import Detections
from ..errors import InputError
from .base import BaseDetector, DetectorOutput, InputSpec, Letterbox, as_frame_list, check_config, preprocess
from .runtime import load_runtime

__all__ = ["CenterNetConfig", "CenterNetDecoded", "CenterNetDetector", "decode_centernet", "gaussian_radius",
           "maxpool_peaks", "render_prev_heatmap"]


@dataclass(frozen=True)
class CenterNetConfig:
    """How to read a CenterNet-style model's outputs.

    Attributes:
        stride: output stride (4 for DLA-34; LMOT 544x960 input -> 136x240 heads, §IV-A).
        top_k: peaks kept per frame before the score threshold (CenterNet: 100, FairMOT: 500).
        score_threshold: minimum sigmoid score kept. Low by default so two-stage trackers (LMOT's
            high/low split at 0.3, §III-E) see the low-score detections too.
        pool_size: peak-extraction max-pool kernel (3 in CenterNet).
        hm, wh, reg, tracking, id: output names; a missing optional output is skipped.
        output_order: names given to positional outputs of a torch model returning a tuple.
        displacement: sign convention of the tracking head: ``"current_minus_previous"`` (LMOT's
            ``d^(t,t-1)``, §III-D) or ``"previous_minus_current"`` (CenterTrack's ``tracking``).
        normalize_embeddings: L2-normalise ID embeddings (FairMOT's ``F.normalize``).
        hm_is_logit: False when the model already applies the sigmoid.
        size_multiple: without a declared input size, frames are padded up to a multiple of
            this (32: DLA-34 downsamples to 1/32 before upsampling back to 1/4).
        prev_image, prev_hm: names of the optional recurrent inputs (previous preprocessed
            frame, previous-detection heatmap); used only when the model declares them.
        input_names: positional input names of a torch model (ONNX models declare theirs);
            None: ``(image,)``.
        prev_hm_threshold: previous detections at or above this score are drawn into
            ``prev_hm`` (CenterTrack's ``pre_thresh``, default its track threshold 0.3 = LMOT's
            high threshold §IV-C).
        prev_hm_stride: input pixels per ``prev_hm`` cell; None: from the model's declared
            ``prev_hm`` shape, else ``stride`` (output resolution). CenterTrack's models take
            the input resolution (1).
        prev_hm_min_overlap: CornerNet's ``min_overlap`` of the Gaussian radius (0.7).
    """

    stride: int = 4
    top_k: int = 128
    score_threshold: float = 0.1
    pool_size: int = 3
    hm: str = "hm"
    wh: str = "wh"
    reg: str = "reg"
    tracking: str = "tracking"
    id: str = "id"
    output_order: tuple[str, ...] = ("hm", "wh", "reg")
    displacement: str = "current_minus_previous"
    normalize_embeddings: bool = True
    hm_is_logit: bool = True
    size_multiple: int = 32
    prev_image: str = "prev_image"
    prev_hm: str = "prev_hm"
    input_names: tuple[str, ...] | None = None
    prev_hm_threshold: float = 0.3
    prev_hm_stride: int | None = None
    prev_hm_min_overlap: float = 0.7

    def __post_init__(self) -> None:
        check_config(self, {"stride": (1, 64, True), "top_k": (1, 100_000, True), "score_threshold": (0, 1, False),
                            "pool_size": (1, 31, True), "size_multiple": (1, 1024, True),
                            "prev_hm_threshold": (0, 1, False), "prev_hm_stride": (1, 64, True),
                            "prev_hm_min_overlap": (0, 1, False, True)})
        if self.pool_size % 2 == 0:
            raise InputError(f"the peak max-pool kernel must be odd, got {self.pool_size}", field="pool_size")


@dataclass
class CenterNetDecoded:
    """One frame of decoded peaks, boxes in network-input pixels, sorted by descending score."""

    boxes: np.ndarray          # (K, 4) xyxy
    scores: np.ndarray         # (K,)
    classes: np.ndarray        # (K,) int64 heatmap channel
    centers: np.ndarray        # (K, 2) x, y
    cells: np.ndarray          # (K, 2) integer peak x, y on the head grid
    displacement: np.ndarray | None = None   # (K, 2) input pixels
    embeddings: np.ndarray | None = None     # (K, D)


def maxpool_peaks(hm: np.ndarray, size: int = 3) -> np.ndarray:
    """Mask of local maxima: ``hm == maxpool(hm, size, stride 1, same padding)`` over the last 2 axes.

    Equals CenterNet's ``_nms`` (``F.max_pool2d(heat, 3, 1, 1)`` then ``hmax == heat``); plateaus keep
    every tied cell, as there.
    """
    if size == 1:
        return np.ones(hm.shape, dtype=bool)
    if size == 3:
        m = hm.copy()
        np.maximum(m[..., 1:, :], hm[..., :-1, :], out=m[..., 1:, :])
        np.maximum(m[..., :-1, :], hm[..., 1:, :], out=m[..., :-1, :])
        n = m.copy()
        np.maximum(n[..., :, 1:], m[..., :, :-1], out=n[..., :, 1:])
        np.maximum(n[..., :, :-1], m[..., :, 1:], out=n[..., :, :-1])
        return n == hm
    if size % 2 == 0:
        raise InputError(f"pool size must be odd, got {size}", field="pool_size")
    from scipy.ndimage import maximum_filter

    fp = np.zeros((1,) * (hm.ndim - 2) + (size, size), dtype=bool)
    fp[..., :, :] = True
    return maximum_filter(hm, footprint=fp, mode="constant", cval=-np.inf) == hm


def gaussian_radius(height: np.ndarray, width: np.ndarray, min_overlap: float = 0.7) -> np.ndarray:
    """CornerNet's ``gaussian_radius`` (as used by CenterNet/CenterTrack, including its ``r1``).

    The radius within which a corner shift keeps IoU >= ``min_overlap``; vectorized over boxes.
    """
    h, w = np.asarray(height, np.float64), np.asarray(width, np.float64)
    b1 = h + w
    c1 = w * h * (1 - min_overlap) / (1 + min_overlap)
    r1 = (b1 + np.sqrt(np.maximum(b1 ** 2 - 4 * c1, 0))) / 2
    b2 = 2 * (h + w)
    c2 = (1 - min_overlap) * w * h
    r2 = (b2 + np.sqrt(np.maximum(b2 ** 2 - 16 * c2, 0))) / 2
    a3 = 4 * min_overlap
    b3 = -2 * min_overlap * (h + w)
    c3 = (min_overlap - 1) * w * h
    r3 = (b3 + np.sqrt(np.maximum(b3 ** 2 - 4 * a3 * c3, 0))) / 2
    return np.minimum(np.minimum(r1, r2), r3)


def render_prev_heatmap(boxes: np.ndarray, shape: tuple[int, int], classes: np.ndarray | None = None,
                        channels: int = 1, min_overlap: float = 0.7) -> np.ndarray:
    """CenterTrack's ``pre_hm``: ``(channels, H, W)`` float32, a Gaussian of peak 1 per box.

    ``boxes`` ``(N, 4)`` xyxy in heatmap cells. As CenterTrack's ``_get_additional_inputs``:
    radius ``max(0, int(gaussian_radius(ceil(h), ceil(w))))``, centre truncated to an integer
    cell, ``sigma = (2r + 1) / 6``, overlapping peaks combined by maximum (``draw_umich_gaussian``).
    With one channel all classes share it; else class ``c`` goes to channel ``c`` (others skipped).
    """
    H, W = shape
    hm = np.zeros((channels, H, W), np.float32)
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    if not len(boxes):
        return hm
    cls = np.zeros(len(boxes), np.int64) if classes is None or channels == 1 else np.asarray(classes)
    bh, bw = boxes[:, 3] - boxes[:, 1], boxes[:, 2] - boxes[:, 0]
    radius = np.maximum(0, gaussian_radius(np.ceil(bh), np.ceil(bw), min_overlap).astype(np.int64))
    cx = ((boxes[:, 0] + boxes[:, 2]) / 2).astype(np.int64)
    cy = ((boxes[:, 1] + boxes[:, 3]) / 2).astype(np.int64)
    for x, y, r, c, h_ok in zip(cx, cy, radius, cls, (bh > 0) & (bw > 0)):
        if not h_ok or not (0 <= c < channels) or not (0 <= x < W and 0 <= y < H):
            continue
        sigma = (2 * r + 1) / 6
        x0, x1, y0, y1 = max(0, x - r), min(W, x + r + 1), max(0, y - r), min(H, y + r + 1)
        yy, xx = np.mgrid[y0 - y:y1 - y, x0 - x:x1 - x]
        g = np.exp(-(xx * xx + yy * yy) / (2 * sigma * sigma))
        g[g < np.finfo(g.dtype).eps * g.max()] = 0
        np.maximum(hm[c, y0:y1, x0:x1], g, out=hm[c, y0:y1, x0:x1])
    return hm


def _logit(p: float) -> float:
    p = min(max(p, 1e-12), 1 - 1e-12)
    return float(np.log(p / (1 - p)))


def decode_centernet(hm: np.ndarray, wh: np.ndarray, reg: np.ndarray | None = None,
                     tracking: np.ndarray | None = None, id_feat: np.ndarray | None = None,
                     config: CenterNetConfig = CenterNetConfig()) -> list[CenterNetDecoded]:
    """Decode a batch of CenterNet head outputs (arrays ``(B, ., H, W)``) into peaks per frame.

    Boxes: centre ``(x + reg_x, y + reg_y)`` on the head grid, half sizes from ``wh`` (or the four
    ``ltrb`` distances), all times ``stride`` -> network-input pixels.
    """
    hm = np.asarray(hm)
    if hm.ndim == 3:
        hm, wh = hm[None], np.asarray(wh)[None]
        reg = None if reg is None else np.asarray(reg)[None]
        tracking = None if tracking is None else np.asarray(tracking)[None]
        id_feat = None if id_feat is None else np.asarray(id_feat)[None]
    if hm.ndim != 4:
        raise InputError(f"heatmap must be (B, C, H, W), got {hm.shape}", field=config.hm)
    B, _C, H, W = hm.shape
    wh = np.asarray(wh)
    if wh.shape[0] != B or wh.shape[1] not in (2, 4) or wh.shape[2:] != (H, W):
        raise InputError(f"size head must be (B, 2|4, {H}, {W}), got {wh.shape}", field=config.wh)
    for name, arr, ch in ((config.reg, reg, 2), (config.tracking, tracking, 2)):
        if arr is not None and (arr.shape[0] != B or arr.shape[1] != ch or arr.shape[2:] != (H, W)):
            raise InputError(f"must be (B, {ch}, {H}, {W}), got {arr.shape}", field=name)
    if id_feat is not None and (id_feat.shape[0] != B or id_feat.shape[2:] != (H, W)):
        raise InputError(f"must be (B, D, {H}, {W}), got {id_feat.shape}", field=config.id)

    thr = _logit(config.score_threshold) if config.hm_is_logit else config.score_threshold
    peaks = maxpool_peaks(hm, config.pool_size)
    peaks &= hm >= thr
    flat_hm = hm.reshape(B, -1)
    flat_peaks = peaks.reshape(B, -1)
    hw = H * W
    s = float(config.stride)
    out: list[CenterNetDecoded] = []
    for b in range(B):  # batch is small; everything inside is per-frame vectorized
        cand = np.flatnonzero(flat_peaks[b])
        vals = flat_hm[b, cand]
        if cand.size > config.top_k:
            part = np.argpartition(-vals, config.top_k - 1)[:config.top_k]
            cand, vals = cand[part], vals[part]
        order = np.argsort(-vals, kind="stable")
        cand, vals = cand[order], vals[order]
        cls = cand // hw
        pos = cand % hw
        ys, xs = pos // W, pos % W
        scores = 1.0 / (1.0 + np.exp(-vals.astype(np.float64))) if config.hm_is_logit else vals.astype(np.float64)
        cx, cy = xs.astype(np.float64), ys.astype(np.float64)
        if reg is not None:
            cx = cx + reg[b, 0, ys, xs]
            cy = cy + reg[b, 1, ys, xs]
        if wh.shape[1] == 2:
            w, h = wh[b, 0, ys, xs], wh[b, 1, ys, xs]
            boxes = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1)
        else:  # ltrb distances from the centre (FairMOT)
            boxes = np.stack([cx - wh[b, 0, ys, xs], cy - wh[b, 1, ys, xs],
                              cx + wh[b, 2, ys, xs], cy + wh[b, 3, ys, xs]], axis=1)
        boxes = boxes.astype(np.float64) * s
        disp = None
        if tracking is not None:
            disp = np.stack([tracking[b, 0, ys, xs], tracking[b, 1, ys, xs]], axis=1).astype(np.float64) * s
        emb = None
        if id_feat is not None:
            emb = id_feat[b][:, ys, xs].T.astype(np.float64)
            if config.normalize_embeddings and emb.size:
                emb = emb / np.maximum(np.linalg.norm(emb, axis=1, keepdims=True), 1e-12)
        out.append(CenterNetDecoded(boxes=boxes, scores=scores, classes=cls.astype(np.int64),
                                    centers=np.stack([cx, cy], axis=1) * s,
                                    cells=np.stack([xs, ys], axis=1).astype(np.int64),
                                    displacement=disp, embeddings=emb))
    return out


class CenterNetDetector(BaseDetector):
    """A CenterNet-style model (ONNX or torch) as a :class:`~trackkit.detectors.base.Detector`.

    Args:
        model: ``.onnx`` / ``.pt`` / ``.ts`` path, a torch module, or a runtime.
        config: output names, stride, top-K, threshold (:class:`CenterNetConfig`).
        input_spec: network input; by default the ONNX model's static input size (else the
            frame size padded up to a multiple of ``config.size_multiple``), letterboxed, RGB in
            ``[0, 1]``.
        device: ``auto`` (default: GPU when the runtime has one), ``cpu`` or ``gpu``.

    A model declaring ``config.prev_image`` / ``config.prev_hm`` inputs is *recurrent*
    (:attr:`recurrent_inputs`): frames are run one by one and fed the previous frame and the
    heatmap of its detections (see the module docstring). Call :meth:`reset` between sequences.
    """

    def __init__(self, model: Any, config: CenterNetConfig = CenterNetConfig(),
                 input_spec: InputSpec | None = None, device: str = "auto") -> None:
        self.config = config
        self.runtime = load_runtime(model, device=device, output_names=list(config.output_order),
                                    input_names=config.input_names)
        self.input_spec = input_spec or InputSpec(size=_static_hw(self.runtime))
        self.max_batch = _static_batch(self.runtime)
        names = list(getattr(self.runtime, "input_names", None) or [self.input_spec.input_name])
        #: the recurrent inputs this model declares (subset of ``(prev_image, prev_hm)``)
        self.recurrent_inputs: tuple[str, ...] = tuple(n for n in (config.prev_image, config.prev_hm)
                                                       if n in names)
        self.reset()

    def reset(self) -> None:
        """Start a new sequence: the next frame is fed as its own previous frame, empty heatmap."""
        self._prev_batch: np.ndarray | None = None
        self._prev_boxes = np.zeros((0, 4))
        self._prev_classes = np.zeros(0, np.int64)

    def set_previous(self, boxes: np.ndarray, classes: np.ndarray | None = None) -> None:
        """Boxes (``(N, 4)`` xyxy, frame pixels) to render into the next frame's ``prev_hm``.

        By default the detector feeds back its own detections above ``prev_hm_threshold``;
        CenterTrack feeds the tracker's output instead: call this after ``tracker.update``.
        """
        boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
        self._prev_boxes = boxes
        self._prev_classes = (np.zeros(len(boxes), np.int64) if classes is None
                              else np.asarray(classes, np.int64).reshape(-1))

    def run(self, batch: np.ndarray, extra: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Run the network on a preprocessed ``(B, 3, H, W)`` batch (split if the model is batch-1)."""
        name = self.input_spec.input_name
        if extra:
            return self.runtime.run({name: batch, **extra})
        if self.max_batch is None or batch.shape[0] <= self.max_batch:
            return self.runtime.run({name: batch})
        parts = [self.runtime.run({name: batch[i:i + 1]}) for i in range(batch.shape[0])]
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    def _spec_for(self, frame_list: list[np.ndarray]) -> InputSpec:
        spec = self.input_spec
        if spec.size is None and spec.letterbox:
            # feed frames at their own size, padded up to a multiple of size_multiple
            h, w = frame_list[0].shape[:2]
            s = max(self.config.size_multiple, self.config.stride)
            spec = replace(spec, size=(-(-h // s) * s, -(-w // s) * s))
        return spec

    def detect(self, frames: Any) -> list[DetectorOutput]:
        frame_list, _ = as_frame_list(frames)
        if self.recurrent_inputs:
            return [self._detect_recurrent(f) for f in frame_list]
        batch, lbs = preprocess(frame_list, self._spec_for(frame_list))
        return self._outputs(self.run(batch), lbs)

    def recurrent_feed(self, batch: np.ndarray, lb: Letterbox) -> dict[str, np.ndarray]:
        """The ``prev_image`` / ``prev_hm`` arrays the next run gets for preprocessed ``batch``."""
        cfg, feed = self.config, {}
        if cfg.prev_image in self.recurrent_inputs:
            prev = self._prev_batch
            feed[cfg.prev_image] = batch if prev is None or prev.shape != batch.shape else prev
        if cfg.prev_hm in self.recurrent_inputs:
            H, W = batch.shape[2:]
            declared = _input_shape(self.runtime, cfg.prev_hm)
            channels = 1
            if declared is not None and len(declared) == 4 and isinstance(declared[1], int) and declared[1] > 0:
                channels = int(declared[1])
            if (declared is not None and len(declared) == 4
                    and all(isinstance(d, int) and d > 0 for d in declared[2:])):
                hh, ww = int(declared[2]), int(declared[3])
            else:
                st = cfg.prev_hm_stride or cfg.stride
                hh, ww = H // st, W // st
            boxes = lb.apply_boxes(self._prev_boxes) if len(self._prev_boxes) else np.zeros((0, 4))
            boxes = boxes * np.array([ww / W, hh / H, ww / W, hh / H])  # input pixels -> cells
            hm = render_prev_heatmap(boxes, (hh, ww), self._prev_classes, channels, cfg.prev_hm_min_overlap)
            feed[cfg.prev_hm] = hm[None].astype(batch.dtype, copy=False)
        return feed

    def _detect_recurrent(self, frame: np.ndarray) -> DetectorOutput:
        batch, lbs = preprocess([frame], self._spec_for([frame]))
        out = self._outputs(self.run(batch, self.recurrent_feed(batch, lbs[0])), lbs)[0]
        self._prev_batch = batch
        keep = out.detections.scores >= self.config.prev_hm_threshold
        self.set_previous(out.detections.boxes[keep], out.detections.classes[keep])
        return out

    def _outputs(self, outs: dict[str, np.ndarray], lbs: list[Letterbox]) -> list[DetectorOutput]:
        cfg = self.config
        if cfg.hm not in outs or cfg.wh not in outs:
            raise InputError(f"model outputs {sorted(outs)} lack {cfg.hm!r}/{cfg.wh!r}", field="model")
        decoded = decode_centernet(outs[cfg.hm], outs[cfg.wh], outs.get(cfg.reg), outs.get(cfg.tracking),
                                   outs.get(cfg.id), cfg)
        results = []
        for dec, lb in zip(decoded, lbs):
            boxes = lb.invert_boxes(dec.boxes)
            centers = lb.invert_boxes(np.hstack([dec.centers, dec.centers]))[:, :2]
            extras: dict[str, Any] = {"centers": centers}
            previous_boxes = None
            if dec.displacement is not None:
                disp = lb.invert_vectors(dec.displacement)
                extras["displacement"] = disp
                sign = -1.0 if cfg.displacement == "current_minus_previous" else 1.0
                back = sign * disp  # current centre -> previous centre
                extras["previous_centers"] = centers + back
                previous_boxes = extras["previous_boxes"] = boxes + np.hstack([back, back])
            dets = Detections(boxes, dec.scores, dec.classes, embeddings=dec.embeddings,
                              previous_boxes=previous_boxes)
            results.append(DetectorOutput(dets, extras))
        return results


def _static_hw(runtime: Any) -> tuple[int, int] | None:
    shape = _input_shape(runtime, "image")
    if shape is not None and len(shape) == 4 and all(isinstance(d, int) and d > 0 for d in shape[2:]):
        return int(shape[2]), int(shape[3])
    return None


def _static_batch(runtime: Any) -> int | None:
    shape = _input_shape(runtime, "image")
    if shape is not None and shape and isinstance(shape[0], int) and shape[0] > 0:
        return int(shape[0])
    return None


def _input_shape(runtime: Any, name: str | None = None):
    """Declared shape of input ``name`` (default the first) of an ONNX session, else None."""
    sess = getattr(runtime, "session", None)
    if sess is None:
        return None
    inputs = sess.get_inputs()
    named = [i for i in inputs if i.name == name]
    if name is not None and not named and name != "image":
        return None
    return list((named or inputs)[0].shape)
