"""One rule for progress bars everywhere (issue 16 point 8).

Every function and command that can show a bar takes ``progress: bool | None = None``: ``True``
shows it, ``False`` hides it, ``None`` (the one default) shows it only when stderr is a terminal,
so redirected or captured output never fills with bar redraws. Bars go to stderr (tqdm's default).
"""
from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")

__all__ = ["progress_bar", "show_progress"]


def show_progress(progress: bool | None) -> bool:
    """Whether to draw a bar: the caller's choice, or (None) whether stderr is a terminal."""
    if progress is not None:
        return bool(progress)
    stream = sys.stderr
    return bool(getattr(stream, "isatty", None) and stream.isatty())


def progress_bar(items: Iterable[T], progress: bool | None = None, total: int | None = None,
                 desc: str | None = None, unit: str = "frame") -> Iterator[T] | Iterable[T]:
    """``items`` wrapped in a tqdm bar when :func:`show_progress` says so, else unchanged."""
    if not show_progress(progress):
        return items
    from tqdm import tqdm

    return tqdm(items, total=total, desc=desc, unit=unit, leave=False)
