"""Streaming MOT reader, streamed ``track`` and ``eval`` (issue 17 case 8: memory bounded in frames).

The streaming paths must equal the in-memory ones exactly: same tables frame by frame, the same
errors (message, line, field and precedence), byte-identical track output, bit-identical metrics.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trackkit.errors import InputError
from trackkit.eval import engine
from trackkit.eval import mot as emot
from trackkit.io import mot
from trackkit.io.mot import format_mot_rows, iter_frames, iter_mot_frames, read_mot, scan_mot
from trackkit.trackers import make_tracker
from trackkit.trackers.run import track_mot_file, track_mot_stream

DATA = Path(__import__("os").environ.get("TRACKKIT_DATA", "/work/shared/data")) / "mot15"
SEQS = sorted(p.name for p in DATA.iterdir() if (p / "det.txt").exists()) if DATA.is_dir() else []
needs_data = pytest.mark.skipif(not SEQS, reason=f"MOT15 data not found under {DATA}")
FIELDS = ("frames", "ids", "boxes", "scores", "classes", "visibility", "lines", "rows")


def _outcome(fn):
    try:
        return "ok", fn()
    except InputError as exc:
        return "error", str(exc)


def _streamed_table(path, kind, chars):
    scan = scan_mot(path, kind, chars)
    parts = [t for _, t in iter_mot_frames(path, kind, scan, chars)]
    if not parts:
        return mot.empty_table(str(path)), scan
    return mot.concat_tables(*parts), scan


# ------------------------------------------------------------------------------------- the reader
_good = st.builds(lambda f, i, x, w, s: f"{f},{i},{x:.2f},{x / 2:.1f},{w:.1f},{w * 2:.1f},{s:.3f}",
                  st.integers(0, 40), st.integers(-1, 9), st.floats(-50, 500), st.floats(0, 80), st.floats(0, 1))
_line = st.one_of(
    _good, _good, _good, _good,
    _good.map(lambda r: r.replace(",", " ")),                # whitespace separated
    _good.map(lambda r: r + ","),                            # trailing comma
    _good.map(lambda r: r + ",1,0.5,-1"),                    # more columns
    st.sampled_from(["", "# comment", "   "]),
    st.sampled_from(["1,-1,2,3", "1,-1,a,3,4,5,0.9", "2.5,-1,1,1,1,1,1", "1,-1,1,1,-3,1,1", "1,-1,1,1,1,nan,1",
                     "\ufeff1,-1,1,1,1,1,1", "1,1.5,1,1,1,1,1", "-3,-1,1,1,1,1,1", "2000000,-1,1,1,1,1,1"]),
)
_sep = st.sampled_from(["\n", "\n", "\n", "\r\n", "\r", "\x0c", "\u2028"])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(lines=st.lists(st.tuples(_line, _sep), max_size=40), sort=st.booleans(), tail=st.booleans(),
       kind=st.sampled_from(mot.KINDS), chars=st.sampled_from([1, 7, 64, mot.STREAM_CHARS]),
       bad_bytes=st.booleans())
def test_streamed_reader_equals_read_mot(tmp_path_factory, lines, sort, tail, kind, chars, bad_bytes):
    """Same rows frame by frame, or the same error (undecodable text anywhere beats a bad line,
    a bad line beats the frame limit), with blocks down to one character."""
    if sort:
        lines = sorted(lines, key=lambda ls: int(ls[0].split(",")[0]) if ls[0][:1].isdigit()
                       and "," in ls[0] and ls[0].split(",")[0].isdigit() else 0)
    text = "".join(a + b for a, b in lines)
    if not tail and text:
        text = text[:-1]
    path = tmp_path_factory.mktemp("s") / f"{kind}.txt"
    path.write_bytes(text.encode() + (b"\n1,1,1,1,1,1,\xff\n" if bad_bytes else b""))
    want = _outcome(lambda: read_mot(path, kind))
    got = _outcome(lambda: _streamed_table(path, kind, chars))
    assert got[0] == want[0], (got, want)
    if want[0] == "error":
        assert got[1] == want[1]
        return
    table, scan = got[1]
    ref = want[1]
    for k in FIELDS:
        a, b = getattr(table, k), getattr(ref, k)
        assert a.dtype == b.dtype and np.array_equal(a, b), k
    assert len(scan) == len(ref) and scan.frame_range == ref.frame_range
    assert scan.frames_with_rows == len(np.unique(ref.frames))
    if len(ref):
        assert scan.frame_max_line == ref.lines[int(np.argmax(ref.frames))]
        assert scan.frame_min_line == ref.lines[int(np.argmin(ref.frames))]


def test_streaming_holds_one_block(tmp_path, monkeypatch):
    """A sorted file is never read whole (read_mot is not called) and is parsed in ``chars`` blocks."""
    det = tmp_path / "det.txt"
    det.write_text("".join(f"{f},-1,{f},10,20,40,0.9\n" for f in range(1, 3001)))
    sizes = []
    real = mot._parse_lines

    def spy(rows, *a, **k):
        sizes.append(len(rows))
        return real(rows, *a, **k)

    monkeypatch.setattr(mot, "_parse_lines", spy)
    monkeypatch.setattr(mot, "read_mot", lambda *a, **k: pytest.fail("read whole"))
    frames = [f for f, _ in iter_mot_frames(det, "det", chars=4096)]
    assert frames == list(range(1, 3001))
    assert max(sizes) < 300 and len(sizes) > 20


# -------------------------------------------------------------------------------------- tracking
def _reference_track(det: Path, out: Path, last_frame=None) -> None:
    """Today's in-memory run: the whole table, every frame from 1, rows formatted per frame."""
    tracker = make_tracker("lmot")
    tracker.reset()
    table = read_mot(det, "det")
    with open(out, "w") as fh:
        fh.writelines(format_mot_rows(f, tracker.update(part.detections()))
                      for f, part in iter_frames(table, None, last_frame))


