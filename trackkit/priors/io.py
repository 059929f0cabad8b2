"""Object-list files: a documented CSV layout and JSON (seed ``000_cfec5edbbe82154e.txt`` §III-A eq. 1).

Both formats hold the entries ``o = (p, s, yaw, v, class, sigma)`` of eq. 1 plus the list's
``stamp`` (frame it describes) and ``arrival`` (first frame it may be used, ``>= stamp``) and a
source object ``id`` (-1 if unknown). Boxes follow ``Detections.boxes3d`` (KITTI camera frame:
bottom centre ``x, y, z``, size ``l, w, h``, ``yaw`` = ``rotation_y``); velocities are metres per
frame in the ground plane; ``sigma`` is the stated position std in metres.

CSV (``.csv``), comma separated, **header line required**; columns in any order, each exactly once::

    stamp,arrival,id,class,x,y,z,l,w,h,yaw,vx,vz,sigma

* The velocity column names say the frame: ``vx,vz`` = camera frame (x-z ground plane),
  ``vx,vy`` = LiDAR frame (x-y ground plane).
* One row per object; rows of one list share ``(stamp, arrival)`` and are contiguous. Rows are
  ordered by ``stamp`` (non-decreasing), then ``arrival``; a new list starts when ``(stamp, arrival)``
  changes, so two lists with the same ``(stamp, arrival)`` are not representable (the writer refuses).
* ``class`` is a name of :data:`trackkit.priors.objects.PRIOR_CLASSES` (``Car``, ``Pedestrian``,
  ``Cyclist``, ``Van``, ...) or its integer id; the writer writes names.
* **Empty lists are representable**: a row with ``stamp`` and ``arrival`` filled and every other
  field empty (``5,5,,,,,,,,,,,,``) is a list with no objects. This matters: an empty list says
  "the source saw nothing at 5", while a stamp absent from the file means "no list at 5", and the
  consumer then keeps using (propagating) the previous list (:meth:`ObjectListStream.at`).
* Blank lines and lines starting with ``#`` (after the header too) are skipped.

JSON (``.json``)::

    {"frame": "camera",
     "lists": [{"stamp": 0, "arrival": 0,
                "objects": [{"id": 3, "class": "Car", "x": ..., "y": ..., "z": ..., "l": ..., "w": ...,
                             "h": ..., "yaw": ..., "vx": ..., "vz": ..., "sigma": ...}, ...]}, ...]}

with the same keys as the CSV columns (``vx, vy`` for ``"frame": "lidar"``); ``objects: []`` is an
empty list. The writer puts one object per line so error line numbers point at the object.

Parsing is strict and raises :class:`~trackkit.errors.InputError` rendered ``file:line: field: message``
for: a missing/unknown/duplicate header column, a wrong column count (truncated row), a non-number,
NaN/inf, an unknown class, a non-integer or negative ``stamp``/``arrival``/``id`` (< -1), ``stamp``
decreasing, ``arrival < stamp``, a size ``<= 0``, a negative ``sigma``. Writers are atomic (no partial
file on error) and write floats with ``repr`` so that ``write`` then ``read`` is exact
(:meth:`ObjectList.equals` with ``atol=0``). ``sigma_growth`` is not stored: it is a consumer's
propagation model, given to the readers.
"""
from __future__ import annotations

import bisect
import csv
import io
import itertools
import json
import json.scanner
import math
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from ..errors import InputError
from .objects import PRIOR_CLASS_NAMES, PRIOR_CLASSES, ObjectList, ObjectListStream, ground_axes

__all__ = ["CSV_COLUMNS", "read_object_lists", "read_priors_root", "write_object_lists"]

_BOX_KEYS = ("x", "y", "z", "l", "w", "h", "yaw")
_VEL_KEYS = {"camera": ("vx", "vz"), "lidar": ("vx", "vy")}
# column order the writer uses (camera frame); the reader takes any order
CSV_COLUMNS: tuple[str, ...] = ("stamp", "arrival", "id", "class", *_BOX_KEYS, "vx", "vz", "sigma")
_OBJECT_KEYS = {fr: ("id", "class", *_BOX_KEYS, *vel, "sigma") for fr, vel in _VEL_KEYS.items()}


