"""What every 2D tracker shares: the ``update()/update_array()/reset()`` contract.

A concrete tracker is a short composition: a motion model, a cost, a matcher (or cascade) and a
:class:`~trackkit.lifecycle.TrackBank`; it implements only :meth:`BoxTracker._step`.
"""
from __future__ import annotations

import functools
import warnings
from dataclasses import fields, replace
from typing import Any

import numpy as np

from ..core import Detections, Tracks
from ..errors import InputError
from ..lifecycle import TrackBank
from ..motion.kalman import BoxMotionModel, SortBoxModel, XYAHBoxModel

MOTION_MODELS = {"sort": SortBoxModel, "xysr": SortBoxModel, "xyah": XYAHBoxModel}


def make_motion_model(name: str) -> BoxMotionModel:
    try:
        return MOTION_MODELS[name]()
    except KeyError:
        raise InputError(f"unknown motion model {name!r}; choose from {sorted(MOTION_MODELS)}",
                         field="motion") from None


def as_detections(dets: Detections | np.ndarray | None) -> Detections:
    if dets is None:
        return Detections.empty()
    if isinstance(dets, Detections):
        return dets
    return Detections.from_array(dets)


def renamed_settings(**renamed: str):
    """Class decorator (put it above ``@dataclass``): old setting names as deprecated aliases.

    ``Config(old=v)``, ``apply_overrides(cfg, {"old": v})`` (so ``make_tracker`` and ``--set``)
    and reading ``cfg.old`` keep working for one release, with a :class:`DeprecationWarning`
    naming the new setting. Subclass configs need the decorator too (dataclasses write their own
    ``__init__``).
    """
    def wrap(cls):
        init = cls.__init__
        table = {**getattr(cls, "_renamed_settings", {}), **renamed}

        @functools.wraps(init)
        def __init__(self, *args, **kwargs):
            init(self, *args, **_rename(type(self).__name__, table, kwargs))

        cls.__init__ = __init__
        cls._renamed_settings = table
        for old, new in renamed.items():
            setattr(cls, old, property(lambda self, _new=new: getattr(self, _new),
                                       doc=f"Deprecated name of ``{new}``."))
        return cls

    return wrap


def _rename(owner: str, table: dict[str, str], kwargs: dict[str, Any]) -> dict[str, Any]:
    for old, new in table.items():
        if old in kwargs:
            if new in kwargs:
                raise InputError(f"give {new!r} or its old name {old!r}, not both", field=old)
            warnings.warn(f"{owner}: setting {old!r} is now called {new!r}; the old name goes in the next release",
                          DeprecationWarning, stacklevel=3)
            kwargs = {**kwargs, new: kwargs[old]}
            del kwargs[old]
    return kwargs


def renamed_overrides(config_cls: type, overrides: dict[str, Any]) -> dict[str, Any]:
    """``overrides`` with deprecated setting names of ``config_cls`` replaced (for preset builders)."""
    return _rename(config_cls.__name__, getattr(config_cls, "_renamed_settings", {}), dict(overrides))


def apply_overrides(config: Any, overrides: dict[str, Any]) -> Any:
    """``dataclasses.replace`` with type coercion of string values (for ``--set key=value``)."""
    known = {f.name: f for f in fields(config)}
    overrides = renamed_overrides(type(config), overrides)
    typed: dict[str, Any] = {}
    for key, value in overrides.items():
        if key not in known:
            raise InputError(f"unknown setting {key!r}; known: {', '.join(sorted(known))}", field=key)
        current = getattr(config, key)
        if isinstance(value, str) and not isinstance(current, str):
            try:
                if isinstance(current, bool):
                    if value.lower() not in ("1", "0", "true", "false", "yes", "no"):
                        raise ValueError(value)
                    value = value.lower() in ("1", "true", "yes")
                elif isinstance(current, int):
                    value = int(value)
                elif isinstance(current, float):
                    value = float(value)
                elif current is None:  # optional field: the value's own literal type
                    value = _literal(value)
            except ValueError:
                raise InputError(f"cannot parse {value!r} as {type(current).__name__}", field=key) from None
        typed[key] = value
    return replace(config, **typed)


def _literal(text: str) -> Any:
    """``"none"`` -> None, ``"true"``/``"false"`` -> bool, else int, float, or the string itself."""
    low = text.strip().lower()
    if low in ("none", "null", ""):
        return None
    if low in ("true", "false"):
        return low == "true"
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


class BoxTracker:
    """Base of the 2D trackers: owns the bank and the frame counter, delegates one frame to ``_step``."""

    #: keep covariances compact in the track bank (False for trackers that warp the states)
    compact_covariance: bool = True

    def __init__(self, model: BoxMotionModel, embedding_dim: int | None = None) -> None:
        self.model = model
        self.bank = TrackBank(model.kf.dim_x, embedding_dim=embedding_dim,
                              cov_width=model.cov_width if self.compact_covariance else None)
        self.frame_count = 0

    def reset(self) -> None:
        """Forget all tracks and restart ids at 1."""
        self.bank.reset()
        self.frame_count = 0

    def update(self, dets: Detections | np.ndarray | None = None, frame: np.ndarray | None = None) -> Tracks:
        """Advance one frame with this frame's detections (possibly empty); returns the reported tracks."""
        dets = as_detections(dets)
        self.frame_count += 1
        return self._step(dets, frame)

    def update_array(self, dets: np.ndarray, frame: np.ndarray | None = None) -> np.ndarray:
        """Drop-in form: ``(N, 6)`` ``x1,y1,x2,y2,score,class`` in, ``(M, 8)``
        ``x1,y1,x2,y2,id,score,class,det_index`` out (det_index = input row, -1 if predicted)."""
        return self.update(Detections.from_array(dets), frame).to_array()

    def update_with_detections(self, detections, frame: np.ndarray | None = None):
        """supervision form: ``sv.Detections`` in, the tracked rows with ``tracker_id`` out.

        See :func:`trackkit.integrations.supervision.update_with_detections` (extra ``supervision``).
        """
        from ..integrations.supervision import update_with_detections

        return update_with_detections(self, detections, frame)

    def predict_tracks(self) -> np.ndarray:
        """Predict all tracks one frame; drop those whose prediction is not finite; return boxes."""
        self.bank.predict(self.model)
        boxes = self.bank.boxes(self.model) if len(self.bank) else np.zeros((0, 4))
        if not np.isfinite(boxes.sum()):  # one reduction; NaN or inf anywhere shows in the sum
            bad = ~np.isfinite(boxes).all(axis=1)
            self.bank.remove(bad)
            boxes = boxes[~bad]
        return boxes

    def _step(self, dets: Detections, frame: np.ndarray | None) -> Tracks:  # pragma: no cover
        raise NotImplementedError
