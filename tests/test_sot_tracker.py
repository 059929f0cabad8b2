"""SingleObjectTracker3D (seed 001_f8dfbac51ce42990.txt §III-C/D): synthetic walks, size priors,
the refinement's states and fill-ins, bad input, and one real KITTI sequence."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from trackkit.core import Detections
from trackkit.detectors.matnet import MatnetConfig
from trackkit.errors import InputError
from trackkit.eval.sot import evaluate_ope
from trackkit.io.sot import load_candidates, read_sot_file, tracklet_candidates, tracklets_from_root
from trackkit.sot import (
    SingleObjectTracker3D,
    SOTConfig,
    SOTState,
    evaluate_runs,
    run_kitti_sot,
    track_tracklet,
)

PED = np.array([0.8, 0.65, 1.7])   # l, w, h


def _dets(boxes, scores) -> Detections:
    boxes = np.asarray(boxes, float).reshape(-1, 7)
    return Detections(np.zeros((len(boxes), 4)), np.asarray(scores, float), boxes3d=boxes, has_2d=False)


def _walk(T: int = 60, rng=None, drop=(), distractor: bool = True, offset: float = 1.8, clutter: bool = True):
    """A pedestrian walking along +x at 0.14 m/frame (1.4 m/s at 10 Hz), 15 m ahead of the camera;
    a distractor walking the other way ``offset`` m beside it and random clutter 4-8 m away;
    ``drop``: frames where the target is not detected."""
    rng = rng or np.random.default_rng(0)
    gt = np.zeros((T, 7))
    gt[:, 0] = -4.0 + 0.14 * np.arange(T)
    gt[:, 1] = 1.6
    gt[:, 2] = 15.0
    gt[:, 3:6] = PED
    cands = []
    for t in range(T):
        boxes, scores = [], []
        if t not in drop:
            b = gt[t].copy()
            b[[0, 2]] += rng.normal(scale=0.05, size=2)
            boxes.append(b)
            scores.append(2.0)
        if distractor:
            d = gt[t].copy()
            d[0] = 4.0 - 0.14 * t
            d[2] += offset
            boxes.append(d)
            scores.append(3.0)
        for _ in range(rng.integers(0, 3) if clutter else 0):
            c = gt[t].copy()
            c[[0, 2]] += rng.uniform(4.0, 8.0, size=2) * rng.choice([-1, 1], size=2)
            boxes.append(c)
            scores.append(rng.normal())
        cands.append(_dets(boxes, scores))
    return gt, cands


def test_omega_is_the_adapters_threshold():
    assert SOTConfig().omega == MatnetConfig().response_threshold
    assert SOTConfig.paper().trend_floor == 5.0 and SOTConfig.paper().trend_window == 10
    assert SOTConfig.kitti("Cyclist").class_name == "Cyclist"


@pytest.mark.parametrize("config", [SOTConfig.kitti(), SOTConfig.paper(), SOTConfig.kitti().without_refinement()])
def test_straight_walk_with_distractors_is_tracked(config):
    gt, cands = _walk()
    run = track_tracklet(config, gt[0], cands)
    err = np.linalg.norm(run.boxes[:, [0, 2]] - gt[:, [0, 2]], axis=1)
    assert err.max() < 0.3
    assert set(run.states[1:]) == {"tracking"}
    assert evaluate_ope(gt, run.boxes, skip_first=True).success > 70


def test_dropout_searches_then_recovers_with_filled_frames():
    # the distractor stays outside the growing search region until the target is back:
    # S = max(2 m floor, 9 x 0.14 m) = 2 m, across-heading half width (n S + 2 w) / 2 < 6 m for n <= 5
    drop = range(20, 25)
    gt, cands = _walk(drop=drop, offset=6.0, clutter=False)
    trk = SingleObjectTracker3D(SOTConfig.kitti())
    trk.init(gt[0], 0)
    results, ns = [], []
    for t, c in enumerate(cands[1:], start=1):
        results.append(trk.update(c, t))
        ns.append(trk.n)
    states = [r.state for r in results]
    assert ns[19:24] == [1, 2, 3, 4, 5] and ns[24] == 0      # step 4: n + 1 per lost frame, reset on recovery
    assert all(s == SOTState.SEARCHING for s in states[19:24])
    assert states[24] == SOTState.RECOVERED and states[25] == SOTState.TRACKED
    filled = results[24].filled
    assert [f for f, _ in filled] == list(drop)
    boxes = np.array([b for _, b in filled])
    # linear between the last located box (frame 19) and the recovered one (frame 25)
    np.testing.assert_allclose(np.diff(boxes[:, 0]), (results[24].box3d[0] - results[18].box3d[0]) / 6, atol=1e-9)
    assert np.abs(boxes[:, 0] - gt[20:25, 0]).max() < 0.2
    # track_tracklet applies the fill-ins
    run = track_tracklet(SOTConfig.kitti(), gt[0], cands)
    assert run.states[20:25] == ["filled"] * 5 and run.states[25] == "recovered"
    np.testing.assert_allclose(run.boxes[20:25], boxes)


def test_without_refinement_a_dropout_takes_the_distractor():
    gt, cands = _walk(drop=range(20, 25), offset=6.0, clutter=False)
    run = track_tracklet(SOTConfig.kitti().without_refinement(), gt[0], cands)
    err = np.linalg.norm(run.boxes[:, [0, 2]] - gt[:, [0, 2]], axis=1)
    assert err[20] > 1.0                   # best remaining candidate is the other person


def test_size_prior_rejects_a_car_sized_candidate():
    gt, cands = _walk(T=12, distractor=False, rng=np.random.default_rng(1))
    car = gt[10].copy()
    car[3:6] = [4.2, 1.8, 1.5]
    cands[10] = _dets([car], [6.0])        # the target is missing, a car sits where it should be
    cfg = SOTConfig.kitti().without_refinement()
    trk = SingleObjectTracker3D(cfg)
    trk.init(gt[0], 0)
    res = [trk.update(c, t) for t, c in enumerate(cands[1:11], start=1)][-1]
    assert res.index == -1 and res.state == SOTState.SEARCHING
    assert np.allclose(res.box3d[3:6], trk.template[3:6]) and res.box3d[3] < 1.5
    trk2 = SingleObjectTracker3D(replace(cfg, use_priors=False))
    trk2.init(gt[0], 0)
    res2 = [trk2.update(c, t) for t, c in enumerate(cands[1:11], start=1)][-1]
    assert res2.index == 0                 # without the prior the car is taken


def test_cyclist_prior_differs_from_pedestrian():
    cyc = np.array([[0, 1.6, 15, 1.8, 0.6, 1.7, 0]])
    from trackkit.sot import prior_mask, size_prior
    assert prior_mask(cyc, size_prior("Cyclist"))[0] and not prior_mask(cyc, size_prior("Pedestrian"))[0]


def test_bad_init_and_update_order():
    trk = SingleObjectTracker3D(SOTConfig.kitti())
    with pytest.raises(InputError, match="update\\(\\) before init"):
        trk.update(_dets(np.zeros((0, 7)), []))
    bad = np.array([0, 1.6, 10, 0.8, 0.6, np.nan, 0])
    with pytest.raises(InputError, match="non-finite"):
        trk.init(bad, 3)
    with pytest.raises(InputError, match="sizes must be positive"):
        trk.init(np.array([0, 1.6, 10, 0.8, 0.0, 1.7, 0]))
    trk.init(np.array([0, 1.6, 10, 0.8, 0.6, 1.7, 0]), 5)
    with pytest.raises(InputError, match="frames must increase"):
        trk.update(_dets(np.zeros((0, 7)), []), 5)
    with pytest.raises(InputError, match="no first box"):
        track_tracklet(SOTConfig.kitti(), None, [_dets(np.zeros((0, 7)), [])])
    with pytest.raises(InputError):
        SOTConfig(omega=1.5)


def test_nan_candidate_box_is_refused():
    with pytest.raises(InputError, match="boxes3d"):
        _dets([[0, 1.6, 10, 0.8, 0.6, np.nan, 0]], [1.0])


def _write_kitti(root, n_label_frames: int, n_det_frames: int) -> None:
    (root / "label").mkdir(parents=True)
    (root / "pointrcnn_Pedestrian").mkdir()
    rows, dets = [], []
    for f in range(n_label_frames):
        x = -3 + 0.14 * f
        rows.append(f"{f} 1 Pedestrian 0 0 0.0 100 100 150 250 1.7 0.65 0.8 {x:.3f} 1.6 15.0 0.0")
    for f in range(n_det_frames):
        x = -3 + 0.14 * f
        dets.append(f"{f},1,100,100,150,250,2.0,1.7,0.65,0.8,{x:.3f},1.6,15.0,0.0,0.0")
    (root / "label" / "0000.txt").write_text("\n".join(rows) + "\n")
    (root / "pointrcnn_Pedestrian" / "0000.txt").write_text("\n".join(dets) + "\n")


def test_candidate_file_shorter_than_the_sequence_names_file_and_line(tmp_path):
    _write_kitti(tmp_path, 20, 12)
    tl = tracklets_from_root(tmp_path, ["0000"], ["Pedestrian"])[0]
    src = load_candidates(tmp_path, "0000", "Pedestrian")
    with pytest.raises(InputError) as err:
        tracklet_candidates(src, tl)
    msg = str(err.value)
    assert "pointrcnn_Pedestrian/0000.txt:12" in msg and "shorter" in msg and "label/0000.txt:20" in msg
    with pytest.raises(InputError, match="shorter"):
        run_kitti_sot(tmp_path, ["0000"], ["Pedestrian"])


def test_nan_box_in_the_label_file_names_file_and_line(tmp_path):
    _write_kitti(tmp_path, 10, 10)
    path = tmp_path / "label" / "0000.txt"
    lines = path.read_text().splitlines()
    lines[3] = lines[3].replace(" 1.7 0.65 0.8 ", " nan 0.65 0.8 ")
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"label/0000.txt:4: h: not finite"):
        run_kitti_sot(tmp_path, ["0000"], ["Pedestrian"])


def test_synthetic_kitti_root_end_to_end(tmp_path):
    _write_kitti(tmp_path, 20, 20)
    runs = run_kitti_sot(tmp_path, ["0000"], ["Pedestrian"], shake="strong", seed=3)
    assert len(runs) == 1 and runs[0]["pred"].shape == (20, 7) and runs[0]["track_id"] == "1"
    again = run_kitti_sot(tmp_path, ["0000"], ["Pedestrian"], shake="strong", seed=3)
    np.testing.assert_array_equal(runs[0]["pred"], again[0]["pred"])      # seeded
    assert evaluate_runs(run_kitti_sot(tmp_path, ["0000"], ["Pedestrian"])).success > 60


def test_result_file_without_rows_is_an_error(tmp_path):
    p = tmp_path / "0000_Pedestrian_1.txt"
    p.write_text("# frame x y z l w h yaw response state\n")
    with pytest.raises(InputError, match="first"):
        read_sot_file(p)


# the floor is a regression guard well below the measured value (benchmarks/RESULTS.md, issue 13)
KITTI_0000_CYCLIST_FLOOR = 75.0     # measured 84.9 (Success), 97.0 (Precision)


def test_kitti_sequence_0000_cyclist(kitti_root):
    root = kitti_root / "train"
    runs = run_kitti_sot(root, ["0000"], ["Cyclist"])
    res = evaluate_runs(runs, "Cyclist")
    assert res.success > KITTI_0000_CYCLIST_FLOOR
    fps = sum(len(r["frames"]) for r in runs) / sum(r["seconds"] for r in runs)
    assert fps > 100      # the >= 1000 frames/s target is measured on an idle core (benchmarks/RESULTS.md)


def test_fit_selector_on_training_tracklets_and_round_trip(kitti_root, tmp_path):
    from trackkit.sot import ProposalSelector, fit_selector

    root = kitti_root / "train"
    sel = fit_selector(root, ["0000", "0004"], ["Pedestrian", "Cyclist"], max_iter=200)
    assert sel.info["n_train"] > 0 and 0 < sel.info["n_positive"] < sel.info["n_train"]
    back = ProposalSelector.load(sel.save(tmp_path / "sel.npz"))
    a = run_kitti_sot(root, ["0000"], ["Cyclist"], selector=sel)
    b = run_kitti_sot(root, ["0000"], ["Cyclist"], selector=back)
    np.testing.assert_array_equal(a[0]["pred"], b[0]["pred"])
    assert evaluate_runs(a).success > KITTI_0000_CYCLIST_FLOOR
