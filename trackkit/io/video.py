"""Frames from a video file or a directory of images, and an atomic video writer.

:func:`iter_frames` yields ``(frame_number, image)`` with BGR ``uint8`` images (OpenCV's order).
Frame numbers are as in the source: for a directory whose image names are all integers
(``000001.jpg`` MOTChallenge, ``000000.png`` KITTI) the number in the name; otherwise, and for
videos, 1-based positions (the MOTChallenge convention).
"""
from __future__ import annotations

import os
import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from .._atomic import _umask, check_target, commit_temp, discard_temp, new_temp, new_temp_dir
from ..errors import InputError

if TYPE_CHECKING:  # annotations are not evaluated at runtime (``from __future__ import annotations``)
    if sys.version_info >= (3, 11):
        from typing import Self
    else:  # type checkers bundle typing_extensions; trackkit itself does not need it
        from typing_extensions import Self

__all__ = [
    "IMAGE_SUFFIXES",
    "FrameSource",
    "VideoWriter",
    "iter_frames",
    "list_frame_files",
    "open_frames",
    "write_frames",
]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")
_FOURCC = {".avi": "MJPG", ".mp4": "mp4v", ".mkv": "FFV1", ".mov": "mp4v"}


def list_frame_files(directory: str | Path) -> list[tuple[int, Path]]:
    """``(frame_number, path)`` of the images in ``directory``, in frame order."""
    d = Path(directory)
    if not d.is_dir():
        raise InputError("frames directory not found", path=d, field="frames")
    files = [p for p in d.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file()]
    if not files:
        raise InputError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in directory", path=d, field="frames")
    if all(re.fullmatch(r"\d+", p.stem) for p in files):
        numbered = sorted((int(p.stem), p) for p in files)
        if len({n for n, _ in numbered}) != len(numbered):
            raise InputError("two images have the same frame number", path=d, field="frames")
        return numbered
    files.sort(key=lambda p: [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", p.name)])
    return [(i + 1, p) for i, p in enumerate(files)]


@dataclass
class FrameSource:
    """A video file or an image directory; iterate for ``(frame_number, BGR image)``."""

    path: Path
    is_video: bool
    fps: float = 30.0
    count: int | None = None

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        if self.is_video:
            cap = cv2.VideoCapture(str(self.path))
            if not cap.isOpened():
                raise InputError("cannot open video", path=self.path, field="video")
            try:
                n = 0
                while True:
                    ok, img = cap.read()
                    if not ok:
                        break
                    n += 1
                    yield n, img
            finally:
                cap.release()
            if n == 0:
                raise InputError("video has no readable frames", path=self.path, field="video")
        else:
            for num, p in list_frame_files(self.path):
                img = cv2.imread(str(p), cv2.IMREAD_COLOR)
                if img is None:
                    raise InputError("cannot read image", path=p, field="frames")
                yield num, img

    def __len__(self) -> int:
        return int(self.count or 0)


# FFmpeg decoders that render *text* as video (its tty demuxer draws any text file as ANSI art): a
# file OpenCV opens through them is not a video (issue 17 case 5: ``track --video base.txt``)
_TEXT_CODECS = {b"ansi", b"bint", b"xbin", b"idf\x00"}


def _looks_like_text(path: Path, probe: int = 4096) -> bool:
    """True when the first ``probe`` bytes are UTF-8 text without NUL bytes (no video container is)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(probe)
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", path=path, field="video") from None
    if not head or b"\x00" in head:
        return not head
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # a multi-byte character cut at the probe's end is still text
            return False
    return True


def open_frames(source: str | Path) -> FrameSource:
    """A :class:`FrameSource` for a video file or an image directory.

    A file must decode as video: an empty or text file (FFmpeg would draw text as ANSI-art frames),
    a file OpenCV cannot open, or one whose first frame does not decode is an :class:`InputError`.
    """
    p = Path(source)
    if p.is_dir():
        return FrameSource(p, is_video=False, count=len(list_frame_files(p)))
    if not p.exists():
        raise InputError("video or frames directory not found", path=p, field="source")
    if not p.is_file():
        raise InputError("not a video file or a frames directory", path=p, field="source")
    if _looks_like_text(p):
        raise InputError("not a video: the file is empty or text", path=p, field="video")
    cap = cv2.VideoCapture(str(p))
    try:
        if not cap.isOpened():
            raise InputError("cannot open video (not a format OpenCV decodes)", path=p, field="video")
        fourcc = int(cap.get(cv2.CAP_PROP_FOURCC)) & 0xFFFFFFFF
        if fourcc.to_bytes(4, "little") in _TEXT_CODECS:
            raise InputError("not a video: OpenCV decodes it as text art", path=p, field="video")
        fps = cap.get(cv2.CAP_PROP_FPS) or 30.0
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) or None
        ok, _ = cap.read()
        if not ok:
            raise InputError("video has no readable frames", path=p, field="video")
    finally:
        cap.release()
    fps = float(fps) if np.isfinite(fps) and fps > 0 else 30.0
    return FrameSource(p, is_video=True, fps=fps, count=count if count and count > 0 else None)


def iter_frames(source: str | Path) -> Iterator[tuple[int, np.ndarray]]:
    """``(frame_number, BGR uint8 image)`` from a video file or an image directory."""
    yield from open_frames(source)


class VideoWriter:
    """Write BGR frames to a video; the file appears (atomically renamed) only on a clean close.

    The codec follows the suffix: ``.avi`` MJPG, ``.mp4`` mp4v, ``.mkv`` FFV1 (lossless), or pass
    ``fourcc``. Frame size is taken from the first frame; an odd width or height is padded with
    one black row/column (the codecs' chroma planes need even sizes, and would otherwise crop).
    """

    def __init__(self, path: str | Path, fps: float = 30.0, fourcc: str | None = None) -> None:
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if fourcc is None and suffix not in _FOURCC:
            raise InputError(f"unknown video suffix {suffix!r}; use {', '.join(_FOURCC)}", path=path,
                             field="output")
        self.fourcc = fourcc or _FOURCC[suffix]
        self.fps = float(fps)
        self._tmp, self._keep_mode = new_temp(self.path, suffix)
        self._writer: cv2.VideoWriter | None = None
        self._size: tuple[int, int] | None = None
        self.frames = 0

    def write(self, image: np.ndarray) -> None:
        if image.ndim == 2:
            image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        h, w = image.shape[:2]
        if h % 2 or w % 2:
            image = cv2.copyMakeBorder(image, 0, h % 2, 0, w % 2, cv2.BORDER_CONSTANT, value=(0, 0, 0))
            h, w = image.shape[:2]
        if self._writer is None:
            self._size = (w, h)
            self._writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*self.fourcc), self.fps, (w, h))
            if not self._writer.isOpened():
                raise InputError(f"OpenCV cannot write {self.fourcc} video", path=self.path, field="output")
        elif (w, h) != self._size:
            raise InputError(f"frame size {(w, h)} differs from the first frame's {self._size}",
                             path=self.path, field="output")
        self._writer.write(np.ascontiguousarray(image, dtype=np.uint8))
        self.frames += 1

    def close(self, ok: bool = True) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        if ok and self.frames:
            commit_temp(self._tmp, self.path, self._keep_mode)
        else:
            discard_temp(self._tmp)
            if ok:
                raise InputError("no frames written", path=self.path, field="output")

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(ok=exc_type is None)


def write_frames(directory: str | Path, frames: Iterator[tuple[int, np.ndarray]], pattern: str = "{:06d}.png") -> int:
    """Write ``(frame_number, image)`` pairs as image files in ``directory``; returns the count.

    All or nothing: the images go into an exclusive staging folder beside ``directory`` and are
    moved in only once every frame was drawn and written, so a failure mid-run (a corrupt input
    image, a full disk, SIGINT) leaves no image behind and ``directory`` as it was. A staged name
    is never followed through a symlink; an existing non-regular file at a target name (symlink,
    FIFO, directory) is refused before any file is moved.
    """
    d = Path(directory)
    if d.is_symlink() or (d.exists() and not d.is_dir()):
        raise InputError("output for image frames must be a directory (not a file or symlink)", path=d,
                         field="output")
    stage = new_temp_dir(d)
    try:
        names: list[str] = []
        for num, img in frames:
            name = pattern.format(num)
            if not cv2.imwrite(str(stage / name), img):
                raise InputError("cannot write image", path=d / name, field="output")
            names.append(name)
        if not d.exists():  # the usual case: the whole folder appears at once
            os.chmod(stage, 0o777 & ~_umask())
            os.rename(stage, d)
            return len(names)
        keep = {name: check_target(d / name) for name in names}
        for name in names:
            os.replace(stage / name, d / name)
            if keep[name] is not None:
                os.chmod(d / name, keep[name])
        return len(names)
    finally:
        discard_temp(stage)
