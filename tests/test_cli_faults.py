"""Ordinary faults end in one line on stderr, not a traceback (issue 17 case 6); --debug shows it."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit import cli
from trackkit.cli import main


@pytest.mark.parametrize("exc,expected", [
    (PermissionError(13, "Permission denied", "/data/out.txt"), "/data/out.txt: Permission denied"),
    (IsADirectoryError(21, "Is a directory", "/data/out"), "/data/out: Is a directory"),
    (OSError(28, "No space left on device"), "No space left on device"),
    (MemoryError(), "out of memory"),
])
def test_os_faults_are_one_line(monkeypatch, capsys, exc, expected):
    def boom(args):
        raise exc

    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: _with_func(parser, boom))
    assert main(["trackers"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("trackkit trackers: error: ") and expected in err
    assert "Traceback" not in err and err.count("\n") == 1


def _with_func(parser, func):
    parser.set_defaults(func=func)
    for action in parser._subparsers._group_actions:
        for sub in action.choices.values():
            sub.set_defaults(func=func)
    return parser


def test_debug_shows_the_traceback(monkeypatch):
    def boom(args):
        raise PermissionError(13, "Permission denied", "/x")

    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: _with_func(parser, boom))
    with pytest.raises(PermissionError):
        main(["--debug", "trackers"])


def test_output_directory_given_for_a_file(tmp_path, capsys):
    det = tmp_path / "det.txt"
    det.write_text("1,-1,10,10,20,20,0.9\n")
    (tmp_path / "out.txt").mkdir()
    assert main(["track", str(det), "-o", str(tmp_path / "out.txt")]) == 2
    assert "output path is a directory" in capsys.readouterr().err


def test_opencv_errors_are_one_line(monkeypatch, capsys):
    import cv2

    def boom(args):
        cv2.rectangle(np.zeros((4, 4, 3), np.uint8), (0, 0), (2, 2), (1, 2, 3), 10**6)

    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: _with_func(parser, boom))
    assert main(["trackers"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("trackkit trackers: error: OpenCV: ") and "thickness" in err
    assert "Traceback" not in err and err.count("\n") == 1
    with pytest.raises(cv2.error):
        main(["--debug", "trackers"])


def test_other_exceptions_still_raise(monkeypatch):
    """Only expected faults are mapped: a bug (here a ZeroDivisionError) keeps its traceback."""
    parser = cli.build_parser()
    monkeypatch.setattr(cli, "build_parser", lambda: _with_func(parser, lambda args: 1 / 0))
    with pytest.raises(ZeroDivisionError):
        main(["trackers"])
