"""The one track reader: ``frame ped x y`` observations from a file, an array or a DataFrame, for
training, evaluation and prediction alike.

Files: ``.txt`` / ``.csv`` / ``.tsv`` (or any other name), separated by commas, semicolons or runs
of white space (tabs and spaces), with or without a header line,
UTF-8 with or without a byte-order mark, LF or CRLF line ends; lines starting with ``#`` are
comments, except after a header whose first column is the id, where ``#`` may start an id ("#3")
and only the lines before the header are comments. A header names the columns, in any order,
extra columns ignored: ``frame``, ``x``, ``y`` and the pedestrian id as ``ped`` (or ``id``,
``ped_id``, ``agent_id``, ``track_id``). Two kinds of extra column are read, because ignoring them
would be a wrong answer: one that names each row's kind of agent (``class``, ``label``, ...) or its
scene (``camera``, ``scene_id``, ...) with more than one value is an error (a car forecast as a
walker; two cameras' people seen as one crowd, :data:`GROUP_COLUMNS`). Without a header the first
four columns are ``frame ped x y``. Every row has as many cells as the header (or the first row), trailing empty
cells aside: a cell lost or added would shift the columns.

Pedestrian ids may be numbers or strings: string ids are numbered in sorted order for the model and
kept as given (without surrounding spaces) in :attr:`Tracks.labels` (outputs show them). Numeric
ids are kept as text too where a number would change them (a leading zero, ``007``, or an integer
beyond 2^53); two spellings of one number (``7`` and ``7.0``) and a missing id are errors. Every
error names the source and the line (or row) and what is wrong.
"""

from __future__ import annotations

import csv
import dataclasses
from collections import Counter
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

COLUMNS = ("frame", "ped", "x", "y")
#: the largest coordinate magnitude accepted (metres or pixels): far beyond any recording (UTM
#: northings are below 1e7), and small enough that differences stay exact in float64
MAX_COORDINATE = 1e9
#: header names accepted for the pedestrian id column
PED_ALIASES = ("ped", "id", "ped_id", "pedestrian", "pedestrian_id", "agent_id", "track_id", "object_id")
#: frame-column names that say the frames are times (``Predictor.predict`` notes where their step
#: is not the model's time step and no fps was given)
TIME_ALIASES = ("timestamp", "time", "t")
#: header names accepted for the frame column (frame numbers, or times in seconds)
FRAME_ALIASES = ("frame", "frame_id", *TIME_ALIASES)
#: the names each column of :data:`COLUMNS` goes by in a header or a DataFrame, the usual one first
ALIASES = {"frame": FRAME_ALIASES, "ped": PED_ALIASES, "x": ("x",), "y": ("y",)}
#: extra columns that split a table into groups the model must not mix, by what each group is: a
#: multi-class tracker's agent kinds, or the scenes of several cameras or recordings
GROUP_COLUMNS = {
    "kind": ("class", "class_name", "class_id", "cls", "label", "category", "type", "agent_type", "object_type",
             "object_class"),
    "scene": ("scene", "scene_id", "scene_name", "camera", "camera_id", "cam", "video", "video_id", "recording",
              "recording_id"),
}
#: each :data:`GROUP_COLUMNS` name (lower case) and what its groups are
_GROUP_OF = {name: kind for kind, names in GROUP_COLUMNS.items() for name in names}
#: kind columns that may instead name each pedestrian (a value of its own for each: not a grouping)
NAME_LIKE = ("label",)
#: ids as float64 are exact up to this magnitude
EXACT_ID = 2**53
#: an id text that a number would change: a leading zero ("007") or an integer too large for float64
_LEADING_ZERO = re.compile(r"[+-]?0\d+")
_INTEGER = re.compile(r"[+-]?\d+")
#: a date (2026-12-18...) or a time of day (08:00:00.4) written as text
_DATETIME = re.compile(r"\d{4}-\d{2}-\d{2}|\d{1,2}:\d{2}(:\d{2})?")
#: a kind column's value that means a walker (named in the fix of a mixed-kind table)
_WALKER = re.compile(r"(?i)(ped|pedestrian|person|people|walker|human)s?")


class DataFormatError(ValueError):
    """Tracks are malformed; the message names the file (or input) and the line (or row)."""


