"""KITTI 3D single-object tracking benchmark (seed ``001_f8dfbac51ce42990.txt`` Table II analogue).

    python benchmarks/kitti_sot.py --data ../shared/data/kitti/train --seqs 0000,0002 \
        --classes Pedestrian,Cyclist --shake none,strong --json out.json [--train-seqs A,B,...]

Protocol (SC3D / P2B on KITTI tracking, the seed's §IV): every ground-truth tracklet of a class
in ``--seqs`` is one one-pass run (:func:`trackkit.sot.run.run_kitti_sot`), initialised from its
first ground-truth box, candidates from ``pointrcnn_<Class>/``; under ``--shake strong`` the
ground truth and candidates of each tracklet are shaken alike (:mod:`trackkit.datasets.shake`,
seed ``derive_seed(--seed, seq, class, track id)``) and the run is scored against the shaken
ground truth. Every shake level runs with the anti-shake refinement on and off
(``SOTConfig.kitti(cls)`` / ``.without_refinement()``).

Step-5 selector, leave-one-sequence-out: for each evaluated sequence the MLP
(:func:`trackkit.sot.run.fit_selector`, both shake levels, both classes pooled) is fitted on the
*other* sequences of ``--train-seqs`` (default: every sequence in ROOT) and used for that
sequence's refinement-on runs only, so no tracklet is scored by a selector that saw it. When the
training set has no frame with two proposals (tiny subsets) the runs use the highest-response
rule instead (printed). ``--selector none`` skips the MLP everywhere.

Records ``{class, shake, refinement, Success, Precision, frames, tracklets, fps}``: Success /
Precision (percent) pool the scored frames of the class's tracklets (the initialisation frame is
given, not tracked, and not scored: :func:`trackkit.sot.run.evaluate_runs`); ``frames`` is that
number of scored frames; ``fps`` = tracked frames (initialisation included) / seconds spent inside
the tracker (``init`` + ``update``, file parsing and shaking excluded), summed over tracklets, each
tracklet run on one core, one after the other (BLAS threads are pinned to 1). With both shake
levels a second table gives the Success drop none - strong per class and refinement setting (the
issue's criterion: within 5 points with the refinement, clearly larger without).
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse
import sys
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import print_markdown_table, write_records

from trackkit.errors import InputError
from trackkit.io.kitti import kitti_sequences
from trackkit.paths import data_root
from trackkit.sot.run import evaluate_runs, fit_selector, run_kitti_sot
from trackkit.sot.tracker import SOTConfig

COLUMNS = ("class", "shake", "refinement", "Success", "Precision", "frames", "tracklets", "fps")


def _list(text: str | None) -> list[str]:
    return [s.strip() for s in (text or "").split(",") if s.strip()]


def loso_selectors(root: Path, seqs: list[str], train_pool: list[str], classes: list[str], seed: int,
                   log=print) -> dict[str, object]:
    """``{seq: selector or None}``, each fitted on ``train_pool`` minus ``seq``."""
    out: dict[str, object] = {}
    for seq in seqs:
        train = [s for s in train_pool if s != seq]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")          # sklearn ConvergenceWarning at max_iter
                out[seq] = fit_selector(root, train, classes, seed=seed) if train else None
        except InputError as exc:
            log(f"selector for {seq}: not fitted ({exc}); highest response instead")
            out[seq] = None
        if out[seq] is None and not train:
            log(f"selector for {seq}: no other training sequence; highest response instead")
    return out


def run_benchmark(root: Path, seqs: list[str], classes: list[str], shakes: list[str], train_pool: list[str],
                  selector_mode: str = "loso", seed: int = 0, log=print) -> list[dict]:
    """The records (see the module docstring), ordered by shake, refinement (on first), class."""
    selectors = loso_selectors(root, seqs, train_pool, classes, seed, log) if selector_mode == "loso" \
        else dict.fromkeys(seqs)
    records: list[dict] = []
    for shake in shakes:
        for refinement in (True, False):
            runs: list[dict] = []
            for seq in seqs:
                for cls in classes:
                    cfg = SOTConfig.kitti(cls)
                    if not refinement:
                        cfg = cfg.without_refinement()
                    runs.extend(run_kitti_sot(root, [seq], [cls], shake=shake, config=cfg,
                                              selector=selectors[seq] if refinement else None, seed=seed))
            for cls in classes:
                sel = [r for r in runs if r["class"] == cls]
                if not sel:
                    continue
                res = evaluate_runs(sel, cls)
                tracked = sum(len(r["frames"]) for r in sel)
                secs = sum(r["seconds"] for r in sel)
                records.append({"class": cls, "shake": shake, "refinement": refinement,
                                "Success": round(res.success, 2), "Precision": round(res.precision, 2),
                                "frames": int(res.overlaps.size), "tracklets": len(sel),
                                "fps": round(tracked / max(secs, 1e-12), 1)})
    return records


def shake_drops(records: list[dict]) -> list[dict]:
    """Per (class, refinement): Success without and with strong shaking, and the drop."""
    by = {(r["class"], r["refinement"], r["shake"]): r["Success"] for r in records}
    return [{"class": c, "refinement": f, "none": by[(c, f, "none")], "strong": by[(c, f, "strong")],
             "drop": round(by[(c, f, "none")] - by[(c, f, "strong")], 2)}
            for (c, f, sh) in by if sh == "none" and (c, f, "strong") in by]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help="KITTI-style root (default: <data>/kitti/train)")
    ap.add_argument("--seqs", default=None, help="comma-separated sequences to evaluate (default: all in ROOT)")
    ap.add_argument("--train-seqs", default=None,
                    help="selector training pool (default: all in ROOT); each evaluated sequence is left out")
    ap.add_argument("--classes", default="Pedestrian,Cyclist")
    ap.add_argument("--shake", default="none,strong", help="comma list of none, strong")
    ap.add_argument("--selector", choices=("loso", "none"), default="loso")
    ap.add_argument("--seed", type=int, default=0, help="shake and selector seed")
    ap.add_argument("--json", default=None, help="write the records (a JSON list) here")
    args = ap.parse_args(argv)
    root = Path(args.data) if args.data else data_root() / "kitti" / "train"
    if not (root / "label").is_dir():
        print(f"kitti_sot: error: {root}: not a KITTI-style root (no label/)", file=sys.stderr)
        return 2
    available = kitti_sequences(root)
    seqs = _list(args.seqs) or available
    pool = _list(args.train_seqs) or available
    shakes = _list(args.shake)
    try:
        missing = [s for s in seqs + pool if s not in available]
        if missing:
            raise InputError(f"no label file for sequence(s) {', '.join(sorted(set(missing)))}", path=root)
        bad = [s for s in shakes if s not in ("none", "strong")]
        if bad or not shakes:
            raise InputError(f"unknown shake level(s) {bad} (choose none, strong)", field="--shake")
        records = run_benchmark(root, seqs, _list(args.classes), shakes, pool, args.selector, args.seed)
    except InputError as exc:
        print(f"kitti_sot: error: {exc}", file=sys.stderr)
        return 1
    print(f"KITTI 3D SOT, sequences {','.join(seqs)}; selector {args.selector} "
          f"(pool {','.join(pool)}); seed {args.seed}")
    print_markdown_table(records, COLUMNS)
    drops = shake_drops(records)
    if drops:
        print("\nSuccess drop under strong shaking (none - strong, points):")
        print_markdown_table(drops, ("class", "refinement", "none", "strong", "drop"))
    write_records(args.json, records)
    return 0


if __name__ == "__main__":
    sys.exit(main())
