"""What every 2D tracker shares: the ``update()/update_array()/reset()`` contract.

A concrete tracker is a short composition: a motion model, a cost, a matcher (or cascade) and a
:class:`~trackkit.lifecycle.TrackBank`; it implements only :meth:`BoxTracker._step`.
"""
from __future__ import annotations

import functools
import math
import re
import warnings
from dataclasses import MISSING, fields, is_dataclass, replace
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
    """``dataclasses.replace`` with type coercion of string values (for ``--set key=value``).

    A dotted key sets a field of a nested settings group (``fusion.gate=0.5``: the ``gate`` of
    ``config.fusion``, itself a dataclass); a group is never replaced by a plain value."""
    known = {f.name: f for f in fields(config)}
    overrides = renamed_overrides(type(config), overrides)
    typed: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        head, dot, rest = key.partition(".")
        if dot:
            if head in known and not is_dataclass(getattr(config, head)):
                raise InputError(f"{head!r} is a single setting, not a group: set it as {head}=VALUE", field=key)
            if head not in known:
                groups = sorted(k for k in known if is_dataclass(getattr(config, k)))
                raise InputError(f"unknown setting {key!r}; "
                                 + (f"groups of settings: {', '.join(groups)}" if groups else "no setting has fields"),
                                 field=key)
            nested.setdefault(head, {})[rest] = value
            continue
        if key not in known:
            raise InputError(f"unknown setting {key!r}; known: {', '.join(sorted(known))}", field=key)
        current = getattr(config, key)
        if is_dataclass(current) and not is_dataclass(value):
            names = ", ".join(f.name for f in fields(current))
            raise InputError(f"{key!r} is a group of settings: set its fields as {key}.NAME=VALUE ({names})",
                             field=key)
        if isinstance(value, str) and value.strip().lower() == "none" and _admits_none(known[key]):
            typed[key] = None  # an optional field set back to None (e.g. report_streak=none: follow min_hits)
            continue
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
        _check_setting(key, value, current)
        typed[key] = value
    for head, sub in nested.items():
        try:
            typed[head] = apply_overrides(typed.get(head, getattr(config, head)), sub)
        except InputError as exc:
            raise InputError(exc.message, field=f"{head}.{exc.field}" if exc.field else head) from None
    return replace(config, **typed)


def get_setting(config: Any, key: str) -> Any:
    """The value of setting ``key`` of ``config`` (dotted keys read nested groups, as
    :func:`apply_overrides` sets them)."""
    for part in key.split("."):
        config = getattr(config, part)
    return config


def _admits_none(field_: Any) -> bool:
    """Whether a dataclass field's annotation allows None (``int | None``, ``Optional[float]``, ``None``)."""
    t = field_.type
    if isinstance(t, str):
        return bool(re.search(r"\bNone\b|Optional\[", t))
    return t is None or type(None) in getattr(t, "__args__", ())


# settings that are probabilities, IoUs or score thresholds (when their default lies in [0, 1])
_UNIT_SETTING = re.compile(r"iou|_thresh$|_thresh_|momentum")


def _check_setting(key: str, value: Any, current: Any) -> None:
    """Range rules of every tracker setting (issue 17 case 5): NaN is never a setting; counts (int
    settings: ages, hits) are >= 0; IoU / score thresholds and momenta whose default is in [0, 1] stay
    in [0, 1], except that a ``*_thresh`` threshold may be -inf / inf ("every score" / "none": the
    LMOT paper preset's ``low_thresh=-inf``). Raises :class:`InputError` naming the setting."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return
    if isinstance(value, float) and math.isnan(value):
        raise InputError("must be a number, got nan", field=key)
    if isinstance(current, int) and not isinstance(current, bool) and isinstance(value, int) and value < 0:
        raise InputError(f"must be >= 0, got {value}", field=key)
    if (_UNIT_SETTING.search(key) and isinstance(current, (int, float)) and not isinstance(current, bool)
            and 0.0 <= current <= 1.0 and not 0.0 <= value <= 1.0
            and not (math.isinf(value) and "_thresh" in key)):
        raise InputError(f"must be in [0, 1], got {value:g}", field=key)


def check_config(config: Any) -> None:
    """The range rules of :func:`apply_overrides` (:func:`_check_setting`) for every field of a config
    object, each field judged against its own default: a config built in Python
    (``SORTConfig(max_age=-1)``) is refused as ``--set max_age=-1`` is. Raises :class:`InputError`
    naming the config and the field. Not a dataclass (or None): nothing to check."""
    if config is None or not is_dataclass(config) or isinstance(config, type):
        return
    for f in fields(config):
        if f.default is not MISSING:
            default = f.default
        elif f.default_factory is not MISSING:
            default = f.default_factory()
        else:
            continue
        try:
            _check_setting(f.name, getattr(config, f.name), default)
        except InputError as exc:
            raise InputError(f"{exc.message} (in {type(config).__name__})", field=f.name) from None


class ConfigChecked:
    """Base of the tracker bases (2D :class:`BoxTracker`, 3D ``Tracker3D``): once a tracker's
    ``__init__`` has run, its ``config`` is range-checked (:func:`check_config`), so every tracker,
    whichever way its config was made, obeys the rules of ``--set`` (issue 17 case 5)."""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        init = cls.__dict__.get("__init__")
        if init is None or getattr(init, "_checks_config", False):
            return

        @functools.wraps(init)
        def __init__(self, *args: Any, **kw: Any) -> None:
            init(self, *args, **kw)
            check_config(getattr(self, "config", None))

        __init__._checks_config = True  # type: ignore[attr-defined]
        cls.__init__ = __init__  # type: ignore[method-assign]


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


class BoxTracker(ConfigChecked):
    """Base of the 2D trackers: owns the bank and the frame counter, delegates one frame to ``_step``."""

    #: keep covariances compact in the track bank (False for trackers that warp the states)
    compact_covariance: bool = True
    #: side-by-side tracking (:mod:`trackkit.trackers.batched`): class keys are
    #: ``group * group_stride + class`` and association never pairs different groups. None (the
    #: default, one group) leaves every code path as it is. Only trackers whose class body sets
    #: ``side_by_side = True`` honour it (their whole state is per track).
    group_stride: int | None = None
    side_by_side: bool = False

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
