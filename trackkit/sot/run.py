"""One-pass 3D SOT runs on KITTI tracking data (seed ``001_f8dfbac51ce42990.txt`` §IV, §IV-A).

The usual 3D SOT protocol on KITTI tracking (SC3D / P2B, the seed's Table I): every ground-truth
tracklet of a class (:func:`trackkit.io.sot.tracklets_from_root`) is one one-pass run, initialised
from its first ground-truth box, candidates from ``ROOT/pointrcnn_<Class>/SEQ.txt``; Success /
Precision (:func:`trackkit.eval.sot.evaluate_ope`) pool the frames of all tracklets of the class.
With ``shake='strong'`` ground truth and candidates of each tracklet go through the same sensor
shake (:mod:`trackkit.datasets.shake`, seed ``derive_seed(seed, seq, class, track_id)``) and the run
is scored against the shaken ground truth (what the shaken sensor reports is the reference).
"""
from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .._progress import progress_bar
from ..core import Detections
from ..datasets.shake import ShakeConfig, derive_seed, shake_sequence
from ..errors import InputError
from ..eval.sot import OPEResult, evaluate_ope
from ..io.sot import Tracklet, load_candidates, tracklet_candidates, tracklets_from_root
from .selector import ProposalSelector, selector_training_data
from .tracker import SingleObjectTracker3D, SOTConfig

log = logging.getLogger(__name__)

__all__ = ["SOTRun", "evaluate_runs", "fit_selector", "run_kitti_sot", "track_tracklet"]


@dataclass
class SOTRun:
    """A one-pass run: ``frames (T,)``, ``boxes (T, 7)`` (fill-ins applied), ``responses (T,)``,
    ``states (T,)`` (state words, see :class:`~trackkit.sot.tracker.SOTState`)."""

    frames: np.ndarray
    boxes: np.ndarray
    responses: np.ndarray
    states: list[str]
    seconds: float = 0.0

    def __len__(self) -> int:
        return int(self.frames.shape[0])


def track_tracklet(tracker_or_config: SingleObjectTracker3D | SOTConfig, first_box: np.ndarray,
                   candidates: Sequence[Detections], frames: Sequence[int] | np.ndarray | None = None,
                   selector: ProposalSelector | None = None) -> SOTRun:
    """Run one tracklet: ``init(first_box, frames[0])`` then ``update`` on ``candidates[1:]``.

    ``candidates[k]`` belongs to ``frames[k]`` (``candidates[0]``, the initialisation frame, is not
    used). Fill-in boxes of a recovery overwrite the outputs of the frames they cover.
    """
    if first_box is None:
        raise InputError("tracklet has no first box to initialise from", field="box3d")
    n = len(candidates)
    fr = np.arange(n, dtype=np.int64) if frames is None else np.asarray(frames, dtype=np.int64).reshape(-1)
    if len(fr) != n or n == 0:
        raise InputError(f"{len(fr)} frames for {n} candidate frames (need >= 1)", field="frames")
    trk = tracker_or_config if isinstance(tracker_or_config, SingleObjectTracker3D) else \
        SingleObjectTracker3D(tracker_or_config, selector)
    t0 = time.perf_counter()
    boxes = np.empty((n, 7))
    resp = np.empty(n)
    states: list[str] = [""] * n
    pos = {int(f): k for k, f in enumerate(fr.tolist())}
    res = trk.init(first_box, int(fr[0]))
    boxes[0], resp[0], states[0] = res.box3d, res.response, res.state.value
    for k in range(1, n):
        res = trk.update(candidates[k], int(fr[k]))
        boxes[k], resp[k], states[k] = res.box3d, res.response, res.state.value
        for f, b in res.filled:
            j = pos.get(int(f))
            if j is not None:
                boxes[j] = b
                states[j] = "filled"
    return SOTRun(fr, boxes, resp, states, time.perf_counter() - t0)


def _shaken(tracklet: Tracklet, cands: list[Detections], shake: ShakeConfig, seed: int):
    if shake.is_none:
        return tracklet.boxes, cands
    s = derive_seed(seed, tracklet.seq, tracklet.class_name, tracklet.track_id)
    return shake_sequence(tracklet.boxes, cands, shake, s)


