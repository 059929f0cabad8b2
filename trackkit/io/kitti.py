"""KITTI tracking files: ``label_02`` ground truth, PointRCNN detections, tracking results.

Formats (frames are 0-based ints as in KITTI; 3D boxes in the KITTI camera frame, see
:mod:`trackkit.geometry.boxes3d`)::

    label / result (space separated):
        frame track_id type truncated occluded alpha x1 y1 x2 y2 h w l x y z rotation_y [score]
    PointRCNN detections as shipped by AB3DMOT (comma separated):
        frame, type(1=Pedestrian 2=Car 3=Cyclist), x1, y1, x2, y2, score, h, w, l, x, y, z, rot_y, alpha

Everything is loaded into a :class:`KittiTable` (struct of arrays; ``boxes3d`` is the toolkit's
``x, y, z, l, w, h, yaw``). Parsing is strict: a wrong field count, non-numeric text, NaN/inf,
a negative or non-integer frame, a non-integer id, or a negative size (except on ``DontCare``
rows, which KITTI fills with -1000) raises :class:`~trackkit.errors.InputError` as
``file:line: field: message``. Blank lines and ``#`` comments are skipped. Results are written
atomically.
"""
from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from ..core import Detections, Tracks
from ..errors import InputError
from ..geometry.boxes3d import wrap_angle
from .limits import check_frame_numbers

__all__ = [
    "KITTI_CLASSES",
    "KITTI_CLASS_NAMES",
    "KittiTable",
    "alpha_from_box",
    "iter_kitti_detections",
    "kitti_sequences",
    "label_path",
    "pointrcnn_path",
    "read_kitti_detections",
    "read_kitti_labels",
    "read_kitti_results",
    "read_pointrcnn",
    "write_kitti_results",
]

# class ids used by the PointRCNN files (and as Detections.classes for KITTI data)
KITTI_CLASSES: dict[str, int] = {"Pedestrian": 1, "Car": 2, "Cyclist": 3}
KITTI_CLASS_NAMES: dict[int, str] = {v: k for k, v in KITTI_CLASSES.items()}

_LABEL_FIELDS = ("frame", "track_id", "type", "truncated", "occluded", "alpha", "x1", "y1", "x2", "y2",
                 "h", "w", "l", "x", "y", "z", "rotation_y", "score")
_DET_FIELDS = ("frame", "type", "x1", "y1", "x2", "y2", "score", "h", "w", "l", "x", "y", "z",
               "rotation_y", "alpha")


@dataclass(frozen=True)
class KittiTable:
    """A KITTI label / result / detection file as arrays, one row per data row of the file.

    ``types`` holds the class names (``DontCare`` included), ``classes`` the ids of
    :data:`KITTI_CLASSES` (0 for other types); ``ids`` is -1 for detections and DontCare;
    ``scores`` is NaN for labels without a score column; ``lines`` are 1-based file lines and
    ``rows`` 0-based data-row numbers (the detection ``index``).
    """

    frames: np.ndarray
    ids: np.ndarray
    types: np.ndarray
    classes: np.ndarray
    truncated: np.ndarray
    occluded: np.ndarray
    alpha: np.ndarray
    boxes2d: np.ndarray
    boxes3d: np.ndarray
    scores: np.ndarray
    lines: np.ndarray
    rows: np.ndarray
    path: str | None = None

    def __len__(self) -> int:
        return int(self.frames.shape[0])

    def subset(self, sel) -> KittiTable:
        return KittiTable(self.frames[sel], self.ids[sel], self.types[sel], self.classes[sel],
                          self.truncated[sel], self.occluded[sel], self.alpha[sel], self.boxes2d[sel],
                          self.boxes3d[sel], self.scores[sel], self.lines[sel], self.rows[sel], self.path)

    def of_type(self, *names: str) -> KittiTable:
        return self.subset(np.isin(self.types, names))

    @property
    def n_frames(self) -> int:
        """``max frame + 1`` (0 for an empty file)."""
        return int(self.frames.max()) + 1 if len(self) else 0

    def by_frame(self) -> dict[int, KittiTable]:
        if not len(self):
            return {}
        order = np.argsort(self.frames, kind="stable")
        t = self.subset(order)
        cuts = np.flatnonzero(np.diff(t.frames)) + 1
        starts = np.concatenate([[0], cuts])
        ends = np.concatenate([cuts, [len(t)]])
        return {int(t.frames[s]): t.subset(slice(s, e)) for s, e in zip(starts, ends)}

    def detections(self, has_2d: bool = True) -> Detections:
        return Detections(self.boxes2d, self.scores, self.classes, boxes3d=self.boxes3d, index=self.rows,
                          has_2d=has_2d, validate=False)


