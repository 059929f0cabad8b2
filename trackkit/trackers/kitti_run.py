"""``trackkit track --format kitti``: track a KITTI detection file, a folder of them, or a KITTI root.

Inputs (PointRCNN comma format, see :mod:`trackkit.io.kitti`):

* one file — every class in it that is asked for is tracked with its own tracker (per-class
  KITTI preset); the result file holds all classes;
* a folder of ``*.txt`` detection files — each one as above, results under the output folder;
* a KITTI-style root with ``pointrcnn_<Class>/NNNN.txt`` — every sequence and class
  (:func:`~trackkit.trackers.run3d.track_kitti_root`), one result file per sequence.

``settings`` are ``key=value`` overrides for every class or ``Class.key=value`` for one.
"""
from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

from .._progress import progress_bar
from ..core import Tracks
from ..errors import InputError
from ..io.kitti import KITTI_CLASSES, iter_kitti_detections, read_pointrcnn, write_kitti_results
from .run3d import _concat, make_tracker_3d, track_kitti_root

log = logging.getLogger(__name__)

__all__ = ["kitti_preset_settings", "track_kitti_detections", "track_kitti_path", "typed_kitti_settings"]


def _split(settings: Mapping[str, str] | None) -> dict[str, dict[str, str]]:
    """``{class or "*": {setting: value}}`` of ``key`` / ``Class.key`` settings (:func:`_key_class`)."""
    out: dict[str, dict[str, str]] = {}
    for key, value in (settings or {}).items():
        cls, name = _key_class(key, "*")
        out.setdefault(cls, {})[name] = value
    return out


def _factory(tracker: str, settings: Mapping[str, str] | None):
    per = _split(settings)

    def make(cls: str):
        return make_tracker_3d(tracker, cls, **{**per.get("*", {}), **per.get(cls, {})})

    return make


def _kitti_config(tracker: str, cls: str):
    """The KITTI preset config of ``tracker`` for class ``cls`` (what :func:`make_tracker_3d` starts from)."""
    from .run3d import _registry

    reg = _registry()
    if tracker not in reg:
        raise InputError(f"unknown 3D tracker {tracker!r}; choose from {', '.join(sorted(reg))}", field="tracker")
    return reg[tracker][1].kitti(cls)


def _key_class(key: str, default: str) -> tuple[str, str]:
    """``"Car.max_age"`` -> ``("Car", "max_age")``; ``"Car.fusion.gate"`` -> ``("Car", "fusion.gate")``; a key
    without a class (``max_age``, ``fusion.gate``: a field of a settings group) -> ``(default, key)``. Setting
    names are lower case, so a capitalised first part that is not a KITTI class is refused."""
    head, dot, rest = key.partition(".")
    if dot and head in KITTI_CLASSES:
        return head, rest
    if dot and head[:1].isupper():
        raise InputError(f"unknown KITTI class {head!r} in {key!r}; choose from {', '.join(KITTI_CLASSES)}",
                         field=key)
    return default, key


def typed_kitti_settings(tracker: str, settings: Mapping[str, object],
                         classes: Sequence[str] = ("Car",)) -> dict[str, object]:
    """``settings`` (``key`` or ``Class.key``; strings as from ``--set``) with each value as the
    config types it, in preset-file form (:func:`~trackkit.trackers.preset_json_value`): what
    ``trackkit sweep --format kitti`` writes. Each key is typed on its own class's KITTI preset
    config (a plain key on ``classes[0]``'s; the field types are the same for every class)."""
    from . import preset_json_value
    from .base import apply_overrides, get_setting, renamed_overrides

    out: dict[str, object] = {}
    for key, value in settings.items():
        cls, name = _key_class(key, classes[0] if classes else "Car")
        base = _kitti_config(tracker, cls)
        cfg = apply_overrides(base, {name: value})
        (field_name,) = renamed_overrides(type(base), {name: value})
        out[key] = preset_json_value(get_setting(cfg, field_name))
    return out


def kitti_preset_settings(path: str | Path, tracker: str = "lmot3d") -> dict[str, object]:
    """The settings of a per-class KITTI preset file (``trackkit sweep --format kitti`` writes it;
    :func:`~trackkit.trackers.read_preset_file`) as ``--set``-style overrides for
    :func:`track_kitti_path` / ``trackkit batch``: ``{key | Class.key: value}``, every value checked
    against its class's KITTI preset config. Typed values (numbers, bools, null, ``"inf"``) and the
    string values of older files both load. Bad files raise :class:`InputError` naming the file and
    ``settings.KEY``; a base other than ``kitti`` (a 2D preset) is refused: each class starts from
    its KITTI preset."""
    from . import preset_file_value, read_preset_file
    from .base import apply_overrides

    spec = read_preset_file(path, tracker)
    if spec["base"] not in ("kitti", None):
        raise InputError(f"a KITTI run starts from each class's KITTI preset; base must be 'kitti', got "
                         f"{spec['base']!r}", path=path, field="base")
    out: dict[str, object] = {}
    for key, value in spec["settings"].items():
        where = f"settings.{key}"
        try:
            cls, name = _key_class(key, "Car")
            base = _kitti_config(tracker, cls)
            value = preset_file_value(base, name, value, path, where)
            apply_overrides(base, {name: value})
        except InputError as exc:
            if exc.path is not None:
                raise
            raise InputError(exc.message, path=path, field=where) from None
        out[key] = value
    return out


