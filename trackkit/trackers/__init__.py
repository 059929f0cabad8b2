"""Trackers: short compositions of the shared core, and helpers to run them on files.

``make_tracker(name, **overrides)`` builds any registered tracker with config overrides
(strings are parsed, as for the CLI's ``--set key=value``). ``preset="paper"`` (or the name
``"lmot:paper"``, or ``--set preset=paper``) starts from the config class's ``paper()``
classmethod instead of its defaults; the overrides apply on top.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..errors import InputError
from .base import BoxTracker, _admits_none, apply_overrides
from .lmot import LMOT, LMOTConfig
from .sort import SORT, SORTConfig

# name -> (tracker class, config class); other modules add themselves with register_tracker
TRACKERS: dict[str, tuple[Callable[..., Any], type]] = {
    "sort": (SORT, SORTConfig),
    "lmot": (LMOT, LMOTConfig),
}


def register_tracker(name: str, cls: Callable[..., Any], config_cls: type) -> None:
    TRACKERS[name] = (cls, config_cls)


def _load_optional() -> None:
    import importlib

    for mod in ("amf", "ab3d", "lmot3d", "pctrack", "presets"):
        try:
            importlib.import_module(f"{__name__}.{mod}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{mod}":
                raise


#: preset names a config class may define as a classmethod taking no arguments
PRESETS: tuple[str, ...] = ("paper",)


def config_presets(config_cls: type) -> list[str]:
    """The presets ``config_cls`` itself defines (``PRESETS`` classmethods in its own body).

    Inherited presets do not count: a subclass config (``AMFConfig`` extends ``LMOTConfig``)
    has fields its parent's preset knows nothing about, so it must define its own.
    """
    return [p for p in PRESETS if isinstance(vars(config_cls).get(p), classmethod)]


PRESET_FILE_FORMAT = "trackkit-preset/1"


def is_preset_file(preset: Any) -> bool:
    """Whether ``preset`` names a preset file (a path, or a string ending in ``.json``) rather than
    a named preset."""
    import os

    if isinstance(preset, os.PathLike):
        return True
    return isinstance(preset, str) and (preset.lower().endswith(".json") or os.sep in preset)


def read_preset_file(path: Any, tracker: str = "") -> dict:
    """A preset file written by ``trackkit sweep``: JSON ``{"format": "trackkit-preset/1",
    "tracker": NAME, "base": "default"|"paper", "settings": {field: value}, ...}`` (``"base": "kitti"``
    and ``Class.key`` settings for a per-class KITTI preset:
    :func:`~trackkit.trackers.kitti_run.kitti_preset_settings`). Values are typed JSON
    (:func:`preset_json_value`: numbers, bools, null, ``"inf"`` / ``"-inf"``); the string values of
    older files are parsed as ``--set`` values are.

    Bad files raise :class:`~trackkit.errors.InputError` naming the file (and the field); a file
    for another tracker than ``tracker`` (when given) is an error too.
    """
    import json
    from pathlib import Path

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("preset file not found", path=path, field="preset") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the preset file: {getattr(exc, 'strerror', None) or exc}",
                         path=path, field="preset") from None
    try:
        spec = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"not JSON: {exc.msg} (column {exc.colno})", path=path, line=exc.lineno,
                         field="preset") from None
    if not isinstance(spec, dict):
        raise InputError("a preset file holds a JSON object", path=path, field="preset")
    if spec.get("format") != PRESET_FILE_FORMAT:
        raise InputError(f"not a trackkit preset file (format must be {PRESET_FILE_FORMAT!r}, "
                         f"got {spec.get('format')!r})", path=path, field="format")
    settings = spec.get("settings", {})
    if not isinstance(settings, dict):
        raise InputError("settings must be an object {field: value}", path=path, field="settings")
    base = spec.get("base", "default")
    if base is not None and (not isinstance(base, str) or is_preset_file(base)):
        raise InputError("base must be a named preset (default, paper)", path=path, field="base")
    name = spec.get("tracker")
    if not isinstance(name, str) or not name:
        raise InputError("tracker must be a tracker name", path=path, field="tracker")
    if tracker and name.partition(":")[0] != tracker.partition(":")[0]:
        raise InputError(f"preset is for tracker {name!r}, not {tracker!r}", path=path, field="tracker")
    return {**spec, "settings": settings, "base": base}


def preset_json_value(value: Any) -> Any:
    """A setting's value as a preset file stores it: JSON numbers, bools, strings and null with the
    config's own types; tuples as lists; numpy scalars as plain numbers. JSON has no infinity, so
    a non-finite float is the string ``"inf"`` / ``"-inf"`` (which the loader parses back)."""
    import math

    if isinstance(value, (tuple, list)):
        return [preset_json_value(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def preset_file_value(config: Any, key: str, value: Any, path: Any, where: str) -> Any:
    """A preset file's ``value`` for field ``key`` of ``config``, ready for :func:`apply_overrides`:
    a list becomes a tuple for a tuple field; null is accepted only for an optional field (a field
    whose default is None or whose type admits None). Strings (files written before values were
    typed) pass through and are parsed as ``--set`` values are. ``where`` names the field in errors."""
    from dataclasses import fields, is_dataclass

    head, dot, rest = key.partition(".")
    group = getattr(config, head, None) if dot else None
    if dot and is_dataclass(group):  # a field of a settings group (``fusion.gate``): that group's rule
        return preset_file_value(group, rest, value, path, where)
    current = getattr(config, key, None)
    if isinstance(current, tuple) and isinstance(value, list):
        return tuple(value)
    if value is None and current is not None:
        field_ = next((f for f in fields(config) if f.name == key), None)
        if field_ is None or not _admits_none(field_):  # the rule of ``--set KEY=none``
            raise InputError(f"null is not a value of {key!r} ({type(current).__name__}); write a number "
                             f"(or \"inf\" / \"-inf\")", path=path, field=where)
    return value


def is_kitti_preset(spec: dict) -> bool:
    """Whether a preset file's content (:func:`read_preset_file`) is a per-class KITTI preset
    (``base: "kitti"`` or ``Class.key`` settings), as ``trackkit sweep --format kitti`` writes."""
    from ..io.kitti import KITTI_CLASSES

    return spec.get("base") == "kitti" or any(k.partition(".")[0] in KITTI_CLASSES for k in spec.get("settings", {}))


def _preset_file_config(config_cls: type, path: Any, tracker: str) -> Any:
    from dataclasses import fields

    spec = read_preset_file(path, tracker)
    if is_kitti_preset(spec):
        raise InputError("a per-class KITTI preset (Class.key settings): load it with "
                         "`trackkit track --format kitti --preset FILE` or `trackkit batch --format kitti "
                         "--preset FILE`", path=path, field="base")
    base = preset_config(config_cls, spec["base"], tracker)
    known = {f.name for f in fields(base)}
    values = {}
    for key, value in spec["settings"].items():
        if key.partition(".")[0] not in known:  # a dotted key (a group's field) is checked by apply_overrides
            raise InputError(f"unknown setting {key!r} for {config_cls.__name__}", path=path,
                             field=f"settings.{key}")
        values[key] = preset_file_value(base, key, value, path, f"settings.{key}")
    try:
        return apply_overrides(base, values)
    except InputError as exc:
        raise InputError(exc.message, path=path, field=f"settings.{exc.field}" if exc.field else None) from None


def preset_config(config_cls: type, preset: Any, tracker: str = "") -> Any:
    """``config_cls()`` (``preset`` None or "default"), ``config_cls.<preset>()``, or the config a
    preset file (a path; see :func:`read_preset_file`) describes."""
    if preset is None or preset == "default":
        return config_cls()
    if is_preset_file(preset):
        return _preset_file_config(config_cls, preset, tracker)
    available = config_presets(config_cls)
    if preset not in available:
        what = f"tracker {tracker!r}" if tracker else config_cls.__name__
        raise InputError(f"unknown preset {preset!r} for {what}; available: "
                         f"{', '.join(['default', *available])}", field="preset")
    return getattr(config_cls, preset)()


def make_tracker(name: str, preset: str | None = None, **overrides: Any):
    """Build tracker ``name`` from its default config (or ``preset``), updated by ``overrides``.

    ``name`` may carry the preset after a colon (``"lmot:paper"``); an explicit ``preset``
    must then agree. Unknown presets raise :class:`~trackkit.errors.InputError` listing the
    available ones. ``preset`` may also be a preset file (a path, e.g. the ``preset.json``
    ``trackkit sweep`` writes; :func:`read_preset_file`): its base preset and settings, then
    ``overrides``.

    Trackers (``available_trackers()``; ``trackkit trackers`` lists every setting):

    ========== ==========================================================================
    sort       SORT as published (Bewley et al. 2016), frame-by-frame equal to the reference
    lmot       LMOT's two-stage score cascade (seed 002); ``preset="paper"`` as written
    amf        LMOT + UAVMOT's adaptive motion filter (seed 004); ``preset="paper"``
    lmot+cmc   LMOT with camera-motion compensation every frame
    bytetrack  ByteTrack composed from trackkit's pieces (differences in its docstring)
    botsort    BoT-SORT composed from trackkit's pieces, camera-motion compensated
    ab3d       AB3DMOT's 3D tracker (3D Kalman, 3D IoU / GIoU / distance, one assignment)
    lmot3d     LMOT's cascade in 3D (KITTI presets via ``make_tracker_3d(name, "Car")``)
    pctrack    lmot3d conditioned on external object lists (seed 000, ``set_priors``)
    ========== ==========================================================================

    Overrides are config fields (strings are parsed, as for ``--set key=value``).
    """
    _load_optional()
    name, sep, suffix = name.partition(":")
    if sep and is_preset_file(suffix):  # "lmot:path/to/preset.json"
        sep = ""
        preset = preset if preset is not None else suffix
    if sep:
        if preset is not None and preset != suffix:
            raise InputError(f"tracker {name + sep + suffix!r} names preset {suffix!r} but preset={preset!r}",
                             field="preset")
        preset = suffix
    try:
        cls, config_cls = TRACKERS[name]
    except KeyError:
        raise InputError(f"unknown tracker {name!r}; choose from {', '.join(sorted(TRACKERS))}",
                         field="tracker") from None
    return cls(apply_overrides(preset_config(config_cls, preset or None, name), overrides))


def available_trackers() -> list[str]:
    _load_optional()
    return sorted(TRACKERS)


__all__ = [
    "LMOT",
    "PRESETS",
    "SORT",
    "BoxTracker",
    "LMOTConfig",
    "SORTConfig",
    "available_trackers",
    "config_presets",
    "is_kitti_preset",
    "make_tracker",
    "preset_config",
    "preset_json_value",
    "read_preset_file",
    "register_tracker",
]

from .run import run_frames, track_mot_file

__all__ += ["run_frames", "track_mot_file"]
