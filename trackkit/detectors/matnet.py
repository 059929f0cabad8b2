"""MATNet-style matching head for single-object tracking (``001_f8dfbac51ce42990.txt`` §III-C/D).

MATNet's human-ware correlation head outputs M candidate boxes of the target with response scores
``r``; the highest-scoring one is the prediction, and when the best response falls below the
threshold ``Omega`` the target is taken as lost and the anti-shake refinement searches an
enlarged region (§III-D). This adapter decodes such a head; the search logic belongs to the SOT
tracker.

Model contract (names configurable): ``boxes`` ``(B, M, 7)`` 3D candidates ``x, y, z, l, w, h, yaw``
(metres) or ``(B, M, 4)`` 2D candidates ``x1, y1, x2, y2`` in network-input pixels; ``scores``
``(B, M)`` response logits (``scores_are_logits``) or probabilities.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core import Detections
from ..errors import InputError
from .base import BaseDetector, DetectorOutput, InputSpec, as_frame_list, check_config, preprocess
from .runtime import load_runtime

__all__ = ["MatnetConfig", "MatnetDecoded", "MatnetDetector", "decode_matnet"]


@dataclass(frozen=True)
class MatnetConfig:
    """Attributes:
        response_threshold: ``Omega``; below it the frame is flagged ``lost`` (the paper leaves the
            value open; 0.5 on a probability scale).
        top_k: candidates kept, best first (MATNet's M proposals).
        min_score: drop candidates below this response (0: keep all M, never drop silently
            beyond ``top_k``).
        scores_are_logits: apply a sigmoid to ``scores``.
        boxes, scores: output names.
    """

    response_threshold: float = 0.5
    top_k: int = 16
    min_score: float = 0.0
    scores_are_logits: bool = True
    boxes: str = "boxes"
    scores: str = "scores"

    def __post_init__(self) -> None:
        check_config(self, {"response_threshold": (0, 1, False), "top_k": (1, 100_000, True),
                            "min_score": (0, 1, False)})


@dataclass
class MatnetDecoded:
    """Candidates of one frame, best first; ``lost`` when the best response < ``Omega``."""

    boxes: np.ndarray          # (K, 4) or (K, 7)
    scores: np.ndarray         # (K,)
    candidate_index: np.ndarray
    max_response: float
    lost: bool


def decode_matnet(boxes: np.ndarray, scores: np.ndarray, config: MatnetConfig = MatnetConfig()) -> list[MatnetDecoded]:
    """Sort candidates by response, keep ``top_k``, flag frames whose best response is below Omega."""
    boxes = np.asarray(boxes, dtype=np.float64)
    scores = np.asarray(scores, dtype=np.float64)
    if boxes.ndim == 2:
        boxes, scores = boxes[None], scores.reshape(1, -1)
    if scores.ndim == 3 and scores.shape[-1] == 1:
        scores = scores[..., 0]
    if boxes.ndim != 3 or boxes.shape[2] not in (4, 7) or scores.shape != boxes.shape[:2]:
        raise InputError(f"candidates must be (B, M, 4|7) with scores (B, M); got {boxes.shape}, {scores.shape}",
                         field=config.boxes)
    resp = 1.0 / (1.0 + np.exp(-scores)) if config.scores_are_logits else scores
    order = np.argsort(-resp, axis=1, kind="stable")[:, :config.top_k]
    out = []
    for b in range(boxes.shape[0]):
        idx = order[b]
        r = resp[b, idx]
        keep = r >= config.min_score
        best = float(r[0]) if r.size else 0.0
        out.append(MatnetDecoded(boxes=boxes[b, idx[keep]], scores=r[keep], candidate_index=idx[keep],
                                 max_response=best, lost=best < config.response_threshold))
    return out


class MatnetDetector(BaseDetector):
    """Runs a MATNet-style model: named inputs (template + search region, points, ...) or frames.

    ``detect`` returns the candidates as :class:`Detections` (2D boxes, or ``boxes3d`` with
    ``has_2d=False``), best first, with ``extras["max_response"]`` and ``extras["lost"]``.
    """

    def __init__(self, model: Any, config: MatnetConfig = MatnetConfig(), input_spec: InputSpec | None = None,
                 device: str = "auto") -> None:
        self.config = config
        self.runtime = load_runtime(model, device=device, output_names=[config.boxes, config.scores])
        self.input_spec = input_spec or InputSpec()

    def detect(self, frames: Any) -> list[DetectorOutput]:
        lbs = None
        if isinstance(frames, Mapping):
            outs = self.runtime.run(frames)
        else:
            frame_list, _ = as_frame_list(frames)
            batch, lbs = preprocess(frame_list, self.input_spec)
            outs = self.runtime.run({self.input_spec.input_name: batch})
        cfg = self.config
        if cfg.boxes not in outs or cfg.scores not in outs:
            raise InputError(f"model outputs {sorted(outs)} lack {cfg.boxes!r}/{cfg.scores!r}", field="model")
        results = []
        for i, d in enumerate(decode_matnet(outs[cfg.boxes], outs[cfg.scores], cfg)):
            n = d.scores.shape[0]
            if d.boxes.shape[1] == 7:
                dets = Detections(np.zeros((n, 4)), d.scores, None, boxes3d=d.boxes, has_2d=False)
            else:
                b2 = d.boxes if lbs is None else lbs[i].invert_boxes(d.boxes)
                dets = Detections(b2, d.scores, None)
            results.append(DetectorOutput(dets, {"max_response": d.max_response, "lost": d.lost,
                                                 "candidate_index": d.candidate_index}))
        return results
