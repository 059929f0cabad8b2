"""Issue 14 follow-ups: selection by the mean of several metrics (``--metric MOTA,IDF1,HOTA``),
``trackkit track --format kitti --preset FILE`` (the same files as ``trackkit batch``), and typed
preset files (numbers, bools, null, ``"inf"``; old string-valued files still load)."""
from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from trackkit.batch import criterion_name, parse_metrics, sweep_mot
from trackkit.cli import main
from trackkit.errors import InputError
from trackkit.trackers import make_tracker, preset_json_value
from trackkit.trackers.kitti_run import _factory, kitti_preset_settings, typed_kitti_settings

from .test_batch import _files, _short_root

GT_SEQS = ["ADL-Rundle-6", "ETH-Bahnhof", "KITTI-13", "PETS09-S2L1", "TUD-Stadtmitte"]
KITTI_SEQS = "0000,0003,0017"
MEAN3 = "mean(MOTA,IDF1,HOTA)"


@pytest.fixture(scope="module")
def short_mot(mot15_root, tmp_path_factory):
    """The five MOT15 sequences with ground truth, first 50 frames (det and gt)."""
    return _short_root(mot15_root, tmp_path_factory.mktemp("mot15short"), GT_SEQS, 50)


def _key(point) -> str:
    return json.dumps(point, sort_keys=True)


# ------------------------------------------------------------------------- metric parsing


def test_parse_metrics():
    assert parse_metrics(None, ("HOTA", "MOTA", "IDF1"), "HOTA") == ["HOTA"]
    assert parse_metrics("MOTA, IDF1,HOTA", ("HOTA", "MOTA", "IDF1"), "HOTA") == ["MOTA", "IDF1", "HOTA"]
    assert parse_metrics(["IDF1"], ("HOTA", "MOTA", "IDF1"), "HOTA") == ["IDF1"]
    assert criterion_name(["HOTA"]) == "HOTA" and criterion_name(["MOTA", "IDF1", "HOTA"]) == MEAN3
    for bad in ("MOTA,MOTA", "HOTA,sAMOTA", ",", "hota"):
        with pytest.raises(InputError) as exc:
            parse_metrics(bad, ("HOTA", "MOTA", "IDF1"), "HOTA")
        assert exc.value.field == "--metric"


# ------------------------------------------------------------------------- mean criterion, MOT


