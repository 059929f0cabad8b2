"""PC-Track (seed 000 §III-B eqs. 6-8): identical to LMOT3D without priors, recovery with priors,
association head fit / save / load, the three modes, run3d and CLI integration."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.association.prior import (
    FEATURES,
    MODES,
    AssociationHead,
    default_head,
    fit_head,
    row_softmax,
)
from trackkit.core import Detections
from trackkit.errors import InputError
from trackkit.io.kitti import label_path, read_kitti_labels, read_kitti_results
from trackkit.priors import ObjectList, ObjectListStream
from trackkit.trackers.lmot3d import LMOT3D, LMOT3DConfig
from trackkit.trackers.pctrack import PCTrack, PCTrackConfig, fit_pctrack_head
from trackkit.trackers.run3d import TRACKERS_3D, kitti_sequence_frames, make_tracker_3d, track_kitti_root

FIELDS = ("ids", "boxes", "scores", "classes", "states", "det_index", "boxes3d", "velocities")


def gt_stream(labels, noise=0.0, seed=0) -> ObjectListStream:
    """Object lists from KITTI labels (ids kept, finite-difference velocities), optional position noise."""
    rng = np.random.default_rng(seed)
    lab = labels.subset(labels.classes > 0)
    lists = []
    for f in range(labels.n_frames):
        cur = lab.subset(lab.frames == f)
        prev = lab.subset(lab.frames == f - 1)
        vel = np.zeros((len(cur), 2))
        for k, i in enumerate(cur.ids):
            hit = np.nonzero(prev.ids == i)[0]
            if len(hit):
                vel[k] = cur.boxes3d[k, [0, 2]] - prev.boxes3d[hit[0], [0, 2]]
        boxes = cur.boxes3d.copy()
        boxes[:, [0, 2]] += rng.normal(0, noise, (len(cur), 2)) if noise else 0.0
        lists.append(ObjectList(f, f, boxes, vel, cur.classes, np.full(len(cur), max(noise, 0.05)), cur.ids))
    return ObjectListStream(lists)


def assert_same(ta, tb):
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(ta, f), getattr(tb, f), err_msg=f)


@pytest.mark.parametrize("cls", ["Car", "Pedestrian", "Cyclist"])
def test_identical_to_lmot3d_without_priors(kitti_root, cls):
    frames = kitti_sequence_frames(kitti_root / "train", "0000", cls)
    a, b, c = LMOT3D(LMOT3DConfig.kitti(cls)), PCTrack(PCTrackConfig.kitti(cls)), PCTrack(PCTrackConfig.kitti(cls))
    c.set_priors(ObjectListStream([ObjectList.empty(k) for k in range(0, len(frames), 7)]))  # only empty lists
    for d in frames:
        ta = a.update(d)
        assert_same(ta, b.update(d, priors=None))
        assert_same(ta, c.update(d))


def test_registered_in_run3d():
    assert "pctrack" in TRACKERS_3D
    tr = make_tracker_3d("pctrack", "Pedestrian", prior_mode="motion")
    assert isinstance(tr, PCTrack) and tr.config.prior_mode == "motion" and tr.config.matcher == "greedy"
    assert PCTrackConfig.paper("Car").prior_mode == "unified"
    with pytest.raises(InputError):
        make_tracker_3d("pctrack", "Car", prior_mode="nope").head  # noqa: B018


def _scene(n_frames=30, gap=range(10, 16)):
    """Two cars driving along +x at 0.8 m/frame, 8 m apart; the detector misses car 0 in ``gap``."""
    dets, lists = [], []
    for t in range(n_frames):
        boxes = np.array([[-10 + 0.8 * t, 1.6, 20.0, 4.0, 1.7, 1.5, 0.0],
                          [-10 + 0.8 * t, 1.6, 28.0, 4.0, 1.7, 1.5, 0.0]])
        keep = [1] if t in gap else [0, 1]
        b = boxes[keep]
        dets.append(Detections(np.zeros((len(b), 4)), np.full(len(b), 5.0), np.full(len(b), 2), boxes3d=b,
                               index=np.array(keep), has_2d=False))
        lists.append(ObjectList(t, t, boxes, np.tile([0.8, 0.0], (2, 1)), [2, 2], [0.2, 0.2], [100, 101]))
    return dets, ObjectListStream(lists)


def test_priors_recover_missed_detections():
    dets, stream = _scene()
    base, pc = LMOT3D(LMOT3DConfig.kitti("Car")), PCTrack(PCTrackConfig.kitti("Car"))
    pc.set_priors(stream)
    ids_base, ids_pc, prior_updates = [], [], 0
    for d in dets:
        tb, tp = base.update(d), pc.update(d)
        ids_base.append(set(tb.ids[tb.boxes3d[:, 2] < 24].tolist()))
        ids_pc.append(set(tp.ids[tp.boxes3d[:, 2] < 24].tolist()))
        prior_updates += int((tp.det_index <= -2).sum())
    reported = lambda ids: sum(1 for s in ids if s)
    assert reported(ids_pc) == 30 > reported(ids_base)
    assert len(set().union(*ids_pc)) == 1  # one identity through the gap
    assert prior_updates == 6  # updated from the prior in each missed frame (provenance: det_index <= -2)


def test_prior_candidates_never_start_tracks():
    dets, stream = _scene(10, gap=range(10))  # car 0 never detected
    pc = PCTrack(PCTrackConfig.kitti("Car"))
    pc.set_priors(stream)
    for d in dets:
        t = pc.update(d)
    assert len(np.unique(t.ids)) == 1 and (t.boxes3d[:, 2] > 24).all()


def test_row_softmax():
    logits = np.array([2.0, 1.0, -1.0, 0.5])
    rows = np.array([0, 0, 1, 2])
    p = row_softmax(logits, rows, 4, null_logit=0.0)
    np.testing.assert_allclose(p[2], 1 / (1 + np.exp(1.0)))  # lone pair: sigmoid(logit - null)
    np.testing.assert_allclose(p[:2].sum(), (np.e ** 2 + np.e) / (1 + np.e ** 2 + np.e))
    assert p[0] > p[1] and (p > 0).all() and (p < 1).all()
    assert row_softmax(np.zeros(0), np.zeros(0, dtype=int), 3).shape == (0,)


def test_head_fit_save_load_roundtrip(tmp_path):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, len(FEATURES)))
    y = (x[:, 0] < 0).astype(int)  # "close pairs are the same object"
    for mode in MODES:
        head = fit_head(x, y, mode)
        back = AssociationHead.load(head.save(tmp_path / f"{mode}.npz"))
        np.testing.assert_array_equal(back.coef, head.coef)
        assert back.intercept == head.intercept and back.mode == mode and back.info["pairs"] == 400
        np.testing.assert_allclose(back.logits(x), head.logits(x))
    assert fit_head(x, y, "motion").coef[0] < 0
    assert not fit_head(x, y, "appearance").coef[:9].any()  # motion features masked out
    with np.load(tmp_path / "unified.npz", allow_pickle=False) as z:
        assert set(z.files) == {"coef", "header"}
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(InputError):
        AssociationHead.load(tmp_path / "bad.npz")
    with pytest.raises(InputError):
        fit_head(x, np.zeros(400), "motion")


def test_default_heads_modes():
    for mode in MODES:
        h = default_head(mode)
        assert h.mode == mode and np.isfinite(h.coef).all()
    nm = 9
    assert not default_head("motion").coef[nm:].any() and not default_head("appearance").coef[:nm].any()


@pytest.mark.parametrize("mode", MODES)
def test_modes_run_and_fitted_head_loads(kitti_root, tmp_path, mode):
    root = kitti_root / "train"
    streams = {s: gt_stream(read_kitti_labels(label_path(root, s)), noise=0.2) for s in ("0000", "0003")}
    head = fit_pctrack_head(root, ["0003"], "Car", streams, mode)  # fitted on 0003, run on 0000
    path = head.save(tmp_path / "head.npz")
    run = track_kitti_root(lambda c: make_tracker_3d("pctrack", c, prior_mode=mode, head_path=str(path)),
                           root, ["0000"], ["Car"], tmp_path / "out", priors={"0000": streams["0000"]})
    assert sum(len(t) for _, t in run.results["0000"]) > 0
    assert len(read_kitti_results(tmp_path / "out" / "0000.txt")) > 0


def test_cli_end_to_end_with_priors(kitti_root, tmp_path):
    from trackkit.cli import main as cli_main
    from trackkit.priors.io import write_object_lists

    root = kitti_root / "train"
    pri = tmp_path / "priors"
    pri.mkdir()
    write_object_lists(pri / "0000.csv", gt_stream(read_kitti_labels(label_path(root, "0000")), noise=0.2))
    out = tmp_path / "out"
    rc = cli_main(["track", "--format", "kitti", str(root), "-o", str(out), "--seqs", "0000",
                   "--classes", "Car", "--priors", str(pri), "--prior-mode", "unified"])
    assert rc == 0 and len(read_kitti_results(out / "0000.txt")) > 0
    # a sequence without an object-list file: an error and no partial output
    out2 = tmp_path / "out2"
    with pytest.raises((InputError, SystemExit)):
        rc = cli_main(["track", "--format", "kitti", str(root), "-o", str(out2), "--seqs", "0000,0002",
                       "--classes", "Car", "--priors", str(pri)])
        if rc:
            raise SystemExit(rc)
    assert not out2.exists() or not any(out2.iterdir())


def test_benchmark_script_records(kitti_root, tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "kitti_priors.py"
    out = tmp_path / "r.json"
    r = subprocess.run([sys.executable, str(script), "--data", str(kitti_root / "train"), "--seqs", "0003",
                        "--classes", "Car", "--detectors", "pointrcnn", "--modes", "unified", "--sweeps", "",
                        "--fps-repeats", "1", "--json", str(out)], check=False, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    recs = json.loads(out.read_text())
    runs = [x for x in recs if x["mode"] != "fps_check"]
    assert {x["priors"] for x in runs} == {"none", "polg", "noise"}
    keys = {"class", "detector", "priors", "mode", "noise", "drop", "delay", "sAMOTA", "AMOTA", "MOTA", "IDS",
            "FP", "FN", "fps"}
    assert all(keys <= set(x) for x in runs)
    assert any(x["mode"] == "fps_check" and x["ratio"] > 0 for x in recs)



def test_benchmark_fixed_means_metrics_equal_exact_evaluator(kitti_root, tmp_path):
    """``kitti_priors.evaluate(..., fixed_means=True)`` reports the exact-means evaluator's sAMOTA *and* its
    best-threshold MOTA / IDS / FP / FN (the drifting means also move the best-MOTA threshold: the issue-12
    Cyclist MOTA drop was that, not a lost match), and leaves the AB3DMOT-means metrics unchanged."""
    import importlib.util
    from pathlib import Path

    from trackkit.eval.kitti import KittiConfig, evaluate_kitti
    from trackkit.priors.polg import POLGConfig, generate_object_lists

    spec = importlib.util.spec_from_file_location(
        "kitti_priors_bench", Path(__file__).resolve().parents[1] / "benchmarks" / "kitti_priors.py")
    kp = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(kp)
    root, seqs, classes = kitti_root / "train", ["0002"], ["Cyclist"]
    tables = kp._tables(root, seqs, classes, "pointrcnn")
    streams = {s: generate_object_lists(read_kitti_labels(label_path(root, s)), POLGConfig(), key=s) for s in seqs}
    kp.run_one(root, seqs, classes, tables, streams, kp._factory("polg", "unified", "pointrcnn"), tmp_path)
    got = kp.evaluate(root, tmp_path, seqs, classes, fixed_means=True)["Cyclist"]
    plain = kp.evaluate(root, tmp_path, seqs, classes)["Cyclist"]
    assert {k: got[k] for k in kp.METRICS} == plain
    ref = {m: evaluate_kitti(root / "label", tmp_path, classes="Cyclist", seqs=seqs, per_sequence=False,
                             config=KittiConfig(similarity="iou3d", threshold=0.25, track_means=m))["combined"]["Cyclist"]
           for m in ("exact", "ab3dmot")}
    assert got["sAMOTA_fixed_means"] == ref["exact"]["sAMOTA"]
    for k in kp.FIXED_MEANS_METRICS:
        assert got[f"{k}_fixed_means"] == ref["exact"][kp._KEYS.get(k, k)], k
        assert got[k] == ref["ab3dmot"][kp._KEYS.get(k, k)], k

def test_stale_candidates_do_not_extend_tracks():
    """A delayed list (measured before the track's last detection) gives no prior-only updates; the same
    lists undelayed do (seed 000: robustness to delayed priors)."""
    dets, stream = _scene()
    late = ObjectListStream([ObjectList(lst.stamp, lst.stamp + 2, lst.boxes3d, lst.velocities, lst.classes,
                                        lst.sigma, lst.ids) for lst in stream])
    counts = {}
    for name, s in (("fresh", stream), ("late", late)):
        pc = PCTrack(PCTrackConfig.kitti("Car"))
        pc.set_priors(s)
        counts[name] = []
        for d in dets:
            t = pc.update(d)
            counts[name].append(int((t.det_index <= -2).sum()))
    assert sum(counts["fresh"]) == 6
    # delay 2: at the gap's first two frames the list predates the last detection; later frames of
    # the gap (track lost >= 2 frames) may use it
    assert counts["late"][10] == counts["late"][11] == 0


def test_aligned_giou_feature():
    from trackkit.association.prior import aligned_giou_pairs
    from trackkit.geometry.boxes3d import giou3d_pairs

    rng = np.random.default_rng(0)
    t = np.c_[rng.normal(0, 3, (50, 3)), rng.uniform(0.5, 4, (50, 3)), rng.uniform(-3, 3, 50)]
    d = t + np.c_[rng.normal(0, 0.3, (50, 3)), np.zeros((50, 4))]  # same size and yaw, shifted
    i = np.arange(50)
    for frame in ("camera", "lidar"):
        np.testing.assert_allclose(aligned_giou_pairs(t, t, i, i, frame), 1.0)
        a, b = aligned_giou_pairs(t, d, i, i, frame), giou3d_pairs(t, d, i, i, frame)
        assert np.corrcoef(a, b)[0, 1] > 0.99 and (a <= b + 1e-9).all()  # aligned enclosure >= hull


def _row_softmax_scatter(logits, det_rows, n_dets, null_logit):
    top = np.full(n_dets, float(null_logit))
    np.maximum.at(top, det_rows, logits)
    e = np.exp(logits - top[det_rows])
    z = np.exp(null_logit - top) + np.bincount(det_rows, weights=e, minlength=n_dets)
    return e / z[det_rows]


def test_row_softmax_unique_rows_fast_path_bit_identical():
    rng = np.random.default_rng(5)
    for k in (1, 2, 7):
        logits = rng.normal(0, 4, k)
        rows = rng.permutation(10)[:k]
        for null in (-4.0, 0.0, 3.0):
            assert np.array_equal(row_softmax(logits, rows, 10, null), _row_softmax_scatter(logits, rows, 10, null))
    rows = np.array([0, 0, 1])  # a shared row: the general path
    logits = np.array([1.0, 2.0, -1.0])
    assert np.array_equal(row_softmax(logits, rows, 3, -4.0), _row_softmax_scatter(logits, rows, 3, -4.0))


def test_pair_features_velocity_paths_agree():
    """All pairs with a prior velocity (unmasked path) give the masked path's values."""
    from trackkit.association.prior import FEATURES, PairInputs, pair_features

    rng = np.random.default_rng(2)
    t, n = 4, 5
    rows, cols = np.array([0, 1, 2, 3, 1]), np.array([0, 1, 2, 3, 4])
    def inp(det_vel):
        return PairInputs(rng_c[0], rng_c[1], rng_c[2], rng_c[3], np.array([1, -1, 2, 3]), rng_c[4], det_vel,
                          rng_c[5], rng_c[6], np.array([1, 2, -1, 3, 1]), np.ones(n) * 0.5, np.zeros(n), np.ones(n),
                          np.zeros(len(rows)))
    rng_c = (rng.normal(size=(t, 2)), rng.normal(size=(t, 2)), rng.uniform(1, 4, (t, 3)), rng.normal(size=t),
             rng.normal(size=(n, 2)), rng.uniform(1, 4, (n, 3)), rng.normal(size=n))
    vel = rng.normal(size=(n, 2))
    full = pair_features(rows, cols, inp(vel))
    part = vel.copy()
    part[2] = np.nan
    masked = pair_features(rows, cols, inp(part))
    dv, hv = FEATURES.index("dvel"), FEATURES.index("has_vel")
    keep = cols != 2
    assert np.array_equal(full[keep], masked[keep]) and (full[:, hv] == 1).all() and masked[2, dv] == 0


@pytest.mark.parametrize("mode", ["motion", "appearance", "unified"])
def test_pair_logits_equal_head_on_features(mode):
    """The tracker's per-frame logits (active columns only, optional prior inputs None when no
    detection has a prior) equal the head applied to the full feature matrix."""
    from trackkit.association.prior import PairInputs, default_head, pair_features, pair_logits

    rng = np.random.default_rng(5)
    t, n, k = 6, 7, 15
    rows, cols = rng.integers(0, t, k), rng.integers(0, n, k)
    det_vel = rng.normal(size=(n, 2))
    det_vel[[1, 4]] = np.nan
    common = {"track_centres": rng.normal(size=(t, 2)), "track_sizes": rng.uniform(0.5, 4, (t, 3)),
              "track_yaw": rng.normal(size=t), "det_centres": rng.normal(size=(n, 2)),
              "det_sizes": rng.uniform(0.5, 4, (n, 3)), "det_yaw": rng.normal(size=n),
              "det_scores": rng.normal(size=n), "giou": rng.uniform(-1, 1, k)}
    with_prior = PairInputs(track_vel=rng.normal(size=(t, 2)), track_prior_id=rng.integers(-1, 3, t), det_vel=det_vel,
                            det_prior_id=rng.integers(-1, 3, n), det_prior_sim=rng.uniform(0, 1, n),
                            det_prior_only=(rng.uniform(size=n) < 0.3).astype(float), **common)
    without = PairInputs(track_vel=None, track_prior_id=None, det_vel=None, det_prior_id=None, det_prior_sim=None,
                         det_prior_only=None, **common)
    no_prior = PairInputs(track_vel=with_prior.track_vel, track_prior_id=with_prior.track_prior_id,
                          det_vel=np.full((n, 2), np.nan), det_prior_id=np.full(n, -1), det_prior_sim=np.zeros(n),
                          det_prior_only=np.zeros(n), **common)
    head = default_head(mode)
    coef = head.coef.copy()
    coef[coef == 0] = rng.normal(size=int((coef == 0).sum()))  # every column active (a fitted head)
    fitted = type(head)(coef, 0.3, mode)
    for h in (head, fitted):
        np.testing.assert_allclose(pair_logits(rows, cols, with_prior, h), h.logits(pair_features(rows, cols, with_prior)),
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(pair_logits(rows, cols, without, h), h.logits(pair_features(rows, cols, no_prior)),
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("mode", ["unified", "motion", "appearance"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_box_pair_logits_equal_pair_logits_bitwise(mode, seed):
    """The tracker's per-frame logits from (., 7) boxes are :func:`pair_logits` of the PairInputs built
    from the same boxes, bit for bit (default and random heads; some detections without a prior velocity)."""
    from trackkit.association.prior import (
        FEATURES,
        AssociationHead,
        PairInputs,
        box_pair_logits,
        default_head,
        pair_logits,
    )

    rng = np.random.default_rng(seed)
    t, n, k = 6, 8, 20
    tracks = np.column_stack([rng.normal(0, 5, (t, 3)), rng.uniform(0.5, 4, (t, 3)), rng.uniform(-3, 3, t)])
    dets = np.column_stack([rng.normal(0, 5, (n, 3)), rng.uniform(0.5, 4, (n, 3)), rng.uniform(-3, 3, n)])
    rows, cols = rng.integers(0, t, k), rng.integers(0, n, k)
    giou = rng.uniform(-1, 1, k)
    tvel, dvel = rng.normal(size=(t, 2)), rng.normal(size=(n, 2))
    dvel[rng.random(n) < 0.4] = np.nan
    tpid, dpid = rng.integers(-1, 3, t).astype(np.float64), rng.integers(-1, 3, n)
    psim, ponly, sc = rng.random(n), (rng.random(n) < 0.3).astype(np.float64), rng.normal(size=n)
    g = [0, 2]
    inp = PairInputs(tracks[:, g], tvel, tracks[:, 3:6], tracks[:, 6], tpid, dets[:, g], dvel, dets[:, 3:6],
                     dets[:, 6], dpid, psim, ponly, sc, giou)
    fitted = AssociationHead(np.where(rng.random(len(FEATURES)) < 0.3, 0.0, rng.normal(size=len(FEATURES))),
                             0.3, mode, 1.5)
    for head in (default_head(mode), fitted):
        ref = pair_logits(rows, cols, inp, head)
        got = box_pair_logits(rows, cols, tracks, dets, giou, head, "camera", track_vel=tvel, det_vel=dvel,
                              track_prior_id=tpid, det_prior_id=dpid, det_prior_sim=psim, det_prior_only=ponly,
                              det_scores=sc)
        assert np.array_equal(got, ref)


def test_bank_field_rows_is_a_view_of_the_states():
    """``TrackBank.field_rows("x")`` is the field-major view of the states that pctrack reads its track
    velocities from (rows 7:10, as ``Box3DModel.velocities``): the same values as ``bank.x``, no copy."""
    from trackkit.core import Detections
    from trackkit.trackers.run3d import make_tracker_3d

    tr = make_tracker_3d("lmot3d", "Car")
    boxes = np.array([[0.0, 1.0, 10.0, 4.0, 1.8, 1.5, 0.1], [5.0, 1.0, 20.0, 4.2, 1.7, 1.5, -0.2]])
    for step in range(3):
        b = boxes + [0.5 * step, 0, 1.0 * step, 0, 0, 0, 0]
        tr.update(Detections(np.zeros((2, 4)), np.array([2.0, 3.0]), np.zeros(2, np.int64), boxes3d=b, has_2d=False))
    rows = tr.bank.field_rows("x")
    assert rows.shape == (tr.bank.x.shape[1], len(tr.bank)) and len(tr.bank) == 2
    assert np.shares_memory(rows, tr.bank.x)
    np.testing.assert_array_equal(rows.T, tr.bank.x)
    np.testing.assert_array_equal(rows[7:10].T, tr.model.velocities(tr.bank.x))
