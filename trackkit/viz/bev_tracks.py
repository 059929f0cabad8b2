"""Tracks over time in bird's-eye view: each id's centre trail plus its boxes at one frame.

:func:`draw_bev_trails` draws with OpenCV on the canvas of :func:`trackkit.viz.bev.draw_bev`;
:func:`plot_bev_tracks` makes a matplotlib figure (matplotlib imported only when called, the
``viz`` extra). Both take what the 3D trackers return: ``[(frame, Tracks)]`` with ``boxes3d``.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping

import cv2
import numpy as np

from ..core import Tracks
from ..errors import InputError
from ..geometry.boxes3d import bev_corners, bev_params
from .bev import BevView, draw_bev
from .colors import id_colors

__all__ = ["bev_trails", "draw_bev_trails", "fit_view", "plot_bev_tracks"]


def bev_trails(results: Iterable[tuple[int, Tracks]], frame: str = "camera",
               until: int | None = None) -> dict[int, np.ndarray]:
    """``{id: (T, 3)}`` rows ``frame, u, v`` of each track's BEV centre, in frame order."""
    pts: dict[int, list[tuple[float, float, float]]] = {}
    for f, t in results:
        if until is not None and f > until:
            break
        if len(t) == 0:
            continue
        if t.boxes3d is None:
            raise InputError("tracks have no 3D boxes", field="boxes3d")
        centre, _ = bev_params(t.boxes3d, frame)  # type: ignore[arg-type]
        for k, i in enumerate(t.ids.tolist()):
            pts.setdefault(int(i), []).append((float(f), float(centre[k, 0]), float(centre[k, 1])))
    return {i: np.asarray(v) for i, v in pts.items()}


def fit_view(results: Iterable[tuple[int, Tracks]], frame: str = "camera", until: int | None = None,
             **kwargs) -> BevView:
    """:meth:`BevView.fit` of every box in ``results`` (up to frame ``until``): one window for a whole
    sequence, so that every frame of a BEV video has the same size and nothing is cut off."""
    boxes = [t.boxes3d for f, t in results if (until is None or f <= until) and len(t) and t.boxes3d is not None]
    return BevView.fit(np.vstack(boxes) if boxes else np.zeros((0, 7)), frame, **kwargs)


def draw_bev_trails(results: list[tuple[int, Tracks]], at: int | None = None, frame: str = "camera",
                    view: BevView | None = None, thickness: int = 2,
                    class_names: Mapping[int, str] | None = None, title: str | None = None) -> np.ndarray:
    """BGR image: trails of every id up to frame ``at`` (default: last) and the boxes at ``at``.

    ``view`` defaults to :func:`fit_view` of the boxes up to ``at``; with ``class_names`` (e.g.
    :data:`trackkit.io.kitti.KITTI_CLASS_NAMES`) the tracks' ``classes`` get markers and a legend.
    """
    if not results:
        return draw_bev(np.zeros((0, 7)), frame=frame, view=view or BevView(), title=title)
    at = results[-1][0] if at is None else at
    view = fit_view(results, frame, until=at) if view is None else view
    current = next((t for f, t in results if f == at), Tracks.empty(with_3d=True))
    classes = current.classes if class_names is not None and len(current) else None
    canvas = draw_bev(current.boxes3d if current.boxes3d is not None else np.zeros((0, 7)),
                      current.ids, frame=frame, view=view, thickness=thickness, classes=classes,
                      class_names=class_names, title=title)
    trails = bev_trails(results, frame, until=at)
    if not trails:
        return canvas
    ids = np.array(sorted(trails))
    colors = id_colors(ids)
    for k, i in enumerate(ids.tolist()):
        px = np.round(view.to_pixels(trails[i][:, 1:3], frame)).astype(np.int32)
        if len(px) > 1:
            cv2.polylines(canvas, [px.reshape(-1, 1, 2)], False, tuple(int(c) for c in colors[k]), 1,
                          cv2.LINE_AA)
    return canvas


def plot_bev_tracks(results: list[tuple[int, Tracks]], at: int | None = None, frame: str = "camera",
                    ax=None, boxes: bool = True):
    """Matplotlib figure of the trails (coloured by id) and, with ``boxes``, the footprints at ``at``.

    Axes are the frame's BEV plane in metres (camera: x right / z forward; lidar: y left / x
    forward, drawn with forward up). Returns the figure.
    """
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("plot_bev_tracks needs matplotlib: pip install 'trackkit[viz]'") from exc

    def plane(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # (lateral, forward) for plotting with forward up
        return (p[..., 0], p[..., 1]) if frame == "camera" else (-p[..., 1], p[..., 0])

    fig = ax.figure if ax is not None else plt.figure(figsize=(6, 6))
    ax = ax if ax is not None else fig.add_subplot(1, 1, 1)
    trails = bev_trails(results, frame, until=at)
    ids = np.array(sorted(trails)) if trails else np.zeros(0, dtype=np.int64)
    colors = id_colors(ids)[:, ::-1] / 255.0 if len(ids) else np.zeros((0, 3))  # BGR -> RGB
    for k, i in enumerate(ids.tolist()):
        x, y = plane(trails[i][:, 1:3])
        ax.plot(x, y, "-", color=colors[k], lw=1)
        ax.annotate(str(i), (x[-1], y[-1]), fontsize=6, color=colors[k])
    if boxes and results:
        at_f = results[-1][0] if at is None else at
        t = next((t for f, t in results if f == at_f), None)
        if t is not None and len(t):
            lut = {int(i): k for k, i in enumerate(ids.tolist())}
            for c, i in zip(bev_corners(t.boxes3d, frame), t.ids.tolist()):  # type: ignore[arg-type]
                x, y = plane(np.vstack([c, c[:1]]))
                ax.plot(x, y, "-", color=colors[lut[int(i)]] if int(i) in lut else "k", lw=1.5)
    ax.set_aspect("equal")
    ax.set_xlabel("lateral [m]")
    ax.set_ylabel("forward [m]")
    ax.set_title(f"tracks up to frame {results[-1][0] if (at is None and results) else at}")
    return fig
