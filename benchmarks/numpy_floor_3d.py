#!/usr/bin/env python
"""How fast can lmot3d's KITTI Car frame be in NumPy at all? A lower-bound study, not a tracker.

The 3D analogue of ``numpy_floor.py``. ``FusedLMOT3D`` below is ``trackkit``'s ``lmot3d`` with
the Car preset (:meth:`trackkit.trackers.lmot3d.LMOT3DConfig.kitti`) written as one class with the
fewest NumPy calls we could manage: one field-major float table per tracker (state, block-diagonal
covariance, time since update, score and id as rows), no configuration objects, no composition,
no ``Detections``/``Tracks`` objects (each frame's detections are pre-extracted, outside the timed
region, into one ``(8, N)`` array ``x, z, y, yaw, l, w, h, score``). Per frame: predict (block
covariance), the candidate pairs (a dense test of the provable GIoU bound of
:func:`trackkit.geometry.boxes3d.giou3d_candidates`; all pairs up to 24), their 3D GIoU, the
two-stage score cascade (score >= 0 first, GIoU >= -0.2 in both stages, :func:`~trackkit.association.sparse.match_sparse`'s
rules: pairs without rivals taken directly, else distinct minima, else JV with the cost limit),
the Kalman update with AB3DMOT's orientation correction, birth of the confident leftovers,
deletion after 8 missed frames and the report (tracks matched this frame or missed once; every
track on the first frame). Decisions over a handful of pairs (cascade bookkeeping, the rare
orientation flip, which tracks to delete or report) run on Python lists, whose floats are the
same IEEE doubles; the arithmetic on arrays is NumPy. Its output equals ``trackkit``'s ``lmot3d``
Car output frame by frame (checked here on every sequence measured), so its time estimates the
floor that any pure-NumPy lmot3d pays per frame on this machine.

The 3D GIoU (``--giou``):

* ``fused`` (default) — :func:`giou_pairs`, a kernel written for this study: relative poses as
  complex numbers, the BEV intersection by Liang-Barsky clipping of each rectangle's edges to the
  other (fractions of edges, Green's theorem), the convex hull from the edges of each box with the
  other box on their inner side plus the corner-to-corner bridges whose four neighbour corners lie
  on their left. About 95 NumPy calls (views and reshapes included) for all pairs of a frame; the
  library's ``_features`` + ``_giou_block`` take ~140 and ~90 slicings more. A different formula from the library's, equal to
  ~1e-15: outputs are compared with a tolerance of 1e-9 (and reported bit-identical when they are).
  Degenerate pairs (a corner of one box exactly on an edge line of the other: identical or
  touching boxes with equal yaw) are recomputed with the library kernel.
* ``library`` — trackkit's own kernels (``boxes3d._features``, ``_all_pairs``, ``_giou_block``); the
  outputs are then bit-identical.

    python benchmarks/numpy_floor_3d.py [--data ROOT] [--seqs A,B] [--classes Car] [--repeat 3]
        [--giou fused|library] [--stages] [--kernels] [--json OUT]

``--json`` records: ``{tracker, class, us_per_frame, fps, frames}`` for ``numpy-floor.lmot3d`` and
``trackkit.lmot3d`` (same process, interleaved passes, process CPU clock, best pass). ``--stages``
also prints where the floor's time goes (an instrumented extra pass; its total is a little higher).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import lap
import numpy as np

import trackkit.geometry.boxes3d as g3
from trackkit.errors import InputError
from trackkit.io.kitti import kitti_sequences
from trackkit.paths import data_root
from trackkit.trackers.lmot3d import LMOT3DConfig
from trackkit.trackers.run3d import kitti_sequence_frames, make_tracker_3d

_PI, _TWO_PI, _HALF_PI, _3HALF_PI = np.pi, 2.0 * np.pi, np.pi / 2, 3 * np.pi / 2
# Table rows: 0-9 state x, z, y, yaw, l, w, h, vx, vz, vy (positions in the BEV-first order of the
# input); 10-16 measured variances, 17-19 position/velocity covariances, 20-22 velocity variances
# (BlockBox3DModel's block form); 23 time since update; 24 score; 25 id.
_TSU, _SCORE, _ID, _ROWS = 23, 24, 25, 26
_Q = np.array([1.0] * 7 + [0.0] * 3 + [0.01] * 3 + [1.0])[:, None]  # predict: + Q on rows 10-22, + 1 frame on 23
_NEW = np.zeros((_ROWS, 1))  # a new track: P0 = 10 on the measured, 10 * 1000 on the velocity variances
_NEW[10:17] = 10.0
_NEW[20:23] = 10000.0
_OUT = [0, 2, 1, 4, 5, 6, 3, _ID, _SCORE]  # report rows: x, y, z, l, w, h, yaw, id, score
_K10 = [0, 1, 2, 3, 4, 5, 6, 0, 1, 2]  # gain rows: 7 measured states, then the 3 velocities
_IN = [0, 2, 1, 6, 3, 4, 5]  # (N, 7) x, y, z, l, w, h, yaw -> x, z, y, yaw, l, w, h
_LIB = [0, 2, 1, 4, 5, 6, 3]  # x, z, y, yaw, l, w, h -> the library's x, y, z, l, w, h, yaw

# -- the fused 3D GIoU ----------------------------------------------------------------------------
# corners (+,+), (+,-), (-,-), (-,+) in (L, W) signs, then the edge midpoints +W, -W (the L edges), +L, -L
_S6 = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1], [0, 1], [0, -1], [1, 0], [-1, 0]], dtype=complex)
_S2F = _S6[:4, None, :].real.copy()  # corner signs for (half length, half width) float pairs
_C2 = np.array([[0.5], [0.5j]])  # (l, w) -> half axes (l/2, i w/2)
_SGN = np.array([[-0.25, 0.25], [0.25, -0.25]])[:, :, None]  # Green's terms of the 4 edges, halved
_HH = np.array([[0.0], [1.0]])  # y - (0, 1) h: bottom and top of the box (camera y points down)
_SQ = np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]])  # bridge tests (-tau, sigma) per corner
_sq_cache: dict[int, np.ndarray] = {}
_DIRECT = 24  # up to this many track x detection pairs, all are evaluated (the bound test costs more)


def _bridge_signs(k: int) -> np.ndarray:
    s = _sq_cache.get(k)
    if s is None:
        s = np.empty((1, 4, 2 * k, 2))
        s[0, :, :k] = -_SQ[:, None, :]
        s[0, :, k:] = _SQ[:, None, :]
        _sq_cache[k] = s
    return s


def giou_pairs(bt: np.ndarray, m: int, i: np.ndarray, j: np.ndarray,
               cols: np.ndarray | None = None) -> tuple[np.ndarray | None, bool]:
    """3D GIoU (KITTI camera frame) of boxes ``bt[i]`` and ``bt[m + j]``; ``bt`` is ``(N, 7)`` rows
    ``x, z, y, yaw, l, w, h``; ``cols`` (optional) is ``concat(i, m + j, m + j, i)``, the gathered rows.
    Returns ``(giou, False)``, or ``(None, True)`` when some corner lies on (within 1e-9 of) an edge
    line of the other box, where the sign tests below are ambiguous (the caller then uses the library).

    Columns ``[P | Q]`` hold each pair twice, ``(P, Q) = (a, b)`` and ``(b, a)``; everything is
    computed for P in Q's frame (Q axis-aligned at the origin): P's centre ``c``, half axes ``L, W``
    (complex), corners. Intersection: each edge of P, ``O + s D`` for ``s in [-1, 1]``, is clipped
    to Q's box (Liang-Barsky) and the kept fraction enters Green's theorem, ``area = sum of
    cross(p0, p1) / 2`` over the pieces (the ``(a, b)`` and ``(b, a)`` halves give the edges of both
    boxes). Hull: an edge of Q is a hull edge when P's bounding box in Q's frame lies on its inner
    side; a bridge ``a_i -> b_j`` when the two neighbours of each end lie on its left, which in each
    box's own frame is a sign test of the two coordinates of ``b_j - a_i``; then Green's theorem
    over the hull edges. GIoU = IoU - (hull prism - union) / hull prism, as AB3DMOT.
    """
    k = i.shape[0]
    k2 = 2 * k
    G = bt.take(np.concatenate((i, j + m, j + m, i)) if cols is None else cols, axis=0)  # (4k, 7)
    e = np.empty(2 * k2, dtype=complex)
    np.cos(G[:, 3], out=e.real)
    np.sin(G[:, 3], out=e.imag)  # exp(i yaw); the BEV (x, z) angle is -yaw
    eq = e[k2:]
    om = e[:k2].conj() * eq  # P's orientation in Q's frame
    z = G[:, 0:2].view(complex)[:, 0]  # x + i z
    c = (z[:k2] - z[k2:]) * eq
    LW = np.multiply(_C2, G[:k2, 4:6].T, order="C") * om  # P's half axes in Q's frame
    hq = G[k2:, 4:6] * 0.5  # Q's half sizes (k2, 2)
    Qc = (hq * _S2F).view(complex)[..., 0]  # Q's corners (4, k2)
    PO = _S6 @ LW + c  # P's corners and edge midpoints in Q's frame (8, k2)
    Pc = PO[:4]
    H2 = G[:, 2] - _HH * G[:, 6]
    a, b = H2[:, :k], H2[:, k2:k2 + k]
    mn, mx = np.minimum(a, b), np.maximum(a, b)
    hov = mn[0] - mx[1]
    span = mx[0] - mn[1]
    ar = G[:, 4] * G[:, 5]
    vol = ar * G[:, 6]
    # BEV intersection
    O = PO[4:].view(float).reshape(2, 2, k2, 2)  # edge midpoints: L edges at +-W, W edges at +-L
    Df = LW.view(float).reshape(2, 1, k2, 2)  # their half lengths (directions)
    ninv = np.divide(-1.0, Df + 1e-300)  # (an edge parallel to an axis: a huge finite slope, no 0/0)
    na = O * ninv
    b0 = np.abs(hq * ninv)
    lo = na - b0
    hi = na + b0
    enter = np.maximum(np.maximum(lo[..., 0], lo[..., 1]), -1.0)
    leave = np.minimum(np.minimum(hi[..., 0], hi[..., 1]), 1.0)
    frac = np.maximum(leave - enter, 0.0)  # 2 x the kept fraction of each edge
    XX = (c.conj() * LW).imag  # cross(c, L), cross(c, W)
    coef = _SGN * XX[:, None, :] + ar[:k2] * 0.125
    inter = (frac * coef).reshape(8, k).sum(axis=0)
    # hull (in a's frame, origin a's centre)
    cf = c.view(float).reshape(k2, 2)
    ab = np.abs(Df)
    U = ab[0, 0] + ab[1, 0] - hq
    E = np.empty((2, k2, 2))
    np.less_equal(cf, -U, out=E[0])  # Q's right / top edge is a hull edge
    np.greater_equal(cf, U, out=E[1])  # left / bottom
    Es = E[0] + E[1]
    Ed = E[0] - E[1]
    edges = (Es[:, 0] + Es[:, 1]) * ar[k2:] * 0.25
    Z = (Pc[:, None] - Qc[None, :]).view(float).reshape(4, 4, k2, 2) * _bridge_signs(k)
    if not np.abs(Z).min() > 1e-9:
        return None, True
    zmin = np.minimum(Z[..., 0], Z[..., 1])
    zmax = np.maximum(Z[..., 0], Z[..., 1])
    mnb = np.minimum(zmin[:, :, :k].transpose(1, 0, 2), zmin[:, :, k:])  # [j, i]
    mxb = np.maximum(zmax[:, :, :k].transpose(1, 0, 2), zmax[:, :, k:])
    wgt = np.sign(mnb) + np.sign(mxb)  # 2: bridge a_i -> b_j, -2: b_j -> a_i, 0: none
    cb = Z[:, :, k:] * hq[k:, ::-1]
    bridges = ((cb[..., 0] + cb[..., 1]) * wgt).reshape(16, k).sum(axis=0)
    hull = (edges[:k] + edges[k:] + bridges * 0.25) + (Ed[:k, 0] * XX[1, k:] - Ed[:k, 1] * XX[0, k:])
    inter3 = inter * np.maximum(hov, 0.0)
    union = vol[:k] + vol[k2:k2 + k] - inter3
    hull3 = hull * span
    return inter3 / union - (hull3 - union) / hull3, False


def giou_library(bt: np.ndarray, m: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """The same values from trackkit's kernels (bit-identical to ``lmot3d``'s)."""
    F = g3._features(bt[:, _LIB], "camera")
    return g3._giou_block(F.take(np.concatenate((i, j + m)), axis=1), i.shape[0])


_pairs_cache: dict[tuple[int, int], tuple] = {}


def _all_pairs(m: int, n: int):
    """``(i, j, gathered rows for giou_pairs, i as a list, j as a list)`` of all ``m x n`` pairs (cached)."""
    p = _pairs_cache.get((m, n))
    if p is None:
        i, j = np.divmod(np.arange(m * n, dtype=np.int64), n)
        p = _pairs_cache[(m, n)] = (i, j, np.concatenate((i, j + m, j + m, i)), i.tolist(), j.tolist())
    return p


def _distinct_minima(block: list):
    """:func:`trackkit.association.matching._distinct_minima` on ``(row, col, giou)`` pairs: each row's
    cheapest column (lowest column on ties) if all distinct, else each column's cheapest row, else None."""
    for a, b in ((0, 1), (1, 0)):
        best: dict = {}
        for p in sorted(block, key=lambda q: (q[a], q[b])):  # (the lowest index wins a tie, as argmin)
            k = p[a]
            if k not in best or 1.0 - p[2] < 1.0 - best[k][2]:
                best[k] = p
        other = [p[b] for p in best.values()]
        if len(set(other)) == len(other):
            return [(p[0], p[1]) for p in best.values()]
    return None


