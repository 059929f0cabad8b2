"""Atomic file output: write to a temporary file beside the target, rename on success.

A failed run never leaves a partial output file behind (the brief's "no partial output").
"""
from __future__ import annotations

import contextlib
import os
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from .errors import InputError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# temp files of writes in progress, removed by the signal handler (SIGTERM / SIGHUP) before the
# process ends the way the signal asks; SIGINT arrives as KeyboardInterrupt and is cleaned up by the
# ``except BaseException`` of atomic_write itself
_LIVE: set[str] = set()
_HANDLED = (signal.SIGTERM, signal.SIGHUP) if hasattr(signal, "SIGHUP") else (signal.SIGTERM,)
_PREVIOUS: dict[int, object] = {}


def _on_signal(signum, frame) -> None:  # pragma: no cover - exercised in a subprocess test
    for tmp in list(_LIVE):
        with contextlib.suppress(OSError):
            if os.path.isdir(tmp) and not os.path.islink(tmp):
                shutil.rmtree(tmp, ignore_errors=True)  # a staging folder (new_temp_dir)
            else:
                os.unlink(tmp)
    _LIVE.clear()
    previous = _PREVIOUS.get(signum, signal.SIG_DFL)
    if callable(previous):
        previous(signum, frame)
        return
    signal.signal(signum, signal.SIG_DFL)
    os.kill(os.getpid(), signum)


def _install_handlers() -> None:
    if _PREVIOUS or threading.current_thread() is not threading.main_thread():
        return
    for sig in _HANDLED:
        with contextlib.suppress(ValueError, OSError):
            current = signal.getsignal(sig)
            if current is signal.SIG_IGN or current is None:
                continue  # the process ignores it (nohup): so do we
            _PREVIOUS[sig] = signal.signal(sig, _on_signal)


def check_target(path: str | Path) -> int | None:
    """Refuse targets a write must not replace; return the permission bits of an existing file.

    A symlink, FIFO, device, socket or directory at ``path`` is an error (replacing it would
    silently turn it into a regular file, or write through a planted link); so is an existing
    file without write permission for its owner (it was made read-only on purpose).
    """
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise InputError(f"cannot inspect the output path: {exc.strerror}", path=path) from None
    if stat.S_ISLNK(st.st_mode):
        raise InputError("output path is a symbolic link; refusing to replace it (write to the real path)", path=path)
    if stat.S_ISDIR(st.st_mode):
        raise InputError("output path is a directory", path=path)
    if not stat.S_ISREG(st.st_mode):
        raise InputError("output path is not a regular file (FIFO, device or socket); refusing to replace it",
                         path=path)
    if not st.st_mode & stat.S_IWUSR:
        raise InputError("output file is read-only; refusing to overwrite it", path=path)
    return stat.S_IMODE(st.st_mode)


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w", encoding: str | None = "utf-8") -> Iterator[IO]:
    """Open a temporary file next to ``path``; on clean exit fsync and rename it onto ``path``.

    The temp file is created exclusively (``mkstemp``: random name, ``O_EXCL``, mode 0600) in the
    target's folder and removed on any failure, KeyboardInterrupt, SIGTERM or SIGHUP. The target is
    checked first (:func:`check_target`); an existing file keeps its permission bits, a new one gets
    the usual ``0666 & ~umask``.
    """
    path = Path(path)
    keep_mode = check_target(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise InputError(f"cannot write here: {exc.strerror}", path=path) from None
    _install_handlers()
    _LIVE.add(tmp)
    binary = "b" in mode
    try:
        with os.fdopen(fd, mode, encoding=None if binary else encoding) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, keep_mode if keep_mode is not None else 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    finally:
        _LIVE.discard(tmp)


def new_temp(path: str | Path, suffix: str = "") -> tuple[Path, int | None]:
    """An exclusive empty temp file beside ``path`` (checked by :func:`check_target`), tracked for
    signal cleanup; returns it and the permission bits to give the result (None: a new file).
    Finish with :func:`commit_temp` or :func:`discard_temp`."""
    path = Path(path)
    keep_mode = check_target(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{suffix}", dir=path.parent)
    except OSError as exc:
        raise InputError(f"cannot write here: {exc.strerror}", path=path) from None
    os.close(fd)
    _install_handlers()
    _LIVE.add(tmp)
    return Path(tmp), keep_mode


def commit_temp(tmp: Path, path: str | Path, keep_mode: int | None) -> None:
    """Give ``tmp`` its final permission bits and rename it onto ``path``."""
    try:
        os.chmod(tmp, keep_mode if keep_mode is not None else 0o666 & ~_umask())
        os.replace(tmp, path)
    finally:
        _LIVE.discard(str(tmp))


def discard_temp(tmp: Path) -> None:
    """Remove ``tmp`` (a failed or interrupted write; a staging folder of :func:`new_temp_dir` too)."""
    if os.path.isdir(tmp) and not os.path.islink(tmp):
        shutil.rmtree(tmp, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
    _LIVE.discard(str(tmp))


def new_temp_dir(path: str | Path) -> Path:
    """An exclusive empty staging folder beside ``path`` (mode 0700), tracked for signal cleanup;
    for outputs of many files (one image per frame) that must appear all at once or not at all.
    Finish with ``os.rename`` / ``os.replace`` of its contents and :func:`discard_temp`."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise InputError(f"cannot write here: {exc.strerror}", path=path) from None
    _install_handlers()
    _LIVE.add(tmp)
    return Path(tmp)


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str = "") -> Iterator[Path]:
    """Like :func:`atomic_write` for writers that need a file *name* (OpenCV's ``imwrite``, video).

    Yields a fresh exclusive temp path in the target's folder ending in ``suffix`` (writers pick
    the format from it); on clean exit it is renamed onto ``path``, on any failure removed.
    """
    tmp, keep_mode = new_temp(path, suffix)
    try:
        yield tmp
        commit_temp(tmp, path, keep_mode)
    except BaseException:
        discard_temp(tmp)
        raise


def write_json(path: str | Path, obj, indent: int = 1) -> None:
    """Write ``obj`` as JSON atomically (non-finite floats become null, numpy scalars plain numbers)."""
    import json
    import math

    def clean(o):
        if isinstance(o, dict):
            return {str(k): clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        if hasattr(o, "item") and not isinstance(o, (str, bytes)):  # numpy scalar
            o = o.item()
        if isinstance(o, float) and not math.isfinite(o):
            return None
        return o

    with atomic_write(path) as fh:
        json.dump(clean(obj), fh, indent=indent)
