"""Sensor logs from ROS and Foxglove messages -> insproc containers: MCAP files (ROS 2 cdr,
Foxglove json), ROS 1 ``.bag`` files and ROS 2 bags (``.db3`` files, bag folders).

Messages read, by input:

========== =============================================================================
imu        ``sensor_msgs/msg/Imu`` (ROS 2, cdr); ``insproc.ImuSample`` (json, insproc's own)
gnss       ``sensor_msgs/msg/NavSatFix`` (cdr), ``foxglove.LocationFix`` (json),
           ``insproc.GnssSolution`` (json); velocities from
           ``geometry_msgs/msg/TwistWithCovarianceStamped`` (cdr, ENU) on ``gnss.velocity_topic``
mag        ``sensor_msgs/msg/MagneticField`` (cdr), ``insproc.MagSample`` (json),
           ``geometry_msgs/msg/Vector3Stamped`` (cdr; the imu_tools convention, by type only
           on a topic whose name holds ``mag``): units from the magnitude (see below)
odometry   ``nav_msgs/msg/Odometry`` (cdr): the twist, in the child frame
mounting   ``tf2_msgs/msg/TFMessage`` (cdr) on ``/tf_static`` and ``/tf``,
           ``foxglove.FrameTransform(s)`` (json): see :mod:`insproc.io.tf`
========== =============================================================================

ROS bags are read by :mod:`insproc.io.rosbag_input` (with the ``rosbags`` library) into the
same decoder: a ROS 2 bag holds the same CDR messages, a ROS 1 message is converted to CDR
first.  Everything below holds for every kind of log.

Topics are given per input or found by message type: a type on exactly one topic is taken;
on several, the topic must be named; ``none`` skips an input.

Conventions converted (REP-103, REP-105, REP-145 -> the data contract):

- sensor time is ``header.stamp`` (``sec + nanosec 1e-9``) by default, or the log time (MCAP
  log time, bag receive time);
- IMU and magnetometer vectors are in the message's frame (``frame_id``); the sensor-to-body
  matrix ``C_s_b`` (FRD body) comes, in this order, from the config's ``axes``, from the log's
  static transform of that frame from the base frame (``base_link``; :mod:`insproc.io.tf`),
  or is ``FLU`` (the sensor frame taken as the vehicle's ROS body frame, forward-left-up).
  ``info["mounting"]`` says which, and why another one was not used.  Accelerations include
  gravity (REP-145: +9.8 up at rest), as the data contract's specific force does;
- the GNSS antenna lever arm comes from the log's static transforms (the antenna frame's
  origin in the IMU frame) when the config gives none (:attr:`McapLog.l_ba_b`);
- positions are WGS84 latitude, longitude, ellipsoidal altitude; position covariances are
  ENU, so ``sigma_n = sqrt(C[4])``, ``sigma_e = sqrt(C[0])``, ``sigma_d = sqrt(C[8])``;
  velocities ENU -> NED; odometry twists FLU -> FRD; magnetic fields are tesla;
- a ``sensor_msgs/Imu`` orientation (the driver's own filter; absent when
  ``orientation_covariance[0]`` is -1 or the quaternion is zero) is the sensor frame's in
  ENU: converted to the body frame's roll, pitch, yaw in NED (``C_b_n = C_enu_ned C_s_enu
  C_s_b^T``) as :attr:`ImuData.euler_reported`, its covariance (about the sensor axes,
  rotated to the body axes) as ``sigma_euler_reported``;
- a ``Vector3Stamped`` magnetometer carries no unit: it is taken from the median field
  magnitude (the Earth's field is 25-65 uT): tesla, microtesla, nanotesla, gauss (older
  drivers), or unit vectors (magnitude 1 within :data:`UNIT_VECTOR_TOLERANCE`), which are
  kept as directions (:attr:`MagData.direction_only`: a magnetic heading, no field test);
  ``info["mag"]["units"]`` says which, and why;
- a covariance whose first element is -1 is absent, an all-zero one unknown: sigma NaN, so
  that the config's default applies;
- NavSatFix status -1 (no fix) -> dropped; 0 -> fix 1 (single), 1 (SBAS) -> 2 (DGNSS),
  2 (GBAS) -> 4 (RTK).

Messages that cannot be used are counted and dropped, never raised on: NaN fields, all-zero
IMU samples or magnetic fields, a (0, 0) position, no fix, a message that does not fit its
layout, a ``frame_id`` other than the topic's first one, a repeated time stamp.  Messages are
sorted by time stamp (count ``reordered``).  The counts are in :attr:`McapLog.info`.

An MCAP file is read in one pass, one chunk at a time (:mod:`insproc.io.mcap_stream`); each
chunk's messages of a channel are decoded at once (:mod:`insproc.io.cdr`).
"""

from __future__ import annotations

import json
import logging
import os
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from insproc.errors import DataError
from insproc.io.cdr import decode
from insproc.io.mcap_stream import is_mcap as _is_mcap_file
from insproc.io.mcap_stream import iter_batches
from insproc.io.ros1 import decode as decode_ros1
from insproc.io.tf import FLU_TO_FRD, TF_TYPES, TfTree, decode_tf_cdr, decode_tf_json, rotation_angle
from insproc.timeseries import GnssData, ImuData, MagData, OdometryData

__all__ = ["McapOptions", "McapLog", "MessageStreams", "read_mcap", "read_log", "read_inputs",
           "mcap_readers", "mcap_options", "is_mcap", "is_mcap_file", "INPUT_TYPES",
           "FLU_TO_FRD", "reported_attitude", "vector_field_units"]

#: GNSS velocity messages match a fix within this time [s]
VELOCITY_MATCH_S = 0.005
#: a configured mounting that differs from the log's transform by more than this is reported
#: (as a warning) [rad]
MOUNTING_MISMATCH_RAD = np.radians(0.1)
#: lever arms that differ by more than this are reported [m]
LEVER_ARM_MISMATCH_M = 0.01
#: a Vector3Stamped field whose magnitudes lie within this of 1 is unit vectors [-]
UNIT_VECTOR_TOLERANCE = 0.02
#: units of a Vector3Stamped magnetometer: (name, factor to tesla); the Earth's field
#: (25-65 uT) with room for a disturbed or uncalibrated sensor: 10-200 uT in that unit
VECTOR_FIELD_UNITS = (("T", 1.0), ("uT", 1e-6), ("nT", 1e-9), ("gauss", 1e-4))
#: the field magnitudes [T] a magnetometer in a unit of VECTOR_FIELD_UNITS may show
VECTOR_FIELD_RANGE_T = (10e-6, 200e-6)
#: ENU -> NED (REP-103 world axes to the navigation frame)
C_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])

#: input -> message types (schema names) it is read from
INPUT_TYPES: dict[str, tuple[str, ...]] = {
    "imu": ("sensor_msgs/msg/Imu", "insproc.ImuSample"),
    "gnss": ("sensor_msgs/msg/NavSatFix", "foxglove.LocationFix", "insproc.GnssSolution"),
    "gnss_velocity": ("geometry_msgs/msg/TwistWithCovarianceStamped",),
    "mag": ("sensor_msgs/msg/MagneticField", "insproc.MagSample",
            "geometry_msgs/msg/Vector3Stamped"),
    "odometry": ("nav_msgs/msg/Odometry",),
}
#: the message type of a magnetometer without units (imu_tools: /imu/mag)
VECTOR_TYPE = "geometry_msgs/msg/Vector3Stamped"
_JSON_TYPES = {"foxglove.LocationFix", "insproc.ImuSample", "insproc.GnssSolution",
               "insproc.MagSample", "foxglove.FrameTransform", "foxglove.FrameTransforms"}