class FusedLMOT3D:
    """lmot3d with the KITTI Car preset in one class; see the module docstring."""

    def __init__(self, class_name: str = "Car", giou: str = "fused", stages: dict | None = None) -> None:
        cfg = LMOT3DConfig.kitti(class_name)
        if (cfg.metric, cfg.matcher, cfg.frame) != ("giou3d", "jv", "camera") or cfg.min_hits > 1 \
                or np.isfinite(cfg.low_score) or cfg.threshold_high != cfg.threshold_low:
            raise InputError(f"the fused floor covers lmot3d's Car preset only (3D GIoU, JV, min_hits <= 1, "
                             f"one threshold), not {class_name!r}", field="classes")
        if giou not in ("fused", "library"):
            raise InputError(f"--giou must be fused or library, not {giou!r}", field="giou")
        self.thr, self.high = float(cfg.threshold_high), float(cfg.high_score)
        self.limit = 1.0 - self.thr
        self.bound = max(1.0 / (1.0 + self.thr) - 0.5, 0.0) * 4.0 * (1 + 1e-9)
        self.max_age, self.report_lost, self.min_hits = cfg.max_age - 1, cfg.report_lost, cfg.min_hits
        self.penalty = float(cfg.lost_score_penalty)  # reported score - penalty x missed frames (lmot3d's _report)
        self.lean = giou == "fused"
        self.stages = stages
        self.fallbacks = 0
        self.T = np.zeros((_ROWS, 0))
        self.next_id, self.frame = 1, 0

    def _mark(self, name: str) -> None:
        t = time.process_time_ns()
        self.stages[name] = self.stages.get(name, 0) + t - self._t
        self._t = t

    def update_array(self, D: np.ndarray) -> np.ndarray:
        """``D (8, N)`` rows x, z, y, yaw, l, w, h, score -> ``(M, 9)`` x, y, z, l, w, h, yaw, id, score."""
        if self.stages is not None:
            self._t = time.process_time_ns()
        self.frame += 1
        T = self.T
        n, m = D.shape[1], T.shape[1]
        if not (n or m):
            return np.zeros((0, 9))
        if m:  # predict (BlockBox3DModel.predict_t, dt = 1)
            T[0:3] += T[7:10]
            y = T[3]
            np.add(y, _PI, out=y)
            np.remainder(y, _TWO_PI, out=y)
            np.subtract(y, _PI, out=y)
            T[10:13] += T[17:20]
            T[17:20] += T[20:23]
            T[10:13] += T[17:20]
            T[10:24] += _Q
        if self.stages is not None:
            self._mark("predict")
        mt: list = []
        if n and m:
            hi = (D[7] >= self.high).tolist()
            bt = np.concatenate((T[0:7].T, D[0:7].T))  # (m + n, 7) boxes, tracks first
            if m * n <= _DIRECT:
                i, j, cols, il, jl = _all_pairs(m, n)
            else:  # the pairs that can reach the threshold (giou3d_candidates' bound, as a dense test)
                i, j = self._candidates(bt, m)
                cols, il, jl = None, i.tolist(), j.tolist()
            if self.stages is not None:
                self._mark("candidates")
            pairs = []
            if il:
                if self.lean:
                    g, degenerate = giou_pairs(bt, m, i, j, cols)
                    if degenerate:
                        self.fallbacks += 1
                        g = giou_library(bt, m, i, j)
                else:
                    g = giou_library(bt, m, i, j)
                thr = self.thr
                pairs = [(il[k], jl[k], v) for k, v in enumerate(g.tolist()) if v >= thr]
            if self.stages is not None:
                self._mark("giou")
            if pairs:
                mt, md, ds = self._cascade(pairs, hi, m, n)
                born = [d for d in range(n) if hi[d] and d not in ds]
            else:
                born = [d for d in range(n) if hi[d]]
        else:
            born = (D[7] >= self.high).nonzero()[0] if n else ()
        if self.stages is not None:
            self._mark("cascade")
        if mt:
            self._update(T, mt, md, D)
        if self.stages is not None:
            self._mark("update")
        u = len(born)
        if u:  # birth (BlockBox3DModel.initiate_compact_t)
            Nw = np.repeat(_NEW, u, axis=1)
            Zb = D.take(born, axis=1)
            Nw[0:7] = Zb[0:7]
            y = Nw[3]
            np.add(y, _PI, out=y)
            np.remainder(y, _TWO_PI, out=y)
            np.subtract(y, _PI, out=y)
            Nw[_SCORE] = Zb[7]
            Nw[_ID] = np.arange(self.next_id, self.next_id + u)
            self.next_id += u
            T = np.concatenate((T, Nw), axis=1)
        if self.stages is not None:
            self._mark("birth")
        tsu = T[_TSU].tolist()
        if tsu and max(tsu) > self.max_age:  # deletion
            keep = [k for k, t in enumerate(tsu) if t <= self.max_age]
            T = T.take(keep, axis=1)
            tsu = [tsu[k] for k in keep]
        self.T = T
        if self.frame <= self.min_hits:  # AB3DMOT's rule: everything is reported at the start
            out = T.take(_OUT, axis=0).T
            lost = tsu
        else:
            shown = [k for k, t in enumerate(tsu) if t <= self.report_lost]
            out = T.take(shown, axis=1).take(_OUT, axis=0).T
            lost = [tsu[k] for k in shown]
        if self.penalty and any(lost):
            out[:, 8] -= self.penalty * np.array(lost)
        if self.stages is not None:
            self._mark("delete+report")
        return out

    def _candidates(self, bt: np.ndarray, m: int):
        """Pairs with overlapping circumcircles or within giou3d_candidates' distance bound
        ``d (r_a + r_b) <= k (A_a + A_b)``, r = min(l, w) / 2, k = 1 / (1 + threshold) - 1/2 (widened
        by 1e-9): every pair that can reach the threshold (a superset of its candidates)."""
        per = np.empty((3, bt.shape[0]))
        ll, ww = bt[:, 4], bt[:, 5]
        np.hypot(ll, ww, out=per[0])  # 2 x circumradius
        np.minimum(ll, ww, out=per[1])  # 2 x inscribed radius
        np.multiply(ll, ww, out=per[2])
        per[2] *= self.bound  # 2 x 2k x area
        S = per[:, :m, None] + per[:, None, m:]
        dd = bt[:m, None, 0:2] - bt[None, m:, 0:2]
        d = np.hypot(dd[..., 0], dd[..., 1])
        i, j = (d + d <= np.maximum(S[0], S[2] / S[1])).nonzero()
        return i, j

    def _cascade(self, pairs: list, hi: list, m: int, n: int):
        """LMOT's two stages over the admissible ``(track, det, giou)`` pairs: confident detections
        first, then the rest against the tracks left over (the same limit in both stages for Car).
        Returns the matched tracks, their detections and the set of matched detections."""
        mt, md = self._match([p for p in pairs if hi[p[1]]], m, n)
        ts, ds = set(mt), set(md)
        rest = [p for p in pairs if p[0] not in ts and p[1] not in ds]
        if rest:
            mt2, md2 = self._match(rest, m, n)
            mt, md = mt + mt2, md + md2
            ds.update(md2)
        return mt, md, ds

    def _match(self, pairs: list, m: int, n: int):
        """``match_sparse`` with the limit, on Python lists: pairs whose track and detection have no
        other admissible pair are matched directly; the rest form a block solved, as there, by the
        distinct row (then column) minima when they are distinct, else by JV with the cost limit."""
        ri = [p[0] for p in pairs]
        ci = [p[1] for p in pairs]
        if len(set(ri)) == len(pairs) == len(set(ci)):  # every component a single pair (also: none)
            return ri, ci
        nr, nc = {}, {}
        for r in ri:
            nr[r] = nr.get(r, 0) + 1
        for c in ci:
            nc[c] = nc.get(c, 0) + 1
        single = [p for p in pairs if nr[p[0]] == 1 and nc[p[1]] == 1]
        block = [p for p in pairs if nr[p[0]] > 1 or nc[p[1]] > 1]
        best = _distinct_minima(block)
        if best is None:
            rows, cols = sorted({p[0] for p in block}), sorted({p[1] for p in block})
            M = np.full((len(rows), len(cols)), self.limit + 1.0)
            M[[rows.index(p[0]) for p in block], [cols.index(p[1]) for p in block]] = [1.0 - p[2] for p in block]
            _, x, _ = lap.lapjv(M, extend_cost=True, cost_limit=self.limit + 1e-12)
            best = [(rows[r], cols[c]) for r, c in enumerate(x.tolist()) if c >= 0 and M[r, c] <= self.limit]
        matched = sorted([(p[0], p[1]) for p in single] + best)
        return [p[0] for p in matched], [p[1] for p in matched]

    @staticmethod
    def _update(T: np.ndarray, mt: list, md: list, D: np.ndarray) -> None:
        """Kalman update of tracks ``mt`` with detections ``md`` (BlockBox3DModel.update_t)."""
        rows = np.array(mt)
        S = T.take(rows, axis=1)
        Z = D.take(md, axis=1)
        Y = np.concatenate((S[3], Z[3]))  # state and measured yaw, wrapped (BlockBox3DModel._corrected_yaws)
        np.add(Y, _PI, out=Y)
        np.remainder(Y, _TWO_PI, out=Y)
        np.subtract(Y, _PI, out=Y)
        k = rows.shape[0]
        xy, zy = Y[:k], Y[k:]
        dl = (zy - xy).tolist()
        if max(map(abs, dl)) > _HALF_PI:  # AB3DMOT's orientation correction, per element (same floats)
            xl, zl = xy.tolist(), zy.tolist()
            for q, d in enumerate(dl):
                a, x = abs(d), xl[q]
                if _HALF_PI < a < _3HALF_PI:  # obtuse: turn the state by pi
                    x = (x + _PI + _PI) % _TWO_PI - _PI
                    a = abs(zl[q] - x)
                if a >= _3HALF_PI:  # the same angle 2 pi away
                    x += _TWO_PI if zl[q] > 0 else -_TWO_PI
                xl[q] = x
            S[3] = xl
        else:
            S[3] = xy
        Z[3] = zy
        inv = S[10:17] + 1.0  # S = P + R, diagonal
        np.divide(1.0, inv, out=inv)
        K = S[10:20] * inv.take(_K10, axis=0)  # gains: 7 measured states, 3 velocities
        r = (Z[0:7] - S[0:7]).take(_K10, axis=0)
        r *= K
        C = S[17:20]
        V = S[10:17]
        cross = (C - K[0:3] * C) + (C - K[7:10] * V[0:3])
        S[20:23] -= K[7:10] * C
        V -= K[0:7] * V
        np.multiply(cross, 0.5, out=C)
        S[0:10] += r
        y = S[3]
        np.add(y, _PI, out=y)
        np.remainder(y, _TWO_PI, out=y)
        np.subtract(y, _PI, out=y)
        S[_TSU] = 0.0
        S[_SCORE] = Z[7]
        T[:, rows] = S


