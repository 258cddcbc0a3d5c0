"""Readers and writers of the canonical CSV layouts (``docs/data-contract.md``).

Readers return the containers of :mod:`insproc.timeseries` in SI units and the FRD body
frame; a :class:`~insproc.io.columnmap.ColumnMap` describes a foreign layout (column names or
indices, units, axes, delimiter, comments, skipped rows, time offset and scale).  Writers write
the canonical layout atomically (:mod:`insproc.io.atomic`) with the shortest decimal that
round-trips each float64, so that ``read(write(x))`` reproduces the arrays bit for bit (the
degree and microtesla columns are written with the neighbouring decimal, if needed, that
converts back to exactly the same SI value).

Input handling
--------------
- The path ``-`` is standard input (read) or standard output (write).
- Gzip- and zstd-compressed input is recognised by its magic bytes, whatever the file name,
  and decompressed as a stream; the bytes read are bounded by what the file can hold and by a
  ceiling (:mod:`insproc.io.limits`: ``input.max_bytes``, or the lower ``max_bytes``
  argument), so that a compression bomb, a sparse file or a device is a
  :class:`~insproc.errors.DataError`.
- A UTF-8 byte-order mark, CRLF line endings, blank lines, whitespace around header names and
  cells and double-quoted cells are accepted; comment lines (``ColumnMap.comment``) may appear
  anywhere.
- Two parsers give the same result: a fast one (polars, all needed columns as float64) and an
  exact line-by-line one.  The fast one is tried first; when it fails for any reason, or the
  values break a rule (an empty or non-finite required cell, time not strictly increasing,
  latitude beyond 90 deg), the exact one re-reads the file and raises a
  :class:`~insproc.errors.DataError` with the file name, the 1-based physical line number and
  a hint.

Rules
-----
- ``time`` and every required column hold a finite number on every row; ``time`` is strictly
  increasing.
- Optional columns (IMU ``temp``; GNSS sigmas, velocities, ``num_sats``, ``fix``; trajectory
  sigmas and extra columns) may have empty cells or ``NaN`` (read as NaN), never ``inf``
  (except in trajectory extra columns, which are kept as they are).
- Every row has as many fields as the header (or, without a header, as the first data row).
- Lines are at most :data:`MAX_LINE_BYTES` long and the header has at most
  :data:`MAX_COLUMNS` columns.
"""

from __future__ import annotations

import csv as _pycsv
import logging
import math
import os
import re
from array import array
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from insproc.attitude import dcm_to_euler, euler_to_dcm
from insproc.errors import ConfigError, DataError, InsprocError
from insproc.io.atomic import atomic_write
from insproc.io.limits import DEFAULT_MAX_BYTES, MAX_LINE_BYTES, read_input
from insproc.io.columnmap import (
    GNSS_FIELDS,
    IMU_FIELDS,
    IMU_INCREMENT_FIELDS,
    IMU_RATE_FIELDS,
    MAG_FIELDS,
    ODOMETRY_FIELDS,
    ColumnMap,
)
from insproc.timeseries import GnssData, ImuData, MagData, OdometryData, Trajectory
from insproc.units import from_si, to_si

__all__ = [
    "MAX_DECOMPRESSED_BYTES",
    "MAX_LINE_BYTES",
    "MAX_COLUMNS",
    "TRAJECTORY_FIELDS",
    "read_imu",
    "read_gnss",
    "read_mag",
    "read_odometry",
    "read_trajectory",
    "record_lines",
    "write_imu",
    "write_gnss",
    "write_mag",
    "write_odometry",
    "write_trajectory",
    "write_table",
]

_log = logging.getLogger(__name__)

#: Default cap on the (decompressed) size of one input [bytes] (:mod:`insproc.io.limits`).
MAX_DECOMPRESSED_BYTES = DEFAULT_MAX_BYTES
#: Most columns accepted in one file.
MAX_COLUMNS = 10_000

STDIO = "-"
_BOM = b"\xef\xbb\xbf"
_CHUNK = 1 << 20
_BLANK_RUN = re.compile(rb"[ \t\r\n]*\n")
_NAN = float("nan")

TRAJECTORY_FIELDS = (
    "time", "lat", "lon", "height", "vel_n", "vel_e", "vel_d", "roll", "pitch", "yaw",
)
_TRAJ_SIGMA_GROUPS = (
    ("sigma_n", "sigma_e", "sigma_d"),
    ("sigma_vn", "sigma_ve", "sigma_vd"),
    ("sigma_roll", "sigma_pitch", "sigma_yaw"),
)
#: file unit of each canonical trajectory column (extra columns: SI, unchanged)
_TRAJ_UNITS = {
    "time": "s", "lat": "deg", "lon": "deg", "height": "m",
    "vel_n": "m/s", "vel_e": "m/s", "vel_d": "m/s",
    "roll": "deg", "pitch": "deg", "yaw": "deg",
    "sigma_n": "m", "sigma_e": "m", "sigma_d": "m",
    "sigma_vn": "m/s", "sigma_ve": "m/s", "sigma_vd": "m/s",
    "sigma_roll": "deg", "sigma_pitch": "deg", "sigma_yaw": "deg",
}
_GNSS_GROUPS = (
    ("sigma_n", "sigma_e", "sigma_d"),
    ("vel_n", "vel_e", "vel_d"),
    ("sigma_vn", "sigma_ve", "sigma_vd"),
    ("num_sats",),
    ("fix",),
)


# ============================================================================================
# loading bytes


def _source_name(path: Any) -> str:
    return "<stdin>" if str(path) == STDIO else str(path)


def _load(path: Any, max_bytes: int | None = None) -> tuple[str, bytes]:
    """(source name, decompressed bytes) of a path or ``-`` (standard input), read under the
    limits of :mod:`insproc.io.limits` (``max_bytes``: a lower ceiling)."""
    return read_input(path, max_bytes, "CSV file")


# ============================================================================================
# lines, header, layout


def _iter_lines(
    data: bytes, start: int, end: int, lineno: int, comment: str | None, source: str
) -> Iterator[tuple[int, int, str]]:
    """(physical line number, byte offset, text) of each non-blank, non-comment line."""
    find = data.find
    blank_run = _BLANK_RUN.match
    pos = start
    while pos < end:
        run = blank_run(data, pos, end)
        if run is not None:  # skip a run of blank lines at C speed
            lineno += data.count(b"\n", pos, run.end())
            pos = run.end()
            continue
        nl = find(b"\n", pos, end)
        stop = end if nl < 0 else nl
        if stop - pos > MAX_LINE_BYTES:
            raise DataError(f"line is longer than {MAX_LINE_BYTES} bytes", source, lineno,
                            hint="is this a CSV file? check the line endings")
        raw = data[pos:stop]
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise DataError(
                f"line is not UTF-8 text (byte 0x{raw[exc.start]:02x} at column {exc.start + 1})",
                source, lineno, hint="save the file as UTF-8 (or plain ASCII)",
            ) from None
        stripped = text.strip()
        if stripped and not (comment and stripped.startswith(comment)):
            yield lineno, pos, text
        pos = stop + 1
        lineno += 1


