"""Errors that name where bad input came from (file, line, field)."""
from __future__ import annotations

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
