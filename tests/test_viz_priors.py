"""``trackkit viz --bev --priors``: the object list usable at each frame is drawn next to the tracks
(dashed footprint, sigma circle, centre dot in PRIOR_COLOR), nothing before the first arrival, the
automatic window holds the priors, and bad priors / a missing --bev fail with exit 2 and no output."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from trackkit.cli import main
from trackkit.geometry.boxes3d import bev_params
from trackkit.io.kitti import read_kitti_labels
from trackkit.priors.io import read_object_lists
from trackkit.viz.bev import PRIOR_COLOR, BevPriors, BevView, render_bev

# a fixed window so that the test maps metres to pixels exactly as the command does
RANGE = (-2.0, 50.0, -25.0, 25.0)
PPM = 14.0
LAST_FRAME = 20  # a short piece of sequence 0000 keeps the runs fast
HEADER = "stamp,arrival,id,class,x,y,z,l,w,h,yaw,vx,vz,sigma\n"


@pytest.fixture(scope="module")
def kitti_inputs(kitti_root, tmp_path_factory):
    """A Car result of sequence 0000 (frames 0..LAST_FRAME) and POLG priors: a list every 5 frames,
    arriving 3 frames late, so frames 0..2 have none and later frames use propagated lists."""
    tmp = tmp_path_factory.mktemp("viz_priors")
    train = kitti_root / "train"
    assert main(["priors", "generate", "--gt", str(train), "-o", str(tmp / "priors"), "--seqs", "0000",
                 "--seed", "0", "--delay", "3", "--period", "5"]) == 0
    assert main(["track", "--format", "kitti", str(train), "-o", str(tmp / "res"), "--seqs", "0000",
                 "--classes", "Car"]) == 0
    rows = [ln for ln in (tmp / "res" / "0000.txt").read_text().splitlines(keepends=True)
            if int(ln.split()[0]) <= LAST_FRAME]
    result = tmp / "0000.txt"
    result.write_text("".join(rows))
    return result, tmp / "priors" / "0000.csv"


def _bev(result, out, *extra) -> int:
    return main(["viz", str(result), "--bev", "-o", str(out), "--range", *map(str, RANGE), "--ppm", str(PPM),
                 *extra])


def _view() -> BevView:
    return BevView(forward=RANGE[:2], lateral=RANGE[2:], pixels_per_metre=PPM)


def test_priors_drawn_at_their_place(kitti_inputs, tmp_path):
    result, priors = kitti_inputs
    with_p, without = tmp_path / "with", tmp_path / "without"
    assert _bev(result, with_p, "--priors", str(priors)) == 0
    assert _bev(result, without) == 0
    names = sorted(p.name for p in with_p.glob("*.png"))
    assert names == [f"{f:06d}.png" for f in range(LAST_FRAME + 1)]
    assert names == sorted(p.name for p in without.glob("*.png"))

    t = 12  # list of stamp 5 (arrived at 8), propagated by 7 frames
    stream = read_object_lists(priors)
    lst = stream.at(t)
    assert len(lst) and lst.age == 7
    img, ref = cv2.imread(str(with_p / f"{t:06d}.png")), cv2.imread(str(without / f"{t:06d}.png"))
    assert (img != ref).any()

    view = _view()
    tracks = read_kitti_labels(result)
    track_c, _ = bev_params(tracks.boxes3d[tracks.frames == t], "camera")
    centre, _ = bev_params(lst.boxes3d, "camera")
    H, W = view.size
    checked = 0
    for k in range(len(lst)):
        far = not len(track_c) or np.min(np.hypot(*(track_c - centre[k]).T)) > 4.0
        col, row = np.round(view.to_pixels(centre[k], "camera")).astype(int)
        r = int(np.round(lst.sigma[k] * PPM))  # as the drawing code rounds
        inside = 60 < row - r and row + r < H - 40 and 0 < col - r and col + r < W - 1
        if not (far and inside and r >= 4):
            continue
        # the centre dot and the four extreme points of the sigma circle are in the prior colour,
        # and none of them is in the picture drawn without priors
        for dc, dr in ((0, 0), (r, 0), (-r, 0), (0, r), (0, -r)):
            assert tuple(img[row + dr, col + dc]) == PRIOR_COLOR, (k, dc, dr)
            assert tuple(ref[row + dr, col + dc]) != PRIOR_COLOR
        checked += 1
    assert checked >= 1


def test_no_priors_before_the_first_arrival(kitti_inputs, tmp_path):
    result, priors = kitti_inputs
    assert read_object_lists(priors).latest(2) is None  # the first list arrives at frame 3
    with_p, without = tmp_path / "with", tmp_path / "without"
    assert _bev(result, with_p, "--priors", str(priors)) == 0
    assert _bev(result, without) == 0
    # frame 0 differs only by the note line ("priors: none arrived yet")
    note = render_bev(np.zeros((0, 7)), frame="camera", view=_view(), title="frame 0",
                      priors=BevPriors(np.zeros((0, 7)), np.zeros(0), "priors: none arrived yet")).priors_note
    assert note is not None
    img, ref = cv2.imread(str(with_p / "000000.png")), cv2.imread(str(without / "000000.png"))
    diff = (img != ref).any(axis=2)
    x1, y1, x2, y2 = note
    assert diff[y1:y2, x1:x2].any()
    diff[y1:y2, x1:x2] = False
    assert not diff.any()
    # from frame 3 on a list is drawn
    assert (cv2.imread(str(with_p / "000003.png")) != cv2.imread(str(without / "000003.png"))).any()


def test_priors_folder_is_the_track_layout(kitti_inputs, tmp_path):
    result, priors = kitti_inputs  # result is 0000.txt: the folder's 0000.csv is used
    assert _bev(result, tmp_path / "file", "--priors", str(priors)) == 0
    assert _bev(result, tmp_path / "folder", "--priors", str(priors.parent)) == 0
    for f in (0, 10):
        a = cv2.imread(str(tmp_path / "file" / f"{f:06d}.png"))
        assert np.array_equal(a, cv2.imread(str(tmp_path / "folder" / f"{f:06d}.png")))


def _one_car(tmp_path):
    f = tmp_path / "0000.txt"
    f.write_text("0 1 Car 0 0 0 0 0 10 10 1.5 1.8 4.0 2.0 1.5 15.0 0.0\n")
    return f


def test_default_range_holds_the_priors(tmp_path):
    result = _one_car(tmp_path)
    # a prior far ahead and to the left, with a wide sigma circle
    priors = tmp_path / "p.csv"
    priors.write_text(HEADER + "0,0,7,Car,-40.0,1.5,90.0,4.0,1.8,1.5,0.0,0.0,0.0,3.0\n")
    out = tmp_path / "bev"
    assert main(["viz", str(result), "--bev", "-o", str(out), "--priors", str(priors)]) == 0
    img = cv2.imread(str(out / "000000.png"))
    lst = read_object_lists(priors).at(0)
    drawn = BevPriors(lst.boxes3d, lst.sigma)
    view = BevView.fit(np.vstack([read_kitti_labels(result).boxes3d, lst.boxes3d]), "camera",
                       points=drawn.extent("camera"))
    assert img.shape[:2] == view.size
    col, row = np.round(view.to_pixels(bev_params(lst.boxes3d, "camera")[0][0], "camera")).astype(int)
    r = round(3.0 * view.pixels_per_metre)
    H, W = view.size
    assert 0 <= col - r and col + r < W and 0 <= row - r and row + r < H  # the whole circle is inside
    assert tuple(img[row, col]) == PRIOR_COLOR
    assert tuple(img[row, col + r]) == PRIOR_COLOR
    # without priors the window is smaller: it is the priors that widened it
    assert main(["viz", str(result), "--bev", "-o", str(tmp_path / "plain")]) == 0
    assert cv2.imread(str(tmp_path / "plain" / "000000.png")).shape[:2] != img.shape[:2]


@pytest.mark.parametrize("case", ["bad_number", "missing", "lidar_frame"])
def test_bad_priors_exit_2_no_output(tmp_path, capsys, case):
    result = _one_car(tmp_path)
    priors = tmp_path / "p.csv"
    if case == "bad_number":
        priors.write_text(HEADER + "0,0,1,Car,1.0,1.5,abc,4.0,1.8,1.5,0.0,0.0,0.0,0.5\n")
        expect = f"{priors}:2: z: not a number"
    elif case == "missing":
        expect = f"{priors}: file not found"
    else:
        priors.write_text("stamp,arrival,id,class,x,y,z,l,w,h,yaw,vx,vy,sigma\n"
                          "0,0,1,Car,10.0,0.0,0.0,4.0,1.8,1.5,0.0,0.0,0.0,0.5\n")
        expect = f"{priors}: frame: the object lists are in the lidar frame"
    for out in (tmp_path / "bev", tmp_path / "bev.mp4"):
        capsys.readouterr()
        assert main(["viz", str(result), "--bev", "-o", str(out), "--priors", str(priors)]) == 2
        err = capsys.readouterr().err
        assert expect in err and len(err.strip().splitlines()) == 1
        assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted({"0000.txt", *(["p.csv"] if priors.exists() else [])})


def test_priors_without_bev_is_an_error(tmp_path, capsys):
    result = _one_car(tmp_path)
    priors = tmp_path / "p.csv"
    priors.write_text(HEADER + "0,0,1,Car,1.0,1.5,10.0,4.0,1.8,1.5,0.0,0.0,0.0,0.5\n")
    out = tmp_path / "out"
    assert main(["viz", str(result), "--frames", str(tmp_path), "-o", str(out), "--priors", str(priors)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--priors" in err and "--bev" in err
    assert not out.exists()