@needs_data
@pytest.mark.parametrize("seq", SEQS)
def test_streamed_track_is_byte_identical_on_mot15(seq, tmp_path):
    det = DATA / seq / "det.txt"
    _reference_track(det, tmp_path / "ref.txt")
    run = track_mot_stream(make_tracker("lmot"), det, tmp_path / "out.txt", progress=False)
    assert (tmp_path / "out.txt").read_bytes() == (tmp_path / "ref.txt").read_bytes()
    ref = read_mot(tmp_path / "ref.txt", "result")
    assert run.rows == len(ref) and run.tracks == len(np.unique(ref.ids)) and run.scan.sorted


def test_unsorted_file_falls_back_with_identical_output(tmp_path):
    rng = np.random.default_rng(3)
    rows = [f"{f},-1,{50 + 3 * f + 100 * k:.1f},{80 + k:.1f},30,60,{0.5 + 0.1 * k:.2f}\n"
            for f in range(1, 120) for k in range(3) if rng.random() > 0.1]
    (tmp_path / "sorted.txt").write_text("".join(rows))
    shuffled = list(rows)
    shuffled[10], shuffled[200] = shuffled[200], shuffled[10]
    (tmp_path / "unsorted.txt").write_text("".join(shuffled))
    assert scan_mot(tmp_path / "sorted.txt").sorted and not scan_mot(tmp_path / "unsorted.txt").sorted
    for name in ("sorted", "unsorted"):
        _reference_track(tmp_path / f"{name}.txt", tmp_path / f"{name}.ref")
        track_mot_stream(make_tracker("lmot"), tmp_path / f"{name}.txt", tmp_path / f"{name}.out", progress=False)
        assert (tmp_path / f"{name}.out").read_bytes() == (tmp_path / f"{name}.ref").read_bytes()
    table = track_mot_file(make_tracker("lmot"), tmp_path / "unsorted.txt")
    assert len(table) == len(read_mot(tmp_path / "unsorted.out", "result"))