# ---------------------------------------------------------------------------------------------- fields


def _parse_int(text: str, field: str, minimum: int, path, line) -> int:
    try:
        value = int(text.strip())
    except (TypeError, ValueError):
        raise InputError(f"expected an integer, got {text!r}", path=path, line=line, field=field) from None
    if value < minimum:
        raise InputError(f"expected an integer >= {minimum}, got {value}", path=path, line=line, field=field)
    return value


def _json_int(value, field: str, minimum: int, path, line) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"expected an integer, got {value!r}", path=path, line=line, field=field)
    if value < minimum:
        raise InputError(f"expected an integer >= {minimum}, got {value}", path=path, line=line, field=field)
    return value


def _parse_float(text, field: str, path, line, json_value: bool = False) -> float:
    """A finite float from CSV text or (``json_value``) a JSON number; JSON strings are refused."""
    if isinstance(text, bool) or text is None or (json_value and not isinstance(text, (int, float))):
        raise InputError(f"not a number: {text!r}", path=path, line=line, field=field)
    try:
        value = float(text.strip()) if isinstance(text, str) else float(text)
    except (TypeError, ValueError):
        raise InputError(f"not a number: {text!r}", path=path, line=line, field=field) from None
    if not math.isfinite(value):
        raise InputError(f"not finite: {text!r}", path=path, line=line, field=field)
    return value


def _parse_class(value, path, line) -> int:
    if isinstance(value, str):
        name = value.strip()
        if name in PRIOR_CLASSES:
            return PRIOR_CLASSES[name]
        try:
            value = int(name)
        except ValueError:
            raise InputError(f"unknown class {name!r}, expected one of {', '.join(PRIOR_CLASSES)} or an id",
                             path=path, line=line, field="class") from None
    if isinstance(value, bool) or not isinstance(value, int) or value not in PRIOR_CLASS_NAMES:
        raise InputError(f"unknown class {value!r}, expected one of {', '.join(PRIOR_CLASSES)} or an id",
                         path=path, line=line, field="class")
    return value


class _ListBuilder:
    """Accumulates rows of one (stamp, arrival) group, checking the order of groups."""

    def __init__(self, path: Path, frame: str) -> None:
        self.path, self.frame = path, frame
        self.lists: list[ObjectList] = []
        self.key: tuple[int, int] | None = None
        self.key_line = 0
        self.rows: list[tuple[int, int, list[float], list[float], float]] | None = None

    def start(self, stamp: int, arrival: int, line: int, marker: bool, distinct: bool = False) -> None:
        """Begin (or continue, unless ``distinct``) the list of ``(stamp, arrival)``, in file order."""
        if arrival < stamp:
            raise InputError(f"arrival {arrival} is before stamp {stamp}", path=self.path, line=line,
                             field="arrival")
        key = (stamp, arrival)
        if self.key is not None:
            if key < self.key:
                field = "stamp" if stamp < self.key[0] else "arrival"
                raise InputError(f"lists out of order: (stamp, arrival) {key} after {self.key} (line "
                                 f"{self.key_line}); stamps must be non-decreasing", path=self.path,
                                 line=line, field=field)
            if key == self.key and distinct:
                raise InputError(f"a second list with stamp {stamp} and arrival {arrival}", path=self.path,
                                 line=line, field="stamp")
            if key == self.key and (marker or self.rows is None):
                raise InputError(f"empty-list row and object rows (or two empty-list rows) for stamp "
                                 f"{stamp}, arrival {arrival}", path=self.path, line=line, field="id")
        if key != self.key:
            self.flush()
            self.key, self.key_line = key, line
            self.rows = None if marker else []

    def add(self, oid: int, cls: int, box: list[float], vel: list[float], sigma: float, line: int) -> None:
        for name, value in zip(("l", "w", "h"), box[3:6]):
            if value <= 0:
                raise InputError(f"size must be > 0, got {value!r}", path=self.path, line=line, field=name)
        if sigma < 0:
            raise InputError(f"sigma must be >= 0, got {sigma!r}", path=self.path, line=line, field="sigma")
        assert self.rows is not None
        self.rows.append((oid, cls, box, vel, sigma))

    def flush(self) -> None:
        if self.key is None:
            return
        stamp, arrival = self.key
        rows = self.rows or []
        if rows:
            ids, classes, boxes, vels, sigmas = zip(*rows)
            self.lists.append(ObjectList(stamp, arrival, np.array(boxes), np.array(vels), np.array(classes),
                                         np.array(sigmas), np.array(ids), self.frame))
        else:
            self.lists.append(ObjectList.empty(stamp, arrival, self.frame))
        self.key = None