@dataclass(frozen=True)
class McapOptions:
    """What to read from a log and how.

    Attributes
    ----------
    topics : dict of input -> str or None
        ``imu``, ``gnss``, ``gnss_velocity``, ``mag``, ``odometry``: the topic; None = found
        by message type (absent when there is none); ``"none"`` = not read.
    required : tuple of str
        Inputs that must be found (a DataError otherwise).
    time : {"header", "log"}
        Sensor time from ``header.stamp`` or from the log time (MCAP log time, bag time).
    C_s_b_imu, C_s_b_mag : (3, 3) array or None
        Sensor-to-body (FRD) matrices of the IMU and magnetometer messages, as configured;
        None: from the log's static transforms (``use_tf``), else FLU.
    time_offset : float
        Added to every time [s].
    gnss_covariance : {"message", "ignore"}
        GNSS position and velocity sigmas from the message covariances, or none (NaN: the
        config's defaults apply).
    use_tf : bool
        Read the log's transforms for the mountings that are not configured.
    base_frame : str
        The vehicle frame of the transforms (REP-105 ``base_link``; forward-left-up).
    l_ba_b : (3,) array or None
        The antenna lever arm as configured (body FRD [m]; only compared with the log's);
        None: not configured, taken from the log's transforms when they give it.
    """

    topics: dict = field(default_factory=dict)
    required: tuple[str, ...] = ()
    time: str = "header"
    C_s_b_imu: Any = None
    C_s_b_mag: Any = None
    time_offset: float = 0.0
    gnss_covariance: str = "message"
    use_tf: bool = True
    base_frame: str = "base_link"
    l_ba_b: Any = None


@dataclass
class McapLog:
    """Containers read from a log (None where the log has no such input) and ``info``:
    per input the topic, message type, frame, messages read and dropped (by reason) and the
    median sigmas of the message covariances; ``info["mounting"]``: where the IMU and
    magnetometer axes and the antenna lever arm came from; ``info["tf"]``: the transforms.

    ``C_s_b_imu`` is the sensor-to-body matrix applied to the IMU messages (None for insproc's
    own tables, already in body axes); ``l_ba_b`` the antenna lever arm from the log's
    transforms (body FRD [m]; None when the config gives it or the log does not)."""

    imu: ImuData | None = None
    gnss: GnssData | None = None
    mag: MagData | None = None
    odometry: OdometryData | None = None
    info: dict = field(default_factory=dict)
    C_s_b_imu: np.ndarray | None = None
    l_ba_b: np.ndarray | None = None


def _sigma_from_cov(cov: np.ndarray, diag: tuple[int, int, int]) -> np.ndarray:
    """(n, 3) sigmas from (n, k) covariances: NaN where absent (-1) or unknown (all zero)."""
    cov = np.asarray(cov, dtype=float)
    absent = (cov[:, 0] == -1.0) | np.all(cov == 0.0, axis=1) | ~np.all(np.isfinite(cov), axis=1)
    var = cov[:, list(diag)]
    with np.errstate(invalid="ignore"):
        sig = np.sqrt(np.where(var >= 0.0, var, np.nan))
    sig[absent] = np.nan
    return sig


def _median_sigma(sig: np.ndarray) -> list | None:
    if sig.size == 0 or np.all(np.isnan(sig)):
        return None
    import warnings

    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)      # a column all NaN: NaN
        return [float(x) for x in np.nanmedian(sig, axis=0)]


class _Stream:
    """Decoded columns of one input, accumulated chunk by chunk."""

    def __init__(self, name: str, topic: str, msg_type: str) -> None:
        self.name, self.topic, self.type = name, topic, msg_type
        self.parts: list[dict[str, np.ndarray]] = []
        self.drops: Counter = Counter()
        self.frame: str | None = None
        self.read = 0
        self.reordered = 0

    def add(self, cols: dict[str, np.ndarray], keep: np.ndarray, frame: np.ndarray | None) -> None:
        self.read += keep.size
        if frame is not None and keep.any():
            if self.frame is None:
                self.frame = str(frame[np.flatnonzero(keep)[0]])
            other = keep & (frame != self.frame)
            self.drops["frame_id"] += int(other.sum())
            keep = keep & ~other
        self.parts.append({k: v[keep] for k, v in cols.items()})

    def columns(self) -> dict[str, np.ndarray] | None:
        if not self.parts:
            return None
        cols = {k: np.concatenate([p[k] for p in self.parts]) for k in self.parts[0]}
        if cols["time"].size == 0:
            return cols
        order = np.argsort(cols["time"], kind="stable")
        if np.any(np.diff(order) != 1):
            self.reordered = int(np.sum(np.diff(cols["time"]) < 0))
            cols = {k: v[order] for k, v in cols.items()}
        dup = np.concatenate([[False], np.diff(cols["time"]) <= 0])
        if dup.any():
            self.drops["repeated_time"] += int(dup.sum())
            cols = {k: v[~dup] for k, v in cols.items()}
        return cols

    def info(self) -> dict:
        kept = self.read - sum(self.drops.values())
        out = {"topic": self.topic, "type": self.type, "frame_id": self.frame,
               "messages": self.read, "used": kept,
               "dropped": {k: v for k, v in sorted(self.drops.items()) if v}}
        if self.reordered:
            out["reordered"] = self.reordered
        return out


def _json_rows(buf: bytes, start: np.ndarray, length: np.ndarray) -> tuple[list, np.ndarray]:
    rows, ok = [], np.ones(start.size, dtype=bool)
    for i, (s, n) in enumerate(zip(start.tolist(), length.tolist())):
        try:
            row = json.loads(bytes(buf[s:s + n]))
        except (ValueError, UnicodeDecodeError):
            row = None
        if not isinstance(row, dict):
            row = {}
            ok[i] = False
        rows.append(row)
    return rows, ok


def _stamp(d: dict) -> float:
    ts = d.get("timestamp") or {}
    return float(ts.get("sec", np.nan)) + 1e-9 * float(ts.get("nsec", 0))


def _num(v: Any) -> float:
    if v is None:
        return np.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError
    return float(v)


