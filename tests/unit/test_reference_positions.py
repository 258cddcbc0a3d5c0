"""io.reference (layouts of references as users have them) and report.metrics.compare_positions
on a synthetic straight drive with a known solution error."""

from __future__ import annotations

import json

import numpy as np
import pytest

from insproc import earth
from insproc.errors import DataError
from insproc.io.reference import read_reference, reference_layout
from insproc.report.metrics import compare, compare_positions
from insproc.timeseries import GnssData, Trajectory

L0, LAM0, H0 = np.radians(47.3), np.radians(8.5), 420.0
SPEED_M_S = 10.0
HEADING = np.radians(60.0)


def _drive(t):
    """A straight drive north-east at 10 m/s (exact curvilinear positions)."""
    R_N, R_E = earth.radii_of_curvature(np.full(t.shape, L0))
    v_n = SPEED_M_S * np.array([np.cos(HEADING), np.sin(HEADING), 0.0])
    L = L0 + v_n[0] * t / (R_N + H0)
    lam = LAM0 + v_n[1] * t / ((R_E + H0) * np.cos(L0))
    return L, lam, np.full(t.shape, H0), np.tile(v_n, (t.size, 1))


def _trajectory(t, north_error_m=0.0, yaw_error=0.0):
    L, lam, h, v = _drive(t)
    R_N, _ = earth.radii_of_curvature(L)
    from insproc.attitude import euler_to_dcm

    C = euler_to_dcm(np.column_stack([np.zeros_like(t), np.zeros_like(t),
                                      np.full(t.shape, HEADING + yaw_error)]))
    return Trajectory(time=t, L_b=L + north_error_m / (R_N + h), lambda_b=lam, h_b=h, v_eb_n=v,
                      C_b_n=C, source="solution")


def _positions_file(path, t, header, sep=",", comment_lines=(), units_row=None, rad=False):
    L, lam, h, _ = _drive(t)
    to = (lambda x: x) if rad else np.degrees
    rows = list(comment_lines) + [sep.join(header)]
    if units_row is not None:
        rows.append(sep.join(units_row))
    rows += [sep.join((f"{a:.3f}", f"{to(b):.12f}", f"{to(c):.12f}", f"{d:.4f}"))
             for a, b, c, d in zip(t, L, lam, h)]
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("header,sep,extra", [
    (("GPSTime", "Latitude", "Longitude", "H-Ell"), " ", {}),
    (("GPSTime(sec)", "Latitude(deg)", "Longitude(deg)", "H-Ell(m)"), "\t", {}),
    (("time", "latitude_deg", "longitude_deg", "altitude_m"), ",", {}),
    (("Time [s]", "Lat [rad]", "Lon [rad]", "Height [m]"), ";", {"rad": True}),
    (("t", "lat", "lng", "alt"), " ", {"comment_lines": ("# exported by a logger", "# WGS84")}),
    (("GPSTime", "Latitude", "Longitude", "H-Ell"), " ", {"units_row": ("(sec)", "(deg)", "(deg)", "(m)")}),
])
def test_recognised_headers_read_the_positions(tmp_path, header, sep, extra):
    t = np.arange(0.0, 20.0, 0.2)
    path = _positions_file(tmp_path / "ref.txt", t, header, sep, **extra)
    ref, layout = read_reference(path)
    assert layout.kind == "positions" and layout.description.startswith("recognised header")
    L, lam, h, _ = _drive(t)
    R_N, R_E = earth.radii_of_curvature(L)
    assert np.allclose(ref.time, t, atol=1e-9)
    assert np.max(np.abs(ref.L_a - L) * R_N) < 1e-4          # 12 decimals of a degree ~ 0.1 mm
    assert np.max(np.abs(ref.lambda_a - lam) * R_E) < 1e-4
    assert np.allclose(ref.h_a, h)


def test_canonical_layouts(tmp_path):
    t = np.arange(0.0, 5.0, 1.0)
    path = _positions_file(tmp_path / "gnss.csv", t, ("time", "lat", "lon", "height"))
    assert reference_layout(path).description.startswith("canonical positions")
    rows = ["time,lat,lon,height,vel_n,vel_e,vel_d,roll,pitch,yaw", "0,47,8,400,0,0,0,0,0,0",
            "1,47,8,400,0,0,0,0,0,0"]
    (tmp_path / "traj.csv").write_text("\n".join(rows) + "\n")
    ref, layout = read_reference(tmp_path / "traj.csv")
    assert layout.kind == "trajectory" and isinstance(ref, Trajectory)
    (tmp_path / "log.nmea").write_text("")
    assert reference_layout(tmp_path / "log.nmea").reader == "nmea"


def test_rtklib_solution_by_content(tmp_path):
    """An RTKLIB solution without the .pos suffix: the % header makes it one."""
    t = np.arange(0.0, 10.0, 1.0)
    L, lam, h, _ = _drive(t)
    lines = ["% program   : RTKLIB ver.2.4.3",
             "%  GPST          latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   "
             "sdu(m)  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio"]
    lines += [f"2300 {a:10.3f}   {np.degrees(b):.9f}   {np.degrees(c):.9f}  {d:9.4f}   1  12   "
              "0.0050   0.0040   0.0100   0.0000   0.0000   0.0000   0.00  999.9"
              for a, b, c, d in zip(t, L, lam, h)]
    (tmp_path / "rover.txt").write_text("\n".join(lines) + "\n")
    ref, layout = read_reference(tmp_path / "rover.txt")
    assert layout.reader == "rtklib"
    assert np.allclose(ref.time, t) and np.all(ref.fix == 4)


