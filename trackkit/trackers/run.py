"""Run a tracker over a sequence of frames or a detection file."""
from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path

from ..core import Detections, Tracks
from ..io.mot import MotTable, iter_mot_detections, results_table, write_mot_results


def run_frames(tracker, frames: Iterable[tuple[int, Detections]], progress: bool = False,
               total: int | None = None, desc: str | None = None) -> Iterator[tuple[int, Tracks]]:
    """Feed ``(frame, Detections)`` pairs to ``tracker.update``; yield ``(frame, Tracks)``."""
    if progress:
        from tqdm import tqdm

        frames = tqdm(frames, total=total, desc=desc, unit="frame", leave=False)
    for frame, dets in frames:
        yield frame, tracker.update(dets)


def track_mot_file(tracker, det_path: str | Path, out_path: str | Path | None = None,
                   progress: bool = False, last_frame: int | None = None) -> MotTable:
    """Track a MOT detection file from frame 1; optionally write the results atomically.

    The tracker is reset first, so ids start at 1 for every file.
    """
    tracker.reset()
    frames = list(iter_mot_detections(det_path, last=last_frame))
    results = list(run_frames(tracker, frames, progress, total=len(frames), desc=Path(det_path).parent.name))
    if out_path is not None:
        write_mot_results(out_path, results)
    return results_table(results, None if out_path is None else str(out_path))
