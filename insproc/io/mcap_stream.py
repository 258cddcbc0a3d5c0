"""A streaming reader of the MCAP container: records, chunks, schemas, channels, messages.

MCAP (https://mcap.dev/spec) is a sequence of records ``opcode (uint8), length (uint64 LE),
content``, between 8-byte magic numbers.  Messages live either at the top level or inside
``Chunk`` records (compressed with zstd or lz4, or not at all).  This reader walks the file
once, front to back, holding one chunk at a time: its memory does not depend on the length of
the log.  It yields, per chunk (or per run of top-level messages), the messages of each
channel as offsets into the decompressed chunk, so that a decoder can read all the messages of
one channel in a few vectorised operations (see :mod:`insproc.io.cdr`).

The summary section (after ``DataEnd``) is not needed and not read.  A record that runs past
the end of the file is a truncated file: a :class:`~insproc.errors.DataError` that says how
far the log could be read.

Memory is bounded by the chunk, and a chunk by what it can hold
(:func:`insproc.io.limits.allowance` of its compressed bytes, at most
:data:`MAX_CHUNK_BYTES`): a chunk that declares a larger ``uncompressed_size`` is refused
before it is decompressed, and decompression stops one byte after the declared size.  A chunk
that inflates to another size than it declares, whose ``uncompressed_crc`` (when not 0) does
not match, that cannot be decompressed or whose records do not fit is corrupt: with a
``corrupt`` list its messages are dropped and the chunk's byte offset and the reason appended
to it, else it is a :class:`~insproc.errors.DataError`.
"""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass, field
from typing import BinaryIO, Iterator

import numpy as np

from insproc.errors import DataError
from insproc.io.limits import allowance, check_file

__all__ = ["MAGIC", "Schema", "Channel", "Batch", "iter_batches", "is_mcap"]

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX = 0x07
OP_DATA_END = 0x0F

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")          # channel id, sequence, log time, publish time
_CHUNK = struct.Struct("<QQQI")         # start, end, uncompressed size, uncompressed crc
#: a record larger than this is refused (a corrupt length field) [bytes]
MAX_RECORD_BYTES = 1 << 32
#: most bytes one chunk may inflate to (writers use 1-10 MiB) [bytes]
MAX_CHUNK_BYTES = 256 * 1024**2


@dataclass(frozen=True)
class Schema:
    """An MCAP schema record: ``name`` (``sensor_msgs/msg/Imu``), ``encoding`` (``ros2msg``,
    ``jsonschema``, ...) and the definition ``data``."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    """An MCAP channel record: a topic with its message encoding (``cdr``, ``json``)."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict = field(default_factory=dict)


@dataclass
class Batch:
    """Messages of one chunk (or of a run of top-level messages), per channel.

    ``buf`` is the decompressed chunk; for every channel id, ``log_time`` [ns] (uint64),
    ``start`` and ``length`` (int64) locate each message's data in ``buf``.
    """

    buf: bytes
    log_time: dict[int, np.ndarray]
    start: dict[int, np.ndarray]
    length: dict[int, np.ndarray]


def is_mcap(path: str | os.PathLike[str]) -> bool:
    """True when the file starts with the MCAP magic (False for ``-`` or an unreadable file)."""
    if str(path) == "-":
        return False
    if os.path.exists(path) and not os.path.isfile(path):
        return False                      # a FIFO, a device: never opened here
    try:
        with open(path, "rb") as fh:
            return fh.read(len(MAGIC)) == MAGIC
    except OSError:
        return str(path).lower().endswith(".mcap")


def _string(buf: bytes, pos: int, end: int, source: str) -> tuple[str, int]:
    if pos + 4 > end:
        raise DataError("record too short for its string field", source)
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > end:
        raise DataError("string field runs past the end of its record", source)
    try:
        return bytes(buf[pos:pos + n]).decode("utf-8"), pos + n
    except UnicodeDecodeError:
        raise DataError("string field is not UTF-8", source) from None


