"""``trackkit sot -o OUT --fit-selector-out MODEL.npz`` is all-or-nothing: a failure while moving
the outputs into place leaves neither the selector nor any tracklet file of the run, and puts
back the files the run had already replaced."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from trackkit.cli import main
from trackkit.io.sot import read_sot_file
from trackkit.sot.selector import ProposalSelector

NAMES = ["0000_Pedestrian_1.txt", "0000_Pedestrian_2.txt"]


def _root(tmp_path: Path) -> Path:
    """Two pedestrians over 8 frames; each has its true box and two offset, lower-scored
    PointRCNN candidates (the selector needs frames with several proposals to learn from)."""
    root = tmp_path / "root"
    (root / "label").mkdir(parents=True)
    (root / "pointrcnn_Pedestrian").mkdir()
    labels, dets = [], []
    for f in range(8):
        for tid, x in ((1, 1.0), (2, -3.0)):
            xx = x + 0.1 * f
            labels.append(f"{f} {tid} Pedestrian 0 0 0 10 20 30 60 1.7 0.6 0.8 {xx:.2f} 1.6 10.0 0.5")
            for dx, score in ((0.0, 3.0), (0.3, 2.0), (-0.35, 1.5)):
                dets.append(f"{f},1,10,20,30,60,{score},1.7,0.6,0.8,{xx + dx:.2f},1.6,10.0,0.5,0")
    (root / "label" / "0000.txt").write_text("\n".join(labels) + "\n")
    (root / "pointrcnn_Pedestrian" / "0000.txt").write_text("\n".join(dets) + "\n")
    return root


def _argv(root: Path, out: Path, model: Path) -> list[str]:
    return ["sot", str(root), "--classes", "Pedestrian", "-o", str(out), "--fit-selector-out", str(model),
            "--write-gt", "--no-progress"]


def _fail_on(monkeypatch, should_fail) -> list[tuple[str, str]]:
    """Make ``os.replace`` raise ``OSError`` for the calls ``should_fail(src, dst, calls)`` picks."""
    real = os.replace
    calls: list[tuple[str, str]] = []

    def flaky(src, dst, *a, **kw):
        calls.append((str(src), str(dst)))
        if should_fail(Path(src), Path(dst), calls):
            raise OSError(28, "No space left on device")
        return real(src, dst, *a, **kw)

    monkeypatch.setattr(os, "replace", flaky)
    return calls


def _leftovers(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*"))


def test_both_outputs_written_on_success(tmp_path, capsys):
    root, out, model = _root(tmp_path), tmp_path / "out", tmp_path / "sel.npz"
    assert main(_argv(root, out, model)) == 0
    assert "selector fitted" in capsys.readouterr().out
    assert sorted(p.name for p in out.glob("*.txt")) == NAMES
    assert read_sot_file(out / NAMES[0]).meta["selector"] == "fitted"
    assert ProposalSelector.load(model).info.get("n_train", 0) > 0
    mask = os.umask(0)
    os.umask(mask)
    assert model.stat().st_mode & 0o777 == 0o666 & ~mask  # a new file's usual mode, not the temp's 0600
    assert _leftovers(tmp_path) == []


def test_failed_tracklet_move_leaves_no_selector_and_no_tracklets(tmp_path, monkeypatch, capsys):
    root, out, model = _root(tmp_path), tmp_path / "out", tmp_path / "sel.npz"

    def second_move_into_out(src, dst, calls):  # the staged tracklet files are renamed into OUT
        into_out = [c for c in calls if Path(c[1]).parent in (out, out / "gt")]
        return dst.parent in (out, out / "gt") and len(into_out) == 2

    calls = _fail_on(monkeypatch, second_move_into_out)
    assert main(_argv(root, out, model)) == 2
    err = capsys.readouterr().err
    assert "cannot move the output into place" in err and "nothing was written" in err
    assert len(err.strip().splitlines()) == 1  # one line, no traceback
    assert any(Path(d).parent == out for _, d in calls)  # the failure was a move into OUT
    assert not model.exists()
    assert not out.exists()  # the run had created it: removed with the tracklet files
    assert sorted(p.name for p in tmp_path.iterdir()) == ["root"]  # no staging folder, no temp file


def test_failed_selector_move_restores_replaced_files(tmp_path, monkeypatch, capsys):
    """The selector is moved in last; its failure undoes the tracklet moves before it, giving
    back the old contents of the files the run had replaced."""
    root, out, model = _root(tmp_path), tmp_path / "out", tmp_path / "sel.npz"
    out.mkdir()
    (out / "keep.txt").write_text("other\n")
    (out / NAMES[0]).write_text("old tracklet\n")
    model.write_bytes(b"old selector")

    # the move of the fitted selector's temp file onto MODEL.npz fails (putting the old one back does not)
    calls = _fail_on(monkeypatch, lambda src, dst, calls: dst == model and src.name.endswith(".tmp.npz"))
    assert main(_argv(root, out, model)) == 2
    assert "sel.npz: cannot move the output into place" in capsys.readouterr().err
    moved = [d for _, d in calls if Path(d).parent in (out, out / "gt") and not Path(d).name.startswith(".")]
    assert len(moved) >= 2 * len(NAMES)  # every tracklet file had been moved in before the selector failed
    assert model.read_bytes() == b"old selector"
    assert sorted(p.name for p in out.iterdir()) == ["0000_Pedestrian_1.txt", "keep.txt"]
    assert (out / NAMES[0]).read_text() == "old tracklet\n"
    assert (out / "keep.txt").read_text() == "other\n"
    assert _leftovers(tmp_path) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["out", "root", "sel.npz"]


def test_interrupt_while_moving_also_rolls_back(tmp_path, monkeypatch):
    root, out, model = _root(tmp_path), tmp_path / "out", tmp_path / "sel.npz"
    real = os.replace

    def interrupted(src, dst, *a, **kw):
        if Path(dst) == model and Path(src).name.endswith(".tmp.npz"):
            raise KeyboardInterrupt
        return real(src, dst, *a, **kw)

    monkeypatch.setattr(os, "replace", interrupted)
    with pytest.raises(KeyboardInterrupt):
        main(_argv(root, out, model))
    assert not model.exists() and not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["root"]
