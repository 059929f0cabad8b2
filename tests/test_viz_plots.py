"""Metric plots: the tracker is named, per-sequence HOTA curves sit beside the combined one, and the
sMOTA-recall plot's best-MOTA point is the evaluator's best threshold, also among ties."""
from __future__ import annotations

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")

from trackkit.eval.engine import ALPHAS
from trackkit.eval.plots import (
    best_mota_index,
    hota_alpha_figure,
    plot_hota_alpha,
    plot_recall_curve,
    recall_curve_figure,
)


def _texts(fig) -> str:
    out = [t.get_text() for t in fig.findobj(matplotlib.text.Text)]
    return "\n".join(out)


def _hota(level: float) -> dict:
    a = np.asarray(ALPHAS, float)
    return {k: np.clip(level * (1.1 - a) + d, 0, 1) for k, d in (("HOTA", 0), ("DetA", .05), ("AssA", -.05),
                                                                   ("LocA", .3))}


def test_hota_plot_names_tracker_and_shows_sequences(tmp_path):
    seqs = {"SEQ-A": _hota(0.4), "SEQ-B": _hota(0.7)}
    fig = hota_alpha_figure(_hota(0.55), "MOT15", tracker="mytracker", sequences=seqs)
    text = _texts(fig)
    assert "mytracker" in fig.axes[0].get_title() and "mytracker" in fig.axes[0].get_legend().get_title().get_text()
    assert "SEQ-A" in text and "SEQ-B" in text and "combined" in text
    assert len(fig.axes) == 2 and len(fig.axes[1].lines) == 3  # two sequences + the combined curve
    np.testing.assert_allclose(fig.axes[1].lines[-1].get_ydata(), 100 * _hota(0.55)["HOTA"])
    matplotlib.pyplot.close(fig)
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        p = plot_hota_alpha(_hota(0.55), tmp_path / "h.svg", tracker="mytracker")
    assert "mytracker" in p.read_text()
    assert plot_hota_alpha(_hota(0.55), tmp_path / "h.png", "combined").stat().st_size > 0  # old call


def _curve(mota, thr):
    r = [(i + 1) / 40 for i in range(len(mota))]
    return {"recall": r, "MOTA": list(mota), "sMOTA": [0.5] * len(mota), "MOTP": [0.7] * len(mota),
            "threshold": list(thr)}


def test_best_mota_rule_on_ties():
    # distinct thresholds: the evaluator keeps the first of tied maxima (strict improvement)
    assert best_mota_index(_curve([0.1, 0.5, 0.5, 0.3], [5, 4, 3, 2])) == 1
    # one threshold for two recall points: one pass, whose recall reaches the end of the block
    assert best_mota_index(_curve([0.1, 0.5, 0.5, 0.3], [5, 4, 4, 2])) == 2
    assert best_mota_index(_curve([0.1, 0.5, 0.5, 0.3], [5, 4, 4, 2]), {"Recall": 5.0, "best_threshold": 4}) == 1
    assert best_mota_index(_curve([-0.2, 0.0, -1.0], [3, 2, 1])) is None  # MOTA never > 0: all tracks kept
    assert best_mota_index(_curve([0.2, 0.1], [3, 2]), {"best_threshold": None}) is None


def test_recall_dot_at_evaluators_choice_on_real_ties(kitti_root, tmp_path):
    from trackkit.eval.kitti import evaluate_kitti

    res = evaluate_kitti(kitti_root / "train" / "label", kitti_root / "reference" / "ab3dmot_train",
                         "Pedestrian", seqs=["0000"])
    best = res["combined"]["Pedestrian"]
    curve = best["curve"]
    mota, thr, rec = (np.asarray(curve[k], float) for k in ("MOTA", "threshold", "recall"))
    tied = np.nonzero(mota == mota.max())[0]
    assert len(tied) > 1  # this sequence has a tie at the best MOTA
    k = best_mota_index(curve, best)
    assert thr[k] == best["best_threshold"]  # the evaluator's threshold
    assert np.isclose(100 * mota[k], best["MOTA"])
    assert k == tied[-1] != int(np.argmax(mota))  # not the first of the tie: the pass reaches recall
    assert abs(rec[k] - best["Recall"] / 100) == min(abs(rec[tied] - best["Recall"] / 100))
    fig = recall_curve_figure(curve, "Pedestrian", tracker="AB3DMOT", best=best)
    dot = [ln for ln in fig.axes[0].lines if ln.get_marker() == "o" and ln.get_color() == "r"]
    assert len(dot) == 1
    assert dot[0].get_xdata()[0] == rec[k] and np.isclose(dot[0].get_ydata()[0], best["MOTA"])
    assert "AB3DMOT" in fig.axes[0].get_title() and "AB3DMOT" in fig.axes[0].get_legend().get_title().get_text()
    matplotlib.pyplot.close(fig)
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        p = plot_recall_curve(curve, tmp_path / "r.svg", "Pedestrian", tracker="AB3DMOT", best=best)
    assert "AB3DMOT" in p.read_text()
    assert plot_recall_curve(curve, tmp_path / "r.png", title="Pedestrian").stat().st_size > 0  # old call


def test_recall_plot_without_positive_mota_marks_all_tracks():
    curve = _curve([-0.5, -0.2], [3, 2])
    fig = recall_curve_figure(curve, best={"MOTA": -10.0, "Recall": 60.0, "best_threshold": None})
    xs = [ln for ln in fig.axes[0].lines if ln.get_marker() == "x"]
    assert len(xs) == 1 and xs[0].get_xdata()[0] == 0.6
    assert "all tracks kept" in _texts(fig)
    matplotlib.pyplot.close(fig)
