"""ObjectList / ObjectListStream (seed 000 eq. 1): validation, propagation, at(t) with delays and rates."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trackkit.errors import InputError
from trackkit.priors import ObjectList, ObjectListStream


def make(stamp=0, arrival=None, n=2, frame="camera", growth=0.0, offset=0.0):
    boxes = np.array([[1.0 + offset, 1.5, 10.0, 4.0, 1.8, 1.5, 0.1],
                      [-3.0 + offset, 1.7, 20.0, 0.8, 0.6, 1.7, -1.0]])[:n]
    vel = np.array([[0.5, 1.0], [-0.2, 0.0]])[:n]
    return ObjectList(stamp, stamp if arrival is None else arrival, boxes, vel, np.array([2, 1])[:n],
                      np.array([0.3, 0.1])[:n], np.array([5, -1])[:n], frame, growth)


def test_propagate_hand_values_camera():
    lst = make(stamp=4, growth=0.05)
    p = lst.propagate(7)
    assert p.stamp == 7 and p.arrival == 7 and p.source_stamp == 4 and p.age == 3
    # camera frame: (vx, vz) moves x and z, y (height axis) untouched
    np.testing.assert_allclose(p.boxes3d[0], [1.0 + 1.5, 1.5, 10.0 + 3.0, 4.0, 1.8, 1.5, 0.1])
    np.testing.assert_allclose(p.boxes3d[1], [-3.0 - 0.6, 1.7, 20.0, 0.8, 0.6, 1.7, -1.0])
    np.testing.assert_allclose(p.sigma, [0.3 + 0.15, 0.1 + 0.15])
    np.testing.assert_array_equal(p.classes, lst.classes)
    np.testing.assert_array_equal(p.ids, lst.ids)
    # the original is untouched (frozen, arrays copied)
    assert lst.boxes3d[0, 0] == 1.0 and lst.stamp == 4


def test_propagate_lidar_moves_x_y():
    p = make(stamp=0, frame="lidar").propagate(2)
    np.testing.assert_allclose(p.boxes3d[0, :3], [2.0, 3.5, 10.0])


def test_propagate_override_growth_and_backwards():
    lst = make(stamp=5, arrival=6)
    p = lst.propagate(9, sigma_growth=0.1)
    np.testing.assert_allclose(p.sigma, [0.7, 0.5])
    back = lst.propagate(3)
    assert back.stamp == 3 and back.arrival == 6  # arrival never moves before the list was received
    np.testing.assert_allclose(back.boxes3d[0, [0, 2]], [0.0, 8.0])
    assert lst.propagate(5) is lst


@settings(max_examples=60, deadline=None)
@given(a=st.integers(-50, 50), b=st.integers(-50, 50), g=st.floats(0, 1), frame=st.sampled_from(["camera", "lidar"]))
def test_propagate_composes(a, b, g, frame):
    lst = make(stamp=100, arrival=100, frame=frame, growth=g)
    two = lst.propagate(100 + a).propagate(100 + a + b)
    one = lst.propagate(100 + a + b)
    assert two.stamp == one.stamp
    np.testing.assert_allclose(two.boxes3d, one.boxes3d, atol=1e-9)
    if a * b >= 0:  # sigma grows with |dt|: additive for steps in one direction
        np.testing.assert_allclose(two.sigma, one.sigma, atol=1e-9)
    assert two.source_stamp == 100


def test_subset_empty_len():
    lst = make()
    assert len(lst) == 2
    assert len(lst.subset(np.array([True, False]))) == 1
    s = lst.subset([1])
    assert s.ids.tolist() == [-1] and s.classes.tolist() == [1]
    assert len(lst.of_class(2)) == 1
    e = ObjectList.empty(3)
    assert len(e) == 0 and e.stamp == 3 and e.arrival == 3 and e.boxes3d.shape == (0, 7)
    assert len(e.propagate(10)) == 0
    assert ObjectList.empty(3, 5, frame="lidar").frame == "lidar"
    with pytest.raises(InputError, match="mask"):
        lst.subset(np.array([True]))


@pytest.mark.parametrize("kwargs,field", [
    ({"boxes3d": np.zeros((2, 6))}, "boxes3d"),
    ({"boxes3d": [[0, 0, np.nan, 1, 1, 1, 0]] * 2}, "boxes3d"),
    ({"boxes3d": [[0, 0, 0, 1, -1, 1, 0]] * 2}, "boxes3d"),
    ({"velocities": np.zeros((1, 2))}, "velocities"),
    ({"velocities": [[np.inf, 0], [0, 0]]}, "velocities"),
    ({"sigma": [0.1, -0.1]}, "sigma"),
    ({"sigma": [0.1]}, "sigma"),
    ({"classes": [2.5, 1]}, "classes"),
    ({"ids": [1, 2, 3]}, "ids"),
    ({"arrival": -1}, "arrival"),
    ({"stamp": 1.5}, "stamp"),
    ({"frame": "world"}, "frame"),
    ({"sigma_growth": -1.0}, "sigma_growth"),
])
def test_validation(kwargs, field):
    base = {"stamp": 0, "arrival": 0, "boxes3d": make().boxes3d, "velocities": np.zeros((2, 2)),
            "classes": [2, 1], "sigma": [0.1, 0.2], "ids": [1, 2]}
    base.update(kwargs)
    with pytest.raises(InputError) as err:
        ObjectList(**base)
    assert err.value.field == field
    assert str(err.value).startswith(f"{field}: ")


def test_stream_at_delay():
    # lists every frame, delayed by 2: at t the list stamped t-2 is used, propagated by 2 frames
    stream = ObjectListStream([make(stamp=s, arrival=s + 2, offset=10.0 * s) for s in range(6)])
    assert len(stream) == 6
    assert len(stream.at(0)) == 0 and len(stream.at(1)) == 0
    assert stream.at(1).stamp == 1
    for t in range(2, 10):
        src = min(t - 2, 5)
        p = stream.at(t)
        assert p.stamp == t and p.source_stamp == src and p.age == t - src
        np.testing.assert_allclose(p.boxes3d[0, 0], 1.0 + 10.0 * src + 0.5 * (t - src))
        assert stream.latest(t).stamp == src


def test_stream_at_low_rate():
    # lists every 3 frames (stamps 0, 3, 6, 9), no delay: frames in between reuse the last one
    stream = ObjectListStream([make(stamp=s) for s in (9, 0, 6, 3)])  # input order does not matter
    assert stream.stamps.tolist() == [0, 3, 6, 9]
    used = [stream.at(t).source_stamp for t in range(12)]
    assert used == [0, 0, 0, 3, 3, 3, 6, 6, 6, 9, 9, 9]
    np.testing.assert_allclose(stream.at(5).boxes3d[0, 2], 10.0 + 2 * 1.0)


def test_stream_max_stamp_not_latest_arrival():
    # a fresh list arrives (stamp 5, arrival 5) before an old straggler (stamp 2, arrival 7):
    # at t >= 7 the fresher stamp still wins
    old = make(stamp=2, arrival=7, offset=100.0)
    fresh = make(stamp=5, arrival=5)
    stream = ObjectListStream([old, fresh])
    assert [lst.stamp for lst in stream] == [5, 2]  # sorted by arrival
    assert stream.at(6).source_stamp == 5
    assert stream.at(8).source_stamp == 5
    # stamp ties: the later arrival wins
    late_dup = make(stamp=5, arrival=9, offset=50.0)
    stream = ObjectListStream([old, fresh, late_dup])
    assert stream.at(8).boxes3d[0, 0] == pytest.approx(1.0 + 0.5 * 3)
    assert stream.at(9).boxes3d[0, 0] == pytest.approx(51.0 + 0.5 * 4)


def test_stream_validation():
    with pytest.raises(InputError, match="mix frames"):
        ObjectListStream([make(frame="lidar"), make(frame="camera")])
    with pytest.raises(InputError):
        ObjectListStream([make()], frame="lidar")
    with pytest.raises(InputError, match="not an ObjectList"):
        ObjectListStream([1])
    empty = ObjectListStream([])
    assert len(empty) == 0 and empty.frame == "camera" and len(empty.at(4)) == 0
    assert ObjectListStream([], frame="lidar").at(0).frame == "lidar"


def test_stream_at_is_fast():
    import time

    stream = ObjectListStream([make(stamp=s, arrival=s + 1) for s in range(20000)])
    t0 = time.perf_counter()
    for t in range(0, 20000, 7):
        stream.latest(t)
    assert time.perf_counter() - t0 < 0.5
