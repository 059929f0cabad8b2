"""AB3DMOT-class 3D tracker: 3D Kalman + 3D GIoU / IoU / distance + JV or greedy, per class.

The baseline of Weng et al. (AB3DMOT, IROS 2020) composed from the shared core: the AB3DMOT
constant-velocity model (:class:`~trackkit.motion.kalman3d.Box3DModel`, run in its bit-identical
block-diagonal form :class:`~trackkit.motion.kalman3d.BlockBox3DModel`), an affinity matrix
between predicted tracks and detections, one assignment, and :class:`~trackkit.lifecycle.TrackBank`
for birth / confirmation / deletion. Its published KITTI settings per class
(:meth:`AB3DConfig.kitti`): Car GIoU >= -0.2 with Hungarian, min_hits 3, max_age 2;
Pedestrian GIoU >= -0.4 greedy, min_hits 1, max_age 4; Cyclist centre distance <= 2 m
Hungarian, min_hits 3, max_age 4, each assignment solved on the full affinity matrix and
thresholded afterwards (``assignment="full"``). With these, ``ab3d`` reproduces AB3DMOT's own
output on the KITTI files here row for row (``tests/test_tracking3d.py``). As in AB3DMOT, tracks are reported while
``time_since_update < max_age`` (lost tracks with their predicted box) once they have
``min_hits`` detections (counting the birth one), or during the first ``min_hits`` frames.

Tracks are reported as :class:`~trackkit.core.Tracks` with ``boxes3d`` (the filtered or
predicted box), ``boxes`` (the 2D box of the last detection the track was updated from),
``velocities`` and ``det_index`` (the input row, -1 if not updated this frame). Detections of
different classes are never associated (class-aware costs), so one tracker can take
multi-class input; the per-class constants of the KITTI setting are applied by running one
tracker per class (:class:`PerClassTracker3D`).
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..association.sparse import match_sparse
from ..core import Detections, Tracks, TrackState
from ..errors import InputError
from ..geometry.boxes3d import (
    Frame,
    candidate_pairs,
    giou3d_candidates,
    giou3d_matrix,
    giou3d_pairs,
    iou3d_matrix,
    iou3d_pairs,
)
from ..lifecycle import LifecycleConfig, TrackBank, _float_field
from ..motion.kalman3d import BlockBox3DModel, Box3DModel, Box3DNoise
from . import register_tracker
from .base import ConfigChecked

__all__ = ["AB3D", "AB3DConfig", "PerClassTracker3D", "Tracker3D", "affinity_pairs", "match_pairs"]


class _Dets3D:
    """The view of :class:`Detections` the track bank sees: ``boxes`` are the 3D boxes."""

    __slots__ = ("_boxes_t", "boxes", "boxes2d", "classes", "embeddings", "index", "scores")

    def __init__(self, dets: Detections) -> None:
        self.boxes = dets.boxes3d
        self.boxes2d = dets.boxes
        self.scores = dets.scores
        self.classes = dets.classes
        self.index = dets.index
        self.embeddings = None
        self._boxes_t = None

    @property
    def boxes_t(self) -> np.ndarray:
        if self._boxes_t is None:  # once per frame: update and spawn both gather from it
            self._boxes_t = np.ascontiguousarray(self.boxes.T)
        return self._boxes_t


class TrackBank3D(TrackBank):
    """:class:`TrackBank` whose measurement is the 3D box; also keeps each track's last 2D box."""

    det_boxes2d = _float_field("det_boxes2d", "2D box of the last detection each track was updated from.")

    def __init__(self, first_id: int = 1) -> None:
        super().__init__(Box3DModel.dim_x, embedding_dim=None, first_id=first_id,
                         cov_width=BlockBox3DModel.cov_width, det_dim=7, extra_fields={"det_boxes2d": 4})

    def _extra(self, dets, det_rows):
        return {"det_boxes2d": dets.boxes2d[det_rows]}

    def update(self, rows, dets, det_rows, model, embedding_momentum=None) -> None:  # type: ignore[override]
        super().update(rows, dets if isinstance(dets, _Dets3D) else _Dets3D(dets), det_rows, model)

    def spawn(self, dets, det_rows, model):  # type: ignore[override]
        return super().spawn(dets if isinstance(dets, _Dets3D) else _Dets3D(dets), det_rows, model)


