"""Bird's-eye view of 3D boxes with OpenCV (no matplotlib needed).

Forward points up the image. ``frame="lidar"`` (x forward, y left; nuScenes/PETR) or
``frame="camera"`` (KITTI: x right, z forward); footprints come from
:func:`trackkit.geometry.boxes3d.bev_corners`. Each box is drawn as its footprint with a
heading tick from the centre to the front edge, coloured by id.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..geometry.boxes3d import bev_corners, bev_params
from .colors import id_colors

__all__ = ["BevView", "draw_bev"]


@dataclass(frozen=True)
class BevView:
    """The metric window drawn: ``forward`` range and ``lateral`` range (metres, lateral +right)."""

    forward: tuple[float, float] = (-10.0, 60.0)
    lateral: tuple[float, float] = (-30.0, 30.0)
    pixels_per_metre: float = 8.0

    @property
    def size(self) -> tuple[int, int]:
        """Image ``(height, width)``."""
        return (round((self.forward[1] - self.forward[0]) * self.pixels_per_metre),
                round((self.lateral[1] - self.lateral[0]) * self.pixels_per_metre))

    def to_pixels(self, plane: np.ndarray, frame: str) -> np.ndarray:
        """BEV plane coordinates ``(..., 2)`` of ``frame`` -> image pixels ``(..., 2)`` (col, row)."""
        if frame == "camera":  # plane (x right, z forward)
            lat, fwd = plane[..., 0], plane[..., 1]
        else:  # lidar plane (x forward, y left)
            fwd, lat = plane[..., 0], -plane[..., 1]
        col = (lat - self.lateral[0]) * self.pixels_per_metre
        row = (self.forward[1] - fwd) * self.pixels_per_metre
        return np.stack([col, row], axis=-1)


def draw_bev(boxes3d: np.ndarray, ids: np.ndarray | None = None, frame: str = "lidar",
             view: BevView = BevView(), image: np.ndarray | None = None, grid: float = 10.0,
             thickness: int = 2, labels: bool = True) -> np.ndarray:
    """Draw ``(N, 7)`` boxes in BEV onto ``image`` (or a new dark canvas of ``view.size``)."""
    boxes3d = np.asarray(boxes3d, dtype=np.float64).reshape(-1, 7)
    H, W = view.size
    canvas = np.full((H, W, 3), 30, np.uint8) if image is None else image.copy()
    if grid and image is None:
        ppm = view.pixels_per_metre
        for f in np.arange(np.ceil(view.forward[0] / grid) * grid, view.forward[1] + 1e-9, grid):
            r = round((view.forward[1] - f) * ppm)
            cv2.line(canvas, (0, r), (W - 1, r), (60, 60, 60), 1)
        for lat in np.arange(np.ceil(view.lateral[0] / grid) * grid, view.lateral[1] + 1e-9, grid):
            c = round((lat - view.lateral[0]) * ppm)
            cv2.line(canvas, (c, 0), (c, H - 1), (60, 60, 60), 1)
        ego = view.to_pixels(np.zeros((1, 2)), frame)[0]
        cv2.drawMarker(canvas, (round(ego[0]), round(ego[1])), (255, 255, 255), cv2.MARKER_TRIANGLE_UP, 12, 2)
    if not len(boxes3d):
        return canvas
    ids = np.arange(1, len(boxes3d) + 1) if ids is None else np.asarray(ids, dtype=np.int64).reshape(-1)
    corners = view.to_pixels(bev_corners(boxes3d, frame), frame)
    centre, theta = bev_params(boxes3d, frame)
    front = centre + (boxes3d[:, 3:4] / 2) * np.stack([np.cos(theta), np.sin(theta)], axis=1)
    c_px = view.to_pixels(centre, frame)
    f_px = view.to_pixels(front, frame)
    cols = id_colors(ids)
    for k in range(len(boxes3d)):
        color = tuple(int(v) for v in cols[k])
        pts = np.round(corners[k]).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(canvas, [pts], True, color, thickness, cv2.LINE_8)
        a, b = np.round(c_px[k]).astype(int), np.round(f_px[k]).astype(int)
        cv2.line(canvas, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), color, thickness, cv2.LINE_8)
        if labels:
            cv2.putText(canvas, str(int(ids[k])), (int(a[0]) + 4, int(a[1]) - 4), cv2.FONT_HERSHEY_SIMPLEX,
                        0.4, color, 1, cv2.LINE_AA)
    return canvas