# -------------------------------------------------------------------------------------- evaluation
def _raw_equal(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for fam, values in a.items():
        assert values.keys() == b[fam].keys()
        for k, v in values.items():
            assert np.array_equal(np.asarray(v), np.asarray(b[fam][k])), (fam, k)


def _no_whole_reads(monkeypatch):
    monkeypatch.setattr(emot, "read_table", lambda *a, **k: pytest.fail("read a whole file"))


@needs_data
@pytest.mark.parametrize("seq", [s for s in SEQS if (DATA / s / "gt.txt").exists()])
def test_streamed_eval_is_bit_identical_on_mot15(seq, tmp_path, monkeypatch):
    gt = DATA / seq / "gt.txt"
    pred = tmp_path / "pred.txt"
    track_mot_stream(make_tracker("sort"), DATA / seq / "det.txt", pred, progress=False)
    want = emot.evaluate_sequence(read_mot(gt, "gt"), read_mot(pred, "result"), raw=True)
    _no_whole_reads(monkeypatch)
    _raw_equal(emot.evaluate_sequence(gt, pred, raw=True), want)


def _mot17_files(tmp_path, n_frames=150, seed=0):
    """Sorted MOT17-style gt (pedestrians, distractors, visibility) and a noisy result file."""
    rng = np.random.default_rng(seed)
    g_rows, p_rows = [], []
    for f in range(1, n_frames + 1):
        for k in range(6):
            if rng.random() < 0.15:
                continue
            x, y = 40.0 * k + f * 0.7, 50.0 + 5 * np.sin(f / 9 + k)
            cls = [1, 1, 1, 7, 8, 2][k]
            flag = int(rng.random() > 0.1)
            g_rows.append(f"{f},{k + 1 + 10 * (f // 60)},{x:.1f},{y:.1f},30,70,{flag},{cls},{rng.random():.2f}\n")
            if rng.random() < 0.9:
                tid = k + 1 + 100 * ((f + 13 * k) // 45)
                p_rows.append(f"{f},{tid},{x + rng.normal(0, 3):.1f},{y + rng.normal(0, 3):.1f},30,70,"
                              f"{rng.random():.2f},-1,-1,-1\n")
        if rng.random() < 0.3:
            p_rows.append(f"{f},{999 + f // 30},{rng.uniform(0, 300):.1f},{rng.uniform(0, 100):.1f},30,70,0.3,-1,-1,-1\n")
    (tmp_path / "gt.txt").write_text("".join(g_rows))
    (tmp_path / "pred.txt").write_text("".join(p_rows))
    return tmp_path / "gt.txt", tmp_path / "pred.txt"


@pytest.mark.parametrize("kw", [{}, {"min_visibility": 0.4}, {"benchmark": "MOT20", "threshold": 0.3},
                                {"num_frames": 400, "metrics": "hota,clear"}, {"benchmark": "MOT15"}])
def test_streamed_eval_is_bit_identical_with_distractor_rules(tmp_path, monkeypatch, kw):
    gt, pred = _mot17_files(tmp_path)
    want = emot.evaluate_sequence(read_mot(gt, "gt"), read_mot(pred, "result"), raw=True, **kw)
    _no_whole_reads(monkeypatch)
    _raw_equal(emot.evaluate_sequence(gt, pred, raw=True, **kw), want)


def test_identity_matching_per_component_equals_dense():
    rng = np.random.default_rng(5)
    for _ in range(30):
        dense = rng.integers(0, 6, (rng.integers(1, 12), rng.integers(1, 12))) * (rng.random((1, 1)) < 2)
        dense[rng.random(dense.shape) < 0.6] = 0
        r, c = np.nonzero(dense)
        from scipy.optimize import linear_sum_assignment

        a, b = linear_sum_assignment(-dense)
        assert engine._matching_total(r, c, dense[r, c].astype(float)) == int(dense[a, b].sum())


@pytest.mark.parametrize("case", ["pred_dup_late", "gt_dup", "beyond_length", "frame0", "bad_metric"])
def test_streamed_eval_errors_are_the_in_memory_ones(tmp_path, case):
    gt, pred = _mot17_files(tmp_path, 80)
    kw = {"num_frames": 100}
    if case == "pred_dup_late":
        with open(pred, "a") as fh:
            fh.write("80,1,5,5,30,70,0.5,-1,-1,-1\n80,1,9,9,30,70,0.5,-1,-1,-1\n")
    elif case == "gt_dup":
        with open(gt, "a") as fh:
            fh.write("81,1,5,5,30,70,1,1,1\n81,1,9,9,30,70,1,1,1\n")
    elif case == "beyond_length":
        kw = {"num_frames": 50}
    elif case == "frame0":
        pred.write_text("0,1,5,5,30,70,0.5,-1,-1,-1\n" + pred.read_text())
    else:
        kw = {"metrics": "clear,bogus"}
    want = _outcome(lambda: emot.evaluate_sequence(read_mot(gt, "gt"), read_mot(pred, "result"), **kw))
    got = _outcome(lambda: emot.evaluate_sequence(gt, pred, **kw))
    assert want[0] == "error" and got == want


# -------------------------------------------------------------------------------------- memory
def _stream_files(folder: Path, frames: int) -> None:
    f = np.repeat(np.arange(1, frames + 1), 5)
    k = np.tile(np.arange(5), frames)
    x = 50.0 + 150 * k + (f % 300) * 0.5
    ids = k + 1 + 5 * ((f + 60 * k) // 300)
    body = "".join(f"{a},{b},{c:.1f},100,40,90,1,-1,-1,-1\n" for a, b, c in zip(f, ids, x))
    (folder / "gt.txt").write_text(body)
    (folder / "det.txt").write_text(body.replace(",1,-1,-1,-1\n", ",0.9\n"))


def _peak_rss_mb(argv: list[str]) -> float:
    code = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:], capture_output=True); "
            "assert r.returncode == 0, r.stderr.decode(); "
            "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024)")
    out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, check=True)
    return float(out.stdout)