def _geometric_centres(boxes: np.ndarray, frame: Frame) -> np.ndarray:
    """Box centres ``(N, 3)``; camera boxes store the bottom centre, so lift it by half the height."""
    c = boxes[:, :3].copy()
    if frame == "camera":
        c[:, 1] -= boxes[:, 5] / 2.0
    return c


def affinity_pairs(metric: str, tracks3d: np.ndarray, dets3d: np.ndarray, threshold: float,
                   frame: Frame = "camera", groups: tuple[np.ndarray, np.ndarray] | None = None):
    """Admissible track/detection pairs as ``(rows, cols, cost, limit)`` (sparse: never N x M).

    ``giou3d`` / ``iou3d``: cost ``1 - affinity``, admissible when the affinity is ``>= threshold``
    (limit ``1 - threshold``); ``dist3d``: distance of the boxes' geometric centres (as AB3DMOT),
    admissible when ``<= threshold`` metres. Only candidate pairs are evaluated (AABB sweep with a provable GIoU bound, see
    :func:`~trackkit.geometry.boxes3d.giou3d_candidates`). With ``groups = (track labels,
    detection labels)`` only pairs with equal labels (classes, or sequences tracked side by side)
    are considered, all groups in one search.
    """
    limit = float(threshold) if metric == "dist3d" else 1.0 - float(threshold)
    if metric == "giou3d":
        i, j, g = giou3d_candidates(tracks3d, dets3d, threshold, frame, groups)
        ok = g >= threshold
        return i[ok], j[ok], 1.0 - g[ok], limit
    if metric == "iou3d":
        i, j, g = iou3d_pairs(tracks3d, dets3d, frame, groups=groups)
        ok = (g >= threshold) & (g > 0)
        return i[ok], j[ok], 1.0 - g[ok], limit
    if metric == "dist3d":  # between geometric centres (camera boxes store the bottom centre)
        pt, pd = _geometric_centres(tracks3d, frame), _geometric_centres(dets3d, frame)
        i, j = candidate_pairs(pt[:, [0, 2, 0, 2]], pd[:, [0, 2, 0, 2]], margin=threshold, groups=groups)
        d = np.sqrt(((pt[i] - pd[j]) ** 2).sum(axis=1))
        ok = d <= threshold
        return i[ok], j[ok], d[ok], limit
    raise InputError(f"unknown 3D metric {metric!r}; choose giou3d, iou3d or dist3d", field="metric")


def match_pairs(rows: np.ndarray, cols: np.ndarray, cost: np.ndarray, n_rows: int, n_cols: int,
                limit: float, method: str = "jv"):
    """Assignment over listed admissible pairs: exact JV (:func:`~trackkit.association.sparse.match_sparse`)
    for ``"jv"`` / ``"hungarian"``, cheapest-pair-first for ``"greedy"``.

    Returns ``(pairs (K, 2), unmatched_rows, unmatched_cols)`` like :func:`.matching.match`.
    """
    if method == "greedy":
        if rows.size == 0:
            return np.zeros((0, 2), dtype=np.int64), np.arange(n_rows), np.arange(n_cols)
        keep = cost <= limit
        rows, cols, cost = rows[keep], cols[keep], cost[keep]
        row_used = np.zeros(n_rows, dtype=bool)
        col_used = np.zeros(n_cols, dtype=bool)
        out = []
        for k in np.argsort(cost, kind="stable").tolist():
            r, c = rows[k], cols[k]
            if not row_used[r] and not col_used[c]:
                row_used[r] = col_used[c] = True
                out.append((r, c))
        pairs = np.asarray(out, dtype=np.int64).reshape(-1, 2)
        pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
        return pairs, (~row_used).nonzero()[0], (~col_used).nonzero()[0]
    if method not in ("jv", "hungarian"):
        raise InputError(f"unknown matching method {method!r}", field="matcher")
    if rows.size == 0:
        return np.zeros((0, 2), dtype=np.int64), np.arange(n_rows), np.arange(n_cols)
    return match_sparse(rows, cols, cost, n_rows, n_cols, limit)


