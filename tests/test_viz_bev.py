"""Bird's-eye view: the automatic window holds every box, the scale bar measures what it says,
id labels never overlap, classes get a legend; nuScenes scenes are no longer cut."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from trackkit.geometry.boxes3d import bev_corners
from trackkit.viz import BevView, draw_bev, render_bev, scale_bar_length
from trackkit.viz.labels import rects_overlap


def _inside(view, boxes, frame):
    px = view.to_pixels(bev_corners(boxes, frame), frame).reshape(-1, 2)
    H, W = view.size
    return np.all((px[:, 0] >= 0) & (px[:, 0] <= W - 1) & (px[:, 1] >= 0) & (px[:, 1] <= H - 1))


def _random_boxes(rng, n, frame, spread=80.0):
    c = rng.uniform(-spread, spread, size=(n, 2))
    lwh = rng.uniform([0.5, 0.5, 1.5], [6.0, 2.5, 2.0], size=(n, 3))
    yaw = rng.uniform(-np.pi, np.pi, n)
    if frame == "camera":  # x, y, z, h, w, l, ry
        return np.column_stack([c[:, 0], np.full(n, 1.5), c[:, 1], lwh[:, 2], lwh[:, 1], lwh[:, 0], yaw])
    return np.column_stack([c[:, 0], c[:, 1], np.zeros(n), lwh[:, 0], lwh[:, 1], lwh[:, 2], yaw])


@pytest.mark.parametrize("frame", ["lidar", "camera"])
def test_auto_range_contains_every_corner(frame):
    rng = np.random.default_rng(3)
    boxes = _random_boxes(rng, 40, frame)
    view = BevView.fit(boxes, frame, margin=5.0)
    assert _inside(view, boxes, frame)
    assert max(view.size) <= 1000  # the resolution gives way, not the window
    # the margin is there: every corner at least 5 m from the window's edges
    px = view.to_pixels(bev_corners(boxes, frame), frame).reshape(-1, 2)
    H, W = view.size
    m = 5.0 * view.pixels_per_metre
    assert px[:, 0].min() >= m - 1 and px[:, 0].max() <= W - m + 1
    assert px[:, 1].min() >= m - 1 and px[:, 1].max() <= H - m + 1
    img = draw_bev(boxes, frame=frame)  # no view: fitted
    assert img.shape[:2] == view.size
    explicit = BevView(forward=(0, 20), lateral=(-10, 10), pixels_per_metre=10)
    assert draw_bev(boxes, frame=frame, view=explicit).shape[:2] == (200, 200)


def test_nuscenes_scene_fits(data_root):
    from trackkit.io.nuscenes import centerpoint_scenes, read_centerpoint

    scene = centerpoint_scenes(data_root / "nuscenes_centerpoint" / "val")[0]
    t = read_centerpoint(scene)
    old = BevView(forward=(-5.0, 60.0), lateral=(-30.0, 30.0))
    assert not _inside(old, t.boxes3d, "camera")  # the old default window cut this scene
    view = BevView.fit(t.boxes3d, "camera")
    assert _inside(view, t.boxes3d, "camera")


@pytest.mark.parametrize("ppm", [3.7, 8.0, 12.5])
def test_scale_bar_length_is_metres_times_ppm(ppm):
    view = BevView(forward=(0.0, 50.0), lateral=(-25.0, 25.0), pixels_per_metre=ppm)
    r = render_bev(np.zeros((0, 7)), view=view, grid=0)
    metres, px, (x0, y0) = r.scale_bar
    assert (metres, px) == scale_bar_length(view)
    assert px == round(metres * ppm)
    assert metres in (1, 2, 5, 10, 20, 50) and px <= view.size[1] / 4
    white = np.all(r.image == 255, axis=2)
    cols = np.nonzero(white[y0])[0]
    assert cols.min() == x0 and cols.max() == x0 + px  # the bar spans exactly px pixels
    assert np.all(white[y0, x0:x0 + px + 1])
    assert white[y0 - 4, x0] and white[y0 - 4, x0 + px]  # end ticks


def test_grid_in_metres():
    view = BevView(forward=(0.0, 60.0), lateral=(-30.0, 30.0), pixels_per_metre=5)
    r = render_bev(np.zeros((0, 7)), view=view, scale_bar=False)
    assert r.grid == 10.0
    grey = np.all(r.image == 60, axis=2)
    for lat in (-20, -10, 0, 10, 20):  # a vertical grid line at every 10 m of lateral offset
        c = round((lat + 30) * 5)
        assert grey[:, c].mean() > 0.5


def test_labels_disjoint_and_legend():
    rng = np.random.default_rng(0)
    boxes = _random_boxes(rng, 80, "lidar", spread=15.0)
    classes = rng.choice(["Car", "Pedestrian", "Cyclist"], size=80)
    r = render_bev(boxes, np.arange(100, 180), frame="lidar", classes=classes, title="crowd")
    rects = [p.rect for p in r.labels if p.rect is not None]
    assert len(rects) >= 60
    H, W = r.image.shape[:2]
    for a in rects:
        assert 0 <= a[0] and a[2] <= W and 0 <= a[1] and a[3] <= H
        assert not rects_overlap(a, r.legend)
    for a, b in itertools.combinations(rects, 2):
        assert not rects_overlap(a, b)
    _, y1, _, y2 = r.legend
    assert y2 - y1 == 16 * 3 + 9  # one row per class


def test_color_by_class_legend_shows_class_colours():
    from trackkit.viz.bev import class_styles

    boxes = np.array([[10.0, 0, 0, 4, 2, 1.5, 0], [20.0, 5, 0, 0.6, 0.6, 1.7, 0]])
    r = render_bev(boxes, frame="lidar", classes=["Car", "Pedestrian"])  # no ids: coloured by class
    styles = class_styles(["Car", "Pedestrian"])
    assert styles["Car"][0] != styles["Pedestrian"][0] and styles["Car"][1] != styles["Pedestrian"][1]
    x1, y1, x2, y2 = r.legend
    patch = r.image[y1:y2, x1:x2]
    for name in ("Car", "Pedestrian"):
        assert np.all(patch == styles[name][1], axis=2).any()
    with pytest.raises(ValueError):
        render_bev(boxes, frame="lidar", classes=["Car"])


def test_cli_bev_default_range_fits(tmp_path):
    import cv2

    from trackkit.cli import main

    # KITTI label rows: a car 80 m ahead, 40 m to the left, and one near the ego
    rows = ["0 1 Car 0 0 0 0 0 10 10 1.5 1.8 4.0 -40.0 1.5 80.0 0.0\n",
            "1 2 Pedestrian 0 0 0 0 0 10 10 1.7 0.6 0.8 2.0 1.5 5.0 0.0\n"]
    f = tmp_path / "0000.txt"
    f.write_text("".join(rows))
    out = tmp_path / "bev"
    assert main(["viz", str(f), "--bev", "-o", str(out)]) == 0
    img = cv2.imread(str(out / "000000.png"))
    from trackkit.io.kitti import read_kitti_labels

    t = read_kitti_labels(f)
    view = BevView.fit(t.boxes3d, "camera")
    assert img.shape[:2] == view.size and _inside(view, t.boxes3d, "camera")
