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
   10,000 x 10,000 call does not build a dense candidate mask).
2. The intersection area of two convex quads by edge clipping and Green's theorem: every edge of
   A is clipped to the part inside B (Cyrus–Beck, i.e. Sutherland–Hodgman's half-plane tests
   applied to one segment), every edge of B to the part inside A, and the area is
   ``1/2 sum cross(p0, p1)`` over the clipped pieces — the boundary of A∩B is exactly those
   pieces. Arrays are ``(K, 4, 4)`` for K candidate pairs. Shared (collinear) edges are counted
   once: an edge of A lying on an edge of B counts when both run the same way, never from B.
3. 3D IoU = BEV intersection area x height overlap / union volume (AB3DMOT's and the KITTI
   devkit's definition). 3D GIoU (Rezatofighi et al. 2019, in 3D as AB3DMOT uses it) divides by
   the enclosing volume: convex-hull area of the 8 BEV corners x the enclosing height span. The
   hull area is the sum of ``cross(p_i, p_j) / 2`` over directed hull edges ``i -> j`` (those
   with every other corner on the left), again vectorized over pairs.

Shapely is the reference for these functions in ``tests/test_boxes3d.py`` (hypothesis), not the
hot path.
"""
from __future__ import annotations

from typing import Literal

import numpy as np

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
# local BEV corners, counter-clockwise, in units of (l/2, w/2)
_LOCAL = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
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
    centre, theta = bev_params(b, frame)
    c, s = np.cos(theta), np.sin(theta)
    dx = _LOCAL[None, :, 0] * (b[:, 3:4] / 2.0)
    dy = _LOCAL[None, :, 1] * (b[:, 4:5] / 2.0)
    out = np.empty((b.shape[0], 4, 2))
    out[:, :, 0] = centre[:, 0:1] + c[:, None] * dx - s[:, None] * dy
    out[:, :, 1] = centre[:, 1:2] + s[:, None] * dx + c[:, None] * dy
    return out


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


def candidate_pairs(box_a: np.ndarray, box_b: np.ndarray, margin: float | np.ndarray = 0.0):
    """Index pairs ``(i, j)`` whose ``(umin, vmin, umax, vmax)`` boxes overlap (grown by ``margin``).

    Sort-and-sweep on ``umin``: cost ``O((N + M) log M + candidates)``, never an ``N x M`` array.
    ``margin`` may be a scalar or per-row ``(N,)`` growth of ``box_a``.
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
        i, j = np.nonzero(ok)
        return i.astype(np.int64), j.astype(np.int64)
    order = np.argsort(box_b[:, 0], kind="stable")
    bmin_sorted = box_b[order, 0]
    max_extent = float((box_b[:, 2] - box_b[:, 0]).max())
    # b overlaps a in u  =>  b.umin in [a_lo - extent_b, a_hi]
    start = np.searchsorted(bmin_sorted, a_lo - max_extent, side="left")
    stop = np.searchsorted(bmin_sorted, a_hi, side="right")
    counts = stop - start
    total = int(counts.sum())
    i = np.repeat(np.arange(n, dtype=np.int64), counts)
    offs = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(counts) - counts, counts)
    j = order[np.repeat(start, counts) + offs]
    mg = margin[i]
    ok = ((box_b[j, 2] >= box_a[i, 0] - mg) & (box_b[j, 0] <= box_a[i, 2] + mg)
          & (box_b[j, 3] >= box_a[i, 1] - mg) & (box_b[j, 1] <= box_a[i, 3] + mg))
    return i[ok], j[ok]


def _mean4(c: np.ndarray, keepdims: bool = False) -> np.ndarray:
    """Mean over axis 1 of ``(K, 4, 2)`` corners: exactly ``c.mean(axis=1)`` (sum / 4) without its overhead."""
    return np.add.reduce(c, axis=1, keepdims=keepdims) / 4.0


def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


_NEXT = np.array([1, 2, 3, 0])