# ---------------------------------------------------------------------------------------------------- CSV


def _read_csv(path: Path, text: str) -> tuple[list[ObjectList], str]:
    lines = [(no, raw) for no, raw in enumerate(text.splitlines(), start=1)
             if raw.strip() and not raw.lstrip().startswith("#")]
    if not lines:
        raise InputError("empty file: the header line is required", path=path, line=1, field="header")
    header_no, header_raw = lines[0]
    header = [h.strip() for h in next(csv.reader([header_raw]))]
    known = set(CSV_COLUMNS) | {"vy"}
    for h in header:
        if h not in known:
            hint = " (the first line must be the header)" if h.replace(".", "").lstrip("-").isdigit() else ""
            raise InputError(f"unknown column {h!r}{hint}; expected {','.join(CSV_COLUMNS)}", path=path,
                             line=header_no, field="header")
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise InputError(f"column {dup!r} appears twice", path=path, line=header_no, field="header")
    frames = [fr for fr, (_, v) in _VEL_KEYS.items() if v in header]
    if len(frames) != 1:
        raise InputError("need exactly one of the velocity columns vz (camera frame) or vy (lidar frame)",
                         path=path, line=header_no, field="header")
    frame = frames[0]
    need = ("stamp", "arrival", *_OBJECT_KEYS[frame])
    missing = [c for c in need if c not in header]
    if missing:
        raise InputError(f"missing column(s) {', '.join(missing)}", path=path, line=header_no, field="header")
    col = {name: header.index(name) for name in need}
    box_cols = [col[k] for k in _BOX_KEYS]
    vel_keys = _VEL_KEYS[frame]
    builder = _ListBuilder(path, frame)
    for no, raw in lines[1:]:
        tok = next(csv.reader([raw]))
        if len(tok) != len(header):
            field = header[len(tok)] if len(tok) < len(header) else header[-1]
            raise InputError(f"expected {len(header)} comma-separated fields, got {len(tok)}", path=path,
                             line=no, field=field)
        stamp = _parse_int(tok[col["stamp"]], "stamp", 0, path, no)
        arrival = _parse_int(tok[col["arrival"]], "arrival", 0, path, no)
        rest = [tok[col[k]].strip() for k in _OBJECT_KEYS[frame]]
        marker = not any(rest)
        builder.start(stamp, arrival, no, marker)
        if marker:
            continue
        oid = _parse_int(tok[col["id"]], "id", -1, path, no)
        cls = _parse_class(tok[col["class"]], path, no)
        box = [_parse_float(tok[c], k, path, no) for c, k in zip(box_cols, _BOX_KEYS)]
        vel = [_parse_float(tok[col[k]], k, path, no) for k in vel_keys]
        sigma = _parse_float(tok[col["sigma"]], "sigma", path, no)
        builder.add(oid, cls, box, vel, sigma, no)
    builder.flush()
    return builder.lists, frame


def _csv_text(lists: list[ObjectList], frame: str) -> str:
    columns = ("stamp", "arrival", *_OBJECT_KEYS[frame])
    out = io.StringIO()
    out.write(",".join(columns) + "\n")
    empty_tail = "," * (len(columns) - 2)
    for lst in lists:
        if not len(lst):
            out.write(f"{lst.stamp},{lst.arrival}{empty_tail}\n")
            continue
        for k in range(len(lst)):
            nums = [*lst.boxes3d[k].tolist(), *lst.velocities[k].tolist(), float(lst.sigma[k])]
            out.write(f"{lst.stamp},{lst.arrival},{int(lst.ids[k])},{_class_name(int(lst.classes[k]))},"
                      + ",".join(repr(v) for v in nums) + "\n")
    return out.getvalue()


