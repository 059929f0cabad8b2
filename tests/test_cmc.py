"""Camera-motion compensation: estimators recover the synthetic camera's true motion; warps agree."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.datasets.synthetic import moving_camera_scene, scenario
from trackkit.motion.cmc import (
    IDENTITY,
    CameraMotionCompensator,
    CMCConfig,
    apply_to_boxes,
    apply_to_points,
    compose,
    estimate_ecc,
    estimate_from_detections,
    estimate_orb,
    fit_transform,
    homography_to_affine,
)
from trackkit.motion.kalman import SortBoxModel, XYAHBoxModel

PROBE = np.array([[100.0, 100.0], [860.0, 100.0], [480.0, 270.0], [100.0, 440.0], [860.0, 440.0]])


def _err(A, B):
    return float(np.abs(apply_to_points(A, PROBE) - apply_to_points(B, PROBE)).max())


def _similarity(angle_deg, scale, t):
    a = np.deg2rad(angle_deg)
    return np.array([[scale * np.cos(a), -scale * np.sin(a), t[0]], [scale * np.sin(a), scale * np.cos(a), t[1]]])


@pytest.fixture(scope="module")
def event_pairs():
    """(prev frame, cur frame, true A, scene, frame) at abrupt-motion frames of two scenes."""
    out = []
    for name in ("sudden_turn", "sudden_climb", "hover_rotation"):
        s = moving_camera_scene(scenario(name, n_frames=70), seed=3)
        scale = np.sqrt(np.abs(np.linalg.det(s.steps[:, :, :2])))
        moved = np.abs(s.steps[:, :, 2]).sum(1) + 400 * np.abs(scale - 1)
        f = int(np.argmax(moved[1:])) + 2  # the frame with the largest camera jump
        out.append((s.render(f - 1), s.render(f), s.steps[f - 1], s, f))
    return out


@pytest.mark.parametrize("model", ["translation", "similarity", "affine", "homography"])
def test_fit_transform_with_outliers(model):
    rng = np.random.default_rng(0)
    A = _similarity(8, 1.2, (30, -12)) if model != "translation" else np.array([[1, 0, 30.0], [0, 1, -12.0]])
    src = rng.uniform(0, 500, (60, 2))
    dst = apply_to_points(A, src) + rng.normal(0, 0.3, src.shape)
    dst[:20] = rng.uniform(0, 500, (20, 2))  # a third are outliers
    est, inl = fit_transform(src, dst, model, threshold=2.0)
    assert est is not None and inl[20:].mean() > 0.9 and inl[:20].mean() < 0.2
    assert _err(est, A) < 1.5
    assert fit_transform(src[:1], dst[:1], model)[0] is None


def test_homography_of_an_affine_is_that_affine():
    A = _similarity(-5, 0.9, (4, 7))
    H = np.vstack([A, [0, 0, 1]])
    np.testing.assert_allclose(homography_to_affine(H, 960, 540), A, atol=1e-9)


def test_ecc_and_orb_recover_the_true_camera_step(event_pairs):
    for prev, cur, A, s, f in event_pairs:
        boxes = s.dets[s.dets[:, 0] == f, 1:5]
        orb = estimate_orb(prev, cur, mask_boxes_cur=boxes)
        assert orb is not None and _err(orb, A) < 5.0, (s.name, f)
        ecc = estimate_ecc(prev, cur, init=orb, mask_boxes=boxes)
        assert ecc is not None and _err(ecc, A) < 1.5, (s.name, f)


def test_from_detections_recovers_the_true_camera_step(event_pairs):
    for _, _, A, s, f in event_pairs:
        prev = s.dets[s.dets[:, 0] == f - 1]
        cur = s.dets[s.dets[:, 0] == f]
        est, pairs = estimate_from_detections(prev[:, 1:5], cur[:, 1:5])
        assert est is not None
        # objects move on their own by up to 2.5 px/frame (x scale): a few px is the floor
        assert _err(est, A) < 8.0, (s.name, f)
        same = cur[pairs[:, 0], 6] == prev[pairs[:, 1], 6]
        assert same.mean() > 0.8


def test_compensator_first_frame_identity_then_estimates(event_pairs):
    prev, cur, A, s, f = event_pairs[0]
    cmc = CameraMotionCompensator(CMCConfig("ecc", scale=0.35))
    np.testing.assert_array_equal(cmc.estimate(prev), IDENTITY)
    est = cmc.estimate(cur, cur_boxes=s.dets[s.dets[:, 0] == f, 1:5])
    assert cmc.last_source == "ecc" and _err(est, A) < 1.5
    # without frames it falls back to the detection sets
    det = CameraMotionCompensator(CMCConfig("detections"))
    est = det.estimate(None, cur_boxes=s.dets[s.dets[:, 0] == f, 1:5], prev_boxes=s.dets[s.dets[:, 0] == f - 1, 1:5])
    assert det.last_source == "detections" and _err(est, A) < 8.0


@pytest.mark.parametrize("model_cls", [SortBoxModel, XYAHBoxModel])
def test_state_warp_moves_boxes_like_the_image(model_cls):
    rng = np.random.default_rng(1)
    c = rng.uniform(50, 500, (10, 2))
    wh = rng.uniform(10, 40, (10, 2))
    boxes = np.concatenate([c - wh / 2, c + wh / 2], 1)
    model = model_cls()
    x, P = model.initiate(boxes)
    A = _similarity(0.0, 1.4, (25, -40))  # zoom + shift (no rotation: axis-aligned boxes stay exact)
    x2, P2 = model.warp(x, P, A)
    np.testing.assert_allclose(model.boxes(x2), apply_to_boxes(A, boxes), atol=1e-9)
    assert np.all(np.linalg.eigvalsh(P2) > 0)
    B = _similarity(10.0, 0.8, (5, 5))
    np.testing.assert_allclose(apply_to_points(compose(B, A), c), apply_to_points(B, apply_to_points(A, c)))
