"""Metrics engine: CLEAR, Identity and HOTA from per-frame similarity matrices.

Design (TrackEval style): metrics never parse files. A dataset adapter (``trackkit.eval.mot``,
``trackkit.eval.kitti``, or your own code) produces, per frame, the ground-truth ids, the tracker ids
and a ``(n_gt, n_pred)`` similarity matrix (2D IoU, 3D IoU, BEV IoU, ``1 - distance / d_max``, ...);
``evaluate_frames`` turns them into metrics. Anything with a similarity in [0, 1] plugs in.

Why our own engine rather than feeding ``trackeval`` 1.3.0's metric classes: the reference classes loop
over frames *and* over the 19 HOTA alphas in Python and rebuild an ``(G+T)^2`` assignment problem for
IDF1. Here the per-frame work is reduced to what is inherently sequential (the CLEAR matching, which
depends on the previous frame's matches, and the per-frame HOTA assignment); everything else is
batched over all frames and all alphas with ``bincount`` (HOTA association counts, LocA, IDF1
potential matches), and IDF1 is solved on the ``G x T`` matrix (same optimum: IDTP is the maximum-weight
bipartite matching of the potential-match counts). ``trackeval`` 1.3.0 is the parity reference in
``tests/test_eval_parity.py``: every CLEAR / Identity / HOTA field equal to 1e-9 on MOT15, per
sequence and combined, MOT15 and MOT17 rules. The matching rules (score matrices, epsilons,
tie-breaking by ``scipy.optimize.linear_sum_assignment``) are TrackEval's, so counts are identical,
not merely close. ``motmetrics`` 1.4.0 matches differently by design (it keeps a pairing from *any*
earlier frame, MT is ``>= 0.8``): ``clear_metrics(..., rule="motmetrics")`` implements its rules and
equals its accumulator, fed the same distance matrices, to 1e-9 (IDF1 is rule-independent).
``benchmarks/eval_speed.py`` times the three evaluators.

Metric definitions: CLEAR MOT (Bernardin & Stiefelhagen 2008), Identity (Ristani et al. 2016),
HOTA (Luiten et al. 2021, IJCV), with TrackEval's conventions (MT > 0.8, PT >= 0.2 tracked ratio,
IDSW counted against the last matched tracker id, alpha = 0.05 .. 0.95).
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..errors import InputError

_EPS = np.finfo("float").eps
#: HOTA localisation thresholds, as TrackEval: 0.05, 0.10, ..., 0.95.
ALPHAS = np.arange(0.05, 0.99, 0.05)
METRIC_FAMILIES = ("clear", "identity", "hota")


@dataclass
class SequenceData:
    """Per-frame evaluation input with ids relabelled to ``0..G-1`` / ``0..T-1``.

    Build it with :func:`prepare_sequence`; the raw ids are kept in ``gt_id_values`` /
    ``pred_id_values`` (``gt_id_values[k]`` is the original id of contiguous id ``k``).
    """

    gt_ids: list[np.ndarray]
    pred_ids: list[np.ndarray]
    similarity: list[np.ndarray]
    num_gt_ids: int
    num_pred_ids: int
    num_gt_dets: int
    num_pred_dets: int
    gt_id_values: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    pred_id_values: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    name: str = ""

    @property
    def num_frames(self) -> int:
        return len(self.gt_ids)


def _relabel(ids: list[np.ndarray]) -> tuple[list[np.ndarray], np.ndarray]:
    if not ids:
        return [], np.zeros(0, np.int64)
    flat = np.concatenate(ids) if ids else np.zeros(0, np.int64)
    values, inverse = np.unique(flat, return_inverse=True)
    out, start = [], 0
    for a in ids:
        out.append(inverse[start:start + len(a)].astype(np.int64))
        start += len(a)
    return out, values


#: rounding slack of a similarity above 1 or below 0 (values within it are clipped to [0, 1])
_SIM_TOL = 1e-9


def _duplicate_frame(ids: list[np.ndarray]) -> int | None:
    """Index of the first frame in which an id occurs twice, or None (one vectorized pass)."""
    if not ids:
        return None
    flat = np.concatenate(ids)
    if flat.size == 0:
        return None
    frame = np.repeat(np.arange(len(ids)), [len(a) for a in ids])
    key = np.lexsort((flat, frame))
    dup = (np.diff(frame[key]) == 0) & (np.diff(flat[key]) == 0)
    return int(frame[key][1:][dup][0]) if dup.any() else None


def prepare_sequence(gt_ids: Sequence[np.ndarray], pred_ids: Sequence[np.ndarray],
                     similarity: Sequence[np.ndarray], name: str = "") -> SequenceData:
    """Validate per-frame ``(gt_ids, pred_ids, similarity)`` lists and relabel ids contiguously.

    Raises ``InputError`` (naming the sequence and frame index) if a matrix shape disagrees with
    the id counts or an id occurs twice in one frame.
    """
    if not (len(gt_ids) == len(pred_ids) == len(similarity)):
        raise InputError(f"{len(gt_ids)} gt frames, {len(pred_ids)} prediction frames and "
                         f"{len(similarity)} similarity matrices", path=name or None)
    g_list = [np.asarray(g, dtype=np.int64).reshape(-1) for g in gt_ids]
    p_list = [np.asarray(p, dtype=np.int64).reshape(-1) for p in pred_ids]
    s_list = []
    for t, (g, p, s) in enumerate(zip(g_list, p_list, similarity)):
        if isinstance(s, np.ma.MaskedArray):
            raise InputError(f"frame index {t}: masked similarity arrays are not accepted (the mask would "
                             "be ignored)", path=name or None, field="similarity")
        s = np.asarray(s, dtype=np.float64)
        if s.size != len(g) * len(p):
            raise InputError(f"frame index {t}: similarity {s.shape} for {len(g)} gt and {len(p)} predictions",
                             path=name or None, field="similarity")
        if s.size and not (s.min() >= -_SIM_TOL and s.max() <= 1.0 + _SIM_TOL):  # NaN fails both
            bad = s[~((s >= -_SIM_TOL) & (s <= 1.0 + _SIM_TOL))][0]
            raise InputError(f"frame index {t}: similarity must be in [0, 1] (an IoU), got {bad!r}",
                             path=name or None, field="similarity")
        s_list.append(np.clip(s.reshape(len(g), len(p)), 0.0, 1.0))
    for ids, what in ((g_list, "gt_ids"), (p_list, "pred_ids")):
        t = _duplicate_frame(ids)
        if t is not None:
            raise InputError(f"frame index {t}: a{' ground-truth' if what == 'gt_ids' else ' tracker'} id "
                             f"occurs twice", path=name or None, field=what)
    g_rel, g_vals = _relabel(g_list)
    p_rel, p_vals = _relabel(p_list)
    return SequenceData(g_rel, p_rel, s_list, len(g_vals), len(p_vals),
                        int(sum(len(g) for g in g_list)), int(sum(len(p) for p in p_list)),
                        g_vals, p_vals, name)


# --------------------------------------------------------------------------------------------- CLEAR
_CLEAR_INT = ("CLR_TP", "CLR_FN", "CLR_FP", "IDSW", "MT", "PT", "ML", "Frag", "CLR_Frames")


def _clear_final(res: dict) -> dict:
    n_ids = res["MT"] + res["ML"] + res["PT"]
    tp, fn, fp = res["CLR_TP"], res["CLR_FN"], res["CLR_FP"]
    res["MTR"] = res["MT"] / max(1.0, n_ids)
    res["PTR"] = res["PT"] / max(1.0, n_ids)
    res["MLR"] = res["ML"] / max(1.0, n_ids)
    res["CLR_Re"] = tp / max(1.0, tp + fn)
    res["CLR_Pr"] = tp / max(1.0, tp + fp)
    res["MODA"] = (tp - fp) / max(1.0, tp + fn)
    res["MOTA"] = (tp - fp - res["IDSW"]) / max(1.0, tp + fn)
    res["MOTP"] = res["MOTP_sum"] / max(1.0, tp)
    res["sMOTA"] = (res["MOTP_sum"] - fp - res["IDSW"]) / max(1.0, tp + fn)
    res["CLR_F1"] = tp / max(1.0, tp + 0.5 * fn + 0.5 * fp)
    res["FP_per_frame"] = fp / max(1.0, res["CLR_Frames"])
    return res


def clear_matches(data: SequenceData, threshold: float = 0.5) -> list[tuple[np.ndarray, np.ndarray]]:
    """The CLEAR MOT matching of every frame: ``[(gt_rows, pred_rows), ...]`` (row indices per frame).

    A match continues the previous frame's pairing when the similarity allows it (score + 1000),
    otherwise maximises total similarity; pairs below ``threshold`` never match (TrackEval's rule).
    """
    return _clear(data, threshold, want_matches=True)[1]


class _ClearState:
    """TrackEval's CLEAR matching, one frame at a time (shared by the in-memory and streaming paths).

    Ids are contiguous labels; the per-gt arrays grow as new labels appear (the matching only
    compares labels, so any consistent labelling gives the same counts).
    """

    def __init__(self, threshold: float, n_gt: int = 0) -> None:
        self.thr = threshold - _EPS
        self.gt_count = np.zeros(n_gt)
        self.gt_matched = np.zeros(n_gt)
        self.gt_frag = np.zeros(n_gt)
        self.prev_id = np.full(n_gt, -1, np.int64)     # last matched tracker id (any time before): IDSW
        self.prev_step = np.full(n_gt, -1, np.int64)   # tracker id matched in the previous frame: continuation
        self.tp = self.fn = self.fp = self.idsw = 0
        self.motp = 0.0

    def grow(self, n_gt: int) -> None:
        have = len(self.gt_count)
        if n_gt > have:
            extra = max(n_gt, 2 * have) - have
            self.gt_count, self.gt_matched, self.gt_frag = (np.concatenate([a, np.zeros(extra)]) for a in
                                                            (self.gt_count, self.gt_matched, self.gt_frag))
            self.prev_id, self.prev_step = (np.concatenate([a, np.full(extra, -1, np.int64)]) for a in
                                            (self.prev_id, self.prev_step))

    def frame(self, g: np.ndarray, p: np.ndarray, sim: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Match one frame; the matched ``(gt_rows, pred_rows)`` (None when a side is empty)."""
        if len(g) == 0:
            self.fp += len(p)
            return None
        if len(p) == 0:
            self.fn += len(g)
            self.gt_count[g] += 1
            return None
        prev_step = self.prev_step
        score = (p[None, :] == prev_step[g][:, None]) * 1000.0 + sim
        score[sim < self.thr] = 0
        rows, cols = linear_sum_assignment(-score)
        ok = score[rows, cols] > _EPS
        rows, cols = rows[ok], cols[ok]
        mg, mp = g[rows], p[cols]
        last = self.prev_id[mg]
        self.idsw += int(np.count_nonzero((last >= 0) & (mp != last)))
        self.gt_count[g] += 1
        self.gt_matched[mg] += 1
        was_untracked = prev_step < 0
        self.prev_id[mg] = mp
        prev_step[:] = -1
        prev_step[mg] = mp
        self.gt_frag += was_untracked & (prev_step >= 0)
        k = len(mg)
        self.tp += k
        self.fn += len(g) - k
        self.fp += len(p) - k
        if k:
            self.motp += float(sim[rows, cols].sum())
        return rows, cols

    def result(self, n_gt: int, num_frames: int) -> dict:
        res = {k: 0 for k in _CLEAR_INT}
        res["CLR_Frames"] = num_frames
        seen = self.gt_count > 0
        ratio = self.gt_matched[seen] / self.gt_count[seen]
        res.update(CLR_TP=self.tp, CLR_FN=self.fn, CLR_FP=self.fp, IDSW=self.idsw, MOTP_sum=self.motp)
        res["MT"] = int(np.count_nonzero(ratio > 0.8))
        res["PT"] = int(np.count_nonzero(ratio >= 0.2)) - res["MT"]
        res["ML"] = n_gt - res["MT"] - res["PT"]
        res["Frag"] = int(np.sum(self.gt_frag[self.gt_frag > 0] - 1))
        return _clear_final(res)


def _clear_empty(num_gt_dets: int, num_pred_dets: int, num_gt_ids: int) -> dict:
    """TrackEval's early exit when either side has no detections: counts only, every ratio 0 except MLR = 1."""
    res = {k: 0 for k in _CLEAR_INT}
    res["MOTP_sum"] = 0.0
    res = _clear_final(dict(res, CLR_Frames=0))
    res.update({k: 0.0 for k in res if k not in _CLEAR_INT}, MLR=1.0)
    res["CLR_FN"] = num_gt_dets
    res["CLR_FP"] = num_pred_dets
    res["ML"] = num_gt_ids if num_pred_dets == 0 else 0
    return res


def _clear(data: SequenceData, threshold: float, want_matches: bool = False):
    empty = np.zeros(0, np.int64)
    if data.num_pred_dets == 0 or data.num_gt_dets == 0:
        return (_clear_empty(data.num_gt_dets, data.num_pred_dets, data.num_gt_ids),
                [(empty, empty)] * data.num_frames)
    state = _ClearState(threshold, data.num_gt_ids)
    matches: list[tuple[np.ndarray, np.ndarray]] = []
    for g, p, sim in zip(data.gt_ids, data.pred_ids, data.similarity):
        m = state.frame(g, p, sim)
        if want_matches:
            matches.append((empty, empty) if m is None else (m[0].astype(np.int64), m[1].astype(np.int64)))
    return state.result(data.num_gt_ids, data.num_frames), matches


def _expensive(cost: np.ndarray) -> np.ndarray:
    valid = np.isfinite(cost)
    if valid.all():
        return cost
    if not valid.any():
        return np.zeros_like(cost)
    big = 2 * min(cost.shape) * (np.abs(cost[valid]).max() + 1) + 1
    return np.where(valid, cost, big)


def _clear_motmetrics(data: SequenceData, threshold: float) -> dict:
    """CLEAR with py-motmetrics' event rules (``MOTAccumulator.update``): a gt keeps the tracker id
    it was *ever* last paired with when that pair is admissible (not only the previous frame's),
    the rest is a min-distance assignment; MT is ``ratio >= 0.8``; Frag counts tracked -> missed
    transitions within each gt's tracked span, frames without any prediction included."""
    n_gt = data.num_gt_ids
    mapped = np.full(n_gt, -1, np.int64)
    tp = fn = fp = idsw = 0
    motp = 0.0
    status: list[np.ndarray] = []           # per frame, matched flag of each gt present
    for g, p, sim in zip(data.gt_ids, data.pred_ids, data.similarity):
        hit = np.zeros(len(g), bool)
        if len(g) and len(p):
            dist = np.where(sim >= threshold - _EPS, 1.0 - sim, np.nan)
            g_used = np.zeros(len(g), bool)
            p_used = np.zeros(len(p), bool)
            for i in np.nonzero(mapped[g] >= 0)[0]:
                j = np.nonzero(~p_used & (p == mapped[g[i]]))[0]
                if len(j) and np.isfinite(dist[i, j[0]]):
                    g_used[i] = p_used[j[0]] = True
                    tp += 1
                    motp += dist[i, j[0]]
            rest = dist.copy()
            rest[g_used, :] = np.nan
            rest[:, p_used] = np.nan
            rows, cols = linear_sum_assignment(_expensive(rest))
            ok = np.isfinite(rest[rows, cols])
            for i, j in zip(rows[ok], cols[ok]):
                if mapped[g[i]] >= 0 and mapped[g[i]] != p[j]:
                    idsw += 1
                mapped[g[i]] = p[j]
                g_used[i] = p_used[j] = True
                tp += 1
                motp += rest[i, j]
            hit = g_used
            fp += int((~p_used).sum())
        else:
            fp += len(p)
        fn += int((~hit).sum())
        status.append(hit)
    res = {k: 0 for k in _CLEAR_INT}
    res.update(CLR_TP=tp, CLR_FN=fn, CLR_FP=fp, IDSW=idsw, MOTP_sum=tp - motp, CLR_Frames=data.num_frames)
    if data.num_gt_dets:
        gid = np.concatenate(data.gt_ids)
        hits = np.concatenate(status)
        count = np.bincount(gid, minlength=n_gt)
        ratio = np.bincount(gid, hits, minlength=n_gt)[count > 0] / count[count > 0]
        res["MT"] = int(np.count_nonzero(ratio >= 0.8))
        res["PT"] = int(np.count_nonzero((ratio >= 0.2) & (ratio < 0.8)))
        res["ML"] = int(np.count_nonzero(ratio < 0.2))
        order = np.argsort(gid, kind="stable")
        gs, hs = gid[order], hits[order].astype(np.int64)
        drop = (hs[1:] == 0) & (hs[:-1] == 1) & (gs[1:] == gs[:-1])     # tracked -> missed
        # a drop only fragments if the gt is tracked again later
        last_hit = np.full(n_gt, -1)
        np.maximum.at(last_hit, gs[hs == 1], np.nonzero(hs == 1)[0])
        res["Frag"] = int(np.count_nonzero(drop & (np.arange(1, len(gs)) < last_hit[gs[1:]])))
    return _clear_final(res)


def clear_metrics(data: SequenceData, threshold: float = 0.5, rule: str = "trackeval") -> dict:
    """CLEAR MOT fields (TrackEval names, fractions): MOTA, MOTP, CLR_TP/FN/FP, IDSW, MT/PT/ML, Frag, ...

    ``rule="trackeval"`` (default) is the MOTChallenge devkit's matching as TrackEval implements it;
    ``rule="motmetrics"`` reproduces py-motmetrics' accumulator, which differs in when a previous
    pairing is kept (any earlier frame vs the previous frame) and in the MT boundary.
    """
    if rule == "motmetrics":
        return _clear_motmetrics(data, threshold)
    if rule != "trackeval":
        raise InputError(f"unknown CLEAR rule {rule!r} (trackeval or motmetrics)", field="rule")
    return _clear(data, threshold)[0]


# ------------------------------------------------------------------------------------------ Identity
def _identity_final(res: dict) -> dict:
    tp, fn, fp = res["IDTP"], res["IDFN"], res["IDFP"]
    res["IDR"] = tp / max(1.0, tp + fn)
    res["IDP"] = tp / max(1.0, tp + fp)
    res["IDF1"] = tp / max(1.0, tp + 0.5 * fp + 0.5 * fn)
    return res


def _pair_counts(data: SequenceData, threshold: float) -> np.ndarray:
    n_t = data.num_pred_ids
    idx = []
    for g, p, sim in zip(data.gt_ids, data.pred_ids, data.similarity):
        if sim.size:
            r, c = np.nonzero(sim >= threshold)
            idx.append(g[r] * n_t + p[c])
    flat = np.concatenate(idx) if idx else np.zeros(0, np.int64)
    return np.bincount(flat, minlength=data.num_gt_ids * n_t).reshape(data.num_gt_ids, n_t)


def identity_metrics(data: SequenceData, threshold: float = 0.5) -> dict:
    """IDF1 / IDP / IDR with IDTP, IDFN, IDFP (global one-to-one id assignment)."""
    res = {"IDTP": 0, "IDFN": 0, "IDFP": 0}
    if data.num_pred_dets == 0 or data.num_gt_dets == 0:
        res["IDFN"], res["IDFP"] = data.num_gt_dets, data.num_pred_dets
        return _identity_final(res)
    counts = _pair_counts(data, threshold)
    rows, cols = linear_sum_assignment(-counts)
    idtp = int(counts[rows, cols].sum())
    res.update(IDTP=idtp, IDFN=data.num_gt_dets - idtp, IDFP=data.num_pred_dets - idtp)
    return _identity_final(res)


# ---------------------------------------------------------------------------------------------- HOTA
_HOTA_ARRAYS = ("HOTA", "DetA", "AssA", "DetRe", "DetPr", "AssRe", "AssPr", "LocA", "OWTA")


def _hota_final(res: dict) -> dict:
    tp, fn, fp = res["HOTA_TP"], res["HOTA_FN"], res["HOTA_FP"]
    res["DetRe"] = tp / np.maximum(1, tp + fn)
    res["DetPr"] = tp / np.maximum(1, tp + fp)
    res["DetA"] = tp / np.maximum(1, tp + fn + fp)
    res["HOTA"] = np.sqrt(res["DetA"] * res["AssA"])
    res["OWTA"] = np.sqrt(res["DetRe"] * res["AssA"])
    res["HOTA(0)"] = float(res["HOTA"][0])
    res["LocA(0)"] = float(res["LocA"][0])
    res["HOTALocA(0)"] = res["HOTA(0)"] * res["LocA(0)"]
    return res


def hota_metrics(data: SequenceData, alphas: np.ndarray = ALPHAS) -> dict:
    """HOTA, DetA, AssA, LocA (and DetRe/DetPr/AssRe/AssPr) as arrays over ``alphas``.

    Per frame, detections are matched once by maximising ``global_alignment * similarity``
    (Luiten et al. 2021, eq. 11-12); the alpha sweep is then evaluated on those matches in one
    batched step.
    """
    n_a = len(alphas)
    res = {k: np.zeros(n_a) for k in _HOTA_ARRAYS + ("HOTA_TP", "HOTA_FN", "HOTA_FP")}
    if data.num_pred_dets == 0 or data.num_gt_dets == 0:
        res["HOTA_FN"] = data.num_gt_dets * np.ones(n_a)
        res["HOTA_FP"] = data.num_pred_dets * np.ones(n_a)
        res["LocA"] = np.ones(n_a)
        return _hota_final(res)
    n_g, n_t = data.num_gt_ids, data.num_pred_ids
    # pass 1: soft potential matches between ids (jaccard of the per-frame similarity)
    idx, val = [], []
    for g, p, sim in zip(data.gt_ids, data.pred_ids, data.similarity):
        if sim.size == 0:
            continue
        denom = sim.sum(0)[None, :] + sim.sum(1)[:, None] - sim
        sim_iou = np.zeros_like(sim)
        m = denom > _EPS
        sim_iou[m] = sim[m] / denom[m]
        idx.append((g[:, None] * n_t + p[None, :]).ravel())
        val.append(sim_iou.ravel())
    potential = np.bincount(np.concatenate(idx), np.concatenate(val), minlength=n_g * n_t)
    potential = potential.reshape(n_g, n_t)
    gt_count = np.bincount(np.concatenate(data.gt_ids), minlength=n_g).astype(float)[:, None]
    tr_count = np.bincount(np.concatenate(data.pred_ids), minlength=n_t).astype(float)[None, :]
    alignment = potential / (gt_count + tr_count - potential)
    # pass 2: one assignment per frame, then all alphas at once
    mg, mp, ms = [], [], []
    for g, p, sim in zip(data.gt_ids, data.pred_ids, data.similarity):
        if sim.size == 0:
            continue
        rows, cols = linear_sum_assignment(-(alignment[g[:, None], p[None, :]] * sim))
        mg.append(g[rows])
        mp.append(p[cols])
        ms.append(sim[rows, cols])
    mg, mp, ms = np.concatenate(mg), np.concatenate(mp), np.concatenate(ms)
    ok = ms[None, :] >= (np.asarray(alphas)[:, None] - _EPS)          # (A, K)
    tp = ok.sum(1).astype(float)
    res["HOTA_TP"] = tp
    res["HOTA_FN"] = data.num_gt_dets - tp
    res["HOTA_FP"] = data.num_pred_dets - tp
    loc = (ok * ms[None, :]).sum(1)
    pair, inv = np.unique(mg * n_t + mp, return_inverse=True)
    n_p = len(pair)
    a_idx, k_idx = np.nonzero(ok)
    mc = np.bincount(a_idx * n_p + inv[k_idx], minlength=n_a * n_p).reshape(n_a, n_p).astype(float)
    return _hota_association(res, tp, loc, mc, gt_count[pair // n_t, 0][None, :], tr_count[0, pair % n_t][None, :])


def _hota_association(res: dict, tp: np.ndarray, loc: np.ndarray, mc: np.ndarray, gc: np.ndarray,
                      tc: np.ndarray) -> dict:
    """AssA / AssRe / AssPr / LocA from the per-(alpha, id pair) match counts ``mc`` and the pairs'
    gt / tracker detection counts ``gc`` / ``tc`` (Luiten et al. 2021, eq. 5-8)."""
    w = np.maximum(1, tp)
    res["AssA"] = (mc * (mc / np.maximum(1, gc + tc - mc))).sum(1) / w
    res["AssRe"] = (mc * (mc / np.maximum(1, gc))).sum(1) / w
    res["AssPr"] = (mc * (mc / np.maximum(1, tc))).sum(1) / w
    res["LocA"] = np.maximum(1e-10, loc) / np.maximum(1e-10, tp)
    return _hota_final(res)


# ------------------------------------------------------------------------------------------ combine
def combine_clear(results: Iterable[Mapping]) -> dict:
    results = list(results)
    res = {k: sum(r[k] for r in results) for k in _CLEAR_INT + ("MOTP_sum",)}
    return _clear_final(res)


def combine_identity(results: Iterable[Mapping]) -> dict:
    results = list(results)
    return _identity_final({k: sum(r[k] for r in results) for k in ("IDTP", "IDFN", "IDFP")})


def combine_hota(results: Iterable[Mapping]) -> dict:
    results = list(results)
    res = {k: sum(r[k] for r in results) for k in ("HOTA_TP", "HOTA_FN", "HOTA_FP")}
    w = np.maximum(1.0, res["HOTA_TP"])
    for k in ("AssRe", "AssPr", "AssA"):
        res[k] = sum(r[k] * r["HOTA_TP"] for r in results) / w
    loc = sum(r["LocA"] * r["HOTA_TP"] for r in results)
    res["LocA"] = np.maximum(1e-10, loc) / np.maximum(1e-10, res["HOTA_TP"])
    return _hota_final(res)


_COMBINE = {"clear": combine_clear, "identity": combine_identity, "hota": combine_hota}


def parse_families(metrics: str | Iterable[str]) -> tuple[str, ...]:
    if isinstance(metrics, str):
        metrics = [m.strip() for m in metrics.split(",") if m.strip()]
    metrics = tuple(m.lower() for m in metrics)
    bad = [m for m in metrics if m not in METRIC_FAMILIES]
    if bad:
        raise InputError(f"unknown metric family {bad[0]!r} (choose from {', '.join(METRIC_FAMILIES)})",
                         field="metrics")
    return metrics


def evaluate_data(data: SequenceData, metrics: str | Iterable[str] = METRIC_FAMILIES,
                  threshold: float = 0.5) -> dict[str, dict]:
    """Raw per-family results ``{"clear": {...}, "identity": {...}, "hota": {...}}`` of one sequence."""
    out = {}
    for fam in parse_families(metrics):
        if fam == "clear":
            out[fam] = clear_metrics(data, threshold)
        elif fam == "identity":
            out[fam] = identity_metrics(data, threshold)
        else:
            out[fam] = hota_metrics(data)
    return out


def combine(raw: Iterable[Mapping[str, dict]]) -> dict[str, dict]:
    """Combine raw per-sequence results (as returned by :func:`evaluate_data`) like TrackEval."""
    raw = list(raw)
    if not raw:
        return {}
    return {fam: _COMBINE[fam]([r[fam] for r in raw]) for fam in raw[0]}


def summary(raw: Mapping[str, dict]) -> dict[str, float]:
    """Flat devkit-named summary in percent (counts as ints): MOTA, MOTP, IDF1, HOTA, DetA, AssA, ...

    HOTA-family values are the means over the alpha sweep, as the devkits report them.
    """
    out: dict[str, float] = {}
    c = raw.get("clear")
    if c is not None:
        out.update(MOTA=100 * c["MOTA"], MOTP=100 * c["MOTP"], MODA=100 * c["MODA"],
                   Recall=100 * c["CLR_Re"], Precision=100 * c["CLR_Pr"],
                   TP=int(c["CLR_TP"]), FP=int(c["CLR_FP"]), FN=int(c["CLR_FN"]), IDs=int(c["IDSW"]),
                   Frag=int(c["Frag"]), MT=int(c["MT"]), PT=int(c["PT"]), ML=int(c["ML"]))
    i = raw.get("identity")
    if i is not None:
        out.update(IDF1=100 * i["IDF1"], IDP=100 * i["IDP"], IDR=100 * i["IDR"],
                   IDTP=int(i["IDTP"]), IDFP=int(i["IDFP"]), IDFN=int(i["IDFN"]))
    h = raw.get("hota")
    if h is not None:
        for k in ("HOTA", "DetA", "AssA", "LocA", "DetRe", "DetPr", "AssRe", "AssPr"):
            out[k] = 100 * float(np.mean(h[k]))
    return {k: (float(v) if not isinstance(v, int) else v) for k, v in out.items()}


def evaluate_frames(gt_ids: Sequence[np.ndarray], pred_ids: Sequence[np.ndarray],
                    similarity: Sequence[np.ndarray], metrics: str | Iterable[str] = METRIC_FAMILIES,
                    threshold: float = 0.5, name: str = "") -> dict[str, float]:
    """Generic entry: per-frame ``gt_ids``, ``pred_ids`` and ``(n_gt, n_pred)`` similarity lists.

    Returns the devkit-named summary (percent). Use any similarity in [0, 1]: 2D IoU, 3D / BEV IoU,
    or ``max(0, 1 - d / d_max)`` for centre distance (``threshold`` then means ``d <= (1 - t) d_max``).
    """
    data = prepare_sequence(gt_ids, pred_ids, similarity, name=name)
    return summary(evaluate_data(data, metrics, threshold))


# ----------------------------------------------------------------------------------------- streaming
class _PairSums:
    """Sparse per-(gt id, tracker id) sums, accumulated in the order values arrive.

    ``np.bincount`` adds each bin's weights sequentially in input order, so compacting
    ``[old sums, new values]`` gives bit-identical sums to one bincount over everything: the
    streaming HOTA equals the in-memory one exactly. Memory is per id pair, not per frame.
    """

    COMPACT = 1 << 16

    def __init__(self, width: int = 0) -> None:
        self.keys = np.zeros(0, np.int64)
        self.vals = np.zeros((width, 0)) if width else np.zeros(0)
        self._k: list[np.ndarray] = []
        self._v: list[np.ndarray] = []
        self._n = 0

    def add(self, keys: np.ndarray, vals: np.ndarray) -> None:
        self._k.append(keys)
        self._v.append(vals)
        self._n += len(keys)
        if self._n >= self.COMPACT or len(self._k) >= 1024:  # many small arrays cost ~100 bytes each
            self.compact()

    def compact(self) -> None:
        if not self._k:
            return
        keys = np.concatenate([self.keys] + self._k)
        vals = np.concatenate([self.vals] + self._v, axis=-1)
        self._k, self._v, self._n = [], [], 0
        self.keys, inv = np.unique(keys, return_inverse=True)
        inv = inv.reshape(-1)
        if vals.ndim == 1:
            self.vals = np.bincount(inv, vals, minlength=len(self.keys))
        else:
            self.vals = np.stack([np.bincount(inv, v, minlength=len(self.keys)) for v in vals])


class _Labels:
    """Contiguous labels for raw ids in order of first appearance (mapped to sorted ranks at the end)."""

    def __init__(self) -> None:
        self.index: dict[int, int] = {}

    def __call__(self, ids: np.ndarray) -> np.ndarray:
        index = self.index
        return np.fromiter((index.setdefault(i, len(index)) for i in ids.tolist()), np.int64, len(ids))

    def ranks(self) -> tuple[np.ndarray, np.ndarray]:
        """``(sorted raw ids, rank of each first-appearance label)``."""
        raw = np.fromiter(self.index, np.int64, len(self.index))
        order = np.argsort(raw, kind="stable")
        rank = np.empty(len(raw), np.int64)
        rank[order] = np.arange(len(raw))
        return raw[order], rank


_KEY = np.int64(1 << 31)


def evaluate_stream(frames: Callable[[], Iterable[tuple[int, np.ndarray, np.ndarray, np.ndarray]]],
                    num_frames: int, metrics: str | Iterable[str] = METRIC_FAMILIES, threshold: float = 0.5,
                    name: str = "") -> dict[str, dict]:
    """:func:`evaluate_data` on a stream of frames, in memory bounded by ids, not frames (issue 17).

    ``frames()`` returns an iterable of ``(frame_index, gt_ids, pred_ids, similarity)`` for the
    frames that have any rows, in increasing ``frame_index`` (0-based, ``< num_frames``); frames
    left out count as empty. It is called once, or twice with HOTA (its per-frame assignment needs
    the whole-sequence alignment of pass one). Results equal :func:`evaluate_data` on the same
    frames exactly (same matching, same summation order); the one per-detection array kept is the
    matched similarity of each HOTA match (8 bytes), for LocA's sum. CLEAR matching, Identity pair
    counts and HOTA's alignment are accumulated per id pair (Luiten et al. 2021, eq. 9-12).
    Errors as :func:`prepare_sequence` (the first frame with a repeated id).
    """
    fams = parse_families(metrics)
    glab, plab = _Labels(), _Labels()
    clear = _ClearState(threshold)
    id_pairs, potential = _PairSums(), _PairSums()
    g_counts, p_counts = _PairSums(), _PairSums()
    n_gdet = n_pdet = 0
    pred_dup: int | None = None
    for t, g_raw, p_raw, sim in frames():
        g_raw = np.asarray(g_raw, np.int64).reshape(-1)
        p_raw = np.asarray(p_raw, np.int64).reshape(-1)
        sim = np.clip(np.asarray(sim, np.float64).reshape(len(g_raw), len(p_raw)), 0.0, 1.0)
        if len(set(g_raw.tolist())) < len(g_raw):
            raise InputError(f"frame index {t}: a ground-truth id occurs twice", path=name or None, field="gt_ids")
        if pred_dup is None and len(set(p_raw.tolist())) < len(p_raw):
            pred_dup = t
        g, p = glab(g_raw), plab(p_raw)
        n_gdet += len(g)
        n_pdet += len(p)
        g_counts.add(g, np.ones(len(g)))
        p_counts.add(p, np.ones(len(p)))
        clear.grow(len(glab.index))
        clear.frame(g, p, sim)
        if sim.size:
            r, c = np.nonzero(sim >= threshold)
            id_pairs.add(g[r] * _KEY + p[c], np.ones(len(r)))
            denom = sim.sum(0)[None, :] + sim.sum(1)[:, None] - sim
            sim_iou = np.zeros_like(sim)
            m = denom > _EPS
            sim_iou[m] = sim[m] / denom[m]
            potential.add((g[:, None] * _KEY + p[None, :]).ravel(), sim_iou.ravel())
    if pred_dup is not None:
        raise InputError(f"frame index {pred_dup}: a tracker id occurs twice", path=name or None, field="pred_ids")
    n_g, n_t = len(glab.index), len(plab.index)
    g_vals, g_rank = glab.ranks()
    p_vals, p_rank = plab.ranks()
    for acc in (id_pairs, potential, g_counts, p_counts):
        acc.compact()

    def ranked(keys: np.ndarray) -> np.ndarray:
        """First-appearance pair keys -> ``g_rank * n_t + p_rank`` (the in-memory engine's index)."""
        return g_rank[keys // _KEY] * n_t + p_rank[keys % _KEY]

    out: dict[str, dict] = {}
    empty = n_pdet == 0 or n_gdet == 0
    for fam in fams:
        if fam == "clear":
            out[fam] = _clear_empty(n_gdet, n_pdet, n_g) if empty else clear.result(n_g, num_frames)
        elif fam == "identity":
            res = {"IDTP": 0, "IDFN": n_gdet, "IDFP": n_pdet}
            if not empty:
                idtp = _matching_total(id_pairs.keys // _KEY, id_pairs.keys % _KEY, id_pairs.vals)
                res.update(IDTP=idtp, IDFN=n_gdet - idtp, IDFP=n_pdet - idtp)
            out[fam] = _identity_final(res)
        else:
            out[fam] = _hota_stream(frames, empty, n_gdet, n_pdet, n_t, ranked(potential.keys), potential.vals,
                                    g_rank, p_rank, g_vals, p_vals, g_counts, p_counts)
    return out


def _matching_total(rows: np.ndarray, cols: np.ndarray, weight: np.ndarray) -> int:
    """Maximum total weight of a one-to-one matching of a sparse non-negative integer bipartite
    graph, solved per connected component (the same optimum as one assignment on the dense
    matrix, without the ``G x T`` matrix)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if not len(rows):
        return 0
    ur, r = np.unique(rows, return_inverse=True)
    uc, c = np.unique(cols, return_inverse=True)
    n_r = len(ur)
    graph = coo_matrix((np.ones(len(r)), (r.reshape(-1), n_r + c.reshape(-1))), shape=(n_r + len(uc),) * 2)
    _, comp = connected_components(graph, directed=False)
    edge_comp = comp[r.reshape(-1)]
    order = np.argsort(edge_comp, kind="stable")
    cuts = np.flatnonzero(np.diff(edge_comp[order])) + 1
    total = 0
    for part in np.split(order, cuts):
        rr, ri = np.unique(r.reshape(-1)[part], return_inverse=True)
        cc, ci = np.unique(c.reshape(-1)[part], return_inverse=True)
        m = np.zeros((len(rr), len(cc)))
        m[ri.reshape(-1), ci.reshape(-1)] = weight[part]
        a, b = linear_sum_assignment(-m)
        total += int(m[a, b].sum())
    return total


def _hota_stream(frames, empty: bool, n_gdet: int, n_pdet: int, n_t: int, pot_keys: np.ndarray,
                 pot_vals: np.ndarray, g_rank: np.ndarray, p_rank: np.ndarray, g_vals: np.ndarray,
                 p_vals: np.ndarray, g_counts: _PairSums, p_counts: _PairSums, alphas: np.ndarray = ALPHAS) -> dict:
    """HOTA pass two over the stream (see :func:`hota_metrics`, whose arithmetic it repeats)."""
    n_a = len(alphas)
    res = {k: np.zeros(n_a) for k in _HOTA_ARRAYS + ("HOTA_TP", "HOTA_FN", "HOTA_FP")}
    if empty:
        res["HOTA_FN"] = n_gdet * np.ones(n_a)
        res["HOTA_FP"] = n_pdet * np.ones(n_a)
        res["LocA"] = np.ones(n_a)
        return _hota_final(res)
    gt_count = np.zeros(len(g_rank))
    gt_count[g_rank[g_counts.keys]] = g_counts.vals
    tr_count = np.zeros(len(p_rank))
    tr_count[p_rank[p_counts.keys]] = p_counts.vals
    order = np.argsort(pot_keys)
    pot_keys, pot_vals = pot_keys[order], pot_vals[order]
    alignment = pot_vals / (gt_count[pot_keys // n_t] + tr_count[pot_keys % n_t] - pot_vals)
    thr = np.asarray(alphas)[:, None] - _EPS
    matched = _PairSums(n_a)
    ms_parts: list[np.ndarray] = []
    tp = np.zeros(n_a)
    for _, g_raw, p_raw, sim in frames():
        g_raw = np.asarray(g_raw, np.int64).reshape(-1)
        p_raw = np.asarray(p_raw, np.int64).reshape(-1)
        if not (len(g_raw) and len(p_raw)):
            continue
        sim = np.clip(np.asarray(sim, np.float64).reshape(len(g_raw), len(p_raw)), 0.0, 1.0)
        g = np.searchsorted(g_vals, g_raw)
        p = np.searchsorted(p_vals, p_raw)
        al = alignment[np.searchsorted(pot_keys, (g[:, None] * n_t + p[None, :]).ravel())].reshape(sim.shape)
        rows, cols = linear_sum_assignment(-(al * sim))
        ms = sim[rows, cols]
        ok = ms[None, :] >= thr
        tp += ok.sum(1)
        matched.add(g[rows] * n_t + p[cols], ok.astype(float))
        ms_parts.append(ms)
        if len(ms_parts) >= 1024:
            ms_parts = [np.concatenate(ms_parts)]
    matched.compact()
    ms = np.concatenate(ms_parts) if ms_parts else np.zeros(0)
    res["HOTA_TP"] = tp
    res["HOTA_FN"] = n_gdet - tp
    res["HOTA_FP"] = n_pdet - tp
    loc = np.array([(ms * (ms >= thr[a, 0])).sum() for a in range(n_a)])  # = (ok * ms).sum(1), row by row
    pair, mc = matched.keys, matched.vals
    return _hota_association(res, tp, loc, mc, gt_count[pair // n_t][None, :], tr_count[pair % n_t][None, :])
