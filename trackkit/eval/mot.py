"""MOTChallenge dataset rules: turn gt / result tables into per-frame evaluation input.

The rules are those of TrackEval's ``MotChallenge2DBox`` (the official MOTChallenge evaluator):

* MOT15: every gt row whose confidence/flag column (7th) truncates to 0 is ignored; the class
  column carries no meaning (MOT15 gt has ``-1`` or 3D coordinates there); no distractor handling.
* MOT16 / MOT17 / MOT20: in every frame, predictions are matched to *all* gt boxes (Hungarian on
  IoU, pairs below 0.5 never match); predictions matched to a distractor gt box (person on vehicle,
  static person, distractor, reflection; MOT20 also non-MOT vehicle) are removed. Then only
  pedestrian (class 1) gt rows with a non-zero flag are kept.
* ``min_visibility`` (default 0, the official setting) additionally treats gt boxes whose
  visibility is below it like distractors: predictions on them are removed, the gt rows dropped.

Frames are 1-based as in the files; the sequence spans frame 1 .. ``num_frames`` (default: the
last frame present in either file). Each prediction row keeps its table row index so callers can
label their own outputs (:func:`match_predictions`).
"""
from __future__ import annotations

import itertools
import logging
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..errors import InputError
from ..io.limits import check_unique_ids
from . import engine

log = logging.getLogger(__name__)

_EPS = np.finfo("float").eps
BENCHMARKS = ("MOT15", "MOT16", "MOT17", "MOT20")
PEDESTRIAN = 1
DISTRACTORS = {"MOT16": (2, 7, 8, 12), "MOT17": (2, 7, 8, 12), "MOT20": (2, 6, 7, 8, 12)}


def pair_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of ``xyxy`` box pairs ``a[k], b[k]`` with TrackEval's arithmetic and conventions
    (zero-area boxes overlap nothing), so threshold decisions are bit-identical to it."""
    iw = np.maximum(np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0]), 0)
    ih = np.maximum(np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1]), 0)
    inter = iw * ih
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a + area_b - inter
    inter[(area_a <= _EPS) | (area_b <= _EPS) | (union <= _EPS)] = 0
    union[union <= _EPS] = 1
    return inter / union


def box_iou(gt: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """``(len(gt), len(pred))`` IoU of ``xyxy`` boxes (see :func:`pair_iou`)."""
    gt = np.asarray(gt, np.float64).reshape(-1, 4)
    pred = np.asarray(pred, np.float64).reshape(-1, 4)
    i, j = np.divmod(np.arange(len(gt) * len(pred)), max(len(pred), 1))
    return pair_iou(gt[i], pred[j]).reshape(len(gt), len(pred))


def frame_ious(g_boxes: np.ndarray, p_boxes: np.ndarray, g_split: list, p_split: list) -> list[np.ndarray]:
    """IoU matrix of every frame, all same-frame pairs computed in one batch."""
    empty = np.zeros(0, np.int64)
    i = np.concatenate([np.repeat(g, len(p)) for g, p in zip(g_split, p_split)] + [empty])
    j = np.concatenate([np.tile(p, len(g)) for g, p in zip(g_split, p_split)] + [empty])
    val = pair_iou(g_boxes[i], p_boxes[j])
    ends = np.cumsum([len(g) * len(p) for g, p in zip(g_split, p_split)])
    return [v.reshape(len(g), len(p)) for v, g, p in zip(np.split(val, ends[:-1]), g_split, p_split)]


@dataclass
class MotSequence:
    """Per-frame evaluation input for one MOT sequence, plus the prediction row of every column."""

    data: engine.SequenceData
    pred_rows: list[np.ndarray]       # table row index of each remaining prediction, per frame
    removed_rows: np.ndarray          # prediction rows removed by the distractor rule
    frames: np.ndarray                # the frame number of each entry (1 .. num_frames)


def assemble_sequence(frames: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
                      removed: list[np.ndarray], frame_numbers: np.ndarray, name: str = "") -> MotSequence:
    """The :class:`MotSequence` of per-frame ``(gt_ids, pred_ids, similarity, pred_rows)`` after a
    dataset's rules, with ``removed`` the prediction rows those rules dropped (shared by adapters)."""
    data = engine.prepare_sequence([f[0] for f in frames], [f[1] for f in frames], [f[2] for f in frames],
                                   name=name)
    rem = np.sort(np.concatenate(removed)) if removed else np.zeros(0, np.int64)
    return MotSequence(data, [f[3] for f in frames], rem, frame_numbers)


