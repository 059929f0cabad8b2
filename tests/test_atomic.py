"""One safe writer for every output (issue 17 case 4 and 7): targets, permissions, signals."""
from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import textwrap
import time

import pytest

from trackkit._atomic import atomic_path, atomic_write
from trackkit.errors import InputError


def test_new_file_and_no_leftover_on_error(tmp_path):
    out = tmp_path / "sub" / "out.txt"
    with atomic_write(out) as fh:
        fh.write("ok\n")
    assert out.read_text() == "ok\n"
    with pytest.raises(RuntimeError), atomic_write(out) as fh:
        fh.write("partial")
        raise RuntimeError("boom")
    assert out.read_text() == "ok\n" and os.listdir(out.parent) == ["out.txt"]


def test_existing_permission_bits_are_kept(tmp_path):
    out = tmp_path / "secret.txt"
    out.write_text("old")
    os.chmod(out, 0o600)
    with atomic_write(out) as fh:
        fh.write("new")
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o600 and out.read_text() == "new"


def test_symlink_target_is_refused_and_untouched(tmp_path):
    real = tmp_path / "real.txt"
    real.write_text("keep")
    link = tmp_path / "link.txt"
    link.symlink_to(real)
    with pytest.raises(InputError, match="symbolic link"), atomic_write(link) as fh:
        fh.write("x")
    assert link.is_symlink() and real.read_text() == "keep"


def test_fifo_directory_and_read_only_targets_are_refused(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="not a regular file"), atomic_write(fifo):
        pass
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    with pytest.raises(InputError, match="is a directory"), atomic_write(tmp_path):
        pass
    ro = tmp_path / "ro.txt"
    ro.write_text("keep")
    os.chmod(ro, 0o444)
    with pytest.raises(InputError, match="read-only"), atomic_write(ro):
        pass
    assert ro.read_text() == "keep"
    assert sorted(os.listdir(tmp_path)) == ["pipe", "ro.txt"]


def test_atomic_path_for_name_based_writers(tmp_path):
    import cv2
    import numpy as np

    out = tmp_path / "img.png"
    with atomic_path(out, suffix=".png") as tmp:
        assert tmp.parent == tmp_path and tmp.name.endswith(".png") and tmp.name != "img.png"
        assert cv2.imwrite(str(tmp), np.zeros((4, 4, 3), np.uint8))
    assert cv2.imread(str(out)).shape == (4, 4, 3) and os.listdir(tmp_path) == ["img.png"]


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_signal_during_write_leaves_nothing(tmp_path, signum):
    out = tmp_path / "out.txt"
    script = textwrap.dedent(f"""
        import sys, time
        from trackkit._atomic import atomic_write
        with atomic_write({str(out)!r}) as fh:
            fh.write("partial")
            fh.flush()
            print("writing", flush=True)
            time.sleep(30)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "writing"
    assert any(n.endswith(".tmp") for n in os.listdir(tmp_path))     # the temp file exists mid-write
    proc.send_signal(signum)
    deadline = time.time() + 20
    while proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert proc.returncode == -signum                                # ended by the signal, as asked
    assert os.listdir(tmp_path) == []


def test_frame_images_refuse_a_planted_symlink(tmp_path):
    import numpy as np

    from trackkit.io.video import write_frames

    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    out = tmp_path / "frames"
    out.mkdir()
    (out / "000002.png").symlink_to(victim)
    img = np.zeros((4, 4, 3), np.uint8)
    with pytest.raises(InputError, match="symbolic link"):
        write_frames(out, iter([(1, img), (2, img)]))
    assert victim.read_text() == "keep"
    assert sorted(os.listdir(out)) == ["000002.png"]   # all or nothing: no frame moved in, no temp left
    assert sorted(os.listdir(tmp_path)) == ["frames", "victim.txt"]


def test_video_writer_temp_is_removed_on_failure(tmp_path):
    import numpy as np

    from trackkit.io.video import VideoWriter

    out = tmp_path / "v.avi"
    with pytest.raises(InputError, match="differs"), VideoWriter(out) as w:
        w.write(np.zeros((8, 8, 3), np.uint8))
        w.write(np.zeros((16, 16, 3), np.uint8))
    assert os.listdir(tmp_path) == []
