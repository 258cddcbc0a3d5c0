"""Sensor logs from ROS bags: ROS 1 ``.bag`` files and ROS 2 bags (``.db3`` files, bag folders).

The bags are read with the ``rosbags`` library (pure Python): :class:`rosbags.rosbag1.Reader`
for ROS 1 (version 2.0, uncompressed, bz2 or lz4 chunks) and :class:`rosbags.rosbag2.Reader`
for ROS 2 (a folder with ``metadata.yaml`` and its sqlite3 or mcap storage files, with or
without zstd compression; or a bare ``.db3`` storage file).  The messages are then decoded by
the same code as an MCAP's (:class:`insproc.io.mcap_input.MessageStreams`): the same
message types, topic selection, time source, frame conversions, covariance rules, drop counts
and mounting rules (see :mod:`insproc.io.mcap_input`), so that a bag and the MCAP made from
it give the same containers, bit for bit.

- a ROS 2 message is CDR, as in an MCAP, and is decoded as it is;
- a ROS 1 message (little endian, unaligned, a ``seq`` in its header, strings without their
  NUL) is decoded by :mod:`insproc.io.ros1` to the same fields.  A ROS 1 connection whose
  MD5 sum is not that of the standard (Noetic) type is refused: its layout is not the one
  insproc reads.

The bag is streamed in time order; messages are collected per input into buffers of at most
:data:`BATCH_MESSAGES` messages, each decoded at once.  Memory grows with the decoded
samples, not with the bag; the ROS 1 reader of ``rosbags`` keeps the bag's message index
(a few tens of bytes per message).  A bag that cannot be read (not a bag, truncated, not
indexed, a damaged chunk or database) is one :class:`~insproc.errors.DataError`.

Compressed data inflate to bounded sizes (:mod:`insproc.io.limits`): a ROS 1 bz2 or lz4
chunk, a ROS 2 storage file compressed per file (checked as a stream before rosbags inflates
it to a temporary file), and each zstd message of a ROS 2 bag compressed per message
(inflated here, in pieces, in place of rosbags' unbounded decompression; the refusal names
the topic).
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

import numpy as np

from insproc.errors import DataError
from insproc.io.limits import check_file
from insproc.io.mcap_input import (McapLog, McapOptions, MessageStreams, _pick_topics,
                                   _tf_channels)
from insproc.io.mcap_stream import Channel, Schema
from insproc.io.tf import decode_tf_cdr, decode_tf_ros1

__all__ = ["is_rosbag", "bag_target", "checksum_file", "read_rosbag", "BATCH_MESSAGES"]

ROS1_MAGIC = b"#ROSBAG V"
SQLITE_MAGIC = b"SQLite format 3\x00"
#: messages of one input decoded at once
BATCH_MESSAGES = 4096
#: bytes of one input's buffer decoded at once
BATCH_BYTES = 1 << 23
#: zero bytes after a batch (the decoder reads fixed-size blocks of invalid rows at offset 0)
_PAD = bytes(512)
#: most bytes a zstd message is inflated by at once
_PIECE = 1 << 18


def _head(path, n: int = 16) -> bytes | None:
    """The first bytes of a regular file (None otherwise: a FIFO is never opened)."""
    if not os.path.isfile(path):
        return None
    try:
        with open(path, "rb") as fh:
            return fh.read(n)
    except OSError:
        return None


def _is_bag_metadata(path: Path) -> bool:
    if path.name != "metadata.yaml" or not path.is_file():
        return False
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return "rosbag2_bagfile_information" in fh.read(4096)
    except OSError:
        return False


def bag_target(path: str | os.PathLike[str]) -> tuple[str, Path] | None:
    """What to open for a bag path: ``("ros1", file)``, ``("ros2", folder or storage file)``,
    or None when the path is not a bag.

    A ``metadata.yaml`` stands for its folder; a folder without one for its only ``.db3``
    file; a ``.db3`` file for its folder when that folder's ``metadata.yaml`` names it alone
    (so that the folder's compression settings apply).  A file that cannot be opened, or
    that does not start as a bag should, is taken by its suffix (``.bag``, ``.db3``), so that
    reading it says what is wrong.
    """
    if str(path) == "-":
        return None
    p = Path(path)
    if p.is_dir():
        if (p / "metadata.yaml").is_file():
            return "ros2", p
        db3 = sorted(p.glob("*.db3"))
        return ("ros2", db3[0]) if len(db3) == 1 else None
    if _is_bag_metadata(p):
        return "ros2", p.parent
    head = _head(p)
    if head is not None and head.startswith(ROS1_MAGIC):
        return "ros1", p
    if head is not None and head.startswith(SQLITE_MAGIC):
        files = _metadata_files(p.parent) if (p.parent / "metadata.yaml").is_file() else None
        if files == [p.name]:
            return "ros2", p.parent
        return "ros2", p
    suffix = p.suffix.lower()         # unreadable, or damaged at its start
    return ("ros1", p) if suffix == ".bag" else ("ros2", p) if suffix == ".db3" else None


def is_rosbag(path: str | os.PathLike[str]) -> bool:
    """True for a ROS 1 bag, a ROS 2 bag folder, its ``metadata.yaml`` or a ``.db3`` file."""
    return bag_target(path) is not None


def _metadata_files(folder: Path) -> list[str] | None:
    """The storage files a ROS 2 bag's ``metadata.yaml`` lists (None: unreadable)."""
    import yaml

    try:
        meta = yaml.safe_load((folder / "metadata.yaml").read_text(encoding="utf-8"))
        files = meta["rosbag2_bagfile_information"]["relative_file_paths"]
        return [Path(str(f)).name for f in files]
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return None


def checksum_file(path: str | os.PathLike[str]) -> Path:
    """The file that stands for a log in a run record (its SHA-256): the path itself, or for
    a ROS 2 bag folder its one storage file (``metadata.yaml`` when it has several)."""
    p = Path(path)
    if not p.is_dir():
        return p
    files = _metadata_files(p) if (p / "metadata.yaml").is_file() else None
    if files is not None and len(files) == 1 and (p / files[0]).is_file():
        return p / files[0]
    if (p / "metadata.yaml").is_file():
        return p / "metadata.yaml"
    target = bag_target(p)
    return target[1] if target is not None else p


# --------------------------------------------------------------------------------------------
# reading


class _Batch:
    """One input's messages, collected until they are decoded."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.start: list[int] = []
        self.length: list[int] = []
        self.log_time: list[int] = []

    def add(self, data: bytes | memoryview, log_time: int) -> None:
        self.start.append(len(self.buf))
        self.length.append(len(data))
        self.log_time.append(log_time)
        self.buf += data

    def full(self) -> bool:
        return len(self.start) >= BATCH_MESSAGES or len(self.buf) >= BATCH_BYTES


def _open(kind: str, target: Path, src: str):
    """An open rosbags reader (DataError when the bag cannot be opened)."""
    if not target.exists():
        raise DataError("cannot open: no such file or folder", src)
    if not target.is_dir():
        check_file(target, "ROS bag")          # a FIFO or a device is never opened
    try:
        if kind == "ros1":
            reader = _bounded_ros1_reader(target)
        elif target.is_dir():
            from rosbags.rosbag2 import Reader

            _check_compressed_files(target, src)
            reader = Reader(target)
            reader.open()
            try:
                _bound_message_compression(reader, target, src)
            except BaseException:
                with contextlib.suppress(Exception):
                    reader.close()
                raise
            return reader
        else:
            from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

            reader = Sqlite3Reader(target)      # any name, not only .db3
        reader.open()
    except DataError:
        raise
    except MemoryError:
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags, sqlite and yaml report damage in many ways
        what = "a ROS 1 bag" if kind == "ros1" else "a ROS 2 bag"
        hint = ("a bag that was not closed can be repaired with `rosbag reindex`"
                if kind == "ros1" and "index" in str(exc).lower() else None)
        raise DataError(f"cannot read as {what}: {_reason(exc)}", src, hint=hint) from None
    return reader


def _compression(folder: Path) -> tuple[str, list[str]] | None:
    """(compression mode in lower case, "" for none; storage files) of a ROS 2 bag folder's
    ``metadata.yaml`` (None: unreadable)."""
    import yaml

    try:
        meta = yaml.safe_load((folder / "metadata.yaml").read_text(encoding="utf-8"))
        info = meta["rosbag2_bagfile_information"]
        mode = str(info.get("compression_mode") or "").lower()
        files = [str(f) for f in info.get("relative_file_paths") or []]
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
        return None
    return mode, files


def _check_compressed_files(folder: Path, src: str) -> None:
    """A ROS 2 bag compressed per file (zstd) is inflated to a temporary file when opened:
    each storage file is first decompressed as a stream, without keeping it, and refused when
    it gives more than :func:`insproc.io.limits.allowance` of its size on disk."""
    found = _compression(folder)
    if found is None:
        return                                   # the reader says what is wrong
    mode, files = found
    if mode != "file":
        return
    import zstandard

    from insproc.io.limits import allowance, on_disk_bytes

    for name in files:
        path = folder / name
        if not path.exists():
            continue
        stored = on_disk_bytes(check_file(path, "ROS 2 storage file"))
        limit, total = allowance(stored), 0
        try:
            with open(path, "rb") as fh, \
                    zstandard.ZstdDecompressor().stream_reader(fh, read_across_frames=True) as z:
                while piece := z.read(1 << 22):
                    total += len(piece)
                    if total > limit:
                        raise DataError(f"{name} inflates to more than {limit} bytes (200 x "
                                        f"its {stored} bytes on disk, or input.max_bytes)",
                                        src, hint="is it a compression bomb?")
        except zstandard.ZstdError as exc:
            raise DataError(f"{name} cannot be decompressed ({exc})", src) from None


class _InflatingStorage:
    """A ROS 2 storage reader whose messages come out inflated by ``inflate(data, topic)``."""

    def __init__(self, storage, inflate) -> None:
        self._storage, self._inflate = storage, inflate

    def __getattr__(self, name: str):
        return getattr(self._storage, name)

    def messages(self, connections, start=None, stop=None):
        inflate = self._inflate
        for conn, log_time, data in self._storage.messages(connections, start, stop):
            yield conn, log_time, inflate(data, conn.topic)


def _zstd_inflater(src: str, stored: int):
    """``inflate(data, topic)``: the bytes of one zstd-compressed message (one or more
    frames), at most ``min(MAX_CHUNK_BYTES, allowance(compressed bytes))`` of them, and at
    most ``allowance(stored)`` for all the messages together (else a DataError).

    A message is inflated in pieces of at most ``_PIECE`` bytes; the pieces of one that
    grows beyond ``_PIECE`` are only counted, not kept, and the message inflated again once
    it is known to be within its limit, so that a bomb costs ``_PIECE`` bytes, not its limit.
    """
    if sys.version_info >= (3, 14):
        from compression import zstd
    else:
        from backports import zstd

    from insproc.io.limits import FLOOR_BYTES, RATIO, allowance
    from insproc.io.mcap_stream import MAX_CHUNK_BYTES

    total_limit = allowance(stored)
    total = 0

    def over_total() -> DataError:
        return DataError(f"the zstd messages inflate to more than {total_limit} bytes ({RATIO} "
                         f"x the {stored} bytes of the bag's storage files on disk, or "
                         "input.max_bytes)", src, hint="is it a compression bomb?")

    def frames(data: bytes, cap: int, keep: int, topic: str) -> tuple[int, list[bytes] | None]:
        """(bytes, pieces) of the message; pieces None once more than ``keep`` bytes."""
        pieces: list[bytes] | None = []
        size, rest = 0, data
        while True:                              # each frame, in pieces of _PIECE bytes
            decomp = zstd.ZstdDecompressor()
            piece = decomp.decompress(rest, max_length=min(_PIECE, cap - size + 1))
            while True:
                size += len(piece)
                if size > cap:
                    raise DataError(f"topic {topic}: a zstd message of {len(data)} bytes "
                                    f"inflates to more than {cap} bytes (the limit of a "
                                    "message)", src, hint="is it a compression bomb?")
                if size > keep:
                    pieces = None
                elif pieces is not None:
                    pieces.append(piece)
                if decomp.eof or decomp.needs_input:
                    break
                piece = decomp.decompress(b"", max_length=min(_PIECE, cap - size + 1))
            if not decomp.eof:
                raise DataError(f"topic {topic}: a zstd message is truncated", src)
            rest = decomp.unused_data
            if not rest:
                return size, pieces

    Decompressor, ZstdError = zstd.ZstdDecompressor, zstd.ZstdError
    small = min(_PIECE, MAX_CHUNK_BYTES, FLOOR_BYTES, total_limit)   # within any message's cap

    def inflate(data: bytes, topic: str) -> bytes:
        nonlocal total
        decomp = Decompressor()                  # most messages: one small frame, at once
        try:
            out = decomp.decompress(data, small)
        except ZstdError:
            out = None
        if out is not None and decomp.eof and not decomp.unused_data:
            total += len(out)
            if total > total_limit:
                raise over_total()
            return out
        cap = min(MAX_CHUNK_BYTES, allowance(len(data)))
        try:
            size, pieces = frames(data, cap, _PIECE, topic)
            if pieces is None:                   # within its limit: inflate it to keep it
                size, pieces = frames(data, cap, cap, topic)
        except zstd.ZstdError as exc:
            raise DataError(f"topic {topic}: a zstd message cannot be decompressed ({exc})",
                            src) from None
        total += size
        if total > total_limit:
            raise over_total()
        assert pieces is not None
        return pieces[0] if len(pieces) == 1 else b"".join(pieces)

    return inflate


def _bound_message_compression(reader, folder: Path, src: str) -> None:
    """A ROS 2 bag compressed per message (zstd) would have each message inflated by
    rosbags without a bound: the open reader's storages are wrapped so that each message is
    inflated here instead, under the limits of :func:`_zstd_inflater` (in the same pass,
    not in a check before it), and rosbags is told the messages are no longer compressed."""
    inner = getattr(reader, "storage", None)
    meta = getattr(inner, "metadata", None)
    found = _compression(folder)
    said = getattr(meta, "compression_mode", None)
    if said != "message" and (found is None or found[0] != "message"):
        return
    storages = getattr(inner, "storages", None)
    if said != "message" or not isinstance(storages, list) or not hasattr(meta, "_replace"):
        raise DataError("a bag compressed per message cannot be read with bounded memory by "
                        "this version of rosbags", src,
                        hint="decompress it with `ros2 bag convert`, or install rosbags 0.11")
    from insproc.io.limits import on_disk_bytes

    names = _metadata_files(folder) or []
    stored = sum(on_disk_bytes(os.stat(folder / n)) for n in names if (folder / n).is_file())
    inflate = _zstd_inflater(src, stored)
    inner.storages = [_InflatingStorage(s, inflate) for s in storages]
    inner.metadata = meta._replace(compression_mode=None)


def _bounded_ros1_reader(target: Path):
    """A ROS 1 bag reader whose bz2 and lz4 chunks inflate to at most
    ``min(MAX_CHUNK_BYTES, allowance(compressed bytes))`` (else the bag is damaged)."""
    import bz2

    import lz4.frame
    from rosbags.rosbag1 import Reader
    from rosbags.rosbag1.reader import ReaderError, decompressors

    from insproc.io.limits import allowance
    from insproc.io.mcap_stream import MAX_CHUNK_BYTES

    def bounded(codec: str, datasize: int):
        cap = min(MAX_CHUNK_BYTES, allowance(datasize))

        def decompress(data: bytes) -> bytes:
            if codec == "bz2":
                out = bz2.BZ2Decompressor().decompress(data, max_length=cap + 1)
            else:
                out = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=cap + 1)
            if len(out) > cap:
                raise ReaderError(f"a {codec} chunk inflates to more than {cap} bytes (the "
                                  f"limit for {datasize} compressed bytes)")
            return out
        return decompress

    class BoundedReader(Reader):
        def read_chunk(self):
            chunk = super().read_chunk()
            for codec in ("bz2", "lz4"):
                if chunk.decompressor is decompressors.get(codec):
                    return chunk._replace(decompressor=bounded(codec, chunk.datasize))
            return chunk

    return BoundedReader(target)


def _reason(exc: BaseException) -> str:
    text = " ".join(str(exc).split()).rstrip(".") or type(exc).__name__
    return text[:300]


def _channels(connections, ros1: bool) -> tuple[dict, dict, dict]:
    """MCAP-like schemas and channels (one per topic and type) for the bag's connections, and
    connection id -> channel id."""
    schemas: dict[int, Schema] = {}
    by_type: dict[str, int] = {}
    channels: dict[int, Channel] = {}
    by_topic: dict[tuple[str, str], int] = {}
    of_conn: dict[int, int] = {}
    for c in connections:
        sid = by_type.get(c.msgtype)
        if sid is None:
            sid = by_type[c.msgtype] = len(by_type) + 1
            schemas[sid] = Schema(sid, c.msgtype, "ros1msg" if ros1 else "ros2msg", b"")
        key = (c.topic, c.msgtype)
        cid = by_topic.get(key)
        if cid is None:
            cid = by_topic[key] = len(by_topic) + 1
            # a ROS 1 message is a ROS type like a CDR one (the decoder follows the bag kind)
            fmt = "cdr" if ros1 else getattr(c.ext, "serialization_format", "cdr")
            channels[cid] = Channel(cid, sid, c.topic, fmt, {})
        of_conn[c.id] = cid
    return schemas, channels, of_conn


#: ROS 1 types known under another name with the same definition (and MD5 sum)
_ROS1_ALIASES = {"tf/msg/tfMessage": "tf2_msgs/msg/TFMessage"}
#: ROS 1 definitions that the Noetic type store of rosbags lacks
_ROS1_EXTRA = {"tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms"}


def _check_ros1_definitions(src: str, connections, of_conn: dict, wanted: set) -> None:
    """The wanted ROS 1 connections carry the standard definitions (MD5 sums) of their types."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)           # a fresh store: registering is local
    for name, text in _ROS1_EXTRA.items():
        store.register(get_types_from_msg(text, name))
    for c in connections:
        if of_conn[c.id] not in wanted or not c.digest:
            continue
        try:
            _msgdef, md5 = store.generate_msgdef(_ROS1_ALIASES.get(c.msgtype, c.msgtype))
        except Exception:  # noqa: BLE001 - a type the store does not know
            raise DataError(f"topic {c.topic}: message type {c.msgtype} is unknown", src) from None
        if c.digest != md5:
            raise DataError(f"topic {c.topic}: {c.msgtype} has the MD5 sum {c.digest}, not the "
                            f"standard {md5}", src,
                            hint="the topic holds another message definition under that name")


def read_rosbag(path: str | os.PathLike[str], options: McapOptions | None = None) -> McapLog:
    """Read the IMU, GNSS, magnetometer and odometry messages (and transforms) of a ROS bag.

    Parameters
    ----------
    path : str or path-like
        A ROS 1 ``.bag``, a ROS 2 bag folder (or its ``metadata.yaml``), or a ``.db3`` file.
    options : McapOptions, optional
        As for :func:`insproc.io.mcap_input.read_mcap`; ``time="log"`` takes the bag's
        receive time stamps.

    Returns
    -------
    McapLog
        As :func:`~insproc.io.mcap_input.read_mcap` returns it.

    Raises
    ------
    DataError
        Not a bag, a bag that cannot be read (truncated, not indexed, damaged), a message
        type of unexpected definition, and the topic errors of ``read_mcap``.
    """
    opts = options or McapOptions()
    src = os.fspath(path)
    found = bag_target(path)
    if found is None:
        raise DataError("not a ROS bag (a ROS 1 .bag, a ROS 2 bag folder or .db3 file)", src)
    kind, target = found
    ros1 = kind == "ros1"
    reader = _open(kind, target, src)
    try:
        connections = list(reader.connections)
        schemas, channels, of_conn = _channels(connections, ros1)
        chosen = _pick_topics(src, schemas, channels, opts)
        tf = _tf_channels(schemas, channels) if opts.use_tf else {}
        all_topics = {c.topic: schemas[c.schema_id].name for c in channels.values()}
        input_of = {cid: (name, mtype) for name, (cid, mtype) in chosen.items()}
        wanted = set(input_of) | set(tf)
        if ros1:
            _check_ros1_definitions(src, connections, of_conn, wanted)
        decode_tf = decode_tf_ros1 if ros1 else decode_tf_cdr
        encoding = "ros1" if ros1 else "cdr"
        streams = MessageStreams(src, opts)
        batches: dict[int, _Batch] = {}

        def flush(cid: int) -> None:
            b = batches.pop(cid, None)
            if b is None or not b.start:
                return
            name, mtype = input_of[cid]
            streams.add(name, channels[cid].topic, mtype, bytes(b.buf) + _PAD,
                        np.array(b.start, dtype=np.int64), np.array(b.length, dtype=np.int64),
                        np.array(b.log_time, dtype=np.uint64), encoding)

        conns = [c for c in connections if of_conn[c.id] in wanted]
        messages = iter(reader.messages(connections=conns)) if conns else iter(())
        while True:
            try:
                conn, log_time, raw = next(messages)
            except StopIteration:
                break
            except DataError:
                raise
            except MemoryError:
                raise
            except Exception as exc:  # noqa: BLE001 - damage inside the bag, however reported
                raise DataError(f"the bag cannot be read to its end: {_reason(exc)}", src,
                                hint="`rosbag reindex` rescues the messages of a damaged ROS 1 "
                                     "bag before the damage" if ros1 else None) from None
            cid = of_conn[conn.id]
            if cid in tf:
                try:
                    rows = decode_tf(raw)
                except (ValueError, UnicodeDecodeError):
                    rows = None
                streams.tf.add_message(conn.topic, rows)
                continue
            b = batches.get(cid)
            if b is None:
                b = batches[cid] = _Batch()
            b.add(raw, int(log_time))
            if b.full():
                flush(cid)
        for cid in list(batches):
            flush(cid)
    finally:
        try:
            reader.close()
        except Exception:  # noqa: BLE001, S110 - closing a damaged bag: the first error counts
            pass
    return streams.finish(set(chosen), all_topics)
