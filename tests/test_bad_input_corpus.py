"""A corpus of bad inputs (issue 17): one generator per class of the issue, run against every CLI
command it applies to, in-process through ``trackkit.cli.main``.

Every case asserts the same contract: exit status 2 (``batch``: 1, its documented "some work
failed" status), a one-line ``trackkit CMD: error: ...`` naming the file / option / field, no
``Traceback`` on stderr, and nothing left in the output folder (no result, no temp file).

Classes (issue 17): 1 model files that would run code, 2 one huge frame number, 3 boxes the filter
cannot represent (refused or finite), 4 ``-o`` targets that must not be replaced, 5 bad numbers
(options, model fields, text as video), 6 ordinary OS / model-header faults, 7 partial output,
8 memory (stream's benchmarks, not a refusal: not here), 9 quiet misreadings.
"""
from __future__ import annotations

import io
import json
import os
import re
import shutil
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trackkit.cli import main
from trackkit.errors import InputError

HYP = settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))


# ------------------------------------------------------------------------------------------ fixtures
def _mot_rows(n_frames: int = 12, n_obj: int = 3) -> list[tuple]:
    return [(f, i + 1, 50.0 + 90 * i + 2 * f, 60.0 + 5 * i, 40.0, 80.0) for f in range(1, n_frames + 1)
            for i in range(n_obj)]


def _write_mot(path: Path, kind: str, extra: str = "", rows=None) -> Path:
    lines = []
    for f, i, x, y, w, h in rows or _mot_rows():
        if kind == "det":
            lines.append(f"{f},-1,{x},{y},{w},{h},0.9,-1,-1,-1")
        elif kind == "gt":
            lines.append(f"{f},{i},{x},{y},{w},{h},1,1,1")
        else:
            lines.append(f"{f},{i},{x},{y},{w},{h},0.9,-1,-1,-1")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n" + extra)
    return path


_LABEL = "{f} {i} Car 0 0 0 100 100 200 180 1.5 1.6 3.9 {x} 1.6 {z} 0.1"
_PRCNN = "{f},2,100,100,200,180,0.9,1.5,1.6,3.9,{x},1.6,{z},0.1,0"


def _kitti_root(root: Path, extra_label: str = "", extra_det: str = "") -> Path:
    """A KITTI-style root with label/0000.txt and pointrcnn_Car/0000.txt (two cars, 10 frames)."""
    (root / "label").mkdir(parents=True, exist_ok=True)
    (root / "pointrcnn_Car").mkdir(exist_ok=True)
    lab = [_LABEL.format(f=f, i=i, x=-3 + 6 * i, z=10 + f * 0.5) for f in range(10) for i in range(2)]
    det = [_PRCNN.format(f=f, x=-3 + 6 * i, z=10 + f * 0.5) for f in range(10) for i in range(2)]
    (root / "label" / "0000.txt").write_text("\n".join(lab) + "\n" + extra_label)
    (root / "pointrcnn_Car" / "0000.txt").write_text("\n".join(det) + "\n" + extra_det)
    return root


def _frames_dir(path: Path, n: int = 4, corrupt_last: bool = False) -> Path:
    import cv2

    path.mkdir(parents=True, exist_ok=True)
    for k in range(1, n + 1):
        cv2.imwrite(str(path / f"{k:06d}.png"), np.full((120, 400, 3), 40 * k, np.uint8))
    if corrupt_last:
        (path / f"{n:06d}.png").write_bytes(b"\x89PNG\r\n\x1a\n this is not an image")
    return path


@dataclass
class Case:
    """One bad input: the command line, what the message must name, the output folder to check."""

    argv: list[str]
    names: tuple[str, ...]
    out: Path
    status: int = 2
    also: dict = field(default_factory=dict)  # path -> text it must still hold (symlink victims)


def _leftovers(out: Path) -> list[str]:
    if not out.exists():
        return []
    return sorted(str(p.relative_to(out)) for p in out.rglob("*") if not p.is_dir())


def check(case: Case, capsys) -> str:
    """Run one case in-process and assert the issue's contract; returns the error line."""
    capsys.readouterr()
    try:
        rc = main(case.argv)
    except SystemExit as exc:  # argparse usage errors (range-checked option types)
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == case.status, f"{case.argv}: exit {rc}\n{err}"
    assert "Traceback" not in err, err
    cmd = case.argv[0]
    # "trackkit CMD: error: ..." (argparse: "trackkit CMD SUBCMD: error: argument --x: ...")
    lines = [ln for ln in err.strip().splitlines() if re.match(rf"trackkit {re.escape(cmd)}( [\w-]+)?: error: ", ln)]
    assert lines, f"{case.argv}: no 'trackkit {cmd}: error:' line in\n{err}"
    line = lines[0]
    for name in case.names:
        assert name in line, f"{case.argv}: {name!r} not named in {line!r}"
    assert _leftovers(case.out) == [], f"{case.argv}: left {_leftovers(case.out)}"
    for path, text in case.also.items():
        assert Path(path).read_text() == text
    return line


@pytest.fixture()
def mot(tmp_path):
    """A tiny MOT sequence: det, gt, a result (= gt), and an empty output folder."""
    d = tmp_path / "in"
    det = _write_mot(d / "SEQ" / "det.txt", "det")
    gt = _write_mot(d / "SEQ" / "gt.txt", "gt")
    res = _write_mot(d / "res.txt", "result")
    out = tmp_path / "out"
    out.mkdir()
    return {"dir": d, "det": det, "gt": gt, "res": res, "out": out, "tmp": tmp_path}