def _split(text: str, delimiter: str, source: str, lineno: int) -> list[str]:
    """Cells of one line, stripped of whitespace (and of double quotes, csv-style)."""
    text = text.rstrip("\r\n")
    if delimiter == "whitespace":
        return text.split()
    if '"' in text:
        try:
            cells = next(_pycsv.reader([text], delimiter=delimiter, quotechar='"'))
        except (_pycsv.Error, StopIteration) as exc:
            raise DataError(f"line cannot be split into fields ({exc})", source, lineno) from None
    else:
        cells = text.split(delimiter)
    return [c.strip() for c in cells]


def _to_float(text: str) -> float | None:
    """float of a cell, or None when it is not a plain decimal number (or nan/inf)."""
    if not text.isascii() or "_" in text:
        return None
    try:
        return float(text)
    except ValueError:
        return None


@dataclass(frozen=True)
class _Table:
    """Where the data rows of a file are, and its header."""

    source: str
    data: bytes
    cm: ColumnMap
    names: list[str] | None  # header cells, stripped; None without a header
    header_line: int | None
    ncols: int
    body_pos: int  # byte offset of the first data row to read
    body_line: int  # its physical line number
    end: int  # byte offset where the rows to read end (skip_last_rows, trailing blanks)


def _no_rows(source: str, detail: str = "") -> DataError:
    return DataError(f"no data rows{detail}", source,
                     hint="the file must have a header row and at least one row of numbers")


def _open_table(data: bytes, source: str, cm: ColumnMap) -> _Table:
    start = 3 if data.startswith(_BOM) else 0
    lines = _iter_lines(data, start, len(data), 1, cm.comment, source)
    names: list[str] | None = None
    header_line = None
    if cm.header:
        first = next(lines, None)
        if first is None:
            raise _no_rows(source, " (the file is empty)" if not data[start:].strip() else "")
        header_line, _, text = first
        names = _split(text, cm.delimiter, source, header_line)
        if len(names) > MAX_COLUMNS:
            raise DataError(f"header has {len(names)} columns, more than {MAX_COLUMNS}",
                            source, header_line, hint="is this a CSV file with a header row?")
    for _ in range(cm.skip_rows):
        if next(lines, None) is None:
            raise _no_rows(source, f" after skipping {cm.skip_rows} rows ({cm.key}.skip_rows)")
    row = next(lines, None)
    if row is None:
        raise _no_rows(source, " (header only)" if names is not None else "")
    body_line, body_pos, text = row
    lines.close()
    ncols = len(names) if names is not None else len(_split(text, cm.delimiter, source, body_line))
    if ncols > MAX_COLUMNS:
        raise DataError(f"row has {ncols} fields, more than {MAX_COLUMNS}", source, body_line)

    end = len(data)
    if cm.skip_last_rows:
        end = _drop_last_rows(data, body_pos, cm.skip_last_rows, cm.comment)
        if end <= body_pos:
            raise _no_rows(source, f" after skipping the last {cm.skip_last_rows} rows "
                                   f"({cm.key}.skip_last_rows)")
    # Trailing blank lines would be empty rows for the fast parser: stop after the last row.
    trimmed = _end_of_content(data, body_pos, end)
    if trimmed < end:
        nl = data.find(b"\n", trimmed, end)
        end = end if nl < 0 else nl + 1
    return _Table(source, data, cm, names, header_line, ncols, body_pos, body_line, end)


def _end_of_content(data: bytes, start: int, end: int) -> int:
    """Offset just after the last byte in ``data[start:end]`` that is not blank space."""
    if end > start and data[end - 1] not in b" \t\r\n":
        return end
    view = np.frombuffer(data, dtype=np.uint8)
    pos = end
    while pos > start:
        lo = max(start, pos - _CHUNK)
        chunk = view[lo:pos]
        content = np.flatnonzero((chunk != 10) & (chunk != 13) & (chunk != 32) & (chunk != 9))
        if content.size:
            return lo + int(content[-1]) + 1
        pos = lo
    return start


def _drop_last_rows(data: bytes, start: int, count: int, comment: str | None) -> int:
    """Byte offset that ends the data before the last ``count`` data rows."""
    prefix = comment.encode() if comment else None
    end = len(data)
    removed = 0
    while removed < count and end > start:
        line_end = end - 1 if data[end - 1:end] == b"\n" else end
        line_start = data.rfind(b"\n", start, line_end) + 1
        if line_start < start:
            line_start = start
        text = data[line_start:line_end].strip()
        if text and not (prefix and text.startswith(prefix)):
            removed += 1
        end = line_start
    return end


# ============================================================================================
# fields


@dataclass(frozen=True)
class _Field:
    """A column to read: canonical name, index in the row, label for messages."""

    name: str
    index: int
    label: str
    required: bool
    allow_inf: bool = False


def _column_list(names: list[str]) -> str:
    shown = ", ".join(n if n else "''" for n in names[:16])
    return shown + (", ..." if len(names) > 16 else "")


def _resolve(table: _Table, name: str, required: bool) -> _Field | None:
    """Locate a canonical field; None when an optional field is absent."""
    cm = table.cm
    col = cm.column_for(name)
    mapped = name in cm.columns
    path = f"{cm.key}.columns.{name}"
    if col is None:
        if required:
            raise ConfigError(f"{name} needs a 0-based column index because {cm.key}.header "
                              "is false", path)
        return None
    if isinstance(col, int):
        if col >= table.ncols:
            if not (required or mapped):
                return None
            raise DataError(
                f"column index {col} ({name}) is beyond the {table.ncols} columns of the file",
                table.source, table.header_line or table.body_line,
                hint=f"check {path} (indices are 0-based)",
            )
        if table.names is None:
            label = f"column {col} ({name})"
        else:
            label = f"column {table.names[col]!r} ({name})"
        return _Field(name, col, label, required)
    assert table.names is not None
    found = [i for i, n in enumerate(table.names) if n == col]
    if not found:
        if not (required or mapped):
            return None
        raise DataError(
            f"column {col!r} not found; columns are {_column_list(table.names)}",
            table.source, table.header_line,
            hint=(f"check {path}" if mapped else
                  f"add a column map ({cm.key}.columns) to the config"),
        )
    if len(found) > 1:
        raise DataError(f"column {col!r} appears {len(found)} times in the header",
                        table.source, table.header_line, hint="give every column its own name")
    label = f"column {col!r}" if col == name else f"column {col!r} ({name})"
    return _Field(name, found[0], label, required)


