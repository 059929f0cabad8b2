"""3D trackers: AB3DMOT parity on real KITTI files, cascade behaviour, ids, yaw flips, end to end."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.core import Detections
from trackkit.geometry.boxes3d import iou3d_matrix
from trackkit.io.kitti import label_path, pointrcnn_path, read_kitti_labels, read_kitti_results
from trackkit.trackers import make_tracker
from trackkit.trackers.ab3d import AB3D, AB3DConfig, PerClassTracker3D
from trackkit.trackers.lmot3d import LMOT3D, LMOT3DConfig
from trackkit.trackers.run3d import make_tracker_3d, results_to_table, track_kitti_file, track_kitti_root


def _cars(t: int, n: int = 3) -> np.ndarray:
    """n cars 6 m apart driving along +x at 1 m/frame (KITTI camera frame)."""
    b = np.zeros((n, 7))
    b[:, 0] = np.arange(n) * 0.0 + t * 1.0
    b[:, 2] = 10.0 + 6.0 * np.arange(n)
    b[:, 1] = 1.6
    b[:, 3:6] = [4.0, 1.6, 1.5]
    return b


def _dets(boxes: np.ndarray, scores=None, cls: int = 2) -> Detections:
    n = len(boxes)
    scores = np.full(n, 5.0) if scores is None else np.asarray(scores, dtype=float)
    return Detections(np.tile([100.0, 100, 200, 200], (n, 1)), scores, np.full(n, cls), boxes3d=boxes)


@pytest.mark.parametrize("tracker", [AB3D(), LMOT3D()])
def test_constant_velocity_cars_keep_their_ids(tracker):
    rng = np.random.default_rng(0)
    ids = None
    for t in range(30):
        boxes = _cars(t) + rng.normal(0, 0.05, (3, 7)) * [1, 0, 1, 0, 0, 0, 0.2]
        perm = rng.permutation(3)  # input order must not matter
        out = tracker.update(_dets(boxes[perm]))
        if t >= 3:
            assert len(out) == 3
            order = np.argsort(out.boxes3d[:, 2])
            if ids is None:
                ids = out.ids[order]
            assert (out.ids[order] == ids).all()
            # det_index points back at the input row the track was updated from
            np.testing.assert_allclose(np.sort(out.det_index), [0, 1, 2])
            np.testing.assert_allclose(out.boxes3d[:, 2], boxes[perm][out.det_index, 2], atol=0.2)
    # the filter learned the velocity (1 m/frame along x)
    np.testing.assert_allclose(out.velocities[:, 0], 1.0, atol=0.1)


def test_backward_detection_keeps_the_track():
    tr = AB3D()
    for t in range(10):
        b = _cars(t, 1)
        if t in (5, 6):
            b[:, 6] += np.pi  # the detector flips the heading
        out = tr.update(_dets(b))
    assert out.ids.tolist() == [1]
    assert abs(np.cos(out.boxes3d[0, 6])) > 0.99


def test_low_score_detections_extend_but_never_start_tracks():
    cfg = LMOT3DConfig(high_score=1.0, min_hits=1, report_lost=0)
    tr = LMOT3D(cfg)
    out = tr.update(_dets(_cars(0, 2), scores=[5.0, 0.2]))  # second car only low-score
    assert len(out) == 1
    for t in range(1, 5):
        out = tr.update(_dets(_cars(t, 1), scores=[0.3]))  # the tracked car, now low-score
        assert out.ids.tolist() == [1] and out.det_index.tolist() == [0]
    # AB3DMOT starts a track from every detection
    ab = AB3D(AB3DConfig(min_hits=1))
    assert len(ab.update(_dets(_cars(0, 2), scores=[5.0, 0.2]))) == 2


def test_per_class_trackers_keep_classes_apart():
    tr = PerClassTracker3D({2: lambda: AB3D(AB3DConfig(min_hits=1)), 1: lambda: AB3D(AB3DConfig.kitti("Pedestrian"))})
    boxes = _cars(0, 2)
    for t in range(3):
        boxes = _cars(t, 2)
        d = Detections(np.zeros((2, 4)), [5.0, 5.0], [2, 1], boxes3d=boxes, has_2d=False)
        out = tr.update(d)
    assert sorted(out.classes.tolist()) == [1, 2]
    assert len(set(out.ids.tolist())) == 2


def test_registry_and_update_array():
    tr = make_tracker("lmot3d", min_hits="1")
    arr = np.column_stack([_cars(0), np.full(3, 5.0), np.full(3, 2.0)])
    out = tr.update_array(arr)
    assert out.shape == (3, 10) and sorted(out[:, 7].tolist()) == [1.0, 2.0, 3.0]
    assert isinstance(make_tracker("ab3d"), AB3D)


@pytest.mark.parametrize("seq", ["0000", "0004", "0020"])
@pytest.mark.parametrize("cls", ["Car", "Pedestrian", "Cyclist"])
def test_ab3d_reproduces_ab3dmot_output(kitti_root, cls, seq):
    """Row-for-row parity with AB3DMOT's published output on the same PointRCNN file (0004 and
    0020 need AB3DMOT's full-matrix assignment for Car; Cyclist its 2 m distance gate)."""
    root = kitti_root / "train"
    n = read_kitti_labels(label_path(root, seq)).n_frames
    res = track_kitti_file(make_tracker_3d("ab3d", cls), pointrcnn_path(root, cls, seq), n_frames=n)
    ours = results_to_table(res)
    ref = read_kitti_results(kitti_root / "reference" / "ab3dmot_train" / f"{seq}.txt").of_type(cls)
    assert len(ours) == len(ref)
    ob, rb = ours.by_frame(), ref.by_frame()
    assert sorted(ob) == sorted(rb)
    id_map: dict[int, int] = {}
    for f, r in rb.items():
        o = ob[f]
        m = iou3d_matrix(r.boxes3d, o.boxes3d)
        assert (m.max(axis=1) > 0.999).all(), f"frame {f}"
        j = m.argmax(axis=1)
        np.testing.assert_allclose(o.scores[j], r.scores, atol=1e-3)
        # the same id partition: each reference id maps to one of ours for the whole sequence
        for ri, oi in zip(r.ids.tolist(), o.ids[j].tolist()):
            assert id_map.setdefault(ri, oi) == oi
    assert len(set(id_map.values())) == len(id_map)


