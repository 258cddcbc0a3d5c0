"""Trajectory exports (TUM, KITTI, GeoJSON, KML, GPX) and their agreement with evo."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from insproc.attitude import euler_to_dcm
from insproc.earth import radii_of_curvature
from insproc.io.exports import (flu_enu_from_ned, local_enu, write_geojson, write_gpx,
                                write_kitti, write_kml, write_tum)
from insproc.report.metrics import compare
from insproc.timeseries import Trajectory

ATOL_EVO_M = 1e-3        # 1 mm: evo_ape RMSE against insproc's own 3-D RMS
ATOL_POSE_M = 1e-6       # TUM/KITTI positions are written to 1 um


def _circle(n=600, dt=0.1, radius=100.0, offset_ned=None, t0=1.7e9):
    """A car on a circle at 45 N (yaw along the track), optionally displaced [m, NED]."""
    t = t0 + dt * np.arange(n)
    psi = 0.02 * (t - t0)
    north, east = radius * np.sin(psi), radius * (1 - np.cos(psi))
    down = np.zeros(n)
    if offset_ned is not None:
        north, east, down = north + offset_ned[:, 0], east + offset_ned[:, 1], down + offset_ned[:, 2]
    L0, lam0, h0 = np.radians(45.0), np.radians(7.0), 300.0
    R_N, R_E = radii_of_curvature(L0)
    L = L0 + north / (R_N + h0)
    lam = lam0 + east / ((R_E + h0) * np.cos(L0))
    euler = np.column_stack([np.zeros(n), np.zeros(n), psi])
    v = np.column_stack([2.0 * np.cos(psi), 2.0 * np.sin(psi), np.zeros(n)])
    return Trajectory(time=t, L_b=L, lambda_b=lam, h_b=h0 - down, v_eb_n=v,
                      C_b_n=euler_to_dcm(euler))


def test_tum_and_kitti_poses(tmp_path):
    traj = _circle(50)
    write_tum(traj, tmp_path / "t.tum")
    write_kitti(traj, tmp_path / "t.kitti")
    tum = np.loadtxt(tmp_path / "t.tum")
    kitti = np.loadtxt(tmp_path / "t.kitti")
    assert tum.shape == (50, 8) and kitti.shape == (50, 12)
    np.testing.assert_allclose(tum[0, 1:4], 0.0, atol=ATOL_POSE_M)
    # yaw 0 (north): body forward = ENU y, body left = ENU -x -> 90 deg about up
    np.testing.assert_allclose(tum[0, 4:], [0, 0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-12)
    C = kitti[:, [0, 1, 2, 4, 5, 6, 8, 9, 10]].reshape(-1, 3, 3)
    np.testing.assert_allclose(C, flu_enu_from_ned(traj.C_b_n), atol=1e-11)
    r = local_enu(traj.L_b, traj.lambda_b, traj.h_b, (traj.L_b[0], traj.lambda_b[0], traj.h_b[0]))
    np.testing.assert_allclose(kitti[:, [3, 7, 11]], r, atol=ATOL_POSE_M)
    np.testing.assert_allclose(tum[:, 1:4], r, atol=ATOL_POSE_M)
    np.testing.assert_array_equal(tum[:, 0], np.round(traj.time, 6))
    # 4 s on a 100 m circle at 0.02 rad/s: east ~ 100 (1 - cos 0.08), north ~ 100 sin 0.08
    np.testing.assert_allclose(r[40, :2], [100 * (1 - np.cos(0.08)), 100 * np.sin(0.08)], atol=1e-3)


def test_map_tracks(tmp_path):
    traj = _circle(30)
    write_geojson(traj, tmp_path / "t.geojson")
    write_kml(traj, tmp_path / "t.kml", name="a & b")
    write_gpx(traj, tmp_path / "t.gpx")
    gj = json.loads((tmp_path / "t.geojson").read_text())
    coords = np.array(gj["features"][0]["geometry"]["coordinates"])
    assert gj["type"] == "FeatureCollection" and coords.shape == (30, 3)
    np.testing.assert_allclose(coords[:, 0], np.degrees(traj.lambda_b), atol=1e-9)
    np.testing.assert_allclose(coords[:, 1], np.degrees(traj.L_b), atol=1e-9)
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    kml = ET.parse(tmp_path / "t.kml").getroot()
    assert kml.find(".//k:name", ns).text == "a & b"
    pts = kml.find(".//k:coordinates", ns).text.split()
    assert len(pts) == 30 and float(pts[0].split(",")[1]) == pytest.approx(45.0, abs=1e-9)
    gns = {"g": "http://www.topografix.com/GPX/1/1"}
    gpx = ET.parse(tmp_path / "t.gpx").getroot()
    trkpts = gpx.findall(".//g:trkpt", gns)
    assert len(trkpts) == 30 and float(trkpts[0].get("lat")) == pytest.approx(45.0, abs=1e-9)
    assert trkpts[0].find("g:time", gns).text == "2023-11-14T22:13:20.000Z"
    write_geojson(traj, tmp_path / "thin.geojson", max_points=10)
    thin = json.loads((tmp_path / "thin.geojson").read_text())
    assert len(thin["features"][0]["geometry"]["coordinates"]) <= 11


def _evo_ape() -> str | None:
    exe = Path(sys.executable).with_name("evo_ape")
    return str(exe) if exe.exists() else shutil.which("evo_ape")


def test_tum_export_evaluated_by_evo_ape_gives_insproc_rms(tmp_path):
    pytest.importorskip("evo")
    exe = _evo_ape()
    if exe is None:
        pytest.skip("evo_ape not installed")
    truth = _circle()
    k = np.arange(len(truth))
    err = np.column_stack([0.8 * np.sin(0.05 * k), 0.5 * np.cos(0.03 * k) + 0.3, 0.2 * np.sin(0.1 * k)])
    est = _circle(offset_ned=err)
    origin = (truth.L_b[0], truth.lambda_b[0], truth.h_b[0])
    write_tum(truth, tmp_path / "ref.tum", origin=origin)
    write_tum(est, tmp_path / "est.tum", origin=origin)
    env = {**os.environ, "MPLBACKEND": "Agg", "HOME": str(tmp_path)}
    run = subprocess.run([exe, "tum", str(tmp_path / "ref.tum"), str(tmp_path / "est.tum"),
                          "--no_warnings"], capture_output=True, text=True, env=env, timeout=120)
    assert run.returncode == 0, run.stderr
    rmse = float(re.search(r"rmse\s+([0-9.eE+-]+)", run.stdout).group(1))
    ours = compare(est, truth).stats["position"]["3d"]["rms_m"]
    assert ours == pytest.approx(float(np.sqrt(np.mean(np.sum(err**2, axis=1)))), abs=1e-3)
    assert abs(rmse - ours) < ATOL_EVO_M