# ------------------------------------------------------------------ class 1: models that run code
class _Payload:
    """Pickles to a call that creates a marker file: loading must never get that far."""

    marker = ""

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


def _pickled_npz(path: Path, marker: Path) -> Path:
    _Payload.marker = str(marker)
    np.savez(path, mean=np.zeros(3), scale=np.ones(3), support_vectors=np.zeros((1, 3)), dual_coef=np.ones(1),
             header=np.array([_Payload()], dtype=object), coef=np.array([_Payload()], dtype=object))
    return path


def test_class1_model_files_run_no_code(mot, tmp_path, capsys):
    marker = tmp_path / "PWNED"
    evil = _pickled_npz(tmp_path / "evil.npz", marker)
    out = mot["out"]
    cases = [Case(["fuse", str(mot["res"]), "-o", str(out / "f.txt"), "--method", "svm-union", "--model", str(evil)],
                  ("evil.npz", "pickle"), out)]
    root = _kitti_root(tmp_path / "kitti")
    cases.append(Case(["sot", str(root), "-o", str(out / "sot"), "--classes", "Car", "--selector", str(evil),
                       "--no-progress"], ("evil.npz",), out))
    try:
        import torch
    except ImportError:
        torch = None
    if torch is not None:
        pt = tmp_path / "evil.pt"
        _Payload.marker = str(marker)
        torch.save({"model": _Payload()}, pt)
        frames = _frames_dir(tmp_path / "frames")
        cases.append(Case(["track", "--frames", str(frames), "--model", str(pt), "-o", str(out / "t.txt")],
                          ("evil.pt",), out))
    for case in cases:
        check(case, capsys)
        assert not marker.exists(), f"{case.argv} ran the payload"


# ---------------------------------------------------------------- class 2: one huge frame number
HUGE = st.sampled_from([5_000_000, 10**8, 10**9, 10**12])


@HYP
@given(frame=HUGE)
def test_class2_one_huge_frame_number_every_command(tmp_path_factory, capsys, frame):
    tmp = tmp_path_factory.mktemp("huge")
    row = f"{frame},7,10,10,20,20,0.9,-1,-1,-1\n"
    det = _write_mot(tmp / "S1" / "det.txt", "det", extra=row.replace(",7,", ",-1,", 1))
    gt = _write_mot(tmp / "S1" / "gt.txt", "gt")
    res = _write_mot(tmp / "res.txt", "result", extra=row)
    out = tmp / "out"
    out.mkdir()
    line = det.read_text().count("\n")
    cases = [
        Case(["track", str(det), "-o", str(out / "t.txt")], (f"det.txt:{line}", "frame"), out),
        Case(["eval", "--gt", str(gt), "--pred", str(res), "--quiet"], ("res.txt:", "frame"), out),
        Case(["fuse", str(res), str(res), "-o", str(out / "f.txt")], ("res.txt:", "frame"), out),
        Case(["fp-train", "--pred", str(res), "--gt", str(gt), "-o", str(out / "m.npz")], ("res.txt:", "frame"), out),
        Case(["viz", str(res), "--frames", str(_frames_dir(tmp / "fr", 2)), "-o", str(out / "png")],
             ("res.txt:", "frame"), out),
        # its one sequence fails: every task failed, exit 2 (EXIT_FAULT); 1 is for "some failed"
        Case(["batch", str(tmp), "-o", str(out / "b"), "--workers", "1", "--no-progress"], ("det.txt:", "frame"), out),
    ]
    root = _kitti_root(tmp / "kitti", extra_label=_LABEL.format(f=frame, i=9, x=0, z=20) + "\n",
                       extra_det=_PRCNN.format(f=frame, x=0, z=20) + "\n")
    lab = root / "label" / "0000.txt"
    cases += [
        Case(["track", "--format", "kitti", str(root), "-o", str(out / "k"), "--classes", "Car"],
             ("0000.txt:21", "frame"), out),
        Case(["eval", "--format", "kitti", "--gt", str(lab), "--pred", str(lab), "--quiet"],
             ("0000.txt:21", "frame"), out),
        Case(["viz", str(lab), "--bev", "-o", str(out / "bev")], ("0000.txt:21", "frame"), out),
        Case(["priors", "generate", "--gt", str(lab), "-o", str(out / "p.csv")], ("0000.txt:21", "frame"), out),
        Case(["sot", str(root), "-o", str(out / "sot"), "--classes", "Car", "--no-progress"], ("0000.txt:21",), out),
    ]
    seq = tmp / "elsewhere" / "ini"
    _write_mot(seq / "det.txt", "det")
    (seq / "seqinfo.ini").write_text(f"[Sequence]\nname=ini\nseqLength={frame}\n")
    cases.append(Case(["track", str(seq), "-o", str(out / "ini.txt")], ("seqinfo.ini", "seqLength"), out))
    for case in cases:
        check(case, capsys)


# ------------------------------------------- class 3: boxes the filter cannot represent (finite)
@HYP
@given(w=st.sampled_from([0.0, 1e-300, 1e-12, 1e300]), h=st.sampled_from([0.0, 1e-300, 1e300]),
       x=st.sampled_from([0.0, -1e300, 1e300, 1e15]))