def _schema(buf: bytes, source: str) -> Schema:
    end = len(buf)
    if end < 2:
        raise DataError("schema record too short", source)
    (sid,) = _U16.unpack_from(buf, 0)
    name, pos = _string(buf, 2, end, source)
    encoding, pos = _string(buf, pos, end, source)
    if pos + 4 > end:
        raise DataError("schema record too short", source)
    (n,) = _U32.unpack_from(buf, pos)
    return Schema(sid, name, encoding, bytes(buf[pos + 4:pos + 4 + n]))


def _channel(buf: bytes, source: str) -> Channel:
    end = len(buf)
    if end < 4:
        raise DataError("channel record too short", source)
    cid, sid = struct.unpack_from("<HH", buf, 0)
    topic, pos = _string(buf, 4, end, source)
    encoding, pos = _string(buf, pos, end, source)
    meta: dict[str, str] = {}
    if pos + 4 <= end:
        (n,) = _U32.unpack_from(buf, pos)
        pos += 4
        stop = min(end, pos + n)
        while pos < stop:
            k, pos = _string(buf, pos, stop, source)
            v, pos = _string(buf, pos, stop, source)
            meta[k] = v
    return Channel(cid, sid, topic, encoding, meta)


class _CorruptChunk(Exception):
    """A chunk whose data cannot be trusted (the reason in words)."""


def _decompress(compression: str, data: bytes, size: int, source: str) -> bytes:
    """A chunk's records, never more than ``size + 1`` bytes decompressed."""
    if compression == "":
        out = bytes(data)
    elif compression in ("zstd", "lz4"):
        try:
            if compression == "zstd":
                import zstandard

                with zstandard.ZstdDecompressor().stream_reader(data, read_across_frames=True) \
                        as reader:
                    out = reader.read(size + 1)
            else:
                import lz4.frame

                out = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
        except Exception as exc:  # noqa: BLE001 - a corrupt chunk, whatever the codec says
            raise _CorruptChunk(f"the {compression} data cannot be decompressed "
                                f"({' '.join(str(exc).split())[:200]})") from None
    else:
        raise DataError(f"chunk compression {compression!r} is not supported", source,
                        hint="insproc reads uncompressed, zstd and lz4 chunks")
    if len(out) > size:
        raise _CorruptChunk(f"it inflates to more than the {size} bytes it declares")
    if len(out) < size:
        raise _CorruptChunk(f"it inflates to {len(out)} bytes, not the {size} it declares")
    return out


def _chunk(body: bytes, n: int, source: str, offset: int) -> tuple[bytes, int]:
    """(records, declared size) of a chunk record's body; refused when it declares more
    than it can hold."""
    if n < _CHUNK.size:
        raise _CorruptChunk("the chunk record is too short")
    _t0, _t1, size, crc = _CHUNK.unpack_from(body, 0)
    try:
        compression, pos = _string(body, _CHUNK.size, n, source)
    except DataError as exc:
        raise _CorruptChunk(exc.message) from None
    if pos + 8 > n:
        raise _CorruptChunk("the chunk record is too short")
    (m,) = _U64.unpack_from(body, pos)
    if pos + 8 + m > n:
        raise _CorruptChunk(f"its {m} compressed bytes run past the record's end")
    limit = min(MAX_CHUNK_BYTES, allowance(m))
    if size > limit:
        raise DataError(f"the chunk at byte {offset} declares {size} bytes uncompressed, more "
                        f"than the limit of {limit} for {m} compressed bytes", source,
                        hint="is it a compression bomb? insproc reads chunks of up to "
                             f"{MAX_CHUNK_BYTES} bytes")
    data = _decompress(compression, body[pos + 8:pos + 8 + m], size, source)
    if crc != 0 and zlib.crc32(data) != crc:
        raise _CorruptChunk(f"its CRC-32 is {zlib.crc32(data):08x}, not the {crc:08x} it "
                            "declares")
    return data, size


class _Collector:
    """Per-channel message locations inside one buffer."""

    def __init__(self) -> None:
        self.items: dict[int, tuple[list, list, list]] = {}

    def add(self, cid: int, log_time: int, start: int, length: int) -> None:
        lists = self.items.get(cid)
        if lists is None:
            lists = self.items[cid] = ([], [], [])
        lists[0].append(log_time)
        lists[1].append(start)
        lists[2].append(length)

    def batch(self, buf: bytes) -> Batch:
        b = Batch(buf, {}, {}, {})
        for cid, (t, s, n) in self.items.items():
            b.log_time[cid] = np.array(t, dtype=np.uint64)
            b.start[cid] = np.array(s, dtype=np.int64)
            b.length[cid] = np.array(n, dtype=np.int64)
        return b


