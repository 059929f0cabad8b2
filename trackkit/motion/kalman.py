"""Batched linear Kalman filters: predict and update all tracks at once on ``(N, dim)`` arrays.

The equations are filterpy's (``filterpy.kalman.KalmanFilter``), including the Joseph-form
covariance update, so a bank of N filters here equals N filterpy filters to rounding (tested to
1e-9). State lives in plain arrays owned by the caller (the track bank): ``x (N, dim)`` and
``P (N, dim, dim)``; the filter holds only the model matrices.

Box models on top of the generic filter:

* :class:`SortBoxModel` — SORT's ``[u, v, s, r, u', v', s']`` state (centre, area, aspect) with
  its published noise settings (Bewley et al. 2016), used by :class:`trackkit.trackers.SORT`.
* :class:`XYAHBoxModel` — centre, aspect, height with height-proportional noise, the model of
  the DeepSORT/ByteTrack family on which LMOT's association (seed ``002_…`` §III-E) runs.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.boxes2d import (
    xyah_to_xyxy,
    xyah_to_xyxy_t,
    xysr_to_xyxy,
    xysr_to_xyxy_t,
    xyxy_to_xyah,
    xyxy_to_xyah_t,
    xyxy_to_xysr,
    xyxy_to_xysr_t,
)


def constant_velocity_matrices(n_pos: int, n_static: int = 0, dt: float = 1.0):
    """``F`` and ``H`` of a constant-velocity model.

    State: ``n_pos`` positions, ``n_static`` unmoving quantities, then ``n_pos`` velocities.
    Measurement: the positions and static quantities.
    """
    dim_z = n_pos + n_static
    dim_x = dim_z + n_pos
    F = np.eye(dim_x)
    F[np.arange(n_pos), dim_z + np.arange(n_pos)] = dt
    H = np.eye(dim_z, dim_x)
    return F, H


class BatchKalman:
    """Linear Kalman filter over a batch of states.

    ``Q`` and ``R`` may be shared ``(d, d)`` matrices or per-track ``(N, d, d)`` arrays passed at
    call time (scale-dependent noise).
    """

    def __init__(self, F: np.ndarray, H: np.ndarray, Q: np.ndarray | None = None,
                 R: np.ndarray | None = None) -> None:
        self.F = np.asarray(F, dtype=np.float64)
        self.H = np.asarray(H, dtype=np.float64)
        self.dim_x = self.F.shape[0]
        self.dim_z = self.H.shape[0]
        self.Q = np.eye(self.dim_x) if Q is None else np.asarray(Q, dtype=np.float64)
        self.R = np.eye(self.dim_z) if R is None else np.asarray(R, dtype=np.float64)
        # H = [I 0] (the state's first dim_z entries are measured): slices replace products
        self._selects = bool(np.array_equal(self.H, np.eye(self.dim_z, self.dim_x)))
        self._eye = np.eye(self.dim_x)

    def predict(self, x: np.ndarray, P: np.ndarray, Q: np.ndarray | None = None):
        """``x = F x``, ``P = F P F^T + Q`` for all rows."""
        Q = self.Q if Q is None else Q
        F = self.F
        x = x @ F.T
        P = F @ P @ F.T + Q
        return x, P

    def project(self, x: np.ndarray, P: np.ndarray, R: np.ndarray | None = None):
        """Measurement-space mean ``H x`` and innovation covariance ``S = H P H^T + R``."""
        R = self.R if R is None else R
        H = self.H
        return x @ H.T, H @ P @ H.T + R

    def update(self, x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray | None = None):
        """Kalman update of every row with its measurement ``z (N, dim_z)`` (Joseph form)."""
        if x.shape[0] == 0:
            return x, P
        R = self.R if R is None else R
        m = self.dim_z
        if self._selects:
            PHT = P[:, :, :m]
            S = P[:, :m, :m] + R
            y = z - x[:, :m]
        else:
            PHT = P @ self.H.T
            S = self.H @ PHT + R
            y = z - x @ self.H.T
        K = PHT @ np.linalg.inv(S)
        x = x + (K @ y[:, :, None])[:, :, 0]
        if self._selects:
            # Joseph form (I-KH) P (I-KH)^T + K R K^T expanded with K S = P H^T: P - K H P.
            # Equal to filterpy's Joseph update to rounding (parity-tested), 3x fewer products.
            P = P - K @ PHT.swapaxes(-1, -2)
            P = (P + P.swapaxes(-1, -2)) * 0.5
        else:
            I_KH = self._eye - K @ self.H
            P = I_KH @ P @ np.swapaxes(I_KH, -1, -2) + K @ R @ np.swapaxes(K, -1, -2)
        return x, P

    def gating_distance(self, x: np.ndarray, P: np.ndarray, z: np.ndarray,
                        R: np.ndarray | None = None) -> np.ndarray:
        """Squared Mahalanobis distance ``(N, M)`` of measurements ``z (M, dim_z)`` to each state."""
        mean, S = self.project(x, P, R)
        L = np.linalg.cholesky(S)
        d = z[None, :, :] - mean[:, None, :]
        sol = np.linalg.solve(L, np.swapaxes(d, 1, 2))
        return (sol ** 2).sum(axis=1)


class _Blocks:
    """Elementwise Kalman steps for a covariance that stays block-diagonal.

    Constant velocity on ``m`` measured quantities, the first ``k`` of which have a velocity
    (state ``[q_0..q_{m-1}, v_0..v_{k-1}]``, ``H = [I 0]``) with diagonal ``Q``, ``R`` and ``P0``
    (SORT's model, the XYAH model) never couples two quantities: ``P`` holds only the
    ``(q_i, v_i)`` 2x2 blocks and the unmoving quantities' variances, so the filter's products
    reduce to elementwise operations on strided views of the dense ``(N, d, d)`` array (for
    callers that keep dense covariances: the public API, AMF; track banks keep the compact form of
    :class:`_Compact`, which needs no structure check). Each entry is computed with the same
    floating-point operations in the same order as :class:`BatchKalman`'s dense path (zero
    products drop out exactly), so both give bit-identical results; a ``P`` with any other
    non-zero (e.g. after a rotating camera warp) or non-finite entry takes the dense path.
    Below ``min_rows`` tracks the dense path's four batched products cost fewer NumPy calls
    than the elementwise steps, so it is used there too (measured: faster from ~64 tracks).
    """

    min_rows = 32

    def __init__(self, dim_x: int, dim_z: int) -> None:
        d, m = dim_x, dim_z
        k = d - m
        assert 0 < k <= m
        self.d, self.m, self.k = d, m, k
        step, span = d + 1, (k - 1) * (d + 1) + 1
        # strided slices of the flattened (N, d*d) covariance: the four entries of every block
        self.pp, self.pv = slice(0, span, step), slice(m, m + span, step)
        self.vp, self.vv = slice(m * d, m * d + span, step), slice(m * step, m * step + span, step)
        self.mm = slice(0, (m - 1) * step + 1, step)  # variances of the measured quantities
        on = np.zeros((d, d), dtype=bool)
        on[np.arange(d), np.arange(d)] = True
        on[np.arange(k), m + np.arange(k)] = on[m + np.arange(k), np.arange(k)] = True
        self._off = (~on).ravel().astype(np.float64)

    def _applies(self, flat: np.ndarray) -> bool:
        """All off-block entries are zero and all entries finite (``0 * inf`` is NaN, which
        ``any`` counts; elementwise, as a BLAS dot may spin up threads for this tiny work)."""
        return not (flat * self._off).any()

    def predict(self, x: np.ndarray, P: np.ndarray, q: np.ndarray, copy_x: bool = True):
        """``F x``, ``F P F^T + Q`` for diagonal ``Q`` (entries ``q``: ``(d,)`` or ``(N, d)``);
        None when ``P`` is not block-diagonal."""
        n, d, m = x.shape[0], self.d, self.m
        if n < self.min_rows:
            return None
        flat = P.reshape(n, d * d)
        if not self._applies(flat):
            return None
        if copy_x:
            x = x.copy()
        np.add(x[:, :self.k], x[:, m:], out=x[:, :self.k])
        out = flat.copy()
        pp, pv, vp, vv = out[:, self.pp], out[:, self.pv], out[:, self.vp], out[:, self.vv]
        # (F P) F^T as the dense product sums it: pp' = (pp + vp) + (pv + vv), pv' = pv + vv,
        # vp' = vp + vv, vv' = vv
        t = pp + vp
        np.add(pv, vv, out=pv)
        np.add(t, pv, out=pp)
        np.add(vp, vv, out=vp)
        diag = out[:, ::d + 1]
        np.add(diag, q, out=diag)
        return x, out.reshape(n, d, d)

    def update(self, x: np.ndarray, P: np.ndarray, z: np.ndarray, r: np.ndarray):
        """Kalman update with diagonal ``R`` (entries ``r``: ``(m,)`` or ``(N, m)``), equal to
        :meth:`BatchKalman.update`'s selecting path; None when ``P`` is not block-diagonal."""
        n, d, m, k = x.shape[0], self.d, self.m, self.k
        if n < self.min_rows:
            return None
        flat = P.reshape(n, d * d)
        if not self._applies(flat):
            return None
        out = flat.copy()
        pmm = flat[:, self.mm]
        inv = 1.0 / (pmm + r)  # inv(S) of the diagonal S
        gain = pmm * inv  # K's measured rows
        y = z - x[:, :m]
        x = x.copy()
        x[:, :m] += gain * y
        pp, pv, vp, vv = flat[:, self.pp], flat[:, self.pv], flat[:, self.vp], flat[:, self.vv]
        kv = vp * inv[:, :k]  # K's velocity rows
        x[:, m:] += kv * y[:, :k]
        # P - K PHT^T, then (P + P^T) / 2, entry by entry
        new_mm = pmm - gain * pmm
        np.multiply(new_mm + new_mm, 0.5, out=out[:, self.mm])
        cross = (pv - gain[:, :k] * vp) + (vp - kv * pp)
        cross *= 0.5
        out[:, self.pv] = cross
        out[:, self.vp] = cross
        new_vv = vv - kv * vp
        np.multiply(new_vv + new_vv, 0.5, out=out[:, self.vv])
        return x, out.reshape(n, d, d)