def _decode_input(name: str, msg_type: str, buf: bytes, start, length, log_time,
                  opts: McapOptions, stream: _Stream, encoding: str = "cdr") -> None:
    """Decode one channel's messages of one chunk into ``stream``'s columns (``encoding``
    ``cdr`` or ``ros1`` for the ROS types; json types by their name)."""
    n = start.size
    frame = None
    cols: dict[str, np.ndarray]
    if msg_type in _JSON_TYPES:
        rows, ok = _json_rows(buf, start, length)
        try:
            if msg_type == "foxglove.LocationFix":
                t = np.array([_stamp(r) for r in rows])
                cov = np.array([[_num(x) for x in (r.get("position_covariance") or [0.0] * 9)]
                                for r in rows]).reshape(n, 9)
                ctype = np.array([_num(r.get("position_covariance_type", 0)) for r in rows])
                cov[ctype == 0] = 0.0
                cols = {"time": t,
                        "lat": np.array([_num(r.get("latitude")) for r in rows]),
                        "lon": np.array([_num(r.get("longitude")) for r in rows]),
                        "height": np.array([_num(r.get("altitude")) for r in rows])}
                sig = _sigma_from_cov(cov, (4, 0, 8))
                cols.update({"sigma_n": sig[:, 0], "sigma_e": sig[:, 1], "sigma_d": sig[:, 2]})
                frame = np.array([str(r.get("frame_id", "")) for r in rows], dtype=object)
            else:
                keys = sorted({k for r in rows for k in r if k not in ("timestamp",)})
                cols = {k: np.array([_num(r.get(k)) for r in rows]) for k in keys}
                if "time" not in cols:
                    cols["time"] = np.array([_stamp(r) for r in rows])
        except (ValueError, TypeError):
            stream.read += n
            stream.drops["malformed"] += n
            return
    else:
        d = (decode(buf, start, length, msg_type) if encoding == "cdr"
             else decode_ros1(buf, start, length, msg_type))
        ok = d["ok"]
        frame = d["frame_id"]
        t = d["sec"] + 1e-9 * d["nanosec"]
        if msg_type == "sensor_msgs/msg/Imu":
            cols = {"time": t, "gyro": d["angular_velocity"], "accel": d["linear_acceleration"],
                    "sigma_gyro": _sigma_from_cov(d["angular_velocity_covariance"], (0, 4, 8)),
                    "sigma_accel": _sigma_from_cov(d["linear_acceleration_covariance"], (0, 4, 8))}
            q, q_cov = d["orientation"].copy(), d["orientation_covariance"].copy()
            absent = (q_cov[:, 0] == -1.0) | np.all(q == 0.0, axis=1) | \
                ~np.all(np.isfinite(q), axis=1)
            q[absent] = np.nan
            q_cov[absent] = -1.0
            cols.update(orientation=q, orientation_covariance=q_cov)
        elif msg_type == "sensor_msgs/msg/NavSatFix":
            cov = d["position_covariance"].copy()
            cov[d["position_covariance_type"] == 0] = 0.0
            sig = _sigma_from_cov(cov, (4, 0, 8))
            status = d["status"]
            cols = {"time": t, "lat": d["llh"][:, 0], "lon": d["llh"][:, 1],
                    "height": d["llh"][:, 2], "sigma_n": sig[:, 0], "sigma_e": sig[:, 1],
                    "sigma_d": sig[:, 2],
                    "fix": np.select([status < 0, status == 0, status == 1, status == 2],
                                     [0.0, 1.0, 2.0, 4.0], np.nan)}
        elif msg_type == "sensor_msgs/msg/MagneticField":
            cols = {"time": t, "m": d["magnetic_field"]}
        elif msg_type == "geometry_msgs/msg/Vector3Stamped":
            cols = {"time": t, "m": d["vector"]}
        elif msg_type == "geometry_msgs/msg/TwistWithCovarianceStamped":
            v = d["twist"][:, :3]
            sig = _sigma_from_cov(d["twist_covariance"], (7, 0, 14))
            cols = {"time": t, "vel_n": v[:, 1], "vel_e": v[:, 0], "vel_d": -v[:, 2],
                    "sigma_vn": sig[:, 0], "sigma_ve": sig[:, 1], "sigma_vd": sig[:, 2]}
        elif msg_type == "nav_msgs/msg/Odometry":
            tw = d["twist"]
            sig = _sigma_from_cov(d["twist_covariance"], (0, 7, 14))
            cols = {"time": t, "v": tw[:, :3] * [1.0, -1.0, -1.0],
                    "omega": tw[:, 3:] * [1.0, -1.0, -1.0], "sigma_v": sig}
        else:  # pragma: no cover - INPUT_TYPES and LAYOUTS agree
            raise AssertionError(msg_type)
    if opts.time == "log":
        cols["time"] = log_time.astype(np.float64) * 1e-9
    cols["time"] = cols["time"] + opts.time_offset
    stream.drops["malformed"] += int((~ok).sum())
    keep = ok.copy()
    finite_time = np.isfinite(cols["time"])
    stream.drops["nan"] += int((keep & ~finite_time).sum())
    keep &= finite_time
    bad = np.zeros(n, dtype=bool)
    zero = np.zeros(n, dtype=bool)
    if name == "imu":
        g, a = (cols["gyro"], cols["accel"]) if "gyro" in cols else _json_imu_vectors(cols)
        bad = ~(np.all(np.isfinite(g), axis=1) & np.all(np.isfinite(a), axis=1))
        zero = np.all(g == 0.0, axis=1) & np.all(a == 0.0, axis=1)
    elif name == "gnss":
        llh = np.column_stack([cols["lat"], cols["lon"], cols["height"]])
        bad = ~np.all(np.isfinite(llh), axis=1)
        zero = (cols["lat"] == 0.0) & (cols["lon"] == 0.0)
        if "fix" in cols and msg_type == "sensor_msgs/msg/NavSatFix":
            nofix = keep & (cols["fix"] == 0.0)
            stream.drops["no_fix"] += int(nofix.sum())
            keep &= ~nofix
    elif name == "gnss_velocity":
        bad = ~np.isfinite(np.column_stack([cols["vel_n"], cols["vel_e"], cols["vel_d"]])).all(1)
    elif name == "mag":
        m = cols["m"] if "m" in cols else np.column_stack([cols.get(f"mag_{a}", np.full(n, np.nan))
                                                           for a in "xyz"])
        bad = ~np.all(np.isfinite(m), axis=1)
        zero = np.all(m == 0.0, axis=1)
    elif name == "odometry":
        bad = ~np.all(np.isfinite(cols["v"]), axis=1)
    stream.drops["nan"] += int((keep & bad).sum())
    keep &= ~bad
    stream.drops["zero"] += int((keep & zero).sum())
    keep &= ~zero
    stream.add(cols, keep, frame)


def _json_imu_vectors(cols: dict) -> tuple[np.ndarray, np.ndarray]:
    n = cols["time"].size
    col = lambda k: cols.get(k, np.full(n, np.nan))  # noqa: E731
    if "gyro_x" in cols:
        g = np.column_stack([col(f"gyro_{a}") for a in "xyz"])
        a = np.column_stack([col(f"accel_{a}") for a in "xyz"])
    else:
        g = np.column_stack([col(f"dtheta_{a}") for a in "xyz"])
        a = np.column_stack([col(f"dvel_{a}") for a in "xyz"])
    return g, a


