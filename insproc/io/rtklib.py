"""RTKLIB solution files (``.pos``): the most common GNSS post-processing output, as GnssData.

RTKLIB writes ``%`` header lines, the last of which names the columns, then one epoch a line:

- time: ``YYYY/MM/DD hh:mm:ss.sss`` (calendar) or ``week tow`` (two numbers), in the time
  system the header names (``GPST``, ``UTC``; JST = UTC + 9 h); converted to the canonical
  GPS seconds of the week of the first epoch (continuous across week roll-overs), UTC with
  the GPS-UTC leap seconds of :data:`LEAP_SECONDS`;
- position: ``latitude(deg) longitude(deg) height(m)`` (or ``latitude(d'")`` in degrees,
  minutes and seconds, sign on the degrees) or ``x-ecef(m) y-ecef(m) z-ecef(m)``;
- ``Q`` (1 fix, 2 float, 3 SBAS, 4 DGPS, 5 single, 6 PPP) -> the data contract's fix
  (4 RTK fixed, 5 RTK float, 2 DGNSS for SBAS/DGPS/PPP, 1 single), ``ns`` satellites;
- sigmas ``sdn sde sdu`` (or ``sdx sdy sdz`` for ECEF, rotated to NED by their diagonal:
  the cross terms are dropped) and, when the file has them, velocities ``vn ve vu`` and
  ``sdvn sdve sdvu`` (up -> down).

Any malformed line is a DataError with its line number.
"""

from __future__ import annotations

import datetime as dt
import os
import re

import numpy as np

from insproc import earth
from insproc.errors import DataError
from insproc.timeseries import GnssData

__all__ = ["read_pos", "is_pos", "LEAP_SECONDS"]

#: GPS - UTC [s] (18 since 2017-01-01; no leap second announced since).
LEAP_SECONDS = 18
_GPS_EPOCH = dt.datetime(1980, 1, 6)
_WEEK = 604800.0
_Q_TO_FIX = {1: 4, 2: 5, 3: 2, 4: 2, 5: 1, 6: 2}


def is_pos(path) -> bool:
    """True for a file named ``*.pos`` (RTKLIB solution)."""
    return str(path).lower().endswith(".pos")


def text_lines(path, max_bytes: int, errors: str = "strict") -> tuple[str, list[str]]:
    """(source name, lines) of a text log: plain, gzip or ``-``, size-capped (the CSV
    readers' loader, io.csv._load), UTF-8 (``errors`` as for bytes.decode)."""
    from insproc.io.csv import _load

    source, data = _load(path, max_bytes)
    try:
        return source, data.decode("utf-8", errors=errors).splitlines()
    except UnicodeDecodeError as exc:
        raise DataError(f"not text ({exc.reason} at byte {exc.start})", source=source) from None


def _dms(text: str) -> float:
    parts = text.split()
    d, m, s = (float(p) for p in parts)
    sign = -1.0 if parts[0].startswith("-") else 1.0
    return sign * (abs(d) + m / 60.0 + s / 3600.0)


_DATE = re.compile(r"(\d{4})/(\d{2})/(\d{2})")
_TIME = re.compile(r"(\d{2}):(\d{2}):(\d{2})(?:\.(\d{1,6}))?")


def _calendar_seconds(date: re.Match, clock: str) -> tuple[int, float]:
    """Whole seconds since the GPS epoch and the fraction of ``YYYY/MM/DD`` ``HH:MM:SS[.ffffff]``
    (as datetime would read them: valid dates, hours < 24, minutes and seconds < 60)."""
    m = _TIME.fullmatch(clock)
    if m is None:
        raise ValueError(f"time {clock!r} is not HH:MM:SS[.ffffff]")
    hh, mm, ss = int(m[1]), int(m[2]), int(m[3])
    if hh > 23 or mm > 59 or ss > 59:
        raise ValueError(f"time {clock!r} out of range")
    days = dt.date(int(date[1]), int(date[2]), int(date[3])).toordinal() - _GPS_EPOCH.toordinal()
    return days * 86400 + hh * 3600 + mm * 60 + ss, int((m[4] or "0").ljust(6, "0")) * 1e-6


