"""nuScenes result files: the detection results JSON in, the tracking results JSON out.

Both follow the nuScenes devkit's submission formats (``nuscenes/eval/detection`` and
``nuscenes/eval/tracking``)::

    {"meta": {"use_lidar": true, ...},
     "results": {SAMPLE_TOKEN: [{"sample_token": ..., "translation": [x, y, z], "size": [w, l, h],
                                 "rotation": [qw, qx, qy, qz], "velocity": [vx, vy],
                                 "detection_name": "car", "detection_score": 0.8,
                                 "attribute_name": "vehicle.moving"}, ...], ...}}

Tracking boxes carry ``tracking_id`` (a string), ``tracking_name`` and ``tracking_score`` instead of
the three ``detection_*`` / ``attribute_name`` fields.

**Boxes** become trackkit's ``"lidar"`` frame rows (:mod:`trackkit.geometry.boxes3d`: x, y, z the
box centre, z up, ``l`` along the heading): ``x, y, z = translation``, ``l, w, h = size[1], size[0],
size[2]`` (nuScenes writes width first), ``yaw`` the heading about +z from the quaternion. The
coordinates stay global (nuScenes results are in the global frame), which is what a tracker wants:
no ego motion to compensate. Velocities (m/s, global x-y) are kept beside the boxes.

**Order**: a results file is keyed by sample token and says nothing about which scene a sample
belongs to or when it was taken. :func:`read_sample_order` reads that from the devkit's
``sample.json`` (``token``, ``timestamp``, ``scene_token``; scenes named by ``scene.json`` beside it
when present) or from a plain ``{"scene-0103": [token, ...]}`` file; frames are then 0, 1, ... in
time order. Without an order, :func:`read_nuscenes_detections` gives one scene ``"all"`` in the
file's order, which is only right for a file of one scene.

**Class ids**: :data:`NUSCENES_CLASSES` (1-based, the devkit's ten detection classes in its order).

Strict parsing: bad JSON, a missing or malformed field, NaN, a size that is not positive, an unknown
class or a zero quaternion raise :class:`~trackkit.errors.InputError` naming the file, the line of
the JSON text where the box starts (when it can be found) and the field, e.g.
``det.json:12: results[abc][3].size: expected 3 positive numbers``. Writers are atomic.
"""
from __future__ import annotations

import bisect
import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_write
from ..core import Detections, Tracks
from ..errors import InputError

__all__ = ["NUSCENES_CLASSES", "NUSCENES_CLASS_IDS", "NUSCENES_TRACKING_CLASSES", "NuScenesFrame",
           "quaternion_to_yaw", "read_nuscenes_detections", "read_nuscenes_tracking", "read_sample_order",
           "write_nuscenes_detections", "write_nuscenes_tracking", "yaw_to_quaternion"]

#: the devkit's detection classes, in its order; class id = position + 1
NUSCENES_CLASSES: tuple[str, ...] = ("car", "truck", "bus", "trailer", "construction_vehicle", "pedestrian",
                                     "motorcycle", "bicycle", "traffic_cone", "barrier")
NUSCENES_CLASS_IDS: dict[str, int] = {n: i + 1 for i, n in enumerate(NUSCENES_CLASSES)}
#: the classes the tracking benchmark scores
NUSCENES_TRACKING_CLASSES: tuple[str, ...] = ("bicycle", "bus", "car", "motorcycle", "pedestrian", "trailer",
                                              "truck")

_DEFAULT_META = {"use_camera": False, "use_lidar": True, "use_radar": False, "use_map": False,
                 "use_external": False}


@dataclass
class NuScenesFrame:
    """One sample of a scene: its token, time order and detections (``boxes3d`` in the lidar frame)."""

    scene: str
    frame: int
    sample_token: str
    detections: Detections
    velocities: np.ndarray            # (N, 2) m/s, global x-y
    names: list[str] = field(default_factory=list)
    attributes: list[str] = field(default_factory=list)
    track_ids: list[str] | None = None   # tracking results only: ``tracking_id`` as written


def yaw_to_quaternion(yaw: np.ndarray | float) -> np.ndarray:
    """``(N, 4)`` ``w, x, y, z`` unit quaternions of rotations by ``yaw`` about +z."""
    yaw = np.atleast_1d(np.asarray(yaw, dtype=np.float64))
    return np.column_stack([np.cos(yaw / 2), np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2)])


