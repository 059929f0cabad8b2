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

Streaming (issue 17: memory bounded in frames): :func:`scan_mot` validates a file in one pass holding
one block of :data:`STREAM_CHARS` characters, with exactly :func:`read_mot`'s errors and their precedence,
and :func:`iter_mot_frames` then yields each frame's rows as they occur, the same tables as
:func:`read_mot`'s frame slices. A file whose frame numbers go backwards is read whole instead (memory
proportional to the file). :func:`check_span` refuses a frame number far beyond the file's other rows.
"""
from __future__ import annotations

import configparser
import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from ..core import Detections, Tracks
from ..errors import InputError
from .limits import check_frame_numbers, max_frame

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


def _parse_fast(rows: list[str], kind: str, min_fields: int):
    """Vectorized parse of a regular comma-separated block of lines (the common case), or ``None``.

    Only taken when every line is a data line with the same number of comma-separated numeric
    fields and every row passes the strict checks; anything else (comments, blank lines, ragged
    rows, bad values) returns ``None`` so the strict line-by-line parser reports the exact
    ``file:line: field`` error. Produces the same ``(n, 10)`` array and line numbers (1-based
    within ``rows``).
    """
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


def _parse_lines(rows: list[str], kind: str, path: Path, first_line: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Strictly parse data lines (``rows[0]`` is line ``first_line`` of ``path``): the ``(n, 10)`` values
    in file order and their 1-based line numbers. Raises :class:`InputError` at the first bad line."""
    names = _NAMES[kind]
    min_fields = 7 if kind == "det" else 6
    fast = _parse_fast(rows, kind, min_fields)
    if fast is not None:
        return fast[0], fast[1] + (first_line - 1)
    values: list[list[float]] = []
    lines: list[int] = []
    for lineno, raw in enumerate(rows, start=first_line):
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
    return np.asarray(values, dtype=np.float64).reshape(-1, 10), np.asarray(lines, dtype=np.int64)


def _table(arr: np.ndarray, lines: np.ndarray, rows: np.ndarray, path: str | None) -> MotTable:
    """A :class:`MotTable` of parsed ``(n, 10)`` values (already in the order wanted)."""
    boxes = arr[:, 2:6].copy()
    boxes[:, 2:] += boxes[:, :2]
    return MotTable(frames=arr[:, 0].astype(np.int64), ids=arr[:, 1].astype(np.int64), boxes=boxes,
                    scores=arr[:, 6].copy(), classes=arr[:, 7].astype(np.int64), visibility=arr[:, 8].copy(),
                    lines=np.asarray(lines, dtype=np.int64).reshape(-1), rows=np.asarray(rows, dtype=np.int64),
                    path=path)


def _parse(path: Path, kind: str) -> MotTable:
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"not a text file ({exc.reason})", path=path) from None
    rows = text.splitlines()
    del text
    blocks = [_parse_lines(rows[s:s + _FAST_BLOCK], kind, path, s + 1) for s in range(0, len(rows), _FAST_BLOCK)]
    del rows
    arr = np.concatenate([b[0] for b in blocks]) if blocks else np.zeros((0, 10))
    lines = np.concatenate([b[1] for b in blocks]) if blocks else np.zeros(0, np.int64)
    del blocks  # the parsed blocks, the whole array and its table are never all alive at once (issue 17)
    check_frame_numbers(arr[:, 0], lines, path)
    rows = np.arange(arr.shape[0], dtype=np.int64)
    if not np.all(arr[1:, 0] >= arr[:-1, 0]):  # frames go backwards: stable sort (a sorted file is kept as is)
        order = np.argsort(arr[:, 0], kind="stable")
        arr, lines, rows = arr[order], lines[order], rows[order]
    return _table(arr, lines, rows, str(path))