@pytest.mark.parametrize("header,fragment", [
    (("epoch", "phi", "lam", "hgt"), "truth.format"),
    (("GPSTime", "Latitude", "Longitude", "H-Ell", "Altitude"), "names height twice"),
])
def test_unknown_or_ambiguous_headers_are_refused(tmp_path, header, fragment):
    path = tmp_path / "ref.csv"
    path.write_text(",".join(header) + "\n" + ",".join("1" for _ in header) + "\n")
    with pytest.raises(DataError, match=fragment) as info:
        read_reference(path)
    assert "ref.csv" in str(info.value)


def test_a_column_map_reads_any_layout(tmp_path):
    t = np.arange(0.0, 5.0, 1.0)
    path = _positions_file(tmp_path / "odd.csv", t, ("a", "b", "c", "d"), "|")
    cm = {"columns": {"time": "a", "lat": "b", "lon": "c", "height": "d"}, "delimiter": "|"}
    ref, layout = read_reference(path, cm)
    assert layout.description == "truth.format" and np.allclose(ref.time, t)


def test_positions_only_comparison_with_outages_and_rtk_float_epochs():
    """Solution 0.7 m north of the truth; reference at 1 Hz with float epochs 20 m off in
    25..35 s: only the fixed epochs count; in the outage window the velocity and yaw maxima
    are None, not 0."""
    t = np.arange(0.0, 60.0, 0.01)
    sol = _trajectory(t, north_error_m=0.7)
    tr = np.arange(0.0, 60.0, 1.0)
    L, lam, h, _ = _drive(tr)
    fix = np.where((tr >= 25) & (tr <= 35), 5.0, 4.0)
    R_N, _ = earth.radii_of_curvature(L)
    L = np.where(fix == 5, L + 20.0 / (R_N + h), L)
    ref = GnssData(time=tr, L_a=L, lambda_a=lam, h_a=h, fix=fix, source="rtk")
    comp = compare(sol, ref, outages=[(40.0, 50.0)])
    st = comp.stats
    assert st["position"]["north"]["mean_m"] == pytest.approx(0.7, abs=1e-6)
    assert st["position"]["horizontal"]["max_m"] == pytest.approx(0.7, abs=1e-6)
    assert comp.info["compared_epochs"] == int(np.sum(fix == 4))
    assert "RTK fixed epochs only" in comp.info["reference_fix"]
    assert comp.info["reference_gaps_s"] == [[24.0, 36.0]]
    (o,) = st["outages"]
    assert o["horizontal"]["max_m"] == pytest.approx(0.7, abs=1e-6)
    assert o["velocity_horizontal_max_m_s"] is None and o["yaw_max_abs_deg"] is None
    assert st["velocity"] is None and st["attitude"] is None and set(st["omitted"]) == {
        "velocity", "attitude"}
    text = json.dumps(comp.to_dict(arrays=True), allow_nan=False)
    assert "dv_n_m_s" not in text and "d_euler_rad" not in text


def test_positions_only_refuses_a_reference_beside_the_trajectory():
    sol = _trajectory(np.arange(0.0, 10.0, 0.01))
    tr = np.arange(100.0, 110.0, 1.0)
    L, lam, h, _ = _drive(tr)
    with pytest.raises(DataError, match="do not overlap"):
        compare_positions(sol, GnssData(time=tr, L_a=L, lambda_a=lam, h_a=h))


def test_inertial_explorer_export_with_a_preamble(tmp_path):
    """A preamble of project lines, the header with its units split off by whitespace, a
    units row, then the epochs: the columns by index from the header found above the data."""
    t = np.arange(0.0, 10.0, 0.5)
    L, lam, h, _ = _drive(t)
    lines = ["Project:     drive-07", "Program:     Inertial Explorer Version 8.90",
             "Source:      GNSS/INS Epochs (Smoothed TC Combined)", "",
             "     GPSTime [sec]     Latitude [deg]    Longitude [deg]  H-Ell [m]  Q",
             "        (sec)              (deg)              (deg)         (m)",]
    lines += [f"{a:14.3f} {np.degrees(b):18.10f} {np.degrees(c):18.10f} {d:10.4f}  1"
              for a, b, c, d in zip(t, L, lam, h)]
    (tmp_path / "ie.txt").write_text("\n".join(lines) + "\n")
    ref, layout = read_reference(tmp_path / "ie.txt")
    assert layout.description.startswith("recognised header (line 5, ")
    assert layout.column_map["columns"] == {"time": 0, "lat": 1, "lon": 2, "height": 3}
    assert np.allclose(ref.time, t) and np.allclose(ref.h_a, h)
    assert np.max(np.abs(ref.L_a - L)) < 1e-10
