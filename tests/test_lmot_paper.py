"""``preset="paper"`` for LMOT (issue 15): the seed's values, overrides on top, and behaviour."""
from __future__ import annotations

import math

import numpy as np
import pytest

from trackkit.cli.track import parse_settings
from trackkit.errors import InputError
from trackkit.trackers import config_presets, make_tracker
from trackkit.trackers.lmot import LMOTConfig


def test_paper_values_follow_the_seed():
    cfg = LMOTConfig.paper()
    # literal (seed 002_... §III-E, §IV-C, Fig. 1)
    assert (cfg.high_thresh, cfg.match_thresh_high, cfg.match_thresh_low, cfg.max_age) == (0.3, 0.8, 0.7, 30)
    assert cfg.low_thresh == -math.inf  # all lower-score detections go to stage 2
    assert (cfg.cost, cfg.matcher, cfg.motion_cue) == ("iou", "jv", "kalman")
    assert cfg.report_lost is True
    # interpretations
    assert (cfg.min_hits, cfg.report_streak, cfg.reporting_streak) == (0, None, 0)
    assert LMOTConfig.paper(min_hits=3).reporting_streak == 3  # the delay follows min_hits
    assert cfg.new_track_thresh == 0.3
    assert cfg.freeze_lost_scale is False and cfg.fuse_score is False
    # the defaults keep trackkit's measured choices (min_hits chosen by leave-one-sequence-out, issue 14)
    default = LMOTConfig()
    assert (default.low_thresh, default.min_hits, default.report_lost) == (0.1, 2, False)


def test_make_tracker_preset_and_overrides_on_top():
    t = make_tracker("lmot", preset="paper", max_age="12", report_lost=False)
    assert t.config == LMOTConfig.paper(max_age=12, report_lost=False)
    assert make_tracker("lmot:paper").config == LMOTConfig.paper()
    # the CLI's generic --set reaches the preset without a new flag
    assert make_tracker("lmot", **parse_settings(["preset=paper", "min_hits=2"])).config == \
        LMOTConfig.paper(min_hits=2)
    assert make_tracker("lmot", preset="default").config == LMOTConfig()
    assert config_presets(LMOTConfig) == ["paper"]


def test_unknown_preset_lists_the_available_ones():
    with pytest.raises(InputError, match=r"unknown preset 'bogus'.*available: default, paper"):
        make_tracker("lmot", preset="bogus")
    with pytest.raises(InputError, match=r"available: default$"):
        make_tracker("sort", preset="paper")
    with pytest.raises(InputError, match="names preset"):
        make_tracker("lmot:paper", preset="default")


def _frames() -> list[np.ndarray]:
    box = [100, 100, 140, 200]
    return [np.array([[*box, 0.9, 0]], float), np.array([[*box, 0.05, 0]], float)]


def test_score_below_the_floor_is_used_in_stage_two_only_under_paper():
    paper, default = make_tracker("lmot", preset="paper"), make_tracker("lmot", report_lost=True)
    for f in _frames():
        out_p, out_d = paper.update_array(f), default.update_array(f)
    # paper: the 0.05 detection extends track 1 in stage 2 (det_index 0, matched this frame)
    assert out_p.shape == (1, 8) and out_p[0, 4] == 1 and out_p[0, 7] == 0
    assert paper.bank.time_since_update[0] == 0
    # default: floored at 0.1, the track coasts (reported as predicted only because report_lost)
    assert out_d.shape == (1, 8) and out_d[0, 4] == 1 and out_d[0, 7] == -1
    assert default.bank.time_since_update[0] == 1