def mot_table(rows, kind: str = "result", name: str = "<array>") -> MotTable:
    """A :class:`MotTable` from an in-memory ``(N, 6..10)`` array of MOT rows (as in the files).

    The same checks as the file reader; errors name ``name`` and the 1-based row as the line.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}")
    if isinstance(rows, np.ma.MaskedArray):  # np.asarray would drop the mask and use the hidden values
        raise InputError("masked arrays are not accepted (the mask would be ignored): pass a.filled(value) "
                         "or drop the masked rows", path=name)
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


# ----------------------------------------------------------------------------------- streaming
#: Characters of text parsed at a time by the streaming reader (about 6,000 MOT lines, ~6 MB while
#: parsing): memory held while streaming is one block, whatever the length of the file.
STREAM_CHARS = 1 << 18
_BREAKS = "\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"  # what str.splitlines() splits on


def _line_blocks(path: Path, chars: int = STREAM_CHARS) -> Iterator[tuple[list[str], int]]:
    """``(lines, first_line_number)`` blocks of a text file, the lines exactly those of
    ``path.read_text().splitlines()`` (same decoding and newline translation), ``chars`` at a time."""
    lineno = 1
    carry = ""
    with open(path, encoding="utf-8") as fh:
        while True:
            chunk = fh.read(chars)
            if not chunk:
                break
            text = carry + chunk
            lines = text.splitlines()
            if text[-1] not in _BREAKS:  # the last line may continue in the next chunk
                carry = lines.pop()
            else:
                carry = ""
            if lines:
                yield lines, lineno
                lineno += len(lines)
    if carry:
        yield [carry], lineno


def _decode_rest(blocks: Iterator) -> None:
    """Drain a block iterator (only to surface a later UnicodeDecodeError)."""
    for _ in blocks:
        pass


def _parsed_blocks(path: Path, kind: str, chars: int = STREAM_CHARS
                   ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """``(values (n, 10), lines)`` blocks of a MOT file in file order, strictly parsed.

    Errors come in :func:`read_mot`'s precedence (undecodable text anywhere, then the first bad
    line), except the frame-number limit, which the callers apply (:func:`scan_mot`).
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}")
    blocks = _line_blocks(path, chars)
    try:
        for lines, first in blocks:
            try:
                yield _parse_lines(lines, kind, path, first)
            except InputError:
                _decode_rest(blocks)  # read_mot decodes the whole file first: that error wins
                raise
    except UnicodeDecodeError as exc:
        raise InputError(f"not a text file ({exc.reason})", path=path) from None


@dataclass(frozen=True)
class MotScan:
    """What one validating pass over a MOT file found (:func:`scan_mot`); holds no rows.

    ``frame_min`` / ``frame_max`` are the smallest / largest frame with the line of their first
    occurrence; ``sorted`` is True when frame numbers never decrease down the file (the streaming
    reader then yields frames as they come); ``frames_with_rows`` counts distinct frames.
    """

    path: Path
    kind: str
    rows: int
    frame_min: int
    frame_min_line: int
    frame_max: int
    frame_max_line: int
    sorted: bool
    frames_with_rows: int
    class_min: int
    class_max: int
    visibility_min: float
    visibility_max: float

    def __len__(self) -> int:
        return self.rows

    @property
    def frame_range(self) -> tuple[int, int]:
        """As :attr:`MotTable.frame_range`: ``(1, 0)`` for an empty file."""
        return (self.frame_min, self.frame_max) if self.rows else (1, 0)


def scan_mot(path: str | Path, kind: str = "det", chars: int = STREAM_CHARS) -> MotScan:
    """Validate a MOT file exactly as :func:`read_mot` does (same errors, same precedence) in one
    streaming pass holding one block of ``chars`` characters, and summarise it (:class:`MotScan`)."""
    path = Path(path)
    if path.is_dir():
        path = resolve_mot_file(path, kind)
    if not path.exists():
        raise InputError("file not found", path=path)
    n = 0
    lo = hi = lo_line = hi_line = 0
    ordered, prev = True, None
    seen = np.zeros(0, bool)
    cmin = cmax = 0
    vmin = vmax = 0.0
    over: tuple[int, int] | None = None  # first (frame, line) above the frame limit
    limit = None
    for vals, lines in _parsed_blocks(path, kind, chars):
        if not len(vals):
            continue
        fr = vals[:, 0]
        if limit is None:
            limit = max_frame()
        if over is None and fr.max() > limit:
            k = int(np.argmax(fr > limit))
            over = (int(fr[k]), int(lines[k]))
        i_lo, i_hi = int(np.argmin(fr)), int(np.argmax(fr))
        if n == 0 or fr[i_lo] < lo:
            lo, lo_line = int(fr[i_lo]), int(lines[i_lo])
        if n == 0 or fr[i_hi] > hi:
            hi, hi_line = int(fr[i_hi]), int(lines[i_hi])
        ordered = ordered and (prev is None or fr[0] >= prev) and bool(np.all(np.diff(fr) >= 0))
        prev = fr[-1]
        if over is None:  # distinct frames: one byte per frame number (bounded by the frame limit)
            top = int(fr.max()) + 1
            if top > len(seen):
                seen = np.concatenate([seen, np.zeros(max(top, 2 * len(seen)) - len(seen), bool)])
            seen[fr.astype(np.int64)] = True
        cls, vis = vals[:, 7], vals[:, 8]
        cmin = int(cls.min()) if n == 0 else min(cmin, int(cls.min()))
        cmax = int(cls.max()) if n == 0 else max(cmax, int(cls.max()))
        vmin = float(vis.min()) if n == 0 else min(vmin, float(vis.min()))
        vmax = float(vis.max()) if n == 0 else max(vmax, float(vis.max()))
        n += len(vals)
    if over is not None:
        check_frame_numbers(np.array([over[0]]), [over[1]], path)
    return MotScan(path, kind, n, lo, lo_line, hi, hi_line, ordered, int(np.count_nonzero(seen)), cmin, cmax,
                   vmin, vmax)