class _Compact:
    """The block-diagonal covariance of :class:`_Blocks`, stored compactly as ``(N, m + 2k)``.

    Columns: the ``m`` measured variances, then the ``k`` position/velocity covariances, then the
    ``k`` velocity variances. The steps evaluate exactly the floating-point operations of
    :class:`_Blocks` (and so of the dense path: bit-identical, tested), on a tenth of the data and
    without the block-structure check, because a compact covariance cannot leave the structure.
    Kept by :class:`~trackkit.lifecycle.TrackBank` as rows of its float table, so the column slices
    below are contiguous and every step is a handful of fast ufunc calls even for a few tracks.
    ``(a + a) * 0.5 == a`` exactly, so the dense path's symmetrisation changes only the cross terms.
    """

    def __init__(self, dim_x: int, dim_z: int) -> None:
        self.d, self.m, self.k = dim_x, dim_z, dim_x - dim_z
        self.width = dim_z + 2 * (dim_x - dim_z)

    def from_dense(self, P: np.ndarray) -> np.ndarray:
        """``(N, d, d)`` -> ``(N, width)``; raises when ``P`` has entries outside the blocks."""
        m, k = self.m, self.k
        out = np.empty((P.shape[0], self.width))
        out[:, :m] = P[:, np.arange(m), np.arange(m)]
        out[:, m:m + k] = P[:, np.arange(k), m + np.arange(k)]
        out[:, m + k:] = P[:, m + np.arange(k), m + np.arange(k)]
        if not np.array_equal(self.to_dense(out), P):
            raise ValueError("covariance is not block-diagonal; keep it dense")
        return out

    def to_dense(self, C: np.ndarray) -> np.ndarray:
        d, m, k = self.d, self.m, self.k
        P = np.zeros((C.shape[0], d, d))
        P[:, np.arange(m), np.arange(m)] = C[:, :m]
        v = m + np.arange(k)
        P[:, np.arange(k), v] = P[:, v, np.arange(k)] = C[:, m:m + k]
        P[:, v, v] = C[:, m + k:]
        return P

    def predict_t(self, X: np.ndarray, C: np.ndarray, q_meas, q_vel) -> None:
        """In place on field-major ``X (d, N)``, ``C (width, N)``: ``x = F x``; ``P = F P F^T + Q``
        for diagonal ``Q`` given by its measured and velocity parts (``(m, 1)``/``(m, N)``, ``(k, ...)``)."""
        m, k = self.m, self.k
        X[:k] += X[m:]
        pp, pv, vv = C[:k], C[m:m + k], C[m + k:]
        t = pp + pv  # pp + vp, as the dense product sums it
        pv += vv
        np.add(t, pv, out=pp)
        C[:m] += q_meas
        vv += q_vel

    def update_t(self, X: np.ndarray, C: np.ndarray, Z: np.ndarray, r):
        """Kalman update of field-major ``X``, ``C`` with measurements ``Z (m, K)`` and diagonal
        ``R`` (``(m, 1)`` or ``(m, K)``); returns new ``(X, C)``."""
        m, k = self.m, self.k
        pmm, pv, vv = C[:m], C[m:m + k], C[m + k:]
        inv = pmm + r
        np.divide(1.0, inv, out=inv)  # inv(S) of the diagonal S
        gain = pmm * inv
        y = Z - X[:m]
        kv = pv * inv[:k]
        X = X.copy()
        X[m:] += kv * y[:k]
        X[:m] += gain * y
        out = np.empty_like(C)
        cross = (pv - gain[:k] * pv) + (pv - kv * pmm[:k])
        np.multiply(cross, 0.5, out=out[m:m + k])
        np.subtract(pmm, gain * pmm, out=out[:m])
        np.subtract(vv, kv * pv, out=out[m + k:])
        return X, out


