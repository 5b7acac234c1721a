"""The one track reader: ``frame ped x y`` observations from a file, an array or a DataFrame, for
training, evaluation and prediction alike.

Files: ``.txt`` / ``.csv`` / ``.tsv`` (or any other name), separated by whitespace, commas, tabs or
semicolons, with or without a header line, UTF-8 with or without a byte-order mark, LF or CRLF line
ends; ``#`` starts a comment line. A header names the columns, in any order, extra columns ignored:
``frame``, ``x``, ``y`` and the pedestrian id as ``ped`` (or ``id``, ``ped_id``, ``agent_id``,
``track_id``). Without a header the first four columns are ``frame ped x y``.

Pedestrian ids may be numbers or strings: string ids are numbered in sorted order for the model and
kept as given in :attr:`Tracks.labels` (outputs show them). Every error names the source and the
line (or row) and what is wrong.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

COLUMNS = ("frame", "ped", "x", "y")
#: the largest coordinate magnitude accepted (metres or pixels): far beyond any recording (UTM
#: northings are below 1e7), and small enough that differences stay exact in float64
MAX_COORDINATE = 1e9
#: header names accepted for the pedestrian id column
PED_ALIASES = ("ped", "id", "ped_id", "pedestrian", "pedestrian_id", "agent_id", "track_id")


class DataFormatError(ValueError):
    """Tracks are malformed; the message names the file (or input) and the line (or row)."""


@dataclass
class Tracks:
    """``data`` (M, 4) float64 rows of ``frame ped x y`` (``ped`` a number; for string ids its index
    in ``labels``), ``labels`` the original string ids (None when the ids are numbers), ``source``
    what they were read from."""

    data: np.ndarray
    labels: np.ndarray | None = None
    source: str = "tracks"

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
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise DataFormatError(f"{path}:{line}: not UTF-8 text (byte {err.start}); save the file as UTF-8") from None
    rows: list[list[str]] = []
    lines: list[int] = []
    delimiter: str | None = None  # None: any run of spaces and tabs
    first = True
    for lineno, line in enumerate(io.StringIO(text, newline=None), 1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        if first:
            delimiter, first = _delimiter(stripped), False
        cells = stripped.split() if delimiter is None else next(csv.reader([stripped], delimiter=delimiter))
        rows.append([c.strip() for c in cells])
        lines.append(lineno)
    if not rows:
        if allow_empty:
            return Tracks(np.zeros((0, 4)), None, str(path))
        raise DataFormatError(f"{path}: no observations")
    columns = [0, 1, 2, 3]
    header = any(c.strip().lower() in ("frame", "x", "y") for c in rows[0])
    if header:
        columns = _header_columns(rows[0], f"{path}:{lines[0]}")
        rows, lines = rows[1:], lines[1:]
        if not rows:
            raise DataFormatError(f"{path}: a header and no observations")
    width = None if header else len(rows[0])
    for cells, lineno in zip(rows, lines):
        if width is not None and len(cells) != width:
            raise DataFormatError(f"{path}:{lineno}: expected {width} columns (frame ped x y), got {len(cells)}: "
                                  f"{' '.join(cells)!r}")
        if width is None and len(cells) <= max(columns):
            raise DataFormatError(f"{path}:{lineno}: expected at least {max(columns) + 1} columns, got {len(cells)}")
    if width is not None and width != 4:
        raise DataFormatError(f"{path}:{lines[0]}: expected 4 columns (frame ped x y), got {width}: "
                              f"{' '.join(rows[0])!r}; add a header line naming frame, ped, x, y")
    picked = [[cells[c] for c in columns] for cells in rows]
    return _from_cells(picked, lines, str(path), "line")


def _delimiter(line: str) -> str | None:
    """The separator of a file, from its first line: a comma or a semicolon, else white space."""
    for d in (",", ";"):
        if d in line:
            return d
    return None


def _header_columns(cells: Sequence[str], where: str) -> list[int]:
    names = [c.strip().lower() for c in cells]
    cols = {}
    for key in COLUMNS:
        options = PED_ALIASES if key == "ped" else (key,)
        found = [i for i, n in enumerate(names) if n in options]
        if not found:
            raise DataFormatError(f"{where}: header {list(cells)} lacks a column {key!r}"
                                  + (f" (or one of {', '.join(PED_ALIASES[1:])})" if key == "ped" else ""))
        if len(found) > 1:
            raise DataFormatError(f"{where}: header {list(cells)} names the {key} column twice")
        cols[key] = found[0]
    return [cols[k] for k in COLUMNS]


def _from_frame(df: Any, where: str) -> Tracks:
    lower = {str(c).strip().lower(): c for c in df.columns}
    picked = []
    for key in COLUMNS:
        options = PED_ALIASES if key == "ped" else (key,)
        found = [lower[o] for o in options if o in lower]
        if not found:
            raise DataFormatError(f"{where}: no column {key!r} (columns: {list(df.columns)}); the DataFrame is read "
                                  "by column name: frame, ped (or id, agent_id, track_id), x, y")
        picked.append(found[0])
    cells = df[picked].to_numpy(dtype=object).tolist()
    return _from_cells(cells, list(range(len(cells))), where, "row")


def _is_number(text: Any) -> bool:
    try:
        float(text)
    except (TypeError, ValueError):
        return False
    return True


def _numeric_array(source: Any) -> np.ndarray | None:
    """``source`` as a float64 array when it is an array (or nested rows) of numbers, else None."""
    if isinstance(source, np.ndarray) and source.dtype.kind in "fiub":
        return source.astype(np.float64, copy=False)
    try:
        arr = np.asarray(source)
    except (TypeError, ValueError):
        return None
    return arr.astype(np.float64) if arr.dtype.kind in "fiu" else None


def _from_cells(cells: list[list[Any]], where_rows: list[int], source: str, unit: str) -> Tracks:
    """Validate rows of (frame, ped, x, y) cells: numbers except for string ids, finite, no
    pedestrian twice in a frame."""
    if not cells:
        raise DataFormatError(f"{source}: no observations")
    try:  # the fast path: every cell a number (converted by numpy at once)
        data = np.array(cells, dtype=np.float64)
    except (TypeError, ValueError):
        data = None
    if data is not None and data.shape == (len(cells), 4):
        return _validated(data, None, where_rows, cells, source, unit)
    ids = [r[1] for r in cells]
    numeric_ids = all(_is_number(i) for i in ids)
    labels = None
    if numeric_ids:
        ped = np.array([float(i) for i in ids], dtype=np.float64)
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
                raise DataFormatError(f"{source}:{where_rows[i]}: {COLUMNS[col]} is not a number: {r[col]!r}"
                                      if unit == "line" else f"{source}: {unit} {where_rows[i]}: {COLUMNS[col]} is not "
                                      f"a number: {r[col]!r}") from None
    return _validated(data, labels, where_rows, cells, source, unit)


def _validated(data: np.ndarray, labels: np.ndarray | None, where_rows: list[int], cells: list[list[Any]],
               source: str, unit: str) -> Tracks:
    """``data`` checked: finite, and no pedestrian twice in one frame (the error names the rows)."""
    bad = ~np.isfinite(data).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        at = f"{source}:{where_rows[i]}" if unit == "line" else f"{source}: {unit} {where_rows[i]}"
        raise DataFormatError(f"{at}: NaN or infinite value in {cells[i] if i < len(cells) else data[i].tolist()}")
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
        p = cells[dup[0]][1] if dup[0] < len(cells) else Tracks(data[:0], labels).label(data[dup[0], 1])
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