def test_class3_degenerate_boxes_are_refused_or_reported_finite(tmp_path_factory, capsys, w, h, x):
    """Documented acceptance (README: zero-size boxes are accepted): ``track`` either refuses the
    row with file:line, or writes only finite numbers; ``eval`` / ``viz`` then read that output."""
    tmp = tmp_path_factory.mktemp("box")
    rows = _mot_rows(8, 2) + [(f, 3, x, 10.0, w, h) for f in range(1, 9)]
    det = _write_mot(tmp / "det.txt", "det", rows=rows)
    out = tmp / "out"
    out.mkdir()
    for tracker in ("lmot", "sort"):
        capsys.readouterr()
        rc = main(["track", str(det), "-o", str(out / f"{tracker}.txt"), "--tracker", tracker])
        err = capsys.readouterr().err
        assert "Traceback" not in err
        if rc == 2:
            assert "det.txt:" in err and _leftovers(out) == []
            continue
        assert rc == 0, err
        vals = np.loadtxt(out / f"{tracker}.txt", delimiter=",", ndmin=2)
        assert np.isfinite(vals).all(), f"{tracker}: non-finite output for w={w} h={h} x={x}"
        assert main(["eval", "--gt", str(_write_mot(tmp / "gt.txt", "gt")), "--pred", str(out / f"{tracker}.txt"),
                     "--quiet"]) == 0


# ---------------------------------------------------- class 4: -o targets that must not be replaced
def _targets(tmp: Path):
    """(kind, make(path) -> victim text or None) of output targets every writer must refuse."""
    victim = tmp / "victim.txt"

    def symlink(p: Path):
        victim.write_text("keep me")
        p.symlink_to(victim)
        return {str(victim): "keep me"}

    def fifo(p: Path):
        os.mkfifo(p)
        return {}

    def directory(p: Path):
        p.mkdir()
        (p / "inside.txt").write_text("x")
        return {str(p / "inside.txt"): "x"}

    def read_only(p: Path):
        p.write_text("old")
        p.chmod(0o444)
        return {str(p): "old"}

    return [("symbolic link", symlink), ("not a regular file", fifo), ("directory", directory),
            ("read-only", read_only)]


def test_class4_output_targets_are_refused_by_every_writer(mot, capsys):
    tmp = mot["tmp"]
    model = tmp / "m.npz"
    assert main(["fp-train", "--pred", str(_noisy_result(tmp)), "--gt", str(mot["gt"]), "-o", str(model)]) == 0
    root = _kitti_root(tmp / "kitti")
    writers = [
        ("out.txt", lambda o: ["track", str(mot["det"]), "-o", o]),
        ("out.txt", lambda o: ["fuse", str(mot["res"]), str(mot["res"]), "-o", o]),
        ("out.txt", lambda o: ["fuse", str(mot["res"]), "--method", "svm-union", "--model", str(model), "-o", o]),
        ("out.npz", lambda o: ["fp-train", "--pred", str(_noisy_result(tmp)), "--gt", str(mot["gt"]), "-o", o]),
        ("out.json", lambda o: ["eval", "--gt", str(mot["gt"]), "--pred", str(mot["res"]), "--quiet", "--json", o]),
        ("out.csv", lambda o: ["priors", "generate", "--gt", str(root / "label" / "0000.txt"), "-o", o]),
        ("out.avi", lambda o: ["viz", str(mot["res"]), "--frames", str(_frames_dir(tmp / "fr", 2)), "-o", o]),
        ("out.txt", lambda o: ["track", "--format", "kitti", str(root / "pointrcnn_Car" / "0000.txt"), "-o", o,
                               "--classes", "Car"]),
    ]
    for k, (name, argv) in enumerate(writers):
        for what, make in _targets(tmp):
            if what == "directory" and "kitti" in argv("x"):
                continue  # documented: a KITTI detection file into an existing folder writes FOLDER/<SEQ>.txt
            out = tmp / f"o{k}_{what.replace(' ', '_')}"
            out.mkdir()
            target = out / name
            keep = make(target)
            case = Case(argv(str(target)), (name, what), out, also=keep)
            # the target itself is the planted thing: only temp files would be leftovers
            planted = set(_leftovers(out))
            capsys.readouterr()
            try:
                rc = main(case.argv)
            except SystemExit as exc:
                rc = exc.code
            err = capsys.readouterr().err
            assert rc == 2 and "Traceback" not in err, f"{case.argv}: {rc}\n{err}"
            assert name in err and what in err, err
            assert set(_leftovers(out)) == planted, f"{case.argv} left {set(_leftovers(out)) - planted}"
            for path, text in keep.items():
                assert Path(path).read_text() == text
            if what == "read-only":
                target.chmod(0o644)


# --------------------------------------------------------------------- class 5: bad numbers
NON_FINITE = ["nan", "inf", "-inf", "1e999"]