def test_track_kitti_root_end_to_end(kitti_root, tmp_path):
    root = kitti_root / "train"
    run = track_kitti_root(lambda c: make_tracker_3d("lmot3d", c), root, ["0000"], ["Car", "Cyclist"], tmp_path)
    back = read_kitti_results(tmp_path / "0000.txt")
    assert set(back.types.tolist()) <= {"Car", "Cyclist"} and len(back) > 100
    # ids are unique across classes within the file
    for i in np.unique(back.ids):
        assert len(set(back.types[back.ids == i].tolist())) == 1
    assert run.frames["Car"] == read_kitti_labels(label_path(root, "0000")).n_frames


def test_bev_trails_and_plots():
    from trackkit.viz.bev_tracks import bev_trails, draw_bev_trails, plot_bev_tracks

    tr = AB3D(AB3DConfig(min_hits=1))
    results = [(t, tr.update(_dets(_cars(t)))) for t in range(10)]
    trails = bev_trails(results, "camera")
    assert sorted(trails) == [1, 2, 3]
    # camera BEV plane is (x, z): each car moves 1 m per frame along x at constant z
    np.testing.assert_allclose(np.diff(trails[1][:, 1]), 1.0, atol=0.3)
    np.testing.assert_allclose(trails[1][:, 2], trails[1][0, 2], atol=0.2)
    img = draw_bev_trails(results, frame="camera")
    assert img.ndim == 3 and (img != 30).any()
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    fig = plot_bev_tracks(results, frame="camera")
    assert len(fig.axes[0].lines) == 6  # 3 trails + 3 footprints