def _also(key: str) -> str:
    """How messages name a column's other accepted names: " (or one of a, b)", or ""."""
    return f" (or one of {', '.join(ALIASES[key][1:])})" if len(ALIASES[key]) > 1 else ""


@dataclass
class Tracks:
    """``data`` (M, 4) float64 rows of ``frame ped x y`` (``ped`` a number; for string ids its index
    in ``labels``), ``labels`` the original string ids (None when the ids are numbers), ``source``
    what they were read from."""

    data: np.ndarray
    labels: np.ndarray | None = None
    source: str = "tracks"
    #: what a header or a DataFrame called the frame column (:data:`FRAME_ALIASES`; "frame" where none did)
    frame_name: str = "frame"

    def label(self, ped: float) -> int | float | str:
        """How outputs name pedestrian ``ped`` of :attr:`data`: the string id as given, or the number
        (an integer when it is one)."""
        return ped_label(ped, self.labels)


def as_number(value: float) -> int | float:
    """An id or frame number as written to CSV / JSON: an integer when it is one, else the float."""
    value = float(value)
    return int(value) if value.is_integer() and abs(value) < 2**53 else value


def ped_label(ped: float, labels: np.ndarray | None = None) -> int | float | str:
    """Pedestrian ``ped`` as outputs name it: ``labels[ped]`` for string ids, else :func:`as_number`."""
    return str(labels[int(ped)]) if labels is not None else as_number(ped)


TrackSource = Any  # str | Path | np.ndarray | Sequence[Sequence] | pandas.DataFrame


def read_tracks(source: TrackSource, name: str | None = None, allow_empty: bool = False) -> Tracks:
    """Read and validate tracks from a file path, an (M, 4) array or list of rows, or a DataFrame
    (columns by name); raise :class:`DataFormatError` (``FileNotFoundError`` for a missing file).
    ``allow_empty``: a file without observations gives zero rows instead of an error."""
    if isinstance(source, (str, Path)):
        return _read_file(Path(source), allow_empty)
    if hasattr(source, "columns") and hasattr(source, "to_numpy"):  # a pandas DataFrame, by column name
        return _from_frame(source, name or "DataFrame")
    where = name or "tracks"
    numeric = _numeric_array(source)
    if numeric is not None:  # the fast path: an array (or rows) of numbers
        if numeric.ndim != 2 or numeric.shape[1] != 4:
            raise DataFormatError(f"{where}: tracks must be (M, 4) rows of frame ped x y, got shape {numeric.shape}")
        if len(numeric) == 0:
            raise DataFormatError(f"{where}: no observations")
        big = beyond_exact(numeric if numeric.dtype.kind in "iu" else source)
        if big is not None:
            raise DataFormatError(f"{where}: row {big[0]}: pedestrian id {big[1]} is beyond 2^53, which float64 cannot "
                                  "hold exactly (nearby ids would merge); pass the ids as strings")
        numeric = numeric.astype(np.float64, copy=False)
        return _validated(numeric, None, list(range(len(numeric))), [list(r) for r in numeric[:0]], where, "row")
    try:
        arr = np.asarray(source, dtype=object)
    except (TypeError, ValueError) as err:
        raise DataFormatError(f"{where}: not (M, 4) rows of frame ped x y: {err}") from None
    if arr.size == 0:
        raise DataFormatError(f"{where}: no observations")
    if arr.ndim != 2 or arr.shape[1] != 4:
        raise DataFormatError(f"{where}: tracks must be (M, 4) rows of frame ped x y, got shape {arr.shape}")
    return _from_cells([list(r) for r in arr], list(range(len(arr))), where, "row")


