"""Zero-size boxes never turn into NaN output (issue 17 case 3)."""
from __future__ import annotations

import numpy as np
import pytest

import trackkit
from trackkit.geometry.boxes2d import MIN_SIDE, xyxy_to_xyah, xyxy_to_xysr


def test_conversions_stay_finite_and_keep_the_centre():
    boxes = np.array([[10.0, 10, 10, 10], [5, 5, 5, 25], [0, 0, 8, 0]])
    for z in (xyxy_to_xysr(boxes), xyxy_to_xyah(boxes)):
        assert np.isfinite(z).all()
        np.testing.assert_allclose(z[:, :2], [[10, 10], [5, 15], [4, 0]])
    assert xyxy_to_xysr(boxes)[0, 2] == pytest.approx(MIN_SIDE ** 2)


@pytest.mark.parametrize("name,settings", [("sort", {}), ("lmot", {"min_hits": 1}),
                                           ("lmot", {"min_hits": 1, "motion": "xyah", "report_lost": True}),
                                           ("amf", {"min_hits": 1})])
def test_trackers_report_finite_boxes(name, settings):
    tracker = trackkit.make_tracker(name, **settings)
    rng = np.random.default_rng(0)
    for t in range(1, 15):
        normal = np.array([[50 + 2 * t, 50, 60 + 2 * t, 80, 0.9, 0]])
        zero = np.array([[10.0 + t, 10, 10 + t, 10, 0.9, 0], [200, 100, 200, 140 + rng.uniform(), 0.8, 0]])
        out = tracker.update_array(np.vstack([normal, zero]) if t % 3 else normal)
        assert np.isfinite(out).all(), (t, out)