def _resolve_group(table: _Table, group: Sequence[str], required: bool = False) -> list[_Field]:
    """All fields of a group, or none (optional group); a partial group is an error."""
    fields = [_resolve(table, n, required=False) for n in group]
    present = [f for f in fields if f is not None]
    if len(present) == len(group):
        return present  # type: ignore[return-value]
    if not present and not required:
        return []
    missing = [n for n, f in zip(group, fields) if f is None][0]
    col = table.cm.column_for(missing)
    where = (f"columns are {_column_list(table.names)}" if table.names is not None
             else f"the file has {table.ncols} columns")
    raise DataError(
        f"column {col!r} not found ({', '.join(group)} go together); {where}",
        table.source, table.header_line,
        hint=f"add the missing column or a column map ({table.cm.key}.columns) to the config",
    )


def _imu_fields(table: _Table) -> list[_Field]:
    cm = table.cm
    sets = {"rate": IMU_RATE_FIELDS, "increment": IMU_INCREMENT_FIELDS}
    if cm.kind is not None:
        chosen = sets[cm.kind]
    else:
        found = {k: [_resolve(table, n, False) for n in v] for k, v in sets.items()}
        complete = [k for k, v in found.items() if all(f is not None for f in v)]
        if len(complete) == 2:
            raise DataError(
                "both rate (gyro_*, accel_*) and increment (dtheta_*, dvel_*) columns are present",
                table.source, table.header_line,
                hint=f"keep one set, or choose with {cm.key}.kind: rate | increment",
            )
        if complete:
            chosen = sets[complete[0]]
        else:
            count = {k: sum(f is not None for f in v) for k, v in found.items()}
            chosen = sets["increment"] if count["increment"] > count["rate"] else sets["rate"]
    fields = [_resolve(table, "time", True)]
    fields += [_resolve(table, n, True) for n in chosen]
    temp = _resolve(table, "temp", False)
    if temp is not None:
        fields.append(temp)
    return fields  # type: ignore[return-value]


# ============================================================================================
# parsing


def _fast_parse(table: _Table, fields: list[_Field]) -> dict[str, np.ndarray] | None:
    """Raw columns by polars, or None when anything is unusual (then the exact parser runs)."""
    try:
        import polars as pl
    except ImportError:  # pragma: no cover - polars is a dependency
        return None
    cm = table.cm
    if table.data.startswith(_BOM, table.body_pos):
        return None  # polars would drop a byte-order mark that is not at the file start
    if _mostly_blank(table):
        return None  # polars would make a null row of every blank line
    data = table.data if table.end == len(table.data) else table.data[: table.end]
    skip = table.body_line - 1
    needed = {f.index for f in fields}
    last = table.ncols - 1
    try:
        if cm.delimiter == "whitespace":
            frame = _polars_whitespace(pl, data, skip, table.ncols, sorted(needed | {last}), cm)
        else:
            frame = _polars_delimited(pl, data, skip, table.ncols, needed, last, cm)
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as exc:  # polars raises many types, including pyo3 panics
        _log.debug("fast CSV parser gave up on %s: %s", table.source, exc)
        return None
    if frame is None or frame.height == 0:
        return None
    if cm.delimiter != "whitespace" and frame.get_column(f"c{last}").null_count():
        # An empty last cell, or a short row (polars fills it with nulls)?  Without quotes
        # and comments, every row has ncols - 1 delimiters exactly when none is short
        # (long rows already failed).
        body = (table.body_pos, table.end)
        if (table.data.find(b'"', *body) >= 0
                or (cm.comment and table.data.find(cm.comment.encode(), *body) >= 0)
                or table.data.count(cm.delimiter.encode(), *body)
                != frame.height * (table.ncols - 1)):
            return None
    raw: dict[str, np.ndarray] = {}
    for f in fields:
        series = frame.get_column(f"c{f.index}")
        if f.required and series.null_count():
            return None
        raw[f.name] = np.array(series.to_numpy(), dtype=np.float64)
    return raw


def _mostly_blank(table: _Table) -> bool:
    """True when blank lines would make polars' memory use large compared with the file."""
    data, lo, hi = table.data, table.body_pos, table.end
    lines = data.count(b"\n", lo, hi)
    # a float64 cell costs polars about 9 bytes, and at least 2 bytes of a normal file
    return lines * 9 * table.ncols > 8 * (hi - lo) + (64 << 20)


def _polars_delimited(pl: Any, data: bytes, skip: int, ncols: int, needed: set[int], last: int,
                      cm: ColumnMap) -> Any:
    names = [f"c{i}" for i in range(ncols)]
    select = sorted(needed | {last})
    common = dict(
        has_header=False, skip_lines=skip, separator=cm.delimiter,
        comment_prefix=cm.comment, quote_char=None, columns=select,
    )
    schema = {n: (pl.Float64 if i in needed else pl.String) for i, n in enumerate(names)}
    try:
        return pl.read_csv(data, schema=schema, **common)
    except Exception:
        if b" " not in data and b"\t" not in data:
            raise
    # Cells padded with spaces: read as text, strip, convert strictly.
    text_schema = {n: pl.String for n in names}
    frame = pl.read_csv(data, schema=text_schema, **common)
    return frame.select(
        [pl.col(names[i]).str.strip_chars(" \t\r").cast(pl.Float64, strict=True) if i in needed
         else pl.col(names[i]) for i in select]
    )


def _polars_whitespace(pl: Any, data: bytes, skip: int, ncols: int, select: list[int],
                       cm: ColumnMap) -> Any:
    frame = pl.read_csv(
        data, has_header=False, skip_lines=skip, separator="\x1f", quote_char=None,
        comment_prefix=cm.comment, schema={"line": pl.String},
    )
    line = pl.col("line").str.strip_chars(" \t\r\n")
    frame = frame.select(line.alias("line")).filter(pl.col("line").is_not_null()
                                                    & (pl.col("line") != ""))
    cells = pl.col("line").str.replace_all(r"[ \t]+", " ").str.split(" ")
    frame = frame.select(cells.alias("cells"))
    if frame.height == 0 or not bool((frame.get_column("cells").list.len() == ncols).all()):
        return None
    return frame.select(
        [pl.col("cells").list.get(i).cast(pl.Float64, strict=True).alias(f"c{i}")
         for i in select]
    )


