"""Sensor logs from MCAP files: ROS 2 (cdr) and Foxglove (json) messages -> insproc containers.

Messages read, by input:

========== =============================================================================
imu        ``sensor_msgs/msg/Imu`` (ROS 2, cdr); ``insproc.ImuSample`` (json, insproc's own)
gnss       ``sensor_msgs/msg/NavSatFix`` (cdr), ``foxglove.LocationFix`` (json),
           ``insproc.GnssSolution`` (json); velocities from
           ``geometry_msgs/msg/TwistWithCovarianceStamped`` (cdr, ENU) on ``gnss.velocity_topic``
mag        ``sensor_msgs/msg/MagneticField`` (cdr), ``insproc.MagSample`` (json)
odometry   ``nav_msgs/msg/Odometry`` (cdr): the twist, in the child frame
========== =============================================================================

Topics are given per input or found by message type: a type on exactly one topic is taken;
on several, the topic must be named; ``none`` skips an input.

Conventions converted (REP-103, REP-105, REP-145 -> the data contract):

- sensor time is ``header.stamp`` (``sec + nanosec 1e-9``) by default, or the MCAP log time;
- IMU and magnetometer vectors are in the message's frame (``frame_id``); the sensor-to-body
  matrix ``C_s_b`` (FRD body) comes from the config's ``axes`` and defaults to ``FLU`` (the
  sensor frame is taken as the vehicle's ROS body frame, forward-left-up).  Accelerations
  include gravity (REP-145: +9.8 up at rest), as the data contract's specific force does;
- positions are WGS84 latitude, longitude, ellipsoidal altitude; position covariances are
  ENU, so ``sigma_n = sqrt(C[4])``, ``sigma_e = sqrt(C[0])``, ``sigma_d = sqrt(C[8])``;
  velocities ENU -> NED; odometry twists FLU -> FRD; magnetic fields are tesla;
- a covariance whose first element is -1 is absent, an all-zero one unknown: sigma NaN, so
  that the config's default applies;
- NavSatFix status -1 (no fix) -> dropped; 0 -> fix 1 (single), 1 (SBAS) -> 2 (DGNSS),
  2 (GBAS) -> 4 (RTK).

Messages that cannot be used are counted and dropped, never raised on: NaN fields, all-zero
IMU samples or magnetic fields, a (0, 0) position, no fix, a message that does not fit its
layout, a ``frame_id`` other than the topic's first one, a repeated time stamp.  Messages are
sorted by time stamp (count ``reordered``).  The counts are in :attr:`McapLog.info`.

The file is read in one pass, one chunk at a time (:mod:`insproc.io.mcap_stream`); each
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
from insproc.io.mcap_stream import iter_batches, is_mcap
from insproc.timeseries import GnssData, ImuData, MagData, OdometryData

__all__ = ["McapOptions", "McapLog", "read_mcap", "read_inputs", "mcap_readers", "is_mcap",
           "INPUT_TYPES", "FLU_TO_FRD"]

#: C_s_b of a ROS body frame (forward-left-up) to FRD
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])
#: GNSS velocity messages match a fix within this time [s]
VELOCITY_MATCH_S = 0.005

#: input -> message types (schema names) it is read from
INPUT_TYPES: dict[str, tuple[str, ...]] = {
    "imu": ("sensor_msgs/msg/Imu", "insproc.ImuSample"),
    "gnss": ("sensor_msgs/msg/NavSatFix", "foxglove.LocationFix", "insproc.GnssSolution"),
    "gnss_velocity": ("geometry_msgs/msg/TwistWithCovarianceStamped",),
    "mag": ("sensor_msgs/msg/MagneticField", "insproc.MagSample"),
    "odometry": ("nav_msgs/msg/Odometry",),
}
_JSON_TYPES = {"foxglove.LocationFix", "insproc.ImuSample", "insproc.GnssSolution",
               "insproc.MagSample"}


@dataclass(frozen=True)
class McapOptions:
    """What to read from an MCAP and how.

    Attributes
    ----------
    topics : dict of input -> str or None
        ``imu``, ``gnss``, ``gnss_velocity``, ``mag``, ``odometry``: the topic; None = found
        by message type (absent when there is none); ``"none"`` = not read.
    required : tuple of str
        Inputs that must be found (a DataError otherwise).
    time : {"header", "log"}
        Sensor time from ``header.stamp`` or from the MCAP log time.
    C_s_b_imu, C_s_b_mag : (3, 3) array
        Sensor-to-body (FRD) matrices of the IMU and magnetometer messages.
    time_offset : float
        Added to every time [s].
    gnss_covariance : {"message", "ignore"}
        GNSS position and velocity sigmas from the message covariances, or none (NaN: the
        config's defaults apply).
    """

    topics: dict = field(default_factory=dict)
    required: tuple[str, ...] = ()
    time: str = "header"
    C_s_b_imu: Any = None
    C_s_b_mag: Any = None
    time_offset: float = 0.0
    gnss_covariance: str = "message"


@dataclass
class McapLog:
    """Containers read from an MCAP log (None where the log has no such input) and ``info``:
    per input the topic, message type, frame, messages read and dropped (by reason) and the
    median sigmas of the message covariances."""

    imu: ImuData | None = None
    gnss: GnssData | None = None
    mag: MagData | None = None
    odometry: OdometryData | None = None
    info: dict = field(default_factory=dict)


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
    with np.errstate(all="ignore"):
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
                  opts: McapOptions, stream: _Stream) -> None:
    """Decode one channel's messages of one chunk into ``stream``'s columns."""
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
        d = decode(buf, start, length, msg_type)
        ok = d["ok"]
        frame = d["frame_id"]
        t = d["sec"] + 1e-9 * d["nanosec"]
        if msg_type == "sensor_msgs/msg/Imu":
            cols = {"time": t, "gyro": d["angular_velocity"], "accel": d["linear_acceleration"],
                    "sigma_gyro": _sigma_from_cov(d["angular_velocity_covariance"], (0, 4, 8)),
                    "sigma_accel": _sigma_from_cov(d["linear_acceleration_covariance"], (0, 4, 8))}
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


def read_mcap(path: str | os.PathLike[str], options: McapOptions | None = None) -> McapLog:
    """Read the IMU, GNSS, magnetometer and odometry messages of an MCAP log.

    Parameters
    ----------
    path : str or path-like
        The MCAP file.
    options : McapOptions, optional
        Topics, time source, sensor axes (default: every input found by type, header
        stamps, FLU sensor frames).

    Returns
    -------
    McapLog
        ImuData (rates, FRD), GnssData (antenna, NED sigmas), MagData [T, FRD],
        OdometryData (FRD) and the read/drop counts in ``info``.

    Raises
    ------
    DataError
        Not an MCAP file, truncated, an unsupported compression or encoding, a named topic
        that is missing or of the wrong type, an ambiguous input, a required input missing,
        or no usable message left on a required topic.
    """
    opts = options or McapOptions()
    src = os.fspath(path)
    C_imu = FLU_TO_FRD if opts.C_s_b_imu is None else np.asarray(opts.C_s_b_imu, float)
    C_mag = FLU_TO_FRD if opts.C_s_b_mag is None else np.asarray(opts.C_s_b_mag, float)
    state: dict = {"chosen": {}}

    def wanted(schemas, channels):
        state["chosen"] = _pick_topics(src, schemas, channels, opts)
        return {cid for cid, _ in state["chosen"].values()}

    streams: dict[str, _Stream] = {}
    all_topics: dict[str, str] = {}
    for schemas, channels, batch in iter_batches(path, wanted):
        for c in channels.values():
            s = schemas.get(c.schema_id)
            all_topics[c.topic] = s.name if s is not None else "(no schema)"
        for name, (cid, mtype) in state["chosen"].items():
            if cid not in batch.start:
                continue
            st = streams.get(name)
            if st is None:
                st = streams[name] = _Stream(name, channels[cid].topic, mtype)
            _decode_input(name, mtype, batch.buf, batch.start[cid], batch.length[cid],
                          batch.log_time[cid], opts, st)
    for name, topic in opts.topics.items():
        if topic not in (None, "none") and name not in state["chosen"]:
            listing = ", ".join(f"{t} ({m})" for t, m in sorted(all_topics.items())) or "none"
            raise DataError(f"topic {topic} is not in the log", src,
                            hint=f"topics are {listing}; set {_TOPIC_KEYS[name]}")
    for name in opts.required:
        if name not in state["chosen"]:
            listing = ", ".join(f"{t} ({m})" for t, m in sorted(all_topics.items())) or "none"
            raise DataError(f"no {name} messages ({' or '.join(INPUT_TYPES[name][:2])}) in "
                            "the log", src, hint=f"topics are {listing}")

    log = McapLog()
    info: dict = {}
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
            if st.type.startswith("insproc."):
                g_b, a_b = g, a                  # insproc's own: already FRD body
            else:
                g_b, a_b = g @ C_imu.T, a @ C_imu.T
            log.imu = ImuData(time=cols["time"], gyro=g_b, accel=a_b, kind=kind,
                              temp=cols.get("temp"), source=where)
        elif name == "gnss":
            vec = lambda p: (np.column_stack([cols[p + c] for c in "ned"])  # noqa: E731
                             if p + "n" in cols else None)
            sig = vec("sigma_")
            log.gnss = GnssData(
                time=cols["time"], L_a=np.radians(cols["lat"]), lambda_a=np.radians(cols["lon"]),
                h_a=cols["height"], sigma_r_n=sig, v_ea_n=vec("vel_"), sigma_v_n=vec("sigma_v"),
                num_sats=cols.get("num_sats"), fix=cols.get("fix"), source=where)
            if sig is not None:
                info[name]["sigma_ned"] = _median_sigma(sig)
        elif name == "gnss_velocity":
            state["velocity"] = cols
        elif name == "mag":
            if "m" in cols:
                m_b = cols["m"] @ C_mag.T
            else:
                m_b = np.column_stack([cols[f"mag_{a}"] for a in "xyz"]) * 1e-6   # uT -> T
            log.mag = MagData(time=cols["time"], m_b=m_b, source=where)
        elif name == "odometry":
            log.odometry = OdometryData(time=cols["time"], v_b=cols["v"],
                                        sigma_v_b=cols["sigma_v"], omega_b=cols["omega"],
                                        source=where)
            info[name]["sigma_v"] = _median_sigma(cols["sigma_v"])
    if "velocity" in state and log.gnss is not None:
        log.gnss = _merge_velocity(log.gnss, state["velocity"], info)
    if opts.gnss_covariance == "ignore" and log.gnss is not None:
        from dataclasses import replace

        log.gnss = replace(log.gnss, sigma_r_n=None, sigma_v_n=None)
    log.info = info
    return log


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
    """C_s_b from ``<section>.format.axes`` when given (None: the ROS default, FLU)."""
    fmt = (cfg.raw.get(section) or {}).get("format") if isinstance(cfg.raw.get(section), dict) else None
    if isinstance(fmt, dict) and fmt.get("axes") is not None:
        cm = getattr(cfg, section).format
        return cm.C_s_b, cm.time_offset
    cm = getattr(cfg, section).format
    return None, (cm.time_offset if cm is not None else 0.0)


def mcap_options(cfg, imu: bool, gnss: bool, mag: bool, required: tuple[str, ...] = ()) -> McapOptions:
    """McapOptions from a run config: topics (``*.topic``), ``mcap.time``, ``*.format.axes``."""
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
                       gnss_covariance=cfg["mcap.gnss_covariance"])


def read_inputs(cfg) -> tuple[ImuData, GnssData | None, MagData | None, OdometryData | None]:
    """The IMU, GNSS, magnetometer and (from the IMU's MCAP) odometry data of a run config
    (CSV or MCAP inputs).

    An input whose file is an MCAP is read from it (one pass for all inputs in the same
    file); when ``imu.file`` is an MCAP, GNSS and magnetometer data also come from it unless
    their own file is given or their topic is ``none``.
    """
    from insproc.io.csv import read_gnss, read_imu, read_mag

    files = {"imu": cfg.imu.file, "gnss": cfg.gnss.file, "mag": cfg.mag.file}
    mcap_files = {k: v for k, v in files.items() if v is not None and is_mcap(v)}
    out: dict[str, Any] = {"imu": None, "gnss": None, "mag": None, "odometry": None}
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
            log = read_mcap(f, mcap_options(cfg, "imu" in names, "gnss" in names,
                                            "mag" in names, required=explicit))
            for n in names:
                out[n] = getattr(log, n)
            if "imu" in names and out.get("odometry") is None:
                out["odometry"] = log.odometry
    if out["imu"] is None and cfg.imu.file is not None and "imu" not in mcap_files:
        out["imu"] = read_imu(cfg.imu.file, cfg.imu.format)
    if out["gnss"] is None and cfg.gnss.file is not None and "gnss" not in mcap_files:
        out["gnss"] = read_gnss(cfg.gnss.file, cfg.gnss.format)
    if out["mag"] is None and cfg.mag.file is not None and "mag" not in mcap_files:
        out["mag"] = read_mag(cfg.mag.file, cfg.mag.format)
    return out["imu"], out["gnss"], out["mag"], out["odometry"]


def mcap_readers(cfg, read_imu, read_gnss, read_mag):
    """The run's readers, made to read the inputs of a config that names an MCAP.

    Returns ``(cfg, read_imu, read_gnss, read_mag, odometry)``: the readers unchanged and no
    odometry when no input is an MCAP.
    Otherwise the MCAP logs are read now (once per file), the config names the MCAP as the
    file of every input found in it (GNSS and magnetometer from the IMU's MCAP), and the
    readers return those data for the MCAP files (the given readers for the others).
    """
    from dataclasses import replace
    from types import MappingProxyType

    from insproc.pipeline.config import InputConfig

    files = {"imu": cfg.imu.file, "gnss": cfg.gnss.file, "mag": cfg.mag.file}
    if not any(f is not None and is_mcap(f) for f in files.values()):
        return cfg, read_imu, read_gnss, read_mag, None
    imu, gnss, mag, odometry = read_inputs(cfg)
    data = {"imu": imu, "gnss": gnss, "mag": mag}
    values = dict(cfg.values)
    sections = {}
    for name in ("gnss", "mag"):
        if files[name] is None and data[name] is not None:
            values[f"{name}.file"] = cfg.imu.file
            sections[name] = InputConfig(cfg.imu.file, getattr(cfg, name).format)
    cfg = replace(cfg, values=MappingProxyType(values), **sections)

    def reader(name, fallback):
        path = getattr(cfg, name).file

        def read(file, fmt=None, *args, **kwargs):
            if path is not None and str(file) == str(path) and is_mcap(file):
                return data[name]
            return fallback(file, fmt, *args, **kwargs)
        return read

    return (cfg, reader("imu", read_imu), reader("gnss", read_gnss), reader("mag", read_mag),
            odometry)
