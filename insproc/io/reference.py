"""References as users have them: a full trajectory, or positions only, recognised by layout.

A reference (``report --truth``, ``run --truth``) is read as

- a **full reference** (:class:`~insproc.timeseries.Trajectory`): the canonical trajectory
  layout (time, lat, lon, height, vel_n/e/d, roll, pitch, yaw; an insproc output or a
  simulation's truth);
- a **positions-only reference** (:class:`~insproc.timeseries.GnssData`: time and the
  reference point's latitude, longitude, height; RTK fixes, a post-processed antenna track):

  * with a column map (``truth.format`` in the run config, the layout of ``gnss.format``:
    columns, units, delimiter, comment, header, skip_rows, time), read as a GNSS table;
  * an RTKLIB solution (``*.pos``, or ``%`` header lines naming ``latitude(deg)`` or
    ``x-ecef(m)``) and an NMEA 0183 log (``*.nmea``, or ``$..GGA`` sentences): the GNSS
    readers :mod:`insproc.io.rtklib` and :mod:`insproc.io.nmea`;
  * a table whose header uses the canonical GNSS names (time, lat, lon, height; a header
    with some but not all of roll, pitch, yaw is taken for a trajectory with a missing
    column and refused);
  * a table whose header names are those of common tools, matched without a map when each
    of time, latitude, longitude and height is named by exactly one column
    (:data:`HEADER_ALIASES`: ``GPSTime``/``Latitude``/``Longitude``/``H-Ell`` of NovAtel
    Inertial Explorer exports, ``latitude_deg, longitude_deg, altitude_m``,
    ``lat, lon, alt``, ``time(s)``, ``[deg]``-style unit suffixes, ...).  Heights are taken
    as ellipsoidal; a header naming only a mean-sea-level height is not matched.

Anything else is a :class:`~insproc.errors.DataError` naming the columns and the way out
(``truth.format``).  Standard input (``-``) is read as the canonical trajectory layout, or
with the column map.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from typing import Any, Mapping

from insproc.errors import DataError
from insproc.io.columnmap import ColumnMap
from insproc.timeseries import GnssData, Trajectory

__all__ = ["ReferenceLayout", "HEADER_ALIASES", "REFERENCE_FORMAT_KEY", "reference_layout",
           "read_reference"]

#: Config key of the reference's column map.
REFERENCE_FORMAT_KEY = "truth.format"

#: canonical field -> header names (lower case, only letters and digits kept, unit
#: suffixes in brackets removed) that common tools write for it.
HEADER_ALIASES: dict[str, tuple[str, ...]] = {
    "time": ("time", "t", "times", "timesec", "gpstime", "gpstimes", "gpssec", "gpsseconds",
             "gpst", "tow", "gpstow", "towsec", "timeofweek", "secondsofweek", "timestamp"),
    "lat": ("lat", "latitude", "latdeg", "latitudedeg", "latrad", "latituderad"),
    "lon": ("lon", "long", "lng", "longitude", "londeg", "longdeg", "longitudedeg", "lonrad",
            "longituderad"),
    "height": ("height", "h", "hell", "hae", "heightm", "ellheight", "ellipsoidheight",
               "ellipsoidalheight", "heightellipsoid", "alt", "altm", "altitude", "altitudem",
               "hellm"),
}
#: canonical trajectory columns that make a full reference
_FULL = ("time", "lat", "lon", "height", "vel_n", "vel_e", "vel_d", "roll", "pitch", "yaw")
_ATTITUDE = ("roll", "pitch", "yaw")
_UNIT_SUFFIX = re.compile(r"[\(\[]\s*([^\)\]]*?)\s*[\)\]]")
_TIME_UNITS = {"s": "s", "sec": "s", "secs": "s", "second": "s", "seconds": "s", "ms": "ms",
               "us": "us", "ns": "ns"}
_ANGLE_UNITS = {"deg": "deg", "degree": "deg", "degrees": "deg", "rad": "rad"}
_HEIGHT_UNITS = {"m": "m", "meter": "m", "metre": "m", "meters": "m", "metres": "m", "ft": "ft"}
_HEAD_BYTES = 1 << 16


@dataclass(frozen=True)
class ReferenceLayout:
    """How a reference file is read.

    Attributes
    ----------
    kind : {"trajectory", "positions"}
        A full reference, or positions only.
    reader : {"trajectory", "gnss", "rtklib", "nmea"}
        The reader used.
    description : str
        For the report: ``"canonical trajectory"``, ``"RTKLIB .pos"``, ``"truth.format"``,
        ``"recognised header (GPSTime -> time, ...)"``.
    column_map : dict or None
        The column map (``gnss.format`` layout) a recognised header was read with.
    """

    kind: str
    reader: str
    description: str
    column_map: dict | None = None


def _key(name: str) -> tuple[str, str | None]:
    """(normalised name, unit in brackets or None) of a header cell."""
    unit = None
    m = _UNIT_SUFFIX.search(name)
    if m:
        unit = m.group(1).strip().lower() or None
        name = _UNIT_SUFFIX.sub("", name)
    return re.sub(r"[^a-z0-9]", "", name.lower()), unit


def _head_lines(path: Any) -> tuple[str, list[str]]:
    """(source, the first lines) of a file (gzip allowed)."""
    from insproc.io.limits import read_head

    source, data = read_head(path, _HEAD_BYTES + 1, "reference file")
    lines = data[:_HEAD_BYTES].decode("utf-8-sig", errors="replace").splitlines()
    if len(data) > _HEAD_BYTES and len(lines) > 1:
        lines = lines[:-1]                          # the last one may be cut
    return source, lines


def _delimiter(line: str) -> str:
    for d, name in ((",", ","), (";", ";"), ("\t", "tab"), ("|", "|")):
        if d in line:
            return name
    return "whitespace"


def _cells(line: str, delimiter: str, merge_units: bool = False) -> list[str]:
    """Cells of a line; with ``merge_units`` a whitespace-split ``(unit)`` or ``[unit]``
    token is joined to the cell before it (``GPSTime [s]``)."""
    if delimiter == "whitespace":
        cells = line.split()
        if merge_units:
            merged: list[str] = []
            for c in cells:
                if merged and c[:1] in "([" and c[-1:] in ")]":
                    merged[-1] += " " + c
                else:
                    merged.append(c)
            cells = merged
        return cells
    sep = "\t" if delimiter == "tab" else delimiter
    return [c.strip().strip('"') for c in line.split(sep)]


def _merged(line: str, delimiter: str) -> bool:
    """True when whitespace splitting cuts unit tokens off the header's names."""
    return delimiter == "whitespace" and \
        len(_cells(line, delimiter, merge_units=True)) != len(_cells(line, delimiter))


