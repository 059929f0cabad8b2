"""``trackkit eval``: CLEAR / Identity / HOTA on MOTChallenge files, KITTI 2D/3D with sAMOTA, 3D SOT.

File mode: ``--gt gt.txt --pred result.txt``. Dataset mode: ``--gt ROOT --pred RESULTS_DIR`` with
``--seqs A,B`` or ``--seqmap FILE`` (default: every sequence with ground truth). Prints one row per
sequence and a combined row; ``--json OUT`` writes ``{"sequences": {SEQ: {...}}, "combined": {...}}``
(percent, devkit names; for KITTI ``combined`` holds one entry per class).

SOT (``--format sot --gt GTDIR --pred PREDDIR``): folders of ``SEQ_CLASS_TID.txt`` files
(``trackkit sot``), matched by name; prints one-pass Success / Precision per class and over all
tracklets (:mod:`trackkit.eval.sot_files`), the initialisation frame not scored unless
``--score-first``; ``--json`` adds every tracklet's row.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from .._atomic import atomic_write, check_target
from ..errors import InputError
from ._args import number

MOT_COLUMNS = ("HOTA", "DetA", "AssA", "MOTA", "MOTP", "IDF1", "IDs", "FP", "FN", "Frag", "MT", "ML")
SOT_COLUMNS = ("Success", "Precision", "frames", "tracklets", "missing")
KITTI_COLUMNS = ("sAMOTA", "AMOTA", "AMOTP", "MOTA", "MOTP", "IDs", "Frag", "FP", "FN", "MT", "ML", "HOTA", "IDF1")


def register(sub) -> None:
    p = sub.add_parser("eval", help="evaluate tracking results (MOTChallenge, KITTI)",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--gt", required=True, help="gt file, or a dataset root / KITTI label folder")
    p.add_argument("--pred", required=True, help="result file, or a folder of <SEQ>.txt results")
    p.add_argument("--format", choices=("mot", "kitti", "sot"), default="mot")
    p.add_argument("--metrics", default="clear,identity,hota",
                   help="comma list of clear, identity, hota (default all); KITTI: identity / hota are "
                        "added in 2D mode (--iou2d), by TrackEval's Kitti2DBox rules")
    p.add_argument("--classes", default=None,
                   help="KITTI classes (comma list, default Car,Pedestrian,Cyclist); sot: default all")
    p.add_argument("--seqs", default=None, help="comma-separated sequence names")
    p.add_argument("--seqmap", default=None, help="MOTChallenge seqmap file (header line + names)")
    p.add_argument("--iou", type=number(float, 0, 1, lo_open=True), default=0.5, help="MOT: IoU threshold of a match (default 0.5)")
    p.add_argument("--benchmark", default="auto", help="MOT rules: MOT15, MOT16, MOT17, MOT20 or auto")
    p.add_argument("--min-visibility", type=number(float, 0, 1), default=0.0,
                   help="MOT16+: treat gt below this visibility like distractors (default 0: official)")
    p.add_argument("--iou3d", type=number(float, 0, 1, lo_open=True), default=None, help="KITTI: 3D IoU threshold (default 0.25)")
    p.add_argument("--iou2d", type=number(float, 0, 1, lo_open=True), default=None,
                   help="KITTI: evaluate 2D boxes at this IoU (e.g. 0.5) instead of 3D")
    p.add_argument("--bev", type=number(float, 0, 1, lo_open=True), default=None, help="KITTI: evaluate BEV IoU at this threshold")
    p.add_argument("--exact-means", action="store_true",
                   help="KITTI: each track's mean score computed once, not recomputed per pass as AB3DMOT "
                        "(whose ulp drift can drop a track at its own threshold; default: AB3DMOT's)")
    p.add_argument("--score-first", action="store_true",
                   help="sot: also score each tracklet's first (initialisation) frame; default skipped, "
                        "as trackkit.sot.run.evaluate_runs and benchmarks/kitti_sot.py")
    p.add_argument("--json", default=None, help="write results as JSON here")
    p.add_argument("--plots", default=None, help="write HOTA-vs-alpha / sMOTA-vs-recall plots to this folder")
    p.add_argument("--tracker-name", default=None,
                   help="tracker name in the plots' titles and legends (default: the --pred file / folder name)")
    p.add_argument("--quiet", action="store_true", help="no table on stdout")
    p.set_defaults(func=run)


def _seq_list(args) -> list[str] | None:
    if args.seqs:
        return [s.strip() for s in args.seqs.split(",") if s.strip()]
    if args.seqmap:
        from ..eval.mot import read_seqmap

        return read_seqmap(args.seqmap)
    return None


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, int):
        return str(v)
    return f"{v:.2f}"


def format_table(rows: dict[str, dict], columns) -> str:
    """Fixed-width text table: one line per row name."""
    width = max([len(n) for n in rows] + [8])
    lines = [f"{'':{width}} " + " ".join(f"{c:>7}" for c in columns)]
    for name, vals in rows.items():
        lines.append(f"{name:{width}} " + " ".join(f"{_fmt(vals.get(c)):>7}" for c in columns))
    return "\n".join(lines)


def _run_mot(args) -> tuple[dict, dict | None]:
    from ..eval import mot

    gt, pred = Path(args.gt), Path(args.pred)
    common = {"metrics": args.metrics, "threshold": args.iou, "benchmark": args.benchmark,
                  "min_visibility": args.min_visibility}
    if gt.is_file():
        if not pred.is_file():
            raise InputError("file mode: --pred must be a result file when --gt is a file", path=pred)
        name = gt.parent.name if gt.name == "gt.txt" else gt.stem
        if name == "gt":
            name = gt.parent.parent.name
        raw = mot.evaluate_sequence(gt, pred, raw=True, name=name, **common)
        from ..eval import engine

        s = engine.summary(raw)
        return {"sequences": {name: s}, "combined": s}, {"sequences": {name: raw}, "combined": raw}
    out = mot.evaluate_mot_root(gt, pred, seqs=_seq_list(args), keep_raw=True, **common)
    raw = out.pop("raw")
    return out, raw


def _run_kitti(args) -> dict:
    from ..eval.kitti import KittiConfig, evaluate_kitti

    if sum(x is not None for x in (args.iou3d, args.iou2d, args.bev)) > 1:
        raise InputError("choose one of --iou3d, --iou2d, --bev", field="iou")
    if args.iou2d is not None:
        cfg = KittiConfig(similarity="iou2d", threshold=args.iou2d)
    elif args.bev is not None:
        cfg = KittiConfig(similarity="bev", threshold=args.bev)
    else:
        cfg = KittiConfig(similarity="iou3d", threshold=args.iou3d)
    if getattr(args, "exact_means", False):
        cfg.track_means = "exact"
    gt, pred = Path(args.gt), Path(args.pred)
    if gt.is_file() and not pred.is_file():
        raise InputError("file mode: --pred must be a result file when --gt is a file", path=pred)
    return evaluate_kitti(gt, pred, args.classes or "Car,Pedestrian,Cyclist", seqs=_seq_list(args), config=cfg)


def _run_sot(args) -> dict:
    from ..eval.sot_files import evaluate_sot_dirs

    classes = [c.strip() for c in args.classes.split(",") if c.strip()] if args.classes else None
    return evaluate_sot_dirs(args.gt, args.pred, classes, _seq_list(args), skip_first=not args.score_first)


class _Boxes2D:
    """Prediction rows of one KITTI class as the 2D table ``kitti2d_sequence`` reads."""

    def __init__(self, table, cls: str):
        sel = np.array([str(t).lower() == cls for t in table.types], bool)
        self.frames, self.ids, self.boxes = table.frames[sel], table.ids[sel], table.boxes2d[sel]


def _kitti_id_hota(args, out: dict) -> None:
    """KITTI 2D: add IDF1 / HOTA family (TrackEval's ``Kitti2DBox`` rules, the KITTI benchmark's
    HOTA evaluation) to every class entry. MOTA & co. stay AB3DMOT's (best-threshold) numbers."""
    from ..eval import engine
    from ..eval.kitti2d import kitti2d_sequence
    from ..io.kitti import read_kitti_labels

    fams = [f for f in engine.parse_families(args.metrics) if f in ("identity", "hota")]
    if not fams:
        return
    gt, pred = Path(args.gt), Path(args.pred)
    raws: dict[str, list] = {}
    for seq, per in out["sequences"].items():
        g = read_kitti_labels(gt if gt.is_file() else gt / f"{seq}.txt")
        p = read_kitti_labels(pred if pred.is_file() else pred / f"{seq}.txt")
        for label in per:
            data = kitti2d_sequence(g, _Boxes2D(p, label.lower()), label, name=seq).data
            raw = engine.evaluate_data(data, fams, threshold=args.iou2d)
            per[label].update(engine.summary(raw))
            raws.setdefault(label, []).append(raw)
    for label, rs in raws.items():
        out["combined"][label].update(engine.summary(engine.combine(rs)))


