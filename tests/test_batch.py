"""``trackkit batch``: outputs identical to ``trackkit track``, per-task failures, dead workers,
Dask distributed, and preset files (``make_tracker(..., preset=FILE)``)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from trackkit.batch import Task, clean_stale_temps, run_tasks
from trackkit.cli import main
from trackkit.errors import InputError
from trackkit.trackers import make_tracker, read_preset_file

SMALL = "TUD-Campus,KITTI-17,TUD-Stadtmitte"


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _short_root(src: Path, dst: Path, seqs: list[str], frames: int) -> Path:
    """MOT sequences cut to their first ``frames`` frames (det and gt)."""
    for s in seqs:
        (dst / s).mkdir(parents=True)
        for name in ("det.txt", "gt.txt"):
            f = src / s / name
            if f.is_file():
                rows = [ln for ln in f.read_text().splitlines() if ln and int(float(ln.split(",")[0])) <= frames]
                (dst / s / name).write_text("\n".join(rows) + "\n")
    return dst


# ------------------------------------------------------------------------------ process pool


def test_batch_mot_identical_to_track(mot15_root, tmp_path, capsys):
    assert main(["track", str(mot15_root), "-o", str(tmp_path / "serial"), "--seqs", SMALL]) == 0
    assert main(["batch", str(mot15_root), "-o", str(tmp_path / "pool"), "--seqs", SMALL, "--workers", "2",
                 "--no-progress"]) == 0
    serial, pool = _files(tmp_path / "serial"), _files(tmp_path / "pool")
    assert sorted(serial) == sorted(f"{s}.txt" for s in SMALL.split(","))
    assert serial == pool
    out = capsys.readouterr().out
    assert "TUD-Campus.txt" in out and "tracks" in out


def test_batch_kitti_identical_to_track(kitti_root, tmp_path):
    root = kitti_root / "train"
    seqs = "0000,0003"
    assert main(["track", str(root), "--format", "kitti", "-o", str(tmp_path / "serial"), "--seqs", seqs]) == 0
    assert main(["batch", str(root), "--format", "kitti", "-o", str(tmp_path / "pool"), "--seqs", seqs,
                 "--workers", "2", "--set", "Car.max_age=3"]) == 0
    assert main(["track", str(root), "--format", "kitti", "-o", str(tmp_path / "serial2"), "--seqs", seqs,
                 "--set", "Car.max_age=3"]) == 0
    assert _files(tmp_path / "serial2") == _files(tmp_path / "pool")
    assert sorted(_files(tmp_path / "serial")) == ["0000.txt", "0003.txt"]


def test_batch_failure_names_sequence_keeps_others(mot15_root, tmp_path, capsys):
    root = _short_root(mot15_root, tmp_path / "root", ["TUD-Campus", "KITTI-17"], 20)
    bad = root / "BROKEN"
    bad.mkdir()
    (bad / "det.txt").write_text("1,-1,10,10,20,20,0.9,-1,-1,-1\n2,-1,10,oops,20,20,0.9,-1,-1,-1\n")
    out = tmp_path / "out"
    assert main(["batch", str(root), "-o", str(out), "--workers", "2"]) == 1
    err = capsys.readouterr().err
    assert "BROKEN" in err and "det.txt:2" in err and "1 of 3 sequence(s) failed" in err
    assert sorted(_files(out)) == ["KITTI-17.txt", "TUD-Campus.txt"]  # the others written, no temp left


def test_batch_exit_status_all_failed_is_2_some_failed_is_1(mot15_root, tmp_path, capsys):
    """Every sequence failing is a fault (exit 2, EXIT_FAULT); some failing is exit 1; --help says so."""
    from trackkit.cli import EXIT_FAULT

    root = tmp_path / "root"
    for name in ("A", "B"):
        (root / name).mkdir(parents=True)
        (root / name / "det.txt").write_text("1,-1,10,10,20,20,0.9,-1,-1,-1\n2,-1,10,oops,20,20,0.9,-1,-1,-1\n")
    out = tmp_path / "out"
    assert main(["batch", str(root), "-o", str(out), "--workers", "1", "--no-progress"]) == EXIT_FAULT
    err = capsys.readouterr().err
    assert "A: " in err and "B: " in err and "all 2 sequence(s) failed" in err
    assert not list(out.iterdir())
    _short_root(mot15_root, root, ["TUD-Campus"], 10)
    assert main(["batch", str(root), "-o", str(out), "--workers", "1", "--no-progress"]) == 1
    assert "2 of 3 sequence(s) failed" in capsys.readouterr().err
    assert sorted(_files(out)) == ["TUD-Campus.txt"]
    with pytest.raises(SystemExit):
        main(["batch", "--help"])
    assert "2 every sequence failed" in " ".join(capsys.readouterr().out.split())


def test_mot_task_one_streaming_scan(mot15_root, tmp_path, monkeypatch):
    """mot_task validates the file with one streaming scan (no whole-file read_mot) and writes the
    bytes `trackkit track` writes."""
    import trackkit.io.mot as mot_io
    from trackkit.batch import mot_task

    det = mot15_root / "TUD-Campus" / "det.txt"
    assert main(["track", str(det), "-o", str(tmp_path / "track.txt")]) == 0
    scans = []
    real_scan = mot_io.scan_mot

    def counting_scan(*a, **k):
        scans.append(a[0])
        return real_scan(*a, **k)

    def no_read(*a, **k):
        raise AssertionError("read_mot: the whole file read into memory")

    import trackkit.trackers.run as run_mod

    monkeypatch.setattr(mot_io, "scan_mot", counting_scan)
    monkeypatch.setattr(run_mod, "scan_mot", counting_scan)  # a second scan by the tracking run counts
    monkeypatch.setattr(mot_io, "read_mot", no_read)
    value = mot_task("lmot", str(det), str(tmp_path / "batch.txt"))
    assert len(scans) == 1
    assert (tmp_path / "batch.txt").read_bytes() == (tmp_path / "track.txt").read_bytes()
    assert value["rows"] == len((tmp_path / "track.txt").read_text().splitlines())


def test_demo_streams_like_track(tmp_path, monkeypatch, capsys):
    """`trackkit demo` tracks the sample by the streaming path (one scan for every tracker, no
    whole-file read) and writes the bytes `trackkit track` writes."""
    import trackkit.io.mot as mot_io
    import trackkit.trackers.run as run_mod
    from trackkit.cli.demo import SAMPLE

    for name in ("sort", "lmot"):
        assert main(["track", str(SAMPLE / "det.txt"), "--tracker", name, "-o", str(tmp_path / f"{name}.txt")]) == 0
    scans = []
    real_scan = mot_io.scan_mot

    def counting_scan(path, kind="det", *a, **k):
        scans.append((Path(path).name, kind))
        return real_scan(path, kind, *a, **k)

    def no_read(*a, **k):
        raise AssertionError("read_mot: the whole detection file read into memory")

    monkeypatch.setattr(mot_io, "scan_mot", counting_scan)
    monkeypatch.setattr(mot_io, "read_mot", no_read)
    monkeypatch.setattr(run_mod, "track_mot_file", no_read)
    from trackkit.cli import demo

    monkeypatch.setattr(demo, "scan_mot", counting_scan)
    monkeypatch.setattr(run_mod, "scan_mot", counting_scan)  # a tracker scanning the file again counts
    assert main(["demo", "-o", str(tmp_path / "demo")]) == 0
    assert scans.count(("det.txt", "det")) == 1
    for name in ("sort", "lmot"):
        got = (tmp_path / "demo" / name / f"{SAMPLE.name}.txt").read_bytes()
        assert got == (tmp_path / f"{name}.txt").read_bytes()
    assert "HOTA" in capsys.readouterr().out


@pytest.mark.parametrize("case", ["empty", "beyond", "far"])
def test_track_batch_and_side_by_side_refuse_alike(tmp_path, capsys, case):
    """One validating rule (trackkit.io.mot.check_mot_scan) for `track`, `batch` (mot_task) and
    `batch --side-by-side`: the same one-line error, naming the first offending line."""
    from trackkit.batch import mot_sequence_frames, mot_task
    from trackkit.trackers.run import track_mot_stream

    seq = tmp_path / "SEQ"
    seq.mkdir()
    rows = [f"{f},-1,{10 + f},10,20,20,0.9,-1,-1,-1" for f in range(1, 13)]
    if case == "empty":
        rows = []
    elif case == "far":
        rows.append("900000,-1,10,10,20,20,0.9,-1,-1,-1")
    else:
        (seq / "seqinfo.ini").write_text("[Sequence]\nname=SEQ\nseqLength=10\n")
    (seq / "det.txt").write_text("".join(r + "\n" for r in rows))
    last = 10 if case == "beyond" else None
    assert main(["track", str(seq), "-o", str(tmp_path / "t.txt")]) == 2
    line = capsys.readouterr().err.strip().splitlines()[-1]
    want = {"empty": "no detection rows", "beyond": "det.txt:11: frame: detection in frame 11 beyond the "
            "sequence length 10", "far": "det.txt:13: frame: frame 900000 is far beyond"}[case]
    assert want in line
    msgs = []
    for call in (lambda: mot_task("sort", str(seq / "det.txt"), str(tmp_path / "b.txt"), last_frame=last),
                 lambda: mot_sequence_frames(str(seq / "det.txt"), last)):
        with pytest.raises(InputError) as exc:
            call()
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1] and msgs[0] in line
    if case != "empty":  # the Python API tracks an empty file (no --allow-empty there)
        with pytest.raises(InputError, match=want.split(": ", 2)[-1]):
            track_mot_stream(make_tracker("sort"), seq / "det.txt", tmp_path / "s.txt", last_frame=last)
    assert not any((tmp_path / n).exists() for n in ("t.txt", "b.txt", "s.txt"))


def test_batch_errors_before_work(mot15_root, tmp_path, capsys):
    assert main(["batch", str(mot15_root), "-o", str(tmp_path / "o"), "--set", "nope=1"]) == 2
    assert "nope" in capsys.readouterr().err
    assert main(["batch", str(tmp_path / "missing"), "-o", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()


def _die_once(marker: str, value: int, out: str) -> int:
    """Kills its worker process the first time (a worker lost mid-task), then writes ``out``."""
    from trackkit._atomic import atomic_write

    with atomic_write(out) as fh:
        fh.write("partial ")
        if not os.path.exists(marker):
            Path(marker).write_text("died")
            os._exit(9)  # no cleanup, no exception: like SIGKILL / OOM
        fh.write(f"{value}\n")
    return value


def test_pool_retries_a_dead_worker(tmp_path):
    marker = tmp_path / "marker"
    tasks = [Task(f"t{i}", _die_once, {"marker": str(marker) if i == 3 else str(tmp_path / "never"),
                                          "value": i, "out": str(tmp_path / f"t{i}.txt")})
             for i in range(6)]
    (tmp_path / "never").write_text("x")
    seen = []
    res = run_tasks(tasks, workers=2, on_result=lambda r: seen.append(r.key))
    assert marker.exists()  # a worker really died
    assert [r.value for r in res.values()] == list(range(6))
    assert all(r.ok for r in res.values())
    assert sorted(seen) == sorted(res)  # each result reported once
    assert res["t3"].attempts == 2
    clean_stale_temps(tmp_path / f"t{i}.txt" for i in range(6))
    files = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(("t", ".t")))
    assert files == [f"t{i}.txt" for i in range(6)]  # no half-written temp file kept
    assert all((tmp_path / f"t{i}.txt").read_text() == f"partial {i}\n" for i in range(6))


def _to_int(text: str) -> int:
    return int(text)


def test_run_tasks_serial_and_unique_keys(tmp_path):
    with pytest.raises(InputError):
        run_tasks([Task("a", _to_int), Task("a", _to_int)])
    res = run_tasks([Task("a", _to_int, {"text": "3"}), Task("b", _to_int, {"text": "x"})], workers=1)
    assert res["a"].value == 3 and res["b"].error and "ValueError" in res["b"].error


# ------------------------------------------------------------------------------------- Dask


def test_batch_on_dask_identical(mot15_root, tmp_path):
    distributed = pytest.importorskip("distributed")
    root = _short_root(mot15_root, tmp_path / "root", SMALL.split(","), 60)
    assert main(["track", str(root), "-o", str(tmp_path / "serial")]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert main(["batch", str(root), "-o", str(tmp_path / "dask"), "--scheduler", cluster.scheduler_address]) == 0
    assert _files(tmp_path / "serial") == _files(tmp_path / "dask")


def test_batch_scheduler_unreachable(tmp_path, capsys):
    pytest.importorskip("distributed")
    (tmp_path / "root" / "A").mkdir(parents=True)
    (tmp_path / "root" / "A" / "det.txt").write_text("1,-1,10,10,20,20,0.9,-1,-1,-1\n")
    code = main(["batch", str(tmp_path / "root"), "-o", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9"])
    assert code == 2
    assert "scheduler" in capsys.readouterr().err


# ------------------------------------------------------------------------------ preset files


def _preset(path: Path, **spec) -> Path:
    path.write_text(json.dumps({"format": "trackkit-preset/1", "tracker": "lmot", "base": "default", **spec}))
    return path


def test_make_tracker_loads_a_preset_file(tmp_path):
    f = _preset(tmp_path / "p.json", settings={"max_age": 7, "min_hits": 1, "high_thresh": 0.4})
    t = make_tracker("lmot", preset=str(f))
    assert (t.config.max_age, t.config.min_hits, t.config.high_thresh) == (7, 1, 0.4)
    assert make_tracker("lmot", preset=f, max_age=9).config.max_age == 9  # overrides on top, Path works
    assert make_tracker(f"lmot:{f}").config.max_age == 7
    assert make_tracker("lmot", preset="paper").config == make_tracker("lmot:paper").config
    assert make_tracker("lmot", preset="default").config == make_tracker("lmot").config
    paper = _preset(tmp_path / "pp.json", base="paper", settings={"max_age": 5})
    want = make_tracker("lmot", preset="paper", max_age=5).config
    assert make_tracker("lmot", preset=str(paper)).config == want


@pytest.mark.parametrize("content, where", [
    ("{not json", "p.json:1: preset"),
    ("[1, 2]", "JSON object"),
    ('{"format": "other", "tracker": "lmot"}', "format"),
    ('{"format": "trackkit-preset/1", "tracker": "sort", "settings": {}}', "tracker"),
    ('{"format": "trackkit-preset/1", "tracker": "lmot", "settings": {"bogus": 1}}', "settings.bogus"),
    ('{"format": "trackkit-preset/1", "tracker": "lmot", "settings": {"max_age": "many"}}', "settings.max_age"),
    ('{"format": "trackkit-preset/1", "tracker": "lmot", "settings": []}', "settings"),
])
def test_bad_preset_files(tmp_path, content, where):
    f = tmp_path / "p.json"
    f.write_text(content)
    with pytest.raises(InputError) as err:
        make_tracker("lmot", preset=str(f))
    assert where in str(err.value) and str(f) in str(err.value)
    with pytest.raises(InputError, match="not found"):
        make_tracker("lmot", preset=str(tmp_path / "absent.json"))
    with pytest.raises(InputError, match="unknown preset"):
        make_tracker("lmot", preset="nonesuch")


def test_read_preset_file_checks_tracker(tmp_path):
    f = _preset(tmp_path / "p.json", settings={"max_age": 3})
    assert read_preset_file(f, "lmot")["settings"] == {"max_age": 3}
    with pytest.raises(InputError, match="not 'sort'"):
        read_preset_file(f, "sort")


def test_batch_kitti_failure_keeps_other_sequences(kitti_root, tmp_path, capsys):
    import shutil

    src, root = kitti_root / "train", tmp_path / "root"
    for sub in ("label", "pointrcnn_Car"):
        (root / sub).mkdir(parents=True)
        for seq in ("0003", "0017"):
            shutil.copy(src / sub / f"{seq}.txt", root / sub / f"{seq}.txt")
    bad = root / "pointrcnn_Car" / "0017.txt"
    lines = bad.read_text().splitlines()
    lines[4] = "oops," + lines[4]
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert main(["batch", str(root), "--format", "kitti", "--classes", "Car", "-o", str(out), "--workers", "2"]) == 1
    err = capsys.readouterr().err
    assert "0017/Car" in err and "0017.txt:5" in err and "1 of 2 sequence(s) failed" in err
    assert sorted(_files(out)) == ["0003.txt"]
    # the same sequence tracked alone by `trackkit track` gives the same bytes
    assert main(["track", str(root), "--format", "kitti", "--classes", "Car", "--seqs", "0003",
                 "-o", str(tmp_path / "serial")]) == 0
    assert _files(tmp_path / "serial") == _files(out)


def test_kitti_preset_file_is_not_a_2d_preset(tmp_path):
    f = tmp_path / "k.json"
    f.write_text(json.dumps({"format": "trackkit-preset/1", "tracker": "lmot", "base": "kitti",
                             "settings": {"Car.max_age": "3"}}))
    with pytest.raises(InputError, match="--format kitti"):
        make_tracker("lmot", preset=str(f))


def test_batch_kitti_folder_of_files(kitti_root, tmp_path):
    import shutil

    src = tmp_path / "files"
    src.mkdir()
    shutil.copy(kitti_root / "train" / "pointrcnn_Car" / "0003.txt", src / "a.txt")
    shutil.copy(kitti_root / "train" / "pointrcnn_Pedestrian" / "0017.txt", src / "b.txt")
    assert main(["track", str(src), "--format", "kitti", "-o", str(tmp_path / "serial")]) == 0
    assert main(["batch", str(src), "--format", "kitti", "-o", str(tmp_path / "pool"), "--workers", "2"]) == 0
    assert _files(tmp_path / "serial") == _files(tmp_path / "pool") and len(_files(tmp_path / "pool")) == 2
