"""FP-SVM training rows and SVM-Union over MOT files read a block of frames at a time (issue 17 case 8).

The in-memory paths (:func:`trackkit.fusion.labels.label_mot`, :func:`~trackkit.fusion.features.context_features`
on whole tables, :func:`~trackkit.fusion.combine.combine`) hold every row of every file read (~90 bytes a
row as a :class:`~trackkit.io.mot.MotTable`, plus the text while parsing). Here the files are validated by
:func:`~trackkit.io.mot.scan_mot` (same errors as :func:`~trackkit.io.mot.read_mot`), then walked together in
blocks of whole frames (:func:`merged_blocks`):

* the only whole-sequence quantities of the features (median height, track length / mean score) come from
  a first streaming pass (:class:`~trackkit.fusion.features.SequenceContextBuilder`), only when the
  configuration uses them;
* the CLEAR labelling carries its matching state between blocks (:class:`StreamLabeler`, the evaluator's
  ``_ClearState``);
* SVM-Union groups each frame's kept boxes with :func:`~trackkit.fusion.combine.combine_stream`; the FP-SVM
  decides each file's rows on the row chunks of one in-memory call
  (:class:`~trackkit.fusion.classifier.DecisionStream`), so no decision value differs in the last bit.

Every result is bit-identical to the in-memory path (tests: ``tests/test_fusion_stream.py``). The
functions return ``None`` when a file cannot be streamed (frames going backwards) or when any check of
the in-memory path fails on the stream: the caller then runs the in-memory path, which raises the error
with its usual message and precedence (as :func:`trackkit.eval.mot.evaluate_mot` does).
"""
from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.mot import MotScan, MotTable, concat_tables, empty_table, iter_mot_frames, merge_frames, scan_mot
from .combine import ResultTable, combine_stream
from .features import FeatureConfig, SequenceContext, SequenceContextBuilder, context_features, feature_names

__all__ = ["BLOCK_FRAMES", "StreamLabeler", "merged_blocks", "sequence_context", "stream_svm_union",
           "stream_training_rows"]

#: frames with rows per block (the IoU / pair / rule arrays of one block are computed in one batch)
BLOCK_FRAMES = 512


def merged_blocks(scans: Sequence[MotScan], block_frames: int = BLOCK_FRAMES
                  ) -> Iterator[tuple[np.ndarray, list[MotTable]]]:
    """Walk scanned (sorted) MOT files together, ``block_frames`` frames with rows (in any file) at a
    time: ``(frames of the block, [the block's rows of each file])``, rows in file order."""
    if block_frames < 1:
        raise InputError(f"block_frames must be >= 1, got {block_frames}", field="block_frames")
    merged = merge_frames([iter_mot_frames(sc.path, sc.kind, sc) for sc in scans],
                          [empty_table(str(sc.path)) for sc in scans])
    while True:
        batch = list(itertools.islice(merged, block_frames))
        if not batch:
            return
        yield (np.array([f for f, _ in batch], np.int64),
               [concat_tables(*(parts[k] for _, parts in batch)) for k in range(len(scans))])


def sequence_context(scan: MotScan, config: FeatureConfig, block_frames: int = BLOCK_FRAMES
                     ) -> SequenceContext | None:
    """The :class:`SequenceContext` of one result file (one streaming pass), None when ``config`` needs none."""
    if not (config.track or config.height == "relative"):
        return None
    builder = SequenceContextBuilder(config)
    for _, (tab,) in merged_blocks([scan], block_frames):
        builder.add(tab.boxes, tab.ids, tab.scores)
    return builder.build()


def _streamable(*scans: MotScan | None) -> bool:
    return all(sc is None or sc.sorted for sc in scans)


def _benchmark(gscan: MotScan) -> str:
    """:func:`trackkit.eval.mot.detect_benchmark` from the scan's class / visibility ranges."""
    return ("MOT17" if gscan.rows and gscan.class_min >= 1 and gscan.class_max <= 13
            and gscan.visibility_min >= 0 and gscan.visibility_max <= 1 else "MOT15")


