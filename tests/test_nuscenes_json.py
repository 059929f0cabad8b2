"""nuScenes detection / tracking results JSON (issue 16 point 5): round trips, order, strict errors."""
from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trackkit.core import Detections, Tracks
from trackkit.errors import InputError
from trackkit.geometry.boxes3d import wrap_angle
from trackkit.io.nuscenes_json import (
    NUSCENES_CLASS_IDS,
    quaternion_to_yaw,
    read_nuscenes_detections,
    read_nuscenes_tracking,
    read_sample_order,
    write_nuscenes_detections,
    write_nuscenes_tracking,
    yaw_to_quaternion,
)


@settings(max_examples=200, deadline=None)
@given(st.floats(-10 * np.pi, 10 * np.pi, allow_nan=False), st.floats(0.1, 10.0))
def test_yaw_quaternion_round_trip_any_norm(yaw, norm):
    q = yaw_to_quaternion(yaw) * norm
    assert abs(wrap_angle(quaternion_to_yaw(q)[0] - yaw)) < 1e-9


def test_yaw_of_a_devkit_quaternion():
    # pyquaternion's Quaternion(axis=[0, 0, 1], angle=0.5) in the devkit's (w, x, y, z) order
    q = np.array([np.cos(0.25), 0.0, 0.0, np.sin(0.25)])
    assert quaternion_to_yaw(q)[0] == pytest.approx(0.5)


def _dets(rng, n):
    boxes = np.column_stack([rng.uniform(-50, 50, (n, 3)), rng.uniform(0.5, 5, (n, 3)), rng.uniform(-3, 3, n)])
    return Detections(np.zeros((n, 4)), rng.uniform(0, 1, n), rng.integers(1, 11, n), boxes3d=boxes, has_2d=False)


def test_detection_round_trip_with_order(tmp_path):
    rng = np.random.default_rng(0)
    frames = [(f"tok{k}", _dets(rng, n), rng.normal(size=(n, 2))) for k, n in enumerate([3, 0, 5, 2])]
    path = write_nuscenes_detections(tmp_path / "det.json", frames)
    order = {"scene-b": ["tok2", "tok3"], "scene-a": ["tok0", "tok1"]}
    got = read_nuscenes_detections(path, order)
    assert [(f.scene, f.frame, f.sample_token) for f in got] == [
        ("scene-b", 0, "tok2"), ("scene-b", 1, "tok3"), ("scene-a", 0, "tok0"), ("scene-a", 1, "tok1")]
    src = {tok: (d, v) for tok, d, v in frames}
    for f in got:
        d, v = src[f.sample_token]
        np.testing.assert_allclose(f.detections.boxes3d[:, :6], d.boxes3d[:, :6])
        np.testing.assert_allclose(wrap_angle(f.detections.boxes3d[:, 6] - d.boxes3d[:, 6]), 0, atol=1e-12)
        np.testing.assert_allclose(f.detections.scores, d.scores)
        np.testing.assert_array_equal(f.detections.classes, d.classes)
        np.testing.assert_allclose(f.velocities, v)
        assert not f.detections.has_2d
    # size is written width first, as the devkit does
    raw = json.loads(path.read_text())["results"]["tok0"][0]
    assert raw["size"] == [src["tok0"][0].boxes3d[0, 4], src["tok0"][0].boxes3d[0, 3], src["tok0"][0].boxes3d[0, 5]]


def test_min_score_keeps_input_positions(tmp_path):
    rng = np.random.default_rng(1)
    d = _dets(rng, 6)
    path = write_nuscenes_detections(tmp_path / "d.json", [("t", d, None)])
    f = read_nuscenes_detections(path, min_score=0.5)[0]
    np.testing.assert_array_equal(f.detections.index, np.nonzero(d.scores >= 0.5)[0])


