"""Object-list files (trackkit.priors.io): exact CSV/JSON round trips, strict file:line: field errors."""
from __future__ import annotations

import numpy as np
import pytest

from trackkit.errors import InputError
from trackkit.priors import ObjectList, ObjectListStream
from trackkit.priors.io import CSV_COLUMNS, read_object_lists, read_priors_root, write_object_lists

HEADER = ",".join(CSV_COLUMNS)


def random_list(rng, stamp, arrival, n, frame="camera"):
    boxes = rng.normal(0, 10, size=(n, 7))
    boxes[:, 3:6] = rng.uniform(0.3, 5.0, size=(n, 3))
    return ObjectList(stamp, arrival, boxes, rng.normal(0, 1, size=(n, 2)), rng.choice([1, 2, 3, 4, 8], n),
                      rng.uniform(0, 2, n), rng.integers(-1, 50, n), frame)


def random_stream(frame="camera"):
    rng = np.random.default_rng(7)
    # empty list at stamp 1, a delayed list (arrival 4), two lists sharing a stamp with different arrivals
    return ObjectListStream([random_list(rng, 0, 0, 3, frame), random_list(rng, 1, 1, 0, frame),
                             random_list(rng, 2, 4, 5, frame), random_list(rng, 2, 6, 1, frame),
                             random_list(rng, 9, 9, 2, frame)])


@pytest.mark.parametrize("ext", ["csv", "json"])
@pytest.mark.parametrize("frame", ["camera", "lidar"])
def test_round_trip_is_exact(tmp_path, ext, frame):
    stream = random_stream(frame)
    path = tmp_path / f"lists.{ext}"
    assert write_object_lists(path, stream) == stream.n_objects
    back = read_object_lists(path)
    assert back.frame == frame and len(back) == len(stream)
    for a, b in zip(stream, back):
        assert a.equals(b)  # atol=0: floats written with repr
    assert back.at(1).stamp == 1 and len(back.at(1)) == 0  # the empty list survives as a list


def test_csv_layout_names_classes_and_empty_marker(tmp_path):
    path = tmp_path / "l.csv"
    write_object_lists(path, random_stream())
    lines = path.read_text().splitlines()
    assert lines[0] == HEADER
    assert "1,1" + "," * 12 in lines  # empty list at stamp 1
    assert lines[1].split(",")[3] in ("Pedestrian", "Car", "Cyclist", "Van", "Misc")


def test_csv_reader_accepts_class_ids_any_column_order_and_comments(tmp_path):
    path = tmp_path / "l.csv"
    path.write_text("# a comment\nsigma,stamp,arrival,id,class,x,y,z,l,w,h,yaw,vx,vz\n"
                    "0.5,3,4,7,2,1,2,3,4,1.8,1.5,0.1,0.2,0.3\n\n0.1,3,4,-1,Cyclist,0,0,0,1,1,1,0,0,0\n")
    (lst,) = list(read_object_lists(path, sigma_growth=0.25))
    assert (lst.stamp, lst.arrival, lst.sigma_growth) == (3, 4, 0.25)
    np.testing.assert_array_equal(lst.classes, [2, 3])
    np.testing.assert_array_equal(lst.ids, [7, -1])
    np.testing.assert_allclose(lst.boxes3d[0], [1, 2, 3, 4, 1.8, 1.5, 0.1])
    np.testing.assert_allclose(lst.velocities[0], [0.2, 0.3])


GOOD = "0,0,1,Car,1,2,3,4,1.8,1.5,0.1,0.2,0.3,0.5"


@pytest.mark.parametrize("body, line, field, words", [
    (f"{GOOD}\n0,0,2,Car,1,2,3,4,1.8,1.5\n", 3, "yaw", "expected 14"),       # truncated row
    (f"{GOOD}\n0,0,2,Car,1,nan,3,4,1.8,1.5,0.1,0.2,0.3,0.5\n", 3, "y", "not finite"),
    (f"{GOOD}\n0,0,2,Car,1,2,3,4,1.8,1.5,0.1,inf,0.3,0.5\n", 3, "vx", "not finite"),
    (f"{GOOD}\n0,0,2,Truck2,1,2,3,4,1.8,1.5,0.1,0.2,0.3,0.5\n", 3, "class", "unknown class"),
    (f"{GOOD}\n0,0,2,99,1,2,3,4,1.8,1.5,0.1,0.2,0.3,0.5\n", 3, "class", "unknown class"),
    (f"5,5,1,Car,1,2,3,4,1.8,1.5,0.1,0.2,0.3,0.5\n{GOOD}\n", 3, "stamp", "out of order"),
    (f"{GOOD}\n1.5,2,2,Car,1,2,3,4,1.8,1.5,0.1,0.2,0.3,0.5\n", 3, "stamp", "integer"),
    (f"{GOOD}\n2,1,2,Car,1,2,3,4,1.8,1.5,0.1,0.2,0.3,0.5\n", 3, "arrival", "before stamp"),
    (f"{GOOD}\n1,1,2,Car,1,2,3,0,1.8,1.5,0.1,0.2,0.3,0.5\n", 3, "l", "> 0"),
    (f"{GOOD}\n1,1,2,Car,1,2,3,4,1.8,1.5,0.1,0.2,0.3,-0.1\n", 3, "sigma", ">= 0"),
    (f"{GOOD}\n1,1,x,Car,1,2,3,4,1.8,1.5,0.1,0.2,0.3,0.1\n", 3, "id", "integer"),
    (f"{GOOD}\n0,0" + "," * 12 + "\n", 3, "id", "empty-list row"),
])
def test_bad_csv_rows_name_file_line_field(tmp_path, body, line, field, words):
    path = tmp_path / "bad.csv"
    path.write_text(HEADER + "\n" + body)
    with pytest.raises(InputError) as err:
        read_object_lists(path)
    assert str(err.value).startswith(f"{path}:{line}: {field}: "), str(err.value)
    assert words in str(err.value)