def _tokenize(path: Path, sep: str | None):
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError("file not found", path=path) from None
    except UnicodeDecodeError as exc:
        raise InputError(f"not a text file ({exc.reason})", path=path) from None
    lines, toks = [], []
    for no, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        parts = s.split(sep) if sep else s.split()
        if sep:
            parts = [p.strip() for p in parts]
        lines.append(no)
        toks.append(parts)
    return lines, toks


def _numeric(path: Path, lines, toks, cols, names) -> np.ndarray:
    """Float array of the given token columns; on failure name the first bad line and field."""
    if not toks:
        return np.zeros((0, len(cols)))
    try:
        arr = np.array([[t[c] for c in cols] for t in toks], dtype=np.float64)
    except ValueError:
        arr = None
    if arr is not None and np.isfinite(arr).all():
        return arr
    for ln, t in zip(lines, toks):
        for c in cols:
            try:
                v = float(t[c])
            except ValueError:
                raise InputError(f"not a number: {t[c]!r}", path=path, line=ln, field=names[c]) from None
            if not np.isfinite(v):
                raise InputError(f"not finite: {t[c]!r}", path=path, line=ln, field=names[c])
    raise AssertionError("unreachable")  # pragma: no cover


def _integer(path: Path, lines, values: np.ndarray, field: str, min_value: int) -> np.ndarray:
    bad = (values != np.round(values)) | (values < min_value)
    if bad.any():
        k = int(np.nonzero(bad)[0][0])
        raise InputError(f"expected an integer >= {min_value}, got {values[k]:g}", path=path, line=lines[k],
                         field=field)
    return values.astype(np.int64)


def _check_sizes(path: Path, lines, hwl: np.ndarray, care: np.ndarray) -> None:
    bad = (hwl < 0).any(axis=1) & care
    if bad.any():
        k = int(np.nonzero(bad)[0][0])
        col = ("h", "w", "l")[int(np.nonzero(hwl[k] < 0)[0][0])]
        raise InputError(f"negative size {hwl[k].tolist()}", path=path, line=lines[k], field=col)


def _boxes3d(hwl: np.ndarray, xyz: np.ndarray, ry: np.ndarray) -> np.ndarray:
    # file order h, w, l -> toolkit order l, w, h
    return np.column_stack([xyz, hwl[:, 2], hwl[:, 1], hwl[:, 0], ry])


def _read_label_like(path: str | Path, need_score: bool) -> KittiTable:
    path = Path(path)
    lines, toks = _tokenize(path, None)
    counts = np.array([len(t) for t in toks], dtype=np.int64)
    allowed = (18,) if need_score else (17, 18)
    bad = ~np.isin(counts, allowed)
    if bad.any():
        k = int(np.nonzero(bad)[0][0])
        missing = _LABEL_FIELDS[counts[k]] if counts[k] < 17 else "score"
        raise InputError(f"expected {' or '.join(map(str, allowed))} fields, got {counts[k]}",
                         path=path, line=lines[k], field=missing)
    num_cols = [0, 1] + list(range(3, 17))
    arr = _numeric(path, lines, toks, num_cols, _LABEL_FIELDS)
    n = len(toks)
    scores = np.full(n, np.nan)
    has_score = counts == 18
    if has_score.any():
        sc = _numeric(path, [ln for ln, h in zip(lines, has_score) if h],
                      [t for t, h in zip(toks, has_score) if h], [17], _LABEL_FIELDS)
        scores[has_score] = sc[:, 0]
    frames = _integer(path, lines, arr[:, 0], "frame", 0)
    ids = _integer(path, lines, arr[:, 1], "track_id", -1)
    types = np.array([t[2] for t in toks], dtype=object) if n else np.zeros(0, dtype=object)
    care = types != "DontCare"
    _check_sizes(path, lines, arr[:, 9:12], care)
    x1y1x2y2 = arr[:, 5:9]
    flipped = ((x1y1x2y2[:, 2] < x1y1x2y2[:, 0]) | (x1y1x2y2[:, 3] < x1y1x2y2[:, 1])) & care
    if flipped.any():
        k = int(np.nonzero(flipped)[0][0])
        raise InputError(f"x2 < x1 or y2 < y1: {x1y1x2y2[k].tolist()}", path=path, line=lines[k], field="x2")
    classes = np.array([KITTI_CLASSES.get(t, 0) for t in types], dtype=np.int64)
    check_frame_numbers(frames, lines, path)
    return KittiTable(frames, ids, types, classes, arr[:, 2], _integer(path, lines, arr[:, 3], "occluded", -1),
                      arr[:, 4], x1y1x2y2.copy(), _boxes3d(arr[:, 9:12], arr[:, 12:15], arr[:, 15]),
                      scores, np.asarray(lines, dtype=np.int64), np.arange(n, dtype=np.int64), str(path))


