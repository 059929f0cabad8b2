"""Progress bars only on a terminal, one default everywhere (issue 16 point 8)."""
from __future__ import annotations

import io
import sys

import numpy as np

import trackkit
from trackkit._progress import progress_bar, show_progress
from trackkit.core import Detections
from trackkit.trackers.run import run_frames


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def _frames(n):
    return [(t, Detections(np.array([[10.0 + t, 10, 30 + t, 50]]), [0.9])) for t in range(1, n + 1)]


def test_default_follows_the_terminal(monkeypatch):
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert show_progress(None) is False and show_progress(True) is True
    monkeypatch.setattr(sys, "stderr", _Tty())
    assert show_progress(None) is True and show_progress(False) is False


def test_no_bar_into_redirected_stderr(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    out = list(run_frames(trackkit.make_tracker("lmot"), _frames(20), total=20, desc="t"))
    assert len(out) == 20 and err.getvalue() == ""
    items = [1, 2, 3]
    assert progress_bar(items) is items


def test_bar_on_a_terminal(monkeypatch):
    err = _Tty()
    monkeypatch.setattr(sys, "stderr", err)
    out = list(run_frames(trackkit.make_tracker("lmot"), _frames(20), total=20, desc="seq"))
    assert len(out) == 20 and "seq" in err.getvalue() and "/20" in err.getvalue()


def test_library_warnings_reach_the_cli_user(tmp_path, capsys):
    """Unscored result files are logged by trackkit.eval.mot; the CLI shows them on stderr."""
    from trackkit.cli import main

    gt = tmp_path / "gt" / "A" / "gt"
    gt.mkdir(parents=True)
    (gt / "gt.txt").write_text("1,1,10,10,20,20,1,1,1\n")
    pred = tmp_path / "pred"
    pred.mkdir()
    (pred / "A.txt").write_text("1,3,10,10,20,20,0.9\n")
    (pred / "B.txt").write_text("1,3,10,10,20,20,0.9\n")
    assert main(["eval", "--gt", str(tmp_path / "gt"), "--pred", str(pred)]) == 0
    assert "not scored" in capsys.readouterr().err
