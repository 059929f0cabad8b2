"""``trackkit eval`` end to end: MOT dataset / seqmap / file modes, plots, KITTI, errors."""
from __future__ import annotations

import json

import pytest

from trackkit.cli import main
from trackkit.eval import evaluate_kitti, evaluate_mot, evaluate_mot_root
from trackkit.eval.kitti import KittiConfig

SEQS = ["KITTI-13", "TUD-Stadtmitte"]


@pytest.fixture(scope="module")
def results(mot15_root, tmp_path_factory):
    from trackkit.trackers import make_tracker, track_mot_file

    out = tmp_path_factory.mktemp("sort_results")
    for seq in SEQS:
        track_mot_file(make_tracker("sort"), mot15_root / seq / "det.txt", out_path=out / f"{seq}.txt")
    return out


def test_dataset_mode_json_and_plots(mot15_root, results, tmp_path, capsys):
    js, plots = tmp_path / "out.json", tmp_path / "plots"
    rc = main(["eval", "--gt", str(mot15_root), "--pred", str(results), "--seqs", ",".join(SEQS),
               "--json", str(js), "--plots", str(plots)])
    assert rc == 0
    table = capsys.readouterr().out
    assert "COMBINED" in table and all(s in table for s in SEQS)
    got = json.loads(js.read_text())
    assert set(got) == {"sequences", "combined"} and set(got["sequences"]) == set(SEQS)
    ref = evaluate_mot_root(mot15_root, results, seqs=SEQS)
    for key in ("MOTA", "MOTP", "IDF1", "HOTA", "DetA", "AssA", "IDs", "FP", "FN", "MT", "ML", "Frag"):
        assert got["combined"][key] == pytest.approx(ref["combined"][key], abs=1e-9)
        for s in SEQS:
            assert got["sequences"][s][key] == pytest.approx(ref["sequences"][s][key], abs=1e-9)
    assert (plots / "hota_alpha.png").stat().st_size > 1000
    # the combined numbers are not a mean of the sequences: counts add up
    assert got["combined"]["FP"] == sum(got["sequences"][s]["FP"] for s in SEQS)


def test_seqmap_and_file_mode_agree(mot15_root, results, tmp_path):
    seqmap = tmp_path / "seqmap.txt"
    seqmap.write_text("name\nTUD-Stadtmitte\n")
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["eval", "--gt", str(mot15_root), "--pred", str(results), "--seqmap", str(seqmap),
                 "--json", str(a), "--metrics", "clear,identity", "--quiet"]) == 0
    assert main(["eval", "--gt", str(mot15_root / "TUD-Stadtmitte" / "gt.txt"),
                 "--pred", str(results / "TUD-Stadtmitte.txt"), "--json", str(b), "--quiet"]) == 0
    ja, jb = json.loads(a.read_text()), json.loads(b.read_text())
    assert list(ja["sequences"]) == ["TUD-Stadtmitte"] and "HOTA" not in ja["combined"]
    direct = evaluate_mot(mot15_root / "TUD-Stadtmitte" / "gt.txt", results / "TUD-Stadtmitte.txt")
    for key in ("MOTA", "IDF1", "IDs", "FP", "FN"):
        assert ja["combined"][key] == jb["combined"][key] == pytest.approx(direct[key])


def test_missing_result_file_is_an_error(mot15_root, results, capsys):
    rc = main(["eval", "--gt", str(mot15_root), "--pred", str(results), "--seqs", "ETH-Bahnhof", "--quiet"])
    assert rc == 2
    assert "ETH-Bahnhof" in capsys.readouterr().err


def test_kitti_file_mode_2d(kitti_root, tmp_path):
    ref = kitti_root / "reference" / "ab3dmot_train" / "0003.txt"
    if not ref.is_file():
        pytest.skip(f"{ref} not found")
    gt = kitti_root / "train" / "label" / "0003.txt"
    js = tmp_path / "k.json"
    assert main(["eval", "--format", "kitti", "--gt", str(gt), "--pred", str(ref), "--classes", "Car",
                 "--iou2d", "0.5", "--json", str(js), "--plots", str(tmp_path), "--quiet"]) == 0
    got = json.loads(js.read_text())
    assert list(got["combined"]) == ["Car"] and list(got["sequences"]) == ["0003"]
    direct = evaluate_kitti(gt, ref, "Car", config=KittiConfig(similarity="iou2d", threshold=0.5))
    for key in ("sAMOTA", "AMOTA", "AMOTP", "MOTA", "MOTP", "IDs", "Frag", "FP", "FN"):
        assert got["combined"]["Car"][key] == pytest.approx(direct["combined"]["Car"][key])
        assert got["sequences"]["0003"]["Car"][key] == pytest.approx(got["combined"]["Car"][key])
    assert (tmp_path / "sMOTA_recall_Car.png").is_file()
    # 2D mode adds IDF1 / HOTA by TrackEval's Kitti2DBox rules (trackkit.eval.kitti2d)
    from trackkit.eval import engine
    from trackkit.eval.kitti2d import kitti2d_sequence
    from trackkit.io.kitti import read_kitti_labels

    p = read_kitti_labels(ref)
    car = p.subset(p.types == "Car")
    table = type("T", (), {"frames": car.frames, "ids": car.ids, "boxes": car.boxes2d})
    data = kitti2d_sequence(read_kitti_labels(gt), table, "Car").data
    ref_sum = engine.summary(engine.evaluate_data(data, ("identity", "hota")))
    for key in ("HOTA", "DetA", "AssA", "IDF1"):
        assert got["combined"]["Car"][key] == pytest.approx(ref_sum[key])
    assert 0 < got["combined"]["Car"]["HOTA"] < 100
