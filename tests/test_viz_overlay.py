"""Track overlays: boxes drawn where the tracks are, in per-id colours, on a real KITTI frame and via the CLI."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.viz import TrailHistory, draw_tracks, id_colors

# Two parked cars in KITTI tracking sequence 0001, frame 10, boxed by hand (x1, y1, x2, y2): the
# labels of 0001 are held out of the shared data, so these stand in for that frame's tracks.
KITTI_SEQ, KITTI_FRAME = "0001", 10
KITTI_TRACKS = {1: (166.0, 206.0, 348.0, 303.0), 2: (787.0, 185.0, 1003.0, 333.0)}


def _outline_mask(shape, box, t):
    x1, y1, x2, y2 = (round(v) for v in box)
    m = np.zeros(shape[:2], bool)
    m[y1:y2 + 1, x1:x2 + 1] = True
    m[y1 + t:y2 + 1 - t, x1 + t:x2 + 1 - t] = False
    return m


def test_colours_stable_and_distinct():
    a = id_colors([1, 2, 3, 1])
    np.testing.assert_array_equal(a[0], a[3])
    assert len({tuple(c) for c in id_colors(np.arange(1, 40))}) == 39
    np.testing.assert_array_equal(id_colors([5]), id_colors(np.array([5])))


def test_kitti_frame_overlay(kitti_root, tmp_path):
    import cv2

    img = cv2.imread(str(kitti_root / "images" / KITTI_SEQ / f"{KITTI_FRAME:06d}.png"))
    assert img is not None and img.std() > 20  # a real, non-blank frame
    ids = np.array(list(KITTI_TRACKS))
    boxes = np.array(list(KITTI_TRACKS.values()))
    out = draw_tracks(img, boxes, ids, thickness=2)
    cv2.imwrite(str(tmp_path / "kitti_overlay.png"), out)
    back = cv2.imread(str(tmp_path / "kitti_overlay.png"))
    np.testing.assert_array_equal(back, out)
    assert out.std() > 20
    changed = np.any(out != img, axis=2)
    for tid, box in zip(ids, boxes):
        colour = id_colors([tid])[0]
        outline = _outline_mask(img.shape, box, 2)
        on_colour = np.all(out[outline] == colour, axis=1)
        assert on_colour.mean() > 0.85, tid  # the outline (except under the id label) is the id colour
        x1, y1, x2, y2 = (int(v) for v in box)
        interior = np.zeros(img.shape[:2], bool)
        interior[y1 + 4:y2 - 3, x1 + 4:x2 - 3] = True
        assert not changed[interior].any()  # the car itself is untouched
    # every changed pixel lies on a box outline or in an id label just above/inside a box
    near = np.zeros(img.shape[:2], bool)
    for box in boxes:
        x1, y1, x2, y2 = (int(v) for v in box)
        near[max(0, y1 - 25):y2 + 3, max(0, x1 - 2):x2 + 3] = True
    assert changed.any() and not changed[~near].any()
    assert not np.shares_memory(out, img)


def test_trails_follow_centres():
    h = TrailHistory(length=5)
    for t in range(8):
        h.update(np.array([1, 2]), np.array([[10.0 * t, 0, 10.0 * t + 4, 8], [0, 5.0 * t, 4, 5.0 * t + 8]]))
    trails = h.trails()
    assert trails[1].shape == (5, 2)
    np.testing.assert_allclose(trails[1][-1], [72.0, 8.0])  # bottom centre of the last box
    np.testing.assert_allclose(np.diff(trails[1][:, 0]), 10.0)
    for _ in range(5):
        h.update(np.array([2]), np.array([[0, 0, 4, 8.0]]))
    assert 1 not in h.trails()  # unseen for `length` frames: dropped
    img = draw_tracks(np.zeros((100, 100, 3), np.uint8), np.zeros((0, 4)), np.zeros(0, int), trails=h.trails())
    assert img.any()


def test_viz_cli_frames_and_video(kitti_root, tmp_path):
    import cv2

    from trackkit.cli import main

    frames_dir = kitti_root / "images" / KITTI_SEQ
    result = tmp_path / "result.txt"
    lines = []
    for f in (10, 15, 20):
        for tid, (x1, y1, x2, y2) in KITTI_TRACKS.items():
            lines.append(f"{f},{tid},{x1},{y1},{x2 - x1},{y2 - y1},0.9,-1,-1,-1\n")
    result.write_text("".join(lines))
    out_dir = tmp_path / "png"
    assert main(["viz", str(result), "--frames", str(frames_dir), "-o", str(out_dir)]) == 0
    assert sorted(p.name for p in out_dir.iterdir()) == ["000010.png", "000015.png", "000020.png"]
    drawn = cv2.imread(str(out_dir / "000010.png"))
    ref = draw_tracks(cv2.imread(str(frames_dir / "000010.png")), np.array(list(KITTI_TRACKS.values())),
                      np.array(list(KITTI_TRACKS)))
    np.testing.assert_array_equal(drawn, ref)  # first frame: no trail yet
    video = tmp_path / "overlay.mkv"
    assert main(["viz", str(result), "--frames", str(frames_dir), "-o", str(video), "--trail", "0"]) == 0
    cap = cv2.VideoCapture(str(video))
    ok, first = cap.read()
    # odd heights are padded by one black row for the codec; FFV1 is lossless
    assert ok and first.shape == (drawn.shape[0] + drawn.shape[0] % 2, drawn.shape[1], 3)
    np.testing.assert_array_equal(first[:drawn.shape[0]], drawn)
    assert not first[drawn.shape[0]:].any()
    assert main(["viz", str(result), "-o", str(tmp_path / "x.png")]) == 2  # no frames source


@pytest.mark.parametrize("frame", ["lidar", "camera"])
def test_bev_box_lands_where_it_is(frame):
    from trackkit.viz import BevView, draw_bev

    view = BevView(forward=(0.0, 40.0), lateral=(-20.0, 20.0), pixels_per_metre=10)
    # a 4 m x 2 m box 20 m ahead and 5 m to the right, heading forward
    if frame == "lidar":
        box = np.array([[20.0, -5.0, 0.0, 4.0, 2.0, 1.5, 0.0]])
    else:  # KITTI camera: x right, z forward; rotation_y = -pi/2 heads along +z
        box = np.array([[5.0, 1.5, 20.0, 4.0, 2.0, 1.5, -np.pi / 2]])
    img = draw_bev(box, np.array([3]), frame=frame, view=view, grid=0, thickness=1, labels=False)
    assert img.shape[:2] == view.size == (400, 400)
    colour = id_colors([3])[0]
    hit = np.all(img == colour, axis=2)
    rows, cols = np.nonzero(hit)
    # footprint spans lateral 4..6 m -> cols 240..260, forward 18..22 m -> rows 180..220
    assert abs(cols.min() - 240) <= 1 and abs(cols.max() - 260) <= 1
    assert abs(rows.min() - 180) <= 1 and abs(rows.max() - 220) <= 1
    # heading tick runs from the centre (row 200) towards the front edge (row 180), at col 250
    assert hit[181:200, 250].all()
    assert not hit[201:219, 250].any()