#: (argv before the option, option, a value outside its range, or None for non-finite only)
NUMERIC_OPTIONS = [
    (["eval", "--gt", "G", "--pred", "P"], "--iou", ["-1", "0", "2"]),
    (["eval", "--gt", "G", "--pred", "P"], "--min-visibility", ["-0.1", "1.5"]),
    (["eval", "--format", "kitti", "--gt", "G", "--pred", "P"], "--iou3d", ["3", "-0.5", "0"]),
    (["eval", "--format", "kitti", "--gt", "G", "--pred", "P"], "--iou2d", ["1.01"]),
    (["eval", "--format", "kitti", "--gt", "G", "--pred", "P"], "--bev", ["-1"]),
    (["fuse", "P", "-o", "O"], "--iou", ["1", "-0.1"]),
    (["fp-train", "--pred", "P", "--gt", "G", "-o", "O"], "--C", ["0", "-1", "1e7"]),
    (["fp-train", "--pred", "P", "--gt", "G", "-o", "O"], "--gamma", ["0", "-2"]),
    (["fp-train", "--pred", "P", "--gt", "G", "-o", "O"], "--max-tp-loss", ["1", "-0.1"]),
    (["fp-train", "--pred", "P", "--gt", "G", "-o", "O"], "--max-train", ["0", "1", "1.5"]),
    (["viz", "P", "--frames", "F", "-o", "O"], "--thickness", ["100000", "0", "-3"]),
    (["viz", "P", "--frames", "F", "-o", "O"], "--trail", ["-1", "100000000"]),
    (["viz", "P", "--frames", "F", "-o", "O"], "--fps", ["0", "-30", "1e9"]),
    (["viz", "P", "--bev", "-o", "O"], "--ppm", ["0", "-8", "1e6"]),
    (["track", "--frames", "F", "-o", "O"], "--batch-size", ["0", "-1", "100000"]),
    (["batch", "R", "-o", "O"], "--workers", ["0", "-2"]),
    (["sweep", "R", "-o", "O", "--grid", "max_age=1"], "--workers", ["0"]),
    (["sot", "R", "-o", "O"], "--seed", ["-1"]),
    (["priors", "generate", "--gt", "G", "-o", "O"], "--drop", ["1.5", "-0.1"]),
    (["priors", "generate", "--gt", "G", "-o", "O"], "--fp", ["-1", "1e9"]),
    (["priors", "generate", "--gt", "G", "-o", "O"], "--period", ["0"]),
    (["priors", "generate", "--gt", "G", "-o", "O"], "--delay", ["-1"]),
    (["priors", "generate", "--gt", "G", "-o", "O"], "--seed", ["-5"]),
    (["priors", "generate", "--gt", "G", "-o", "O"], "--noise", ["-0.1"]),
    (["priors", "generate", "--gt", "G", "-o", "O"], "--label-change", ["2"]),
    (["priors", "generate", "--gt", "G", "-o", "O"], "--position-scale", ["-1"]),
    (["priors", "generate", "--gt", "G", "-o", "O"], "--velocity-scale", ["-1"]),
]


@HYP
@given(data=st.data())
def test_class5_every_numeric_option_is_range_checked(tmp_path_factory, capsys, data):
    out = tmp_path_factory.mktemp("num")
    for prefix, option, bad in NUMERIC_OPTIONS:
        value = data.draw(st.sampled_from(bad + NON_FINITE), label=option)
        if option in ("--max-train", "--thickness", "--trail", "--batch-size", "--workers", "--seed", "--period",
                      "--delay") and value in NON_FINITE:
            value = "1.5"  # integer options: a non-integer instead
        argv = [a if a not in ("G", "P", "O", "F", "R") else str(out / a) for a in prefix] + [option, value]
        if option == "--range":
            argv += ["1", "2", "3"]
        line = check(Case(argv, (option,), out), capsys)
        assert f"argument {option}" in line


def test_class5_viz_range_must_be_finite_and_ordered(mot, capsys):
    lab = _kitti_root(mot["tmp"] / "kitti") / "label" / "0000.txt"
    for rng, name in ((["0", "nan", "0", "10"], "--range"), (["10", "0", "0", "10"], "--range"),
                      (["0", "1e4", "0", "1e4"], "--range")):
        check(Case(["viz", str(lab), "--bev", "-o", str(mot["out"] / "bev"), "--range", *rng, "--ppm", "8"],
                   (name,), mot["out"]), capsys)


@pytest.mark.parametrize("setting,value", [
    ("resize", "-1"), ("resize", "0"), ("resize", "nan"), ("resize", "abc"), ("scale", "1"), ("scale", "100"),
    ("nms_iou", "2"), ("min_score", "-1"), ("win_stride", "[0,8]"), ("max_side", "1"), ("hit_threshold", "1e999"),
])
def test_class5_detector_settings_are_range_checked(mot, capsys, setting, value):
    frames = _frames_dir(mot["tmp"] / "fr", 2)
    check(Case(["track", "--frames", str(frames), "--detector", "hog", "--det-set", f"{setting}={value}",
                "-o", str(mot["out"] / "t.txt")], (f"--det-set {setting}",), mot["out"]), capsys)


@pytest.mark.parametrize("content", [b"hello\n" * 200, b"", b"frame,id\n1,2\n", b"\x00\x01garbage" * 50,
                                     b"RIFF\x00\x00\x00\x00AVI LIST" + b"\x00" * 100])
def test_class5_a_file_that_is_not_a_video(mot, capsys, content):
    for suffix in (".txt", ".mp4", ".avi"):
        video = mot["tmp"] / f"base{suffix}"
        video.write_bytes(content)
        check(Case(["track", "--video", str(video), "-o", str(mot["out"] / "t.txt")], (video.name, "video"),
                   mot["out"]), capsys)
        check(Case(["viz", str(mot["res"]), "--video", str(video), "-o", str(mot["out"] / "v.avi")],
                   (video.name, "video"), mot["out"]), capsys)


