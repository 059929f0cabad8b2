"""Oriented 3D boxes: frames, corners, yaw wrapping, and vectorized BEV IoU / 3D IoU / 3D GIoU matrices.

A box is a float64 row ``x, y, z, l, w, h, yaw``; arrays are ``(N, 7)``. The frame is a parameter,
never stored per row:

* ``"camera"`` — the KITTI camera frame (x right, y down, z forward). ``(x, y, z)`` is the
  **bottom centre**, ``yaw`` is KITTI's ``rotation_y`` (about +y; 0 = heading along +x). The BEV
  plane is x–z and the box occupies ``y in [y - h, y]`` (height goes up, i.e. along -y).
* ``"lidar"`` — a LiDAR / ego frame (x forward, y left, z up, nuScenes style). ``(x, y, z)`` is
  the **centre**, ``yaw`` is about +z (0 = heading along +x). The BEV plane is x–y and the box
  occupies ``z in [z - h/2, z + h/2]``.

``l`` is along the heading, ``w`` across it, ``h`` vertical, in both frames.

How the matrices are computed (all pairs at once, no Python loop over boxes):

1. An axis-aligned prefilter: each box's BEV footprint is bounded by its AABB; only pairs whose
   AABBs (and, in 3D, height intervals) overlap are clipped (found by sort-and-sweep, so a
   10,000 x 10,000 call does not build a dense candidate mask; small inputs use one dense test).
2. Layout: per-box quantities (BEV corners, their AABB and mean, height interval, area, volume)
   are computed once into a coordinate-major table, one contiguous row per quantity, and the
   candidate pairs are gathered from it in one call as columns ``[A quads | B quads]``. At
   tracking sizes (~10 pairs a frame) the cost is NumPy's per-call overhead, not arithmetic, so
   the kernels below work on a few whole-row operand blocks (built by one gather with a cached
   index, or by broadcasting for large blocks) rather than on strided ``(K, 4, 4)`` slices.
3. The intersection area of two convex quads by edge clipping and Green's theorem: every edge of
   A is clipped to the part inside B (Cyrus–Beck, i.e. Sutherland–Hodgman's half-plane tests
   applied to one segment), every edge of B to the part inside A, and the area is
   ``1/2 sum cross(p0, p1)`` over the clipped pieces — the boundary of A∩B is exactly those
   pieces. Coordinates are relative to the mean corner of A. Shared (collinear) edges are counted
   once: an edge of A lying on an edge of B counts when both run the same way, never from B.
4. 3D IoU = BEV intersection area x height overlap / union volume (AB3DMOT's and the KITTI
   devkit's definition). 3D GIoU (Rezatofighi et al. 2019, in 3D as AB3DMOT uses it) divides by
   the enclosing volume: convex-hull area of the 8 BEV corners x the enclosing height span. The
   hull area is the sum of ``cross(p_i, p_j) / 2`` over directed hull edges ``i -> j`` (those
   with every other corner on the left), again vectorized over pairs.

Each pair's value comes from the same floating-point operations in the same order whatever the
layout or block size (edge sums run sequentially), so results are bit-for-bit independent of the
blocking or of the other pairs in the call (``tests/test_boxes3d.py`` checks this).

Shapely is the reference for these functions in ``tests/test_boxes3d.py`` (hypothesis), not the
hot path.
"""
from __future__ import annotations

from functools import lru_cache
from typing import Literal

import numpy as np

from .grid import window_pairs

__all__ = [
    "Frame",
    "bev_aabb",
    "bev_corners",
    "bev_intersection_pairs",
    "bev_iou_matrix",
    "bev_params",
    "box_volume",
    "camera_to_lidar",
    "candidate_pairs",
    "centre_distance_matrix",
    "corners3d",
    "giou3d_candidates",
    "giou3d_matrix",
    "giou3d_pairs",
    "height_interval",
    "iou3d_matrix",
    "iou3d_pairs",
    "lidar_to_camera",
    "wrap_angle",
]

Frame = Literal["camera", "lidar"]
_FRAMES = ("camera", "lidar")
_CHUNK = 1 << 15  # pairs per vectorized block (bounds memory for huge inputs)


def _as_boxes(b) -> np.ndarray:
    b = np.asarray(b, dtype=np.float64)
    if b.size == 0:
        return b.reshape(0, 7)
    if b.ndim != 2 or b.shape[1] != 7:
        raise ValueError(f"expected (N, 7) boxes x, y, z, l, w, h, yaw; got shape {b.shape}")
    return b


def _check_frame(frame: str) -> None:
    if frame not in _FRAMES:
        raise ValueError(f"frame must be one of {_FRAMES}, got {frame!r}")


def wrap_angle(a):
    """Wrap angles to ``[-pi, pi)``."""
    a = np.asarray(a, dtype=np.float64)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def bev_params(boxes, frame: Frame = "camera"):
    """BEV centre ``(N, 2)`` and counter-clockwise heading ``theta (N,)`` in the frame's BEV plane.

    Camera frame: plane coordinates ``(x, z)`` and ``theta = -rotation_y`` (a rotation about +y
    turns x towards -z). LiDAR frame: ``(x, y)`` and ``theta = yaw``.
    """
    b = _as_boxes(boxes)
    _check_frame(frame)
    if frame == "camera":
        return b[:, [0, 2]], -b[:, 6]
    return b[:, [0, 1]], b[:, 6].copy()


def bev_corners(boxes, frame: Frame = "camera") -> np.ndarray:
    """``(N, 4, 2)`` BEV footprint corners, counter-clockwise in the BEV plane coordinates."""
    b = _as_boxes(boxes)
    _check_frame(frame)
    return _features(b, frame)[_XY].reshape(4, 2, -1).transpose(2, 0, 1).copy()


def height_interval(boxes, frame: Frame = "camera"):
    """``(lo, hi)`` of each box along the frame's vertical axis (camera: y, down; lidar: z, up)."""
    b = _as_boxes(boxes)
    _check_frame(frame)
    if frame == "camera":
        return b[:, 1] - b[:, 5], b[:, 1].copy()
    return b[:, 2] - b[:, 5] / 2.0, b[:, 2] + b[:, 5] / 2.0


def corners3d(boxes, frame: Frame = "camera") -> np.ndarray:
    """``(N, 8, 3)`` corners in the box frame's own ``x, y, z``: the 4 bottom corners then the 4 top."""
    b = _as_boxes(boxes)
    bev = bev_corners(b, frame)
    lo, hi = height_interval(b, frame)
    out = np.empty((b.shape[0], 8, 3))
    if frame == "camera":  # bottom is y = y (largest y), top is y - h
        out[:, :, 0] = np.tile(bev[:, :, 0], 2)
        out[:, :, 2] = np.tile(bev[:, :, 1], 2)
        out[:, :4, 1] = hi[:, None]
        out[:, 4:, 1] = lo[:, None]
    else:
        out[:, :, 0] = np.tile(bev[:, :, 0], 2)
        out[:, :, 1] = np.tile(bev[:, :, 1], 2)
        out[:, :4, 2] = lo[:, None]
        out[:, 4:, 2] = hi[:, None]
    return out


def box_volume(boxes) -> np.ndarray:
    b = _as_boxes(boxes)
    return b[:, 3] * b[:, 4] * b[:, 5]


def camera_to_lidar(boxes) -> np.ndarray:
    """KITTI-camera boxes to an ego frame with the same origin (x forward, y left, z up, centre).

    Axis change only (``x_l = z_c, y_l = -x_c, z_l = -y_c + h/2``, ``yaw_l = -ry - pi/2``); a real
    LiDAR frame also needs the sensor calibration, which tracking without ego poses does not use.
    """
    b = _as_boxes(boxes)
    out = b.copy()
    out[:, 0] = b[:, 2]
    out[:, 1] = -b[:, 0]
    out[:, 2] = -b[:, 1] + b[:, 5] / 2.0
    out[:, 6] = wrap_angle(-b[:, 6] - np.pi / 2.0)
    return out