def track_kitti_detections(det_path: str | Path, out_path: str | Path, tracker: str = "lmot3d",
                           classes: Sequence[str] = ("Car", "Pedestrian", "Cyclist"),
                           settings: Mapping[str, str] | None = None, priors=None) -> int:
    """Track one multi-class detection file; write one result file. Returns the rows written.
    ``priors``: an :class:`~trackkit.priors.ObjectListStream` for the file (pctrack)."""
    table = read_pointrcnn(det_path)
    make = _factory(tracker, settings)
    merged: dict[int, list[Tracks]] = {f: [] for f in range(table.n_frames)}
    offset = 0
    for cls in classes:
        sel = table.classes == KITTI_CLASSES[cls]
        if not sel.any():
            continue
        tr = make(cls)
        frames = list(iter_kitti_detections(table.subset(sel), n_frames=table.n_frames))
        if priors is not None:
            if not hasattr(tr, "set_priors"):
                raise InputError(f"tracker {tracker!r} takes no priors (use pctrack)", field="--priors")
            tr.set_priors(priors, frames=[d for _, d in frames])
        top = 0
        for f, dets in frames:
            t = tr.update(dets)
            if len(t):
                top = max(top, int(t.ids.max()))
                t = Tracks(t.ids + offset, t.boxes, t.scores, t.classes, t.states, t.det_index, t.boxes3d,
                           t.velocities)
                merged[f].append(t)
        offset += top
    return write_kitti_results(out_path, [(f, _concat(ts)) for f, ts in merged.items() if ts])


def track_kitti_path(dets: str | Path, output: str | Path, tracker: str = "lmot3d",
                     classes: Sequence[str] = ("Car", "Pedestrian", "Cyclist"), seqs: Sequence[str] | None = None,
                     settings: Mapping[str, str] | None = None, progress: bool | None = None, batch: bool = False,
                     priors: str | Path | None = None) -> int:
    """CLI entry: see the module docstring. Logs one line per output file; returns 0. ``progress``:
    a bar over detection files (None: only on a terminal). ``batch``
    (KITTI roots only) tracks each class's sequences side by side: the same results, faster.
    ``priors``: a folder of object lists ``SEQ.csv`` / ``SEQ.json`` (sequence = detection file stem),
    all read (and validated) before anything is written."""
    if dets is None:
        raise InputError("a KITTI detection file, folder or root is required", field="dets")
    for c in classes:
        if c not in KITTI_CLASSES:
            raise InputError(f"unknown KITTI class {c!r}; choose from {', '.join(KITTI_CLASSES)}",
                             field="--classes")
    src, out = Path(dets), Path(output)
    if not src.exists():
        raise InputError("not found", path=src)
    is_root = src.is_dir() and any((src / f"pointrcnn_{c}").is_dir() for c in classes)
    if batch and not is_root:
        raise InputError("--batch needs a KITTI root (pointrcnn_<Class>/ folders)", path=src, field="--batch")
    if priors is not None and batch:
        raise InputError("--priors cannot be combined with --batch", field="--priors")
    if priors is not None:
        from ..priors.io import read_priors_root
    if src.is_file():
        dest = out / f"{src.stem}.txt" if out.is_dir() else out
        stream = None if priors is None else read_priors_root(priors, src.stem)
        n = track_kitti_detections(src, dest, tracker, classes, settings, stream)
        log.info("%s -> %s: %d track boxes", src, dest, n)
        return 0
    if is_root:
        present = [c for c in classes if (src / f"pointrcnn_{c}").is_dir()]
        run = track_kitti_root(_factory(tracker, settings), src, seqs, present, out, batch=batch, priors=priors)
        for seq, res in run.results.items():
            log.info("%s -> %s: %d track boxes", src / seq, out / (seq + ".txt"), sum(len(t) for _, t in res))
        return 0
    files = sorted(src.glob("*.txt"))
    if seqs is not None:
        files = [f for f in files if f.stem in set(seqs)]
    if not files:
        raise InputError("no detection files (*.txt) or pointrcnn_<Class>/ folders", path=src)
    streams = {f.stem: None if priors is None else read_priors_root(priors, f.stem) for f in files}
    for f in progress_bar(files, progress, total=len(files), desc="files", unit="file"):
        n = track_kitti_detections(f, out / f.name, tracker, classes, settings, streams[f.stem])
        log.info("%s -> %s: %d track boxes", f, out / f.name, n)
    return 0