def _noisy_result(tmp: Path) -> Path:
    """A result with true and false positives (fp-train needs both)."""
    rows = _mot_rows() + [(f, 10 + f, 700.0, 300.0, 30.0, 60.0) for f in range(1, 13)]
    return _write_mot(tmp / "noisy.txt", "result", rows=rows)


def _model_variants(good: Path, tmp: Path):
    """(name, mutate(arrays, header) -> None, what the message must name) of broken FP-SVM models."""
    def setter(key, value):
        def mutate(arrays, head):
            if key.startswith("header."):
                head[key.split(".", 1)[1]] = value
            else:
                arrays[key] = value
        return mutate

    def drop(key):
        def mutate(arrays, head):
            if key.startswith("header."):
                head.pop(key.split(".", 1)[1])
            else:
                arrays.pop(key)
        return mutate

    n = len(np.load(good)["mean"])
    return [
        ("nan_gamma", setter("header.gamma", float("nan")), "header.gamma"),
        ("zero_gamma", setter("header.gamma", 0.0), "header.gamma"),
        ("str_gamma", setter("header.gamma", "big"), "header.gamma"),
        ("inf_intercept", setter("header.intercept", float("inf")), "header.intercept"),
        ("nan_mean", setter("mean", np.full(n, np.nan)), "mean"),
        ("zero_scale", setter("scale", np.zeros(n)), "scale"),
        ("inf_scale", setter("scale", np.full(n, np.inf)), "scale"),
        ("short_mean", setter("mean", np.zeros(n - 1)), "mean"),
        ("bad_sv", setter("support_vectors", np.zeros((2, n + 1))), "support_vectors"),
        ("no_mean", drop("mean"), "mean"),
        ("no_gamma", drop("header.gamma"), "header.gamma"),
        ("no_names", drop("header.feature_names"), "header.feature_names"),
        ("names_not_list", setter("header.feature_names", 5), "header.feature_names"),
        ("names_wrong", setter("header.feature_names", ["a"] * n), "header.feature_names"),
        ("cfg_bad_key", setter("header.feature_config", {"bogus": 1}), "header.feature_config"),
        ("cfg_nan_sigma", setter("header.feature_config", {"sigma_scale": float("nan")}), "sigma_scale"),
        ("version_str", setter("header.version", "x"), "header.version"),
        ("str_array", setter("mean", np.array(["a"] * n)), "mean"),
    ]


def _rewrite_model(good: Path, dest: Path, mutate) -> Path:
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}
    head = json.loads(str(arrays["header"]))
    mutate(arrays, head)
    arrays["header"] = np.array(json.dumps(head))
    np.savez(dest, **arrays)
    return dest


def test_class5_and_6_fp_svm_model_fields_are_validated(mot, capsys):
    tmp = mot["tmp"]
    good = tmp / "good.npz"
    noisy = _noisy_result(tmp)
    assert main(["fp-train", "--pred", str(noisy), "--gt", str(mot["gt"]), "-o", str(good)]) == 0
    for name, mutate, what in _model_variants(good, tmp):
        bad = _rewrite_model(good, tmp / f"{name}.npz", mutate)
        check(Case(["fuse", str(noisy), "--method", "svm-union", "--model", str(bad), "-o",
                    str(mot["out"] / "f.txt")], (f"{name}.npz", what), mot["out"]), capsys)


def test_class5_compressed_model_asking_for_huge_arrays(mot, capsys):
    """A small file whose .npy header declares gigabytes is refused from the header alone."""
    tmp = mot["tmp"]
    bomb = tmp / "bomb.npz"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, shape in (("mean", (4,)), ("scale", (4,)), ("dual_coef", (600_000_000,)),
                            ("support_vectors", (600_000_000, 4)), ("header", ())):
            buf = io.BytesIO()
            np.lib.format.write_array_header_1_0(buf, {"descr": "<f8" if name != "header" else "<U10",
                                                       "fortran_order": False, "shape": shape})
            zf.writestr(f"{name}.npy", buf.getvalue() + b"\x00" * 1000)
    assert bomb.stat().st_size < 10_000
    check(Case(["fuse", str(mot["res"]), "--method", "svm-union", "--model", str(bomb), "-o",
                str(mot["out"] / "f.txt")], ("bomb.npz", "declare"), mot["out"]), capsys)
    for not_model in (mot["res"], tmp / "missing.npz"):
        check(Case(["fuse", str(mot["res"]), "--method", "svm-union", "--model", str(not_model), "-o",
                    str(mot["out"] / "f.txt")], (not_model.name,), mot["out"]), capsys)


# --------------------------------------------------------------- class 6: ordinary OS faults
def _deny(monkeypatch, victim: Path, exc=PermissionError):
    """Make opening ``victim`` (or creating a temp file in it) fail as for a non-root user
    (the tests may run as root, for whom chmod 000 changes nothing)."""
    import builtins
    import tempfile

    real_open, real_io_open, real_mkstemp = builtins.open, io.open, tempfile.mkstemp
    victim = str(victim)

    def fake_open(file, *a, **k):
        if str(file) == victim:
            raise exc(13, "Permission denied", victim)
        return real_open(file, *a, **k)

    def fake_io_open(file, *a, **k):
        if str(file) == victim:
            raise exc(13, "Permission denied", victim)
        return real_io_open(file, *a, **k)

    def fake_mkstemp(*a, dir=None, **k):
        if dir is not None and str(dir) == victim:
            raise exc(13, "Permission denied", victim)
        return real_mkstemp(*a, dir=dir, **k)

    monkeypatch.setattr(builtins, "open", fake_open)
    monkeypatch.setattr(io, "open", fake_io_open)
    monkeypatch.setattr(tempfile, "mkstemp", fake_mkstemp)


