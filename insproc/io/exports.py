"""Trajectory exports: TUM and KITTI pose files (for evo), GeoJSON, KML and GPX tracks.

Pose files are in a local east-north-up frame (x east, y north, z up) at an origin, by default
the trajectory's first epoch, and the body axes are forward-left-up (ROS REP-103): the pose is
the rotation ``C_flu_enu = T_ned_enu C_b_n T_flu_frd`` and the position the exact ENU offset
(ECEF difference rotated at the origin, no small-angle approximation).  A solution and its
reference must be exported with the same origin to be compared (evo_ape without alignment then
gives the 3-D position RMS of :func:`insproc.report.metrics.compare`).

- TUM: ``time x y z qx qy qz qw`` per line (Hamilton quaternion, scalar last).
- KITTI: the first three rows of ``[C | r]``, row by row (12 numbers per line, no time).
- GeoJSON (RFC 7946): a FeatureCollection with one LineString of [lon, lat, height].
- KML: a Placemark LineString (``clampToGround``: KML altitudes are above mean sea level,
  not the ellipsoid).
- GPX 1.1: one track; ``<time>`` only when the time is Unix seconds (after 2001), since GPS
  seconds of week or seconds from the start carry no date.
"""

from __future__ import annotations

import json
import os
from datetime import datetime, timezone
from xml.sax.saxutils import escape

import numpy as np

from insproc.earth import C_e_n, llh_to_ecef
from insproc.io.atomic import atomic_write
from insproc.timeseries import Trajectory

__all__ = ["EXPORT_FORMATS", "local_enu", "flu_enu_from_ned", "write_export", "write_tum",
           "write_kitti", "write_geojson", "write_kml", "write_gpx"]

#: NED -> ENU axes (v_enu = T v_ned); FLU -> FRD body axes (v_frd = F v_flu)
T_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
T_FLU_FRD = np.diag([1.0, -1.0, -1.0])
#: Unix times after this are taken as dates (2001-09-09) [s]
UNIX_AFTER_S = 1.0e9


def local_enu(L, lam, h, origin) -> np.ndarray:
    """East, north, up offsets [m], (n, 3), of points from ``origin = (L0, lambda0, h0)`` [rad, m]."""
    L0, lam0, h0 = (float(x) for x in origin)
    d = llh_to_ecef(L, lam, h) - llh_to_ecef(L0, lam0, h0)
    ned = np.einsum("ij,...j->...i", C_e_n(L0, lam0), d)
    return ned @ T_NED_ENU.T


def flu_enu_from_ned(C_b_n: np.ndarray) -> np.ndarray:
    """Body(FLU)-to-ENU matrices from body(FRD)-to-NED ``C_b_n``, (..., 3, 3)."""
    return T_NED_ENU @ C_b_n @ T_FLU_FRD


def _poses(traj: Trajectory, origin):
    if origin is None:
        origin = (traj.L_b[0], traj.lambda_b[0], traj.h_b[0])
    return local_enu(traj.L_b, traj.lambda_b, traj.h_b, origin), flu_enu_from_ned(traj.C_b_n)


def write_tum(traj: Trajectory, path, origin=None) -> None:
    """TUM pose file: ``time x y z qx qy qz qw`` (ENU, FLU body; see the module docstring)."""
    from scipy.spatial.transform import Rotation

    r, C = _poses(traj, origin)
    q = Rotation.from_matrix(C).as_quat()          # x, y, z, w
    data = np.column_stack([traj.time, r, q])
    with atomic_write(path, "w") as fh:
        fh.write("# timestamp x y z q_x q_y q_z q_w (insproc: ENU at the origin, FLU body)\n")
        np.savetxt(fh, data, fmt=["%.9f"] + ["%.6f"] * 3 + ["%.12f"] * 4)


def write_kitti(traj: Trajectory, path, origin=None) -> None:
    """KITTI pose file: 12 numbers ``C[0,:] r0 C[1,:] r1 C[2,:] r2`` per epoch."""
    r, C = _poses(traj, origin)
    rows = np.concatenate([C, r[:, :, None]], axis=2).reshape(len(traj), 12)
    with atomic_write(path, "w") as fh:
        np.savetxt(fh, rows, fmt="%.12g")


