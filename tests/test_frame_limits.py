"""One huge frame number is an error, not a runaway (issue 17 case 2)."""
from __future__ import annotations

import time

import numpy as np
import pytest

from trackkit.cli import main
from trackkit.errors import InputError
from trackkit.eval.mot import evaluate_sequence
from trackkit.io.kitti import read_kitti_labels, read_pointrcnn
from trackkit.io.limits import DEFAULT_MAX_FRAME, max_frame
from trackkit.io.mot import read_mot, sequence_length


def test_mot_file_with_one_stray_frame(tmp_path, capsys):
    det = tmp_path / "det.txt"
    det.write_text("1,-1,10,10,20,20,0.9\n2,-1,12,10,20,20,0.9\n5000000,-1,14,10,20,20,0.9\n")
    with pytest.raises(InputError, match=r"det.txt:3: frame: frame 5000000 is beyond the frame limit 1,000,000"):
        read_mot(det)
    t0 = time.perf_counter()
    assert main(["track", str(det), "-o", str(tmp_path / "out.txt")]) == 2
    assert time.perf_counter() - t0 < 30
    assert "beyond the frame limit" in capsys.readouterr().err
    assert not (tmp_path / "out.txt").exists()


def test_limit_is_configurable(tmp_path, monkeypatch):
    det = tmp_path / "det.txt"
    det.write_text("1,-1,10,10,20,20,0.9\n40,-1,12,10,20,20,0.9\n")
    monkeypatch.setenv("TRACKKIT_MAX_FRAME", "10")
    assert max_frame() == 10
    with pytest.raises(InputError, match="frame 40"):
        read_mot(det)
    monkeypatch.setenv("TRACKKIT_MAX_FRAME", "100")
    assert len(read_mot(det)) == 2
    monkeypatch.setenv("TRACKKIT_MAX_FRAME", "many")
    with pytest.raises(InputError, match="TRACKKIT_MAX_FRAME"):
        max_frame()
    monkeypatch.delenv("TRACKKIT_MAX_FRAME")
    assert max_frame() == DEFAULT_MAX_FRAME


def test_seqinfo_length_and_arrays_and_kitti(tmp_path):
    (tmp_path / "seqinfo.ini").write_text("[Sequence]\nname=x\nseqLength=100000000\n")
    with pytest.raises(InputError, match=r"seqinfo.ini: seqLength: frame 100000000"):
        sequence_length(tmp_path)
    gt = np.array([[1, 1, 10, 10, 20, 20, 1, 1, 1.0], [2e8, 1, 12, 10, 20, 20, 1, 1, 1.0]])
    with pytest.raises(InputError, match=r"<gt array>:2: frame"):
        evaluate_sequence(gt, gt[:1])
    lab = tmp_path / "0000.txt"
    lab.write_text("0 1 Car 0 0 0 10 10 50 50 1.5 1.6 4.0 1 1.5 10 0\n"
                   "90000000 1 Car 0 0 0 10 10 50 50 1.5 1.6 4.0 1 1.5 10 0\n")
    with pytest.raises(InputError, match=r"0000.txt:2: frame: frame 90000000"):
        read_kitti_labels(lab)
    det = tmp_path / "det.txt"
    det.write_text("0,2,10,10,50,50,3.2,1.5,1.6,4.0,1,1.5,10,0,0\n"
                   "7000000,2,10,10,50,50,3.2,1.5,1.6,4.0,1,1.5,10,0,0\n")
    with pytest.raises(InputError, match=r"det.txt:2: frame"):
        read_pointrcnn(det)


def test_far_away_frame_is_refused_before_any_output(tmp_path, capsys, monkeypatch):
    """Below the absolute limit, a frame far beyond the file's other rows is still an error with
    file:line (``track`` would walk ~10^5 empty frames, ``viz --bev`` write one PNG per frame),
    unless asked for with an explicit ``TRACKKIT_MAX_FRAME`` or a seqLength."""
    monkeypatch.delenv("TRACKKIT_MAX_FRAME", raising=False)
    det = tmp_path / "det.txt"
    det.write_text("".join(f"{f},-1,{10 + f},10,20,20,0.9\n" for f in range(1, 41)) + "900000,-1,14,10,20,20,0.9\n")
    t0 = time.perf_counter()
    assert main(["track", str(det), "-o", str(tmp_path / "out.txt")]) == 2
    assert time.perf_counter() - t0 < 30
    assert "det.txt:41: frame: frame 900000 is far beyond the file's other rows" in capsys.readouterr().err
    assert not (tmp_path / "out.txt").exists()
    lab = tmp_path / "0000.txt"
    lab.write_text("".join(f"{f} 1 Car 0 0 0 0 0 10 10 1.5 1.8 4.0 2.0 1.5 {10 + f}.0 0.0\n" for f in range(20))
                   + "60000 1 Car 0 0 0 0 0 10 10 1.5 1.8 4.0 2.0 1.5 12.0 0.0\n")
    out = tmp_path / "bev"
    assert main(["viz", str(lab), "--bev", "-o", str(out)]) == 2
    assert "0000.txt:21: frame: frame 60000 is far beyond" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())
    det.write_text("".join(f"{f},-1,{10 + f},10,20,20,0.9\n" for f in range(1, 41)) + "30000,-1,14,10,20,20,0.9\n")
    assert main(["track", str(det), "-o", str(tmp_path / "out.txt")]) == 2
    assert "frame 30000 is far beyond" in capsys.readouterr().err
    monkeypatch.setenv("TRACKKIT_MAX_FRAME", "100000")  # asked for: the long walk runs
    assert main(["track", str(det), "-o", str(tmp_path / "out.txt"), "--tracker", "sort"]) == 0
    assert read_mot(tmp_path / "out.txt", "result").frames.max() <= 30000
