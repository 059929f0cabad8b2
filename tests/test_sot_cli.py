"""``trackkit sot`` and ``trackkit eval --format sot``: end to end on KITTI, errors, no partial output."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from trackkit.cli import main
from trackkit.io.sot import read_sot_dir, read_sot_file, write_sot_file
from trackkit.sot.run import evaluate_runs, run_kitti_sot


def _table(text: str) -> dict[str, list[str]]:
    return {ln.split()[0]: ln.split()[1:] for ln in text.strip().splitlines()[1:]}


@pytest.mark.parametrize("shake", ["none", "strong"])
def test_sot_then_eval_equals_evaluate_ope(kitti_root, tmp_path, capsys, shake):
    root = kitti_root / "train"
    out = tmp_path / "out"
    assert main(["sot", "--format", "kitti", str(root), "--seqs", "0000", "--classes", "Pedestrian,Cyclist",
                 "-o", str(out), "--shake", shake, "--seed", "3", "--write-gt", "--no-progress"]) == 0
    assert "3 tracklets" in capsys.readouterr().out
    names = sorted(p.name for p in out.glob("*.txt"))
    assert names == ["0000_Cyclist_1.txt", "0000_Pedestrian_12.txt", "0000_Pedestrian_2.txt"]
    assert sorted(p.name for p in (out / "gt").glob("*.txt")) == names
    assert read_sot_file(out / names[0]).meta["shake"] == shake
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]          # no staging left over

    js = tmp_path / "eval.json"
    assert main(["eval", "--format", "sot", "--gt", str(out / "gt"), "--pred", str(out), "--json", str(js)]) == 0
    printed = _table(capsys.readouterr().out)
    runs = run_kitti_sot(root, ["0000"], ["Pedestrian", "Cyclist"], shake=shake, seed=3)
    got = json.loads(js.read_text())
    for cls, row in [("Pedestrian", "Pedestrian"), ("Cyclist", "Cyclist"), (None, "combined")]:
        direct = evaluate_runs(runs, cls)
        entry = got["combined"] if cls is None else got["classes"][cls]
        assert printed[row][:2] == [f"{direct.success:.2f}", f"{direct.precision:.2f}"]
        assert entry["Success"] == pytest.approx(direct.success, abs=1e-6)
        assert entry["Precision"] == pytest.approx(direct.precision, abs=1e-6)
        assert entry["frames"] == direct.overlaps.size and entry["missing"] == 0
    # the ground truth written is the one the run is scored against (shaken under 'strong')
    gts = read_sot_dir(out / "gt")
    for r in runs:
        np.testing.assert_allclose(gts[(r["seq"], r["class"], r["track_id"])].boxes, r["gt"], atol=1e-6)


def test_no_refine_and_selector_round_trip(kitti_root, tmp_path, capsys):
    root = kitti_root / "train"
    model = tmp_path / "sel.npz"
    assert main(["sot", str(root), "--seqs", "0017", "--classes", "Cyclist", "--fit-selector-out", str(model),
                 "--no-progress"]) == 0
    assert model.is_file() and "selector fitted" in capsys.readouterr().out
    for extra in (["--selector", str(model)], ["--no-refine"]):
        out = tmp_path / extra[0].strip("-")
        assert main(["sot", str(root), "--seqs", "0000", "--classes", "Cyclist", "-o", str(out), "--no-progress",
                     *extra]) == 0
        t = read_sot_file(out / "0000_Cyclist_1.txt")
        assert len(t) == 154 and t.states[0] == "init"
    assert read_sot_file(tmp_path / "no-refine" / "0000_Cyclist_1.txt").meta["refine"] == "0"
    assert read_sot_file(tmp_path / "selector" / "0000_Cyclist_1.txt").meta["selector"] == "sel.npz"


def _mini_root(tmp_path: Path, short: bool = False) -> Path:
    """Two pedestrians over frames 0-3; PointRCNN candidates at the true boxes (ending at frame 1 if short)."""
    root = tmp_path / "root"
    (root / "label").mkdir(parents=True)
    (root / "pointrcnn_Pedestrian").mkdir()
    labels, dets = [], []
    for f in range(4):
        for tid, x in ((1, 1.0), (2, -3.0)):
            xx = x + 0.1 * f
            labels.append(f"{f} {tid} Pedestrian 0 0 0 10 20 30 60 1.7 0.6 0.8 {xx:.2f} 1.6 10.0 0.5")
            if not short or f <= 1:
                dets.append(f"{f},1,10,20,30,60,3.0,1.7,0.6,0.8,{xx:.2f},1.6,10.0,0.5,0")
    (root / "label" / "0000.txt").write_text("\n".join(labels) + "\n")
    (root / "pointrcnn_Pedestrian" / "0000.txt").write_text("\n".join(dets) + "\n")
    return root


def test_mini_root_tracks_perfectly(tmp_path, capsys):
    root = _mini_root(tmp_path)
    out = tmp_path / "out"
    assert main(["sot", str(root), "--classes", "Pedestrian", "-o", str(out), "--write-gt", "--no-progress"]) == 0
    assert main(["eval", "--format", "sot", "--gt", str(out / "gt"), "--pred", str(out)]) == 0
    rows = _table(capsys.readouterr().out.split("\n", 1)[1])
    # perfect boxes: Precision 100; Success >= 97.5 (rotated identical boxes have a 3D IoU of 1 - 5e-15, which
    # misses the success plot's last threshold IoU >= 1.0 in trackkit.eval.sot: 1 of 21 points, half weight)
    assert rows["combined"][1:4] == ["100.00", "6", "2"] and float(rows["combined"][0]) >= 97.5


def test_bad_input_writes_nothing(tmp_path, capsys):
    root = _mini_root(tmp_path, short=True)
    out = tmp_path / "out"
    assert main(["sot", str(root), "--classes", "Pedestrian", "-o", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "pointrcnn_Pedestrian/0000.txt:4: frame: candidate file is shorter than the sequence" in err
    assert not out.exists()
    assert main(["sot", str(root), "--seqs", "0009", "-o", str(out)]) == 2
    assert "0009.txt" in capsys.readouterr().err and not out.exists()


def test_failure_while_writing_leaves_out_untouched(tmp_path, monkeypatch, capsys):
    root = _mini_root(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("old\n")
    calls = []

    def flaky(path, *a, **kw):
        calls.append(path)
        if len(calls) == 2:
            raise OSError("disk full")
        return write_sot_file(path, *a, **kw)

    monkeypatch.setattr("trackkit.cli.sot.write_sot_file", flaky)
    assert main(["sot", str(root), "--classes", "Pedestrian", "-o", str(out), "--no-progress"]) == 2
    assert "disk full" in capsys.readouterr().err                                 # one line, no traceback
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "root"]        # staging folder removed
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_eval_sot_missing_prediction_names_the_file(tmp_path, capsys):
    gt, pred = tmp_path / "gt", tmp_path / "pred"
    boxes = np.tile([1.0, 1.6, 10.0, 0.8, 0.6, 1.7, 0.5], (3, 1))
    for name in ("0000_Pedestrian_1.txt", "0000_Cyclist_4.txt"):
        write_sot_file(gt / name, [0, 1, 2], boxes, states=["gt"] * 3)
    write_sot_file(pred / "0000_Pedestrian_1.txt", [0, 1], boxes[:2] + [0.3, 0, 0, 0, 0, 0, 0])
    assert main(["eval", "--format", "sot", "--gt", str(gt), "--pred", str(pred)]) == 2
    err = capsys.readouterr().err
    assert f"{pred / '0000_Cyclist_4.txt'}: no prediction for ground-truth tracklet 0000_Cyclist_4.txt" in err
    # with the class filter the missing one is not needed; frame 2 has no prediction row: counted, scored as a miss
    js = tmp_path / "e.json"
    assert main(["eval", "--format", "sot", "--gt", str(gt), "--pred", str(pred), "--classes", "Pedestrian",
                 "--score-first", "--json", str(js)]) == 0
    row = json.loads(js.read_text())["combined"]
    assert (row["frames"], row["tracklets"], row["missing"]) == (3, 1, 1)
    assert main(["eval", "--format", "sot", "--gt", str(tmp_path / "nope"), "--pred", str(pred)]) == 2
    assert "not a folder" in capsys.readouterr().err
