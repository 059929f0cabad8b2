"""Track management over a struct of arrays: birth, confirmation, lost buffer, deletion, ids.

:class:`TrackBank` holds every live track of a tracker in two field-major tables (floats: Kalman
state, compact covariance, score, last detection box; ints: ids, classes, counters, states) and
changes them with vectorized operations; no per-track Python object exists. Tracks stay in birth
order, which keeps assignment tie-breaking identical to per-object reference trackers (SORT).

Counter semantics follow SORT (Bewley et al. 2016): ``hits`` and ``hit_streak`` count updates
*after* the birth detection; ``time_since_update`` is 0 on a frame the track was matched.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .core import Detections, Tracks, TrackState
from .errors import InputError
from .motion.kalman import BoxMotionModel

# plain ints for the hot path (IntEnum attribute access costs a Python call each time)
_TENTATIVE, _CONFIRMED, _LOST = int(TrackState.TENTATIVE), int(TrackState.CONFIRMED), int(TrackState.LOST)


@dataclass
class LifecycleConfig:
    """When tracks are confirmed, kept and deleted.

    Attributes:
        min_hits: matched updates after birth before a track is confirmed.
        max_age: frames a confirmed track survives unmatched (the lost buffer; LMOT: 30).
        tentative_max_age: frames an unconfirmed track survives unmatched (0: dies on its first miss).
    """

    min_hits: int = 1
    max_age: int = 30
    tentative_max_age: int = 0


# rows of the int table (age and time_since_update adjacent: one add advances both)
_IDS, _CLASSES, _HITS, _HIT_STREAK, _AGE, _TSU, _STATE, _DET_INDEX = range(8)
_INT_FIELDS = ("ids", "classes", "hits", "hit_streak", "age", "time_since_update", "state", "det_index")


def _int_field(row: int, doc: str) -> property:
    def get(self: TrackBank) -> np.ndarray:
        return self._i[row]

    def put(self: TrackBank, value) -> None:
        self._i[row] = value

    return property(get, put, doc=doc)


def _float_field(name: str, doc: str) -> property:
    def get(self: TrackBank) -> np.ndarray:
        rows, vector = self._layout[name]
        v = self._f[rows]
        return v.T if vector else v

    def put(self: TrackBank, value) -> None:
        rows, vector = self._layout[name]
        value = np.asarray(value, dtype=np.float64)
        self._f[rows] = value.T if vector else value

    return property(get, put, doc=doc)


class TrackBank:
    """All live tracks of one tracker, with vectorized life-cycle operations.

    Storage is field-major: every per-track quantity is a row (or a block of rows) of one float
    table ``(n_float, N)`` (state, compact covariance, score, last detection box, extra fields) and
    one int table ``(8, N)`` (ids, classes, counters, state, det_index). Birth, deletion, gathering
    and scattering the matched tracks are then one or two NumPy calls whatever the number of
    fields, and the per-field arrays the filters see (``x`` is ``(N, dim)``, a transposed view)
    have contiguous columns, so a frame with a handful of tracks costs few, fast calls.
    Attributes (``x``, ``P``, ``ids``, ``scores``, ``state``, ...) are views into the tables:
    reading and item assignment work as on plain arrays.

    ``cov_width`` (default: the model's compact covariance width, given by the tracker) keeps
    ``P`` as ``(N, cov_width)`` rows of the float table; None keeps a dense ``(N, dim, dim)``
    array instead, which trackers that warp the states (camera-motion compensation) need.
    """

    def __init__(self, dim_x: int, embedding_dim: int | None = None, first_id: int = 1,
                 cov_width: int | None = None, det_dim: int = 4,
                 extra_fields: dict[str, int] | None = None) -> None:
        self.dim_x = dim_x
        self.embedding_dim = embedding_dim
        self.cov_width = cov_width
        self._next_id = first_id
        self._first_id = first_id
        self._layout, self._n_float = _float_layout(dim_x, cov_width, det_dim, extra_fields)
        self._alloc(0)

    def _alloc(self, n: int) -> None:
        self._f = np.zeros((self._n_float, n))
        self._i = np.zeros((len(_INT_FIELDS), n), dtype=np.int64)
        self._i[_DET_INDEX] = -1
        self._P = None if self.cov_width else np.zeros((n, self.dim_x, self.dim_x))
        self.embeddings = None if self.embedding_dim is None else np.zeros((n, self.embedding_dim))

    def reset(self) -> None:
        self._next_id = self._first_id
        self._alloc(0)

    def __len__(self) -> int:
        return int(self._i.shape[1])

    @property
    def next_id(self) -> int:
        """The id the next born track gets (ids are given out consecutively, in birth order)."""
        return self._next_id

    ids = _int_field(_IDS, "Track ids (positive, stable for a track's life).")
    classes = _int_field(_CLASSES, "Class id of each track (from its birth detection).")
    hits = _int_field(_HITS, "Matched updates after the birth detection.")
    hit_streak = _int_field(_HIT_STREAK, "Consecutive matched frames (SORT's hit_streak).")
    age = _int_field(_AGE, "Frames since birth.")
    time_since_update = _int_field(_TSU, "Frames since the last matched update (0: matched this frame).")
    state = _int_field(_STATE, "TrackState of each track (int).")
    det_index = _int_field(_DET_INDEX, "Input index of this frame's detection, -1 if unmatched.")
    x = _float_field("x", "Kalman states ``(N, dim_x)``.")
    scores = _float_field("scores", "Score of the last detection each track was updated from.")
    det_boxes = _float_field("det_boxes", "Box of the last detection each track was updated from.")

    @property
    def P(self) -> np.ndarray:
        """Covariances: ``(N, cov_width)`` compact rows, or dense ``(N, dim, dim)``."""
        return self._f[self._layout["P"][0]].T if self.cov_width else self._P

    @P.setter
    def P(self, value: np.ndarray) -> None:
        value = np.asarray(value, dtype=np.float64)
        if not self.cov_width:
            self._P = value
        elif value.ndim == 3:
            raise ValueError("this track bank keeps compact covariances; a dense one (e.g. after a "
                             "camera-motion warp) needs TrackBank(..., cov_width=None)")
        else:
            self._f[self._layout["P"][0]] = value.T

    def field_rows(self, name: str) -> np.ndarray:
        """The rows of float field ``name`` in the field-major table, ``(width, N)``: a view, no copy (for
        kernels that read a field row by row, e.g. ``field_rows("x")[7:10]``, the velocities)."""
        return self._f[self._layout[name][0]]

    def densify(self, model: BoxMotionModel) -> None:
        """Switch in place from compact covariance rows to a dense ``(N, dim, dim)`` ``P``
        (``cov_width`` becomes None); every other field keeps its values bitwise.

        For trackers that run the compact fast path until something needs dense covariances, e.g.
        the first camera-motion warp (AMF); a no-op on a bank that is dense already. Subclasses
        that cache rows of the float table must read them again afterwards (the rows move).
        """
        if not self.cov_width:
            return
        old = self._layout
        det_rows = old["det_boxes"][0]
        extra = {name: (rows.stop - rows.start if vector else None) for name, (rows, vector) in old.items()
                 if name not in ("x", "P", "scores", "det_boxes")}
        layout, n_float = _float_layout(self.dim_x, None, det_rows.stop - det_rows.start, extra or None)
        dense_P = model.dense(self.P)
        f = np.empty((n_float, len(self)))
        for name, (rows, _) in layout.items():
            f[rows] = self._f[old[name][0]]
        self._layout, self._n_float, self._f, self.cov_width, self._P = layout, n_float, f, None, dense_P

    def boxes(self, model: BoxMotionModel) -> np.ndarray:
        """Every track's box from its state (``(N, 4)`` for 2D models)."""
        return model.boxes_t(self._f[self._layout["x"][0]]).T

    def take(self, rows: np.ndarray) -> TrackBank:
        """The tracks ``rows`` as a detached bank (copies, two gathers whatever the fields; for
        reporting several fields of the same tracks)."""
        sub = object.__new__(type(self))
        sub.__dict__.update(self.__dict__)
        sub._f, sub._i = self._f[:, rows], self._i[:, rows]
        sub._P = None if self._P is None else self._P[rows]
        sub.embeddings = None if self.embeddings is None else self.embeddings[rows]
        return sub

    def ensure_embeddings(self, dim: int) -> None:
        """Start keeping track embeddings ``(N, dim)`` (zero rows for the tracks alive now: "no
        look yet"); a no-op when the bank keeps them already. Raises on a different ``dim``."""
        if self.embeddings is None:
            self.embedding_dim = int(dim)
            self.embeddings = np.zeros((len(self), self.embedding_dim))
        elif self.embeddings.shape[1] != dim:
            raise InputError(f"detection embeddings have {dim} dimensions, the tracks' "
                             f"{self.embeddings.shape[1]}", field="embeddings")

    @property
    def confirmed(self) -> np.ndarray:
        return self.state != _TENTATIVE

    def _extra(self, dets, det_rows: np.ndarray) -> dict[str, np.ndarray]:
        """Values ``(K, width)`` of subclass fields for the tracks updated / born from ``det_rows``."""
        return {}

    # -- the frame's operations ------------------------------------------------------------
    def predict(self, model: BoxMotionModel) -> None:
        """Advance every track one frame with the motion model; clear this frame's matches."""
        if not len(self):
            return
        if self.cov_width:
            model.predict_t(self._f[self._layout["x"][0]], self._f[self._layout["P"][0]])
        else:
            model.predict_inplace(self.x, self._P)
        ints = self._i
        np.multiply(ints[_HIT_STREAK], ints[_TSU] == 0, out=ints[_HIT_STREAK])
        ints[_AGE:_TSU + 1] += 1
        ints[_DET_INDEX].fill(-1)

    def update(self, rows: np.ndarray, dets: Detections, det_rows: np.ndarray, model: BoxMotionModel,
               embedding_momentum: float | None = None) -> None:
        """Kalman-update tracks ``rows`` with detections ``det_rows`` (both int arrays)."""
        if rows.size == 0:
            return
        layout = self._layout
        boxes_t = dets.boxes_t[:, det_rows]
        sub = self._f[:, rows]  # every float field of the matched tracks, one gather
        sx = layout["x"][0]
        if self.cov_width:
            sp = layout["P"][0]
            sub[sx], sub[sp] = model.update_t(sub[sx], sub[sp], boxes_t)
        else:
            x, self._P[rows] = model.update(sub[sx].T, self._P[rows], boxes_t.T)
            sub[sx] = x.T
        sub[layout["scores"][0]] = dets.scores[det_rows]
        sub[layout["det_boxes"][0]] = boxes_t
        for name, value in self._extra(dets, det_rows).items():
            sub[layout[name][0]] = value.T
        self._f[:, rows] = sub
        ints = self._i
        ints[_HITS:_HIT_STREAK + 1, rows] += 1
        ints[_TSU, rows] = 0
        ints[_DET_INDEX, rows] = dets.index[det_rows]
        if self.embeddings is not None and dets.embeddings is not None:
            new = _unit(dets.embeddings[det_rows])
            if embedding_momentum is None:
                self.embeddings[rows] = new
            else:
                self.embeddings[rows] = _unit(embedding_momentum * self.embeddings[rows]
                                              + (1.0 - embedding_momentum) * new)

    def spawn(self, dets: Detections, det_rows: np.ndarray, model: BoxMotionModel) -> np.ndarray:
        """Start tentative tracks from detections ``det_rows``; returns their new ids."""
        n = int(det_rows.size)
        if n == 0:
            return np.zeros(0, dtype=np.int64)
        layout = self._layout
        boxes_t = dets.boxes_t[:, det_rows]
        new_f = np.empty((self._n_float, n))
        if self.cov_width:
            new_f[layout["x"][0]], new_f[layout["P"][0]] = model.initiate_compact_t(boxes_t)
        else:
            x, P = model.initiate(boxes_t.T)
            new_f[layout["x"][0]] = x.T
            self._P = np.concatenate([self._P, P])
        new_f[layout["scores"][0]] = dets.scores[det_rows]
        new_f[layout["det_boxes"][0]] = boxes_t
        for name, value in self._extra(dets, det_rows).items():
            new_f[layout[name][0]] = value.T
        new_i = np.zeros((len(_INT_FIELDS), n), dtype=np.int64)
        ids = np.arange(self._next_id, self._next_id + n, dtype=np.int64)
        self._next_id += n
        new_i[_IDS] = ids
        new_i[_CLASSES] = dets.classes[det_rows]
        new_i[_STATE] = _TENTATIVE
        new_i[_DET_INDEX] = dets.index[det_rows]
        self._f = np.concatenate((self._f, new_f), axis=1)
        self._i = np.concatenate((self._i, new_i), axis=1)
        if self.embeddings is not None:
            emb = (np.zeros((n, self.embedding_dim)) if dets.embeddings is None
                   else _unit(dets.embeddings[det_rows]))
            self.embeddings = np.concatenate([self.embeddings, emb])
        return ids

    def remove(self, mask: np.ndarray) -> None:
        """Delete the tracks where ``mask`` is True (order of the others is kept)."""
        if not np.count_nonzero(mask):
            return
        keep = ~mask
        self._f = self._f[:, keep]
        self._i = self._i[:, keep]
        if self._P is not None:
            self._P = self._P[keep]
        if self.embeddings is not None:
            self.embeddings = self.embeddings[keep]

    def step_states(self, cfg: LifecycleConfig) -> None:
        """Confirm, lose and delete tracks after this frame's updates (call once per frame)."""
        if not len(self):
            return
        ints = self._i
        tsu, state = ints[_TSU], ints[_STATE]
        # confirmed or lost after this frame: already established, or enough hits to confirm
        established = (state != _TENTATIVE) | (ints[_HITS] >= cfg.min_hits)
        np.copyto(state, np.where(tsu == 0, _CONFIRMED, _LOST), where=established)
        dead = tsu > np.where(established, cfg.max_age, cfg.tentative_max_age)
        self.remove(dead)

    # -- reporting ---------------------------------------------------------------------------
    def report(self, model: BoxMotionModel, mask: np.ndarray, detection_boxes: bool = False) -> Tracks:
        """The tracks selected by ``mask`` as :class:`Tracks`.

        Boxes come from the filtered state, or with ``detection_boxes`` from the detection each
        matched track was updated from this frame (unmatched tracks keep the predicted box).
        """
        rows = mask.nonzero()[0]
        f, ints = self._f[:, rows], self._i[:, rows]
        layout = self._layout
        boxes = model.boxes_t(f[layout["x"][0]]).T if rows.size else np.zeros((0, 4))
        if detection_boxes and rows.size:
            matched = ints[_TSU] == 0
            boxes[matched] = f[layout["det_boxes"][0]].T[matched]
        return Tracks(ints[_IDS], boxes, f[layout["scores"][0]], ints[_CLASSES],
                      ints[_STATE].astype(np.int8), ints[_DET_INDEX])


def _float_layout(dim_x: int, cov_width: int | None, det_dim: int,
                  extra_fields: dict[str, int | None] | None) -> tuple[dict[str, tuple], int]:
    """Rows of each float field (``name -> (row or slice, is_vector)``) and the table's row count."""
    layout: dict[str, tuple] = {}
    row = 0
    for name, width in [("x", dim_x), ("P", cov_width or 0), ("scores", None), ("det_boxes", det_dim),
                        *(extra_fields or {}).items()]:
        if width is None:
            layout[name] = (row, False)
            row += 1
        elif width:
            layout[name] = (slice(row, row + width), True)
            row += width
    return layout, row


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    return v / np.where(norm > 0, norm, 1.0)
