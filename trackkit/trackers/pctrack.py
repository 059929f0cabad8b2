"""PC-Track in tracking-by-detection form: LMOT3D + external object lists as priors.

Seed ``/work/shared/seeds/000_cfec5edbbe82154e.txt``: §III-A1 eq. 4 (prior/detection fusion,
:mod:`trackkit.priors.fusion`) and §III-B eqs. 6-8 (prior-conditioned association,
:mod:`trackkit.association.prior`), §IV-B1 (POLG object lists). Per frame ``t``:

1. the prior is the object list usable at ``t`` (``ObjectListStream.at(t)``: latest arrived list,
   propagated by its velocities) or the one passed to :meth:`PCTrack.update`;
2. detections are fused with it (never dropped); unexplained, reliable priors become
   low-score candidates (score below ``high_score``: they can extend a track, never start one).
   The tracker keeps the source's :class:`~trackkit.priors.fusion.AgreementHistory` (per source id,
   the frames it agreed with a detection): ids without a record get no fusion weight, produce no
   candidates and their velocity is not used by the association, so lists that carry no
   information (random boxes, fresh ids) leave the tracker close to plain LMOT3D;
3. association: on LMOT3D's admissible pairs, the logit of the association head in
   ``prior_mode`` (``motion`` | ``appearance`` | ``unified``) and its row-wise softmax with a
   "no track" column (eq. 8); pairs with ``P >= match_threshold`` enter LMOT3D's two-stage
   cascade (confident detections first), solved by JV / greedy on the negated logits (the
   softmax is a per-detection normalisation: comparing ``P`` across detections, as greedy
   matching does, would rank a detection with one candidate above a better pair in a crowded
   row);
   A pair of a track and a prior-only candidate is admitted only if the prior was measured
   after the track's last *detection* (``priors.age < frame - det_frame``): a delayed list that is
   older than the detector's own last sighting carries no new evidence that the object still
   exists (without this rule, delay-2 lists kept Car tracks alive two frames past their end:
   +600 FP on the PointRCNN training sequences). With undelayed lists (age 0) the rule never
   binds;
4. update / birth / deletion / reporting are LMOT3D's. A track updated from a prior candidate
   keeps its previous 2D box and score (as a coasting track reports them) and
   ``Tracks.det_index = -2 - prior_row``.

Without priors (``None`` or an empty list) a frame is exactly an LMOT3D frame
(``tests/test_pctrack.py`` checks identical outputs on a KITTI sequence).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..association.prior import (
    FEATURES,
    AssociationHead,
    PairInputs,
    aligned_giou_pairs,
    box_pair_logits,
    default_head,
    pair_features,
    row_softmax,
)
from ..core import Detections, Tracks
from ..geometry.boxes3d import giou3d_pairs
from ..lifecycle import TrackBank
from ..motion.kalman3d import BlockBox3DModel, Box3DModel
from ..priors.fusion import (
    SOURCE_PRIOR,
    AgreementHistory,
    FusedDetections,
    PriorFusionConfig,
    fuse_priors,
    stream_tables,
)
from ..priors.objects import ObjectList, ObjectListStream, ground_axes
from ..priors.sequence import SequenceFusion, fuse_sequence
from . import register_tracker
from .ab3d import TrackBank3D
from .lmot3d import LMOT3D, LMOT3DConfig, cascade_pairs

_GIOU, _DVEL, _PSIM = FEATURES.index("giou"), FEATURES.index("dvel"), FEATURES.index("prior_sim")
_ALL_FEATURES = [True] * len(FEATURES)
_NO_FUSION = object()  # _fused_in_advance: no list to fuse with at this frame

__all__ = ["PCTrack", "PCTrackConfig", "detection_gt_ids", "fit_pctrack_head", "training_pairs"]


@lru_cache(maxsize=32)
def _sure_logit(null_logit: float, threshold: float) -> float:
    """A logit above which a lone pair's row-softmax probability ``sigmoid(l - null_logit)`` is certainly
    ``>= threshold`` (the threshold's logit plus 1e-6, many orders above the rounding of the softmax);
    +inf when no logit can be sure (``threshold >= 1``), -inf when every pair passes (``threshold <= 0``)."""
    if threshold <= 0.0:
        return -np.inf
    if threshold >= 1.0:
        return np.inf
    return float(null_logit) + float(np.log(threshold / (1.0 - threshold))) + 1e-6


@dataclass
class PCTrackConfig(LMOT3DConfig):
    """LMOT3D's settings plus the prior ones.

    Attributes:
        prior_mode: "motion" | "appearance" | "unified" (seed §III-B2).
        head_path: ``.npz`` head from :func:`fit_pctrack_head` / ``AssociationHead.save``; None: the
            hand-set :func:`~trackkit.association.prior.default_head` of ``prior_mode``.
        match_threshold: smallest row-softmax probability of an accepted pair.
        null_logit: logit of the "no track" column of the row softmax.
        motion_scale: metres per unit of the motion distance feature.
        sigma_growth: prior sigma growth per frame of propagation (None: the lists' own).
        keep_score: a track updated from a prior candidate keeps its last detection score (True)
            or takes the candidate's low score ``fusion.prior_score`` (False).
        exact_giou: when the base ``metric`` is not ``giou3d`` (no GIoU to reuse), the ``giou``
            feature is the exact rotated 3D GIoU (True) or the closed-form heading-aligned one of
            :func:`~trackkit.association.prior.aligned_giou_pairs` (False, default: the exact one
            costs as much as the rest of a Cyclist frame).
        fusion: :class:`~trackkit.priors.fusion.PriorFusionConfig`.
    """

    prior_mode: str = "unified"
    head_path: str | None = None
    match_threshold: float = 0.05
    null_logit: float = -4.0
    motion_scale: float = 1.0
    sigma_growth: float | None = None
    keep_score: bool = True
    exact_giou: bool = False
    fusion: PriorFusionConfig = field(default_factory=PriorFusionConfig)

    @classmethod
    def kitti(cls, class_name: str) -> PCTrackConfig:
        """LMOT3D's KITTI preset of ``class_name`` with the default prior settings.

        PointRCNN scores are log-odds, so ``fusion.score_evidence = "logit"`` (a property of the
        detector, not a fitted value): a detection paired with a prior adds the prior's evidence
        ``sim * max(0, logit(reliability))`` to its score. The one per-class switch is
        ``fusion.candidates`` (prior-only candidates): on for Car and Pedestrian, off for Cyclist. It is *not* a choice made on the sequences it is scored on:
        ``benchmarks/kitti_priors.py --switches loso`` re-derives it leave-one-sequence-out (per
        evaluated sequence, the setting with the higher combined sAMOTA on the other nine training
        sequences, POLG default lists, unified mode, hand-set head) and reports the per-fold
        choice. On the 10 KITTI training sequences (issue 12 re-run, with LMOT3D's issue-14 preset and
        ``score_evidence``): Car on in 10/10 folds with both detectors; Pedestrian on in 2/10
        (PointRCNN) and 10/10 (weak, with its ray-frame ``det_sigma_lateral``; 9/10 with the earlier
        isotropic fusion); Cyclist on in 8/10 (PointRCNN) and 0/10 (weak; 9/10 isotropic). The PointRCNN Pedestrian and
        Cyclist choices are decided by differences that AB3DMOT's drifting track means make a
        lottery (``benchmarks/kitti_priors.py --fixed-means``; ``benchmarks/RESULTS.md``), so the
        preset is unchanged (on for Car and Pedestrian, off for Cyclist); the held-out split should be
        run with ``--switches loso`` (or this preset, never a per-sequence choice). Every other
        constant is class-independent (or the detector's noise model).
        """
        base = LMOT3DConfig.kitti(class_name)
        cfg = cls(**{f.name: getattr(base, f.name) for f in fields(LMOT3DConfig)})
        cfg.fusion = PriorFusionConfig(frame=cfg.frame, prior_score=cfg.high_score - 1.0, det_sigma=0.1,
                                       det_sigma_rel=0.005, gate=0.3, candidates=class_name != "Cyclist",
                                       score_evidence="logit")
        return cfg

    @classmethod
    def paper(cls, class_name: str = "Car") -> PCTrackConfig:
        """The seed's choices where they have a classical counterpart: unified association (its best,
        Table III), eq. 4 with equal alpha = beta, on the KITTI preset of ``class_name``."""
        cfg = cls.kitti(class_name)
        cfg.prior_mode = "unified"
        return cfg


class _PriorBank(TrackBank3D):
    """TrackBank3D that also keeps, per track, the source id of the prior that last updated it and the
    frame of its last update from a detection (one 2-row extra field: one write per update)."""

    def __init__(self, first_id: int = 1) -> None:
        TrackBank.__init__(self, Box3DModel.dim_x, embedding_dim=None, first_id=first_id,
                           cov_width=BlockBox3DModel.cov_width, det_dim=7,
                           extra_fields={"det_boxes2d": 4, "prior": 2})
        self._prior_row = self._layout["prior"][0].start  # prior id; the next row: det_frame
        self.current: FusedDetections | None = None
        self.n_candidates = 0  # prior-only rows of ``current``
        self.keep_score = True
        self.frame = 0  # the tracker's frame number of the current update (for det_frame)
        self._block: np.ndarray | None = None  # (prior id, frame) of every row of ``_block_of`` (_extra)
        self._block_of: FusedDetections | None = None
        self._block_frame = 0

    @property
    def det_frame(self) -> np.ndarray:
        """Frame number of each track's last update from a detection (prior candidates excluded)."""
        return self._f[self._prior_row + 1]

    @property
    def prior_id(self) -> np.ndarray:
        return self._f[self._prior_row]

    def _extra(self, dets, det_rows):
        extra = super()._extra(dets, det_rows)
        cur = self.current
        if cur is None:
            v = np.empty((2, len(det_rows)))  # field-major: the bank writes v.T.T, i.e. v, with one copy
            v[0].fill(-1.0)
            v[1].fill(float(self.frame))
        else:  # update and spawn of one frame gather from one (2, K) block of the fused rows
            if self._block_of is not cur or self._block_frame != self.frame:
                blk = np.empty((2, cur.source.shape[0]))
                blk[0] = cur.prior_ids
                blk[1].fill(float(self.frame))
                self._block, self._block_of, self._block_frame = blk, cur, self.frame
            v = self._block.take(det_rows, axis=1)
        extra["prior"] = v.T
        return extra

    def update(self, rows, dets, det_rows, model, embedding_momentum=None) -> None:  # type: ignore[override]
        cur = self.current
        if cur is None or rows.size == 0 or not self.n_candidates:
            super().update(rows, dets, det_rows, model)
            return
        prior_only = cur.source.take(det_rows) == SOURCE_PRIOR
        if not np.count_nonzero(prior_only):
            super().update(rows, dets, det_rows, model)
            return
        keep_rows = rows[prior_only]
        b2 = self.det_boxes2d[keep_rows].copy()
        sc = self.scores[keep_rows].copy()
        df = self.det_frame[keep_rows].copy()
        super().update(rows, dets, det_rows, model)
        self.det_boxes2d[keep_rows] = b2
        self._f[self._prior_row + 1, keep_rows] = df
        if self.keep_score:
            self.scores[keep_rows] = sc


class PCTrack(LMOT3D):
    """LMOT3D conditioned on external object lists (module docstring).

    ``recorder``: optional ``callable(features (K, F), track_ids (K,), det_rows (K,), fused)``
    called on every prior-conditioned association (training-pair collection).
    """

    def __init__(self, config: PCTrackConfig | None = None) -> None:
        super().__init__(config or PCTrackConfig())
        self.bank = _PriorBank()
        self.stream: ObjectListStream | None = None
        self._tables: list[np.ndarray] | None = None
        self._tables_cfg: PriorFusionConfig | None = None
        self.recorder: Callable | None = None
        self._fused: FusedDetections | None = None
        self._head_key: tuple | None = None
        self._head: AssociationHead | None = None
        self._active: list[bool] = []
        self._prior_age = 0
        self._n_cand = 0
        self._at: list[int] = []
        self._history = AgreementHistory()
        self._seq: SequenceFusion | None = None  # set_priors(stream, frames): every frame fused at once
        self._seq_synced = 0  # fused frames of _seq whose pairs are in _history
        self._seq_sigma: float | None = None  # config.sigma_growth when _seq was built
        self._vel_slice: tuple[str, slice] | None = None

    config: PCTrackConfig  # type: ignore[assignment]

    def reset(self) -> None:
        super().reset()
        self._history.reset()
        self._seq, self._seq_synced = None, 0

    @property
    def history(self) -> AgreementHistory:
        """The source's agreement history (per source id, the frames it agreed with a detection)."""
        self._sync_history()
        return self._history

    def _sync_history(self) -> None:
        """Add to the history the pairs of the frames fused in advance and already tracked."""
        seq = self._seq
        if seq is not None:
            t = min(self.frame_count, len(seq))
            done = next((s for s in seq.slot[t:] if s >= 0), len(seq.frames_of_slot))  # fused frames before t
            if done > self._seq_synced:
                seq.replay(self._history, self._seq_synced, done)
                self._seq_synced = done

    def set_priors(self, stream: ObjectListStream | None, frames: Sequence[Detections] | None = None) -> None:
        """Use ``stream.at(frame)`` as the prior of every following :meth:`update` without one.

        The detection-independent fusion terms of every list (:func:`~trackkit.priors.fusion.stream_tables`)
        are computed in one pass when first needed, not once per frame; a list used at another frame
        than its stamp (delayed, or reused at a lower rate) is propagated and its terms computed when used.

        ``frames``: the detections the following updates will receive, in order, from the tracker's
        first frame (a detection file). Their fusion with the lists is then computed for all frames
        at once (:func:`~trackkit.priors.sequence.fuse_sequence`: the same outputs, bit for bit, at a
        fraction of the per-frame cost); an update whose detections are not ``frames[t]`` (the same
        object), or whose fusion depends on tracker state the pass did not assume, is fused alone.
        """
        self.stream = stream
        self._seq, self._seq_synced = None, 0
        self._tables, self._tables_cfg = None, self.config.fusion
        # the list index per frame up to the last arrival (ObjectListStream.latest_index, looked up once)
        last = -1 if stream is None or not len(stream) else int(stream.arrivals.max())
        self._at = stream.latest_indices(last + 1) if stream is not None and last < (1 << 20) else []
        if stream is not None and len(stream):  # the agreement history's store sized once, not while tracking
            ids = np.concatenate([lst.ids for lst in stream])
            if len(ids):
                self._history.reserve(int(ids.max()))
        if frames is not None and stream is not None and self.frame_count == 0 and not len(self._history.ids):
            # frames without detections are fused only to make candidates (with candidates off, never)
            cand = self.config.fusion.candidates
            used = [self._list_at(t) if cand or len(d) else (None, -1) for t, d in enumerate(frames)]
            ks = sorted({k for lst, k in used if k >= 0})  # lists used at their own stamp: one table pass
            tab = dict(zip(ks, stream_tables([stream[k] for k in ks], self.config.fusion)))
            self._seq = fuse_sequence(frames, [lst for lst, _ in used], [tab.get(k) for _, k in used],
                                      self.config.fusion)
            self._seq_sigma = self.config.sigma_growth

    def _list_at(self, t: int) -> tuple[ObjectList | None, int]:
        """``stream.at(t)`` (None before the first list) and its position in the stream when it is used at
        its own stamp (its table is then the stream's), else -1 (propagated to ``t``)."""
        at = self._at
        k = at[t] if 0 <= t < len(at) else self.stream.latest_index(t)
        if k < 0:
            return None, -1
        lst = self.stream[k]
        sg = self.config.sigma_growth
        if lst.stamp != t or (sg is not None and float(sg) != lst.sigma_growth):  # ObjectList.propagate's no-op test
            return lst.propagate(t, sg), -1
        return lst, k

    def _prior_at(self, t: int) -> tuple[ObjectList | None, np.ndarray | None]:
        """``stream.at(t)`` and its prior table when precomputed (the list is used at its own stamp)."""
        lst, k = self._list_at(t)
        if k < 0:
            return lst, None
        if self._tables is None or self._tables_cfg is not self.config.fusion:  # first use, or a new config
            self._tables, self._tables_cfg = stream_tables(self.stream, self.config.fusion), self.config.fusion
        return lst, self._tables[k]

    @property
    def head(self) -> AssociationHead:
        cfg = self.config
        key = (cfg.head_path, cfg.prior_mode, cfg.motion_scale)
        if self._head is None or self._head_key != key:
            if cfg.head_path:
                head = AssociationHead.load(cfg.head_path)
                head = AssociationHead(head.coef, head.intercept, cfg.prior_mode, head.motion_scale, head.info) \
                    if head.mode != cfg.prior_mode else head
            else:
                head = default_head(cfg.prior_mode, cfg.motion_scale)
            self._head, self._head_key = head, key
            self._active = head.active_list
        return self._head

    def update(self, dets: Detections | None = None, priors: ObjectList | None = None) -> Tracks:
        """One frame; ``priors`` (or ``stream.at(frame)``) conditions fusion and association."""
        if dets is None:
            dets = Detections.empty(with_3d=True)
        self.bank.frame = self.frame_count + 1  # the frame LMOT3D's update is about to advance to
        if self._seq is not None and not self._follows_pass(dets, priors):
            self._sync_history()  # the pass no longer describes the updates: frame by frame from here
            self._seq = None
        if not len(dets) and (not len(self.bank) or not self.config.fusion.candidates):
            # no detections and no candidates (no tracks to extend, candidates never start one; or
            # candidates off): fusion would change nothing, so the list is not even looked up
            self._fused = self.bank.current = None
            return super().update(dets)
        fused = None if self._seq is None else self._fused_in_advance()
        if fused is None:
            table = None
            if priors is None and self.stream is not None:
                priors, table = self._prior_at(self.frame_count)
            if priors is None or len(priors) == 0 or dets.boxes3d is None:  # nothing to condition on
                self._fused = self.bank.current = None
                return super().update(dets)
            self._sync_history()
            # candidates can only extend existing tracks: restricted to the tracked classes (the track
            # classes themselves; repeats do not change the restriction)
            fused = fuse_priors(dets, priors, self.config.fusion, classes=self.bank.classes, history=self._history,
                                table=table)
            if self._seq is not None:  # this frame's pairs are in the history now
                self._seq_synced = self._seq.slot[self.frame_count] + 1
            self._prior_age = priors.age
        elif fused is _NO_FUSION:
            self._fused = self.bank.current = None
            return super().update(dets)
        self.bank.keep_score = self.config.keep_score
        self._fused = self.bank.current = fused
        self._n_cand = self.bank.n_candidates = fused.source.shape[0] - dets.boxes3d.shape[0]  # len(fused) - len(dets)
        try:
            return super().update(fused.dets)
        finally:
            self.bank.current = None

    def _follows_pass(self, dets: Detections, priors: ObjectList | None) -> bool:
        """Whether this update is the one the pass of :meth:`set_priors` was computed for: its
        detections are ``frames[t]`` (the same object), no explicit list, the same fusion config."""
        seq, t, cfg = self._seq, self.frame_count, self.config
        return (priors is None and t < len(seq.frames) and seq.frames[t] is dets and cfg.fusion is seq.cfg
                and cfg.sigma_growth == self._seq_sigma)

    def _fused_in_advance(self):
        """This frame's fusion from the pass of :meth:`set_priors` (``frames``; the update follows it,
        :meth:`_follows_pass`): a :class:`FusedDetections`, ``_NO_FUSION`` (no list to fuse with), or
        None when the frame must be fused alone (a source calibration above 1; tracks of another class
        than the pass restricted the candidates to)."""
        seq, t, cfg = self._seq, self.frame_count, self.config
        s = seq.slot[t]
        if s < 0:
            return _NO_FUSION
        fc, h = cfg.fusion, self._history
        if fc.calibrate and h.calibration(fc.calib_prior) > 1.0:  # kappa > 1: the pass assumed 1
            return None
        with_cand = bool(seq.u[s]) and len(self.bank) > 0
        if with_cand and np.count_nonzero(self.bank.classes != seq.det_class):
            return None  # candidates restricted to other classes than the pass's
        fused = seq.frame(s, with_cand)
        if fc.calibrate:  # the calibration sums as fuse_priors keeps them (this frame's pairs after kappa)
            if seq.pairs[s]:
                h.res_sum = fc.calib_decay * h.res_sum + seq.residual_sum[s]
                h.res_n = fc.calib_decay * h.res_n + seq.pairs[s]
            else:
                h.decay_residuals(fc.calib_decay)
        self._prior_age = seq.age[s]
        return fused

    def _associate(self, dets: Detections, predicted: np.ndarray):
        fused = self._fused
        if fused is None:
            return super()._associate(dets, predicted)
        cfg = self.config
        n_t, n_d = len(self.bank), len(dets)
        keep = dets.scores >= cfg.low_score
        high = keep & (dets.scores >= cfg.high_score)
        i, j, c, _ = self._pairs(cfg.metric, self._loose, dets, keep.nonzero()[0], predicted)
        if len(i) == 0:
            return np.zeros((0, 2), dtype=np.int64), high.nonzero()[0]
        head = self._head if self._head is not None and self._head_key == (
            cfg.head_path, cfg.prior_mode, cfg.motion_scale) else self.head
        record = self.recorder is not None
        on = self._active if not record else _ALL_FEATURES
        giou = None
        if on[_GIOU]:
            if cfg.metric == "giou3d":
                giou = 1.0 - c
            elif cfg.exact_giou:
                giou = giou3d_pairs(predicted, dets.boxes3d, i, j, cfg.frame)
            else:
                giou = aligned_giou_pairs(predicted, dets.boxes3d, i, j, cfg.frame)
        if record:
            prior_only = fused.source == SOURCE_PRIOR
            a, b = ground_axes(cfg.frame)
            gp = slice(a, b + 1, b - a)  # the ground-plane columns as a view (a < b), not a fancy-index copy
            inp = self._pair_inputs(fused, dets, predicted, giou, gp, prior_only)
            feats = pair_features(i, j, inp, head.motion_scale)
            self.recorder(feats, self.bank.ids[i], j, fused)
            logit = head.logits(feats)
        elif np.count_nonzero(fused.source):  # some detection has a prior: its velocity, id, similarity
            vel = det_vel = None
            if on[_DVEL] or on[_DVEL + 1]:
                # the ground-plane velocities (state rows 7:10, model.velocities) as a view of the bank's
                # field-major rows: contiguous (2, T), no copy
                vel = self.bank.field_rows("x")[self._vel_rows(cfg.frame)].T
                # a prior's velocity is used only once its source id has a record of agreeing with detections
                # (det_vel_weight: the agreement factor; 0 on rows without a prior)
                det_vel = fused.velocities
            logit = box_pair_logits(i, j, predicted, dets.boxes3d, giou, head, cfg.frame, track_vel=vel,
                                    det_vel=det_vel, det_vel_weight=fused.agreement,
                                    track_prior_id=self.bank.prior_id, det_prior_id=fused.prior_ids,
                                    det_prior_sim=fused.similarity * (fused.source == 2) if on[_PSIM] else None,
                                    det_prior_only=(fused.source == SOURCE_PRIOR).astype(np.float64)
                                    if on[_PSIM + 1] else None,
                                    det_scores=dets.scores)
        else:  # no detection has a prior: the prior features are 0
            logit = box_pair_logits(i, j, predicted, dets.boxes3d, giou, head, cfg.frame, det_scores=dets.scores)
        # eq. 8's row-normalised affinity gates the pairs. With one pair per detection P is
        # sigmoid(logit - null_logit), increasing in the logit: when every logit clears the threshold's
        # logit by a margin far above rounding (_sure_logit), every P >= match_threshold and the softmax
        # is not needed (the same decisions, hence the same bits)
        sure = _sure_logit(cfg.null_logit, cfg.match_threshold)
        if len(j) <= 64 and float(np.minimum.reduce(logit)) >= sure and len(set(j.tolist())) == len(j):
            ok = None
        else:
            ok = row_softmax(logit, j, n_d, cfg.null_logit) >= cfg.match_threshold
        if self._n_cand and self._prior_age >= 1:
            # a candidate is evidence of existence only if it was measured after the track's last
            # detection (a list older than the detector's own last sighting adds nothing: with a
            # delay it would keep tracks alive after the object has gone). Every track's last detection
            # is at most frame_count - 1, so with a list of age < 1 the mask is all True: not built
            fresh = (fused.source[j] != SOURCE_PRIOR) | (self._prior_age < self.frame_count - self.bank.det_frame[i])
            ok = fresh if ok is None else ok & fresh
        if ok is not None and np.count_nonzero(ok) < len(ok):
            i, j, logit = i[ok], j[ok], logit[ok]
        cost = -logit  # ... and the assignment maximises the summed logits of the admitted pairs
        return cascade_pairs(i, j, cost, high, keep, n_t, n_d, np.inf, np.inf, cfg.matcher)

    def _vel_rows(self, frame: str) -> slice:
        """The state rows of the ground-plane velocities (rows 7:10, as ``Box3DModel.velocities``, at the
        frame's axes; cached)."""
        cached = self._vel_slice
        if cached is None or cached[0] != frame:
            a, b = ground_axes(frame)
            cached = self._vel_slice = (frame, slice(7 + a, 7 + b + 1, b - a))
        return cached[1]

    def _pair_inputs(self, fused: FusedDetections, dets: Detections, predicted: np.ndarray, giou, gp,
                     prior_only: np.ndarray) -> PairInputs:
        """The :class:`PairInputs` of a frame (the recorder's full feature matrix)."""
        if not np.count_nonzero(fused.source):  # no detection has a prior: the prior features are 0
            return PairInputs(predicted[:, gp], None, predicted[:, 3:6], predicted[:, 6], None,
                              dets.boxes3d[:, gp], None, dets.boxes3d[:, 3:6], dets.boxes3d[:, 6],
                              None, None, None, dets.scores, giou)
        # a prior's velocity is used only once its source id has a record of agreeing with detections
        det_vel = np.where((fused.agreement >= 0.5)[:, None], fused.velocities, np.nan)
        return PairInputs(predicted[:, gp], self.model.velocities(self.bank.x)[:, gp], predicted[:, 3:6],
                          predicted[:, 6], self.bank.prior_id, dets.boxes3d[:, gp], det_vel, dets.boxes3d[:, 3:6],
                          dets.boxes3d[:, 6], fused.prior_ids, fused.similarity * (fused.source == 2),
                          prior_only.astype(np.float64), dets.scores, giou)


def detection_gt_ids(frames: Sequence[Detections], labels, class_id: int, max_dist: float = 1.5,
                     frame: str = "camera") -> list[np.ndarray]:
    """Per frame, the ground-truth track id of each detection (-1: none), by Hungarian on the
    ground-plane centre distance gated at ``max_dist`` metres. ``labels``: a KITTI label table."""
    from scipy.optimize import linear_sum_assignment

    a, b = ground_axes(frame)
    gt = labels.subset(labels.classes == class_id)
    by = gt.by_frame()
    out = []
    for f, d in enumerate(frames):
        ids = np.full(len(d), -1, dtype=np.int64)
        g = by.get(f)
        if g is not None and len(d):
            dd = np.hypot(d.boxes3d[:, None, a] - g.boxes3d[None, :, a], d.boxes3d[:, None, b] - g.boxes3d[None, :, b])
            r, c = linear_sum_assignment(dd)
            ok = dd[r, c] <= max_dist
            ids[r[ok]] = g.ids[c[ok]]
        out.append(ids)
    return out


def training_pairs(config: PCTrackConfig, frames: Sequence[Detections], gt_ids: Sequence[np.ndarray],
                   stream: ObjectListStream | None) -> tuple[np.ndarray, np.ndarray]:
    """Run PC-Track over one sequence and label every scored pair: 1 when the detection's
    ground-truth id equals the id of the object the track was last updated from."""
    tracker = PCTrack(config)
    tracker.set_priors(stream, frames=frames)
    track_gt: dict[int, int] = {}
    xs, ys = [], []
    cur_gt: list[np.ndarray] = [np.zeros(0, dtype=np.int64)]

    def rec(feats, track_ids, det_rows, fused):
        g = cur_gt[0]
        dr = fused.det_row[det_rows]
        det_gt = np.append(g, -1)[np.where(dr >= 0, dr, len(g))]  # -1 for candidates (and frames without detections)
        prior_gt = fused.prior_ids[det_rows]  # POLG keeps the ground-truth ids of the objects
        det_gt = np.where((det_gt < 0) & (fused.source[det_rows] == SOURCE_PRIOR), prior_gt, det_gt)
        tg = np.array([track_gt.get(int(t), -2) for t in track_ids], dtype=np.int64)
        xs.append(feats)
        ys.append((tg == det_gt) & (det_gt >= 0))

    tracker.recorder = rec
    for f, dets in enumerate(frames):
        cur_gt[0] = gt_ids[f]
        tracker.update(dets)
        bank = tracker.bank
        fused = tracker._fused
        for tid, di in zip(bank.ids.tolist(), bank.det_index.tolist()):
            if bank is not None and di >= 0:
                rows = np.nonzero(dets.index == di)[0]
                if len(rows):
                    track_gt[tid] = int(gt_ids[f][rows[0]])
            elif di <= -2 and fused is not None:
                track_gt[tid] = int(fused.prior_ids[len(dets) + np.nonzero(fused.prior_index[len(dets):] == -2 - di)[0][0]]) \
                    if (fused.prior_index[len(dets):] == -2 - di).any() else track_gt.get(tid, -2)
    if not xs:
        from ..association.prior import FEATURES
        return np.zeros((0, len(FEATURES))), np.zeros(0, dtype=bool)
    return np.concatenate(xs), np.concatenate(ys)


def fit_pctrack_head(root: str | Path, seqs: Sequence[str], class_name: str,
                     streams: dict[str, ObjectListStream], mode: str = "unified",
                     config: PCTrackConfig | None = None, C: float = 1.0) -> AssociationHead:
    """Fit the association head of ``mode`` on the sequences ``seqs`` of a KITTI root (training
    sequences only: never fit on a sequence you evaluate)."""
    from ..association.prior import fit_head
    from ..io.kitti import KITTI_CLASSES, label_path, read_kitti_labels
    from .run3d import kitti_sequence_frames

    cfg = config or PCTrackConfig.kitti(class_name)
    cfg.prior_mode = mode
    xs, ys = [], []
    for seq in seqs:
        frames = kitti_sequence_frames(root, seq, class_name)
        gt = detection_gt_ids(frames, read_kitti_labels(label_path(Path(root), seq)), KITTI_CLASSES[class_name],
                              frame=cfg.frame)
        x, y = training_pairs(cfg, frames, gt, streams.get(seq))
        xs.append(x)
        ys.append(y)
    return fit_head(np.concatenate(xs), np.concatenate(ys), mode, C, cfg.motion_scale,
                    {"class": class_name, "seqs": list(seqs)})


register_tracker("pctrack", PCTrack, PCTrackConfig)
