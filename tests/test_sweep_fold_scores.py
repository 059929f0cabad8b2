"""``trackkit sweep`` records every leave-one-sequence-out fold's scores: each held-out record's
``others_scores`` lists every grid point's score on the other sequences, so each fold's choice is
rebuilt from ``sweep.json`` alone (argmax, first in grid order on ties, null never winning) and
checked against the recorded choice; the scores themselves are checked against ``trackkit.eval``
on the sweep's written files."""
from __future__ import annotations

import json
import math

import pytest

from trackkit.cli import main

from .test_batch import _short_root

MOT_SEQS = ["ADL-Rundle-6", "KITTI-13", "TUD-Stadtmitte"]
MOT_METRICS = ("MOTA", "IDF1", "HOTA")
MEAN3 = "mean(MOTA,IDF1,HOTA)"
KITTI_SEQS = ["0000", "0004", "0017"]
KITTI_CLASS = "Pedestrian"


def _rebuilt_choice(others_scores: list[dict]) -> dict:
    """The documented rule on the records alone: the largest value, the first in grid order on
    ties; a null (NaN) value never wins; all null: the first point."""
    best, top = 0, -math.inf
    for i, entry in enumerate(others_scores):
        v = entry["value"]
        if v is not None and v > top:
            best, top = i, v
    return others_scores[best]["point"]


def _heldout(recs: list[dict], metric: str) -> dict[str, dict]:
    return {r["sequence"]: r for r in recs
            if r["metric"] == metric and r["split"] == "heldout" and r["sequence"] != "ALL"}


def _grid_points(recs: list[dict], metric: str) -> list[dict]:
    return [r["point"] for r in recs if r["metric"] == metric and r["split"] == "fit" and r["sequence"] == "ALL"]


@pytest.fixture(scope="module")
def mot_sweep(mot15_root, tmp_path_factory):
    root = _short_root(mot15_root, tmp_path_factory.mktemp("mot_short"), MOT_SEQS, 40)
    out = tmp_path_factory.mktemp("mot_sweep")
    assert main(["sweep", str(root), "-o", str(out), "--tracker", "lmot", "--grid", "max_age=2,30",
                 "--grid", "high_thresh=0.4,0.8", "--metric", ",".join(MOT_METRICS), "--workers", "1",
                 "--no-progress"]) == 0
    return root, out, json.loads((out / "sweep.json").read_text())


def test_mot_fold_choices_rebuilt_from_the_records(mot_sweep):
    _, _, recs = mot_sweep
    points = _grid_points(recs, MEAN3)
    assert len(points) == 4
    held = _heldout(recs, MEAN3)
    assert sorted(held) == sorted(MOT_SEQS)
    separated = False
    for s, h in held.items():
        scores = h["others_scores"]
        assert [e["point"] for e in scores] == points  # every grid point, in grid order
        assert h["chosen_on"] == [o for o in MOT_SEQS if o != s]
        assert _rebuilt_choice(scores) == h["point"]
        separated |= len({e["value"] for e in scores}) > 1
    assert separated, "the grid should separate the points on some fold"


def test_mot_several_metrics_fold_scores_are_consistent(mot_sweep):
    """Each metric's records hold its own fold scores and the criterion's choice; the criterion's
    fold score of a point is the unweighted mean of the metrics' fold scores of that point."""
    _, _, recs = mot_sweep
    crit = _heldout(recs, MEAN3)
    per_metric = {m: _heldout(recs, m) for m in MOT_METRICS}
    for s, h in crit.items():
        for m in MOT_METRICS:
            assert per_metric[m][s]["point"] == h["point"]  # the criterion's choice
            assert [e["point"] for e in per_metric[m][s]["others_scores"]] == [e["point"] for e in h["others_scores"]]
        for i, e in enumerate(h["others_scores"]):
            parts = [per_metric[m][s]["others_scores"][i]["value"] for m in MOT_METRICS]
            assert e["value"] == pytest.approx(sum(parts) / len(parts))


def test_mot_fold_scores_match_the_evaluator(mot_sweep):
    """The recorded fold scores are the dataset-level metrics of the other sequences, recomputed
    with ``trackkit.eval`` on the sweep's own output files."""
    from trackkit.eval import engine
    from trackkit.eval.mot import evaluate_sequence

    root, out, recs = mot_sweep
    points = _grid_points(recs, MEAN3)
    raw = {(i, s): evaluate_sequence(root / s / "gt.txt", out / f"p{i:03d}" / f"{s}.txt", raw=True, name=s)
           for i in range(len(points)) for s in MOT_SEQS}
    for m in MOT_METRICS:
        for s, h in _heldout(recs, m).items():
            others = [o for o in MOT_SEQS if o != s]
            want = [float(engine.summary(engine.combine([raw[(i, o)] for o in others]))[m])
                    for i in range(len(points))]
            assert [e["value"] for e in h["others_scores"]] == pytest.approx(want)


def test_kitti_fold_choices_rebuilt_from_the_records(kitti_root, tmp_path):
    from trackkit.eval.kitti import evaluate_kitti

    root = kitti_root / "train"
    if not all((root / "label" / f"{s}.txt").is_file() for s in KITTI_SEQS) \
            or not (root / f"pointrcnn_{KITTI_CLASS}").is_dir():
        pytest.skip(f"KITTI sequences {KITTI_SEQS} / pointrcnn_{KITTI_CLASS} not under {root}")
    out = tmp_path / "k"
    assert main(["sweep", str(root), "--format", "kitti", "-o", str(out), "--seqs", ",".join(KITTI_SEQS),
                 "--classes", KITTI_CLASS, "--grid", "high_score=-inf,0", "--workers", "1", "--no-progress"]) == 0
    recs = json.loads((out / "sweep.json").read_text())
    assert {r["class"] for r in recs} == {KITTI_CLASS}
    points = _grid_points(recs, "sAMOTA")
    held = _heldout(recs, "sAMOTA")
    assert len(points) == 2 and sorted(held) == KITTI_SEQS
    for s, h in held.items():
        scores = h["others_scores"]
        assert [e["point"] for e in scores] == points
        assert _rebuilt_choice(scores) == h["point"]
        others = [o for o in KITTI_SEQS if o != s]
        want = [evaluate_kitti(root / "label", out / f"p{i:03d}", classes=KITTI_CLASS, seqs=others)
                ["combined"][KITTI_CLASS]["sAMOTA"] for i in range(len(points))]
        assert [e["value"] for e in scores] == pytest.approx(want)
