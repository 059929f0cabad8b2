"""PETRv2-style query decoders (PC-Track ``000_cfec5edbbe82154e.txt`` §III-A, PETRv2 decoder [18]).

Model contract (names configurable in :class:`PetrConfig`): outputs

* ``cls_logits`` ``(B, Q, C)`` (or ``(L, B, Q, C)`` per decoder layer; the last layer is used):
  per-query class logits, scored with a sigmoid (focal-loss classification as in PETR);
* ``bbox_preds`` ``(B, Q, 10)`` (or ``(L, B, Q, 10)``): the normalised box regression in the
  PETR/DETR3D layout ``cx, cy, w, l, cz, h, sin(yaw), cos(yaw), vx, vy``: centres in ``[0, 1]`` of
  the point-cloud range (``centers="normalized"``, the head's sigmoid output) or already in metres
  (``centers="metric"``), sizes as ``log`` (``sizes="log"``) or metres, velocity in m/s
  (8 columns when the model has no velocity);
* ``query_feats`` ``(B, Q, D)`` optional: the decoder's query features, kept as embeddings (the
  fusion-conditioned query embeddings of PC-Track §III-B used for association).

Decoding follows PETR's NMS-free coder: sigmoid scores, top-K over all (query, class) pairs
(``max_num``), denormalisation into the point-cloud range, optional score threshold and
post-centre-range filter. Output: 3D :class:`Detections` (``boxes3d`` ``x, y, z, l, w, h, yaw``,
``has_2d=False``) with velocities in ``extras["velocity"]``.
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

__all__ = ["PetrConfig", "PetrDecoded", "PetrDetector", "decode_petr", "encode_petr_boxes"]


@dataclass(frozen=True)
class PetrConfig:
    """How to read a PETR-style model's outputs (defaults: PETRv2 on nuScenes).

    Attributes:
        pc_range: ``x_min, y_min, z_min, x_max, y_max, z_max`` of the normalised centres (metres).
        post_center_range: drop boxes whose centre is outside this range (None: keep all).
        max_num: top-K over all query x class scores (PETR: 300).
        score_threshold: drop scores below this (None: keep the top-K).
        centers: ``"normalized"`` (``[0, 1]`` of ``pc_range``) or ``"metric"``.
        sizes: ``"log"`` (PETR regresses log sizes) or ``"metric"``.
        cls_logits, bbox_preds, query_feats: output names.
        normalize_embeddings: L2-normalise the query features.
    """

    pc_range: tuple[float, float, float, float, float, float] = (-51.2, -51.2, -5.0, 51.2, 51.2, 3.0)
    post_center_range: tuple[float, float, float, float, float, float] | None = (
        -61.2, -61.2, -10.0, 61.2, 61.2, 10.0)
    max_num: int = 300
    score_threshold: float | None = None
    centers: str = "normalized"
    sizes: str = "log"
    cls_logits: str = "cls_logits"
    bbox_preds: str = "bbox_preds"
    query_feats: str = "query_feats"
    normalize_embeddings: bool = True

    def __post_init__(self) -> None:
        check_config(self, {"pc_range": (-1e4, 1e4, False), "post_center_range": (-1e4, 1e4, False),
                            "max_num": (1, 100_000, True), "score_threshold": (0, 1, False)})
        for name in ("pc_range", "post_center_range"):
            r = getattr(self, name)
            if r is not None and (len(r) != 6 or not all(r[k] < r[k + 3] for k in range(3))):
                raise InputError(f"expected (x_min, y_min, z_min, x_max, y_max, z_max) with min < max, got {r}",
                                 field=name)


@dataclass
class PetrDecoded:
    """One frame of decoded queries, sorted by descending score."""

    boxes3d: np.ndarray        # (K, 7) x, y, z, l, w, h, yaw
    scores: np.ndarray         # (K,)
    classes: np.ndarray        # (K,)
    velocity: np.ndarray       # (K, 2) vx, vy (zeros when the model has none)
    query_index: np.ndarray    # (K,) query each detection came from
    embeddings: np.ndarray | None = None


def _last_layer(arr: np.ndarray, ndim: int) -> np.ndarray:
    arr = np.asarray(arr)
    if arr.ndim == ndim + 1:
        return arr[-1]
    if arr.ndim == ndim - 1:
        return arr[None]
    return arr


def decode_petr(cls_logits: np.ndarray, bbox_preds: np.ndarray, query_feats: np.ndarray | None = None,
                config: PetrConfig = PetrConfig()) -> list[PetrDecoded]:
    """Decode PETR head outputs ``(B, Q, C)`` / ``(B, Q, 10)`` (or with a leading layer axis)."""
    logits = _last_layer(cls_logits, 3).astype(np.float64, copy=False)
    preds = _last_layer(bbox_preds, 3).astype(np.float64, copy=False)
    feats = None if query_feats is None else _last_layer(query_feats, 3)
    if logits.ndim != 3 or preds.ndim != 3 or logits.shape[:2] != preds.shape[:2]:
        raise InputError(f"class logits {logits.shape} and box regression {preds.shape} must be (B, Q, .)",
                         field=config.bbox_preds)
    if preds.shape[2] not in (8, 10):
        raise InputError(f"box regression must have 8 or 10 columns, got {preds.shape[2]}",
                         field=config.bbox_preds)
    if config.centers not in ("normalized", "metric") or config.sizes not in ("log", "metric"):
        raise InputError(f"centers {config.centers!r} / sizes {config.sizes!r} not understood", field="config")
    B, Q, C = logits.shape
    k = min(config.max_num, Q * C)
    pr = np.asarray(config.pc_range, dtype=np.float64)
    out = []
    for b in range(B):
        flat = logits[b].reshape(-1)
        top = np.argpartition(-flat, k - 1)[:k] if k < flat.size else np.arange(flat.size)
        top = top[np.argsort(-flat[top], kind="stable")]
        scores = 1.0 / (1.0 + np.exp(-flat[top]))
        q, cls = top // C, top % C
        p = preds[b, q]
        ctr = p[:, [0, 1, 4]]
        if config.centers == "normalized":
            ctr = ctr * (pr[3:] - pr[:3]) + pr[:3]
        size = p[:, [3, 2, 5]]  # l, w, h from the (w, l, h) columns
        if config.sizes == "log":
            size = np.exp(size)
        yaw = np.arctan2(p[:, 6], p[:, 7])
        vel = p[:, 8:10] if p.shape[1] == 10 else np.zeros((p.shape[0], 2))
        keep = np.ones(k, dtype=bool)
        if config.score_threshold is not None:
            keep &= scores >= config.score_threshold
        if config.post_center_range is not None:
            r = np.asarray(config.post_center_range, dtype=np.float64)
            keep &= ((ctr >= r[:3]) & (ctr <= r[3:])).all(axis=1)
        boxes3d = np.column_stack([ctr, size, yaw])[keep]
        emb = None
        if feats is not None:
            emb = np.asarray(feats[b], dtype=np.float64)[q[keep]]
            if config.normalize_embeddings and emb.size:
                emb = emb / np.maximum(np.linalg.norm(emb, axis=1, keepdims=True), 1e-12)
        out.append(PetrDecoded(boxes3d=boxes3d, scores=scores[keep], classes=cls[keep].astype(np.int64),
                               velocity=vel[keep], query_index=q[keep].astype(np.int64), embeddings=emb))
    return out


def encode_petr_boxes(boxes3d: np.ndarray, velocity: np.ndarray | None = None,
                      config: PetrConfig = PetrConfig()) -> np.ndarray:
    """Inverse of the box part of :func:`decode_petr`: ``(N, 7)`` (+ ``(N, 2)`` velocity) -> ``(N, 10)``.

    Builds regression targets / synthetic model outputs in the PETR layout.
    """
    b = np.asarray(boxes3d, dtype=np.float64).reshape(-1, 7)
    pr = np.asarray(config.pc_range, dtype=np.float64)
    ctr = b[:, :3]
    if config.centers == "normalized":
        ctr = (ctr - pr[:3]) / (pr[3:] - pr[:3])
    l, w, h = b[:, 3], b[:, 4], b[:, 5]
    if config.sizes == "log":
        l, w, h = np.log(l), np.log(w), np.log(h)
    v = np.zeros((b.shape[0], 2)) if velocity is None else np.asarray(velocity, dtype=np.float64).reshape(-1, 2)
    return np.column_stack([ctr[:, 0], ctr[:, 1], w, l, ctr[:, 2], h, np.sin(b[:, 6]), np.cos(b[:, 6]), v])


class PetrDetector(BaseDetector):
    """A PETR-style 3D detector (ONNX or torch) -> 3D :class:`Detections` per frame.

    Called with a dict of named model inputs (multi-view images, camera parameters: whatever the
    exported model declares) it passes them through; called with BGR frames it preprocesses them
    per ``input_spec`` into the input ``input_spec.input_name``.
    """

    def __init__(self, model: Any, config: PetrConfig = PetrConfig(), input_spec: InputSpec | None = None,
                 device: str = "auto") -> None:
        self.config = config
        self.runtime = load_runtime(model, device=device,
                                    output_names=[config.cls_logits, config.bbox_preds, config.query_feats])
        self.input_spec = input_spec or InputSpec()

    def detect(self, frames: Any) -> list[DetectorOutput]:
        if isinstance(frames, Mapping):
            outs = self.runtime.run(frames)
        else:
            frame_list, _ = as_frame_list(frames)
            batch, _ = preprocess(frame_list, self.input_spec)
            outs = self.runtime.run({self.input_spec.input_name: batch})
        cfg = self.config
        if cfg.cls_logits not in outs or cfg.bbox_preds not in outs:
            raise InputError(f"model outputs {sorted(outs)} lack {cfg.cls_logits!r}/{cfg.bbox_preds!r}",
                             field="model")
        decoded = decode_petr(outs[cfg.cls_logits], outs[cfg.bbox_preds], outs.get(cfg.query_feats), cfg)
        results = []
        for d in decoded:
            n = d.scores.shape[0]
            dets = Detections(np.zeros((n, 4)), d.scores, d.classes, embeddings=d.embeddings,
                              boxes3d=d.boxes3d, has_2d=False)
            results.append(DetectorOutput(dets, {"velocity": d.velocity, "query_index": d.query_index}))
        return results
