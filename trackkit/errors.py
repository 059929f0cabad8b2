"""Errors that name where bad input came from (file, line, field)."""
from __future__ import annotations

import math
from pathlib import Path


class TrackkitError(Exception):
    """Base class of trackkit's own errors."""


class InputError(TrackkitError, ValueError):
    """Bad input data: carries the file, 1-based line and field that were wrong.

    ``str(err)`` reads ``path:line: field: message`` so editors and terminals can jump to it.
    """

    def __init__(self, message: str, path: str | Path | None = None, line: int | None = None,
                 field: str | None = None) -> None:
        self.path = None if path is None else str(path)
        self.line = line
        self.field = field
        self.message = message
        where = ""
        if self.path is not None:
            where = self.path + (f":{line}" if line is not None else "") + ": "
        elif line is not None:
            where = f"line {line}: "
        if field:
            where += f"{field}: "
        super().__init__(where + message)


def _interval(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    left = "(" if lo_open or lo is None else "["
    right = ")" if hi_open or hi is None else "]"
    return f"{left}{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}{right}"


def range_error(value: float, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
                hi_open: bool = False) -> str | None:
    """The complaint about ``value`` (None when it is finite and within the interval)."""
    if not math.isfinite(float(value)):
        return f"must be a finite number in {_interval(lo, hi, lo_open, hi_open)}, got {value}"
    bad = ((lo is not None and (value <= lo if lo_open else value < lo))
           or (hi is not None and (value >= hi if hi_open else value > hi)))
    return f"must be in {_interval(lo, hi, lo_open, hi_open)}, got {value:g}" if bad else None


def check_range(value: float, name: str, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False, hi_open: bool = False) -> None:
    """Raise :class:`InputError` (field ``name``) unless ``value`` is finite and in the interval."""
    try:
        msg = range_error(value, lo, hi, lo_open, hi_open)
    except (TypeError, ValueError):
        msg = f"must be a number, got {value!r}"
    if msg:
        raise InputError(msg, field=name)
