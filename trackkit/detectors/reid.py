"""Re-identification embeddings for detections: a ReID model run on detection crops.

:class:`ReIDModel` runs any ONNX / torch embedding network (through :func:`~.runtime.load_runtime`,
the detectors' runtimes: suffix picks onnxruntime or torch) on the boxes of a frame:

* all crops of a frame are cut and resized by **one** ``cv2.remap`` call (bilinear, zero outside
  the frame), no Python loop over boxes, then normalised as the network expects
  (:class:`ReIDConfig`: input size, RGB/BGR, scale, mean/std; ImageNet statistics and the usual
  256 x 128 person crop by default; an ONNX model's static input size wins);
* the network runs on batches of ``batch_size`` crops ``(B, 3, h, w)`` float32 and returns
  ``(B, D)`` (any extra dimensions are flattened); embeddings are L2-normalised.

:class:`HistogramReID` is the same interface without a network (colour histograms of the boxes,
:func:`trackkit.association.appearance.color_histogram_embeddings`).

``reid(frame, boxes) -> (N, D)``; :func:`with_reid` wraps a detector so its detections carry the
embeddings, which the 2D trackers use with ``appearance_fusion="min"`` / ``"weighted"``
(``make_tracker("lmot", appearance_fusion="min")``, the ``botsort`` preset).
:func:`~.pipeline.track_video` takes ``reid=`` and the CLI ``--reid MODEL|histogram``.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from ..core import Detections
from ..errors import InputError

__all__ = ["HistogramReID", "ReIDConfig", "ReIDModel", "attach_embeddings", "crop_batch", "load_reid",
           "with_reid"]


@dataclass(frozen=True)
class ReIDConfig:
    """How crops are fed to the embedding network.

    Attributes:
        input_size: ``(height, width)`` of a crop (None: the ONNX model's static size, else
            256 x 128, the common person-ReID input).
        rgb: feed RGB (True, torchvision-trained models) or BGR.
        scale: multiply pixel values by this first (1/255: to ``[0, 1]``).
        mean / std: per-channel normalisation after ``scale`` (ImageNet's by default).
        batch_size: crops per network call (0: all of a frame's crops at once).
        output: name of the embedding output (None: the first).
    """

    input_size: tuple[int, int] | None = None
    rgb: bool = True
    scale: float = 1.0 / 255.0
    mean: tuple[float, float, float] = (0.485, 0.456, 0.406)
    std: tuple[float, float, float] = (0.229, 0.224, 0.225)
    batch_size: int = 32
    output: str | None = None


def crop_batch(frame: np.ndarray, boxes: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``(N, h, w, C)`` crops of ``boxes`` (xyxy px) resized to ``size = (h, w)``, by one remap.

    Pixel centres are sampled bilinearly; parts of a box outside the frame read 0.
    """
    frame = np.asarray(frame)
    if frame.ndim == 2:
        frame = frame[..., None]
    if frame.ndim != 3 or frame.size == 0:
        raise InputError(f"expected an (H, W, 3) or (H, W) image, got shape {frame.shape}", field="frame")
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    n, (h, w) = boxes.shape[0], size
    if n == 0:
        return np.zeros((0, h, w, frame.shape[2]), dtype=frame.dtype)
    u = (np.arange(w) + 0.5) / w  # sample positions in [0, 1] along each box side
    v = (np.arange(h) + 0.5) / h
    bw, bh = boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]
    map_x = (boxes[:, 0, None, None] + bw[:, None, None] * u[None, None, :] - 0.5)
    map_y = (boxes[:, 1, None, None] + bh[:, None, None] * v[None, :, None] - 0.5)
    map_x = np.broadcast_to(map_x, (n, h, w)).reshape(n * h, w).astype(np.float32)
    map_y = np.broadcast_to(map_y, (n, h, w)).reshape(n * h, w).astype(np.float32)
    # cv2.remap handles at most 32767 rows per call: split very large batches
    rows_per_call = max(h, (32767 // h) * h)
    parts = [cv2.remap(frame, map_x[a:a + rows_per_call], map_y[a:a + rows_per_call], cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_CONSTANT, borderValue=0)
             for a in range(0, n * h, rows_per_call)]
    out = np.concatenate(parts) if len(parts) > 1 else parts[0]
    return out.reshape(n, h, w, -1)


def _unit_rows(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    return np.divide(v, norm, out=np.zeros_like(v), where=norm > 0)


class ReIDModel:
    """An embedding network on detection crops: ``model(frame, boxes) -> (N, D)`` unit rows.

    Args:
        model: ``.onnx`` / ``.pt`` / ``.ts`` / ``.pt2`` path, a torch module or a loaded runtime
            (anything :func:`~.runtime.load_runtime` opens).
        config: :class:`ReIDConfig`.
        device: ``"auto"``, ``"cpu"`` or ``"gpu"``.
    """

    def __init__(self, model: Any, config: ReIDConfig | None = None, device: str = "auto") -> None:
        from .runtime import load_runtime

        self.config = config or ReIDConfig()
        self.runtime = load_runtime(model, device=device, output_names=(self.config.output or "embedding",),
                                    input_names=("image",))
        self.input_name = self.runtime.input_names[0]
        size = self.config.input_size or self._static_size() or (256, 128)
        self.input_size = (int(size[0]), int(size[1]))
        self._mean = np.asarray(self.config.mean, np.float32).reshape(1, 3, 1, 1)
        self._std = np.asarray(self.config.std, np.float32).reshape(1, 3, 1, 1)
        self.dim: int | None = None

    def _static_size(self) -> tuple[int, int] | None:
        session = getattr(self.runtime, "session", None)
        if session is None:
            return None
        shape = session.get_inputs()[0].shape
        if len(shape) == 4 and all(isinstance(s, int) and s > 0 for s in shape[2:]):
            return int(shape[2]), int(shape[3])
        return None

    def preprocess(self, crops: np.ndarray) -> np.ndarray:
        """``(N, h, w, 3)`` BGR uint8 crops -> ``(N, 3, h, w)`` float32 network input."""
        if crops.shape[-1] == 1:
            crops = np.repeat(crops, 3, axis=-1)
        x = crops[..., ::-1] if self.config.rgb else crops
        x = x.transpose(0, 3, 1, 2).astype(np.float32) * np.float32(self.config.scale)
        return np.ascontiguousarray((x - self._mean) / self._std)

    def __call__(self, frame: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        n = boxes.shape[0]
        if n == 0:
            return np.zeros((0, self.dim or 0))
        x = self.preprocess(crop_batch(frame, boxes, self.input_size))
        step = self.config.batch_size or n
        outs = []
        for a in range(0, n, step):
            res = self.runtime.run({self.input_name: x[a:a + step]})
            key = self.config.output or next(iter(res))
            if key not in res:
                raise InputError(f"model has no output {key!r} (has {sorted(res)})", field="output")
            outs.append(np.asarray(res[key], dtype=np.float64).reshape(min(step, n - a), -1))
        emb = np.concatenate(outs) if len(outs) > 1 else outs[0]
        self.dim = emb.shape[1]
        emb = _unit_rows(emb)
        # boxes with no pixel inside the frame have no look: the zero row ("unknown")
        h, w = np.asarray(frame).shape[:2]
        outside = (boxes[:, 2] <= 0) | (boxes[:, 3] <= 0) | (boxes[:, 0] >= w) | (boxes[:, 1] >= h)
        emb[outside] = 0.0
        return emb


class HistogramReID:
    """Colour-histogram "ReID" (no network): the interface of :class:`ReIDModel`."""

    def __init__(self, config: Any = None) -> None:
        from ..association.appearance import HistogramConfig

        self.config = config or HistogramConfig()
        self.dim = self.config.dim

    def __call__(self, frame: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        from ..association.appearance import color_histogram_embeddings

        return color_histogram_embeddings(frame, boxes, self.config)


def load_reid(spec: Any, device: str = "auto", config: ReIDConfig | None = None):
    """``"histogram"`` -> :class:`HistogramReID`; a model path / module / runtime -> :class:`ReIDModel`;
    a callable ``(frame, boxes) -> (N, D)`` is returned as is; None -> None."""
    if spec is None:
        return None
    if isinstance(spec, str) and spec.lower() in ("histogram", "hist", "color", "colour"):
        return HistogramReID()
    if isinstance(spec, (ReIDModel, HistogramReID)):
        return spec
    if callable(spec) and not hasattr(spec, "forward") and not hasattr(spec, "run"):
        return spec
    return ReIDModel(spec, config=config, device=device)


def attach_embeddings(dets: Detections, embeddings: np.ndarray | None) -> Detections:
    """``dets`` with ``embeddings`` (``(N, D)``; replaces any it had)."""
    return Detections(dets.boxes, dets.scores, dets.classes, embeddings, dets.boxes3d, dets.index,
                      has_2d=dets.has_2d, validate=False, previous_boxes=dets.previous_boxes)


class with_reid:
    """A detector whose detections carry ``reid(frame, boxes)`` embeddings (batched calls too)."""

    def __init__(self, detector: Any, reid: Any) -> None:
        self.detector = detector
        self.reid = load_reid(reid)

    def reset(self) -> None:
        if hasattr(self.detector, "reset"):
            self.detector.reset()

    def _one(self, frame: np.ndarray, dets: Detections) -> Detections:
        return attach_embeddings(dets, self.reid(frame, dets.boxes) if len(dets) else None)

    def __call__(self, frames: np.ndarray | Sequence[np.ndarray]):
        out = self.detector(frames)
        if isinstance(frames, (list, tuple)):
            return [self._one(f, d) for f, d in zip(frames, out)]
        return self._one(frames, out)

    def __getattr__(self, name: str) -> Any:
        if name == "detector":
            raise AttributeError(name)
        return getattr(self.detector, name)
