"""benchmarks/kitti_sot.py keeps its command line and record fields (a small KITTI subset)."""
import json
import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
FIELDS = {"class", "shake", "refinement", "Success", "Precision", "frames", "tracklets", "fps"}


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300, check=False)


def test_kitti_sot_records(kitti_root, tmp_path):
    out = tmp_path / "sot.json"
    r = _run(str(BENCH / "kitti_sot.py"), "--data", str(kitti_root / "train"), "--seqs", "0000",
             "--train-seqs", "0000,0017", "--classes", "Pedestrian,Cyclist", "--shake", "none,strong",
             "--json", str(out))
    assert r.returncode == 0, r.stderr
    recs = json.loads(out.read_text())
    assert len(recs) == 8 and all(set(x) == FIELDS for x in recs)
    assert {(x["class"], x["shake"], x["refinement"]) for x in recs} == {
        (c, s, f) for c in ("Pedestrian", "Cyclist") for s in ("none", "strong") for f in (True, False)}
    # sequence 0000: 2 pedestrian tracklets (22 frames), 1 cyclist (154); the init frame is not scored
    for x in recs:
        assert (x["tracklets"], x["frames"]) == ((2, 20) if x["class"] == "Pedestrian" else (1, 153))
        assert 0 <= x["Success"] <= 100 and 0 <= x["Precision"] <= 100 and x["fps"] > 0
    assert "| class | shake | refinement |" in r.stdout


def test_kitti_sot_bad_arguments(kitti_root):
    r = _run(str(BENCH / "kitti_sot.py"), "--data", str(kitti_root / "train"), "--seqs", "0000",
             "--shake", "wobbly", "--selector", "none")
    assert r.returncode == 1 and "unknown shake level" in r.stderr
    r = _run(str(BENCH / "kitti_sot.py"), "--data", str(kitti_root / "train"), "--seqs", "9999",
             "--selector", "none")
    assert r.returncode == 1 and "9999" in r.stderr
