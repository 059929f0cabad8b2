"""Draw tracks on frames: boxes and ids in a colour stable per id, with fading trails of past centres.

:func:`draw_tracks` draws one frame; :class:`TrailHistory` keeps the recent centres of every id;
:func:`render_tracks` walks a frame source and a MOT result table and yields annotated frames.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator

import cv2
import numpy as np

from .colors import id_colors

__all__ = ["TrailHistory", "draw_tracks", "render_tracks"]


class TrailHistory:
    """The last ``length`` box-bottom centres of each id (ids unseen for ``length`` frames are dropped)."""

    def __init__(self, length: int = 30) -> None:
        self.length = int(length)
        self._points: dict[int, deque] = {}
        self._last: dict[int, int] = {}
        self._t = 0

    def update(self, ids: np.ndarray, boxes: np.ndarray) -> None:
        self._t += 1
        if self.length <= 0:
            return
        foot = np.column_stack([(boxes[:, 0] + boxes[:, 2]) / 2, boxes[:, 3]]) if len(ids) else np.zeros((0, 2))
        for i, pt in zip(np.asarray(ids).tolist(), foot):
            dq = self._points.setdefault(i, deque(maxlen=self.length))
            dq.append((float(pt[0]), float(pt[1])))
            self._last[i] = self._t
        for i in [k for k, t in self._last.items() if self._t - t >= self.length]:
            del self._points[i], self._last[i]

    def trails(self) -> dict[int, np.ndarray]:
        return {i: np.asarray(dq) for i, dq in self._points.items() if len(dq) > 1}


def draw_tracks(image: np.ndarray, boxes: np.ndarray, ids: np.ndarray, labels: Iterable[str] | None = None,
                trails: dict[int, np.ndarray] | None = None, thickness: int = 2, font_scale: float = 0.5,
                copy: bool = True) -> np.ndarray:
    """Draw ``(N, 4)`` xyxy ``boxes`` with their ``ids`` (and optional text ``labels``) on a BGR image."""
    out = image.copy() if copy else image
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    cols = id_colors(ids)
    if trails:
        for tid, pts in trails.items():
            c = tuple(int(v) for v in id_colors([tid])[0])
            p = np.round(pts).astype(np.int32)
            n = len(p)
            for k in range(1, n):  # older segments thinner
                w = max(1, round(thickness * k / n))
                cv2.line(out, tuple(p[k - 1]), tuple(p[k]), c, w, cv2.LINE_AA)
    labels = list(labels) if labels is not None else [str(i) for i in ids]
    for b, c, text in zip(np.round(boxes).astype(np.int64), cols, labels):
        color = tuple(int(v) for v in c)
        cv2.rectangle(out, (int(b[0]), int(b[1])), (int(b[2]), int(b[3])), color, thickness)
        (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, font_scale, 1)
        y0 = int(b[1]) - th - base - 2 if b[1] - th - base - 2 >= 0 else int(b[1])
        cv2.rectangle(out, (int(b[0]), y0), (int(b[0]) + tw + 4, y0 + th + base + 2), color, -1)
        cv2.putText(out, text, (int(b[0]) + 2, y0 + th + 1), cv2.FONT_HERSHEY_SIMPLEX, font_scale,
                    (0, 0, 0), 1, cv2.LINE_AA)
    return out


def render_tracks(frames: Iterable[tuple[int, np.ndarray]], table, trail: int = 30, thickness: int = 2,
                  show_score: bool = False) -> Iterator[tuple[int, np.ndarray]]:
    """Annotate each ``(frame, image)`` with the rows of a MOT result ``table`` for that frame.

    ``table`` has ``frames``, ``ids`` and ``boxes`` (xyxy) arrays (``trackkit.io.mot.MotTable``).
    """
    frames_col = np.asarray(table.frames)
    order = np.argsort(frames_col, kind="stable")
    sorted_frames = frames_col[order]
    history = TrailHistory(trail)
    for num, img in frames:
        lo, hi = np.searchsorted(sorted_frames, [num, num + 1])
        rows = order[lo:hi]
        ids = np.asarray(table.ids)[rows]
        boxes = np.asarray(table.boxes)[rows]
        history.update(ids, boxes)
        labels = None
        if show_score:
            labels = [f"{i} {s:.2f}" for i, s in zip(ids, np.asarray(table.scores)[rows])]
        yield num, draw_tracks(img, boxes, ids, labels, history.trails(), thickness)