def test_mean_criterion_matches_a_hand_computation(short_mot, tmp_path, capsys):
    """The chosen points (in-sample and per held-out sequence) are recomputed by hand: every
    metric of every point over a set of sequences from ``trackkit.eval`` on the written files,
    then the unweighted mean of MOTA, IDF1 and HOTA, then the argmax (first on ties)."""
    from trackkit.eval import engine
    from trackkit.eval.mot import evaluate_sequence

    out = tmp_path / "sw"
    assert main(["sweep", str(short_mot), "-o", str(out), "--tracker", "lmot", "--grid", "max_age=2,30",
                 "--grid", "high_thresh=0.4,0.8", "--metric", "MOTA,IDF1,HOTA", "--workers", "2",
                 "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert f"selection criterion {MEAN3}: the unweighted mean of MOTA, IDF1, HOTA" in text
    recs = json.loads((out / "sweep.json").read_text())
    preset = json.loads((out / "preset.json").read_text())
    assert {r["metric"] for r in recs} == {"MOTA", "IDF1", "HOTA", MEAN3}
    assert all(set(r) >= {"tracker", "point", "sequence", "metric", "value", "split"} for r in recs)
    assert preset["selected_by"]["metric"] == MEAN3 and preset["selected_by"]["metrics"] == ["MOTA", "IDF1", "HOTA"]

    # every criterion record is the mean of the three metric records of the same point, sequence, split
    by = {(r["metric"], _key(r["point"]), r["sequence"], r["split"]): r["value"] for r in recs}
    crit = [r for r in recs if r["metric"] == MEAN3]
    assert len(crit) == 4 * 5 + 4 + 5 + 1
    for r in crit:
        k = (_key(r["point"]), r["sequence"], r["split"])
        assert r["value"] == pytest.approx(sum(by[(m, *k)] for m in ("MOTA", "IDF1", "HOTA")) / 3)

    # in-sample: the argmax of the mean of the per-metric "ALL" fit records is the preset's point
    points = [r["point"] for r in recs if r["metric"] == "MOTA" and r["split"] == "fit" and r["sequence"] == "ALL"]
    assert len(points) == 4
    mean_all = [sum(by[(m, _key(p), "ALL", "fit")] for m in ("MOTA", "IDF1", "HOTA")) / 3 for p in points]
    assert len(set(mean_all)) > 1  # the grid separates the points
    best = max(range(4), key=lambda i: (mean_all[i], -i))
    assert preset["selected_by"]["point"] == points[best]
    assert preset["settings"] == {"max_age": int(points[best]["max_age"]),
                                  "high_thresh": float(points[best]["high_thresh"])}
    chosen_flags = [r["chosen"] for r in recs if r["metric"] == MEAN3 and r["split"] == "fit" and r["sequence"] == "ALL"]
    assert chosen_flags == [i == best for i in range(4)]

    # leave-one-sequence-out: recompute the choice on the other sequences from the output files
    gt = {s: short_mot / s / "gt.txt" for s in GT_SEQS}
    raw = {(i, s): evaluate_sequence(gt[s], out / f"p{i:03d}" / f"{s}.txt", raw=True, name=s)
           for i in range(4) for s in GT_SEQS}

    def mean3(i, over):
        res = engine.summary(engine.combine([raw[(i, s)] for s in over]))
        return sum(float(res[m]) for m in ("MOTA", "IDF1", "HOTA")) / 3

    held = {r["sequence"]: r for r in crit if r["split"] == "heldout" and r["sequence"] != "ALL"}
    for s in GT_SEQS:
        scores = [mean3(i, [o for o in GT_SEQS if o != s]) for i in range(4)]
        want = max(range(4), key=lambda i: (scores[i], -i))
        assert held[s]["point"] == points[want]
        assert held[s]["value"] == pytest.approx(mean3(want, [s]))
    # the cross-validated estimate: each metric over the held-out choices, then their mean
    comb = engine.summary(engine.combine([raw[(points.index(held[s]["point"]), s)] for s in GT_SEQS]))
    cv = next(r for r in crit if r["split"] == "heldout" and r["sequence"] == "ALL")["value"]
    assert cv == pytest.approx(sum(float(comb[m]) for m in ("MOTA", "IDF1", "HOTA")) / 3)
    assert preset["selected_by"]["cv_estimate"] == pytest.approx(cv)
    for m in ("MOTA", "IDF1", "HOTA"):
        assert preset["selected_by"]["components"][m]["cv_estimate"] == pytest.approx(float(comb[m]))


def test_single_metric_records_unchanged(short_mot, tmp_path):
    """One metric: no component records, and the same records as a one-element list."""
    a = sweep_mot(short_mot, None, tmp_path / "a", "lmot", [("max_age", ["2", "30"])], "IDF1", workers=1)
    b = sweep_mot(short_mot, None, tmp_path / "b", "lmot", [("max_age", ["2", "30"])], ["IDF1"], workers=1)
    assert a.records() == b.records() and {r["metric"] for r in a.records()} == {"IDF1"}
    assert not a.components and a.metrics == ["IDF1"]


def test_sweep_cli_refuses_bad_metric_lists(short_mot, tmp_path, capsys):
    for bad in ("MOTA,sAMOTA", "HOTA,HOTA"):
        assert main(["sweep", str(short_mot), "-o", str(tmp_path / "o"), "--grid", "max_age=2,3",
                     "--metric", bad]) == 2
        assert "--metric" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------------- KITTI presets


@pytest.fixture(scope="module")
def kitti_sweep(kitti_root, tmp_path_factory):
    """A KITTI sweep (Car, 3 sequences, 4 points, criterion mean(sAMOTA,MOTA)) and its preset."""
    out = tmp_path_factory.mktemp("ksweep")
    root = kitti_root / "train"
    assert main(["sweep", str(root), "--format", "kitti", "-o", str(out), "--seqs", KITTI_SEQS,
                 "--classes", "Car", "--grid", "Car.max_age=2,4", "--grid", "Car.threshold_high=-0.2,-0.5",
                 "--set", "lost_score_penalty=0.5", "--metric", "sAMOTA,MOTA", "--workers", "2",
                 "--no-progress"]) == 0
    return root, out


def test_kitti_mean_criterion_and_typed_preset(kitti_sweep):
    _, out = kitti_sweep
    preset = json.loads((out / "preset.json").read_text())
    recs = json.loads((out / "sweep.json").read_text())
    assert preset["base"] == "kitti" and preset["selected_by"]["metric"] == "mean(sAMOTA,MOTA)"
    assert {r["metric"] for r in recs} == {"sAMOTA", "MOTA", "mean(sAMOTA,MOTA)"} and {r["class"] for r in recs} == {"Car"}
    fit_all = {(r["metric"], _key(r["point"])): r["value"] for r in recs if r["split"] == "fit" and r["sequence"] == "ALL"}
    points = [json.loads(k) for m, k in fit_all if m == "MOTA"]
    mean = [(fit_all[("sAMOTA", _key(p))] + fit_all[("MOTA", _key(p))]) / 2 for p in points]
    best = points[max(range(len(points)), key=lambda i: (mean[i], -i))]
    assert preset["selected_by"]["classes"]["Car"]["point"] == best
    # typed values: JSON numbers of the config's own types, not strings
    s = preset["settings"]
    assert set(s) == {"Car.max_age", "Car.threshold_high", "lost_score_penalty"}
    assert type(s["Car.max_age"]) is int and s["Car.max_age"] == int(best["Car.max_age"])
    assert type(s["Car.threshold_high"]) is float and s["Car.threshold_high"] == float(best["Car.threshold_high"])
    assert type(s["lost_score_penalty"]) is float and s["lost_score_penalty"] == 0.5
    # loaded back: the config fields have those types and values; other classes keep their presets
    make = _factory("lmot3d", kitti_preset_settings(out / "preset.json"))
    car = make("Car").config
    assert type(car.max_age) is int and car.max_age == s["Car.max_age"]
    assert type(car.threshold_high) is float and car.threshold_high == s["Car.threshold_high"]
    assert car.lost_score_penalty == 0.5
    from trackkit.trackers.lmot3d import LMOT3DConfig

    ped = make("Pedestrian").config
    assert ped.max_age == LMOT3DConfig.kitti("Pedestrian").max_age and ped.lost_score_penalty == 0.5


def test_track_kitti_preset_identical_to_batch_and_sweep(kitti_sweep, tmp_path):
    root, out = kitti_sweep
    preset = json.loads((out / "preset.json").read_text())
    chosen = out / f"p{[json.dumps(p) for p in _grid_points(preset)].index(json.dumps(preset['selected_by']['point'])):03d}"
    f = str(out / "preset.json")
    common = ["--format", "kitti", "--seqs", KITTI_SEQS, "--classes", "Car", "--preset", f]
    assert main(["track", str(root), "-o", str(tmp_path / "t"), *common]) == 0
    assert main(["batch", str(root), "-o", str(tmp_path / "b"), *common, "--workers", "2", "--no-progress"]) == 0
    assert _files(tmp_path / "t") == _files(tmp_path / "b") == _files(chosen)
    # a folder of detection files, track vs batch, with the preset and an explicit --set on top
    src = tmp_path / "files"
    src.mkdir()
    shutil.copy(root / "pointrcnn_Car" / "0003.txt", src / "a.txt")
    shutil.copy(root / "pointrcnn_Car" / "0017.txt", src / "b.txt")
    more = ["--format", "kitti", "--classes", "Car", "--preset", f, "--set", "Car.min_hits=2"]
    assert main(["track", str(src), "-o", str(tmp_path / "ft"), *more]) == 0
    assert main(["batch", str(src), "-o", str(tmp_path / "fb"), *more, "--workers", "2", "--no-progress"]) == 0
    assert _files(tmp_path / "ft") == _files(tmp_path / "fb") and len(_files(tmp_path / "fb")) == 2
    assert main(["track", str(src), "-o", str(tmp_path / "plain"), "--format", "kitti", "--classes", "Car"]) == 0
    assert _files(tmp_path / "plain") != _files(tmp_path / "ft")  # the preset did something


def _grid_points(preset):
    from trackkit.batch import grid_points

    return grid_points([(g[0], g[1]) for g in preset["selected_by"]["grid"]])


def test_old_string_valued_kitti_preset_still_loads(kitti_sweep, tmp_path):
    root, out = kitti_sweep
    spec = json.loads((out / "preset.json").read_text())
    old = tmp_path / "old.json"
    old.write_text(json.dumps({**spec, "settings": {k: str(v) for k, v in spec["settings"].items()}}))
    assert all(isinstance(v, str) for v in json.loads(old.read_text())["settings"].values())
    for cls in ("Car", "Cyclist"):
        assert (_factory("lmot3d", kitti_preset_settings(old))(cls).config
                == _factory("lmot3d", kitti_preset_settings(out / "preset.json"))(cls).config)
    args = ["--format", "kitti", "--seqs", "0003", "--classes", "Car"]
    assert main(["track", str(root), "-o", str(tmp_path / "new"), *args, "--preset", str(out / "preset.json")]) == 0
    assert main(["track", str(root), "-o", str(tmp_path / "old"), *args, "--preset", str(old)]) == 0
    assert _files(tmp_path / "new") == _files(tmp_path / "old")


# ------------------------------------------------------------------------- typed values, refusals


def _kpreset(path: Path, settings: dict, base="kitti", tracker="lmot3d") -> Path:
    path.write_text(json.dumps({"format": "trackkit-preset/1", "tracker": tracker, "base": base,
                                "settings": settings}))
    return path


def test_typed_values_round_trip_with_infinities(tmp_path):
    typed = typed_kitti_settings("lmot3d", {"Car.high_score": "-inf", "Pedestrian.min_hits": "2",
                                            "class_aware": "true", "Cyclist.metric": "giou3d"})
    assert typed == {"Car.high_score": "-inf", "Pedestrian.min_hits": 2, "class_aware": True,
                     "Cyclist.metric": "giou3d"}
    f = tmp_path / "k.json"
    f.write_text(json.dumps({"format": "trackkit-preset/1", "tracker": "lmot3d", "base": "kitti", "settings": typed},
                            allow_nan=False))  # standard JSON: no Infinity literal
    make = _factory("lmot3d", kitti_preset_settings(f))
    assert make("Car").config.high_score == -math.inf and make("Pedestrian").config.min_hits == 2
    assert make("Cyclist").config.class_aware is True
    assert preset_json_value((1.5, math.inf)) == [1.5, "inf"]


def test_mot_preset_with_infinite_threshold_round_trips(short_mot, tmp_path):
    """A MOT sweep over low_thresh=-inf writes "-inf" (write_json would turn -inf into null)."""
    out = tmp_path / "sw"
    assert main(["sweep", str(short_mot), "-o", str(out), "--grid", "low_thresh=-inf", "--grid", "max_age=2,30",
                 "--seqs", "KITTI-13,TUD-Stadtmitte", "--workers", "1", "--no-progress"]) == 0
    spec = json.loads((out / "preset.json").read_text())
    assert spec["settings"]["low_thresh"] == "-inf" and type(spec["settings"]["max_age"]) is int
    cfg = make_tracker("lmot", preset=str(out / "preset.json")).config
    assert cfg.low_thresh == -math.inf and cfg.max_age == spec["settings"]["max_age"]


@pytest.mark.parametrize("settings, where", [
    ({"Car.max_age": None}, "settings.Car.max_age"),
    ({"Truck.max_age": 3}, "settings.Truck.max_age"),
    ({"Car.bogus": 3}, "settings.Car.bogus"),
    ({"Car.max_age": "many"}, "settings.Car.max_age"),
    ({"Car.max_age": -1}, "settings.Car.max_age"),
])
def test_bad_kitti_preset_values_name_file_and_field(tmp_path, settings, where):
    f = _kpreset(tmp_path / "k.json", settings)
    with pytest.raises(InputError) as exc:
        kitti_preset_settings(f)
    assert exc.value.field == where and exc.value.path == str(f)


def test_track_refuses_meaningless_preset_combinations(tmp_path, capsys):
    kfile = _kpreset(tmp_path / "k.json", {"Car.max_age": 3})
    mfile = _kpreset(tmp_path / "m.json", {"max_age": 3}, base="default", tracker="lmot")
    det = tmp_path / "det.txt"
    det.write_text("0,2,0.5,10,10,50,50,0.9,1,1,1,1,1,1,0\n")
    cases = [
        (["track", str(det), "--format", "kitti", "--preset", "paper"], "not the named preset 'paper'"),
        (["track", str(det), "--format", "kitti", "--preset", str(mfile)], "base 'default'"),
        (["track", str(det), "--preset", str(kfile)], "needs --format kitti"),
        (["track", str(det), "--format", "kitti", "--tracker", "ab3d", "--preset", str(kfile)], "not 'ab3d'"),
    ]
    for argv, msg in cases:
        assert main([*argv, "-o", str(tmp_path / "o.txt")]) == 2
        err = capsys.readouterr().err
        assert msg in err and ("--preset" in err or str(kfile) in err), err
    assert not (tmp_path / "o.txt").exists()
    with pytest.raises(InputError, match="track --format kitti --preset FILE"):
        make_tracker("lmot3d", preset=str(kfile))
