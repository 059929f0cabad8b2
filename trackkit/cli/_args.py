"""Range-checked argparse types: a numeric option out of range (or NaN / inf) is a usage error
naming the option (``argument --iou: must be in (0, 1], got nan``, exit status 2) before any
work or output (issue 17 case 5). The public functions check the same ranges (:func:`check_range`).
"""
from __future__ import annotations

import argparse
from collections.abc import Callable

from ..errors import check_range, range_error

__all__ = ["check_range", "number"]


def number(kind: type = float, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
           hi_open: bool = False) -> Callable[[str], float]:
    """An argparse ``type=``: parse ``kind`` (int or float) and require a finite value in the interval."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {'an integer' if kind is int else 'a number'}, "
                                             f"got {text!r}") from None
        msg = range_error(value, lo, hi, lo_open, hi_open)
        if msg:
            raise argparse.ArgumentTypeError(msg)
        return value

    parse.__name__ = kind.__name__
    return parse
