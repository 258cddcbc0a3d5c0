"""NMEA 0183 GNSS logs (GGA with RMC and/or VTG) as GnssData.

- ``GGA``: UTC time of day, latitude/longitude (``ddmm.mmmm`` + hemisphere), fix quality
  (0 invalid, 1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float, 6 dead reckoning), satellites, HDOP,
  altitude above mean sea level and the geoid separation: height above the ellipsoid =
  altitude + separation.  Epochs with quality 0 or 6 are left out.
- ``RMC``: the date (and status A/V), speed over ground [knots] and course [deg true];
  ``VTG``: course and speed [km/h] when there is no RMC.  They give the horizontal velocity
  (north, east; down unknown: NaN) of the GGA epoch with the same time of day.
- Time: UTC -> GPS time with :data:`insproc.io.rtklib.LEAP_SECONDS`, as GPS seconds of the
  week of the first epoch (continuous).  The date comes from RMC, else from ``date``;
  without either the file is refused (a time of day alone cannot be placed).
- The vertical velocity is unknown (NaN): the filter uses GNSS velocities only with all
  three components, so an NMEA log aids with positions.
- Sentences with a wrong checksum are left out and counted (a warning in the log); talker
  IDs (GP, GN, GL, GA, ...) are all accepted.

Sigmas are left to the config (``gnss.sigma``, scaled by fix quality in the filter).
"""

from __future__ import annotations

import datetime as dt
import logging
import os

import numpy as np

from insproc.errors import DataError
from insproc.io.rtklib import LEAP_SECONDS, text_lines
from insproc.timeseries import GnssData

__all__ = ["read_nmea", "is_nmea"]

_LOG = logging.getLogger("insproc")
_GPS_EPOCH = dt.date(1980, 1, 6)
_WEEK = 604800
_KNOT = 1852.0 / 3600.0


def is_nmea(path) -> bool:
    """True for ``*.nmea`` files."""
    return str(path).lower().endswith((".nmea", ".nma"))


def _checksum_ok(sentence: str) -> bool:
    if "*" not in sentence:
        return True                       # no checksum given
    body, _, given = sentence[1:].partition("*")
    calc = 0
    for ch in body:
        calc ^= ord(ch)
    try:
        return calc == int(given[:2], 16)
    except ValueError:
        return False


def _angle(value: str, hemisphere: str, degree_digits: int) -> float:
    deg = float(value[:degree_digits])
    minutes = float(value[degree_digits:])
    a = np.radians(deg + minutes / 60.0)
    return -a if hemisphere in ("S", "W") else a


def _tod(hhmmss: str) -> float:
    return int(hhmmss[0:2]) * 3600 + int(hhmmss[2:4]) * 60 + float(hhmmss[4:])


def read_nmea(path: str | os.PathLike[str], date: dt.date | None = None,
              max_bytes: int = 1 << 31) -> GnssData:
    """Read GGA (+ RMC / VTG) sentences of an NMEA log (see the module docstring)."""
    # receivers mix binary messages into their NMEA streams: bytes that are not text are
    # replaced, and the sentences they hit fail their checksum
    source, lines = text_lines(path, max_bytes, errors="replace")
    gga: list[tuple] = []
    vel: dict[float, tuple[float, float]] = {}
    dates: dict[float, dt.date] = {}
    bad = 0
    for lineno, raw in enumerate(lines, 1):
        line = raw.strip()
        k = line.find("$")
        if k < 0:
            continue
        line = line[k:]
        if not _checksum_ok(line):
            bad += 1
            continue
        f = line.split("*")[0].split(",")
        kind = f[0][3:] if len(f[0]) >= 6 else ""
        try:
            if kind == "GGA" and len(f) >= 12 and f[2] and f[4] and f[1]:
                q = int(f[6] or 0)
                if q in (0, 6):
                    continue
                alt = float(f[9]) + (float(f[11]) if f[11] else 0.0)
                gga.append((_tod(f[1]), _angle(f[2], f[3], 2), _angle(f[4], f[5], 3), alt,
                            q, float(f[7] or "nan"), lineno))
            elif kind == "RMC" and len(f) >= 10 and f[1]:
                t = _tod(f[1])
                if f[9]:
                    dates[t] = dt.date(2000 + int(f[9][4:6]), int(f[9][2:4]), int(f[9][0:2]))
                if f[2] == "A" and f[7] and f[8]:
                    v, c = float(f[7]) * _KNOT, np.radians(float(f[8]))
                    vel[t] = (v * np.cos(c), v * np.sin(c))
            elif kind == "VTG" and len(f) >= 8 and f[1] and f[7]:
                # no time in VTG: it belongs to the GGA epoch just read
                if gga and gga[-1][0] not in vel:
                    v, c = float(f[7]) / 3.6, np.radians(float(f[1]))
                    vel[gga[-1][0]] = (v * np.cos(c), v * np.sin(c))
        except (ValueError, IndexError) as exc:
            raise DataError(f"malformed {kind} sentence ({exc})", source=f"{source}:{lineno}") from None
    if bad:
        _LOG.warning("%s: %d NMEA sentences with a wrong checksum left out", source, bad)
    if not gga:
        raise DataError("no GGA sentence with a position fix", source=source)
    day = date if date is not None else (min(dates.values()) if dates else None)
    if day is None:
        raise DataError("no date: the log has no RMC sentence", source=source,
                        hint="log RMC sentences too, or read it with read_nmea(path, date=...)")
    rows = []
    week0 = None
    prev = None
    day_offset = 0
    for tod, L, lam, h, q, ns, lineno in gga:
        if prev is not None and tod < prev - 43200.0:         # past midnight UTC
            day_offset += 1
        prev = tod
        d = day + dt.timedelta(days=day_offset)
        whole = (d - _GPS_EPOCH).days * 86400 + int(np.floor(tod)) + LEAP_SECONDS
        if week0 is None:
            week0 = whole // _WEEK
        t = float(whole - week0 * _WEEK) + (tod - np.floor(tod))
        vn, ve = vel.get(tod, (np.nan, np.nan))
        fix = {1: 1.0, 2: 2.0, 3: 2.0, 4: 4.0, 5: 5.0}.get(q, 1.0)
        rows.append((t, L, lam, h, vn, ve, np.nan, ns, fix))
    a = np.array(rows, dtype=float)
    keep = np.r_[True, np.diff(a[:, 0]) > 0]                  # repeated epochs: the first
    a = a[keep]
    has_vel = bool(np.any(np.isfinite(a[:, 4])))
    try:
        return GnssData(time=a[:, 0], L_a=a[:, 1], lambda_a=a[:, 2], h_a=a[:, 3],
                        v_ea_n=a[:, 4:7] if has_vel else None, num_sats=a[:, 7], fix=a[:, 8],
                        source=source)
    except (ValueError, DataError) as exc:
        raise DataError(f"invalid NMEA solution ({exc})", source=source) from None
