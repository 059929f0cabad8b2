"""The supervision bridge against the real package (extra ``supervision``)."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sv = pytest.importorskip("supervision", reason="the supervision extra is not installed")

import trackkit
from trackkit.core import TrackState
from trackkit.integrations.supervision import from_supervision, to_supervision

README = Path(__file__).resolve().parents[1] / "README.md"


def _frame(t: int) -> sv.Detections:
    """Two people walking apart and a low-score clutter box; a mask and data column per row."""
    xyxy = np.array([[10.0 + 4 * t, 20, 50 + 4 * t, 120], [300.0 - 4 * t, 30, 340 - 4 * t, 130],
                     [600, 10, 610, 20]])
    mask = np.zeros((3, 8, 8), dtype=bool)
    mask[np.arange(3), np.arange(3), 0] = True
    return sv.Detections(xyxy=xyxy, mask=mask, confidence=np.array([0.9, 0.8, 0.05]),
                         class_id=np.array([0, 0, 2]), data={"name": np.array(["a", "b", "clutter"])})


def test_from_supervision_keeps_every_row_and_field():
    det = _frame(1)
    det.data["embeddings"] = np.eye(3)
    d = from_supervision(det)
    np.testing.assert_allclose(d.boxes, det.xyxy)
    np.testing.assert_allclose(d.scores, det.confidence)
    np.testing.assert_array_equal(d.classes, det.class_id)
    np.testing.assert_array_equal(d.index, [0, 1, 2])
    np.testing.assert_allclose(d.embeddings, np.eye(3))
    bare = from_supervision(sv.Detections(xyxy=np.array([[0.0, 0, 5, 5]])))
    assert bare.scores.tolist() == [1.0] and bare.classes.tolist() == [0]


def test_update_with_detections_matches_the_typed_api():
    """Same ids as tracker.update on the same frames; rows, masks and data are the input's."""
    a, b = trackkit.make_tracker("lmot"), trackkit.make_tracker("lmot")
    for t in range(1, 9):
        det = _frame(t)
        out = a.update_with_detections(det)
        ref = b.update(from_supervision(det))
        matched = ref.det_index >= 0
        np.testing.assert_array_equal(out.tracker_id, ref.ids[matched])
        rows = ref.det_index[matched]
        np.testing.assert_allclose(out.xyxy, det.xyxy[rows])
        np.testing.assert_array_equal(out.mask, det.mask[rows])
        np.testing.assert_array_equal(out.data["name"], det.data["name"][rows])
        assert "clutter" not in out.data["name"].tolist()     # score 0.05 never starts a track
        assert sorted(out.tracker_id.tolist()) == [1, 2]


def test_to_supervision_includes_lost_tracks_with_state():
    tracker = trackkit.make_tracker("lmot", report_lost=True, min_hits=1)
    for t in range(1, 4):
        tracker.update(from_supervision(_frame(t)))
    tracks = tracker.update(from_supervision(_frame(4)[np.array([0])]))   # person b missed
    out = to_supervision(tracks)
    assert len(out) == 2
    lost = out.data["det_index"] == -1
    assert lost.sum() == 1 and out.data["track_state"][lost][0] == int(TrackState.LOST)
    np.testing.assert_array_equal(out.tracker_id, tracks.ids)


def test_empty_frame():
    tracker = trackkit.make_tracker("lmot")
    out = tracker.update_with_detections(sv.Detections.empty())
    assert len(out) == 0 and out.tracker_id.shape == (0,)


def test_readme_snippet_runs_unchanged(tmp_path):
    text = README.read_text()
    block = re.search(r"<!-- supervision-snippet -->\s*```python\n(.*?)```", text, re.DOTALL)
    assert block, "README lost its supervision snippet"
    script = tmp_path / "snippet.py"
    script.write_text(block.group(1))
    out = subprocess.run([sys.executable, str(script)], check=False, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.split("\n")
    assert lines[0] == "1 [1]" and lines[4] == "5 [1]"
