"""3D single-object tracking data: KITTI ground-truth tracklets, candidate frames, result files.

Seed ``001_f8dfbac51ce42990.txt`` §IV-A evaluates 3D SOT on KITTI tracking the way SC3D / P2B do:
every ground-truth track of a class is one tracklet, tracked one-pass from its first box.

**Tracklets** (:func:`kitti_tracklets`): per track id of the class (KITTI ``type`` exactly, e.g.
``Pedestrian`` excludes ``Person_sitting``), the frames it is annotated in, sorted, with its
``(T, 7)`` boxes (``x, y, z, l, w, h, yaw``, camera frame, bottom centre). Occluded and truncated
frames are kept. Gaps (a track id missing in some frames and reappearing): ``gaps="join"`` (default,
P2B/SC3D's loader: all annotated frames of the id form one tracklet, the tracker simply sees the
next annotated frame) or ``gaps="split"`` (each run of consecutive frames is its own tracklet, named
``TID-K``). A duplicate ``(frame, track id)`` row is an error.

**Candidates** (:func:`load_candidates`, :func:`tracklet_candidates`): the PointRCNN detections of
the class (``pointrcnn_<Class>/SEQ.txt``) in each tracklet frame, as :class:`~trackkit.core.Detections`
(``index`` = data row of the file). A candidate file that ends before the last frame a tracklet
needs is an error naming both files and lines (a truncated detection run), unless ``allow_short``.

**Result files**, one per tracklet, named ``SEQ_CLASS_TID.txt`` (:func:`tracklet_file_name`),
space separated, one row per frame::

    # trackkit-sot shake=strong seed=0 refine=1          (optional metadata line)
    frame x y z l w h yaw response state

(box as above; ``response`` the tracker's confidence, ``state`` a word such as ``init`` /
``tracking`` / ``lost``; ground-truth files written by ``trackkit sot --write-gt`` use response 1
and state ``gt``). Frames must increase strictly; every number must be finite and sizes positive; a
file without rows is an error (a tracklet needs its first box). Errors read ``file:line: field:
message`` (:class:`~trackkit.errors.InputError`); files are written atomically.
"""
from __future__ import annotations

import itertools
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from ..core import Detections
from ..errors import InputError
from .kitti import (
    KITTI_CLASSES,
    KittiTable,
    iter_kitti_detections,
    label_path,
    pointrcnn_path,
    read_kitti_labels,
    read_pointrcnn,
)

__all__ = ["SOT_FIELDS", "CandidateSource", "SOTTrack", "Tracklet", "kitti_tracklets", "load_candidates",
           "parse_tracklet_name", "read_sot_dir", "read_sot_file", "tracklet_candidates", "tracklet_file_name",
           "tracklets_from_root", "write_sot_file"]

SOT_FIELDS = ("frame", "x", "y", "z", "l", "w", "h", "yaw", "response", "state")
_STATE_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")
_META_PREFIX = "# trackkit-sot"


@dataclass(frozen=True)
class Tracklet:
    """One ground-truth track of one class: frames (T,), boxes (T, 7), and where they came from."""

    seq: str
    class_name: str
    track_id: str
    frames: np.ndarray
    boxes: np.ndarray
    occluded: np.ndarray | None = None
    lines: np.ndarray | None = None
    path: str | None = None

    def __len__(self) -> int:
        return int(self.frames.shape[0])

    @property
    def name(self) -> str:
        return f"{self.seq}_{self.class_name}_{self.track_id}"

    def where(self, k: int) -> str:
        """``file:line`` of the k-th box (for messages)."""
        if self.path is None:
            return self.name
        return f"{self.path}:{int(self.lines[k])}" if self.lines is not None else str(self.path)


def tracklet_file_name(seq: str, class_name: str, track_id: str | int) -> str:
    return f"{seq}_{class_name}_{track_id}.txt"