def read_kitti_labels(path: str | Path) -> KittiTable:
    """A KITTI tracking ``label_02`` file (17 fields; an 18th score column is accepted)."""
    return _read_label_like(path, need_score=False)


def read_kitti_results(path: str | Path) -> KittiTable:
    """A KITTI tracking result file: the label fields plus a score (18 fields)."""
    return _read_label_like(path, need_score=True)


def read_pointrcnn(path: str | Path, type_names: Mapping[int, str] | None = None) -> KittiTable:
    """A PointRCNN (AB3DMOT) or nuScenes-style CenterPoint detection file, comma separated.

    ``type_names`` maps the numeric type column to names (default :data:`KITTI_CLASS_NAMES`;
    unknown codes are named ``"class<k>"``). ``classes`` keeps the numeric code.
    """
    path = Path(path)
    names = KITTI_CLASS_NAMES if type_names is None else type_names
    lines, toks = _tokenize(path, ",")
    counts = np.array([len(t) for t in toks], dtype=np.int64)
    bad = counts != 15
    if bad.any():
        k = int(np.nonzero(bad)[0][0])
        field = _DET_FIELDS[counts[k]] if counts[k] < 15 else "alpha"
        raise InputError(f"expected 15 comma-separated fields, got {counts[k]}", path=path, line=lines[k],
                         field=field)
    arr = _numeric(path, lines, toks, list(range(15)), _DET_FIELDS)
    n = arr.shape[0]
    frames = _integer(path, lines, arr[:, 0], "frame", 0)
    check_frame_numbers(frames, lines, path)
    codes = _integer(path, lines, arr[:, 1], "type", 0)
    _check_sizes(path, lines, arr[:, 7:10], np.ones(n, dtype=bool))
    b2 = arr[:, 2:6].copy()
    has2d = ~(b2 == -1).all(axis=1)
    flipped = has2d & ((b2[:, 2] < b2[:, 0]) | (b2[:, 3] < b2[:, 1]))
    if flipped.any():
        k = int(np.nonzero(flipped)[0][0])
        raise InputError(f"x2 < x1 or y2 < y1: {b2[k].tolist()}", path=path, line=lines[k], field="x2")
    b2[~has2d] = 0.0
    types = np.array([names.get(int(c), f"class{int(c)}") for c in codes], dtype=object)
    return KittiTable(frames, np.full(n, -1, dtype=np.int64), types, codes, np.zeros(n),
                      np.zeros(n, dtype=np.int64), arr[:, 14], b2, _boxes3d(arr[:, 7:10], arr[:, 10:13], arr[:, 13]),
                      arr[:, 6], np.asarray(lines, dtype=np.int64), np.arange(n, dtype=np.int64), str(path))


read_kitti_detections = read_pointrcnn


