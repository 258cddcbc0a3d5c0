"""Redundant skewed IMU (five gyros, five accelerometers on a cone): parity-space fault
detection, identification and exclusion, and the navigation that follows."""

from __future__ import annotations

import numpy as np
import pytest

from insproc.estimation.forward import FilterSettings, run_forward
from insproc.integrity.redundant import detect_and_combine, least_squares_matrix, parity_matrix
from insproc.sensors.grades import load_grade
from insproc.sensors.redundant import SensorFault, cone_axes, skewed_outputs
from insproc.timeseries import ImuData
from tests.integration.filter_harness import errors, simulate, true_init

RATE = 100.0
H5 = cone_axes(5)
DEG_H = np.radians(1.0) / 3600.0


def test_parity_geometry():
    for m in (4, 5, 6, 8):
        H = cone_axes(m)
        V = parity_matrix(H)
        assert V.shape == (m - 3, m)
        np.testing.assert_allclose(V @ H, 0.0, atol=1e-12)
        np.testing.assert_allclose(V @ V.T, np.eye(m - 3), atol=1e-12)
        np.testing.assert_allclose(H.T @ H, (m / 3.0) * np.eye(3), atol=1e-12)  # isotropic cone
        x = np.array([0.3, -1.2, 9.81])
        np.testing.assert_allclose(least_squares_matrix(H) @ (H @ x), x, atol=1e-12)


def _synthetic(duration, rng, faults=(), noise=1e-3, bias=2e-3):
    t = np.arange(0.0, duration, 1.0 / RATE)
    x = np.column_stack([0.3 * np.sin(t / 7.0), 0.2 * np.cos(t / 11.0), 0.1 * np.sin(t / 5.0)])
    y, rec = skewed_outputs(t, x, H5, rng, noise_sd=noise, bias_sd=bias, faults=faults)
    # the combination carries the biases' part in the range of H: G b, whatever the subset
    return t, x + least_squares_matrix(H5) @ np.array(rec["bias"]), y


def test_no_false_alarm_in_an_hour_of_fault_free_data():
    rng = np.random.default_rng(7)
    t, x, y = _synthetic(3600.0, rng)
    res = detect_and_combine(t, y, H5, 1e-3, sensor="gyro")
    assert res.events == [] and np.all(res.excluded_from == -1)
    # the statistic behaves as chi-square(2): its mean is 2
    assert np.nanmean(res.statistic) == pytest.approx(2.0, rel=0.1)
    np.testing.assert_allclose(res.combined, x, atol=6 * 1e-3 / np.sqrt(5 / 3))


@pytest.mark.parametrize("fault", [
    SensorFault(index=2, kind="step", start=200.0, magnitude=0.01),
    SensorFault(index=4, kind="ramp", start=150.0, magnitude=1e-4),      # 0.01 after 100 s
    SensorFault(index=0, kind="stuck", start=300.0),
])
def test_fault_is_detected_identified_and_excluded(fault):
    rng = np.random.default_rng(11)
    t, x, y = _synthetic(600.0, rng, faults=(fault,))
    res = detect_and_combine(t, y, H5, 1e-3, sensor="gyro")
    assert len(res.events) == 1
    ev = res.events[0]
    assert ev.type == "redundant_sensor_fault" and ev.channel == f"gyro_{fault.index}"
    assert ev.action == "excluded"
    latency = ev.t_start - fault.start
    print(f"{fault.kind}: detected {latency:.1f} s after the onset; {ev.detail}")
    assert res.excluded_from[fault.index] >= 0
    assert [i for i in range(5) if res.excluded_from[i] >= 0] == [fault.index]
    assert -1.0 <= latency <= (60.0 if fault.kind == "ramp" else 3.0)
    # after the exclusion the combination is as good as four sensors allow
    after = t > ev.t_start + 1.0
    A = [i for i in range(5) if i != fault.index]
    sd_axis = 1e-3 * np.sqrt(np.diag(np.linalg.inv(H5[A].T @ H5[A])))
    err = res.combined[after] - x[after]
    assert np.all(np.abs(err) < 5.5 * sd_axis) and np.all(np.abs(err.mean(axis=0)) < 0.1 * sd_axis)


