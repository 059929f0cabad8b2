"""``trackkit`` command line: one module per subcommand, each exposing ``register(subparsers)``.

A subcommand module defines ``register(sub)`` which adds its parser and sets
``func=callable(args) -> int`` as default.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys

from ..errors import TrackkitError

#: exit status of an expected fault (bad input, unreadable / unwritable files, bad options), as
#: argparse's own usage errors; 1 stays for "ran, but some work failed" (e.g. a batch task)
EXIT_FAULT = 2

# subcommand modules, in help order; each file is trackkit/cli/<name>.py
COMMANDS = ("track", "batch", "sweep", "eval", "demo", "sot", "priors", "fuse", "fp_train", "viz", "trackers")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="trackkit", description="Classical tracking-by-detection: track detection files or video, "
                                     "evaluate (CLEAR, Identity, HOTA, KITTI sAMOTA), fuse trackers, draw.")
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"trackkit {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="more messages on stderr (library debug logging)")
    parser.add_argument("--debug", action="store_true",
                        help="show the Python traceback of an error instead of the one-line message")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{name}":
                continue  # subcommand not built yet
            raise
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    _configure_logging(args)
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # `trackkit trackers | head`: the reader left; no traceback
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as shells report it
    except (TrackkitError, OSError, MemoryError) as exc:
        # the expected faults: bad input (file:line: field), files that cannot be read or written
        # (permissions, a directory where a file was asked for, a full disk), too large an input
        if getattr(args, "debug", False):
            raise
        print(f"trackkit {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAULT
    except Exception as exc:
        if not _is_cv2_error(exc) or getattr(args, "debug", False):
            raise
        # OpenCV refusing an image or video it was given (the options are range-checked before)
        print(f"trackkit {args.command}: error: OpenCV: {_cv2_message(exc)}", file=sys.stderr)
        return EXIT_FAULT


def _is_cv2_error(exc: BaseException) -> bool:
    cv2 = sys.modules.get("cv2")
    return cv2 is not None and isinstance(exc, getattr(cv2, "error", ()))


def _cv2_message(exc: BaseException) -> str:
    """The useful part of a ``cv2.error`` (``(-215:Assertion failed) ... in function 'x'``) on one line."""
    text = " ".join(str(exc).split())
    return text.split("error: ", 1)[-1] if "error: " in text else text


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is at emit time (redirections and test capture follow)."""

    @property
    def stream(self):  # type: ignore[override]
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def _configure_logging(args: argparse.Namespace) -> None:
    """The library logs (``logging.getLogger("trackkit...")``); the CLI shows those messages on
    stderr: warnings and info by default, debug with ``-v``, warnings only with a command's ``--quiet``."""
    level = logging.DEBUG if args.verbose else logging.WARNING if getattr(args, "quiet", False) else logging.INFO
    log = logging.getLogger("trackkit")
    log.setLevel(level)
    if not any(getattr(h, "_trackkit_cli", False) for h in log.handlers):
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("trackkit: %(message)s"))
        handler._trackkit_cli = True  # type: ignore[attr-defined]
        log.addHandler(handler)


def _one_line(exc: BaseException) -> str:
    """The message of an expected fault, with the path for ``OSError`` (``strerror: filename``)."""
    if isinstance(exc, OSError) and not isinstance(exc, TrackkitError) and exc.strerror:
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror}"
    if isinstance(exc, MemoryError):
        return "out of memory (is an input far larger than it should be?)"
    return str(exc) or type(exc).__name__


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
