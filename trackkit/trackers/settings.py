"""Every tracker's settings, defaults and one-line meaning, read off the config dataclasses.

``trackkit trackers`` prints them; :func:`tracker_settings` is the library form. The meaning of a
field is the first sentence of its entry in the ``Attributes:`` section of the config class's
docstring (or of a base class's, for inherited fields); entries written ``a / b: ...`` or ``a, b: ...``
document both fields. A field holding a settings group (a dataclass, e.g. PC-Track's ``fusion``) is
listed field by field as ``group.name`` (what ``--set group.name=value`` sets). A field without an entry is listed with an empty meaning, and a test keeps that list
empty for the shipped trackers.
"""
from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import Any

from ..errors import InputError

__all__ = ["Setting", "all_trackers", "describe_tracker", "field_docs", "tracker_config_class",
           "tracker_settings"]

_ENTRY = re.compile(r"^(\s+)([A-Za-z_][\w ]*(?:[/,]\s*[A-Za-z_]\w*\s*)*):\s*(.*)$")


@dataclass(frozen=True)
class Setting:
    """One config field: its name, type (as written), default and one-line meaning."""

    name: str
    type: str
    default: Any
    meaning: str


def field_docs(config_cls: type) -> dict[str, str]:
    """``{field: text}`` from the ``Attributes:`` sections along ``config_cls``'s MRO (own first)."""
    docs: dict[str, str] = {}
    for klass in config_cls.__mro__:
        text = klass.__dict__.get("__doc__") or ""
        if "Attributes:" not in text:
            continue
        lines = text.split("Attributes:", 1)[1].splitlines()
        names: list[str] = []
        indent = None
        parts: list[str] = []

        for line in lines:
            if not line.strip():
                if names:
                    _flush(docs, names, parts)
                    names, parts = [], []
                continue
            m = _ENTRY.match(line)
            if m and (indent is None or len(m.group(1)) == indent):
                if names:
                    _flush(docs, names, parts)
                indent = len(m.group(1))
                names = [n.strip() for n in re.split(r"[/,]", m.group(2))]
                parts = [m.group(3)]
            elif names and indent is not None and len(line) - len(line.lstrip()) > indent:
                parts.append(line.strip())
            elif indent is not None and len(line) - len(line.lstrip()) < indent:
                break
        if names:
            _flush(docs, names, parts)
    return docs


def _flush(docs: dict[str, str], names: list[str], parts: list[str]) -> None:
    for n in names:
        docs.setdefault(n, " ".join(parts).strip())


def _first_sentence(text: str) -> str:
    """Up to the first full stop that ends a sentence (not "i.e." or "e.g.")."""
    m = re.match(r"(.+?(?<!i\.e)(?<!e\.g)\.)(\s+[A-Z(]|$)", text)
    return m.group(1) if m else text


def all_trackers() -> dict[str, tuple[type, type, str]]:
    """``{name: (tracker class, config class, "2d"|"3d")}`` of every registered tracker."""
    from . import TRACKERS, _load_optional
    from .run3d import _registry

    _load_optional()
    three_d = _registry()
    out = {n: (cls, cfg, "2d") for n, (cls, cfg) in TRACKERS.items() if n not in three_d}
    out.update({n: (cls, cfg, "3d") for n, (cls, cfg) in three_d.items()})
    return dict(sorted(out.items()))


def tracker_config_class(name: str) -> type:
    trackers = all_trackers()
    if name not in trackers:
        raise InputError(f"unknown tracker {name!r}; choose from {', '.join(trackers)}", field="tracker")
    return trackers[name][1]


def tracker_settings(name: str, preset: str | None = None) -> list[Setting]:
    """The settings of tracker ``name`` with the defaults of ``preset`` (None: the plain defaults)."""
    from . import preset_config

    config_cls = tracker_config_class(name)
    return _settings_of(config_cls, preset_config(config_cls, preset, name))


def _settings_of(config_cls: type, config: Any, prefix: str = "") -> list[Setting]:
    docs = field_docs(config_cls)
    out: list[Setting] = []
    for f in dataclasses.fields(config_cls):
        if not f.init or f.name.startswith("_"):
            continue
        value = getattr(config, f.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):  # a group: its fields
            out += _settings_of(type(value), value, f"{prefix}{f.name}.")
            continue
        out.append(Setting(prefix + f.name, f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type)),
                           value, _first_sentence(docs.get(f.name, ""))))
    return out


def describe_tracker(name: str, preset: str | None = None) -> str:
    """A plain-text table of :func:`tracker_settings` (what ``trackkit trackers NAME`` prints)."""
    rows = tracker_settings(name, preset)
    kind = all_trackers()[name][2]
    cls = all_trackers()[name][0]
    head = (cls.__doc__ or "").strip().splitlines()[0] if cls.__doc__ else ""
    width = max(len(r.name) for r in rows)
    dwidth = min(max(len(repr(r.default)) for r in rows), 24)
    lines = [f"{name} ({kind}){': ' + head if head else ''}",
             f"  settings (--set key=value{', preset ' + preset if preset else ''}):"]
    for r in rows:
        lines.append(f"  {r.name:<{width}}  {r.default!r:<{dwidth}}  {r.meaning}")
    return "\n".join(lines)