def test_class6_unreadable_inputs(mot, capsys, monkeypatch):
    _deny(monkeypatch, mot["res"])
    out = mot["out"]
    for argv in (["eval", "--gt", str(mot["gt"]), "--pred", str(mot["res"]), "--quiet"],
                 ["fuse", str(mot["res"]), "-o", str(out / "f.txt")],
                 ["fp-train", "--pred", str(mot["res"]), "--gt", str(mot["gt"]), "-o", str(out / "m.npz")],
                 ["viz", str(mot["res"]), "--frames", str(_frames_dir(mot["tmp"] / "fr", 2)), "-o", str(out / "p")],
                 ["track", str(mot["res"]), "-o", str(out / "t.txt")]):
        check(Case(argv, ("res.txt", "Permission denied"), out), capsys)


def test_class6_read_only_output_folder(mot, capsys, monkeypatch):
    ro = mot["out"] / "ro"
    ro.mkdir()
    _deny(monkeypatch, ro)
    for argv in (["track", str(mot["det"]), "-o", str(ro / "t.txt")],
                 ["fuse", str(mot["res"]), "-o", str(ro / "f.txt")],
                 ["eval", "--gt", str(mot["gt"]), "--pred", str(mot["res"]), "--quiet", "--json", str(ro / "e.json")]):
        check(Case(argv, ("ro", "cannot write here"), mot["out"]), capsys)


def test_class6_inputs_that_are_folders_or_missing(mot, capsys):
    out, d = mot["out"], mot["dir"]
    cases = [
        Case(["eval", "--gt", str(mot["gt"]), "--pred", str(d)], (str(d),), out),
        Case(["fuse", str(d), "-o", str(out / "f.txt")], (str(d),), out),
        Case(["fp-train", "--pred", str(d), "--gt", str(mot["gt"]), "-o", str(out / "m.npz")], (str(d),), out),
        Case(["viz", str(d), "--frames", str(d), "-o", str(out / "p")], (str(d),), out),
        Case(["sot", str(d), "-o", str(out / "s")], (str(d),), out),
        Case(["priors", "generate", "--gt", str(d / "none"), "-o", str(out / "p")], ("none",), out),
        Case(["batch", str(d / "none"), "-o", str(out / "b")], ("none",), out),
        Case(["sweep", str(d / "none"), "-o", str(out / "s"), "--grid", "max_age=1,2"], ("none",), out),
        Case(["trackers", "nosuch"], ("nosuch",), out),
        Case(["demo", "--trackers", "nosuch", "-o", str(out / "demo")], ("nosuch",), out),
    ]
    for case in cases:
        check(case, capsys)


# --------------------------------------------------------------------- class 7: partial output
def test_class7_corrupt_image_mid_run_leaves_no_frames(mot, capsys):
    frames = _frames_dir(mot["tmp"] / "fr", 4, corrupt_last=True)
    for dest in ("png_frames", "video.avi"):
        check(Case(["viz", str(mot["res"]), "--frames", str(frames), "-o", str(mot["out"] / dest)],
                   ("000004.png",), mot["out"]), capsys)
    assert sorted(os.listdir(mot["out"])) == []
    # the detector pipeline: detections of the good frames are not written either
    check(Case(["track", "--frames", str(frames), "--detector", "hog", "-o", str(mot["out"] / "t.txt")],
               ("000004.png",), mot["out"]), capsys)


def test_class7_frames_into_an_existing_folder_are_all_or_nothing(mot, capsys):
    dest = mot["out"] / "png"
    dest.mkdir()
    (dest / "mine.txt").write_text("keep")
    frames = _frames_dir(mot["tmp"] / "fr", 4, corrupt_last=True)
    assert main(["viz", str(mot["res"]), "--frames", str(frames), "-o", str(dest)]) == 2
    assert sorted(os.listdir(dest)) == ["mine.txt"]
    assert [p.name for p in mot["out"].iterdir()] == ["png"]          # no staging folder left
    shutil.rmtree(frames)
    frames = _frames_dir(mot["tmp"] / "fr", 3)
    assert main(["viz", str(mot["res"]), "--frames", str(frames), "-o", str(dest)]) == 0
    assert sorted(os.listdir(dest)) == ["000001.png", "000002.png", "000003.png", "mine.txt"]


def test_class7_demo_checks_every_tracker_before_writing(mot, capsys):
    out = mot["out"] / "demo"
    check(Case(["demo", "--trackers", "sort,foo", "-o", str(out)], ("foo",), mot["out"]), capsys)
    assert not out.exists()


# ------------------------------------------------------------------- class 9: quiet misreadings
def test_class9_short_seqlength_in_track_as_in_eval(mot, capsys):
    seq = mot["dir"] / "SEQ"
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=SEQ\nseqLength=10\n")
    line = check(Case(["track", str(seq), "-o", str(mot["out"] / "t.txt")],
                      ("det.txt:31", "frame 11", "sequence length 10"), mot["out"]), capsys)
    assert "seqLength" in line