def _class_name(cls: int) -> str:
    if cls not in PRIOR_CLASS_NAMES:
        raise InputError(f"class id {cls} has no name in PRIOR_CLASSES", field="class")
    return PRIOR_CLASS_NAMES[cls]


# --------------------------------------------------------------------------------------------------- JSON


class _Located(dict):
    """A JSON object that remembers the character offset where it started."""

    pos: int = 0


def _located_decoder() -> json.JSONDecoder:
    """A decoder whose objects carry their start offset (pure-Python scanner with a wrapped parse_object)."""
    dec = json.JSONDecoder(parse_constant=lambda name: float("nan"))
    plain = dec.parse_object

    def parse_object(s_and_end, *args):
        obj, end = plain(s_and_end, *args)
        located = _Located(obj)
        located.pos = s_and_end[1] - 1
        return located, end

    dec.parse_object = parse_object
    dec.scan_once = json.scanner.py_make_scanner(dec)
    return dec


def _read_json(path: Path, text: str) -> tuple[list[ObjectList], str]:
    newlines = [i for i, ch in enumerate(text) if ch == "\n"]

    def line_of(obj) -> int | None:
        return bisect.bisect_left(newlines, obj.pos) + 1 if isinstance(obj, _Located) else None

    try:
        doc = _located_decoder().decode(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"invalid JSON: {exc.msg} (column {exc.colno})", path=path, line=exc.lineno,
                         field="json") from None
    if not isinstance(doc, dict):
        raise InputError("expected an object with 'frame' and 'lists'", path=path, line=1, field="json")
    top = line_of(doc)
    unknown = set(doc) - {"frame", "lists"}
    if unknown:
        raise InputError(f"unknown key(s) {sorted(unknown)}", path=path, line=top, field="json")
    frame = doc.get("frame")
    if frame not in _VEL_KEYS:
        raise InputError(f"expected 'camera' or 'lidar', got {frame!r}", path=path, line=top, field="frame")
    raw_lists = doc.get("lists")
    if not isinstance(raw_lists, list):
        raise InputError("expected a list of object lists", path=path, line=top, field="lists")
    obj_keys = set(_OBJECT_KEYS[frame])
    builder = _ListBuilder(path, frame)
    for entry in raw_lists:
        ln = line_of(entry) or top
        if not isinstance(entry, dict):
            raise InputError(f"expected an object, got {entry!r}", path=path, line=ln, field="lists")
        for key in ("stamp", "arrival", "objects"):
            if key not in entry:
                raise InputError(f"missing key {key!r}", path=path, line=ln, field=key)
        extra = sorted(set(entry) - {"stamp", "arrival", "objects"})
        if extra:
            raise InputError(f"unknown key(s) {extra}", path=path, line=ln, field="lists")
        stamp = _json_int(entry["stamp"], "stamp", 0, path, ln)
        arrival = _json_int(entry["arrival"], "arrival", 0, path, ln)
        objects = entry["objects"]
        if not isinstance(objects, list):
            raise InputError("expected a list of objects", path=path, line=ln, field="objects")
        builder.start(stamp, arrival, ln, marker=not objects, distinct=True)
        for obj in objects:
            oln = line_of(obj) or ln
            if not isinstance(obj, dict):
                raise InputError(f"expected an object, got {obj!r}", path=path, line=oln, field="objects")
            missing = [k for k in _OBJECT_KEYS[frame] if k not in obj]
            if missing:
                raise InputError(f"missing key(s) {', '.join(missing)}", path=path, line=oln,
                                 field=missing[0])
            if set(obj) - obj_keys:
                extra = sorted(set(obj) - obj_keys)
                raise InputError(f"unknown key(s) {extra}", path=path, line=oln, field=extra[0])
            oid = _json_int(obj["id"], "id", -1, path, oln)
            cls = _parse_class(obj["class"], path, oln)
            box = [_parse_float(obj[k], k, path, oln, json_value=True) for k in _BOX_KEYS]
            vel = [_parse_float(obj[k], k, path, oln, json_value=True) for k in _VEL_KEYS[frame]]
            sigma = _parse_float(obj["sigma"], "sigma", path, oln, json_value=True)
            builder.add(oid, cls, box, vel, sigma, oln)
    builder.flush()
    return builder.lists, frame


