"""One reporting rule for LMOT (issue 16, point 1): ``min_hits``, ``report_streak`` and ``report_lost``.

The oracle below restates SORT's counters independently of the tracker: ``hit_streak`` counts
matched frames after birth and restarts after a miss; a track is reported in a matched frame once
confirmed and (frame <= streak or hit_streak >= streak), with streak = ``report_streak`` or, when
unset, ``min_hits``; ``report_lost`` adds the lost frames of confirmed tracks.
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest

import trackkit
from trackkit.errors import InputError
from trackkit.trackers.lmot import LMOTConfig

N_FRAMES = 12
GAP = (5, 6)           # target A is not detected in these frames
B_BIRTH = 3            # target B appears in frame 3 and is always detected


def _frame_array(t: int) -> np.ndarray:
    rows = []
    if t not in GAP:
        rows.append([100 + 3 * t, 100, 140 + 3 * t, 200, 0.9, 0])
    if t >= B_BIRTH:
        rows.append([400 - 3 * t, 120, 440 - 3 * t, 220, 0.9, 0])
    return np.array(rows, dtype=float).reshape(-1, 6)


def _expected(min_hits: int, report_streak: int | None, report_lost: bool) -> dict[int, list[int]]:
    streak = min_hits if report_streak is None else report_streak
    out: dict[int, list[int]] = {t: [] for t in range(1, N_FRAMES + 1)}
    for birth, gaps in ((1, GAP), (B_BIRTH, ())):
        hits = hs = 0
        confirmed = birth <= min_hits or min_hits == 0
        for t in range(birth, N_FRAMES + 1):
            matched = t not in gaps
            if t > birth:
                if matched:
                    hits += 1
                    hs += 1
                else:
                    hs = 0
            confirmed = confirmed or hits >= min_hits
            if matched and confirmed and (t <= streak or hs >= streak) or not matched and confirmed and report_lost:
                out[t].append(birth)
    return out


@pytest.mark.parametrize("min_hits,report_streak,report_lost",
                         list(itertools.product([0, 1, 2, 3, 4], [None, 0, 1, 3], [False, True])))
def test_reported_frames_follow_one_rule(min_hits, report_streak, report_lost):
    tracker = trackkit.make_tracker("lmot", min_hits=min_hits, report_streak=report_streak,
                                    report_lost=report_lost)
    expected = _expected(min_hits, report_streak, report_lost)
    ids_by_birth: dict[int, int] = {}
    for t in range(1, N_FRAMES + 1):
        out = tracker.update_array(_frame_array(t))
        # which target each reported row is: A moves right from x=100, B left from x=400
        births = sorted(1 if row[0] < 270 else B_BIRTH for row in out)
        assert births == sorted(expected[t]), (t, out)
        for row, birth in zip(out, (1 if r[0] < 270 else B_BIRTH for r in out)):
            assert ids_by_birth.setdefault(birth, int(row[4])) == int(row[4])  # ids stable for life


def test_lowering_min_hits_is_not_undone_by_the_streak():
    """The report in the issue: ``min_hits=1`` showed frame 1, nothing in 2-3, then frame 4 on."""
    tracker = trackkit.make_tracker("lmot", min_hits=1)
    shown = [len(tracker.update_array(_frame_array(t))) > 0 for t in range(1, 5)]
    assert shown == [True, True, True, True]
    assert LMOTConfig(min_hits=1).reporting_streak == 1
    assert LMOTConfig(min_hits=3).reporting_streak == 3  # SORT's rule
    assert LMOTConfig().reporting_streak == LMOTConfig().min_hits == 2  # the defaults (issue 14)
    assert LMOTConfig(min_hits=1, report_streak=3).reporting_streak == 3


def test_negative_settings_are_refused():
    with pytest.raises(InputError, match="min_hits"):
        LMOTConfig(min_hits=-1)
    with pytest.raises(InputError, match="report_streak"):
        LMOTConfig(report_streak=-2)