def parse_tracklet_name(name: str | Path) -> tuple[str, str, str]:
    """``SEQ_CLASS_TID(.txt)`` -> ``(seq, class, tid)`` (the class may contain ``_``)."""
    stem = Path(name).name
    stem = stem.removesuffix(".txt")
    seq, sep1, rest = stem.partition("_")
    cls, sep2, tid = rest.rpartition("_")
    if not (sep1 and sep2 and seq and cls and tid):
        raise InputError("file name must be SEQ_CLASS_TID.txt", path=name)
    return seq, cls, tid


def kitti_tracklets(labels: KittiTable | str | Path, seq: str, class_name: str, gaps: str = "join",
                    min_frames: int = 1) -> list[Tracklet]:
    """Every ground-truth tracklet of ``class_name`` in one KITTI label file, ordered by track id."""
    if gaps not in ("join", "split"):
        raise InputError(f"gaps must be 'join' or 'split', got {gaps!r}", field="gaps")
    table = labels if isinstance(labels, KittiTable) else read_kitti_labels(labels)
    sub = table.of_type(class_name)
    out: list[Tracklet] = []
    for tid in np.unique(sub.ids):
        t = sub.subset(np.nonzero(sub.ids == tid)[0])
        order = np.argsort(t.frames, kind="stable")
        t = t.subset(order)
        dup = np.nonzero(np.diff(t.frames) == 0)[0]
        if len(dup):
            k = int(dup[0]) + 1
            raise InputError(f"track {int(tid)} appears twice in frame {int(t.frames[k])} "
                             f"(also line {int(t.lines[k - 1])})", path=t.path, line=int(t.lines[k]),
                             field="track_id")
        if gaps == "join":
            pieces = [(str(int(tid)), slice(0, len(t)))]
        else:
            cuts = np.nonzero(np.diff(t.frames) > 1)[0] + 1
            bounds = np.concatenate([[0], cuts, [len(t)]])
            pieces = [(str(int(tid)) if len(bounds) == 2 else f"{int(tid)}-{k}", slice(s, e))
                      for k, (s, e) in enumerate(itertools.pairwise(bounds))]
        for name, sl in pieces:
            if sl.stop - sl.start < min_frames:
                continue
            out.append(Tracklet(seq, class_name, name, t.frames[sl].copy(), t.boxes3d[sl].copy(),
                                t.occluded[sl].copy(), t.lines[sl].copy(), t.path))
    return out


def tracklets_from_root(root: str | Path, seqs: Iterable[str], classes: Iterable[str], gaps: str = "join",
                        min_frames: int = 1) -> list[Tracklet]:
    """:func:`kitti_tracklets` for every sequence (``ROOT/label/SEQ.txt``) and class."""
    classes = list(classes)
    out: list[Tracklet] = []
    for seq in seqs:
        table = read_kitti_labels(label_path(root, seq))
        for cls in classes:
            out.extend(kitti_tracklets(table, seq, cls, gaps, min_frames))
    return out


@dataclass
class CandidateSource:
    """The candidate detections of one (sequence, class): the parsed file and per-frame lists.

    ``frames`` spans frame 0 .. the last frame of the *whole file* (rows of every type), so a
    file that simply has no detection of this class in its final frames is not "short";
    ``end_line`` is the line of that last row (``None`` for a file without rows).
    """

    table: KittiTable
    frames: list[Detections] = field(repr=False)
    end_line: int | None = None

    @property
    def path(self) -> str | None:
        return self.table.path

    @property
    def last_frame(self) -> int:
        return len(self.frames) - 1


def load_candidates(root: str | Path, seq: str, class_name: str) -> CandidateSource:
    """``ROOT/pointrcnn_<Class>/SEQ.txt`` as per-frame Detections (rows of other types dropped)."""
    full = read_pointrcnn(pointrcnn_path(root, class_name, seq))
    end_line = int(full.lines[full.frames == full.frames.max()].max()) if len(full) else None
    table = full
    code = KITTI_CLASSES.get(class_name)
    if code is not None and len(table):
        table = table.subset(np.nonzero(table.classes == code)[0])
    frames = [d for _, d in iter_kitti_detections(table, full.n_frames)]
    return CandidateSource(table, frames, end_line)


