"""ROS bags for the tests, written with rosbags' writers from the messages of an MCAP.

The MCAP is read with the ``mcap`` library (not insproc's reader); ROS 2 bags receive the CDR
messages as they are, ROS 1 bags the messages converted by rosbags (``cdr_to_ros1``, which
adds the header's ``seq``).  Transforms are serialised by rosbags as well, so these helpers
share no code with insproc's decoders.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: a ROS 1 payload that is no message of any type insproc reads
NOT_A_MESSAGE = b"\x01\x02\x03"


def stores():
    """rosbags' ROS 1 (Noetic, with tf2_msgs/TFMessage added) and ROS 2 (Humble) type stores."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ros1 = get_typestore(Stores.ROS1_NOETIC)
    ros1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms",
                                     "tf2_msgs/msg/TFMessage"))
    return ros1, get_typestore(Stores.ROS2_HUMBLE)


def mcap_messages(path: Path) -> list[tuple[str, str, int, bytes]]:
    """(topic, type, log time [ns], data) of every message of an MCAP, in log-time order."""
    from mcap.reader import make_reader

    out = []
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages(log_time_order=True):
            out.append((channel.topic, schema.name, message.log_time, bytes(message.data)))
    return out


def write_ros2_bag(folder: Path, messages, storage: str = "sqlite3",
                   compression: str | None = None) -> Path:
    """A ROS 2 bag folder (metadata.yaml + one storage file) of CDR messages; ``compression``
    "message" or "file" compresses them with zstd (each message, or the storage file)."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    _, ros2 = stores()
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    w = Writer(folder, version=9, storage_plugin=plugin)
    if compression is not None:
        w.set_compression({"message": CompressionMode.MESSAGE,
                           "file": CompressionMode.FILE}[compression], CompressionFormat.ZSTD)
    with w:
        conns = {}
        for topic, mtype, t, data in messages:
            c = conns.get(topic)
            if c is None:
                c = conns[topic] = w.add_connection(topic, mtype, typestore=ros2)
            w.write(c, t, data)
    return folder


def zstd_frame_of_repeated_byte(size: int, byte: int = 0x41) -> bytes:
    """One zstd frame (no content size in its header) of ``size`` copies of ``byte``,
    compressed as a stream of 1 MiB pieces: a few kB, whatever ``size``."""
    import zstandard

    comp = zstandard.ZstdCompressor(level=3).compressobj()
    piece = bytes([byte]) * (1 << 20)
    out = [comp.compress(piece) for _ in range(size >> 20)]
    out.append(comp.compress(piece[:size & ((1 << 20) - 1)]))
    out.append(comp.flush())
    return b"".join(out)


def replace_first_message(folder: Path, topic: str, data: bytes) -> None:
    """Put ``data`` in place of the stored bytes of the first message of ``topic`` in the
    sqlite3 storage file of a ROS 2 bag folder (with the sqlite3 module, not rosbags)."""
    import sqlite3

    (db3,) = folder.glob("*.db3")
    with sqlite3.connect(db3) as db:
        (row,) = db.execute("SELECT min(messages.id) FROM messages JOIN topics ON "
                            "messages.topic_id = topics.id WHERE topics.name = ?", (topic,))
        db.execute("UPDATE messages SET data = ? WHERE id = ?", (data, row[0]))
    db.close()


def write_ros1_bag(path: Path, messages, compression: str | None = None) -> Path:
    """A ROS 1 bag of the messages (CDR converted to ROS 1; one that cannot be converted, such
    as a message cut short, becomes :data:`NOT_A_MESSAGE`)."""
    from rosbags.rosbag1 import Writer

    ros1, ros2 = stores()
    w = Writer(path)
    if compression is not None:
        w.set_compression({"bz2": Writer.CompressionFormat.BZ2,
                           "lz4": Writer.CompressionFormat.LZ4}[compression])
    with w:
        conns = {}
        for topic, mtype, t, data in messages:
            c = conns.get(topic)
            if c is None:
                c = conns[topic] = w.add_connection(topic, mtype, typestore=ros1)
            try:
                raw = bytes(ros2.cdr_to_ros1(data, mtype))
            except Exception:  # noqa: BLE001 - a damaged message stays damaged
                raw = NOT_A_MESSAGE
            w.write(c, t, raw)
    return path


def tf_static_cdr(transforms, t: float = 0.0) -> bytes:
    """A CDR tf2_msgs/msg/TFMessage: ``transforms = [(parent, child, (x, y, z), (qx, qy, qz,
    qw)), ...]``, serialised by rosbags."""
    _, ros2 = stores()
    T = ros2.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    V3, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]
    Tr, TS = T["geometry_msgs/msg/Transform"], T["geometry_msgs/msg/TransformStamped"]
    sec = int(t // 1)
    stamp = Time(sec=sec, nanosec=int(round((t - sec) * 1e9)))
    msg = T["tf2_msgs/msg/TFMessage"](transforms=[
        TS(header=Header(stamp=stamp, frame_id=parent), child_frame_id=child,
           transform=Tr(translation=V3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                        rotation=Q(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))))
        for parent, child, p, q in transforms])
    return bytes(ros2.serialize_cdr(msg, "tf2_msgs/msg/TFMessage"))


def quat_xyzw_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """ROS quaternion (x, y, z, w) of the fixed-axis roll, pitch, yaw of tf
    (``R = Rz(yaw) Ry(pitch) Rx(roll)``), by scipy."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", [roll, pitch, yaw]).as_quat()


def quat_xyzw_from_matrix(C_child_parent: np.ndarray) -> np.ndarray:
    """ROS quaternion (x, y, z, w) of the child frame's axes in the parent frame, by scipy."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(C_child_parent).as_quat()