def _pick_topics(path: str, schemas: dict, channels: dict, opts: McapOptions) -> dict:
    """input -> (channel id, message type) for every input to read."""
    by_type: dict[str, list] = {}
    for c in channels.values():
        s = schemas.get(c.schema_id)
        if s is not None:
            by_type.setdefault(s.name, []).append(c)
    chosen = {}
    for name, types in INPUT_TYPES.items():
        topic = opts.topics.get(name)
        if topic == "none":
            continue
        if topic is not None:
            chans = [c for c in channels.values() if c.topic == topic]
            if not chans:
                continue          # may still come in a later chunk; checked at the end
            c = chans[0]
            s = schemas.get(c.schema_id)
            sname = s.name if s is not None else "(no schema)"
            if sname not in types:
                raise DataError(f"topic {topic} carries {sname}, not {' or '.join(types)}", path,
                                hint=f"set the {name.replace('_', ' ')} topic to one of type "
                                     f"{types[0]}")
            _check_encoding(path, c, sname)
            chosen[name] = (c.id, sname)
            continue
        if name == "gnss_velocity":
            continue      # only from a named topic (a twist may be anything)
        cands = [c for t in types for c in by_type.get(t, [])]
        if name == "mag":      # a Vector3Stamped may be anything: by type only on a mag topic
            vector = [c for c in cands if schemas[c.schema_id].name == VECTOR_TYPE]
            cands = [c for c in cands if c not in vector] or \
                [c for c in vector if "mag" in c.topic.lower()]
        own = [c for c in cands if schemas[c.schema_id].name.startswith("insproc.")]
        if len(own) == 1:         # insproc's own table, beside its LocationFix views
            cands = own
        if len(cands) == 1:
            c = cands[0]
            sname = schemas[c.schema_id].name
            _check_encoding(path, c, sname)
            chosen[name] = (c.id, sname)
        elif len(cands) > 1:
            raise DataError(f"several {name} topics: {', '.join(sorted(c.topic for c in cands))}",
                            path, hint=f"name one in the config ({_TOPIC_KEYS[name]})")
    return chosen


_TOPIC_KEYS = {"imu": "imu.topic", "gnss": "gnss.topic", "gnss_velocity": "gnss.velocity_topic",
               "mag": "mag.topic", "odometry": "odometry.topic"}


def _check_encoding(path: str, c, sname: str) -> None:
    want = "json" if sname in _JSON_TYPES else "cdr"
    if c.message_encoding != want:
        raise DataError(f"topic {c.topic} ({sname}) is encoded as {c.message_encoding!r}, "
                        f"insproc reads it as {want}", path)


def _tf_channels(schemas: dict, channels: dict) -> dict[int, str]:
    """channel id -> message type of the channels that carry transforms."""
    out = {}
    for c in channels.values():
        s = schemas.get(c.schema_id)
        if s is None or s.name not in TF_TYPES:
            continue
        if c.message_encoding == ("json" if s.name in _JSON_TYPES else "cdr"):
            out[c.id] = s.name
    return out


