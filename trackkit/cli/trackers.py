"""``trackkit trackers [NAME] [--preset P] [--json]``: every tracker with its settings and defaults."""
from __future__ import annotations

import argparse
import json
import math

from ..trackers.settings import all_trackers, describe_tracker, tracker_settings


def register(sub) -> None:
    p = sub.add_parser("trackers", help="list the trackers, their settings, defaults and meanings",
                       description="List every tracker (2D and 3D) with the settings `--set key=value` takes, "
                                   "their defaults (or a preset's) and one-line meanings, read off the config "
                                   "dataclasses.")
    p.add_argument("name", nargs="?", default=None, help="one tracker (default: all)")
    p.add_argument("--preset", default=None, help="show this preset's values (e.g. paper)")
    p.add_argument("--json", action="store_true", help="machine-readable: a list of flat records")
    p.set_defaults(func=run)


def _jsonable(v):
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v if isinstance(v, (int, float, str, bool, type(None))) else repr(v)


def run(args: argparse.Namespace) -> int:
    from ..trackers import config_presets

    names = [args.name] if args.name else list(all_trackers())
    if args.json:
        records = [{"tracker": n, "setting": s.name, "type": s.type, "default": _jsonable(s.default),
                    "meaning": s.meaning}
                   for n in names for s in tracker_settings(n, args.preset)]
        print(json.dumps(records, indent=1))
        return 0
    blocks = []
    for n in names:
        text = describe_tracker(n, args.preset)
        presets = config_presets(all_trackers()[n][1])
        if presets:
            text += f"\n  presets: default, {', '.join(presets)}"
        blocks.append(text)
    print("\n\n".join(blocks))
    return 0