def lidar_to_camera(boxes) -> np.ndarray:
    """Inverse of :func:`camera_to_lidar`."""
    b = _as_boxes(boxes)
    out = b.copy()
    out[:, 0] = -b[:, 1]
    out[:, 1] = -(b[:, 2] - b[:, 5] / 2.0)
    out[:, 2] = b[:, 0]
    out[:, 6] = wrap_angle(-b[:, 6] - np.pi / 2.0)
    return out


def bev_aabb(boxes, frame: Frame = "camera") -> np.ndarray:
    """``(N, 4)`` axis-aligned bounds ``umin, vmin, umax, vmax`` of the BEV footprints."""
    b = _as_boxes(boxes)
    centre, theta = bev_params(b, frame)
    c, s = np.abs(np.cos(theta)), np.abs(np.sin(theta))
    hu = (c * b[:, 3] + s * b[:, 4]) / 2.0
    hv = (s * b[:, 3] + c * b[:, 4]) / 2.0
    return np.column_stack([centre[:, 0] - hu, centre[:, 1] - hv, centre[:, 0] + hu, centre[:, 1] + hv])


def centre_distance_matrix(a, b, frame: Frame = "camera", bev: bool = False) -> np.ndarray:
    """Euclidean distance of box locations (3D, or in the BEV plane with ``bev=True``)."""
    a, b = _as_boxes(a), _as_boxes(b)
    if bev:
        pa, pb = bev_params(a, frame)[0], bev_params(b, frame)[0]
    else:
        pa, pb = a[:, :3], b[:, :3]
    d = pa[:, None, :] - pb[None, :, :]
    return np.sqrt((d ** 2).sum(-1))


def _group_slots(ga: np.ndarray, gb: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """``(number of labels in gb, slot of each b row, slot of each a row)``: slots number gb's sorted
    labels; an ``a`` label absent from ``gb`` gets the extra slot ``number of labels``."""
    keys, slot_b = np.unique(gb, return_inverse=True)
    slot_a = np.searchsorted(keys, ga)
    absent = (slot_a >= len(keys)) | (keys[np.minimum(slot_a, len(keys) - 1)] != ga)
    slot_a[absent] = len(keys)
    return len(keys), slot_b.astype(np.int64).reshape(-1), slot_a.astype(np.int64)


def candidate_pairs(box_a: np.ndarray, box_b: np.ndarray, margin: float | np.ndarray = 0.0,
                    groups: tuple[np.ndarray, np.ndarray] | None = None):
    """Index pairs ``(i, j)`` whose ``(umin, vmin, umax, vmax)`` boxes overlap (grown by ``margin``).

    Sort-and-sweep on ``umin``: cost ``O((N + M) log M + candidates)``, never an ``N x M`` array.
    ``margin`` may be a scalar or per-row ``(N,)`` growth of ``box_a``. With ``groups = (ga, gb)``
    (int labels, e.g. classes or sequences) only pairs of the same group are returned, from one
    sweep: ``box_b`` is sorted by (group, ``umin``) under an exact integer key, so each row of
    ``box_a`` searches its own group's boxes only, with that group's widest box as the window.
    """
    n, m = box_a.shape[0], box_b.shape[0]
    if n == 0 or m == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if not (isinstance(margin, np.ndarray) and margin.shape == (n,) and margin.dtype == np.float64):
        margin = np.broadcast_to(np.asarray(margin, dtype=np.float64), (n,))
    a_lo = box_a[:, 0] - margin
    a_hi = box_a[:, 2] + margin
    if n * m <= 4096:  # small: dense test is cheaper than sorting
        ok = ((a_lo[:, None] <= box_b[None, :, 2]) & (box_b[None, :, 0] <= a_hi[:, None])
              & ((box_a[:, 1] - margin)[:, None] <= box_b[None, :, 3])
              & (box_b[None, :, 1] <= (box_a[:, 3] + margin)[:, None]))
        if groups is not None:
            ok &= groups[0][:, None] == groups[1][None, :]
        i, j = np.nonzero(ok)
        return i.astype(np.int64), j.astype(np.int64)
    b_lo = box_b[:, 0]
    order = np.argsort(b_lo, kind="stable")
    if n + m > _GRID_MIN_BOXES and (groups is None or len(np.unique(groups[1])) <= 8):
        grid = _candidate_pairs_grid(box_a, box_b, margin, groups, order)
        if grid is not None:
            return grid
    bmin_sorted = b_lo[order]
    if groups is None:
        max_extent = float((box_b[:, 2] - b_lo).max())
        # b overlaps a in u  =>  b.umin in [a_lo - extent_b, a_hi]
        start = np.searchsorted(bmin_sorted, a_lo - max_extent, side="left")
        stop = np.searchsorted(bmin_sorted, a_hi, side="right")
    else:
        # the same windows, within a's group: b sorted by (group, umin) under an exact integer key
        # (group slot * (m + 1) + rank of umin); each group's widest box sets its own window
        n_keys, slot_b, slot_a = _group_slots(groups[0], groups[1])
        extent = np.zeros(n_keys + 1)
        np.maximum.at(extent, slot_b, box_b[:, 2] - b_lo)
        rank = np.empty(m, dtype=np.int64)
        rank[order] = np.arange(m)
        kb = slot_b * (m + 1) + rank
        order = np.argsort(kb, kind="stable")
        kb_sorted = kb[order]
        base = slot_a * (m + 1)
        lo_rank = np.searchsorted(bmin_sorted, a_lo - extent[slot_a], side="left")
        hi_rank = np.searchsorted(bmin_sorted, a_hi, side="right")
        start = np.searchsorted(kb_sorted, base + lo_rank, side="left")
        stop = np.maximum(np.searchsorted(kb_sorted, base + hi_rank, side="left"), start)
    counts = stop - start
    total = int(counts.sum())
    i = np.repeat(np.arange(n, dtype=np.int64), counts)
    offs = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    j = order[np.repeat(start, counts) + offs]
    mg = margin[i]
    ok = ((box_b[j, 2] >= box_a[i, 0] - mg) & (box_b[j, 0] <= box_a[i, 2] + mg)
          & (box_b[j, 3] >= box_a[i, 1] - mg) & (box_b[j, 1] <= box_a[i, 3] + mg))
    if groups is not None:
        ok &= groups[0][i] == groups[1][j]
    return i[ok], j[ok]


_GRID_MIN_BOXES = 1024  # the grid beyond this many boxes: a sweep visits a strip that grows with the scene
# (synthetic scale scenes: grid and sweep cost the same at ~600 boxes, the grid 2x less at ~2,000)


def _candidate_pairs_grid(box_a, box_b, margin, groups, order):
    """:func:`candidate_pairs` on a uniform grid (:func:`~trackkit.geometry.grid.window_pairs`): the
    same pairs in the same order (by row, then by ``box_b``'s ``umin``); None when the windows are
    too wide for a grid to pay (then the sweep runs)."""
    ext = (box_b[:, 2:4] - box_b[:, 0:2]).max(axis=0)
    lo = box_a[:, 0:2] - margin[:, None] - ext  # b's (umin, vmin) must lie in [lo, hi]
    hi = box_a[:, 2:4] + margin[:, None]
    span = np.maximum(hi.max(axis=0), box_b[:, 0:2].max(axis=0)) - np.minimum(lo.min(axis=0),
                                                                                 box_b[:, 0:2].min(axis=0))
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()) or float(np.max(hi - lo)) * 8.0 > float(span.min()):
        return None
    i, j = window_pairs(lo, hi, box_b[:, 0:2])
    mg = margin[i]
    ok = ((box_b[j, 2] >= box_a[i, 0] - mg) & (box_b[j, 0] <= box_a[i, 2] + mg)
          & (box_b[j, 3] >= box_a[i, 1] - mg) & (box_b[j, 1] <= box_a[i, 3] + mg))
    if groups is not None:
        ok &= groups[0][i] == groups[1][j]
    i, j = i[ok], j[ok]
    rank = np.empty(len(box_b), dtype=np.int64)
    rank[order] = np.arange(len(box_b))
    o = np.lexsort((rank[j], i))
    return i[o].astype(np.int64), j[o].astype(np.int64)


