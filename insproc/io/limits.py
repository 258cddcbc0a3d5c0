"""Opening an input for reading, with memory bounded by what the file can hold.

Every reader of a text input (the CSV readers, the sniffing of ``inspect``, RTKLIB ``.pos``,
NMEA, references, configs) gets its bytes from :func:`read_input`; the message-log readers
check their file with :func:`check_file` and size their chunks with :func:`allowance`.

- A path is checked with ``os.stat`` before it is opened: a FIFO, a character or block
  device, a socket or a directory is refused in one line (a FIFO is never opened, so a pipe
  without a writer cannot block the process; ``-`` reads standard input, which may be a pipe).
- Gzip and zstd text (recognised by their magic bytes) is decompressed as a stream of
  chunks: at most ``RATIO`` times the bytes the file takes on disk (``st_blocks``, so that a
  sparse file counts with what it really holds), never less than ``FLOOR_BYTES``.  Every
  input gives at most the ceiling :func:`max_input_bytes` (config key ``input.max_bytes``,
  environment variable ``INSPROC_INPUT_MAX_BYTES``).  A plain file is read in one read of
  its size; one that takes less than 1/``RATIO`` of its size on disk (sparse, or a file
  system without block counts) is read as a stream under the limits below, so that its
  holes, NUL bytes without a newline, end at the line limit.
- While reading: a line longer than ``MAX_LINE_BYTES`` (``/dev/zero`` on standard input,
  a binary file), a run of more than ``MAX_BLANK_BYTES`` of blank lines, or that many bytes
  of blank and comment lines before the first line of data, end the read with a refusal.

Every refusal is a :class:`~insproc.errors.DataError` naming the file and the limit.
"""

from __future__ import annotations

import os
import re
import stat
import sys
import zlib
from typing import Any, BinaryIO, Iterator

from insproc.errors import DataError

__all__ = ["read_head", 
    "DEFAULT_MAX_BYTES",
    "ENV_MAX_BYTES",
    "FLOOR_BYTES",
    "MAX_BLANK_BYTES",
    "MAX_LINE_BYTES",
    "RATIO",
    "allowance",
    "check_file",
    "max_input_bytes",
    "on_disk_bytes",
    "read_input",
    "set_max_bytes",
]

#: Default ceiling on the (decompressed) bytes of one input [bytes].
DEFAULT_MAX_BYTES = 8 * 1024**3
#: Environment variable that sets the ceiling (bytes; suffixes k, M, G accepted).
ENV_MAX_BYTES = "INSPROC_INPUT_MAX_BYTES"
#: Most decompressed bytes per byte the file takes on disk.
RATIO = 200
#: Bytes any input may hold whatever its size on disk (a tiny file stored inline).
FLOOR_BYTES = 16 * 1024**2
#: Longest accepted line of a text input [bytes].
MAX_LINE_BYTES = 1 << 20
#: Longest run of blank lines, and of blank and comment lines before the first data line.
MAX_BLANK_BYTES = 2 * 1024**2

STDIO = "-"
_GZIP_MAGIC = b"\x1f\x8b"
_ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"
_CHUNK = 1 << 20
_HINT = (f"set input.max_bytes in the config (or {ENV_MAX_BYTES}) if the file is genuine")
#: a line that is neither blank nor a comment (#, %, //)
_DATA_LINE = re.compile(rb"(?m)^[ \t\r\x0b\x0c]*[^ \t\r\n\x0b\x0c#%/]")

_configured: int | None = None


def _parse_size(text: str) -> int:
    t = text.strip().lower().removesuffix("b")
    scale = 1
    for suffix, factor in (("k", 1024), ("m", 1024**2), ("g", 1024**3), ("t", 1024**4)):
        if t.endswith(suffix):
            t, scale = t[:-1], factor
            break
    value = float(t)
    if not value > 0 or value != value:
        raise ValueError(text)
    return int(value * scale)


def set_max_bytes(value: int | None) -> None:
    """Set the ceiling for this process (``input.max_bytes``); None: environment or default."""
    if value is not None and (not isinstance(value, int) or value <= 0):
        raise ValueError(f"max_bytes must be a positive int, not {value!r}")
    global _configured
    _configured = value


def max_input_bytes() -> int:
    """The ceiling on the bytes of one input: :func:`set_max_bytes`, else the environment
    variable ``INSPROC_INPUT_MAX_BYTES``, else :data:`DEFAULT_MAX_BYTES`.

    Raises
    ------
    DataError
        The environment variable is not a positive size.
    """
    if _configured is not None:
        return _configured
    env = os.environ.get(ENV_MAX_BYTES)
    if env:
        try:
            return _parse_size(env)
        except ValueError:
            raise DataError(f"{ENV_MAX_BYTES}={env!r} is not a size in bytes", ENV_MAX_BYTES,
                            hint="give a positive number of bytes, e.g. 2G or 500M") from None
    return DEFAULT_MAX_BYTES