def _split(frames: np.ndarray, n: int) -> list[np.ndarray]:
    """Row indices of each frame 1..n (stable)."""
    order = np.argsort(frames, kind="stable")
    f = frames[order]
    edges = np.searchsorted(f, np.arange(1, n + 2))
    return [order[edges[i]:edges[i + 1]] for i in range(n)]


def detect_benchmark(gt: Any) -> str:
    """``MOT17`` rules when every gt row has a class id in 1..13 and a visibility in [0, 1], else ``MOT15``."""
    classes = np.asarray(gt.classes)
    vis = np.asarray(gt.visibility)
    if classes.size and np.all((classes >= 1) & (classes <= 13)) and np.all((vis >= 0) & (vis <= 1)):
        return "MOT17"
    return "MOT15"


@dataclass
class _Rows:
    """Validated gt / prediction arrays of one sequence and its dataset rules (:func:`_checked_rows`)."""

    benchmark: str
    num_frames: int
    g_frames: np.ndarray
    p_frames: np.ndarray
    g_boxes: np.ndarray
    p_boxes: np.ndarray
    g_ids: np.ndarray
    p_ids: np.ndarray
    keep_gt: np.ndarray
    drop_cls: np.ndarray


def _checked_rows(gt: Any, pred: Any, benchmark: str, num_frames: int | None, min_visibility: float) -> _Rows:
    """Every whole-table check of :func:`mot_sequence` (benchmark, 1-based frames, sequence length,
    duplicate ids), in its order, and the gt rules; shared with :func:`iter_matches`."""
    if benchmark == "auto":
        benchmark = detect_benchmark(gt)
    benchmark = benchmark.upper()
    if benchmark not in BENCHMARKS:
        raise InputError(f"unknown benchmark {benchmark!r} (choose from {', '.join(BENCHMARKS)})",
                         field="benchmark")
    g_frames = np.asarray(gt.frames, np.int64)
    p_frames = np.asarray(pred.frames, np.int64)
    for tab, fr in ((gt, g_frames), (pred, p_frames)):
        if fr.size and fr.min() < 1:
            row = int(np.argmin(fr))
            raise InputError(f"frame {fr[row]} < 1 (MOT frames are 1-based)", path=getattr(tab, "path", None),
                             line=_line(tab, row), field="frame")
    check_unique_ids(p_frames, pred.ids, getattr(pred, "lines", None), getattr(pred, "path", None) or "<pred>")
    if num_frames is None:
        num_frames = int(max(g_frames.max(initial=0), p_frames.max(initial=0)))
    else:
        for tab, fr in ((gt, g_frames), (pred, p_frames)):
            if fr.size and fr.max() > num_frames:
                row = int(np.argmax(fr))
                raise InputError(f"frame {fr[row]} beyond the sequence length {num_frames}",
                                 path=getattr(tab, "path", None), line=_line(tab, row), field="frame")
    g_ids = np.asarray(gt.ids, np.int64)
    keep_gt, drop_cls = _gt_rules(gt, benchmark, min_visibility)
    # scored gt rows only: TrackEval checks ids after its preprocessing (ignored rows may repeat)
    check_unique_ids(g_frames, g_ids, getattr(gt, "lines", None), getattr(gt, "path", None) or "<gt>", care=keep_gt)
    return _Rows(benchmark, num_frames, g_frames, p_frames, np.asarray(gt.boxes, np.float64).reshape(-1, 4),
                 np.asarray(pred.boxes, np.float64).reshape(-1, 4), g_ids, np.asarray(pred.ids, np.int64),
                 keep_gt, drop_cls)


