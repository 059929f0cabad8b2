"""Colours stable per track id: the golden-ratio hue sequence, so neighbouring ids differ strongly."""
from __future__ import annotations

import numpy as np

__all__ = ["id_colors"]

_GOLDEN = 0.6180339887498949


def id_colors(ids, saturation: float = 0.85, value: float = 0.95) -> np.ndarray:
    """``(N, 3)`` uint8 **BGR** colours for integer ids; the same id always gets the same colour."""
    ids = np.asarray(ids, dtype=np.int64).reshape(-1)
    h = (ids * _GOLDEN) % 1.0 * 6.0
    i = np.floor(h).astype(np.int64) % 6
    f = h - np.floor(h)
    v = np.full(ids.shape, value)
    p = v * (1 - saturation)
    q = v * (1 - saturation * f)
    t = v * (1 - saturation * (1 - f))
    r = np.choose(i, [v, q, p, p, t, v])
    g = np.choose(i, [t, v, v, q, p, p])
    b = np.choose(i, [p, p, t, v, v, q])
    return np.round(np.stack([b, g, r], axis=1) * 255).astype(np.uint8)
