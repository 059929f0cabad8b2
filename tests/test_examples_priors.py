"""``examples/priors_kitti.py`` runs and its numbers are those of the CLI runs it mirrors."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from trackkit.eval.kitti import KittiConfig, evaluate_kitti
from trackkit.io.kitti import label_path, read_kitti_labels
from trackkit.priors.io import write_object_lists
from trackkit.priors.polg import POLGConfig, generate_object_lists

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "priors_kitti.py"


def test_priors_example_matches_cli(kitti_root, tmp_path):
    from trackkit.cli import main as cli_main

    run = subprocess.run([sys.executable, str(EXAMPLE), str(kitti_root.parent), "--seqs", "0000", "--class", "Car"],
                         capture_output=True, text=True, check=True)
    found = {(m[0], m[1]): float(m[2]) for m in
             re.findall(r"^(\w+)\s+Car\s+means=(\w+)\s+sAMOTA\s+([\d.]+)", run.stdout, re.MULTILINE)}
    assert set(found) == {(t, m) for t in ("lmot3d", "pctrack") for m in ("ab3dmot", "exact")}
    root = kitti_root / "train"
    pri = tmp_path / "priors"
    pri.mkdir()
    write_object_lists(pri / "0000.csv", generate_object_lists(read_kitti_labels(label_path(root, "0000")),
                                                               POLGConfig(), key="0000"))
    for tracker, extra in (("lmot3d", []), ("pctrack", ["--priors", str(pri)])):
        out = tmp_path / tracker
        assert cli_main(["track", "--format", "kitti", str(root), "-o", str(out), "--seqs", "0000", "--classes", "Car",
                         "--tracker", tracker, *extra]) == 0
        for means in ("ab3dmot", "exact"):
            m = evaluate_kitti(root / "label", out, classes="Car", seqs=["0000"], per_sequence=False,
                               config=KittiConfig(similarity="iou3d", threshold=0.25, track_means=means))
            assert abs(m["combined"]["Car"]["sAMOTA"] - found[(tracker, means)]) < 0.005
