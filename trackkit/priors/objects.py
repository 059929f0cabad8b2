"""External object lists as priors (seed 000, PC-Track, §III-A eq. 1).

An *object list* is what a black-box 3D sensor or a V2X module hands over: a sparse set of
object hypotheses ``o_m = (p_m, s_m, r_m, v_m, c_m, sigma_m)`` — position, size, yaw, planar
velocity, class and the stated estimation uncertainty (eq. 1). Lists may be *delayed* (they
describe frame ``stamp`` but reach the tracker only at frame ``arrival``) and arrive at a lower
rate than the detector (seed §III-B: "noisy or delayed priors"). :class:`ObjectListStream.at`
turns such a stream into "the best prior available at frame t", propagated to t with a
constant-velocity model.

Conventions follow :mod:`trackkit.core`: ``boxes3d`` is ``(M, 7)`` ``x, y, z, l, w, h, yaw`` in
the same frame as ``Detections.boxes3d`` (KITTI camera: bottom centre, ``rotation_y``); velocities
are metres per *frame* in the ground plane — ``(vx, vz)`` for the camera frame, ``(vx, vy)`` for
LiDAR.
"""
from __future__ import annotations

import bisect
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..io.kitti import KITTI_CLASSES

__all__ = ["FRAMES", "PRIOR_CLASSES", "PRIOR_CLASS_NAMES", "ObjectList", "ObjectListStream", "ground_axes"]

# class ids of object lists: trackkit.io.kitti.KITTI_CLASSES (Pedestrian 1, Car 2, Cyclist 3, the ids of
# Detections.classes on KITTI data) extended with the other KITTI label types, for sources that report them
PRIOR_CLASSES: dict[str, int] = {**KITTI_CLASSES, "Van": 4, "Truck": 5, "Person_sitting": 6, "Tram": 7, "Misc": 8}
PRIOR_CLASS_NAMES: dict[int, str] = {v: k for k, v in PRIOR_CLASSES.items()}

FRAMES = ("camera", "lidar")
# box columns the planar velocity moves: camera ground plane is x-z, lidar ground plane is x-y
_GROUND_AXES = {"camera": (0, 2), "lidar": (0, 1)}


def ground_axes(frame: str) -> tuple[int, int]:
    """Box columns of the ground plane of ``frame`` (the axes ``velocities`` refer to)."""
    if frame not in _GROUND_AXES:
        raise InputError(f"unknown frame {frame!r}, expected one of {FRAMES}", field="frame")
    return _GROUND_AXES[frame]


def _float_array(name: str, value, tail: tuple[int, ...], m: int | None) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.size == 0 and arr.ndim != 1 + len(tail):
        arr = arr.reshape((0, *tail))
    if arr.ndim != 1 + len(tail) or arr.shape[1:] != tail:
        shape = "(M" + "".join(f", {d}" for d in tail) + ")"
        raise InputError(f"expected shape {shape}, got {arr.shape}", field=name)
    if m is not None and arr.shape[0] != m:
        raise InputError(f"has {arr.shape[0]} rows, boxes3d has {m}", field=name)
    if arr.size and not np.isfinite(arr).all():
        row = int(np.nonzero(~np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1))[0][0])
        raise InputError(f"non-finite value in row {row}", field=name)
    return arr


def _int_array(name: str, value, m: int) -> np.ndarray:
    raw = np.asarray(value)
    if raw.size == 0:
        raw = raw.reshape(0)
    if raw.ndim != 1 or raw.shape[0] != m:
        raise InputError(f"expected shape ({m},), got {raw.shape}", field=name)
    if raw.dtype.kind == "f":
        if not np.isfinite(raw).all() or (raw != np.round(raw)).any():
            row = int(np.nonzero(~np.isfinite(raw) | (raw != np.round(raw)))[0][0])
            raise InputError(f"expected integers, row {row} is {raw[row]!r}", field=name)
    elif raw.dtype.kind not in "iub":
        raise InputError(f"expected integers, got dtype {raw.dtype}", field=name)
    return raw.astype(np.int64)


