"""Reading a log of unknown layout as a numeric table, and writing the column map it needs.

:func:`read_table` reads any delimited text log (plain or gzip, ``-`` for standard input)
without being told its layout:

- the comment prefix (``#``, ``%`` or ``//`` at the start of a line), the delimiter (``,``,
  ``;``, tab, ``|`` or runs of whitespace: the one that splits the most lines into the same
  number of numeric fields) and whether the first line is a header (mostly non-numeric cells
  above numeric rows) are sniffed from the text;
- rows after the header that are not numbers (a units row), and a first or last line that
  looks cut short against its neighbours (:func:`insproc.io.rawcsv._looks_cut`), become
  ``skip_rows`` / ``skip_last_rows``; other unreadable lines are NaN rows, counted;
- the result is a float64 table of the file's values, in file units.

:func:`name_roles` recognises header names (``gyro_x``, ``AccX``, ``wz``, ``dvel_y``,
``t_ms``, ``acc_x [g]``): roles, axis letters and unit hints.  :func:`read_mcap_imu` reads
the IMU messages of an MCAP in the message frame.  :func:`imu_format` and
:func:`config_snippet` turn an :class:`~insproc.sensors.inspect.Inspection` into the
``imu.format`` column map (:mod:`insproc.io.columnmap`) and the YAML a run accepts, and
:func:`verify_format` reads the log back through that map.

The detection itself, on arrays, is :mod:`insproc.sensors.inspect`.
"""

from __future__ import annotations

import os
import re
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from insproc.errors import DataError, InsprocError
from insproc.io.csv import _load
from insproc.io.rawcsv import _looks_cut

__all__ = [
    "Table",
    "config_snippet",
    "imu_format",
    "is_message_log",
    "mag_format",
    "message_convention",
    "name_roles",
    "read_mcap_imu",
    "read_table",
    "verify_format",
    "with_time_tag",
]

#: Lines sampled to sniff the delimiter and the header.
SNIFF_LINES = 400
_COMMENT_PREFIXES = ("//", "#", "%")
_DELIMITERS = (",", ";", "\t", "|", "whitespace")
_BOM = "\ufeff"


@dataclass(frozen=True)
class Table:
    """A log read as numbers.

    Attributes
    ----------
    source : str
        File name.
    values : (n, m) ndarray
        Data rows in file units (NaN where a cell is not a number).
    names : list of str or None
        Header cells, or names from a comment line just above the data (then ``header`` is
        false), or None.
    header : bool
        The first non-comment line is a header row.
    delimiter : str
        Column-map delimiter: ``","``, ``";"``, ``"\\t"``, ``"|"`` or ``"whitespace"``.
    comment : str or None
        Comment-line prefix.
    skip_rows, skip_last_rows : int
        Rows after the header, and at the end, that a reader must drop.
    lines : (n,) ndarray
        1-based physical line of each row.
    bad_lines : list of (int, str)
        Unreadable lines inside the data (line, reason).
    notes : list of str
        What the sniffing found, in words.
    """

    source: str
    values: np.ndarray
    names: list[str] | None
    header: bool
    delimiter: str
    comment: str | None
    skip_rows: int
    skip_last_rows: int
    lines: np.ndarray
    bad_lines: list = field(default_factory=list)
    notes: list = field(default_factory=list)


def _split(text: str, delimiter: str) -> list[str]:
    if delimiter == "whitespace":
        return text.split()
    return [c.strip().strip('"').strip() for c in text.split(delimiter)]


def _is_number(cell: str) -> bool:
    if not cell or "_" in cell:
        return False
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _sniff_delimiter(sample: list[str]) -> tuple[str, int]:
    best, best_score, best_n = None, -1.0, 0
    for d in _DELIMITERS:
        counts = [len(_split(s, d)) for s in sample]
        mode, freq = Counter(counts).most_common(1)[0]
        if mode < 2:
            continue
        rows = [_split(s, d) for s, c in zip(sample, counts) if c == mode]
        cells = [c for r in rows for c in r]
        numeric = sum(_is_number(c) for c in cells) / max(len(cells), 1)
        score = (freq / len(sample)) * numeric + 0.001 * min(mode, 50)
        if score > best_score + 1e-9:
            best, best_score, best_n = d, score, mode
    if best is None or best_score < 0.3:
        raise DataError("cannot find numeric columns: no delimiter splits the lines into "
                        "numbers", hint="inspect reads delimited text logs (CSV, TSV, "
                        "whitespace) and MCAP files")
    return best, best_n


