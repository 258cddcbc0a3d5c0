"""Sensor logs read as they are, for the input checks (``insproc check``).

The readers of :mod:`insproc.io.csv` refuse a file at its first broken rule (a NaN, a
repeated or decreasing time, a short line), which is right for a run.  To *report* what is
wrong, these readers return the columns as they are in the file instead:

- through the same column map (columns, units, time scale and offset; ``skip_rows`` and
  ``skip_last_rows`` applied as for a run) but **without** the axes rotation: vectors stay
  in the sensor frame s, where ranges, saturation and stuck channels belong to one sensor
  axis each (``C_s_b`` is kept with the result);
- without validation: NaN, infinite values, empty cells (NaN), repeated and decreasing
  times are kept in file order;
- lines that cannot be read as a row (wrong number of fields, a cell that is not a number,
  bytes that are not UTF-8, overlong lines) are left out and reported as ``malformed_line``
  events with their line numbers; runs of them become one event;
- the first and the last data line of the file are compared with their neighbours
  (number of fields, decimals of fixed-format columns, digits of fixed-width integer
  columns): a line that looks cut short (a logger started or stopped in the middle of a
  line) is left out and reported as ``incomplete_line`` with the ``skip_rows`` /
  ``skip_last_rows`` that would drop it; lines dropped by the column map are reported as
  ``skipped_line`` (info), saying whether they look complete.

What cannot be read at all (a missing file, a missing column, no data row) raises the same
:class:`~insproc.errors.DataError` / :class:`~insproc.errors.ConfigError` as the run's
readers.  The fast parser of :mod:`insproc.io.csv` is used whenever it accepts the file.
"""

from __future__ import annotations

import os
import re
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np

from insproc.errors import DataError
from insproc.integrity.events import IntegrityEvent
from insproc.io.columnmap import GNSS_FIELDS, IMU_FIELDS, MAG_FIELDS, ColumnMap
from insproc.io.csv import (
    _BOM,
    _GNSS_GROUPS,
    MAX_LINE_BYTES,
    _Field,
    _fast_parse,
    _imu_fields,
    _iter_lines,
    _load,
    _open_table,
    _resolve,
    _resolve_group,
    _split,
    _Table,
    _to_float,
)

__all__ = ["RawImu", "RawGnss", "RawMag", "read_imu_raw", "read_gnss_raw", "read_mag_raw",
           "repaired_imu", "repaired_gnss"]

#: Neighbouring lines the first and last line are compared with.
REFERENCE_LINES = 50
_PLAIN = re.compile(r"^[+-]?(\d*)(?:\.(\d*))?$")
_NAN = float("nan")


@dataclass(frozen=True, eq=False)
class RawImu:
    """IMU columns as in the file: SI units, sensor axes, file order, no validation.

    ``gyro`` (n, 3) rad/s or rad, ``accel`` (n, 3) m/s^2 or m/s per ``kind``; ``time`` (n,) s;
    ``C_s_b`` the configured sensor-to-body matrix; ``events`` the line-level findings.
    """

    time: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    kind: str
    C_s_b: np.ndarray
    source: str
    events: tuple[IntegrityEvent, ...] = ()
    frame: str = "sensor axes (before the axes rotation)"

    def between(self, start: float | None, end: float | None) -> "RawImu":
        m = _window(self.time, start, end)
        return replace(self, time=self.time[m], gyro=self.gyro[m], accel=self.accel[m])


@dataclass(frozen=True, eq=False)
class RawGnss:
    """GNSS columns as in the file: lat/lon [rad], height [m], optional NED velocity [m/s],
    sigmas [m, m/s], num_sats, fix (None when absent); file order, no validation."""

    time: np.ndarray
    L_a: np.ndarray
    lambda_a: np.ndarray
    h_a: np.ndarray
    sigma_r_n: np.ndarray | None
    v_ea_n: np.ndarray | None
    sigma_v_n: np.ndarray | None
    num_sats: np.ndarray | None
    fix: np.ndarray | None
    source: str
    events: tuple[IntegrityEvent, ...] = ()

    def between(self, start: float | None, end: float | None) -> "RawGnss":
        m = _window(self.time, start, end)
        opt = {k: (None if getattr(self, k) is None else getattr(self, k)[m])
               for k in ("sigma_r_n", "v_ea_n", "sigma_v_n", "num_sats", "fix")}
        return replace(self, time=self.time[m], L_a=self.L_a[m], lambda_a=self.lambda_a[m],
                       h_a=self.h_a[m], **opt)