class StreamLabeler:
    """:func:`~trackkit.fusion.labels.label_mot`'s labels (1 TP, 0 FP, -1 removed by the rules), a block of
    whole frames at a time, frames increasing: the CLEAR state carries over between blocks exactly as in
    :func:`trackkit.eval.mot.iter_matches` (one :class:`~trackkit.eval.mot.ClearMatcher`). Duplicate-id checks run per block (a duplicate is within one
    frame); they raise :class:`InputError` (the caller falls back to the in-memory path for the message)."""

    def __init__(self, benchmark: str, threshold: float = 0.5, min_visibility: float = 0.0) -> None:
        from ..eval.mot import ClearMatcher

        self.benchmark = benchmark
        self.min_visibility = min_visibility
        self.matcher = ClearMatcher(threshold)

    def block(self, gt: MotTable, pred: MotTable) -> np.ndarray:
        """Labels of ``pred``'s rows (both tables: the same whole frames, rows sorted by frame)."""
        from ..eval.mot import _gt_rules
        from ..io.limits import check_unique_ids

        keep_gt, drop_cls = _gt_rules(gt, self.benchmark, self.min_visibility)
        check_unique_ids(pred.frames, pred.ids, pred.lines, pred.path)
        check_unique_ids(gt.frames, gt.ids, gt.lines, gt.path, care=keep_gt)
        drop = drop_cls if drop_cls.any() else None
        frames = np.union1d(gt.frames, pred.frames)
        g_edges = np.searchsorted(gt.frames, np.append(frames, frames[-1] + 1)) if frames.size else []
        p_edges = np.searchsorted(pred.frames, np.append(frames, frames[-1] + 1)) if frames.size else []
        g_split = [np.arange(g_edges[i], g_edges[i + 1]) for i in range(len(frames))]
        p_split = [np.arange(p_edges[i], p_edges[i + 1]) for i in range(len(frames))]
        labels = np.zeros(len(pred), np.int64)
        matched, _, removed = self.matcher.block(gt.boxes, pred.boxes, g_split, p_split, np.asarray(gt.ids, np.int64),
                                                 np.asarray(pred.ids, np.int64), keep_gt, drop)
        labels[matched] = 1
        labels[removed] = -1  # (rows removed by the rules are never matched)
        return labels


def stream_training_rows(pred: str | Path, gt: str | Path, dets: str | Path | None, config: FeatureConfig,
                         threshold: float = 0.5, block_frames: int = BLOCK_FRAMES
                         ) -> tuple[np.ndarray, np.ndarray] | None:
    """``fp-train``'s ``(N, F)`` features and ``(N,)`` labels of one sequence's result rows, equal to
    ``context_features`` + ``label_mot`` on the whole tables, reading the files a block at a time.

    Memory: the output (``8 F + 8`` bytes a row), the sequence context, one block. Files are validated
    first in ``read_mot``'s order (result, detections, gt). None: not streamable or a check failed (run
    the in-memory path)."""
    pscan = scan_mot(pred, "result")
    dscan = scan_mot(dets, "det") if dets is not None else None
    gscan = scan_mot(gt, "gt")
    if not _streamable(pscan, dscan, gscan) or any(sc.rows and sc.frame_min < 1 for sc in (pscan, gscan)):
        return None
    try:
        context = sequence_context(pscan, config, block_frames)
        n_feat = len(feature_names(config, dets is not None))
        X = np.empty((pscan.rows, n_feat))
        y = np.empty(pscan.rows, np.int64)
        labeler = StreamLabeler(_benchmark(gscan), threshold)
        at = 0
        for _, tabs in merged_blocks([pscan, gscan] + ([dscan] if dscan is not None else []), block_frames):
            res, g = tabs[0], tabs[1]
            det = tabs[2] if dscan is not None else None
            k = len(res)
            if k:
                X[at:at + k] = context_features(res.frames, res.boxes, None if det is None else det.frames,
                                                None if det is None else det.boxes, config,
                                                None if det is None else det.scores, res.ids, res.scores,
                                                context=context)
            y[at:at + k] = labeler.block(g, res)
            at += k
    except InputError:
        return None
    return X, y


