"""Run a tracker over a sequence of frames or a detection file."""
from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from .._progress import progress_bar
from ..core import Detections, Tracks
from ..errors import InputError
from ..io.mot import MotTable, iter_frames, read_mot, results_table, write_mot_results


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
    frames = [(f, part.detections()) for f, part in iter_frames(table, None, last_frame)]
    results = list(run_frames(tracker, frames, progress, total=len(frames), desc=Path(det_path).parent.name))
    if out_path is not None:
        write_mot_results(out_path, results)
    return results_table(results, None if out_path is None else str(out_path))
