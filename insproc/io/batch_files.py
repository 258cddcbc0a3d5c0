"""The files of a batch under OUTROOT: per-log folders committed whole, their ``batch.json``
records, and the batch's ``summary.csv`` and ``summary.json``.

A log's outputs are written into a hidden staging folder ``OUTROOT/.<name>.<token>.staging``
and renamed onto ``OUTROOT/<name>`` only when the log is finished (its record last), so a
reader, or a rerun after an interrupt, sees either the earlier complete folder or the new
complete folder.  The earlier folder is moved aside to ``.<name>.<token>.old`` for the moment
of the swap; :func:`recover` puts it back if the batch was stopped in that moment, and removes
the staging folders that interrupted logs left behind.

``OUTROOT/<name>`` is never written through a symbolic link, and one batch at a time writes
to an OUTROOT (:class:`BatchLock`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import uuid
from pathlib import Path
from typing import Any, Mapping, Sequence

from insproc.errors import ConfigError, InsprocError
from insproc.io.atomic import atomic_write_text

__all__ = ["LogFolder", "recover", "read_record", "outputs_complete", "write_record",
           "write_summary", "read_summary", "BatchLock", "RECORD", "SUMMARY_CSV", "SUMMARY_JSON"]

#: Per-log record: status, error, fingerprint, outputs, metrics.
RECORD = "batch.json"
SUMMARY_CSV = "summary.csv"
SUMMARY_JSON = "summary.json"
_STAGING, _OLD = ".staging", ".old"


def _fsync_dir(folder: Path) -> None:
    from insproc.io.atomic import _fsync_directory

    _fsync_directory(folder)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        try:
            path.unlink()
        except FileNotFoundError:
            pass


class LogFolder:
    """``OUTROOT/<name>``, replaced as a whole.

    Parameters
    ----------
    outroot : Path
        The batch's output folder (exists).
    name : str
        A checked log name (a plain folder name).

    Raises
    ------
    InsprocError
        From :meth:`open`: the target is a symbolic link, not a folder, or resolves outside
        OUTROOT.
    """

    def __init__(self, outroot: str | Path, name: str) -> None:
        self.outroot = Path(outroot)
        self.name = name
        self.final = self.outroot / name
        token = uuid.uuid4().hex[:8]
        self.staging = self.outroot / f".{name}.{token}{_STAGING}"
        self._old = self.outroot / f".{name}.{token}{_OLD}"

    def check_target(self) -> None:
        """Refuse a target that would write outside OUTROOT or over a file."""
        root = self.outroot.resolve()
        if self.final.is_symlink():
            raise InsprocError("is a symbolic link; a batch never writes through one",
                               source=str(self.final), hint="remove the link or rename the log")
        if self.final.exists() and not self.final.is_dir():
            raise InsprocError("exists and is not a folder", source=str(self.final))
        if self.final.resolve().parent != root:
            raise InsprocError("resolves outside the batch's output folder", source=str(self.final))

    def open(self) -> Path:
        """Create the staging folder; returns it."""
        self.check_target()
        self.staging.mkdir()
        return self.staging

    def clear(self) -> None:
        """Empty the staging folder (after a failure: only the record is committed)."""
        for child in self.staging.iterdir():
            _remove(child)

    def commit(self) -> None:
        """Swap the staging folder onto ``OUTROOT/<name>``."""
        self.check_target()
        had_old = self.final.exists()
        if had_old:         # one atomic swap where the system has one; the old set then
            from insproc.io.atomic import exchange      # sits at the staging name

            if exchange(self.staging, self.final):
                _fsync_dir(self.outroot)
                shutil.rmtree(self.staging, ignore_errors=True)
                return
        if had_old:
            os.rename(self.final, self._old)
        os.rename(self.staging, self.final)
        _fsync_dir(self.outroot)
        if had_old:
            shutil.rmtree(self._old, ignore_errors=True)

    def abort(self) -> None:
        """Remove the staging folder (the earlier folder, if any, stays)."""
        shutil.rmtree(self.staging, ignore_errors=True)


def recover(outroot: str | Path) -> None:
    """Tidy OUTROOT after an interrupted batch: earlier folders caught in the swap are put
    back, staging folders of interrupted logs removed."""
    root = Path(outroot)
    if not root.is_dir():
        return
    for entry in sorted(root.iterdir()):
        n = entry.name
        if not n.startswith(".") or not entry.is_dir() or entry.is_symlink():
            continue
        if n.endswith(_STAGING):
            shutil.rmtree(entry, ignore_errors=True)
        elif n.endswith(_OLD):
            parts = n[1:].rsplit(".", 2)
            final = root / parts[0]
            if len(parts) == 3 and not final.exists() and not final.is_symlink():
                os.rename(entry, final)
            else:
                shutil.rmtree(entry, ignore_errors=True)


def read_record(outroot: str | Path, name: str) -> dict | None:
    """The record of an earlier run of log ``name`` (None: none, or not readable)."""
    path = Path(outroot) / name / RECORD
    if Path(outroot, name).is_symlink():
        return None
    try:
        with open(path, "r", encoding="utf-8") as fh:
            record = json.load(fh)
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def output_sizes(folder: str | Path) -> dict[str, int]:
    """Relative paths (``figures/track.png``) and sizes [bytes] of the files in a log folder,
    its record and hidden files apart."""
    root = Path(folder)
    out = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root)
        if p.is_file() and not p.is_symlink() and str(rel) != RECORD and \
                not any(part.startswith(".") for part in rel.parts):
            out[rel.as_posix()] = p.stat().st_size
    return out


def outputs_complete(outroot: str | Path, name: str, record: Mapping[str, Any]) -> bool:
    """Every output the record lists is there with its recorded size."""
    folder = Path(outroot) / name
    outputs = record.get("outputs")
    if folder.is_symlink() or not isinstance(outputs, Mapping):
        return False
    for fname, size in outputs.items():
        rel = Path(str(fname))
        if rel.is_absolute() or any(part in ("", ".", "..") for part in rel.parts):
            return False
        p = folder / rel
        if p.is_symlink() or not p.is_file() or p.stat().st_size != size:
            return False
    return True


def _json_text(value: Any) -> str:
    return json.dumps(_clean(value), indent=2, allow_nan=False, default=str) + "\n"


def _clean(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def write_record(folder: str | Path, record: Mapping[str, Any]) -> None:
    """Write ``folder/batch.json`` atomically."""
    atomic_write_text(Path(folder) / RECORD, _json_text(record))


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def write_summary(outroot: str | Path, columns: Sequence[str], rows: Sequence[Mapping[str, Any]],
                  document: Mapping[str, Any]) -> tuple[Path, Path]:
    """Write ``summary.csv`` (one row per log, ``columns``) and ``summary.json`` (``document``)
    atomically; returns their paths."""
    root = Path(outroot)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_csv_cell(row.get(c)) for c in columns])
    atomic_write_text(root / SUMMARY_CSV, buf.getvalue())
    atomic_write_text(root / SUMMARY_JSON, _json_text(document))
    return root / SUMMARY_CSV, root / SUMMARY_JSON


def read_summary(root: str | Path, where: str = "--baseline") -> dict:
    """The ``summary.json`` of an earlier batch (for ``--baseline``).

    Raises
    ------
    ConfigError
        No summary there, or not one written by ``insproc batch``.
    """
    path = Path(root) / SUMMARY_JSON
    hint = "give the output folder of an earlier `insproc batch`"
    try:
        with open(path, "r", encoding="utf-8") as fh:
            doc = json.load(fh)
    except FileNotFoundError:
        raise ConfigError("no summary.json in the baseline folder", source=str(path), hint=hint) from None
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read the baseline summary ({exc})", source=str(path), hint=hint) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("logs"), list):
        raise ConfigError("not the summary of an insproc batch", source=str(path), hint=hint)
    return doc


class BatchLock:
    """An exclusive lock on ``OUTROOT/.batch.lock`` for the time of a batch."""

    def __init__(self, outroot: str | Path) -> None:
        self.path = Path(outroot) / ".batch.lock"
        self._fd: int | None = None

    def __enter__(self) -> "BatchLock":
        import fcntl

        self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self._fd)
            self._fd = None
            raise ConfigError("another insproc batch is writing to this folder",
                              source=str(self.path.parent)) from None
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._fd is not None:
            import fcntl

            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None