def test_paper_reports_from_the_first_frame_and_through_occlusion():
    box = np.array([[100, 100, 140, 200, 0.9, 0]], float)
    paper, default = make_tracker("lmot", preset="paper"), make_tracker("lmot")
    reported_p, reported_d = [], []
    for t in range(1, 12):
        dets = np.zeros((0, 6)) if t in (8, 9) else box.copy()
        if t >= 5:  # a second object born mid-sequence
            dets = np.vstack([dets, [[300, 100, 340, 200, 0.9, 0]]])
        reported_p.append(sorted(paper.update_array(dets)[:, 4].astype(int).tolist()))
        reported_d.append(sorted(default.update_array(dets)[:, 4].astype(int).tolist()))
    # birth frame 5: paper reports track 2 at once, default waits for SORT's 3-frame streak
    assert reported_p[4] == [1, 2] and reported_d[4] == [1]
    assert reported_d[7] == [2] and reported_d[8] == [2]  # default: occluded object 1 not output
    assert reported_p[7] == [1, 2] and reported_p[8] == [1, 2]  # paper: its inferred location is (Fig. 1)
    assert reported_p[9] == [1, 2] and reported_d[9] == [2]  # back: default waits for the streak again


def _fast_object(t: int, with_motion: bool):
    """One 40x80 box moving 60 px/frame (no overlap between frames); optionally its displacement."""
    from trackkit.core import Detections

    box = np.array([[100.0 + 60 * t, 100, 140 + 60 * t, 180]])
    prev = box - [60, 0, 60, 0] if with_motion else None
    return Detections(box, [0.9], previous_boxes=prev)


def test_displacement_cue_associates_what_the_kalman_prior_cannot():
    kalman = make_tracker("lmot", min_hits=0)
    disp = make_tracker("lmot", min_hits=0, motion_cue="displacement")
    ids_k = [int(kalman.update(_fast_object(t, True)).ids[0]) for t in range(4)]
    ids_d = [int(disp.update(_fast_object(t, True)).ids[0]) for t in range(4)]
    assert ids_d == [1, 1, 1, 1]           # detection moved back by its displacement overlaps the track
    assert ids_k[:2] == [1, 2]             # a new-born track has no velocity: no IoU, new id
    # without previous_boxes the option falls back to the Kalman prior (same ids as "kalman")
    fallback = make_tracker("lmot", min_hits=0, motion_cue="displacement")
    kal2 = make_tracker("lmot", min_hits=0)
    assert [int(fallback.update(_fast_object(t, False)).ids[0]) for t in range(4)] == \
        [int(kal2.update(_fast_object(t, False)).ids[0]) for t in range(4)]
    with pytest.raises(InputError, match="motion_cue"):
        make_tracker("lmot", motion_cue="optical")


def test_detections_carry_previous_boxes_through_subset():
    from trackkit.core import Detections

    d = Detections(np.array([[0, 0, 10, 10], [5, 5, 20, 20]], float), previous_boxes=np.zeros((2, 4)))
    assert d.subset(np.array([1])).previous_boxes.shape == (1, 4)
    assert Detections.from_array(np.array([[0, 0, 1, 1, 0.5, 0]])).previous_boxes is None
    with pytest.raises(InputError, match="previous_boxes"):
        Detections(np.zeros((1, 4)), previous_boxes=np.zeros((2, 4)))


def test_mot15_benchmark_takes_name_colon_preset(mot15_root, tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    bench = Path(__file__).resolve().parents[1] / "benchmarks" / "mot15_accuracy.py"
    out = tmp_path / "r.json"
    r = subprocess.run([sys.executable, str(bench), "--data", str(mot15_root), "--seqs", "TUD-Stadtmitte",
                        "--trackers", "lmot,lmot:paper", "--json", str(out)],
                       capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr
    recs = {(x["tracker"], x["sequence"]): x for x in json.loads(out.read_text())}
    default, paper = recs[("trackkit.lmot", "TUD-Stadtmitte")], recs[("trackkit.lmot:paper", "TUD-Stadtmitte")]
    # the paper reports from the first frame and through occlusions: fewer misses, more false positives
    assert paper["FN"] < default["FN"] and paper["FP"] > default["FP"]