# Rows of the per-box table built by _features (coordinate-major: one contiguous row per quantity,
# so every kernel below works on whole rows and gathers pairs with one call per block).
_XY = slice(0, 8)      # BEV corners u0, v0, u1, v1, u2, v2, u3, v3 (a (4, 2, N) view)
_BOX = slice(8, 12)    # AABB of the corners: umin, vmin, umax, vmax
_CEN = slice(12, 14)   # corner mean: the per-pair origin of the clipping and hull kernels
_LO, _HI, _AREA, _VOL, _RIN = 14, 15, 16, 17, 18
_NF = 19
_PERM = {"camera": [0, 2, 1, 3, 3, 4, 4, 5, 6], "lidar": [0, 1, 2, 3, 3, 4, 4, 5, 6]}  # u, v, vertical, l, l, w, w, h, yaw


def _features(boxes: np.ndarray, frame: str) -> np.ndarray:
    """``(19, N)`` per-box table (rows above): corners, their AABB and mean, height interval, area,
    volume and inscribed radius ``min(l, w) / 2``.

    The corners, counter-clockwise, are ``centre + c dx - s dy, centre + s dx + c dy`` for the
    local corners ``(dx, dy) = (l/2, w/2), (-l/2, w/2), (-l/2, -w/2), (l/2, -w/2)``, written as
    sums of signed rows with the same rounding as that formula (multiplying by -1 is exact).
    """
    n = boxes.shape[0]
    bt = boxes.T[_PERM[frame]]  # (9, N), rows contiguous
    F = np.empty((_NF, n))
    X = F[_XY].reshape(4, 2, n)
    cs = np.empty((4, n))  # c, s, -s, c
    np.cos(-bt[8] if frame == "camera" else bt[8], out=cs[0])
    np.sin(-bt[8] if frame == "camera" else bt[8], out=cs[1])
    np.negative(cs[1], out=cs[2])
    cs[3] = cs[0]
    cs *= bt[3:7] / 2.0  # c l/2, s l/2, -s w/2, c w/2
    front, back = bt[0:2] + cs[0:2], bt[0:2] - cs[0:2]
    np.add(front, cs[2:4], out=X[0])
    np.add(back, cs[2:4], out=X[1])
    np.subtract(back, cs[2:4], out=X[2])
    np.subtract(front, cs[2:4], out=X[3])
    X.min(axis=0, out=F[8:10])
    X.max(axis=0, out=F[10:12])
    cen = F[_CEN]
    np.add(X[0], X[1], out=cen)
    cen += X[2]
    cen += X[3]
    cen /= 4.0
    if frame == "camera":
        np.subtract(bt[2], bt[7], out=F[_LO])
        F[_HI] = bt[2]
    else:
        h2 = bt[7] / 2.0
        np.subtract(bt[2], h2, out=F[_LO])
        np.add(bt[2], h2, out=F[_HI])
    np.multiply(bt[3], bt[5], out=F[_AREA])
    np.multiply(F[_AREA], bt[7], out=F[_VOL])
    np.minimum(bt[3], bt[5], out=F[_RIN])
    F[_RIN] /= 2.0
    return F


def _gather(F: np.ndarray, n: int, i: np.ndarray, j: np.ndarray, rows: slice = slice(None)) -> np.ndarray:
    """Columns ``[a[i] | b[j]]`` of a table over ``concat(a, b)`` (``a`` has ``n`` boxes): ``(rows, 2K)``."""
    return F[rows].take(np.concatenate([i, j + n]), axis=1)


def _rel_corners(G: np.ndarray, k: int) -> np.ndarray:
    """``S (9, 2, 2k)``: corners of gathered pairs relative to each pair's origin (the mean corner of
    its A quad), rows 0-3 (row 4 repeats row 0), and the edge vectors ``S[5:9] = S[1:5] - S[0:4]``.
    Axis 1 is u/v; the last axis is ``[A quads | B quads]``."""
    X = G[_XY].reshape(4, 2, 2 * k)
    o = G[_CEN, :k]
    S = np.empty((9, 2, 2 * k))
    np.subtract(X[..., :k], o, out=S[:4, :, :k])
    np.subtract(X[..., k:], o, out=S[:4, :, k:])
    S[4] = S[0]
    np.subtract(S[1:5], S[0:4], out=S[5:9])
    return S


_DIRECT_PAIRS = 25  # up to this many pairs, giou3d_candidates evaluates all of them (no bound tests)
_GATHER_MAX = 64  # up to this many pairs, operand blocks are built by one gather with a cached index
_SUB = 2048  # pairs per kernel call (bounds the memory of the (96 | 160, pairs) operand blocks)


@lru_cache(maxsize=32)
def _clip_index(k: int) -> np.ndarray:
    """Flat indices into ``S`` (:func:`_rel_corners`) of the :func:`_clip_operands` rows for ``k`` pairs."""
    n2 = 2 * k
    p = np.arange(n2)
    q = (p + k) % n2  # the other quad of the pair
    i = np.arange(4)[None, :, None]
    j = np.arange(4)[:, None, None]
    rows = [(i, 0, p), (i, 1, p), (5 + i, 1, p), (5 + i, 0, p),
            (5 + j, 1, q), (5 + j, 0, q), (5 + j, 0, q), (5 + j, 1, q), (j, 0, q), (j, 1, q)]
    return np.stack([np.broadcast_to((r * 2 + c) * n2 + cols, (4, 4, n2)) for r, c, cols in rows]).reshape(10, -1)


def _clip_operands(S: np.ndarray, k: int) -> np.ndarray:
    """``(10, 4 * 4 * 2k)`` rows over (edge j of Q, edge i of P, column): ``Pu_i, Pv_i, dv_i, du_i,
    ey_j, ex_j, ex_j, ey_j, Qu_j, Qv_j`` (``d`` edges of P, ``e`` of Q; Q is the pair's other quad)."""
    return S.reshape(-1).take(_clip_index(k))


def _seq_sum(x: np.ndarray) -> np.ndarray:
    """Sum over axis 0 of ``(R, C)``, always sequentially over the rows: NumPy reduces a strided axis
    row by row but sums a contiguous one (``C == 1``) pairwise, which rounds differently."""
    return np.add.reduce(x, axis=0) if x.shape[1] != 1 else np.cumsum(x[:, 0])[-1:]


_ONE_BITS = np.float64(1.0).view(np.int64)


def _clip_lengths(negc0: np.ndarray, slope: np.ndarray, tol: np.ndarray, same_way) -> np.ndarray:
    """Clipped parameter length ``(4 i, C)`` of each edge ``i`` of P in each column, from
    ``(4 j, 4 i, C)`` blocks over the edges ``j`` of Q (axis 0 is reduced).

    ``c(t) = cross(e_j, p_i(t) - q_j)``: ``negc0`` is ``-c(0)`` (overwritten), ``slope`` its slope;
    ``same_way(cols)`` gives ``dot(e_j, d_i) > 0`` (where a shared edge may count) for those
    columns. The lower / upper bounds ``t`` of the edges with ``slope > 0`` / ``< 0`` are selected
    by the sign bit (branch-free, the values ``np.where`` would give); the columns with a parallel
    edge pair (``|slope| <= tol``, or NaN) are redone with the tie rules.
    """
    odd = ~(np.abs(slope) > tol)
    n_odd = np.count_nonzero(odd)
    cols = odd.reshape(-1, odd.shape[-1]).any(axis=0).nonzero()[0] if n_odd else None
    if n_odd:  # keep the parallel columns' operands (the division below overwrites negc0)
        c_odd, s_odd, tol_odd = negc0[..., cols], slope[..., cols], tol[..., cols]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.divide(negc0, slope, out=negc0).view(np.int64)
    neg = np.right_shift(slope.view(np.int64), 63)  # all ones where slope < 0
    pos = np.invert(neg)  # slope > 0 (slope = +0 only in the columns redone below)
    lo = np.bitwise_and(t, pos).view(np.float64).max(axis=0)  # t where slope > 0, else +0.0
    hi = np.bitwise_and(t, neg, out=neg)
    hi |= np.bitwise_and(pos, _ONE_BITS, out=pos)  # t where slope < 0, else 1.0
    hi = hi.view(np.float64).min(axis=0)
    length = np.maximum(np.minimum(hi, 1.0) - np.maximum(lo, 0.0), 0.0)
    if n_odd:  # parallel or collinear edge pairs: the tie rules, on those columns only
        parallel = np.abs(s_odd) <= tol_odd
        with np.errstate(divide="ignore", invalid="ignore"):
            t = c_odd / s_odd
        collinear = parallel & (np.abs(c_odd) <= tol_odd)
        outside = ((collinear & ~same_way(cols)) | (parallel & (c_odd > 0) & ~collinear)).any(axis=0)
        lo = np.where((s_odd > 0) & ~parallel, t, 0.0).max(axis=0)
        hi = np.where((s_odd < 0) & ~parallel, t, 1.0).min(axis=0)
        length[..., cols] = np.where(outside, 0.0, np.maximum(np.minimum(hi, 1.0) - np.maximum(lo, 0.0), 0.0))
    return length