def mot_sequence(gt: Any, pred: Any, benchmark: str = "auto", num_frames: int | None = None,
                 min_visibility: float = 0.0, name: str = "") -> MotSequence:
    """Apply the MOTChallenge rules to gt / prediction tables (``trackkit.io.mot.MotTable`` or any
    object with ``frames, ids, boxes (xyxy), scores, classes, visibility`` arrays)."""
    r = _checked_rows(gt, pred, benchmark, num_frames, min_visibility)
    num_frames = r.num_frames
    use_distractors = bool(r.drop_cls.any())
    g_split, p_split = _split(r.g_frames, num_frames), _split(r.p_frames, num_frames)
    out, removed = [], []
    for gr, pr, sim in zip(g_split, p_split, frame_ious(r.g_boxes, r.p_boxes, g_split, p_split)):
        frame, gone = _frame_rules(gr, pr, sim, r.g_ids, r.p_ids, r.keep_gt,
                                   r.drop_cls if use_distractors else None)
        if gone.size:
            removed.append(gone)
        out.append(frame)
    return assemble_sequence(out, removed, np.arange(1, num_frames + 1), name)


def iter_matches(gt: Any, pred: Any, threshold: float = 0.5, benchmark: str = "auto",
                 num_frames: int | None = None, min_visibility: float = 0.0, block_frames: int = 512
                 ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The CLEAR matching of :func:`match_predictions`, ``block_frames`` frames with rows at a time:
    per block ``(matched prediction rows, their raw gt ids, prediction rows removed by the rules)``.

    Same checks and errors as :func:`mot_sequence`; the IoU and rule arrays of one block are computed
    in one batch (:func:`frame_ious`) and the matching state carries over between blocks
    (:class:`engine._ClearState`, the one the evaluator uses), so the matches are exactly the
    in-memory ones while the per-frame lists never span the whole sequence (issue 17). Frames without
    rows are skipped: they change no matching state.
    """
    if block_frames < 1:
        raise InputError(f"block_frames must be >= 1, got {block_frames}", field="block_frames")
    r = _checked_rows(gt, pred, benchmark, num_frames, min_visibility)
    drop_cls = r.drop_cls if r.drop_cls.any() else None
    g_order = np.argsort(r.g_frames, kind="stable")
    p_order = np.argsort(r.p_frames, kind="stable")
    g_sorted, p_sorted = r.g_frames[g_order], r.p_frames[p_order]
    frames = np.union1d(g_sorted, p_sorted)
    matcher = ClearMatcher(threshold)
    for b in range(0, len(frames), block_frames):
        fr = frames[b:b + block_frames]
        g_edges = np.searchsorted(g_sorted, np.append(fr, fr[-1] + 1))
        p_edges = np.searchsorted(p_sorted, np.append(fr, fr[-1] + 1))
        g_split = [g_order[g_edges[i]:g_edges[i + 1]] for i in range(len(fr))]
        p_split = [p_order[p_edges[i]:p_edges[i + 1]] for i in range(len(fr))]
        yield matcher.block(r.g_boxes, r.p_boxes, g_split, p_split, r.g_ids, r.p_ids, r.keep_gt, drop_cls)


class ClearMatcher:
    """The evaluator's CLEAR matching (:class:`engine._ClearState`) carried over consecutive blocks of
    whole frames, frames increasing: the matches equal one pass over the whole sequence. Used by
    :func:`iter_matches` and the streaming FP-SVM labeller (:mod:`trackkit.fusion.stream`)."""

    def __init__(self, threshold: float = 0.5) -> None:
        self.state = engine._ClearState(threshold)
        self.glab, self.plab = engine._Labels(), engine._Labels()

    def block(self, g_boxes: np.ndarray, p_boxes: np.ndarray, g_split: Sequence[np.ndarray],
              p_split: Sequence[np.ndarray], g_ids: np.ndarray, p_ids: np.ndarray, keep_gt: np.ndarray,
              drop_cls: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One block's frames (rows of each frame in ``g_split`` / ``p_split``): ``(matched prediction rows,
        their raw gt ids, prediction rows removed by the rules)``; ``drop_cls`` None when no distractors."""
        state, glab, plab = self.state, self.glab, self.plab
        rows, gids, gone = [], [], []
        for gr, pr, sim in zip(g_split, p_split, frame_ious(g_boxes, p_boxes, g_split, p_split)):
            (gi, pi, sm, prow), removed = _frame_rules(gr, pr, sim, g_ids, p_ids, keep_gt, drop_cls)
            if removed.size:
                gone.append(removed)
            state.grow(len(glab.index) + len(gi))
            m = state.frame(glab(gi), plab(pi), np.clip(sm, 0.0, 1.0))
            if m is not None:
                rows.append(prow[m[1]])
                gids.append(gi[m[0]])
        empty = np.zeros(0, np.int64)
        return np.concatenate(rows + [empty]), np.concatenate(gids + [empty]), np.concatenate(gone + [empty])


def _gt_rules(gt: Any, benchmark: str, min_visibility: float) -> tuple[np.ndarray, np.ndarray]:
    """Per gt row: scored (``keep_gt``) and distractor (``drop_cls``) under ``benchmark``'s rules."""
    g_ids = np.asarray(gt.ids, np.int64)
    flag = np.asarray(gt.scores, np.float64).astype(np.int64)        # TrackEval: int(conf) == 0 -> ignored
    g_cls = np.asarray(gt.classes, np.int64)
    vis = getattr(gt, "visibility", None)
    vis = np.ones(len(g_ids)) if vis is None else np.asarray(vis, np.float64)
    low_vis = vis < min_visibility if min_visibility > 0 else np.zeros(len(g_ids), bool)
    if benchmark == "MOT15":
        return (flag != 0) & ~low_vis, np.zeros(len(g_ids), bool)
    return ((flag != 0) & (g_cls == PEDESTRIAN) & ~low_vis), (np.isin(g_cls, DISTRACTORS[benchmark]) | low_vis)


def _frame_rules(gr: np.ndarray, pr: np.ndarray, sim: np.ndarray, g_ids: np.ndarray, p_ids: np.ndarray,
                 keep_gt: np.ndarray, drop_cls: np.ndarray | None):
    """One frame after the rules: ``((gt_ids, pred_ids, similarity, pred_rows), removed_pred_rows)``;
    ``gr`` / ``pr`` index the frame's gt / prediction rows, ``drop_cls=None``: no distractors at all."""
    gone_rows = np.zeros(0, np.int64)
    if drop_cls is not None and len(gr) and len(pr) and drop_cls[gr].any():
        m = sim.copy()
        m[m < 0.5 - _EPS] = 0
        rows, cols = linear_sum_assignment(-m)
        ok = m[rows, cols] > _EPS
        gone = cols[ok][drop_cls[gr[rows[ok]]]]
        if gone.size:
            gone_rows = pr[gone]
            keep = np.ones(len(pr), bool)
            keep[gone] = False
            pr, sim = pr[keep], sim[:, keep]
    kg = keep_gt[gr]
    return (g_ids[gr[kg]], p_ids[pr], sim[kg], pr), gone_rows


def _line(table: Any, row: int) -> int | None:
    lines = getattr(table, "lines", None)
    return None if lines is None or len(lines) <= row else int(lines[row])


def read_table(path: str | Path, kind: str):
    """Read a MOT file with ``trackkit.io.mot.read_mot`` (strict; errors name file, line, field)."""
    from ..io.mot import read_mot

    return read_mot(path, kind=kind)


@dataclass
class PredictionLabels:
    """Per prediction row of a result table: CLEAR TP (matched at the threshold) or not."""

    is_tp: np.ndarray          # (N,) bool
    ignored: np.ndarray        # (N,) bool: removed by the distractor / visibility rule (neither TP nor FP)
    gt_id: np.ndarray          # (N,) int64: original gt id of the match, -1 if none


def match_predictions(gt: Any, pred: Any, threshold: float = 0.5, benchmark: str = "auto",
                      num_frames: int | None = None, min_visibility: float = 0.0) -> PredictionLabels:
    """Label every prediction row by the CLEAR matching: TP, FP, or ignored (distractor).

    ``gt`` / ``pred`` are tables or paths. The matching is exactly the one that produces MOTA.
    """
    if isinstance(gt, (str, Path)):
        gt = read_table(gt, "gt")
    if isinstance(pred, (str, Path)):
        pred = read_table(pred, "result")
    n = len(np.asarray(pred.ids))
    is_tp = np.zeros(n, bool)
    gt_id = np.full(n, -1, np.int64)
    ignored = np.zeros(n, bool)
    for rows, gids, removed in iter_matches(gt, pred, threshold, benchmark, num_frames, min_visibility):
        is_tp[rows] = True
        gt_id[rows] = gids
        ignored[removed] = True
    return PredictionLabels(is_tp, ignored, gt_id)


def _as_table(value: Any, kind: str, what: str) -> Any:
    """Plain ``(N, 6..10)`` arrays / lists of MOT rows become tables; tables pass through."""
    from ..io.mot import mot_table

    if isinstance(value, (np.ndarray, list, tuple)):
        return mot_table(value, kind, name=f"<{what} array>")
    if not all(hasattr(value, a) for a in ("frames", "ids", "boxes", "scores")):
        raise InputError(f"expected a path, a MOT table or an (N, 6..10) array of MOT rows, "
                         f"got {type(value).__name__}", field=what)
    return value


def evaluate_sequence(gt: Any, pred: Any, similarity: str = "iou", metrics: str | Iterable[str] =
                      engine.METRIC_FAMILIES, threshold: float = 0.5, benchmark: str = "auto",
                      num_frames: int | None = None, min_visibility: float = 0.0, raw: bool = False,
                      name: str = "") -> dict:
    """Evaluate one MOT sequence given gt / result tables, paths, or ``(N, 6..10)`` arrays of MOT rows.

    Returns the devkit-named summary in percent, or with ``raw=True`` the per-family raw results
    (needed to combine sequences).
    """
    if similarity != "iou":
        raise InputError(f"MOT tables carry 2D boxes: similarity must be 'iou', not {similarity!r}",
                         field="similarity")
    if not 0.0 < float(threshold) <= 1.0:  # also refuses NaN
        raise InputError(f"IoU threshold must be in (0, 1], got {threshold}", field="threshold")
    if not 0.0 <= float(min_visibility) <= 1.0:
        raise InputError(f"min_visibility must be in [0, 1], got {min_visibility}", field="min_visibility")
    if isinstance(gt, (str, Path)):
        parent = Path(gt).parent
        name = name or (parent.parent.name if parent.name == "gt" else parent.name)
        if isinstance(pred, (str, Path)):  # two files: streamed, memory bounded in frames (issue 17)
            res = _evaluate_streamed(Path(gt), Path(pred), metrics, threshold, benchmark, num_frames,
                                     min_visibility, name)
            if res is not None:
                return res if raw else engine.summary(res)
        gt = read_table(gt, "gt")
    if isinstance(pred, (str, Path)):
        pred = read_table(pred, "result")
    gt, pred = _as_table(gt, "gt", "gt"), _as_table(pred, "result", "pred")
    seq = mot_sequence(gt, pred, benchmark, num_frames, min_visibility, name=name)
    if len(gt.frames) and seq.data.num_gt_dets == 0:
        rules = detect_benchmark(gt) if benchmark == "auto" else benchmark.upper()
        raise InputError(f"all {len(gt.frames)} ground-truth rows were removed by the {rules} rules "
                         f"(min_visibility {min_visibility:g}): nothing left to score; check --benchmark / "
                         "--min-visibility", path=getattr(gt, "path", None), field="benchmark")
    res = engine.evaluate_data(seq.data, metrics, threshold)
    return res if raw else engine.summary(res)


def _stream_frames(gscan, pscan, benchmark: str, min_visibility: float, chunk: int = 512):
    """``(frame_index, gt_ids, pred_ids, similarity)`` of every frame with rows in either file, after
    the dataset rules (:func:`_frame_rules`), read by the streaming MOT reader. Frames are taken
    ``chunk`` at a time so the IoU and rule arrays are computed in one batch (:func:`frame_ious`)."""
    from ..io.mot import concat_tables, empty_table, iter_mot_frames, merge_frames

    merged = merge_frames([iter_mot_frames(gscan.path, "gt", gscan), iter_mot_frames(pscan.path, "result", pscan)],
                          [empty_table(str(gscan.path)), empty_table(str(pscan.path))])
    while True:
        batch = list(itertools.islice(merged, chunk))
        if not batch:
            return
        frames = [f for f, _ in batch]
        g_parts = [parts[0] for _, parts in batch]
        p_parts = [parts[1] for _, parts in batch]
        gt, pred = concat_tables(*g_parts), concat_tables(*p_parts)
        keep_gt, drop_cls = _gt_rules(gt, benchmark, min_visibility)
        check_unique_ids(pred.frames, pred.ids, pred.lines, pred.path)
        check_unique_ids(gt.frames, gt.ids, gt.lines, gt.path, care=keep_gt)
        g_ends = np.cumsum([len(t) for t in g_parts])
        p_ends = np.cumsum([len(t) for t in p_parts])
        g_split = [np.arange(e - len(t), e) for e, t in zip(g_ends, g_parts)]
        p_split = [np.arange(e - len(t), e) for e, t in zip(p_ends, p_parts)]
        sims = frame_ious(gt.boxes, pred.boxes, g_split, p_split)
        for f, gr, pr, sim in zip(frames, g_split, p_split, sims):
            (gi, pi, sm, _), _ = _frame_rules(gr, pr, sim, gt.ids, pred.ids, keep_gt, drop_cls)
            yield f - 1, gi, pi, sm


def _evaluate_streamed(gt: Path, pred: Path, metrics, threshold: float, benchmark: str,
                       num_frames: int | None, min_visibility: float, name: str) -> dict | None:
    """Raw results of two MOT files read frame by frame (memory bounded by ids, not frames), or
    ``None`` when the in-memory path must run instead: a file whose frames go backwards, or any
    input error (the in-memory path then raises it, with exactly today's message and precedence)."""
    from ..io.mot import scan_mot

    gscan, pscan = scan_mot(gt, "gt"), scan_mot(pred, "result")
    if not (gscan.sorted and pscan.sorted):
        return None
    if benchmark == "auto":
        benchmark = ("MOT17" if gscan.rows and gscan.class_min >= 1 and gscan.class_max <= 13
                     and gscan.visibility_min >= 0 and gscan.visibility_max <= 1 else "MOT15")
    benchmark = benchmark.upper()
    if benchmark not in BENCHMARKS:
        return None
    if any(sc.rows and sc.frame_min < 1 for sc in (gscan, pscan)):
        return None
    if num_frames is None:
        num_frames = max(gscan.frame_max if gscan.rows else 0, pscan.frame_max if pscan.rows else 0)
    elif any(sc.rows and sc.frame_max > num_frames for sc in (gscan, pscan)):
        return None
    try:
        fams = engine.parse_families(metrics)
    except InputError:
        return None
    kept = 0

    def frames():
        nonlocal kept
        kept = 0
        for item in _stream_frames(gscan, pscan, benchmark, min_visibility):
            kept += len(item[1])
            yield item

    try:
        res = engine.evaluate_stream(frames, num_frames, fams, threshold, name)
    except InputError:
        return None
    if gscan.rows and kept == 0:
        return None  # every gt row removed by the rules: the in-memory path raises the error
    return res


def evaluate_mot(gt_path: str | Path, pred_path: str | Path, **kwargs) -> dict:
    """Evaluate one gt file against one result file; keywords as :func:`evaluate_sequence`."""
    return evaluate_sequence(Path(gt_path), Path(pred_path), **kwargs)


def read_seqmap(path: str | Path) -> list[str]:
    """MOTChallenge seqmap: a header line (``name``) then one sequence name per line."""
    path = Path(path)
    if not path.is_file():
        raise InputError("seqmap file not found", path=path)
    names = [ln.split(",")[0].strip() for ln in path.read_text().splitlines()]
    if names and names[0].lower() == "name":
        names = names[1:]
    return [n for n in names if n]


def _pred_file(root: Path, seq: str) -> Path | None:
    for cand in (root / f"{seq}.txt", root / "data" / f"{seq}.txt", root / seq / f"{seq}.txt",
                 root / seq / "result.txt"):
        if cand.is_file():
            return cand
    return None


def unscored_results(pred_root: str | Path, seqs: Iterable[str]) -> list[str]:
    """Result files (``<SEQ>.txt`` or ``data/<SEQ>.txt``) under ``pred_root`` for sequences not in ``seqs``."""
    pred_root, wanted = Path(pred_root), set(seqs)
    found = {p.stem for d in (pred_root, pred_root / "data") if d.is_dir() for p in d.glob("*.txt")}
    return sorted(found - wanted)


def gt_sequences(gt_root: str | Path) -> dict:
    """Sequences under ``gt_root`` with ground truth (``trackkit.io.mot.find_sequences`` layouts)."""
    from ..io.mot import find_sequences

    return {name: sf for name, sf in find_sequences(gt_root).items() if sf.gt is not None}


def evaluate_mot_root(gt_root: str | Path, pred_root: str | Path, seqs: Sequence[str] | None = None,
                      seqmap: str | Path | None = None, metrics: str | Iterable[str] = engine.METRIC_FAMILIES,
                      threshold: float = 0.5, benchmark: str = "auto", min_visibility: float = 0.0,
                      keep_raw: bool = False) -> dict:
    """Dataset mode: ``{"sequences": {SEQ: summary}, "combined": summary}``.

    ``gt_root/<SEQ>/gt/gt.txt`` (or ``<SEQ>/gt.txt``) against ``pred_root/<SEQ>.txt`` (also
    ``pred_root/data/<SEQ>.txt``). Sequences: ``seqs``, else the seqmap, else every gt sequence.
    A missing result file is an error (an empty file is a valid, empty result). The sequence length
    comes from ``seqinfo.ini`` when present. With ``keep_raw`` the raw per-family results are added
    under ``"raw"`` (HOTA-vs-alpha plots use them).
    """
    gt_root, pred_root = Path(gt_root), Path(pred_root)
    if not gt_root.is_dir():
        raise InputError("ground-truth root is not a directory", path=gt_root)
    found = gt_sequences(gt_root)
    if seqs is None:
        seqs = read_seqmap(seqmap) if seqmap is not None else sorted(found)
    if not seqs:
        raise InputError("no sequences with ground truth found", path=gt_root)
    raws: dict[str, dict] = {}
    for seq in seqs:
        if seq not in found:
            raise InputError(f"no ground truth for sequence {seq!r} (<SEQ>/gt/gt.txt or <SEQ>/gt.txt)",
                             path=gt_root)
        gfile, length = found[seq].gt, found[seq].length
        pfile = _pred_file(pred_root, seq)
        if pfile is None:
            raise InputError(f"no result file for sequence {seq!r} (expected {seq}.txt)", path=pred_root)
        raws[seq] = evaluate_sequence(gfile, pfile, metrics=metrics, threshold=threshold,
                                      benchmark=benchmark, num_frames=length,
                                      min_visibility=min_visibility, raw=True, name=seq)
    combined = engine.combine(raws.values())
    out = {"sequences": {s: engine.summary(r) for s, r in raws.items()}, "combined": engine.summary(combined)}
    unscored = unscored_results(pred_root, seqs)
    if unscored:
        out["unscored"] = unscored
        log.warning("%d result file(s) in %s not scored (no ground truth or not asked for): %s",
                    len(unscored), pred_root, ", ".join(unscored))
    if keep_raw:
        out["raw"] = {"sequences": raws, "combined": combined}
    return out
