"""The batched Kalman filter equals N filterpy filters with the same F, H, Q, R (to 1e-9)."""
import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from trackkit.geometry.boxes2d import xyxy_to_xyah, xyxy_to_xysr
from trackkit.motion.kalman import BatchKalman, SortBoxModel, XYAHBoxModel, constant_velocity_matrices


def _random_boxes(rng, n):
    xy = rng.uniform(0, 800, (n, 2))
    return np.column_stack([xy, xy + rng.uniform(10, 200, (n, 2))])


def test_generic_filter_matches_filterpy():
    rng = np.random.default_rng(3)
    F, H = constant_velocity_matrices(n_pos=3, n_static=1, dt=0.5)
    Q = np.diag(rng.uniform(0.1, 2, F.shape[0]))
    R = np.diag(rng.uniform(0.5, 3, H.shape[0]))
    kf = BatchKalman(F, H, Q, R)
    n = 6
    x = rng.normal(size=(n, F.shape[0]))
    P = np.stack([np.eye(F.shape[0]) * rng.uniform(1, 10) for _ in range(n)])
    refs = []
    for i in range(n):
        f = KalmanFilter(dim_x=F.shape[0], dim_z=H.shape[0])
        f.F, f.H, f.Q, f.R, f.x, f.P = F.copy(), H.copy(), Q.copy(), R.copy(), x[i].reshape(-1, 1).copy(), P[i].copy()
        refs.append(f)
    for _ in range(25):
        x, P = kf.predict(x, P)
        z = rng.normal(size=(n, H.shape[0])) * 5
        x, P = kf.update(x, P, z)
        for i, f in enumerate(refs):
            f.predict()
            f.update(z[i])
    for i, f in enumerate(refs):
        np.testing.assert_allclose(x[i], f.x[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(P[i], f.P, rtol=0, atol=1e-9)


@pytest.mark.parametrize("model_cls,to_z", [(SortBoxModel, xyxy_to_xysr), (XYAHBoxModel, xyxy_to_xyah)])
def test_box_models_match_filterpy(model_cls, to_z):
    rng = np.random.default_rng(5)
    model = model_cls()
    boxes = _random_boxes(rng, 8)
    x, P = model.initiate(boxes)
    refs = []
    for i in range(len(boxes)):
        f = KalmanFilter(dim_x=x.shape[1], dim_z=4)
        f.F, f.H = model.kf.F.copy(), model.kf.H.copy()
        f.x, f.P = x[i].reshape(-1, 1).copy(), P[i].copy()
        refs.append(f)
    for _ in range(15):
        # per-track noise for the xyah model: reproduce with filterpy's Q/R per filter
        h_pred = x[:, 3]
        x, P = model.predict(x, P)
        z_boxes = boxes + rng.normal(0, 2, boxes.shape)
        h_upd = x[:, 3]
        x, P = model.update(x, P, z_boxes)
        for i, f in enumerate(refs):
            if model_cls is SortBoxModel:
                if f.x[6, 0] + f.x[2, 0] <= 0:
                    f.x[6, 0] = 0.0
                f.predict(Q=model.kf.Q)
                f.update(to_z(z_boxes[i]), R=model.kf.R)
            else:
                sp, sv = model.noise.std_position, model.noise.std_velocity
                std = np.array([sp * h_pred[i], sp * h_pred[i], 1e-2, sp * h_pred[i],
                                sv * h_pred[i], sv * h_pred[i], 1e-5, sv * h_pred[i]])
                f.predict(Q=np.diag(std ** 2))
                r = np.array([sp * h_upd[i], sp * h_upd[i], 1e-1, sp * h_upd[i]])
                f.update(to_z(z_boxes[i]), R=np.diag(r ** 2))
        for i, f in enumerate(refs):
            np.testing.assert_allclose(x[i], f.x[:, 0], rtol=0, atol=1e-9 * max(1.0, np.abs(f.x).max()))


def test_warp_moves_boxes_by_affine():
    model = SortBoxModel()
    boxes = np.array([[100, 100, 150, 200.0], [300, 50, 340, 120]])
    x, P = model.initiate(boxes)
    A = np.array([[2.0, 0, 10], [0, 2.0, -5]])  # scale 2, shift
    xw, Pw = model.warp(x, P, A)
    expected = boxes * 2 + np.array([10, -5, 10, -5])
    np.testing.assert_allclose(model.boxes(xw), expected, atol=1e-9)
    assert np.all(np.linalg.eigvalsh(Pw) > 0)


def test_gating_distance_is_mahalanobis():
    rng = np.random.default_rng(0)
    F, H = constant_velocity_matrices(2)
    kf = BatchKalman(F, H, R=np.eye(2) * 2)
    x = rng.normal(size=(3, 4))
    P = np.stack([np.eye(4) * (i + 1) for i in range(3)])
    z = rng.normal(size=(5, 2))
    d = kf.gating_distance(x, P, z)
    for i in range(3):
        S = H @ P[i] @ H.T + kf.R
        for j in range(5):
            r = z[j] - H @ x[i]
            assert abs(d[i, j] - r @ np.linalg.solve(S, r)) < 1e-9


def test_warp_transforms_covariance_like_the_state():
    """Warping then reading the state equals transforming the Gaussian by the same linear map."""
    rng = np.random.default_rng(4)
    for model in (SortBoxModel(), XYAHBoxModel()):
        x, P = model.initiate(np.array([[100, 100, 150, 200.0]]))
        x = x + rng.normal(0, 1, x.shape)
        A = np.array([[1.5, 0, 3], [0, 1.5, -2]])
        samples = x[0] + rng.multivariate_normal(np.zeros(x.shape[1]), P[0], size=4000)
        ws, _ = model.warp(samples, np.broadcast_to(P[0], (4000,) + P[0].shape), A)
        _, Pw = model.warp(x, P, A)
        np.testing.assert_allclose(np.diag(np.cov(ws.T)), np.diag(Pw[0]), rtol=0.1)
