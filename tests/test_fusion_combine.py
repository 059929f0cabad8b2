"""Union / Intersection / SVM-Union (seed 003 §4, Algorithm 1) on hand-built cases."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.errors import InputError
from trackkit.fusion import ResultTable, combine, group_frame, intersection, svm_union, union
from trackkit.fusion.classifier import FPModel


def _table(rows):
    """rows: (frame, id, x1, y1, x2, y2)."""
    a = np.asarray(rows, dtype=np.float64).reshape(-1, 6)
    return ResultTable(a[:, 0].astype(int), a[:, 1].astype(int), a[:, 2:6])


def test_group_frame_greedy_argmax_and_threshold():
    t0 = np.array([[0, 0, 10, 10], [50, 50, 60, 60.0]])
    t1 = np.array([[1, 0, 11, 10], [0, 1, 10, 11], [200, 200, 210, 210.0]])  # two candidates for t0[0]
    t2 = np.array([[52, 50, 62, 60], [4, 0, 14, 10.0]])  # t2[1] overlaps t0[0] at IoU 6/14 < 0.5
    g = group_frame([t0, t1, t2])
    # t0[0] takes t1's best (row 0, IoU 10/12 > 9/11); t0[1] takes t2[0]; then t1's leftovers and t2[1]
    assert g.tolist() == [[0, 0, -1], [1, -1, 0], [-1, 1, -1], [-1, 2, -1], [-1, -1, 1]]


def test_group_frame_matches_against_seed_box_not_group():
    # t1 box overlaps t0 well; t2 overlaps t1 well but t0 only at 0.4: Algorithm 1 compares with t0's box
    t0 = np.array([[0, 0, 10, 10.0]])
    t1 = np.array([[2, 0, 12, 10.0]])
    t2 = np.array([[4.5, 0, 14.5, 10.0]])
    assert group_frame([t0, t1, t2]).tolist() == [[0, 0, -1], [-1, -1, 0]]


def test_union_intersection_average_boxes():
    a = _table([(1, 7, 0, 0, 10, 10), (1, 8, 100, 0, 110, 10)])
    b = _table([(1, 3, 2, 0, 12, 10), (1, 4, 300, 0, 310, 10)])
    u = union([a, b])
    assert len(u) == 3
    np.testing.assert_allclose(u.boxes[0], [1, 0, 11, 10])
    assert u.support.tolist() == [2, 1, 1]
    assert u.members.tolist() == [[7, 3], [8, 0], [0, 4]]
    i = intersection([a, b])
    assert len(i) == 1
    np.testing.assert_allclose(i.boxes, [[1, 0, 11, 10]])


def test_id_persists_while_one_tracker_keeps_its_id():
    box = (0, 0, 10, 10)
    # frames 1-4 one object; tracker A switches id at frame 3, tracker B at frame 4 (A kept 21 then)
    a = _table([(1, 20, *box), (2, 20, *box), (3, 21, *box), (4, 21, *box), (5, 22, *box)])
    b = _table([(1, 30, *box), (2, 30, *box), (3, 30, *box), (4, 31, *box), (5, 32, *box)])
    u = union([a, b])
    assert u.frames.tolist() == [1, 2, 3, 4, 5]
    # frames 1-4 keep one combined id; at frame 5 both trackers changed ids -> a new one
    assert u.ids[:4].tolist() == [u.ids[0]] * 4
    assert u.ids[4] != u.ids[0]


def test_new_id_when_all_change_and_ids_unique_per_frame():
    # two objects; at frame 2 tracker A swaps its ids between them, B keeps its ids
    a = _table([(1, 1, 0, 0, 10, 10), (1, 2, 50, 0, 60, 10), (2, 2, 0, 0, 10, 10), (2, 1, 50, 0, 60, 10)])
    b = _table([(1, 5, 0, 0, 10, 10), (1, 6, 50, 0, 60, 10), (2, 5, 0, 0, 10, 10), (2, 6, 50, 0, 60, 10)])
    u = union([a, b])
    f1, f2 = u.ids[u.frames == 1], u.ids[u.frames == 2]
    assert len(set(f1.tolist())) == 2 and len(set(f2.tolist())) == 2
    # each group has one vote for each of the two old ids; tie -> older id, second group takes the
    # other one: both objects keep ids without a duplicate in the frame
    assert sorted(f2.tolist()) == sorted(f1.tolist())


def test_single_tracker_union_is_identity_up_to_id_relabel():
    rng = np.random.default_rng(1)
    xy = rng.uniform(0, 500, (40, 2))
    rows = [(f, i + 1, *xy[i], *(xy[i] + 20)) for f in range(1, 4) for i in range(40)]
    t = _table(rows)
    u = union([t])
    np.testing.assert_allclose(u.boxes, t.boxes)
    # one-to-one relabelling of ids
    pairs = set(zip(t.ids.tolist(), u.ids.tolist()))
    assert len(pairs) == len(set(t.ids.tolist())) == len(set(u.ids.tolist()))


def test_svm_union_drops_masked_boxes_before_union():
    a = _table([(1, 1, 0, 0, 10, 10), (1, 2, 100, 0, 110, 10)])
    b = _table([(1, 3, 0, 0, 10, 10)])
    fused = combine([a, b], "svm-union", keep=[np.array([True, False]), np.array([True])])
    assert len(fused) == 1 and fused.support.tolist() == [2]
    with pytest.raises(InputError, match="keep"):
        combine([a, b], "svm-union")
    with pytest.raises(InputError, match="method"):
        combine([a, b], "vote")


def test_svm_union_with_model_drops_small_boxes():
    # a hand-made one-support-vector RBF "model" on height only: tall boxes score positive
    model = FPModel(mean=np.zeros(3), scale=np.ones(3), support_vectors=np.array([[40.0, 0, 0]]),
                    dual_coef=np.array([1.0]), intercept=-0.5, gamma=1e-3,
                    feature_names=("height", "overlap", "crowdedness"))
    a = _table([(1, 1, 0, 0, 10, 40), (1, 2, 100, 0, 110, 3)])
    b = _table([(1, 3, 0, 0, 10, 40), (1, 4, 300, 0, 310, 5)])
    fused = svm_union([a, b], model)
    assert len(fused) == 1
    np.testing.assert_allclose(fused.boxes, [[0, 0, 10, 40]])
    with pytest.raises(InputError, match="models"):
        svm_union([a, b], [model, model, model])


def test_svm_union_mean_margin_rule():
    # frame 1: one object seen by both trackers; a keeps it narrowly (+0.2), b rejects it (-1.0):
    # any-rule keeps a's box, the mean rule (-0.4) drops the group. A lone box of a with +0.1 stays.
    a = _table([(1, 1, 0, 0, 10, 10), (1, 2, 100, 0, 110, 10)])
    b = _table([(1, 3, 0, 0, 10, 10)])
    m_a, m_b = np.array([0.2, 0.1]), np.array([-1.0])
    seed_rule = combine([a, b], "svm-union", keep=[m_a > 0, m_b > 0])
    assert len(seed_rule) == 2
    mean_rule = combine([a, b], "svm-union", margins=[m_a, m_b])
    np.testing.assert_allclose(mean_rule.boxes, [[100, 0, 110, 10]])
    # when the mean is positive the group keeps both members' boxes (averaged position)
    both = combine([a, b], "svm-union", margins=[np.array([1.0, 0.1]), np.array([-0.5])])
    assert len(both) == 2 and both.support.tolist() == [2, 1]
    with pytest.raises(InputError, match="not both"):
        combine([a, b], "svm-union", keep=[m_a > 0, m_b > 0], margins=[m_a, m_b])
    with pytest.raises(InputError, match="margins"):
        combine([a, b], "svm-union", margins=[m_a, m_b[:0]])
    with pytest.raises(InputError, match="only used by svm-union"):
        combine([a, b], "union", margins=[m_a, m_b])


def test_svm_union_model_with_track_features_needs_ids():
    # one support vector on (height, overlap, crowdedness, track_length, track_score): long tracks positive
    from trackkit.fusion.features import FeatureConfig

    model = FPModel(mean=np.zeros(5), scale=np.ones(5), support_vectors=np.array([[10.0, 0, 0, np.log(3), 0]]),
                    dual_coef=np.array([1.0]), intercept=-0.5, gamma=0.5,
                    feature_names=("height", "overlap", "crowdedness", "track_length", "track_score"),
                    feature_config=FeatureConfig(track=True))
    a = _table([(1, 1, 0, 0, 10, 10), (2, 1, 0, 0, 10, 10), (3, 1, 0, 0, 10, 10), (2, 5, 100, 0, 110, 10)])
    fused = svm_union([a], model)           # track 5 (one row) is dropped, track 1 (three rows) kept
    assert len(fused) == 3 and np.all(fused.boxes[:, 0] == 0)
    assert len(svm_union([a], model, rule="mean")) == 3
    with pytest.raises(InputError, match="track"):
        model.features(a.frames, a.boxes)