def load_kitti(root: Path, seqs: list[str] | None, class_name: str):
    """Per sequence: the frames as ``Detections`` (for trackkit) and as ``(8, N)`` arrays (for the floor),
    over ``max(label frames, detection frames)`` frames as ``trackkit.trackers.run3d`` runs them."""
    names = seqs if seqs is not None else kitti_sequences(root)
    if not names:
        raise InputError("no sequences found", path=root)
    out = {}
    for s in names:
        dets = kitti_sequence_frames(root, s, class_name)
        arrays = [np.ascontiguousarray(np.vstack([d.boxes3d[:, _IN].T, d.scores[None]])) for d in dets]
        out[s] = (dets, arrays)
    return out


def run_pass(kind: str, data: dict, class_name: str, giou: str, stages: dict | None = None):
    total, outs, fallbacks = 0, [], 0
    for dets, arrays in data.values():
        if kind == "floor":
            tr = FusedLMOT3D(class_name, giou, stages)
            with np.errstate(divide="raise", invalid="raise", over="raise"):  # (nothing may go silently wrong)
                for a in arrays:
                    t0 = time.process_time_ns()
                    o = tr.update_array(a)
                    total += time.process_time_ns() - t0
                    outs.append(o)
            fallbacks += tr.fallbacks
        else:
            tr = make_tracker_3d("lmot3d", class_name)
            for d in dets:
                t0 = time.process_time_ns()
                t = tr.update(d)
                total += time.process_time_ns() - t0
                outs.append(np.column_stack([t.boxes3d, t.ids, t.scores]))
    return total, outs, fallbacks


