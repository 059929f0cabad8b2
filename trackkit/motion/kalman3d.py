"""Batched constant-velocity Kalman filter for oriented 3D boxes (the AB3DMOT state).

State ``(N, 10)``: ``x, y, z, yaw, l, w, h, vx, vy, vz`` (position moves with constant velocity,
yaw and size are random walks), measurement ``(N, 7)`` ``x, y, z, yaw, l, w, h``. The model is
the one AB3DMOT publishes (Weng et al., IROS 2020): ``F`` identity plus ``dt`` on the position
rows, ``H = [I_7 0]``, ``P0 = 10 * diag(1 x 7, 1000 x 3)``, ``Q = diag(1 x 7, 0.01 x 3)``,
``R = I_7``. The filter equations are :class:`~trackkit.motion.kalman.BatchKalman`'s (filterpy's).

Orientation correction before every update (as AB3DMOT does): both yaws are wrapped to
``[-pi, pi)``; when the predicted and measured yaw differ by more than ``pi/2`` (and less than
``3 pi/2``) the *state* is turned by ``pi`` — a box detected facing backwards is the same box —
and the remaining difference is taken the short way round. Yaw is wrapped after predict and update.

Boxes at the interface are the toolkit's ``(N, 7)`` ``x, y, z, l, w, h, yaw``; the frame (KITTI
camera or LiDAR) does not matter to the filter.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.boxes3d import wrap_angle
from .kalman import BatchKalman, FieldMajorDefaults, constant_velocity_matrices

__all__ = ["BlockBox3DModel", "Box3DModel", "Box3DNoise", "boxes_to_state", "state_to_boxes"]

# toolkit box (x, y, z, l, w, h, yaw) <-> measurement (x, y, z, yaw, l, w, h)
_BOX_TO_Z = np.array([0, 1, 2, 6, 3, 4, 5])
_Z_TO_BOX = np.array([0, 1, 2, 4, 5, 6, 3])


def boxes_to_state(boxes: np.ndarray) -> np.ndarray:
    """``(N, 7)`` boxes -> ``(N, 7)`` measurements ``x, y, z, yaw, l, w, h``."""
    return np.asarray(boxes, dtype=np.float64)[:, _BOX_TO_Z]


def state_to_boxes(x: np.ndarray) -> np.ndarray:
    """States ``(N, >= 7)`` -> boxes ``(N, 7)`` ``x, y, z, l, w, h, yaw``."""
    return np.asarray(x)[:, :7][:, _Z_TO_BOX]


@dataclass(frozen=True)
class Box3DNoise:
    """AB3DMOT's published noise settings (its KITTI configuration)."""

    initial_uncertainty: float = 10.0  # P *= 10
    velocity_uncertainty: float = 1000.0  # P[7:, 7:] *= 1000 (before the *10)
    process_noise: float = 1.0  # Q[:7, :7]
    process_velocity: float = 0.01  # Q[7:, 7:] *= 0.01
    measurement_noise: float = 1.0  # R = I * this
    dt: float = 1.0


class Box3DModel:
    """Constant-velocity 3D box model over ``(N, 10)`` states, with AB3DMOT's orientation correction."""

    dim_x = 10
    dim_z = 7

    def __init__(self, noise: Box3DNoise = Box3DNoise()) -> None:
        F, H = constant_velocity_matrices(n_pos=3, n_static=4, dt=noise.dt)
        Q = np.eye(10) * noise.process_noise
        Q[7:, 7:] = np.eye(3) * noise.process_noise * noise.process_velocity
        R = np.eye(7) * noise.measurement_noise
        P0 = np.eye(10)
        P0[7:, 7:] *= noise.velocity_uncertainty
        P0 *= noise.initial_uncertainty
        self.kf = BatchKalman(F, H, Q, R)
        self.P0 = P0
        self.noise = noise

    def initiate(self, boxes: np.ndarray):
        """States and covariances of new tracks started from ``boxes (N, 7)`` (zero velocity)."""
        n = boxes.shape[0]
        x = np.zeros((n, 10))
        x[:, :7] = boxes_to_state(boxes)
        x[:, 3] = wrap_angle(x[:, 3])
        return x, np.broadcast_to(self.P0, (n, 10, 10)).copy()

    def predict(self, x: np.ndarray, P: np.ndarray):
        if x.shape[0] == 0:
            return x, P
        x, P = self.kf.predict(x, P)
        x[:, 3] = wrap_angle(x[:, 3])
        return x, P

    @staticmethod
    def correct_orientation(x: np.ndarray, z: np.ndarray):
        """AB3DMOT's yaw correction: returns ``(x', z')`` with the state flipped by pi where the
        yaw difference is obtuse and the measured yaw moved within pi/2 of the state's."""
        x = x.copy()
        z = z.copy()
        xy = wrap_angle(x[:, 3])
        zy = wrap_angle(z[:, 3])
        z[:, 3] = zy
        diff = np.abs(zy - xy)
        flip = (diff > np.pi / 2) & (diff < 3 * np.pi / 2)
        xy = np.where(flip, wrap_angle(xy + np.pi), xy)
        # now |diff| < pi/2 or > 3 pi/2; the latter is the same angle 2 pi away
        far = np.abs(zy - xy) >= 3 * np.pi / 2
        x[:, 3] = np.where(far, xy + np.where(zy > 0, 2 * np.pi, -2 * np.pi), xy)
        return x, z

    def update(self, x: np.ndarray, P: np.ndarray, boxes: np.ndarray):
        """Update states with measured ``boxes (N, 7)`` (row i with box i)."""
        if x.shape[0] == 0:
            return x, P
        x, z = self.correct_orientation(x, boxes_to_state(boxes))
        x, P = self.kf.update(x, P, z)
        x[:, 3] = wrap_angle(x[:, 3])
        return x, P

    def boxes(self, x: np.ndarray) -> np.ndarray:
        """``(N, 7)`` boxes ``x, y, z, l, w, h, yaw`` of the states."""
        return state_to_boxes(x)

    @staticmethod
    def velocities(x: np.ndarray) -> np.ndarray:
        return x[:, 7:10].copy()


