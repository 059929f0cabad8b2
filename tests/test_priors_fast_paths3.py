"""Issue 12 speed, third round: the new per-frame fast paths equal their references bit for bit.

* :func:`box_pair_logits` with ``det_vel_weight`` (the agreement factor selects the prior velocities)
  equals the NaN-masked ``det_vel`` PC-Track built before;
* :meth:`ObjectListStream.latest_indices` equals ``latest_index`` per frame;
* :func:`aligned_giou_pairs` (stacked along / across rows) on overlapping and nested boxes equals the
  row-major reference of ``tests/test_priors_fast_paths.py``.
"""
from __future__ import annotations

import numpy as np
import pytest

from tests.test_priors_fast_paths import _aligned_giou_rowmajor, _boxes
from trackkit.association.prior import (
    FEATURES,
    AssociationHead,
    aligned_giou_pairs,
    box_pair_logits,
    default_head,
)
from trackkit.priors import ObjectList, ObjectListStream


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("share", [0.0, 0.5, 1.0])
def test_box_pair_logits_velocity_weight_equals_nan_masking(seed, share):
    rng = np.random.default_rng(seed)
    t, n, k = 6, 8, 30
    tracks, dets = _boxes(rng, t), _boxes(rng, n)
    rows, cols = rng.integers(0, t, k), rng.integers(0, n, k)
    giou = rng.uniform(-1, 1, k)
    tvel = rng.normal(size=(2, t)).T  # transposed views, as PCTrack passes them
    weight = np.where(rng.random(n) < share, rng.uniform(0.5, 1.0, n), rng.uniform(0.0, 0.5, n))
    weight[rng.random(n) < 0.2] = 0.0  # rows without a prior: agreement 0 ...
    dvel = rng.normal(size=(2, n)).T.copy()
    dvel[weight == 0.0] = np.nan  # ... and NaN velocity
    masked = np.where((weight >= 0.5)[:, None], dvel, np.nan)
    tpid, dpid = rng.integers(-1, 3, t).astype(np.float64), rng.integers(-1, 3, n)
    heads = [default_head("unified"), default_head("motion"),
             AssociationHead(rng.normal(size=len(FEATURES)), 0.3, "unified", 1.3)]
    for head in heads:
        ref = box_pair_logits(rows, cols, tracks, dets, giou, head, "camera", track_vel=tvel, det_vel=masked,
                              track_prior_id=tpid, det_prior_id=dpid, det_scores=dets[:, 0])
        got = box_pair_logits(rows, cols, tracks, dets, giou, head, "camera", track_vel=tvel, det_vel=dvel,
                              det_vel_weight=weight, track_prior_id=tpid, det_prior_id=dpid, det_scores=dets[:, 0])
        assert got.tobytes() == ref.tobytes()


def _empty_list(stamp, arrival):
    z = np.zeros(0, dtype=np.int64)
    return ObjectList(stamp, arrival, np.zeros((0, 7)), np.zeros((0, 2)), z, np.zeros(0), z)


@pytest.mark.parametrize("seed", range(20))
def test_latest_indices_equals_latest_index(seed):
    rng = np.random.default_rng(seed)
    lists = []
    for _ in range(int(rng.integers(0, 9))):
        stamp = int(rng.integers(0, 12))
        lists.append(_empty_list(stamp, stamp + int(rng.integers(0, 4))))
    stream = ObjectListStream(lists)
    n = int(rng.integers(0, 25))
    assert stream.latest_indices(n) == [stream.latest_index(t) for t in range(n)]
    assert stream.latest_indices(0) == []


@pytest.mark.parametrize("frame", ["camera", "lidar"])
@pytest.mark.parametrize("seed", range(6))
def test_aligned_giou_overlapping_and_nested_boxes(frame, seed):
    rng = np.random.default_rng(100 + seed)
    tracks = _boxes(rng, 10, 3.0)
    near = tracks + rng.normal(0, 0.3, tracks.shape) * np.array([1, 1, 1, 0.3, 0.3, 0.3, 1])
    near[:, 3:6] = np.abs(near[:, 3:6]) + 0.05
    nested = tracks.copy()
    nested[:, 3:6] *= 0.5  # inside the track's box
    dets = np.concatenate([tracks, near, nested, _boxes(rng, 5, 3.0)])
    rows = np.concatenate([np.arange(10)] * 3 + [rng.integers(0, 10, 20)])
    cols = np.concatenate([np.arange(30), rng.integers(0, len(dets), 20)])
    got = aligned_giou_pairs(tracks, dets, rows, cols, frame)
    assert got.tobytes() == _aligned_giou_rowmajor(tracks, dets, rows, cols, frame).tobytes()
    np.testing.assert_allclose(got[:10], 1.0, rtol=0, atol=1e-12)  # a box with itself