#: A run walks every frame from 1 to the last; it may walk at most this many frames per frame with
#: rows (and always ``SPAN_MIN``) before a far-away frame number is taken for a typo (issue 17 case 2).
SPAN_FACTOR = 100
SPAN_MIN = 10_000


def check_mot_scan(scan: MotScan, last_frame: int | None = None, allow_empty: bool = True) -> None:
    """The checks before tracking a scanned detection file, one rule for ``trackkit track``, ``batch``
    and :func:`~trackkit.trackers.run.track_mot_stream`: no rows is an error unless ``allow_empty``; a
    row beyond the sequence length ``last_frame`` (``seqinfo.ini`` ``seqLength``) is an error naming
    the first such row's line (tracking would drop it silently; ``eval`` refuses it too, issue 17
    case 9); then :func:`check_frame_span`."""
    if not scan.rows:
        if not allow_empty:
            raise InputError("no detection rows (empty file); pass --allow-empty to track it anyway",
                             path=str(scan.path))
        return
    if last_frame is not None and scan.frame_max > last_frame:
        beyond = rows_beyond(scan, last_frame)
        raise InputError(f"detection in frame {int(beyond.frames[0])} beyond the sequence length {last_frame} "
                         "(seqinfo.ini seqLength)", path=str(scan.path), line=int(beyond.lines[0]), field="frame")
    check_frame_span(scan, last_frame)


def check_frame_span(scan: MotScan, last_frame: int | None = None) -> None:
    """Refuse a frame number far beyond the rest of a scanned MOT file (:func:`check_span`)."""
    if scan.rows:
        check_span(scan.frames_with_rows, min(1, scan.frame_min), scan.frame_max, scan.path, scan.frame_max_line,
                   last_frame)


def check_span(frames_with_rows: int, first: int, frame_max: int, path: str | Path | None,
               line: int | None, last_frame: int | None = None) -> None:
    """Refuse a frame number far beyond the rest of the file, naming its file:line (issue 17 case 2).

    "Far": walking the frames ``first .. frame_max`` (as the trackers, from ``min(1, first row)``,
    and per-frame writers such as ``viz --bev`` do, empty frames included) would take more than ``max(SPAN_MIN, SPAN_FACTOR x frames
    with rows)`` frames: a 600-frame file with one row at frame 900,000. Asked-for long ranges pass:
    a sequence length (``last_frame``, e.g. ``seqinfo.ini`` ``seqLength``) covering the rows, or an
    explicit ``TRACKKIT_MAX_FRAME`` in the environment (its absolute limit then holds alone).
    """
    if last_frame is not None or os.environ.get("TRACKKIT_MAX_FRAME"):
        return
    span = frame_max - first + 1
    allowed = max(SPAN_MIN, SPAN_FACTOR * frames_with_rows)
    if span > allowed:
        raise InputError(f"frame {frame_max} is far beyond the file's other rows ({frames_with_rows:,} frames "
                         f"have rows, {span:,} frames to walk, more than {allowed:,}); give the sequence length "
                         "(seqinfo.ini seqLength) or set TRACKKIT_MAX_FRAME to allow it",
                         path=None if path is None else str(path), line=line, field="frame")


