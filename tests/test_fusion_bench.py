"""Smoke run of benchmarks/fusion.py on two small MOT15 sequences (record fields, LOSO bookkeeping)."""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

_BENCH = Path(__file__).resolve().parent.parent / "benchmarks" / "fusion.py"


def _load():
    spec = importlib.util.spec_from_file_location("fusion_bench", _BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("fusion_bench", mod)  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_fusion_benchmark_records(mot15_root, tmp_path, capsys):
    bench = _load()
    out = tmp_path / "f.json"
    assert bench.main(["--data", str(mot15_root), "--seqs", "TUD-Stadtmitte", "KITTI-13",
                       "--members", "sort,lmot", "--max-train", "1500", "--json", str(out)]) == 0
    recs = json.loads(out.read_text())
    per_seq = [r for r in recs if r["seq"] not in ("mean", "all")]
    assert {r["method"] for r in per_seq} == {"member", "fp-svm", "union", "intersection", "svm-union"}
    assert len(per_seq) == 2 * (2 * 2 + 3)
    for r in per_seq:
        for k in ("method", "tracker", "MOTA", "IDF1", "FP", "FN", "FP_removed_pct", "TP_lost_pct"):
            assert k in r
        assert r["loso"] is True
    svm = [r for r in per_seq if r["method"] == "fp-svm"]
    assert all(0 <= r["FP_removed_pct"] <= 100 and 0 <= r["TP_lost_pct"] <= 100 for r in svm)
    # the FP-SVM only removes boxes: FP never grows, FN never shrinks
    member = {(r["seq"], r["tracker"]): r for r in per_seq if r["method"] == "member"}
    for r in svm:
        m = member[r["seq"], r["tracker"]]
        assert r["FP"] <= m["FP"] and r["FN"] >= m["FN"]
    mean = next(r for r in recs if r["seq"] == "mean" and r["method"] == "member" and r["tracker"] == "sort")
    assert mean["MOTA"] == np.mean([member[s, "sort"]["MOTA"] for s in ("TUD-Stadtmitte", "KITTI-13")])
    assert "| svm-union |" in capsys.readouterr().out


def test_fusion_benchmark_track_features_and_mean_rule(mot15_root, tmp_path):
    bench = _load()
    out = tmp_path / "g.json"
    assert bench.main(["--data", str(mot15_root), "--seqs", "TUD-Stadtmitte", "KITTI-13", "--members", "sort,lmot",
                       "--max-train", "1500", "--features", "relative+score+track", "--C", "0.1",
                       "--union-rule", "both", "--json", str(out)]) == 0
    recs = [r for r in json.loads(out.read_text()) if r["seq"] not in ("mean", "all")]
    assert {r["method"] for r in recs} == {"member", "fp-svm", "union", "intersection", "svm-union",
                                           "svm-union-mean"}
    assert all(r["features"] == "relative+score+track" and r["union_rule"] == "both" for r in recs)
    assert len(recs) == 2 * (2 * 2 + 4)
    # with the track features the FP-SVM still only removes boxes
    member = {(r["seq"], r["tracker"]): r for r in recs if r["method"] == "member"}
    for r in (r for r in recs if r["method"] == "fp-svm"):
        assert r["FP"] <= member[r["seq"], r["tracker"]]["FP"] and r["FN"] >= member[r["seq"], r["tracker"]]["FN"]
