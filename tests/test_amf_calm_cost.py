"""AMF's calm-frame cost (issue 15): lazy appearance, cheap refinement pre-test, compact covariances.

Each speed-up must leave the outputs bitwise unchanged where the mode decision is unchanged."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import trackkit.trackers.amf as amf_module
from trackkit.association import adaptive
from trackkit.association.appearance import HistogramConfig, color_histogram_embeddings
from trackkit.core import Detections
from trackkit.datasets.synthetic import moving_camera_scene, scenario
from trackkit.trackers import make_tracker
from trackkit.trackers.amf import AMF, AMFConfig


@pytest.fixture(scope="module")
def calm():
    s = moving_camera_scene(scenario("smooth_flight", n_frames=40), seed=9)
    return [(s.frame_detections(f), s.render(f)) for f in range(1, 41)]


@pytest.fixture(scope="module")
def turn():
    s = moving_camera_scene(scenario("sudden_turn", n_frames=60), seed=9)
    return [(s.frame_detections(f), s.render(f)) for f in range(1, 61)]


def _run(tracker, frames, with_frames=True):
    out = []
    for d, img in frames:
        out.append(tracker.update(d, img if with_frames else None).to_array())
        out.append(np.array([[tracker.last_mode] * 8], float))
    return np.concatenate(out)


def test_lazy_appearance_computes_nothing_in_calm_frames(calm, monkeypatch):
    calls = []
    orig = amf_module.color_histogram_embeddings
    monkeypatch.setattr(amf_module, "color_histogram_embeddings", lambda *a: calls.append(1) or orig(*a))
    lazy = _run(make_tracker("amf"), calm)
    assert not calls  # no frame abnormal: no histogram at all
    eager = _run(make_tracker("amf", lazy_appearance=False), calm)
    assert calls and np.array_equal(lazy, eager)


def test_lazy_appearance_still_keeps_identities(turn):
    """Abnormal frames get histograms (detections now, tracks from their last sighting)."""
    t = make_tracker("amf")
    _run(t, turn)
    assert t.bank.embeddings is not None and np.abs(t.bank.embeddings).sum() > 0


@pytest.mark.parametrize("name", ["calm", "turn"])
def test_refinement_pretest_changes_nothing(name, request, monkeypatch):
    frames = request.getfixturevalue(name)
    fast = _run(make_tracker("amf", appearance="none"), frames, False)
    monkeypatch.setattr(adaptive, "_calm", lambda *a: False)
    slow = _run(make_tracker("amf", appearance="none"), frames, False)
    assert np.array_equal(fast, slow)


def test_compact_bank_until_first_warp_equals_dense(turn):
    class Dense(AMF):
        compact_covariance = False

    cfg = AMFConfig(appearance="none")
    a, b = AMF(cfg), Dense(cfg)
    out_a, out_b = _run(a, turn, False), _run(b, turn, False)
    assert a.bank.cov_width is None  # a warp happened: the bank turned dense
    assert np.array_equal(out_a, out_b)
    a.reset()
    assert a.bank.cov_width is not None


def test_median_is_numpy_median():
    rng = np.random.default_rng(0)
    for n in range(1, 40):
        x = rng.random(n) * 30
        assert adaptive._median(x) == float(np.median(x))


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 40), st.integers(0, 10_000), st.sampled_from([1, 3]))
def test_box_histograms_equal_integral_without_downscale(n, seed, channels):
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 256, (120, 200, channels) if channels == 3 else (120, 200), dtype=np.uint8)
    c = rng.uniform(-20, 220, (n, 2))
    wh = rng.uniform(0, 50, (n, 2))
    boxes = np.concatenate([c - wh / 2, c + wh / 2], 1)
    np.testing.assert_array_equal(color_histogram_embeddings(img, boxes),
                                  color_histogram_embeddings(img, boxes, HistogramConfig(method="integral")))


def test_box_histograms_close_to_integral_with_downscale(calm):
    d, img = calm[5]
    a = color_histogram_embeddings(img, d.boxes)
    b = color_histogram_embeddings(img, d.boxes, HistogramConfig(method="integral"))
    assert (a * b).sum(axis=1).min() > 0.9  # Bhattacharyya coefficient of the two estimates


def test_box_histograms_stride_large_boxes():
    img = np.full((2000, 2000, 3), 200, np.uint8)
    boxes = np.array([[0.0, 0, 2000, 2000]])
    e = color_histogram_embeddings(img, boxes, HistogramConfig(max_side=100))
    assert e.shape == (1, 16) and np.isclose(np.linalg.norm(e), 1.0)
    assert Detections(boxes).boxes.shape == (1, 4)


def test_recovery_stages_idle_in_calm_scenes(calm):
    """No abnormal frame: out-of-view hold and re-acquisition change nothing (and cost nothing)."""
    a = _run(make_tracker("amf"), calm)
    b = _run(make_tracker("amf", out_of_view_hold=False, reacquire_gate=None), calm)
    assert np.array_equal(a, b)