_HALF_PI = np.pi / 2
_THREE_HALF_PI = 3 * np.pi / 2
_TWO_PI = 2.0 * np.pi


def _wrap(a: np.ndarray) -> np.ndarray:
    """:func:`wrap_angle` for float64 arrays (no conversion): ``(a + pi) % 2 pi - pi``."""
    return (a + np.pi) % _TWO_PI - np.pi


class BlockBox3DModel(Box3DModel, FieldMajorDefaults):
    """:class:`Box3DModel` with the covariance kept in its block-diagonal form ``(N, 13)``.

    ``F`` couples only each position with its velocity, ``H`` selects the first 7 states and
    ``P0``, ``Q``, ``R`` are diagonal, so ``P`` stays block-diagonal through predict and update:
    a variance per measured state (x, y, z, yaw, l, w, h), a position/velocity covariance per
    axis and a velocity variance per axis. Columns: ``[0:7]`` the measured variances, ``[7:10]``
    the x/vx, y/vy, z/vz covariances, ``[10:13]`` the velocity variances. Predict and update are
    then a dozen elementwise operations instead of ``(N, 10, 10)`` matmuls and an inverse; with
    ``dt = 1`` every product and sum is the one the dense equations evaluate (the dense ones add
    only exact zeros), so states and covariances are bit-identical to :class:`Box3DModel`'s
    (checked in the tests). The orientation correction is the same code.
    """

    def __init__(self, noise: Box3DNoise = Box3DNoise()) -> None:
        super().__init__(noise)
        self._q = np.diag(self.kf.Q)[:7].copy()
        self._qv = np.diag(self.kf.Q)[7:].copy()
        self._r = np.diag(self.kf.R).copy()
        if np.count_nonzero(self.kf.Q - np.diag(np.diag(self.kf.Q))) or np.count_nonzero(
                self.kf.R - np.diag(np.diag(self.kf.R))):  # pragma: no cover - Box3DNoise is diagonal
            raise ValueError("BlockBox3DModel needs diagonal Q and R")
        d0 = np.diag(self.P0)
        self._p0 = np.concatenate([d0[:7], np.zeros(3), d0[7:]])
        self._dt = float(noise.dt)
        self._q_col, self._qv_col, self._r_col = self._q[:, None], self._qv[:, None], self._r[:, None]

    @staticmethod
    def _corrected_yaws(x_yaw: np.ndarray, z_yaw: np.ndarray):
        """:meth:`Box3DModel.correct_orientation` (same operations, same results) on the yaw
        entries; returns the new ``(state yaw, measured yaw)``, skipping steps that change nothing."""
        xy = _wrap(x_yaw)
        zy = _wrap(z_yaw)
        diff = np.abs(zy - xy)
        flip = (diff > _HALF_PI) & (diff < _THREE_HALF_PI)
        if np.count_nonzero(flip):
            xy = np.where(flip, _wrap(xy + np.pi), xy)
            far = np.abs(zy - xy) >= _THREE_HALF_PI
        else:  # xy unchanged: |zy - xy| is diff
            far = diff >= _THREE_HALF_PI
        if np.count_nonzero(far):
            xy = np.where(far, xy + np.where(zy > 0, 2 * np.pi, -2 * np.pi), xy)
        return xy, zy

    @classmethod
    def _correct_orientation(cls, x: np.ndarray, z: np.ndarray):
        """The orientation correction on the caller's copies ``x`` and ``z`` (changed in place)."""
        x[:, 3], z[:, 3] = cls._corrected_yaws(x[:, 3], z[:, 3])
        return x, z

    @staticmethod
    def full_covariance(Pb: np.ndarray) -> np.ndarray:
        """``(N, 13)`` block form -> ``(N, 10, 10)`` dense covariance."""
        n = Pb.shape[0]
        P = np.zeros((n, 10, 10))
        d = np.arange(7)
        P[:, d, d] = Pb[:, :7]
        v = np.arange(7, 10)
        P[:, v, v] = Pb[:, 10:]
        P[:, v - 7, v] = P[:, v, v - 7] = Pb[:, 7:10]
        return P

    cov_width = 13

    def initiate(self, boxes: np.ndarray):
        n = boxes.shape[0]
        x = np.zeros((n, 10))
        x[:, :7] = boxes_to_state(boxes)
        x[:, 3] = wrap_angle(x[:, 3])
        return x, np.broadcast_to(self._p0, (n, 13)).copy()

    initiate_compact = initiate  # the block form is this model's only form

    # field-major kernels (the track bank's rows: X (10, N), P (13, N), boxes (7, K)); the same
    # operations as predict / update above, so the results are bit-identical
    def initiate_compact_t(self, boxes_t: np.ndarray):
        n = boxes_t.shape[1]
        X = np.zeros((10, n))
        X[:7] = boxes_t[_BOX_TO_Z]
        X[3] = wrap_angle(X[3])
        P = np.empty((13, n))
        P[...] = self._p0[:, None]
        return X, P

    def predict_t(self, X: np.ndarray, P: np.ndarray) -> None:
        dt = self._dt
        D, C, V = P[:3], P[7:10], P[10:]
        if dt == 1.0:  # the same values without the (exact) products by 1, in place (no temporaries)
            X[:3] += X[7:]
            D += C  # D + C
            C += V  # cv = C + V
            D += C  # (D + C) + cv
            D += self._q_col[:3]
            X[3] = _wrap(X[3])
            P[3:7] += self._q_col[3:]
            V += self._qv_col
            return
        X[:3] += X[7:] * dt
        cv = C + V * dt
        D[...] = (D + C * dt) + cv * dt + self._q_col[:3]
        X[3] = _wrap(X[3])
        P[3:7] += self._q_col[3:]
        C[...] = cv
        V += self._qv_col

    def update_t(self, X: np.ndarray, P: np.ndarray, boxes_t: np.ndarray):
        z = boxes_t[_BOX_TO_Z]
        X = X.copy()
        X[3], z[3] = self._corrected_yaws(X[3], z[3])
        D, C, V = P[:7], P[7:10], P[10:]
        # the operations of update() below, with the results written into few buffers (fewer
        # fresh pages for large frames); every value is the same expression, so the same bits
        inv_s = np.add(D, self._r_col)
        np.divide(1.0, inv_s, out=inv_s)  # 1 / S, S = H P H^T + R is diagonal
        kv = C * inv_s[:3]  # K[7 + a, a]
        kd = np.multiply(D, inv_s, out=inv_s)  # K[i, i]
        y = np.subtract(z, X[:7], out=z)
        t = kv * y[:3]
        X[7:] += t
        X[:7] += np.multiply(kd, y, out=y)
        X[3] = _wrap(X[3])
        out = np.empty_like(P)
        o7, oc, o_v = out[:7], out[7:10], out[10:]
        np.subtract(D, np.multiply(kd, D, out=o7), out=o7)  # D - kd D
        np.subtract(C, np.multiply(kd[:3], C, out=oc), out=oc)  # C - kd C
        np.subtract(C, np.multiply(kv, D[:3], out=t), out=t)  # C - kv D
        oc += t
        oc *= 0.5  # (P + P^T) / 2
        np.subtract(V, np.multiply(kv, C, out=o_v), out=o_v)  # V - kv C
        return X, out

    def boxes_t(self, X: np.ndarray) -> np.ndarray:
        return X[:7][_Z_TO_BOX]

    def predict(self, x: np.ndarray, P: np.ndarray):
        if x.shape[0] == 0:
            return x, P
        dt = self._dt
        x = x.copy()
        x[:, :3] += x[:, 7:] * dt
        x[:, 3] = _wrap(x[:, 3])
        D, C, V = P[:, :3], P[:, 7:10], P[:, 10:]
        # (F P F^T)_pp = (P_pp + dt P_vp) + dt (P_pv + dt P_vv); _pv = P_pv + dt P_vv; _vv = P_vv
        cv = C + V * dt
        out = np.empty_like(P)
        out[:, :3] = (D + C * dt) + cv * dt + self._q[:3]
        out[:, 3:7] = P[:, 3:7] + self._q[3:]
        out[:, 7:10] = cv
        out[:, 10:] = V + self._qv
        return x, out

    def update(self, x: np.ndarray, P: np.ndarray, boxes: np.ndarray):
        if x.shape[0] == 0:
            return x, P
        x, z = self._correct_orientation(x.copy(), np.asarray(boxes, dtype=np.float64)[:, _BOX_TO_Z])
        D, C, V = P[:, :7], P[:, 7:10], P[:, 10:]
        inv_s = 1.0 / (D + self._r)  # S = H P H^T + R is diagonal
        kd = D * inv_s  # K[i, i]
        kv = C * inv_s[:, :3]  # K[7 + a, a]
        y = z - x[:, :7]
        x[:, :7] += kd * y
        x[:, 7:] += kv * y[:, :3]
        x[:, 3] = _wrap(x[:, 3])
        out = np.empty_like(P)
        out[:, :7] = D - kd * D
        out[:, 7:10] = ((C - kd[:, :3] * C) + (C - kv * D[:, :3])) * 0.5  # (P + P^T) / 2
        out[:, 10:] = V - kv * C
        return x, out
