"""End-to-end CLI: track a file / a dataset root, errors without partial output, the demo."""
import subprocess
import sys

import numpy as np
import pytest

from trackkit.cli import main
from trackkit.io.mot import read_mot
from trackkit.trackers import make_tracker, track_mot_file


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "trackkit", *map(str, args)], capture_output=True, text=True)


def test_track_file_equals_library(mot15_root, tmp_path):
    det = mot15_root / "TUD-Stadtmitte" / "det.txt"
    out = tmp_path / "out.txt"
    r = run_cli("track", det, "-o", out, "--tracker", "sort")
    assert r.returncode == 0, r.stderr
    lib = track_mot_file(make_tracker("sort"), det)
    got = read_mot(out, "result")
    assert len(got) == len(lib) > 0
    np.testing.assert_allclose(got.boxes, lib.boxes, atol=2e-3)


def test_track_dataset_root_with_settings(mot15_root, tmp_path):
    assert main(["track", str(mot15_root), "-o", str(tmp_path / "res"), "--seqs", "TUD-Campus,KITTI-17",
                 "--set", "max_age=5", "--no-progress"]) == 0
    assert sorted(p.name for p in (tmp_path / "res").iterdir()) == ["KITTI-17.txt", "TUD-Campus.txt"]


def test_bad_setting_and_bad_file_give_clear_errors_and_no_output(tmp_path, capsys):
    det = tmp_path / "det.txt"
    det.write_text("1,-1,10,20,30,40,0.9\n2,-1,10,20,30\n")
    out = tmp_path / "out.txt"
    assert main(["track", str(det), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{det}:2: h:" in err and not out.exists()
    det.write_text("1,-1,10,20,30,40,0.9\n")
    assert main(["track", str(det), "-o", str(out), "--set", "bogus=1"]) == 2
    assert "bogus" in capsys.readouterr().err and not out.exists()
    assert main(["track", str(det), "-o", str(out), "--set", "max_age=ten"]) == 2
    assert "max_age" in capsys.readouterr().err and not out.exists()


def test_empty_detection_file_is_an_error_unless_allowed(tmp_path, capsys):
    det = tmp_path / "det.txt"
    det.write_text("")
    out = tmp_path / "out.txt"
    assert main(["track", str(det), "-o", str(out)]) == 2
    assert "empty" in capsys.readouterr().err and not out.exists()
    assert main(["track", str(det), "-o", str(out), "--allow-empty"]) == 0
    assert out.read_text() == ""


def test_demo_runs_on_bundled_sample(tmp_path):
    r = run_cli("demo", "-o", tmp_path)
    assert r.returncode == 0, r.stderr
    lines = {ln.split()[0]: ln.split() for ln in r.stdout.splitlines() if ln.startswith(("sort ", "lmot "))}
    assert float(lines["sort"][1]) == pytest.approx(71.7, abs=0.05)  # SORT's TUD-Stadtmitte MOTA
    assert (tmp_path / "lmot" / "TUD-Stadtmitte.txt").exists()


def test_track_single_sequence_folder_to_file(tmp_path, capsys):
    seq = tmp_path / "SEQ"
    (seq / "det").mkdir(parents=True)
    (seq / "det" / "det.txt").write_text("1,-1,10,20,30,40,0.9\n2,-1,11,20,30,40,0.9\n")
    out = tmp_path / "res.txt"
    assert main(["track", str(seq), "-o", str(out), "--tracker", "sort"]) == 0
    assert out.read_text().startswith("1,1,")


def test_set_parses_optional_fields():
    from dataclasses import dataclass

    from trackkit.trackers.base import apply_overrides

    @dataclass
    class Cfg:
        radius: float | None = None
        name: str | None = None

    cfg = apply_overrides(Cfg(), {"radius": "12.5", "name": "ecc"})
    assert cfg.radius == 12.5 and cfg.name == "ecc"
    assert apply_overrides(Cfg(), {"radius": "none"}).radius is None
