"""SOT one-pass evaluation (seed 001 §IV): Success / Precision AUCs on hand-built cases."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.errors import InputError
from trackkit.eval import evaluate_ope


def test_perfect_2d_and_3d():
    b2 = np.array([[10, 10, 50, 80.0]] * 5)
    r = evaluate_ope(b2, b2.copy(), max_error=20.0)
    assert (r.success, r.precision) == (pytest.approx(100.0), pytest.approx(100.0))
    b3 = np.array([[1.0, 1.5, 10.0, 4.0, 1.6, 1.5, 0.3]] * 5)
    r3 = evaluate_ope(b3, b3.copy())
    assert (r3.success, r3.precision) == (pytest.approx(100.0), pytest.approx(100.0))


def test_3d_shifted_unit_cubes():
    # unit cubes shifted by 0.5 m along x: IoU = 0.5 / 1.5 = 1/3, centre error 0.5 m, every frame
    gt = np.array([[0.0, 0.0, 5.0, 1.0, 1.0, 1.0, 0.0]] * 4)
    pred = gt.copy()
    pred[:, 0] += 0.5
    r = evaluate_ope(gt, pred)
    np.testing.assert_allclose(r.overlaps, 1 / 3)
    np.testing.assert_allclose(r.errors, 0.5)
    # success plot is 1 up to t = 0.30 and 0 from 0.35: area 0.30 + 0.05 / 2
    assert r.success == pytest.approx(32.5)
    # precision plot (0..2 m, 0.1 m steps) is 0 below 0.5 m and 1 from 0.5 m: (0.1 / 2 + 1.5) / 2
    assert r.precision == pytest.approx(77.5)


def test_lost_frames_count_as_failures():
    gt = np.array([[0, 0, 10, 10.0]] * 4)
    pred = gt.copy()
    pred[2:] = np.nan                     # tracker gave no box
    r = evaluate_ope(gt, pred, max_error=20.0)
    # success: 1 at t = 0 (IoU 0 >= 0), 0.5 after; precision: 0.5 everywhere (error inf)
    assert r.success == pytest.approx(100 * ((1 + 0.5) / 2 * 0.05 + 0.5 * 0.95))
    assert r.precision == pytest.approx(50.0)
    assert evaluate_ope(gt, pred, max_error=20.0, skip_first=True).summary()["frames"] == 3


def test_sequences_pool_frames_and_shapes_are_checked():
    a = np.array([[0, 0, 10, 10.0]] * 2)
    b = np.array([[0, 0, 10, 10.0]] * 6)
    far = b + 100.0
    r = evaluate_ope([a, b], [a, far], max_error=20.0)
    assert r.summary()["frames"] == 8
    assert r.precision == pytest.approx(25.0)
    with pytest.raises(InputError):
        evaluate_ope(a, a[:, :3])


def test_perfect_rotated_boxes_score_100():
    from trackkit.eval.sot import evaluate_ope

    rng = np.random.default_rng(3)
    boxes = np.column_stack([rng.uniform(-10, 10, (20, 3)), rng.uniform(0.5, 3, (20, 3)), rng.uniform(-3, 3, 20)])
    res = evaluate_ope(boxes, boxes.copy())
    assert res.success == pytest.approx(100.0) and res.precision == pytest.approx(100.0)
