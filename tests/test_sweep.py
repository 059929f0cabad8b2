"""``trackkit sweep``: leave-one-sequence-out selection, preset files, and the LMOT sweep over the
MOT15 files on a 2-worker Dask ``LocalCluster`` (identical to serial, and a worker killed
mid-sweep loses or duplicates nothing)."""
from __future__ import annotations

import json
import os
import signal
import time
from collections import Counter
from pathlib import Path

import pytest

from trackkit.batch import grid_points, loso_select, parse_grid, sweep_mot
from trackkit.cli import main
from trackkit.errors import InputError
from trackkit.trackers import make_tracker

from .test_batch import _files, _short_root

GT_SEQS = ["ADL-Rundle-6", "ETH-Bahnhof", "KITTI-13", "PETS09-S2L1", "TUD-Stadtmitte"]
GRID12 = ["max_age=10,30", "min_hits=1,3", "high_thresh=0.5,0.6,0.7"]  # 12 points


@pytest.fixture(scope="module")
def short_mot(mot15_root, tmp_path_factory):
    """The five MOT15 sequences with ground truth, first 50 frames (det and gt)."""
    return _short_root(mot15_root, tmp_path_factory.mktemp("mot15short"), GT_SEQS, 50)


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as c:
        yield c


def _outputs(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.txt"))}


# ------------------------------------------------------------------------------------ selection


def test_loso_select_scores_the_held_out_choice():
    seqs = ["a", "b", "c"]
    # point 0 wins on a and b, point 1 wins big on c only
    table = {(0, "a"): 9, (0, "b"): 9, (0, "c"): 0, (1, "a"): 5, (1, "b"): 5, (1, "c"): 30}

    def score(i, over):
        return sum(table[(i, s)] for s in over) / len(over)

    heldout, estimate, combined, best = loso_select([{}, {}], seqs, score,
                                                    lambda ch: sum(table[(ch[s], s)] for s in seqs) / 3)
    assert best == 1 and combined == [6, pytest.approx(40 / 3)]
    # leaving a out: b,c favour point 1 (17.5 vs 4.5); leaving c out: a,b favour point 0
    assert heldout == {"a": (1, 5), "b": (1, 5), "c": (0, 0)}
    assert estimate == pytest.approx(10 / 3) and estimate < combined[best]  # the honest number is lower
    with pytest.raises(InputError, match="at least 2"):
        loso_select([{}], ["a"], score, lambda ch: 0)


def test_grid_parsing():
    g = parse_grid(["max_age=1,2", "min_hits=3"])
    assert grid_points(g) == [{"max_age": "1", "min_hits": "3"}, {"max_age": "2", "min_hits": "3"}]
    for bad in (["max_age"], ["max_age="], ["a=1", "a=2"], ["a=1,1"]):
        with pytest.raises(InputError):
            parse_grid(bad)
    with pytest.raises(InputError):
        parse_grid([])


def test_sweep_cli_writes_preset_and_records(short_mot, tmp_path, capsys):
    out = tmp_path / "sw"
    code = main(["sweep", str(short_mot), "--gt", str(short_mot), "-o", str(out), "--tracker", "lmot",
                 "--grid", "max_age=5,30", "--set", "min_hits=1", "--metric", "IDF1", "--cv", "loso",
                 "--workers", "2", "--json", str(tmp_path / "rec.json")])
    assert code == 0
    text = capsys.readouterr().out
    assert "cross-validated estimate" in text and "best in-sample" in text
    preset = json.loads((out / "preset.json").read_text())
    assert preset["tracker"] == "lmot" and preset["format"] == "trackkit-preset/1"
    assert preset["settings"]["min_hits"] == 1 and preset["settings"]["max_age"] in (5, 30)
    recs = json.loads((tmp_path / "rec.json").read_text())
    assert all(set(r) >= {"metric", "point", "sequence", "split", "tracker", "value"} for r in recs)
    fit = [r for r in recs if r["split"] == "fit" and r["sequence"] != "ALL"]
    held = [r for r in recs if r["split"] == "heldout" and r["sequence"] != "ALL"]
    assert len(fit) == 2 * 5 and len(held) == 5 and {r["metric"] for r in recs} == {"IDF1"}
    for h in held:  # a held-out value is that point's in-sample value on the sequence
        (f,) = [r for r in fit if r["sequence"] == h["sequence"] and r["point"] == h["point"]]
        assert f["value"] == h["value"] and h["sequence"] not in h["chosen_on"]
    cv = [r for r in recs if r["split"] == "heldout" and r["sequence"] == "ALL"]
    assert len(cv) == 1 and cv[0]["value"] == pytest.approx(preset["selected_by"]["cv_estimate"])
    # the preset reproduces the chosen point's outputs, via the CLI and make_tracker
    chosen = "p000" if preset["settings"]["max_age"] == 5 else "p001"
    assert main(["batch", str(short_mot), "-o", str(tmp_path / "b"), "--preset", str(out / "preset.json"),
                 "--workers", "1"]) == 0
    assert _files(tmp_path / "b") == _files(out / chosen)
    assert make_tracker("lmot", preset=str(out / "preset.json")).config.max_age == preset["settings"]["max_age"]


def test_sweep_refuses_bad_points_before_work(short_mot, tmp_path):
    with pytest.raises(InputError, match="grid point max_age=x"):
        sweep_mot(short_mot, None, tmp_path / "o", "lmot", parse_grid(["max_age=3,x"]), workers=1)
    with pytest.raises(InputError, match="metric"):
        sweep_mot(short_mot, None, tmp_path / "o", "lmot", parse_grid(["max_age=3"]), metric="sAMOTA")
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------------------------ Dask


def test_lmot_sweep_on_local_cluster_identical_to_serial(short_mot, tmp_path, client):
    grid = parse_grid(GRID12)
    t0 = time.perf_counter()
    serial = sweep_mot(short_mot, None, tmp_path / "serial", "lmot", grid, "HOTA", workers=1)
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    dist = sweep_mot(short_mot, None, tmp_path / "dask", "lmot", grid, "HOTA", client=client)
    t_dask = time.perf_counter() - t0
    print(f"\n12-point LMOT sweep, 5 MOT15 sequences x 50 frames: serial {t_serial:.2f} s, "
          f"LocalCluster(2) {t_dask:.2f} s")
    assert len(serial.points) == 12
    a, b = _outputs(tmp_path / "serial"), _outputs(tmp_path / "dask")
    assert len(a) == 12 * 5 and a == b
    assert serial.records() == dist.records()
    assert dist.cv_estimate <= dist.in_sample + 1e-9  # the selection can only be optimistic in-sample


def test_worker_killed_mid_sweep_loses_and_duplicates_nothing(short_mot, tmp_path, client):
    grid = parse_grid(["max_age=10,30", "min_hits=1,3"])
    serial = sweep_mot(short_mot, None, tmp_path / "serial", "lmot", grid, "HOTA", workers=1)
    before = set(client.scheduler_info()["workers"])
    killed = []

    def kill_a_busy_worker(result) -> None:
        if killed:
            return
        pids = client.run(os.getpid)
        busy = [addr for addr, keys in client.processing().items() if keys and addr in pids]
        if busy:
            os.kill(pids[busy[0]], signal.SIGKILL)
            killed.append((busy[0], pids[busy[0]]))

    seen = []
    dist = sweep_mot(short_mot, None, tmp_path / "dask", "lmot", grid, "HOTA", client=client,
                     on_result=lambda r: (seen.append(r.key), kill_a_busy_worker(r)))
    assert killed, "no worker was busy to kill"
    with pytest.raises(ProcessLookupError):
        os.kill(killed[0][1], 0)  # really gone
    assert sorted(Counter(seen).values()) == [1] * 20  # every task reported exactly once
    assert _outputs(tmp_path / "dask") == _outputs(tmp_path / "serial")  # nothing lost or half-written
    assert not [p for p in (tmp_path / "dask").rglob(".*.tmp")]
    assert dist.records() == serial.records()
    keys = Counter((json.dumps(r["point"]), r["sequence"], r["split"]) for r in dist.records())
    assert set(keys.values()) == {1}
    client.wait_for_workers(2, timeout=30)
    assert set(client.scheduler_info()["workers"]) != before  # the nanny brought up a new worker


# ------------------------------------------------------------------------------------ KITTI


def test_kitti_sweep_per_class_preset(kitti_root, tmp_path, capsys):
    root = kitti_root / "train"
    out = tmp_path / "k"
    assert main(["sweep", str(root), "--format", "kitti", "-o", str(out), "--seqs", "0000,0003,0017",
                 "--classes", "Car", "--grid", "max_age=2,4", "--workers", "2"]) == 0
    assert "sAMOTA" in capsys.readouterr().out
    preset = json.loads((out / "preset.json").read_text())
    assert preset["tracker"] == "lmot3d" and set(preset["settings"]) == {"Car.max_age"}
    assert set(preset["selected_by"]["classes"]) == {"Car"}
    assert type(preset["settings"]["Car.max_age"]) is int  # typed values (old files held strings)
    chosen = "p000" if preset["settings"]["Car.max_age"] == 2 else "p001"
    assert main(["batch", str(root), "--format", "kitti", "-o", str(tmp_path / "b"), "--seqs", "0000,0003,0017",
                 "--classes", "Car", "--preset", str(out / "preset.json"), "--workers", "1"]) == 0
    assert _files(tmp_path / "b") == _files(out / chosen)
    recs = json.loads((out / "sweep.json").read_text())
    assert {r["class"] for r in recs} == {"Car"} and {r["metric"] for r in recs} == {"sAMOTA"}
