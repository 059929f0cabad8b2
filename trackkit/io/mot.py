"""MOTChallenge detection / ground-truth / result files: strict readers, atomic writers.

Format (comma separated, 1-based frames, pixels, top-left corner + size)::

    det:    frame, -1, x, y, w, h, score, [x3d, y3d, z3d]
    gt:     frame, id, x, y, w, h, flag, [class, visibility]   (MOT15: flag, x3d, y3d, z3d)
    result: frame, id, x, y, w, h, score, [...]

Parsing is strict: every problem raises :class:`~trackkit.errors.InputError` naming
``file:line: field``. Accepted on purpose (documented and tested): blank lines and ``#``
comments are skipped; fields may be separated by commas (optionally with spaces) or by
whitespace; rows need not be sorted by frame (they are sorted stably, the ``index`` of each
detection keeps its 0-based data-row number); zero-size boxes are kept. Rejected: too few fields
(truncated lines), non-numeric text, NaN/inf, negative width or height, non-integer or
negative frame numbers and ids.
"""
from __future__ import annotations

import configparser
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from ..core import Detections, Tracks
from ..errors import InputError
from .limits import check_frame_numbers

KINDS = ("det", "gt", "result")
_FIELDS = ("frame", "id", "x", "y", "w", "h", "score", "col8", "col9", "col10")
_NAMES = {"det": _FIELDS, "result": _FIELDS,
          "gt": ("frame", "id", "x", "y", "w", "h", "flag", "class", "visibility", "col10")}


@dataclass(frozen=True)
class MotTable:
    """A whole MOT file as arrays (one row per file data row, sorted stably by frame).

    ``scores`` is column 7 (det/result score, gt flag); ``classes`` column 8 and ``visibility``
    column 9 (-1 where absent); ``lines`` the 1-based line numbers in ``path``; ``rows`` the
    0-based data-row numbers (the detection ``index``).
    """

    frames: np.ndarray
    ids: np.ndarray
    boxes: np.ndarray
    scores: np.ndarray
    classes: np.ndarray
    visibility: np.ndarray
    lines: np.ndarray
    rows: np.ndarray
    path: str | None = None

    def __len__(self) -> int:
        return int(self.frames.shape[0])

    def subset(self, sel) -> MotTable:
        return MotTable(self.frames[sel], self.ids[sel], self.boxes[sel], self.scores[sel],
                        self.classes[sel], self.visibility[sel], self.lines[sel], self.rows[sel], self.path)

    @property
    def frame_range(self) -> tuple[int, int]:
        if not len(self):
            return (1, 0)
        return int(self.frames.min()), int(self.frames.max())

    def by_frame(self) -> dict[int, MotTable]:
        """Split into per-frame tables (frames without rows are absent)."""
        if not len(self):
            return {}
        cuts = np.flatnonzero(np.diff(self.frames)) + 1
        starts = np.concatenate([[0], cuts])
        ends = np.concatenate([cuts, [len(self)]])
        return {int(self.frames[s]): self.subset(slice(s, e)) for s, e in zip(starts, ends)}

    def detections(self) -> Detections:
        return Detections(self.boxes, self.scores, np.maximum(self.classes, 0), index=self.rows,
                          validate=False)

    @classmethod
    def from_rows(cls, frames, ids, boxes, scores, classes=None, path=None) -> MotTable:
        n = len(frames)
        frames = np.asarray(frames, dtype=np.int64)
        order = np.argsort(frames, kind="stable")
        classes = np.full(n, -1, dtype=np.int64) if classes is None else np.asarray(classes, np.int64)
        return cls(frames[order], np.asarray(ids, np.int64)[order],
                   np.asarray(boxes, np.float64).reshape(-1, 4)[order], np.asarray(scores, np.float64)[order],
                   classes[order], np.full(n, -1.0), np.arange(1, n + 1)[order], np.arange(n)[order], path)


def _split(line: str) -> list[str]:
    if "," in line:
        return [p.strip() for p in line.split(",")]
    return line.split()


_FAST_BLOCK = 65536


