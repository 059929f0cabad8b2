"""The block-diagonal 3D Kalman model the trackers use equals the dense filterpy-parity model bit for bit."""
import numpy as np

from trackkit.motion.kalman3d import BlockBox3DModel, Box3DModel


def test_block_model_is_bit_identical_to_dense_model():
    rng = np.random.default_rng(7)
    dense, block = Box3DModel(), BlockBox3DModel()
    n = 40
    boxes = np.column_stack([rng.normal(0, 20, (n, 3)), rng.uniform(1, 5, (n, 3)), rng.uniform(-4, 4, n)])
    x1, P1 = dense.initiate(boxes)
    x2, P2 = block.initiate(boxes)
    assert P2.shape == (n, 13)
    np.testing.assert_array_equal(block.full_covariance(P2), P1)
    for _ in range(25):
        x1, P1 = dense.predict(x1, P1)
        x2, P2 = block.predict(x2, P2)
        rows = np.flatnonzero(rng.random(n) < 0.7)
        meas = boxes[rows] + rng.normal(0, 0.5, (len(rows), 7))
        meas[:, 6] += rng.choice([0.0, np.pi, 3.0, -5.0], len(rows))  # flips and wraps: orientation correction
        before = x2[rows].copy()
        x1[rows], P1[rows] = dense.update(x1[rows], P1[rows], meas)
        upd = block.update(x2[rows], P2[rows], meas)
        np.testing.assert_array_equal(x2[rows], before)  # inputs are not changed in place
        x2[rows], P2[rows] = upd
        np.testing.assert_array_equal(x2, x1)
        np.testing.assert_array_equal(block.full_covariance(P2), P1)
    np.testing.assert_array_equal(block.boxes(x2), dense.boxes(x1))
