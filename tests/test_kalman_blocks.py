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
