"""Build small ROS 2 MCAP logs for the tests: CDR messages packed by hand with struct.

The encoder is written from the ROS 2 message definitions and the XCDR1 rules (primitives
aligned to their size relative to the end of the 4-byte encapsulation header), independently
of insproc's decoder.
"""

from __future__ import annotations

import struct
from pathlib import Path

LE = b"\x00\x01\x00\x00"
BE = b"\x00\x00\x00\x00"


class Cdr:
    """An XCDR1 payload under construction."""

    def __init__(self, little: bool = True) -> None:
        self.o = "<" if little else ">"
        self.b = bytearray()

    def align(self, n: int) -> "Cdr":
        self.b += b"\0" * ((-len(self.b)) % n)
        return self

    def put(self, fmt: str, *values) -> "Cdr":
        size = struct.calcsize("<" + fmt.lstrip("0123456789"))
        self.align(size)
        self.b += struct.pack(self.o + fmt, *values)
        return self

    def string(self, s: str) -> "Cdr":
        data = s.encode() + b"\0"
        self.put("I", len(data))
        self.b += data
        return self

    def header(self, t: float, frame: str) -> "Cdr":
        sec = int(t // 1)
        nsec = int(round((t - sec) * 1e9))
        return self.put("i", sec).put("I", nsec).string(frame)

    def bytes(self) -> bytes:
        return (LE if self.o == "<" else BE) + bytes(self.b)


def imu_msg(t, gyro, accel, frame="imu_link", gyro_var=0.0004, accel_var=0.0096, little=True,
            orientation=None, orientation_cov=None):
    """A sensor_msgs/msg/Imu; ``orientation`` (x, y, z, w) with ``orientation_cov`` (9
    values; default all zero: unknown), or none (covariance -1 first)."""
    c = Cdr(little).header(t, frame)
    if orientation is None:
        c.put("4d", 0.0, 0.0, 0.0, 1.0).put("9d", -1.0, *[0.0] * 8)
    else:
        c.put("4d", *orientation).put("9d", *(orientation_cov or [0.0] * 9))
    c.put("3d", *gyro).put("9d", gyro_var, 0, 0, 0, gyro_var, 0, 0, 0, gyro_var)
    c.put("3d", *accel).put("9d", accel_var, 0, 0, 0, accel_var, 0, 0, 0, accel_var)
    return c.bytes()


def navsat_msg(t, lat, lon, alt, cov=(0.81, 0, 0, 0, 0.81, 0, 0, 0, 3.24), cov_type=1,
               status=0, frame="gps"):
    c = Cdr().header(t, frame)
    c.put("b", status).put("H", 1)
    c.put("3d", lat, lon, alt).put("9d", *cov).put("B", cov_type)
    return c.bytes()


def twist_msg(t, v_enu, var=(0.01, 0.01, 0.04), frame="gps"):
    c = Cdr().header(t, frame)
    cov = [0.0] * 36
    cov[0], cov[7], cov[14] = var
    c.put("6d", *v_enu, 0.0, 0.0, 0.0).put("36d", *cov)
    return c.bytes()


def mag_msg(t, m_tesla, frame="imu_link"):
    return Cdr().header(t, frame).put("3d", *m_tesla).put("9d", *[0.0] * 9).bytes()


def vector3_msg(t, v, frame="imu_link"):
    """A geometry_msgs/msg/Vector3Stamped (the imu_tools magnetometer, in any unit)."""
    return Cdr().header(t, frame).put("3d", *v).bytes()


def odom_msg(t, v_flu, w_flu=(0.0, 0.0, 0.0), var=0.001, frame="odom", child="base_link"):
    c = Cdr().header(t, frame).string(child)
    c.put("7d", 0, 0, 0, 0, 0, 0, 1).put("36d", *[0.0] * 36)
    cov = [0.0] * 36
    cov[0] = cov[7] = cov[14] = var
    c.put("6d", *v_flu, *w_flu).put("36d", *cov)
    return c.bytes()


def write_log(path: Path, channels: dict, *, compression: str = "zstd", chunked: bool = True,
              chunk_size: int = 4096, log_delay_ns: int = 0) -> Path:
    """Write an MCAP: ``channels = {topic: (type, [(t, data), ...], encoding)}``.

    Messages go in time order across channels; the log time is the stamp plus
    ``log_delay_ns``.
    """
    from mcap.writer import CompressionType, Writer

    comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE}[compression]
    events = []
    with open(path, "wb") as fh:
        w = Writer(fh, compression=comp, use_chunking=chunked, chunk_size=chunk_size)
        w.start(profile="ros2", library="tests")
        for topic, spec in channels.items():
            msg_type, messages = spec[0], spec[1]
            enc = spec[2] if len(spec) > 2 else "cdr"
            sid = w.register_schema(name=msg_type,
                                    encoding="jsonschema" if enc == "json" else "ros2msg",
                                    data=b"")
            cid = w.register_channel(topic=topic, message_encoding=enc, schema_id=sid)
            events += [(t, cid, data) for t, data in messages]
        events.sort(key=lambda e: e[0])
        for k, (t, cid, data) in enumerate(events):
            lt = int(round(t * 1e9)) + log_delay_ns
            w.add_message(cid, log_time=lt, publish_time=lt, data=data, sequence=k)
        w.finish()
    return path