def quaternion_to_yaw(q: np.ndarray) -> np.ndarray:
    """Heading about +z (radians, in (-pi, pi]) of ``(N, 4)`` ``w, x, y, z`` quaternions (any norm)."""
    q = np.asarray(q, dtype=np.float64).reshape(-1, 4)
    w, x, y, z = q.T
    return np.arctan2(2 * (w * z + x * y), w * w + x * x - y * y - z * z)


# -- reading -----------------------------------------------------------------------------------
class _Locator:
    """1-based line where the k-th box of a sample starts in the JSON text (only asked on errors)."""

    def __init__(self, text: str) -> None:
        self._text = text
        self._newlines = [m.start() for m in re.finditer("\n", text)]

    def _line_at(self, pos: int) -> int:
        return bisect.bisect_right(self._newlines, pos) + 1

    def line(self, token: str, k: int) -> int | None:
        m = re.search(r'"' + re.escape(token) + r'"\s*:\s*\[', self._text)
        if m is None:
            return None
        text, depth, in_str, esc, item, start = self._text, 0, False, False, -1, m.end()
        expect_item = True
        for i in range(start, len(text)):
            c = text[i]
            if in_str:
                esc, in_str = (False, in_str) if esc else (c == "\\", c != '"')
                continue
            if c in " \t\r\n":
                continue
            if depth == 0 and expect_item:
                if c == "]":
                    return None
                item += 1
                if item == k:
                    return self._line_at(i)
                expect_item = False
            if c == '"':
                in_str = True
            elif c in "[{":
                depth += 1
            elif c in "]}":
                if depth == 0:
                    return None
                depth -= 1
            elif c == "," and depth == 0:
                expect_item = True
        return None


def _load(path: str | Path) -> tuple[dict, _Locator]:
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputError("file not found", path=path) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc.msg} (column {exc.colno})", path=path, line=exc.lineno) from None
    if not isinstance(data, dict) or not isinstance(data.get("results"), dict):
        raise InputError('expected an object with a "results" object keyed by sample token', path=path,
                         field="results")
    return data, _Locator(text)


def _numbers(box: Mapping, key: str, n: int, where: tuple, positive: bool = False) -> list[float]:
    value = box.get(key)
    ok = isinstance(value, (list, tuple)) and len(value) == n and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    if ok and positive:
        ok = all(v > 0 for v in value)
    if not ok:
        path, line, prefix = where
        what = f"{n} {'positive ' if positive else ''}finite numbers"
        raise InputError(f"expected {what}, got {value!r}", path=path, line=line, field=f"{prefix}.{key}")
    return [float(v) for v in value]


def _parse_box(box: Any, token: str, k: int, kind: str, where: tuple) -> dict:
    path, line, prefix = where
    if not isinstance(box, Mapping):
        raise InputError(f"expected a box object, got {type(box).__name__}", path=path, line=line, field=prefix)
    if box.get("sample_token", token) != token:
        raise InputError(f"box filed under {token!r} names sample {box.get('sample_token')!r}", path=path,
                         line=line, field=f"{prefix}.sample_token")
    t = _numbers(box, "translation", 3, where)
    s = _numbers(box, "size", 3, where, positive=True)
    q = _numbers(box, "rotation", 4, where)
    if not any(q):
        raise InputError("zero quaternion", path=path, line=line, field=f"{prefix}.rotation")
    v = _numbers(box, "velocity", 2, where) if box.get("velocity") is not None else [0.0, 0.0]
    name_key, score_key = (("detection_name", "detection_score") if kind == "detection"
                           else ("tracking_name", "tracking_score"))
    name = box.get(name_key)
    if name not in NUSCENES_CLASS_IDS:
        raise InputError(f"unknown class {name!r}; nuScenes classes: {', '.join(NUSCENES_CLASSES)}", path=path,
                         line=line, field=f"{prefix}.{name_key}")
    score = box.get(score_key)
    if not isinstance(score, (int, float)) or isinstance(score, bool) or not math.isfinite(score):
        raise InputError(f"expected a finite number, got {score!r}", path=path, line=line,
                         field=f"{prefix}.{score_key}")
    out = {"t": t, "s": s, "q": q, "v": v, "name": name, "score": float(score),
           "attr": str(box.get("attribute_name", ""))}
    if kind == "tracking":
        tid = box.get("tracking_id")
        if not isinstance(tid, (str, int)) or isinstance(tid, bool) or str(tid) == "":
            raise InputError(f"expected a track id, got {tid!r}", path=path, line=line, field=f"{prefix}.tracking_id")
        out["id"] = str(tid)
    return out


