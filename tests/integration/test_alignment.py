"""Coarse alignment on simulated static logs (static-10min scenario: 51.5 deg N, roll 1,
pitch -2, yaw 37 deg)."""

import numpy as np
import pytest

from insproc.nav.alignment import coarse_align, gyrocompass, heading_from_track, level
from insproc.sensors.grades import load_grade
from tests.integration.filter_harness import simulate


def _static(grade, seed):
    scen, sim = simulate("static-10min.yaml", seed, imu={"rate": "100 Hz", "kind": "rate", "grade": grade})
    return scen, sim


@pytest.mark.parametrize("grade", ["aviation", "tactical"])
def test_levelling_within_the_accelerometer_bias_limit(grade):
    scen, sim = _static(grade, 2)
    spec = load_grade(grade)
    res = coarse_align(sim.imu.time, sim.imu.accel, sim.imu.gyro, scen.L0,
                       accel_bias_sd=float(spec.accel_bias_sd.max()),
                       accel_noise_psd=float(spec.accel_noise_psd.max()),
                       gyro_bias_sd=float(spec.gyro_bias_sd.max()),
                       gyro_noise_psd=float(spec.gyro_noise_psd.max()))
    rec = sim.record["imu"]["errors"]
    e = rec["errors"]
    # the accelerometer error at rest: bias (run-to-run plus the mean in-run part) and the
    # scale-factor / cross-coupling matrix acting on gravity, both act as a bias here
    f_true = -sim.truth.C_b_n[0].T @ np.array([0.0, 0.0, 9.81])
    in_run = 0.5 * (np.array(rec["accel"]["in_run_bias_start_m_per_s2"])
                    + np.array(rec["accel"]["in_run_bias_end_m_per_s2"]))
    b_a = np.array(e["b_a_m_per_s2"]) + in_run + np.array(e["M_a_dimensionless"]) @ f_true
    limit = np.hypot(b_a[0], b_a[1]) / 9.81 + 1e-4          # |b_a| / g + 0.1 mrad
    assert abs(res.roll - np.radians(1.0)) <= limit
    assert abs(res.pitch - np.radians(-2.0)) <= limit
    if grade == "aviation":
        assert res.method == "levelling + gyrocompassing"
        err = np.angle(np.exp(1j * (res.yaw - np.radians(37.0))))
        assert abs(err) <= 3e-3                              # 3 mrad
        assert res.sigma_yaw < 3e-3
    else:
        assert res.yaw is None
        assert "gyrocompassing refused: predicted heading sigma" in res.notes[0]
        assert "deg/h" in res.notes[0]


def test_equations_on_exact_data():
    from insproc import earth
    from insproc.attitude import euler_to_dcm

    L = np.radians(51.5)
    for e in ([0.1, -0.2, 0.6], [-0.5, 0.3, -2.5], [0.0, 0.0, 3.0]):
        C = euler_to_dcm(e)
        f = -C.T @ earth.gravity_ned(L, 0.0)
        w = C.T @ earth.earth_rate_ned(L)
        r, p = level(f)
        assert r == pytest.approx(e[0], abs=1e-12) and p == pytest.approx(e[1], abs=1e-12)
        assert gyrocompass(w, r, p) == pytest.approx(e[2], abs=1e-9)


def test_heading_from_the_gnss_track():
    v = np.array([[0.1, 0.0, 0.0], [3.0, 3.0, 0.0], [6.0, 8.0, 0.0], [10.0, 0.0, 0.0]])
    psi, k = heading_from_track(v, min_speed=5.0)
    assert k == 2 and psi == pytest.approx(np.arctan2(8.0, 6.0))
    assert heading_from_track(v[:2], min_speed=5.0) is None


@pytest.mark.parametrize("grade", ["aviation", "tactical"])
def test_align_with_fine_alignment_on_the_static_log(grade):
    """The whole alignment (coarse, then the quasi-stationary filter) on the 10-minute static
    log: roll and pitch inside the accelerometer limit; aviation heading by gyrocompassing
    within 3 mrad, kept by the fine alignment; tactical gyrocompassing refused with its
    predicted sigma and the magnetometer used instead."""
    from insproc.attitude import dcm_to_euler
    from insproc.pipeline.align import align
    from insproc.pipeline.config import resolve_config

    scen, sim = _static(grade, 2)
    cfg = resolve_config({"imu": {"grade": grade}, "init": {"position": [51.5, -0.13, 30.0]},
                          "mag": {"declination": "1.0 deg"}})
    rec = align(cfg, sim.imu, None, load_grade(grade), scen.L0, mag=sim.mag)
    e = sim.record["imu"]["errors"]["errors"]
    f_true = -sim.truth.C_b_n[0].T @ np.array([0.0, 0.0, 9.81])
    b_a = np.array(e["b_a_m_per_s2"]) + np.array(e["M_a_dimensionless"]) @ f_true
    limit = np.hypot(b_a[0], b_a[1]) / 9.81 + 1e-4
    true = dcm_to_euler(sim.truth.C_b_n[0])
    assert rec["method"][-1].startswith("fine alignment")
    d = np.radians([rec["roll_deg"], rec["pitch_deg"], rec["yaw_deg"]]) - true
    d[2] = np.angle(np.exp(1j * d[2]))
    print(f"{grade}: fine roll/pitch/yaw errors {d * 1e3} mrad, limit {limit * 1e3:.3f} mrad; "
          f"sigma yaw coarse {rec['coarse']['sigma_yaw_deg']:.4f} fine {rec['sigma_yaw_deg']:.4f} deg")
    assert abs(d[0]) <= limit and abs(d[1]) <= limit
    if grade == "aviation":
        assert rec["method"][0] == "levelling + gyrocompassing"
        assert abs(d[2]) <= 3e-3
        # direct gyrocompassing is already at the gyro-bias limit here; the filter keeps it
        assert rec["sigma_yaw_deg"] <= rec["coarse"]["sigma_yaw_deg"]
        assert abs(d[2]) < 3 * np.radians(rec["sigma_yaw_deg"])
    else:
        assert any("gyrocompassing refused: predicted heading sigma" in n for n in rec["notes"])
        assert rec["method"][1].startswith("magnetic heading")
        assert abs(d[2]) < 3 * np.radians(rec["sigma_yaw_deg"])