def test_tracking_round_trip(tmp_path):
    boxes = np.array([[1.0, 2, 0.5, 4, 2, 1.5, 0.3], [10, -3, 1, 0.8, 0.6, 1.8, -2.0]])
    tracks = Tracks(np.array([7, 12]), np.zeros((2, 4)), np.array([0.9, 0.4]), np.array([1, 6]),
                    np.zeros(2, dtype=np.int8), np.array([0, -1]), boxes3d=boxes,
                    velocities=np.array([[0.5, 0.0], [0.0, -0.25]]))
    path = write_nuscenes_tracking(tmp_path / "trk.json", [("s0", tracks), ("s1", Tracks.empty(with_3d=True))])
    raw = json.loads(path.read_text())
    assert raw["meta"]["use_lidar"] is True
    first = raw["results"]["s0"][0]
    assert first["tracking_id"] == "7" and first["tracking_name"] == "car"
    assert raw["results"]["s0"][1]["tracking_name"] == "pedestrian"
    assert first["velocity"] == [1.0, 0.0]          # per frame x 2 Hz
    got = read_nuscenes_tracking(path, {"scene": ["s0", "s1"]})
    assert got[0].track_ids == ["7", "12"] and got[1].track_ids == []
    np.testing.assert_allclose(got[0].detections.boxes3d, boxes, atol=1e-12)


def test_sample_order_from_devkit_tables(tmp_path):
    samples = [{"token": "c", "timestamp": 30, "scene_token": "S1"}, {"token": "a", "timestamp": 10, "scene_token": "S1"},
               {"token": "z", "timestamp": 5, "scene_token": "S2"}, {"token": "b", "timestamp": 20, "scene_token": "S1"}]
    (tmp_path / "sample.json").write_text(json.dumps(samples))
    assert read_sample_order(tmp_path / "sample.json") == {"S2": ["z"], "S1": ["a", "b", "c"]}
    (tmp_path / "scene.json").write_text(json.dumps([{"token": "S1", "name": "scene-0001"},
                                                     {"token": "S2", "name": "scene-0002"}]))
    assert read_sample_order(tmp_path / "sample.json") == {"scene-0002": ["z"], "scene-0001": ["a", "b", "c"]}
    (tmp_path / "plain.json").write_text(json.dumps({"scene-9": ["q", "r"]}))
    assert read_sample_order(tmp_path / "plain.json") == {"scene-9": ["q", "r"]}


def _write(tmp_path, boxes, token="tok"):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"meta": {}, "results": {token: boxes}}, indent=1))
    return path


GOOD = {"sample_token": "tok", "translation": [1, 2, 3], "size": [2, 4, 1.5], "rotation": [1, 0, 0, 0],
        "velocity": [0, 0], "detection_name": "car", "detection_score": 0.5, "attribute_name": ""}


@pytest.mark.parametrize("change,field,message", [
    ({"size": [2, 0, 1.5]}, "results[tok][1].size", "positive"),
    ({"translation": [1, float("nan"), 3]}, "results[tok][1].translation", "finite"),
    ({"translation": [1, 2]}, "results[tok][1].translation", "3"),
    ({"detection_name": "spaceship"}, "results[tok][1].detection_name", "unknown class"),
    ({"rotation": [0, 0, 0, 0]}, "results[tok][1].rotation", "zero quaternion"),
    ({"detection_score": None}, "results[tok][1].detection_score", "finite"),
    ({"sample_token": "other"}, "results[tok][1].sample_token", "names sample"),
])
def test_bad_boxes_name_file_line_field(tmp_path, change, field, message):
    path = _write(tmp_path, [GOOD, {**GOOD, **change}])
    with pytest.raises(InputError, match=message) as err:
        read_nuscenes_detections(path)
    assert err.value.path == str(path) and err.value.field == field
    # the line is where the second box's "{" is (json indent=1 puts it on the line before its first key)
    lines = path.read_text().splitlines()
    starts = [i + 1 for i, line in enumerate(lines) if '"sample_token"' in line]
    assert lines[starts[1] - 2].strip() == "{" and err.value.line == starts[1] - 1


def test_bad_json_and_stray_tokens(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"results": {\n "tok": [\n {"translation": [1, 2,, 3]}]}}')
    with pytest.raises(InputError, match="not valid JSON") as err:
        read_nuscenes_detections(path)
    assert err.value.line == 3
    path = _write(tmp_path, [GOOD])
    with pytest.raises(InputError, match="in no scene"):
        read_nuscenes_detections(path, {"scene": ["another"]})