def test_navigation_after_a_gyro_step_and_an_accelerometer_ramp():
    """car-15min with an ideal IMU turned into five skewed gyros and five accelerometers with
    tactical-grade noise and biases; a 200 deg/h step on gyro 2 at 120 s and a 0.5 mg/s ramp on
    accelerometer 4 from 100 s (before the first 60 s outage at 175 s).  Over four noise
    realisations, the horizontal error in the outages after FDE is within 20 % of the
    fault-free runs' (the realisations alone scatter it by a factor of two, so a single pair
    says little); without the exclusion it is hundreds of metres."""
    scen, sim = simulate("car-15min.yaml", 1, imu={"rate": f"{RATE:g} Hz", "kind": "rate",
                                                   "grade": None})
    spec = load_grade("tactical")
    t = sim.imu.time
    sd_g = float(np.sqrt(np.max(spec.gyro_noise_psd) * RATE))
    sd_a = float(np.sqrt(np.max(spec.accel_noise_psd) * RATE))
    faults_g = (SensorFault(index=2, kind="step", start=120.0, magnitude=200 * DEG_H),)
    faults_a = (SensorFault(index=4, kind="ramp", start=100.0, magnitude=0.5e-3 * 9.80665),)
    in_outage = ((t >= 175.0) & (t <= 235.0)) | ((t >= 470.0) & (t <= 530.0))

    def run(seed: int, faulty: bool, fde: bool = True):
        rng = np.random.default_rng(seed)
        yg, _ = skewed_outputs(t, sim.imu.gyro, H5, rng, noise_sd=sd_g,
                               bias_sd=float(np.max(spec.gyro_bias_sd)), faults=faults_g if faulty else ())
        ya, _ = skewed_outputs(t, sim.imu.accel, H5, rng, noise_sd=sd_a,
                               bias_sd=float(np.max(spec.accel_bias_sd)), faults=faults_a if faulty else ())
        if fde:
            rg = detect_and_combine(t, yg, H5, sd_g, sensor="gyro")
            ra = detect_and_combine(t, ya, H5, sd_a, sensor="accel")
            g, a, events = rg.combined, ra.combined, rg.events + ra.events
        else:
            g, a, events = yg @ least_squares_matrix(H5).T, ya @ least_squares_matrix(H5).T, []
        imu = ImuData(time=t, gyro=g, accel=a, kind="rate")
        s = FilterSettings(spec=spec, l_ba_b=scen.gnss.l_ba_b, init_sigma_r_n=(0.02,) * 3,
                           init_sigma_v_n=(0.02,) * 3)
        res = run_forward(imu, true_init(sim.truth), s, gnss=sim.gnss)
        dr, _, _ = errors(res.trajectory, sim.truth)
        h = np.hypot(dr[:, 0], dr[:, 1])
        return float(np.sqrt(np.mean(h[in_outage] ** 2))), events

    clean, fixed = [], []
    for seed in (3, 4, 5, 6):
        c, ev_clean = run(seed, False)
        f, ev = run(seed, True)
        assert ev_clean == []
        assert sorted(e.channel for e in ev) == ["accel_4", "gyro_2"]
        gyro_ev = next(e for e in ev if e.channel == "gyro_2")
        accel_ev = next(e for e in ev if e.channel == "accel_4")
        assert 119.0 <= gyro_ev.t_start <= 123.0 and 100.0 <= accel_ev.t_start <= 110.0
        clean.append(c)
        fixed.append(f)
    raw, _ = run(3, True, fde=False)
    print(f"outage RMS [m] per seed: fault-free {np.round(clean, 3)}, faults with FDE "
          f"{np.round(fixed, 3)}; faults without FDE (seed 3) {raw:.1f}")
    assert abs(np.mean(fixed) - np.mean(clean)) <= 0.2 * np.mean(clean)
    assert raw > 20.0 * np.mean(clean)
