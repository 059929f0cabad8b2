"""trackkit.io.sot: KITTI tracklets, candidates, SOT result files (strict reading, atomic writing)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from trackkit.errors import InputError
from trackkit.io.sot import (
    kitti_tracklets,
    load_candidates,
    parse_tracklet_name,
    read_sot_dir,
    read_sot_file,
    tracklet_candidates,
    tracklet_file_name,
    tracklets_from_root,
    write_sot_file,
)


def _label(frame: int, tid: int, typ: str = "Pedestrian", x: float = 1.0, z: float = 10.0) -> str:
    # frame track_id type truncated occluded alpha x1 y1 x2 y2 h w l x y z rotation_y
    return f"{frame} {tid} {typ} 0 0 0.1 10 20 30 60 1.7 0.6 0.8 {x} 1.5 {z} 0.3"


@pytest.fixture
def root(tmp_path: Path) -> Path:
    """A hand-written KITTI-style root: track 1 (frames 0-2, gap, 5-6), track 2 (1-2), a cyclist, DontCare."""
    rows = [_label(0, 1), _label(1, 1, x=1.1), _label(2, 1, x=1.2), _label(5, 1, x=1.5), _label(6, 1, x=1.6),
            _label(1, 2, z=20.0), _label(2, 2, z=20.5), _label(3, 7, "Cyclist"), _label(4, 9, "Person_sitting"),
            "2 -1 DontCare -1 -1 -10 1 1 5 5 -1 -1 -1 -1000 -1000 -1000 -10"]
    (tmp_path / "label").mkdir()
    (tmp_path / "label" / "0000.txt").write_text("\n".join(rows) + "\n")
    det = tmp_path / "pointrcnn_Pedestrian"
    det.mkdir()
    # frame, type, x1, y1, x2, y2, score, h, w, l, x, y, z, rot_y, alpha ; a Car row (type 2) at frame 7
    (det / "0000.txt").write_text("\n".join([  # noqa: FLY002
        "0,1,10,20,30,60,3.0,1.7,0.6,0.8,1.0,1.5,10.0,0.3,0.1",
        "1,1,10,20,30,60,2.0,1.7,0.6,0.8,1.1,1.5,10.0,0.3,0.1",
        "1,1,10,20,30,60,1.0,1.7,0.6,0.8,1.0,1.5,20.0,0.3,0.1",
        "5,1,10,20,30,60,2.5,1.7,0.6,0.8,1.5,1.5,10.0,0.3,0.1",
        "7,2,10,20,30,60,2.5,1.5,1.6,4.0,5.0,1.5,30.0,0.0,0.1",
    ]) + "\n")
    return tmp_path


def test_tracklets_join_gaps(root):
    tr = kitti_tracklets(root / "label" / "0000.txt", "0000", "Pedestrian")
    assert [t.track_id for t in tr] == ["1", "2"]            # Person_sitting is not Pedestrian
    a, b = tr
    assert a.frames.tolist() == [0, 1, 2, 5, 6] and b.frames.tolist() == [1, 2]
    assert a.boxes.shape == (5, 7)
    # toolkit order x, y, z, l, w, h, yaw from the file's h w l x y z ry
    np.testing.assert_allclose(a.boxes[0], [1.0, 1.5, 10.0, 0.8, 0.6, 1.7, 0.3])
    assert a.name == "0000_Pedestrian_1" and a.where(0).endswith("0000.txt:1")
    assert [t.track_id for t in kitti_tracklets(root / "label" / "0000.txt", "0000", "Cyclist")] == ["7"]


def test_tracklets_split_gaps_and_min_frames(root):
    tr = kitti_tracklets(root / "label" / "0000.txt", "0000", "Pedestrian", gaps="split")
    assert [(t.track_id, t.frames.tolist()) for t in tr] == [("1-0", [0, 1, 2]), ("1-1", [5, 6]), ("2", [1, 2])]
    tr = kitti_tracklets(root / "label" / "0000.txt", "0000", "Pedestrian", gaps="split", min_frames=3)
    assert [t.track_id for t in tr] == ["1-0"]
    with pytest.raises(InputError, match="gaps"):
        kitti_tracklets(root / "label" / "0000.txt", "0000", "Pedestrian", gaps="fill")


def test_tracklets_from_root_order(root):
    tr = tracklets_from_root(root, ["0000"], ["Cyclist", "Pedestrian"])
    assert [t.name for t in tr] == ["0000_Cyclist_7", "0000_Pedestrian_1", "0000_Pedestrian_2"]


def test_duplicate_row_is_an_error_naming_both_lines(tmp_path):
    p = tmp_path / "0001.txt"
    p.write_text("\n".join([_label(0, 3), _label(1, 3), _label(1, 3, x=2.0)]) + "\n")
    with pytest.raises(InputError) as exc:
        kitti_tracklets(p, "0001", "Pedestrian")
    msg = str(exc.value)
    assert msg.startswith(f"{p}:3: track_id: ") and "frame 1" in msg and "line 2" in msg


def test_nan_box_in_labels_names_file_and_line(tmp_path):
    p = tmp_path / "0001.txt"
    p.write_text(_label(0, 3) + "\n" + _label(1, 3).replace(" 10.0 ", " nan ") + "\n")
    with pytest.raises(InputError, match=rf"^{p}:2: z: not finite"):
        kitti_tracklets(p, "0001", "Pedestrian")


def test_candidates_per_tracklet_frame(root):
    src = load_candidates(root, "0000", "Pedestrian")
    assert src.last_frame == 7                     # the file's extent counts rows of every type
    a = kitti_tracklets(root / "label" / "0000.txt", "0000", "Pedestrian")[0]
    cands = tracklet_candidates(src, a)
    assert [len(c) for c in cands] == [1, 2, 0, 1, 0]
    assert cands[1].boxes3d.shape == (2, 7) and cands[1].index.tolist() == [1, 2]


def test_candidate_file_shorter_than_sequence(root):
    p = root / "pointrcnn_Pedestrian" / "0000.txt"
    p.write_text("\n".join(p.read_text().splitlines()[:4]) + "\n")    # ends at frame 5 (line 4)
    src = load_candidates(root, "0000", "Pedestrian")
    a = kitti_tracklets(root / "label" / "0000.txt", "0000", "Pedestrian")[0]
    with pytest.raises(InputError) as exc:
        tracklet_candidates(src, a)
    msg = str(exc.value)
    assert msg.startswith(f"{p}:4: frame: candidate file is shorter than the sequence")
    assert "needs frame 6" in msg and "0000.txt:5" in msg          # the label line of the last box
    assert [len(c) for c in tracklet_candidates(src, a, allow_short=True)] == [1, 2, 0, 1, 0]
    p.write_text("")
    with pytest.raises(InputError, match="it has no rows"):
        tracklet_candidates(load_candidates(root, "0000", "Pedestrian"), a)


def test_file_names():
    assert tracklet_file_name("0000", "Pedestrian", 3) == "0000_Pedestrian_3.txt"
    assert parse_tracklet_name("0000_Person_sitting_3-1.txt") == ("0000", "Person_sitting", "3-1")
    with pytest.raises(InputError):
        parse_tracklet_name("0000.txt")


def _track(n: int = 4):
    frames = np.array([0, 1, 3, 4])[:n]
    boxes = np.column_stack([np.arange(n) * 0.1, np.full(n, 1.5), np.linspace(10, 11, n), np.full(n, 0.8),
                             np.full(n, 0.6), np.full(n, 1.7), np.full(n, 0.25)])
    return frames, boxes, np.array([1.0, 0.9, 0.2, 0.7])[:n], ["init", "tracking", "lost", "recovered"][:n]


def test_result_file_round_trip(tmp_path):
    frames, boxes, resp, states = _track()
    p = write_sot_file(tmp_path / "0000_Pedestrian_1.txt", frames, boxes, resp, states,
                       meta={"shake": "strong", "seed": 3})
    t = read_sot_file(p)
    assert t.frames.tolist() == frames.tolist() and t.states.tolist() == states
    np.testing.assert_allclose(t.boxes, boxes, atol=1e-6)
    np.testing.assert_allclose(t.responses, resp, atol=1e-6)
    assert t.meta == {"shake": "strong", "seed": "3"} and t.lines.tolist() == [3, 4, 5, 6]
    write_sot_file(tmp_path / "0000_Cyclist_2.txt", frames, boxes)
    d = read_sot_dir(tmp_path)
    assert set(d) == {("0000", "Pedestrian", "1"), ("0000", "Cyclist", "2")}
    assert set(read_sot_dir(tmp_path, classes=["Cyclist"])) == {("0000", "Cyclist", "2")}


@pytest.mark.parametrize("row, field, msg", [
    ("1 nan 1.5 10 0.8 0.6 1.7 0.2 0.9 tracking", "x", "not finite"),
    ("1 0.1 1.5 10 0.8 0.6 1.7 0.2 0.9", "state", "expected 10 fields"),
    ("1 0.1 1.5 10 0.8 0.6 -1.7 0.2 0.9 tracking", "h", "size must be positive"),
    ("0 0.1 1.5 10 0.8 0.6 1.7 0.2 0.9 tracking", "frame", "frames must increase"),
    ("0.5 0.1 1.5 10 0.8 0.6 1.7 0.2 0.9 tracking", "frame", "integer"),
    ("1 0.1 1.5 ten 0.8 0.6 1.7 0.2 0.9 tracking", "z", "not a number"),
    ("1 0.1 1.5 10 0.8 0.6 1.7 0.2 0.9 trac/king", "state", "not a state word"),
])
def test_bad_result_rows_name_file_line_field(tmp_path, row, field, msg):
    p = tmp_path / "0000_Pedestrian_1.txt"
    p.write_text("# frame x y z l w h yaw response state\n0 0 1.5 10 0.8 0.6 1.7 0.2 1 init\n" + row + "\n")
    with pytest.raises(InputError, match=rf"^{p}:3: {field}: .*{msg}"):
        read_sot_file(p)


def test_empty_result_file_has_no_first_box(tmp_path):
    p = tmp_path / "0000_Pedestrian_1.txt"
    p.write_text("# trackkit-sot shake=none\n# frame x y z l w h yaw response state\n")
    with pytest.raises(InputError, match=rf"^{p}: frame: no rows: a tracklet needs at least its first"):
        read_sot_file(p)
    assert len(read_sot_file(p, allow_empty=True)) == 0
    with pytest.raises(InputError, match="file not found"):
        read_sot_file(tmp_path / "missing.txt")


def test_write_refuses_bad_tracks_and_leaves_no_file(tmp_path):
    frames, boxes, resp, states = _track()
    bad = boxes.copy()
    bad[2, 0] = np.nan
    dest = tmp_path / "out" / "0000_Pedestrian_1.txt"
    for kwargs in ({"boxes": bad}, {"frames": np.array([0, 2, 2, 3])}, {"boxes": boxes[:0], "frames": frames[:0]},
                   {"states": ["init", "ok", "two words", "x"]}, {"responses": resp[:3]}):
        args = {"frames": frames, "boxes": boxes, "responses": resp, "states": states, **kwargs}
        if len(args["frames"]) == 0:
            args["responses"], args["states"] = None, None
        with pytest.raises(InputError):
            write_sot_file(dest, **args)
    assert not dest.exists() and (not dest.parent.exists() or not any(dest.parent.iterdir()))


def test_atomic_write_keeps_old_file_on_failure(tmp_path, monkeypatch):
    """A crash while writing rows leaves the previous file intact and no temporary file behind."""
    frames, boxes, resp, states = _track()
    dest = write_sot_file(tmp_path / "0000_Pedestrian_1.txt", frames, boxes, resp, states)
    before = dest.read_text()

    class Boom(Exception):
        pass

    import trackkit.io.sot as mod

    real = mod.atomic_write

    def failing(path):
        import contextlib

        @contextlib.contextmanager
        def cm():
            with real(path) as fh:
                fh.write("0 partial")
                raise Boom

        return cm()

    monkeypatch.setattr(mod, "atomic_write", failing)
    with pytest.raises(Boom):
        write_sot_file(dest, frames, boxes * 2, resp, states)
    assert dest.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == [dest.name]
