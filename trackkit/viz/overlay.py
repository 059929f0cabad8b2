"""Draw tracks on frames: boxes and ids in a colour stable per id, with fading trails of past centres.

:func:`draw_tracks` draws one frame; :class:`TrailHistory` keeps the recent centres of every id;
:func:`render_tracks` walks a frame source and a MOT result table and yields annotated frames.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator

import cv2
import numpy as np

from ..errors import check_range
from .colors import id_colors
from .labels import Label, place_labels

__all__ = ["MAX_THICKNESS", "TrailHistory", "draw_tracks", "label_layout", "render_tracks"]

#: largest line thickness drawn (OpenCV refuses > 32767; 100 px already hides the image)
MAX_THICKNESS = 100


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
                copy: bool = True, layout: bool = True) -> np.ndarray:
    """Draw ``(N, 4)`` xyxy ``boxes`` with their ``ids`` (and optional text ``labels``) on a BGR image.

    Labels sit just above their box when there is room; with ``layout`` (default) they are placed by
    :func:`trackkit.viz.labels.place_labels`: never over another label, always inside the image,
    moved around the box (with a leader line) or skipped in a crowd. ``layout=False`` puts every
    label above its box's top-left corner (inside when at the top edge), as older versions did.
    """
    check_range(thickness, "thickness", 1, MAX_THICKNESS)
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
    ib = np.round(boxes).astype(np.int64)
    for b, c in zip(ib, cols):
        cv2.rectangle(out, (int(b[0]), int(b[1])), (int(b[2]), int(b[3])), tuple(int(v) for v in c), thickness)
    metrics = [cv2.getTextSize(t, cv2.FONT_HERSHEY_SIMPLEX, font_scale, 1) for t in labels]
    sizes = [(tw + 4, th + base + 2) for (tw, th), base in metrics]
    if layout:
        placed = label_layout(boxes, labels, out.shape, font_scale)
    else:
        placed = []
        for b, (w, h) in zip(ib, sizes):
            y0 = int(b[1]) - h if b[1] - h >= 0 else int(b[1])
            placed.append(Label((int(b[0]), y0, int(b[0]) + w, y0 + h)))
    for lab, c, text, ((tw, th), base) in zip(placed, cols, labels, metrics):
        if lab.rect is None:
            continue
        color = tuple(int(v) for v in c)
        x0, y0, x1, y1 = lab.rect
        if lab.leader is not None:
            cv2.line(out, lab.leader[:2], lab.leader[2:], color, 1, cv2.LINE_AA)
        cv2.rectangle(out, (x0, y0), (x1 - 1, y1 - 1), color, -1)
        cv2.putText(out, text, (x0 + 2, y0 + th + 1), cv2.FONT_HERSHEY_SIMPLEX, font_scale,
                    (0, 0, 0), 1, cv2.LINE_AA)
    return out


def label_layout(boxes: np.ndarray, labels: list[str], image_shape, font_scale: float = 0.5) -> list[Label]:
    """Where :func:`draw_tracks` puts each label (filled rectangles ``[x1, x2) x [y1, y2)``, leaders)."""
    sizes = []
    for t in labels:
        (tw, th), base = cv2.getTextSize(t, cv2.FONT_HERSHEY_SIMPLEX, font_scale, 1)
        sizes.append((tw + 4, th + base + 2))
    return place_labels(np.round(np.asarray(boxes, dtype=np.float64).reshape(-1, 4)), sizes, image_shape)


def render_tracks(frames: Iterable[tuple[int, np.ndarray]], table, trail: int = 30, thickness: int = 2,
                  show_score: bool = False) -> Iterator[tuple[int, np.ndarray]]:
    """Annotate each ``(frame, image)`` with the rows of a MOT result ``table`` for that frame.

    ``table`` has ``frames``, ``ids`` and ``boxes`` (xyxy) arrays (``trackkit.io.mot.MotTable``).
    """
    check_range(thickness, "thickness", 1, MAX_THICKNESS)  # before the first frame is read
    check_range(trail, "trail", 0, 10_000)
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
