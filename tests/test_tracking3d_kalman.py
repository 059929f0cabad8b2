"""The batched 3D Kalman equals N filterpy KalmanFilters driven the AB3DMOT way (to 1e-9)."""
from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter

from trackkit.motion.kalman3d import Box3DModel, boxes_to_state


def _filterpy_ab3d(z0: np.ndarray) -> KalmanFilter:
    kf = KalmanFilter(dim_x=10, dim_z=7)
    kf.F = np.eye(10)
    kf.F[0, 7] = kf.F[1, 8] = kf.F[2, 9] = 1.0
    kf.H = np.eye(7, 10)
    kf.P[7:, 7:] *= 1000.0
    kf.P *= 10.0
    kf.Q[7:, 7:] *= 0.01
    kf.x[:7, 0] = z0
    return kf


def _wrap(a: float) -> float:
    # the per-object form of the wrap, written with branches as in a scalar implementation
    while a >= np.pi:
        a -= 2 * np.pi
    while a < -np.pi:
        a += 2 * np.pi
    return a


def _scalar_update(kf: KalmanFilter, z: np.ndarray) -> None:
    z = z.copy()
    kf.x[3, 0] = _wrap(kf.x[3, 0])
    z[3] = _wrap(z[3])
    if np.pi / 2 < abs(z[3] - kf.x[3, 0]) < 3 * np.pi / 2:
        kf.x[3, 0] = _wrap(kf.x[3, 0] + np.pi)
    if abs(z[3] - kf.x[3, 0]) >= 3 * np.pi / 2:
        kf.x[3, 0] += 2 * np.pi if z[3] > 0 else -2 * np.pi
    kf.update(z)
    kf.x[3, 0] = _wrap(kf.x[3, 0])


def test_batched_3d_kalman_matches_filterpy():
    rng = np.random.default_rng(7)
    n, steps = 12, 25
    boxes = np.column_stack([rng.uniform(-20, 20, (n, 3)), rng.uniform(0.5, 5, (n, 3)),
                             rng.uniform(-np.pi, np.pi, n)])
    vel = rng.normal(0, 0.5, (n, 3))
    model = Box3DModel()
    x, P = model.initiate(boxes)
    ref = [_filterpy_ab3d(boxes_to_state(boxes[i:i + 1])[0]) for i in range(n)]
    for kf in ref:
        kf.x[3, 0] = _wrap(kf.x[3, 0])
    for t in range(steps):
        x, P = model.predict(x, P)
        for kf in ref:
            kf.predict()
            kf.x[3, 0] = _wrap(kf.x[3, 0])
        truth = boxes.copy()
        truth[:, :3] += vel * (t + 1)
        meas = truth + rng.normal(0, 0.1, truth.shape)
        # some detections face backwards (yaw + pi), some wrap around by 2 pi
        meas[rng.random(n) < 0.3, 6] += np.pi
        meas[rng.random(n) < 0.2, 6] -= 2 * np.pi
        rows = np.nonzero(rng.random(n) < 0.8)[0]  # not every track is matched every frame
        x[rows], P[rows] = model.update(x[rows], P[rows], meas[rows])
        for i in rows:
            _scalar_update(ref[i], boxes_to_state(meas[i:i + 1])[0])
        np.testing.assert_allclose(x, np.stack([kf.x[:, 0] for kf in ref]), atol=1e-9, rtol=0)
        np.testing.assert_allclose(P, np.stack([kf.P for kf in ref]), atol=1e-9, rtol=1e-12)
    assert (x[:, 3] >= -np.pi).all() and (x[:, 3] < np.pi).all()


def test_orientation_correction_flips_backward_detection():
    model = Box3DModel()
    box = np.array([[0.0, 0.0, 10.0, 4.0, 2.0, 1.5, 0.1]])
    x, P = model.initiate(box)
    x, P = model.predict(x, P)
    back = box.copy()
    back[0, 6] = 0.1 + np.pi  # the same car, detected facing backwards
    x2, _ = model.update(x, P, back)
    # the state turned round to meet the measurement instead of spinning through pi/2
    assert abs(abs(x2[0, 3]) - (np.pi - 0.1)) < 1e-6 or abs(x2[0, 3] - (0.1 - np.pi)) < 1e-6
    near = box.copy()
    near[0, 6] = 0.1 + 2 * np.pi  # a 2 pi wrap is no change at all
    x3, _ = model.update(x, P, near)
    assert abs(x3[0, 3] - 0.1) < 1e-9