def _column(v) -> np.ndarray:
    """Per-entry noise for field-major kernels: ``(m,)`` -> ``(m, 1)``, ``(N, m)`` -> ``(m, N)``."""
    v = np.asarray(v, dtype=np.float64)
    return v[:, None] if v.ndim == 1 else v.T


class FieldMajorDefaults:
    """Field-major (``(dim, N)`` rows) entry points of a motion model, derived from its row-major
    methods by transposing; the track bank calls these, models with compact covariances override
    them with kernels that never transpose."""

    def initiate_compact(self, boxes: np.ndarray):  # pragma: no cover - interface
        raise NotImplementedError

    def initiate_compact_t(self, boxes_t: np.ndarray):
        x, P = self.initiate_compact(boxes_t.T)
        return x.T, P.T

    def predict_t(self, X: np.ndarray, C: np.ndarray) -> None:
        x, P = self.predict(X.T, C.T)  # type: ignore[attr-defined]
        X[...], C[...] = x.T, P.T

    def update_t(self, X: np.ndarray, C: np.ndarray, boxes_t: np.ndarray):
        x, P = self.update(X.T, C.T, boxes_t.T)  # type: ignore[attr-defined]
        return x.T, P.T

    def boxes_t(self, X: np.ndarray) -> np.ndarray:
        return self.boxes(X.T).T  # type: ignore[attr-defined]