def _as_int(name: str, value) -> int:
    try:
        iv = int(value)
    except (TypeError, ValueError):
        raise InputError(f"expected an integer frame, got {value!r}", field=name) from None
    if iv != value:
        raise InputError(f"expected an integer frame, got {value!r}", field=name)
    return iv


@dataclass(frozen=True)
class ObjectList:
    """One external object list (seed 000 eq. 1): ``o = (p, s, yaw, v, class, sigma)``.

    Attributes:
        stamp: frame the list describes (sensor time), the detections' frame index.
        arrival: first frame at which the tracker may use it (``stamp + delay``); ``>= stamp``.
        boxes3d: ``(M, 7)`` ``x, y, z, l, w, h, yaw``, same convention as ``Detections.boxes3d``.
        velocities: ``(M, 2)`` planar velocity, metres per frame: ``(vx, vz)`` (camera), ``(vx, vy)`` (lidar).
        classes: ``(M,)`` int64 ids of :data:`trackkit.io.kitti.KITTI_CLASSES` (Car=2, Pedestrian=1, Cyclist=3).
        sigma: ``(M,)`` position std in metres, as stated by the source.
        ids: ``(M,)`` int64 source object ids, -1 if unknown.
        frame: ``"camera"`` or ``"lidar"`` — which ground plane the velocities live in.
        sigma_growth: metres of std added per frame of propagation (``sigma + sigma_growth * |dt|``,
            the error of a constant-velocity extrapolation with a bounded velocity error); default 0.
        source_stamp: the stamp of the measurement this list was propagated from (``None`` on
            construction means ``stamp``: an unpropagated list). ``age = stamp - source_stamp``.

    Validation (raises :class:`~trackkit.errors.InputError` naming the field): shapes, finite
    values, non-negative sizes and sigma, integer stamps with ``arrival >= stamp``.
    """

    stamp: int
    arrival: int
    boxes3d: np.ndarray
    velocities: np.ndarray
    classes: np.ndarray
    sigma: np.ndarray
    ids: np.ndarray
    frame: str = "camera"
    sigma_growth: float = 0.0
    source_stamp: int | None = None  # always an int after construction

    def __post_init__(self) -> None:
        ground_axes(self.frame)
        stamp = _as_int("stamp", self.stamp)
        arrival = _as_int("arrival", self.arrival)
        if arrival < stamp:
            raise InputError(f"arrival {arrival} is before stamp {stamp}", field="arrival")
        boxes = _float_array("boxes3d", self.boxes3d, (7,), None)
        m = boxes.shape[0]
        if m and (boxes[:, 3:6] < 0).any():
            row = int(np.nonzero((boxes[:, 3:6] < 0).any(axis=1))[0][0])
            raise InputError(f"negative size in row {row}: {boxes[row, 3:6].tolist()}", field="boxes3d")
        vel = _float_array("velocities", self.velocities, (2,), m)
        sigma = _float_array("sigma", self.sigma, (), m)
        if m and (sigma < 0).any():
            row = int(np.nonzero(sigma < 0)[0][0])
            raise InputError(f"negative sigma in row {row}: {sigma[row]}", field="sigma")
        growth = float(self.sigma_growth)
        if not np.isfinite(growth) or growth < 0:
            raise InputError(f"expected a finite value >= 0, got {self.sigma_growth!r}", field="sigma_growth")
        source = stamp if self.source_stamp is None else _as_int("source_stamp", self.source_stamp)
        object.__setattr__(self, "stamp", stamp)
        object.__setattr__(self, "arrival", arrival)
        object.__setattr__(self, "boxes3d", boxes)
        object.__setattr__(self, "velocities", vel)
        object.__setattr__(self, "classes", _int_array("classes", self.classes, m))
        object.__setattr__(self, "sigma", sigma)
        object.__setattr__(self, "ids", _int_array("ids", self.ids, m))
        object.__setattr__(self, "sigma_growth", growth)
        object.__setattr__(self, "source_stamp", source)

    def __len__(self) -> int:
        return int(self.boxes3d.shape[0])

    @property
    def age(self) -> int:
        """Frames between the measurement and ``stamp`` (0 for an unpropagated list)."""
        return self.stamp - self.source_stamp

    @property
    def delay(self) -> int:
        """``arrival - stamp``."""
        return self.arrival - self.stamp

    @property
    def centers(self) -> np.ndarray:
        """``(M, 3)`` box positions ``x, y, z`` (a view)."""
        return self.boxes3d[:, :3]

    def propagate(self, t: int, sigma_growth: float | None = None) -> ObjectList:
        """The list moved to frame ``t`` with constant velocity: ground-plane position += ``(t - stamp) * v``.

        Size, yaw, class, ids and velocities are unchanged; ``sigma`` grows by
        ``sigma_growth * |t - stamp|`` (the list's own ``sigma_growth`` unless given). The result has
        ``stamp = t``, ``arrival = max(arrival, t)`` and remembers ``source_stamp``. Positions
        compose exactly (``propagate(a).propagate(b) == propagate(b)``); sigma composes for steps
        in the same direction.
        """
        t = _as_int("t", t)
        growth = self.sigma_growth if sigma_growth is None else float(sigma_growth)
        dt = t - self.stamp
        if dt == 0 and growth == self.sigma_growth:
            return self
        boxes = self.boxes3d.copy()
        if dt and len(self):
            a, b = ground_axes(self.frame)
            boxes[:, a] += dt * self.velocities[:, 0]
            boxes[:, b] += dt * self.velocities[:, 1]
        sigma = self.sigma + growth * abs(dt) if dt else self.sigma
        return ObjectList(t, max(self.arrival, t), boxes, self.velocities, self.classes, sigma, self.ids,
                          self.frame, growth, self.source_stamp)

    def subset(self, mask_or_idx) -> ObjectList:
        """Rows selected by a boolean mask or an index array (order kept as given)."""
        sel = np.asarray(mask_or_idx)
        if sel.dtype == bool and sel.shape != (len(self),):
            raise InputError(f"mask has shape {sel.shape}, list has {len(self)} objects", field="mask")
        if sel.dtype != bool:
            sel = sel.astype(np.int64).reshape(-1)
        return ObjectList(self.stamp, self.arrival, self.boxes3d[sel], self.velocities[sel], self.classes[sel],
                          self.sigma[sel], self.ids[sel], self.frame, self.sigma_growth, self.source_stamp)

    def of_class(self, *classes: int) -> ObjectList:
        """Only the objects whose class id is one of ``classes``."""
        return self.subset(np.isin(self.classes, np.asarray(classes, dtype=np.int64)))

    @classmethod
    def empty(cls, stamp: int = 0, arrival: int | None = None, frame: str = "camera") -> ObjectList:
        """A list with no objects (``arrival`` defaults to ``stamp``)."""
        return cls(stamp, stamp if arrival is None else arrival, np.zeros((0, 7)), np.zeros((0, 2)),
                   np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0, dtype=np.int64), frame)

    def equals(self, other: ObjectList, atol: float = 0.0) -> bool:
        """Same stamps, frame and rows (floats within ``atol``)."""
        return (self.stamp == other.stamp and self.arrival == other.arrival and self.frame == other.frame
                and len(self) == len(other)
                and np.array_equal(self.classes, other.classes) and np.array_equal(self.ids, other.ids)
                and np.allclose(self.boxes3d, other.boxes3d, rtol=0, atol=atol)
                and np.allclose(self.velocities, other.velocities, rtol=0, atol=atol)
                and np.allclose(self.sigma, other.sigma, rtol=0, atol=atol))