def _read_file(path: Path, allow_empty: bool = False) -> Tracks:
    if not path.is_file():
        raise FileNotFoundError(f"tracks file not found: {path}")
    if path.suffix.lower() in (".json", ".npz", ".pt", ".png", ".jpg"):
        raise DataFormatError(f"{path}: tracks are a table of frame ped x y (.txt / .csv / .tsv), not a "
                              f"{path.suffix.lower()} file")
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise DataFormatError(f"{path}:{line}: not UTF-8 text (byte {err.start}); save the file as UTF-8") from None
    entries = [(lineno, line.strip()) for lineno, line in enumerate(io.StringIO(text, newline=None), 1) if line.strip()]
    while entries and entries[0][1].startswith("#"):  # leading comments
        entries.pop(0)
    if not entries:
        if allow_empty:
            return Tracks(np.zeros((0, 4)), None, str(path))
        raise DataFormatError(f"{path}: no observations")
    delimiter = _delimiter(entries[0][1])

    def split(line: str, width: int = 1) -> list[str]:
        if delimiter is None:  # an empty cell vanishes here, so the row's width gives it away
            cells = line.split()
        else:
            cells = [c.strip() for c in next(csv.reader([line], delimiter=delimiter))]
        while len(cells) > width and not cells[-1]:  # a trailing separator shifts nothing, an empty last cell neither
            cells.pop()
        return cells

    first = split(entries[0][1])
    # after a header whose first column is the id, "#" may start an id ("#3"): such lines are data
    hash_starts_ids = first[0].lower() in PED_ALIASES and any(c.lower() in (*FRAME_ALIASES, "x", "y") for c in first)
    kept = [(n, t) for n, t in entries if hash_starts_ids or not t.startswith("#")]
    rows, lines = [first] + [split(t, len(first)) for _, t in kept[1:]], [n for n, _ in kept]
    columns = [0, 1, 2, 3]
    header = any(c.strip().lower() in (*FRAME_ALIASES, "x", "y") for c in rows[0])
    width, first_line = len(rows[0]), lines[0]
    if header:
        columns = _header_columns(rows[0], f"{path}:{lines[0]}")
        rows, lines = rows[1:], lines[1:]
        if not rows:
            raise DataFormatError(f"{path}: a header and no observations")
    for cells, lineno in zip(rows, lines):
        if len(cells) != width:
            what = f"the header (line {first_line}) has {width}" if header else f"line {first_line} has {width}"
            raise DataFormatError(f"{path}:{lineno}: {len(cells)} cells where {what}: {(delimiter or ' ').join(cells)!r}; every row "
                                  "needs one cell per column (a lost or extra cell would shift the columns)")
    if not header and width != 4:
        raise DataFormatError(f"{path}:{lines[0]}: expected 4 columns (frame ped x y), got {width}: "
                              f"{' '.join(rows[0])!r}; add a header line naming frame, ped, x, y")
    if header:
        names = [c.strip().lower() for c in first]
        _check_groups({first[i].strip(): [cells[i] for cells in rows] for i, n in enumerate(names) if n in _GROUP_OF},
                      [cells[columns[1]] for cells in rows], str(path))
    picked = [[cells[c] for c in columns] for cells in rows]
    tracks = _from_cells(picked, lines, str(path), "line")
    return dataclasses.replace(tracks, frame_name=first[columns[0]].strip().lower()) if header else tracks


def _delimiter(line: str) -> str | None:
    """The separator of a file, from its first line: a comma or a semicolon, else white space."""
    for d in (",", ";"):
        if d in line:
            return d
    return None


def _header_columns(cells: Sequence[str], where: str) -> list[int]:
    names = [c.strip().lower() for c in cells]
    if {"mean_x", "mean_y", "sigma_x", "rho"} <= set(names):
        raise DataFormatError(f"{where}: a forecast of ssagcn predict (its header names mean_x, sigma_x, rho, ...), "
                              "not tracks: give the recording it forecast (frame ped x y), and keep forecasts out of "
                              "the folder or glob of --input")
    cols = {}
    for key in COLUMNS:
        found = [i for i, n in enumerate(names) if n in ALIASES[key]]
        if not found:
            raise DataFormatError(f"{where}: header {list(cells)} lacks a column {key!r}{_also(key)}; "
                                  f"{_rename_hint(key, cells)}")
        if len(found) > 1:
            both = [cells[i].strip() for i in found]
            raise DataFormatError(f"{where}: header {list(cells)} names the {key} column twice ({', '.join(both)}): "
                                  f"rename the one that is not it (e.g. {both[1]!r} to another name), or drop it")
        cols[key] = found[0]
    return [cols[k] for k in COLUMNS]


