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
from .base import BoxTracker, apply_overrides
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

    for mod in ("amf", "ab3d", "lmot3d"):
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


def preset_config(config_cls: type, preset: str | None, tracker: str = "") -> Any:
    """``config_cls()`` (``preset`` None or "default") or ``config_cls.<preset>()``."""
    if preset is None or preset == "default":
        return config_cls()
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
    available ones.
    """
    _load_optional()
    name, sep, suffix = name.partition(":")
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
    "make_tracker",
    "preset_config",
    "register_tracker",
]

from .run import run_frames, track_mot_file

__all__ += ["run_frames", "track_mot_file"]