def iter_kitti_tracklets(root: str | Path, seqs: Iterable[str], classes: Iterable[str], shake: str = "none",
                         seed: int = 0):
    """``(tracklet, gt (T, 7), candidates)`` of every tracklet, shaken when ``shake='strong'``."""
    level = ShakeConfig.level(shake) if isinstance(shake, str) else shake
    classes = list(classes)
    for seq in seqs:
        for cls in classes:
            tls = tracklets_from_root(root, [seq], [cls])
            if not tls:
                continue
            src = load_candidates(root, seq, cls)
            for tl in tls:
                if len(tl) == 0:
                    raise InputError(f"tracklet {tl.name} has no first box", path=tl.path, field="frame")
                bad = ~np.isfinite(tl.boxes).all(axis=1)
                if bad.any():
                    k = int(np.flatnonzero(bad)[0])
                    ln = None if tl.lines is None else int(tl.lines[k])
                    raise InputError(f"tracklet {tl.name}: non-finite box in frame {int(tl.frames[k])}",
                                     path=tl.path, line=ln, field="box3d")
                gt, cands = _shaken(tl, tracklet_candidates(src, tl), level, seed)
                yield tl, np.asarray(gt), cands


def run_kitti_sot(root: str | Path, seqs: Iterable[str], classes: Iterable[str], shake: str = "none",
                  config: SOTConfig | None = None, selector: ProposalSelector | dict | None = None,
                  seed: int = 0, progress: bool | None = None) -> list[dict]:
    """One-pass runs of every ground-truth tracklet; one dict per tracklet::

        {seq, class, track_id, frames (T,), gt (T, 7), pred (T, 7), responses (T,), states (T,), seconds}

    ``config``: ``None`` -> ``SOTConfig.kitti(class)`` per class; a config's ``class_name`` is
    replaced by each tracklet's class. ``selector``: one for all classes or ``{class: selector}``.
    ``gt`` is the (shaken) ground truth the run is scored against (:func:`evaluate_runs`).
    ``progress``: a bar over tracklets (None: only on a terminal, :mod:`trackkit._progress`).
    """
    out: list[dict] = []
    for tl, gt, cands in progress_bar(iter_kitti_tracklets(root, seqs, classes, shake, seed), progress,
                                      desc="tracklets", unit="tracklet"):
        cfg = SOTConfig.kitti(tl.class_name) if config is None else replace(config, class_name=tl.class_name)
        sel = selector.get(tl.class_name) if isinstance(selector, dict) else selector
        run = track_tracklet(SingleObjectTracker3D(cfg, sel), gt[0], cands, tl.frames)
        out.append({"seq": tl.seq, "class": tl.class_name, "track_id": tl.track_id, "frames": tl.frames.copy(),
                    "gt": gt, "pred": run.boxes, "responses": run.responses, "states": run.states,
                    "seconds": run.seconds})
        log.debug("%s: %d frames, %.1f ms", tl.name, len(tl), run.seconds * 1e3)
    return out


def evaluate_runs(runs: Sequence[dict], class_name: str | None = None, skip_first: bool = True) -> OPEResult:
    """OPE over the runs (of one class, if given), frames pooled. The initialisation frame (given,
    not tracked) is skipped by default, as in SC3D / P2B's evaluation."""
    sel = [r for r in runs if class_name is None or r["class"] == class_name]
    return evaluate_ope([r["gt"] for r in sel], [r["pred"] for r in sel], skip_first=skip_first)


def fit_selector(root: str | Path, train_seqs: Iterable[str], classes: Iterable[str],
                 config: SOTConfig | None = None, shakes: Sequence[str] = ("none", "strong"), seed: int = 0,
                 **fit_kw) -> ProposalSelector:
    """Fit the step-5 MLP on the tracklets of ``train_seqs`` (features logged by the tracker itself,
    see :func:`~trackkit.sot.selector.selector_training_data`)."""
    X, y = selector_training_data(root, train_seqs, classes, config=config, shakes=shakes, seed=seed)
    return ProposalSelector.fit(X, y, seed=seed, **fit_kw)
