"""POLG (seed 000 §IV-B1): exact zero-noise lists, rates on real labels, noise scale, seeding, delay,
uninformative lists, and the ``trackkit priors generate`` command end to end."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.cli import main
from trackkit.errors import InputError
from trackkit.io.kitti import KITTI_CLASSES, kitti_sequences, label_path, read_kitti_labels
from trackkit.priors.io import read_object_lists
from trackkit.priors.objects import PRIOR_CLASSES
from trackkit.priors.polg import (
    POLGConfig,
    generate_object_lists,
    track_velocities,
    uninformative_object_lists,
)

EXACT = POLGConfig(noise=0, drop=0, fp=0, label_change=0)


def label_line(frame, tid, typ, x, y, z, l=4.0, w=1.8, h=1.5, ry=0.1):
    return f"{frame} {tid} {typ} 0 0 0 10 10 50 50 {h} {w} {l} {x} {y} {z} {ry}\n"


@pytest.fixture
def small_labels(tmp_path):
    """Car 0 at frames 0,1,3 (moving), Pedestrian 1 only at frame 1, a DontCare, frame 2 empty."""
    path = tmp_path / "0042.txt"
    path.write_text(label_line(0, 0, "Car", 0.0, 1.6, 10.0)
                    + "0 -1 DontCare -1 -1 -10 1 1 5 5 -1000 -1000 -1000 -10 -1 -1 -1\n"
                    + label_line(1, 0, "Car", 1.0, 1.6, 12.0)
                    + label_line(1, 1, "Pedestrian", -2, 1.7, 8, 0.8, 0.6, 1.7)
                    + label_line(3, 0, "Car", 4.0, 1.6, 12.0) + label_line(4, 5, "Van", 3.0, 1.6, 30.0))
    return path


@pytest.fixture(scope="module")
def all_labels(kitti_root):
    root = kitti_root / "train"
    return {seq: read_kitti_labels(label_path(root, seq)) for seq in kitti_sequences(root)}


def test_track_velocities_finite_differences_by_hand():
    frames = np.array([3, 0, 1, 1, 7])
    ids = np.array([0, 0, 0, 1, -1])
    boxes = np.zeros((5, 7))
    boxes[:, 0] = [4.0, 0.0, 1.0, 9.0, 5.0]   # x
    boxes[:, 2] = [12.0, 10.0, 12.0, 9.0, 5.0]  # z
    v = track_velocities(frames, ids, boxes, "camera")
    np.testing.assert_allclose(v, [[3.0 / 2, 0.0],        # last frame: backward (3 -> 1 over 2 frames)
                                   [1.0, 2.0],            # first frame: forward
                                   [4.0 / 3, 2.0 / 3],    # central over frames 0..3
                                   [0.0, 0.0],            # single-frame track
                                   [0.0, 0.0]])           # no track id


def test_zero_noise_lists_are_the_ground_truth(small_labels):
    stream = generate_object_lists(read_kitti_labels(small_labels), EXACT)
    assert [x.stamp for x in stream] == [0, 1, 2, 3, 4] and [x.arrival for x in stream] == [0, 1, 2, 3, 4]
    assert [len(x) for x in stream] == [1, 2, 0, 1, 1]  # DontCare excluded, empty frame 2 is an empty list
    lst = stream[1]
    np.testing.assert_array_equal(lst.ids, [0, 1])
    np.testing.assert_array_equal(lst.classes, [KITTI_CLASSES["Car"], KITTI_CLASSES["Pedestrian"]])
    np.testing.assert_array_equal(lst.boxes3d[0], [1.0, 1.6, 12.0, 4.0, 1.8, 1.5, 0.1])
    np.testing.assert_allclose(lst.velocities, [[4.0 / 3, 2.0 / 3], [0.0, 0.0]])
    np.testing.assert_array_equal(lst.sigma, [0.0, 0.0])
    assert stream[4].classes[0] == PRIOR_CLASSES["Van"]
    only_cars = generate_object_lists(read_kitti_labels(small_labels), EXACT, classes=["Car"])
    assert [len(x) for x in only_cars] == [1, 1, 0, 1, 0]


def test_zero_noise_on_real_labels_equals_boxes_and_differences(all_labels):
    labels = all_labels["0000"]
    stream = generate_object_lists(labels, EXACT, key="0000")
    care = labels.types != "DontCare"
    vel = track_velocities(labels.frames[care], labels.ids[care], labels.boxes3d[care])
    for lst in stream:
        rows = np.flatnonzero(care & (labels.frames == lst.stamp))
        np.testing.assert_array_equal(lst.boxes3d, labels.boxes3d[rows])
        np.testing.assert_array_equal(lst.ids, labels.ids[rows])
        np.testing.assert_allclose(lst.velocities, vel[care.cumsum()[rows] - 1], atol=1e-12)


def _counts(all_labels, config):
    """(ground-truth objects, kept true objects, false positives, changed labels) over all sequences."""
    n_gt = kept = fps = changed = 0
    for seq, labels in all_labels.items():
        care = labels.types != "DontCare"
        gt_class = {(int(f), int(i)): PRIOR_CLASSES[t] for f, i, t in
                    zip(labels.frames[care], labels.ids[care], labels.types[care])}
        n_gt += len(gt_class)
        first_fp_id = int(labels.ids.max()) + 1
        for lst in generate_object_lists(labels, config, key=seq):
            true = lst.ids < first_fp_id
            kept += int(true.sum())
            fps += int((~true).sum())
            changed += sum(gt_class[(lst.stamp, int(i))] != int(c)
                           for i, c in zip(lst.ids[true], lst.classes[true]))
    return n_gt, kept, fps, changed


def test_rates_on_real_labels(all_labels):
    n_gt, kept, fps, changed = _counts(all_labels, POLGConfig())  # seed defaults 0.2 / 0.1 / 0.3
    assert n_gt > 20000
    assert abs(1 - kept / n_gt - 0.2) < 0.015
    assert abs(fps / n_gt - 0.1) < 0.01
    assert abs(changed / kept - 0.3) < 0.015
    n_gt, kept, fps, changed = _counts(all_labels, POLGConfig(drop=0.5, fp=0.0, label_change=0.0))
    assert abs(1 - kept / n_gt - 0.5) < 0.015 and fps == 0 and changed == 0


def test_label_change_targets_the_other_kitti_classes(all_labels):
    labels = all_labels["0000"]
    stream = generate_object_lists(labels, POLGConfig(noise=0, drop=0, fp=0, label_change=1.0))
    targets = {PRIOR_CLASSES[c] for c in ("Car", "Pedestrian", "Cyclist")}
    care = labels.types != "DontCare"
    gt = {(int(f), int(i)): PRIOR_CLASSES[t] for f, i, t in zip(labels.frames[care], labels.ids[care],
                                                               labels.types[care])}
    for lst in stream:
        for i, c in zip(lst.ids, lst.classes):
            assert int(c) in targets and int(c) != gt[(lst.stamp, int(i))]


def test_noise_std_is_bounded_by_the_documented_scale(all_labels):
    config = POLGConfig(drop=0, fp=0, label_change=0)  # noise 0.06, position_scale 10 m
    exact = {seq: generate_object_lists(lab, EXACT, key=seq) for seq, lab in all_labels.items()}
    pos_z, sig, vel_res, size_rel = [], [], [], []
    for seq, labels in all_labels.items():
        for noisy, truth in zip(generate_object_lists(labels, config, key=seq), exact[seq]):
            sig.append(noisy.sigma)
            pos_z.append(((noisy.centers - truth.centers) / np.maximum(noisy.sigma, 1e-9)[:, None]).ravel())
            vel_res.append((noisy.velocities - truth.velocities).ravel())
            size_rel.append((noisy.boxes3d[:, 3:6] / truth.boxes3d[:, 3:6] - 1).ravel())
            np.testing.assert_array_equal(noisy.boxes3d[:, 6], truth.boxes3d[:, 6])  # yaw untouched
    sig, pos_z = np.concatenate(sig), np.concatenate(pos_z)
    assert sig.min() >= 0 and sig.max() <= config.max_position_std == pytest.approx(0.6)
    assert abs(sig.mean() - 0.3) < 0.01  # sigma ~ U[0, 0.6] m
    assert abs(pos_z.std() - 1.0) < 0.02  # the reported sigma is the std actually applied
    # velocity and size: std of N(0, u^2 scale^2) with u ~ U[0, noise] is noise * scale / sqrt(3)
    assert abs(np.concatenate(vel_res).std() - 0.06 / np.sqrt(3)) < 0.002
    assert abs(np.concatenate(size_rel).std() - 0.06 / np.sqrt(3)) < 0.002
    wide = generate_object_lists(all_labels["0000"], POLGConfig(position_scale=2.0), key="0000")
    assert max(float(x.sigma.max(initial=0)) for x in wide) <= 0.12


def test_seeding_is_reproducible_and_keyed(small_labels):
    labels = read_kitti_labels(small_labels)
    cfg = POLGConfig(fp=1.0)

    def same(a, b):
        return len(a) == len(b) and all(x.equals(y) for x, y in zip(a, b))

    assert same(generate_object_lists(labels, cfg, key="a"), generate_object_lists(labels, cfg, key="a"))
    assert not same(generate_object_lists(labels, cfg, key="a"), generate_object_lists(labels, cfg, key="b"))
    other = POLGConfig(fp=1.0, seed=1)
    assert not same(generate_object_lists(labels, cfg, key="a"),
                    generate_object_lists(labels, other, key="a"))
    # a drop sweep keeps the noise of the objects it keeps (independent random streams)
    full = generate_object_lists(labels, POLGConfig(drop=0, fp=0), key="a")
    dropped = generate_object_lists(labels, POLGConfig(drop=0.5, fp=0), key="a")
    for a, b in zip(full, dropped):
        assert a.subset(np.isin(a.ids, b.ids)).equals(b)


def test_delay_and_period(small_labels):
    labels = read_kitti_labels(small_labels)
    stream = generate_object_lists(labels, POLGConfig(noise=0, drop=0, fp=0, label_change=0, delay=2))
    assert all(x.arrival == x.stamp + 2 for x in stream)
    assert len(stream.at(1)) == 0  # nothing arrived yet
    for t in range(2, 7):
        got = stream.at(t)
        want = next(x for x in stream if x.stamp == min(t - 2, 4)).propagate(t)
        assert got.source_stamp == min(t - 2, 4) and got.equals(want)
    # at t=3 the list of stamp 1 (car at x=1, z=12, v=(4/3, 2/3)) moved two frames
    np.testing.assert_allclose(stream.at(3).centers[0], [1.0 + 2 * 4.0 / 3, 1.6, 12.0 + 2 * 2.0 / 3])
    slow = generate_object_lists(labels, POLGConfig(period=2))
    assert [x.stamp for x in slow] == [0, 2, 4]


def test_uninformative_lists_keep_counts_and_carry_no_positions(all_labels):
    labels = all_labels["0000"]
    gt = generate_object_lists(labels, EXACT)
    noise = uninformative_object_lists(labels, POLGConfig(), key="0000")
    assert [len(x) for x in noise] == [len(x) for x in gt]
    assert noise.n_objects == gt.n_objects and len(noise) == len(gt)
    again = uninformative_object_lists(labels, POLGConfig(), key="0000")
    assert all(x.equals(y) for x, y in zip(noise, again))
    polg = generate_object_lists(labels, POLGConfig(), key="0000")

    def near_fraction(stream):
        hits = total = 0
        for lst, truth in zip(stream, gt):
            if len(lst) and len(truth):
                d = np.linalg.norm(lst.centers[:, None, [0, 2]] - truth.centers[None, :, [0, 2]], axis=2)
                hits += int((d.min(axis=1) < 1.0).sum())
                total += len(lst)
        return hits / total

    assert near_fraction(polg) > 0.8 and near_fraction(noise) < 0.1
    low, high = gt_range = (np.min([x.centers.min(0) for x in gt if len(x)], axis=0),
                            np.max([x.centers.max(0) for x in gt if len(x)], axis=0))
    assert gt_range and all(((x.centers >= low) & (x.centers <= high)).all() for x in noise)
    assert max(float(x.sigma.max(initial=0)) for x in noise) <= 0.6
    delayed = uninformative_object_lists(labels, POLGConfig(delay=3))
    assert all(x.arrival == x.stamp + 3 for x in delayed)


@pytest.mark.parametrize("field, value", [("noise", -0.1), ("drop", 1.5), ("label_change", -0.1),
                                          ("fp", float("nan")), ("delay", -1), ("delay", 1.5), ("period", 0)])
def test_config_validation(field, value):
    with pytest.raises(InputError, match=f"^{field}: "):
        POLGConfig(**{field: value})


def test_unknown_class_and_empty_labels(tmp_path):
    empty = tmp_path / "e.txt"
    empty.write_text("")
    labels = read_kitti_labels(empty)
    with pytest.raises(InputError, match="^classes: unknown class 'Bus'"):
        generate_object_lists(labels, classes=["Bus"])
    assert len(generate_object_lists(labels)) == 0 and len(uninformative_object_lists(labels)) == 0


# ------------------------------------------------------------------------------------------------- CLI


def test_cli_file_and_folder_modes_agree_and_match_the_library(small_labels, tmp_path):
    out_file = tmp_path / "one.json"
    assert main(["priors", "generate", "--gt", str(small_labels), "-o", str(out_file), "--seed", "3",
                 "--delay", "1", "--fp", "0.5"]) == 0
    lib = generate_object_lists(read_kitti_labels(small_labels), POLGConfig(seed=3, delay=1, fp=0.5),
                                key="0042")
    got = read_object_lists(out_file)
    assert len(got) == len(lib) and all(a.equals(b) for a, b in zip(got, lib))
    out_dir = tmp_path / "dir"
    assert main(["priors", "generate", "--gt", str(small_labels.parent), "-o", str(out_dir), "--seed", "3",
                 "--delay", "1", "--fp", "0.5", "--format", "json"]) == 0
    assert [p.name for p in out_dir.iterdir()] == ["0042.json"]
    assert (out_dir / "0042.json").read_text() == out_file.read_text()
    assert main(["priors", "generate", "--gt", str(small_labels), "-o", str(tmp_path / "n.csv"),
                 "--kind", "noise"]) == 0
    assert read_object_lists(tmp_path / "n.csv").n_objects == 5


def test_cli_on_kitti_root(kitti_root, tmp_path, capsys):
    out = tmp_path / "priors"
    assert main(["priors", "generate", "--gt", str(kitti_root / "train"), "-o", str(out),
                 "--seqs", "0003,0005", "--drop", "0.3"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["0003.csv", "0005.csv"]
    labels = read_kitti_labels(label_path(kitti_root / "train", "0003"))
    got = read_object_lists(out / "0003.csv")
    want = generate_object_lists(labels, POLGConfig(drop=0.3), key="0003")
    assert len(got) == labels.n_frames and all(a.equals(b) for a, b in zip(got, want))
    assert "0003: " in capsys.readouterr().out


def test_cli_errors_leave_no_output(small_labels, tmp_path, capsys):
    bad = small_labels.parent / "0043.txt"
    bad.write_text(label_line(0, 0, "Car", 0.0, 1.6, 10.0) + "1 0 Car 0 0 0 10 10 50 50 1.5 1.8\n")
    out = tmp_path / "out"
    assert main(["priors", "generate", "--gt", str(small_labels.parent), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:2: l:" in err and not out.exists()  # 0042 was fine but nothing is written
    with pytest.raises(SystemExit) as usage:  # a range-checked option: an argparse usage error (issue 17)
        main(["priors", "generate", "--gt", str(small_labels), "-o", str(tmp_path / "x.csv"), "--drop", "1.5"])
    assert usage.value.code == 2
    assert "drop: " in capsys.readouterr().err and not (tmp_path / "x.csv").exists()
    assert main(["priors", "generate", "--gt", str(small_labels), "-o", str(tmp_path / "x.txt")]) == 2
    assert "-o must be a .csv or .json file" in capsys.readouterr().err
    assert main(["priors", "generate", "--gt", str(small_labels.parent), "-o", str(out),
                 "--seqs", "9999"]) == 2
    assert "9999" in capsys.readouterr().err and not out.exists()
