"""Drawing: track overlays on frames (:mod:`.overlay`), 3D boxes in bird's-eye view (:mod:`.bev`).

Pure OpenCV; matplotlib is not needed here (metric plots live elsewhere).
"""
from .bev import BevView, draw_bev
from .colors import id_colors
from .overlay import TrailHistory, draw_tracks, render_tracks

__all__ = ["BevView", "TrailHistory", "draw_bev", "draw_tracks", "id_colors", "render_tracks"]
