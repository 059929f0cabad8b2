"""Metric plots (matplotlib, the ``viz`` extra): HOTA-vs-alpha and AB3DMOT's sMOTA-vs-recall curve.

matplotlib is imported lazily so evaluation never needs it; files are written atomically.
``hota_alpha_figure`` / ``recall_curve_figure`` build the figures (returned open, for callers and
tests that inspect or extend them); ``plot_hota_alpha`` / ``plot_recall_curve`` build and save.
Both name the tracker (``tracker=``) in the title and the legend.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from ..errors import TrackkitError
from .engine import ALPHAS

__all__ = ["best_mota_index", "hota_alpha_figure", "plot_hota_alpha", "plot_recall_curve", "recall_curve_figure"]

_HOTA_STYLES = (("HOTA", "r-"), ("DetA", "b-"), ("AssA", "g-"), ("LocA", "m--"))


def _plt():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise TrackkitError("plots need matplotlib: pip install 'trackkit[viz]'") from exc
    return plt


def _save(plt, fig, path: str | Path) -> Path:
    path = Path(path)
    with atomic_write(path, "wb", encoding=None) as fh:
        fig.savefig(fh, format=path.suffix.lstrip(".") or "png", dpi=110)
    plt.close(fig)
    return path


def _title(what: str, title: str, tracker: str) -> str:
    head = f"{tracker}: {what}" if tracker else what
    return f"{head} ({title})" if title else head


def hota_alpha_figure(hota: Mapping[str, np.ndarray], title: str = "", *, tracker: str = "",
                      sequences: Mapping[str, Mapping[str, np.ndarray]] | None = None, key: str = "HOTA"):
    """The HOTA-vs-alpha figure (open). With ``sequences`` (``{name: raw HOTA results}``) a second
    panel beside it shows ``key`` (default HOTA) of every sequence against alpha, the combined
    curve in bold on top."""
    plt = _plt()
    per = dict(sequences or {})
    fig, axes = plt.subplots(1, 2 if per else 1, figsize=(10.5 if per else 5.5, 4), squeeze=False)
    ax = axes[0, 0]
    for name, style in _HOTA_STYLES:
        vals = np.asarray(hota[name], float)
        ax.plot(ALPHAS, 100 * vals, style, label=f"{name} ({100 * vals.mean():.1f})")
    ax.set(xlabel="alpha (localisation threshold)", ylabel="score (%)", xlim=(0, 1), ylim=(0, 100),
           title=_title("HOTA vs alpha", title or "combined", tracker))
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", title=tracker or None, fontsize=8)
    if per:
        ax2 = axes[0, 1]
        cmap = plt.get_cmap("tab10" if len(per) <= 10 else "tab20")
        for j, (name, h) in enumerate(sorted(per.items())):
            vals = np.asarray(h[key], float)
            ax2.plot(ALPHAS, 100 * vals, "-", lw=1, color=cmap(j % cmap.N), label=f"{name} ({100 * vals.mean():.1f})")
        vals = np.asarray(hota[key], float)
        ax2.plot(ALPHAS, 100 * vals, "k-", lw=2.5, label=f"combined ({100 * vals.mean():.1f})")
        ax2.set(xlabel="alpha (localisation threshold)", ylabel=f"{key} (%)", xlim=(0, 1), ylim=(0, 100),
                title=_title(f"{key} per sequence", "", tracker))
        ax2.grid(alpha=0.3)
        ax2.legend(loc="lower left", title=tracker or None, fontsize=7 if len(per) <= 12 else 5,
                   ncol=1 if len(per) <= 12 else 2)
    fig.tight_layout()
    return fig


def plot_hota_alpha(hota: Mapping[str, np.ndarray], path: str | Path, title: str = "", *, tracker: str = "",
                    sequences: Mapping[str, Mapping[str, np.ndarray]] | None = None) -> Path:
    """HOTA, DetA, AssA, LocA against the localisation threshold alpha (raw HOTA results), saved to
    ``path``; ``tracker`` names the tracker, ``sequences`` adds the per-sequence panel."""
    fig = hota_alpha_figure(hota, title, tracker=tracker, sequences=sequences)
    return _save(_plt(), fig, path)


def best_mota_index(curve: Mapping[str, list], best: Mapping | None = None) -> int | None:
    """The recall point of the evaluator's best-MOTA threshold (``None``: no point has MOTA > 0).

    :func:`trackkit.eval.kitti.evaluate_kitti_class` walks the recall points in increasing recall
    and keeps a threshold only when its MOTA is *strictly* greater than the best so far (starting
    at 0, as AB3DMOT): the threshold of the first of tied maxima. Points that share that threshold
    (tracks are scored by their mean score, so a track's rows tie and one threshold can serve
    several recall points) are one and the same pass; its measured recall lies at the end of the
    tied block, so the point is the one nearest ``best["Recall"]`` (percent, the evaluator's
    reported recall at the best threshold) when given, else the last of the block. With ``best``
    the threshold is ``best["best_threshold"]`` itself.
    """
    mo = [float(m) for m in curve["MOTA"]]
    thr = curve.get("threshold")
    k, top = None, 0.0
    for i, m in enumerate(mo):
        if m > top:
            k, top = i, m
    if best is not None and thr is not None and "best_threshold" in best:
        bt = best["best_threshold"]
        if bt is None:
            return None
        hits = [i for i, t in enumerate(thr) if float(t) == float(bt)]
        k = hits[0] if hits else k
    if k is None or thr is None:
        return k
    block = [i for i, t in enumerate(thr) if float(t) == float(thr[k])]
    if best is not None and best.get("Recall") is not None:
        r = np.asarray(curve["recall"], float)
        target = float(best["Recall"]) / 100
        return min(block, key=lambda i: (abs(r[i] - target), -i))
    return max(block)


def recall_curve_figure(curve: Mapping[str, list], title: str = "", recall_points: int = 40, *,
                        tracker: str = "", best: Mapping | None = None):
    """The sMOTA / MOTA vs recall figure (open); ``best`` is the evaluator's class result (``MOTA``,
    ``Recall``, ``best_threshold``) for the best-MOTA point (see :func:`best_mota_index`)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    r = np.asarray(curve["recall"], float)
    sm = np.asarray(curve["sMOTA"], float)
    mo = np.asarray(curve["MOTA"], float)
    ax.plot(r, 100 * sm, "b.-", label=f"sMOTA (sAMOTA {100 * sm.sum() / recall_points:.2f})")
    lo = min(0.0, 100 * mo.min(initial=0))
    off = f"; down to {lo:.0f}, off the axis" if lo < -100 else ""  # MOTA falls without bound at high recall
    ax.plot(r, 100 * mo, "g.--", label=f"MOTA (AMOTA {100 * mo.sum() / recall_points:.2f}{off})")
    k = best_mota_index(curve, best) if len(mo) else None
    if k is not None:
        y = float(best["MOTA"]) if best is not None and best.get("MOTA") is not None else 100 * mo[k]
        thr = curve.get("threshold")
        extra = f", score >= {float(thr[k]):.3g}" if thr is not None else ""
        if best is not None and best.get("Recall") is not None:
            extra += f",\nmeasured recall {float(best['Recall']):.1f}%"
        ax.plot(r[k], y, "or", label=f"best MOTA {y:.2f}\n(recall point {r[k]:.3f}{extra})")
    elif best is not None and best.get("MOTA") is not None and best.get("Recall") is not None:
        ax.plot(float(best["Recall"]) / 100, float(best["MOTA"]), "xr",
                label=f"MOTA {float(best['MOTA']):.2f}: no threshold > 0, all tracks kept")
    ax.set(xlabel="recall", ylabel="score (%)", xlim=(0, 1), ylim=(max(lo, -100.0), 100),
           title=_title("sMOTA vs recall", title, tracker))
    ax.grid(alpha=0.3)
    ax.legend(loc="best", title=tracker or None, fontsize=7)
    fig.tight_layout()
    return fig


def plot_recall_curve(curve: Mapping[str, list], path: str | Path, title: str = "",
                      recall_points: int = 40, *, tracker: str = "", best: Mapping | None = None) -> Path:
    """sMOTA (and MOTA) at each recall point of the AB3DMOT sweep; sAMOTA is the area under sMOTA.

    ``tracker`` names the tracker; ``best`` (the evaluator's class result) places the best-MOTA
    point at the evaluator's threshold and labels it with the reported MOTA.
    """
    fig = recall_curve_figure(curve, title, recall_points, tracker=tracker, best=best)
    return _save(_plt(), fig, path)
