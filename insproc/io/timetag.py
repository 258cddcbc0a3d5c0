"""RTKLIB time-tag files (``FILE.tag``): the receive times of a stream logged by RTKLIB.

RTKLIB's stream logger (``str2str``, ``strsvr``, RTKNAVI's log streams with the ``::T``
option) writes beside a log ``FILE`` a ``FILE.tag``:

- a 64-byte header: the text ``TIMETAG RTKLIB <version>`` (NUL padded), its last 4 bytes
  the logger's millisecond tick at the start (``tick_f``, little-endian unsigned 32 bit);
- the start time in GPS time (``utc2gpst(timeget())``): ``time_t`` seconds since
  1970-01-01 on the GPS time scale and a ``double`` fraction, 16 bytes (8 + 8) from a 64-bit
  build or 12 bytes (4 + 8) from a 32-bit one or RTKLIB demo5;
- one record per chunk written: the milliseconds since the start (unsigned 32 bit) and the
  file size after the chunk (``fpos``: 8 bytes, or 4 with the ``::P=4`` option).

A log that is the tagged stream itself has the last record's size; one converted from it (a
CSV written from the binary stream) has other bytes per row, and its rows are matched to the
chunks by their fraction of the file.

For a tick-clock IMU log (a counter of its own in the time column) the tag is the map of the
log to GPS time: the rows of a chunk arrived when it was written, a little after they were
sampled.  :func:`fit_time_map` fits ``t_gps = offset + scale * t_file`` to the lower
envelope of the rows' receive times (the chunks with the least latency), so that the IMU
times land on the GNSS clock (GPS seconds of the week of the tag's start, as the RTKLIB
``.pos`` reader gives them).
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, replace

import numpy as np

from insproc.errors import DataError
from insproc.io.limits import read_input

__all__ = [
    "TimeMap",
    "TimeTag",
    "fit_time_map",
    "numeric_rows",
    "read_tag",
    "row_end_offsets",
    "tag_beside",
    "time_map",
]

HEADER_BYTES = 64
#: Unix time of the GPS epoch [s] (RTKLIB's gtime_t counts GPS time from 1970 as well).
_GPS_EPOCH_1970_S = 315964800.0
_WEEK_S = 604800.0


@dataclass(frozen=True)
class TimeTag:
    """A read tag file: ``start_gps_s`` (GPS seconds since 1980-01-06), ``week`` and
    ``start_sow`` (GPS week and seconds of week at the start), ``tick_f`` (logger tick at the
    start [ms]), ``ticks_ms`` (n,) per record, ``fpos`` (n,) file size after each chunk
    [bytes], ``header`` text, ``layout`` (bytes of the time, bytes of fpos)."""

    path: str
    header: str
    tick_f: int
    start_gps_s: float
    week: int
    start_sow: float
    ticks_ms: np.ndarray
    fpos: np.ndarray
    layout: tuple

    def receive_gps_sow(self) -> np.ndarray:
        """The write time of each record in GPS seconds of the start's week [s]."""
        return self.start_sow + 1e-3 * self.ticks_ms


def tag_beside(path: str | os.PathLike[str]) -> str | None:
    """``path + ".tag"`` when such a file exists, else None."""
    p = os.fspath(path) + ".tag"
    return p if os.path.isfile(p) else None