def _clip_area(S: np.ndarray, k: int) -> np.ndarray:
    """Intersection area of the ``k`` quad pairs of ``S`` (:func:`_rel_corners`).

    Every edge of quad ``P`` (one column) is clipped to the pair's other quad ``Q`` and the
    pieces' Green's-theorem terms are summed over both halves. Tie rule for an edge lying on an
    edge of ``Q``: counted when running the same way and from A (first half), never from B, so a
    shared boundary counts once. (``np.maximum(x, 0)`` is what ``np.clip(x, 0, None)`` calls.)
    Up to ``_GATHER_MAX`` pairs the operands come from one cached gather (fewest NumPy calls);
    above, :func:`_clip_half` broadcasts them, with the same operations on the same values.
    """
    if k > _GATHER_MAX:
        return _clip_views(S[..., :k], S[..., k:])
    g = _clip_operands(S, k)
    n4 = 8 * k  # one (edge i, column) block
    cross = g[0, :n4] * g[2, :n4] - g[1, :n4] * g[3, :n4]  # cross(p_i, d_i)
    np.subtract(g[0:2], g[8:10], out=g[0:2])
    m = g[0:4] * g[4:8]
    a = np.abs(g[2:6])  # |dv|, |du|, |ey|, |ex|
    elen = a[3] + a[2]
    tol = (1e-10 * elen) * ((elen + a[1]) + a[0])

    def same_way(cols):  # dot(e_j, d_i) > 0; edges from B never count a shared edge
        sw = ((g[5] * g[3] + g[4] * g[2]) > 0).reshape(4, 4, 2 * k)
        sw[..., k:] = False
        return sw[..., cols]

    blocks = (4, 4, 2 * k)  # (edge j of Q, edge i of P, column)
    length = _clip_lengths((m[0] - m[1]).reshape(blocks), (m[2] - m[3]).reshape(blocks), tol.reshape(blocks),
                           same_way)
    length *= cross.reshape(4, 2 * k)
    both = 0.5 * np.add.reduce(length, axis=0)  # sequential over the 4 edges
    return np.maximum(both[:k] + both[k:], 0.0)


def _clip_views(SA: np.ndarray, SB: np.ndarray) -> np.ndarray:
    """:func:`_clip_area` of the pairs of two ``(9, 2, K)`` :func:`_rel_corners` views (A quads, B
    quads), by :func:`_clip_half` per ``_SUB`` block (the views may be slices of a larger ``S``)."""
    k = SA.shape[-1]
    out = np.empty(k)
    for s in range(0, k, _SUB):
        e = min(s + _SUB, k)
        a, b = SA[..., s:e], SB[..., s:e]
        np.add(_clip_half(a, b, True), _clip_half(b, a, False), out=out[s:e])
    return np.maximum(out, 0.0, out=out)


def _clip_half(SP: np.ndarray, SQ: np.ndarray, from_a: bool) -> np.ndarray:
    """Half of :func:`_clip_area` for the pairs of two ``(9, 2, K)`` :func:`_rel_corners` views: the
    clipped Green's terms of P's edges, from ``(edge j of Q, edge i of P, pair)`` blocks built by
    broadcasting (no gathered operand rows). ``from_a``: P is the pair's A quad (shared edges count)."""
    du, dv = SP[None, 5:9, 0], SP[None, 5:9, 1]  # (1, 4 i, K)
    ex, ey = SQ[5:9, 0][:, None], SQ[5:9, 1][:, None]  # (4 j, 1, K)
    cross = SP[0:4, 0] * SP[5:9, 1] - SP[0:4, 1] * SP[5:9, 0]  # cross(p_i, d_i)
    c0 = np.subtract(SP[None, 0:4, 0], SQ[0:4, 0][:, None])  # p_i - q_j
    c1 = np.subtract(SP[None, 0:4, 1], SQ[0:4, 1][:, None])
    c0 *= ey
    c1 *= ex
    negc0 = np.subtract(c0, c1, out=c0)
    slope = dv * ex
    c1 = np.multiply(du, ey, out=c1)
    slope -= c1
    elen = np.abs(ex) + np.abs(ey)
    tol = elen + np.abs(du)
    tol += np.abs(dv)
    tol *= 1e-10 * elen

    def same_way(cols):
        if from_a:
            return (ex[..., cols] * du[..., cols] + ey[..., cols] * dv[..., cols]) > 0
        return np.zeros((4, 4, len(cols)), dtype=bool)

    length = _clip_lengths(negc0, slope, tol, same_way)
    length *= cross
    both = _seq_sum(length)
    both *= 0.5
    return both


def _hull_tables():
    """Candidate hull edges of two quads (points 0-3 of A, 4-7 of B) and the points to test.

    A hull edge is an edge of A with all of B on its left, an edge of B with all of A on its
    left, or a bridge between a vertex of A and one of B with both polygons on its left. For a
    convex polygon touching a line at one vertex, its two neighbours decide which side it is on,
    so a bridge needs only four tests. The bridge ``a -> 4 + b`` is edge ``8 + 2 (4 a + b)``.
    """
    nxt = lambda k: (k + 1) % 4
    prv = lambda k: (k + 3) % 4
    ends, tests = [], []
    for k in range(4):
        ends.append((k, nxt(k)))
        tests.append((4, 5, 6, 7))
        ends.append((4 + k, 4 + nxt(k)))
        tests.append((0, 1, 2, 3))
    for i in range(4):
        for j in range(4):
            nb = (prv(i), nxt(i), 4 + prv(j), 4 + nxt(j))
            ends.append((i, 4 + j))
            tests.append(nb)
            ends.append((4 + j, i))
            tests.append(nb)
    return np.array(ends), np.array(tests)


_HULL_ENDS, _HULL_TESTS = _hull_tables()
_NE = len(_HULL_ENDS)
# (row, point, coordinate) of the _hull_operands rows; points (4, 40) over (test, edge)
_HULL_ROWS = ((_HULL_ENDS[None, :, 1], 0), (_HULL_ENDS[None, :, 1], 1), (_HULL_TESTS.T, 1), (_HULL_TESTS.T, 0),
              (_HULL_ENDS[None, :, 0], 0), (_HULL_ENDS[None, :, 0], 1), (_HULL_ENDS[None, :, 0], 1),
              (_HULL_ENDS[None, :, 0], 0))


@lru_cache(maxsize=32)
def _hull_index(k: int) -> np.ndarray:
    """Flat indices into ``S`` (:func:`_rel_corners`) of the :func:`_hull_operands` rows for ``k`` pairs."""
    p = np.arange(k)
    out = [np.broadcast_to((((pt % 4) * 2 + c) * 2 * k + (pt >= 4) * k)[..., None] + p, (4, _NE, k))
           for pt, c in _HULL_ROWS]
    return np.stack(out).reshape(8, -1)