def iter_kitti_detections(table: KittiTable | str | Path, n_frames: int | None = None,
                          has_2d: bool | None = None) -> Iterator[tuple[int, Detections]]:
    """``(frame, Detections)`` for every frame ``0 .. n_frames - 1`` (empty frames included).

    ``Detections.index`` is the 0-based data row in the file; ``boxes`` the 2D image box
    (zeros and ``has_2d=False`` for sources without one), ``boxes3d`` the camera-frame box.
    """
    if not isinstance(table, KittiTable):
        table = read_pointrcnn(table)
    if has_2d is None:
        has_2d = bool(len(table) == 0 or (table.boxes2d != 0).any())
    total = table.n_frames if n_frames is None else int(n_frames)
    order = np.argsort(table.frames, kind="stable")
    frames = table.frames[order]
    bounds = np.searchsorted(frames, np.arange(total + 1), side="left")
    empty = Detections.empty(with_3d=True)
    for f in range(total):
        s, e = bounds[f], bounds[f + 1]
        if s == e:
            yield f, empty
            continue
        rows = order[s:e]
        yield f, Detections(table.boxes2d[rows], table.scores[rows], table.classes[rows],
                            boxes3d=table.boxes3d[rows], index=table.rows[rows], has_2d=has_2d,
                            validate=False)


def alpha_from_box(boxes3d: np.ndarray) -> np.ndarray:
    """KITTI observation angle ``alpha = rotation_y - atan2(x, z)`` (camera frame), wrapped."""
    return wrap_angle(boxes3d[:, 6] - np.arctan2(boxes3d[:, 0], boxes3d[:, 2]))


def write_kitti_results(path: str | Path, frames_and_tracks: Iterable[tuple[int, Tracks]] | KittiTable,
                        class_names: Mapping[int, str] | None = None) -> int:
    """Write tracks in the KITTI tracking result format (18 fields, score last), atomically.

    Accepts ``(frame, Tracks)`` pairs (``Tracks.boxes3d`` required, ``boxes`` the 2D box) or a
    :class:`KittiTable`. Returns the number of rows written.
    """
    names = KITTI_CLASS_NAMES if class_names is None else class_names
    if isinstance(frames_and_tracks, KittiTable):
        t = frames_and_tracks
        chunks = [(t.frames, t.ids, t.types, t.alpha, t.boxes2d, t.boxes3d,
                   np.where(np.isnan(t.scores), 1.0, t.scores))]
    else:
        chunks = []
        for frame, tr in frames_and_tracks:
            if len(tr) == 0:
                continue
            if tr.boxes3d is None:
                raise InputError("tracks have no 3D boxes", field="boxes3d")
            types = np.array([names.get(int(c), f"class{int(c)}") for c in tr.classes], dtype=object)
            chunks.append((np.full(len(tr), int(frame)), tr.ids, types, alpha_from_box(tr.boxes3d),
                           tr.boxes, tr.boxes3d, tr.scores))
    n = 0
    with atomic_write(path) as fh:
        for frames, ids, types, alpha, b2, b3, scores in chunks:
            for k in range(len(frames)):
                x, y, z, ll, w, h, ry = b3[k]
                fh.write(f"{int(frames[k])} {int(ids[k])} {types[k]} 0 0 {alpha[k]:.6f} "
                         f"{b2[k, 0]:.4f} {b2[k, 1]:.4f} {b2[k, 2]:.4f} {b2[k, 3]:.4f} "
                         f"{h:.6f} {w:.6f} {ll:.6f} {x:.6f} {y:.6f} {z:.6f} {ry:.6f} {scores[k]:.6f}\n")
                n += 1
    return n


def kitti_sequences(root: str | Path) -> list[str]:
    """Sequence names under a KITTI-style root (``label/NNNN.txt`` or ``pointrcnn_<Class>/NNNN.txt``)."""
    root = Path(root)
    names: set[str] = set()
    for sub in [root / "label", *sorted(root.glob("pointrcnn_*"))]:
        if sub.is_dir():
            names.update(p.stem for p in sub.glob("*.txt"))
    return sorted(names)


def pointrcnn_path(root: str | Path, cls: str, seq: str) -> Path:
    return Path(root) / f"pointrcnn_{cls}" / f"{seq}.txt"


def label_path(root: str | Path, seq: str) -> Path:
    return Path(root) / "label" / f"{seq}.txt"
