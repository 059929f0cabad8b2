"""``trackkit sweep --format kitti --exact-means``: every evaluation of the sweep uses
``KittiConfig(track_means="exact")`` (each track's mean score computed once, not AB3DMOT's
drifting recomputation, quirk 7 of ``trackkit.eval.kitti``); checked against ``evaluate_kitti``
on the sweep's own written files, and the choice recorded in the report and the preset."""
from __future__ import annotations

import contextlib
import io
import json
import shutil

import pytest

from trackkit.batch import _argmax, grid_points, kitti_eval_task, parse_grid, sweep_kitti
from trackkit.cli import main
from trackkit.errors import InputError
from trackkit.eval.kitti import KittiConfig, evaluate_kitti

SEQS = ["0000", "0004", "0017"]          # the short training sequences with pedestrians
CLS = "Pedestrian"
GRID = ["high_score=-inf,0"]


@pytest.fixture(scope="module")
def exact_sweep(kitti_root, tmp_path_factory):
    root = kitti_root / "train"
    if not all((root / "label" / f"{s}.txt").is_file() for s in SEQS) or not (root / f"pointrcnn_{CLS}").is_dir():
        pytest.skip(f"KITTI sequences {SEQS} / pointrcnn_{CLS} not under {root}")
    out = tmp_path_factory.mktemp("exact_sweep")
    report = io.StringIO()
    with contextlib.redirect_stdout(report):
        code = main(["sweep", str(root), "--format", "kitti", "-o", str(out), "--seqs", ",".join(SEQS),
                     "--classes", CLS, *[a for g in GRID for a in ("--grid", g)], "--exact-means",
                     "--workers", "1", "--no-progress"])
    assert code == 0
    return root, out, report.getvalue()


def _exact(gt, pred, seqs):
    return evaluate_kitti(gt, pred, classes=CLS, seqs=seqs, config=KittiConfig(track_means="exact"))


def _key(point) -> str:
    return json.dumps(point, sort_keys=True)


def test_every_evaluation_is_the_exact_evaluator(exact_sweep):
    root, out, report = exact_sweep
    gt = root / "label"
    recs = json.loads((out / "sweep.json").read_text())
    fit = {(_key(r["point"]), r["sequence"]): r["value"] for r in recs if r["split"] == "fit"}
    points = [_key(p) for p in grid_points(parse_grid(GRID))]
    assert len(points) == 2 and {k[0] for k in fit} == set(points)
    for i, k in enumerate(points):
        res = _exact(gt, out / f"p{i:03d}", SEQS)
        assert fit[(k, "ALL")] == res["combined"][CLS]["sAMOTA"]
        for s in SEQS:
            assert fit[(k, s)] == res["sequences"][s][CLS]["sAMOTA"]
    # the held-out choices are the exact evaluator's argmax over the other sequences
    held = {r["sequence"]: r for r in recs if r["split"] == "heldout"}
    chosen = {}
    for s in SEQS:
        others = [o for o in SEQS if o != s]
        vals = [_exact(gt, out / f"p{i:03d}", others)["combined"][CLS]["sAMOTA"] for i in range(2)]
        i = _argmax(vals)
        chosen[s] = i
        assert held[s]["chosen_on"] == others
        assert held[s]["value"] == _exact(gt, out / f"p{i:03d}", SEQS)["sequences"][s][CLS]["sAMOTA"]
    cv = out / "cv_check"
    cv.mkdir(exist_ok=True)
    for s in SEQS:
        shutil.copyfile(out / f"p{chosen[s]:03d}" / f"{s}.txt", cv / f"{s}.txt")
    assert held["ALL"]["value"] == _exact(gt, cv, SEQS)["combined"][CLS]["sAMOTA"]
    preset = json.loads((out / "preset.json").read_text())
    assert preset["selected_by"]["track_means"] == "exact"
    assert preset["selected_by"]["in_sample"] == max(fit[(k, "ALL")] for k in points)
    assert "evaluator: exact track means (--exact-means)" in report


def test_default_sweep_records_ab3dmot_evaluator(exact_sweep, tmp_path):
    """Same files, the default evaluator: the engine's evaluation task with the default is
    ``evaluate_kitti`` with AB3DMOT's drifting means, and the flag only changes the config."""
    root, out, _ = exact_sweep
    gt = root / "label"
    for i in range(2):
        pdir = out / f"p{i:03d}"
        got = kitti_eval_task(str(gt), str(pdir), CLS, SEQS, "sAMOTA", per_sequence=True)
        ref = evaluate_kitti(gt, pdir, classes=CLS, seqs=SEQS)
        assert got["ALL"] == ref["combined"][CLS]["sAMOTA"]
        ex = kitti_eval_task(str(gt), str(pdir), CLS, SEQS, "sAMOTA", track_means="exact")
        assert ex["ALL"] == _exact(gt, pdir, SEQS)["combined"][CLS]["sAMOTA"]


def test_exact_means_refused_for_mot(tmp_path, capsys):
    det = tmp_path / "SEQ" / "det"
    det.mkdir(parents=True)
    (det / "det.txt").write_text("1,-1,0,0,10,10,0.9,-1,-1,-1\n")
    assert main(["sweep", str(tmp_path), "-o", str(tmp_path / "o"), "--grid", "max_age=2,3",
                 "--exact-means"]) == 2
    assert "--exact-means" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_bad_track_means_refused_before_tracking(kitti_root, tmp_path):
    root = kitti_root / "train"
    with pytest.raises(InputError, match="track_means"):
        sweep_kitti(root, None, tmp_path / "o", "lmot3d", [("min_hits", ["1"])], classes=[CLS],
                    seqs=["0000", "0004"], workers=1, track_means="drift")
    assert not (tmp_path / "o").exists()
