"""Run a tracker over a sequence of frames or a detection file."""
from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from .._progress import progress_bar
from ..core import Detections, Tracks
from ..errors import InputError
from ..io.mot import MotTable, format_mot_rows, iter_frames, read_mot, results_table


def run_frames(tracker, frames: Iterable[tuple[int, Detections]], progress: bool | None = None,
               total: int | None = None, desc: str | None = None) -> Iterator[tuple[int, Tracks]]:
    """Feed ``(frame, Detections)`` pairs to ``tracker.update``; yield ``(frame, Tracks)``.

    ``progress``: True / False, or None for a bar only on a terminal (:mod:`trackkit._progress`).
    """
    for frame, dets in progress_bar(frames, progress, total=total, desc=desc):
        yield frame, tracker.update(dets)


def track_mot_file(tracker, det_path: str | Path, out_path: str | Path | None = None,
                   progress: bool | None = None, last_frame: int | None = None) -> MotTable:
    """Track a MOT detection file from frame 1; optionally write the results atomically.

    The tracker is reset first, so ids start at 1 for every file. ``last_frame`` (the sequence
    length, e.g. ``seqLength`` of ``seqinfo.ini``) extends the run with empty frames; a detection
    beyond it is an error naming its line, never dropped (``trackkit eval`` refuses such frames too).
    """
    table = read_mot(det_path, "det")
    if last_frame is not None and len(table) and int(table.frames.max()) > last_frame:
        row = int(np.argmax(table.frames))
        raise InputError(f"detection in frame {int(table.frames[row])} beyond the sequence length {last_frame} "
                         "(seqinfo.ini seqLength)", path=table.path, line=int(table.lines[row]), field="frame")
    tracker.reset()
    lo, hi = table.frame_range
    n_frames = max(0, (hi if last_frame is None else last_frame) - min(1, lo) + 1)
    frames = ((f, part.detections()) for f, part in iter_frames(table, None, last_frame))
    stream = run_frames(tracker, frames, progress, total=n_frames, desc=Path(det_path).parent.name)
    rows = _ResultRows()
    if out_path is None:
        for frame, tracks in stream:
            rows.add(frame, tracks)
        return rows.table(None)
    # streamed: each frame's rows are written as it is tracked (issue 17: memory bounded in frames)
    with atomic_write(out_path) as fh:
        for frame, tracks in stream:
            fh.write(format_mot_rows(frame, tracks))
            rows.add(frame, tracks)
    return rows.table(str(out_path))


class _ResultRows:
    """The reported rows of a run, packed every ``CHUNK`` frames into one ``(n, 8)`` float block
    (frame, id, x1, y1, x2, y2, score, class), so a long run holds a few bytes per row, not a
    :class:`Tracks` object per frame."""

    CHUNK = 1024

    def __init__(self) -> None:
        self._recent: list[tuple[int, Tracks]] = []
        self._blocks: list[np.ndarray] = []

    def add(self, frame: int, tracks: Tracks) -> None:
        if len(tracks):
            self._recent.append((frame, tracks))
            if len(self._recent) >= self.CHUNK:
                self._pack()

    def _pack(self) -> None:
        if self._recent:
            self._blocks.append(np.concatenate([
                np.column_stack([np.full(len(t), f, dtype=np.float64), t.ids, t.boxes, t.scores, t.classes])
                for f, t in self._recent]))
            self._recent = []

    def table(self, path: str | None) -> MotTable:
        self._pack()
        if not self._blocks:
            return results_table([], path)
        a = np.concatenate(self._blocks)
        return MotTable.from_rows(a[:, 0].astype(np.int64), a[:, 1].astype(np.int64), a[:, 2:6], a[:, 6],
                                  a[:, 7].astype(np.int64), path=path)
