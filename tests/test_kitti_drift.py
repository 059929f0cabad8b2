"""``benchmarks/kitti_drift.py``: the drift report's sAMOTAs are the evaluator's, and its counts are those of the
passes (a track it reports dropped really is kept with exact means and dropped with AB3DMOT's)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from trackkit.eval.kitti import KittiConfig, evaluate_kitti

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "kitti_drift.py"


def test_drift_report_matches_the_evaluator(kitti_root, tmp_path):
    from trackkit.cli import main as cli_main

    root = kitti_root / "train"
    seqs = "0000,0003,0011"
    out = tmp_path / "res"
    assert cli_main(["track", "--format", "kitti", str(root), "-o", str(out), "--seqs", seqs]) == 0
    js = tmp_path / "drift.json"
    run = subprocess.run([sys.executable, str(BENCH), "--pred", str(out), "--data", str(root), "--seqs", seqs,
                          "--classes", "Car,Pedestrian", "--json", str(js)], capture_output=True, text=True, check=True)
    assert run.stdout.splitlines()[0].startswith("class | sAMOTA")
    records = json.loads(js.read_text())
    assert [r["class"] for r in records] == ["Car", "Pedestrian"]
    for r in records:
        for means, key in (("ab3dmot", "sAMOTA"), ("exact", "sAMOTA_exact_means")):
            ref = evaluate_kitti(root / "label", out, classes=r["class"], seqs=seqs.split(","), per_sequence=False,
                                 config=KittiConfig(similarity="iou3d", threshold=0.25, track_means=means))
            assert r[key] == ref["combined"][r["class"]]["sAMOTA"]
        assert 0 <= r["drift_passes"] <= r["passes"] and r["tp_lost"] >= 0
        assert (r["tracks_dropped"] == 0) == (r["drift_passes"] == 0) == (r["tp_lost"] == 0)
        assert len(r["longest_dropped"]) == r["tracks_dropped"]
    assert any(r["tracks_dropped"] for r in records)  # lmot3d Car on these sequences drifts