def compare(a: list[np.ndarray], b: list[np.ndarray], names: list[str]) -> tuple[bool, bool, float, str]:
    """(equal within 1e-9 with the same ids, bit-identical, largest difference, first differing frame)."""
    worst, exact = 0.0, True
    for x, y, where in zip(a, b, names, strict=True):
        if x.shape != y.shape or not np.array_equal(x[:, 7], y[:, 7]):
            return False, False, math.inf, f"{where}: {len(x)} vs {len(y)} tracks, ids {x[:, 7]} vs {y[:, 7]}"
        if x.size:
            d = float(np.abs(x - y).max())
            if not d <= 1e-9:
                return False, False, d, f"{where}: largest difference {d:.3g}"
            worst = max(worst, d)
            exact = exact and d == 0.0
    return True, exact, worst, ""


def kernel_table(sizes=(4, 9, 16, 25, 36), calls: int = 300, seed: int = 0) -> list[dict]:
    """us per call of :func:`giou_pairs` and of the library's work for the same pairs
    (``_features`` of the boxes + ``_giou_block`` of all pairs, giou3d_candidates' direct path),
    on ``K`` pairs of Car-sized boxes (sqrt(K) x sqrt(K) overlapping tracks and detections)."""
    rng = np.random.default_rng(seed)
    out = []
    for K in sizes:
        m = max(round(math.sqrt(K)), 1)
        n = K // m
        a = np.column_stack([rng.uniform(-8, 8, m), rng.uniform(1.4, 1.8, m), rng.uniform(5, 30, m),
                             rng.uniform(3.2, 4.8, m), rng.uniform(1.5, 1.9, m), rng.uniform(1.3, 1.7, m),
                             rng.uniform(-np.pi, np.pi, m)])
        b = a[rng.integers(0, m, n)] + rng.normal(0, 0.4, (n, 7)) * [1, 0.05, 1, 0.1, 0.05, 0.05, 0.2]
        bt = np.ascontiguousarray(np.concatenate((a, b))[:, _IN])
        i, j, cols, _, _ = _all_pairs(m, n)
        ref = g3.giou3d_matrix(a, b).ravel()
        got, _ = giou_pairs(bt, m, i, j, cols)
        t = {"fused": math.inf, "library": math.inf}
        for _ in range(5):  # interleaved
            for name in ("fused", "library"):
                t0 = time.process_time_ns()
                for _ in range(calls):
                    if name == "fused":
                        giou_pairs(bt, m, i, j, cols)
                    else:
                        giou_library(bt, m, i, j)
                t[name] = min(t[name], (time.process_time_ns() - t0) / calls / 1e3)
        out.append({"pairs": m * n, "fused_us": round(t["fused"], 1), "library_us": round(t["library"], 1),
                    "max_abs_diff": float(np.abs(got - ref).max())})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="KITTI root (default $TRACKKIT_DATA/kitti/train)")
    ap.add_argument("--seqs", default=None, help="comma-separated sequences (default: all in ROOT)")
    ap.add_argument("--classes", default="Car", help="comma-separated (the floor covers Car)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--giou", default="fused", choices=("fused", "library"))
    ap.add_argument("--stages", action="store_true", help="also print the floor's time per stage")
    ap.add_argument("--kernels", action="store_true", help="also time the two 3D GIoU kernels for K = 4..36 pairs")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    root = Path(args.data) if args.data else data_root() / "kitti" / "train"
    seqs = [s for s in args.seqs.split(",") if s] if args.seqs else None
    records, ok = [], True
    for cls in [c for c in args.classes.split(",") if c]:
        try:
            FusedLMOT3D(cls, args.giou)
        except InputError as e:  # an unsupported class: say so, measure nothing
            print(f"error: {e}", file=sys.stderr)
            return 2
        data = load_kitti(root, seqs, cls)
        frames = sum(len(a) for _, a in data.values())
        best = {"floor": math.inf, "trackkit": math.inf}
        outs: dict[str, list] = {}
        for kind in best:  # warm-up
            run_pass(kind, data, cls, args.giou)
        for _ in range(args.repeat):
            for kind in ("floor", "trackkit"):
                ns, outs[kind], fb = run_pass(kind, data, cls, args.giou)
                best[kind] = min(best[kind], ns)
        names = [f"sequence {seq} frame {f}" for seq, (_, arrays) in data.items() for f in range(len(arrays))]
        same, exact, worst, first = compare(outs["floor"], outs["trackkit"], names)
        if not same:
            print(f"MISMATCH with trackkit.lmot3d ({cls}), first at {first}", file=sys.stderr)
        ok &= same
        for kind, name in (("floor", "numpy-floor.lmot3d"), ("trackkit", "trackkit.lmot3d")):
            us = best[kind] / frames / 1e3
            records.append({"tracker": name, "class": cls, "us_per_frame": round(us, 1),
                            "fps": round(1e6 / us, 1), "frames": frames})
        print(f"{'tracker':<22}{'class':<8}{'us/frame':>10}{'fps':>9}   ({frames} frames, {len(data)} sequences, "
              f"best of {args.repeat}, giou={args.giou})")
        for r in records[-2:]:
            print(f"{r['tracker']:<22}{r['class']:<8}{r['us_per_frame']:10.1f}{r['fps']:9.1f}")
        print(f"same ids, 3D boxes, scores as trackkit.lmot3d in every frame ({cls}): {same} "
              f"(bit-identical: {exact}, largest difference {worst:.1e}; library GIoU fallback on {fb} frames)")
        if args.stages:
            st: dict[str, int] = {}
            run_pass("floor", data, cls, args.giou, st)
            print("floor time by stage (us/frame): " + ", ".join(f"{k} {v / frames / 1e3:.1f}" for k, v in st.items())
                  + f"; total {sum(st.values()) / frames / 1e3:.1f}")
    if args.kernels:
        print(f"{'pairs':>6}{'fused us':>10}{'library us':>12}{'max |diff|':>12}   (one call, all pairs, best of 5 x 300)")
        for r in kernel_table():
            print(f"{r['pairs']:>6}{r['fused_us']:>10.1f}{r['library_us']:>12.1f}{r['max_abs_diff']:>12.1e}")
    if args.json:
        from trackkit._atomic import write_json

        write_json(args.json, records)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
