"""Metric plots (matplotlib, the ``viz`` extra): HOTA-vs-alpha and AB3DMOT's sMOTA-vs-recall curve.

matplotlib is imported lazily so evaluation never needs it; files are written atomically.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from ..errors import TrackkitError
from .engine import ALPHAS


def _plt():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise TrackkitError("plots need matplotlib: pip install 'trackkit[viz]'") from exc
    return plt


def _finish(plt, fig, ax, path: str | Path) -> Path:
    """Grid, legend, atomic save, close: the common end of every plot."""
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left")
    path = Path(path)
    with atomic_write(path, "wb", encoding=None) as fh:
        fig.savefig(fh, format=path.suffix.lstrip(".") or "png", dpi=110)
    plt.close(fig)
    return path


def plot_hota_alpha(hota: Mapping[str, np.ndarray], path: str | Path, title: str = "") -> Path:
    """HOTA, DetA, AssA, LocA against the localisation threshold alpha (raw HOTA results)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for key, style in (("HOTA", "r-"), ("DetA", "b-"), ("AssA", "g-"), ("LocA", "m--")):
        vals = np.asarray(hota[key], float)
        ax.plot(ALPHAS, 100 * vals, style, label=f"{key} ({100 * vals.mean():.1f})")
    ax.set(xlabel="alpha (localisation threshold)", ylabel="score (%)", xlim=(0, 1), ylim=(0, 100),
           title=title or "HOTA vs alpha")
    return _finish(plt, fig, ax, path)


def plot_recall_curve(curve: Mapping[str, list], path: str | Path, title: str = "",
                      recall_points: int = 40) -> Path:
    """sMOTA (and MOTA) at each recall point of the AB3DMOT sweep; sAMOTA is the area under sMOTA."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 4))
    r = np.asarray(curve["recall"], float)
    sm = np.asarray(curve["sMOTA"], float)
    mo = np.asarray(curve["MOTA"], float)
    ax.plot(r, 100 * sm, "b.-", label=f"sMOTA (sAMOTA {100 * sm.sum() / recall_points:.2f})")
    ax.plot(r, 100 * mo, "g.--", label=f"MOTA (AMOTA {100 * mo.sum() / recall_points:.2f})")
    if len(mo):
        k = int(np.argmax(mo))
        ax.plot(r[k], 100 * mo[k], "or", label=f"best MOTA {100 * mo[k]:.2f}")
    ax.set(xlabel="recall", ylabel="score (%)", xlim=(0, 1), ylim=(min(0, 100 * mo.min(initial=0)), 100),
           title=title or "sMOTA vs recall")
    return _finish(plt, fig, ax, path)