def _hull_operands(S: np.ndarray, k: int) -> np.ndarray:
    """``(8, 4 * 40 * k)`` rows over (test point, hull edge ``i -> j``, pair): ``x_j, y_j, y_t, x_t,
    x_i, y_i, y_i, x_i`` for the points of :func:`_hull_tables`."""
    if k <= _GATHER_MAX:
        return S.reshape(-1).take(_hull_index(k))
    pts = np.concatenate([S[0:4, :, :k], S[0:4, :, k:]])  # (8, 2, k): A's corners, then B's
    out = np.empty((8, 4, _NE, k))
    for r, (pt, c) in enumerate(_HULL_ROWS):
        out[r] = pts[pt, c]
    return out.reshape(8, -1)


def _hull_part(S: np.ndarray, k: int) -> np.ndarray:
    """Hull areas of ``k <= _SUB`` pairs (see :func:`_hull_area`)."""
    g = _hull_operands(S, k)
    n1 = _NE * k  # one (edge, pair) block
    contrib = g[4, :n1] * g[1, :n1] - g[5, :n1] * g[0, :n1]  # cross(p_i, p_j)
    # the starts of edges 0-7 are the 8 corners: scale = max |coordinate|
    scale = np.abs(g[4:6, :8 * k]).reshape(16, k).max(axis=0) + 1e-300
    np.subtract(g[0:4], g[4:8], out=g[0:4])  # p_j - p_i, p_t - p_i
    m = g[0:2] * g[2:4]
    cr = (m[0] - m[1]).reshape(4, _NE, k)  # cross(p_j - p_i, p_t - p_i)
    tol = 1e-12 * scale ** 2
    dvec = g[0:2, :n1].reshape(2, _NE, k)
    bridge = np.abs(dvec[:, 8::2])  # |p_b - p_a| for A corner a, B corner b: (2, 4 a + b, k)
    dup_ab = np.maximum(bridge[0], bridge[1]) <= 1e-9 * scale
    near = np.abs(cr) <= tol
    pos = (cr > 0.0).reshape(4, n1)  # where no |cr| <= tol, cr > tol is cr > 0
    edge = (pos[0] & pos[1] & pos[2] & pos[3]).reshape(_NE, k)  # every test point strictly left
    if np.count_nonzero(near) or np.count_nonzero(dup_ab):  # collinear points or shared corners: tie rules
        ties = near.reshape(4 * _NE, k).any(axis=0) | dup_ab.any(axis=0)  # the pairs that need them
        dd = np.square(dvec)
        dd = dd[0] + dd[1]
        dup = np.zeros((8, k), dtype=bool)
        dup[4:] = dup_ab.reshape(4, 4, k).any(axis=0)
        dot = (g[0] * g[3] + g[1] * g[2]).reshape(4, _NE, k)  # dot(p_j - p_i, p_t - p_i)
        within = (dot >= -tol) & (dot <= dd + tol)
        ok = (cr > tol) | (near & within) | dup[_HULL_TESTS.T]
        tie_edge = ok.all(axis=0) & (dd > tol) & ~dup[_HULL_ENDS[:, 0]] & ~dup[_HULL_ENDS[:, 1]]
        edge = np.where(ties, tie_edge, edge)
    contrib = np.where(edge, contrib.reshape(_NE, k), 0.0)
    if k == 1:  # a (40, 1) column is contiguous, where NumPy's sum is pairwise: keep it sequential
        return 0.5 * np.cumsum(contrib[:, 0])[-1:]
    return 0.5 * np.add.reduce(contrib, axis=0)  # sequential over the edges


def _hull_area(S: np.ndarray, k: int) -> np.ndarray:
    """Convex-hull area of the union of the ``k`` quad pairs of ``S`` (:func:`_rel_corners`).

    Sum of ``cross(p_i, p_j) / 2`` over the directed hull edges (see :func:`_hull_tables`).
    Degenerate configurations are resolved so each piece of the boundary counts once: a point
    on an edge's line must lie within the edge (so only maximal collinear edges count), and
    corners of B that coincide with corners of A are dropped (identical or touching boxes).
    These tie rules apply only to the pairs with such points. Up to ``_GATHER_MAX`` pairs:
    :func:`_hull_part` on one cached gather; above: :func:`_hull_pairs` per ``_SUB`` block.
    """
    if k <= _GATHER_MAX:
        return _hull_part(S, k)
    out = np.empty(k)
    for s in range(0, k, _SUB):
        e = min(s + _SUB, k)
        out[s:e] = _hull_pairs(S[..., s:e], S[..., k + s:k + e])
    return out


_PRV = [3, 0, 1, 2]  # the corner (and the edge) before corners 0-3
_WRAP = [3, 0, 1, 2, 3]  # corners prv(0), 0, 1, 2, 3
_NXT = [1, 2, 3, 0]  # the corner after corners 0-3


def _hull_pairs(SA: np.ndarray, SB: np.ndarray) -> np.ndarray:
    """:func:`_hull_part` for the pairs of two ``(9, 2, K)`` :func:`_rel_corners` views, bit for bit,
    from the 96 distinct cross products of the 160 tests (no gathered operand rows).

    Each test ``cross(p_j - p_i, p_t - p_i)`` of :func:`_hull_tables` is, exactly (IEEE negation and
    commutativity), plus or minus one of ``cross(u, D[a, b])`` for ``D[a, b] = B_b - A_a`` and ``u``
    an edge of A at or before ``a`` (X1, Y1) or of B at or before ``b`` (X2, V), or of
    ``cross(D[a, b], D[a, prv b])`` (Z) and ``cross(D[a, b], D[prv a, b])`` (W): A's edge ``a`` needs
    ``X1[a, :] > 0``, B's edge ``b`` ``X2[:, b] < 0``, the bridge ``a -> b`` ``Y1, Z > 0`` and
    ``X1, Z[a, nxt b] < 0``, the bridge ``b -> a`` ``W, X2 > 0`` and ``V, W[nxt a, b] < 0``. The
    edge sum runs in the table's order. Pairs that need the tie rules (a test within the
    tolerance, or coinciding corners) are handed to :func:`_hull_part`.
    """
    k = SA.shape[-1]
    A5, B5 = SA[_WRAP], SB[_WRAP]  # (5, 2, K)
    D = np.empty((2, 5, 5, k))  # D[c, 1 + a, 1 + b] = B_b - A_a (index 0: corner 3)
    np.subtract(B5[None, :, 0], A5[:, None, 0], out=D[0])
    np.subtract(B5[None, :, 1], A5[:, None, 1], out=D[1])
    dx, dy = D[0, 1:, 1:], D[1, 1:, 1:]  # (4 a, 4 b, K)
    X = np.empty((6, 4, 4, k))  # X1, X2, Y1, V, Z, W
    tmp = np.empty((4, 4, k))
    ea, eb, pa, pb = SA[5:9, :, None], SB[None, 5:9], SA[5 + np.array(_PRV), :, None], SB[None, 5 + np.array(_PRV)]
    for r, (ux, uy, vx, vy) in enumerate(((ea[:, 0], ea[:, 1], dx, dy), (eb[:, :, 0], eb[:, :, 1], dx, dy),
                                          (pa[:, 0], pa[:, 1], dx, dy), (pb[:, :, 0], pb[:, :, 1], dx, dy),
                                          (dx, dy, D[0, 1:, :-1], D[1, 1:, :-1]),
                                          (dx, dy, D[0, :-1, 1:], D[1, :-1, 1:]))):
        np.multiply(ux, vy, out=X[r])
        np.multiply(uy, vx, out=tmp)
        X[r] -= tmp
    corners = np.abs(np.concatenate([SA[0:4], SB[0:4]]))
    scale = corners.reshape(16, k).max(axis=0) + 1e-300
    near = np.abs(X).reshape(96, k).min(axis=0) <= 1e-12 * scale ** 2
    np.abs(dx, out=tmp)
    dup = np.maximum(tmp, np.abs(dy)).reshape(16, k).min(axis=0) <= 1e-9 * scale  # A and B share a corner
    x1, x2, y1, v, z, w = X > 0.0
    # contribution x mask (branch-free, unlike np.where): a non-edge adds a zero of either sign, which
    # changes no partial sum once a hull edge (cross > 0 about A's mean, inside the hull) has counted
    out = np.empty((_NE, k))
    nxt_a, nxt_b = SA[1:5], SB[1:5]
    np.multiply(SA[0:4, 0] * nxt_a[:, 1] - SA[0:4, 1] * nxt_a[:, 0], x1.all(axis=1), out=out[0:8:2])
    np.multiply(SB[0:4, 0] * nxt_b[:, 1] - SB[0:4, 1] * nxt_b[:, 0], ~x2.any(axis=0), out=out[1:8:2])
    c = SA[0:4, None, 0] * SB[None, 0:4, 1] - SA[0:4, None, 1] * SB[None, 0:4, 0]  # cross(A_a, B_b)
    bridges = out[8:].reshape(4, 4, 2, k)
    np.multiply(c, y1 & ~x1 & z & ~z[:, _NXT], out=bridges[:, :, 0])
    np.negative(c, out=c)
    np.multiply(c, w & ~w[_NXT] & ~v & x2, out=bridges[:, :, 1])
    area = _seq_sum(out)
    area *= 0.5
    ties = near | dup | ~(scale <= 1e150)  # and NaN or huge coordinates (inf x 0): the reference kernel
    if np.count_nonzero(ties):
        t = ties.nonzero()[0]
        area[t] = _hull_part(np.concatenate([SA.take(t, axis=-1), SB.take(t, axis=-1)], axis=-1), len(t))
    return area


