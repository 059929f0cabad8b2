"""MATNet's robotic-centric anti-shake refinement, the five steps (``001_f8dfbac51ce42990.txt`` §III-D).

Each step is a small function; :class:`~trackkit.sot.tracker.SingleObjectTracker3D` strings them
together. Locations ``X_i`` are the target's 3D *geometric* centres (for KITTI camera boxes the
bottom centre raised by ``h / 2``), in metres.

1. :func:`motion_trend`  ``S = max{floor, sum_{i=t-9}^{t-1} ||X_i - X_{i-1}||_2}``, the path length
   over the last 10 locations (9 steps), **metres**. The seed writes the floor as 5 without a unit;
   read as metres a 5 m floor makes the first search region ~6 m wide for a pedestrian whose
   10-frame path at walking speed is ~1.3 m (1.4 m/s, 10 Hz). The floor is therefore the
   configurable ``trend_floor``: :meth:`SOTConfig.paper` keeps 5, the default is smaller
   (chosen leave-one-sequence-out, see :mod:`trackkit.sot.tracker`).
2. :func:`refinement_triggered`  ``r^t < Omega``.
3. :func:`search_region` / :func:`region_mask` / :func:`rescore`  region ``W^n = n S + 2 bb(1)``,
   ``H^n = n S + 2 bb(2)``, ``L^n = n S + 2 bb(3)`` (``bb`` = width, height, length of the target)
   centred on the last located ``X_{t-1}``, oriented with the target's heading; ``r^n`` is the best
   response inside it.
4. :func:`refinement_outcome` / :func:`fill_in`  ``r^n < Omega``: next frame with ``n + 1``;
   otherwise stop, produce boxes for the frames in between (linear in centre, size and yaw along
   the recovered trajectory) and resume tracking.
5. :func:`choose_proposal`  among the M proposals, the 3-layer MLP's highest score wins (the
   highest response without a selector); the choice becomes the new template.
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..geometry.boxes3d import wrap_angle

__all__ = ["PAPER_TREND_FLOOR", "TREND_WINDOW", "box_centres", "choose_proposal", "fill_in", "motion_trend",
           "refinement_outcome", "refinement_triggered", "region_mask", "rescore", "search_region"]

PAPER_TREND_FLOOR = 5.0   # the seed's max{5, ...}
TREND_WINDOW = 10         # "over the last 10 frames"


def box_centres(boxes3d: np.ndarray, frame: str = "camera") -> np.ndarray:
    """Geometric centres ``(N, 3)`` of ``(N, 7)`` boxes (camera frame: bottom centre, y down)."""
    b = np.asarray(boxes3d, dtype=np.float64).reshape(-1, 7)
    c = b[:, :3].copy()
    if frame == "camera":
        c[:, 1] -= b[:, 5] * 0.5
    else:
        c[:, 2] += b[:, 5] * 0.5
    return c


def motion_trend(locations: np.ndarray, floor: float = PAPER_TREND_FLOOR, window: int = TREND_WINDOW) -> float:
    """Step 1: ``S = max{floor, sum ||X_i - X_{i-1}||}`` over the last ``window`` locations (metres).

    ``locations`` ``(K, 3)``, oldest first; with fewer than 2 locations the sum is 0 (``S = floor``).
    """
    x = np.asarray(locations, dtype=np.float64).reshape(-1, 3)[-int(window):]
    if x.shape[0] < 2:
        return float(floor)
    path = float(np.sqrt(((x[1:] - x[:-1]) ** 2).sum(axis=1)).sum())
    return max(float(floor), path)


def refinement_triggered(response: float, omega: float) -> bool:
    """Step 2: the anti-shake search starts when the response ``r^t`` falls below ``Omega``."""
    return bool(response < omega)


def search_region(trend: float, size_lwh: np.ndarray, n: int) -> np.ndarray:
    """Step 3: region extent ``(L^n, W^n, H^n) = n S + 2 (l, w, h)`` (metres, in the box's axes).

    The seed writes ``W^n = n S + 2 bb(1)``, ``H^n = n S + 2 bb(2)``, ``L^n = n S + 2 bb(3)`` with
    ``bb = (width, height, length)``; returned here in the toolkit's ``l, w, h`` order.
    """
    if n < 1:
        raise ValueError(f"expansion index n starts at 1, got {n}")
    return n * float(trend) + 2.0 * np.asarray(size_lwh, dtype=np.float64)[:3]


def region_mask(centres: np.ndarray, centre: np.ndarray, extent_lwh: np.ndarray, yaw: float = 0.0,
                frame: str = "camera") -> np.ndarray:
    """Step 3: ``(N,)`` mask of ``centres (N, 3)`` inside the box of ``extent_lwh`` around ``centre``.

    The region is oriented like the target (``l`` along its heading ``yaw``, ``h`` vertical).
    Camera frame: heading ``yaw`` about -y, ``l`` along ``(cos yaw, 0, -sin yaw)``, height along y;
    LiDAR frame: ``l`` along ``(cos yaw, sin yaw, 0)``, height along z.
    """
    d = np.asarray(centres, dtype=np.float64).reshape(-1, 3) - np.asarray(centre, dtype=np.float64)[:3]
    half = np.asarray(extent_lwh, dtype=np.float64) * 0.5
    c, s = np.cos(yaw), np.sin(yaw)
    if frame == "camera":
        along = d[:, 0] * c - d[:, 2] * s
        across = d[:, 0] * s + d[:, 2] * c
        up = d[:, 1]
    else:
        along = d[:, 0] * c + d[:, 1] * s
        across = -d[:, 0] * s + d[:, 1] * c
        up = d[:, 2]
    return (np.abs(along) <= half[0]) & (np.abs(across) <= half[1]) & (np.abs(up) <= half[2])


def rescore(responses: np.ndarray, inside: np.ndarray) -> tuple[int, float]:
    """Step 3: ``(index, r^n)`` of the best response among candidates ``inside`` the region
    (``(-1, 0.0)`` when the region is empty)."""
    r = np.where(np.asarray(inside, dtype=bool), np.asarray(responses, dtype=np.float64), -np.inf)
    if r.size == 0:
        return -1, 0.0
    k = int(np.argmax(r))
    return (k, float(r[k])) if np.isfinite(r[k]) else (-1, 0.0)


def refinement_outcome(r_n: float, omega: float, n: int) -> tuple[bool, int]:
    """Step 4: ``(recovered, next n)``: recovered when ``r^n >= Omega`` (then ``n`` resets to 0),
    else the search continues on the next frame with ``n + 1``."""
    if r_n >= omega:
        return True, 0
    return False, n + 1


def fill_in(start_box: np.ndarray, start_frame: int, end_box: np.ndarray, end_frame: int) -> list[tuple[int, np.ndarray]]:
    """Step 4: boxes for the frames strictly between ``start_frame`` (last located) and ``end_frame``
    (recovered), linear in position and size, yaw interpolated the short way round (wrapped)."""
    a = np.asarray(start_box, dtype=np.float64).reshape(7)
    b = np.asarray(end_box, dtype=np.float64).reshape(7)
    gap = int(end_frame) - int(start_frame)
    if gap < 2:
        return []
    dyaw = float(wrap_angle(b[6] - a[6]))
    out = []
    for k in range(1, gap):
        t = k / gap
        box = a + t * (b - a)
        box[6] = float(wrap_angle(a[6] + t * dyaw))
        out.append((int(start_frame) + k, box))
    return out


def choose_proposal(responses: np.ndarray, eligible: np.ndarray,
                    selector_scores: Callable[[np.ndarray], np.ndarray] | None = None,
                    features: np.ndarray | None = None) -> int:
    """Step 5: index of the chosen proposal among the ``eligible`` ones (-1 if none).

    With a selector (a :class:`~trackkit.sot.selector.ProposalSelector`'s ``score``) and the
    proposals' ``features``, the highest MLP score wins; otherwise the highest response.
    """
    idx = np.flatnonzero(np.asarray(eligible, dtype=bool))
    if idx.size == 0:
        return -1
    if idx.size == 1:
        return int(idx[0])
    if selector_scores is not None and features is not None:
        s = np.asarray(selector_scores(np.asarray(features)[idx]), dtype=np.float64)
    else:
        s = np.asarray(responses, dtype=np.float64)[idx]
    return int(idx[int(np.argmax(s))])