def _parse_fast(text: str, kind: str, min_fields: int):
    """Vectorized parse of a regular comma-separated file (the common case), or ``None``.

    Only taken when every line is a data line with the same number of comma-separated numeric
    fields and every row passes the strict checks; anything else (comments, blank lines, ragged
    rows, bad values) returns ``None`` so the strict line-by-line parser reports the exact
    ``file:line: field`` error. Produces the same ``(n, 10)`` array and line numbers.
    """
    rows = text.splitlines()
    if not rows or "," not in rows[0]:
        return None
    n_fields = rows[0].count(",") + 1
    if n_fields < min_fields or any(r.count(",") != n_fields - 1 for r in rows):
        return None
    blocks = []
    for start in range(0, len(rows), _FAST_BLOCK):  # in blocks: the split strings of a whole file are large
        part = rows[start:start + _FAST_BLOCK]
        try:
            flat = np.array(",".join(part).split(","), dtype=np.float64)
        except ValueError:
            return None
        blocks.append(flat.reshape(len(part), n_fields)[:, :10])
    vals = np.concatenate(blocks)
    if not np.isfinite(vals).all():
        return None
    frame, ident, w, h = vals[:, 0], vals[:, 1], vals[:, 4], vals[:, 5]
    if ((frame != np.trunc(frame)) | (frame < 0) | (ident != np.trunc(ident)) | (w < 0) | (h < 0)).any():
        return None
    if kind != "det" and (ident < 0).any():
        return None
    arr = np.full((len(rows), 10), -1.0)
    arr[:, :vals.shape[1]] = vals
    if n_fields < 7:
        arr[:, 6] = 1.0  # results without a score column count as confident
    return arr, np.arange(1, len(rows) + 1, dtype=np.int64)