def test_class9_duplicate_ids_name_the_frame_and_line_mot_and_kitti(mot, capsys):
    dup = mot["res"].read_text() + "5,2,10,10,20,20,0.9,-1,-1,-1\n"
    pred = mot["tmp"] / "dup.txt"
    pred.write_text(dup)
    line = check(Case(["eval", "--gt", str(mot["gt"]), "--pred", str(pred), "--quiet"],
                      ("dup.txt:37", "id 2", "frame 5", "line 14"), mot["out"]), capsys)
    assert "frame index" not in line
    gtdup = mot["tmp"] / "gtdup.txt"
    gtdup.write_text(mot["gt"].read_text() + "7,1,10,10,20,20,1,1,1\n")
    check(Case(["eval", "--gt", str(gtdup), "--pred", str(mot["res"]), "--quiet"], ("gtdup.txt:37", "frame 7"),
               mot["out"]), capsys)
    root = _kitti_root(mot["tmp"] / "kitti", extra_label=_LABEL.format(f=3, i=1, x=9, z=30) + "\n")
    lab = root / "label" / "0000.txt"
    good = _kitti_root(mot["tmp"] / "kgood") / "label" / "0000.txt"
    for gt, pred in ((good, lab), (lab, good)):
        check(Case(["eval", "--format", "kitti", "--gt", str(gt), "--pred", str(pred), "--quiet"],
                   ("0000.txt:21", "id 1", "frame 3"), mot["out"]), capsys)


def test_class9_empty_kitti_detections_need_allow_empty_like_mot(mot, capsys):
    root = _kitti_root(mot["tmp"] / "kitti")
    det = root / "pointrcnn_Car" / "0000.txt"
    det.write_text("")
    empty_mot = mot["tmp"] / "empty.txt"
    empty_mot.write_text("")
    for argv in (["track", "--format", "kitti", str(root), "-o", str(mot["out"] / "k"), "--classes", "Car"],
                 ["track", "--format", "kitti", str(det), "-o", str(mot["out"] / "k.txt"), "--classes", "Car"],
                 ["track", str(empty_mot), "-o", str(mot["out"] / "m.txt")]):
        check(Case(argv, ("empty", "--allow-empty"), mot["out"]), capsys)
        assert main(argv + ["--allow-empty"]) == 0
        assert _leftovers(mot["out"])                 # the accepted run wrote its (empty) result
        shutil.rmtree(mot["out"])
        mot["out"].mkdir()


def test_class9_missing_track_input_says_not_found(mot, capsys):
    for argv in (["track", str(mot["tmp"] / "nope"), "-o", str(mot["out"] / "t.txt")],
                 ["track", "--format", "kitti", str(mot["tmp"] / "nope"), "-o", str(mot["out"] / "k")]):
        line = check(Case(argv, ("nope", "not found"), mot["out"]), capsys)
        assert "not a folder" not in line


def test_class9_nan_class_or_index_is_refused_not_int_min():
    from trackkit.core import Detections
    from trackkit.trackers import make_tracker

    boxes = np.array([[0, 0, 10, 10], [5, 5, 20, 20]], float)
    for kw in ({"classes": [1.0, np.nan]}, {"index": [0, np.inf]}, {"classes": [0.5, 1.0]}):
        with pytest.raises(InputError, match=next(iter(kw))):
            Detections(boxes, [0.9, 0.8], **kw)
    arr = np.array([[0, 0, 10, 10, 0.9, np.nan], [5, 5, 20, 20, 0.8, 1.5]])
    with pytest.raises(InputError, match="classes"):
        Detections.from_array(arr)
    with pytest.raises(InputError, match="classes"):
        Detections.from_array(arr[1:])           # a fractional class is not truncated silently
    tracker = make_tracker("sort")
    with pytest.raises(InputError):
        tracker.update(Detections.from_array(arr))
    assert Detections.from_array(arr[:, :5]).classes.tolist() == [0, 0]


def test_class9_masked_arrays_are_refused():
    """Documented: numpy.ma input to the public API is refused (np.asarray would drop the mask and use
    the hidden values); callers pass ``a.filled(v)`` or drop masked rows."""
    from trackkit.core import Detections
    from trackkit.eval import engine
    from trackkit.io.mot import mot_table

    boxes = np.ma.masked_array([[0, 0, 10, 10], [1e9, 1e9, -1, -1]], mask=[[0] * 4, [1] * 4])
    with pytest.raises(InputError, match="masked"):
        Detections(boxes, [0.9, 0.8])
    with pytest.raises(InputError, match="masked"):
        Detections.from_array(np.ma.masked_array(np.zeros((1, 6)), mask=True))
    with pytest.raises(InputError, match="masked"):
        Detections(boxes.data[:1], np.ma.masked_array([0.9], mask=[1]))
    with pytest.raises(InputError, match="masked"):
        mot_table(np.ma.masked_array(np.ones((2, 7)), mask=False), "det")
    with pytest.raises(InputError, match="masked"):
        engine.prepare_sequence([np.array([1])], [np.array([1])], [np.ma.masked_array([[0.5]], mask=[[1]])])


@HYP
@given(value=st.one_of(st.floats(min_value=1.0 + 1e-6, max_value=1e300), st.floats(max_value=-1e-6),
                       st.just(float("nan")), st.just(float("inf"))))
def test_class9_similarity_outside_0_1_is_refused(value):
    from trackkit.eval import engine

    sims = [np.array([[0.9]]), np.array([[value]])]
    with pytest.raises(InputError, match="similarity"):
        data = engine.prepare_sequence([np.array([1]), np.array([1])], [np.array([1]), np.array([1])], sims)
        engine.evaluate_data(data, ("clear", "identity", "hota"), 0.5)


