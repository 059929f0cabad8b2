"""Drawing: track overlays on frames (:mod:`.overlay`), 3D boxes in bird's-eye view (:mod:`.bev`).

Pure OpenCV; matplotlib is not needed here (metric plots live elsewhere).
"""
from .bev import BevPriors, BevRender, BevView, draw_bev, render_bev, scale_bar_length
from .colors import id_colors
from .labels import place_labels
from .overlay import TrailHistory, draw_tracks, render_tracks

__all__ = ["BevPriors", "BevRender", "BevView", "TrailHistory", "draw_bev", "draw_tracks", "id_colors", "place_labels",
           "render_bev", "render_tracks", "scale_bar_length"]
