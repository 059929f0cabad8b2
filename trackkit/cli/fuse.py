"""``trackkit fuse``: combine several trackers' MOT result files (Union / Intersection / SVM-Union).

Breuers et al., seed ``003_dfee718529244d9b.txt`` §4 and Algorithm 1; see :mod:`trackkit.fusion`.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .._atomic import check_target
from ..core import Tracks
from ..errors import InputError
from ..fusion import METHODS, FPModel, combine
from ..io.mot import read_mot, write_mot_results
from ._args import number


def register(sub) -> None:
    p = sub.add_parser(
        "fuse", help="combine several trackers' results (union, intersection, svm-union)",
        description="Combine MOT result files of several trackers on the same sequence: boxes of different "
                    "trackers with IoU > 0.5 are grouped greedily and averaged; a combined id lives while any "
                    "member keeps its id. svm-union first drops each tracker's boxes its FP-SVM "
                    "(trackkit fp-train) classifies as false positives.")
    p.add_argument("preds", nargs="+", metavar="PRED", help="MOT result files, one per tracker")
    p.add_argument("-o", "--output", required=True, help="output MOT result file")
    p.add_argument("--method", choices=METHODS, default="union",
                   help="combination (default union; svm-union needs --model)")
    p.add_argument("--model", action="append", metavar="M",
                   help="FP-SVM model (.npz from fp-train): once for all trackers or once per PRED, in order")
    p.add_argument("--dets", action="append", metavar="DETS",
                   help="MOT detection file the trackers ran on (once, or once per PRED); needed by models "
                        "trained with detection support")
    p.add_argument("--iou", type=number(float, 0, 1, hi_open=True), default=0.5, help="grouping IoU threshold (default 0.5)")
    p.set_defaults(func=run)


def _per_pred(values: list[str] | None, n: int, what: str) -> list[str | None]:
    if not values:
        return [None] * n
    if len(values) == 1:
        return values * n
    if len(values) != n:
        raise InputError(f"give {what} once or once per PRED ({n}), got {len(values)}", field=f"--{what}")
    return values


def fused_frames(fused, with_support: bool = False):
    """``(frame, Tracks)`` pairs of a :class:`~trackkit.fusion.Fused` result (for the MOT writers)."""
    cuts = np.flatnonzero(np.diff(fused.frames)) + 1
    for s, e in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [len(fused)]])):
        if e <= s:
            continue
        n = e - s
        yield int(fused.frames[s]), Tracks(fused.ids[s:e], fused.boxes[s:e], fused.scores[s:e],
                                           np.zeros(n, np.int64), np.ones(n, np.int8), np.full(n, -1, np.int64))


def _fuse_streamed(args: argparse.Namespace) -> bool:
    """Union / intersection frame by frame (issue 17: memory bounded by ids, not frames); False (nothing
    written) when a file's frames go backwards, for the in-memory path. Every file is validated first."""
    from ..fusion import combine_stream
    from ..io.mot import empty_table, iter_mot_frames, merge_frames, scan_mot

    scans = [scan_mot(p, "result") for p in args.preds]
    if not all(sc.sorted for sc in scans):
        return False
    frames = merge_frames([iter_mot_frames(sc.path, "result", sc) for sc in scans],
                          [empty_table(str(sc.path)) for sc in scans])
    ids_seen: set[int] = set()

    def tracks():
        for f, ids, boxes, scores in combine_stream(frames, args.method, args.iou):
            ids_seen.update(ids.tolist())
            n = len(ids)
            yield f, Tracks(ids, boxes, scores, np.zeros(n, np.int64), np.ones(n, np.int8), np.full(n, -1, np.int64))

    rows = write_mot_results(Path(args.output), tracks())
    print(f"{args.method} of {len(scans)} trackers: {rows} boxes, {len(ids_seen)} ids -> {args.output}")
    return True