def tracklet_candidates(source: CandidateSource, tracklet: Tracklet, allow_short: bool = False) -> list[Detections]:
    """The candidates in each frame of ``tracklet`` (frames after the end of the file are empty).

    Raises :class:`InputError` if the file ends before the tracklet's last frame and not ``allow_short``.
    """
    last = int(tracklet.frames[-1]) if len(tracklet) else -1
    if last > source.last_frame and not allow_short:
        k = len(tracklet) - 1
        ln = source.end_line
        where = "it has no rows" if ln is None else f"its last row (frame {source.last_frame}) is line {ln}"
        raise InputError(f"candidate file is shorter than the sequence: {where}, but tracklet {tracklet.name} "
                         f"needs frame {last} ({tracklet.where(k)})", path=source.path, line=ln, field="frame")
    empty = Detections.empty(with_3d=True)
    return [source.frames[f] if f <= source.last_frame else empty for f in tracklet.frames.tolist()]


@dataclass(frozen=True)
class SOTTrack:
    """A result (or ground-truth) file: frames (T,), boxes (T, 7), responses (T,), states (T,)."""

    frames: np.ndarray
    boxes: np.ndarray
    responses: np.ndarray
    states: np.ndarray
    meta: dict[str, str] = field(default_factory=dict)
    lines: np.ndarray | None = None
    path: str | None = None

    def __len__(self) -> int:
        return int(self.frames.shape[0])


def _parse_meta(line: str) -> dict[str, str]:
    out = {}
    for item in line[len(_META_PREFIX):].split():
        k, sep, v = item.partition("=")
        if sep:
            out[k] = v
    return out


