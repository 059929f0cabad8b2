"""MOT file parsing: strict errors name file, line and field; documented acceptances hold."""
import numpy as np
import pytest

from trackkit.errors import InputError
from trackkit.io.mot import find_sequences, iter_mot_detections, read_mot, results_table, write_mot_results
from trackkit.trackers import make_tracker, run_frames

GOOD = "1,-1,10,20,30,40,0.9,-1,-1,-1\n1,-1,100,20,30,40,0.8,-1,-1,-1\n3,-1,12,22,30,40,0.95,-1,-1,-1\n"


def write(tmp_path, text, name="det.txt"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("text,line,field", [
    ("1,-1,10,20,30,40,0.9\n2,-1,10,20,3", 2, "h"),              # truncated line
    ("1,-1,10,20,30,40,0.9\n2,-1,ten,20,30,40,0.9\n", 2, "x"),    # text in a numeric field
    ("1,-1,10,20,nan,40,0.9\n", 1, "w"),                          # NaN
    ("1,-1,10,20,30,-4,0.9\n", 1, "h"),                           # negative size
    ("1,-1,10,20,30,40,inf\n", 1, "score"),                       # inf
    ("1.5,-1,10,20,30,40,0.9\n", 1, "frame"),                     # fractional frame
])
def test_bad_lines_name_file_line_field(tmp_path, text, line, field):
    p = write(tmp_path, text)
    with pytest.raises(InputError) as err:
        read_mot(p, "det")
    assert err.value.line == line and err.value.field == field and err.value.path == str(p)
    assert str(err.value).startswith(f"{p}:{line}: {field}:")


def test_reads_boxes_as_xyxy_and_keeps_row_index(tmp_path):
    t = read_mot(write(tmp_path, GOOD))
    np.testing.assert_allclose(t.boxes[0], [10, 20, 40, 60])
    assert t.frames.tolist() == [1, 1, 3] and t.rows.tolist() == [0, 1, 2] and t.lines.tolist() == [1, 2, 3]


def test_unsorted_frames_are_accepted_and_sorted_stably(tmp_path):
    text = "3,-1,1,1,5,5,0.9\n1,-1,2,2,5,5,0.8\n3,-1,3,3,5,5,0.7\n1,-1,4,4,5,5,0.6\n"
    t = read_mot(write(tmp_path, text))
    assert t.frames.tolist() == [1, 1, 3, 3]
    assert t.rows.tolist() == [1, 3, 0, 2]  # index = original data row
    frames = dict(iter_mot_detections(tmp_path / "det.txt"))
    assert sorted(frames) == [1, 2, 3] and len(frames[2]) == 0  # empty frame in between is yielded
    assert frames[3].index.tolist() == [0, 2]


def test_blank_lines_comments_spaces_and_whitespace_separated(tmp_path):
    text = "# comment\n\n1, -1, 10, 20, 30, 40, 0.9\n2 -1 10 20 30 40 0.9\n"
    t = read_mot(write(tmp_path, text))
    assert len(t) == 2 and t.lines.tolist() == [3, 4]


def test_empty_file_reads_as_empty_table(tmp_path):
    t = read_mot(write(tmp_path, ""))
    assert len(t) == 0 and list(iter_mot_detections(tmp_path / "det.txt")) == []


def test_sequence_layouts(tmp_path):
    (tmp_path / "A").mkdir()
    write(tmp_path / "A", GOOD)
    (tmp_path / "B" / "det").mkdir(parents=True)
    (tmp_path / "B" / "gt").mkdir(parents=True)
    write(tmp_path / "B" / "det", GOOD)
    write(tmp_path / "B" / "gt", "1,1,10,20,30,40,1,1,1\n", "gt.txt")
    (tmp_path / "B" / "seqinfo.ini").write_text("[Sequence]\nseqLength=5\n")
    seqs = find_sequences(tmp_path)
    assert sorted(seqs) == ["A", "B"] and seqs["A"].gt is None and seqs["B"].length == 5
    assert find_sequences(tmp_path / "A")["A"].det == tmp_path / "A" / "det.txt"


def test_results_round_trip(tmp_path):
    t = make_tracker("sort")
    results = list(run_frames(t, iter_mot_detections(write(tmp_path, GOOD * 1))))
    out = tmp_path / "res.txt"
    n = write_mot_results(out, results)
    back = read_mot(out, "result")
    mem = results_table(results)
    assert n == len(back) == len(mem)
    np.testing.assert_allclose(back.boxes, mem.boxes, atol=1e-3)


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    out = tmp_path / "res.txt"

    def bad():
        yield 1, make_tracker("sort").update(None)
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        write_mot_results(out, bad())
    assert list(tmp_path.iterdir()) == []
