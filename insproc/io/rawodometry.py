"""Wheel-odometry logs read as they are, and made usable for a run (as :mod:`insproc.io.rawcsv`
does for the IMU, GNSS and magnetometer logs).

:func:`read_odometry_raw` returns the columns of an ``odometry.csv`` (or a foreign layout
through ``odometry.format``) without validation, in the odometry's own axes (before the axes
rotation); :func:`repaired_odometry` leaves out the records the strict reader
(:func:`insproc.io.csv.read_odometry`) refuses: a time or forward speed that is not finite, a
time repeated or before an earlier one; each episode is an integrity event.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from insproc.errors import DataError
from insproc.integrity.events import IntegrityEvent
from insproc.io.columnmap import ODOMETRY_FIELDS, ColumnMap
from insproc.io.csv import MAX_DECOMPRESSED_BYTES, odometry_fields
from insproc.io.rawcsv import _in_order, _read, _time_events

__all__ = ["RawOdometry", "read_odometry_raw", "repaired_odometry"]


@dataclass(frozen=True, eq=False)
class RawOdometry:
    """Odometry columns as in the file: SI, the odometry's axes, file order, no validation.

    ``si`` the SI columns by canonical name (``time``, ``vel_x``, the optional ones present);
    ``v_x`` the forward speed [m/s] as read (before the axes rotation); ``cm`` the column map
    (its ``C_s_b`` rotates the vectors into the vehicle frame)."""

    time: np.ndarray
    v_x: np.ndarray
    si: Mapping[str, np.ndarray]
    cm: ColumnMap
    source: str
    events: tuple[IntegrityEvent, ...] = ()


def read_odometry_raw(path: str | os.PathLike[str],
                      column_map: ColumnMap | Mapping[str, Any] | None = None, *,
                      max_bytes: int = MAX_DECOMPRESSED_BYTES) -> RawOdometry:
    """Odometry log as in the file (see :func:`insproc.io.rawcsv.read_imu_raw`)."""
    cm, source, si, events = _read(path, column_map, "odometry.format", ODOMETRY_FIELDS,
                                   "odometry", max_bytes, odometry_fields, "odometry")
    return RawOdometry(time=si["time"], v_x=si["vel_x"], si=si, cm=cm, source=source,
                       events=events)


def repaired_odometry(path: str | os.PathLike[str], column_map: Any = None, *, raw=None):
    """An odometry log the strict reader refuses (NaN, repeated or decreasing times, unreadable
    lines) made usable: those records left out, the rest rotated into the vehicle frame ->
    (OdometryData, events)."""
    raw = read_odometry_raw(path, column_map) if raw is None else raw   # raw: as read, time repaired
    finite = np.isfinite(raw.time) & np.isfinite(raw.v_x)
    keep = _in_order(raw.time, finite)
    if not keep.any():
        raise DataError("no usable odometry record", source=raw.source)
    events = list(raw.events) + _time_events(raw.time, "odometry", keep, raw.source,
                                             np.isfinite(raw.time) & ~finite)
    with np.errstate(invalid="ignore"):
        si = {k: v[keep] for k, v in raw.si.items()}
    return raw.cm.build_odometry(si, raw.source), events