def read_sot_file(path: str | Path, allow_empty: bool = False) -> SOTTrack:
    """Read one ``SEQ_CLASS_TID.txt`` file, strictly (see the module docstring)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError("file not found", path=path) from None
    except UnicodeDecodeError as exc:
        raise InputError(f"not a text file ({exc.reason})", path=path) from None
    meta: dict[str, str] = {}
    frames, vals, states, lines = [], [], [], []
    prev = None
    for no, raw in enumerate(text.splitlines(), start=1):
        s = raw.strip()
        if s.startswith(_META_PREFIX):
            meta.update(_parse_meta(s))
            continue
        if not s or s.startswith("#"):
            continue
        parts = s.split()
        if len(parts) != len(SOT_FIELDS):
            fld = SOT_FIELDS[len(parts)] if len(parts) < len(SOT_FIELDS) else "state"
            raise InputError(f"expected {len(SOT_FIELDS)} fields, got {len(parts)}", path=path, line=no,
                             field=fld)
        nums = []
        for name, tok in zip(SOT_FIELDS[:-1], parts[:-1]):
            try:
                v = float(tok)
            except ValueError:
                raise InputError(f"not a number: {tok!r}", path=path, line=no, field=name) from None
            if not np.isfinite(v):
                raise InputError(f"not finite: {tok!r}", path=path, line=no, field=name)
            nums.append(v)
        f = nums[0]
        if f != round(f) or f < 0:
            raise InputError(f"expected an integer >= 0, got {parts[0]!r}", path=path, line=no, field="frame")
        if prev is not None and f <= prev:
            raise InputError(f"frames must increase: {int(f)} after {int(prev)}", path=path, line=no,
                             field="frame")
        for name, v in zip(("l", "w", "h"), nums[4:7]):
            if v <= 0:
                raise InputError(f"size must be positive, got {v:g}", path=path, line=no, field=name)
        if not _STATE_RE.match(parts[-1]):
            raise InputError(f"not a state word: {parts[-1]!r}", path=path, line=no, field="state")
        prev = f
        frames.append(int(f))
        vals.append(nums[1:])
        states.append(parts[-1])
        lines.append(no)
    if not frames and not allow_empty:
        raise InputError("no rows: a tracklet needs at least its first (initialisation) box", path=path,
                         field="frame")
    arr = np.asarray(vals, np.float64).reshape(-1, 8)
    return SOTTrack(np.asarray(frames, np.int64), arr[:, :7].copy(), arr[:, 7].copy(),
                    np.asarray(states, dtype=object), meta, np.asarray(lines, np.int64), str(path))


def write_sot_file(path: str | Path, frames, boxes, responses=None, states=None,
                   meta: Mapping[str, object] | None = None) -> Path:
    """Write one tracklet's rows atomically; validates like :func:`read_sot_file` (no NaN, sizes > 0)."""
    path = Path(path)
    frames = np.asarray(frames, np.int64).reshape(-1)
    boxes = np.asarray(boxes, np.float64)
    if boxes.size % 7 or (boxes.ndim == 2 and boxes.shape[1] != 7):
        raise InputError(f"boxes must be (T, 7), got {boxes.shape}", path=path, field="box")
    boxes = boxes.reshape(-1, 7)
    n = len(frames)
    responses = np.ones(n) if responses is None else np.asarray(responses, np.float64).reshape(-1)
    states = ["tracking"] * n if states is None else [str(s) for s in states]
    if len(boxes) != n or len(responses) != n or len(states) != n:
        raise InputError(f"{n} frames but {len(boxes)} boxes, {len(responses)} responses, {len(states)} states",
                         path=path)
    if n == 0:
        raise InputError("no rows to write: a tracklet needs at least its first box", path=path)
    bad = ~np.isfinite(boxes).all(1) | ~np.isfinite(responses)
    if bad.any():
        k = int(np.nonzero(bad)[0][0])
        raise InputError(f"non-finite box or response at frame {int(frames[k])}: {boxes[k].tolist()}", path=path,
                         field="box")
    if (boxes[:, 3:6] <= 0).any():
        k = int(np.nonzero((boxes[:, 3:6] <= 0).any(1))[0][0])
        raise InputError(f"non-positive size at frame {int(frames[k])}", path=path, field="l/w/h")
    if (np.diff(frames) <= 0).any() or (n and frames[0] < 0):
        raise InputError("frames must be >= 0 and strictly increasing", path=path, field="frame")
    for s in states:
        if not _STATE_RE.match(s):
            raise InputError(f"not a state word: {s!r}", path=path, field="state")
    with atomic_write(path) as fh:
        if meta:
            fh.write(_META_PREFIX + " " + " ".join(f"{k}={v}" for k, v in meta.items()) + "\n")
        fh.write("# " + " ".join(SOT_FIELDS) + "\n")
        for k in range(n):
            x, y, z, ll, w, h, yaw = boxes[k]
            fh.write(f"{int(frames[k])} {x:.6f} {y:.6f} {z:.6f} {ll:.6f} {w:.6f} {h:.6f} {yaw:.6f} "
                     f"{responses[k]:.6f} {states[k]}\n")
    return path


def read_sot_dir(folder: str | Path, classes: Sequence[str] | None = None,
                 seqs: Sequence[str] | None = None) -> dict[tuple[str, str, str], SOTTrack]:
    """Every ``SEQ_CLASS_TID.txt`` in ``folder`` (optionally only some classes / sequences)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError("not a folder of SEQ_CLASS_TID.txt files", path=folder)
    out: dict[tuple[str, str, str], SOTTrack] = {}
    for p in sorted(folder.glob("*.txt")):
        key = parse_tracklet_name(p)
        if (classes is not None and key[1] not in classes) or (seqs is not None and key[0] not in seqs):
            continue
        out[key] = read_sot_file(p)
    return out