def _prep(a, b, frame):
    a, b = _as_boxes(a), _as_boxes(b)
    _check_frame(frame)
    return a, b


def _intersection_table(F: np.ndarray, n: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """BEV intersection area of the pairs ``(i, j)`` of a :func:`_features` table over ``concat(a, b)``."""
    out = np.empty(len(i))
    step = _CHUNK // 2
    for s in range(0, len(i), step):
        G = _gather(F, n, i[s:s + step], j[s:s + step], slice(0, 14))
        k = G.shape[1] // 2
        out[s:s + k] = _clip_area(_rel_corners(G, k), k)
    return out


def bev_intersection_pairs(a, b, i, j, frame: Frame = "camera") -> np.ndarray:
    """BEV intersection area of the pairs ``(a[i], b[j])``."""
    a, b = _prep(a, b, frame)
    if len(i) == 0:
        return np.zeros(0)
    return _intersection_table(_features(np.concatenate([a, b]), frame), a.shape[0],
                               np.asarray(i, dtype=np.int64), np.asarray(j, dtype=np.int64))


def _bev_candidates(a, b, frame, groups=None):
    return candidate_pairs(bev_aabb(a, frame), bev_aabb(b, frame), groups=groups)


def bev_iou_matrix(a, b, frame: Frame = "camera") -> np.ndarray:
    """``(N, M)`` IoU of the rotated BEV footprints (0 where the union is 0)."""
    a, b = _prep(a, b, frame)
    out = np.zeros((a.shape[0], b.shape[0]))
    i, j = _bev_candidates(a, b, frame)
    if len(i):
        inter = bev_intersection_pairs(a, b, i, j, frame)
        union = a[i, 3] * a[i, 4] + b[j, 3] * b[j, 4] - inter
        out[i, j] = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    return out


def iou3d_pairs(a, b, frame: Frame = "camera", i=None, j=None, groups: tuple[np.ndarray, np.ndarray] | None = None):
    """3D IoU of candidate pairs: returns ``(i, j, iou)`` for pairs that overlap (sparse form).

    With ``i, j`` given, exactly those pairs are evaluated (zeros where they do not overlap);
    otherwise, with ``groups = (ga, gb)``, only pairs of the same group are searched.
    """
    a, b = _prep(a, b, frame)
    if i is None:
        i, j = _bev_candidates(a, b, frame, groups)
        given = False
    else:
        i = np.asarray(i, dtype=np.int64)
        j = np.asarray(j, dtype=np.int64)
        given = True
    if len(i) == 0:
        return i, j, np.zeros(0)
    n = a.shape[0]
    F = _features(np.concatenate([a, b]), frame)
    lo, hi = F[_LO], F[_HI]
    hov = np.clip(np.minimum(hi[i], hi[n + j]) - np.maximum(lo[i], lo[n + j]), 0.0, None)
    if not given:
        keep = hov > 0
        if np.count_nonzero(keep) < len(i):
            i, j, hov = i[keep], j[keep], hov[keep]
        if len(i) == 0:
            return i, j, np.zeros(0)
    inter = _intersection_table(F, n, i, j) * hov
    union = F[_VOL, i] + F[_VOL, n + j] - inter
    iou = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    return i, j, iou


def iou3d_matrix(a, b, frame: Frame = "camera") -> np.ndarray:
    """``(N, M)`` 3D IoU: BEV intersection area x height overlap over the union volume."""
    a, b = _prep(a, b, frame)
    out = np.zeros((a.shape[0], b.shape[0]))
    i, j, iou = iou3d_pairs(a, b, frame)
    out[i, j] = iou
    return out


def _giou_block(G: np.ndarray, k: int, ov: np.ndarray | None = None) -> np.ndarray:
    """3D GIoU of ``k`` gathered pairs ``G = [a[i] | b[j]]`` (:func:`_gather`); ``ov``: whether their
    AABBs overlap, if known."""
    if ov is None:
        box = G[_BOX]
        ov = (box[0:2, :k] <= box[2:4, k:]) & (box[0:2, k:] <= box[2:4, :k])
        ov = ov[0] & ov[1]
    return _giou_kernel(G[_LO:_HI + 1], G[_VOL], _rel_corners(G, k), k, ov)


def _pairs_direct(F: np.ndarray, n: int, i: np.ndarray, j: np.ndarray):
    """``(heights (2, 2k), volumes (2k,), S)`` of the pairs ``(i, j)`` straight from a
    :func:`_features` table: the corners are gathered into ``S`` (:func:`_rel_corners`, the same
    subtractions) and only the rows the kernel reads are gathered (large blocks: less copying than
    :func:`_gather` of every row)."""
    k = len(i)
    cols = np.concatenate([i, j + n])
    S = np.empty((9, 2, 2 * k))
    F[_XY].take(cols, axis=1, out=S[:4].reshape(8, 2 * k), mode="clip")  # (clip: unbuffered; indices valid)
    o = F[_CEN].take(i, axis=1)
    S[:4, :, :k] -= o
    S[:4, :, k:] -= o
    S[4] = S[0]
    np.subtract(S[1:5], S[0:4], out=S[5:9])
    hv = F[_LO:_VOL + 1].take(cols, axis=1)  # rows _LO, _HI, _AREA, _VOL
    return hv[0:2], hv[3], S


def _giou_kernel(h: np.ndarray, vol: np.ndarray, S: np.ndarray, k: int, ov: np.ndarray) -> np.ndarray:
    """3D GIoU of ``k`` pairs from their height intervals ``h (2, 2k)`` (rows lo, hi), volumes
    ``(2k,)`` and :func:`_rel_corners` array ``S``, columns ``[A | B]``; ``ov``: AABBs overlap."""
    lo_hi, hi_lo = np.minimum(h[:, :k], h[:, k:]), np.maximum(h[:, :k], h[:, k:])
    hov = lo_hi[1] - hi_lo[0]
    span = hi_lo[1] - lo_hi[0]
    box_ov, ov = ov, ov & (hov > 0)
    n_ov = np.count_nonzero(ov)
    if n_ov == k:
        inter = _clip_area(S, k) * hov
    elif n_ov == 0:
        inter = np.zeros(k)
    elif k <= 256:  # clipping every pair costs less than selecting
        inter = np.where(ov, _clip_area(S, k) * hov, 0.0)
    elif (p := np.count_nonzero(box_ov)) > _GATHER_MAX and np.count_nonzero(box_ov[:p]) == p:
        # the AABB-overlapping pairs come first (_giou_table): clip them on views of S (no copy)
        inter = np.zeros(k)
        inter[:p] = np.where(ov[:p], _clip_views(S[..., :p], S[..., k:k + p]) * hov[:p], 0.0)
    else:
        inter = np.zeros(k)
        inter[ov] = _clip_area(S.compress(np.concatenate([ov, ov]), axis=-1), n_ov) * hov[ov]  # C order (S[..., mask] is not)
    union = vol[:k] + vol[k:] - inter
    hull = _hull_area(S, k) * span
    if np.count_nonzero(union > 0) == k and np.count_nonzero(hull > 0) == k:  # the usual case: both divisions defined
        return inter / union - (hull - union) / hull
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
        return iou - np.where(hull > 0, (hull - union) / hull, 0.0)


def _giou_table(F: np.ndarray, n: int, i: np.ndarray, j: np.ndarray, ov: np.ndarray | None = None,
                overlap_first: bool = False) -> np.ndarray:
    """3D GIoU of the pairs ``(i, j)`` of a :func:`_features` table over ``concat(a, b)``; ``ov``:
    whether their AABBs overlap, if known (``overlap_first``: those pairs come first)."""
    step = _CHUNK // 2
    if ov is not None and not overlap_first and len(i) > 256 and np.count_nonzero(ov) < len(i):
        # the AABB-overlapping pairs first: the blocks clip them on views, without copying S (the
        # values do not depend on the layout); the results are put back in the pairs' order
        perm = np.concatenate([ov.nonzero()[0], (~ov).nonzero()[0]])
        out = np.empty(len(i))
        out[perm] = _giou_table(F, n, i[perm], j[perm], ov[perm], overlap_first=True)
        return out
    if ov is not None and len(i) > 256:  # large blocks: gather only what the kernel reads
        out = np.empty(len(i))
        for s in range(0, len(i), step):
            e = min(s + step, len(i))
            out[s:e] = _giou_kernel(*_pairs_direct(F, n, i[s:e], j[s:e]), e - s, ov[s:e])
        return out
    if len(i) <= step:
        return _giou_block(_gather(F, n, i, j), len(i), ov) if len(i) else np.zeros(0)
    out = np.empty(len(i))
    for s in range(0, len(i), step):
        G = _gather(F, n, i[s:s + step], j[s:s + step])
        out[s:s + G.shape[1] // 2] = _giou_block(G, G.shape[1] // 2, None if ov is None else ov[s:s + step])
    return out


def giou3d_pairs(a, b, i, j, frame: Frame = "camera") -> np.ndarray:
    """3D GIoU of the pairs ``(a[i], b[j])``: IoU minus the empty fraction of the enclosing volume."""
    a, b = _prep(a, b, frame)
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    if len(i) == 0:
        return np.zeros(0)
    return _giou_table(_features(np.concatenate([a, b]), frame), a.shape[0], i, j)


def giou3d_matrix(a, b, frame: Frame = "camera") -> np.ndarray:
    """``(N, M)`` 3D GIoU in ``[-1, 1]`` (convex-hull BEV area x enclosing height span)."""
    a, b = _prep(a, b, frame)
    n, m = a.shape[0], b.shape[0]
    if n == 0 or m == 0:
        return np.zeros((n, m))
    i, j = np.divmod(np.arange(n * m, dtype=np.int64), m)
    return giou3d_pairs(a, b, i, j, frame).reshape(n, m)


@lru_cache(maxsize=64)
def _all_pairs(n: int, m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row-major ``(i, j)`` of all ``n x m`` pairs and their :func:`_gather` columns."""
    i, j = np.divmod(np.arange(n * m, dtype=np.int64), m)
    return i, j, np.concatenate([i, j + n])


def _group_extremes(ga: np.ndarray, gb: np.ndarray, big: np.ndarray, small: np.ndarray):
    """Per row of ``a``: the largest ``big`` (values >= 0) and smallest ``small`` over the ``b`` rows
    of its group (``0`` / ``inf`` for a group with no ``b`` rows, so its GIoU bound distance is 0)."""
    n_keys, slot_b, slot_a = _group_slots(ga, gb)
    hi = np.zeros(n_keys + 1)
    lo = np.full(n_keys + 1, np.inf)
    np.maximum.at(hi, slot_b, big)
    np.minimum.at(lo, slot_b, small)
    return hi[slot_a], lo[slot_a]


def _giou_pairs_grid(fa: np.ndarray, fb: np.ndarray, margin: np.ndarray, den: np.ndarray, k: float,
                     groups: tuple[np.ndarray, np.ndarray] | None):
    """:func:`giou3d_candidates`' pairs ``(i, j, AABBs overlap)`` for large inputs, in
    :func:`candidate_pairs`' order; None when the windows are too wide for a grid.

    The same pairs as the sweep (AABB grown by ``margin``, then overlapping AABBs or the distance
    bound), found on a grid over the corner means with smaller windows: a kept pair either
    overlaps (means within the two AABB half-widths) or is close (within ``margin``, plus the
    bound's ``1e-12 / den`` slack), so each window is the larger of the two reaches, not their
    sum (~0.4x the area, ~2x fewer listed pairs), widened by ``1e-6`` for rounding.
    """
    m = fb.shape[1]
    cen_a, cen_b = fa[_CEN], fb[_CEN]
    half_b = (fb[10:12] - fb[8:10]).max(axis=1) / 2.0
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        reach = np.maximum((fa[10:12] - fa[8:10]) / 2.0 + half_b[:, None], margin + 1e-12 / den)
        reach *= 1.0 + 1e-6
        reach += 1e-6 * (1.0 + np.abs(cen_a))
        lo, hi = cen_a - reach, cen_a + reach
        span = np.maximum(hi.max(axis=1), cen_b.max(axis=1)) - np.minimum(lo.min(axis=1), cen_b.min(axis=1))
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()) or float(reach.max()) * 16.0 > float(span.min()):
        return None
    i, j = window_pairs(lo.T, hi.T, cen_b.T)
    inside = ((np.abs(cen_b[0, j] - cen_a[0, i]) <= reach[0, i])
              & (np.abs(cen_b[1, j] - cen_a[1, i]) <= reach[1, i])).nonzero()[0]
    i, j = i[inside], j[inside]
    if groups is not None:
        same = (groups[0][i] == groups[1][j]).nonzero()[0]
        i, j = i[same], j[same]
    ga, gb = fa[_BOX].take(i, axis=1), fb[_BOX].take(j, axis=1)
    mg = margin[i]
    # the tests of the sweep path, on the same values: grown AABBs overlap, then overlap or close
    ok = ((gb[2] >= ga[0] - mg) & (gb[0] <= ga[2] + mg) & (gb[3] >= ga[1] - mg) & (gb[1] <= ga[3] + mg))
    ov = ((ga[0] <= gb[2]) & (gb[0] <= ga[2]) & (ga[1] <= gb[3]) & (gb[1] <= ga[3]))
    far = (ok & ~ov).nonzero()[0]  # the distance bound decides these (the others are decided)
    ok &= ov
    if len(far):
        ia, jb = i[far], j[far]
        dc = np.square(fa[_CEN].take(ia, axis=1) - fb[_CEN].take(jb, axis=1))
        d = np.sqrt(dc[0] + dc[1])
        ok[far] = d * (fa[_RIN].take(ia) + fb[_RIN].take(jb)) <= k * (fa[_AREA].take(ia) + fb[_AREA].take(jb)) * (
            1 + 1e-9) + 1e-12
    keep = _chord_filter(fa, fb, i, j, k, ok.nonzero()[0], ov)
    i, j = i[keep], j[keep]
    rank = np.empty(m, dtype=np.int64)  # candidate_pairs' order: by row, then by b's umin (stable)
    rank[np.argsort(fb[8], kind="stable")] = np.arange(m)
    o = np.argsort(i * m + rank[j])  # keys are unique: any sort gives this order
    return i[o], j[o], ov[keep[o]]


def _chord_filter(fa: np.ndarray, fb: np.ndarray, i: np.ndarray, j: np.ndarray, k: float, keep: np.ndarray,
                  ov: np.ndarray) -> np.ndarray:
    """``keep`` (indices into the pairs ``(i, j)``) without the AABB-disjoint pairs (``~ov``) that the
    chord bound proves below the threshold (the large-input paths of :func:`giou3d_candidates`).

    The inscribed-radius bound there uses ``r = min(l, w) / 2`` for the half chord through a box's
    centre perpendicular to the centre line; the chord's true half length is
    ``h = min(l^2 / (2 |v . e_l|), w^2 / (2 |v . e_w|))`` (``v`` the unit normal of the centre line,
    ``e_l``, ``e_w`` the box's edge vectors), up to ``l / 2`` for boxes side by side. With
    ``d v . e = cross(D, e)`` for the centre offset ``D``: ``d (h_a + h_b) = d^2 (q_a + q_b) / 2``,
    ``q = min(|e_l|^2 / |cross(D, e_l)|, |e_w|^2 / |cross(D, e_w)|)``. A pair is dropped when that
    exceeds ``k (A_a + A_b)`` by a relative ``2e-9`` (rounding of the corners; the kernel's values
    differ from exact by ~1e-13), so every dropped pair's GIoU is below the threshold; the others
    keep their order. Non-finite or undefined bounds (coincident centres, degenerate boxes) keep the pair.
    """
    far = keep[~ov[keep]]
    if not len(far):
        return keep
    ia, jb = i[far], j[far]
    xa, xb = fa[_XY].take(ia, axis=1), fb[_XY].take(jb, axis=1)
    dc = fb[_CEN].take(jb, axis=1) - fa[_CEN].take(ia, axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        q = None
        for x in (xa, xb):
            el, ew = x[0:2] - x[2:4], x[0:2] - x[6:8]  # corner 0 - corner 1 (length l), corner 0 - corner 3 (w)
            ql = (el[0] * el[0] + el[1] * el[1]) / np.abs(dc[0] * el[1] - dc[1] * el[0])
            qw = (ew[0] * ew[0] + ew[1] * ew[1]) / np.abs(dc[0] * ew[1] - dc[1] * ew[0])
            q = np.minimum(ql, qw) if q is None else q + np.minimum(ql, qw)
        bound = (dc[0] * dc[0] + dc[1] * dc[1]) * q * 0.5
        drop = (bound * (1 - 1e-9) > k * (fa[_AREA].take(ia) + fb[_AREA].take(jb)) * (1 + 1e-9) + 1e-12) & (
            bound < np.inf)
    if not np.count_nonzero(drop):
        return keep
    out = np.ones(len(ov), dtype=bool)
    out[far[drop]] = False
    return keep[out[keep]]


def giou3d_candidates(a, b, threshold: float, frame: Frame = "camera",
                      groups: tuple[np.ndarray, np.ndarray] | None = None):
    """Sparse 3D GIoU: ``(i, j, giou)`` for every pair that can reach ``giou >= threshold``
    (with ``groups = (ga, gb)``: only pairs of the same group, e.g. class).

    Pairs left out provably have a lower GIoU. For BEV-disjoint boxes the GIoU is at most
    ``(A_a + A_b) / H - 1`` (volumes over the hull prism, both bounded with the taller height),
    and the hull area ``H >= d (r_a + r_b) + (A_a + A_b) / 2`` for centre distance ``d`` and
    inscribed radii ``r = min(l, w) / 2``: the hull holds the trapezoid between the two chords
    through the centres perpendicular to the centre line, and the far half of each box beyond
    its chord. So a pair is evaluated only if its AABBs overlap or
    ``d (r_a + r_b) <= (A_a + A_b) (1 / (1 + threshold) - 1 / 2)``; a sweep on AABBs grown by a
    per-box bound of that distance finds them without an N x M array (small inputs: one dense
    test; above ``_GRID_MIN_BOXES`` boxes a grid, :func:`_giou_pairs_grid`). Above 4096 pairs the
    AABB-disjoint candidates also pass the tighter chord bound of :func:`_chord_filter` (about a
    fifth fewer pairs to evaluate in crowds). Returned pairs may include some below ``threshold``.
    """
    a, b = _prep(a, b, frame)
    n, m = a.shape[0], b.shape[0]
    if n == 0 or m == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0)
    if threshold <= -1.0 or n * m <= _DIRECT_PAIRS:  # every pair (tiny inputs: cheaper than the bound's tests)
        i, j, _ = _all_pairs(n, m)
        if groups is not None:
            same = (groups[0][i] == groups[1][j]).nonzero()[0]
            i, j = i[same], j[same]
        return i, j, _giou_table(_features(np.concatenate([a, b]), frame), n, i, j)
    k = max(1.0 / (1.0 + threshold) - 0.5, 0.0)
    F = _features(np.concatenate([a, b]), frame)
    fa, fb = F[:, :n], F[:, n:]
    if groups is None:
        num, den = k * (fa[_AREA] + fb[_AREA].max()), fa[_RIN] + fb[_RIN].min()
    else:  # the bound per group: a's partners are only its own group's boxes
        big_b, small_b = _group_extremes(groups[0], groups[1], fb[_AREA], fb[_RIN])
        num, den = k * (fa[_AREA] + big_b), fa[_RIN] + small_b
    if np.count_nonzero(den > 0) == n and np.count_nonzero(np.isfinite(num)) == n:  # usual: no 0/0, no inf
        dmax = num / den
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            dmax = np.nan_to_num(num / den, nan=np.inf, posinf=np.inf)
    margin = np.minimum(dmax, 1e12)
    if n * m <= 4096:  # small: the same tests on all pairs, gathered in one call
        i, j, cols = _all_pairs(n, m)
        nm = n * m
        g = F[8:19].take(cols, axis=1)  # rows _BOX .. _RIN
        ga, gb = g[:, :nm], g[:, nm:]
        mg = margin[i]
        grown = (ga[0:2] - mg <= gb[2:4]) & (gb[0:2] <= ga[2:4] + mg)
        ov = (ga[0:2] <= gb[2:4]) & (gb[0:2] <= ga[2:4])
        ov = ov[0] & ov[1]
        dc = np.square(ga[4:6] - gb[4:6])
        close = np.sqrt(dc[0] + dc[1]) * (ga[10] + gb[10]) <= k * (ga[8] + gb[8]) * (1 + 1e-9) + 1e-12
        ok = grown[0] & grown[1] & (ov | close)
        if groups is not None:
            ok &= groups[0][i] == groups[1][j]
        keep = np.flatnonzero(ok)
        i, j = i[keep], j[keep]
        return i, j, _giou_table(F, n, i, j, ov[keep])
    found = None
    if n + m > _GRID_MIN_BOXES and (groups is None or len(np.unique(groups[1])) <= 8):
        found = _giou_pairs_grid(fa, fb, margin, den, k, groups)
    if found is not None:
        i, j, ov = found
        return i, j, _giou_table(F, n, i, j, ov)
    i, j = candidate_pairs(np.ascontiguousarray(fa[_BOX].T), np.ascontiguousarray(fb[_BOX].T), margin=margin,
                           groups=groups)
    if len(i):
        ga, gb = fa[8:19].take(i, axis=1), fb[8:19].take(j, axis=1)  # rows _BOX .. _RIN
        ov = ((ga[0] <= gb[2]) & (gb[0] <= ga[2]) & (ga[1] <= gb[3]) & (gb[1] <= ga[3]))
        dc = np.square(ga[4:6] - gb[4:6])
        d = np.sqrt(dc[0] + dc[1])
        keep = ov | (d * (ga[_RIN - 8] + gb[_RIN - 8]) <= k * (ga[_AREA - 8] + gb[_AREA - 8]) * (1 + 1e-9) + 1e-12)
        keep = _chord_filter(fa, fb, i, j, k, keep.nonzero()[0], ov)
        i, j, ov = i[keep], j[keep], ov[keep]
        return i, j, _giou_table(F, n, i, j, ov)
    return i, j, _giou_table(F, n, i, j)
