"""One small interface over trackkit and every peer tracker the speed benchmark runs.

Each adapter wraps one fresh tracker instance (make a new adapter per sequence) and splits a frame
into three calls so that only the tracker's own ``update()`` is timed:

* ``prepare(dets)``: the common ``(N, 6)`` ``x1, y1, x2, y2, score, class`` array -> the peer's native
  input (``supervision.Detections``, a list of ``norfair.Detection``, a copy of the array). Untimed:
  a caller of that peer would hold detections in this form already.
* ``step(native)``: the peer's ``update()`` for one frame. This is what is timed.
* ``to_array(raw)``: the peer's output -> ``(M, >=5)`` ``x1, y1, x2, y2, id`` (untimed).

``update(dets)`` chains the three. trackkit's adapters time ``update_array((N, 6))``, i.e. they
include trackkit's own input conversion and validation (the drop-in path a user calls).

Peers are imported lazily: ``make_adapter(name)`` raises ``ImportError`` (or whatever the peer raises
on import) for a peer that is not installed, and the benchmark reports it as skipped.
"""
from __future__ import annotations

import importlib.metadata as _md
import logging
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["ADAPTERS", "Adapter", "adapter_names", "make_adapter", "package_version"]


class Adapter:
    """Base adapter: ``(N, 6)`` in, ``(M, >=5)`` ``x1, y1, x2, y2, id`` out."""

    name = "?"
    package = "?"

    def prepare(self, dets: np.ndarray) -> Any:
        return dets

    def step(self, native: Any) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def to_array(self, raw: Any) -> np.ndarray:
        return np.asarray(raw, dtype=np.float64).reshape(-1, np.shape(raw)[-1] if np.size(raw) else 5)

    def update(self, dets: np.ndarray) -> np.ndarray:
        return self.to_array(self.step(self.prepare(np.asarray(dets, dtype=np.float64).reshape(-1, 6))))


class TrackkitAdapter(Adapter):
    package = "trackkit"

    def __init__(self, kind: str) -> None:
        from trackkit.trackers import make_tracker

        self.name = f"trackkit.{kind}"
        self.tracker = make_tracker(kind)

    def step(self, native: np.ndarray) -> np.ndarray:
        return self.tracker.update_array(native)

    def to_array(self, raw: np.ndarray) -> np.ndarray:
        return raw[:, :5]


class SortReferenceAdapter(Adapter):
    name = "sort.reference"
    package = "filterpy"

    def __init__(self) -> None:
        from .sort_reference import SortReference

        self.tracker = SortReference()

    def prepare(self, dets: np.ndarray) -> np.ndarray:
        return dets[:, :5].copy()

    def step(self, native: np.ndarray) -> np.ndarray:
        return self.tracker.update(native)


class RoboflowAdapter(Adapter):
    """Roboflow ``trackers``: input ``supervision.Detections``, output the same with ``tracker_id``
    (-1 for tracks not yet confirmed; those rows are dropped)."""

    package = "trackers"

    def __init__(self, kind: str) -> None:
        import supervision as sv
        import trackers

        self._sv = sv
        self.name = f"trackers.{kind}"
        self.tracker = {"sort": trackers.SORTTracker, "bytetrack": trackers.ByteTrackTracker}[kind]()

    def prepare(self, dets: np.ndarray):
        return self._sv.Detections(xyxy=dets[:, :4].copy(), confidence=dets[:, 4].copy(),
                                   class_id=dets[:, 5].astype(int))

    def step(self, native):
        return self.tracker.update(native)

    def to_array(self, raw) -> np.ndarray:
        ids = np.asarray(raw.tracker_id if raw.tracker_id is not None else np.zeros(0), dtype=np.float64)
        out = np.concatenate([np.asarray(raw.xyxy, dtype=np.float64).reshape(-1, 4), ids[:, None]], axis=1)
        return out[out[:, 4] >= 0]


class BoxmotAdapter(Adapter):
    """boxmot: ``update((N, 6) array, frame=None) -> (M, 8) x1, y1, x2, y2, id, conf, cls, det_ind``."""

    package = "boxmot"

    def __init__(self, kind: str) -> None:
        import boxmot

        # boxmot (re)configures its logger and logs its config at INFO for every instance
        logging.getLogger("boxmot").disabled = True
        self.name = f"boxmot.{kind}"
        self.tracker = {"bytetrack": boxmot.ByteTrack, "ocsort": boxmot.OcSort}[kind]()

    def prepare(self, dets: np.ndarray) -> np.ndarray:
        return dets.copy()

    def step(self, native: np.ndarray) -> np.ndarray:
        return self.tracker.update(native, None)

    def to_array(self, raw: np.ndarray) -> np.ndarray:
        return np.asarray(raw, dtype=np.float64).reshape(-1, 8)[:, :5]


class NorfairAdapter(Adapter):
    """norfair with its IoU distance on 2-point boxes (threshold 0.7 = IoU >= 0.3, as SORT)."""

    name = "norfair"
    package = "norfair"

    def __init__(self) -> None:
        import norfair

        self._det = norfair.Detection
        self.tracker = norfair.Tracker(distance_function="iou", distance_threshold=0.7)

    def prepare(self, dets: np.ndarray):
        return [self._det(points=row[:4].reshape(2, 2).copy(), scores=np.array([row[4], row[4]]),
                          label=int(row[5])) for row in dets]

    def step(self, native):
        return self.tracker.update(detections=native)

    def to_array(self, raw) -> np.ndarray:
        if not raw:
            return np.zeros((0, 5))
        return np.array([[*np.asarray(o.estimate, dtype=np.float64).reshape(4), o.id] for o in raw])


# name -> factory of a fresh adapter; order = table order
ADAPTERS: dict[str, Callable[[], Adapter]] = {
    "trackkit.sort": lambda: TrackkitAdapter("sort"),
    "trackkit.lmot": lambda: TrackkitAdapter("lmot"),
    "sort.reference": SortReferenceAdapter,
    "trackers.sort": lambda: RoboflowAdapter("sort"),
    "trackers.bytetrack": lambda: RoboflowAdapter("bytetrack"),
    "boxmot.bytetrack": lambda: BoxmotAdapter("bytetrack"),
    "boxmot.ocsort": lambda: BoxmotAdapter("ocsort"),
    "norfair": NorfairAdapter,
}

_PACKAGES = {"trackkit": "trackkit", "sort": "filterpy", "trackers": "trackers", "boxmot": "boxmot",
             "norfair": "norfair"}


def adapter_names() -> list[str]:
    return list(ADAPTERS)


def make_adapter(name: str) -> Adapter:
    """A fresh adapter (fresh tracker) for ``name``; raises if the peer cannot be imported/built."""
    try:
        factory = ADAPTERS[name]
    except KeyError:
        raise KeyError(f"unknown tracker {name!r}; choose from {', '.join(ADAPTERS)}") from None
    return factory()


def package_version(name: str) -> str | None:
    """Installed version of the package behind tracker ``name`` (None if not installed)."""
    pkg = _PACKAGES.get(name.split(".")[0], name.split(".")[0])
    try:
        return _md.version(pkg)
    except _md.PackageNotFoundError:
        return None
