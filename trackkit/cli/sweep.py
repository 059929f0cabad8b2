"""``trackkit sweep``: a parameter grid on the batch engine, selected by leave-one-sequence-out.

Every grid point is tracked on every sequence with ground truth and evaluated with
``trackkit.eval``; for each sequence the point chosen on the *other* sequences is scored on it,
and those held-out results, combined, are the cross-validated estimate reported next to the best
in-sample score (the in-sample maximum over the grid is optimistic by construction). The point
chosen on all sequences is written as a preset file that ``--preset FILE`` loads.

``--metric MOTA,IDF1,HOTA`` selects by the unweighted mean of several metrics (each a
dataset-level score of the sequences it covers); the records then hold each metric's values and
the criterion's, named ``mean(MOTA,IDF1,HOTA)``. Every held-out record carries the fold's
``others_scores`` (each grid point's score on the other sequences, per metric and for the
criterion), so a leave-one-sequence-out choice can be rebuilt from the records alone. Preset files store typed JSON values (numbers,
bools, null; ``"inf"`` / ``"-inf"`` for infinities).

``--priors PRIORS_ROOT`` (KITTI, pctrack): every grid point's run of a sequence takes that
sequence's object lists, as ``trackkit track --priors``; the preset's ``selected_by.priors`` names
the folder the selection was made with.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import InputError
from .batch import add_engine_arguments


def register(sub) -> None:
    p = sub.add_parser(
        "sweep", help="grid-search tracker settings, select by leave-one-sequence-out, write a preset",
        description="Run a grid of tracker settings over a dataset root (on the batch engine: process pool "
                    "or Dask), evaluate every point on every sequence, and select by leave-one-sequence-out "
                    "cross-validation. Reports the cross-validated estimate next to the best in-sample score; "
                    "writes the chosen settings as a preset file: `trackkit batch --preset FILE`, `trackkit track "
                    "--preset FILE` (with --format kitti for a KITTI sweep's per-class preset), "
                    "`make_tracker(name, preset=FILE)`.")
    p.add_argument("root", help="dataset root with detections (MOT or KITTI --format kitti)")
    p.add_argument("--gt", default=None,
                   help="ground-truth root (MOT: <SEQ>/gt/gt.txt or <SEQ>/gt.txt; KITTI: label folder); "
                        "default: ROOT (MOT) or ROOT/label (KITTI)")
    p.add_argument("-o", "--output", required=True,
                   help="output folder: pNNN/<SEQ>.txt per grid point, preset.json, sweep.json")
    p.add_argument("--tracker", default=None,
                   help="tracker name (default lmot; lmot3d for kitti, pctrack with --priors)")
    p.add_argument("--format", choices=("mot", "kitti"), default="mot", help="input format (default mot)")
    p.add_argument("--priors", default=None, metavar="PRIORS_ROOT",
                   help="KITTI (--format kitti) with a tracker that takes priors (pctrack, the default with "
                        "--priors): folder of object lists <SEQ>.csv / <SEQ>.json; every grid point's run of "
                        "a sequence takes its lists, as `trackkit track --priors`. Every sequence's file is "
                        "read before any tracking: a missing or bad one stops the sweep with its file:line: "
                        "field error (no selection on an incomplete grid). Recorded in the preset's "
                        "selected_by.priors")
    p.add_argument("--grid", action="append", metavar="KEY=V1,V2,...", required=True,
                   help="a setting and its values (repeatable; the grid is the product). KITTI: Class.key "
                        "for one class")
    p.add_argument("--set", dest="settings", action="append", metavar="KEY=VALUE",
                   help="fixed overrides under every grid point (repeatable)")
    p.add_argument("--preset", default=None, metavar="NAME|FILE", help="starting preset (named or file)")
    p.add_argument("--metric", default=None, metavar="M[,M...]",
                   help="selection metric: HOTA, MOTA or IDF1 (MOT; default HOTA), sAMOTA, MOTA or AMOTA "
                        "(KITTI; default sAMOTA); a comma list (e.g. MOTA,IDF1,HOTA) selects by the "
                        "unweighted mean of those metrics, reported and recorded as mean(MOTA,IDF1,HOTA)")
    p.add_argument("--exact-means", action="store_true",
                   help="KITTI: evaluate every point with each track's mean score computed once "
                        "(KittiConfig(track_means='exact'), as `trackkit eval --exact-means`) instead of AB3DMOT's "
                        "evaluator, whose recomputed means drift across recall thresholds (quirk 7); recorded in "
                        "the report and the preset's selected_by")
    p.add_argument("--cv", default="loso", choices=("loso",), help="cross-validation scheme (leave one sequence out)")
    p.add_argument("--seqs", help="comma-separated sequences (default: all with detections and ground truth)")
    p.add_argument("--classes", default=None, help="KITTI classes (default Car,Pedestrian,Cyclist)")
    p.add_argument("--preset-out", default=None, metavar="FILE", help="preset file to write (default OUTDIR/preset.json)")
    p.add_argument("--json", default=None, metavar="OUT",
                   help="records {tracker, point, sequence, metric, value, split: fit|heldout}, one per metric "
                        "and, for a comma list, one for the mean criterion (default OUTDIR/sweep.json); each "
                        "held-out sequence's record also lists others_scores [{point, value}]: every grid point "
                        "scored on the other sequences (chosen_on), whose argmax (first on ties) is its point")
    add_engine_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .._atomic import write_json
    from ..batch import (
        _kitti_settings_for,
        component_estimates,
        parse_grid,
        sweep_kitti,
        sweep_mot,
        typed_settings,
        write_preset,
    )
    from .batch import check_priors_option
    from .track import parse_settings

    settings = parse_settings(args.settings)
    grid = parse_grid(args.grid)
    out = Path(args.output)
    if out.is_file():
        raise InputError("-o must be a folder", path=out)
    seqs = [s.strip() for s in args.seqs.split(",") if s.strip()] if args.seqs else None
    kitti = args.format == "kitti"
    priors = getattr(args, "priors", None)
    check_priors_option(priors, kitti)
    tracker = args.tracker or (("pctrack" if priors is not None else "lmot3d") if kitti else "lmot")
    metric = args.metric or ("sAMOTA" if kitti else "HOTA")
    engine = {"workers": args.workers, "scheduler": args.scheduler, "progress": args.progress}
    if args.exact_means and not kitti:
        raise InputError("--exact-means applies to --format kitti only (the KITTI evaluator's track mean scores)",
                         field="--exact-means")
    if kitti:
        from ..trackers.kitti_run import _key_class, kitti_preset_settings, typed_kitti_settings

        classes = [c.strip() for c in (args.classes or "Car,Pedestrian,Cyclist").split(",") if c.strip()]
        if args.preset:
            from ..trackers import is_preset_file

            if not is_preset_file(args.preset):
                raise InputError(f"--format kitti takes a KITTI preset file (written by `trackkit sweep --format "
                                 f"kitti`), not the named preset {args.preset!r}", field="--preset")
        res = sweep_kitti(args.root, args.gt, out, tracker, grid, metric, settings, args.preset, seqs, classes,
                          track_means="exact" if args.exact_means else "ab3dmot", priors=priors, **engine)
        preset_settings = dict(settings)
        for cls, r in res.classes.items():
            chosen = _kitti_settings_for(r.points[r.best], cls)
            preset_settings.update({".".join(_key_class(k, cls)): v for k, v in chosen.items()})  # Class.key
        base = "kitti"
        if args.preset:
            preset_settings = {**kitti_preset_settings(args.preset, tracker), **preset_settings}
        preset_settings = typed_kitti_settings(tracker, preset_settings, list(res.classes))
        extra = {"classes": {c: {"cv_estimate": r.cv_estimate, "in_sample": r.in_sample,
                                 **({"components": component_estimates(r)} if r.components else {}),
                                 "point": r.points[r.best]} for c, r in res.classes.items()},
                 **({"priors": str(Path(priors).resolve())} if priors is not None else {})}
    else:
        res = sweep_mot(args.root, args.gt, out, tracker, grid, metric, settings, args.preset, seqs, **engine)
        base, preset_settings = typed_settings(tracker, args.preset, {**settings, **res.points[res.best]})
        extra = {}
    preset_path = Path(args.preset_out) if args.preset_out else out / "preset.json"
    json_path = Path(args.json) if args.json else out / "sweep.json"
    _print_report(res)
    write_preset(preset_path, res, base, preset_settings, {"grid": [list(g) for g in grid], **extra})
    write_json(json_path, res.records())
    print(f"preset -> {preset_path}; records -> {json_path}")
    fmt = " --format kitti" if kitti else ""
    with_priors = f" --priors {priors}" if priors is not None else ""
    print(f"use it: trackkit batch ROOT -o OUT{fmt} --tracker {tracker}{with_priors} "
          f"--preset {preset_path}  (or trackkit track ...{fmt}{with_priors} --preset {preset_path})")
    return 0


def _fmt(v: float) -> str:
    return "  nan" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:6.2f}"


def _criterion_text(r) -> str:
    if len(r.metrics) > 1:
        return (f"selection criterion {r.metric}: the unweighted mean of {', '.join(r.metrics)} (each a "
                f"dataset-level score of the sequences it covers)")
    return f"selection criterion {r.metric}"


def _print_report(res) -> None:
    from ..batch import point_label

    parts = res.classes.items() if res.classes else [("", res)]
    for cls, r in parts:
        head = f" [{cls}]" if cls else ""
        comps = list(r.components.values())
        ev = ""
        if r.track_means:
            ev = (", evaluator: exact track means (--exact-means)" if r.track_means == "exact"
                  else ", evaluator: AB3DMOT's (drifting track means)")
        print(f"sweep {r.tracker}{head}: {len(r.points)} points x {len(r.sequences)} sequences, "
              f"{_criterion_text(r)}{ev}, {res.seconds:.1f} s")
        if comps:
            print("        " + " ".join(f"{c.metric:>6}" for c in comps) + f"  {'mean':>6}")
        for i, p in enumerate(r.points):
            mark = "*" if i == r.best else " "
            cols = "".join(f"{_fmt(c.combined[i])} " for c in comps)
            print(f" {mark} p{i:03d} {cols}{_fmt(r.combined[i])}  {point_label(p)}")
        print(f"  leave-one-sequence-out (point chosen on the other sequences by {r.metric}, scored on this one):")
        for s in r.sequences:
            i, v = r.heldout[s]
            print(f"    {s:<20} p{i:03d} {_fmt(v)}  (in-sample best on it {_fmt(max(r.scores[(j, s)] for j in range(len(r.points))))})")
        for c in comps:
            print(f"  {c.metric}: cross-validated estimate {_fmt(c.cv_estimate).strip()}  vs  in-sample "
                  f"{_fmt(c.in_sample).strip()} (at the chosen p{c.best:03d})")
        print(f"  {r.metric}: cross-validated estimate {_fmt(r.cv_estimate).strip()}  vs  best in-sample "
              f"{_fmt(r.in_sample).strip()} (p{r.best:03d} {point_label(r.points[r.best])})")