def read_tag(path: str | os.PathLike[str]) -> TimeTag:
    """Read an RTKLIB ``.tag`` file (layout found from the file size and the records'
    monotony: 16- or 12-byte start time, 8- or 4-byte file positions)."""
    p = os.fspath(path)
    _, data = read_input(p, what="time-tag file", text=False)
    if len(data) < HEADER_BYTES + 12 or not data.startswith(b"TIMETAG"):
        raise DataError("not an RTKLIB time-tag file (no 'TIMETAG' header)", p)
    header = data[:HEADER_BYTES - 4].split(b"\0", 1)[0].decode("ascii", "replace").strip()
    tick_f = struct.unpack("<I", data[HEADER_BYTES - 4:HEADER_BYTES])[0]
    best = None
    for tsize, fsize in ((16, 8), (12, 8), (16, 4), (12, 4)):
        body = len(data) - HEADER_BYTES - tsize
        rsize = 4 + fsize
        if body < 0 or body % rsize:
            continue
        t0 = data[HEADER_BYTES:HEADER_BYTES + tsize]
        whole = struct.unpack("<q" if tsize == 16 else "<I", t0[:tsize - 8])[0]
        frac = struct.unpack("<d", t0[tsize - 8:])[0]
        if not (0.0 <= frac < 1.0) or not (_GPS_EPOCH_1970_S < whole < 4.1e9):
            continue
        rec = np.frombuffer(data, dtype=np.dtype([("tick", "<u4"),
                                                  ("fpos", "<u8" if fsize == 8 else "<u4")]),
                            offset=HEADER_BYTES + tsize)
        ticks = rec["tick"].astype(np.int64)
        fpos = rec["fpos"].astype(np.int64)
        if ticks.size and (np.any(np.diff(ticks) < 0) or np.any(np.diff(fpos) < 0)):
            continue
        best = (tsize, fsize, whole + frac, ticks, fpos)
        break
    if best is None:
        raise DataError("an RTKLIB time-tag file of no known layout (start time of 16 or 12 "
                        "bytes, records of a 4-byte tick and a 4- or 8-byte file position)", p)
    tsize, fsize, t1970, ticks, fpos = best
    gps = t1970 - _GPS_EPOCH_1970_S
    week = int(gps // _WEEK_S)
    return TimeTag(p, header, int(tick_f), gps, week, gps - week * _WEEK_S, ticks, fpos,
                   (tsize, fsize))


def numeric_rows(delimiter: str | None = ",", comment: str | None = None):
    """``is_row(line)`` for :func:`row_end_offsets`: a line whose first cell is a number
    (not blank, not a comment, not a header)."""
    com = (comment or "").encode()
    delim = delimiter.encode() if delimiter not in (None, "whitespace", " ") else None

    def is_row(line: bytes) -> bool:
        text = line.strip()
        if not text or (com and text.startswith(com)):
            return False
        cell = (text.split(delim, 1)[0] if delim else text.split(None, 1)[0]).strip()
        try:
            float(cell)
        except ValueError:
            return False
        return True

    return is_row


def row_end_offsets(path: str | os.PathLike[str], is_row) -> np.ndarray:
    """Byte offset just after each data row of a text log (``is_row(line)`` tells a data row
    from a header or comment line)."""
    ends = []
    _, data = read_input(os.fspath(path), what="text log", text=False)
    pos, size = 0, len(data)
    while pos < size:
        nl = data.find(b"\n", pos)
        stop = size if nl < 0 else nl + 1
        if is_row(data[pos:stop]):
            ends.append(stop)
        pos = stop
    return np.asarray(ends, dtype=np.int64)


@dataclass(frozen=True)
class TimeMap:
    """``t_gps = offset + scale * t_file`` [s] (GPS seconds of the tag's week), with the
    rows' latency after it: ``latency_median`` and ``latency_max`` [s], the ``rows`` and
    ``records`` used, and the tag."""

    offset: float
    scale: float
    latency_median: float
    latency_max: float
    rows: int
    records: int
    tag: TimeTag
    matched: str = "by the file position"

    def apply(self, t_file: np.ndarray) -> np.ndarray:
        return self.offset + self.scale * np.asarray(t_file, float)


def fit_time_map(t_file: np.ndarray, receive: np.ndarray, tag: TimeTag,
                 window_s: float = 10.0) -> TimeMap:
    """The line under the rows' receive times: a straight-line fit to the least-latency row
    of every ``window_s`` of the log, moved down onto the lowest of them."""
    t = np.asarray(t_file, float)
    r = np.asarray(receive, float)
    ok = np.isfinite(t) & np.isfinite(r)
    t, r = t[ok], r[ok]
    if t.size < 2 or np.ptp(t) <= 0:
        raise DataError("the time-tag file and the log share too few rows for a time map",
                        tag.path)
    A = np.column_stack([np.ones_like(t), t - t[0]])
    coef, *_ = np.linalg.lstsq(A, r, rcond=None)
    res = r - A @ coef
    k = np.floor((t - t[0]) / window_s).astype(np.int64)
    idx = np.array([np.flatnonzero(k == j)[np.argmin(res[k == j])] for j in np.unique(k)])
    if idx.size >= 2:
        coef, *_ = np.linalg.lstsq(A[idx], r[idx], rcond=None)
    lat = r - A @ coef
    coef[0] += float(np.min(lat))              # no row arrives before it was sampled
    lat = r - A @ coef
    scale = float(coef[1])
    offset = float(coef[0] - scale * t[0])
    return TimeMap(offset, scale, float(np.median(lat)), float(np.max(lat)), int(t.size),
                   int(tag.ticks_ms.size), tag)


def time_map(log_path: str | os.PathLike[str], tag_path: str | os.PathLike[str],
             t_file: np.ndarray, is_row, skip_rows: int = 0, skip_last_rows: int = 0) -> TimeMap:
    """The time map of a text log from its tag: each data row's receive time is the write
    time of the first chunk that holds its end (``is_row(line)`` tells the data rows; the
    first ``skip_rows`` and last ``skip_last_rows`` of them are not samples)."""
    tag = read_tag(tag_path)
    ends = row_end_offsets(log_path, is_row)
    ends = ends[skip_rows:ends.size - skip_last_rows]
    t = np.asarray(t_file, float)
    if ends.size != t.size:
        raise DataError(f"the log has {ends.size} data rows by their line ends but {t.size} "
                        f"samples were read: the time tag {os.fspath(tag_path)} cannot be "
                        "matched to the rows", os.fspath(log_path))
    # the log may be the tagged stream itself (its size the last file position) or a
    # conversion of it (other bytes per row): then the rows are matched by their fraction of
    # the file
    size = float(os.path.getsize(os.fspath(log_path)))
    last = float(tag.fpos[-1]) if tag.fpos.size else 0.0
    by_fraction = last > 0 and abs(size - last) > max(2.0 * size / max(ends.size, 1), 1e-3 * size)
    pos = ends * (last / size) if by_fraction else ends
    j = np.searchsorted(tag.fpos, pos, side="left")
    inside = j < tag.fpos.size
    if not inside.any():
        raise DataError("the time-tag file ends before the first row of the log", tag.path)
    receive = np.full(t.size, np.nan)
    receive[inside] = tag.receive_gps_sow()[j[inside]]
    tm = fit_time_map(t, receive, tag)
    return replace(tm, matched="by the fraction of the file (the log is "
                   f"{int(size)} bytes, the tagged stream {int(last)}: a conversion of it)"
                   if by_fraction else "by the file position")