def _rename_hint(key: str, cells: Sequence[Any]) -> str:
    """How to give a missing column ``key``: rename a column whose name holds one of its names
    beside units or a prefix ("x [m]", "pos_x", "frame_nr", "timestamp_ms"), else every name taken."""
    for c in cells:
        n = str(c).strip().lower()
        for a in ALIASES[key]:
            if re.match(rf"{a}[^a-z0-9]", n) or re.search(rf"[^a-z0-9]{a}$", n):
                return f"rename {str(c).strip()!r} to {a}"
    return "the columns are taken by name: " + "; ".join(f"{k} ({', '.join(ALIASES[k])})" for k in COLUMNS)


def _from_frame(df: Any, where: str) -> Tracks:
    names = [str(c).strip().lower() for c in df.columns]
    picked = []
    for key in COLUMNS:
        found = [c for c, n in zip(df.columns, names) if n in ALIASES[key]]
        if not found:
            raise DataFormatError(f"{where}: no column {key!r}{_also(key)} (columns: {list(df.columns)}); "
                                  f"{_rename_hint(key, list(df.columns))} (e.g. df.rename(columns={{...}}))")
        if len(found) > 1:  # as a file's header: which one is meant is not for the reader to guess
            raise DataFormatError(f"{where}: columns {found} all name the {key} column; keep one (e.g. "
                                  f"df.drop(columns=[...]))")
        picked.append(found[0])
    _check_groups({str(c): df[c].to_numpy(dtype=object).tolist() for c, n in zip(df.columns, names) if n in _GROUP_OF},
                  df[picked[1]].to_numpy(dtype=object).tolist(), where, frame=True)
    cells = df[picked].to_numpy(dtype=object).tolist()
    return dataclasses.replace(_from_cells(cells, list(range(len(cells))), where, "row"),
                               frame_name=str(picked[0]).strip().lower())


def _check_groups(columns: dict[str, list[Any]], ids: list[Any], where: str, frame: bool = False) -> None:
    """DataFormatError where a :data:`GROUP_COLUMNS` column (name -> its cells) holds more than one
    value: the rows are several kinds of agent, or several scenes, that the model would read as one
    crowd of walkers. A ``label`` column (:data:`NAME_LIKE`) with its own value for each pedestrian
    names people, not kinds, and passes; ``frame``: the table is a DataFrame (the fix says so)."""
    for name, cells in columns.items():
        counts = Counter(str(v).strip() for v in cells if not _missing(v))
        if len(counts) < 2 or (name.strip().lower() in NAME_LIKE and _one_per_pedestrian(cells, ids)):
            continue
        kind = _GROUP_OF[name.strip().lower()]
        top = sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))
        shown = ", ".join(f"{k!r} {n} rows" for k, n in top[:4]) + (f" and {len(top) - 4} more" if len(top) > 4 else "")
        if kind == "kind":
            walker = next((k for k, _ in top if _WALKER.fullmatch(k)), None)
            keep = (f"df[df[{name!r}] == {walker!r}]" if frame and walker else f"the rows whose {name} is "
                    f"{walker!r}" if walker else f"the rows of the {name} that means pedestrian")
            raise DataFormatError(f"{where}: column {name!r} holds {len(top)} kinds of agent ({shown}), which the "
                                  f"model would forecast as one crowd of pedestrians: keep the pedestrians' rows "
                                  f"(e.g. {keep}), or rename the column if it is not a kind")
        keep = f"df[df[{name!r}] == {top[0][0]!r}]" if frame else f"the rows of one {name} value"
        raise DataFormatError(f"{where}: column {name!r} holds {len(top)} scenes ({shown}), whose people the model "
                              f"would put in one scene and let see each other: give each scene on its own (e.g. "
                              f"{keep}; one file each), or rename the column if it is not a scene")


def _one_per_pedestrian(cells: list[Any], ids: list[Any]) -> bool:
    """Whether ``cells`` give each pedestrian of ``ids`` one value of its own (a name, not a kind)."""
    of: dict[str, str] = {}
    for v, i in zip(cells, ids):
        if of.setdefault(str(i).strip(), str(v).strip()) != str(v).strip():
            return False
    return len(set(of.values())) == len(of)