def test_writer_refuses_unknown_class_and_leaves_no_file(tmp_path):
    det = Detections(np.zeros((1, 4)), [0.5], [42], boxes3d=np.array([[0, 0, 0, 1, 1, 1, 0.0]]), has_2d=False)
    with pytest.raises(InputError, match="class id 42"):
        write_nuscenes_detections(tmp_path / "out.json", [("t", det, None)])
    assert list(tmp_path.iterdir()) == []


def test_class_table_is_the_devkits():
    assert NUSCENES_CLASS_IDS["car"] == 1 and NUSCENES_CLASS_IDS["barrier"] == 10 and len(NUSCENES_CLASS_IDS) == 10


def test_track_a_centerpoint_scene_end_to_end(tmp_path, data_root):
    """CenterPoint boxes (camera frame in the data folder) as a nuScenes results file, tracked and read back."""
    from trackkit.geometry.boxes3d import camera_to_lidar
    from trackkit.io.nuscenes import centerpoint_scenes, iter_centerpoint
    from trackkit.trackers.nuscenes_run import track_nuscenes_json

    root = data_root / "nuscenes_centerpoint" / "val"
    if not root.exists():
        pytest.skip(f"{root} not found")
    scene = centerpoint_scenes(root)[0]
    code_to_name = {1: "pedestrian", 2: "car", 3: "bicycle"}        # the codes the data README names
    frames, tokens = [], []
    for f, det in iter_centerpoint(scene):
        keep = np.isin(det.classes, list(code_to_name))
        sub = det.subset(np.nonzero(keep)[0])
        lid = Detections(sub.boxes, sub.scores, [NUSCENES_CLASS_IDS[code_to_name[c]] for c in sub.classes],
                         boxes3d=camera_to_lidar(sub.boxes3d), has_2d=False)
        tokens.append(f"{scene.stem}-{f:02d}")
        frames.append((tokens[-1], lid, None))
    det_json = write_nuscenes_detections(tmp_path / "det.json", frames)
    order = tmp_path / "order.json"
    order.write_text(json.dumps({scene.stem: tokens}))
    out = track_nuscenes_json(det_json, tmp_path / "trk.json", order)
    got = read_nuscenes_tracking(out, read_sample_order(order))
    assert [g.sample_token for g in got] == tokens                  # every sample, in order
    ids_class: dict[str, int] = {}
    for g in got:
        assert len(set(g.track_ids)) == len(g.track_ids)            # one box per track and frame
        for tid, c in zip(g.track_ids, g.detections.classes):
            assert ids_class.setdefault(tid, int(c)) == int(c)     # ids unique across classes
        assert (g.detections.scores >= 0.1).all()                   # the preset's low-score floor
    n_tracks = len(ids_class)
    n_boxes = sum(len(g.track_ids) for g in got)
    assert 0 < n_tracks < n_boxes / 2                               # tracks live several frames


def test_nuscenes_presets_are_lidar_frame_distance_gates():
    from trackkit.trackers.ab3d import NUSCENES_DISTANCE, AB3DConfig
    from trackkit.trackers.lmot3d import LMOT3DConfig

    for name, gate in NUSCENES_DISTANCE.items():
        lm, ab = LMOT3DConfig.nuscenes(name), AB3DConfig.nuscenes(name)
        assert (lm.frame, lm.metric, lm.threshold_high, lm.threshold_low) == ("lidar", "dist3d", gate, gate)
        assert (ab.frame, ab.metric, ab.threshold) == ("lidar", "dist3d", gate)
        assert lm.high_score == ab.score_thresh == 0.3 and lm.low_score == 0.1
    assert LMOT3DConfig.nuscenes("Cyclist").threshold_high == NUSCENES_DISTANCE["bicycle"]
    with pytest.raises(InputError, match="no nuScenes setting"):
        LMOT3DConfig.nuscenes("spaceship")