def test_cli_track_kitti_file_and_root(kitti_root, tmp_path):
    import subprocess
    import sys

    root = kitti_root / "train"
    det = root / "pointrcnn_Pedestrian" / "0000.txt"
    out = tmp_path / "ped.txt"
    r = subprocess.run([sys.executable, "-m", "trackkit", "track", "--format", "kitti", str(det), "-o", str(out),
                        "--tracker", "lmot3d"], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    back = read_kitti_results(out)
    assert set(back.types.tolist()) == {"Pedestrian"} and len(back) > 50
    r = subprocess.run([sys.executable, "-m", "trackkit", "track", "--format", "kitti", str(root), "-o",
                        str(tmp_path / "all"), "--seqs", "0000", "--classes", "Car", "--set", "Car.max_age=3"],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    assert set(read_kitti_results(tmp_path / "all" / "0000.txt").types.tolist()) == {"Car"}
    bad = tmp_path / "bad.txt"
    bad.write_text("0,2,1,2,3\n")
    r = subprocess.run([sys.executable, "-m", "trackkit", "track", "--format", "kitti", str(bad), "-o",
                        str(tmp_path / "x.txt")], capture_output=True, text=True, check=False)
    assert r.returncode == 2 and f"{bad}:1:" in r.stderr


_TRACK_FIELDS = ("ids", "boxes", "scores", "classes", "states", "det_index", "boxes3d", "velocities")


def _same_tracks(a, b) -> bool:
    return len(a) == len(b) and all(np.array_equal(getattr(x, f), getattr(y, f))
                                    for x, y in zip(a, b) for f in _TRACK_FIELDS)


def test_batched_tracking_equals_one_run_per_sequence():
    """Sequences of different lengths, with empty frames, two classes each and ids starting at 1:
    tracked side by side, every sequence gets exactly its own online output."""
    from trackkit.trackers.run3d import track_batched

    rng = np.random.default_rng(4)
    seqs = []
    for s, length in enumerate((12, 30, 1, 20)):
        frames = []
        for t in range(length):
            boxes = _cars(t, 4) + rng.normal(0, 0.05, (4, 7)) + [0, 0, 30 * (s % 2), 0, 0, 0, 0]
            keep = rng.random(4) > 0.25 if t % 7 else np.zeros(4, dtype=bool)  # misses, empty frames
            d = _dets(boxes[keep], rng.normal(1.0, 1.5, int(keep.sum())))
            frames.append(Detections(d.boxes, d.scores, np.where(np.arange(len(d)) % 2, 1, 2), boxes3d=d.boxes3d))
        seqs.append(frames)
    for make in (lambda: LMOT3D(LMOT3DConfig(max_age=1, report_lost=1)), lambda: AB3D(AB3DConfig(min_hits=1)),
                 lambda: AB3D(AB3DConfig.kitti("Car"))):
        online = []
        for frames in seqs:
            tr = make()
            online.append([tr.update(d) for d in frames])
        timer: list[float] = []
        batched = track_batched(make(), seqs, timer)
        assert len(timer) == 1 and timer[0] > 0
        assert [len(b) for b in batched] == [len(f) for f in seqs]
        for b, o in zip(batched, online):
            assert _same_tracks(b, o)
        for b in batched:  # ids renumbered per sequence: each starts at 1
            assert min((int(t.ids.min()) for t in b if len(t)), default=1) == 1
        assert sum(len(t) for t in batched[1]) > 20  # not a trivial case


@pytest.mark.parametrize("name", ["ab3d", "lmot3d"])
def test_batched_kitti_run_equals_the_online_run(kitti_root, name):
    from trackkit.trackers.run3d import track_kitti_batched

    root, seqs = kitti_root / "train", ["0000", "0004"]
    classes = ["Car", "Pedestrian", "Cyclist"]
    run = track_kitti_root(lambda c: make_tracker_3d(name, c), root, seqs, classes)
    for c in classes:
        results, seconds, frames = track_kitti_batched(lambda c: make_tracker_3d(name, c), root, seqs, c)
        assert frames == run.frames[c] and seconds > 0
        for seq in seqs:
            assert _same_tracks(results[seq], run.per_class[(seq, c)]), (c, seq)


@pytest.mark.parametrize("metric", ["giou3d", "iou3d", "dist3d"])
def test_affinity_blocks_equal_the_per_label_matrices(metric):
    from trackkit.trackers.ab3d import affinity_blocks, affinity_matrix

    rng = np.random.default_rng(8)
    a = _cars(0, 12) + rng.normal(0, 0.5, (12, 7))
    b = a[rng.permutation(12)][:9] + rng.normal(0, 0.3, (9, 7))
    ga, gb = rng.integers(0, 4, 12), rng.integers(1, 6, 9)
    blocks = affinity_blocks(metric, a, b, ga, gb)
    shared = np.intersect1d(ga, gb)
    assert len(blocks) == len(shared)
    for k, (rows, cols, aff) in zip(shared.tolist(), blocks):
        assert np.array_equal(rows, (ga == k).nonzero()[0]) and np.array_equal(cols, (gb == k).nonzero()[0])
        assert np.array_equal(aff, affinity_matrix(metric, a[rows], b[cols]))  # bit for bit
    assert affinity_blocks(metric, a, b, np.zeros(12, int), np.ones(9, int)) == []


def test_batched_tracking_refuses_bad_input():
    from trackkit.errors import InputError
    from trackkit.trackers.run3d import track_batched

    neg = _dets(_cars(0, 2), cls=-1)
    with pytest.raises(InputError, match="class ids must be >= 0"):
        track_batched(LMOT3D(), [[neg]])
    with pytest.raises(InputError, match="3D tracker"):
        track_batched(make_tracker("sort"), [[neg]])
    assert track_batched(LMOT3D(), []) == []


def test_cli_batch_writes_the_same_result_files(kitti_root, tmp_path):
    import subprocess
    import sys

    root = kitti_root / "train"

    def track(out, *extra):
        return subprocess.run([sys.executable, "-m", "trackkit", "track", "--format", "kitti", str(root), "-o",
                               str(out), "--seqs", "0000,0003", "--classes", "Car,Cyclist", *extra],
                              capture_output=True, text=True, check=False)

    assert track(tmp_path / "online").returncode == 0
    r = track(tmp_path / "batch", "--batch")
    assert r.returncode == 0, r.stderr
    for seq in ("0000", "0003"):
        a, b = (tmp_path / "online" / f"{seq}.txt").read_bytes(), (tmp_path / "batch" / f"{seq}.txt").read_bytes()
        assert a == b and len(a) > 1000
    r = subprocess.run([sys.executable, "-m", "trackkit", "track", "--format", "kitti",
                        str(root / "pointrcnn_Car" / "0000.txt"), "-o", str(tmp_path / "x.txt"), "--batch"],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 2 and "--batch needs a KITTI root" in r.stderr
