"""The speed benchmarks added for the field-major core keep their command-line interfaces."""
import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300, check=False)


def test_numpy_floor_matches_sort_and_writes_records(mot15_root, tmp_path):
    out = tmp_path / "floor.json"
    r = _run(str(BENCH / "numpy_floor.py"), "--data", str(mot15_root), "--seqs", "TUD-Stadtmitte",
             "--repeat", "1", "--json", str(out))
    assert r.returncode == 0, r.stderr
    assert "same boxes, ids, det_index as trackkit.sort in every frame: True" in r.stdout
    recs = json.loads(out.read_text())
    assert {x["tracker"] for x in recs} == {"numpy-floor.sort", "trackkit.sort"}
    assert all(x["dataset"] == "mot15" and x["frames"] == 179 and x["us_per_frame"] > 0 for x in recs)


def test_geometry3d_speed_records(kitti_root, tmp_path):
    out = tmp_path / "g3d.json"
    r = _run(str(BENCH / "geometry3d_speed.py"), "--data", str(kitti_root / "train"), "--seqs", "0003",
             "--passes", "1", "--json", str(out))
    assert r.returncode == 0, r.stderr
    recs = json.loads(out.read_text())
    assert recs and all({"function", "workload", "calls", "us_per_call"} <= set(x) for x in recs)
    assert any(x["function"] == "giou3d_candidates" and x["calls"] > 0 for x in recs)


def test_kitti3d_records_online_and_batched_fps(kitti_root, tmp_path):
    """The issue's record fields, plus ``fps_batch`` (the side-by-side run, checked equal to the online one)."""
    out = tmp_path / "k3d.json"
    r = _run(str(BENCH / "kitti3d.py"), "--data", str(kitti_root / "train"), "--seqs", "0000,0003",
             "--classes", "Car,Cyclist", "--trackers", "lmot3d", "--evals", "3d@0.25", "--json", str(out))
    assert r.returncode == 0, r.stderr
    recs = json.loads(out.read_text())
    fields = {"tracker", "class", "iou", "sAMOTA", "AMOTA", "MOTA", "MOTP", "IDS", "FRAG", "FP", "FN", "fps",
              "fps_batch"}
    assert len(recs) == 2 and all(set(x) == fields for x in recs)
    assert all(x["tracker"] == "lmot3d" and x["fps"] > 0 and x["fps_batch"] > 0 for x in recs)
    assert "fps_batch" in r.stdout


def test_numpy_floor_3d_matches_lmot3d_and_writes_records(kitti_root, tmp_path):
    out = tmp_path / "floor3d.json"
    r = _run(str(BENCH / "numpy_floor_3d.py"), "--data", str(kitti_root / "train"), "--seqs", "0003",
             "--repeat", "1", "--json", str(out))
    assert r.returncode == 0, r.stderr
    assert "same ids, 3D boxes, scores as trackkit.lmot3d in every frame (Car): True" in r.stdout
    recs = json.loads(out.read_text())
    assert {x["tracker"] for x in recs} == {"numpy-floor.lmot3d", "trackkit.lmot3d"}
    assert all(x["class"] == "Car" and x["frames"] == 144 and x["us_per_frame"] > 0
               and abs(x["fps"] * x["us_per_frame"] - 1e6) < 1e3 for x in recs)
    bad = _run(str(BENCH / "numpy_floor_3d.py"), "--data", str(kitti_root / "train"), "--seqs", "0003",
               "--classes", "Pedestrian")
    assert bad.returncode != 0 and "Car preset only" in bad.stderr
