"""Files of a report: the states, innovations and outage inputs, and the report outputs.

Readers
-------
- :func:`read_states`: states.csv of ``insproc run`` (time, then numeric columns such as
  accel_bias_x and sigma_accel_bias_x, SI) -> dict of float64 columns.
- :func:`read_innovations`: innovations.csv (time, type, component, innovation, sigma,
  normalised, accepted) -> dict of columns (type and component as strings, accepted as bool).
- :func:`read_outages`: outage windows from a file: a JSON list of ``[start, end]`` pairs,
  the ``gnss.outages`` of a simulation's scenario.json, the ``info.gnss_outages`` of a
  run.json, or a text/CSV file with one ``start,end`` (or ``start end``) per line, an optional
  header line and ``#`` comments.

Bad input is a :class:`~insproc.errors.DataError` naming the file and the 1-based line.

Writer
------
:func:`write_report` stages ``report.md``, ``report.html``, ``report.json`` and the folder
``figures/`` (one PNG per figure, when the report has figures) in an
:class:`~insproc.io.outputs.OutputDir`; they appear when the output folder commits.
"""

from __future__ import annotations

import csv as _pycsv
import io
import json
import math
import os
from typing import Any

import numpy as np

from insproc.errors import DataError
from insproc.io.csv import MAX_DECOMPRESSED_BYTES, _load

__all__ = ["REPORT_OUTPUTS", "read_states", "read_innovations", "read_outages", "read_filter_stats",
           "write_report"]

#: Names :func:`write_report` creates in the output folder (for ``OutputDir.check_free``).
REPORT_OUTPUTS = ("report.md", "report.html", "report.json", "figures")

_INNOVATION_COLUMNS = ("time", "type", "component", "innovation", "sigma", "normalised", "accepted")
_INNOVATION_REQUIRED = ("time", "type", "component", "normalised", "accepted")
_INNOVATION_TEXT = ("type", "component")
_TRUE = {"1", "true", "yes"}
_FALSE = {"0", "false", "no"}


def _rows(path: Any, max_bytes: int) -> tuple[str, list[str], int, list[tuple[int, list[str]]]]:
    """(source, header names, header line, [(line, cells)]) of a CSV file; blank lines and
    ``#`` comment lines skipped."""
    source, data = _load(path, max_bytes)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", source) from None
    header: list[str] | None = None
    header_line = 0
    rows: list[tuple[int, list[str]]] = []
    reader = _pycsv.reader(io.StringIO(text, newline=""))
    try:
        for cells in reader:
            line = reader.line_num
            if not cells or all(not c.strip() for c in cells) or cells[0].lstrip().startswith("#"):
                continue
            cells = [c.strip() for c in cells]
            if header is None:
                header, header_line = cells, line
                continue
            if len(cells) != len(header):
                raise DataError(f"{len(cells)} fields, the header has {len(header)}", source, line)
            rows.append((line, cells))
    except _pycsv.Error as exc:
        raise DataError(f"not CSV: {exc}", source, reader.line_num) from None
    if header is None:
        raise DataError("the file is empty (no header row)", source)
    if not rows:
        raise DataError("no data rows after the header", source, header_line)
    seen = set()
    for name in header:
        if name in seen:
            raise DataError(f"column {name!r} appears twice in the header", source, header_line)
        seen.add(name)
    return source, header, header_line, rows


def _need(header: list[str], names: tuple[str, ...], source: str, line: int, what: str) -> None:
    missing = [n for n in names if n not in header]
    if missing:
        raise DataError(f"column(s) {', '.join(repr(m) for m in missing)} not found in {what}",
                        source, line, hint="columns are " + ", ".join(header))


def _float(cell: str, name: str, source: str, line: int, required: bool) -> float:
    if cell == "" or cell.lower() == "nan":
        if required:
            raise DataError(f"{name} is empty", source, line)
        return math.nan
    try:
        x = float(cell)
    except ValueError:
        raise DataError(f"{name} {cell!r} is not a number", source, line) from None
    if math.isinf(x) or (required and not math.isfinite(x)):
        raise DataError(f"{name} {cell!r} is not a finite number", source, line)
    return x


def _check_time(time: np.ndarray, lines: list[int], source: str, strict: bool) -> None:
    if time.size > 1:
        dt = np.diff(time)
        bad = np.flatnonzero(dt <= 0) if strict else np.flatnonzero(dt < 0)
        if bad.size:
            k = int(bad[0]) + 1
            raise DataError(f"time {time[k]!r} s after {time[k - 1]!r} s; times must "
                            f"{'increase strictly' if strict else 'not decrease'}", source, lines[k])


def read_states(path: str | os.PathLike[str], *, max_bytes: int = MAX_DECOMPRESSED_BYTES) -> dict:
    """Read states.csv: ``time`` [s] (strictly increasing) and numeric columns (SI).

    Returns
    -------
    dict of str -> (n,) float64
        Empty cells are NaN.
    """
    source, header, hline, rows = _rows(path, max_bytes)
    _need(header, ("time",), source, hline, "the states file")
    cols = {name: np.empty(len(rows)) for name in header}
    for r, (line, cells) in enumerate(rows):
        for name, cell in zip(header, cells):
            cols[name][r] = _float(cell, name, source, line, required=name == "time")
    _check_time(cols["time"], [line for line, _ in rows], source, strict=True)
    return cols


