"""Writing MCAP: canonical tables and trajectories for Foxglove and for insproc itself.

Every canonical table (the data-contract CSV layouts: IMU, GNSS, magnetometer, trajectory)
goes to a json channel of its own, one message per row, keyed by the canonical column names
(``insproc.ImuSample`` on ``/insproc/imu``, ``insproc.GnssSolution`` on ``/insproc/gnss``,
``insproc.MagSample`` on ``/insproc/mag``, ``insproc.TrajectoryState`` on
``/insproc/trajectory``).  JSON numbers are written with Python's shortest round-trip
representation, and the float64 ``time`` column is kept beside the integer ``timestamp``, so a
table comes back bit for bit (:func:`read_tables`); NaN is written as null.  The column order
is kept in the channel metadata (``columns``).

For viewers, GNSS solutions and trajectories are also written as ``foxglove.LocationFix``
(``/gnss/fix``, ``/trajectory/fix``: the Map panel, with the ENU position covariance from the
sigmas), and a trajectory as ``foxglove.PoseInFrame`` (``/trajectory/pose``) and
``foxglove.FrameTransform`` (``/tf``, ``enu`` -> ``base_link``): the 3D panel.  Poses are in a
local east-north-up frame at the first epoch (or a given origin), the body axes
forward-left-up (ROS REP-103), as in :mod:`insproc.io.exports`.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, Iterable

import numpy as np

from insproc.errors import DataError
from insproc.io.atomic import atomic_write
from insproc.io.mcap_stream import iter_batches

__all__ = ["TABLE_SCHEMAS", "table_kind", "write_tables", "read_tables", "FOXGLOVE_SCHEMAS",
           "trajectory_from_columns", "read_canonical_csv"]

#: table kind -> (schema name, topic)
TABLE_SCHEMAS: dict[str, tuple[str, str]] = {
    "imu": ("insproc.ImuSample", "/insproc/imu"),
    "gnss": ("insproc.GnssSolution", "/insproc/gnss"),
    "mag": ("insproc.MagSample", "/insproc/mag"),
    "trajectory": ("insproc.TrajectoryState", "/insproc/trajectory"),
}
_KIND_OF_SCHEMA = {v[0]: k for k, v in TABLE_SCHEMAS.items()}

_TIME = {"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0},
                                          "nsec": {"type": "integer", "minimum": 0}}}
_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}

#: Foxglove schemas (https://docs.foxglove.dev/docs/visualization/message-schemas), json
FOXGLOVE_SCHEMAS: dict[str, dict] = {
    "foxglove.LocationFix": {
        "title": "foxglove.LocationFix", "type": "object",
        "properties": {
            "timestamp": _TIME, "frame_id": {"type": "string"},
            "latitude": {"type": "number"}, "longitude": {"type": "number"},
            "altitude": {"type": "number"},
            "position_covariance": {"type": "array", "items": {"type": "number"},
                                    "minItems": 9, "maxItems": 9},
            "position_covariance_type": {"type": "integer"},
        },
    },
    "foxglove.PoseInFrame": {
        "title": "foxglove.PoseInFrame", "type": "object",
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _POSE},
    },
    "foxglove.FrameTransform": {
        "title": "foxglove.FrameTransform", "type": "object",
        "properties": {"timestamp": _TIME, "parent_frame_id": {"type": "string"},
                       "child_frame_id": {"type": "string"}, "translation": _VEC3,
                       "rotation": _QUAT},
    },
}

#: canonical columns that say which table a CSV holds
_KIND_COLUMNS = (
    ("trajectory", ("lat", "lon", "roll", "pitch", "yaw")),
    ("gnss", ("lat", "lon", "height")),
    ("imu", ("gyro_x",)),
    ("imu", ("dtheta_x",)),
    ("mag", ("mag_x",)),
)


def table_kind(columns: Iterable[str], source: str | None = None) -> str:
    """Which canonical table a set of column names is (trajectory, gnss, imu, mag)."""
    names = set(columns)
    if "time" in names:
        for kind, need in _KIND_COLUMNS:
            if all(n in names for n in need):
                return kind
    raise DataError("not a canonical table (no time with gyro_*, dtheta_*, mag_*, lat/lon/"
                    "height or a trajectory's roll/pitch/yaw columns)", source)


def _stamp(t: float) -> dict:
    ns = max(0, int(round(t * 1e9))) if math.isfinite(t) else 0
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _log_time(t: float) -> int:
    return max(0, int(round(t * 1e9))) if math.isfinite(t) else 0


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _dumps(obj: Any) -> bytes:
    return json.dumps(obj, allow_nan=False, separators=(",", ":")).encode()


def _local_poses(cols: dict[str, np.ndarray], origin) -> tuple[np.ndarray, np.ndarray]:
    """ENU positions and FLU-in-ENU quaternions (x, y, z, w) of a trajectory table."""
    from insproc.attitude import euler_to_dcm
    from insproc.io.exports import flu_enu_from_ned, local_enu

    lat, lon, h = (np.radians(cols["lat"]), np.radians(cols["lon"]), cols["height"])
    if origin is None:
        origin = (lat[0], lon[0], h[0])
    r = local_enu(lat, lon, h, origin)
    C_b_n = euler_to_dcm(np.radians(np.column_stack([cols["roll"], cols["pitch"], cols["yaw"]])))
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(flu_enu_from_ned(C_b_n)).as_quat()
    return r, q


def write_tables(path: str | os.PathLike[str], tables: list[tuple[str, dict[str, np.ndarray]]],
                 *, origin=None) -> None:
    """Write canonical tables to one MCAP file (json channels), atomically.

    Parameters
    ----------
    path : str or path-like
        Target ``.mcap``.
    tables : list of (kind, columns)
        ``kind`` one of :data:`TABLE_SCHEMAS`; ``columns`` canonical name -> (n,) float64 in
        the data contract's units (degrees for angles), ``time`` first.
    origin : (L, lambda, h), optional
        Origin of the local ENU frame of the poses [rad, rad, m]; default: the first epoch.
    """
    from mcap.writer import CompressionType, Writer

    with atomic_write(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="", library="insproc")
        sids: dict[str, int] = {}

        def schema(name: str, body: dict) -> int:
            if name not in sids:
                sids[name] = w.register_schema(name=name, encoding="jsonschema",
                                               data=json.dumps(body).encode())
            return sids[name]

        for kind, cols in tables:
            sname, topic = TABLE_SCHEMAS[kind]
            names = list(cols)
            body = {"title": sname, "type": "object",
                    "properties": {"timestamp": _TIME,
                                   **{n: {"type": ["number", "null"]} for n in names}}}
            cid = w.register_channel(topic=topic, message_encoding="json",
                                     schema_id=schema(sname, body),
                                     metadata={"columns": ",".join(names)})
            arrays = [np.asarray(cols[n], dtype=np.float64) for n in names]
            fix_id = pose_id = tf_id = None
            if kind in ("gnss", "trajectory"):
                fix_topic = "/gnss/fix" if kind == "gnss" else "/trajectory/fix"
                fix_id = w.register_channel(
                    topic=fix_topic, message_encoding="json",
                    schema_id=schema("foxglove.LocationFix", FOXGLOVE_SCHEMAS["foxglove.LocationFix"]))
            if kind == "trajectory":
                pose_id = w.register_channel(
                    topic="/trajectory/pose", message_encoding="json",
                    schema_id=schema("foxglove.PoseInFrame", FOXGLOVE_SCHEMAS["foxglove.PoseInFrame"]))
                tf_id = w.register_channel(
                    topic="/tf", message_encoding="json",
                    schema_id=schema("foxglove.FrameTransform",
                                     FOXGLOVE_SCHEMAS["foxglove.FrameTransform"]))
                r_enu, q = _local_poses(cols, origin)
            rows = np.column_stack(arrays).tolist() if arrays else []
            for k, row in enumerate(rows):
                t = row[names.index("time")]
                lt = _log_time(t)
                msg = {"timestamp": _stamp(t)}
                msg.update({n: _num(v) for n, v in zip(names, row)})
                w.add_message(cid, log_time=lt, publish_time=lt, data=_dumps(msg), sequence=k)
                if fix_id is not None:
                    sig = [cols.get(f"sigma_{c}") for c in "ned"]
                    cov = [0.0] * 9
                    ctype = 0
                    if all(s is not None for s in sig):
                        sn, se, sd = (float(s[k]) for s in sig)
                        if all(math.isfinite(x) for x in (sn, se, sd)):
                            cov[0], cov[4], cov[8] = se * se, sn * sn, sd * sd
                            ctype = 2     # diagonal known
                    fix = {"timestamp": _stamp(t), "frame_id": kind,
                           "latitude": _num(cols["lat"][k]), "longitude": _num(cols["lon"][k]),
                           "altitude": _num(cols["height"][k]),
                           "position_covariance": cov, "position_covariance_type": ctype}
                    w.add_message(fix_id, log_time=lt, publish_time=lt, data=_dumps(fix),
                                  sequence=k)
                if pose_id is not None:
                    pos = {a: float(v) for a, v in zip("xyz", r_enu[k])}
                    rot = {a: float(v) for a, v in zip("xyzw", q[k])}
                    w.add_message(pose_id, log_time=lt, publish_time=lt, sequence=k, data=_dumps(
                        {"timestamp": _stamp(t), "frame_id": "enu",
                         "pose": {"position": pos, "orientation": rot}}))
                    w.add_message(tf_id, log_time=lt, publish_time=lt, sequence=k, data=_dumps(
                        {"timestamp": _stamp(t), "parent_frame_id": "enu",
                         "child_frame_id": "base_link", "translation": pos, "rotation": rot}))
        w.finish()


def read_tables(path: str | os.PathLike[str]) -> list[tuple[str, dict[str, np.ndarray]]]:
    """The canonical tables of an MCAP written by :func:`write_tables`, in their column order.

    Returns an empty list for an MCAP without insproc tables (e.g. a ROS 2 log).
    """
    src = os.fspath(path)
    state: dict[int, tuple[str, list[str]]] = {}

    def wanted(schemas, channels):
        for c in channels.values():
            s = schemas.get(c.schema_id)
            if s is not None and s.name in _KIND_OF_SCHEMA and c.message_encoding == "json":
                names = [n for n in c.metadata.get("columns", "").split(",") if n]
                state[c.id] = (_KIND_OF_SCHEMA[s.name], names)
        return set(state)

    rows: dict[int, list[dict]] = {}
    for _schemas, _channels, batch in iter_batches(path, wanted):
        for cid, starts in batch.start.items():
            out = rows.setdefault(cid, [])
            for s, n in zip(starts.tolist(), batch.length[cid].tolist()):
                try:
                    out.append(json.loads(bytes(batch.buf[s:s + n])))
                except (ValueError, UnicodeDecodeError):
                    raise DataError(f"message {len(out)} on {_channels[cid].topic} is not JSON",
                                    src) from None
    tables = []
    for cid, (kind, names) in state.items():
        msgs = rows.get(cid, [])
        if not names:
            names = [k for k in (msgs[0] if msgs else {}) if k != "timestamp"]
        try:
            cols = {n: np.array([np.nan if m.get(n) is None else float(m[n]) for m in msgs],
                                dtype=np.float64) for n in names}
        except (TypeError, ValueError, AttributeError):
            raise DataError(f"a message of {TABLE_SCHEMAS[kind][1]} has a non-numeric field",
                            src) from None
        tables.append((kind, cols))
    return tables


def trajectory_from_columns(cols: dict[str, np.ndarray], source: str | None = None):
    """A Trajectory from canonical trajectory columns (degrees; the data contract's layout)."""
    from insproc.attitude import euler_to_dcm
    from insproc.timeseries import Trajectory

    def vec(names, scale=1.0):
        return np.column_stack([cols[n] for n in names]) * scale if all(n in cols for n in names) else None

    known = {"time", "lat", "lon", "height", "vel_n", "vel_e", "vel_d", "roll", "pitch", "yaw",
             "sigma_n", "sigma_e", "sigma_d", "sigma_vn", "sigma_ve", "sigma_vd",
             "sigma_roll", "sigma_pitch", "sigma_yaw"}
    return Trajectory(
        time=cols["time"], L_b=np.radians(cols["lat"]), lambda_b=np.radians(cols["lon"]),
        h_b=cols["height"], v_eb_n=vec(("vel_n", "vel_e", "vel_d")),
        C_b_n=euler_to_dcm(np.radians(vec(("roll", "pitch", "yaw")))),
        sigma_r_n=vec(("sigma_n", "sigma_e", "sigma_d")),
        sigma_v_n=vec(("sigma_vn", "sigma_ve", "sigma_vd")),
        sigma_euler=vec(("sigma_roll", "sigma_pitch", "sigma_yaw"), np.pi / 180.0),
        extra={k: v for k, v in cols.items() if k not in known}, source=source)


def read_canonical_csv(path: str) -> tuple[str, dict[str, np.ndarray]]:
    """A canonical CSV's kind and columns, float64 as written (checked by its reader first)."""
    import polars as pl

    from insproc.errors import DataError
    from insproc.io import csv as canonical

    try:
        header = pl.read_csv(path, n_rows=0).columns
    except Exception as exc:  # noqa: BLE001 - polars reports many kinds of bad files
        raise DataError(f"cannot read as CSV: {str(exc).splitlines()[0]}", source=path) from None
    kind = table_kind(header, path)
    reader = {"imu": canonical.read_imu, "gnss": canonical.read_gnss, "mag": canonical.read_mag,
              "trajectory": canonical.read_trajectory}[kind]
    reader(path)                    # the data contract's checks, with file and line
    frame = pl.read_csv(path, infer_schema_length=0)
    cols = {}
    for name in frame.columns:
        try:
            cols[name] = frame[name].cast(pl.Float64, strict=True).to_numpy().astype(np.float64)
        except Exception:  # noqa: BLE001
            raise DataError(f"column {name!r} is not numeric", source=path) from None
    return kind, cols