@dataclass(frozen=True, eq=False)
class RawMag:
    """Magnetometer columns as in the file: ``m_b`` (n, 3) [T] in the sensor axes (the
    name follows MagData; ``C_s_b`` rotates them into b), file order, no validation."""

    time: np.ndarray
    m_b: np.ndarray
    C_s_b: np.ndarray
    source: str
    events: tuple[IntegrityEvent, ...] = ()
    frame: str = "sensor axes (before the axes rotation)"

    def between(self, start: float | None, end: float | None) -> "RawMag":
        m = _window(self.time, start, end)
        return replace(self, time=self.time[m], m_b=self.m_b[m])


def _window(t: np.ndarray, start: float | None, end: float | None) -> np.ndarray:
    m = np.ones(t.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        if start is not None:
            m &= t >= start
        if end is not None:
            m &= t <= end
    return m


# ============================================================================================
# the first and last lines


def _shape(cell: str) -> tuple[int, int] | str | None:
    """(integer digits, decimals or -1) of a plain decimal; "free" for other numbers; None
    when the cell is not a number."""
    m = _PLAIN.match(cell)
    if m is not None and (m.group(1) or m.group(2)):
        return len(m.group(1)), (-1 if m.group(2) is None else len(m.group(2)))
    return "free" if _to_float(cell) is not None else None


def _looks_cut(text: str, refs: list[str], delimiter: str) -> list[str]:
    """Why a line looks cut short compared with its neighbours (empty: it looks complete)."""
    try:
        cells = _split(text, delimiter, "", 0)
    except DataError:
        return ["it cannot be split into fields"]
    ref_cells = []
    for r in refs:
        try:
            ref_cells.append(_split(r, delimiter, "", 0))
        except DataError:
            continue
    if not ref_cells:
        return []
    width = Counter(len(c) for c in ref_cells).most_common(1)[0][0]
    if len(cells) != width:
        return [f"{len(cells)} field{'s' if len(cells) != 1 else ''} instead of {width}"]
    problems = []
    for i in range(width):
        col = [_shape(rc[i]) for rc in ref_cells if len(rc) == width]
        if not col or any(s is None or s == "free" for s in col):
            continue
        own = _shape(cells[i])
        if own is None:
            problems.append(f"field {i + 1} {cells[i]!r} is not a number")
            continue
        if own == "free":
            continue
        decimals = {s[1] for s in col}
        digits = {s[0] for s in col}
        if len(decimals) == 1 and max(decimals) > 0 and own[1] < max(decimals):
            problems.append(f"field {i + 1} {cells[i]!r} has {max(own[1], 0)} decimals instead "
                            f"of {max(decimals)}")
        elif decimals == {-1} and len(digits) == 1 and own[1] == -1 and own[0] < max(digits):
            # a counter may just have crossed a power of ten: only a value far from its
            # neighbours (a lost digit changes it tenfold) is cut short
            smallest = min(abs(float(rc[i])) for rc in ref_cells if len(rc) == width)
            if abs(float(cells[i])) < 0.5 * smallest:
                problems.append(f"field {i + 1} {cells[i]!r} has {own[0]} digits instead of "
                                f"{max(digits)}")
    return problems


@dataclass(frozen=True)
class _Line:
    line: int
    pos: int       # byte offset of the line
    end: int       # byte offset just after its newline (or the end of the data)
    text: str


def _data_lines_from(data: bytes, start: int, lineno: int, comment: str | None, source: str,
                     count: int) -> list[_Line]:
    """The first ``count`` data lines from ``start`` (stops quietly at unreadable lines)."""
    out: list[_Line] = []
    try:
        for line, pos, text in _iter_lines(data, start, len(data), lineno, comment, source):
            nl = data.find(b"\n", pos)
            out.append(_Line(line, pos, len(data) if nl < 0 else nl + 1, text))
            if len(out) >= count:
                break
    except DataError:
        pass
    return out


def _data_lines_back(data: bytes, low: int, comment: str | None, count: int) -> list[_Line]:
    """The last ``count`` data lines at or after byte ``low``, last first."""
    prefix = comment.encode() if comment else None
    out: list[_Line] = []
    end = len(data)
    while end > low and len(out) < count:
        stop = end - 1 if data[end - 1:end] == b"\n" else end
        start = max(low, data.rfind(b"\n", low, stop) + 1)
        raw = data[start:stop]
        stripped = raw.strip()
        if stripped and not (prefix and stripped.startswith(prefix)) and len(raw) <= MAX_LINE_BYTES:
            out.append(_Line(0, start, end, raw.decode("utf-8", "replace")))
        end = start
    if out:
        first_line = data.count(b"\n", 0, out[-1].pos) + 1
        numbered = []
        for item in reversed(out):
            numbered.append(replace(item, line=first_line + data.count(b"\n", out[-1].pos, item.pos)))
        out = list(reversed(numbered))
    return out


@dataclass(frozen=True)
class _Edge:
    where: str                 # "first" | "last"
    line: _Line
    problems: list[str]
    skipped: bool              # dropped by skip_rows / skip_last_rows
    skipped_lines: list[int]   # every line the column map drops at this end


def _edges(data: bytes, table: _Table, source: str) -> list[_Edge]:
    cm = table.cm
    start = 3 if data.startswith(_BOM) else 0
    head = _data_lines_from(data, start, 1, cm.comment, source,
                            (1 if cm.header else 0) + cm.skip_rows + REFERENCE_LINES + 1)
    if cm.header and head:
        head = head[1:]
    edges: list[_Edge] = []
    if head:
        skipped = head[: cm.skip_rows]
        refs = [x.text for x in head[cm.skip_rows + (0 if cm.skip_rows else 1):]]
        edges.append(_Edge("first", head[0], _looks_cut(head[0].text, refs, cm.delimiter),
                           bool(skipped), [x.line for x in skipped]))
    body_start = head[0].pos if head else table.body_pos
    tail = _data_lines_back(data, body_start, cm.comment, cm.skip_last_rows + REFERENCE_LINES + 1)
    if tail and (not head or tail[0].pos != head[0].pos):
        skipped = tail[: cm.skip_last_rows]
        refs = [x.text for x in tail[cm.skip_last_rows + (0 if cm.skip_last_rows else 1):]]
        last = tail[0]
        problems = _looks_cut(last.text, refs, cm.delimiter)
        if problems and not data.endswith(b"\n"):
            problems.append("the file does not end with a newline")
        edges.append(_Edge("last", last, problems, bool(skipped), [x.line for x in skipped]))
    return edges


# ============================================================================================
# tolerant parsing


def _tolerant_parse(table: _Table, fields: list[_Field]):
    """Raw columns of every readable row, and the lines that could not be read.

    Returns
    -------
    raw : dict of str -> (m,) float64
    bad : list of (line, problem, rows read before it)
    """
    cm = table.cm
    values = {f.name: [] for f in fields}
    bad: list[tuple[int, str, int]] = []
    prefix = cm.comment
    rows = 0
    body = table.data[table.body_pos:table.end]
    for i, raw in enumerate(body.split(b"\n")):
        lineno = table.body_line + i
        if not raw.strip():
            continue
        if len(raw) > MAX_LINE_BYTES:
            bad.append((lineno, f"line is longer than {MAX_LINE_BYTES} bytes", rows))
            continue
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            bad.append((lineno, f"line is not UTF-8 text (byte 0x{raw[exc.start]:02x} at column "
                                f"{exc.start + 1})", rows))
            continue
        stripped = text.strip()
        if not stripped or (prefix and stripped.startswith(prefix)):
            continue
        try:
            cells = _split(text, cm.delimiter, table.source, lineno)
        except DataError as exc:
            bad.append((lineno, exc.message, rows))
            continue
        if len(cells) != table.ncols:
            bad.append((lineno, f"line has {len(cells)} field{'s' if len(cells) != 1 else ''} "
                                f"instead of {table.ncols}", rows))
            continue
        row = []
        problem = None
        for f in fields:
            cell = cells[f.index]
            if not cell:
                if f.name == "time":
                    problem = f"{f.label} is empty"
                    break
                row.append(_NAN)
                continue
            number = _to_float(cell)
            if number is None:
                shown = cell if len(cell) <= 40 else cell[:37] + "..."
                problem = f"{f.label}: {shown!r} is not a number"
                break
            row.append(number)
        if problem is not None:
            bad.append((lineno, problem, rows))
            continue
        for f, number in zip(fields, row):
            values[f.name].append(number)
        rows += 1
    raw_cols = {name: np.array(v, dtype=np.float64) for name, v in values.items()}
    return raw_cols, bad


# ============================================================================================
# readers


def _column_map(column_map: ColumnMap | Mapping[str, Any] | None, key: str) -> ColumnMap:
    if column_map is None or isinstance(column_map, Mapping):
        return ColumnMap.from_dict(column_map, key=key)
    if isinstance(column_map, ColumnMap):
        return column_map
    raise TypeError(f"column_map must be a ColumnMap, not {type(column_map).__name__}")


def _time_at(t: np.ndarray, i: int) -> float | None:
    return float(t[i]) if 0 <= i < t.size else None


def _read(path: Any, column_map: Any, key: str, allowed: tuple[str, ...], what: str,
          max_bytes: int, choose: Callable[[_Table], list[_Field]], sensor: str):
    cm = _column_map(column_map, key)
    cm.check_fields(allowed, what)
    source, data = _load(path, max_bytes)
    table = _open_table(data, source, cm)
    edges = _edges(data, table, source)
    dropped: list[_Edge] = []
    for edge in edges:
        if edge.skipped or not edge.problems:
            continue
        if edge.where == "first" and edge.line.pos == table.body_pos:
            rest = _data_lines_from(data, edge.line.end, edge.line.line + 1, cm.comment, source, 1)
            if not rest or rest[0].pos >= table.end:
                continue
            try:
                ncols = table.ncols if table.names is not None else \
                    len(_split(rest[0].text, cm.delimiter, source, rest[0].line))
            except DataError:
                continue
            table = replace(table, body_pos=rest[0].pos, body_line=rest[0].line, ncols=ncols)
            dropped.append(edge)
        elif edge.where == "last" and edge.line.end >= table.end > edge.line.pos > table.body_pos:
            table = replace(table, end=edge.line.pos)
            dropped.append(edge)
    fields = choose(table)
    raw = _fast_parse(table, fields)
    bad: list[tuple[int, str, int]] = []
    if raw is None:
        raw, bad = _tolerant_parse(table, fields)
    n = raw["time"].size
    if n == 0:
        raise DataError("no readable data rows", source,
                        hint="every row is malformed: check the delimiter and the column map")
    si = cm.convert(raw)
    t = si["time"]
    events: list[IntegrityEvent] = []
    for edge in edges:
        at = _time_at(t, 0 if edge.where == "first" else n - 1)
        option = f"{cm.key}.skip_rows" if edge.where == "first" else f"{cm.key}.skip_last_rows"
        if edge.skipped:
            lines = edge.skipped_lines
            span = f"line {lines[0]}" if len(lines) == 1 else f"lines {min(lines)}-{max(lines)}"
            looks = (f"the {edge.where} line looks incomplete: {'; '.join(edge.problems)}"
                     if edge.problems else f"the {edge.where} line looks complete")
            events.append(IntegrityEvent(
                sensor=sensor, channel="line", t_start=at, t_end=at, type="skipped_line",
                severity="info", action="excluded",
                detail=f"{span} skipped by {option} ({looks})", samples=len(lines),
                line=edge.line.line))
        elif edge in dropped:
            events.append(IntegrityEvent(
                sensor=sensor, channel="line", t_start=at, t_end=at, type="incomplete_line",
                severity="error", action="excluded",
                detail=f"the {edge.where} line (line {edge.line.line}) looks cut short: "
                       f"{'; '.join(edge.problems)}; it is left out (set {option}: 1)",
                samples=1, line=edge.line.line))
    # runs of consecutive bad lines (no readable row between them) become one event
    i = 0
    while i < len(bad):
        j = i
        while j + 1 < len(bad) and bad[j + 1][2] == bad[i][2]:
            j += 1
        first_line, problem, before = bad[i]
        count = j - i + 1
        where = f"line {first_line}" if count == 1 else \
            f"{count} lines from line {first_line} to {bad[j][0]}"
        events.append(IntegrityEvent(
            sensor=sensor, channel="line", t_start=_time_at(t, before - 1), t_end=_time_at(t, before),
            type="malformed_line", severity="error", action="excluded",
            detail=f"{where} cannot be read ({problem}); insproc run stops at such lines",
            samples=count, line=first_line))
        i = j + 1
    return cm, source, si, tuple(events)


def read_imu_raw(path: str | os.PathLike[str],
                 column_map: ColumnMap | Mapping[str, Any] | None = None, *,
                 max_bytes: int | None = None) -> RawImu:
    """IMU log as in the file (see the module docstring).

    Parameters
    ----------
    path : str or path-like
        CSV file (plain or gzip), or ``"-"`` for standard input.
    column_map : ColumnMap or mapping, optional
        ``imu.format``; default: the canonical layout.
    max_bytes : int
        Cap on the (decompressed) size [bytes].

    Returns
    -------
    RawImu

    Raises
    ------
    DataError, ConfigError
        What the run's reader raises for an unreadable file or layout, and "no readable data
        rows" when no row can be read.
    """
    cm, source, si, events = _read(path, column_map, "imu.format", IMU_FIELDS, "IMU", max_bytes,
                                   _imu_fields, "imu")
    kind = "rate" if "gyro_x" in si else "increment"
    g, a = ("gyro", "accel") if kind == "rate" else ("dtheta", "dvel")
    return RawImu(time=si["time"], gyro=np.column_stack([si[f"{g}_{x}"] for x in "xyz"]),
                  accel=np.column_stack([si[f"{a}_{x}"] for x in "xyz"]), kind=kind,
                  C_s_b=cm.C_s_b, source=source, events=events)


def _gnss_fields(table: _Table) -> list[_Field]:
    fields = [_resolve(table, n, True) for n in ("time", "lat", "lon", "height")]
    for group in _GNSS_GROUPS:
        fields += _resolve_group(table, group)
    return fields  # type: ignore[return-value]


def read_gnss_raw(path: str | os.PathLike[str],
                  column_map: ColumnMap | Mapping[str, Any] | None = None, *,
                  max_bytes: int | None = None) -> RawGnss:
    """GNSS log as in the file (see the module docstring and :func:`read_imu_raw`)."""
    _, source, si, events = _read(path, column_map, "gnss.format", GNSS_FIELDS, "GNSS",
                                  max_bytes, _gnss_fields, "gnss")

    def vec(names: tuple[str, ...]) -> np.ndarray | None:
        return np.column_stack([si[x] for x in names]) if names[0] in si else None

    return RawGnss(time=si["time"], L_a=si["lat"], lambda_a=si["lon"], h_a=si["height"],
                   sigma_r_n=vec(_GNSS_GROUPS[0]), v_ea_n=vec(_GNSS_GROUPS[1]),
                   sigma_v_n=vec(_GNSS_GROUPS[2]), num_sats=si.get("num_sats"), fix=si.get("fix"),
                   source=source, events=events)


def read_mag_raw(path: str | os.PathLike[str],
                 column_map: ColumnMap | Mapping[str, Any] | None = None, *,
                 max_bytes: int | None = None) -> RawMag:
    """Magnetometer log as in the file, flux density in tesla (see :func:`read_imu_raw`)."""
    cm, source, si, events = _read(
        path, column_map, "mag.format", MAG_FIELDS, "magnetometer", max_bytes,
        lambda table: [_resolve(table, n, True) for n in MAG_FIELDS], "mag")
    return RawMag(time=si["time"], m_b=np.column_stack([si[f"mag_{x}"] for x in "xyz"]),
                  C_s_b=cm.C_s_b, source=source, events=events)


# ------------------------------------------------------------------------------------------
# repair for a run: what the strict readers refuse, made usable


def _in_order(t: np.ndarray, finite: np.ndarray) -> np.ndarray:
    """Samples to keep: finite, and later than every earlier kept sample (duplicates and
    samples that go back in time are left out)."""
    tt = np.where(finite, t, -np.inf)
    before = np.maximum.accumulate(np.r_[-np.inf, tt[:-1]])
    return finite & (tt > before)


def _episode_span(t: np.ndarray, s: int, e: int) -> tuple[float | None, float | None]:
    """Times of the first and last record of records ``s..e`` (their finite times; for
    records without a finite time, the records around them)."""
    seg = t[s:e + 1]
    finite = seg[np.isfinite(seg)]
    if finite.size:
        return float(finite.min()), float(finite.max())
    return _time_at(t, s - 1), _time_at(t, e + 1)


def _time_events(t: np.ndarray, sensor: str, kept: np.ndarray, source: str,
                 bad_values: np.ndarray | None = None) -> list[IntegrityEvent]:
    """The events of the records a repair leaves out: the time checks' (NaN, repeated and
    decreasing times), one ``nan`` event per run of consecutive records with non-finite
    values (``bad_values``), and one ``repaired`` event per run of consecutive records left
    out (an episode), each spanning its own records only.  The data returned by the repair
    lacks these records already (:func:`insproc.integrity.inputs.exclusion_mask` leaves out
    nothing more for them)."""
    from insproc.integrity.inputs import _runs, check_time

    events = [e for e in check_time(t, sensor=sensor)
              if e.type in ("nan", "duplicate_time", "time_backwards")]
    if bad_values is not None:
        for s, e in zip(*_runs(bad_values)):
            t0, t1 = _episode_span(t, s, e)
            count = int(e - s + 1)
            events.append(IntegrityEvent(
                sensor=sensor, channel="*", t_start=t0, t_end=t1, type="nan", severity="error",
                action="excluded", samples=count,
                detail=f"{count} record{'s' if count != 1 else ''} with NaN or infinite values"))
    for s, e in zip(*_runs(~kept)):
        t0, t1 = _episode_span(t, s, e)
        count = int(e - s + 1)
        when = "" if t0 is None else f" at t={t0:.3f} s" if t0 == t1 else \
            f" from t={t0:.3f} to {t1:.3f} s"
        events.append(IntegrityEvent(
            sensor=sensor, channel="*", t_start=t0, t_end=t1, type="repaired",
            severity="warning", action="excluded", samples=count,
            detail=f"{source}: {count} record{'s' if count != 1 else ''}{when} left out for the "
                   "run (non-finite values, repeated or decreasing times); the strapdown "
                   "bridges the interval they leave"))
    return events


def repaired_imu(path: str | os.PathLike[str], column_map: Any = None, *, raw=None):
    """An IMU log the strict reader refuses (NaN, repeated or decreasing times) made usable:
    those records left out, the rest rotated into body axes -> (ImuData, events)."""
    from insproc.timeseries import ImuData

    raw = read_imu_raw(path, column_map) if raw is None else raw   # raw: as read, time repaired
    finite = np.isfinite(raw.time) & np.isfinite(raw.gyro).all(axis=1) & np.isfinite(raw.accel).all(axis=1)
    keep = _in_order(raw.time, finite)
    if np.count_nonzero(keep) < 2:
        raise DataError("fewer than two usable IMU records", source=raw.source)
    events = list(raw.events) + _time_events(raw.time, "imu", keep, raw.source,
                                             np.isfinite(raw.time) & ~finite)
    C = np.asarray(raw.C_s_b, dtype=float)
    imu = ImuData(time=raw.time[keep], gyro=raw.gyro[keep] @ C.T, accel=raw.accel[keep] @ C.T,
                  kind=raw.kind, source=raw.source)
    return imu, events


def repaired_mag(path: str | os.PathLike[str], column_map: Any = None, *, raw=None):
    """A magnetometer log the strict reader refuses, made usable (see :func:`repaired_imu`)."""
    from insproc.timeseries import MagData

    raw = read_mag_raw(path, column_map) if raw is None else raw   # raw: as read, time repaired
    finite = np.isfinite(raw.time) & np.isfinite(raw.m_b).all(axis=1)
    keep = _in_order(raw.time, finite)
    if not keep.any():
        raise DataError("no usable magnetometer record", source=raw.source)
    events = list(raw.events) + _time_events(raw.time, "mag", keep, raw.source,
                                             np.isfinite(raw.time) & ~finite)
    C = np.asarray(raw.C_s_b, dtype=float)
    return MagData(time=raw.time[keep], m_b=raw.m_b[keep] @ C.T, source=raw.source), events


def repaired_gnss(path: str | os.PathLike[str], column_map: Any = None, *, raw=None):
    """A GNSS log the strict reader refuses, made usable (see :func:`repaired_imu`)."""
    from insproc.timeseries import GnssData

    raw = read_gnss_raw(path, column_map) if raw is None else raw   # raw: as read, time repaired
    finite = np.isfinite(raw.time) & np.isfinite(raw.L_a) & np.isfinite(raw.lambda_a) & np.isfinite(raw.h_a)
    keep = _in_order(raw.time, finite)
    if not keep.any():
        raise DataError("no usable GNSS record", source=raw.source)
    events = list(raw.events) + _time_events(raw.time, "gnss", keep, raw.source,
                                             np.isfinite(raw.time) & ~finite)
    opt = {k: (None if getattr(raw, k) is None else getattr(raw, k)[keep])
           for k in ("sigma_r_n", "v_ea_n", "sigma_v_n", "num_sats", "fix")}
    gnss = GnssData(time=raw.time[keep], L_a=raw.L_a[keep], lambda_a=raw.lambda_a[keep],
                    h_a=raw.h_a[keep], source=raw.source, **opt)
    return gnss, events