def check_file(path: Any, what: str = "file") -> os.stat_result:
    """``os.stat`` of an input that must be a regular file; a one-line refusal otherwise.

    Nothing is opened: a FIFO without a writer cannot block.

    Raises
    ------
    DataError
        Missing, not permitted, a directory, a FIFO, a device, a socket.
    """
    source = str(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise DataError(f"file {source!r} not found", source,
                        hint="check the path and the working directory") from None
    except PermissionError:
        raise DataError(f"permission denied reading {source!r}", source,
                        hint="check the file's permissions") from None
    except OSError as exc:
        raise DataError(f"cannot read {source!r}: {exc.strerror or exc}", source) from None
    mode = st.st_mode
    if stat.S_ISREG(mode):
        return st
    if stat.S_ISDIR(mode):
        kind = "a directory"
    elif stat.S_ISFIFO(mode):
        kind = "a FIFO (named pipe)"
    elif stat.S_ISCHR(mode):
        kind = "a character device"
    elif stat.S_ISBLK(mode):
        kind = "a block device"
    elif stat.S_ISSOCK(mode):
        kind = "a socket"
    else:
        kind = "not a regular file"
    raise DataError(f"{source!r} is {kind}, not a {what}", source,
                    hint=f"give the path of a {what}; a stream can be read as standard input "
                         "(-)" if not stat.S_ISDIR(mode) else f"give the path of a {what}")


def on_disk_bytes(st: os.stat_result) -> int:
    """Bytes a file really holds: its size, or less for a sparse file (``st_blocks``)."""
    blocks = getattr(st, "st_blocks", None)
    if blocks is None:
        return st.st_size
    return min(st.st_size, 512 * blocks)


def allowance(stored: int | None, ceiling: int | None = None) -> int:
    """Most bytes an input that takes ``stored`` bytes on disk may give when read or
    decompressed: ``RATIO * stored``, at least ``FLOOR_BYTES``, at most the ceiling
    (None: unknown size, e.g. standard input: the ceiling)."""
    top = max_input_bytes() if ceiling is None else ceiling
    if stored is None:
        return top
    return min(top, max(FLOOR_BYTES, RATIO * stored))


def _refuse_total(source: str, limit: int, stored: int | None, ceiling: int,
                  what: str = "data") -> DataError:
    if stored is not None and limit < ceiling:
        why = (f"{RATIO} x the {stored} bytes the file takes on disk"
               if RATIO * stored > FLOOR_BYTES else f"the floor of {FLOOR_BYTES} bytes for a "
               f"file of {stored} bytes on disk")
        return DataError(f"{what} exceed the limit of {limit} bytes ({why})", source,
                         hint="is it a compression bomb or a sparse file? " + _HINT)
    return DataError(f"{what} exceed the limit of {limit} bytes ({_ceiling_name()})", source,
                     hint=_HINT)


def _ceiling_name() -> str:
    if _configured is not None:
        return "input.max_bytes"
    if os.environ.get(ENV_MAX_BYTES):
        return ENV_MAX_BYTES
    return "the ceiling input.max_bytes"


def _gzip_chunks(first: bytes, stream: BinaryIO, source: str) -> Iterator[bytes]:
    """Decompressed pieces (at most ``_CHUNK`` bytes each) of a multi-member gzip stream."""
    decomp = zlib.decompressobj(wbits=31)
    member_open = True
    buf = first
    exhausted = False

    def more() -> bytes:
        nonlocal exhausted
        chunk = b"" if exhausted else stream.read(_CHUNK)
        if not chunk:
            exhausted = True
        return chunk

    while True:
        if member_open:
            if not buf:
                buf = more()
                if not buf:
                    break
            try:
                piece = decomp.decompress(buf, _CHUNK)
            except zlib.error as exc:
                raise DataError(f"not a valid gzip file ({exc})", source,
                                hint="the file starts like gzip but cannot be decompressed"
                                ) from None
            if piece:
                yield piece
            if decomp.eof:
                member_open = False
                buf = decomp.unused_data
            else:
                buf = decomp.unconsumed_tail
            continue
        # between members: skip zero padding, expect another member or the end
        buf = buf.lstrip(b"\x00")
        while len(buf) < 2:
            chunk = more()
            if not chunk:
                break
            buf = (buf + chunk).lstrip(b"\x00")
        if not buf:
            break
        if buf[:2] != _GZIP_MAGIC:
            raise DataError("unexpected data after the end of the gzip stream", source,
                            hint="the file may be corrupt or not a single gzip file")
        decomp = zlib.decompressobj(wbits=31)
        member_open = True
    if member_open:
        raise DataError("gzip data are truncated", source,
                        hint="the file is incomplete; copy or download it again")


class _Prefixed:
    """A binary stream with its first bytes put back."""

    def __init__(self, first: bytes, stream: BinaryIO) -> None:
        self.first, self.stream = first, stream

    def read(self, n: int = -1) -> bytes:
        if self.first:
            out, self.first = self.first[:n] if n >= 0 else self.first, \
                self.first[n:] if n >= 0 else b""
            return out
        return self.stream.read(n)


def _zstd_chunks(first: bytes, stream: BinaryIO, source: str) -> Iterator[bytes]:
    """Decompressed pieces (at most ``_CHUNK`` bytes each) of a zstd stream."""
    import zstandard

    reader = zstandard.ZstdDecompressor().stream_reader(_Prefixed(first, stream),
                                                        read_across_frames=True)
    while True:
        try:
            piece = reader.read(_CHUNK)
        except zstandard.ZstdError as exc:
            raise DataError(f"not a valid zstd file ({exc})", source,
                            hint="the file starts like zstd but cannot be decompressed") from None
        if not piece:
            return
        yield piece


def _plain_chunks(first: bytes, stream: BinaryIO) -> Iterator[bytes]:
    if first:
        yield first
    while True:
        chunk = stream.read(_CHUNK)
        if not chunk:
            return
        if isinstance(chunk, str):
            chunk = chunk.encode("utf-8", "surrogateescape")
        yield chunk


def _gather(pieces: Iterator[bytes], source: str, limit: int, stored: int | None,
            ceiling: int, what: str) -> bytes:
    """Join a stream's pieces under the limits of the module docstring."""
    out: list[bytes] = []
    total = 0
    since_newline = 0           # bytes after the last newline
    blank_run = 0               # bytes of whole pieces that are blank space
    data_seen = False
    line_start = True           # the piece starts a line
    for piece in pieces:
        total += len(piece)
        if total > limit:
            raise _refuse_total(source, limit, stored, ceiling, what)
        out.append(piece)
        nl = piece.rfind(b"\n")
        since_newline = since_newline + len(piece) if nl < 0 else len(piece) - nl - 1
        if since_newline > MAX_LINE_BYTES:
            line = sum(p.count(b"\n") for p in out) + 1
            raise DataError(f"line {line} is longer than {MAX_LINE_BYTES} bytes (the limit of "
                            "a line)", source, hint="is this a text log? check the line endings")
        if piece.isspace():
            blank_run += len(piece)
            if blank_run > MAX_BLANK_BYTES:
                raise DataError(f"more than {MAX_BLANK_BYTES} bytes of blank lines in a row "
                                f"(up to byte {total})", source,
                                hint="a log holds rows of data, not empty lines")
        else:
            blank_run = 0
            if not data_seen:                   # from the first line that starts here
                start = 0 if line_start else piece.find(b"\n") + 1
                data_seen = start > 0 or line_start
                data_seen = data_seen and _DATA_LINE.search(piece, start) is not None
        line_start = piece.endswith(b"\n")
        if not data_seen and total > MAX_BLANK_BYTES:
            raise DataError(f"no line of data in the first {MAX_BLANK_BYTES} bytes (only blank "
                            "or comment lines)", source,
                            hint="a log holds rows of data")
    return b"".join(out)


def _read_opened(stream: BinaryIO, source: str, st: os.stat_result | None, ceiling: int
                 ) -> bytes:
    """The bytes of an opened input (``st``: its stat, None for a stream)."""
    first = stream.read(4)
    if isinstance(first, str):
        first = first.encode("utf-8", "surrogateescape")
    if st is None:
        stored, sparse = None, False
    else:
        stored = on_disk_bytes(st)
        sparse = st.st_size > FLOOR_BYTES and RATIO * stored < st.st_size
        if stored == 0 and first.strip(b"\x00"):
            stored = st.st_size             # data but no block counts (FUSE): its size
    limit = allowance(stored, ceiling)
    if first[:2] == _GZIP_MAGIC:
        return _gather(_gzip_chunks(first, stream, source), source, limit, stored, ceiling,
                       "decompressed data")
    if first[:4] == _ZSTD_MAGIC:
        return _gather(_zstd_chunks(first, stream, source), source, limit, stored, ceiling,
                       "decompressed data")
    if st is None:
        return _gather(_plain_chunks(first, stream), source, ceiling, None, ceiling, "data")
    if sparse:
        # holes read as NUL bytes without a newline: the line limit ends the read
        try:
            return _gather(_plain_chunks(first, stream), source, ceiling, None, ceiling, "data")
        except DataError as exc:
            raise DataError(f"a sparse file ({st.st_size} bytes, {on_disk_bytes(st)} of them "
                            f"on disk): {exc.message}", source,
                            hint="a log written by a logger is not sparse") from None
    # a regular file: one read of the known size, no copies
    size = st.st_size
    if size > ceiling:
        raise _refuse_total(source, ceiling, None, ceiling)
    stream.seek(0)
    data = stream.read(ceiling + 1)
    if len(data) > ceiling:
        raise _refuse_total(source, ceiling, None, ceiling)
    if len(data) > MAX_BLANK_BYTES and _DATA_LINE.search(data, 0, MAX_BLANK_BYTES) is None:
        raise DataError(f"no line of data in the first {MAX_BLANK_BYTES} bytes (only blank "
                        "or comment lines)", source, hint="a log holds rows of data")
    return data


def read_input(path: Any, max_bytes: int | None = None, what: str = "file", *,
               text: bool = True) -> tuple[str, bytes]:
    """(source name, bytes) of a text input: a path, or ``-`` for standard input; gzip and
    zstd are decompressed (module docstring for the limits).

    Parameters
    ----------
    path : str or path-like
        The input, ``-`` for standard input.
    max_bytes : int, optional
        A ceiling below the configured one (:func:`max_input_bytes`).
    what : str
        What the input should be, for the refusal of a special file ("CSV file").
    text : bool
        False: the bytes as stored (a binary file): no decompression, no line limits.

    Raises
    ------
    DataError
        Missing, a special file, unreadable, over a limit, corrupt compression.
    """
    ceiling = max_input_bytes()
    if max_bytes is not None:
        if not isinstance(max_bytes, int) or max_bytes < 0:
            raise ValueError(f"max_bytes must be a non-negative int, not {max_bytes!r}")
        ceiling = min(ceiling, max_bytes)
    if str(path) == STDIO:
        source = "<stdin>"
        if sys.stdin is None:
            raise DataError("standard input is not available", source)
        stream = getattr(sys.stdin, "buffer", sys.stdin)
        try:
            return source, _read_opened(stream, source, None, ceiling)
        except OSError as exc:
            raise DataError(f"cannot read standard input: {exc.strerror or exc}",
                            source) from None
    source = str(path)
    st = check_file(path, what)
    try:
        with open(path, "rb") as handle:
            if not text:
                stored = on_disk_bytes(st)
                limit = allowance(stored, ceiling)
                if st.st_size > limit:
                    raise _refuse_total(source, limit, stored, ceiling)
                data = handle.read(limit + 1)
                if len(data) > limit:
                    raise _refuse_total(source, limit, stored, ceiling)
                return source, data
            return source, _read_opened(handle, source, st, ceiling)
    except PermissionError:
        raise DataError(f"permission denied reading {source!r}", source,
                        hint="check the file's permissions") from None
    except OSError as exc:
        raise DataError(f"cannot read {source!r}: {exc.strerror or exc}", source) from None


def read_head(path: Any, size: int, what: str = "file") -> tuple[str, bytes]:
    """(source name, at most the first ``size`` bytes) of a text input, gzip and zstd
    decompressed: what a reader sniffs a header or a layout from, without reading the rest
    (standard input, which cannot be read twice, is read whole by :func:`read_input`)."""
    if str(path) == STDIO:
        source, data = read_input(path, what=what)
        return source, data[:size]
    source = str(path)
    check_file(path, what)
    try:
        with open(path, "rb") as stream:
            first = stream.read(4)
            if first[:2] == _GZIP_MAGIC:
                pieces: Iterator[bytes] = _gzip_chunks(first, stream, source)
            elif first[:4] == _ZSTD_MAGIC:
                pieces = _zstd_chunks(first, stream, source)
            else:
                return source, first + stream.read(max(0, size - len(first)))
            out, total = [], 0
            for piece in pieces:
                out.append(piece)
                total += len(piece)
                if total >= size:
                    break
            return source, b"".join(out)[:size]
    except PermissionError:
        raise DataError(f"permission denied reading {source!r}", source,
                        hint="check the file's permissions") from None
    except OSError as exc:
        raise DataError(f"cannot read {source!r}: {exc.strerror or exc}", source) from None
