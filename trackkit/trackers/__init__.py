"""Trackers: short compositions of the shared core, and helpers to run them on files.

``make_tracker(name, **overrides)`` builds any registered tracker with config overrides
(strings are parsed, as for the CLI's ``--set key=value``).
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


def make_tracker(name: str, **overrides: Any):
    """Build tracker ``name`` with its default config updated by ``overrides``."""
    _load_optional()
    try:
        cls, config_cls = TRACKERS[name]
    except KeyError:
        raise InputError(f"unknown tracker {name!r}; choose from {', '.join(sorted(TRACKERS))}",
                         field="tracker") from None
    return cls(apply_overrides(config_cls(), overrides))


def available_trackers() -> list[str]:
    _load_optional()
    return sorted(TRACKERS)


__all__ = [
    "LMOT",
    "SORT",
    "BoxTracker",
    "LMOTConfig",
    "SORTConfig",
    "available_trackers",
    "make_tracker",
    "register_tracker",
]

from .run import run_frames, track_mot_file

__all__ += ["run_frames", "track_mot_file"]