def _numeric_row(cells: list[str]) -> bool:
    return bool(cells) and all(_is_number(c) for c in cells if c)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _recognise(cells: list[str], source: str, lineno: int,
               strict: bool = True) -> tuple[dict, list[str]] | None:
    """The column map of a header of known names, or None when a field is not named (or,
    unless ``strict``, named twice: a line of a preamble)."""
    columns: dict[str, str] = {}
    units: dict[str, str] = {}
    matched: list[str] = []
    for field, aliases in HEADER_ALIASES.items():
        hits = [(c, unit) for c in cells for k, unit in [_key(c)] if k in aliases]
        if not hits:
            return None
        if len(hits) > 1:
            if not strict:
                return None
            raise DataError(
                f"the header names {field} twice ({', '.join(repr(c) for c, _ in hits)})",
                source, lineno,
                hint=f"say which column is {field} in {REFERENCE_FORMAT_KEY}.columns "
                     "(report --config FILE)")
        cell, unit = hits[0]
        columns[field] = cell
        matched.append(f"{cell} -> {field}")
        key = _key(cell)[0]
        if field == "time" and unit in _TIME_UNITS:
            units["time"] = _TIME_UNITS[unit]
        elif field in ("lat", "lon"):
            u = _ANGLE_UNITS.get(unit or "") or ("rad" if key.endswith("rad") else None)
            if u is not None:
                units[field] = u
        elif field == "height" and unit in _HEIGHT_UNITS:
            units["height"] = _HEIGHT_UNITS[unit]
    cm: dict[str, Any] = {"columns": columns}
    if units:
        cm["units"] = units
    return cm, matched