def _frames_of(path: str | Path, kind: str, order: Mapping[str, Sequence[str]] | None,
               min_score: float) -> tuple[list[NuScenesFrame], dict]:
    data, locate = _load(path)
    results = data["results"]
    if order is None:
        order = {"all": list(results)}
    known = {tok for toks in order.values() for tok in toks}
    stray = [tok for tok in results if tok not in known]
    if stray:
        raise InputError(f"{len(stray)} sample token(s) are in no scene of the sample order, e.g. {stray[0]!r}",
                         path=path, line=locate.line(stray[0], 0), field="results")
    frames: list[NuScenesFrame] = []
    for scene, tokens in order.items():
        for f, token in enumerate(tokens):
            boxes = results.get(token, [])
            if not isinstance(boxes, list):
                raise InputError("expected a list of boxes", path=path, line=locate.line(token, 0),
                                 field=f"results[{token}]")
            parsed = []
            for k, b in enumerate(boxes):
                try:
                    parsed.append(_parse_box(b, token, k, kind, (str(path), None, f"results[{token}][{k}]")))
                except InputError as exc:
                    raise InputError(exc.message, path=path, line=locate.line(token, k), field=exc.field) from None
            keep = [p for p in parsed if p["score"] >= min_score]
            n = len(keep)
            t = np.array([p["t"] for p in keep], dtype=np.float64).reshape(n, 3)
            s = np.array([p["s"] for p in keep], dtype=np.float64).reshape(n, 3)
            q = np.array([p["q"] for p in keep], dtype=np.float64).reshape(n, 4)
            boxes3d = np.column_stack([t, s[:, 1], s[:, 0], s[:, 2], quaternion_to_yaw(q)]) if n else np.zeros((0, 7))
            index = np.array([k for k, p in enumerate(parsed) if p["score"] >= min_score], dtype=np.int64)
            det = Detections(np.zeros((n, 4)), np.array([p["score"] for p in keep], dtype=np.float64),
                             np.array([NUSCENES_CLASS_IDS[p["name"]] for p in keep], dtype=np.int64),
                             boxes3d=boxes3d, index=index, has_2d=False)
            frame = NuScenesFrame(scene, f, token, det, np.array([p["v"] for p in keep]).reshape(n, 2),
                                  [p["name"] for p in keep], [p["attr"] for p in keep])
            if kind == "tracking":
                frame.track_ids = [p["id"] for p in keep]
            frames.append(frame)
    return frames, data.get("meta", {})


def read_nuscenes_detections(path: str | Path, order: Mapping[str, Sequence[str]] | None = None,
                             min_score: float = -math.inf) -> list[NuScenesFrame]:
    """Every sample of a detection results JSON, scene by scene in time order (module docstring).

    ``min_score`` drops boxes below it at reading (they are counted out on purpose, not lost: the
    ``index`` of each kept detection is its position in the sample's list).
    """
    return _frames_of(path, "detection", order, min_score)[0]


def read_nuscenes_tracking(path: str | Path, order: Mapping[str, Sequence[str]] | None = None
                           ) -> list[NuScenesFrame]:
    """A tracking results JSON, frame by frame; ``track_ids`` holds each box's ``tracking_id``."""
    return _frames_of(path, "tracking", order, -math.inf)[0]