def read_table(path: str | os.PathLike[str], *, max_bytes: int | None = None
               ) -> Table:
    """Read a delimited text log of unknown layout as a numeric table (module docstring).

    Raises
    ------
    DataError
        Unreadable, not text, empty, or without numeric columns.
    """
    source, data = _load(path, max_bytes)
    if b"\x00" in data[:4096]:
        raise DataError("not a text file (it holds NUL bytes)", source,
                        hint="inspect reads delimited text logs and MCAP files")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})",
                        source, hint="save the log as UTF-8 or ASCII text") from None
    if text.startswith(_BOM):
        text = text[1:]
    raw_lines = text.splitlines()
    entries = [(i + 1, s) for i, s in enumerate(raw_lines) if s.strip()]
    if not entries:
        raise DataError("the file is empty", source)
    # comment prefix: the one that starts the most lines
    prefixes = Counter(p for _, s in entries for p in _COMMENT_PREFIXES
                       if s.lstrip().startswith(p))
    comment = max(prefixes, key=lambda p: (prefixes[p], len(p))) if prefixes else None
    body = [(n, s) for n, s in entries if not (comment and s.lstrip().startswith(comment))]
    comment_lines = [(n, s) for n, s in entries if comment and s.lstrip().startswith(comment)]
    if not body:
        raise DataError("the file holds only comment lines", source)
    if len(body) == 1:
        raise DataError("no data rows (one line only)", source,
                        hint="an IMU log needs a row per sample")
    step = max(1, len(body) // SNIFF_LINES)
    sample = [s for _, s in body[1:SNIFF_LINES // 2 + 1]] + [s for _, s in body[1::step]]
    sample = sample[: 2 * SNIFF_LINES] or [body[0][1]]
    try:
        delimiter, ncols = _sniff_delimiter(sample)
    except DataError as exc:
        raise DataError(exc.message, source, hint=exc.hint) from None
    notes = []
    first = _split(body[0][1], delimiter)
    names = None
    header = False
    if sum(_is_number(c) for c in first) < 0.5 * len(first) and len(body) > 1:
        header = True
        names = first
        notes.append(f"header row at line {body[0][0]}: " + ", ".join(names[:16])
                     + (" ..." if len(names) > 16 else ""))
        rows = body[1:]
    else:
        rows = body
        # a commented line of names just above the data
        above = [s for n, s in comment_lines if n < body[0][0]]
        if above:
            cand = _split(above[-1].lstrip()[len(comment or ""):].strip(), delimiter)
            if len(cand) == ncols and sum(_is_number(c) for c in cand) == 0:
                names = cand
                notes.append("column names from the comment line above the data: "
                             + ", ".join(names[:16]))
    width = len(names) if header and names else ncols
    # leading rows that are not data (a units row, a cut first line)
    skip = 0
    while skip < len(rows) and skip < 10:
        cells = _split(rows[skip][1], delimiter)
        if len(cells) == width and all(_is_number(c) for c in cells):
            break
        skip += 1
    if skip:
        notes.append(f"{skip} row(s) after the header are not data (line {rows[0][0]}): "
                     f"skip_rows {skip}")
    refs = [s for _, s in rows[skip + 1: skip + 51]]
    if len(rows) > skip + 10 and _looks_cut(rows[skip][1], refs, delimiter):
        notes.append(f"line {rows[skip][0]} looks cut short "
                     f"({'; '.join(_looks_cut(rows[skip][1], refs, delimiter))}): skipped")
        skip += 1
    skip_last = 0
    end = len(rows)
    while end > skip and skip_last < 10:
        cells = _split(rows[end - 1][1], delimiter)
        if len(cells) == width and all(_is_number(c) for c in cells):
            break
        end -= 1
        skip_last += 1
    refs = [s for _, s in rows[max(skip, end - 51): end - 1]]
    if end - skip > 10 and _looks_cut(rows[end - 1][1], refs, delimiter):
        notes.append(f"the last line {rows[end - 1][0]} looks cut short: skipped")
        end -= 1
        skip_last += 1
    elif skip_last:
        notes.append(f"the last {skip_last} row(s) are not data: skip_last_rows {skip_last}")
    rows = rows[skip:end]
    if not rows:
        raise DataError("no data rows", source)
    lines = np.array([n for n, _ in rows], dtype=np.int64)
    bad: list = []
    values = _fast_values(rows, delimiter, width)
    if values is None:
        values = np.full((len(rows), width), np.nan)
        for k, (n, s) in enumerate(rows):
            c = _split(s, delimiter)
            if len(c) != width:
                bad.append((n, f"{len(c)} fields instead of {width}"))
                continue
            row = []
            for x in c:
                try:
                    row.append(float(x) if x else np.nan)
                except ValueError:
                    row.append(np.nan)
            values[k] = row
            if any(not _is_number(x) for x in c):
                bad.append((n, "a cell is not a number"))
    if bad:
        notes.append(f"{len(bad)} unreadable line(s) inside the data (first: line {bad[0][0]}, "
                     f"{bad[0][1]}): insproc run refuses them, insproc check lists them")
    return Table(source, values, names, header, delimiter, comment, skip, skip_last, lines,
                 bad, notes)


def _fast_values(rows: list, delimiter: str, width: int) -> np.ndarray | None:
    """All rows as float64 by polars (None when any row does not parse: the exact path)."""
    import polars as pl

    if delimiter == "whitespace":
        body = "\n".join(" ".join(s.split()) for _, s in rows)
        sep = " "
    else:
        body = "\n".join(s for _, s in rows)
        sep = delimiter
    try:
        frame = pl.read_csv(body.encode("utf-8"), has_header=False, separator=sep,
                            schema={f"c{i}": pl.Float64 for i in range(width)},
                            truncate_ragged_lines=False, raise_if_empty=True)
    except (pl.exceptions.PolarsError, ValueError, OverflowError):   # the exact reader decides
        return None
    if frame.height != len(rows) or frame.null_count().sum_horizontal().item() != 0:
        return None
    return frame.to_numpy().astype(np.float64, copy=False)


# ============================================================================================
# header names


_ROLE_BASES = {
    "gyro": ("gyro", "gyr", "gyros", "gyroscope", "g", "w", "omega", "angvel", "angular",
             "rate", "angrate", "wib", "gy"),
    "accel": ("acc", "accel", "accl", "a", "f", "acceleration", "accelerometer", "sf",
              "linacc", "fib", "ac"),
    "dtheta": ("dtheta", "dth", "dang", "dangle", "dtheta", "deltatheta", "deltaangle",
               "anginc", "da", "dq"),
    "dvel": ("dvel", "dv", "deltav", "deltavel", "velinc", "dvelocity", "deltavelocity"),
    "mag": ("mag", "m", "b", "magnetometer", "magnetic", "compass", "magn"),
}
_TIME_NAMES = ("t", "time", "times", "timestamp", "stamp", "ts", "sec", "secs", "seconds",
               "utime", "gpstime", "tow", "itow", "tick", "ticks", "millis", "micros", "nanos",
               "sampletime", "timeus", "timems", "timens", "ms", "us", "ns", "tms", "tus",
               "tns", "epoch", "datetime")
_TIME_UNIT_TOKENS = {"ms": "ms", "msec": "ms", "millis": "ms", "milliseconds": "ms",
                     "us": "us", "usec": "us", "micros": "us", "microseconds": "us",
                     "ns": "ns", "nsec": "ns", "nanos": "ns", "nanoseconds": "ns",
                     "s": "s", "sec": "s", "secs": "s", "seconds": "s"}


def _tokens(name: str) -> list[str]:
    spaced = re.sub(r"(?<=[a-z])(?=[A-Z])", " ", name)
    return re.findall(r"[a-z]+|\d+", spaced.lower())


_TIME_JOINED_UNITS = {"tms": "ms", "timems": "ms", "ms": "ms", "millis": "ms",
                      "tus": "us", "timeus": "us", "us": "us", "micros": "us",
                      "tns": "ns", "timens": "ns", "ns": "ns", "nanos": "ns"}


def _parse_name(name: str) -> tuple[str, str | None, dict] | None:
    """(role, axis letter or digit, hints) of a header name, or None."""
    tok = _tokens(name)
    if not tok:
        return None
    joined = "".join(tok)
    hints: dict = {}
    if tok[0] in _TIME_NAMES or joined in _TIME_NAMES or tok[0].startswith("time") \
            or "stamp" in joined:
        unit = _TIME_JOINED_UNITS.get(joined)
        for u in tok[1:]:
            if unit is None and u in _TIME_UNIT_TOKENS:
                unit = _TIME_UNIT_TOKENS[u]
        if unit is not None:
            hints["time_unit"] = unit
        return "time", None, hints
    base = axis = None
    rest: list[str] = []
    for i, t in enumerate(tok):
        nxt = tok[i + 1] if i + 1 < len(tok) else None
        for role, bases in _ROLE_BASES.items():
            if t in bases and nxt is not None and (nxt in ("x", "y", "z") or nxt.isdigit()):
                base, axis, rest = role, nxt, tok[i + 2:]
                break
            if len(t) >= 2 and t[-1] in "xyz" and t[:-1] in bases:
                base, axis, rest = role, t[-1], tok[i + 1:]
                break
        if base:
            break
    if base is None:
        return None
    if base in ("accel", "dvel"):
        if rest[:1] == ["g"]:
            hints["accel_unit"] = "g"
        elif rest[:1] == ["mg"]:
            hints["accel_unit"] = "mg"
        elif rest[:2] == ["m", "s"] or rest[:1] in (["mss"], ["mps"]):
            hints["accel_unit"] = "m/s^2"
    else:
        if rest[:1] in (["dps"], ["deg"], ["degs"]):
            hints["gyro_unit"] = "deg/s"
        elif rest[:1] in (["rad"], ["rads"], ["rps"]):
            hints["gyro_unit"] = "rad/s"
    if base in ("dtheta", "dvel"):
        hints["kind"] = "increment"
    elif base in ("gyro", "accel"):
        hints["kind"] = "rate"
    return base, axis, hints


def name_roles(names: list[str] | None) -> tuple[dict, dict]:
    """Roles and hints from header names.

    Returns
    -------
    roles : dict
        ``time`` -> index; ``gyro``, ``accel`` (increments: from ``dtheta``, ``dvel``) and
        ``mag`` -> [ix, iy, iz], only when all three axes are named.
    hints : dict
        ``time_unit``, ``kind``, ``accel_unit``, ``gyro_unit`` where the names say.
    """
    if not names:
        return {}, {}
    found: dict = {}
    hints: dict = {}
    for j, name in enumerate(names):
        parsed = _parse_name(name)
        if parsed is None:
            continue
        role, axis, h = parsed
        if role == "time":
            if "time" not in found:
                found["time"] = j
                if "time_unit" in h:
                    hints["time_unit"] = h["time_unit"]
            continue
        found.setdefault(role, {}).setdefault(axis, j)
        for k in ("accel_unit", "gyro_unit"):
            if k in h:
                hints.setdefault(k, h[k])
        if h.get("kind"):
            hints.setdefault("kind", h["kind"])
    for role, axes in found.items():
        if isinstance(axes, dict) and set(axes) - set("xyz"):
            digits = sorted(k for k in axes if k.isdigit())
            if len(digits) == 3:
                found[role] = {a: axes[k] for a, k in zip("xyz", digits)}
    roles: dict = {}
    if "time" in found:
        roles["time"] = found["time"]
    for role, target in (("gyro", "gyro"), ("accel", "accel"), ("dtheta", "gyro"),
                         ("dvel", "accel"), ("mag", "mag")):
        axes = found.get(role)
        if isinstance(axes, dict) and all(a in axes for a in "xyz") and target not in roles:
            roles[target] = [axes["x"], axes["y"], axes["z"]]
    if not ("gyro" in roles and "accel" in roles):
        roles.pop("gyro", None)
        roles.pop("accel", None)
        roles.pop("mag", None)
    return roles, hints


# ============================================================================================
# MCAP


def is_message_log(path: str | os.PathLike[str]) -> bool:
    """An MCAP file or a ROS bag (ROS 1 ``.bag``, ROS 2 bag folder or ``.db3``)."""
    from insproc.io.mcap_stream import is_mcap

    if str(path) == "-":
        return False
    p = os.fspath(path)
    if os.path.isfile(p) and is_mcap(p):
        return True
    is_rosbag = _rosbag_reader()[0]
    return is_rosbag is not None and os.path.exists(p) and bool(is_rosbag(p))


def _rosbag_reader():
    """(is_rosbag, read_rosbag) when ROS bag support is installed, else (None, None)."""
    try:
        from insproc.io.rosbag_input import is_rosbag, read_rosbag
    except ImportError:
        return None, None
    return is_rosbag, read_rosbag


def read_mcap_imu(path: str | os.PathLike[str]):
    """IMU samples of an MCAP or ROS bag in the message frame (no axes rotation, no
    transforms applied) and its GNSS fixes, if any.

    Returns
    -------
    imu : ImuData
        Rates as the messages give them (SI by ROS convention), sensor axes.
    gnss : GnssData or None
    info : dict
        Topics and counts (:class:`~insproc.io.mcap_input.McapLog`).
    """
    import dataclasses

    from insproc.io.mcap_input import McapOptions, read_mcap
    from insproc.io.mcap_stream import is_mcap

    reader = read_mcap
    if not (os.path.isfile(os.fspath(path)) and is_mcap(path)):
        reader = _rosbag_reader()[1] or read_mcap
    names = {f.name for f in dataclasses.fields(McapOptions)}

    def options(topics: dict) -> McapOptions:
        kw: dict = {"topics": topics, "required": ("imu",), "C_s_b_imu": np.eye(3)}
        if "use_tf" in names:
            kw["use_tf"] = False
        return McapOptions(**kw)

    topics = {"imu": None, "gnss": None, "gnss_velocity": None, "mag": "none",
              "odometry": "none"}
    try:
        log = reader(path, options(topics))
    except DataError:
        topics["gnss"] = "none"                  # several GNSS topics: inspect the IMU alone
        log = reader(path, options(topics))
    return log.imu, log.gnss, log.info


def with_time_tag(path: str, table: Table | None, inspection, tag_path: str | None = None):
    """The inspection with a ``time_tag`` finding when an RTKLIB time-tag file is given or
    lies beside the log (``LOG.tag``): the tick clock's map to GPS seconds of week fitted
    from the rows' receive times (:mod:`insproc.io.timetag`); that map then replaces the
    time offset and scale of the column map."""
    import dataclasses

    from insproc.io.timetag import numeric_rows, tag_beside, time_map
    from insproc.sensors.inspect import TIME_UNITS, Finding

    if table is None or path == "-":
        return inspection
    tag = tag_path or tag_beside(path)
    if tag is None:
        return inspection
    findings = dict(inspection.findings)
    unit = inspection.units.get("time", "s")
    t_file = table.values[:, inspection.roles.time] * TIME_UNITS.get(unit, 1.0)
    t_file = t_file[np.isfinite(t_file)]
    try:
        tm = time_map(path, tag, t_file, numeric_rows(table.delimiter, table.comment),
                      table.skip_rows, table.skip_last_rows)
    except DataError as exc:
        findings["time_tag"] = Finding(None, 0.0, f"{os.path.basename(tag)}: {exc.message}")
        return dataclasses.replace(inspection, findings=findings)
    t = tm.tag
    span = 1e-3 * (t.ticks_ms[-1] - t.ticks_ms[0]) if t.ticks_ms.size else 0.0
    ev = (f"{os.path.basename(tag)} ({t.header}; start GPS week {t.week} {t.start_sow:.3f} s, "
          f"{t.ticks_ms.size} chunks over {span:.1f} s; layout: {t.layout[0]}-byte start time, "
          f"{t.layout[1]}-byte file positions): {tm.rows} rows matched to their chunks "
          f"{tm.matched}; t_gps = {tm.offset:.6f} s + {tm.scale:.9g} t_file (the line under "
          f"the receive times: latency after it median {1e3 * tm.latency_median:.1f} ms, "
          f"largest {1e3 * tm.latency_max:.1f} ms); GPS seconds of week")
    gnss = findings.get("gnss_time_offset")
    used = not (gnss is not None and gnss.decided)
    value = {"file": tag, "offset": tm.offset, "scale": tm.scale, "week": t.week, "used": used}
    if not used:
        g = gnss.value
        mid = 0.5 * (float(t_file[0]) + float(t_file[-1]))
        diff = (g["offset"] + g["scale"] * mid) - tm.apply(mid)
        ev += (f"; the GNSS motion gives the map instead (it counts the logger's latency too): "
               f"at mid-log it is {diff:+.3f} s from the tag's")
    findings["time_tag"] = Finding(value, 0.95, ev)
    if not used:
        return dataclasses.replace(inspection, findings=findings)
    tb = findings.get("time_base")
    findings["time_base"] = Finding("gps_week_seconds", 0.95, "through the time tag "
                                    f"{os.path.basename(tag)}"
                                    + (f"; the time column itself: {tb.evidence}" if tb else ""))
    return dataclasses.replace(inspection, findings=findings, time_offset=tm.offset,
                               time_scale=tm.scale * inspection.time_scale)


def message_convention(info: dict | None) -> dict | None:
    """What the IMU message type of a log defines (units, time, axes), or None for a type
    without such a convention (insproc's own, foxglove's)."""
    from insproc.sensors.inspect import ROS_IMU_CONVENTION

    mtype = str(((info or {}).get("imu") or {}).get("type") or "")
    if mtype.replace("/msg/", "/") == "sensor_msgs/Imu":
        return dict(ROS_IMU_CONVENTION)
    return None


# ============================================================================================
# column map and config


def _field_names(kind: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    if kind == "increment":
        return ("dtheta_x", "dtheta_y", "dtheta_z"), ("dvel_x", "dvel_y", "dvel_z")
    return ("gyro_x", "gyro_y", "gyro_z"), ("accel_x", "accel_y", "accel_z")


def imu_format(table: Table | None, inspection) -> dict:
    """The ``imu.format`` column map of an inspected log (a plain dict, YAML-ready).

    Parameters
    ----------
    table : Table or None
        The sniffed CSV (None for an MCAP: only ``axes`` and ``time`` apply).
    inspection : insproc.sensors.inspect.Inspection
    """
    fmt: dict[str, Any] = {}
    if table is not None:
        roles = inspection.roles
        g_names, a_names = _field_names(inspection.kind)

        def col(j: int) -> Any:
            return table.names[j] if table.header and table.names else int(j)

        fmt["header"] = bool(table.header)
        if table.delimiter != ",":
            fmt["delimiter"] = table.delimiter
        if table.comment:
            fmt["comment"] = table.comment
        if table.skip_rows:
            fmt["skip_rows"] = int(table.skip_rows)
        if table.skip_last_rows:
            fmt["skip_last_rows"] = int(table.skip_last_rows)
        cols: dict[str, Any] = {"time": col(roles.time)}
        for name, j in zip(g_names, roles.gyro):
            cols[name] = col(j)
        for name, j in zip(a_names, roles.accel):
            cols[name] = col(j)
        fmt["columns"] = cols
        fmt["kind"] = inspection.kind
        fmt["units"] = dict(inspection.units)
    fmt["axes"] = inspection.axes
    tag = inspection.findings.get("time_tag")
    if tag is not None and tag.decided and tag.value.get("used"):
        fmt["time"] = {"tag": os.path.basename(tag.value["file"])}
    elif inspection.time_scale != 1.0 or inspection.time_offset != 0.0:
        t: dict[str, Any] = {}
        if inspection.time_scale != 1.0:
            t["scale"] = float(f"{inspection.time_scale:.12g}")
        if inspection.time_offset != 0.0:
            t["offset"] = f"{inspection.time_offset:.6f} s"
        fmt["time"] = t
    return fmt


def _flow(value: Any) -> str:
    import yaml

    text = yaml.safe_dump(value, default_flow_style=True, sort_keys=False,
                          width=10_000).strip()
    if text.endswith("\n..."):                       # the end marker of a plain scalar
        text = text[:-4].strip()
    return text


def config_snippet(imu_path: str, fmt: dict, inspection, *, gnss_path: str | None = None,
                   mcap: bool = False, mag_fmt: dict | None = None) -> str:
    """The YAML of the ``imu`` section (and ``gnss.file``) that makes the log readable.

    Undecided findings are marked with a comment on the line they affect.
    """
    f = inspection.findings

    def note(*names: str) -> str:
        weak = [n for n in names if n in f and not f[n].decided]
        if not weak:
            return ""
        return "   # UNDECIDED: " + ", ".join(
            f"{n} ({f[n].confidence:.2f})" for n in weak) + ", check"

    lines = [f"# column map found by insproc inspect for {os.path.basename(imu_path)}",
             "imu:", f"  file: {_flow(imu_path)}", "  format:"]
    order = ["header", "delimiter", "comment", "skip_rows", "skip_last_rows", "columns",
             "kind", "units", "axes", "time"]
    for key in order:
        if key not in fmt:
            continue
        value = fmt[key]
        text = f"    {key}: {_flow(value)}"
        if key == "columns":
            text += note("roles")
        elif key == "kind":
            text += note("kind")
        elif key == "units":
            text += note("time_unit", "accel_units", "gyro_units")
            gu = f.get("gyro_units")
            if gu is not None and not gu.decided:
                group = "dtheta" if fmt.get("kind") == "increment" else "gyro"
                guess = value.get(group) if isinstance(value, dict) else None
                text += (f"; gyro unit {guess} is a best guess, not decided: set it"
                         if guess else f"\n    #   units.{group}: UNDECIDED (rad/s, deg/s or "
                         "deg/h; the reader's default is rad/s): set it")
        elif key == "axes":
            if inspection.euler_deg is not None and isinstance(value, str):
                text += (f"   # measured mounting: {{euler_deg: "
                         f"{np.round(inspection.euler_deg, 2).tolist()}}}")
            text += note("down", "forward")
        elif key == "time":
            text += note("gnss_time_offset")
        lines.append(text)
    if "time" not in fmt and not mcap and f.get("time_base") is not None and \
            f["time_base"].value == "tick":
        lines.append("    # time: {offset: ... s}   # the tick clock's offset to GPS time is "
                     "unknown without --gnss")
    if gnss_path is not None:
        lines += ["gnss:", f"  file: {_flow(gnss_path)}"]
    mag = mag_fmt
    if mag is not None:
        lines += ["mag:                  # the magnetometer columns of the same file",
                  f"  file: {_flow(imu_path)}", "  format:"]
        for key in ("header", "delimiter", "comment", "skip_rows", "skip_last_rows",
                    "columns", "units", "axes", "time"):
            if key in mag:
                text = f"    {key}: {_flow(mag[key])}"
                if key == "units":
                    text += note("mag_units")
                lines.append(text)
    return "\n".join(lines) + "\n"


def mag_format(table: Table | None, inspection) -> dict | None:
    """The ``mag.format`` of magnetometer columns in the IMU file (None: there are none)."""
    roles = inspection.roles
    if table is None or roles is None or roles.mag is None:
        return None

    def col(j: int) -> Any:
        return table.names[j] if table.header and table.names else int(j)

    imu = imu_format(table, inspection)
    fmt = {k: v for k, v in imu.items() if k not in ("columns", "units", "kind")}
    fmt["columns"] = {"time": col(roles.time),
                      **{f"mag_{a}": col(j) for a, j in zip("xyz", roles.mag)}}
    fmt["units"] = {"time": inspection.units["time"], "mag": inspection.mag_units or "uT"}
    return fmt


def verify_format(path: str, fmt: dict, *, mcap: bool = False,
                  mag_fmt: dict | None = None) -> tuple[bool, str]:
    """Read the log through the column map(s): (ok, what happened)."""
    if mcap:
        return True, "message log: the run reads the IMU messages with these axes"
    from insproc.io.columnmap import ColumnMap
    from insproc.io.csv import read_imu, read_mag

    try:
        imu = read_imu(path, ColumnMap.from_dict(fmt))
    except InsprocError as exc:
        return False, f"the column map does not read the log: {exc}"
    text = (f"the column map reads {len(imu)} samples, {imu.time[0]:.3f} .. "
            f"{imu.time[-1]:.3f} s")
    if mag_fmt is not None:
        try:
            mag = read_mag(path, ColumnMap.from_dict(mag_fmt, key="mag.format"))
        except InsprocError as exc:
            return False, text + f"; the magnetometer map does not read the log: {exc}"
        text += f"; the magnetometer map reads {len(mag)} samples"
    return True, text