class BoxMotionModel(FieldMajorDefaults):
    """What a 2D tracker needs from a motion model: boxes in, boxes out, batched.

    The covariance ``P`` comes in two forms, and every method takes either: dense ``(N, d, d)``
    (what :meth:`initiate` returns, the form of the filterpy parity tests and of camera-motion
    warps) and, for models with block-diagonal noise, compact ``(N, cov_width)``
    (:meth:`initiate_compact`; the track bank's default, the same numbers in a tenth of the space).
    ``cov_width`` is None for models without a compact form. The ``*_t`` methods
    (:class:`FieldMajorDefaults`) take the bank's field-major arrays (``x.T``, ``P.T``, ``boxes.T``).
    """

    kf: BatchKalman
    scale_velocity_index: int  # state entry holding the box-size velocity
    cov_width: int | None = None

    def initiate(self, boxes: np.ndarray):  # pragma: no cover - interface
        raise NotImplementedError

    def predict(self, x: np.ndarray, P: np.ndarray):  # pragma: no cover - interface
        raise NotImplementedError

    def predict_inplace(self, x: np.ndarray, P: np.ndarray) -> None:
        """:meth:`predict` writing into ``x`` and ``P`` (the track bank's views)."""
        x[...], P[...] = self.predict(x, P)

    def update(self, x: np.ndarray, P: np.ndarray, boxes: np.ndarray):  # pragma: no cover
        raise NotImplementedError

    def boxes(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def warp(self, x: np.ndarray, P: np.ndarray, A: np.ndarray):
        """Apply a 2x3 affine image warp (camera-motion compensation) to all states."""
        raise NotImplementedError

    def dense(self, P: np.ndarray) -> np.ndarray:
        """The dense ``(N, d, d)`` form of either covariance form."""
        return P if P.ndim == 3 else self._compact.to_dense(P)


class _CompactBoxModel(BoxMotionModel):
    """A box model with both covariance forms: the dispatch on ``P``'s form lives here once.

    Subclasses give the dense steps (``_predict_dense``, ``_update_dense``, the filterpy-parity
    path) and the field-major compact kernels (``initiate_compact_t``, ``predict_t``, ``update_t``);
    the row-major compact methods transpose to the kernels, so both layouts run the same code.
    """

    _compact: _Compact

    def _predict_dense(self, x: np.ndarray, P: np.ndarray):  # pragma: no cover - interface
        raise NotImplementedError

    def _update_dense(self, x: np.ndarray, P: np.ndarray, boxes: np.ndarray):  # pragma: no cover
        raise NotImplementedError

    def initiate_compact(self, boxes: np.ndarray):
        X, C = self.initiate_compact_t(np.ascontiguousarray(np.asarray(boxes, dtype=np.float64).T))
        return X.T, C.T

    def predict(self, x: np.ndarray, P: np.ndarray):
        if P.ndim == 3:
            return self._predict_dense(x, P)
        x, P = x.copy(), P.copy()
        self.predict_t(x.T, P.T)
        return x, P

    def predict_inplace(self, x: np.ndarray, P: np.ndarray) -> None:
        if P.ndim == 3:
            return super().predict_inplace(x, P)
        self.predict_t(x.T, P.T)

    def update(self, x: np.ndarray, P: np.ndarray, boxes: np.ndarray):
        if x.shape[0] == 0:
            return x, P
        if P.ndim == 3:
            return self._update_dense(x, P, boxes)
        X, C = self.update_t(x.T, P.T, np.ascontiguousarray(np.asarray(boxes, dtype=np.float64).T))
        return X.T, C.T


@dataclass(frozen=True)
class SortNoise:
    """SORT's published settings (Bewley et al. 2016, reference implementation defaults)."""

    measurement_scale: float = 10.0  # R[2:, 2:] *= 10
    velocity_uncertainty: float = 1000.0  # P[4:, 4:] *= 1000
    initial_uncertainty: float = 10.0  # P *= 10
    process_velocity: float = 0.01  # Q[4:, 4:] *= 0.01
    process_area_velocity: float = 0.01  # Q[-1, -1] *= 0.01 (on top of the above)


class SortBoxModel(_CompactBoxModel):
    """SORT's constant-velocity model on ``[u, v, s, r]`` (centre, area, aspect ratio)."""

    scale_velocity_index = 6
    cov_width = 10

    def __init__(self, noise: SortNoise = SortNoise()) -> None:
        # state order [u, v, s, r, u', v', s']: area moves, aspect does not
        F = np.eye(7)
        F[0, 4] = F[1, 5] = F[2, 6] = 1.0
        H = np.eye(4, 7)
        R = np.eye(4)
        R[2:, 2:] *= noise.measurement_scale
        Q = np.eye(7)
        Q[-1, -1] *= noise.process_area_velocity
        Q[4:, 4:] *= noise.process_velocity
        P0 = np.eye(7)
        P0[4:, 4:] *= noise.velocity_uncertainty
        P0 *= noise.initial_uncertainty
        self.kf = BatchKalman(F, H, Q, R)
        self.P0 = P0
        self._blocks = _Blocks(7, 4)
        self._compact = _Compact(7, 4)
        self._q, self._r = np.diag(Q).copy(), np.diag(R).copy()
        self._c0 = self._compact.from_dense(P0[None])[0]
        # field-major noise columns
        self._q_meas, self._q_vel, self._r_col = self._q[:4, None], self._q[4:, None], self._r[:, None]

    def initiate(self, boxes: np.ndarray):
        n = boxes.shape[0]
        x = np.zeros((n, 7))
        x[:, :4] = xyxy_to_xysr(boxes)
        return x, np.broadcast_to(self.P0, (n, 7, 7)).copy()

    def initiate_compact_t(self, boxes_t: np.ndarray):
        n = boxes_t.shape[1]
        X = np.zeros((7, n))
        X[:4] = xyxy_to_xysr_t(boxes_t)
        C = np.empty((10, n))
        C[...] = self._c0[:, None]
        return X, C

    def _predict_dense(self, x: np.ndarray, P: np.ndarray):
        # SORT: stop the area shrinking through zero before predicting
        x = x.copy()
        x[(x[:, 6] + x[:, 2]) <= 0, 6] = 0.0
        return self._blocks.predict(x, P, self._q, copy_x=False) or self.kf.predict(x, P)

    def predict_t(self, X: np.ndarray, C: np.ndarray) -> None:
        shrink = (X[6] + X[2]) <= 0  # SORT: stop the area shrinking through zero
        if np.count_nonzero(shrink):
            X[6, shrink] = 0.0
        self._compact.predict_t(X, C, self._q_meas, self._q_vel)

    def _update_dense(self, x: np.ndarray, P: np.ndarray, boxes: np.ndarray):
        z = xyxy_to_xysr(boxes)
        return self._blocks.update(x, P, z, self._r) or self.kf.update(x, P, z)

    def update_t(self, X: np.ndarray, C: np.ndarray, boxes_t: np.ndarray):
        return self._compact.update_t(X, C, xyxy_to_xysr_t(boxes_t), self._r_col)

    def boxes(self, x: np.ndarray) -> np.ndarray:
        return xysr_to_xyxy(x[:, :4])

    def boxes_t(self, X: np.ndarray) -> np.ndarray:
        return xysr_to_xyxy_t(X[:4])

    def warp(self, x: np.ndarray, P: np.ndarray, A: np.ndarray):
        return _warp_centre_scale(x, self.dense(P), A, area_index=2)


@dataclass(frozen=True)
class XYAHNoise:
    """Height-proportional noise of the DeepSORT/ByteTrack model."""

    std_position: float = 1.0 / 20
    std_velocity: float = 1.0 / 160


class XYAHBoxModel(_CompactBoxModel):
    """Constant velocity on ``[cx, cy, a, h]`` with noise proportional to the box height."""

    scale_velocity_index = 7
    cov_width = 12

    def __init__(self, noise: XYAHNoise = XYAHNoise()) -> None:
        F, H = constant_velocity_matrices(n_pos=4)
        self.kf = BatchKalman(F, H)
        self.noise = noise
        self._blocks = _Blocks(8, 4)
        self._compact = _Compact(8, 4)

    def _std(self, h: np.ndarray, pos: float, vel: float | None, aspect: float):
        cols = [pos * h, pos * h, np.full_like(h, aspect), pos * h]
        if vel is not None:
            cols += [vel * h, vel * h, np.full_like(h, aspect * 0.1), vel * h]
        return np.stack(cols, axis=1)

    @staticmethod
    def _diag(std: np.ndarray) -> np.ndarray:
        n, d = std.shape
        out = np.zeros((n, d, d))
        out[:, np.arange(d), np.arange(d)] = std ** 2
        return out

    @staticmethod
    def _std_t(h: np.ndarray, pos: float, vel: float | None, aspect: float) -> np.ndarray:
        """:meth:`_std` as rows ``(4 or 8, N)`` (the same products)."""
        out = np.empty((4 if vel is None else 8, h.shape[0]))
        np.multiply(pos, h, out=out[0])
        out[1] = out[3] = out[0]
        out[2] = aspect
        if vel is not None:
            np.multiply(vel, h, out=out[4])
            out[5] = out[7] = out[4]
            out[6] = aspect * 0.1
        return out

    def initiate(self, boxes: np.ndarray):
        z = xyxy_to_xyah(boxes)
        x = np.zeros((z.shape[0], 8))
        x[:, :4] = z
        std = self._std(z[:, 3], 2 * self.noise.std_position, 10 * self.noise.std_velocity, 1e-2)
        std[:, 6] = 1e-5
        return x, self._diag(std)

    def initiate_compact_t(self, boxes_t: np.ndarray):
        z = xyxy_to_xyah_t(boxes_t)
        X = np.zeros((8, z.shape[1]))
        X[:4] = z
        std = self._std_t(z[3], 2 * self.noise.std_position, 10 * self.noise.std_velocity, 1e-2)
        std[6] = 1e-5
        var = std ** 2
        C = np.zeros((12, z.shape[1]))
        C[:4], C[8:] = var[:4], var[4:]
        return X, C

    def _predict_dense(self, x: np.ndarray, P: np.ndarray):
        std = self._std(x[:, 3], self.noise.std_position, self.noise.std_velocity, 1e-2)
        std[:, 6] = 1e-5
        return self._blocks.predict(x, P, std ** 2) or self.kf.predict(x, P, self._diag(std))

    def predict_t(self, X: np.ndarray, C: np.ndarray) -> None:
        std = self._std_t(X[3], self.noise.std_position, self.noise.std_velocity, 1e-2)
        std[6] = 1e-5
        var = std ** 2  # from the state before the step, as the dense path
        self._compact.predict_t(X, C, var[:4], var[4:])

    def _update_dense(self, x: np.ndarray, P: np.ndarray, boxes: np.ndarray):
        std = self._std(x[:, 3], self.noise.std_position, None, 1e-1)
        z = xyxy_to_xyah(boxes)
        return self._blocks.update(x, P, z, std ** 2) or self.kf.update(x, P, z, self._diag(std))

    def update_t(self, X: np.ndarray, C: np.ndarray, boxes_t: np.ndarray):
        std = self._std_t(X[3], self.noise.std_position, None, 1e-1)
        return self._compact.update_t(X, C, xyxy_to_xyah_t(boxes_t), std ** 2)

    def boxes(self, x: np.ndarray) -> np.ndarray:
        return xyah_to_xyxy(x[:, :4])

    def boxes_t(self, X: np.ndarray) -> np.ndarray:
        return xyah_to_xyxy_t(X[:4])

    def warp(self, x: np.ndarray, P: np.ndarray, A: np.ndarray):
        return _warp_centre_scale(x, self.dense(P), A, area_index=None)


def _warp_centre_scale(x: np.ndarray, P: np.ndarray, A: np.ndarray, area_index: int | None):
    """Move centres (and their velocities) by the affine ``A (2, 3)``; scale sizes by its scale.

    Used for camera-motion compensation; positions get ``M c + t``, velocities ``M v``, sizes
    (area or height) and their velocities the scale; the covariance is transformed alike.
    """
    A = np.asarray(A, dtype=np.float64)
    M, t = A[:, :2], A[:, 2]
    x = x.copy()
    x[:, 0:2] = x[:, 0:2] @ M.T + t
    half = x.shape[1] // 2 if area_index is None else 4
    x[:, half:half + 2] = x[:, half:half + 2] @ M.T
    scale = float(np.sqrt(abs(np.linalg.det(M))))
    if area_index is not None:  # SORT: area and its velocity scale with scale^2
        x[:, area_index] *= scale ** 2
        x[:, 6] *= scale ** 2
    else:  # xyah: height and its velocity scale with scale
        x[:, 3] *= scale
        x[:, 7] *= scale
    T = np.eye(x.shape[1])
    T[0:2, 0:2] = M
    T[half:half + 2, half:half + 2] = M
    if area_index is not None:
        T[area_index, area_index] = T[6, 6] = scale ** 2
    else:
        T[3, 3] = T[7, 7] = scale
    P = T @ P @ T.T
    return x, P