class MessageStreams:
    """The inputs of one log as its messages are decoded, and the containers built from them.

    The MCAP and the ROS bag readers both feed this: :meth:`add` takes the messages of one
    input as a buffer and where each message lies in it (decoded at once), :meth:`add_tf`
    the transform messages; :meth:`finish` checks the topics, chooses the mountings and
    builds the :class:`McapLog`.

    Parameters
    ----------
    source : str
        The log, for messages.
    options : McapOptions
    """

    def __init__(self, source: str, options: McapOptions) -> None:
        self.src = source
        self.opts = options
        self.streams: dict[str, _Stream] = {}
        self.tf = TfTree()

    def add(self, name: str, topic: str, msg_type: str, buf: bytes, start: np.ndarray,
            length: np.ndarray, log_time: np.ndarray, encoding: str = "cdr") -> None:
        """Decode messages of input ``name``: ``buf[start[k]:start[k] + length[k]]``, logged
        at ``log_time`` [ns], serialised as ``encoding`` (``cdr``, ``ros1``; json types
        by their name)."""
        st = self.streams.get(name)
        if st is None:
            st = self.streams[name] = _Stream(name, topic, msg_type)
        _decode_input(name, msg_type, buf, start, length, log_time, self.opts, st, encoding)

    def lost(self, name: str, topic: str, msg_type: str, count: int, reason: str) -> None:
        """Count ``count`` messages of input ``name`` that could not be read (a corrupt
        chunk) as read and dropped for ``reason``."""
        st = self.streams.get(name)
        if st is None:
            st = self.streams[name] = _Stream(name, topic, msg_type)
        st.read += count
        st.drops[reason] += count

    def add_tf(self, topic: str, msg_type: str, buf: bytes, start: np.ndarray,
               length: np.ndarray) -> None:
        """Decode transform messages (a message that does not decode is counted)."""
        for s, n in zip(np.asarray(start).tolist(), np.asarray(length).tolist()):
            data = buf[s:s + n]
            try:
                rows = (decode_tf_json(data, msg_type) if msg_type in _JSON_TYPES
                        else decode_tf_cdr(data))
            except (ValueError, UnicodeDecodeError):
                rows = None
            self.tf.add_message(topic, rows)

    # ------------------------------------------------------------------------ mountings

    def _from_tf(self, frame: str | None) -> tuple[np.ndarray | None, Any]:
        """C_s_b of a sensor frame from the transforms, and the path; or None and why not."""
        if not self.opts.use_tf:
            return None, "transforms not read"
        if not self.tf:
            n = sum(self.tf.messages.values())
            return None, ("the log has no transforms (/tf_static, /tf)" if n == 0 else
                          f"none of the {n} transform messages could be decoded")
        if not frame:
            return None, "the messages have no frame_id"
        try:
            C, _t, path = self.tf.lookup(self.opts.base_frame, frame)
        except LookupError as exc:
            return None, str(exc)
        return FLU_TO_FRD @ C, path or [f"{frame} is the base frame"]

    def _axes(self, name: str, configured) -> tuple[np.ndarray, dict]:
        """The sensor-to-body matrix of input ``name`` and the record of where it came from."""
        st = self.streams[name]
        rec: dict[str, Any] = {"frame_id": st.frame, "base_frame": self.opts.base_frame}
        C_tf, how = self._from_tf(st.frame)
        log = logging.getLogger(__name__)
        if configured is not None:
            C = np.asarray(configured, dtype=float)
            rec["source"] = "config"
            if C_tf is not None:
                angle = rotation_angle(C, C_tf)
                rec["tf"] = {"C_s_b": C_tf.tolist(), "path": how,
                             "differs_deg": float(np.degrees(angle))}
                if angle > MOUNTING_MISMATCH_RAD:
                    log.warning("%s: the configured %s axes differ by %.2f deg from the log's "
                                "transform %s -> %s; the config's are used", self.src, name,
                                np.degrees(angle), self.opts.base_frame, st.frame)
            else:
                rec["tf"] = how
        elif C_tf is not None:
            C = C_tf
            rec.update(source="tf", path=how)
            log.info("%s: %s axes from the log's transform %s -> %s", self.src, name,
                     self.opts.base_frame, st.frame)
        else:
            C = FLU_TO_FRD
            rec.update(source="default (FLU)", reason=how)
            if self.tf:
                log.warning("%s: %s axes taken as FLU: %s", self.src, name, how)
        rec["C_s_b"] = C.tolist()
        return C, rec

    def _lever_arm(self, C_imu: np.ndarray | None) -> tuple[np.ndarray | None, dict]:
        """The antenna lever arm from the transforms (None: configured or not in the log)."""
        imu, gnss = self.streams.get("imu"), self.streams.get("gnss")
        rec: dict[str, Any] = {"gnss_frame_id": gnss.frame if gnss else None,
                               "imu_frame_id": imu.frame if imu else None}
        l_tf = None
        if C_imu is None:
            how: Any = "the IMU is insproc's own table (no frame)"
        elif not self.opts.use_tf:
            how = "transforms not read"
        elif not self.tf:
            how = "the log has no transforms (/tf_static, /tf)"
        elif not (imu and imu.frame and gnss and gnss.frame):
            how = "the IMU or GNSS messages have no frame_id"
        else:
            try:
                _C, t_s_a, how = self.tf.lookup(imu.frame, gnss.frame)
                l_tf = C_imu @ t_s_a
            except LookupError as exc:
                how = str(exc)
        if self.opts.l_ba_b is not None:
            rec["source"] = "config"
            rec["l_ba_b"] = [float(x) for x in self.opts.l_ba_b]
            if l_tf is not None:
                diff = float(np.linalg.norm(np.asarray(self.opts.l_ba_b, float) - l_tf))
                rec["tf"] = {"l_ba_b": l_tf.tolist(), "path": how, "differs_m": diff}
                if diff > LEVER_ARM_MISMATCH_M:
                    logging.getLogger(__name__).warning(
                        "%s: the configured lever arm differs by %.3f m from the log's "
                        "transforms; the config's is used", self.src, diff)
            else:
                rec["tf"] = how
            return None, rec
        if l_tf is not None:
            rec.update(source="tf", path=how, l_ba_b=l_tf.tolist())
            return l_tf, rec
        rec.update(source="default (config gnss.lever_arm)", reason=how)
        return None, rec

    # ------------------------------------------------------------------------ containers

    def finish(self, chosen: set[str] | dict, all_topics: dict[str, str]) -> McapLog:
        """Check the topics and build the containers.

        Parameters
        ----------
        chosen : set of str
            The inputs whose topic the log has.
        all_topics : dict
            Topic -> message type of every topic in the log (for messages).

        Raises
        ------
        DataError
            A named topic not in the log, a required input missing, no usable message left
            on a required or named topic.
        """
        opts, src, streams = self.opts, self.src, self.streams
        for name, topic in opts.topics.items():
            if topic not in (None, "none") and name not in chosen:
                listing = ", ".join(f"{t} ({m})" for t, m in sorted(all_topics.items())) or "none"
                raise DataError(f"topic {topic} is not in the log", src,
                                hint=f"topics are {listing}; set {_TOPIC_KEYS[name]}")
        for name in opts.required:
            if name not in chosen:
                listing = ", ".join(f"{t} ({m})" for t, m in sorted(all_topics.items())) or "none"
                raise DataError(f"no {name} messages ({' or '.join(INPUT_TYPES[name][:2])}) in "
                                "the log", src, hint=f"topics are {listing}")

        log = McapLog()
        info: dict = {}
        mounting: dict = {}
        C_imu = C_mag = None
        if "imu" in streams:
            if streams["imu"].type.startswith("insproc."):
                mounting["imu"] = {"source": "insproc table (body axes)"}
            else:
                C_imu, mounting["imu"] = self._axes("imu", opts.C_s_b_imu)
        if "mag" in streams and not streams["mag"].type.startswith("insproc."):
            C_mag, mounting["mag"] = self._axes("mag", opts.C_s_b_mag)
        if "gnss" in streams and "imu" in streams:
            log.l_ba_b, mounting["gnss_lever_arm"] = self._lever_arm(C_imu)
        log.C_s_b_imu = C_imu
        velocity = None
        for name, st in streams.items():
            cols = st.columns()
            info[name] = st.info()
            if info[name]["dropped"]:
                counts = ", ".join(f"{k} {v}" for k, v in info[name]["dropped"].items())
                logging.getLogger(__name__).warning(
                    "%s %s: %d of %d messages dropped (%s)", src, st.topic,
                    st.read - info[name]["used"], st.read, counts)
            if cols is None or cols["time"].size == 0:
                if name in opts.required or opts.topics.get(name) not in (None, "none"):
                    raise DataError(f"no usable {name} message on {st.topic} "
                                    f"({st.read} read, dropped: {info[name]['dropped'] or 'none'})",
                                    src)
                continue
            where = f"{src} {st.topic}"
            if name == "imu":
                if "gyro" in cols:
                    g, a = cols["gyro"], cols["accel"]
                    kind = "rate"
                    info[name]["sigma_gyro"] = _median_sigma(cols["sigma_gyro"])
                    info[name]["sigma_accel"] = _median_sigma(cols["sigma_accel"])
                else:
                    g, a = _json_imu_vectors(cols)
                    kind = "rate" if "gyro_x" in cols else "increment"
                if C_imu is None:
                    g_b, a_b = g, a                  # insproc's own: already FRD body
                else:
                    g_b, a_b = g @ C_imu.T, a @ C_imu.T
                euler = sigma_euler = None
                if "orientation" in cols and np.isfinite(cols["orientation"][:, 0]).any():
                    euler, sigma_euler = reported_attitude(
                        cols["orientation"], cols["orientation_covariance"],
                        FLU_TO_FRD if C_imu is None else C_imu)
                    info[name]["orientation"] = {
                        "messages": int(np.isfinite(euler[:, 0]).sum()),
                        "sigma_deg": _median_sigma(np.degrees(sigma_euler))}
                log.imu = ImuData(time=cols["time"], gyro=g_b, accel=a_b, kind=kind,
                                  temp=cols.get("temp"), source=where, euler_reported=euler,
                                  sigma_euler_reported=sigma_euler)
            elif name == "gnss":
                vec = lambda p: (np.column_stack([cols[p + c] for c in "ned"])  # noqa: E731
                                 if p + "n" in cols else None)
                sig = vec("sigma_")
                log.gnss = GnssData(
                    time=cols["time"], L_a=np.radians(cols["lat"]),
                    lambda_a=np.radians(cols["lon"]), h_a=cols["height"], sigma_r_n=sig,
                    v_ea_n=vec("vel_"), sigma_v_n=vec("sigma_v"),
                    num_sats=cols.get("num_sats"), fix=cols.get("fix"), source=where)
                if sig is not None:
                    info[name]["sigma_ned"] = _median_sigma(sig)
            elif name == "gnss_velocity":
                velocity = cols
            elif name == "mag":
                direction_only = False
                if "m" in cols:
                    m_b = cols["m"] @ C_mag.T
                    if st.type == VECTOR_TYPE:
                        factor, info[name]["units"] = vector_field_units(m_b, f"{src} {st.topic}")
                        if "mag" in mounting:       # run.json / ahrs.json info.mounting.mag
                            mounting["mag"]["units"] = info[name]["units"]
                        direction_only = factor is None
                        if factor is not None:
                            m_b = m_b * factor
                else:
                    m_b = np.column_stack([cols[f"mag_{a}"] for a in "xyz"]) * 1e-6   # uT -> T
                log.mag = MagData(time=cols["time"], m_b=m_b, source=where,
                                  direction_only=direction_only)
            elif name == "odometry":
                log.odometry = OdometryData(time=cols["time"], v_b=cols["v"],
                                            sigma_v_b=cols["sigma_v"], omega_b=cols["omega"],
                                            source=where)
                info[name]["sigma_v"] = _median_sigma(cols["sigma_v"])
        if velocity is not None and log.gnss is not None:
            log.gnss = _merge_velocity(log.gnss, velocity, info)
        elif log.gnss is not None and log.gnss.v_ea_n is None and \
                opts.topics.get("gnss_velocity") is None:
            _unread_twist(src, streams["gnss"].topic, all_topics, info)
        if opts.gnss_covariance == "ignore" and log.gnss is not None:
            from dataclasses import replace

            log.gnss = replace(log.gnss, sigma_r_n=None, sigma_v_n=None)
        if mounting:
            info["mounting"] = mounting
        if self.tf or self.tf.messages:
            info["tf"] = self.tf.info()
        log.info = info
        return log