@pytest.mark.parametrize("command", ["track", "eval"])
def test_memory_does_not_grow_with_frames(tmp_path, command):
    """Peak RSS of 40,000 frames stays within a generous 40 MB of 2,000 frames (before streaming:
    about +75 MB for track and +300 MB for eval)."""
    peaks = []
    for n in (2000, 40000):
        d = tmp_path / str(n)
        d.mkdir()
        _stream_files(d, n)
        argv = [sys.executable, "-m", "trackkit"]
        argv += (["track", str(d / "det.txt"), "-o", str(d / "out.txt"), "--tracker", "sort"] if command == "track"
                 else ["eval", "--gt", str(d / "gt.txt"), "--pred", str(d / "gt.txt"), "--quiet"])
        peaks.append(_peak_rss_mb(argv))
    assert peaks[1] - peaks[0] < 40, peaks


# ------------------------------------------------------------------------------ far-away frames
def test_far_away_frame_is_an_error_unless_asked_for(tmp_path, monkeypatch):
    det = tmp_path / "det.txt"
    det.write_text("".join(f"{f},-1,{10 + f},10,20,40,0.9\n" for f in range(1, 51)) + "20000,-1,14,10,20,40,0.9\n")
    monkeypatch.delenv("TRACKKIT_MAX_FRAME", raising=False)
    with pytest.raises(InputError, match=r"det.txt:51: frame: frame 20000 is far beyond the file's other rows"):
        track_mot_stream(make_tracker("sort"), det, tmp_path / "out.txt")
    assert not (tmp_path / "out.txt").exists()
    run = track_mot_stream(make_tracker("sort"), det, tmp_path / "out.txt", last_frame=20000)  # seqLength
    assert run.frames == 20000
    monkeypatch.setenv("TRACKKIT_MAX_FRAME", "30000")
    assert track_mot_stream(make_tracker("sort"), det, None).frames == 20000


# -------------------------------------------------------------------------------------- fusion
@pytest.mark.parametrize("method", ["union", "intersection"])
def test_streamed_fusion_equals_combine(tmp_path, method):
    """``combine_stream`` (what ``trackkit fuse`` runs on sorted files) gives :func:`combine`'s rows."""
    from trackkit.cli import main
    from trackkit.cli.fuse import fused_frames
    from trackkit.fusion import combine, combine_stream

    rng = np.random.default_rng(11)
    paths = []
    for t in range(3):
        rows = []
        for f in range(1, 200):
            for k in range(5):
                if rng.random() < 0.25:
                    continue
                tid = k + 1 + 10 * ((f + 17 * t + 5 * k) // (30 + 10 * t))
                rows.append(f"{f},{tid},{40 * k + f * 0.5 + rng.normal(0, 4):.2f},{60 + rng.normal(0, 4):.2f},"
                            f"30,70,{rng.random():.3f},-1,-1,-1\n")
        paths.append(tmp_path / f"t{t}.txt")
        paths[-1].write_text("".join(rows))
    tables = [read_mot(p, "result") for p in paths]
    fused = combine(tables, method)
    got = list(combine_stream(mot.merge_frames([t.by_frame().items() for t in tables],
                                               [mot.empty_table()] * 3), method))
    want = [(f, tr.ids, tr.boxes, tr.scores) for f, tr in fused_frames(fused)]
    assert len(got) == len(want) and len(fused) > 0
    for (f1, i1, b1, s1), (f2, i2, b2, s2) in zip(got, want):
        assert f1 == f2 and np.array_equal(i1, i2) and np.array_equal(b1, b2) and np.array_equal(s1, s2)
    mot.write_mot_results(tmp_path / "ref.txt", fused_frames(fused))
    assert main(["fuse", *map(str, paths), "--method", method, "-o", str(tmp_path / "out.txt")]) == 0
    assert (tmp_path / "out.txt").read_bytes() == (tmp_path / "ref.txt").read_bytes()
