"""The elementwise block-diagonal Kalman path equals the dense batched path bit for bit."""
import numpy as np
import pytest

from trackkit.motion.kalman import SortBoxModel, XYAHBoxModel


class _DenseOnly:
    """Stands in for a model's block plan: always declines, so the dense path runs."""

    def predict(self, *args, **kwargs):
        return None

    def update(self, *args, **kwargs):
        return None


def _boxes(rng, n):
    xy = rng.uniform(0, 500, (n, 2))
    return np.hstack([xy, xy + rng.uniform(5, 80, (n, 2))])


def _dense(model):
    dense = type(model)()
    dense._blocks = _DenseOnly()
    return dense


@pytest.mark.parametrize("model_cls", [SortBoxModel, XYAHBoxModel])
def test_block_path_equals_dense_bitwise(model_cls):
    rng = np.random.default_rng(0)
    model = model_cls()
    assert model._blocks.min_rows <= 64
    dense = _dense(model)
    boxes = _boxes(rng, 64)
    x, P = model.initiate(boxes)
    for step in range(25):
        xb, Pb = model.predict(x, P)
        xd, Pd = dense.predict(x, P)
        assert np.array_equal(xb, xd) and np.array_equal(Pb, Pd)
        boxes = boxes + rng.normal(0, 2.0, boxes.shape)
        rows = rng.permutation(64)[:48]  # a subset of tracks is updated, as in a tracker
        xu, Pu = model.update(xd[rows], Pd[rows], boxes[rows])
        xe, Pe = dense.update(xd[rows], Pd[rows], boxes[rows])
        assert np.array_equal(xu, xe) and np.array_equal(Pu, Pe)
        x, P = xd.copy(), Pd.copy()
        x[rows], P[rows] = xe, Pe


@pytest.mark.parametrize("model_cls", [SortBoxModel, XYAHBoxModel])
def test_rotating_warp_takes_the_dense_path(model_cls):
    rng = np.random.default_rng(1)
    model = model_cls()
    dense = _dense(model)
    x, P = model.initiate(_boxes(rng, 64))
    x, P = model.predict(x, P)
    c, s = np.cos(0.1), np.sin(0.1)
    x, P = model.warp(x, P, np.array([[c, -s, 3.0], [s, c, -2.0]]))
    assert np.abs(P[:, 0, 1]).max() > 0  # the rotation couples u and v
    assert model._blocks.predict(x, P, np.ones(x.shape[1])) is None
    xb, Pb = model.predict(x, P)
    xd, Pd = dense.predict(x, P)
    assert np.array_equal(xb, xd) and np.array_equal(Pb, Pd)
    z = model.boxes(xd) + 1.0
    xb, Pb = model.update(xd, Pd, z)
    xe, Pe = dense.update(xd, Pd, z)
    assert np.array_equal(xb, xe) and np.array_equal(Pb, Pe)


@pytest.mark.parametrize("model_cls", [SortBoxModel, XYAHBoxModel])
@pytest.mark.parametrize("n", [3, 64])
def test_compact_field_major_equals_dense_bitwise(model_cls, n):
    """The track bank's path (compact covariance, field-major rows) equals the dense path."""
    rng = np.random.default_rng(2)
    model = model_cls()
    boxes = _boxes(rng, n)
    x, P = model.initiate(boxes)
    X, C = model.initiate_compact_t(np.ascontiguousarray(boxes.T))
    assert C.shape == (model.cov_width, n)
    assert np.array_equal(X.T, x) and np.array_equal(model.dense(C.T), P)
    for _ in range(20):
        x, P = model.predict(x, P)
        model.predict_t(X, C)
        assert np.array_equal(X.T, x) and np.array_equal(model.dense(C.T), P)
        assert np.array_equal(model.boxes_t(X).T, model.boxes(x), equal_nan=True)
        boxes = boxes + rng.normal(0, 2.0, boxes.shape)
        rows = rng.permutation(n)[: max(1, 3 * n // 4)]
        xu, Pu = model.update(x[rows], P[rows], boxes[rows])
        Xu, Cu = model.update_t(X[:, rows], C[:, rows], np.ascontiguousarray(boxes[rows].T))
        assert np.array_equal(Xu.T, xu) and np.array_equal(model.dense(Cu.T), Pu)
        x[rows], P[rows] = xu, Pu
        X[:, rows], C[:, rows] = Xu, Cu


def test_compact_and_dense_banks_track_identically():
    """SORT with the bank's compact covariances equals SORT with dense ones, frame by frame."""
    from trackkit.datasets.synthetic import crowd_scene
    from trackkit.trackers import SORT

    class DenseSORT(SORT):
        compact_covariance = False

    frames = crowd_scene(40, 60, seed=3)
    a, b = SORT(), DenseSORT()
    assert a.bank.P.shape == (0, 10) and b.bank.P.shape == (0, 7, 7)
    for dets in frames:
        assert np.array_equal(a.update_array(dets), b.update_array(dets))
    assert np.array_equal(a.model.dense(a.bank.P), b.bank.P)


def test_compact_bank_refuses_a_dense_covariance():
    from trackkit.trackers import SORT

    t = SORT()
    t.update_array(np.array([[10, 10, 50, 90, 0.9, 0]], dtype=float))
    with pytest.raises(ValueError, match="compact"):
        t.bank.P = np.zeros((1, 7, 7))
