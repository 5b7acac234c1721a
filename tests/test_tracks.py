"""The one track reader (ssagcn.io.tracks): every file layout a user may have gives the same rows,
property-tested with hypothesis; DataFrames by column name; string ids kept as given; errors name
the source and the line or row."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ssagcn.inference.predict import Predictor
from ssagcn.io.tracks import DataFormatError, read_tracks

# unique (frame, ped) pairs with finite coordinates, as a file would hold them
rows_strategy = st.lists(
    st.tuples(st.integers(0, 10_000), st.integers(0, 500),
              st.floats(-1e6, 1e6, allow_nan=False), st.floats(-1e6, 1e6, allow_nan=False)),
    min_size=1, max_size=40, unique_by=lambda r: (r[0], r[1]),
)


def render(rows, sep: str, header: bool, order: tuple[int, ...], bom: bool, crlf: bool, names=("frame", "ped", "x", "y")) -> bytes:
    lines = []
    if header:
        lines.append(sep.join(names[i] for i in order))
    lines += [sep.join(repr(float(r[i])) if i >= 2 else str(r[i]) for i in order) for r in rows]
    text = ("\r\n" if crlf else "\n").join(lines) + "\n"
    return (b"\xef\xbb\xbf" if bom else b"") + text.encode()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rows=rows_strategy, sep=st.sampled_from([" ", "\t", ",", ";", "  "]), bom=st.booleans(), crlf=st.booleans(),
       header=st.booleans(), order=st.permutations([0, 1, 2, 3]), suffix=st.sampled_from([".txt", ".csv", ".tsv"]))
def test_every_layout_reads_the_same_rows(tmp_path, rows, sep, bom, crlf, header, order, suffix):
    if not header:
        order = (0, 1, 2, 3)  # without a header the columns are frame ped x y
    path = tmp_path / f"t{suffix}"
    path.write_bytes(render(rows, sep, header, tuple(order), bom, crlf))
    got = read_tracks(path)
    np.testing.assert_array_equal(got.data, np.asarray(rows, dtype=np.float64))
    assert got.labels is None


@settings(max_examples=40, deadline=None)
@given(rows=rows_strategy, order=st.permutations(["frame", "ped", "x", "y"]))
def test_dataframe_by_column_name_equals_array(rows, order):
    df = pd.DataFrame(rows, columns=["frame", "ped", "x", "y"])[list(order)]
    np.testing.assert_array_equal(read_tracks(df).data, read_tracks(np.asarray(rows, dtype=np.float64)).data)


@settings(max_examples=40, deadline=None)
@given(rows=rows_strategy, line=st.integers(0, 39), what=st.sampled_from(["nan", "inf", "abc", "drop"]))
def test_a_bad_line_is_named(tmp_path_factory, rows, line, what):
    line = line % len(rows)
    text = render(rows, " ", False, (0, 1, 2, 3), False, False).decode().splitlines()
    cells = text[line].split()
    if what == "drop":
        cells = cells[:3]
    else:
        cells[2] = what
    text[line] = " ".join(cells)
    path = tmp_path_factory.mktemp("bad") / "t.txt"
    path.write_text("\n".join(text) + "\n")
    if what == "drop" and line == 0 and len(rows) > 1:
        expected = 2  # the first line sets the width; the next one is the odd one out
    else:
        expected = line + 1
    with pytest.raises(DataFormatError, match=rf"t\.txt:{expected}:"):
        read_tracks(path)


def test_string_ids_are_kept_and_shown_in_the_outputs(tmp_path):
    rng = np.random.default_rng(0)
    names = ["alice", "bob", "zoë"]
    lines = ["frame,agent_id,x,y"]
    for f in range(10):
        for k, name in enumerate(names):
            lines.append(f"{f * 10},{name},{k + 0.4 * f + rng.normal(0, 0.01):.4f},{0.1 * k:.4f}")
    path = tmp_path / "named.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    tracks = read_tracks(path)
    assert tracks.labels.tolist() == names and [tracks.label(p) for p in (0, 1, 2)] == names
    fc = Predictor.from_pretrained("zara1").predict(path, samples=2)
    assert sorted({r["ped"] for r in fc.rows()}) == names
    assert fc.ids == names  # in ped_ids order (sorted indices into labels)
    numbered = Predictor.from_pretrained("zara1").predict([[f * 10, p, p + 0.4 * f, 0.0] for f in range(8) for p in (7, 3)])
    assert numbered.ids == [3, 7] and all(type(i) is int for i in numbered.ids)
    doc = fc.to_json(tmp_path / "f.json").read_text(encoding="utf-8")
    assert '"ped": "zo\\u00eb"' in doc or '"ped": "zoë"' in doc


def test_a_tracker_header_of_timestamp_and_object_id_is_read_and_the_names_are_listed(tmp_path):
    """`timestamp,object_id,x,y` (a tracker's export) reads as frame, ped, x, y, from a file and a
    DataFrame alike; a header without any frame name lists the names it takes (trial 8: "lacks a
    column 'frame'" with nothing more)."""
    rows = [[0.0, 3, 1.0, 2.0], [0.4, 3, 1.5, 2.0]]
    path = tmp_path / "t.csv"
    path.write_text("timestamp,object_id,x,y\n" + "".join(f"{f},{p},{x},{y}\n" for f, p, x, y in rows))
    np.testing.assert_array_equal(read_tracks(path).data, rows)
    assert read_tracks(path).frame_name == "timestamp"
    frame = pd.DataFrame(rows, columns=["t", "object_id", "x", "y"])
    np.testing.assert_array_equal(read_tracks(frame).data, rows)
    assert read_tracks(frame).frame_name == "t"
    # times in seconds at 10 Hz without fps: a note that their step is read as 0.4 s (at 0.4 s none)
    fast = [[0.1 * f, p, 0.13 * f, float(p)] for f in range(12) for p in (1, 2)]
    path.write_text("timestamp,id,x,y\n" + "".join(f"{f:.1f},{p},{x},{y}\n" for f, p, x, y in fast))
    fc = Predictor.from_pretrained("zara1").predict(path, samples=0)
    assert [n for n in fc.notes if "named 'timestamp'" in n and "give --fps 1 (fps=1)" in n]
    assert not [n for n in Predictor.from_pretrained("zara1").predict(path, samples=0, fps=1).notes if "named" in n]
    # milliseconds at 2.5 Hz: the note names --fps 1000, which reads them (re-check 10: it named only --fps 1)
    ms = [[400 * f, p, 0.52 * f, float(p)] for f in range(12) for p in (1, 2)]
    path.write_text("timestamp,id,x,y\n" + "".join(f"{f},{p},{x},{y}\n" for f, p, x, y in ms))
    zara1 = Predictor.from_pretrained("zara1")
    assert [n for n in zara1.predict(path, samples=0).notes if "milliseconds, --fps 1000" in n]
    assert not [n for n in zara1.predict(path, samples=0, fps=1000).notes if "named" in n]
    path.write_text("when,id,x,y\n0,1,0,0\n")
    with pytest.raises(DataFormatError, match=r"lacks a column 'frame' \(or one of frame_id, timestamp, time, t\)"):
        read_tracks(path)
    with pytest.raises(DataFormatError, match=r"no column 'frame' \(or one of frame_id, timestamp, time, t\)"):
        read_tracks(pd.DataFrame({"when": [0], "id": [1], "x": [0.0], "y": [0.0]}))


def test_errors_name_the_source(tmp_path):
    with pytest.raises(DataFormatError, match=r"header .* lacks a column 'ped'"):
        read_tracks(pd.DataFrame({"frame": [0], "x": [0.0], "y": [0.0]}).pipe(lambda d: _write(tmp_path, d)))
    with pytest.raises(DataFormatError, match=r"DataFrame: no column 'ped'"):
        read_tracks(pd.DataFrame({"frame": [0], "x": [0.0], "y": [0.0]}))
    latin = tmp_path / "latin.txt"
    latin.write_bytes(b"0 1 1.0 2.0\n10 1 \xe9 2.0\n")
    with pytest.raises(DataFormatError, match=r"latin\.txt:2: not UTF-8"):
        read_tracks(latin)
    with pytest.raises(DataFormatError, match=r"tracks: row 1: pedestrian 1 appears twice in frame 0 \(also row 0\)"):
        read_tracks([[0, 1, 0, 0], [0, 1, 1, 1]])
    with pytest.raises(DataFormatError, match=r"row 1: pedestrian 54 appears twice"):  # not 54.0 (trial 9)
        read_tracks(pd.DataFrame({"frame": [0, 0], "ped": [54.0, 54.0], "x": [0.0, 1.0], "y": [0.0, 1.0]}))
    with pytest.raises(DataFormatError, match=r"pedestrian anna appears twice"):
        read_tracks(pd.DataFrame({"frame": [0, 0], "ped": ["anna", "anna"], "x": [0.0, 1.0], "y": [0.0, 1.0]}))
    with pytest.raises(FileNotFoundError, match="not found"):
        read_tracks(tmp_path / "none.txt")


def _write(tmp_path, df):
    path = tmp_path / "h.csv"
    df.to_csv(path, index=False)
    return path


def test_coordinates_beyond_the_accepted_range_are_refused(tmp_path):
    path = tmp_path / "utm.txt"
    path.write_text("0 1 412345.5 5412345.5\n10 1 4.1e19 5412345.9\n")
    with pytest.raises(DataFormatError, match=r"utm\.txt:2: coordinate 4.1e\+19 is beyond the accepted range"):
        read_tracks(path)
    assert read_tracks([[0, 1, 412345.5, 5412345.5]]).data.shape == (1, 4)  # UTM-like values are fine


@pytest.mark.parametrize("text, error", [
    # a tab file's empty cell (white space runs are one separator) is not read as the next column's value
    ("frame\tped\tx\ty\tconf\n0\t1\t1.5\t2.0\t0.9\n10\t1\t\t2.1\t0.8\n", r"t\.txt:3: 4 cells where the header \(line 1\) has 5"),
    # a row with more (or fewer) cells than the header would shift or drop columns
    ("frame ped x y\n0 ped 3 0.0 5.0\n", r"t\.txt:2: 5 cells where the header \(line 1\) has 4"),
    ("frame,ped,x,y\n0,1,1,2\n10,1,5,3,7\n", r"t\.txt:3: 5 cells where the header \(line 1\) has 4"),
    ("frame,ped,x,y\n0,1,1,2\n10,1,5\n", r"t\.txt:3: 3 cells where the header"),
    # a missing id would merge unassigned detections into one track
    ("frame,ped,x,y\n0,,0.0,0.0\n10,,5.0,8.0\n", r"t\.txt:2: the pedestrian id is missing"),
    # two spellings of one number: one pedestrian written two ways, or two that would merge
    ("frame,ped,x,y\n0,7.0,1,2\n10,7,5,3\n", r"t\.txt:3: pedestrian id '7' is the number of id '7\.0' \(line 2\)"),
])
def test_malformed_rows_are_refused_by_line(tmp_path, text, error):
    path = tmp_path / "t.txt"
    path.write_text(text)
    with pytest.raises(DataFormatError, match=error):
        read_tracks(path)


def test_ids_a_number_would_change_stay_text(tmp_path):
    path = tmp_path / "ids.csv"
    path.write_text("frame,ped,x,y\n0,007,1,2\n10,7,5,3\n0,9007199254740993,0,0\n0,9007199254740992,9,9\n")
    tracks = read_tracks(path)
    assert tracks.labels.tolist() == ["007", "7", "9007199254740992", "9007199254740993"]
    assert [tracks.label(p) for p in tracks.data[:, 1]] == ["007", "7", "9007199254740993", "9007199254740992"]
    # integers beyond 2^53 given as numbers cannot be told apart in float64: refused, not merged
    with pytest.raises(DataFormatError, match=r"row 0: pedestrian id 9007199254740993 is beyond 2\^53"):
        read_tracks([[0, 2**53 + 1, 0.0, 0.0], [0, 2**53, 5.0, 5.0]])
    assert read_tracks([[0, 2**53, 0.0, 0.0]]).data[0, 1] == 2.0**53  # exact: accepted
    # a trailing separator shifts nothing
    trailing = tmp_path / "trailing.csv"
    trailing.write_text("frame,ped,x,y,\n0,1,1.5,2,\n")
    np.testing.assert_array_equal(read_tracks(trailing).data, [[0, 1, 1.5, 2]])


def test_a_hash_starts_an_id_after_an_id_first_header(tmp_path):
    path = tmp_path / "hash.csv"
    path.write_text("# written by a tracker\nped,frame,x,y\n#1,0,1,2\n#2,0,3,3\np3,0,4,4\n")
    tracks = read_tracks(path)
    assert tracks.labels.tolist() == ["#1", "#2", "p3"] and len(tracks.data) == 3


def test_a_dataframe_is_refused_where_a_file_header_would_be():
    with pytest.raises(DataFormatError, match=r"columns \['id', 'track_id'\] all name the ped column"):
        read_tracks(pd.DataFrame({"frame": [0], "id": [1], "track_id": [2], "x": [0.0], "y": [0.0]}))
    with pytest.raises(DataFormatError, match=r"columns \['x', 'X'\] all name the x column"):
        read_tracks(pd.DataFrame({"frame": [0], "ped": [1], "x": [0.0], "X": [1.0], "y": [0.0]}))
    for missing in (pd.array([1, None], dtype="Int64"), ["a", None]):
        with pytest.raises(DataFormatError, match=r"DataFrame: row 1: the pedestrian id is missing"):
            read_tracks(pd.DataFrame({"frame": [0, 1], "ped": missing, "x": [0.0, 1.0], "y": [0.0, 1.0]}))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rows=rows_strategy, column=st.sampled_from(["class", "Type", "agent_type", "camera", "scene_id", "video"]),
       values=st.lists(st.sampled_from(["person", "car", "bicycle", "A", "B", "0", "2"]), min_size=2, max_size=4,
                       unique=True),
       as_frame=st.booleans())
def test_a_column_of_agent_kinds_or_scenes_with_several_values_is_refused(tmp_path, rows, column, values, as_frame):
    """A multi-class tracker's class column or a multi-camera table's scene column would otherwise be
    ignored: cars forecast as walkers, two cameras' people as one crowd. Refused wherever the column
    holds more than one value, and read as before where it holds one."""
    top = max(r[0] for r in rows)
    rows = rows + [(top + 1 + i, 0, 0.0, 0.0) for i in range(max(0, len(values) - len(rows)))]  # a row per value
    group = [values[i % len(values)] for i in range(len(rows))]
    df = pd.DataFrame(rows, columns=["frame", "ped", "x", "y"]).assign(**{column: group})
    path = tmp_path / "t.csv"
    df.to_csv(path, index=False)
    source = df if as_frame else path
    with pytest.raises(DataFormatError, match=f"column '{column}' holds {len(values)} (kinds of agent|scenes)"):
        read_tracks(source)
    one = df.assign(**{column: values[0]})
    one.to_csv(path, index=False)
    np.testing.assert_array_equal(read_tracks(one if as_frame else path).data, np.asarray(rows, dtype=np.float64))


def test_the_fix_for_mixed_kinds_names_the_pedestrians_value_and_names_are_not_kinds(tmp_path):
    df = pd.DataFrame({"frame": [0, 0, 0, 10, 10, 10], "track_id": [1, 2, 3, 1, 2, 3], "x": [0, 1, 2, 0.5, 1.5, 2.5],
                       "y": [0.0] * 6, "class": ["car", "Pedestrian", "car"] * 2})
    with pytest.raises(DataFormatError, match=r"2 kinds of agent \('car' 4 rows, 'Pedestrian' 2 rows\).*"
                                              r"df\[df\['class'\] == 'Pedestrian'\]"):
        read_tracks(df)
    # a label per pedestrian names people, not kinds: read as before (and so is a label shared by two)
    named = df.drop(columns="class").assign(label=["anna", "bob", "carl"] * 2)
    assert read_tracks(named).data.shape == (6, 4)
    with pytest.raises(DataFormatError, match="column 'label' holds 2 kinds"):
        read_tracks(named.assign(label=["ped", "ped", "car"] * 2))
    # the command line: one line, exit 2, naming the file and the column
    path = tmp_path / "two_cameras.csv"
    df.drop(columns="class").assign(camera=["north", "north", "south"] * 2).to_csv(path, index=False)
    from ssagcn.cli import main as cli_main
    assert cli_main(["predict", "--pretrained", "zara1", "--input", str(path), "--output", str(tmp_path / "f.csv")]) == 2
    assert not (tmp_path / "f.csv").exists()


@pytest.mark.parametrize("frames", ["iso", "clock", "datetime64"])
def test_dates_or_times_of_day_as_frames_say_how_to_write_them(tmp_path, frames):
    times = pd.date_range("2026-12-18 08:00", periods=3, freq="400ms")
    if frames == "datetime64":
        source = pd.DataFrame({"frame": times, "id": 1, "x": [0.0, 0.5, 1.0], "y": 0.0})
    else:
        text = [t.isoformat() if frames == "iso" else t.strftime("%H:%M:%S.%f") for t in times]
        source = tmp_path / "t.csv"
        source.write_text("timestamp,id,x,y\n" + "".join(f"{t},1,{0.5 * i},0\n" for i, t in enumerate(text)))
    with pytest.raises(DataFormatError, match=r"frame is not a number: .*write them as seconds .* give --fps 1"):
        read_tracks(source)
    with pytest.raises(DataFormatError) as err:  # a coordinate that is text gets no such hint
        read_tracks(pd.DataFrame({"frame": [0, 1], "id": 1, "x": ["08:00", "1"], "y": 0.0}))
    assert "seconds" not in str(err.value)


@pytest.mark.parametrize("as_array", [False, True])
def test_frames_beyond_2_53_are_refused_with_the_fix(tmp_path, as_array):
    """Nanosecond times (ROS) as frames: float64 rounds them, so the forecast's frames would be
    written back rounded (1.734567894434568e+18) and not join the input (trial 9). Refused."""
    ns = 1_734_567_894_434_567_891
    if as_array:
        source = np.array([[ns, 1, 0, 0], [ns + 400_000_000, 1, 0.5, 0]], dtype=np.int64)
    else:
        source = tmp_path / "ros.csv"
        source.write_text(f"frame,id,x,y\n{ns},1,0,0\n{ns + 400_000_000},1,0.5,0\n")
    shown = r"(17345678944345\d+|1.7345678944345\d+e\+18)"  # as the file writes it, or as float64 holds it
    with pytest.raises(DataFormatError, match=rf"frame {shown} is beyond 2\^53.*subtract the first frame"):
        read_tracks(source)
    ok = np.array([[2**53 - 1, 1, 0, 0]], dtype=np.int64)
    assert read_tracks(ok).data[0, 0] == 2**53 - 1


@pytest.mark.parametrize("header, message", [
    ("frame,timestamp,ped,x,y", r"names the frame column twice \(frame, timestamp\): rename the one that is not it"),
    ("frame,ped,x,y,t", r"names the frame column twice \(frame, t\)"),
    ("frame,id,track_id,x,y", r"names the ped column twice \(id, track_id\)"),
    ("frame,ped,x [m],y [m]", r"lacks a column 'x'; rename 'x \[m\]' to x$"),
    ("frame,ped,px,py", r"lacks a column 'x'; the columns are taken by name: frame \(frame, frame_id, .*; x \(x\); y \(y\)"),
])
def test_a_trackers_header_that_is_not_read_says_what_to_rename(tmp_path, header, message):
    """Common tracker headers (a frame number and a timestamp, a heading called t, two id columns,
    units in the names): each refusal says which column to rename (before: "names the frame column
    twice", "lacks a column 'x'"; trial 9)."""
    path = tmp_path / "h.csv"
    width = len(header.split(","))
    path.write_text(header + "\n" + ",".join(["1"] * width) + "\n")
    with pytest.raises(DataFormatError, match=message):
        read_tracks(path)
    frame_hint = message.split(";")[-1].lstrip().rstrip("$") if "lacks" in message else r"all name the \w+ column; keep one"
    with pytest.raises(DataFormatError, match=frame_hint):  # a DataFrame of those columns: the same advice
        read_tracks(pd.DataFrame([[1] * width], columns=header.split(",")))


@pytest.mark.parametrize("column, hint", [("pos_x", "rename 'pos_x' to x"), ("timestamp_ms", "rename 'timestamp_ms' to "
                                                                                              "timestamp")])
def test_a_dataframe_column_named_with_a_prefix_or_units_gets_a_rename_hint(column, hint):
    cols = {"pos_x": ["frame", "ped", "pos_x", "y"], "timestamp_ms": ["timestamp_ms", "ped", "x", "y"]}[column]
    with pytest.raises(DataFormatError, match=rf"{hint} \(e\.g\. df\.rename"):
        read_tracks(pd.DataFrame([[0, 1, 0.0, 0.0]], columns=cols))


def test_an_empty_last_cell_of_an_extra_column_is_read(tmp_path):
    """pandas writes a missing value of a last extra column as an empty cell (`10,1,1.1,2.0,`): the
    row has all its cells, so it is read (before: "4 cells where the header has 5"; re-check 9);
    an empty y is still an error, named."""
    df = pd.DataFrame({"frame": [0, 10], "ped": [1, 1], "x": [1.0, 1.1], "y": [2.0, 2.0], "conf": [0.9, None]})
    path = tmp_path / "t.csv"
    df.to_csv(path, index=False)
    assert path.read_text().splitlines()[-1] == "10,1,1.1,2.0,"
    np.testing.assert_array_equal(read_tracks(path).data, [[0, 1, 1.0, 2.0], [10, 1, 1.1, 2.0]])
    path.write_text("frame,ped,x,y\n0,1,1.0,2.0\n10,1,1.1,\n")
    with pytest.raises(DataFormatError, match=r"t\.csv:3: y is not a number: ''"):
        read_tracks(path)
