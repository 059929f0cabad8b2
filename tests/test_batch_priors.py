"""``trackkit batch --priors`` / ``trackkit sweep --priors``: KITTI runs of pctrack conditioned on
object lists give the files ``trackkit track --priors`` writes, the sweep's scores are those of
such runs, and misuse or bad object-list files fail as ``trackkit track --priors`` does."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from trackkit.batch import kitti_root_tasks, side_by_side_tasks
from trackkit.cli import main
from trackkit.errors import InputError

SEQS = "0003,0017"          # small sequences: every class present in one of them
SWEEP_SEQS = "0000,0003"    # both with Car ground truth (0017 has none)


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _error_lines(err: str, command: str) -> list[str]:
    """The messages of ``trackkit COMMAND: error: ...`` lines on stderr."""
    head = f"trackkit {command}: error: "
    return [ln[len(head):] for ln in err.splitlines() if ln.startswith(head)]


@pytest.fixture(scope="module")
def priors_root(kitti_root, tmp_path_factory) -> Path:
    """POLG object lists (seed 0) of the test sequences, written by ``trackkit priors generate``."""
    out = tmp_path_factory.mktemp("priors") / "lists"
    assert main(["priors", "generate", "--gt", str(kitti_root / "train"), "-o", str(out), "--seed", "0",
                 "--seqs", f"{SEQS},{SWEEP_SEQS}"]) == 0
    return out


# ------------------------------------------------------------------------------------- batch


def test_batch_priors_identical_to_track(kitti_root, priors_root, tmp_path, capsys):
    root = kitti_root / "train"
    assert main(["track", str(root), "--format", "kitti", "-o", str(tmp_path / "serial"), "--seqs", SEQS,
                 "--tracker", "pctrack", "--priors", str(priors_root)]) == 0
    assert main(["batch", str(root), "--format", "kitti", "-o", str(tmp_path / "pool"), "--seqs", SEQS,
                 "--tracker", "pctrack", "--priors", str(priors_root), "--workers", "2", "--no-progress"]) == 0
    serial, pool = _files(tmp_path / "serial"), _files(tmp_path / "pool")
    assert sorted(pool) == ["0003.txt", "0017.txt"]
    assert pool == serial
    # the lists were used: without them pctrack writes other files
    assert main(["batch", str(root), "--format", "kitti", "-o", str(tmp_path / "none"), "--seqs", SEQS,
                 "--tracker", "pctrack", "--workers", "2", "--no-progress"]) == 0
    assert _files(tmp_path / "none") != pool
    # --priors alone implies pctrack, as for `trackkit track`
    assert main(["batch", str(root), "--format", "kitti", "-o", str(tmp_path / "implied"), "--seqs", SEQS,
                 "--priors", str(priors_root), "--workers", "1", "--no-progress"]) == 0
    assert _files(tmp_path / "implied") == pool
    capsys.readouterr()


@pytest.mark.parametrize("extra, needle", [
    (["--format", "kitti", "--tracker", "lmot3d"], "takes no priors"),
    (["--format", "kitti", "--tracker", "ab3d"], "takes no priors"),
    (["--format", "mot"], "KITTI input only"),
    (["--format", "kitti", "--side-by-side"], "--side-by-side"),
])
def test_batch_priors_misuse_is_one_line_exit_2_no_output(kitti_root, priors_root, tmp_path, capsys, extra, needle):
    out = tmp_path / "out"
    assert main(["batch", str(kitti_root / "train"), "-o", str(out), "--seqs", SEQS,
                 "--priors", str(priors_root), *extra]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needle in err and "--priors" in err
    assert not out.exists()


def test_batch_priors_folder_not_found(kitti_root, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["batch", str(kitti_root / "train"), "--format", "kitti", "-o", str(out), "--seqs", SEQS,
                 "--priors", str(tmp_path / "absent")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "absent" in err and "priors folder not found" in err
    assert not out.exists()


def test_batch_bad_or_missing_priors_file_fails_that_sequence(kitti_root, priors_root, tmp_path, capsys):
    root = kitti_root / "train"
    lists = tmp_path / "lists"
    lists.mkdir()
    shutil.copy(priors_root / "0003.csv", lists / "0003.csv")
    bad = lists / "0017.csv"
    lines = (priors_root / "0017.csv").read_text().splitlines()
    cols = lines[0].split(",")
    row = lines[4].split(",")
    row[cols.index("x")] = "abc"
    lines[4] = ",".join(row)
    bad.write_text("\n".join(lines) + "\n")

    # `trackkit track --priors` refuses the bad file with its file:line: field error
    assert main(["track", str(root), "--format", "kitti", "-o", str(tmp_path / "t"), "--seqs", SEQS,
                 "--tracker", "pctrack", "--priors", str(lists)]) == 2
    (track_msg,) = _error_lines(capsys.readouterr().err, "track")
    assert f"{bad}:5: x:" in track_msg

    out = tmp_path / "out"
    assert main(["batch", str(root), "--format", "kitti", "-o", str(out), "--seqs", SEQS, "--tracker", "pctrack",
                 "--priors", str(lists), "--workers", "2", "--no-progress"]) == 1
    err = capsys.readouterr().err
    msgs = _error_lines(err, "batch")
    assert msgs and all(m.startswith("0017/") for m in msgs)
    assert {m.partition(": ")[2] for m in msgs} == {track_msg}  # the same error, per task of the sequence
    assert "1 of 2 sequence(s) failed" in err
    # the good sequence is written, with the bytes `trackkit track --priors` writes for it
    assert main(["track", str(root), "--format", "kitti", "-o", str(tmp_path / "serial"), "--seqs", "0003",
                 "--tracker", "pctrack", "--priors", str(lists)]) == 0
    assert _files(out) == _files(tmp_path / "serial")

    # a sequence without its file is an error too (never tracked without priors), as for `track`
    bad.unlink()
    assert main(["track", str(root), "--format", "kitti", "-o", str(tmp_path / "t2"), "--seqs", SEQS,
                 "--tracker", "pctrack", "--priors", str(lists)]) == 2
    (track_msg,) = _error_lines(capsys.readouterr().err, "track")
    assert "0017.csv or 0017.json" in track_msg
    out2 = tmp_path / "out2"
    assert main(["batch", str(root), "--format", "kitti", "-o", str(out2), "--seqs", SEQS, "--tracker", "pctrack",
                 "--priors", str(lists), "--workers", "1", "--no-progress"]) == 1
    msgs = _error_lines(capsys.readouterr().err, "batch")
    assert msgs and {m.partition(": ")[2] for m in msgs} == {track_msg}
    assert _files(out2) == _files(tmp_path / "serial")


def test_side_by_side_tasks_refuse_priors(kitti_root, priors_root):
    tasks, _, _ = kitti_root_tasks(kitti_root / "train", "pctrack", ["Car"], seqs=["0003"], priors=priors_root)
    assert tasks[0].kwargs["priors"] == str(priors_root)  # a path travels to the worker, not the lists
    with pytest.raises(InputError, match="no priors"):
        side_by_side_tasks(tasks, 1)


# ------------------------------------------------------------------------------------- sweep


def _fit_all(records: list[dict], point: dict) -> float:
    (value,) = [r["value"] for r in records
                if r["split"] == "fit" and r["sequence"] == "ALL" and r["point"] == point and r["class"] == "Car"]
    return value


def test_sweep_priors_scores_are_those_of_batch_priors_runs(kitti_root, priors_root, tmp_path, capsys):
    root = kitti_root / "train"
    grid = ["--grid", "match_threshold=0.05,0.9"]
    common = ["--format", "kitti", "--seqs", SWEEP_SEQS, "--classes", "Car", "--tracker", "pctrack", "--workers", "2",
              "--no-progress", *grid]
    out = tmp_path / "sweep"
    assert main(["sweep", str(root), "-o", str(out), "--priors", str(priors_root), *common]) == 0
    assert "--priors" in capsys.readouterr().out  # the "use it" hint carries the lists
    records = json.loads((out / "sweep.json").read_text())
    preset = json.loads((out / "preset.json").read_text())
    assert preset["tracker"] == "pctrack" and set(preset["settings"]) == {"Car.match_threshold"}
    assert preset["selected_by"]["priors"] == str(priors_root.resolve())
    assert {r["class"] for r in records} == {"Car"} and {r["split"] for r in records} == {"fit", "heldout"}

    # point p001 == a `trackkit batch --priors` run with its settings, scored by `trackkit eval`
    batch_out = tmp_path / "batch"
    assert main(["batch", str(root), "--format", "kitti", "-o", str(batch_out), "--seqs", SWEEP_SEQS,
                 "--classes", "Car", "--tracker", "pctrack", "--priors", str(priors_root),
                 "--set", "match_threshold=0.9", "--workers", "2", "--no-progress"]) == 0
    assert _files(batch_out) == _files(out / "p001")
    ev = tmp_path / "eval.json"
    assert main(["eval", "--format", "kitti", "--gt", str(root / "label"), "--pred", str(batch_out),
                 "--classes", "Car", "--seqs", SWEEP_SEQS, "--json", str(ev), "--quiet"]) == 0
    evaluated = json.loads(ev.read_text())["combined"]["Car"]["sAMOTA"]
    assert _fit_all(records, {"match_threshold": "0.9"}) == pytest.approx(evaluated, abs=1e-9)

    # the priors were used: the same sweep without them scores the point differently
    out0 = tmp_path / "sweep0"
    assert main(["sweep", str(root), "-o", str(out0), *common]) == 0
    records0 = json.loads((out0 / "sweep.json").read_text())
    assert "priors" not in json.loads((out0 / "preset.json").read_text())["selected_by"]
    for point in ({"match_threshold": "0.05"}, {"match_threshold": "0.9"}):
        assert _fit_all(records0, point) != _fit_all(records, point)
    capsys.readouterr()


def test_sweep_priors_refusals_before_any_tracking(kitti_root, priors_root, tmp_path, capsys):
    root = kitti_root / "train"
    base = ["--seqs", SWEEP_SEQS, "--classes", "Car", "--grid", "max_age=2,4", "--workers", "1", "--no-progress"]
    out = tmp_path / "o"
    assert main(["sweep", str(root), "--format", "kitti", "-o", str(out), "--tracker", "lmot3d",
                 "--priors", str(priors_root), *base]) == 2
    assert "takes no priors" in capsys.readouterr().err
    assert main(["sweep", str(root), "-o", str(out), "--priors", str(priors_root), *base]) == 2
    assert "KITTI input only" in capsys.readouterr().err
    # a bad object-list file: its file:line: field error, and no grid point tracked
    lists = tmp_path / "lists"
    lists.mkdir()
    shutil.copy(priors_root / "0000.csv", lists / "0000.csv")
    lines = (priors_root / "0003.csv").read_text().splitlines()
    row = lines[2].split(",")
    row[lines[0].split(",").index("class")] = "Spaceship"
    lines[2] = ",".join(row)
    (lists / "0003.csv").write_text("\n".join(lines) + "\n")
    assert main(["sweep", str(root), "--format", "kitti", "-o", str(out), "--priors", str(lists), *base]) == 2
    err = capsys.readouterr().err
    assert f"{lists / '0003.csv'}:3: class:" in err and "Spaceship" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() or not list(out.glob("p*"))