def _clip_edges_area(P: np.ndarray, Q: np.ndarray, n_from_p: int) -> np.ndarray:
    """Green's-theorem contribution of the edges of ``P (K, 4, 2)`` that lie inside ``Q (K, 4, 2)``.

    Coordinates must already be relative to a per-pair origin. The first ``n_from_p`` rows come
    from A, the others from B, which selects the tie rule for edges lying on an edge of ``Q``:
    counted when running the same way (rows from A), never (rows from B), so a shared boundary
    is counted exactly once. (``np.maximum(x, 0)`` below is what ``np.clip(x, 0, None)`` calls.)
    """
    d = P[:, _NEXT] - P  # edge vectors of P (K, 4, 2)
    e = Q[:, _NEXT] - Q  # edge vectors of Q (K, 4, 2)
    ex, ey = e[:, None, :, 0], e[:, None, :, 1]
    dx, dy = d[:, :, None, 0], d[:, :, None, 1]
    # constraint c(t) = cross(e_j, p_i(t) - q_j) at t = 0, and its slope: (K, 4 edges P, 4 edges Q)
    c0 = ex * (P[:, :, None, 1] - Q[:, None, :, 1]) - ey * (P[:, :, None, 0] - Q[:, None, :, 0])
    slope = ex * dy - ey * dx
    elen = np.abs(ex) + np.abs(ey)
    tol = 1e-10 * elen * (elen + np.abs(dx) + np.abs(dy))
    parallel = np.abs(slope) <= tol
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -c0 / slope
    if parallel.any():  # parallel or collinear edge pairs: the tie rules
        collinear = parallel & (np.abs(c0) <= tol)
        from_p = np.arange(P.shape[0]) < n_from_p
        coll_out = collinear & ~(from_p[:, None, None] & ((ex * dx + ey * dy) > 0))
        outside = (coll_out | (parallel & (c0 < 0) & ~collinear)).any(axis=2)
        lo = np.where((slope > 0) & ~parallel, t, 0.0).max(axis=2)
        hi = np.where((slope < 0) & ~parallel, t, 1.0).min(axis=2)
        length = np.where(outside, 0.0, np.maximum(np.minimum(hi, 1.0) - np.maximum(lo, 0.0), 0.0))
    else:
        lo = np.where(slope > 0, t, 0.0).max(axis=2)
        hi = np.where(slope < 0, t, 1.0).min(axis=2)
        length = np.maximum(np.minimum(hi, 1.0) - np.maximum(lo, 0.0), 0.0)
    return 0.5 * (length * (P[..., 0] * d[..., 1] - P[..., 1] * d[..., 0])).sum(axis=1)


def _intersection_area(ca: np.ndarray, cb: np.ndarray) -> np.ndarray:
    """Area of the intersection of paired CCW quads ``ca, cb (K, 4, 2)``."""
    k = ca.shape[0]
    out = np.empty(k)
    for s in range(0, k, _CHUNK):
        A, B = ca[s:s + _CHUNK], cb[s:s + _CHUNK]
        n = A.shape[0]
        origin = _mean4(A, keepdims=True)
        P = np.concatenate([A, B]) - np.concatenate([origin, origin])
        Q = np.concatenate([P[n:], P[:n]])
        both = _clip_edges_area(P, Q, n)
        out[s:s + n] = np.maximum(both[:n] + both[n:], 0.0)
    return out


