"""Bird's-eye view of 3D boxes with OpenCV (no matplotlib needed).

Forward points up the image. ``frame="lidar"`` (x forward, y left; nuScenes/PETR) or
``frame="camera"`` (KITTI: x right, z forward); footprints come from
:func:`trackkit.geometry.boxes3d.bev_corners`. Each box is drawn as its footprint with a
heading tick from the centre to the front edge, coloured by id (or by class), with a class
marker at its centre when classes are given.

The picture carries its own reading aid: a grid in metres with the distances written at the
edges, a scale bar (bottom left), a class legend (top right) and id labels placed so that they
never overlap (:func:`trackkit.viz.labels.place_labels`). Without an explicit ``view`` the
window is fitted to every box (:meth:`BevView.fit`), so nothing is cut off.

External object lists (PC-Track priors) can be drawn over the boxes (:class:`BevPriors`): a
thin dashed footprint in one neutral colour (:data:`PRIOR_COLOR`), a circle of radius ``sigma``
around each centre and a one-line note under the title, so the two are told apart at a glance.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..errors import InputError, check_range
from ..geometry.boxes3d import bev_corners, bev_params
from .colors import id_colors
from .labels import Label, place_labels, rects_overlap
from .overlay import MAX_THICKNESS

#: largest side of a BEV image in pixels
MAX_BEV_SIDE = 8192

#: BGR colour of object-list priors: a light grey that no other BEV element uses (tracks are saturated)
PRIOR_COLOR = (200, 200, 200)

__all__ = ["PRIOR_COLOR", "BevPriors", "BevRender", "BevView", "class_styles", "draw_bev", "render_bev",
           "scale_bar_length"]

_NICE = (1.0, 2.0, 5.0)
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_MARKERS = ("square", "circle", "triangle", "diamond", "cross", "star", "tilted")
# matplotlib's tab10 (BGR), brightened a little for the dark canvas
_PALETTE = ((60, 200, 90), (230, 140, 50), (80, 80, 240), (40, 190, 250), (200, 110, 190), (200, 200, 60),
            (120, 150, 240), (150, 150, 150), (90, 200, 200), (240, 190, 150))
_KNOWN_MARKERS = {"car": "square", "pedestrian": "circle", "cyclist": "triangle", "van": "diamond",
                  "truck": "diamond", "bicycle": "triangle", "motorcycle": "triangle", "bus": "star"}


def _nice_step(span: float, parts: float) -> float:
    """The 1-2-5 number nearest below ``span / parts`` (at least 1 m)."""
    raw = max(span / parts, 1e-9)
    mag = 10 ** np.floor(np.log10(raw))
    best = mag
    for n in _NICE:
        if n * mag <= raw + 1e-9:
            best = n * mag
    return float(max(best, 1.0))


@dataclass(frozen=True)
class BevView:
    """The metric window drawn: ``forward`` range and ``lateral`` range (metres, lateral +right)."""

    forward: tuple[float, float] = (-10.0, 60.0)
    lateral: tuple[float, float] = (-30.0, 30.0)
    pixels_per_metre: float = 8.0

    def __post_init__(self) -> None:
        """Finite windows, ``min < max``, ``pixels_per_metre > 0`` and an image of at most
        :data:`MAX_BEV_SIDE` pixels a side (a bad ``--range`` / ``--ppm`` must not allocate gigabytes)."""
        for name, (lo, hi) in (("forward", self.forward), ("lateral", self.lateral)):
            check_range(lo, name, -1e5, 1e5)
            check_range(hi, name, -1e5, 1e5)
            if not lo < hi:
                raise InputError(f"range must have min < max, got ({lo:g}, {hi:g})", field=name)
        check_range(self.pixels_per_metre, "pixels_per_metre", 0, 1000, lo_open=True)
        h, w = self.size
        if max(h, w) > MAX_BEV_SIDE:
            raise InputError(f"the BEV image would be {h}x{w} pixels (at most {MAX_BEV_SIDE} a side): "
                             "narrow the range or lower the pixels per metre", field="pixels_per_metre")

    @property
    def size(self) -> tuple[int, int]:
        """Image ``(height, width)``."""
        return (round((self.forward[1] - self.forward[0]) * self.pixels_per_metre),
                round((self.lateral[1] - self.lateral[0]) * self.pixels_per_metre))

    def to_pixels(self, plane: np.ndarray, frame: str) -> np.ndarray:
        """BEV plane coordinates ``(..., 2)`` of ``frame`` -> image pixels ``(..., 2)`` (col, row)."""
        fwd, lat = _fwd_lat(plane, frame)
        col = (lat - self.lateral[0]) * self.pixels_per_metre
        row = (self.forward[1] - fwd) * self.pixels_per_metre
        return np.stack([col, row], axis=-1)

    @classmethod
    def fit(cls, boxes3d, frame: str = "lidar", margin: float = 5.0, pixels_per_metre: float = 8.0,
            max_pixels: int = 1000, step: float = 5.0, include_ego: bool = True,
            min_span: float = 40.0, points: np.ndarray | None = None) -> BevView:
        """The smallest window holding every footprint corner (and the ego origin) plus ``margin``
        metres, its edges rounded outwards to multiples of ``step``, each side at least ``min_span``
        metres (widened about its centre); ``pixels_per_metre`` lowered if needed so that neither
        side exceeds ``max_pixels``. ``points`` are further BEV-plane points ``(K, 2)`` of ``frame``
        to hold (e.g. the extent of the priors' sigma circles, :meth:`BevPriors.extent`)."""
        b = np.asarray(boxes3d, dtype=np.float64).reshape(-1, 7)
        b = b[np.all(np.isfinite(b), axis=1)]
        extra = np.zeros((0, 2)) if points is None else np.asarray(points, dtype=np.float64).reshape(-1, 2)
        extra = extra[np.all(np.isfinite(extra), axis=1)]
        pts = [np.zeros((1, 2))] if include_ego or not (len(b) or len(extra)) else []
        if len(b):
            fwd, lat = _fwd_lat(bev_corners(b, frame).reshape(-1, 2), frame)
            pts.append(np.column_stack([fwd, lat]))
        if len(extra):
            fwd, lat = _fwd_lat(extra, frame)
            pts.append(np.column_stack([fwd, lat]))
        p = np.vstack(pts)
        if not (len(b) or len(extra)) and not include_ego:
            return cls()
        lo, hi = p.min(axis=0) - margin, p.max(axis=0) + margin
        grow = np.maximum(min_span - (hi - lo), 0) / 2
        lo, hi = lo - grow, hi + grow
        lo, hi = np.floor(lo / step) * step, np.ceil(hi / step) * step
        span = float(max(hi - lo))
        ppm = min(float(pixels_per_metre), max_pixels / span) if span > 0 else float(pixels_per_metre)
        return cls(forward=(float(lo[0]), float(hi[0])), lateral=(float(lo[1]), float(hi[1])),
                   pixels_per_metre=ppm)


def _fwd_lat(plane: np.ndarray, frame: str) -> tuple[np.ndarray, np.ndarray]:
    plane = np.asarray(plane, dtype=np.float64)
    if frame == "camera":  # plane (x right, z forward)
        return plane[..., 1], plane[..., 0]
    return plane[..., 0], -plane[..., 1]  # lidar plane (x forward, y left)


def scale_bar_length(view: BevView) -> tuple[float, int]:
    """``(metres, pixels)`` of the scale bar drawn for ``view``: the largest 1-2-5 length of at most a
    quarter of the image width (at least 1 m); ``pixels = round(metres * pixels_per_metre)``."""
    W = view.size[1]
    metres = 1.0
    for m in (1, 2, 5, 10, 20, 50, 100, 200, 500):
        if m * view.pixels_per_metre <= W / 4:
            metres = float(m)
    return metres, round(metres * view.pixels_per_metre)


def class_styles(names: Sequence[str]) -> dict[str, tuple[str, tuple[int, int, int]]]:
    """``{class: (marker, BGR colour)}``: fixed markers for the KITTI / nuScenes names, the rest in
    sorted order; colours from :func:`~trackkit.viz.colors.id_colors` of the class rank."""
    uniq = sorted({str(n) for n in names}, key=lambda s: (s.lower() not in _KNOWN_MARKERS, len(s), s.lower()))
    used = {_KNOWN_MARKERS[n.lower()] for n in uniq if n.lower() in _KNOWN_MARKERS}
    spare = [m for m in _MARKERS if m not in used] or list(_MARKERS)
    out, j = {}, 0
    for k, n in enumerate(uniq):
        if n.lower() in _KNOWN_MARKERS:
            marker = _KNOWN_MARKERS[n.lower()]
        else:
            marker, j = spare[j % len(spare)], j + 1
        out[n] = (marker, _PALETTE[k % len(_PALETTE)])
    return out


def _marker(img, centre, kind: str, color, size: int = 7, thickness: int = 1) -> None:
    c = (round(float(centre[0])), round(float(centre[1])))
    if kind == "circle":
        cv2.circle(img, c, size // 2, color, thickness, cv2.LINE_AA)
        return
    cv_kind = {"square": cv2.MARKER_SQUARE, "triangle": cv2.MARKER_TRIANGLE_UP, "diamond": cv2.MARKER_DIAMOND,
               "cross": cv2.MARKER_CROSS, "star": cv2.MARKER_STAR, "tilted": cv2.MARKER_TILTED_CROSS}[kind]
    cv2.drawMarker(img, c, color, cv_kind, size, thickness)


@dataclass
class BevRender:
    """A drawn BEV and where its parts went (for tests and for callers adding their own marks)."""

    image: np.ndarray
    view: BevView
    labels: list[Label] = field(default_factory=list)
    scale_bar: tuple[float, int, tuple[int, int]] | None = None  # metres, pixels, left end (col, row)
    legend: tuple[int, int, int, int] | None = None               # x1, y1, x2, y2
    grid: float = 0.0
    priors_note: tuple[int, int, int, int] | None = None          # x1, y1, x2, y2 of the priors line


@dataclass(frozen=True)
class BevPriors:
    """Object-list priors to draw in BEV next to the tracks (e.g. ``ObjectListStream.at(t)``).

    ``boxes3d`` ``(M, 7)`` in the box convention of the tracks (same ``frame``), ``sigma`` ``(M,)``
    the stated position std in metres (the radius of the circle drawn), ``note`` the line of text
    shown under the title (``None``: no line). ``M = 0`` with a note says "a list, but empty".
    """

    boxes3d: np.ndarray
    sigma: np.ndarray
    note: str | None = None

    def __post_init__(self) -> None:
        """Shapes ``(M, 7)`` / ``(M,)``, finite values, ``sigma >= 0``."""
        boxes = np.asarray(self.boxes3d, dtype=np.float64)
        boxes = boxes.reshape(0, 7) if boxes.size == 0 else boxes
        sigma = np.asarray(self.sigma, dtype=np.float64).reshape(-1)
        if boxes.ndim != 2 or boxes.shape[1] != 7:
            raise InputError(f"expected shape (M, 7), got {boxes.shape}", field="boxes3d")
        if sigma.shape != (len(boxes),):
            raise InputError(f"expected {len(boxes)} values, got {sigma.shape[0]}", field="sigma")
        if not (np.isfinite(boxes).all() and np.isfinite(sigma).all()):
            raise InputError("non-finite value", field="boxes3d / sigma")
        if (sigma < 0).any():
            raise InputError(f"sigma must be >= 0, got {float(sigma.min())}", field="sigma")
        object.__setattr__(self, "boxes3d", boxes)
        object.__setattr__(self, "sigma", sigma)

    def __len__(self) -> int:
        return int(self.boxes3d.shape[0])

    def extent(self, frame: str) -> np.ndarray:
        """``(4M, 2)`` BEV-plane points bounding every sigma circle (for :meth:`BevView.fit` ``points``)."""
        centre, _ = bev_params(self.boxes3d, frame)
        r = self.sigma[:, None]
        return np.vstack([centre + r * d for d in ((1, 0), (-1, 0), (0, 1), (0, -1))]) if len(self) \
            else np.zeros((0, 2))


def _dashed_polygon(img: np.ndarray, pts: np.ndarray, color, dash: float = 5.0, gap: float = 4.0) -> None:
    """A closed 1-px dashed outline through ``pts`` ``(K, 2)`` pixels; the dash pattern runs on round the corners."""
    phase = 0.0  # distance into the current dash + gap period
    period = dash + gap
    for a, b in zip(pts, np.roll(pts, -1, axis=0)):
        length = float(np.hypot(*(b - a)))
        if length < 1e-9:
            continue
        u = (b - a) / length
        s = 0.0
        while s < length:
            in_dash = phase < dash
            step = min((dash - phase) if in_dash else (period - phase), length - s)
            if in_dash:
                p, q = np.round(a + u * s).astype(int), np.round(a + u * (s + step)).astype(int)
                cv2.line(img, (int(p[0]), int(p[1])), (int(q[0]), int(q[1])), color, 1, cv2.LINE_8)
            s += step
            phase = (phase + step) % period


def _draw_priors(canvas: np.ndarray, priors: BevPriors, view: BevView, frame: str,
                 note_rect: tuple[int, int, int, int] | None) -> None:
    """Each prior: a dashed footprint, a thin heading tick, a centre dot and a sigma circle, in
    :data:`PRIOR_COLOR`; then the note in ``note_rect`` (on top of any prior under it)."""
    if len(priors):
        _draw_prior_marks(canvas, priors, view, frame)
    if note_rect is not None and priors.note:
        x1, y1, x2, y2 = note_rect
        (_, th), _ = cv2.getTextSize(priors.note, _FONT, 0.4, 1)
        cv2.rectangle(canvas, (x1, y1), (x2 - 1, y2 - 1), (30, 30, 30), -1)
        cv2.putText(canvas, priors.note, (x1 + 4, y1 + 4 + th), _FONT, 0.4, PRIOR_COLOR, 1, cv2.LINE_AA)


def _draw_prior_marks(canvas: np.ndarray, priors: BevPriors, view: BevView, frame: str) -> None:
    corners = view.to_pixels(bev_corners(priors.boxes3d, frame), frame)
    centre, theta = bev_params(priors.boxes3d, frame)
    front = centre + (priors.boxes3d[:, 3:4] / 2) * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    c_px = np.round(view.to_pixels(centre, frame)).astype(int)
    f_px = np.round(view.to_pixels(front, frame)).astype(int)
    radii = np.round(priors.sigma * view.pixels_per_metre).astype(int)
    for k in range(len(priors)):
        _dashed_polygon(canvas, corners[k], PRIOR_COLOR)
        c = (int(c_px[k, 0]), int(c_px[k, 1]))
        cv2.line(canvas, c, (int(f_px[k, 0]), int(f_px[k, 1])), PRIOR_COLOR, 1, cv2.LINE_8)
        if radii[k] >= 1:
            cv2.circle(canvas, c, int(radii[k]), PRIOR_COLOR, 1, cv2.LINE_8)
        cv2.circle(canvas, c, 2, PRIOR_COLOR, -1, cv2.LINE_8)


def draw_bev(boxes3d: np.ndarray, ids: np.ndarray | None = None, frame: str = "lidar",
             view: BevView | None = None, image: np.ndarray | None = None, grid: float | None = None,
             thickness: int = 2, labels: bool = True, classes: Sequence | None = None,
             class_names: Mapping[int, str] | None = None, color_by: str | None = None,
             legend: bool = True, scale_bar: bool = True, title: str | None = None,
             priors: BevPriors | None = None) -> np.ndarray:
    """Draw ``(N, 7)`` boxes in BEV onto ``image`` (or a new dark canvas of ``view.size``).

    See :func:`render_bev` for the arguments; this returns only the image.
    """
    return render_bev(boxes3d, ids, frame, view, image, grid, thickness, labels, classes, class_names,
                      color_by, legend, scale_bar, title, priors).image


def render_bev(boxes3d: np.ndarray, ids: np.ndarray | None = None, frame: str = "lidar",
               view: BevView | None = None, image: np.ndarray | None = None, grid: float | None = None,
               thickness: int = 2, labels: bool = True, classes: Sequence | None = None,
               class_names: Mapping[int, str] | None = None, color_by: str | None = None,
               legend: bool = True, scale_bar: bool = True, title: str | None = None,
               priors: BevPriors | None = None) -> BevRender:
    """Draw ``(N, 7)`` boxes in BEV and report the layout.

    Args:
        ids: track ids (label text and colour); default ``1..N``.
        view: the metric window; default :meth:`BevView.fit` of these boxes.
        grid: grid spacing in metres on a new canvas; ``None`` picks a 1-2-5 step (about six
            lines across), ``0`` draws none. Distances are written at the left / bottom edges.
        classes: per box a class name or integer code (named through ``class_names``); each class
            gets a marker at the box centre and a legend entry.
        color_by: ``"id"`` or ``"class"``; default ``"id"`` when ``ids`` are given, else ``"class"``
            when ``classes`` are.
        legend / scale_bar / title: the class legend (top right), the metre scale bar (bottom
            left), a line of text (top left).
        priors: object-list priors drawn over the boxes (:class:`BevPriors`), their note under
            the title; ``view`` defaults to a window holding them too.
    """
    check_range(thickness, "thickness", 1, MAX_THICKNESS)
    boxes3d = np.asarray(boxes3d, dtype=np.float64).reshape(-1, 7)
    if view is None:
        both = boxes3d if priors is None else np.vstack([boxes3d, priors.boxes3d])
        view = BevView.fit(both, frame, points=None if priors is None else priors.extent(frame))
    if grid is not None and grid != 0:
        check_range(grid, "grid", 0, None, lo_open=True)
        span = max(view.forward[1] - view.forward[0], view.lateral[1] - view.lateral[0])
        if span / grid > 1000:
            raise InputError(f"grid step {grid:g} m draws over 1000 lines across {span:g} m", field="grid")
    H, W = view.size
    canvas = np.full((H, W, 3), 30, np.uint8) if image is None else image.copy()
    H, W = canvas.shape[:2]
    ppm = view.pixels_per_metre
    avoid: list[tuple[int, int, int, int]] = []
    step = 0.0
    if image is None:
        step = _nice_step(max(view.forward[1] - view.forward[0], view.lateral[1] - view.lateral[0]), 6) \
            if grid is None else float(grid)
        if step > 0:
            for f in np.arange(np.ceil(view.forward[0] / step) * step, view.forward[1] + 1e-9, step):
                r = round(float((view.forward[1] - f) * ppm))
                cv2.line(canvas, (0, r), (W - 1, r), (60, 60, 60), 1)
                if 12 <= r <= H - 4:
                    cv2.putText(canvas, f"{f + 0.0:g} m", (2, r - 2), _FONT, 0.33, (120, 120, 120), 1, cv2.LINE_AA)
            for lat in np.arange(np.ceil(view.lateral[0] / step) * step, view.lateral[1] + 1e-9, step):
                c = round(float((lat - view.lateral[0]) * ppm))
                cv2.line(canvas, (c, 0), (c, H - 1), (60, 60, 60), 1)
                if 20 <= c <= W - 20:
                    cv2.putText(canvas, f"{lat + 0.0:g} m", (c + 2, H - 3), _FONT, 0.33, (120, 120, 120), 1, cv2.LINE_AA)
        ego = view.to_pixels(np.zeros((1, 2)), frame)[0]
        cv2.drawMarker(canvas, (round(float(ego[0])), round(float(ego[1]))), (255, 255, 255), cv2.MARKER_TRIANGLE_UP, 12, 2)
        e = (round(float(ego[0])), round(float(ego[1])))
        avoid.append((e[0] - 7, e[1] - 7, e[0] + 8, e[1] + 8))
    out = BevRender(canvas, view, grid=step)
    title_rect = None
    if title:
        (tw, th), base = cv2.getTextSize(title, _FONT, 0.5, 1)
        cv2.rectangle(canvas, (4, 4), (12 + tw, 12 + th + base), (30, 30, 30), -1)
        cv2.putText(canvas, title, (8, 8 + th), _FONT, 0.5, (230, 230, 230), 1, cv2.LINE_AA)
        title_rect = (4, 4, 13 + tw, 13 + th + base)
        avoid.append(title_rect)
    if scale_bar:
        metres, px = scale_bar_length(view)
        x0, y0 = 12, H - 22
        text = f"{metres:g} m"
        (tw, th), base = cv2.getTextSize(text, _FONT, 0.4, 1)
        cv2.rectangle(canvas, (x0 - 6, y0 - th - 12), (x0 + max(px, tw) + 6, y0 + 6), (30, 30, 30), -1)
        # exact extent: columns x0 .. x0 + px, i.e. px pixels = metres * pixels_per_metre end to end
        cv2.rectangle(canvas, (x0, y0 - 1), (x0 + px, y0), (255, 255, 255), -1)
        for x in (x0, x0 + px):
            cv2.line(canvas, (x, y0 - 4), (x, y0 + 4), (255, 255, 255), 1, cv2.LINE_8)
        cv2.putText(canvas, text, (x0 + (px - tw) // 2, y0 - 7), _FONT, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
        out.scale_bar = (metres, px, (x0, y0))
        avoid.append((x0 - 6, y0 - th - 12, x0 + max(px, tw) + 7, y0 + 7))
    n = len(boxes3d)
    names = None
    if classes is not None:
        cl = list(np.asarray(classes, dtype=object).reshape(-1))
        names = [class_names.get(int(c), f"class{int(c)}") if class_names is not None and not isinstance(c, str)
                 else str(c) for c in cl]
        if len(names) != n:
            raise ValueError(f"classes has {len(names)} entries for {n} boxes")
    styles = class_styles(names) if names else {}
    color_by = color_by or ("id" if ids is not None or names is None else "class")
    if color_by not in ("id", "class"):
        raise ValueError(f"color_by must be 'id' or 'class', not {color_by!r}")
    if legend and styles:
        rows = [(k, (v[0], v[1])) for k, v in styles.items()]
        counts = {k: names.count(k) for k in styles}  # type: ignore[union-attr]
        texts = [f"{k} ({counts[k]})" for k, _ in rows]
        sizes = [cv2.getTextSize(t, _FONT, 0.4, 1)[0] for t in texts]
        lw = max(s[0] for s in sizes) + 30
        lh = 16 * len(rows) + 8
        x1, y1 = W - lw - 6, 6
        if title_rect is not None and rects_overlap((x1, y1, x1 + lw + 1, y1 + lh + 1), title_rect):
            y1 = title_rect[3] + 4  # a narrow view: the legend goes below the title
        cv2.rectangle(canvas, (x1, y1), (x1 + lw, y1 + lh), (45, 45, 45), -1)
        cv2.rectangle(canvas, (x1, y1), (x1 + lw, y1 + lh), (110, 110, 110), 1)
        for j, ((name, (mk, col)), text) in enumerate(zip(rows, texts)):
            cy = y1 + 12 + 16 * j
            mcol = col if color_by == "class" else (220, 220, 220)
            _marker(canvas, (x1 + 12, cy), mk, mcol, 9, 2)
            cv2.putText(canvas, text, (x1 + 24, cy + 4), _FONT, 0.4, (230, 230, 230), 1, cv2.LINE_AA)
        out.legend = (x1, y1, x1 + lw + 1, y1 + lh + 1)
        avoid.append(out.legend)
    if priors is not None and priors.note:  # the line's place is fixed now (labels avoid it), drawn last
        (tw, th), base = cv2.getTextSize(priors.note, _FONT, 0.4, 1)
        y1 = 4 if title_rect is None else title_rect[3] + 1
        if out.legend is not None and rects_overlap((4, y1, 13 + tw, y1 + 9 + th + base), out.legend):
            y1 = out.legend[3] + 2  # a narrow view: below the class legend
        out.priors_note = (4, y1, 13 + tw, y1 + 9 + th + base)
        avoid.append(out.priors_note)
    if not n:
        if priors is not None:
            _draw_priors(canvas, priors, view, frame, out.priors_note)
        return out
    ids = np.arange(1, n + 1) if ids is None else np.asarray(ids, dtype=np.int64).reshape(-1)
    corners = view.to_pixels(bev_corners(boxes3d, frame), frame)
    centre, theta = bev_params(boxes3d, frame)
    front = centre + (boxes3d[:, 3:4] / 2) * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    c_px = view.to_pixels(centre, frame)
    f_px = view.to_pixels(front, frame)
    if color_by == "class" and names is not None:
        cols = np.array([styles[nm][1] for nm in names], np.uint8).reshape(-1, 3)
    else:
        cols = id_colors(ids)
    for k in range(n):
        color = tuple(int(v) for v in cols[k])
        pts = np.round(corners[k]).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(canvas, [pts], True, color, thickness, cv2.LINE_8)
        a, b = np.round(c_px[k]).astype(int), np.round(f_px[k]).astype(int)
        cv2.line(canvas, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), color, thickness, cv2.LINE_8)
        if names is not None:
            _marker(canvas, c_px[k], styles[names[k]][0], color, 7, 1)
    if priors is not None:  # over the boxes: thin dashes leave a track visible, a prior on a track stays so
        _draw_priors(canvas, priors, view, frame, out.priors_note)
    if labels:
        texts = [str(int(i)) for i in ids]
        metrics = [cv2.getTextSize(t, _FONT, 0.4, 1) for t in texts]
        sizes = [(tw + 2, th + base + 1) for (tw, th), base in metrics]
        rects = np.column_stack([corners.min(axis=1), corners.max(axis=1)])
        placed = place_labels(np.round(rects), sizes, canvas.shape, avoid=np.array(avoid).reshape(-1, 4))
        for lab, text, ((tw, th), base), k in zip(placed, texts, metrics, range(n)):
            if lab.rect is None:
                continue
            color = tuple(int(v) for v in cols[k])
            if lab.leader is not None:
                cv2.line(canvas, lab.leader[:2], lab.leader[2:], color, 1, cv2.LINE_AA)
            cv2.putText(canvas, text, (lab.rect[0] + 1, lab.rect[1] + th), _FONT, 0.4, color, 1, cv2.LINE_AA)
        out.labels = placed
    return out