def _walk_chunk(buf: bytes, schemas: dict, channels: dict, wanted, source: str) -> Batch:
    """Schemas and channels of a decompressed chunk into the dicts; its messages as a Batch.

    The Python loop only finds where each record starts; the message fields (channel id, log
    time, length) are then read for all messages at once.
    """
    pos, end = 0, len(buf)
    rec = _REC.unpack_from
    messages: list[int] = []
    add = messages.append
    while pos + 9 <= end:
        op, n = rec(buf, pos)
        body = pos + 9
        if body + n > end:
            raise DataError("a record inside a chunk runs past the chunk's end", source)
        if op == OP_MESSAGE:
            if n < 22:
                raise DataError("message record too short", source)
            add(pos)
        elif op == OP_SCHEMA:
            s = _schema(buf[body:body + n], source)
            schemas[s.id] = s
        elif op == OP_CHANNEL:
            c = _channel(buf[body:body + n], source)
            channels[c.id] = c
        pos = body + n
    b = Batch(buf, {}, {}, {})
    if not messages:
        return b
    data = np.frombuffer(buf, dtype=np.uint8)
    at = np.array(messages, dtype=np.int64)
    length = data[(at + 1)[:, None] + np.arange(8)].copy().view("<u8")[:, 0].astype(np.int64)
    cid = data[(at + 9)[:, None] + np.arange(2)].copy().view("<u2")[:, 0]
    log_time = data[(at + 15)[:, None] + np.arange(8)].copy().view("<u8")[:, 0]
    for c in np.unique(cid).tolist():
        if wanted is not None and c not in wanted:
            continue
        sel = cid == c
        b.log_time[c] = log_time[sel]
        b.start[c] = at[sel] + 31
        b.length[c] = length[sel] - 22
    return b


