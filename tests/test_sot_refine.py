"""The five steps of MATNet's anti-shake refinement (seed 001_f8dfbac51ce42990.txt §III-D), one by one,
on hand-made trajectories."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.errors import InputError
from trackkit.sot import refine
from trackkit.sot.selector import ProposalSelector


# -- step 1: motion trend ---------------------------------------------------------------------
def test_trend_floor_applies_to_slow_targets():
    still = np.zeros((10, 3))
    assert refine.motion_trend(still, floor=5.0) == 5.0
    slow = np.cumsum(np.full((10, 3), [0.1, 0.0, 0.0]), axis=0)      # 9 steps of 0.1 m
    assert refine.motion_trend(slow, floor=5.0) == 5.0
    assert refine.motion_trend(slow, floor=0.5) == pytest.approx(0.9)


def test_trend_sums_the_last_ten_locations_only():
    # 20 locations: first 10 steps of 3 m, then 9 steps of 1 m (the last 10 locations span 9 steps)
    steps = np.array([[3.0, 0, 0]] * 10 + [[0, 0, 1.0]] * 9)
    x = np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    assert x.shape == (20, 3)
    assert refine.motion_trend(x, floor=0.0) == pytest.approx(9.0)
    # euclidean step length, not per-axis
    diag = np.cumsum(np.full((10, 3), [3.0, 4.0, 0.0]), axis=0)
    assert refine.motion_trend(diag, floor=0.0) == pytest.approx(45.0)


def test_trend_with_one_location_is_the_floor():
    assert refine.motion_trend(np.zeros((1, 3)), floor=2.0) == 2.0
    assert refine.motion_trend(np.zeros((0, 3)), floor=2.0) == 2.0


# -- step 2: trigger --------------------------------------------------------------------------
def test_trigger_strictly_below_omega():
    assert refine.refinement_triggered(0.49, 0.5)
    assert not refine.refinement_triggered(0.5, 0.5)
    assert not refine.refinement_triggered(0.9, 0.5)


# -- step 3: search region, membership, re-scoring ---------------------------------------------
def test_region_sizes_follow_n_s_plus_twice_the_box():
    lwh = np.array([0.8, 0.6, 1.7])
    np.testing.assert_allclose(refine.search_region(2.0, lwh, 1), [2.0 + 1.6, 2.0 + 1.2, 2.0 + 3.4])
    np.testing.assert_allclose(refine.search_region(2.0, lwh, 3), [6.0 + 1.6, 6.0 + 1.2, 6.0 + 3.4])
    with pytest.raises(ValueError):
        refine.search_region(2.0, lwh, 0)


def test_region_mask_membership_and_heading():
    centre = np.array([10.0, -1.0, 20.0])
    extent = np.array([4.0, 1.0, 2.0])             # l 4 m along the heading, w 1 m across, h 2 m
    # camera frame, yaw 0: heading along +x
    pts = centre + np.array([[1.9, 0, 0], [2.1, 0, 0], [0, 0, 0.4], [0, 0, 0.6], [0, 0.9, 0], [0, 1.1, 0]])
    np.testing.assert_array_equal(refine.region_mask(pts, centre, extent, 0.0),
                                  [True, False, True, False, True, False])
    # yaw pi/2 (camera: heading along -z): the long side is now along z
    pts2 = centre + np.array([[0, 0, -1.9], [0, 0, 1.9], [1.9, 0, 0], [0.4, 0, 0]])
    np.testing.assert_array_equal(refine.region_mask(pts2, centre, extent, np.pi / 2), [True, True, False, True])
    # LiDAR frame: heading along +y at yaw pi/2, height along z
    pts3 = centre + np.array([[0, 1.9, 0], [1.9, 0, 0], [0, 0, 0.9]])
    np.testing.assert_array_equal(refine.region_mask(pts3, centre, extent, np.pi / 2, frame="lidar"),
                                  [True, False, True])


def test_rescore_takes_the_best_inside_only():
    r = np.array([0.9, 0.3, 0.6])
    assert refine.rescore(r, np.array([False, True, True])) == (2, 0.6)
    assert refine.rescore(r, np.array([False, False, False])) == (-1, 0.0)
    assert refine.rescore(np.zeros(0), np.zeros(0, bool)) == (-1, 0.0)


# -- step 4: loop outcome and fill-in ---------------------------------------------------------
def test_n_increments_while_below_omega_and_stops_otherwise():
    n, frames = 1, []
    for r_n in [0.1, 0.3, 0.45, 0.7]:                 # r^n per frame of a search
        found, n_next = refine.refinement_outcome(r_n, 0.5, n)
        frames.append((n, found))
        n = n_next
    assert frames == [(1, False), (2, False), (3, False), (4, True)]
    assert n == 0


def test_fill_in_is_linear_between_last_located_and_recovered():
    a = np.array([0.0, 1.0, 10.0, 1.0, 0.6, 1.7, np.pi - 0.1])
    b = np.array([4.0, 1.0, 14.0, 1.4, 0.6, 1.7, -np.pi + 0.1])     # yaw across the wrap: short way round
    filled = refine.fill_in(a, 5, b, 9)
    assert [f for f, _ in filled] == [6, 7, 8]
    boxes = np.array([bx for _, bx in filled])
    np.testing.assert_allclose(boxes[:, 0], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(boxes[:, 2], [11.0, 12.0, 13.0])
    np.testing.assert_allclose(boxes[:, 3], [1.1, 1.2, 1.3])
    yaw_step = np.diff(np.unwrap(np.r_[a[6], boxes[:, 6], b[6]]))
    np.testing.assert_allclose(yaw_step, 0.05)
    assert refine.fill_in(a, 5, b, 6) == []


# -- step 5: MLP proposal choice ----------------------------------------------------------------
def _toy(n: int, rng: np.random.Generator):
    """Proposals: targets have small motion distance and small size change, distractors do not."""
    y = rng.random(n) < 0.3
    X = rng.normal(size=(n, 4))
    X[:, 0] += np.where(y, -2.0, 2.0)
    X[:, 1] += np.where(y, -1.5, 1.5)
    return X, y.astype(int)


def test_mlp_picks_the_right_proposal_and_round_trips(tmp_path):
    rng = np.random.default_rng(0)
    X, y = _toy(600, rng)
    sel = ProposalSelector.fit(X, y, hidden=(16, 8), seed=0, feature_names=("a", "b", "c", "d"))
    assert len(sel.coefs) == 3                        # a 3-layer MLP
    hits = 0
    for _ in range(50):                               # frames of 4 proposals, one target
        feats = rng.normal(size=(4, 4))
        feats[:, :2] += 2.0
        k = int(rng.integers(4))
        feats[k, :2] -= 4.0
        responses = rng.random(4)                     # responses alone would be a coin toss
        hits += refine.choose_proposal(responses, np.ones(4, bool), sel.score, feats) == k
    assert hits >= 48
    # eligibility masks the choice
    feats = np.zeros((3, 4))
    feats[0, :2] = -3.0
    assert refine.choose_proposal(np.ones(3), np.array([False, True, True]), sel.score, feats) in (1, 2)
    assert refine.choose_proposal(np.ones(3), np.zeros(3, bool), sel.score, feats) == -1
    # without a selector the best response wins
    assert refine.choose_proposal(np.array([0.2, 0.9, 0.5]), np.ones(3, bool)) == 1
    # pickle-free round trip, identical scores
    path = sel.save(tmp_path / "sel.npz")
    back = ProposalSelector.load(path)
    np.testing.assert_array_equal(back.score(X), sel.score(X))
    assert back.feature_names == ("a", "b", "c", "d")
    with np.load(path, allow_pickle=False) as z:      # plain arrays only
        assert all(z[k].dtype != object for k in z.files)


def test_selector_load_refuses_other_files(tmp_path):
    p = tmp_path / "x.npz"
    np.savez(p, mean=np.zeros(2))
    with pytest.raises(InputError):
        ProposalSelector.load(p)
