"""Vectorised decoding of ROS 2 CDR messages with a fixed layout after their strings.

A ROS 2 message on the wire is XCDR1: a 4-byte encapsulation header (``00 01`` little endian,
``00 00`` big endian), then the fields in order, each primitive aligned to its own size
relative to the end of that header; a string is a uint32 length (with the terminating NUL)
and its bytes.  The messages insproc reads (``sensor_msgs/msg/Imu``, ``NavSatFix``,
``MagneticField``, ``geometry_msgs/msg/Vector3Stamped``,
``geometry_msgs/msg/TwistWithCovarianceStamped``, ``nav_msgs/msg/Odometry``)
are a ``std_msgs/Header`` (stamp sec int32, nanosec uint32, frame_id string), perhaps another
string, and then fixed-size fields.  So the messages of one channel are decoded all at once:
the position of every field is computed per message with integer array arithmetic, and the
float64 blocks are gathered with one fancy index each.  No Python loop runs per message.

A message too short for its layout, or whose strings run past its end, is marked invalid
(``ok`` is False) rather than raising: the caller counts and drops it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["LAYOUTS", "decode"]

#: message type -> fields after the header: ("string", name) | ("i8"|"u8"|"u16", name)
#: | ("f64", name, count)
LAYOUTS: dict[str, tuple[tuple, ...]] = {
    "sensor_msgs/msg/Imu": (
        ("f64", "orientation", 4), ("f64", "orientation_covariance", 9),
        ("f64", "angular_velocity", 3), ("f64", "angular_velocity_covariance", 9),
        ("f64", "linear_acceleration", 3), ("f64", "linear_acceleration_covariance", 9),
    ),
    "sensor_msgs/msg/NavSatFix": (
        ("i8", "status"), ("u16", "service"),
        ("f64", "llh", 3), ("f64", "position_covariance", 9), ("u8", "position_covariance_type"),
    ),
    "sensor_msgs/msg/MagneticField": (
        ("f64", "magnetic_field", 3), ("f64", "magnetic_field_covariance", 9),
    ),
    "geometry_msgs/msg/Vector3Stamped": (
        ("f64", "vector", 3),
    ),
    "geometry_msgs/msg/TwistWithCovarianceStamped": (
        ("f64", "twist", 6), ("f64", "twist_covariance", 36),
    ),
    "nav_msgs/msg/Odometry": (
        ("string", "child_frame_id"),
        ("f64", "pose", 7), ("f64", "pose_covariance", 36),
        ("f64", "twist", 6), ("f64", "twist_covariance", 36),
    ),
}

_SIZES = {"i8": 1, "u8": 1, "u16": 2, "u32": 4, "f64": 8}
_DTYPES = {"i8": "i1", "u8": "u1", "u16": "u2", "u32": "u4", "f64": "f8"}
#: longest string accepted in a header [bytes] (longer: a corrupt message)
MAX_STRING = 4096


def _align(pos: np.ndarray, base: np.ndarray, size: int) -> np.ndarray:
    return base + ((pos - base + (size - 1)) // size) * size


def _gather(data: np.ndarray, pos: np.ndarray, nbytes: int, ok: np.ndarray) -> np.ndarray:
    """(n, nbytes) uint8 starting at ``pos`` (rows not ``ok`` read from offset 0)."""
    p = np.where(ok, pos, 0)
    return data[p[:, None] + np.arange(nbytes)]


def _decode_endian(data, start, length, layout, little: bool):
    n = start.shape[0]
    end = start + length
    base = start + 4
    ok = length >= 4 + 12
    order = "<" if little else ">"
    out: dict[str, np.ndarray] = {}
    hdr = _gather(data, base, 12, ok)
    out["sec"] = hdr[:, 0:4].copy().view(order + "i4")[:, 0].astype(np.int64)
    out["nanosec"] = hdr[:, 4:8].copy().view(order + "u4")[:, 0].astype(np.int64)
    strings: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def string(pos, name):
        nonlocal ok
        pos = _align(pos, base, 4)
        ok &= pos + 4 <= end
        ln = _gather(data, pos, 4, ok).copy().view(order + "u4")[:, 0].astype(np.int64)
        ok &= (ln <= MAX_STRING) & (pos + 4 + ln <= end)
        strings[name] = (pos + 4, np.where(ok, ln, 0))
        return pos + 4 + np.where(ok, ln, 0)

    pos = string(base + 8, "frame_id")
    for item in layout:
        kind, name = item[0], item[1]
        if kind == "string":
            pos = string(pos, name)
            continue
        size = _SIZES[kind]
        count = item[2] if len(item) > 2 else 1
        pos = _align(pos, base, size)
        ok &= pos + size * count <= end
        raw = _gather(data, pos, size * count, ok).copy()
        values = raw.view(order + _DTYPES[kind])
        out[name] = values.astype(np.float64) if kind != "f64" else values.astype(np.float64, copy=False)
        if count == 1:
            out[name] = out[name][:, 0]
        pos = pos + size * count
    out["ok"] = ok
    out["_strings"] = strings  # type: ignore[assignment]
    return out, n


def _strings_into(target: np.ndarray, idx: np.ndarray, data: np.ndarray, spos: np.ndarray,
                  slen: np.ndarray, ok: np.ndarray) -> None:
    """Decode NUL-terminated strings, once per distinct value (frame ids repeat)."""
    for ln in np.unique(slen[ok]):
        rows = np.flatnonzero(ok & (slen == ln))
        width = max(int(ln) - 1, 0)
        if width == 0:
            continue
        block = data[spos[rows][:, None] + np.arange(width)]
        if np.all(block == block[0]):          # one frame id: the usual case
            target[idx[rows]] = bytes(block[0]).decode("utf-8", "replace")
            continue
        keys = np.ascontiguousarray(block).view(np.dtype((np.void, width)))[:, 0]
        uniq, inverse = np.unique(keys, return_inverse=True)
        texts = np.array([bytes(u).decode("utf-8", "replace") for u in uniq], dtype=object)
        target[idx[rows]] = texts[inverse.ravel()]


def decode(buf: bytes, start: np.ndarray, length: np.ndarray, msg_type: str) -> dict:
    """Decode the messages of one type located in ``buf``.

    Parameters
    ----------
    buf : bytes
        A decompressed chunk.
    start, length : (n,) int64
        Where each message's CDR data lies in ``buf``.
    msg_type : str
        A key of :data:`LAYOUTS`.

    Returns
    -------
    dict
        ``sec``, ``nanosec`` (int64), one float64 array per field ((n,) or (n, count)),
        ``frame_id`` and other strings as lists of str, and ``ok`` (bool): the message fits
        its layout and has a supported encapsulation (rows not ``ok`` hold garbage).
    """
    layout = LAYOUTS[msg_type]
    data = np.frombuffer(buf, dtype=np.uint8)
    start = np.asarray(start, dtype=np.int64)
    length = np.asarray(length, dtype=np.int64)
    n = start.shape[0]
    ok0 = length >= 4
    kind = _gather(data, start, 2, ok0)
    little = ok0 & (kind[:, 0] == 0) & (kind[:, 1] == 1)
    big = ok0 & (kind[:, 0] == 0) & (kind[:, 1] == 0)
    result: dict = {}
    parts = []
    for mask, is_little in ((little, True), (big, False)):
        if mask.any():
            idx = np.flatnonzero(mask)
            dec, _ = _decode_endian(data, start[idx], length[idx], layout, is_little)
            parts.append((idx, dec))
    # assemble (the common case: one part covering every row)
    ok = np.zeros(n, dtype=bool)
    names = ["sec", "nanosec"] + [it[1] for it in layout if it[0] != "string"]
    for name in names:
        shape = (n,) if name in ("sec", "nanosec") else None
        result[name] = None if shape is None else np.zeros(n, dtype=np.int64)
    string_names = ["frame_id"] + [it[1] for it in layout if it[0] == "string"]
    strings = {name: np.full(n, "", dtype=object) for name in string_names}
    for idx, dec in parts:
        ok[idx] = dec["ok"]
        for name in names:
            v = dec[name]
            if result[name] is None:
                result[name] = np.full((n,) + v.shape[1:], np.nan)
            result[name][idx] = v
        for name, (spos, slen) in dec["_strings"].items():
            _strings_into(strings[name], idx, data, spos, slen, dec["ok"])
    for name in names:
        if result[name] is None:
            item = next((it for it in layout if it[1] == name), None)
            count = item[2] if item is not None and len(item) > 2 else 1
            result[name] = np.full((n, count) if count > 1 else (n,), np.nan)
    result.update(strings)
    result["ok"] = ok
    return result