def _slow_parse(
    table: _Table, fields: list[_Field]
) -> tuple[dict[str, np.ndarray], np.ndarray, DataError | None]:
    """Exact parser: raw columns, physical line of each row, and the first parse error."""
    cm = table.cm
    values = {f.name: array("d") for f in fields}
    columns = [values[f.name] for f in fields]
    lines = array("q")
    error: DataError | None = None
    ncols = table.ncols
    reference = "the header" if table.names is not None else "the first data row"
    try:
        for lineno, _, text in _iter_lines(table.data, table.body_pos, table.end,
                                           table.body_line, cm.comment, table.source):
            cells = _split(text, cm.delimiter, table.source, lineno)
            if len(cells) != ncols:
                hint = (f"check the delimiter ({cm.key}.delimiter is {cm.delimiter!r}) and that "
                        "every row has the same number of fields")
                if cm.comment is None and text.lstrip()[:1] in ("#", "%", "/", ";"):
                    hint = f"if this is a comment line, set {cm.key}.comment"
                raise DataError(
                    f"line has {len(cells)} field{'s' if len(cells) != 1 else ''} but "
                    f"{reference} has {ncols}", table.source, lineno, hint=hint,
                )
            row = []
            for f in fields:
                cell = cells[f.index]
                if not cell:
                    if f.required:
                        raise DataError(f"{f.label} is empty", table.source, lineno,
                                        hint="required columns need a number on every row")
                    number = _NAN
                else:
                    parsed = _to_float(cell)
                    if parsed is None:
                        shown = cell if len(cell) <= 40 else cell[:37] + "..."
                        raise DataError(
                            f"{f.label}: {shown!r} is not a number", table.source, lineno,
                            hint="cells must be decimal numbers such as 1.25 or -3e-05",
                        )
                    number = parsed
                row.append(number)
            for column, number in zip(columns, row):
                column.append(number)
            lines.append(lineno)
    except DataError as exc:
        error = exc
    raw = {name: np.frombuffer(v, dtype=np.float64).copy() if len(v) else np.empty(0)
           for name, v in values.items()}
    line_numbers = np.array(lines, dtype=np.int64)
    return raw, line_numbers, error


Converter = Callable[[Mapping[str, np.ndarray]], dict[str, np.ndarray]]


def _first_problem(
    raw: Mapping[str, np.ndarray], si: Mapping[str, np.ndarray], fields: list[_Field],
    unit_of: Callable[[str], str | None],
) -> tuple[int, str, str] | None:
    """(row, message, hint) of the first row that breaks the rules, or None."""
    problems: list[tuple[int, str, str]] = []

    def first(mask: np.ndarray) -> int | None:
        idx = np.flatnonzero(mask)
        return int(idx[0]) if idx.size else None

    with np.errstate(all="ignore"):
        for f in fields:
            x, y = raw[f.name], si[f.name]
            if f.required:
                r = first(~np.isfinite(x))
                if r is not None:
                    problems.append((r, f"{f.label}: {float(x[r])!r} is not a finite number",
                                     "required columns must hold finite numbers"))
            elif not f.allow_inf:
                r = first(np.isinf(x))
                if r is not None:
                    problems.append((r, f"{f.label}: {float(x[r])!r} is not a finite number",
                                     "leave the cell empty (or write NaN) when it is unknown"))
            r = first(np.isfinite(x) & ~np.isfinite(y))
            if r is not None:
                unit = unit_of(f.name) or ""
                problems.append((r, f"{f.label}: {float(x[r])!r} {unit} is too large to convert "
                                    "to SI", "check the unit of this column"))
        t_raw, t = raw["time"], si["time"]
        if t.size > 1:
            r = first(~(np.diff(t) > 0))
            if r is not None:
                r += 1
                if not (t_raw[r] > t_raw[r - 1]):
                    verb = "repeats" if t_raw[r] == t_raw[r - 1] else "is before"
                    message = (f"time {float(t_raw[r])!r} {verb} the previous row's time "
                               f"{float(t_raw[r - 1])!r}")
                else:
                    message = (f"time {float(t_raw[r])!r} is not after the previous row's time "
                               f"{float(t_raw[r - 1])!r} once converted to seconds "
                               f"({float(t[r])!r} s, {float(t[r - 1])!r} s)")
                problems.append((r, message, "times must be strictly increasing: sort the rows "
                                             "by time and remove duplicates"))
        if "lat" in si:
            r = first(np.abs(si["lat"]) > math.pi / 2)
            if r is not None:
                problems.append((r, f"{_label(fields, 'lat')}: {float(raw['lat'][r])!r} "
                                    f"{unit_of('lat')} is outside [-90, 90] deg",
                                 "latitude and longitude may be swapped, or the unit is wrong"))
    if not problems:
        return None
    return min(problems, key=lambda p: p[0])


def _label(fields: list[_Field], name: str) -> str:
    return next(f.label for f in fields if f.name == name)


