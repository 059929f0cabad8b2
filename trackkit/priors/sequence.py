"""Prior/detection fusion of a whole sequence in one vectorised pass (batched :func:`fuse_priors`).

Seed ``/work/shared/seeds/000_cfec5edbbe82154e.txt`` §III-A1 eq. 4, as :mod:`trackkit.priors.fusion`.
At KITTI sizes (a handful of detections and priors a frame) :func:`~trackkit.priors.fusion.fuse_priors`
costs NumPy's fixed cost of about a hundred calls per frame; its work does not depend on the tracker,
so when the frames are known in advance (a detection file) every frame can be fused at once: the
similarity, pre-gate, assignment, agreement history, fusion weights, evidence scores and prior
candidates of all frames are computed on the concatenated pairs, then :meth:`SequenceFusion.frame`
hands out each frame's :class:`~trackkit.priors.fusion.FusedDetections` as slices.

What does depend on the tracker is read at use time, not assumed:

* the candidates are restricted to the classes of the tracker's tracks (``fuse_priors``'s ``classes``):
  the pass restricts them to the sequence's one detection class ``c``; a frame is only served from
  the pass when the tracker has no track (no candidates) or every track has class ``c`` (the sets
  are then equal);
* the source calibration ``kappa`` (``PriorFusionConfig.calibrate``) is a decayed mean over the
  frames the tracker actually fused; the pass assumes ``kappa = 1`` (a source whose stated sigma is
  not too small), and :meth:`SequenceFusion.residuals` gives each frame's contribution so the tracker
  keeps the running sums and falls back to ``fuse_priors`` on a frame whose ``kappa`` exceeds 1.

Everything else is a function of the detections and the lists alone: the chosen pairs depend on the
similarity only, and the agreement history of a source id at frame ``t`` is the number of earlier
frames in which a prior with that id was paired (:class:`~trackkit.priors.fusion.AgreementHistory`),
a count over the pass's pairs. Every per-element operation is the one ``fuse_priors`` performs, in the
same order, so the outputs are bit-identical (``tests/test_priors_sequence.py`` compares every field
of every frame; PC-Track's KITTI outputs are identical with and without the pass). Frames whose
admissible pairs conflict (two detections for one prior, or the reverse) are assigned by
``fuse_priors``' own per-frame JV (:func:`~trackkit.priors.fusion._gated_pairs`).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..core import Detections
from .fusion import (
    _T_BOX,
    _T_BOX0,
    _T_LOG,
    _T_REL,
    _T_SP,
    _T_VARP,
    _T_VX,
    _T_VY,
    AgreementHistory,
    FusedDetections,
    PriorFusionConfig,
    _det_variance,
    _fuse_boxes,
    _fused,
    _fused_scores,
    _fusion_weight,
    _gated_pairs,
    _gated_similarity,
    _lateral_weight,
    _log_sizes,
    _new_detections,
    _pregate,
    _residuals,
    _unpaired,
    prior_table,
)
from .objects import ObjectList, ground_axes

__all__ = ["MAX_PAIRS", "SequenceFusion", "fuse_sequence"]

#: Largest number of detection x prior pairs (summed over frames) fused in one pass; longer or denser
#: sequences are fused frame by frame (at those sizes the per-call cost no longer dominates anyway).
MAX_PAIRS = 1_000_000


class SequenceFusion:
    """The fused frames of one sequence (:func:`fuse_sequence`). ``slot[t]`` is the frame's position
    among the fused frames, -1 where ``fuse_priors`` is not called (no list, an empty list, no 3D boxes).

    Per fused frame ``s``: ``n[s]`` detections, ``k[s]`` candidates (restricted to ``det_class``),
    ``u[s]`` candidates before the class restriction, ``pairs[s]`` detection-prior pairs,
    ``age[s]`` the list's age, ``residual_sum[s]`` the sum of the pairs' normalised residuals.
    """

    def __init__(self) -> None:
        self.frames: list[Detections] = []
        self.frames_of_slot: list[Detections] = []
        self.cfg: PriorFusionConfig | None = None
        self.det_class: int | None = None
        self.slot: list[int] = []
        self.n: list[int] = []
        self.k: list[int] = []
        self.u: list[int] = []
        self.pairs: list[int] = []
        self.age: list[int] = []
        self.residual_sum: list[float] = []
        self._off: list[int] = []  # first output row of each fused frame
        self._pair_off: list[int] = []
        self._pair_ids: np.ndarray = np.zeros(0, dtype=np.int64)
        self._out: tuple = ()

    def __len__(self) -> int:
        return len(self.frames)

    def frame(self, s: int, with_candidates: bool) -> FusedDetections:
        """:func:`fuse_priors`'s output for fused frame ``s`` (without its candidates when
        ``with_candidates`` is False: the tracker has no track to extend)."""
        dets = self.frames_of_slot[s]
        n = self.n[s]
        k = self.k[s] if with_candidates else 0
        if not k and not self.pairs[s]:
            return _fused(dets, *_unpaired(n))
        a = self._off[s]
        b = a + n + k
        boxes, scores, classes, index, boxes3d, emb, source, det_row, p_idx, pids, vel, simil, reli, agr = self._out
        if not k:
            out = _new_detections(dets.boxes, scores[a:b], dets.classes, dets.embeddings, boxes3d[a:b], dets.index,
                                  dets.has_2d)
            det_row = _unpaired(n)[1]
        else:
            out = _new_detections(boxes[a:b], scores[a:b], classes[a:b], None if emb is None else emb[a:b],
                                  boxes3d[a:b], index[a:b], dets.has_2d)
            det_row = det_row[a:b]
        return _fused(out, source[a:b], det_row, p_idx[a:b], pids[a:b], simil[a:b], reli[a:b], vel[a:b], agr[a:b])

    def replay(self, history: AgreementHistory, start: int, stop: int) -> None:
        """Add the pairs of fused frames ``start .. stop - 1`` to ``history`` (what ``fuse_priors``
        would have added frame by frame; the calibration sums are the caller's)."""
        po, ids = self._pair_off, self._pair_ids
        for s in range(start, stop):
            if self.pairs[s]:
                history.add(ids[po[s]:po[s] + self.pairs[s]])


def _frame_of(sizes: np.ndarray) -> np.ndarray:
    return np.repeat(np.arange(len(sizes), dtype=np.int64), sizes)


def _starts(sizes: np.ndarray) -> np.ndarray:
    out = np.zeros(len(sizes), dtype=np.int64)
    np.cumsum(sizes[:-1], out=out[1:])
    return out


def fuse_sequence(frames: Sequence[Detections], lists: Sequence[ObjectList | None],
                  tables: Sequence[np.ndarray | None], cfg: PriorFusionConfig) -> SequenceFusion | None:
    """Fuse every frame of a sequence at once (module docstring).

    ``frames[t]``: the detections of frame ``t``; ``lists[t]``: the object list the tracker uses at
    ``t`` (already propagated to ``t``; None: none), ``tables[t]`` its
    :func:`~trackkit.priors.fusion.prior_table` for ``cfg`` or None (computed here). The history is
    assumed empty at frame 0. Frames are fused in chunks of at most :data:`MAX_PAIRS` detection x
    prior pairs (each chunk starts from the history of the earlier ones), so memory stays bounded on
    long sequences. Returns None when the pass cannot reproduce ``fuse_priors`` (detections of several
    classes with candidates on, mixed embeddings, a list in another frame than ``cfg``, ids too large
    for the pair keys): the caller then fuses frame by frame.
    """
    res = SequenceFusion()
    res.frames, res.cfg = list(frames), cfg
    act = [t for t, (d, lst) in enumerate(zip(frames, lists))
           if lst is not None and len(lst) and d.boxes3d is not None]
    res.slot = [-1] * len(frames)
    for s, t in enumerate(act):
        res.slot[t] = s
    res.frames_of_slot = dl = [frames[t] for t in act]
    if not act:
        return res
    ll = [lists[t] for t in act]
    if any(lst.frame != cfg.frame for lst in ll):
        return None  # fuse_priors raises the error at the frame
    has_emb = [d.embeddings is not None for d in dl]
    if any(has_emb) and (not all(has_emb) or len({d.embeddings.shape[1] for d in dl}) > 1):
        return None  # mixed or different-width embeddings: frame by frame
    if cfg.candidates:
        uc = np.unique(np.concatenate([d.classes for d in dl]))
        if len(uc) > 1:
            return None
        res.det_class = int(uc[0]) if len(uc) else None
    # tables: the given ones; the missing ones (propagated lists) as fuse_priors computes them
    tl = [prior_table(lst, cfg) if tb is None else tb for lst, tb in zip(ll, (tables[t] for t in act))]
    nm = [d.boxes3d.shape[0] * lst.sigma.shape[0] for d, lst in zip(dl, ll)]
    chunks, start, total = [], 0, 0
    for s, c in enumerate(nm):
        if total + c > MAX_PAIRS and s > start:
            chunks.append((start, s))
            start, total = s, 0
        total += c
    chunks.append((start, len(nm)))
    history = AgreementHistory()
    parts = []
    for a, b in chunks:
        part = _fuse_chunk(dl[a:b], ll[a:b], tl[a:b], cfg, res.det_class, history if a else None)
        if part is None:
            return None
        parts.append(part)
        if b < len(nm):  # the next chunk starts from this one's pairs
            ids, po, pairs = part["pair_ids"], part["pair_off"], part["pairs"]
            for s in range(b - a):
                if pairs[s]:
                    history.add(ids[po[s]:po[s] + pairs[s]])
    if len(parts) == 1:
        part = parts[0]
        res._out, res._pair_ids = part["out"], part["pair_ids"]
        res._off, res._pair_off = part["off"], part["pair_off"]
    else:
        res._out = tuple(None if p0 is None else np.concatenate([p["out"][q] for p in parts])
                         for q, p0 in enumerate(parts[0]["out"]))
        res._pair_ids = np.concatenate([p["pair_ids"] for p in parts])
        rows = pairs = 0
        for p in parts:
            res._off += [o + rows for o in p["off"]]
            res._pair_off += [o + pairs for o in p["pair_off"]]
            rows += p["rows"]
            pairs += len(p["pair_ids"])
    for key in ("n", "k", "u", "pairs", "age", "residual_sum"):
        setattr(res, key, [v for p in parts for v in p[key]])
    return res


def _fuse_chunk(dl: list[Detections], ll: list[ObjectList], tl: list[np.ndarray], cfg: PriorFusionConfig,
                det_class: int | None, base: AgreementHistory | None) -> dict | None:
    """:func:`fuse_sequence` of consecutive fused frames; ``base``: the history before the first one."""
    A = len(dl)
    n = np.array([d.boxes3d.shape[0] for d in dl], dtype=np.int64)
    m = np.array([lst.sigma.shape[0] for lst in ll], dtype=np.int64)
    nm = n * m
    T = np.concatenate(tl, axis=1)  # (TABLE_ROWS, sum m): every prior occurrence of the chunk
    D = np.concatenate([d.boxes3d for d in dl])  # (sum n, 7)
    DT = D.T.copy()
    dcls = np.concatenate([d.classes for d in dl])
    pcls = np.concatenate([lst.classes for lst in ll])
    pids_q = np.concatenate([lst.ids for lst in ll])
    det_frame, occ_frame = _frame_of(n), _frame_of(m)
    det_start, occ_start = _starts(n), _starts(m)
    if len(pids_q) and int(pids_q.max()) >= (1 << 62) // (A + 1):
        return None
    a_ax, b_ax = ground_axes(cfg.frame)

    # -- similarity of every same-frame pair, pre-gated (fusion._gated_pairs' operations) --
    pair_start = _starts(nm)  # first pair of each frame
    kloc = np.arange(int(nm.sum()), dtype=np.int64) - np.repeat(pair_start, nm)
    lr, lc = np.divmod(kloc, np.repeat(m, nm))
    gi = lr + np.repeat(det_start, nm)
    gj = lc + np.repeat(occ_start, nm)
    dx = DT[a_ax].take(gi) - T[_T_BOX0 + a_ax].take(gj)
    dx *= dx
    dz = DT[b_ax].take(gi) - T[_T_BOX0 + b_ax].take(gj)
    dz *= dz
    d2 = dx + dz
    sdet2 = _det_variance(DT, cfg)
    s2 = sdet2.take(gi) + T[_T_SP].take(gj)
    kg = _pregate(d2, s2, cfg)
    gr, gc, gd2 = gi.take(kg), gj.take(kg), d2.take(kg)
    gs = _gated_similarity(gr, gc, gd2, s2.take(kg), dcls, pcls, _log_sizes(DT), T[_T_LOG], cfg)
    n_occ = T.shape[1]
    explained = np.zeros(n_occ, dtype=bool)
    if cfg.candidates:
        explained[gc[gs >= cfg.explain]] = True

    # -- one-to-one pairs: direct where the admissible pairs do not conflict, else the frame's own JV --
    ok = gs >= cfg.gate
    R, C, S, D2 = gr[ok], gc[ok], gs[ok], gd2[ok]
    dup = np.zeros(A, dtype=bool)
    if len(R):
        dup[det_frame[(np.bincount(R, minlength=len(D)) > 1).nonzero()[0]]] = True
        dup[occ_frame[(np.bincount(C, minlength=n_occ) > 1).nonzero()[0]]] = True
    if np.count_nonzero(dup):
        keep = ~dup[det_frame.take(R)]
        parts = [(R[keep], C[keep], S[keep], D2[keep])]
        for s in dup.nonzero()[0].tolist():
            i0, j0, ps = int(det_start[s]), int(occ_start[s]), int(pair_start[s])
            ns, ms = int(n[s]), int(m[s])
            d_loc = D[i0:i0 + ns]
            r, c, sim, d2rc, _ = _gated_pairs(d_loc, DT[:, i0:i0 + ns], dcls[i0:i0 + ns], ll[s].boxes3d,
                                              ll[s].classes, d2[ps:ps + ns * ms].reshape(ns, ms),
                                              s2[ps:ps + ns * ms].reshape(ns, ms), tl[s], ms, cfg)
            if r is not None:
                parts.append((r + i0, c + j0, sim, d2rc))
        R, C, S, D2 = (np.concatenate([p[q] for p in parts]) for q in range(4))
        order = np.argsort(det_frame.take(R), kind="stable")
        R, C, S, D2 = R[order], C[order], S[order], D2[order]
    pf = det_frame.take(R)  # frame of each chosen pair (frame-major, each frame in fuse_priors' order)

    # -- agreement history: hits of an id at frame s = earlier frames in which it was paired --
    pair_ids = pids_q.take(C)
    hits = np.zeros(n_occ, dtype=np.int64) if base is None else base.lookup(pids_q)
    pos = pair_ids >= 0
    if np.count_nonzero(pos):
        keys = np.unique(pair_ids[pos] * (A + 1) + pf[pos])
        q = pids_q >= 0
        key0 = pids_q[q] * (A + 1)
        hits[q] += np.searchsorted(keys, key0 + occ_frame[q]) - np.searchsorted(keys, key0)
    agree = np.where(pids_q >= 0, 1.0 - np.exp(-hits / cfg.agree_tau), 0.0)
    rel = np.multiply(T[_T_REL], agree)  # kappa = 1

    # -- the chosen pairs' fused boxes and scores (fuse_priors' arithmetic) --
    var_p, rel_c, agree_c = T[_T_VARP].take(C), rel.take(C), agree.take(C)
    stale = False if cfg.fuse_stale else np.repeat(np.array([lst.age for lst in ll], dtype=np.int64), m).take(C) != 0
    sdet2r = sdet2.take(R)
    w, wp = _fusion_weight(S, var_p, agree_c, sdet2r, cfg, 1.0, stale)
    boxes_all = D.copy()
    boxes_all[R] = _fuse_boxes(DT.take(R, axis=1), T[_T_BOX].take(C, axis=1), w, _lateral_weight(wp, cfg), cfg.frame).T
    scores_all = _fused_scores(np.concatenate([d.scores for d in dl]), R, S, rel_c, cfg)
    e = _residuals(D2, sdet2r, var_p, cfg)

    # -- candidates: reliable priors no detection explains, of the sequence's detection class --
    if cfg.candidates:
        cand = rel >= cfg.min_reliability
        cand[explained] = False
        if cfg.explain > cfg.gate:
            cand[C] = False
        u = np.bincount(occ_frame[cand], minlength=A)
        if det_class is None:
            cand[:] = False
        else:
            cand &= pcls == det_class
        Q = cand.nonzero()[0]
    else:
        u = np.zeros(A, dtype=np.int64)
        Q = np.zeros(0, dtype=np.int64)
    k = np.bincount(occ_frame.take(Q), minlength=A)
    npairs = np.bincount(pf, minlength=A)

    # -- output rows: per frame its detections then its candidates --
    nk = n + k
    off = _starts(nk)
    det_dest = np.arange(len(D), dtype=np.int64) + np.repeat(_starts(k), n)
    cand_dest = np.arange(len(Q), dtype=np.int64) + np.repeat(np.cumsum(n), k)
    q_local = Q - occ_start.take(occ_frame.take(Q))
    rows = int(nk.sum())
    boxes2d_det = np.concatenate([d.boxes for d in dl])
    boxes = np.zeros((rows, 4), dtype=boxes2d_det.dtype)
    boxes[det_dest] = boxes2d_det
    scores = np.empty(rows)
    scores[det_dest] = scores_all
    scores[cand_dest] = cfg.prior_score
    classes = np.empty(rows, dtype=np.result_type(dcls, pcls))
    classes[det_dest] = dcls
    classes[cand_dest] = pcls.take(Q)
    det_index = np.concatenate([d.index for d in dl])
    index = np.empty(rows, dtype=np.result_type(det_index, q_local))
    index[det_dest] = det_index
    index[cand_dest] = -2 - q_local
    boxes3d = np.empty((rows, 7))
    boxes3d[det_dest] = boxes_all
    boxes3d[cand_dest] = T[_T_BOX].take(Q, axis=1).T
    emb = None
    if dl[0].embeddings is not None:
        e_det = np.concatenate([d.embeddings for d in dl])
        emb = np.zeros((rows, e_det.shape[1]), dtype=e_det.dtype)
        emb[det_dest] = e_det
    source = np.zeros(rows, dtype=np.int8)
    det_row = np.full(rows, -1, dtype=np.int64)
    det_row[det_dest] = np.arange(len(D), dtype=np.int64) - np.repeat(det_start, n)
    p_idx = np.full(rows, -1, dtype=np.int64)
    pids = np.full(rows, -1, dtype=np.int64)
    vel = np.full((rows, 2), np.nan)
    simil, reli, agr = np.zeros(rows), np.zeros(rows), np.zeros(rows)
    dr = det_dest.take(R)
    source[dr] = 2  # SOURCE_BOTH
    p_idx[dr] = C - occ_start.take(pf)
    pids[dr] = pair_ids
    vel[dr, 0], vel[dr, 1] = T[_T_VX].take(C), T[_T_VY].take(C)
    simil[dr], reli[dr], agr[dr] = S, rel_c, agree_c
    source[cand_dest] = 1  # SOURCE_PRIOR
    p_idx[cand_dest] = q_local
    pids[cand_dest] = pids_q.take(Q)
    vel[cand_dest, 0], vel[cand_dest, 1] = T[_T_VX].take(Q), T[_T_VY].take(Q)
    simil[cand_dest], reli[cand_dest], agr[cand_dest] = 1.0, rel.take(Q), agree.take(Q)
    out = (boxes, scores, classes, index, boxes3d, emb, source, det_row, p_idx, pids, vel, simil, reli, agr)
    po = _starts(npairs).tolist()
    pairs = npairs.tolist()
    # each frame's residual sum as fuse_priors takes it (np.add.reduce of the frame's pairs, in order)
    residual = [float(np.add.reduce(e[a:a + c])) if c else 0.0 for a, c in zip(po, pairs)]
    return {"out": out, "rows": rows, "n": n.tolist(), "k": k.tolist(), "u": u.tolist(), "pairs": pairs,
            "age": [lst.age for lst in ll], "off": off.tolist(), "pair_off": po, "pair_ids": pair_ids,
            "residual_sum": residual}