def read_pos(path: str | os.PathLike[str], max_bytes: int = 1 << 31) -> GnssData:
    """Read an RTKLIB ``.pos`` solution file (see the module docstring)."""
    source, lines = text_lines(path, max_bytes)
    header = None
    for line in lines:
        if line.startswith("%") and ("latitude" in line or "x-ecef" in line):
            header = line
    if header is None:
        raise DataError("no RTKLIB column header ('%  GPST  latitude(deg) ...')", source=source)
    cols = header[1:].split()
    system = cols[0]
    offset = {"GPST": 0.0, "UTC": float(LEAP_SECONDS), "JST": float(LEAP_SECONDS) - 9 * 3600.0}.get(system)
    if offset is None:
        raise DataError(f"unknown time system {system!r}", source=source)
    names = cols[1:]
    ecef = "x-ecef(m)" in names
    dms = any("d'" in n for n in names)
    try:
        i_q, i_ns = names.index("Q"), names.index("ns")
    except ValueError:
        raise DataError("header without Q and ns columns", source=source) from None
    sig_names = ("sdx(m)", "sdy(m)", "sdz(m)") if ecef else ("sdn(m)", "sde(m)", "sdu(m)")
    i_sig = [names.index(n) if n in names else None for n in sig_names]
    vel_names = ("vn(m/s)", "ve(m/s)", "vu(m/s)")
    i_vel = [names.index(n) if n in names else None for n in vel_names]
    i_svel = [names.index(n) if n in names else None for n in ("sdvn", "sdve", "sdvu")]
    rows = []
    week0 = None
    for lineno, line in enumerate(lines, 1):
        if line.startswith("%") or not line.strip():
            continue
        p = line.split()
        try:
            date = _DATE.fullmatch(p[0])
            if date:
                whole, frac = _calendar_seconds(date, p[1])
                whole += int(offset)
            else:
                w, tow = int(p[0]), float(p[1])
                whole = w * int(_WEEK) + int(np.floor(tow)) + int(offset)
                frac = tow - np.floor(tow)
            rest = p[2:]
            if week0 is None:
                week0 = whole // int(_WEEK)
            t = float(whole - week0 * int(_WEEK)) + frac
            if dms:
                lat = np.radians(_dms(" ".join(rest[0:3])))
                lon = np.radians(_dms(" ".join(rest[3:6])))
                h = float(rest[6])
                vals = rest[7:]
                base = 3
            else:
                a, b, c = (float(v) for v in rest[0:3])
                if ecef:
                    lat, lon, h = earth.ecef_to_llh(np.array([a, b, c]))
                else:
                    lat, lon, h = np.radians(a), np.radians(b), c
                vals = rest[3:]
                base = 3

            def col(i):
                return float(vals[i - base]) if i is not None and i - base < len(vals) else np.nan

            q = int(round(col(i_q)))
            sig = np.array([col(i) for i in i_sig])
            if ecef and np.all(np.isfinite(sig)):
                C = earth.C_e_n(lat, lon)                  # ECEF -> NED, diagonal variances only
                sig = np.sqrt(np.abs((C ** 2) @ sig ** 2))
            vel = np.array([col(i) for i in i_vel])
            svel = np.array([col(i) for i in i_svel])
            rows.append((t, float(lat), float(lon), float(h), *sig, vel[0], vel[1], -vel[2] + 0.0,
                         *svel, col(i_ns), float(_Q_TO_FIX.get(q, 0))))
        except (ValueError, IndexError) as exc:
            raise DataError(f"not an RTKLIB solution line ({exc})", source=f"{source}:{lineno}") from None
    if not rows:
        raise DataError("no solution epochs", source=source)
    a = np.array(rows, dtype=float)
    has_vel = bool(np.any(np.isfinite(a[:, 7:10])))
    try:
        return GnssData(time=a[:, 0], L_a=a[:, 1], lambda_a=a[:, 2], h_a=a[:, 3], sigma_r_n=a[:, 4:7],
                        v_ea_n=a[:, 7:10] if has_vel else None,
                        sigma_v_n=a[:, 10:13] if has_vel else None, num_sats=a[:, 13], fix=a[:, 14],
                        source=source)
    except (ValueError, DataError) as exc:
        raise DataError(f"invalid solution ({exc})", source=source) from None
