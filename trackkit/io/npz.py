"""Pickle-free ``.npz`` model files read safely: array shapes and dtypes come from the ``.npy``
headers inside the archive *before* anything is decompressed, so a small compressed file that
declares a huge array is refused instead of allocated (issue 17 cases 5 and 6: a 118 KB model asked
for 19.7 GiB). Used by every model loader (FP-SVM, SOT selector, association head)."""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["DEFAULT_MAX_BYTES", "npz_shapes"]

#: default bound on the decompressed size of all arrays of one model file
DEFAULT_MAX_BYTES = 128_000_000


def npz_shapes(path: str | Path, required: tuple[str, ...], what: str,
               max_bytes: int = DEFAULT_MAX_BYTES) -> dict[str, tuple[int, ...]]:
    """``{name: shape}`` of every array in the ``.npz`` at ``path``, read from the headers only.

    Raises :class:`InputError` naming the file (and the array) when the file is missing or not a
    zip archive, an array in ``required`` is absent, a header is unreadable, an array holds Python
    objects (it would need pickle), or all arrays together would take more than ``max_bytes``
    decompressed (strings included: a header of dtype ``<U100000000`` is 400 MB).
    """
    path = Path(path)
    try:
        zf = zipfile.ZipFile(path)
    except FileNotFoundError:
        raise InputError(f"{what} file not found", path=path) from None
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise InputError(f"not a trackkit {what} file (not an .npz archive: {exc})", path=path) from None
    shapes: dict[str, tuple[int, ...]] = {}
    total = 0
    with zf:
        for member in zf.namelist():
            if not member.endswith(".npy"):
                continue
            name = member[:-4]
            try:
                with zf.open(member) as fh:
                    version = np.lib.format.read_magic(fh)
                    read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                            else np.lib.format.read_array_header_2_0)
                    shape, _, dtype = read(fh)
            except (ValueError, OSError, zipfile.BadZipFile, EOFError, RuntimeError) as exc:
                raise InputError(f"bad array header ({exc})", path=path, field=name) from None
            if dtype.hasobject:
                raise InputError("object arrays are not accepted (they would need pickle)", path=path, field=name)
            shapes[name] = tuple(int(d) for d in shape)
            total += int(np.prod(shape, dtype=np.float64)) * dtype.itemsize
    for name in required:
        if name not in shapes:
            raise InputError(f"not a trackkit {what} file (no array {name!r})", path=path, field=name)
    if total > max_bytes:
        raise InputError(f"the arrays declare {total:,} bytes, more than a {what} file may hold "
                         f"({max_bytes:,})", path=path)
    return shapes
