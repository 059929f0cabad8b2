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

from collections.abc import Iterable, Mapping, Sequence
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
        s = np.asarray(s, dtype=np.float64)
        if s.size != len(g) * len(p):
            raise InputError(f"frame index {t}: similarity {s.shape} for {len(g)} gt and {len(p)} predictions",
                             path=name or None, field="similarity")
        s_list.append(s.reshape(len(g), len(p)))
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


def _clear(data: SequenceData, threshold: float, want_matches: bool = False):
    res = {k: 0 for k in _CLEAR_INT}
    res["MOTP_sum"] = 0.0
    res["CLR_Frames"] = data.num_frames
    matches: list[tuple[np.ndarray, np.ndarray]] = []
    empty = np.zeros(0, np.int64)
    if data.num_pred_dets == 0 or data.num_gt_dets == 0:
        # TrackEval's early exit: counts only, every ratio 0 except MLR = 1
        res = _clear_final(dict(res, CLR_Frames=0))
        res.update({k: 0.0 for k in res if k not in _CLEAR_INT}, MLR=1.0)
        res["CLR_FN"] = data.num_gt_dets
        res["CLR_FP"] = data.num_pred_dets
        res["ML"] = data.num_gt_ids if data.num_pred_dets == 0 else 0
        matches = [(empty, empty)] * data.num_frames
        return res, matches
    n_gt = data.num_gt_ids
    gt_count = np.zeros(n_gt)
    gt_matched = np.zeros(n_gt)
    gt_frag = np.zeros(n_gt)
    prev_id = np.full(n_gt, -1, np.int64)     # last matched tracker id (any time before): IDSW
    prev_step = np.full(n_gt, -1, np.int64)   # tracker id matched in the previous frame: continuation
    tp = fn = fp = idsw = 0
    motp = 0.0
    thr = threshold - _EPS
    for g, p, sim in zip(data.gt_ids, data.pred_ids, data.similarity):
        if len(g) == 0:
            fp += len(p)
            matches.append((empty, empty))
            continue
        if len(p) == 0:
            fn += len(g)
            gt_count[g] += 1
            matches.append((empty, empty))
            continue
        score = (p[None, :] == prev_step[g][:, None]) * 1000.0 + sim
        score[sim < thr] = 0
        rows, cols = linear_sum_assignment(-score)
        ok = score[rows, cols] > _EPS
        rows, cols = rows[ok], cols[ok]
        mg, mp = g[rows], p[cols]
        last = prev_id[mg]
        idsw += int(np.count_nonzero((last >= 0) & (mp != last)))
        gt_count[g] += 1
        gt_matched[mg] += 1
        was_untracked = prev_step < 0
        prev_id[mg] = mp
        prev_step[:] = -1
        prev_step[mg] = mp
        gt_frag += was_untracked & (prev_step >= 0)
        k = len(mg)
        tp += k
        fn += len(g) - k
        fp += len(p) - k
        if k:
            motp += float(sim[rows, cols].sum())
        if want_matches:
            matches.append((rows.astype(np.int64), cols.astype(np.int64)))
    seen = gt_count > 0
    ratio = gt_matched[seen] / gt_count[seen]
    res.update(CLR_TP=tp, CLR_FN=fn, CLR_FP=fp, IDSW=idsw, MOTP_sum=motp)
    res["MT"] = int(np.count_nonzero(ratio > 0.8))
    res["PT"] = int(np.count_nonzero(ratio >= 0.2)) - res["MT"]
    res["ML"] = n_gt - res["MT"] - res["PT"]
    res["Frag"] = int(np.sum(gt_frag[gt_frag > 0] - 1))
    return _clear_final(res), matches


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
    gc = gt_count[pair // n_t, 0][None, :]
    tc = tr_count[0, pair % n_t][None, :]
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
