"""2D geometry: conversions round-trip; IoU / GIoU / DIoU against shapely and closed forms."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import box as sbox

from trackkit.geometry import boxes2d as g

coord = st.floats(-500, 500, allow_nan=False, width=32)
size = st.floats(0.5, 300, allow_nan=False, width=32)
box_st = st.tuples(coord, coord, size, size).map(lambda t: (t[0], t[1], t[0] + t[2], t[1] + t[3]))
boxes_st = st.lists(box_st, min_size=1, max_size=6).map(np.array)


@settings(max_examples=150, deadline=None)
@given(boxes_st, boxes_st)
def test_iou_matches_shapely(a, b):
    got = g.iou_matrix(a, b)
    for i, ba in enumerate(a):
        pa = sbox(*ba)
        for j, bb in enumerate(b):
            pb = sbox(*bb)
            inter = pa.intersection(pb).area
            expected = inter / (pa.area + pb.area - inter)
            assert abs(got[i, j] - expected) < 1e-9


@settings(max_examples=100, deadline=None)
@given(boxes_st, boxes_st)
def test_giou_diou_match_shapely(a, b):
    giou = g.giou_matrix(a, b)
    diou = g.diou_matrix(a, b)
    for i, ba in enumerate(a):
        pa = sbox(*ba)
        for j, bb in enumerate(b):
            pb = sbox(*bb)
            inter = pa.intersection(pb).area
            union = pa.area + pb.area - inter
            hull = pa.union(pb).envelope.area
            assert abs(giou[i, j] - (inter / union - (hull - union) / hull)) < 1e-9
            env = pa.union(pb).envelope.bounds
            diag2 = (env[2] - env[0]) ** 2 + (env[3] - env[1]) ** 2
            d2 = (pa.centroid.x - pb.centroid.x) ** 2 + (pa.centroid.y - pb.centroid.y) ** 2
            assert abs(diou[i, j] - (inter / union - d2 / diag2)) < 1e-9
    assert (giou <= g.iou_matrix(a, b) + 1e-12).all() and (giou >= -1 - 1e-12).all()


@settings(max_examples=100, deadline=None)
@given(boxes_st)
def test_conversions_round_trip(b):
    for fwd, back in [(g.xyxy_to_xywh, g.xywh_to_xyxy), (g.xyxy_to_cxcywh, g.cxcywh_to_xyxy),
                      (g.xyxy_to_xysr, g.xysr_to_xyxy), (g.xyxy_to_xyah, g.xyah_to_xyxy)]:
        np.testing.assert_allclose(back(fwd(b)), b, atol=1e-6)


def test_iou_edge_cases():
    a = np.array([[0, 0, 10, 10.0]])
    assert g.iou_matrix(a, a)[0, 0] == 1.0
    assert g.iou_matrix(a, np.array([[10, 10, 20, 20.0]]))[0, 0] == 0.0
    assert g.iou_matrix(a, np.zeros((0, 4))).shape == (1, 0)
    zero = np.array([[5, 5, 5, 5.0]])
    assert g.iou_matrix(zero, zero)[0, 0] == 0.0  # zero union -> 0, not NaN
