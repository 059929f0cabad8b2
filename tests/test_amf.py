"""AMF tracker: mode selection, reuse of LMOT, identity kept through camera jumps."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from trackkit.association.adaptive import ModeConfig, MotionMode, select_mode
from trackkit.core import Detections
from trackkit.datasets.synthetic import crowd_scene, moving_camera_scene, scenario
from trackkit.errors import InputError
from trackkit.trackers import make_tracker
from trackkit.trackers.amf import AMF, AMFConfig
from trackkit.trackers.lmot import LMOT, LMOTConfig


def test_select_mode_threshold_is_a_ratio_of_tracks():
    assert select_mode(6, 10) == MotionMode.NORMAL
    assert select_mode(5, 10) == MotionMode.ABNORMAL
    assert select_mode(0, 2) == MotionMode.NORMAL  # too few tracks to judge
    assert select_mode(1, 4, ModeConfig(threshold=0.25)) == MotionMode.NORMAL


def test_amf_equals_lmot_when_always_normal():
    """With the mode switch and refinements off, AMF *is* LMOT's pipeline (shared stages)."""
    frames = crowd_scene(40, 60, seed=3)
    amf = make_tracker("amf", mode_threshold=0.0, refine_motion=False, appearance="none")
    # AMF keeps the LMOT values it was measured with (issue 14 changed LMOT's defaults): compare at those
    lmot = LMOT(LMOTConfig(**{f.name: getattr(amf.config, f.name) for f in dataclasses.fields(LMOTConfig)}))
    for dets in frames:
        np.testing.assert_array_equal(lmot.update_array(dets), amf.update_array(dets))


def _grid_scene(shift):
    rng = np.random.default_rng(0)
    c = rng.uniform(50, 900, (40, 2))
    wh = rng.uniform(18, 30, (40, 2))
    base = np.concatenate([c - wh / 2, c + wh / 2], 1)
    frames = [base + rng.normal(0, 0.5, base.shape) for _ in range(6)]
    frames.append(base + np.array([shift, shift / 2, shift, shift / 2]))  # the camera jumps
    frames.append(frames[-1] + rng.normal(0, 0.5, base.shape))
    return frames


@pytest.mark.parametrize("cmc", ["none", "detections"])
def test_ids_survive_a_camera_jump(cmc):
    frames = _grid_scene(120.0)
    lmot, amf = make_tracker("lmot"), make_tracker("amf", cmc=cmc)
    for boxes in frames:
        dets = Detections(boxes, np.full(len(boxes), 0.9))
        out_l, out_a = lmot.update(dets), amf.update(dets)
        if len(out_a) == len(boxes):
            before = out_a.ids[np.argsort(out_a.det_index)]
    assert len(out_a) == 40 and np.array_equal(out_a.ids[np.argsort(out_a.det_index)], before)
    assert np.abs(amf.last_warp[:, 2]).max() < 5  # frame after the jump: no further motion
    assert len(set(out_l.ids.tolist()) & set(before.tolist())) <= 3  # LMOT lost (nearly) every track


def test_jump_frame_is_abnormal_and_warp_recovered():
    frames = _grid_scene(120.0)
    amf = make_tracker("amf")
    for boxes in frames[:-1]:
        amf.update(Detections(boxes, np.full(len(boxes), 0.9)))
    assert amf.last_mode == MotionMode.ABNORMAL
    np.testing.assert_allclose(amf.last_warp[:, 2], [120.0, 60.0], atol=2.0)
    np.testing.assert_allclose(amf.last_warp[:, :2], np.eye(2), atol=0.02)


def test_relation_filter_without_consistency_is_the_seed_path():
    frames = _grid_scene(120.0)
    amf = AMF(AMFConfig(consistency=False, refine_motion=False))
    for boxes in frames[:-1]:
        out = amf.update(Detections(boxes, np.full(len(boxes), 0.9)))
    assert amf.last_mode == MotionMode.ABNORMAL
    assert len(out) >= 30  # the relation filter alone re-identified most tracks


def test_fewer_identity_switches_than_lmot_on_a_turning_camera(tmp_path):
    from trackkit.eval.mot import evaluate_mot
    from trackkit.io.mot import iter_mot_detections, write_mot_results

    s = moving_camera_scene(scenario("sudden_turn", n_frames=80), seed=11)
    seq = s.write(tmp_path)
    res = {}
    for name, kw in (("lmot", {}), ("amf", {})):
        tr = make_tracker(name, **kw)
        out = [(f, tr.update(d, s.render(f) if name == "amf" else None))
               for f, d in iter_mot_detections(seq / "det" / "det.txt", last=s.n_frames)]
        write_mot_results(tmp_path / f"{name}.txt", out)
        res[name] = evaluate_mot(seq / "gt" / "gt.txt", tmp_path / f"{name}.txt", num_frames=s.n_frames)
    assert res["amf"]["IDs"] < res["lmot"]["IDs"]
    assert res["amf"]["IDF1"] > res["lmot"]["IDF1"]
    assert res["amf"]["MOTA"] >= res["lmot"]["MOTA"] - 1.0


def test_registry_and_frames():
    t = make_tracker("amf", cmc="ecc", relation_weight="0.7")
    assert isinstance(t, AMF) and t.config.relation_weight == 0.7
    s = moving_camera_scene(scenario("hover_rotation", n_frames=4), 0)
    for f in range(1, 5):
        out = t.update(s.frame_detections(f), s.render(f))
    assert t.bank.embeddings is not None and t.bank.embeddings.shape[1] == 16
    assert len(out) > 0
    lc = make_tracker("lmot+cmc")
    assert lc.config.cmc == "ecc" and lc.config.mode_threshold == 0.0
    with pytest.raises(InputError):
        make_tracker("amf", cmc="bogus")


def test_cli_track_and_eval_on_a_synthetic_sequence(tmp_path):
    """End to end: scene -> MOT files -> `trackkit track --tracker amf` -> `trackkit eval`."""
    import json
    import subprocess
    import sys

    s = moving_camera_scene(scenario("sudden_climb", n_frames=50), seed=2)
    seq = s.write(tmp_path)
    out, metrics = tmp_path / "amf.txt", tmp_path / "m.json"
    run = [sys.executable, "-m", "trackkit"]
    r = subprocess.run(run + ["track", str(seq / "det" / "det.txt"), "--tracker", "amf", "--set", "cmc=detections", "-o", str(out),
                              "--no-progress"], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(run + ["eval", "--gt", str(seq / "gt" / "gt.txt"), "--pred", str(out), "--json",
                              str(metrics), "--quiet"], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    flat = json.dumps(json.loads(metrics.read_text()))
    mota = float(flat.split('"MOTA": ')[1].split(",")[0])
    assert mota > 60.0