def read_innovations(path: str | os.PathLike[str], *,
                     max_bytes: int = MAX_DECOMPRESSED_BYTES) -> dict:
    """Read innovations.csv: one row per measurement component.

    Returns
    -------
    dict
        time (n,) float64 [s] (non-decreasing), type and component (n,) str, innovation,
        sigma, normalised (n,) float64 (NaN where empty; innovation and sigma may be absent),
        accepted (n,) bool.
    """
    source, header, hline, rows = _rows(path, max_bytes)
    _need(header, _INNOVATION_REQUIRED, source, hline, "the innovations file")
    n = len(rows)
    out: dict[str, np.ndarray] = {}
    index = {name: header.index(name) for name in _INNOVATION_COLUMNS if name in header}
    for name in index:
        if name in _INNOVATION_TEXT:
            out[name] = np.empty(n, dtype=object)
        elif name == "accepted":
            out[name] = np.empty(n, dtype=bool)
        else:
            out[name] = np.empty(n)
    for r, (line, cells) in enumerate(rows):
        for name, i in index.items():
            cell = cells[i]
            if name in _INNOVATION_TEXT:
                if not cell:
                    raise DataError(f"{name} is empty", source, line)
                out[name][r] = cell
            elif name == "accepted":
                low = cell.lower()
                if low not in _TRUE | _FALSE:
                    raise DataError(f"accepted {cell!r} is not 0/1 or true/false", source, line)
                out[name][r] = low in _TRUE
            else:
                out[name][r] = _float(cell, name, source, line, required=name == "time")
    _check_time(out["time"], [line for line, _ in rows], source, strict=False)
    return out


def _window(a: Any, b: Any, source: str, line: int | None) -> tuple[float, float]:
    try:
        start, end = float(a), float(b)
    except (TypeError, ValueError):
        raise DataError(f"outage window ({a!r}, {b!r}) is not two numbers", source, line) from None
    if not (math.isfinite(start) and math.isfinite(end)) or end <= start:
        raise DataError(f"outage window ({a!r}, {b!r}) is not START < END", source, line)
    return start, end


def _json_windows(doc: Any, source: str) -> list[tuple[float, float]]:
    if isinstance(doc, dict):
        if isinstance(doc.get("gnss"), dict) and "outages" in doc["gnss"]:        # scenario.json
            doc = doc["gnss"]["outages"]
        elif isinstance(doc.get("info"), dict) and "gnss_outages" in doc["info"]:  # run.json
            doc = doc["info"]["gnss_outages"]
        elif "outages" in doc:
            doc = doc["outages"]
        else:
            raise DataError("no outage windows found (expected a list of [start, end], "
                            "gnss.outages or info.gnss_outages)", source)
    if not isinstance(doc, list):
        raise DataError("outage windows must be a list of [start, end]", source)
    out = []
    for item in doc:
        if isinstance(item, dict) and "start" in item and "end" in item:
            out.append(_window(item["start"], item["end"], source, None))
        elif isinstance(item, (list, tuple)) and len(item) == 2:
            out.append(_window(item[0], item[1], source, None))
        else:
            raise DataError(f"outage window {item!r} is not [start, end]", source)
    return out


def read_filter_stats(path: str | os.PathLike[str], *, max_bytes: int = 64 * 2**20) -> dict | None:
    """``stats.filter`` of an ``insproc run`` run.json (None when the run had no filter)."""
    source, data = _load(path, max_bytes)
    try:
        record = json.loads(data.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise DataError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", source) from None
    except json.JSONDecodeError as exc:
        raise DataError(f"not valid JSON ({exc.msg})", source, exc.lineno) from None
    stats = record.get("stats") if isinstance(record, dict) else None
    if not isinstance(stats, dict):
        raise DataError("not an insproc run.json (no stats)", source)
    filt = stats.get("filter")
    if filt is not None and not (isinstance(filt, dict)
                                 and isinstance(filt.get("measurements", {}), dict)):
        raise DataError("stats.filter is not a table of filter statistics", source)
    return filt


def read_outages(path: str | os.PathLike[str], *,
                 max_bytes: int = 64 * 2**20) -> list[tuple[float, float]]:
    """Outage windows ``[(start, end), ...]`` [s] from a JSON or text file (module docstring)."""
    source, data = _load(path, max_bytes)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", source) from None
    if text.lstrip().startswith(("[", "{")):
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise DataError(f"not JSON: {exc.msg}", source, exc.lineno) from None
        return _json_windows(doc, source)
    out = []
    first = True
    for line, raw in enumerate(text.splitlines(), start=1):
        s = raw.split("#", 1)[0].strip()
        if not s:
            continue
        parts = [p for p in s.replace(",", " ").replace(";", " ").split() if p]
        if first and parts and not _is_number(parts[0]):   # a header such as "start,end"
            first = False
            continue
        first = False
        if len(parts) != 2:
            raise DataError(f"expected START,END, found {raw.strip()!r}", source, line)
        out.append(_window(parts[0], parts[1], source, line))
    if not out:
        raise DataError("no outage windows in the file", source)
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def write_report(out, report) -> list[str]:
    """Stage the report's documents and figures in an output folder.

    Parameters
    ----------
    out : insproc.io.outputs.OutputDir
        An entered output folder; the files appear when it commits.
    report : insproc.report.document.Report

    Returns
    -------
    list of str
        The names staged (:data:`REPORT_OUTPUTS`; ``figures`` only when the report has
        figures, else an earlier ``figures`` folder is removed on commit).
    """
    names = []
    for name, data in report.documents().items():
        with open(out.stage(name), "wb") as fh:
            fh.write(data)
        names.append(name)
    if not report.figures:             # figures of an earlier report would not match this one
        out.remove_stale("figures")
        return names
    folder = out.stage("figures")
    os.makedirs(folder)
    for fig in report.figures:
        with open(os.path.join(folder, f"{fig.name}.png"), "wb") as fh:
            fh.write(fig.png)
    return names + ["figures"]