def vector_field_units(m: np.ndarray, where: str) -> tuple[float | None, str]:
    """The unit of a magnetometer's vectors that carry none (``Vector3Stamped``), from their
    median magnitude: the factor to tesla (None: unit vectors, a direction only) and a note.

    The Earth's field is 25-65 uT; a unit of :data:`VECTOR_FIELD_UNITS` fits when the median
    magnitude lies within :data:`VECTOR_FIELD_RANGE_T` in it (the ranges do not overlap).
    Unit vectors: the median within :data:`UNIT_VECTOR_TOLERANCE` of 1 and nine in ten
    magnitudes too (a gauss field of 1 would be 100 uT, but it varies with the attitude and
    the disturbances).

    Raises
    ------
    DataError
        No unit fits.
    """
    norm = np.linalg.norm(np.asarray(m, dtype=float), axis=1)
    med = float(np.median(norm))
    lo, hi = np.percentile(norm, [5.0, 95.0])
    if abs(med - 1.0) <= UNIT_VECTOR_TOLERANCE and max(abs(lo - 1.0), abs(hi - 1.0)) \
            <= UNIT_VECTOR_TOLERANCE:
        return None, (f"unit vectors (median magnitude {med:.4f}): the field's direction only, "
                      "no magnitude test")
    for unit, factor in VECTOR_FIELD_UNITS:
        if VECTOR_FIELD_RANGE_T[0] <= med * factor <= VECTOR_FIELD_RANGE_T[1]:
            return factor, (f"{unit} (median magnitude {med:.6g} {unit} = {med * factor * 1e6:.4g} "
                            "uT, the Earth's field is 25-65 uT)")
    raise DataError(f"{VECTOR_TYPE} magnetometer: the median field magnitude {med:.6g} fits no "
                    "unit (the Earth's field is 25-65 uT = 0.25-0.65 gauss; unit vectors: 1)",
                    where, hint="set mag.topic to the magnetometer's topic, or mag.topic: none")


