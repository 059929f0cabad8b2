"""Limits every reader applies, so one bad number cannot make a run allocate without bound (issue 17).

Trackers and evaluators walk every frame from the first to the last (empty frames included), so a
single row at frame 5,000,000 would make them build five million frames. Readers therefore refuse
frame numbers above :func:`max_frame` (default 1,000,000: 9 hours at 30 fps, 28 hours at 10 Hz)
with the file, line and field; ``seqinfo.ini`` lengths likewise. Set ``TRACKKIT_MAX_FRAME`` to
allow longer sequences.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["DEFAULT_MAX_FRAME", "check_frame_numbers", "check_unique_ids", "max_frame"]

DEFAULT_MAX_FRAME = 1_000_000


def max_frame() -> int:
    """The largest frame number readers accept (``TRACKKIT_MAX_FRAME``, default 1,000,000)."""
    raw = os.environ.get("TRACKKIT_MAX_FRAME")
    if raw is None or raw == "":
        return DEFAULT_MAX_FRAME
    try:
        value = int(raw)
    except ValueError:
        raise InputError(f"TRACKKIT_MAX_FRAME must be an integer, got {raw!r}", field="TRACKKIT_MAX_FRAME") from None
    if value < 1:
        raise InputError(f"TRACKKIT_MAX_FRAME must be >= 1, got {value}", field="TRACKKIT_MAX_FRAME")
    return value


def check_frame_numbers(frames: np.ndarray, lines, path: str | Path | None, field: str = "frame") -> None:
    """Refuse a frame number above :func:`max_frame`, naming the first such row's line."""
    frames = np.asarray(frames)
    if not frames.size:
        return
    limit = max_frame()
    if int(frames.max()) > limit:
        row = int(np.argmax(frames > limit))
        line = None if lines is None else int(np.asarray(lines)[row])
        raise InputError(f"frame {int(frames[row])} is beyond the frame limit {limit:,} (set TRACKKIT_MAX_FRAME "
                         "to allow longer sequences)", path=path, line=line, field=field)


def check_unique_ids(frames: np.ndarray, ids: np.ndarray, lines, path: str | Path | None, field: str = "id",
                     care: np.ndarray | None = None) -> None:
    """Refuse an id that occurs twice in one frame, naming the second row's line and the frame
    number as in the file (evaluators need one box per id and frame; MOT and KITTI alike).
    ``care``: rows to check (e.g. not KITTI's ``DontCare`` rows, whose id is -1)."""
    frames = np.asarray(frames, np.int64)
    ids = np.asarray(ids, np.int64)
    rows = np.arange(frames.size) if care is None else np.flatnonzero(care)
    if rows.size < 2:
        return
    order = rows[np.lexsort((rows, ids[rows], frames[rows]))]
    same = (np.diff(frames[order]) == 0) & (np.diff(ids[order]) == 0)
    if same.any():
        k = int(np.argmax(same))
        first, second = int(order[k]), int(order[k + 1])
        line = None if lines is None else int(np.asarray(lines)[second])
        where = "" if lines is None else f" (first at line {int(np.asarray(lines)[first])})"
        raise InputError(f"id {int(ids[second])} occurs twice in frame {int(frames[second])}{where}",
                         path=path, line=line, field=field)