def read_sample_order(path: str | Path) -> dict[str, list[str]]:
    """``{scene: [sample tokens in time order]}`` from the devkit's ``sample.json`` or a plain mapping.

    With ``sample.json``, scenes are named by ``scene.json`` in the same folder when it exists
    (``name`` field, e.g. ``scene-0103``), else by their ``scene_token``.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError("file not found", path=path) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc.msg}", path=path, line=exc.lineno) from None
    if isinstance(data, dict):
        for scene, tokens in data.items():
            if not isinstance(tokens, list) or not all(isinstance(t, str) for t in tokens):
                raise InputError("expected a list of sample tokens", path=path, field=str(scene))
        return {str(k): list(v) for k, v in data.items()}
    if not isinstance(data, list):
        raise InputError("expected sample.json (a list of samples) or {scene: [tokens]}", path=path)
    names: dict[str, str] = {}
    scene_file = path.parent / "scene.json"
    if scene_file.is_file():
        names = {s["token"]: s.get("name", s["token"]) for s in json.loads(scene_file.read_text())}
    by_scene: dict[str, list[tuple[int, str]]] = {}
    for k, s in enumerate(data):
        try:
            by_scene.setdefault(str(s["scene_token"]), []).append((int(s["timestamp"]), str(s["token"])))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"sample {k} lacks token / timestamp / scene_token ({exc})", path=path,
                             field=f"[{k}]") from None
    return {names.get(sc, sc): [tok for _, tok in sorted(rows)] for sc, rows in sorted(
        by_scene.items(), key=lambda kv: min(kv[1])[0])}


# -- writing -----------------------------------------------------------------------------------
def _box_record(token: str, box: np.ndarray, velocity: np.ndarray) -> dict:
    q = yaw_to_quaternion(box[6])[0]
    return {"sample_token": token, "translation": [float(box[0]), float(box[1]), float(box[2])],
            "size": [float(box[4]), float(box[3]), float(box[5])], "rotation": [float(v) for v in q],
            "velocity": [float(velocity[0]), float(velocity[1])]}


def _class_name(c: int, names: Mapping[int, str] | None) -> str:
    if names is not None and c in names:
        return names[c]
    if 1 <= c <= len(NUSCENES_CLASSES):
        return NUSCENES_CLASSES[c - 1]
    raise InputError(f"class id {c} has no nuScenes name", field="classes")


def write_nuscenes_tracking(path: str | Path, frames: Iterable[tuple[str, Tracks]],
                            class_names: Mapping[int, str] | None = None, meta: Mapping | None = None,
                            fps: float = 2.0) -> Path:
    """Write ``(sample_token, Tracks)`` pairs (lidar-frame ``boxes3d``) as a tracking results JSON.

    ``tracking_id`` is the track id as a string; ``velocity`` is the track's (per-frame) velocity
    times ``fps`` (nuScenes key frames: 2 Hz) when the tracks carry velocities, else zero.
    Every sample must appear once (an empty list for a sample without tracks).
    """
    results: dict[str, list[dict]] = {}
    for token, tracks in frames:
        if token in results:
            raise InputError(f"sample {token!r} written twice", field="sample_token")
        if tracks.boxes3d is None:
            raise InputError("tracks have no boxes3d", field="boxes3d")
        vel = (np.zeros((len(tracks), 2)) if tracks.velocities is None
               else np.asarray(tracks.velocities, dtype=np.float64)[:, :2] * fps)
        rows = []
        for k in range(len(tracks)):
            rec = _box_record(token, tracks.boxes3d[k], vel[k])
            rec.update({"tracking_id": str(int(tracks.ids[k])),
                        "tracking_name": _class_name(int(tracks.classes[k]), class_names),
                        "tracking_score": float(tracks.scores[k])})
            rows.append(rec)
        results[token] = rows
    path = Path(path)
    with atomic_write(path) as fh:
        json.dump({"meta": dict(meta or _DEFAULT_META), "results": results}, fh)
    return path


def write_nuscenes_detections(path: str | Path, frames: Iterable[tuple[str, Detections, np.ndarray | None]],
                              class_names: Mapping[int, str] | None = None, meta: Mapping | None = None) -> Path:
    """Write ``(sample_token, Detections, velocities or None)`` as a detection results JSON."""
    results: dict[str, list[dict]] = {}
    for token, det, vel in frames:
        if det.boxes3d is None:
            raise InputError("detections have no boxes3d", field="boxes3d")
        vel = np.zeros((len(det.scores), 2)) if vel is None else np.asarray(vel, dtype=np.float64)
        rows = []
        for k in range(len(det.scores)):
            rec = _box_record(token, det.boxes3d[k], vel[k])
            rec.update({"detection_name": _class_name(int(det.classes[k]), class_names),
                        "detection_score": float(det.scores[k]), "attribute_name": ""})
            rows.append(rec)
        results[token] = rows
    path = Path(path)
    with atomic_write(path) as fh:
        json.dump({"meta": dict(meta or _DEFAULT_META), "results": results}, fh, indent=1)
    return path
