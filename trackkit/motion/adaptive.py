"""Deprecated alias of :mod:`trackkit.association.adaptive` (UAVMOT's mode switch and relation stage).

The adaptive motion filter's stages match tracks to detections, so they moved to association/
(motion/ imports only geometry/ and core). Names are resolved lazily, with a
``DeprecationWarning``, so importing this module does not import :mod:`trackkit.association`.
"""
from __future__ import annotations

import importlib
import warnings

__all__ = ["ModeConfig", "MotionMode", "RelationStageResult", "refine_global_motion",  # noqa: F822
           "relation_stage", "select_mode"]  # resolved lazily by __getattr__


def __getattr__(name: str):
    if name in __all__:
        warnings.warn(f"trackkit.motion.adaptive.{name} moved to trackkit.association.adaptive",
                      DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module("trackkit.association.adaptive"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
