"""KITTI / nuScenes-style I/O: strict parsing with file:line: field errors, round trips, real files."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.core import Tracks
from trackkit.errors import InputError
from trackkit.io.kitti import (
    iter_kitti_detections,
    kitti_sequences,
    read_kitti_labels,
    read_kitti_results,
    read_pointrcnn,
    write_kitti_results,
)
from trackkit.io.nuscenes import centerpoint_scenes, iter_centerpoint, read_centerpoint

LABEL = ("0 -1 DontCare -1 -1 -10.000000 219.310000 188.490000 245.500000 218.560000 -1000.000000 "
         "-1000.000000 -1000.000000 -10.000000 -1.000000 -1.000000 -1.000000\n"
         "0 0 Van 0 0 -1.793451 296.744956 161.752147 455.226042 292.372804 2.000000 1.823255 4.433886 "
         "-4.552284 1.858523 13.410495 -2.115488\n"
         "\n"
         "2 1 Cyclist 1 2 -1.9 700 150 800 250 1.7 0.6 1.8 1.6 1.7 5.8 -1.7\n")
DET = ("0,2,298.3125,165.1800,458.2292,293.4391,8.2981,1.9605,1.8137,4.7549,-4.5720,1.8435,13.5308,-2.1125,-1.7867\n"
       "2,2,1050.4751,177.0771,1241.0000,239.3750,1.3104,1.4905,1.6289,4.0662,13.6684,1.6046,18.4125,-0.1005,-0.7391\n"
       "2,2,364.7274,137.8874,453.8243,172.5940,-0.4501,1.4779,1.5952,3.8674,-9.0942,-0.0122,32.8211,-1.0285,-0.7582\n")


def test_read_labels_fields(tmp_path):
    p = tmp_path / "0000.txt"
    p.write_text(LABEL)
    t = read_kitti_labels(p)
    assert len(t) == 3 and t.n_frames == 3
    assert t.types.tolist() == ["DontCare", "Van", "Cyclist"]
    assert t.ids.tolist() == [-1, 0, 1] and t.frames.tolist() == [0, 0, 2]
    assert t.lines.tolist() == [1, 2, 4]
    # h w l x y z ry -> x y z l w h yaw
    np.testing.assert_allclose(t.boxes3d[1], [-4.552284, 1.858523, 13.410495, 4.433886, 1.823255, 2.0, -2.115488])
    np.testing.assert_allclose(t.boxes2d[2], [700, 150, 800, 250])
    assert t.truncated[2] == 1 and t.occluded[2] == 2 and np.isnan(t.scores).all()
    assert t.classes.tolist() == [0, 0, 3]


@pytest.mark.parametrize("text, line, field", [
    ("0 0 Car 0 0 0 1 2 3 4 1 1 1 1 1\n", 1, "z"),                       # truncated line
    ("0 0 Car 0 0 0 1 2 3 4 1 1 1 1 1 abc 0\n", 1, "z"),                 # non-numeric
    ("0 0 Car 0 0 0 1 2 3 4 1 1 1 1 1 nan 0\n", 1, "z"),                 # NaN
    ("\n1.5 0 Car 0 0 0 1 2 3 4 1 1 1 1 1 1 0\n", 2, "frame"),           # non-integer frame
    ("-1 0 Car 0 0 0 1 2 3 4 1 1 1 1 1 1 0\n", 1, "frame"),              # negative frame
    ("0 0 Car 0 0 0 1 2 3 4 1 -1 1 1 1 1 0\n", 1, "w"),                  # negative size
    ("0 0 Car 0 0 0 5 2 3 4 1 1 1 1 1 1 0\n", 1, "x2"),                  # x2 < x1
])
def test_label_errors_name_file_line_field(tmp_path, text, line, field):
    p = tmp_path / "bad.txt"
    p.write_text(text)
    with pytest.raises(InputError) as exc:
        read_kitti_labels(p)
    assert exc.value.line == line and exc.value.field == field
    assert str(exc.value).startswith(f"{p}:{line}: {field}: ")


def test_results_need_a_score(tmp_path):
    p = tmp_path / "r.txt"
    p.write_text("0 1 Car 0 0 0 1 2 3 4 1 1 1 1 1 1 0\n")
    with pytest.raises(InputError, match="score"):
        read_kitti_results(p)


def test_pointrcnn_reader_and_frames(tmp_path):
    p = tmp_path / "0000.txt"
    p.write_text(DET)
    t = read_pointrcnn(p)
    assert t.types.tolist() == ["Car"] * 3 and t.classes.tolist() == [2, 2, 2]
    np.testing.assert_allclose(t.scores, [8.2981, 1.3104, -0.4501])
    np.testing.assert_allclose(t.boxes3d[0], [-4.5720, 1.8435, 13.5308, 4.7549, 1.8137, 1.9605, -2.1125])
    np.testing.assert_allclose(t.alpha[0], -1.7867)
    frames = list(iter_kitti_detections(t, n_frames=4))
    assert [f for f, _ in frames] == [0, 1, 2, 3]
    assert [len(d) for _, d in frames] == [1, 0, 2, 0]
    assert frames[2][1].index.tolist() == [1, 2]  # data rows of the file
    np.testing.assert_allclose(frames[2][1].boxes3d, t.boxes3d[1:])
    bad = tmp_path / "bad.txt"
    bad.write_text(DET + "3,2,1,2,3,4,0.5,1,1,1,1,1,1,0\n")
    with pytest.raises(InputError) as exc:
        read_pointrcnn(bad)
    assert exc.value.line == 4 and exc.value.field == "alpha"


def test_write_results_round_trip(tmp_path):
    boxes3d = np.array([[1.0, 1.5, 10.0, 4.0, 1.6, 1.5, 0.3], [-3.0, 1.2, 20.0, 0.8, 0.6, 1.7, -2.0]])
    tr = Tracks(np.array([3, 7]), np.array([[10.0, 20, 50, 60], [100, 110, 120, 190]]), np.array([0.9, -0.2]),
                np.array([2, 1]), np.zeros(2, dtype=np.int8), np.array([0, -1]), boxes3d=boxes3d)
    out = tmp_path / "sub" / "0001.txt"
    assert write_kitti_results(out, [(0, Tracks.empty(with_3d=True)), (5, tr)]) == 2
    back = read_kitti_results(out)
    assert back.frames.tolist() == [5, 5] and back.ids.tolist() == [3, 7]
    assert back.types.tolist() == ["Car", "Pedestrian"]
    np.testing.assert_allclose(back.boxes3d, boxes3d, atol=1e-6)
    np.testing.assert_allclose(back.scores, [0.9, -0.2], atol=1e-6)
    assert not list(out.parent.glob(".*.tmp"))  # atomic: no temporary left behind


def test_real_kitti_files(kitti_root):
    root = kitti_root / "train"
    seqs = kitti_sequences(root)
    assert "0000" in seqs and len(seqs) >= 10
    lab = read_kitti_labels(root / "label" / "0000.txt")
    assert {"Car", "DontCare", "Van"} <= set(lab.types.tolist())
    det = read_pointrcnn(root / "pointrcnn_Car" / "0000.txt")
    assert (det.classes == 2).all() and len(det) > 100
    ref = read_kitti_results(kitti_root / "reference" / "ab3dmot_train" / "0000.txt")
    assert np.isfinite(ref.scores).all()


def test_centerpoint_scene(data_root):
    root = data_root / "nuscenes_centerpoint" / "val"
    if not root.exists():
        pytest.skip(f"{root} not found")
    path = centerpoint_scenes(root)[0]
    t = read_centerpoint(path)
    assert t.n_frames == 40 and len(t) > 1000
    frames = list(iter_centerpoint(t))
    assert len(frames) == 40 and not frames[0][1].has_2d
    assert sum(len(d) for _, d in frames) == len(t)
