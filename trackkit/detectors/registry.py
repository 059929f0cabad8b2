"""Detector registry: ``make_detector(kind, model=..., **options)`` for ``centernet``, ``petr``, ``matnet``, ``hog``.

Third-party adapters add themselves with :func:`register_detector`; a factory takes
``(model, **options)`` and returns a :class:`~trackkit.detectors.base.Detector`. Config fields
(``stride``, ``top_k``, ``score_threshold``, ``pc_range``...) may be passed as options and go to
the kind's config dataclass; ``input_size=(H, W)`` and ``device`` are common options.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import fields, replace
from typing import Any

from ..errors import InputError
from .base import Detector, InputSpec

__all__ = ["DETECTORS", "NEEDS_MODEL", "available_detectors", "make_detector", "register_detector"]

DETECTORS: dict[str, Callable[..., Detector]] = {}
NEEDS_MODEL: dict[str, bool] = {}


def register_detector(kind: str, factory: Callable[..., Detector], needs_model: bool = True) -> None:
    """Make ``kind`` available to :func:`make_detector` and ``trackkit track --detector``."""
    DETECTORS[kind] = factory
    NEEDS_MODEL[kind] = needs_model


def _split(config_cls: type, options: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    names = {f.name for f in fields(config_cls)}
    cfg = {k: options.pop(k) for k in list(options) if k in names}
    return config_cls(**cfg), options


def _spec(options: dict[str, Any], default: InputSpec | None = None) -> InputSpec | None:
    size = options.pop("input_size", None)
    spec = options.pop("input_spec", default)
    if size is not None:
        spec = replace(spec or InputSpec(), size=(int(size[0]), int(size[1])))
    return spec


def _leftover(kind: str, options: dict[str, Any]) -> None:
    if options:
        raise InputError(f"unknown option(s) for detector {kind!r}: {', '.join(sorted(options))}",
                         field="detector")


def _centernet(model: Any, **options: Any) -> Detector:
    from .centernet import CenterNetConfig, CenterNetDetector

    cfg, options = _split(CenterNetConfig, options)
    spec, device = _spec(options), options.pop("device", "auto")
    _leftover("centernet", options)
    return CenterNetDetector(model, cfg, spec, device=device)


def _petr(model: Any, **options: Any) -> Detector:
    from .petr import PetrConfig, PetrDetector

    cfg, options = _split(PetrConfig, options)
    spec, device = _spec(options), options.pop("device", "auto")
    _leftover("petr", options)
    return PetrDetector(model, cfg, spec, device=device)


def _matnet(model: Any, **options: Any) -> Detector:
    from .matnet import MatnetConfig, MatnetDetector

    cfg, options = _split(MatnetConfig, options)
    spec, device = _spec(options), options.pop("device", "auto")
    _leftover("matnet", options)
    return MatnetDetector(model, cfg, spec, device=device)


def _hog(model: Any = None, **options: Any) -> Detector:
    from .hog import HogConfig, HogDetector

    if model is not None:
        raise InputError("the HOG detector has built-in weights; do not pass --model", field="model")
    options.pop("device", None)
    options.pop("input_size", None)
    cfg, options = _split(HogConfig, options)
    _leftover("hog", options)
    return HogDetector(cfg)


register_detector("centernet", _centernet)
register_detector("petr", _petr)
register_detector("matnet", _matnet)
register_detector("hog", _hog, needs_model=False)


def make_detector(kind: str, model: Any = None, **options: Any) -> Detector:
    """Build detector ``kind`` for ``model`` (a path whose suffix picks the runtime, or an object)."""
    try:
        factory = DETECTORS[kind]
    except KeyError:
        raise InputError(f"unknown detector {kind!r}; choose from {', '.join(sorted(DETECTORS))}",
                         field="detector") from None
    if NEEDS_MODEL.get(kind, True) and model is None:
        raise InputError(f"detector {kind!r} needs a model file (--model PATH: .onnx, .pt or .ts)",
                         field="model")
    return factory(model, **options)


def available_detectors() -> list[str]:
    return sorted(DETECTORS)
