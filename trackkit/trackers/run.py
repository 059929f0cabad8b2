"""Run a tracker over a sequence of frames or a detection file."""
from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from .._progress import progress_bar
from ..core import Detections, Tracks
from ..io.mot import (
    MotScan,
    MotTable,
    check_mot_scan,
    empty_table,
    fill_frames,
    format_mot_rows,
    iter_mot_frames,
    results_table,
    scan_mot,
)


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
    The detections are streamed (:func:`track_mot_stream`); the returned table of every result row
    is the one thing here that grows with the stream (use :func:`track_mot_stream` to avoid it).
    """
    rows = _ResultRows()
    track_mot_stream(tracker, det_path, out_path, progress, last_frame, on_frame=rows.add)
    return rows.table(None if out_path is None else str(out_path))


@dataclass(frozen=True)
class TrackRun:
    """Summary of one :func:`track_mot_stream` run."""

    rows: int        # result rows written
    tracks: int      # distinct track ids
    frames: int      # frames fed to the tracker (empty ones included)
    scan: MotScan    # what the validating pass found in the detection file


def track_mot_stream(tracker, det_path: str | Path, out_path: str | Path | None = None,
                     progress: bool | None = None, last_frame: int | None = None,
                     on_frame: Callable[[int, Tracks], None] | None = None,
                     scan: MotScan | None = None) -> TrackRun:
    """:func:`track_mot_file` in memory bounded by the number of frames (issue 17).

    One validating pass (:func:`~trackkit.io.mot.scan_mot`: every input error, with file:line, before
    any output), then the detections are streamed frame by frame (:func:`~trackkit.io.mot.iter_mot_frames`;
    a file whose frame numbers go backwards is read whole instead) and each frame's result rows are
    written as they are tracked. ``on_frame(frame, tracks)`` sees every frame's output. ``scan``: the
    file's :func:`~trackkit.io.mot.scan_mot` when the caller already took it (and checked it with
    :func:`~trackkit.io.mot.check_mot_scan`); the file is then not scanned again.
    """
    if scan is None:
        scan = scan_mot(det_path, "det")
        check_mot_scan(scan, last_frame)
    tracker.reset()
    lo, hi = scan.frame_range
    first, last = min(1, lo), (hi if last_frame is None else last_frame)
    frames = ((f, part.detections()) for f, part in
              fill_frames(iter_mot_frames(scan.path, "det", scan), first, last, empty_table(str(scan.path))))
    stream = run_frames(tracker, frames, progress, total=max(0, last - first + 1),
                        desc=Path(det_path).parent.name)
    n_rows, ids, n_frames = 0, set(), 0

    def consume(write: Callable[[str], object] | None) -> None:
        nonlocal n_rows, n_frames
        for frame, tracks in stream:
            if write is not None:
                write(format_mot_rows(frame, tracks))
            if on_frame is not None:
                on_frame(frame, tracks)
            n_rows += len(tracks)
            ids.update(tracks.ids.tolist())
            n_frames += 1

    if out_path is None:
        consume(None)
    else:
        # streamed: each frame's rows are written as it is tracked
        with atomic_write(out_path) as fh:
            consume(fh.write)
    return TrackRun(n_rows, len(ids), n_frames, scan)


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
