"""The field-major 3D Kalman kernels the track bank runs (``BlockBox3DModel.predict_t`` / ``update_t``,
written in place for large frames) equal the dense filterpy-parity model bit for bit."""
import numpy as np
import pytest

from trackkit.motion.kalman3d import BlockBox3DModel, Box3DModel


@pytest.mark.parametrize("n", [1, 7, 3000])
def test_field_major_kernels_equal_the_dense_model_bitwise(n):
    rng = np.random.default_rng(n)
    dense, block = Box3DModel(), BlockBox3DModel()
    boxes = np.column_stack([rng.normal(0, 20, (n, 3)), rng.uniform(1, 5, (n, 3)), rng.uniform(-4, 4, n)])
    x, P = dense.initiate(boxes)
    X, C = block.initiate_compact_t(np.ascontiguousarray(boxes.T))
    for _ in range(12):
        x, P = dense.predict(x, P)
        block.predict_t(X, C)  # in place
        np.testing.assert_array_equal(X.T, x)
        np.testing.assert_array_equal(block.full_covariance(C.T), P)
        rows = np.flatnonzero(rng.random(n) < 0.7)
        meas = boxes[rows] + rng.normal(0, 0.5, (len(rows), 7))
        meas[:, 6] += rng.choice([0.0, np.pi, 3.0, -5.0], len(rows))  # flips and wraps: orientation correction
        meas_t = np.ascontiguousarray(meas.T)
        Xr, Cr, mt = X[:, rows], C[:, rows], meas_t.copy()
        Xu, Cu = block.update_t(Xr, Cr, meas_t)
        # inputs are not changed (the bank passes copies, other callers may not)
        assert np.array_equal(Xr, X[:, rows]) and np.array_equal(Cr, C[:, rows]) and np.array_equal(mt, meas_t)
        x[rows], P[rows] = dense.update(x[rows], P[rows], meas)
        X[:, rows], C[:, rows] = Xu, Cu
        np.testing.assert_array_equal(X.T, x)
        np.testing.assert_array_equal(block.full_covariance(C.T), P)
