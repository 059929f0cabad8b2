"""One-pass evaluation of folders of SOT result files (``trackkit eval --format sot``).

``GTDIR`` and ``PREDDIR`` hold ``SEQ_CLASS_TID.txt`` files (:mod:`trackkit.io.sot`; ground truth as
written by ``trackkit sot --write-gt``). Files are matched by name: every ground-truth tracklet
needs a prediction file of the same name (else an :class:`~trackkit.errors.InputError` naming the
missing file); prediction files without ground truth are ignored (reported as ``unmatched``).
Within a tracklet, frames are matched by number: a ground-truth frame the prediction has no row
for counts as "no output" (IoU 0, error infinite, :func:`trackkit.eval.sot.frame_scores`) and is
counted in ``missing``; prediction rows for other frames are ignored. Scores are
:func:`trackkit.eval.sot.evaluate_ope` with frames pooled over the tracklets of a class (the
SC3D / P2B convention) and over all tracklets for ``combined``.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.sot import SOTTrack, parse_tracklet_name, read_sot_dir, read_sot_file, tracklet_file_name
from .sot import evaluate_ope

__all__ = ["align_prediction", "evaluate_sot_dirs"]


def align_prediction(gt: SOTTrack, pred: SOTTrack) -> tuple[np.ndarray, int]:
    """``(T, 7)`` predicted boxes at the ground-truth frames (NaN rows where missing), and the count missing."""
    out = np.full((len(gt), 7), np.nan)
    pos = np.searchsorted(pred.frames, gt.frames)
    pos_c = np.minimum(pos, max(len(pred) - 1, 0))
    hit = (pos < len(pred)) & (pred.frames[pos_c] == gt.frames) if len(pred) else np.zeros(len(gt), bool)
    out[hit] = pred.boxes[pos_c[hit]]
    return out, int((~hit).sum())


def evaluate_sot_dirs(gt_dir: str | Path, pred_dir: str | Path, classes: Sequence[str] | None = None,
                      seqs: Sequence[str] | None = None, skip_first: bool = True) -> dict:
    """``{"classes": {CLASS: row}, "combined": row, "tracklets": {NAME: row}, "unmatched": [names]}``.

    A row is ``{"Success", "Precision", "frames", "tracklets", "missing"}`` (percent).
    """
    gts = read_sot_dir(gt_dir, classes, seqs)
    if not gts:
        raise InputError("no ground-truth SEQ_CLASS_TID.txt files" + (" of the selected classes / sequences"
                                                                     if classes or seqs else ""), path=gt_dir)
    pred_dir = Path(pred_dir)
    if not pred_dir.is_dir():
        raise InputError("not a folder of SEQ_CLASS_TID.txt files", path=pred_dir)
    per_class: dict[str, tuple[list, list, int]] = {}
    tracklets: dict[str, dict] = {}
    all_g, all_p, all_missing = [], [], 0
    for key in sorted(gts):
        name = tracklet_file_name(*key)
        path = pred_dir / name
        if not path.is_file():
            raise InputError(f"no prediction for ground-truth tracklet {name} ({Path(gt_dir) / name})", path=path)
        g = gts[key]
        boxes, missing = align_prediction(g, read_sot_file(path))
        gl, pl, m = per_class.setdefault(key[1], ([], [], 0))
        gl.append(g.boxes)
        pl.append(boxes)
        per_class[key[1]] = (gl, pl, m + missing)
        all_g.append(g.boxes)
        all_p.append(boxes)
        all_missing += missing
        tracklets[name[:-4]] = _row(evaluate_ope(g.boxes, boxes, skip_first=skip_first), 1, missing)
    out = {"classes": {c: _row(evaluate_ope(gl, pl, skip_first=skip_first), len(gl), m)
                       for c, (gl, pl, m) in sorted(per_class.items())},
           "combined": _row(evaluate_ope(all_g, all_p, skip_first=skip_first), len(all_g), all_missing),
           "tracklets": tracklets}
    names = {tracklet_file_name(*k) for k in gts}
    out["unmatched"] = sorted(p.name for p in pred_dir.glob("*.txt") if p.name not in names
                              and (classes is None or _cls(p.name) in classes)
                              and (seqs is None or p.name.partition("_")[0] in seqs))
    return out


def _cls(name: str) -> str:
    try:
        return parse_tracklet_name(name)[1]
    except InputError:
        return ""


def _row(res, tracklets: int, missing: int) -> dict:
    return {"Success": res.success, "Precision": res.precision, "frames": int(res.overlaps.size),
            "tracklets": int(tracklets), "missing": int(missing)}
