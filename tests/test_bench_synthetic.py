"""The synthetic crowd generator keeps its promises: layout, determinism, rates, motion, truth."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trackkit.datasets.synthetic import crowd_scene
from trackkit.geometry.boxes2d import iou_matrix


def test_layout_and_determinism():
    a = crowd_scene(50, 20, seed=3)
    b = crowd_scene(50, 20, seed=3)
    c = crowd_scene(50, 20, seed=4)
    assert len(a) == 20
    for fa, fb in zip(a, b):
        assert fa.dtype == np.float64 and fa.ndim == 2 and fa.shape[1] == 6
        np.testing.assert_array_equal(fa, fb)
    assert any(len(fa) != len(fc) or not np.array_equal(fa, fc) for fa, fc in zip(a, c))


@settings(max_examples=25, deadline=None)
@given(n=st.integers(0, 60), frames=st.integers(0, 8), seed=st.integers(0, 2**31 - 1),
       motion=st.sampled_from(["linear", "random_walk", "mixed"]))
def test_every_frame_is_a_valid_detection_array(n, frames, seed, motion):
    dets, truth = crowd_scene(n, frames, seed=seed, motion=motion, return_truth=True)
    assert len(dets) == len(truth.boxes) == len(truth.det_ids) == frames
    w, h = truth.image_size
    for d, gt, ids in zip(dets, truth.boxes, truth.det_ids):
        assert np.isfinite(d).all()
        assert (d[:, 2] >= d[:, 0]).all() and (d[:, 3] >= d[:, 1]).all()
        assert ((d[:, 4] > 0) & (d[:, 4] < 1)).all() and (d[:, 5] == 0).all()
        assert len(ids) == len(d)
        assert gt.shape == (n, 5)
        np.testing.assert_array_equal(gt[:, 4], np.arange(1, n + 1))
        # objects stay in view (reflected at the border)
        assert (gt[:, :2] >= -1e-9).all() and (gt[:, 2] <= w + 1e-9).all() and (gt[:, 3] <= h + 1e-9).all()
        true_ids = ids[ids > 0]
        assert len(np.unique(true_ids)) == len(true_ids)  # at most one detection per object


def test_true_detections_sit_on_their_object():
    dets, truth = crowd_scene(100, 10, seed=1, miss_rate=0.0, fp_rate=0.0, return_truth=True)
    for d, gt, ids in zip(dets, truth.boxes, truth.det_ids):
        assert len(d) == 100 and sorted(ids.tolist()) == list(range(1, 101))
        iou = iou_matrix(d[:, :4], gt[ids - 1, :4])
        assert np.diag(iou).min() > 0.7


def test_miss_fp_and_low_score_rates():
    n, frames = 200, 60
    dets, truth = crowd_scene(n, frames, seed=7, miss_rate=0.2, fp_rate=0.1, low_score_rate=0.25,
                              return_truth=True)
    ids = np.concatenate(truth.det_ids)
    scores = np.concatenate([d[:, 4] for d in dets])
    assert (ids > 0).sum() / (n * frames) == pytest.approx(0.8, abs=0.02)
    assert (ids == 0).sum() / (n * frames) == pytest.approx(0.1, abs=0.01)
    true_scores, fp_scores = scores[ids > 0], scores[ids == 0]
    assert (true_scores < 0.3).mean() == pytest.approx(0.25, abs=0.02)
    assert fp_scores.max() < 0.5 and true_scores[true_scores >= 0.3].min() >= 0.5


def test_linear_motion_is_constant_velocity_away_from_the_border():
    _, truth = crowd_scene(30, 12, seed=2, motion="linear", speed=1.0, return_truth=True)
    c = np.stack([(b[:, :2] + b[:, 2:4]) / 2 for b in truth.boxes])  # (T, n, 2)
    accel = np.abs(np.diff(c, n=2, axis=0)).max(axis=(0, 2))
    assert (accel < 1e-9).mean() > 0.8  # all but the objects that bounced
    _, walk = crowd_scene(30, 12, seed=2, motion="random_walk", return_truth=True)
    cw = np.stack([(b[:, :2] + b[:, 2:4]) / 2 for b in walk.boxes])
    assert (np.abs(np.diff(cw, n=2, axis=0)).max(axis=(0, 2)) > 1e-3).all()


@pytest.mark.parametrize("n", [10, 1000])
def test_default_scene_keeps_density(n):
    _, truth = crowd_scene(n, 1, seed=0, coverage=0.1, return_truth=True)
    b = truth.boxes[0]
    w, h = truth.image_size
    covered = ((b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])).sum() / (w * h)
    assert covered == pytest.approx(0.1, rel=0.05)
    assert w / h == pytest.approx(16 / 9)


def test_explicit_image_size_and_bad_arguments():
    _, truth = crowd_scene(20, 2, seed=0, image_size=(640, 480), return_truth=True)
    assert truth.image_size == (640.0, 480.0)
    with pytest.raises(ValueError):
        crowd_scene(-1, 5)
    with pytest.raises(ValueError):
        crowd_scene(5, 5, motion="teleport")