def _json_text(lists: list[ObjectList], frame: str) -> str:
    vel_keys = _VEL_KEYS[frame]
    parts = [f'{{"frame": {json.dumps(frame)},\n "lists": [']
    for j, lst in enumerate(lists):
        head = f'  {{"stamp": {lst.stamp}, "arrival": {lst.arrival}, "objects": ['
        rows = []
        for k in range(len(lst)):
            obj = {"id": int(lst.ids[k]), "class": _class_name(int(lst.classes[k]))}
            obj.update(zip(_BOX_KEYS, lst.boxes3d[k].tolist()))
            obj.update(zip(vel_keys, lst.velocities[k].tolist()))
            obj["sigma"] = float(lst.sigma[k])
            rows.append("   " + json.dumps(obj, allow_nan=False))
        body = ("\n" + ",\n".join(rows) + "\n  ") if rows else ""
        parts.append(("\n" if j == 0 else ",\n") + head + body + "]}")
    parts.append("\n]}\n")
    return "".join(parts)


# ------------------------------------------------------------------------------------------------- public


def _format_of(path: Path, fmt: str | None) -> str:
    fmt = fmt or path.suffix.lower().lstrip(".")
    if fmt not in ("csv", "json"):
        raise InputError(f"unknown object-list format {fmt!r}: use a .csv or .json file", path=path,
                         field="format")
    return fmt


def read_object_lists(path: str | Path, sigma_growth: float = 0.0,
                      fmt: str | None = None) -> ObjectListStream:
    """Read an object-list file (format by extension, ``.csv`` or ``.json``, or ``fmt``) into a stream.

    ``sigma_growth`` (metres of std per frame of propagation) is set on every list read.
    """
    path = Path(path)
    fmt = _format_of(path, fmt)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("file not found", path=path) from None
    except UnicodeDecodeError as exc:
        raise InputError(f"not a text file ({exc.reason})", path=path) from None
    lists, frame = (_read_csv if fmt == "csv" else _read_json)(path, text)
    if sigma_growth:
        lists = [ObjectList(x.stamp, x.arrival, x.boxes3d, x.velocities, x.classes, x.sigma, x.ids, x.frame,
                            sigma_growth) for x in lists]
    return ObjectListStream(lists, frame=frame)


def write_object_lists(path: str | Path, stream: ObjectListStream | list[ObjectList],
                       fmt: str | None = None) -> int:
    """Write lists atomically as CSV or JSON (by extension or ``fmt``); returns the number of objects.

    Lists are written ordered by ``(stamp, arrival)``; two lists with the same ``(stamp, arrival)``
    are refused (the files cannot tell them apart). Nothing is written on error.
    """
    path = Path(path)
    fmt = _format_of(path, fmt)
    if not isinstance(stream, ObjectListStream):
        stream = ObjectListStream(stream)
    ground_axes(stream.frame)
    lists = sorted(stream, key=lambda x: (x.stamp, x.arrival))
    for a, b in itertools.pairwise(lists):
        if (a.stamp, a.arrival) == (b.stamp, b.arrival):
            raise InputError(f"two lists with stamp {a.stamp} and arrival {a.arrival}", path=path,
                             field="stamp")
    text = (_csv_text if fmt == "csv" else _json_text)(lists, stream.frame)
    with atomic_write(path) as fh:
        fh.write(text)
    return sum(len(x) for x in lists)


def read_priors_root(root: str | Path, seq: str, sigma_growth: float = 0.0) -> ObjectListStream:
    """The object lists of sequence ``seq`` under a priors folder: ``root/SEQ.csv`` or ``root/SEQ.json``."""
    root = Path(root)
    found = [p for p in (root / f"{seq}.csv", root / f"{seq}.json") if p.is_file()]
    if not found:
        where = "folder not found" if not root.is_dir() else f"no object-list file {seq}.csv or {seq}.json"
        raise InputError(f"{where} for sequence {seq}", path=root, field="priors")
    if len(found) > 1:
        raise InputError(f"both {seq}.csv and {seq}.json exist; keep one", path=root, field="priors")
    return read_object_lists(found[0], sigma_growth=sigma_growth)
