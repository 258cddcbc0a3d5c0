"""A streaming reader of the MCAP container: records, chunks, schemas, channels, messages.

MCAP (https://mcap.dev/spec) is a sequence of records ``opcode (uint8), length (uint64 LE),
content``, between 8-byte magic numbers.  Messages live either at the top level or inside
``Chunk`` records (compressed with zstd or lz4, or not at all).  This reader walks the file
once, front to back, holding one chunk at a time: its memory does not depend on the length of
the log.  It yields, per chunk (or per run of top-level messages), the messages of each
channel as offsets into the decompressed chunk, so that a decoder can read all the messages of
one channel in a few vectorised operations (see :mod:`insproc.io.cdr`).

The summary section (after ``DataEnd``) is not needed and not read.  The CRCs are not checked;
a record that runs past the end of the file is a truncated file: a
:class:`~insproc.errors.DataError` that says how far the log could be read.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field
from typing import BinaryIO, Iterator

import numpy as np

from insproc.errors import DataError

__all__ = ["MAGIC", "Schema", "Channel", "Batch", "iter_batches", "is_mcap"]

MAGIC = b"\x89MCAP0\r\n"

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_DATA_END = 0x0F

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")          # channel id, sequence, log time, publish time
_CHUNK = struct.Struct("<QQQI")         # start, end, uncompressed size, uncompressed crc
#: a record larger than this is refused (a corrupt length field) [bytes]
MAX_RECORD_BYTES = 1 << 32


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


def _decompress(compression: str, data: bytes, size: int, source: str) -> bytes:
    if compression == "":
        return data
    try:
        if compression == "zstd":
            import zstandard

            return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        if compression == "lz4":
            import lz4.frame

            return lz4.frame.decompress(data)
    except Exception as exc:  # noqa: BLE001 - a corrupt chunk, whatever the codec says
        raise DataError(f"a {compression} chunk cannot be decompressed ({exc})", source) from None
    raise DataError(f"chunk compression {compression!r} is not supported", source,
                    hint="insproc reads uncompressed, zstd and lz4 chunks")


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
) -> Iterator[tuple[dict[int, Schema], dict[int, Channel], Batch]]:
    """Walk an MCAP file once; yield ``(schemas, channels, batch)`` per chunk.

    Parameters
    ----------
    path : str or path-like
        The MCAP file.
    wanted : callable(schemas, channels) -> set of channel ids, optional
        Called whenever the channels change; only these channels' messages are collected
        (default: all).

    Yields
    ------
    schemas, channels : dict
        Every schema and channel seen so far (id -> record).
    batch : Batch
        The messages of the chunk.

    Raises
    ------
    DataError
        Not an MCAP file, a truncated file, an unsupported compression, a corrupt record.
    """
    source = os.fspath(path)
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
            body = fh.read(n)
            if len(body) < n:
                raise DataError(f"file is truncated at byte {offset + 9 + len(body)} "
                                f"(a record of {n} bytes starts at byte {offset})", source,
                                hint="the records before it can be rescued with `mcap recover`")
            offset += 9 + n
            if op == OP_CHUNK:
                if loose.items:
                    yield schemas, channels, loose.batch(bytes(loose_buf))
                    loose, loose_buf = _Collector(), bytearray()
                if n < _CHUNK.size:
                    raise DataError("chunk record too short", source)
                _t0, _t1, size, _crc = _CHUNK.unpack_from(body, 0)
                compression, pos = _string(body, _CHUNK.size, n, source)
                (m,) = _U64.unpack_from(body, pos)
                data = _decompress(compression, body[pos + 8:pos + 8 + m], size, source)
                before = len(channels)
                batch = _walk_chunk(data, schemas, channels, None, source)
                if len(channels) != before and wanted is not None:
                    ids = wanted(schemas, channels)
                if ids is not None:
                    for d in (batch.log_time, batch.start, batch.length):
                        for cid in list(d):
                            if cid not in ids:
                                del d[cid]
                yield schemas, channels, batch
            elif op == OP_MESSAGE:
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