def _parse(path: Path, kind: str) -> MotTable:
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}")
    names = _NAMES[kind]
    min_fields = 7 if kind == "det" else 6
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"not a text file ({exc.reason})", path=path) from None
    values: list[list[float]] = []
    lines: list[int] = []
    fast = _parse_fast(text, kind, min_fields)
    for lineno, raw in enumerate(text.splitlines() if fast is None else (), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = _split(line)
        if parts and parts[-1] == "":  # trailing comma
            parts.pop()
        if len(parts) < min_fields:
            missing = names[len(parts)] if len(parts) < len(names) else "?"
            raise InputError(f"expected at least {min_fields} fields, got {len(parts)} "
                             f"(truncated line?)", path=path, line=lineno, field=missing)
        row = []
        for i, part in enumerate(parts[:10]):
            name = names[i] if i < len(names) else f"col{i + 1}"
            try:
                v = float(part)
            except ValueError:
                raise InputError(f"not a number: {part!r}", path=path, line=lineno, field=name) from None
            if not np.isfinite(v):
                raise InputError(f"non-finite value {part!r}", path=path, line=lineno, field=name)
            row.append(v)
        frame, ident, _, _, w, h = row[:6]
        if frame != int(frame) or frame < 0:
            raise InputError(f"frame must be a non-negative integer, got {parts[0]!r}", path=path,
                             line=lineno, field="frame")
        if ident != int(ident) or (kind != "det" and ident < 0):
            raise InputError(f"id must be an integer{'' if kind == 'det' else ' >= 0'}, got {parts[1]!r}",
                             path=path, line=lineno, field="id")
        if w < 0:
            raise InputError(f"negative width {parts[4]}", path=path, line=lineno, field="w")
        if h < 0:
            raise InputError(f"negative height {parts[5]}", path=path, line=lineno, field="h")
        row += [-1.0] * (10 - len(row))
        if len(parts) < 7:
            row[6] = 1.0  # results without a score column count as confident
        values.append(row)
        lines.append(lineno)
    arr = np.asarray(values, dtype=np.float64).reshape(-1, 10) if fast is None else fast[0]
    lines = lines if fast is None else fast[1]
    n = arr.shape[0]
    check_frame_numbers(arr[:, 0], lines, path)
    order = np.argsort(arr[:, 0], kind="stable")
    arr = arr[order]
    boxes = arr[:, 2:6].copy()
    boxes[:, 2:] += boxes[:, :2]
    return MotTable(frames=arr[:, 0].astype(np.int64), ids=arr[:, 1].astype(np.int64), boxes=boxes,
                    scores=arr[:, 6].copy(), classes=arr[:, 7].astype(np.int64),
                    visibility=arr[:, 8].copy(), lines=np.asarray(lines, dtype=np.int64).reshape(-1)[order],
                    rows=np.arange(n, dtype=np.int64)[order], path=str(path))


def mot_table(rows, kind: str = "result", name: str = "<array>") -> MotTable:
    """A :class:`MotTable` from an in-memory ``(N, 6..10)`` array of MOT rows (as in the files).

    The same checks as the file reader; errors name ``name`` and the 1-based row as the line.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}")
    arr = np.asarray(rows, dtype=np.float64)
    if arr.size == 0:
        arr = arr.reshape(0, 10)
    names = _NAMES[kind]
    min_fields = 7 if kind == "det" else 6
    if arr.ndim != 2 or not min_fields <= arr.shape[1] <= 10:
        raise InputError(f"expected an (N, {min_fields}..10) array of MOT {kind} rows, got shape {arr.shape}",
                         path=name)
    bad = ~np.isfinite(arr)
    if bad.any():
        r, c = map(int, np.argwhere(bad)[0])
        raise InputError(f"non-finite value {arr[r, c]}", path=name, line=r + 1, field=names[c])
    checks = [(0, (arr[:, 0] != np.trunc(arr[:, 0])) | (arr[:, 0] < 0), "frame must be a non-negative integer"),
              (1, (arr[:, 1] != np.trunc(arr[:, 1])) | ((arr[:, 1] < 0) if kind != "det" else False),
               "id must be an integer" + ("" if kind == "det" else " >= 0")),
              (4, arr[:, 4] < 0, "negative width"), (5, arr[:, 5] < 0, "negative height")]
    for col, mask, message in checks:
        if np.any(mask):
            r = int(np.nonzero(mask)[0][0])
            raise InputError(f"{message}, got {arr[r, col]:g}", path=name, line=r + 1, field=names[col])
    check_frame_numbers(arr[:, 0], np.arange(1, arr.shape[0] + 1), name)
    full = np.full((arr.shape[0], 10), -1.0)
    full[:, :arr.shape[1]] = arr
    if arr.shape[1] < 7:
        full[:, 6] = 1.0  # results without a score column count as confident
    order = np.argsort(full[:, 0], kind="stable")
    full = full[order]
    boxes = full[:, 2:6].copy()
    boxes[:, 2:] += boxes[:, :2]
    return MotTable(frames=full[:, 0].astype(np.int64), ids=full[:, 1].astype(np.int64), boxes=boxes,
                    scores=full[:, 6].copy(), classes=full[:, 7].astype(np.int64), visibility=full[:, 8].copy(),
                    lines=order.astype(np.int64) + 1, rows=order.astype(np.int64), path=name)


def read_mot(path: str | Path, kind: str = "det") -> MotTable:
    """Read a MOT det / gt / result file strictly (see module docstring for the rules)."""
    path = Path(path)
    if path.is_dir():
        path = resolve_mot_file(path, kind)
    if not path.exists():
        raise InputError("file not found", path=path)
    return _parse(path, kind)


def resolve_mot_file(seq_dir: Path, kind: str) -> Path:
    """``<SEQ>/det.txt`` or ``<SEQ>/det/det.txt`` (and likewise ``gt``)."""
    name = "gt" if kind == "gt" else "det"
    for cand in (seq_dir / f"{name}.txt", seq_dir / name / f"{name}.txt"):
        if cand.exists():
            return cand
    raise InputError(f"no {name}.txt or {name}/{name}.txt in this folder", path=seq_dir)


def sequence_length(seq_dir: Path) -> int | None:
    """``seqLength`` from ``seqinfo.ini`` when present."""
    ini = seq_dir / "seqinfo.ini"
    if not ini.exists():
        return None
    cp = configparser.ConfigParser()
    cp.read(ini)
    try:
        length = int(cp["Sequence"]["seqLength"])
    except (KeyError, ValueError):
        return None
    check_frame_numbers(np.array([length]), None, ini, field="seqLength")
    return length


def iter_frames(table: MotTable, first: int | None = None, last: int | None = None
                ) -> Iterator[tuple[int, MotTable]]:
    """Every frame from ``first`` to ``last`` (default: the file's range starting at 1), empty ones too."""
    lo, hi = table.frame_range
    first = min(1, lo) if first is None else first
    last = hi if last is None else last
    # tables are sorted by frame: each frame is one slice, cut lazily (memory does not grow with
    # the number of frames beyond one int per frame)
    bounds = np.searchsorted(table.frames, np.arange(first, last + 2))
    empty = table.subset(slice(0, 0))
    for k, f in enumerate(range(first, last + 1)):
        a, b = int(bounds[k]), int(bounds[k + 1])
        yield f, table.subset(slice(a, b)) if b > a else empty


def iter_mot_detections(path: str | Path, first: int | None = None, last: int | None = None
                        ) -> Iterator[tuple[int, Detections]]:
    """``(frame, Detections)`` for every frame, empty frames included; ``index`` = file data row."""
    table = read_mot(path, "det")
    for frame, part in iter_frames(table, first, last):
        yield frame, part.detections()


def format_mot_rows(frame: int, tracks: Tracks, with_class: bool = False) -> str:
    """MOT result lines ``frame,id,x,y,w,h,score,class|-1,-1,-1`` for one frame."""
    if not len(tracks):
        return ""
    b = tracks.boxes
    cls = tracks.classes if with_class else np.full(len(tracks), -1)
    out = []
    for i in np.argsort(tracks.ids, kind="stable"):
        out.append(f"{frame},{tracks.ids[i]},{b[i, 0]:.3f},{b[i, 1]:.3f},{b[i, 2] - b[i, 0]:.3f},"
                   f"{b[i, 3] - b[i, 1]:.3f},{tracks.scores[i]:.6g},{cls[i]},-1,-1\n")
    return "".join(out)


def write_mot_results(path: str | Path, results: Iterable[tuple[int, Tracks]], with_class: bool = False) -> int:
    """Write ``(frame, Tracks)`` pairs atomically; returns the number of rows written."""
    n = 0
    with atomic_write(path) as fh:
        for frame, tracks in results:
            fh.write(format_mot_rows(frame, tracks, with_class))
            n += len(tracks)
    return n


def results_table(results: Iterable[tuple[int, Tracks]], path: str | None = None) -> MotTable:
    """In-memory MOT result table of ``(frame, Tracks)`` pairs (what :func:`write_mot_results` writes)."""
    frames, ids, boxes, scores, classes = [], [], [], [], []
    for frame, tr in results:
        frames.append(np.full(len(tr), frame, dtype=np.int64))
        ids.append(tr.ids)
        boxes.append(tr.boxes)
        scores.append(tr.scores)
        classes.append(tr.classes)
    if not frames:
        return MotTable.from_rows([], [], np.zeros((0, 4)), [], path=path)
    return MotTable.from_rows(np.concatenate(frames), np.concatenate(ids), np.concatenate(boxes),
                              np.concatenate(scores), np.concatenate(classes), path=path)


@dataclass(frozen=True)
class SequenceFiles:
    name: str
    folder: Path
    det: Path | None
    gt: Path | None
    length: int | None


def find_sequences(root: str | Path) -> dict[str, SequenceFiles]:
    """Sequences below a dataset root (or the root itself if it is one), by name.

    Layouts: flat ``<SEQ>/det.txt`` + ``<SEQ>/gt.txt`` and MOTChallenge ``<SEQ>/det/det.txt`` +
    ``<SEQ>/gt/gt.txt`` (+ ``seqinfo.ini``).
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError("not a folder", path=root)

    def files(folder: Path) -> SequenceFiles | None:
        det = next((p for p in (folder / "det.txt", folder / "det" / "det.txt") if p.exists()), None)
        gt = next((p for p in (folder / "gt.txt", folder / "gt" / "gt.txt") if p.exists()), None)
        if det is None and gt is None:
            return None
        return SequenceFiles(folder.name, folder, det, gt, sequence_length(folder))

    own = files(root)
    if own is not None:
        return {own.name: own}
    found = {}
    for sub in sorted(p for p in root.iterdir() if p.is_dir()):
        sf = files(sub)
        if sf is not None:
            found[sf.name] = sf
    return found
