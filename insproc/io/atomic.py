"""Atomic file writes: write to a temporary name beside the target, rename on success.

A reader never sees a half-written output, and a failed run leaves no partial file behind:
the data go to ``.<name>.tmp-insproc-<pid>-XXXXXX`` in the target's directory (the pid lets a
later command recognise the file of a dead process: :mod:`insproc.io.outputs`), are flushed and fsynced,
and :func:`os.replace` moves them onto the target only when the ``with`` block completes.
On any exception (including ``KeyboardInterrupt``) the temporary file is deleted and the
exception propagates; an existing target is left untouched.  The temporaries of the same
target that killed processes left are removed first (insproc.io.outputs.remove_dead_temps).

The path ``-`` means standard output (``sys.stdout`` in text mode, ``sys.stdout.buffer`` in
binary mode), written directly without a temporary file.
"""

from __future__ import annotations

import io
import os
import stat
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from insproc.errors import DataError

__all__ = ["atomic_write", "atomic_write_bytes", "atomic_write_text", "exchange", "temp_tag"]

STDIO = "-"


def temp_tag() -> str:
    """``insproc-<pid>-``: the part of every temporary name that names its process."""
    return f"insproc-{os.getpid()}-"


def _renameat2():
    """libc's ``renameat2`` (Linux, glibc 2.28 or later), or None."""
    global _RENAMEAT2
    if _RENAMEAT2 is None:
        _RENAMEAT2 = False
        if sys.platform.startswith("linux"):
            try:
                import ctypes

                libc = ctypes.CDLL(None, use_errno=True)
                fn = libc.renameat2
                fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                               ctypes.c_uint]
                fn.restype = ctypes.c_int
                _RENAMEAT2 = fn
            except (OSError, AttributeError):
                pass
    return _RENAMEAT2 or None


_RENAMEAT2 = None
_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def exchange(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """Swap two existing paths in one atomic step (Linux ``renameat2(RENAME_EXCHANGE)``).

    Returns
    -------
    bool
        True when swapped; False when the platform or the file system cannot (no
        ``renameat2``, ``ENOSYS``, ``EINVAL``): nothing was changed, the caller renames.

    Raises
    ------
    OSError
        Any other failure of the call (a path missing, permissions, another file system).
    """
    fn = _renameat2()
    if fn is None:
        return False
    import ctypes
    import errno

    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(a), None, str(b))


def _new_file_mode(target: Path) -> int:
    """Permission bits for the output: those of an existing target, else 0o666 & ~umask."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        umask = os.umask(0o022)
        os.umask(umask)
        return 0o666 & ~umask


def _write_error(path: Path, exc: OSError) -> DataError:
    reason = exc.strerror or type(exc).__name__
    if isinstance(exc, FileNotFoundError):
        reason = f"directory {str(path.parent)!r} does not exist"
    elif isinstance(exc, PermissionError):
        reason = "permission denied"
    elif isinstance(exc, IsADirectoryError):
        reason = "it is a directory"
    return DataError(f"cannot write {str(path)!r}: {reason}", str(path),
                     hint="check the output path and its permissions")


@contextmanager
def _stdout(mode: str) -> Iterator[IO[Any]]:
    out = sys.stdout
    if "b" not in mode:
        yield out
        out.flush()
        return
    buffer = getattr(out, "buffer", None)
    if buffer is not None:
        out.flush()
        yield buffer
        buffer.flush()
        return
    # A text-only stdout (e.g. replaced by io.StringIO): collect the bytes, write text.
    collected = io.BytesIO()
    yield collected
    out.write(collected.getvalue().decode("utf-8"))
    out.flush()


def _fsync_directory(directory: Path) -> None:
    """Make the rename durable (best effort: not every platform can fsync a directory)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_write(
    path: str | os.PathLike[str],
    mode: str = "w",
    newline: str | None = "",
    encoding: str = "utf-8",
) -> Iterator[IO[Any]]:
    """Context manager yielding a file that replaces ``path`` only when the block succeeds.

    Parameters
    ----------
    path : str or path-like
        Target file; ``"-"`` is standard output.
    mode : {"w", "wb"}
        Text or binary.
    newline : str or None
        Newline translation of text mode (``""``: none, as the csv module wants).
    encoding : str
        Encoding of text mode.

    Yields
    ------
    file object
        Open for writing; do not close it.

    Raises
    ------
    DataError
        When the temporary file cannot be created or renamed (missing directory, no
        permission, target is a directory).  Exceptions raised inside the block propagate
        unchanged after the temporary file has been removed.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', not {mode!r}")
    if str(path) == STDIO:
        with _stdout(mode) as out:
            yield out
        return

    target = Path(path)
    if target.is_dir():
        raise _write_error(target, IsADirectoryError(21, "Is a directory"))
    directory = target.parent
    from insproc.io.outputs import remove_dead_temps

    remove_dead_temps(target)       # what a killed writer of this target left
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.tmp-{temp_tag()}", dir=directory)
    except OSError as exc:
        raise _write_error(target, exc) from None
    tmp = Path(tmp_name)
    try:
        if "b" in mode:
            handle: IO[Any] = os.fdopen(fd, "wb")
        else:
            handle = os.fdopen(fd, "w", newline=newline, encoding=encoding)
    except BaseException:
        os.close(fd)
        tmp.unlink(missing_ok=True)
        raise
    block_done = False
    try:
        with handle:
            yield handle
            block_done = True
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, _new_file_mode(target))
        os.replace(tmp, target)
    except BaseException as exc:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        if block_done and isinstance(exc, OSError):
            raise _write_error(target, exc) from None
        raise
    _fsync_directory(directory)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (``"-"``: standard output)."""
    with atomic_write(path, "wb") as handle:
        handle.write(data)


def atomic_write_text(
    path: str | os.PathLike[str], text: str, encoding: str = "utf-8", newline: str | None = ""
) -> None:
    """Write ``text`` to ``path`` atomically (``"-"``: standard output)."""
    with atomic_write(path, "w", newline=newline, encoding=encoding) as handle:
        handle.write(text)