def _svm_union_streamed(args: argparse.Namespace, scans: list, models: list[FPModel],
                        det_paths: list[str | None]) -> bool:
    """SVM-Union a block of frames at a time (:func:`trackkit.fusion.stream.stream_svm_union`, issue 17):
    output byte-identical to the in-memory path, memory bounded by one block, ids and (only for models with
    track / relative-height features) per-id sums or one height per row. False (nothing written) when a
    file's frames go backwards, for the in-memory path. Every file is validated before writing starts."""
    from ..fusion.stream import stream_svm_union

    out = stream_svm_union(scans, models, det_paths, args.iou)
    if out is None:
        return False
    rows_iter, kept, totals = out
    ids_seen: set[int] = set()

    def tracks():
        for f, ids, boxes, scores in rows_iter:
            ids_seen.update(ids.tolist())
            n = len(ids)
            yield f, Tracks(ids, boxes, scores, np.zeros(n, np.int64), np.ones(n, np.int8), np.full(n, -1, np.int64))

    rows = write_mot_results(Path(args.output), tracks())
    for k, path in enumerate(args.preds):
        print(f"{path}: FP-SVM keeps {kept[k]} of {totals[k]} boxes")
    print(f"{args.method} of {len(args.preds)} trackers: {rows} boxes, {len(ids_seen)} ids -> {args.output}")
    return True


def _load_svm_models(args: argparse.Namespace, n: int) -> tuple[list[FPModel], list[str | None]]:
    """The FP-SVM of each PRED and the detection file each needs (None: no detection support)."""
    if not args.model:
        raise InputError("svm-union needs --model (train one per tracker with trackkit fp-train)", field="--model")
    models = [FPModel.load(m) for m in _per_pred(args.model, n, "model")]
    dets = _per_pred(args.dets, n, "dets")
    for k, (model, dpath) in enumerate(zip(models, dets)):
        if model.uses_support and dpath is None:
            raise InputError(f"model {args.model[min(k, len(args.model) - 1)]} uses detection support: "
                             "pass --dets", field="--dets")
    return models, [d if m.uses_support else None for m, d in zip(models, dets)]


def run(args: argparse.Namespace) -> int:
    if not 0.0 <= args.iou < 1.0:
        raise InputError(f"--iou must be in [0, 1), got {args.iou}", field="--iou")
    check_target(args.output)  # a bad -o fails before any reading
    if args.method != "svm-union" and not args.model and _fuse_streamed(args):
        return 0
    if args.method == "svm-union":
        # the in-memory path's order of checks: every PRED read, then the models, then their --dets
        from ..io.mot import scan_mot

        scans = [scan_mot(p, "result") for p in args.preds]
        models, det_paths = _load_svm_models(args, len(args.preds))
        if _svm_union_streamed(args, scans, models, det_paths):
            return 0
    preds = [read_mot(p, "result") for p in args.preds]
    n = len(preds)
    keep = None
    if args.method == "svm-union":
        det_cache: dict[str, object] = {}
        keep = []
        for k, (res, model, dpath) in enumerate(zip(preds, models, det_paths)):
            det = None
            if dpath is not None:
                det = det_cache.get(dpath) or read_mot(dpath, "det")
                det_cache[dpath] = det
            feats = model.features(res.frames, res.boxes, None if det is None else det.frames,
                                   None if det is None else det.boxes, None if det is None else det.scores,
                                   res.ids, res.scores)
            keep.append(model.keep(feats))
            print(f"{args.preds[k]}: FP-SVM keeps {int(keep[-1].sum())} of {len(res)} boxes")
    elif args.model:
        raise InputError(f"--model is only used by svm-union, not {args.method}", field="--model")
    fused = combine(preds, args.method, keep=keep, iou_threshold=args.iou)
    rows = write_mot_results(Path(args.output), fused_frames(fused))
    print(f"{args.method} of {n} trackers: {rows} boxes, {len(np.unique(fused.ids))} ids -> {args.output}")
    return 0