@pytest.mark.parametrize("text, words", [
    (GOOD + "\n", "the first line must be the header"),                 # header missing
    ("stamp,arrival,id,class,x,y,z,l,w,h,yaw,vx,vz\n", "missing column(s) sigma"),
    ("stamp,arrival,id,class,x,y,z,l,w,h,yaw,vx,vz,vy,sigma\n", "exactly one of the velocity"),
    ("", "header line is required"),
])
def test_bad_csv_header(tmp_path, text, words):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read_object_lists(path)
    assert str(err.value).startswith(f"{path}:1: header: ") and words in str(err.value)


def json_doc(objects_line2):
    return ('{"frame": "camera",\n "lists": [\n  {"stamp": 0, "arrival": 0, "objects": [\n'
            '   {"id": 1, "class": "Car", "x": 1, "y": 2, "z": 3, "l": 4, "w": 1.8, "h": 1.5, "yaw": 0.1,'
            ' "vx": 0.2, "vz": 0.3, "sigma": 0.5},\n   ' + objects_line2 + "\n  ]}\n]}\n")


OBJ = '"id": 2, "x": 1, "y": 2, "z": 3, "l": 4, "w": 1.8, "h": 1.5, "yaw": 0.1, "vx": 0.2, "vz": 0.3'


@pytest.mark.parametrize("second, field, words", [
    ('{' + OBJ + ', "class": "Car"}', "sigma", "missing key"),                 # truncated object
    ('{' + OBJ + ', "class": "Car", "sigma": NaN}', "sigma", "not finite"),
    ('{' + OBJ + ', "class": "Car", "sigma": 1e999}', "sigma", "not finite"),
    ('{' + OBJ + ', "class": "Bus", "sigma": 0.1}', "class", "unknown class"),
    ('{' + OBJ + ', "class": "Car", "sigma": "0.1x"}', "sigma", "not a number"),
    ('{' + OBJ + ', "class": "Car", "sigma": "0.1"}', "sigma", "not a number"),  # strings are not numbers
])
def test_bad_json_objects_name_file_line_field(tmp_path, second, field, words):
    path = tmp_path / "bad.json"
    path.write_text(json_doc(second))
    with pytest.raises(InputError) as err:
        read_object_lists(path)
    assert str(err.value).startswith(f"{path}:5: {field}: "), str(err.value)
    assert words in str(err.value)


def test_bad_json_lists_out_of_order_and_syntax(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"frame": "camera", "lists": [\n {"stamp": 3, "arrival": 3, "objects": []},\n'
                    ' {"stamp": 2, "arrival": 2, "objects": []}\n]}\n')
    with pytest.raises(InputError, match=rf"^{path}:3: stamp: lists out of order"):
        read_object_lists(path)
    path.write_text('{"frame": "camera", "lists": [\n {"stamp": 2.5, "arrival": 3, "objects": []}\n]}\n')
    with pytest.raises(InputError, match=rf"^{path}:2: stamp: expected an integer"):
        read_object_lists(path)
    path.write_text('{"frame": "camera", "lists": [\n {"stamp": 2, "arrival": 3, "objects": [}\n]}\n')
    with pytest.raises(InputError, match=rf"^{path}:2: json: invalid JSON"):
        read_object_lists(path)
    path.write_text('{"lists": []}')
    with pytest.raises(InputError, match=rf"^{path}:1: frame: "):
        read_object_lists(path)


def test_failed_write_leaves_no_file(tmp_path):
    lst = random_list(np.random.default_rng(0), 0, 0, 2)
    out = tmp_path / "out.csv"
    with pytest.raises(InputError, match="two lists with stamp 0"):
        write_object_lists(out, ObjectListStream([lst, lst]))
    assert not out.exists() and list(tmp_path.iterdir()) == []
    bad_class = ObjectList(0, 0, lst.boxes3d, lst.velocities, np.array([2, 42]), lst.sigma, lst.ids)
    with pytest.raises(InputError, match="class id 42"):
        write_object_lists(tmp_path / "out.json", [bad_class])
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match="format"):
        write_object_lists(tmp_path / "out.txt", [lst])


def test_read_priors_root_finds_csv_or_json_and_errors_clearly(tmp_path):
    stream = random_stream()
    write_object_lists(tmp_path / "0003.json", stream)
    write_object_lists(tmp_path / "0004.csv", stream)
    assert len(read_priors_root(tmp_path, "0003")) == len(read_priors_root(tmp_path, "0004")) == len(stream)
    with pytest.raises(InputError, match=r"priors: no object-list file 0005.csv or 0005.json"):
        read_priors_root(tmp_path, "0005")
    write_object_lists(tmp_path / "0003.csv", stream)
    with pytest.raises(InputError, match="both 0003.csv and 0003.json"):
        read_priors_root(tmp_path, "0003")
    with pytest.raises(InputError, match="folder not found"):
        read_priors_root(tmp_path / "nope", "0003")