def iter_batches(
    path: str | os.PathLike[str],
    wanted=None,
    corrupt: list | None = None,
) -> Iterator[tuple[dict[int, Schema], dict[int, Channel], Batch]]:
    """Walk an MCAP file once; yield ``(schemas, channels, batch)`` per chunk.

    Parameters
    ----------
    path : str or path-like
        The MCAP file.
    wanted : callable(schemas, channels) -> set of channel ids, optional
        Called whenever the channels change; only these channels' messages are collected
        (default: all).
    corrupt : list, optional
        Where to record the corrupt chunks (dicts ``offset`` [byte of the chunk record],
        ``reason``, ``messages``: channel id -> messages lost, from the chunk's message
        index records when the writer wrote them), whose messages are then dropped; None: a
        corrupt chunk is a DataError.

    Yields
    ------
    schemas, channels : dict
        Every schema and channel seen so far (id -> record).
    batch : Batch
        The messages of the chunk.

    Raises
    ------
    DataError
        Not an MCAP file, a special file, a truncated file, an unsupported compression, a
        chunk that declares more than it can hold, a corrupt record (a corrupt chunk
        without ``corrupt``).
    """
    source = os.fspath(path)
    file_size = check_file(path, "MCAP file").st_size
    try:
        fh: BinaryIO = open(path, "rb")
    except OSError as exc:
        raise DataError(f"cannot open: {exc.strerror or exc}", source) from None
    with fh:
        head = fh.read(len(MAGIC))
        if head != MAGIC:
            raise DataError("not an MCAP file (no MCAP magic at the start)", source)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        ids = None if wanted is None else wanted(schemas, channels)
        n_channels = 0
        offset = len(MAGIC)
        loose = _Collector()
        loose_buf = bytearray()
        lost: dict | None = None            # messages per channel of the last corrupt chunk
        while True:
            header = fh.read(9)
            if not header:
                raise DataError(f"file ends at byte {offset} without a footer (truncated)",
                                source, hint="the records before it can be rescued with "
                                             "`mcap recover`")
            if len(header) < 9:
                raise DataError(f"file is truncated at byte {offset + len(header)}", source,
                                hint="the records before it can be rescued with `mcap recover`")
            op, n = _REC.unpack(header)
            if n > MAX_RECORD_BYTES:
                raise DataError(f"record at byte {offset} claims {n} bytes (corrupt)", source)
            if op == OP_FOOTER or op == OP_DATA_END:
                break
            if offset + 9 + n > file_size and \
                    offset + 9 + n > (file_size := os.fstat(fh.fileno()).st_size):
                raise DataError(f"file is truncated at byte {file_size} (a record of {n} bytes "
                                f"starts at byte {offset})", source,
                                hint="the records before it can be rescued with `mcap recover`")
            wanted_op = op in (OP_CHUNK, OP_MESSAGE, OP_SCHEMA, OP_CHANNEL) or (
                op == OP_MESSAGE_INDEX and lost is not None)
            if not wanted_op:               # attachments, metadata, indexes: skipped unread
                fh.seek(n, os.SEEK_CUR)
                offset += 9 + n
                lost = None
                continue
            if n > MAX_CHUNK_BYTES + (1 << 16):
                what = "chunk" if op == OP_CHUNK else "record"
                raise DataError(f"the {what} at byte {offset} holds {n} bytes, more than the "
                                f"{MAX_CHUNK_BYTES} insproc reads in one", source,
                                hint="is it a compression bomb? split the log into smaller "
                                     "chunks (mcap convert, ros2 bag convert)")
            body = fh.read(n)
            if len(body) < n:
                raise DataError(f"file is truncated at byte {offset + 9 + len(body)} "
                                f"(a record of {n} bytes starts at byte {offset})", source,
                                hint="the records before it can be rescued with `mcap recover`")
            at, offset = offset, offset + 9 + n
            if op != OP_MESSAGE_INDEX:
                lost = None
            if op == OP_CHUNK:
                if loose.items:
                    yield schemas, channels, loose.batch(bytes(loose_buf))
                    loose, loose_buf = _Collector(), bytearray()
                before = len(channels)
                try:
                    data, _size = _chunk(body, n, source, at)
                    del body
                    found_s, found_c = dict(schemas), dict(channels)
                    try:
                        batch = _walk_chunk(data, found_s, found_c, None, source)
                    except DataError as exc:
                        raise _CorruptChunk(exc.message) from None
                    schemas.update(found_s)
                    channels.update(found_c)
                except _CorruptChunk as exc:
                    if corrupt is None:
                        raise DataError(f"the chunk at byte {at} is corrupt: {exc}", source,
                                        hint="its messages cannot be read") from None
                    corrupt.append({"offset": at, "reason": str(exc), "messages": {}})
                    lost = corrupt[-1]["messages"]
                    continue
                if len(channels) != before and wanted is not None:
                    ids = wanted(schemas, channels)
                if ids is not None:
                    for d in (batch.log_time, batch.start, batch.length):
                        for cid in list(d):
                            if cid not in ids:
                                del d[cid]
                yield schemas, channels, batch
            elif op == OP_MESSAGE_INDEX and lost is not None:
                if n >= 6:                  # the index of the corrupt chunk just before
                    cid, size = struct.unpack_from("<HI", body, 0)
                    lost[cid] = lost.get(cid, 0) + min(size, n - 6) // 16
                continue
            if op == OP_MESSAGE:
                if n < 22:
                    raise DataError("message record too short", source)
                cid, _seq, log_time, _pub = _MSG.unpack_from(body, 0)
                if ids is None or cid in ids:
                    loose.add(cid, log_time, len(loose_buf) + 22, n - 22)
                    loose_buf += body
                if len(loose_buf) > 1 << 24:
                    yield schemas, channels, loose.batch(bytes(loose_buf))
                    loose, loose_buf = _Collector(), bytearray()
            elif op == OP_SCHEMA:
                s = _schema(body, source)
                schemas[s.id] = s
            elif op == OP_CHANNEL:
                c = _channel(body, source)
                channels[c.id] = c
            if len(channels) != n_channels:
                n_channels = len(channels)
                if wanted is not None:
                    ids = wanted(schemas, channels)
        if loose.items:
            yield schemas, channels, loose.batch(bytes(loose_buf))
