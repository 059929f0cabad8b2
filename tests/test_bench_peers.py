"""The SORT reference reproduces the published SORT behaviour; peer adapters convert correctly;
the speed benchmark's CLI writes the promised records and reports unavailable peers as skipped.

Peers that are not installed here (they live in benchmarks/.venv-bench) are skipped."""
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from benchmarks.peers import adapter_names, make_adapter
from benchmarks.peers.sort_reference import SortReference, associate, iou_batch

ROOT = Path(__file__).resolve().parent.parent


def _box(x, y, w=40.0, h=100.0, score=0.9):
    return [x, y, x + w, y + h, score, 0.0]


# --- the reference itself -------------------------------------------------------------------

def test_reference_reports_births_at_start_then_needs_min_hits():
    ref = SortReference()
    first = ref.update(np.array([_box(10, 10)]))
    np.testing.assert_allclose(first[:, :4], [[10, 10, 50, 110]], atol=1e-9)  # posterior = the det
    assert first[0, 4] == 1
    for _ in range(3):
        ref.update(np.array([_box(10, 10)]))
    # frame 5: a new object appears after frame_count > min_hits -> reported once it has been
    # updated min_hits times after its birth (hit_streak starts at 0)
    for k in range(4):
        out = ref.update(np.array([_box(10, 10), _box(300, 10)]))
        assert sorted(out[:, 4].tolist()) == ([1.0, 2.0] if k == 3 else [1.0])


def test_reference_max_age_one():
    ref = SortReference()
    for _ in range(4):
        ref.update(np.array([_box(10, 10)]))
    assert len(ref.update(np.zeros((0, 5)))) == 0 and len(ref.trackers) == 1  # coasting 1 frame
    ref.update(np.zeros((0, 5)))
    assert len(ref.trackers) == 0  # time_since_update 2 > max_age


def test_reference_association_shortcut_and_jv():
    trks = np.array([[0, 0, 10, 10, 0], [8, 0, 18, 10, 0]], dtype=float)
    # unambiguous: each det overlaps one track above 0.3 -> read off directly
    dets = np.array([[0, 0, 10, 10], [8, 0, 18, 10], [100, 100, 110, 110]], dtype=float)
    m, ud, ut = associate(dets, trks)
    assert m.tolist() == [[0, 0], [1, 1]] and ud.tolist() == [2] and ut.tolist() == []
    # ambiguous: det 0 overlaps both tracks -> JV maximises total IoU
    dets = np.array([[4, 0, 14, 10], [9, 0, 19, 10]], dtype=float)
    iou = iou_batch(dets, trks)
    assert (iou[0] > 0.3).all()
    m, ud, ut = associate(dets, trks)
    assert sorted(map(tuple, m.tolist())) == [(0, 0), (1, 1)]
    # an assigned pair below the threshold is dropped: both sides become unmatched
    m, ud, ut = associate(np.array([[0, 0, 10, 10], [30, 0, 40, 10]], float), trks[:1])
    assert m.tolist() == [[0, 0]] and ud.tolist() == [1]


def _mot_frames(path):
    det = np.loadtxt(path, delimiter=",", ndmin=2)
    for f in range(1, int(det[:, 0].max()) + 1):
        d = det[det[:, 0] == f]
        boxes = d[:, 2:6].copy()
        boxes[:, 2:] += boxes[:, :2]
        yield f, np.column_stack([boxes, d[:, 6]])


@pytest.mark.parametrize("seq,mota,idf1,ids", [("TUD-Stadtmitte", 71.7, 73.5, 10), ("KITTI-13", 19.3, 43.8, 16)])
def test_reference_reproduces_published_sort_numbers(mot15_root, seq, mota, idf1, ids):
    """The data README's SORT (original code, these dets) rows, scored here with motmetrics."""
    mm = pytest.importorskip("motmetrics")
    gt = np.loadtxt(mot15_root / seq / "gt.txt", delimiter=",", ndmin=2)
    gt = gt[gt[:, 6] != 0]
    ref, acc = SortReference(), mm.MOTAccumulator(auto_id=True)
    for frame, dets in _mot_frames(mot15_root / seq / "det.txt"):
        out = np.round(ref.update(dets), 2)  # the original writes 2 decimals
        g = gt[gt[:, 0] == frame]
        gb = g[:, 2:6].copy()
        gb[:, 2:] += gb[:, :2]
        dist = 1.0 - iou_batch(gb, out[:, :4]) if len(g) and len(out) else np.zeros((len(g), len(out)))
        dist[dist > 0.5] = np.nan
        acc.update(g[:, 1].astype(int), out[:, 4].astype(int), dist)
    s = mm.metrics.create().compute(acc, metrics=["mota", "idf1", "num_switches"], name=seq)
    assert round(100 * s["mota"].iloc[0], 1) == mota
    assert round(100 * s["idf1"].iloc[0], 1) == idf1
    assert int(s["num_switches"].iloc[0]) == ids


