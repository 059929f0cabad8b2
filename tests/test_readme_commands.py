"""The README's command blocks run as written (issue 16 point 7), on the data folder.

Every ``trackkit track`` / ``trackkit eval`` line of the KITTI block is run in a scratch folder
with ``../shared/data`` replaced by the data root; each must exit 0.
"""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from trackkit.cli import main

README = Path(__file__).resolve().parents[1] / "README.md"


def _bash_blocks(text: str) -> list[list[str]]:
    return [[ln for ln in block.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
            for block in re.findall(r"```bash\n(.*?)```", text, re.DOTALL)]


def test_kitti_track_then_eval_pair_runs_as_written(tmp_path, kitti_root, monkeypatch, capsys):
    data = kitti_root.parent
    block = next(b for b in _bash_blocks(README.read_text()) if any("--format kitti" in ln for ln in b)
                 and any(ln.startswith("trackkit track") for ln in b))
    monkeypatch.chdir(tmp_path)
    ran = 0
    for line in block:
        if not line.startswith("trackkit "):
            continue
        argv = shlex.split(line.replace("../shared/data", str(data)))[1:]
        assert main(argv) == 0, (line, capsys.readouterr().err)
        ran += 1
    assert ran == 2
    out = capsys.readouterr().out
    assert "Car" in out and "sAMOTA" in out


def test_kitti_eval_without_seqs_names_the_missing_results(tmp_path, kitti_root, capsys):
    out = tmp_path / "res"
    assert main(["track", "--format", "kitti", str(kitti_root / "train"), "-o", str(out), "--seqs", "0000"]) == 0
    assert main(["eval", "--format", "kitti", "--gt", str(kitti_root / "train" / "label"), "--pred", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no result file for 9 of the 10 labelled sequences" in err and "--seqs 0000" in err


@pytest.mark.parametrize("marker", ["trackkit priors generate", "trackkit sot "])
def test_priors_and_sot_blocks_run_as_written(tmp_path, kitti_root, monkeypatch, capsys, marker):
    data = kitti_root.parent
    block = next(b for b in _bash_blocks(README.read_text()) if any(ln.startswith(marker) for ln in b))
    monkeypatch.chdir(tmp_path)
    ran = 0
    for line in block:
        if not line.startswith("trackkit "):
            continue
        line = re.sub(r"\s\[--[^\]]*\]", "", line)          # optional flags shown in brackets
        argv = shlex.split(line.replace("../shared/data", str(data)))[1:]
        assert main(argv) == 0, (line, capsys.readouterr().err)
        ran += 1
    assert ran == (5 if marker.startswith("trackkit priors") else 2)  # priors: generate, track, batch, sweep, viz