def iter_mot_frames(path: str | Path, kind: str = "det", scan: MotScan | None = None,
                    chars: int = STREAM_CHARS) -> Iterator[tuple[int, MotTable]]:
    """``(frame, MotTable)`` for every frame that has rows, in increasing frame order, each table
    exactly the frame's slice of :func:`read_mot`'s table (file order, same ``lines`` / ``rows``).

    Streams: holds one block of the file plus the current frame. ``scan`` (from :func:`scan_mot`,
    computed when not given) validates the whole file first, so errors are read_mot's and come
    before the first frame. A file whose frame numbers go backwards cannot be streamed: it is read
    whole with :func:`read_mot` (memory proportional to the file, as before streaming).
    """
    path = Path(path)
    if scan is None:
        scan = scan_mot(path, kind, chars)
    path = scan.path
    if not scan.sorted:
        table = read_mot(path, kind)
        yield from _slices(table)
        return
    pending: MotTable | None = None
    n = 0
    for vals, lines in _parsed_blocks(path, kind, chars):
        if not len(vals):
            continue
        block = _table(vals, lines, np.arange(n, n + len(vals), dtype=np.int64), str(path))
        n += len(vals)
        cuts = np.flatnonzero(np.diff(block.frames)) + 1
        starts = np.concatenate([[0], cuts])
        ends = np.concatenate([cuts, [len(block)]])
        for s, e in zip(starts, ends):
            part = block.subset(slice(int(s), int(e)))
            if pending is not None and int(pending.frames[0]) == int(part.frames[0]):
                part = concat_tables(pending, part)
            elif pending is not None:
                yield int(pending.frames[0]), pending
            pending = part
        # the block's last frame may continue in the next block
    if pending is not None:
        yield int(pending.frames[0]), pending


def rows_beyond(scan: MotScan, last: int | None) -> MotTable:
    """The rows of a scanned file with a frame above ``last`` (sorted as :func:`read_mot`); a second
    streaming pass, only taken when :attr:`MotScan.frame_max` says there are any."""
    if last is None or not scan.rows or scan.frame_max <= last:
        return empty_table(str(scan.path))
    return concat_tables(*(part for frame, part in iter_mot_frames(scan.path, scan.kind, scan) if frame > last))


def _slices(table: MotTable) -> Iterator[tuple[int, MotTable]]:
    """Frames of an in-memory (sorted) table, cut lazily."""
    if not len(table):
        return
    cuts = np.flatnonzero(np.diff(table.frames)) + 1
    for s, e in zip(np.concatenate([[0], cuts]), np.concatenate([cuts, [len(table)]])):
        yield int(table.frames[s]), table.subset(slice(int(s), int(e)))


def concat_tables(*parts: MotTable) -> MotTable:
    """One table of several, rows in the given order (``path`` of the first)."""
    return MotTable(*(np.concatenate([getattr(t, k) for t in parts]) for k in
                      ("frames", "ids", "boxes", "scores", "classes", "visibility", "lines", "rows")), parts[0].path)


def merge_frames(streams: Sequence[Iterable[tuple[int, MotTable]]], empties: Sequence[MotTable]
                 ) -> Iterator[tuple[int, list[MotTable]]]:
    """Walk several increasing ``(frame, table)`` streams together: ``(frame, [table per stream])``
    for every frame any of them has, ``empties[k]`` where stream ``k`` has no rows."""
    its = [iter(s) for s in streams]
    heads = [next(it, None) for it in its]
    while any(h is not None for h in heads):
        f = min(h[0] for h in heads if h is not None)
        parts = []
        for k, h in enumerate(heads):
            if h is not None and h[0] == f:
                parts.append(h[1])
                heads[k] = next(its[k], None)
            else:
                parts.append(empties[k])
        yield f, parts


def fill_frames(frames: Iterable[tuple[int, MotTable]], first: int, last: int, empty: MotTable
                ) -> Iterator[tuple[int, MotTable]]:
    """Every frame ``first .. last`` of increasing ``(frame, table)`` pairs, ``empty`` where none."""
    f = first
    for frame, part in frames:
        if frame > last:
            break
        while f < frame:
            yield f, empty
            f += 1
        if frame >= first:
            yield frame, part
            f = frame + 1
    while f <= last:
        yield f, empty
        f += 1


def empty_table(path: str | None = None) -> MotTable:
    """A table without rows."""
    return _table(np.zeros((0, 10)), np.zeros(0, np.int64), np.zeros(0, np.int64), path)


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


def iter_mot_detections(path: str | Path, first: int | None = None, last: int | None = None,
                        scan: MotScan | None = None) -> Iterator[tuple[int, Detections]]:
    """``(frame, Detections)`` for every frame, empty frames included; ``index`` = file data row.
    ``scan``: the file's :func:`scan_mot` when already taken (not scanned again)."""
    scan = scan_mot(path, "det") if scan is None else scan
    lo, hi = scan.frame_range
    first = min(1, lo) if first is None else first
    last = hi if last is None else last
    for frame, part in fill_frames(iter_mot_frames(scan.path, "det", scan), first, last, empty_table(str(scan.path))):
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