def _thin(traj: Trajectory, max_points: int | None) -> Trajectory:
    if max_points is None or len(traj) <= max_points:
        return traj
    k = int(np.ceil(len(traj) / max_points))
    idx = np.unique(np.r_[np.arange(0, len(traj), k), len(traj) - 1])
    return traj.take(idx)


def _lonlath(traj: Trajectory) -> np.ndarray:
    return np.column_stack([np.degrees(traj.lambda_b), np.degrees(traj.L_b), traj.h_b])


def write_geojson(traj: Trajectory, path, name: str = "insproc trajectory",
                  max_points: int | None = None) -> None:
    """GeoJSON FeatureCollection with the track as one LineString [lon, lat, height]."""
    t = _thin(traj, max_points)
    coords = [[round(x, 9), round(y, 9), round(z, 4)] for x, y, z in _lonlath(t).tolist()]
    doc = {"type": "FeatureCollection", "features": [{
        "type": "Feature",
        "properties": {"name": name, "start_s": float(traj.time[0]), "end_s": float(traj.time[-1]),
                       "epochs": len(traj), "points": len(t)},
        "geometry": {"type": "LineString", "coordinates": coords}}]}
    with atomic_write(path, "w") as fh:
        json.dump(doc, fh, separators=(",", ":"))
        fh.write("\n")


def write_kml(traj: Trajectory, path, name: str = "insproc trajectory",
              max_points: int | None = None) -> None:
    """KML document with the track as a LineString."""
    t = _thin(traj, max_points)
    coords = " ".join(f"{x:.9f},{y:.9f},{z:.3f}" for x, y, z in _lonlath(t).tolist())
    text = ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
            f"<name>{escape(name)}</name>"
            '<Style id="track"><LineStyle><color>ff0000ff</color><width>3</width></LineStyle>'
            "</Style>"
            f"<Placemark><name>{escape(name)}</name><styleUrl>#track</styleUrl>"
            "<LineString><tessellate>1</tessellate><altitudeMode>clampToGround</altitudeMode>"
            f"<coordinates>{coords}</coordinates></LineString></Placemark>"
            "</Document></kml>\n")
    with atomic_write(path, "w") as fh:
        fh.write(text)


def write_gpx(traj: Trajectory, path, name: str = "insproc trajectory",
              max_points: int | None = None) -> None:
    """GPX 1.1 track (ellipsoidal height as ``ele``; ``time`` for Unix-second time bases)."""
    t = _thin(traj, max_points)
    dated = bool(np.all(t.time > UNIX_AFTER_S))
    parts = ['<?xml version="1.0" encoding="UTF-8"?>\n'
             '<gpx version="1.1" creator="insproc" xmlns="http://www.topografix.com/GPX/1/1">'
             f"<trk><name>{escape(name)}</name><trkseg>"]
    for (lon, lat, h), tk in zip(_lonlath(t).tolist(), t.time.tolist()):
        when = ""
        if dated:
            stamp = datetime.fromtimestamp(tk, tz=timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%f")
            when = f"<time>{stamp[:-3]}Z</time>"
        parts.append(f'<trkpt lat="{lat:.9f}" lon="{lon:.9f}"><ele>{h:.3f}</ele>{when}</trkpt>')
    parts.append("</trkseg></trk></gpx>\n")
    with atomic_write(path, "w") as fh:
        fh.write("".join(parts))


#: file suffix -> writer
EXPORT_FORMATS = {
    ".tum": write_tum, ".kitti": write_kitti, ".geojson": write_geojson, ".kml": write_kml,
    ".gpx": write_gpx,
}


def write_export(traj: Trajectory, path: str | os.PathLike[str], origin=None) -> str:
    """Write ``traj`` in the format named by the file suffix; returns the format's suffix."""
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix == ".json":
        suffix = ".geojson"
    writer = EXPORT_FORMATS[suffix]
    if suffix in (".tum", ".kitti"):
        writer(traj, path, origin=origin)
    else:
        writer(traj, path)
    return suffix