def _missing(value: Any) -> bool:
    """An id cell that holds no id: empty text, None, NaN, or pandas' NA / NaT."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return True
    if type(value).__name__ in ("NAType", "NaTType"):
        return True
    return isinstance(value, str) and value.strip() == ""


def _ids_as_text(ids: Any) -> bool:
    """True where numeric-looking ids must stay text, because a number would change them: an id
    written with a leading zero ("007": a label, and "7" may be another person) or an integer
    beyond 2^53 (float64 would merge neighbours)."""
    for v in ids:
        if isinstance(v, str):
            t = v.strip()
            if _LEADING_ZERO.fullmatch(t) or (_INTEGER.fullmatch(t) and abs(int(t)) > EXACT_ID):
                return True
        elif isinstance(v, (int, np.integer)) and not isinstance(v, bool) and abs(int(v)) > EXACT_ID:
            return True
    return False


def _check_spellings(ids: list[Any], values: np.ndarray, at: Any) -> None:
    """DataFormatError where two different texts of the ids are one number ("7" and "7.0"): the same
    pedestrian written two ways, or two pedestrians that a number would merge."""
    if not all(isinstance(v, str) for v in ids):  # numbers as given (an array or DataFrame): nothing to compare
        return
    texts, first = np.unique(np.array([v.strip() for v in ids]), return_index=True)  # each distinct text once
    numbers = values[first]
    order = np.argsort(numbers, kind="stable")
    clash = np.nonzero(numbers[order][1:] == numbers[order][:-1])[0]
    if len(clash):
        a, b = sorted((int(first[order[clash[0]]]), int(first[order[clash[0] + 1]])))
        raise DataFormatError(f"{at(b)}: pedestrian id {ids[b].strip()!r} is the number of id {ids[a].strip()!r} "
                              f"({at(a, False)}); write each id one way, or make the ids text (e.g. 'p7') if they are "
                              "different pedestrians")


def _is_datetime(value: Any) -> bool:
    """Whether a frame cell is a date or time of day (a pandas / numpy / datetime value, or ISO text)."""
    if type(value).__name__ in ("Timestamp", "datetime", "date", "time", "datetime64", "Timedelta", "timedelta"):
        return True
    return isinstance(value, str) and bool(_DATETIME.match(value.strip()))


def _is_number(text: Any) -> bool:
    try:
        float(text)
    except (TypeError, ValueError):
        return False
    return True


def beyond_exact(rows: Any, column: int = 1) -> tuple[int, int] | None:
    """(row, id) of the first integer id (in ``column``) of ``rows`` (an integer array, or rows of
    cells) beyond 2^53, which float64 cannot hold exactly; else None."""
    if isinstance(rows, np.ndarray):
        if rows.dtype.kind not in "iu" or rows.ndim != 2 or not len(rows):
            return None
        i = int(np.argmax(np.abs(rows[:, column].astype(np.float64))))
        return (i, int(rows[i, column])) if abs(int(rows[i, column])) > EXACT_ID else None
    for i, r in enumerate(rows):
        v = r[column] if len(r) > column else None
        if isinstance(v, (int, np.integer)) and not isinstance(v, bool) and abs(int(v)) > EXACT_ID:
            return i, int(v)
    return None


def _numeric_array(source: Any) -> np.ndarray | None:
    """``source`` as an array of numbers (float64, or integers as given, for the id check) when it is
    an array (or nested rows) of numbers, else None."""
    if isinstance(source, np.ndarray) and source.dtype.kind in "fiub":
        return source if source.dtype.kind in "iu" else source.astype(np.float64, copy=False)
    try:
        arr = np.asarray(source)
    except (TypeError, ValueError, OverflowError):
        return None
    return arr if arr.dtype.kind in "iu" else arr.astype(np.float64) if arr.dtype.kind == "f" else None


def _from_cells(cells: list[list[Any]], where_rows: list[int], source: str, unit: str) -> Tracks:
    """Validate rows of (frame, ped, x, y) cells: numbers except for string ids, finite, no
    pedestrian twice in a frame."""
    if not cells:
        raise DataFormatError(f"{source}: no observations")

    def at(i: int, named: bool = True) -> str:
        """Where row i is, for messages (``named``: with the source)."""
        if not named:
            return f"{unit} {where_rows[i]}"
        return f"{source}:{where_rows[i]}" if unit == "line" else f"{source}: {unit} {where_rows[i]}"

    ids = [r[1] for r in cells]
    try:
        distinct: Any = set(ids)
    except TypeError:  # unhashable cells: checked one by one
        distinct = ids
    if any(_missing(v) for v in distinct):
        i = next(i for i, v in enumerate(ids) if _missing(v))
        raise DataFormatError(f"{at(i)}: the pedestrian id is missing ({ids[i]!r}); every observation needs the id of "
                              "its track (drop unassigned detections)")
    as_text = _ids_as_text(distinct)
    if not as_text:
        try:  # the fast path: every cell a number (converted by numpy at once)
            data = np.array(cells, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            data = None
        if data is not None and data.shape == (len(cells), 4):
            _check_spellings(ids, data[:, 1], at)
            return _validated(data, None, where_rows, cells, source, unit)
    labels = None
    if not as_text and all(_is_number(i) for i in ids):
        ped = np.array([float(i) for i in ids], dtype=np.float64)
        _check_spellings(ids, ped, at)
    else:
        text_ids = np.array([str(i).strip() for i in ids])
        labels, codes = np.unique(text_ids, return_inverse=True)
        ped = codes.astype(np.float64)
    data = np.empty((len(cells), 4), dtype=np.float64)
    data[:, 1] = ped
    for k, col in ((0, 0), (2, 2), (3, 3)):
        for i, r in enumerate(cells):
            try:
                data[i, k] = float(r[col])
            except (TypeError, ValueError):
                hint = (": times of day or dates are not read; write them as seconds (e.g. pandas' "
                        "(t - t.iloc[0]).dt.total_seconds()) and give --fps 1 (fps=1)"
                        if col == 0 and _is_datetime(r[col]) else "")
                raise DataFormatError(f"{at(i)}: {COLUMNS[col]} is not a number: {r[col]!r}{hint}") from None
    return _validated(data, labels, where_rows, cells, source, unit)


def _validated(data: np.ndarray, labels: np.ndarray | None, where_rows: list[int], cells: list[list[Any]],
               source: str, unit: str) -> Tracks:
    """``data`` checked: finite, and no pedestrian twice in one frame (the error names the rows)."""
    bad = ~np.isfinite(data).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        at = f"{source}:{where_rows[i]}" if unit == "line" else f"{source}: {unit} {where_rows[i]}"
        raise DataFormatError(f"{at}: NaN or infinite value in {cells[i] if i < len(cells) else data[i].tolist()}")
    late = np.abs(data[:, 0]) > EXACT_ID
    if late.any():
        i = int(np.argmax(late))
        at = f"{source}:{where_rows[i]}" if unit == "line" else f"{source}: {unit} {where_rows[i]}"
        raise DataFormatError(f"{at}: frame {cells[i][0] if i < len(cells) else data[i, 0]} is beyond 2^53, which "
                              "float64 cannot hold exactly (the forecast's frames would be rounded, e.g. nanosecond "
                              "times): subtract the first frame, or write seconds and give --fps 1")
    big = (np.abs(data[:, 2:4]) > MAX_COORDINATE).any(axis=1)
    if big.any():
        i = int(np.argmax(big))
        at = f"{source}:{where_rows[i]}" if unit == "line" else f"{source}: {unit} {where_rows[i]}"
        raise DataFormatError(f"{at}: coordinate {np.abs(data[i, 2:4]).max():.3g} is beyond the accepted range "
                              f"(|x|, |y| <= {MAX_COORDINATE:g}); check the units of the file")
    dup = find_duplicate(data)
    if dup is not None:
        a, b = sorted((where_rows[dup[0]], where_rows[dup[1]]))
        frame = data[dup[0], 0]
        p = Tracks(data[:0], labels).label(data[dup[0], 1])  # 54, not the 54.0 of a float column
        at = f"{source}:{b}" if unit == "line" else f"{source}: {unit} {b}"
        raise DataFormatError(f"{at}: pedestrian {p} appears twice in frame {frame:g} (also {unit} {a})")
    return Tracks(data=data, labels=labels, source=source)


def find_duplicate(data: np.ndarray) -> tuple[int, int] | None:
    """Row indices of the first (frame, pedestrian) pair that occurs twice in ``frame ped x y`` rows."""
    if len(data) < 2:
        return None
    key = data[:, :2]
    order = np.lexsort((key[:, 1], key[:, 0]))
    dup = np.nonzero(np.all(key[order][1:] == key[order][:-1], axis=1))[0]
    return None if not len(dup) else (int(order[dup[0]]), int(order[dup[0] + 1]))
