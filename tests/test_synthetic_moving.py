"""Moving-camera scenes: deterministic, camera motions as configured, MOT files that `trackkit eval` scores."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from trackkit.datasets.synthetic import PALETTE, SCENARIOS, moving_camera_scene, scenario
from trackkit.geometry.boxes2d import iou_matrix
from trackkit.io.mot import read_mot


def _scales(steps):
    return np.sqrt(np.abs(np.linalg.det(steps[:, :, :2])))


def _angles(steps):
    return np.degrees(np.arctan2(steps[:, 1, 0], steps[:, 0, 0]))


def test_deterministic_and_seeded():
    a = moving_camera_scene(scenario("sudden_turn", n_frames=40), seed=5)
    b = moving_camera_scene(scenario("sudden_turn", n_frames=40), seed=5)
    c = moving_camera_scene(scenario("sudden_turn", n_frames=40), seed=6)
    np.testing.assert_array_equal(a.gt, b.gt)
    np.testing.assert_array_equal(a.dets, b.dets)
    np.testing.assert_array_equal(a.render(7), b.render(7))
    assert a.dets.shape != c.dets.shape or not np.array_equal(a.dets, c.dets)


def test_scenario_names_and_overrides():
    assert any("smooth" in n for n in SCENARIOS)
    cfg = scenario("sudden_climb", n_objects=10, camera__scale_factor=(2.0, 2.0))
    assert cfg.n_objects == 10 and cfg.camera.scale_factor == (2.0, 2.0) and cfg.camera.kind == "climb"
    with pytest.raises(KeyError):
        scenario("nope")


def test_camera_motions_are_what_they_say():
    T = 150
    smooth = moving_camera_scene(scenario("smooth_flight", n_frames=T), 1)
    assert np.allclose(_scales(smooth.steps), 1.0) and np.abs(_angles(smooth.steps)).max() < 0.1
    assert np.abs(smooth.steps[1:, :, 2]).max() < 3.0 and not smooth.blur.any()
    climb = moving_camera_scene(scenario("sudden_climb", n_frames=T), 1)
    total = np.exp(np.abs(np.diff(np.log(np.cumprod(_scales(climb.steps))))))
    assert (total > 1.1).sum() >= 2           # sudden zooms happen, in few frames each
    hover = moving_camera_scene(scenario("hover_rotation", n_frames=T), 1)
    rate = np.abs(_angles(hover.steps))
    assert rate.max() >= 2.0 and (rate < 0.01).any()  # rotation starts and stops
    assert np.allclose(_scales(hover.steps), 1.0)
    turn = moving_camera_scene(scenario("sudden_turn", n_frames=T), 1)
    assert turn.blur.sum() >= 3
    jump = np.linalg.norm(turn.steps[:, :, 2], axis=1)
    assert jump[turn.blur].min() > jump[~turn.blur][1:].max()  # blurred frames are the jumps
    # blur-like misses: far fewer true detections per object in blurred frames
    recall = []
    for blurred in (True, False):
        frames = np.nonzero(turn.blur == blurred)[0] + 1
        n_gt = np.isin(turn.gt[:, 0], frames).sum()
        n_tp = (np.isin(turn.dets[:, 0], frames) & (turn.dets[:, 6] > 0)).sum()
        recall.append(n_tp / n_gt)
    assert recall[0] < recall[1] - 0.2


def test_detections_sit_on_their_ground_truth():
    s = moving_camera_scene(scenario("mixed_small", n_frames=30), 2)
    ious = []
    for f in range(1, 31):
        g = s.gt[s.gt[:, 0] == f]
        d = s.dets[(s.dets[:, 0] == f) & (s.dets[:, 6] > 0)]
        rows = np.searchsorted(g[:, 1], d[:, 6])
        assert np.array_equal(g[rows, 1], d[:, 6])
        ious.append(np.diag(iou_matrix(d[:, 1:5], g[rows, 2:6])))
    ious = np.concatenate(ious)
    assert np.median(ious) > 0.7 and (ious > 0.5).mean() > 0.9
    assert (s.dets[:, 6] == 0).any()  # false positives exist


def test_render_draws_objects_in_their_colour():
    s = moving_camera_scene(scenario("smooth_flight", n_frames=5), 3)
    img = s.render(3).astype(int)
    g = s.gt[(s.gt[:, 0] == 3) & (s.gt[:, 6] > 0.99)]
    c = np.round((g[:, 2:4] + g[:, 4:6]) / 2).astype(int)
    colours = PALETTE[s.colour_index[g[:, 1].astype(int)]].astype(int)
    close = np.abs(img[c[:, 1], c[:, 0]] - colours).max(axis=1) <= 8
    assert close.mean() > 0.8  # overlapping objects may hide a few


def test_written_files_evaluate_with_trackkit_eval(tmp_path):
    s = moving_camera_scene(scenario("hover_rotation", n_frames=25), 4)
    seq = s.write(tmp_path)
    gt = read_mot(seq / "gt" / "gt.txt", "gt")
    det = read_mot(seq / "det" / "det.txt", "det")
    assert len(gt.ids) == len(s.gt) and len(det.ids) == len(s.dets)
    # a perfect tracker: the ground truth itself as the result
    pred = tmp_path / "perfect.txt"
    pred.write_text((seq / "gt" / "gt.txt").read_text())
    out = tmp_path / "m.json"
    r = subprocess.run([sys.executable, "-m", "trackkit", "eval", "--gt", str(seq / "gt" / "gt.txt"),
                        "--pred", str(pred), "--json", str(out), "--quiet"], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    text = out.read_text()
    data = json.loads(text)
    flat = json.dumps(data)
    assert '"MOTA": 100.0' in flat and '"IDF1": 100.0' in flat


def test_every_non_negative_seed_renders_deterministically():
    """Issue 15: seeds >= 21,475 overflowed OpenCV's C-int RNG seed; old seeds keep their frames."""
    from trackkit.datasets.synthetic import render_noise_seed
    from trackkit.errors import InputError

    cfg = scenario("sudden_turn", n_frames=6)
    for seed in (21_475, 10**12, 2**64 + 3):
        a, b = moving_camera_scene(cfg, seed=seed), moving_camera_scene(cfg, seed=seed)
        np.testing.assert_array_equal(a.dets, b.dets)
        fa, fb = a.render(4), b.render(4)
        np.testing.assert_array_equal(fa, fb)
        assert fa.shape == (cfg.height, cfg.width, 3) and fa.dtype == np.uint8
    # the noise differs between large seeds and between frames (not one constant stream)
    big = [render_noise_seed(s, f) for s in (10**12, 10**12 + 1) for f in (1, 2)]
    assert len(set(big)) == 4 and all(-(2**31) <= v < 0 for v in big)
    # the mapping is unchanged where it did not overflow (published numbers stay valid)
    assert render_noise_seed(5, 7) == 5 * 100003 + 7
    assert render_noise_seed(21_474, 10) == 21_474 * 100003 + 10
    assert render_noise_seed(21_474, 19_225) == 2**31 - 1  # the last pair that fits a C int
    assert render_noise_seed(21_474, 19_226) < 0 and render_noise_seed(21_475, 1) < 0
    # render() draws its noise from exactly that seed (checked against the pre-fix code: frames
    # of seeds 0, 5 and 21,474 are byte-identical)
    import cv2

    small = moving_camera_scene(cfg, seed=5)
    cv2.setRNGSeed(0)
    before = small.render(3)
    cv2.setRNGSeed(12345)  # the global RNG state must not leak into the frame
    np.testing.assert_array_equal(before, small.render(3))
    with pytest.raises(InputError):
        moving_camera_scene(cfg, seed=-1)
    with pytest.raises(InputError):
        moving_camera_scene(cfg, seed=1.5)