class ObjectListStream:
    """All object lists of one sequence (one source), sorted by arrival then stamp.

    :meth:`at` answers "which prior can the tracker use at frame t": the list with the largest
    ``stamp`` among those with ``arrival <= t`` (ties: the later arrival, then the later one in
    input order), propagated to ``t``. It is O(log n) per call (bisect on the sorted arrivals over
    a precomputed running best).
    """

    def __init__(self, lists: Sequence[ObjectList] = (), frame: str | None = None) -> None:
        lists = list(lists)
        for k, lst in enumerate(lists):
            if not isinstance(lst, ObjectList):
                raise InputError(f"item {k} is a {type(lst).__name__}, not an ObjectList", field="lists")
        frames = {lst.frame for lst in lists}
        if frame is None:
            frame = frames.pop() if len(frames) == 1 else ("camera" if not frames else None)
            if frame is None:
                raise InputError(f"lists mix frames {sorted({lst.frame for lst in lists})}", field="frame")
        else:
            ground_axes(frame)
            if frames - {frame}:
                raise InputError(f"lists in frame {sorted(frames - {frame})}, stream is {frame!r}", field="frame")
        self.frame: str = frame
        order = sorted(range(len(lists)), key=lambda k: (lists[k].arrival, lists[k].stamp, k))
        self._lists: list[ObjectList] = [lists[k] for k in order]
        self._arrivals: list[int] = [lst.arrival for lst in self._lists]
        # best[k]: index (into the sorted lists) of the max-stamp list among the first k + 1; a later
        # index never has an earlier arrival, so ">=" keeps the latest arrival on stamp ties
        best: list[int] = []
        for k, lst in enumerate(self._lists):
            best.append(k if not best or lst.stamp >= self._lists[best[-1]].stamp else best[-1])
        self._best = best

    def __len__(self) -> int:
        return len(self._lists)

    def __iter__(self) -> Iterator[ObjectList]:
        return iter(self._lists)

    def __getitem__(self, k: int) -> ObjectList:
        return self._lists[k]

    def __repr__(self) -> str:
        n = sum(len(lst) for lst in self._lists)
        return f"ObjectListStream({len(self)} lists, {n} objects, frame={self.frame!r})"

    @property
    def stamps(self) -> np.ndarray:
        return np.array([lst.stamp for lst in self._lists], dtype=np.int64)

    @property
    def arrivals(self) -> np.ndarray:
        return np.array(self._arrivals, dtype=np.int64)

    @property
    def n_objects(self) -> int:
        return sum(len(lst) for lst in self._lists)

    def latest(self, t: int) -> ObjectList | None:
        """The list :meth:`at` would use at frame ``t``, unpropagated (``None`` if none arrived yet)."""
        k = self.latest_index(t)
        return None if k < 0 else self._lists[k]

    def latest_index(self, t: int) -> int:
        """Position (in this stream's order, ``stream[k]``) of the list :meth:`latest` returns; -1 if none."""
        k = bisect.bisect_right(self._arrivals, _as_int("t", t)) - 1
        return -1 if k < 0 else self._best[k]

    def latest_indices(self, n: int) -> list[int]:
        """``[latest_index(t) for t in range(n)]`` in one vectorised pass (a tracker's per-frame look-up
        table, built once per stream)."""
        n = _as_int("n", n)
        if n <= 0:
            return []
        k = np.searchsorted(np.asarray(self._arrivals, dtype=np.int64), np.arange(n, dtype=np.int64), side="right") - 1
        return np.asarray([*self._best, -1], dtype=np.int64).take(k).tolist()  # k = -1 reads the trailing -1

    def at(self, t: int, sigma_growth: float | None = None) -> ObjectList:
        """The latest list usable at frame ``t`` (max stamp among ``arrival <= t``), propagated to ``t``.

        An empty list (``stamp = arrival = t``) when nothing has arrived yet. ``sigma_growth``
        overrides the lists' own per-frame sigma growth.
        """
        t = _as_int("t", t)
        lst = self.latest(t)
        if lst is None:
            return ObjectList.empty(t, t, self.frame)
        return lst.propagate(t, sigma_growth)
