"""Where data lives: ``TRACKKIT_DATA`` or ``../shared/data`` relative to the project root."""
from __future__ import annotations

import os
from pathlib import Path

_PROJECT_ROOT = Path(__file__).resolve().parent.parent
PACKAGE_DATA = Path(__file__).resolve().parent / "data"


def data_root(root: str | Path | None = None) -> Path:
    """Resolve the data root: explicit argument, then ``$TRACKKIT_DATA``, then ``../shared/data``.

    The default is relative to the project checkout (the repository's parent holds ``shared/``),
    falling back to the current directory's ``../shared/data``.
    """
    if root is not None:
        return Path(root)
    env = os.environ.get("TRACKKIT_DATA")
    if env:
        return Path(env)
    candidate = _PROJECT_ROOT.parent / "shared" / "data"
    if candidate.exists():
        return candidate
    return Path("..") / "shared" / "data"
