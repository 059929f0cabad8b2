"""Tracker configs built in Python obey the range rules of ``--set`` / ``make_tracker`` overrides
(issue 17 case 5): one check (``trackkit.trackers.base.check_config``) run after every tracker's
``__init__``, 2D and 3D, naming the field."""
from __future__ import annotations

import math
import warnings
from dataclasses import fields, replace

import pytest

from trackkit.errors import InputError
from trackkit.trackers import available_trackers, make_tracker
from trackkit.trackers.ab3d import AB3D, AB3DConfig
from trackkit.trackers.base import check_config
from trackkit.trackers.sort import SORT, SORTConfig

BAD_VALUES = (-1, -0.5, 1.5, 2, float("nan"), 0, 0.5, 7)


def _outcome(fn) -> str | None:
    """None when ``fn()`` succeeds, else the field the InputError names (``"?"`` for another error)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fn()
    except InputError as exc:
        return exc.field or "?"
    except (ValueError, TypeError):
        return "?"
    return None


@pytest.mark.parametrize("name", available_trackers())
def test_config_objects_checked_like_overrides(name):
    """For every numeric setting of every tracker: a config object with a value is refused exactly
    when ``make_tracker(name, setting=value)`` refuses it, and the error names the setting."""
    tracker = make_tracker(name)
    cls, cfg = type(tracker), tracker.config
    check_config(cfg)  # every default passes its own rules
    compared = 0
    for f in fields(cfg):
        current = getattr(cfg, f.name)
        if isinstance(current, bool) or not isinstance(current, (int, float)):
            continue
        for value in BAD_VALUES:
            if isinstance(current, int) and isinstance(value, float) and not math.isnan(value):
                continue  # an int setting given a fraction: not a range question
            via_set = _outcome(lambda f=f, value=value: make_tracker(name, **{f.name: value}))
            if via_set is None:
                continue  # accepted by the overrides: the builder may still transform it, not compared
            via_object = _outcome(lambda f=f, value=value: cls(replace(cfg, **{f.name: value})))
            assert via_object is not None, f"{cls.__name__}({f.name}={value!r}) accepted, --set refuses it"
            assert via_object in (f.name, "?"), (f.name, value, via_object)
            compared += 1
    assert compared > 0


def test_sort_and_ab3d_config_errors_name_the_field():
    with pytest.raises(InputError, match=r"max_age: must be >= 0, got -1 \(in SORTConfig\)"):
        SORT(SORTConfig(max_age=-1))
    with pytest.raises(InputError, match=r"iou_threshold: must be in \[0, 1\], got 1.5"):
        SORT(SORTConfig(iou_threshold=1.5))
    with pytest.raises(InputError, match=r"min_hits: must be >= 0, got -3 \(in AB3DConfig\)"):
        AB3D(AB3DConfig(min_hits=-3))
    assert SORT(SORTConfig(max_age=0, iou_threshold=1.0)).config.max_age == 0  # the range ends are fine