def _parse(
    table: _Table, fields: list[_Field], convert: Converter,
    unit_of: Callable[[str], str | None],
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Raw and SI columns of the requested fields, validated (DataError with the line)."""
    raw = _fast_parse(table, fields)
    if raw is not None:
        si = convert(raw)
        if _first_problem(raw, si, fields, unit_of) is None:
            return raw, si
    raw, lines, error = _slow_parse(table, fields)
    si = convert(raw)
    problem = _first_problem(raw, si, fields, unit_of)
    if problem is not None:
        row, message, hint = problem
        raise DataError(message, table.source, int(lines[row]), hint=hint)
    if error is not None:
        raise error
    if not lines.size:
        raise _no_rows(table.source)
    return raw, si


# ============================================================================================
# readers


_RECORD_FIELDS = {"imu": (IMU_FIELDS, "imu.format", "IMU"), "gnss": (GNSS_FIELDS, "gnss.format", "GNSS"),
                  "mag": (MAG_FIELDS, "mag.format", "magnetometer"),
                  "odometry": (ODOMETRY_FIELDS, "odometry.format", "odometry")}


def record_lines(path: Any, column_map: ColumnMap | Mapping[str, Any] | None, kind: str,
                 unread: Mapping[int, int] | None = None,
                 max_bytes: int | None = None) -> np.ndarray:
    """The physical line of each record of a CSV log, counted as the readers count them
    (blank and comment lines are not records).

    Parameters
    ----------
    path, column_map : as for :func:`read_imu` / :func:`read_gnss` / :func:`read_mag`
    kind : {"imu", "gnss", "mag", "odometry"}
    unread : mapping, optional
        Line -> how many lines from it the reader could not read (its ``malformed_line`` and
        ``incomplete_line`` events): those are not records either.

    Returns
    -------
    (n,) int64 ndarray
        1-based lines; empty when the file cannot be decoded (the count then matches nothing).
    """
    fields, key, what = _RECORD_FIELDS[kind]
    unread = unread or {}
    out: list[int] = []
    try:
        table = _prepare(path, column_map, key, fields, what, max_bytes)
        skip = 0
        for line, _, _ in _iter_lines(table.data, table.body_pos, table.end, table.body_line,
                                      table.cm.comment, table.source):
            skip = max(skip, unread.get(line, 0))
            if skip:
                skip -= 1
                continue
            out.append(line)
    except (InsprocError, OSError):
        pass
    return np.asarray(out, dtype=np.int64)


def _prepare(path: Any, column_map: ColumnMap | Mapping[str, Any] | None, key: str,
             allowed: tuple[str, ...], what: str, max_bytes: int) -> _Table:
    if column_map is None or isinstance(column_map, Mapping):
        cm = ColumnMap.from_dict(column_map, key=key)  # a config mapping is validated here
    elif isinstance(column_map, ColumnMap):
        cm = column_map
    else:
        raise TypeError(f"column_map must be a ColumnMap, not {type(column_map).__name__}")
    cm.check_fields(allowed, what)
    source, data = _load(path, max_bytes)
    return _open_table(data, source, cm)


def read_imu(
    path: str | os.PathLike[str], column_map: ColumnMap | Mapping[str, Any] | None = None, *,
    max_bytes: int | None = None,
) -> ImuData:
    """Read IMU samples (rates or increments).

    Parameters
    ----------
    path : str or path-like
        CSV file (plain or gzip), or ``"-"`` for standard input.
    column_map : ColumnMap or mapping, optional
        Layout of a foreign file (``imu.format``, a ColumnMap or its config mapping); default: the canonical layout
        (time [s]; gyro_* [rad/s] and accel_* [m/s^2], or dtheta_* [rad] and dvel_* [m/s];
        optional temp [deg C]).
    max_bytes : int
        Cap on the (decompressed) size [bytes].

    Returns
    -------
    ImuData
        SI, body frame FRD, ``kind`` "rate" or "increment".

    Raises
    ------
    DataError
        Unreadable file, missing column, both or neither of rates and increments, bad cell,
        time not strictly increasing, ... with the file name and line.
    ConfigError
        A column map that does not fit IMU data.
    """
    table = _prepare(path, column_map, "imu.format", IMU_FIELDS, "IMU", max_bytes)
    fields = _imu_fields(table)
    _, si = _parse(table, fields, table.cm.convert, table.cm.unit_for)
    return table.cm.build_imu(si, table.source)


def read_gnss(
    path: str | os.PathLike[str], column_map: ColumnMap | Mapping[str, Any] | None = None, *,
    max_bytes: int | None = None,
) -> GnssData:
    """Read GNSS antenna solutions.

    Parameters
    ----------
    path : str or path-like
        CSV file (plain or gzip), or ``"-"`` for standard input; a ``.pos`` file without a
        column map is read as an RTKLIB solution (:mod:`insproc.io.rtklib`), a ``.nmea`` file
        as NMEA 0183 GGA/RMC/VTG (:mod:`insproc.io.nmea`).
    column_map : ColumnMap or mapping, optional
        Layout of a foreign file (``gnss.format``); default: the canonical layout
        (time [s], lat and lon [deg], height [m]; optional sigma_n/e/d [m], vel_n/e/d [m/s],
        sigma_vn/ve/vd [m/s], num_sats, fix; empty optional cells are NaN).
    max_bytes : int
        Cap on the (decompressed) size [bytes].

    Returns
    -------
    GnssData
        Latitude and longitude in radians, SI otherwise.
    """
    from insproc.io.rtklib import is_pos, read_pos

    if column_map is None and is_pos(path):        # an RTKLIB solution file
        return read_pos(path, max_bytes)
    from insproc.io.nmea import is_nmea, read_nmea

    if column_map is None and is_nmea(path):       # an NMEA 0183 log
        return read_nmea(path, max_bytes=max_bytes)
    table = _prepare(path, column_map, "gnss.format", GNSS_FIELDS, "GNSS", max_bytes)
    fields = [_resolve(table, n, True) for n in ("time", "lat", "lon", "height")]
    for group in _GNSS_GROUPS:
        fields += _resolve_group(table, group)
    _, si = _parse(table, fields, table.cm.convert, table.cm.unit_for)  # type: ignore[arg-type]
    return table.cm.build_gnss(si, table.source)


def read_mag(
    path: str | os.PathLike[str], column_map: ColumnMap | Mapping[str, Any] | None = None, *,
    max_bytes: int | None = None,
) -> MagData:
    """Read magnetometer samples.

    Parameters
    ----------
    path : str or path-like
        CSV file (plain or gzip), or ``"-"`` for standard input.
    column_map : ColumnMap or mapping, optional
        Layout of a foreign file (``mag.format``); default: the canonical layout
        (time [s], mag_x/y/z [uT]).
    max_bytes : int
        Cap on the (decompressed) size [bytes].

    Returns
    -------
    MagData
        Flux density ``m_b`` [T] in the body frame FRD.
    """
    table = _prepare(path, column_map, "mag.format", MAG_FIELDS, "magnetometer", max_bytes)
    fields = [_resolve(table, n, True) for n in MAG_FIELDS]
    _, si = _parse(table, fields, table.cm.convert, table.cm.unit_for)  # type: ignore[arg-type]
    return table.cm.build_mag(si, table.source)


def odometry_fields(table: _Table) -> list[_Field]:
    """The odometry columns of a table: time and ``vel_x`` required; ``vel_y``, ``vel_z``,
    each sigma and the rate group optional (one by one: a wheel-speed log has none)."""
    fields = [_resolve(table, "time", True), _resolve(table, "vel_x", True)]
    for name in ODOMETRY_FIELDS[2:]:
        f = _resolve(table, name, False)
        if f is not None:
            fields.append(f)
    return fields  # type: ignore[return-value]


def read_odometry(
    path: str | os.PathLike[str], column_map: ColumnMap | Mapping[str, Any] | None = None, *,
    max_bytes: int | None = None,
) -> OdometryData:
    """Read wheel odometry: the vehicle frame's velocity (``odometry.csv``).

    Parameters
    ----------
    path : str or path-like
        CSV file (plain or gzip), or ``"-"`` for standard input.
    column_map : ColumnMap or mapping, optional
        Layout of a foreign file (``odometry.format``); default: the canonical layout, the
        one ``insproc convert`` writes from a ROS log: time [s], vel_x [m/s] (forward speed);
        optional vel_y, vel_z [m/s], sigma_vel_x/y/z [m/s], rate_x/y/z [rad/s] (vehicle FRD;
        empty optional cells are NaN).
    max_bytes : int
        Cap on the (decompressed) size [bytes].

    Returns
    -------
    OdometryData
        ``v_b`` with NaN where a component is absent, ``sigma_v_b`` and ``omega_b`` None
        when the file has none of their columns.
    """
    table = _prepare(path, column_map, "odometry.format", ODOMETRY_FIELDS, "odometry", max_bytes)
    fields = odometry_fields(table)
    _, si = _parse(table, fields, table.cm.convert, table.cm.unit_for)
    return table.cm.build_odometry(si, table.source)


def _trajectory_convert(raw: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    out = {}
    for name, values in raw.items():
        unit = _TRAJ_UNITS.get(name)
        out[name] = to_si(values, unit) if unit is not None else np.array(values, dtype=float)
    return out


def _trajectory_fields(table: _Table) -> tuple[list[_Field], dict[str, int]]:
    """The fields of a trajectory table: the canonical columns, the sigma groups it has and
    every other named column (name -> index), DataError on a name given twice."""
    fields = [_resolve(table, n, True) for n in TRAJECTORY_FIELDS]
    for group in _TRAJ_SIGMA_GROUPS:
        fields += _resolve_group(table, group)
    known = {f.index for f in fields}
    assert table.names is not None
    seen: dict[str, int] = {}
    for i, name in enumerate(table.names):
        if i in known or not name:
            continue
        if name in seen or name in _TRAJ_UNITS:
            raise DataError(f"column {name!r} appears twice in the header", table.source,
                            table.header_line, hint="give every column its own name")
        seen[name] = i
        fields.append(_Field(name, i, f"column {name!r}", required=False, allow_inf=True))
    return fields, seen


def read_trajectory(
    path: str | os.PathLike[str], *, max_bytes: int | None = None
) -> Trajectory:
    """Read a trajectory (an insproc output, or a reference/truth in the same layout).

    Parameters
    ----------
    path : str or path-like
        CSV file (plain or gzip), or ``"-"`` for standard input.  Columns: time [s], lat,
        lon [deg], height [m], vel_n/e/d [m/s], roll, pitch, yaw [deg]; optional
        sigma_n/e/d [m], sigma_vn/ve/vd [m/s], sigma_roll/pitch/yaw [deg]; any other named
        column is kept in ``extra`` (SI, as written).
    max_bytes : int
        Cap on the (decompressed) size [bytes].

    Returns
    -------
    Trajectory
        ``C_b_n`` from the Euler angles (Groves eq. 34), sigmas in SI.

    Notes
    -----
    A long plain file is read and parsed :data:`TRAJECTORY_PIECE_BYTES` at a time into the
    arrays of the result (memory: the result and one piece, not the file's text as well);
    a piece the fast parser cannot take, or any problem, sends the whole file to the exact
    parser, whose values and errors are the same.
    """
    traj = _read_trajectory_pieces(path, max_bytes)
    if traj is not None:
        return traj
    return _read_trajectory_whole(path, max_bytes)


def read_trajectory_pieces(
    path: str | os.PathLike[str], *, max_bytes: int | None = None
) -> list[Trajectory]:
    """:func:`read_trajectory` as a list of consecutive pieces (one per
    :data:`TRAJECTORY_PIECE_BYTES` of a long plain file, else one), each with its own
    arrays: a caller can let the rows it has used go (the report's comparison with a
    reference).  The values and errors are those of :func:`read_trajectory`."""
    pieces = _read_trajectory_pieces(path, max_bytes, as_pieces=True)
    return pieces if pieces is not None else [_read_trajectory_whole(path, max_bytes)]


def _read_trajectory_whole(path: Any, max_bytes: int | None) -> Trajectory:
    table = _prepare(path, None, "trajectory", TRAJECTORY_FIELDS, "trajectory", max_bytes)
    fields, seen = _trajectory_fields(table)
    _, si = _parse(table, fields, _trajectory_convert, _TRAJ_UNITS.get)  # type: ignore[arg-type]
    return _trajectory_from(si, fields, seen, table.source)


def _trajectory_from(si: Mapping[str, np.ndarray], fields: list[_Field], seen: dict[str, int],
                     source: str) -> Trajectory:
    """The Trajectory of parsed SI columns."""
    euler = np.column_stack([si["roll"], si["pitch"], si["yaw"]])
    names = {f.name for f in fields}

    def vec(group: Sequence[str]) -> np.ndarray | None:
        return np.column_stack([si[n] for n in group]) if group[0] in names else None

    return Trajectory(
        time=si["time"], L_b=si["lat"], lambda_b=si["lon"], h_b=si["height"],
        v_eb_n=np.column_stack([si["vel_n"], si["vel_e"], si["vel_d"]]),
        C_b_n=euler_to_dcm(euler),
        sigma_r_n=vec(_TRAJ_SIGMA_GROUPS[0]), sigma_v_n=vec(_TRAJ_SIGMA_GROUPS[1]),
        sigma_euler=vec(_TRAJ_SIGMA_GROUPS[2]),
        extra={name: si[name] for name in seen}, source=source,
    )


#: Bytes of a long trajectory file read and parsed at a time (:func:`read_trajectory`).
TRAJECTORY_PIECE_BYTES = 16 << 20


def _file_pieces(handle: Any, size: int) -> Iterator[bytes]:
    """The file's bytes from where ``handle`` is, ``size`` at a time, each piece ending at a
    line end (the last: where the file ends)."""
    carry = b""
    while True:
        block = handle.read(size)
        if not block:
            if carry:
                yield carry
            return
        data = carry + block if carry else block
        cut = data.rfind(b"\n") + 1
        if cut == 0:
            carry = data
            continue
        carry = data[cut:]
        yield data if cut == len(data) else data[:cut]


def _read_trajectory_pieces(path: Any, max_bytes: int | None, as_pieces: bool = False
                            ) -> Any:
    """:func:`read_trajectory` of a long, plain, regular file in pieces (``as_pieces``: as
    a list of them); None when the file is not one or a piece is not plain numbers (the
    caller then reads it whole)."""
    from insproc.io.limits import check_file, max_input_bytes, on_disk_bytes

    if str(path) == "-":
        return None
    try:
        st = check_file(path, "CSV file")
    except DataError:
        return None                 # refused by the whole read, in its words
    ceiling = max_input_bytes() if max_bytes is None else min(max_input_bytes(), max_bytes)
    piece = TRAJECTORY_PIECE_BYTES
    if st.st_size <= 2 * piece or st.st_size > ceiling or 2 * on_disk_bytes(st) < st.st_size:
        return None                 # short, over a limit, or sparse: the whole read's rules
    source = str(path)
    cm = ColumnMap.from_dict(None, key="trajectory")
    cm.check_fields(TRAJECTORY_FIELDS, "trajectory")
    try:
        with open(path, "rb") as handle:
            head = handle.read(piece)
            if head[:2] == b"\x1f\x8b" or head[:4] == b"\x28\xb5\x2f\xfd" or head.startswith(_BOM):
                return None
            cut = head.rfind(b"\n") + 1
            if cut == 0:
                return None
            table = _open_table(head[:cut], source, cm)
            fields, seen = _trajectory_fields(table)
            rows, last = head.count(b"\n", table.body_pos), head[-1:]   # lines: rows at most
            for block in iter(lambda: handle.read(piece), b""):
                rows, last = rows + block.count(b"\n"), block[-1:]
            rows += last != b"\n"
            handle.seek(table.body_pos)
            return _fill_trajectory(_file_pieces(handle, piece), table, fields, seen, rows,
                                    as_pieces)
    except (DataError, OSError):
        return None


def _fill_trajectory(pieces: Iterator[bytes], table: _Table, fields: list[_Field],
                     seen: dict[str, int], rows: int, as_pieces: bool = False) -> Any:
    """The Trajectory of the pieces (each whole lines of data rows), parsed one at a time
    into arrays of ``rows`` (at least the rows there are), or (``as_pieces``) the list of
    the pieces' Trajectories; None at anything unusual."""
    names = {f.name for f in fields}
    groups = [(attr, group) for attr, group in zip(("sigma_r_n", "sigma_v_n", "sigma_euler"),
                                                   _TRAJ_SIGMA_GROUPS) if group[0] in names]
    if as_pieces:
        rows = 0
    out = {name: np.empty(rows) for name in ("time", "lat", "lon", "height", *seen)}
    v_eb_n, C_b_n = np.empty((rows, 3)), np.empty((rows, 3, 3))
    sigmas = {attr: np.empty((rows, 3)) for attr, _ in groups}
    parts: list[Trajectory] = []
    last = -np.inf
    a = 0
    for data in pieces:
        end = _end_of_content(data, 0, len(data))
        if end == 0:
            continue
        nl = data.find(b"\n", end)
        sub = _Table(table.source, data, table.cm, table.names, table.header_line, table.ncols,
                     0, 1, len(data) if nl < 0 else nl + 1)
        raw = _fast_parse(sub, fields)
        if raw is None:
            return None
        si = _trajectory_convert(raw)
        if _first_problem(raw, si, fields, _TRAJ_UNITS.get) is not None:
            return None
        t = si["time"]
        b = a + t.size
        if not t[0] > last or (b > rows and not as_pieces):
            return None                 # the whole read says where time goes back
        last = t[-1]
        if as_pieces:
            try:
                parts.append(_trajectory_from(si, fields, seen, table.source))
            except DataError:
                return None
            a = b
            continue
        for name in out:
            out[name][a:b] = si[name]
        v_eb_n[a:b] = np.column_stack([si["vel_n"], si["vel_e"], si["vel_d"]])
        C_b_n[a:b] = euler_to_dcm(np.column_stack([si["roll"], si["pitch"], si["yaw"]]))
        for attr, group in groups:
            sigmas[attr][a:b] = np.column_stack([si[n] for n in group])
        a = b
    if a == 0:
        return None
    if as_pieces:
        return parts

    def cut(x: np.ndarray) -> np.ndarray:
        return x if a == rows else x[:a].copy()

    return Trajectory(
        time=cut(out["time"]), L_b=cut(out["lat"]), lambda_b=cut(out["lon"]),
        h_b=cut(out["height"]), v_eb_n=cut(v_eb_n), C_b_n=cut(C_b_n),
        **{attr: cut(x) for attr, x in sigmas.items()},
        extra={name: cut(out[name]) for name in seen}, source=table.source,
    )


# ============================================================================================
# writers


def _integer_or_float(values: np.ndarray) -> Any:
    """A polars series of integers (empty where NaN) when all values are whole, else floats."""
    import polars as pl

    finite = values[~np.isnan(values)]
    if finite.size and np.all(np.isfinite(finite)) and np.all(finite == np.round(finite)) \
            and np.all(np.abs(finite) < 2.0**53):
        return pl.Series(values, nan_to_null=True).cast(pl.Int64)
    return pl.Series(values)


def _write(path: str | os.PathLike[str], columns: dict[str, Any]) -> None:
    """Write named columns as CSV, atomically (``"-"``: standard output)."""
    import polars as pl

    for name in columns:
        if not name or any(c in name for c in ',"\r\n') or name != name.strip():
            raise ValueError(f"column name {name!r} cannot be written to CSV")
    frame = pl.DataFrame(
        {name: (col if isinstance(col, pl.Series) else pl.Series(name, np.asarray(col, float)))
         for name, col in columns.items()}
    )
    with atomic_write(path, "wb") as handle:
        try:
            frame.write_csv(handle, include_header=True, line_terminator="\n")
        except OSError as exc:
            raise DataError(f"cannot write {_source_name(path)!r}: {exc.strerror or exc}",
                            _source_name(path)) from None


def write_table(path: str | os.PathLike[str], columns: dict[str, np.ndarray]) -> None:
    """Write named 1-D columns (floats, bools as 0/1, or strings) as CSV, atomically.

    For result tables that are not in the data contract (filter states, innovations).
    """
    import polars as pl

    out: dict[str, Any] = {}
    for name, col in columns.items():
        a = np.asarray(col)
        if a.dtype.kind in "OUS":
            out[name] = pl.Series(name, [str(v) for v in a], dtype=pl.String)
        elif a.dtype.kind == "b":
            out[name] = pl.Series(name, a.astype(np.int64))
        else:
            out[name] = pl.Series(name, a.astype(float))
    _write(path, out)


def _xyz(prefix: str, v: np.ndarray, axes: str = "xyz", unit: str | None = None) -> dict[str, Any]:
    if unit is not None:
        v = from_si(v, unit)
    return {f"{prefix}{a}": v[:, i] for i, a in enumerate(axes)}


def write_imu(imu: ImuData, path: str | os.PathLike[str]) -> None:
    """Write IMU samples in the canonical layout (rates or increments, SI; temp if present).

    Parameters
    ----------
    imu : ImuData
    path : str or path-like
        Target file, written atomically; ``"-"`` for standard output.
    """
    g, a = ("gyro_", "accel_") if imu.kind == "rate" else ("dtheta_", "dvel_")
    columns: dict[str, Any] = {"time": imu.time, **_xyz(g, imu.gyro), **_xyz(a, imu.accel)}
    if imu.temp is not None:
        columns["temp"] = imu.temp
    _write(path, columns)


def write_gnss(gnss: GnssData, path: str | os.PathLike[str]) -> None:
    """Write GNSS solutions in the canonical layout (lat, lon in degrees; optional columns
    when present; num_sats and fix as integers where whole, empty where NaN)."""
    columns: dict[str, Any] = {
        "time": gnss.time, "lat": from_si(gnss.L_a, "deg"), "lon": from_si(gnss.lambda_a, "deg"),
        "height": gnss.h_a,
    }
    if gnss.sigma_r_n is not None:
        columns.update(_xyz("sigma_", gnss.sigma_r_n, "ned"))
    if gnss.v_ea_n is not None:
        columns.update(_xyz("vel_", gnss.v_ea_n, "ned"))
    if gnss.sigma_v_n is not None:
        columns.update(_xyz("sigma_v", gnss.sigma_v_n, "ned"))
    if gnss.num_sats is not None:
        columns["num_sats"] = _integer_or_float(gnss.num_sats)
    if gnss.fix is not None:
        columns["fix"] = _integer_or_float(gnss.fix)
    _write(path, columns)


def write_mag(mag: MagData, path: str | os.PathLike[str]) -> None:
    """Write magnetometer samples in the canonical layout (mag_x/y/z in uT)."""
    _write(path, {"time": mag.time, **_xyz("mag_", mag.m_b, unit="uT")})


def odometry_columns(odometry: OdometryData) -> dict[str, Any]:
    """The canonical odometry columns (:func:`read_odometry`): time, vel_x/y/z, and
    sigma_vel_x/y/z and rate_x/y/z when present (SI, vehicle FRD)."""
    columns: dict[str, Any] = {"time": odometry.time, **_xyz("vel_", odometry.v_b)}
    if odometry.sigma_v_b is not None:
        columns.update(_xyz("sigma_vel_", odometry.sigma_v_b))
    if odometry.omega_b is not None:
        columns.update(_xyz("rate_", odometry.omega_b))
    return columns


def write_odometry(odometry: OdometryData, path: str | os.PathLike[str]) -> None:
    """Write wheel odometry in the canonical layout (:func:`odometry_columns`)."""
    _write(path, odometry_columns(odometry))


def load_engine() -> None:
    """Import the CSV engine (polars) now rather than at the first read."""
    import polars  # noqa: F401


#: Trajectory rows formatted at a time by :func:`write_trajectory` (bounded memory).
WRITE_ROWS = 2**15


def write_trajectory(traj, path: str | os.PathLike[str]) -> None:
    """Write a trajectory in the canonical layout.

    Roll, pitch, yaw [deg] come from ``C_b_n`` (Groves eq. 33) with yaw in [-180, 180);
    sigma columns are written when present, then the ``extra`` columns under their keys.

    Parameters
    ----------
    traj : Trajectory, or an object with ``chunks()`` yielding Trajectory pieces in time order
        (estimation.smoother.RenderedTrajectory): written piece by piece, so the whole
        trajectory is never in memory.
    path : str or path-like
        Target file, written atomically; ``"-"`` for standard output.
    """
    import polars as pl

    pieces = traj.chunks() if hasattr(traj, "chunks") else [traj]
    first = True
    with atomic_write(path, "wb") as handle:
        for piece in pieces:
            for a in range(0, max(len(piece), 1), WRITE_ROWS):    # rows formatted at a time
                part = piece if len(piece) <= WRITE_ROWS else \
                    piece.take(slice(a, a + WRITE_ROWS))
                frame = pl.DataFrame({name: pl.Series(name, _column_values(col))
                                      for name, col in _trajectory_columns(part).items()})
                try:
                    frame.write_csv(handle, include_header=first, line_terminator="\n")
                except OSError as exc:
                    raise DataError(f"cannot write {_source_name(path)!r}: {exc.strerror or exc}",
                                    _source_name(path)) from None
                first = False
                del frame


def _column_values(col) -> np.ndarray:
    """float64, except integer columns (such as ``status``), which stay integers."""
    a = np.asarray(col)
    return a.astype(np.int64) if np.issubdtype(a.dtype, np.integer) else a.astype(float)


def _trajectory_columns(traj: Trajectory) -> dict[str, Any]:
    euler_deg = from_si(dcm_to_euler(traj.C_b_n), "deg")
    yaw = euler_deg[:, 2]
    yaw[yaw >= 180.0] -= 360.0
    columns: dict[str, Any] = {
        "time": traj.time, "lat": from_si(traj.L_b, "deg"), "lon": from_si(traj.lambda_b, "deg"),
        "height": traj.h_b, **_xyz("vel_", traj.v_eb_n, "ned"),
        "roll": euler_deg[:, 0], "pitch": euler_deg[:, 1], "yaw": yaw,
    }
    if traj.sigma_r_n is not None:
        columns.update(_xyz("sigma_", traj.sigma_r_n, "ned"))
    if traj.sigma_v_n is not None:
        columns.update(_xyz("sigma_v", traj.sigma_v_n, "ned"))
    if traj.sigma_euler is not None:
        sig = from_si(traj.sigma_euler, "deg")
        columns.update({"sigma_roll": sig[:, 0], "sigma_pitch": sig[:, 1], "sigma_yaw": sig[:, 2]})
    for name, values in traj.extra.items():
        if name in columns:
            raise ValueError(f"extra column {name!r} clashes with a trajectory column")
        columns[name] = values
    for name in columns:
        if not name or any(c in name for c in ',"\r\n') or name != name.strip():
            raise ValueError(f"column name {name!r} cannot be written to CSV")
    return columns
