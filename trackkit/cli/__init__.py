"""``trackkit`` command line: one module per subcommand, each exposing ``register(subparsers)``.

A subcommand module defines ``register(sub)`` which adds its parser and sets
``func=callable(args) -> int`` as default.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

from ..errors import TrackkitError

# subcommand modules, in help order; each file is trackkit/cli/<name>.py
COMMANDS = ("track", "eval", "demo", "sot", "priors", "fuse", "fp_train", "viz", "trackers")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="trackkit", description="Classical tracking-by-detection: track detection files or video, "
                                     "evaluate (CLEAR, Identity, HOTA, KITTI sAMOTA), fuse trackers, draw.")
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"trackkit {__version__}")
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
    try:
        return int(args.func(args) or 0)
    except TrackkitError as exc:
        print(f"trackkit {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except FileNotFoundError as exc:
        print(f"trackkit {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # `trackkit trackers | head`: the reader left; no traceback
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, as shells report it


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