@dataclass
class AB3DConfig:
    """AB3DMOT's settings (defaults: its KITTI Car configuration).

    Attributes:
        metric: "giou3d" | "iou3d" | "dist3d".
        threshold: admissible affinity (GIoU/IoU ``>=``) or distance (``<=``, metres).
        matcher: "jv" (optimal, as AB3DMOT's Hungarian) | "hungarian" | "greedy".
        min_hits: detections (including the birth one) before a track is reported.
        max_age: a track is kept (and reported) while unmatched for fewer than this many frames.
        score_thresh: detections below are ignored (AB3DMOT: none, i.e. -inf).
        frame: "camera" (KITTI) or "lidar" box frame for the geometry.
        report_lost: report tracks not matched this frame with their predicted box (AB3DMOT: yes).
        assignment: "admissible" solves the assignment over the admissible pairs only (exact for
            the thresholded problem, sparse: scales to 10,000 boxes a frame); "full" is AB3DMOT's
            rule: scipy's ``linear_sum_assignment`` on the dense affinity of all pairs, then the
            pairs under the threshold are dropped (a pair the threshold rejects can still change
            which other pairs the solver picks). The KITTI presets use "full" to reproduce AB3DMOT.
        class_aware: only associate tracks and detections of the same class (always: the same
            setting as the 2D trackers', where it is optional).
    """

    metric: str = "giou3d"
    threshold: float = -0.2
    matcher: str = "jv"
    min_hits: int = 3
    max_age: int = 2
    score_thresh: float = -np.inf
    frame: str = "camera"
    report_lost: bool = True
    assignment: str = "admissible"
    class_aware: bool = True

    def __post_init__(self) -> None:
        if not self.class_aware:
            raise InputError("3D trackers never associate boxes of different classes; class_aware=False "
                             "is not available (run one tracker over all boxes with one class id instead)",
                             field="class_aware")

    @classmethod
    def kitti(cls, class_name: str) -> AB3DConfig:
        """AB3DMOT's published KITTI configuration for ``Car``, ``Pedestrian`` or ``Cyclist``."""
        table = {
            "Car": {"metric": "giou3d", "threshold": -0.2, "matcher": "jv", "min_hits": 3, "max_age": 2},
            "Pedestrian": {"metric": "giou3d", "threshold": -0.4, "matcher": "greedy", "min_hits": 1, "max_age": 4},
            "Cyclist": {"metric": "dist3d", "threshold": 2.0, "matcher": "jv", "min_hits": 3, "max_age": 4},
        }
        if class_name not in table:
            raise InputError(f"no KITTI setting for class {class_name!r}", field="class")
        return cls(**table[class_name], assignment="full")

    @classmethod
    def nuscenes(cls, class_name: str, frame: str = "lidar") -> AB3DConfig:
        """nuScenes settings (2 Hz key frames, ``[0, 1]`` scores, all classes); see :data:`NUSCENES_DISTANCE`.

        Centre distance with CenterPoint's per-class gates, greedy matching, births from
        scores >= 0.3 only (AB3DMOT has one score threshold for association and birth; at the
        default -inf every low-score CenterPoint box starts a track: 9,376 tracks over three
        scenes, median length 2 frames), tracks kept 3 frames (CenterPoint's ``max_age``).
        """
        return cls(metric="dist3d", threshold=nuscenes_distance(class_name), matcher="greedy", min_hits=1,
                   max_age=3, score_thresh=0.3, frame=frame)


#: centre-distance gates (metres) per nuScenes class: CenterPoint's nuScenes tracking values
#: (Yin et al. 2021, ``NUSCENE_CLS_VELOCITY_ERROR``) for the seven tracked classes; the three
#: static classes get 1 m (cones, barriers) or the truck value (construction vehicles).
NUSCENES_DISTANCE: dict[str, float] = {"car": 4.0, "truck": 4.0, "bus": 5.5, "trailer": 3.0, "pedestrian": 1.0,
                                       "motorcycle": 13.0, "bicycle": 3.0, "construction_vehicle": 4.0,
                                       "traffic_cone": 1.0, "barrier": 1.0}
_NUSCENES_ALIASES = {"Car": "car", "Pedestrian": "pedestrian", "Cyclist": "bicycle"}


