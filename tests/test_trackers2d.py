"""SORT equals the published algorithm frame by frame; LMOT's cascade and life cycle behave as the seed says."""
import numpy as np
import pytest

from benchmarks.peers.sort_reference import SortReference
from trackkit import Detections
from trackkit.core import TrackState
from trackkit.eval.mot import evaluate_sequence
from trackkit.io.mot import iter_mot_detections, read_mot
from trackkit.trackers import LMOT, SORT, LMOTConfig, make_tracker, track_mot_file

from .conftest import MOT15_GT_SEQS


def _canonical(rows):
    """Frame-wise sorted (id, box) with ids renamed by first appearance, for partition equality."""
    rename, out = {}, []
    for frame, arr in rows:
        arr = arr[np.lexsort((arr[:, 1], arr[:, 0]))] if len(arr) else arr
        for r in arr:
            key = int(r[4])
            rename.setdefault(key, len(rename) + 1)
        out.append((frame, arr))
    return rename, out


@pytest.mark.parametrize("seq", ["TUD-Campus", "TUD-Stadtmitte", "KITTI-17", "ETH-Sunnyday", "ADL-Rundle-6",
                                 "PETS09-S2L1", "Venice-2", "KITTI-13", "ETH-Bahnhof", "ETH-Pedcross2",
                                 "ADL-Rundle-8"])
def test_sort_equals_reference_implementation(mot15_root, seq):
    path = mot15_root / seq / "det.txt"
    if not path.exists():
        pytest.skip(f"{path} not found")
    ours, ref = SORT(), SortReference()
    id_map: dict[int, int] = {}
    n_rows = 0
    for _, dets in iter_mot_detections(path):
        a = ours.update(dets)
        b = ref.update(np.column_stack([dets.boxes, dets.scores]))
        assert len(a) == len(b)
        ia = np.argsort(a.ids)
        b = b[np.argsort(b[:, 4])]
        np.testing.assert_allclose(a.boxes[ia], b[:, :4], rtol=0, atol=1e-6)
        for x, y in zip(a.ids[ia], b[:, 4].astype(int)):
            assert id_map.setdefault(int(x), int(y)) == int(y)  # same id partition
        n_rows += len(a)
    assert n_rows > 0


def test_sort_reproduces_devkit_numbers(mot15_root):
    """The data README's SORT rows (TrackEval on these detections)."""
    expected = {"ADL-Rundle-6": (38.1, 43.4, 75), "ETH-Bahnhof": (44.6, 60.9, 71), "KITTI-13": (19.3, 43.8, 16),
                "PETS09-S2L1": (61.9, 35.1, 103), "TUD-Stadtmitte": (71.7, 73.5, 10)}
    for seq, (mota, idf1, ids) in expected.items():
        gt = mot15_root / seq / "gt.txt"
        res = track_mot_file(SORT(), mot15_root / seq / "det.txt")
        m = evaluate_sequence(gt, res)
        assert round(m["MOTA"], 1) == mota and round(m["IDF1"], 1) == idf1 and m["IDs"] == ids, (seq, m)


def test_lmot_at_least_as_good_as_sort_on_gt_sequences(mot15_root):
    """Combined over the MOT15 sequences with ground truth (per-sequence numbers in RESULTS.md)."""
    from trackkit.eval import engine
    from trackkit.eval.mot import evaluate_sequence

    raw = {"sort": [], "lmot": []}
    for seq in MOT15_GT_SEQS:
        for name in raw:
            res = track_mot_file(make_tracker(name), mot15_root / seq / "det.txt")
            raw[name].append(evaluate_sequence(mot15_root / seq / "gt.txt", res, raw=True))
    s = engine.summary(engine.combine(raw["sort"]))
    m = engine.summary(engine.combine(raw["lmot"]))
    assert m["MOTA"] >= s["MOTA"] and m["IDF1"] >= s["IDF1"] + 1.0, (s, m)
    assert m["IDs"] < s["IDs"]


def _dets(rows):
    a = np.asarray(rows, dtype=float)
    return Detections(a[:, :4], a[:, 4], a[:, 5].astype(int) if a.shape[1] > 5 else None)