# ------------------------------------- class 5 (API): the public functions check the same ranges
def test_class5_public_functions_check_the_same_ranges():
    from trackkit.detectors.centernet import CenterNetConfig
    from trackkit.detectors.hog import HogConfig
    from trackkit.fusion import FPConfig
    from trackkit.fusion.features import FeatureConfig
    from trackkit.viz import BevView, draw_bev, draw_tracks, render_tracks

    bad = [
        (lambda: FPConfig(C=0), "C"), (lambda: FPConfig(C=float("nan")), "C"), (lambda: FPConfig(gamma=-1), "gamma"),
        (lambda: FPConfig(gamma="wide"), "gamma"), (lambda: FPConfig(max_train=1), "max_train"),
        (lambda: FPConfig(max_tp_loss=1.0), "max_tp_loss"), (lambda: FeatureConfig(support_iou=1.0), "support_iou"),
        (lambda: HogConfig(resize=-1), "resize"), (lambda: HogConfig(win_stride=(0, 8)), "win_stride"),
        (lambda: HogConfig(scale=1.0), "scale"), (lambda: CenterNetConfig(stride=0), "stride"),
        (lambda: CenterNetConfig(pool_size=4), "pool_size"), (lambda: CenterNetConfig(top_k=-1), "top_k"),
        (lambda: BevView(pixels_per_metre=0), "pixels_per_metre"),
        (lambda: BevView(forward=(10, 0)), "forward"), (lambda: BevView(lateral=(0, float("inf"))), "lateral"),
        (lambda: BevView(forward=(0, 1e4), pixels_per_metre=100), "pixels_per_metre"),
        (lambda: draw_tracks(np.zeros((8, 8, 3), np.uint8), np.zeros((1, 4)), [1], thickness=10**5), "thickness"),
        (lambda: next(render_tracks(iter([]), _Table(), thickness=0), None), "thickness"),
        (lambda: draw_bev(np.zeros((0, 7)), thickness=-1), "thickness"),
        (lambda: draw_bev(np.zeros((0, 7)), grid=1e-6), "grid"),
    ]
    for make, name in bad:
        with pytest.raises(InputError) as err:
            make()
        assert err.value.field == name, (name, str(err.value))


class _Table:
    frames = ids = np.zeros(0, np.int64)
    boxes = np.zeros((0, 4))
    scores = np.zeros(0)


@pytest.mark.parametrize("signum", ["SIGTERM", "SIGHUP"])
def test_class7_signal_removes_a_frames_staging_folder(tmp_path, signum):
    """The per-frame image writer stages into a folder that SIGTERM / SIGHUP remove, as temp files."""
    import signal
    import subprocess
    import sys

    code = ("import sys, time; from pathlib import Path; from trackkit._atomic import new_temp_dir; "
            f"d = new_temp_dir(Path({str(tmp_path / 'frames')!r})); (d / '000001.png').write_bytes(b'x'); "
            "print('ready', flush=True); time.sleep(30)")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    assert len(os.listdir(tmp_path)) == 1                            # the hidden staging folder
    proc.send_signal(getattr(signal, signum))
    proc.wait(timeout=30)
    assert proc.returncode == -getattr(signal, signum)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("tracker", ["sort", "lmot", "bytetrack"])
@pytest.mark.parametrize("setting", ["max_age=-1", "min_hits=-5", "iou_threshold=nan", "iou_threshold=2",
                                     "high_thresh=1.5", "embedding_momentum=-0.1", "appearance_iou_gate=nan"])
def test_class5_tracker_settings_are_range_checked(mot, capsys, tracker, setting):
    from trackkit.trackers.settings import tracker_settings

    key = setting.split("=")[0]
    if key not in {s.name for s in tracker_settings(tracker)}:
        pytest.skip(f"{tracker} has no setting {key}")
    check(Case(["track", str(mot["det"]), "-o", str(mot["out"] / "t.txt"), "--tracker", tracker, "--set", setting],
               (key,), mot["out"]), capsys)


def test_class7_priors_of_several_sequences_are_all_or_nothing(mot, capsys, monkeypatch):
    """A folder of label files gives one list file per sequence; a failure writing the second
    leaves none (they are staged beside OUT and moved in together)."""
    import trackkit.cli.priors as priors_cli

    root = _kitti_root(mot["tmp"] / "kitti")
    shutil.copy(root / "label" / "0000.txt", root / "label" / "0001.txt")
    real, calls = priors_cli.write_object_lists, []

    def second_fails(path, stream, fmt=None):
        calls.append(path)
        if len(calls) == 2:
            raise OSError(28, "No space left on device", str(path))
        return real(path, stream, fmt)

    monkeypatch.setattr(priors_cli, "write_object_lists", second_fails)
    out = mot["out"] / "lists"
    check(Case(["priors", "generate", "--gt", str(root / "label"), "-o", str(out)], ("No space left",), mot["out"]),
          capsys)
    assert not out.exists() and os.listdir(mot["out"]) == []
    monkeypatch.setattr(priors_cli, "write_object_lists", real)
    assert main(["priors", "generate", "--gt", str(root / "label"), "-o", str(out)]) == 0
    assert sorted(os.listdir(out)) == ["0000.csv", "0001.csv"]