def reported_attitude(q_xyzw: np.ndarray, cov: np.ndarray, C_s_b: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """A ROS IMU orientation -> roll, pitch, yaw of the body frame (FRD) in NED and their sigmas.

    Parameters
    ----------
    q_xyzw : (n, 4)
        The sensor frame's orientation in the ENU world frame (REP-103, REP-145; Hamilton,
        scalar last), NaN where absent.
    cov : (n, 9)
        ``orientation_covariance`` (row major, about the sensor's x, y, z axes [rad^2]); -1
        first where absent, all zero where unknown.
    C_s_b : (3, 3)
        Sensor-to-body matrix (the one applied to the rates).

    Returns
    -------
    euler : (n, 3) [rad]
        From ``C_b_n = C_enu_ned C_s_enu C_s_b^T`` (Groves eq. 2.35 for the quaternion, eq. 33
        for the angles); NaN where absent.
    sigma : (n, 3) [rad]
        Square roots of the diagonal of ``C_s_b Sigma C_s_b^T``; NaN where not declared.
    """
    from insproc.attitude import dcm_to_euler, quat_to_dcm

    q = np.asarray(q_xyzw, dtype=float)
    n = q.shape[0]
    ok = np.isfinite(q).all(axis=1) & (np.linalg.norm(np.nan_to_num(q), axis=1) > 0.0)
    euler = np.full((n, 3), np.nan)
    if ok.any():
        C_s_enu = quat_to_dcm(q[ok][:, [3, 0, 1, 2]])
        C_b_n = C_ENU_NED @ C_s_enu @ np.asarray(C_s_b, dtype=float).T
        euler[ok] = dcm_to_euler(C_b_n)
    cov = np.asarray(cov, dtype=float)
    sigma = np.full((n, 3), np.nan)
    declared = ok & (cov[:, 0] != -1.0) & ~np.all(cov == 0.0, axis=1) & np.isfinite(cov).all(axis=1)
    if declared.any():
        S_b = C_s_b @ cov[declared].reshape(-1, 3, 3) @ np.asarray(C_s_b, dtype=float).T
        var = np.diagonal(S_b, axis1=1, axis2=2)
        with np.errstate(invalid="ignore"):
            sigma[declared] = np.sqrt(np.where(var >= 0.0, var, np.nan))
    return euler, sigma


def read_mcap(path: str | os.PathLike[str], options: McapOptions | None = None) -> McapLog:
    """Read the IMU, GNSS, magnetometer and odometry messages (and transforms) of an MCAP log.

    Parameters
    ----------
    path : str or path-like
        The MCAP file.
    options : McapOptions, optional
        Topics, time source, sensor axes (default: every input found by type, header
        stamps, sensor axes from the log's static transforms, else FLU).

    Returns
    -------
    McapLog
        ImuData (rates, FRD), GnssData (antenna, NED sigmas), MagData [T, FRD],
        OdometryData (FRD), the antenna lever arm from the transforms, and the read/drop
        counts and mounting sources in ``info``.

    Raises
    ------
    DataError
        Not an MCAP file, truncated, an unsupported compression or encoding, a named topic
        that is missing or of the wrong type, an ambiguous input, a required input missing,
        or no usable message left on a required topic.
    """
    opts = options or McapOptions()
    src = os.fspath(path)
    state: dict = {"chosen": {}, "tf": {}}

    def wanted(schemas, channels):
        state["chosen"] = _pick_topics(src, schemas, channels, opts)
        state["tf"] = _tf_channels(schemas, channels) if opts.use_tf else {}
        return {cid for cid, _ in state["chosen"].values()} | set(state["tf"])

    streams = MessageStreams(src, opts)
    all_topics: dict[str, str] = {}
    corrupt: list[dict] = []
    channels_seen: dict = {}
    for schemas, channels, batch in iter_batches(path, wanted, corrupt):
        channels_seen = channels
        for c in channels.values():
            s = schemas.get(c.schema_id)
            all_topics[c.topic] = s.name if s is not None else "(no schema)"
        for name, (cid, mtype) in state["chosen"].items():
            if cid in batch.start:
                streams.add(name, channels[cid].topic, mtype, batch.buf, batch.start[cid],
                            batch.length[cid], batch.log_time[cid])
        for cid, mtype in state["tf"].items():
            if cid in batch.start:
                streams.add_tf(channels[cid].topic, mtype, batch.buf, batch.start[cid],
                               batch.length[cid])
    for c in corrupt:              # the messages of the inputs it held, counted as dropped
        for name, (cid, mtype) in state["chosen"].items():
            if c["messages"].get(cid):
                streams.lost(name, channels_seen[cid].topic, mtype, c["messages"][cid],
                             f"corrupt_chunk_at_byte_{c['offset']}")
                c["attributed"] = True
    try:
        log = streams.finish(set(state["chosen"]), all_topics)
    except DataError as exc:
        if not corrupt:
            raise
        raise DataError(f"{exc.message}; {len(corrupt)} corrupt chunk(s) dropped, the first "
                        f"at byte {corrupt[0]['offset']} ({corrupt[0]['reason']})", src,
                        hint=exc.hint) from None
    if corrupt:
        lost = [n for n in (opts.required or ("imu", "gnss", "mag", "odometry"))
                if getattr(log, n, None) is None]
        if lost and (opts.required or len(lost) == 4):
            raise DataError(f"no {' or '.join(lost)} messages left: {len(corrupt)} corrupt "
                            f"chunk(s) dropped, the first at byte {corrupt[0]['offset']} "
                            f"({corrupt[0]['reason']})", src,
                            hint="the log is damaged; `mcap recover` may rescue the rest")
    for c in corrupt:
        if not c.get("attributed"):
            logging.getLogger(__name__).warning(
                "%s: the chunk at byte %d is corrupt (%s): its messages are dropped", src,
                c["offset"], c["reason"])
    if corrupt:
        log.info["corrupt_chunks"] = corrupt
    return log


def is_mcap_file(path: str | os.PathLike[str]) -> bool:
    """True for a file that starts with the MCAP magic (see :func:`insproc.io.mcap_stream.is_mcap`)."""
    return not os.path.isdir(path) and _is_mcap_file(path)


def is_mcap(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` is a message log that insproc reads with :func:`read_log`: an MCAP
    file, a ROS 1 ``.bag``, a ROS 2 bag (``.db3`` file, or a folder with ``metadata.yaml``).

    Files are recognised by their first bytes; a file that cannot be opened by its suffix
    (``.mcap``, ``.bag``, ``.db3``), so that reading it gives the error.  ``-`` is never one.
    """
    if str(path) == "-":
        return False
    from insproc.io.rosbag_input import is_rosbag

    return is_mcap_file(path) or is_rosbag(path)


def read_log(path: str | os.PathLike[str], options: McapOptions | None = None) -> McapLog:
    """Read an MCAP file (:func:`read_mcap`) or a ROS bag
    (:func:`insproc.io.rosbag_input.read_rosbag`): the same containers and ``info``."""
    from insproc.io.rosbag_input import is_rosbag, read_rosbag

    if not is_mcap_file(path) and is_rosbag(path):
        return read_rosbag(path, options)
    return read_mcap(path, options)


def _unread_twist(src: str, fix_topic: str, all_topics: dict[str, str], info: dict) -> None:
    """Say the one twist topic of a log whose GNSS fixes have no velocities, and not read it.

    A ``TwistWithCovarianceStamped`` is read as the GNSS velocity (ENU) only from
    ``gnss.velocity_topic``: the type is also a body-frame wheel or visual odometry's, whose
    velocity read as the receiver's would turn the course.  When the log has exactly one such
    topic, ``info["gnss_velocity"]`` names it and a warning on stderr says how to read it
    (the fixes' positions then give the course through their slope)."""
    types = INPUT_TYPES["gnss_velocity"]
    twists = sorted(t for t, m in all_topics.items() if m in types)
    if len(twists) != 1:
        return
    line = (f"the GNSS fixes ({fix_topic}) carry no velocities and the log's one "
            f"{types[0].rsplit('/', 1)[-1]} topic {twists[0]} is not read as their velocity "
            f"(the type is also a body-frame odometry's): set gnss.velocity_topic: "
            f"{twists[0]} if it is the receiver's (ENU); the positions' slope gives the course")
    info["gnss_velocity"] = {"topic": None, "not_read": twists[0], "note": line}
    logging.getLogger(__name__).warning("%s: %s", src, line)


def _merge_velocity(gnss: GnssData, vel: dict, info: dict) -> GnssData:
    """GNSS velocities onto the fixes they share a time stamp with (to VELOCITY_MATCH_S)."""
    from dataclasses import replace

    n = len(gnss)
    tv = vel["time"]
    j = np.clip(np.searchsorted(tv, gnss.time), 1, max(tv.size - 1, 1))
    cand = np.stack([j - 1, np.minimum(j, tv.size - 1)], axis=1) if tv.size > 1 else np.zeros((n, 2), int)
    dt = np.abs(tv[cand] - gnss.time[:, None])
    best = cand[np.arange(n), np.argmin(dt, axis=1)]
    match = np.min(dt, axis=1) <= VELOCITY_MATCH_S
    v = np.full((n, 3), np.nan)
    s = np.full((n, 3), np.nan)
    v[match] = np.column_stack([vel["vel_n"], vel["vel_e"], vel["vel_d"]])[best[match]]
    s[match] = np.column_stack([vel["sigma_vn"], vel["sigma_ve"], vel["sigma_vd"]])[best[match]]
    info["gnss_velocity"]["matched_fixes"] = int(match.sum())
    return replace(gnss, v_ea_n=v, sigma_v_n=s)


# --------------------------------------------------------------------------------------------
# the run's inputs


def _axes(cfg, section: str):
    """C_s_b from ``<section>.format.axes`` when given (None: from the log), and the time offset."""
    fmt = (cfg.raw.get(section) or {}).get("format") if isinstance(cfg.raw.get(section), dict) else None
    if isinstance(fmt, dict) and fmt.get("axes") is not None:
        cm = getattr(cfg, section).format
        return cm.C_s_b, cm.time_offset
    cm = getattr(cfg, section).format
    return None, (cm.time_offset if cm is not None else 0.0)


def _configured_lever_arm(cfg):
    """``gnss.lever_arm`` when the config (or the command line) gives it, else None."""
    gnss = cfg.raw.get("gnss")
    if isinstance(gnss, dict) and gnss.get("lever_arm") is not None:
        return np.asarray(cfg["gnss.lever_arm"], dtype=float)
    return None


def mcap_options(cfg, imu: bool, gnss: bool, mag: bool, required: tuple[str, ...] = ()) -> McapOptions:
    """McapOptions from a run config: topics (``*.topic``), ``mcap.time``, ``*.format.axes``,
    ``gnss.lever_arm`` (when given)."""
    topics = {
        "imu": cfg["imu.topic"] if imu else "none",
        "gnss": cfg["gnss.topic"] if gnss else "none",
        "gnss_velocity": cfg["gnss.velocity_topic"] if gnss else "none",
        "mag": cfg["mag.topic"] if mag else "none",
        "odometry": cfg["odometry.topic"],
    }
    C_imu, offset = _axes(cfg, "imu")
    C_mag, _ = _axes(cfg, "mag")
    return McapOptions(topics=topics, required=required, time=cfg["mcap.time"],
                       C_s_b_imu=C_imu, C_s_b_mag=C_mag, time_offset=offset,
                       gnss_covariance=cfg["mcap.gnss_covariance"],
                       l_ba_b=_configured_lever_arm(cfg))


def _read_logs(cfg) -> tuple[dict[str, Any], dict[str, McapLog], dict[str, str]]:
    """The inputs of a run config, the message logs read (file -> McapLog) and which log
    each input came from (input -> file)."""
    from insproc.io.csv import read_gnss, read_imu, read_mag

    files = {"imu": cfg.imu.file, "gnss": cfg.gnss.file, "mag": cfg.mag.file}
    mcap_files = {k: v for k, v in files.items() if v is not None and is_mcap(v)}
    out: dict[str, Any] = {"imu": None, "gnss": None, "mag": None, "odometry": None}
    logs: dict[str, McapLog] = {}
    origin: dict[str, str] = {}
    if mcap_files:
        imu_mcap = files["imu"] if "imu" in mcap_files else None
        groups: dict[str, list[str]] = {}
        for name in ("imu", "gnss", "mag"):
            f = files[name]
            if f is None and imu_mcap is not None:
                f = imu_mcap
            if f is not None and is_mcap(f):
                groups.setdefault(str(f), []).append(name)
        for f, names in groups.items():
            explicit = tuple(n for n in names if files[n] is not None)
            log = read_log(f, mcap_options(cfg, "imu" in names, "gnss" in names,
                                           "mag" in names, required=explicit))
            logs[f] = log
            for n in names:
                out[n] = getattr(log, n)
                origin[n] = f
            if "imu" in names and out.get("odometry") is None:
                out["odometry"] = log.odometry
    if out["imu"] is None and cfg.imu.file is not None and "imu" not in mcap_files:
        out["imu"] = read_imu(cfg.imu.file, cfg.imu.format)
    if out["gnss"] is None and cfg.gnss.file is not None and "gnss" not in mcap_files:
        out["gnss"] = read_gnss(cfg.gnss.file, cfg.gnss.format)
    if out["mag"] is None and cfg.mag.file is not None and "mag" not in mcap_files:
        out["mag"] = read_mag(cfg.mag.file, cfg.mag.format)
    return out, logs, origin


def read_inputs(cfg) -> tuple[ImuData, GnssData | None, MagData | None, OdometryData | None]:
    """The IMU, GNSS, magnetometer and (from the IMU's log) odometry data of a run config
    (CSV inputs, MCAP files or ROS bags).

    An input whose file is a message log is read from it (one pass for all inputs in the same
    file); when ``imu.file`` is one, GNSS and magnetometer data also come from it unless
    their own file is given or their topic is ``none``.
    """
    out, _logs, _origin = _read_logs(cfg)
    return out["imu"], out["gnss"], out["mag"], out["odometry"]


def message_drop_events(cfg) -> list:
    """Integrity events (``dropped_message``, one per input and reason) for the messages the
    message-log readers dropped (:func:`mcap_readers` records them in ``cfg.raw``), and one
    per corrupt MCAP chunk whose messages were dropped (sensor ``log``)."""
    from insproc.integrity.events import IntegrityEvent

    events = []
    for name, rec in sorted((cfg.raw.get("message_drops") or {}).items()):
        for reason, count in rec["dropped"].items():
            events.append(IntegrityEvent(
                sensor=name, channel="*", t_start=None, t_end=None, type="dropped_message",
                severity="warning", action="excluded", samples=int(count),
                detail=f"{count} of {rec['messages']} messages on {rec['topic']} in "
                       f"{rec['log']} dropped: {reason.replace('_', ' ')}"))
    for log, chunks in sorted((cfg.raw.get("corrupt_chunks") or {}).items()):
        for c in chunks:
            if c.get("attributed"):
                continue                        # counted in its inputs' drops above
            events.append(IntegrityEvent(
                sensor="log", channel="*", t_start=None, t_end=None, type="dropped_message",
                severity="warning", action="excluded",
                detail=f"the chunk at byte {c['offset']} of {log} is corrupt ({c['reason']}): "
                       "its messages are dropped"))
    return events


def mcap_readers(cfg, read_imu, read_gnss, read_mag):
    """The run's readers, made to read the inputs of a config that names a message log
    (MCAP file or ROS bag).

    The config's ``input.max_bytes`` becomes the ceiling of every reader
    (:func:`insproc.io.limits.set_max_bytes`).

    Returns ``(cfg, read_imu, read_gnss, read_mag, odometry)``: the readers unchanged and no
    odometry when no input is a message log.
    Otherwise the logs are read now (once per file), the config names the log as the file
    of every input found in it (GNSS and magnetometer from the IMU's log; a ROS 2 bag folder
    by its storage file, or its ``metadata.yaml`` when it has several, so that the file can
    be checksummed), and the readers return those data for the logs (the given readers for
    the others).  Where the IMU's log gave the mountings (:attr:`McapLog.info` ``mounting``):
    the IMU's sensor-to-body matrix goes to ``imu.format`` (the input checks rotate the
    samples back to the sensor axes with it), a lever arm from the log's transforms to
    ``gnss.lever_arm``, and the record of the sources to ``cfg.raw["mounting"]`` (run.json's
    ``info.mounting``).
    """
    from dataclasses import replace
    from types import MappingProxyType

    from insproc.io.limits import set_max_bytes
    from insproc.pipeline.config import InputConfig

    limit = cfg.values.get("input.max_bytes")       # every reader of this process from now
    set_max_bytes(None if limit is None else int(limit))
    files = {"imu": cfg.imu.file, "gnss": cfg.gnss.file, "mag": cfg.mag.file}
    if not any(f is not None and is_mcap(f) for f in files.values()):
        return cfg, read_imu, read_gnss, read_mag, None
    data, logs, origin = _read_logs(cfg)
    odometry = data["odometry"]
    from insproc.io.rosbag_input import checksum_file

    values = dict(cfg.values)
    sections = {}
    for name in ("imu", "gnss", "mag"):
        section = getattr(cfg, name)
        f = section.file if section.file is not None else (
            cfg.imu.file if data[name] is not None else None)
        if f is None or name not in origin:
            continue
        shown = checksum_file(f)
        if shown != section.file:
            values[f"{name}.file"] = shown
            sections[name] = InputConfig(shown, section.format)
    raw = cfg.raw
    drops = {name: {"log": f, **{k: v for k, v in logs[f].info[name].items()
                                 if k in ("topic", "messages", "dropped")}}
             for name, f in origin.items() if name in logs[f].info
             and logs[f].info[name].get("dropped")}
    if drops:
        raw = {**raw, "message_drops": drops}
    corrupt = {f: log.info["corrupt_chunks"] for f, log in logs.items()
               if log.info.get("corrupt_chunks")}
    if corrupt:
        raw = {**raw, "corrupt_chunks": corrupt}
    imu_log = logs.get(origin.get("imu", ""))
    if imu_log is not None and imu_log.info.get("mounting"):
        mounting = imu_log.info["mounting"]
        raw = {**raw, "mounting": {"log": origin["imu"], **mounting}}
        if mounting.get("imu", {}).get("source") == "tf" and imu_log.C_s_b_imu is not None:
            from insproc.io.columnmap import ColumnMap

            label = f"tf {mounting['imu']['base_frame']} -> {mounting['imu']['frame_id']}"
            fmt = cfg.imu.format
            fmt = (ColumnMap(axes=label, C_s_b=imu_log.C_s_b_imu, key="imu.format")
                   if fmt is None else replace(fmt, axes=label, C_s_b=imu_log.C_s_b_imu))
            imu_section = sections.get("imu", cfg.imu)
            sections["imu"] = InputConfig(imu_section.file, fmt)
            values["imu.format"] = fmt
        if imu_log.l_ba_b is not None and origin.get("gnss") == origin.get("imu"):
            l_ba_b = tuple(float(x) for x in imu_log.l_ba_b)
            values["gnss.lever_arm"] = l_ba_b
            sections["l_ba_b"] = l_ba_b
    cfg = replace(cfg, values=MappingProxyType(values), raw=raw, **sections)

    def reader(name, fallback):
        path = getattr(cfg, name).file

        def read(file, fmt=None, *args, **kwargs):
            if path is not None and str(file) == str(path) and is_mcap(file):
                return data[name]
            return fallback(file, fmt, *args, **kwargs)
        return read

    return (cfg, reader("imu", read_imu), reader("gnss", read_gnss), reader("mag", read_mag),
            odometry)
