"""Side-by-side tracking (``trackkit.trackers.batched``, ``trackkit batch --side-by-side``): every
sequence gets exactly the output of a fresh tracker run on it alone, file for file."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trackkit.core import Detections
from trackkit.errors import InputError
from trackkit.trackers import make_tracker
from trackkit.trackers.batched import track_side_by_side

_FIELDS = ("ids", "boxes", "scores", "classes", "states", "det_index")


def _same(a, b) -> bool:
    return len(a) == len(b) and all(np.array_equal(getattr(x, f), getattr(y, f)) for x, y in zip(a, b)
                                    for f in _FIELDS)


def _scene(rng: np.random.Generator, length: int, n_obj: int, classes: int = 1) -> list[Detections]:
    """Walkers in a crowd over one small shared area (every sequence overlaps every other one, so
    a cross-sequence pair would change the result), with misses, empty frames, duplicate boxes
    (exact ties) and clutter."""
    start = rng.uniform(0, 60, (n_obj, 2))
    vel = rng.normal(0, 2.0, (n_obj, 2))
    size = rng.uniform(15, 35, (n_obj, 2))
    cls = rng.integers(0, classes, n_obj)
    frames = []
    for t in range(length):
        if t % 9 == 4:
            frames.append(Detections.empty())
            continue
        c = start + vel * t + rng.normal(0, 1.5, (n_obj, 2))
        boxes = np.concatenate([c - size / 2, c + size / 2], axis=1)
        keep = rng.random(n_obj) > 0.2
        boxes, k = boxes[keep], cls[keep]
        if len(boxes) and t % 5 == 0:  # an exact duplicate: a tie for every solver
            boxes, k = np.concatenate([boxes, boxes[:1]]), np.concatenate([k, k[:1]])
        clutter = rng.uniform(0, 80, (int(rng.integers(0, 3)), 2))
        boxes = np.concatenate([boxes, np.concatenate([clutter, clutter + 20], axis=1)])
        k = np.concatenate([k, rng.integers(0, classes, len(clutter))])
        scores = rng.uniform(0.05, 1.0, len(boxes))
        frames.append(Detections(boxes, scores, k))
    return frames


def _alone(make, seqs):
    out = []
    for frames in seqs:
        tr = make()
        out.append([tr.update(d) for d in frames])
    return out


CONFIGS = [
    ("sort", {}),
    ("sort", {"max_age": 3, "min_hits": 1, "class_aware": True}),
    ("lmot", {}),
    ("lmot", {"report_lost": True, "min_hits": 1, "class_aware": True}),
    ("lmot", {"matcher": "greedy", "fuse_score": True}),
    ("lmot", {"matcher": "hungarian", "cost": "giou", "motion": "xyah"}),
    ("lmot", {"cost": "diou", "match_thresh_high": 0.95, "freeze_lost_scale": False}),
]


@pytest.mark.parametrize("name,kw", CONFIGS)
def test_side_by_side_equals_one_fresh_tracker_per_sequence(name, kw):
    rng = np.random.default_rng(11)
    seqs = [_scene(rng, length, n, classes=2) for length, n in ((40, 6), (25, 9), (1, 3), (60, 4), (33, 12))]
    make = lambda: make_tracker(name, **kw)
    timer: list[float] = []
    tr = make()
    got = track_side_by_side(tr, seqs, timer)
    assert len(timer) == 1 and timer[0] > 0
    assert tr.group_stride is None  # the tracker is left as a lone tracker again
    want = _alone(make, seqs)
    assert [len(g) for g in got] == [len(s) for s in seqs]
    for g, w in zip(got, want):
        assert _same(g, w)
    for g in got:  # ids renumbered per sequence, from 1
        assert min((int(t.ids.min()) for t in g if len(t)), default=1) == 1
    assert sum(len(t) for t in got[4]) > 50  # not a trivial case


@pytest.mark.parametrize("name", ["sort", "lmot"])
def test_every_association_path_agrees(monkeypatch, name):
    """The per-group fallbacks: groups big enough for the sparse path alone, and merged matrices
    too large for the one-pass path (every group then solved on its own rows)."""
    from trackkit.association import cascade
    from trackkit.trackers import batched, lmot, sort

    rng = np.random.default_rng(5)
    seqs = [_scene(rng, 30, n) for n in (14, 3, 9)]
    make = lambda: make_tracker(name)
    for sparse, merged in ((40, batched.MERGED_MAX_PAIRS), (4096, 0), (40, 0)):
        for mod in (cascade, lmot, sort):
            monkeypatch.setattr(mod, "SPARSE_MIN_PAIRS", sparse)
        monkeypatch.setattr(batched, "MERGED_MAX_PAIRS", merged)
        want = _alone(make, seqs)
        got = track_side_by_side(make(), seqs)
        assert all(_same(g, w) for g, w in zip(got, want)), (sparse, merged)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31 - 1), n_seq=st.integers(1, 5), name=st.sampled_from(["sort", "lmot"]))
def test_side_by_side_property(seed, n_seq, name):
    rng = np.random.default_rng(seed)
    seqs = [_scene(rng, int(rng.integers(0, 25)), int(rng.integers(1, 10))) for _ in range(n_seq)]
    got = track_side_by_side(make_tracker(name), seqs)
    want = _alone(lambda: make_tracker(name), seqs)
    assert all(_same(g, w) for g, w in zip(got, want))


@pytest.mark.parametrize("name", ["amf", "lmot+cmc", "bytetrack", "botsort"])
def test_scene_global_trackers_are_refused(name):
    with pytest.raises(InputError, match="cannot track sequences side by side"):
        track_side_by_side(make_tracker(name), [[Detections.empty()]])


def test_bad_side_by_side_input_is_refused():
    d = Detections(np.array([[0.0, 0, 10, 10]]), np.array([0.9]), np.array([0]))
    with pytest.raises(InputError, match="embeddings"):
        track_side_by_side(make_tracker("lmot"), [[Detections(d.boxes, d.scores, d.classes, np.ones((1, 4)))]])
    with pytest.raises(InputError, match="class ids must be >= 0"):
        track_side_by_side(make_tracker("sort"), [[Detections(d.boxes, d.scores, np.array([-1]))]])
    tr = make_tracker("sort")
    tr.update(d)
    with pytest.raises(InputError, match="empty tracker"):
        track_side_by_side(tr, [[d]])
    assert track_side_by_side(make_tracker("sort"), []) == []


# ------------------------------------------------------------------------------------- CLI

def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _write_mot_root(root: Path, rng: np.random.Generator) -> list[str]:
    """MOT sequences of different lengths (seqinfo.ini seqLength beyond the last detection, empty
    frames, the first detection after frame 1)."""
    names = []
    for s, (length, n) in enumerate(((30, 5), (12, 8), (45, 3), (20, 10))):
        name = f"SYN-{s}"
        (root / name).mkdir(parents=True)
        rows = []
        for t, d in enumerate(_scene(rng, length, n), start=1):
            if t < 3:
                continue
            for b, sc in zip(d.boxes, d.scores):
                rows.append(f"{t},-1,{b[0]:.2f},{b[1]:.2f},{b[2] - b[0]:.2f},{b[3] - b[1]:.2f},{sc:.3f},-1,-1,-1")
        (root / name / "det.txt").write_text("\n".join(rows) + "\n")
        (root / name / "seqinfo.ini").write_text(f"[Sequence]\nname={name}\nseqLength={length + 4}\n")
        names.append(name)
    return names


@pytest.mark.parametrize("tracker", ["sort", "lmot"])
def test_cli_side_by_side_writes_the_files_of_the_serial_run(tmp_path, tracker):
    from trackkit.cli import main

    root = tmp_path / "root"
    names = _write_mot_root(root, np.random.default_rng(3))
    assert main(["track", str(root), "-o", str(tmp_path / "serial"), "--tracker", tracker]) == 0
    assert main(["batch", str(root), "-o", str(tmp_path / "sbs"), "--tracker", tracker, "--workers", "1",
                 "--side-by-side", "--no-progress"]) == 0
    assert main(["batch", str(root), "-o", str(tmp_path / "sbs2"), "--tracker", tracker, "--side-by-side",
                 "--groups", "3", "--workers", "1", "--set", "min_hits=5", "--no-progress"]) == 0
    assert main(["track", str(root), "-o", str(tmp_path / "serial2"), "--tracker", tracker, "--set",
                 "min_hits=5"]) == 0
    serial = _files(tmp_path / "serial")
    assert sorted(serial) == [f"{n}.txt" for n in names] and all(serial.values())
    assert _files(tmp_path / "sbs") == serial
    assert _files(tmp_path / "sbs2") == _files(tmp_path / "serial2") != serial


def test_cli_side_by_side_pool_and_a_bad_sequence(tmp_path, capsys):
    """Two groups on a process pool; a sequence with a detection beyond its seqLength fails alone,
    with the message the per-sequence run gives, and its group's other sequences are written."""
    from trackkit.cli import main

    root = tmp_path / "root"
    names = _write_mot_root(root, np.random.default_rng(8))
    (root / names[1] / "seqinfo.ini").write_text("[Sequence]\nseqLength=5\n")
    assert main(["batch", str(root), "-o", str(tmp_path / "one"), "--workers", "2", "--no-progress"]) == 1
    err_serial = capsys.readouterr().err
    assert main(["batch", str(root), "-o", str(tmp_path / "sbs"), "--workers", "2", "--side-by-side",
                 "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert f"{names[1]}: " in err and "beyond the sequence length 5" in err and "1 of 4 sequence(s) failed" in err
    assert [ln for ln in err.splitlines() if names[1] in ln] == [ln for ln in err_serial.splitlines() if names[1] in ln]
    assert _files(tmp_path / "sbs") == _files(tmp_path / "one")
    assert sorted(_files(tmp_path / "sbs")) == sorted(f"{n}.txt" for n in names if n != names[1])


def test_cli_side_by_side_refusals(tmp_path, capsys):
    from trackkit.cli import main

    root = tmp_path / "root"
    _write_mot_root(root, np.random.default_rng(1))
    assert main(["batch", str(root), "-o", str(tmp_path / "o"), "--tracker", "amf", "--side-by-side"]) == 2
    assert "cannot track sequences side by side" in capsys.readouterr().err
    assert main(["batch", str(root), "-o", str(tmp_path / "o"), "--groups", "2"]) == 2
    assert "--side-by-side" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# -------------------------------------------------------------------------------- real data

@pytest.mark.parametrize("tracker", ["sort", "lmot"])
def test_mot15_side_by_side_every_file_identical(mot15_root, tmp_path, tracker):
    from trackkit.cli import main

    assert main(["batch", str(mot15_root), "-o", str(tmp_path / "serial"), "--tracker", tracker,
                 "--workers", "1", "--no-progress"]) == 0
    assert main(["batch", str(mot15_root), "-o", str(tmp_path / "sbs"), "--tracker", tracker, "--workers", "1",
                 "--side-by-side", "--no-progress"]) == 0
    serial = _files(tmp_path / "serial")
    assert len(serial) == 11
    assert _files(tmp_path / "sbs") == serial


def test_kitti_side_by_side_identical(kitti_root, tmp_path):
    from trackkit.cli import main

    root, seqs = kitti_root / "train", "0000,0003,0004"
    assert main(["batch", str(root), "--format", "kitti", "-o", str(tmp_path / "serial"), "--seqs", seqs,
                 "--workers", "1", "--no-progress"]) == 0
    assert main(["batch", str(root), "--format", "kitti", "-o", str(tmp_path / "sbs"), "--seqs", seqs,
                 "--side-by-side", "--groups", "2", "--workers", "1", "--no-progress"]) == 0
    assert _files(tmp_path / "sbs") == _files(tmp_path / "serial")


def test_throughput_benchmark_records(tmp_path):
    """benchmarks/batch_throughput.py end to end on a synthetic root: both modes per tracker, flat
    records with the fields RESULTS quotes (no timing asserted)."""
    import json
    import subprocess
    import sys

    root = tmp_path / "root"
    names = _write_mot_root(root, np.random.default_rng(2))
    script = Path(__file__).resolve().parents[1] / "benchmarks" / "batch_throughput.py"
    out = subprocess.run([sys.executable, str(script), "--data", str(root), "--seqs", ",".join(names[:3]),
                          "--trackers", "sort,lmot", "--repeats", "1", "--cli", "--json", str(tmp_path / "r.json")],
                         check=False, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    records = json.loads((tmp_path / "r.json").read_text())
    assert [(r["tracker"], r["mode"]) for r in records] == [("sort", "serial"), ("sort", "side_by_side"),
                                                            ("lmot", "serial"), ("lmot", "side_by_side")]
    frames = sum(int(ln.split("=")[1]) for n in names[:3]
                 for ln in (root / n / "seqinfo.ini").read_text().splitlines() if ln.startswith("seqLength"))
    for r in records:
        assert r["sequences"] == 3 and r["frames"] == frames
        assert r["seconds"] > 0 and r["seconds_with_parsing"] >= r["seconds"] and r["cli_seconds"] > 0
        assert r["fps"] == pytest.approx(frames / r["seconds"], rel=0.05)
    assert "| sort | side_by_side | 3 |" in out.stdout


def test_cli_side_by_side_refuses_what_the_serial_run_refuses(tmp_path, capsys):
    """A far-away frame number and an empty file: the same per-sequence errors as the serial run."""
    from trackkit.cli import main

    root = tmp_path / "root"
    names = _write_mot_root(root, np.random.default_rng(4))
    for n in names[:2]:
        (root / n / "seqinfo.ini").unlink()
    with (root / names[0] / "det.txt").open("a") as fh:
        fh.write("900000,-1,10,10,20,20,0.9,-1,-1,-1\n")
    (root / names[1] / "det.txt").write_text("")
    assert main(["batch", str(root), "-o", str(tmp_path / "one"), "--workers", "1", "--no-progress"]) == 1
    err_serial = [ln for ln in capsys.readouterr().err.splitlines() if "error" in ln]
    assert main(["batch", str(root), "-o", str(tmp_path / "sbs"), "--workers", "1", "--side-by-side",
                 "--no-progress"]) == 1
    err = [ln for ln in capsys.readouterr().err.splitlines() if "error" in ln]
    assert err == err_serial and len(err) == 2 and "det.txt:" in err[0]  # file:line of the far frame
    assert _files(tmp_path / "sbs") == _files(tmp_path / "one")
    assert sorted(_files(tmp_path / "sbs")) == sorted(f"{n}.txt" for n in names[2:])
