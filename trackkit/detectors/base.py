"""The detector contract: a :class:`Detector` turns a frame (or a batch) into :class:`Detections`.

A detector declares its network input (:class:`InputSpec`: size, letterbox, channel order, scale,
mean/std); :func:`preprocess` builds the ``(B, 3, H, W)`` float32 tensor from BGR ``uint8`` frames
(OpenCV's order) and remembers, per frame, the :class:`Letterbox` transform so decoders can map
boxes back to frame pixels with :meth:`Letterbox.invert_boxes`.

Letterbox follows the CenterNet/FairMOT/YOLO convention: scale by ``min(H/h, W/w)`` keeping the
aspect ratio, centre the image and pad the rest with a constant colour.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import cv2
import numpy as np

from ..core import Detections
from ..errors import InputError, check_range

__all__ = ["Detector", "DetectorOutput", "InputSpec", "Letterbox", "as_frame_list", "check_config", "preprocess"]


@dataclass(frozen=True)
class Letterbox:
    """Frame -> network-input transform: ``x_in = x_frame * scale + pad_x`` (same for y).

    ``frame_shape`` is the original ``(height, width)``; boxes mapped back are clipped to it.
    """

    scale_x: float
    scale_y: float
    pad_x: float
    pad_y: float
    frame_shape: tuple[int, int]

    def invert_boxes(self, boxes: np.ndarray, clip: bool = True) -> np.ndarray:
        """``(N, 4)`` xyxy in network-input pixels -> frame pixels (a new array)."""
        out = np.empty_like(boxes, dtype=np.float64)
        out[:, 0::2] = (boxes[:, 0::2] - self.pad_x) / self.scale_x
        out[:, 1::2] = (boxes[:, 1::2] - self.pad_y) / self.scale_y
        if clip:
            h, w = self.frame_shape
            np.clip(out[:, 0::2], 0.0, float(w), out=out[:, 0::2])
            np.clip(out[:, 1::2], 0.0, float(h), out=out[:, 1::2])
        return out

    def invert_vectors(self, vec: np.ndarray) -> np.ndarray:
        """``(N, 2)`` displacements in network-input pixels -> frame pixels (no offset)."""
        return vec / np.array([self.scale_x, self.scale_y])

    def apply_boxes(self, boxes: np.ndarray) -> np.ndarray:
        """``(N, 4)`` xyxy frame pixels -> network-input pixels (inverse of :meth:`invert_boxes`)."""
        out = np.empty_like(boxes, dtype=np.float64)
        out[:, 0::2] = boxes[:, 0::2] * self.scale_x + self.pad_x
        out[:, 1::2] = boxes[:, 1::2] * self.scale_y + self.pad_y
        return out


def check_config(config: Any, rules: dict[str, tuple]) -> None:
    """Range-check detector config fields (``--det-set KEY=VALUE`` lands here, issue 17 case 5).

    ``rules[name] = (lo, hi, integer)`` or ``(lo, hi, integer, lo_open)``; a ``None`` value passes
    when the field's default is ``None``-able (``Optional``). Each element of a tuple value is
    checked. Raises :class:`InputError` naming the field.
    """
    for name, rule in rules.items():
        lo, hi, integer = rule[:3]
        lo_open = rule[3] if len(rule) > 3 else False
        value = getattr(config, name)
        if value is None:
            continue
        for v in value if isinstance(value, (tuple, list)) else (value,):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise InputError(f"expected {'an integer' if integer else 'a number'}, got {v!r}", field=name)
            check_range(v, name, lo, hi, lo_open=lo_open)
            if integer and float(v) != int(v):
                raise InputError(f"expected an integer, got {v!r}", field=name)


@dataclass(frozen=True)
class InputSpec:
    """What the network expects.

    Attributes:
        size: ``(height, width)`` of the network input; ``None`` feeds frames at their own size
            (then all frames of a batch must share one size).
        letterbox: keep the aspect ratio and pad (True) or stretch to ``size`` (False).
        rgb: convert OpenCV's BGR to RGB (the CenterNet/FairMOT contract).
        scale: multiply pixel values by this (``1/255`` -> ``[0, 1]``).
        mean, std: per-channel normalisation after scaling (in the network's channel order).
        pad_value: letterbox padding colour (0-255, before scaling; FairMOT pads with 127.5).
        input_name: name of the image input of the model.
        dtype: input dtype.
    """

    size: tuple[int, int] | None = None
    letterbox: bool = True
    rgb: bool = True
    scale: float = 1.0 / 255.0
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    std: tuple[float, float, float] = (1.0, 1.0, 1.0)
    pad_value: float = 127.5
    input_name: str = "image"
    dtype: str = "float32"

    def __post_init__(self) -> None:
        check_config(self, {"size": (1, 16384, True), "scale": (-1e6, 1e6, False), "mean": (-1e6, 1e6, False),
                            "std": (0, 1e6, False, True), "pad_value": (0, 255, False)})

    def letterbox_for(self, frame_shape: tuple[int, int]) -> Letterbox:
        """The transform that maps a frame of ``(h, w)`` onto this input."""
        h, w = int(frame_shape[0]), int(frame_shape[1])
        if self.size is None:
            return Letterbox(1.0, 1.0, 0.0, 0.0, (h, w))
        H, W = self.size
        if not self.letterbox:
            return Letterbox(W / w, H / h, 0.0, 0.0, (h, w))
        s = min(H / h, W / w)
        nw, nh = max(1, round(w * s)), max(1, round(h * s))  # a sliver frame keeps one pixel
        return Letterbox(nw / w, nh / h, (W - nw) / 2.0, (H - nh) / 2.0, (h, w))


def as_frame_list(frames: np.ndarray | Sequence[np.ndarray]) -> tuple[list[np.ndarray], bool]:
    """Normalise one ``(H, W, 3)`` frame, a ``(B, H, W, 3)`` array or a list to a list of frames.

    Returns ``(frames, batched)``; ``batched`` is False for a single frame. Grey frames
    ``(H, W)`` are expanded to three channels.
    """
    if isinstance(frames, np.ndarray):
        if frames.ndim in (2, 3):
            seq, batched = [frames], False
        elif frames.ndim == 4:
            seq, batched = list(frames), True
        else:
            raise InputError(f"expected (H, W, 3), (B, H, W, 3) or a list of frames, got {frames.shape}",
                             field="frame")
    else:
        seq, batched = list(frames), True
    out = []
    for i, f in enumerate(seq):
        f = np.asarray(f)
        if f.ndim == 2:
            f = np.repeat(f[:, :, None], 3, axis=2)
        if f.ndim != 3 or f.shape[2] not in (3, 4) or f.shape[0] == 0 or f.shape[1] == 0:
            raise InputError(f"frame {i}: expected (H, W, 3), got {f.shape}", field="frame")
        out.append(f[:, :, :3])
    return out, batched


def preprocess(frames: Sequence[np.ndarray], spec: InputSpec) -> tuple[np.ndarray, list[Letterbox]]:
    """BGR frames -> ``(B, 3, H, W)`` network input and the per-frame :class:`Letterbox`."""
    boxes: list[Letterbox] = []
    planes = []
    for f in frames:
        lb = spec.letterbox_for(f.shape[:2])
        img = f
        if spec.size is not None:
            H, W = spec.size
            nw = round(f.shape[1] * lb.scale_x)
            nh = round(f.shape[0] * lb.scale_y)
            resized = img if (nw, nh) == (f.shape[1], f.shape[0]) else cv2.resize(
                img, (nw, nh), interpolation=cv2.INTER_AREA if nw < f.shape[1] else cv2.INTER_LINEAR)
            if (nh, nw) != (H, W):
                top, left = (H - nh) // 2, (W - nw) // 2
                canvas = np.full((H, W, 3), spec.pad_value, dtype=np.float32)
                canvas[top:top + nh, left:left + nw] = resized
                # keep the transform consistent with the integer placement actually used
                lb = Letterbox(lb.scale_x, lb.scale_y, float(left), float(top), lb.frame_shape)
                img = canvas
            else:
                img = resized
        arr = np.asarray(img, dtype=np.float32)
        if spec.rgb:
            arr = arr[:, :, ::-1]
        planes.append(arr)
        boxes.append(lb)
    shapes = {p.shape for p in planes}
    if len(shapes) > 1:
        raise InputError(f"frames of different sizes {sorted(shapes)} in one batch; declare InputSpec.size",
                         field="frame")
    batch = np.stack(planes).transpose(0, 3, 1, 2)
    batch = batch * np.float32(spec.scale)
    mean = np.asarray(spec.mean, dtype=np.float32).reshape(1, 3, 1, 1)
    std = np.asarray(spec.std, dtype=np.float32).reshape(1, 3, 1, 1)
    if mean.any() or (std != 1).any():
        batch = (batch - mean) / std
    return np.ascontiguousarray(batch, dtype=spec.dtype), boxes


@dataclass
class DetectorOutput:
    """Detections of one frame plus head outputs that have no column in :class:`Detections`.

    ``extras`` holds per-row arrays aligned with ``detections`` (e.g. ``"displacement"``
    ``(N, 2)`` from LMOT's tracking branch, ``"velocity"`` ``(N, 2)`` from a PETR head) and
    per-frame values (e.g. MATNet's ``"max_response"``).
    """

    detections: Detections
    extras: dict[str, Any] = field(default_factory=dict)


@runtime_checkable
class Detector(Protocol):
    """Anything that maps frames to detections.

    ``__call__(frame)`` with one ``(H, W, 3)`` BGR uint8 frame returns :class:`Detections`;
    with a batch (``(B, H, W, 3)`` or a list) it returns a list of them. ``input_spec`` declares
    the network input and preprocessing. ``detect`` returns :class:`DetectorOutput` (detections
    plus head extras) per frame.
    """

    input_spec: InputSpec

    def __call__(self, frames: Any) -> Detections | list[Detections]: ...

    def detect(self, frames: Any) -> list[DetectorOutput]: ...


class BaseDetector:
    """Shared ``__call__``: preprocess, run, decode; subclasses implement :meth:`detect`."""

    input_spec: InputSpec = InputSpec()

    def detect(self, frames: Any) -> list[DetectorOutput]:  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, frames: Any) -> Detections | list[Detections]:
        if isinstance(frames, Mapping):
            return self.detect(frames)[0].detections
        _, batched = as_frame_list(frames)
        outs = [o.detections for o in self.detect(frames)]
        return outs if batched else outs[0]