def _finite(obj):
    """JSON has no inf/NaN: undefined values (e.g. MOTA of a class without gt) become null."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _tracker_name(args) -> str:
    """The name plots give the tracker: ``--tracker-name``, else the result file / folder name."""
    return getattr(args, "tracker_name", None) or Path(args.pred).stem


def run(args: argparse.Namespace) -> int:
    if args.json:  # refuse a bad --json target (directory, symlink, read-only) before plots are written
        check_target(args.json)
    if args.format == "sot":
        out = _run_sot(args)
        if not args.quiet:
            print(format_table({**out["classes"], "combined": out["combined"]}, SOT_COLUMNS))
    elif args.format == "kitti":
        out = _run_kitti(args)
        if args.iou2d is not None:
            _kitti_id_hota(args, out)
        curves = {c: v.pop("curve") for c, v in out["combined"].items()}
        for per in out["sequences"].values():
            for v in per.values():
                v.pop("curve", None)
        if not args.quiet:
            rows = {f"{s}/{c}": v for s, per in out["sequences"].items() for c, v in per.items()}
            rows.update({f"combined/{c}": v for c, v in out["combined"].items()})
            print(format_table(rows, KITTI_COLUMNS))
        if args.plots:
            from ..eval.plots import plot_recall_curve

            for c, curve in curves.items():
                p = plot_recall_curve(curve, Path(args.plots) / f"sMOTA_recall_{c}.png", title=f"{c}",
                                      tracker=_tracker_name(args), best=out["combined"][c])
                print(f"wrote {p}")
    else:
        out, raw = _run_mot(args)
        if not args.quiet:
            cols = [c for c in MOT_COLUMNS if c in out["combined"]]
            print(format_table({**out["sequences"], "COMBINED": out["combined"]}, cols))
        if args.plots:
            if "hota" not in raw["combined"]:
                raise InputError("--plots needs the hota metrics", field="metrics")
            from ..eval.plots import plot_hota_alpha

            per_seq = {s: r["hota"] for s, r in raw["sequences"].items() if "hota" in r}
            p = plot_hota_alpha(raw["combined"]["hota"], Path(args.plots) / "hota_alpha.png", title="combined",
                                tracker=_tracker_name(args), sequences=per_seq if len(per_seq) > 1 else None)
            print(f"wrote {p}")
    if args.json:
        with atomic_write(args.json) as fh:
            json.dump(_finite(out), fh, indent=1, allow_nan=False)
            fh.write("\n")
    return 0