# --- adapters -------------------------------------------------------------------------------

def _adapter_or_skip(name):
    try:
        return make_adapter(name)
    except Exception as exc:  # noqa: BLE001 - peer not installed in this venv
        pytest.skip(f"{name} unavailable: {type(exc).__name__}: {exc}")


@pytest.mark.parametrize("name", adapter_names())
def test_adapter_output_is_xyxy_id_of_what_it_tracks(name):
    """Two boxes moving 2 px/frame: after 10 frames every adapter reports both, in xyxy, each id
    stable and distinct, boxes within a few px of the input."""
    ad = _adapter_or_skip(name)
    assert len(ad.update(np.zeros((0, 6)))) == 0
    seen = {}
    for t in range(12):
        dets = np.array([_box(100 + 2 * t, 50), _box(400 - 2 * t, 80, 60, 150, 0.95)])
        out = ad.update(dets)
        assert out.ndim == 2 and out.shape[1] >= 5
    assert len(out) == 2
    for row in out:
        k = int(np.argmin(np.abs(dets[:, :4] - row[:4]).sum(axis=1)))
        np.testing.assert_allclose(row[:4], dets[k, :4], atol=3.0)
        seen[k] = row[4]
    assert len(seen) == 2 and seen[0] != seen[1] and min(seen.values()) >= 0  # some peers count from 0
    out2 = ad.update(np.array([_box(124, 50), _box(376, 80, 60, 150, 0.95)]))
    assert sorted(out2[:, 4].tolist()) == sorted(seen.values())


# --- the benchmark CLI ----------------------------------------------------------------------

def _load_speed_2d():
    spec = importlib.util.spec_from_file_location("speed_2d", ROOT / "benchmarks" / "speed_2d.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["speed_2d"] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_speed_2d_writes_records_and_skips_broken_peers(tmp_path, monkeypatch, capsys):
    mod = _load_speed_2d()
    peers = sys.modules["peers"]

    def broken():
        raise ImportError("No module named 'nonexistent_peer'")

    monkeypatch.setitem(peers.ADAPTERS, "broken.peer", broken)
    out = tmp_path / "speed.json"
    rc = mod.main(["--no-mot15", "--sizes", "10", "--synthetic-frames", "8", "--repeat", "2", "--warmup", "2",
                   "--trackers", "trackkit.sort,sort.reference,broken.peer", "--json", str(out)])
    assert rc == 0
    recs = json.loads(out.read_text())
    by = {r["tracker"]: r for r in recs}
    assert set(by) == {"trackkit.sort", "sort.reference", "broken.peer"}
    for name in ("trackkit.sort", "sort.reference"):
        r = by[name]
        assert r["status"] == "ok" and r["dataset"] == "synthetic-10" and r["frames"] == 8
        assert r["us_per_frame"] > 0 and r["repeats"] == 2 and r["tracks_per_frame"] > 0
    assert by["sort.reference"]["ratio_to_fastest_peer"] == 1.0
    assert by["trackkit.sort"]["fastest_peer"] == "sort.reference"
    assert by["broken.peer"]["status"] == "skipped" and "nonexistent_peer" in by["broken.peer"]["reason"]
    assert "broken.peer" in capsys.readouterr().out


def test_speed_2d_mot15_and_sort_parity(mot15_root, tmp_path):
    mod = _load_speed_2d()
    out = tmp_path / "speed.json"
    rc = mod.main(["--data", str(mot15_root.parent), "--seqs", "TUD-Campus", "--sizes", "", "--repeat", "1",
                   "--warmup", "5", "--trackers", "trackkit.sort,sort.reference", "--check-sort-parity",
                   "--json", str(out)])
    assert rc == 0
    recs = json.loads(out.read_text())
    speed = [r for r in recs if "check" not in r]
    assert {r["dataset"] for r in speed} == {"mot15"} and all(r["frames"] == 71 for r in speed)
    parity = [r for r in recs if r.get("check") == "sort_parity"]
    assert parity and all(r["identical"] for r in parity)


@pytest.mark.parametrize("n,seed", [(12, 3), (150, 5)])
def test_trackkit_sort_equals_reference_on_synthetic_crowds(n, seed):
    """Frame-by-frame identity on crowds; at 150 objects trackkit takes its sparse association path."""
    from trackkit.datasets.synthetic import crowd_scene

    mod = _load_speed_2d()
    (report,) = mod.sort_parity({"crowd": crowd_scene(n, 30, seed=seed, coverage=0.2)})
    assert report["identical"], report