def stream_svm_union(preds: Sequence[str | Path | MotScan], models: Sequence, dets: Sequence[str | Path | None],
                     iou_threshold: float = 0.5, block_frames: int = BLOCK_FRAMES):
    """SVM-Union (seed ``003`` §4.2, the ``any`` rule of :func:`~trackkit.fusion.combine.svm_union`) of
    result files, read a block of frames at a time.

    ``models``: one :class:`~trackkit.fusion.classifier.FPModel` per file; ``dets``: per file the detection
    file its model needs (None when it uses no detection support); ``preds`` may be :func:`scan_mot` results
    of the files (not scanned again). Returns ``(frames, kept, totals)``: a
    generator of ``(frame, ids, boxes, scores)`` output rows (:func:`combine_stream`'s, the rows and values
    of :func:`combine` with the FP-SVM's keep masks) and two lists filled while it runs (boxes each FP-SVM
    kept, boxes read per file); or None when a file cannot be streamed (frames going backwards).
    Every file is scanned (validated) before the generator is returned.
    """
    scans = [p if isinstance(p, MotScan) else scan_mot(p, "result") for p in preds]
    det_paths = sorted({str(d) for d in dets if d is not None})
    det_scans = {d: scan_mot(d, "det") for d in det_paths}
    if not _streamable(*scans, *det_scans.values()):
        return None
    K = len(scans)
    det_slot = [None if d is None else K + det_paths.index(str(d)) for d in dets]
    kept, totals = [0] * K, [sc.rows for sc in scans]

    def split(fr: np.ndarray, tabs: list[MotTable], masks: list[np.ndarray]
              ) -> Iterator[tuple[int, list[ResultTable]]]:
        parts = []
        for k in range(K):
            sub = tabs[k].subset(np.nonzero(masks[k])[0])
            parts.append((sub, np.searchsorted(sub.frames, np.append(fr, fr[-1] + 1))))
        for i, f in enumerate(fr.tolist()):
            yield f, [ResultTable(t.frames[e[i]:e[i + 1]], t.ids[e[i]:e[i + 1]], t.boxes[e[i]:e[i + 1]],
                                  t.scores[e[i]:e[i + 1]]) for t, e in parts]

    def frames() -> Iterator[tuple[int, list[ResultTable]]]:
        contexts = [sequence_context(sc, m.feature_config, block_frames) for sc, m in zip(scans, models)]
        deciders = [m.decision_stream() for m in models]
        ready: list[list[np.ndarray]] = [[] for _ in range(K)]   # keep masks decided, not yet used
        waiting: list[tuple[np.ndarray, list[MotTable]]] = []    # blocks whose rows are not all decided

        def emit(final: bool) -> Iterator[tuple[int, list[ResultTable]]]:
            while waiting:
                fr, tabs = waiting[0]
                have = [sum(len(m) for m in r) for r in ready]
                if not final and any(have[k] < len(tabs[k]) for k in range(K)):
                    return
                masks = []
                for k in range(K):
                    allk = np.concatenate(ready[k]) if ready[k] else np.zeros(0, bool)
                    masks.append(allk[:len(tabs[k])])
                    ready[k] = [allk[len(tabs[k]):]]
                    kept[k] += int(masks[-1].sum())
                waiting.pop(0)
                yield from split(fr, tabs, masks)

        for fr, tabs in merged_blocks(scans + [det_scans[d] for d in det_paths], block_frames):
            waiting.append((fr, tabs[:K]))
            for k, (model, ctx) in enumerate(zip(models, contexts)):
                res = tabs[k]
                det = tabs[det_slot[k]] if det_slot[k] is not None else None
                if len(res):
                    ready[k].extend(deciders[k].push(model.features(
                        res.frames, res.boxes, None if det is None else det.frames,
                        None if det is None else det.boxes, None if det is None else det.scores, res.ids,
                        res.scores, context=ctx)))
            yield from emit(False)
        for k in range(K):
            ready[k].extend(deciders[k].finish())
        yield from emit(True)

    return combine_stream(frames(), "union", iou_threshold), kept, totals
