"""Greedy placement of text labels next to boxes: no two labels overlap, every label inside the image.

:func:`place_labels` is used by the frame overlay (:func:`trackkit.viz.overlay.draw_tracks`) and
the bird's-eye view (:func:`trackkit.viz.bev.draw_bev`). Labels are placed one after the other
(in the order given); each takes the cheapest free candidate among

1. the positions touching its box (above-left, as before, then above-right, below, beside,
   inside the top corners), shifted to lie inside the image; a candidate is "free" when it
   overlaps no label placed before; among free ones, the first covering the least area of
   *other* boxes wins;
2. when all of those are taken: positions on rings further out around the box, drawn with a
   thin leader line from the label to the box (``Label.leader``);
3. when nothing is free, the label is skipped (``Label.rect is None``) rather than drawn over
   another one (as are labels of boxes entirely outside the image).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Label", "place_labels", "rects_overlap"]


@dataclass(frozen=True)
class Label:
    """Where one label goes: ``rect`` ``(x1, y1, x2, y2)`` in pixels (exclusive end) or ``None`` when
    skipped; ``leader`` ``(x_from, y_from, x_to, y_to)`` when it sits away from its box."""

    rect: tuple[int, int, int, int] | None
    leader: tuple[int, int, int, int] | None = None


def rects_overlap(a, b) -> bool:
    """Do two ``(x1, y1, x2, y2)`` rectangles (exclusive ends) share a pixel?"""
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _clamp(x: float, y: float, w: int, h: int, W: int, H: int) -> tuple[int, int]:
    return round(float(min(max(x, 0), W - w))), round(float(min(max(y, 0), H - h)))


def _near_candidates(b, w, h):
    x1, y1, x2, y2 = b
    return [(x1, y1 - h), (x2 - w, y1 - h), (x1, y2), (x2 - w, y2), (x1 - w, y1), (x2, y1),
            (x1 - w, y2 - h), (x2, y2 - h), (x1, y1), (x2 - w, y1)]


def _far_candidates(b, w, h, rings: int):
    x1, y1, x2, y2 = b
    cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
    hw, hh = (x2 - x1) / 2, (y2 - y1) / 2
    out = []
    for r in range(1, rings + 1):
        gap = r * (h + 2)
        for ang in np.deg2rad(np.arange(0, 360, 22.5)):
            # a point at distance `gap` outside the box along the direction, label centred on it
            dx, dy = np.cos(ang), -np.sin(ang)
            px = cx + dx * (hw + gap + w / 2 * abs(dx))
            py = cy + dy * (hh + gap + h / 2 * abs(dy))
            out.append((px - w / 2, py - h / 2, r))
    return out


def _leader(rect, b):
    """Segment from the label rectangle's point nearest the box to the box's point nearest it."""
    lx = min(max((b[0] + b[2]) / 2, rect[0]), rect[2] - 1)
    ly = min(max((b[1] + b[3]) / 2, rect[1]), rect[3] - 1)
    bx = min(max(lx, b[0]), b[2])
    by = min(max(ly, b[1]), b[3])
    return round(float(lx)), round(float(ly)), round(float(bx)), round(float(by))


def _cover(others: np.ndarray, r) -> float:
    """Area of rectangle ``r`` covered by the ``others`` boxes (summed)."""
    if not len(others):
        return 0.0
    ix = np.clip(np.minimum(others[:, 2], r[2]) - np.maximum(others[:, 0], r[0]), 0, None)
    iy = np.clip(np.minimum(others[:, 3], r[3]) - np.maximum(others[:, 1], r[1]), 0, None)
    return float((ix * iy).sum())


def _free(r, t: np.ndarray) -> bool:
    """Does rectangle ``r`` overlap none of the ``(M, 4)`` rectangles ``t``?"""
    return not np.any((t[:, 0] < r[2]) & (r[0] < t[:, 2]) & (t[:, 1] < r[3]) & (r[1] < t[:, 3]))


def place_labels(boxes: np.ndarray, sizes, image_shape, rings: int = 3,
                 avoid: np.ndarray | None = None) -> list[Label]:
    """Label rectangles for ``(N, 4)`` xyxy ``boxes`` given label ``sizes`` ``[(w, h)]`` (pixels).

    ``image_shape`` is ``(H, W, ...)``; ``avoid`` optional extra ``(M, 4)`` rectangles no label may
    cover (e.g. a legend). Returns one :class:`Label` per box, in order.
    """
    H, W = int(image_shape[0]), int(image_shape[1])
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    fixed = np.asarray(avoid, dtype=np.float64).reshape(-1, 4) if avoid is not None else np.zeros((0, 4))
    taken = np.zeros((len(fixed) + len(boxes), 4))
    taken[:len(fixed)] = fixed
    n_taken = len(fixed)
    out: list[Label] = []
    for k, b in enumerate(boxes):
        w, h = (int(v) for v in sizes[k])
        if w > W or h > H or b[2] < 0 or b[3] < 0 or b[0] > W - 1 or b[1] > H - 1:  # no room / box not in view
            out.append(Label(None))
            continue
        others = np.delete(boxes, k, axis=0)
        best, best_cost = None, np.inf
        for order, (x, y) in enumerate(_near_candidates(b, w, h)):
            cx, cy = _clamp(x, y, w, h, W, H)
            r = (cx, cy, cx + w, cy + h)
            if not _free(r, taken[:n_taken]):
                continue
            cost = _cover(others, r) / (w * h) + 0.01 * order
            if cost < best_cost:
                best, best_cost = r, cost
        leader = None
        if best is None:
            for x, y, ring in _far_candidates(b, w, h, rings):
                cx, cy = _clamp(x, y, w, h, W, H)
                r = (cx, cy, cx + w, cy + h)
                if not _free(r, taken[:n_taken]):
                    continue
                cost = _cover(others, r) / (w * h) + ring
                if cost < best_cost:
                    best, best_cost = r, cost
            if best is not None:
                leader = _leader(best, np.clip(b, 0, [W - 1, H - 1, W - 1, H - 1]))
        if best is not None:
            taken[n_taken] = best
            n_taken += 1
        out.append(Label(best, leader))
    return out
