"""``trackkit sot``: one-pass 3D single-object tracking of every KITTI ground-truth tracklet.

    trackkit sot --format kitti ROOT --seqs 0000,0017 --classes Pedestrian,Cyclist -o OUT \
        [--shake none|strong] [--seed S] [--no-refine] [--selector MODEL.npz] [--write-gt]
    trackkit sot --format kitti ROOT --seqs ... --classes ... --fit-selector-out MODEL.npz

ROOT has ``label/SEQ.txt`` and ``pointrcnn_<Class>/SEQ.txt`` (seed ``001_f8dfbac51ce42990.txt``
§IV: each tracklet is initialised from its first ground-truth box, then re-found among the
PointRCNN candidates; :func:`trackkit.sot.run.run_kitti_sot`). OUT receives one
``SEQ_CLASS_TID.txt`` per tracklet (:func:`trackkit.io.sot.write_sot_file`, first line
``# trackkit-sot shake=... seed=... refine=... selector=...``). ``--write-gt`` also writes the
ground truth the run is scored against into ``OUT/gt/`` (under ``--shake strong`` that is the
*shaken* ground truth, so ``trackkit eval --format sot --gt OUT/gt --pred OUT`` scores the run).

No partial output: every tracklet is tracked in memory first (bad input stops the command before
anything is written), then all files are written into a staging folder beside OUT and only when
every one of them was written are they moved into OUT (one ``os.replace`` per file; OUT's other
files are left alone). A failure while staging removes the staging folder and leaves OUT as it was;
a failure while moving puts back what the run replaced and removes what it added.

``--fit-selector-out MODEL.npz`` fits the step-5 MLP proposal selector
(:func:`trackkit.sot.run.fit_selector`, both shake levels) on the tracklets of ``--seqs`` and saves
it (pickle-free ``.npz``); with ``-o`` it then tracks too, using that selector. With both, the
command is all-or-nothing: the selector is written to a temp file beside MODEL.npz, moved in last,
and a failure anywhere leaves neither the selector nor any tracklet file of the run.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from .._atomic import _umask, check_target, discard_temp, new_temp, new_temp_dir
from ..errors import InputError
from ..io.sot import tracklet_file_name, write_sot_file
from ._args import number

DEFAULT_CLASSES = "Pedestrian,Cyclist"


def register(sub) -> None:
    p = sub.add_parser("sot", help="3D single-object tracking of KITTI tracklets (MATNet-style)",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("root", help="KITTI-style root with label/ and pointrcnn_<Class>/")
    p.add_argument("-o", "--output", default=None, help="folder for the SEQ_CLASS_TID.txt result files")
    p.add_argument("--format", choices=("kitti",), default="kitti", help="input format (kitti)")
    p.add_argument("--seqs", default=None, help="comma-separated sequences (default: every label file)")
    p.add_argument("--classes", default=DEFAULT_CLASSES, help=f"comma list (default {DEFAULT_CLASSES})")
    p.add_argument("--shake", choices=("none", "strong"), default="none", help="platform shake level")
    p.add_argument("--seed", type=number(int, 0, 2**63 - 1), default=0, help="shake seed (per tracklet: derive_seed(seed, seq, class, id))")
    p.add_argument("--no-refine", action="store_true", help="without the anti-shake refinement (ablation)")
    p.add_argument("--paper", action="store_true", help="the seed's constants (SOTConfig.paper) instead of kitti")
    p.add_argument("--selector", default=None, metavar="MODEL.npz", help="step-5 proposal selector to use")
    p.add_argument("--fit-selector-out", default=None, metavar="MODEL.npz",
                   help="fit a proposal selector on --seqs and save it here (then track if -o is given)")
    p.add_argument("--write-gt", action="store_true", help="also write the (shaken) ground truth to OUT/gt/")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _list(text: str | None) -> list[str] | None:
    return [s.strip() for s in text.split(",") if s.strip()] if text else None


def _config(args, cls: str):
    from ..sot.tracker import SOTConfig

    cfg = SOTConfig.paper(cls) if args.paper else SOTConfig.kitti(cls)
    return cfg.without_refinement() if args.no_refine else cfg


def _meta(args) -> dict[str, object]:
    sel = "fitted" if args.fit_selector_out else (Path(args.selector).name if args.selector else "none")
    return {"shake": args.shake, "seed": args.seed, "refine": int(not args.no_refine),
            "config": "paper" if args.paper else "kitti", "selector": sel}


def _move_all(moves: Sequence[tuple[Path, Path]]) -> None:
    """``os.replace`` every ``(temp, target)`` in order, or none: on a failure the targets this call
    replaced get their old file back and the ones it created are removed (then the error is raised
    as an :class:`InputError` naming the target). An existing target is first renamed to a backup
    beside it, so undoing is renames only; folders it had to create are removed too."""
    done: list[tuple[Path, Path | None]] = []
    made: list[Path] = []

    def make_dir(folder: Path) -> None:
        if not folder.is_dir():
            make_dir(folder.parent)
            folder.mkdir()
            made.append(folder)

    dest = None
    try:
        for src, dest in moves:
            make_dir(dest.parent)
            backup = None
            if os.path.lexists(dest):
                fd, name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".bak", dir=dest.parent)
                os.close(fd)
                backup = Path(name)
                try:
                    os.replace(dest, backup)
                except BaseException:
                    with contextlib.suppress(OSError):
                        os.unlink(backup)
                    raise
            done.append((dest, backup))
            os.replace(src, dest)
    except BaseException as exc:
        for target, backup in reversed(done):
            with contextlib.suppress(OSError):
                if backup is None:
                    os.unlink(target)
                else:
                    os.replace(backup, target)
        for folder in reversed(made):
            with contextlib.suppress(OSError):
                folder.rmdir()
        if isinstance(exc, OSError):
            raise InputError(f"cannot move the output into place ({exc.strerror or exc}); nothing was "
                             f"written", path=dest) from None
        raise
    for _, backup in done:
        if backup is not None:
            with contextlib.suppress(OSError):
                os.unlink(backup)


def _write_outputs(out: Path, files: list[tuple[str, dict]], selector=None, selector_path: str | None = None) -> None:
    """Write every tracklet file into a staging folder beside ``out`` (and ``selector`` to a temp
    file beside ``selector_path``), then move them all in, the selector last (:func:`_move_all`):
    any failure leaves ``out`` and ``selector_path`` as they were."""
    stage = new_temp_dir(out)
    sel_tmp = None
    try:
        for rel, kw in files:
            write_sot_file(stage / rel, **kw)
        moves = [(stage / rel, out / rel) for rel, _ in files]
        if selector is not None and selector_path is not None:
            sel_tmp, keep_mode = new_temp(selector_path, ".npz")
            selector.save(sel_tmp)
            os.chmod(sel_tmp, keep_mode if keep_mode is not None else 0o666 & ~_umask())
            moves.append((sel_tmp, Path(selector_path)))
        _move_all(moves)
    finally:
        if sel_tmp is not None:
            discard_temp(sel_tmp)  # moved in: only forgets it; otherwise removes it
        discard_temp(stage)


def _selector_message(selector, args, seqs: list[str]) -> str:
    return (f"selector fitted on {len(seqs)} sequence(s), {selector.info.get('n_train')} proposals "
            f"-> {args.fit_selector_out}")


def run(args: argparse.Namespace) -> int:
    from ..io.kitti import kitti_sequences
    from ..sot.run import fit_selector, run_kitti_sot
    from ..sot.selector import ProposalSelector

    root = Path(args.root)
    if not (root / "label").is_dir():
        raise InputError("not a KITTI-style root (no label/ folder)", path=root)
    if args.output is None and args.fit_selector_out is None:
        raise InputError("give -o OUT (and/or --fit-selector-out MODEL.npz)", field="-o")
    if args.output is not None and Path(args.output).exists() and not Path(args.output).is_dir():
        raise InputError("-o must be a folder", path=args.output)
    if args.selector and args.fit_selector_out:
        raise InputError("choose one of --selector and --fit-selector-out", field="--selector")
    classes = _list(args.classes) or []
    if not classes:
        raise InputError("no classes given", field="--classes")
    seqs = _list(args.seqs) or kitti_sequences(root)
    for seq in seqs:                       # fail on a misspelt sequence before any work
        if not (root / "label" / f"{seq}.txt").is_file():
            raise InputError(f"no label file for sequence {seq}", path=root / "label" / f"{seq}.txt")
    progress = not args.no_progress and sys.stderr.isatty()
    if args.fit_selector_out:
        check_target(args.fit_selector_out)  # a bad target fails before fitting

    selector = ProposalSelector.load(args.selector) if args.selector else None
    if args.fit_selector_out:
        from ..sot.tracker import SOTConfig

        # the selector learns from refinement proposals, so it is fitted with refinement on
        selector = fit_selector(root, seqs, classes, config=SOTConfig.paper(classes[0]) if args.paper else None,
                                seed=args.seed)
        if args.output is None:
            selector.save(args.fit_selector_out)
            print(_selector_message(selector, args, seqs))
            return 0

    jobs = [(seq, cls) for seq in seqs for cls in classes]
    if progress:
        from tqdm import tqdm

        jobs = tqdm(jobs, desc="sot", unit="seq-class", leave=False)
    runs: list[dict] = []
    for seq, cls in jobs:
        runs.extend(run_kitti_sot(root, [seq], [cls], shake=args.shake, config=_config(args, cls),
                                  selector=selector, seed=args.seed))
    if not runs:
        raise InputError(f"no ground-truth tracklets of {', '.join(classes)} in {', '.join(seqs)}", path=root)
    meta = _meta(args)
    files: list[tuple[str, dict]] = []
    for r in runs:
        name = tracklet_file_name(r["seq"], r["class"], r["track_id"])
        files.append((name, {"frames": r["frames"], "boxes": r["pred"], "responses": r["responses"],
                             "states": r["states"], "meta": meta}))
        if args.write_gt:
            files.append((f"gt/{name}", {"frames": r["frames"], "boxes": r["gt"], "responses": None,
                                         "states": ["gt"] * len(r["frames"]),
                                         "meta": {"shake": args.shake, "seed": args.seed}}))
    out = Path(args.output)
    # the selector is moved in last, with the tracklet files, or not at all
    _write_outputs(out, files, selector if args.fit_selector_out else None, args.fit_selector_out)
    if args.fit_selector_out:
        print(_selector_message(selector, args, seqs))
    n_frames = sum(len(r["frames"]) for r in runs)
    secs = sum(r["seconds"] for r in runs)
    print(f"{len(runs)} tracklets, {n_frames} frames, {n_frames / max(secs, 1e-12):.0f} frames/s tracking "
          f"-> {out}" + (f" (ground truth in {out / 'gt'})" if args.write_gt else ""))
    return 0