def _hull_tables():
    """Candidate hull edges of two quads (points 0-3 of A, 4-7 of B) and the points to test.

    A hull edge is an edge of A with all of B on its left, an edge of B with all of A on its
    left, or a bridge between a vertex of A and one of B with both polygons on its left. For a
    convex polygon touching a line at one vertex, its two neighbours decide which side it is on,
    so a bridge needs only four tests.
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


def _hull_area(ca: np.ndarray, cb: np.ndarray) -> np.ndarray:
    """Convex-hull area of the union of paired CCW quads ``ca, cb (K, 4, 2)``.

    Sum of ``cross(p_i, p_j) / 2`` over the directed hull edges (see :func:`_hull_tables`).
    Degenerate configurations are resolved so each piece of the boundary counts once: a point
    on an edge's line must lie within the edge (so only maximal collinear edges count), and
    corners of B that coincide with corners of A are dropped (identical or touching boxes).
    """
    K = ca.shape[0]
    out = np.empty(K)
    ii, jj = _HULL_ENDS[:, 0], _HULL_ENDS[:, 1]
    step = _CHUNK // 2
    for s in range(0, K, step):
        p = np.concatenate([ca[s:s + step], cb[s:s + step]], axis=1)
        p = p - _mean4(p[:, :4], keepdims=True)
        scale = np.abs(p).max(axis=(1, 2)) + 1e-300
        tol = (1e-12 * scale ** 2)[:, None, None]
        dup_b = (np.abs(p[:, 4:, None, :] - p[:, None, :4, :]).max(-1)
                 <= 1e-9 * scale[:, None, None]).any(axis=2)
        pi, pj = p[:, ii], p[:, jj]  # (k, E, 2)
        dvec = pj - pi
        rel = p[:, _HULL_TESTS] - pi[:, :, None, :]  # (k, E, 4, 2)
        cr = dvec[:, :, None, 0] * rel[..., 1] - dvec[:, :, None, 1] * rel[..., 0]
        near = np.abs(cr) <= tol
        if near.any() or dup_b.any():  # collinear points or shared corners: the tie rules
            dd = (dvec ** 2).sum(-1)
            dup = np.zeros(p.shape[:2], dtype=bool)
            dup[:, 4:] = dup_b
            dot = dvec[:, :, None, 0] * rel[..., 0] + dvec[:, :, None, 1] * rel[..., 1]
            within = (dot >= -tol) & (dot <= dd[..., None] + tol)
            ok = (cr > tol) | (near & within) | dup[:, _HULL_TESTS]
            edge = ok.all(axis=2) & (dd > tol[:, :, 0]) & ~dup[:, ii] & ~dup[:, jj]
        else:
            edge = (cr > tol).all(axis=2)
        contrib = pi[..., 0] * pj[..., 1] - pi[..., 1] * pj[..., 0]
        out[s:s + step] = 0.5 * np.where(edge, contrib, 0.0).sum(axis=1)
    return out


def _prep(a, b, frame):
    a, b = _as_boxes(a), _as_boxes(b)
    _check_frame(frame)
    return a, b


def bev_intersection_pairs(a, b, i, j, frame: Frame = "camera") -> np.ndarray:
    """BEV intersection area of the pairs ``(a[i], b[j])``."""
    a, b = _prep(a, b, frame)
    if len(i) == 0:
        return np.zeros(0)
    return _intersection_area(bev_corners(a[i], frame), bev_corners(b[j], frame))


def _height_overlap(a, b, i, j, frame):
    alo, ahi = height_interval(a, frame)
    blo, bhi = height_interval(b, frame)
    return np.clip(np.minimum(ahi[i], bhi[j]) - np.maximum(alo[i], blo[j]), 0.0, None)


def _bev_candidates(a, b, frame):
    return candidate_pairs(bev_aabb(a, frame), bev_aabb(b, frame))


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


def iou3d_pairs(a, b, frame: Frame = "camera", i=None, j=None):
    """3D IoU of candidate pairs: returns ``(i, j, iou)`` for pairs that overlap (sparse form).

    With ``i, j`` given, exactly those pairs are evaluated (zeros where they do not overlap).
    """
    a, b = _prep(a, b, frame)
    if i is None:
        i, j = _bev_candidates(a, b, frame)
        hov = _height_overlap(a, b, i, j, frame)
        keep = hov > 0
        i, j, hov = i[keep], j[keep], hov[keep]
    else:
        i = np.asarray(i, dtype=np.int64)
        j = np.asarray(j, dtype=np.int64)
        hov = _height_overlap(a, b, i, j, frame)
    if len(i) == 0:
        return i, j, np.zeros(0)
    inter = bev_intersection_pairs(a, b, i, j, frame) * hov
    union = box_volume(a)[i] + box_volume(b)[j] - inter
    iou = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    return i, j, iou


def iou3d_matrix(a, b, frame: Frame = "camera") -> np.ndarray:
    """``(N, M)`` 3D IoU: BEV intersection area x height overlap over the union volume."""
    a, b = _prep(a, b, frame)
    out = np.zeros((a.shape[0], b.shape[0]))
    i, j, iou = iou3d_pairs(a, b, frame)
    out[i, j] = iou
    return out


class _Geom:
    """Per-box quantities computed once and shared by the pair functions."""

    __slots__ = ("aabb", "area", "centre", "corners", "hi", "lo", "rin", "vol")

    def __init__(self, boxes: np.ndarray, frame: str) -> None:
        self.corners = bev_corners(boxes, frame)  # type: ignore[arg-type]
        self.aabb = np.concatenate([self.corners.min(axis=1), self.corners.max(axis=1)], axis=1)
        self.lo, self.hi = height_interval(boxes, frame)  # type: ignore[arg-type]
        self.area = boxes[:, 3] * boxes[:, 4]
        self.vol = self.area * boxes[:, 5]
        self.centre = _mean4(self.corners)
        self.rin = np.minimum(boxes[:, 3], boxes[:, 4]) / 2.0

    @classmethod
    def pair(cls, a: np.ndarray, b: np.ndarray, frame: str) -> tuple[_Geom, _Geom]:
        """``(_Geom(a), _Geom(b))`` computed in one pass over both sets (every quantity is per
        box, so the values are the ones of two separate passes; half the NumPy calls)."""
        both = cls(np.concatenate([a, b]), frame)
        n = a.shape[0]
        ga, gb = cls.__new__(cls), cls.__new__(cls)
        for name in cls.__slots__:
            v = getattr(both, name)
            setattr(ga, name, v[:n])
            setattr(gb, name, v[n:])
        return ga, gb


def _giou_geom(ga: _Geom, gb: _Geom, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    if len(i) == 0:
        return np.zeros(0)
    ca, cb = ga.corners[i], gb.corners[j]
    ahi, bhi, alo, blo = ga.hi[i], gb.hi[j], ga.lo[i], gb.lo[j]
    hov = np.minimum(ahi, bhi) - np.maximum(alo, blo)
    span = np.maximum(ahi, bhi) - np.minimum(alo, blo)
    aa, ba = ga.aabb[i], gb.aabb[j]
    ov = ((aa[:, 0] <= ba[:, 2]) & (ba[:, 0] <= aa[:, 2]) & (aa[:, 1] <= ba[:, 3])
          & (ba[:, 1] <= aa[:, 3]) & (hov > 0))
    if ov.all():
        inter = _intersection_area(ca, cb) * hov
    else:
        inter = np.zeros(len(i))
        if ov.any():
            inter[ov] = _intersection_area(ca[ov], cb[ov]) * hov[ov]
    union = ga.vol[i] + gb.vol[j] - inter
    hull = _hull_area(ca, cb) * span
    if union.min() > 0 and hull.min() > 0:  # the usual case: both divisions defined
        return inter / union - (hull - union) / hull
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0, inter / union, 0.0)
        return iou - np.where(hull > 0, (hull - union) / hull, 0.0)


def giou3d_pairs(a, b, i, j, frame: Frame = "camera") -> np.ndarray:
    """3D GIoU of the pairs ``(a[i], b[j])``: IoU minus the empty fraction of the enclosing volume."""
    a, b = _prep(a, b, frame)
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    if len(i) == 0:
        return np.zeros(0)
    return _giou_geom(_Geom(a, frame), _Geom(b, frame), i, j)


def giou3d_matrix(a, b, frame: Frame = "camera") -> np.ndarray:
    """``(N, M)`` 3D GIoU in ``[-1, 1]`` (convex-hull BEV area x enclosing height span)."""
    a, b = _prep(a, b, frame)
    n, m = a.shape[0], b.shape[0]
    if n == 0 or m == 0:
        return np.zeros((n, m))
    i, j = np.divmod(np.arange(n * m, dtype=np.int64), m)
    return giou3d_pairs(a, b, i, j, frame).reshape(n, m)


def giou3d_candidates(a, b, threshold: float, frame: Frame = "camera"):
    """Sparse 3D GIoU: ``(i, j, giou)`` for every pair that can reach ``giou >= threshold``.

    Pairs left out provably have a lower GIoU. For BEV-disjoint boxes the GIoU is at most
    ``(A_a + A_b) / H - 1`` (volumes over the hull prism, both bounded with the taller height),
    and the hull area ``H >= d (r_a + r_b) + (A_a + A_b) / 2`` for centre distance ``d`` and
    inscribed radii ``r = min(l, w) / 2``: the hull holds the trapezoid between the two chords
    through the centres perpendicular to the centre line, and the far half of each box beyond
    its chord. So a pair is evaluated only if its AABBs overlap or
    ``d (r_a + r_b) <= (A_a + A_b) (1 / (1 + threshold) - 1 / 2)``; a sweep on AABBs grown by a
    per-box bound of that distance finds them without an N x M array. Returned pairs may include
    some below ``threshold``.
    """
    a, b = _prep(a, b, frame)
    n, m = a.shape[0], b.shape[0]
    if n == 0 or m == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0)
    if threshold <= -1.0:
        i, j = np.divmod(np.arange(n * m, dtype=np.int64), m)
        return i, j, giou3d_pairs(a, b, i, j, frame)
    k = max(1.0 / (1.0 + threshold) - 0.5, 0.0)
    ga, gb = _Geom.pair(a, b, frame)
    num, den = k * (ga.area + gb.area.max()), ga.rin + gb.rin.min()
    if den.min() > 0 and np.isfinite(num).all():  # the usual case: no 0/0, no inf to map
        dmax = num / den
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            dmax = np.nan_to_num(num / den, nan=np.inf, posinf=np.inf)
    box_a, box_b = ga.aabb, gb.aabb
    i, j = candidate_pairs(box_a, box_b, margin=np.minimum(dmax, 1e12))
    if len(i):
        aa, bb = box_a[i], box_b[j]
        ov = ((aa[:, 0] <= bb[:, 2]) & (bb[:, 0] <= aa[:, 2]) & (aa[:, 1] <= bb[:, 3]) & (bb[:, 1] <= aa[:, 3]))
        d = np.sqrt(np.add.reduce((ga.centre[i] - gb.centre[j]) ** 2, axis=1))
        keep = ov | (d * (ga.rin[i] + gb.rin[j]) <= k * (ga.area[i] + gb.area[j]) * (1 + 1e-9) + 1e-12)
        i, j = i[keep], j[keep]
    return i, j, _giou_geom(ga, gb, i, j)