def test_lmot_two_stages_recover_low_score_detection():
    """A low-score detection (< 0.3) continues a track in stage 2 but never starts one."""
    t = LMOT(LMOTConfig(min_hits=1, report_streak=1))
    box = np.array([100, 100, 150, 220.0])
    for k in range(3):
        out = t.update(_dets([[*(box + k), 0.9]]))
    assert len(out) == 1
    tid = out.ids[0]
    out = t.update(_dets([[*(box + 3), 0.2], [400, 400, 450, 520, 0.2]]))  # both low
    assert out.ids.tolist() == [tid] and out.det_index.tolist() == [0]
    assert len(t.bank) == 1  # the unmatched low-score detection started nothing


def test_lmot_lost_buffer_keeps_identity_for_max_age_frames():
    cfg = LMOTConfig(max_age=30, min_hits=1, report_streak=1)
    t = LMOT(cfg)
    box = np.array([100, 100, 150, 220.0])
    for _ in range(5):
        tid = t.update(_dets([[*box, 0.9]])).ids[0]
    for _ in range(30):
        assert len(t.update(_dets(np.zeros((0, 5))))) == 0
    assert t.bank.state.tolist() == [TrackState.LOST]
    assert t.update(_dets([[*box, 0.9]])).ids.tolist() == [tid]  # re-found within the buffer
    for _ in range(31):
        t.update(None)
    assert len(t.bank) == 0  # gone after 31 unmatched frames


def test_stage_one_matches_lost_tracks_before_births():
    t = LMOT(LMOTConfig(min_hits=1, report_streak=1))
    box = np.array([0, 0, 40, 100.0])
    for _ in range(3):
        first = t.update(_dets([[*box, 0.9]])).ids[0]
    t.update(None)
    out = t.update(_dets([[*box + 2, 0.9]]))
    assert out.ids.tolist() == [first]


def test_update_array_contract_and_det_index():
    t = make_tracker("lmot", min_hits=1, report_streak=1)
    a = np.array([[10, 10, 50, 90, 0.9, 2], [200, 30, 240, 130, 0.8, 0]])
    for _ in range(3):
        out = t.update_array(a[::-1])  # reversed order: det_index must follow the input row
    assert out.shape == (2, 8)
    by_class = {int(r[6]): r for r in out}
    assert by_class[2][7] == 1 and by_class[0][7] == 0
    np.testing.assert_allclose(by_class[2][:4], a[0, :4], atol=1.0)
    assert set(out[:, 4].astype(int)) == {1, 2}


def test_class_aware_never_mixes_classes():
    t = make_tracker("lmot", class_aware=True, min_hits=1, report_streak=1)
    box = [10, 10, 50, 90]
    for _ in range(3):
        t.update_array(np.array([[*box, 0.9, 1]]))
    out = t.update_array(np.array([[*box, 0.9, 2]]))  # same place, other class
    assert len(out) == 0 and len(t.bank) == 2 and sorted(t.bank.classes.tolist()) == [1, 2]


def test_report_lost_reports_predictions():
    t = make_tracker("lmot", report_lost=True, min_hits=1, report_streak=1)
    for k in range(4):
        t.update_array(np.array([[10 + 5 * k, 10, 50 + 5 * k, 90, 0.9, 0]]))
    out = t.update(None)
    assert len(out) == 1 and out.det_index[0] == -1 and out.states[0] == TrackState.LOST
    assert out.boxes[0, 0] > 25  # moved on with the velocity estimate


def test_ids_are_positive_and_stable_and_reset(mot15_root):
    t = make_tracker("lmot")
    res = track_mot_file(t, mot15_root / "TUD-Campus" / "det.txt")
    assert res.ids.min() >= 1
    first = track_mot_file(t, mot15_root / "TUD-Campus" / "det.txt")
    np.testing.assert_array_equal(first.ids, res.ids)  # reset: same run twice, same ids
    for f, part in first.by_frame().items():
        assert len(set(part.ids.tolist())) == len(part)  # no id twice in a frame


def test_every_track_row_points_at_its_input_row(mot15_root):
    path = mot15_root / "TUD-Stadtmitte" / "det.txt"
    table = read_mot(path)
    t = make_tracker("sort")
    for _, dets in iter_mot_detections(path):
        out = t.update(dets)
        assert (out.det_index >= 0).all()
        np.testing.assert_array_equal(table.rows[np.isin(table.rows, out.det_index)].size, len(out))