def nuscenes_distance(class_name: str) -> float:
    """The gate of a nuScenes class name (KITTI's Car / Pedestrian / Cyclist are accepted too)."""
    name = _NUSCENES_ALIASES.get(class_name, class_name)
    if name not in NUSCENES_DISTANCE:
        raise InputError(f"no nuScenes setting for class {class_name!r}; classes: {', '.join(NUSCENES_DISTANCE)}",
                         field="class")
    return NUSCENES_DISTANCE[name]


_TENTATIVE = int(TrackState.TENTATIVE)  # a plain int: IntEnum attribute access costs a call per frame

_EMPTY_TRACKS = Tracks(np.zeros(0, dtype=np.int64), np.zeros((0, 4)), np.zeros(0), np.zeros(0, dtype=np.int64),
                       np.zeros(0, dtype=np.int8), np.zeros(0, dtype=np.int64), boxes3d=np.zeros((0, 7)),
                       velocities=np.zeros((0, 3)))


class Tracker3D(ConfigChecked):
    """Shared frame loop of the 3D trackers: predict, associate (subclass), update, birth, report.

    After each :meth:`update`, ``born_ids`` / ``born_rows`` are the ids of the tracks started
    that frame and the detection rows they started from.
    """

    config: AB3DConfig
    born_ids: np.ndarray = np.zeros(0, dtype=np.int64)
    born_rows: np.ndarray = np.zeros(0, dtype=np.int64)

    def __init__(self, noise: Box3DNoise | None = None) -> None:
        self.model = BlockBox3DModel(noise or Box3DNoise())
        self.bank = TrackBank3D()
        self.frame_count = 0

    def reset(self) -> None:
        self.bank.reset()
        self.frame_count = 0

    @property
    def lifecycle(self) -> LifecycleConfig:
        # TrackBank counts hits after birth and deletes when time_since_update > max_age
        key = (self.config.min_hits, self.config.max_age)
        cached = getattr(self, "_lifecycle", None)
        if cached is None or cached[0] != key:  # rebuilt only when the config changes
            cached = self._lifecycle = (key, LifecycleConfig(
                min_hits=max(key[0] - 1, 0), max_age=key[1] - 1, tentative_max_age=key[1] - 1))
        return cached[1]

    def _pairs(self, metric: str, threshold: float, dets: Detections, det_rows: np.ndarray,
               predicted: np.ndarray):
        """Admissible ``(track rows, det rows, cost, limit)`` of the same class."""
        tc, dc = self.bank.classes, dets.classes[det_rows]
        limit = float(threshold) if metric == "dist3d" else 1.0 - float(threshold)
        if len(tc) and len(dc):
            lo = tc.min()
            one = lo == tc.max() == dc.min() == dc.max()  # one class (the per-class KITTI case)
            i, j, c, _ = affinity_pairs(metric, predicted, dets.boxes3d[det_rows], threshold,
                                        self.config.frame,  # type: ignore[arg-type]
                                        None if one else (tc, dc))  # several: one class-aware search
            return i, det_rows[j], c, limit
        e = np.zeros(0, dtype=np.int64)
        return e, e, np.zeros(0), limit

    def update(self, dets: Detections | None = None) -> Tracks:
        """Advance one frame with this frame's detections (``boxes3d`` required; may be empty)."""
        if dets is None:
            dets = Detections.empty(with_3d=True)
        if dets.boxes3d is None:
            raise InputError("3D trackers need Detections.boxes3d", field="boxes3d")
        self.frame_count += 1
        bank = self.bank
        if not len(bank) and not len(dets):  # nothing to track: nothing changes (most frames of rare classes)
            self.born_ids = self.born_rows = _EMPTY_TRACKS.ids
            return _EMPTY_TRACKS
        bank.predict(self.model)
        predicted = self.model.boxes(bank.x) if len(bank) else np.zeros((0, 7))
        pairs, born = self._associate(dets, predicted)
        d3 = _Dets3D(dets)
        bank.update(pairs[:, 0], d3, pairs[:, 1], self.model)
        self.born_rows = np.sort(born)
        self.born_ids = bank.spawn(d3, self.born_rows, self.model)
        bank.step_states(self.lifecycle)
        report = bank.state != _TENTATIVE
        if self.frame_count <= self.config.min_hits:  # as AB3DMOT: no warm-up at the sequence start
            report = np.ones(len(bank), dtype=bool)
        return self._report(report)

    def _associate(self, dets: Detections, predicted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(pairs (K, 2) track row / det row, det rows that start tracks)``."""
        raise NotImplementedError  # pragma: no cover

    def _report(self, mask: np.ndarray, max_lost: int | None = None, lost_penalty: float = 0.0) -> Tracks:
        """Tracks in ``mask`` (and, with ``max_lost``, unmatched for at most that many frames)."""
        bank = self.bank
        if max_lost is not None:
            mask = mask & (bank.time_since_update <= max_lost)
        sel = bank.take(mask.nonzero()[0])
        x = sel.x
        scores = sel.scores
        if lost_penalty:
            scores = scores - lost_penalty * sel.time_since_update
        return Tracks(sel.ids, sel.det_boxes2d, scores, sel.classes, sel.state.astype(np.int8),
                      sel.det_index, boxes3d=self.model.boxes(x), velocities=self.model.velocities(x))

    def update_array(self, dets: np.ndarray) -> np.ndarray:
        """``(N, 9)`` ``x, y, z, l, w, h, yaw, score, class`` in; ``(M, 10)`` ``x, y, z, l, w, h,
        yaw, id, score, class`` out (class-aware, 3D only)."""
        dets = np.asarray(dets, dtype=np.float64).reshape(-1, 9)
        d = Detections(np.zeros((len(dets), 4)), dets[:, 7], dets[:, 8], boxes3d=dets[:, :7], has_2d=False)
        t = self.update(d)
        return np.column_stack([t.boxes3d, t.ids.astype(float), t.scores, t.classes.astype(float)])


class AB3D(Tracker3D):
    """AB3DMOT-class baseline: one assignment on the 3D affinity, every unmatched detection a new track."""

    def __init__(self, config: AB3DConfig | None = None) -> None:
        self.config = config or AB3DConfig()
        super().__init__()

    def _report(self, mask, max_lost=None, lost_penalty=0.0):
        return super()._report(mask, None if self.config.report_lost else 0)

    def _associate(self, dets, predicted):
        cfg = self.config
        if np.isfinite(cfg.score_thresh):
            ok = (dets.scores >= cfg.score_thresh).nonzero()[0]
        else:
            ok = np.arange(len(dets))
        if cfg.assignment not in ("full", "admissible"):
            raise InputError(f"assignment must be full or admissible, not {cfg.assignment!r}", field="assignment")
        if cfg.assignment == "full" and cfg.matcher != "greedy":  # (greedy: the same either way)
            pairs = self._full_assignment(dets, ok, predicted)
            unmatched = np.ones(len(dets), dtype=bool)
            unmatched[pairs[:, 1]] = False
            born = unmatched.nonzero()[0]
            return pairs, born[np.isin(born, ok)] if len(ok) < len(dets) else born
        i, j, c, limit = self._pairs(cfg.metric, cfg.threshold, dets, ok, predicted)
        pairs, _, unmatched = match_pairs(i, j, c, len(self.bank), len(dets), limit, cfg.matcher)
        return pairs, unmatched[np.isin(unmatched, ok)] if len(ok) < len(dets) else unmatched


    def _full_assignment(self, dets, det_rows: np.ndarray, predicted: np.ndarray) -> np.ndarray:
        """AB3DMOT's association: per class, ``linear_sum_assignment`` on the negated dense
        affinity (detections x tracks, its orientation, so ties break as in AB3DMOT), then pairs
        with affinity under the threshold dropped. Returns ``(K, 2)`` track row / det row."""
        cfg, tc = self.config, self.bank.classes
        dc = dets.classes[det_rows]
        floor = -cfg.threshold if cfg.metric == "dist3d" else cfg.threshold  # affinity = -distance
        out = []
        for dj, ti, aff in affinity_blocks(cfg.metric, dets.boxes3d[det_rows], predicted, dc, tc,
                                           cfg.frame):  # type: ignore[arg-type]
            dj = det_rows[dj]
            r, c = linear_sum_assignment(-aff)
            keep = aff[r, c] >= floor
            out.append(np.array((ti[c[keep]], dj[r[keep]])).T)
        return np.concatenate(out).astype(np.int64).reshape(-1, 2) if out else np.zeros((0, 2), dtype=np.int64)


def affinity_matrix(metric: str, a: np.ndarray, b: np.ndarray, frame: Frame = "camera") -> np.ndarray:
    """Dense AB3DMOT affinity ``(len(a), len(b))``: GIoU / IoU, or minus the distance of the boxes'
    geometric centres for ``dist3d`` (camera boxes store the bottom centre)."""
    if metric == "giou3d":
        return giou3d_matrix(a, b, frame)
    if metric == "iou3d":
        return iou3d_matrix(a, b, frame)
    if metric == "dist3d":
        pa, pb = _geometric_centres(a, frame), _geometric_centres(b, frame)
        return -np.sqrt(((pa[:, None, :] - pb[None, :, :]) ** 2).sum(axis=2))
    raise InputError(f"unknown 3D metric {metric!r}; choose giou3d, iou3d or dist3d", field="metric")


def affinity_blocks(metric: str, a: np.ndarray, b: np.ndarray, ga: np.ndarray, gb: np.ndarray,
                    frame: Frame = "camera") -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per label shared by ``ga`` and ``gb`` (ascending): ``(rows of a, rows of b, dense affinity)``,
    each block the :func:`affinity_matrix` of those rows, with the values of all blocks computed in
    one call (a pair's value does not depend on the other pairs of the call)."""
    if len(a) == 0 or len(b) == 0:
        return []
    if ga.min() == ga.max() == gb.min() == gb.max():  # one label: one block
        return [(np.arange(len(a)), np.arange(len(b)), affinity_matrix(metric, a, b, frame))]
    i, j = (ga[:, None] == gb[None, :]).nonzero()  # row-major: each label's block in matrix order
    if len(i) == 0:
        return []
    if metric == "giou3d":
        values = giou3d_pairs(a, b, i, j, frame)
    elif metric == "iou3d":
        values = iou3d_pairs(a, b, frame, i, j)[2]
    elif metric == "dist3d":
        pa, pb = _geometric_centres(a, frame), _geometric_centres(b, frame)
        values = -np.sqrt(((pa[i] - pb[j]) ** 2).sum(axis=1))
    else:
        raise InputError(f"unknown 3D metric {metric!r}; choose giou3d, iou3d or dist3d", field="metric")
    label = ga[i]
    order = np.argsort(label, kind="stable")
    starts = np.flatnonzero(np.r_[True, label[order][1:] != label[order][:-1]])
    bounds = np.r_[starts, len(order)].tolist()
    out = []
    for s, e in pairwise(bounds):
        sel = order[s:e]
        rows, cols = np.unique(i[sel]), np.unique(j[sel])
        out.append((rows, cols, values[sel].reshape(len(rows), len(cols))))
    return out


class PerClassTracker3D:
    """One tracker per class id (the per-class constants of AB3DMOT's KITTI setting).

    ``factories`` maps a class id to a zero-argument tracker constructor; detections of other
    classes are passed through untracked only if ``default`` is given. Ids stay unique across
    classes (each class's ids are offset by ``class_id * id_stride``).
    """

    def __init__(self, factories: dict[int, object], default=None, id_stride: int = 10_000_000) -> None:
        self.factories = dict(factories)
        self.default = default
        self.id_stride = id_stride
        self.trackers: dict[int, Tracker3D] = {}
        self.reset()

    def reset(self) -> None:
        self.trackers = {c: f() for c, f in self.factories.items()}  # type: ignore[operator]

    def _tracker(self, c: int):
        if c not in self.trackers:
            if self.default is None:
                raise InputError(f"no tracker for class {c}", field="classes")
            self.trackers[c] = self.default()
        return self.trackers[c]

    def update(self, dets: Detections | None = None) -> Tracks:
        dets = Detections.empty(with_3d=True) if dets is None else dets
        present = set(np.unique(dets.classes).tolist()) | set(self.trackers)
        out = []
        for c in sorted(present):
            tr = self._tracker(int(c))
            t = tr.update(dets.subset(dets.classes == c))
            out.append(Tracks(t.ids + int(c) * self.id_stride, t.boxes, t.scores, t.classes, t.states,
                              t.det_index, t.boxes3d, t.velocities))
        if not out:
            return Tracks.empty(with_3d=True)
        return Tracks(*(np.concatenate([getattr(t, f) for t in out]) for f in
                        ("ids", "boxes", "scores", "classes", "states", "det_index", "boxes3d", "velocities")))


register_tracker("ab3d", AB3D, AB3DConfig)