def reference_layout(path: str | os.PathLike[str],
                     column_map: ColumnMap | Mapping[str, Any] | None = None) -> ReferenceLayout:
    """How :func:`read_reference` reads a file (see the module docstring).

    Raises
    ------
    DataError
        A header that names neither a trajectory nor time, latitude, longitude and height, or
        names one of them twice.
    """
    from insproc.io.nmea import is_nmea
    from insproc.io.rtklib import is_pos

    if column_map is not None:
        return ReferenceLayout("positions", "gnss", REFERENCE_FORMAT_KEY)
    if is_pos(path):
        return ReferenceLayout("positions", "rtklib", "RTKLIB .pos")
    if is_nmea(path):
        return ReferenceLayout("positions", "nmea", "NMEA 0183")
    if str(path) == "-":
        return ReferenceLayout("trajectory", "trajectory", "canonical trajectory")
    source, lines = _head_lines(path)
    if any(ln.startswith("%") and ("latitude(" in ln or "x-ecef(" in ln) for ln in lines):
        return ReferenceLayout("positions", "rtklib", "RTKLIB .pos")
    if sum(1 for ln in lines[:50] if re.match(r"\s*\$..GGA,", ln)) >= 1:
        return ReferenceLayout("positions", "nmea", "NMEA 0183")
    comment = next((c for c in ("#", "%", "//") if lines and lines[0].lstrip().startswith(c)),
                   None)
    body = [(i + 1, ln) for i, ln in enumerate(lines)
            if ln.strip() and not (comment and ln.lstrip().startswith(comment))]
    if not body:
        raise DataError("no data rows (the file is empty)", source)
    lineno, header = body[0]
    delimiter = _delimiter(header)
    cells = _cells(header, delimiter)
    if all(_is_number(c) for c in cells if c):
        raise DataError("the reference has no header row", source, lineno,
                        hint=f"give its columns by index in {REFERENCE_FORMAT_KEY} "
                             "(report --config FILE), with header: false")
    names = set(cells)
    if all(n in names for n in _FULL) or any(n in names for n in _ATTITUDE):
        # a canonical trajectory; one with some of the attitude columns is refused by the
        # trajectory reader with the missing one named
        return ReferenceLayout("trajectory", "trajectory", "canonical trajectory")
    if all(n in names for n in _FULL[:4]):
        return ReferenceLayout("positions", "gnss", "canonical positions (time, lat, lon, height)")
    found = _recognise(cells, source, lineno)
    first_data = next((j for j, (_, ln) in enumerate(body)
                       if _numeric_row(_cells(ln, _delimiter(ln)))), len(body))
    by_index = False
    if found is None or _merged(header, delimiter):
        # a preamble above the header (Inertial Explorer), or unit words split off by
        # whitespace: the header closest above the first data row, its columns by index
        for j in range(first_data - 1, -1, -1):
            line = body[j][1]
            delimiter = _delimiter(line)
            cells = _cells(line, delimiter, merge_units=True)
            candidate = _recognise(cells, source, body[j][0], strict=j == 0)
            if candidate is not None:
                found, lineno, by_index = candidate, body[j][0], True
                break
    if found is None:
        shown = ", ".join(cells[:16]) + (", ..." if len(cells) > 16 else "")
        raise DataError(
            f"neither a trajectory (time, lat, lon, height, vel_n/e/d, roll, pitch, yaw) nor "
            f"positions (time, lat, lon, height) by known names; columns are {shown}",
            source, lineno,
            hint=f"give the reference's column map as {REFERENCE_FORMAT_KEY} in the config "
                 "(report --config FILE), like gnss.format")
    cm, matched = found
    data_delimiter = _delimiter(body[first_data][1]) if first_data < len(body) else delimiter
    if data_delimiter != ",":
        cm["delimiter"] = data_delimiter
    if comment is not None:
        cm["comment"] = comment
    if by_index:
        cm["columns"] = {f: cells.index(c) for f, c in cm["columns"].items()}
        cm["header"] = False
        cm["skip_rows"] = first_data                 # preamble, header and units rows
        where = f"line {lineno}, "
    else:
        skip = first_data - 1                        # a units row under the header
        if skip > 0:
            cm["skip_rows"] = skip
        where = ""
    return ReferenceLayout("positions", "gnss",
                           f"recognised header ({where}" + ", ".join(matched) + ")", cm)


def read_reference(path: str | os.PathLike[str],
                   column_map: ColumnMap | Mapping[str, Any] | None = None
                   ) -> tuple[Trajectory | GnssData, ReferenceLayout]:
    """Read a reference: a full trajectory, or positions only (see the module docstring).

    Parameters
    ----------
    path : str or path-like
        CSV (plain or gzip), RTKLIB ``.pos``, NMEA, or ``-`` (standard input).
    column_map : ColumnMap or mapping, optional
        The reference's column map (``truth.format``, the ``gnss.format`` layout): the file
        is then read as positions.

    Returns
    -------
    reference : Trajectory or GnssData
        A full reference, or the positions (``L_a``, ``lambda_a``, ``h_a``: the reference
        point's) with whatever optional GNSS columns the file has.
    layout : ReferenceLayout
        How it was read.
    """
    from insproc.io.csv import read_gnss, read_trajectory
    from insproc.io.nmea import read_nmea
    from insproc.io.rtklib import read_pos

    layout = reference_layout(path, column_map)
    if layout.reader == "trajectory":
        return read_trajectory(path), layout
    if layout.reader == "rtklib":
        return read_pos(path), layout
    if layout.reader == "nmea":
        return read_nmea(path), layout
    cm = column_map if column_map is not None else layout.column_map
    if isinstance(cm, Mapping) or cm is None:
        cm = ColumnMap.from_dict(cm, key=REFERENCE_FORMAT_KEY)
    return read_gnss(path, cm), layout
