"""Input integrity checks (insproc.integrity.inputs): every fault type injected into
simulated logs is found with its time span; the clean logs give no finding.

The logs are a short simulated car drive (tactical IMU at 200 Hz as increments, 1 Hz
RTK-like GNSS with velocities, 10 Hz magnetometer).  Faults are injected into copies of the
arrays; the expected spans come from the injection, never from the checker.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from insproc.earth import radii_of_curvature
from insproc.integrity import (
    EVENT_TYPES,
    IntegrityEvent,
    InputCheckThresholds,
    check_gnss,
    check_imu,
    check_inputs,
    check_mag,
    check_time,
    events_summary,
    exclusion_mask,
)
from insproc.integrity.events import cap_events, verdict
from insproc.integrity.inputs import chi2_3_isf
from insproc.io.csv import write_imu
from insproc.io.rawcsv import read_imu_raw
from insproc.sensors.grades import load_grade
from insproc.units import G0

SCENARIO = {
    "name": "integrity-car", "seed": 7,
    "start": {"time": "100 s", "position": [51.5, -0.1, 50], "heading": "30 deg"},
    "platform": "car",
    "imu": {"rate": "200 Hz", "kind": "increment", "grade": "tactical"},
    "gnss": {"rate": "1 Hz", "lever_arm": [0.5, -0.3, -1.2], "sigma": [0.02, 0.02, 0.04],
             "velocity_sigma": "0.02 m/s"},
    "mag": {"rate": "10 Hz", "declination": "0.5 deg", "inclination": "66.4 deg",
            "intensity": "48.9 uT", "noise": "0.3 uT"},
    "segments": [
        {"stationary": {"duration": "20 s"}},
        {"accelerate": {"speed": "15 m/s", "acceleration": "1.5 m/s^2"}},
        {"cruise": {"duration": "30 s"}},
        {"turn": {"angle": "90 deg", "rate": "10 deg/s"}},
        {"cruise": {"duration": "20 s"}},
        {"stop": {"acceleration": "2 m/s^2"}},
        {"stationary": {"duration": "10 s"}},
    ],
}
DT_IMU_S = 0.005          # 200 Hz
HALF_SAMPLE_S = 0.5 * DT_IMU_S


@pytest.fixture(scope="module")
def sim():
    from insproc.cli.common import scenario_error_loader
    from insproc.pipeline.scenario import resolve_scenario, run_scenario

    return run_scenario(resolve_scenario(SCENARIO), load_errors=scenario_error_loader)


@pytest.fixture(scope="module")
def spec():
    return load_grade("tactical")


def _imu_arrays(sim):
    imu = sim.imu
    return imu.time.copy(), imu.gyro.copy(), imu.accel.copy()


def _of(events, kind, sensor=None, channel=None):
    return [e for e in events if e.type == kind and (sensor is None or e.sensor == sensor)
            and (channel is None or e.channel == channel)]


def _findings(events):
    return [e for e in events if e.severity != "info"]


# ------------------------------------------------------------------------------------------
# the clean logs


def test_clean_logs_have_no_events(sim, spec):
    report = check_inputs(sim.imu, sim.gnss, sim.mag, imu_spec=spec)
    assert report.events == ()
    assert report.verdict == "clean"
    assert report.sensors["imu"]["samples"] == len(sim.imu)
    assert report.sensors["imu"]["rate_hz"] == pytest.approx(1.0 / DT_IMU_S)
    assert "intensity" in report.sensors["mag"]["model"]


def test_clean_logs_without_spec_or_velocities_have_no_events(sim):
    g = sim.gnss
    events = check_imu(sim.imu.time, sim.imu.gyro, sim.imu.accel, kind="increment")
    events += check_gnss(g.time, g.L_a, g.lambda_a, g.h_a, sigma_r_n=g.sigma_r_n)
    assert events == []


# ------------------------------------------------------------------------------------------
# IMU faults


def test_gyro_stuck_for_5_s(sim, spec):
    t, gyro, accel = _imu_arrays(sim)
    k0 = int(np.searchsorted(t, 150.0))
    n = int(round(5.0 / DT_IMU_S))
    gyro[k0:k0 + n, 1] = gyro[k0, 1] + 1e-7               # stuck at a value of its own
    events = check_imu(t, gyro, accel, kind="increment", spec=spec)
    stuck = _of(events, "stuck")
    assert len(stuck) == 1 and stuck[0].channel == "dtheta_y"
    assert stuck[0].t_start == pytest.approx(t[k0], abs=HALF_SAMPLE_S)
    assert stuck[0].t_end == pytest.approx(t[k0 + n - 1], abs=HALF_SAMPLE_S)
    assert stuck[0].samples == n
    assert stuck[0].severity == "error"
    assert _findings(events) == stuck


def test_short_constant_stretch_is_not_stuck(sim, spec):
    t, gyro, accel = _imu_arrays(sim)
    k0 = int(np.searchsorted(t, 150.0))
    gyro[k0:k0 + 100, 0] = gyro[k0, 0]                  # 0.5 s < stuck_min_duration
    assert _of(check_imu(t, gyro, accel, kind="increment", spec=spec), "stuck") == []


def _saturating_accel(sim, limit):
    """Rate-kind IMU with a manoeuvre pulse on accel x clipped at +limit; the clipped span."""
    t = sim.imu.time
    f_ib_b, omega_ib_b = sim.imu.as_rates()
    f = f_ib_b.copy()
    tc, width = 140.0, 0.6
    pulse = (np.abs(t - tc) < width / 2) * 3.0 * limit * np.cos(np.pi * (t - tc) / width)
    f[:, 0] += pulse
    clipped = f[:, 0] > limit
    f[:, 0] = np.minimum(f[:, 0], limit)
    idx = np.flatnonzero(clipped)
    return t, omega_ib_b.copy(), f, idx


def test_accelerometer_saturating_at_2_g(sim, spec):
    limit = 2.0 * G0
    t, gyro, accel, idx = _saturating_accel(sim, limit)
    spec_2g = spec.replace(accel_range=np.full(3, limit), accel_quantization=np.zeros(3))
    events = check_imu(t, gyro, accel, kind="rate", spec=spec_2g)
    sat = _of(events, "saturation")
    assert len(sat) == 1 and sat[0].channel == "accel_x"
    assert sat[0].t_start == pytest.approx(t[idx[0]], abs=HALF_SAMPLE_S)
    assert sat[0].t_end == pytest.approx(t[idx[-1]], abs=HALF_SAMPLE_S)
    assert sat[0].samples == idx.size
    assert _findings(events) == sat


def test_saturation_without_a_range_is_seen_as_a_flat_top(sim):
    t, gyro, accel, idx = _saturating_accel(sim, 2.0 * G0)
    sat = _of(check_imu(t, gyro, accel, kind="rate", spec=None), "saturation")
    assert len(sat) == 1 and sat[0].channel == "accel_x"
    assert sat[0].t_start == pytest.approx(t[idx[0]], abs=HALF_SAMPLE_S)
    assert sat[0].t_end == pytest.approx(t[idx[-1]], abs=HALF_SAMPLE_S)


def test_value_beyond_the_range_is_out_of_range(sim, spec):
    t, gyro, accel = _imu_arrays(sim)
    k = int(np.searchsorted(t, 130.0))
    gyro[k, 2] = 2.0 * spec.gyro_range[2] * DT_IMU_S   # an increment worth twice the range
    events = check_imu(t, gyro, accel, kind="increment", spec=spec)
    bad = _of(events, "out_of_range")
    assert [(e.channel, e.t_start, e.t_end) for e in bad] == [("dtheta_z", t[k], t[k])]


def test_imu_gap_of_2_s(sim, spec):
    t, gyro, accel = _imu_arrays(sim)
    a = int(np.searchsorted(t, 160.0))
    b = a + int(round(2.0 / DT_IMU_S))
    keep = np.r_[0:a, b:t.size]
    events = check_imu(t[keep], gyro[keep], accel[keep], kind="increment", spec=spec)
    gaps = _of(events, "gap")
    assert len(gaps) == 1
    assert gaps[0].t_start == t[a - 1] and gaps[0].t_end == t[b]
    assert gaps[0].t_end - gaps[0].t_start == pytest.approx(2.0 + DT_IMU_S, abs=1e-9)
    assert gaps[0].samples == b - a and gaps[0].action == "bridged"
    assert _findings(events) == gaps


def test_duplicated_timestamps(sim, spec):
    t, gyro, accel = _imu_arrays(sim)
    k = int(np.searchsorted(t, 120.0))
    rows = np.r_[0:k + 1, k, k + 1:t.size]                # sample k twice, identical
    t2 = t[rows]
    g2 = gyro[rows].copy()
    g2[k + 1] += 1e-9                                     # a second duplicate with other values
    events = check_imu(t2, g2, accel[rows], kind="increment", spec=spec)
    dup = _of(events, "duplicate_time")
    assert len(dup) == 1 and dup[0].t_start == dup[0].t_end == t[k] and dup[0].samples == 1
    assert "different values" in dup[0].detail
    assert _findings(events) == dup


def test_out_of_order_timestamps(sim, spec):
    t, gyro, accel = _imu_arrays(sim)
    k = int(np.searchsorted(t, 125.0))
    rows = np.arange(t.size)
    rows[[k, k + 1]] = rows[[k + 1, k]]                   # two samples swapped
    events = check_imu(t[rows], gyro[rows], accel[rows], kind="increment", spec=spec)
    back = _of(events, "time_backwards")
    assert len(back) == 1
    assert back[0].t_start == t[k] and back[0].t_end == t[k + 1] and back[0].samples == 1
    # the late sample is excluded, which leaves a one-sample gap in the time base
    assert sorted((e.type, e.t_start, e.t_end) for e in _findings(events)) == [
        ("gap", t[k - 1], t[k + 1]), ("time_backwards", t[k], t[k + 1])]


def test_nan_value(sim, spec):
    t, gyro, accel = _imu_arrays(sim)
    k = int(np.searchsorted(t, 135.0))
    accel[k:k + 3, 2] = np.nan
    events = check_imu(t, gyro, accel, kind="increment", spec=spec)
    nan = _of(events, "nan")
    assert [(e.channel, e.t_start, e.t_end, e.samples) for e in nan] == [("dvel_z", t[k], t[k + 2], 3)]
    assert _findings(events) == nan


def test_all_zero_output(sim, spec):
    t, gyro, accel = _imu_arrays(sim)
    k = int(np.searchsorted(t, 145.0))
    n = int(round(0.5 / DT_IMU_S))
    gyro[k:k + n] = 0.0
    accel[k:k + n] = 0.0
    events = check_imu(t, gyro, accel, kind="increment", spec=spec)
    zero = _of(events, "zero_output")
    assert [(e.channel, e.t_start, e.t_end, e.samples) for e in zero] == \
        [("dvel", t[k], t[k + n - 1], n)]
    assert _findings(events) == zero


def test_whole_log_zero_gyro_triad_is_a_null_output(sim, spec):
    t, gyro, accel = _imu_arrays(sim)
    events = check_imu(t, np.zeros_like(gyro), accel, kind="increment", spec=spec)
    zero = _of(events, "zero_output")
    assert [(e.channel, e.t_start, e.t_end) for e in zero] == [("dtheta", t[0], t[-1])]
    assert _of(events, "stuck") == []                     # not repeated per channel


def test_stale_records_repeated(sim, spec):
    t, gyro, accel = _imu_arrays(sim)
    rows = np.arange(t.size)
    stale = np.arange(1000, t.size, 97)                   # every 97th sample re-sent
    rows[stale] = stale - 1
    def repeats(X):   # records equal to the previous one in every channel (to 1e-12)
        return np.all(np.abs(X[1:] - X[:-1]) <= 1e-12 * np.maximum(np.abs(X[1:]), np.abs(X[:-1])),
                      axis=1)

    natural = repeats(np.hstack([gyro, accel]))            # at rest, quantized
    assert natural.sum() < stale.size
    events = check_imu(t, gyro[rows], accel[rows], kind="increment", spec=spec)
    rep = _of(events, "repeated_sample")
    assert len(rep) == 1
    assert rep[0].samples == repeats(np.hstack([gyro[rows], accel[rows]])).sum() >= stale.size
    assert rep[0].t_start <= t[stale[0]] and rep[0].t_end >= t[stale[-1]]
    # the clean log's own repeats are what chance predicts: not reported
    assert _of(check_imu(t, gyro, accel, kind="increment", spec=spec), "repeated_sample") == []


def test_stale_records_are_excluded_one_by_one(sim, spec):
    """The repeated_sample event excludes exactly the re-sent records (given the values), not
    its span; without the values it excludes nothing."""
    t, gyro, accel = _imu_arrays(sim)
    rows = np.arange(t.size)
    stale = np.arange(1000, t.size, 97)
    rows[stale] = stale - 1
    values = np.hstack([gyro[rows], accel[rows]])
    events = check_imu(t, gyro[rows], accel[rows], kind="increment", spec=spec)
    rep = _of(events, "repeated_sample")
    assert len(rep) == 1 and rep[0].action == "excluded" and "dropped" in rep[0].detail
    drop = exclusion_mask(events, "imu", t, values)
    expected = np.r_[False, np.all(values[1:] == values[:-1], axis=1)]
    assert np.array_equal(drop, expected) and drop[stale].all()
    assert not exclusion_mask(events, "imu", t).any()
    # other logs are not touched by the IMU's event
    assert not exclusion_mask(events, "mag", t, values).any()


def test_stale_records_dropped_integrate_closer_to_truth():
    """Why they are dropped: a stale record of a rate log holds the previous rate over an
    interval whose own sample is lost; without it the trapezoid spans the neighbours.  One axis
    oscillating at 3 Hz, 20 deg/s, sampled at 100 Hz for 60 s, every 41st record re-sent: the
    integrated angle against the exact one."""
    from insproc.nav.increments import compute_increments
    from insproc.timeseries import ImuData

    f_hz, A = 3.0, np.radians(20.0)
    t = np.arange(6001) * 0.01
    w = A * np.sin(2 * np.pi * f_hz * t)
    angle = A / (2 * np.pi * f_hz) * (1 - np.cos(2 * np.pi * f_hz * t))   # exact integral
    rows = np.arange(t.size)
    stale = np.arange(7, t.size - 1, 41)
    rows[stale] = stale - 1
    noise = np.random.default_rng(3).normal(0.0, 1e-3, (t.size, 6))   # sensor noise
    gyro = noise[rows, :3]
    gyro[:, 1] = w[rows]
    accel = np.array([0.0, 0.0, -9.8]) + noise[rows, 3:]

    def angle_error(keep):
        imu = ImuData(time=t[keep], gyro=gyro[keep], accel=accel[keep], kind="rate")
        inc = compute_increments(imu, coning_sculling=False)
        theta = np.r_[0.0, np.cumsum(inc.alpha_ib_b[:, 1])]
        return np.max(np.abs(theta - angle[keep]))

    events = check_imu(t, gyro, accel, kind="rate")
    drop = exclusion_mask(events, "imu", t, np.hstack([gyro, accel]))
    assert np.array_equal(np.flatnonzero(drop), stale)
    kept, dropped = angle_error(np.ones(t.size, bool)), angle_error(~drop)
    gyro[:, 1] = w                                         # the clean log's own error
    clean = angle_error(np.ones(t.size, bool))
    print(f"max angle error: stale records kept {np.degrees(kept):.4f} deg, "
          f"dropped {np.degrees(dropped):.4f} deg, clean log {np.degrees(clean):.4f} deg")
    assert dropped < 0.3 * kept


def test_rate_change(sim, spec):
    t, gyro, accel = _imu_arrays(sim)
    a, b = int(np.searchsorted(t, 150.0)), int(np.searchsorted(t, 170.0))
    keep = np.r_[0:a, a:b:2, b:t.size]                    # 100 Hz for 20 s
    events = check_imu(t[keep], gyro[keep], accel[keep], kind="increment", spec=spec)
    rc = _of(events, "rate_change")
    assert len(rc) == 1
    assert rc[0].t_start == pytest.approx(150.0, abs=1.0) and rc[0].t_end == pytest.approx(170.0, abs=1.0)
    assert _of(events, "gap") == []


def test_time_jitter_is_a_note(sim):
    t, gyro, accel = _imu_arrays(sim)
    rng = np.random.default_rng(3)
    t_j = t + rng.uniform(-0.2, 0.2, t.size) * DT_IMU_S
    events = check_imu(t_j, gyro, accel, kind="increment")
    assert [e.type for e in events] == ["time_jitter"] and events[0].severity == "info"


def test_nan_time_is_excluded():
    t = np.arange(50) * 0.01
    t[10] = np.nan
    events = check_time(t, sensor="imu")
    # the excluded sample leaves a one-sample gap
    assert [(e.type, e.t_start, e.t_end) for e in events] == [("nan", t[9], t[11]),
                                                               ("gap", t[9], t[11])]


# ------------------------------------------------------------------------------------------
# GNSS faults


def _offset(gnss, idx, d_ned):
    """lat, lon, h with NED offsets [m] added at the epochs idx."""
    L, lam, h = gnss.L_a.copy(), gnss.lambda_a.copy(), gnss.h_a.copy()
    R_N, R_E = radii_of_curvature(L[idx])
    L[idx] += d_ned[..., 0] / (R_N + h[idx])
    lam[idx] += d_ned[..., 1] / ((R_E + h[idx]) * np.cos(L[idx]))
    h[idx] -= d_ned[..., 2]
    return L, lam, h


def _gnss_check(gnss, L, lam, h, velocities=True, **kw):
    return check_gnss(gnss.time, L, lam, h, v_ea_n=gnss.v_ea_n if velocities else None,
                      sigma_r_n=gnss.sigma_r_n, sigma_v_n=gnss.sigma_v_n,
                      num_sats=gnss.num_sats, fix=kw.pop("fix", gnss.fix), **kw)


@pytest.mark.parametrize("velocities", [True, False], ids=["velocity", "envelope"])
def test_gnss_outliers_10_to_100_m(sim, velocities):
    g = sim.gnss
    idx = np.array([20, 45, 70, 95])
    d = np.array([[10.0, 0.0, 0.0], [0.0, -30.0, 0.0], [0.0, 0.0, 50.0], [-70.0, 70.0, 0.0]])
    L, lam, h = _offset(g, idx, d)
    events = _gnss_check(g, L, lam, h, velocities=velocities)
    out = _of(events, "gnss_outlier")
    assert [(e.t_start, e.t_end, e.samples) for e in out] == [(g.time[i], g.time[i], 1) for i in idx]
    assert _findings(events) == out
    assert all(e.action == "excluded" for e in out)


def test_gnss_burst_of_outliers(sim):
    g = sim.gnss
    idx = np.arange(50, 54)
    L, lam, h = _offset(g, idx, np.tile([25.0, 0.0, 0.0], (idx.size, 1)))
    out = _of(_gnss_check(g, L, lam, h), "gnss_outlier")
    assert [(e.t_start, e.t_end, e.samples) for e in out] == [(g.time[50], g.time[53], 4)]


@pytest.mark.parametrize("velocities", [True, False], ids=["velocity", "envelope"])
def test_gnss_step_of_20_m(sim, velocities):
    g = sim.gnss
    k = 60
    idx = np.arange(k, len(g))
    L, lam, h = _offset(g, idx, np.tile([0.0, 20.0, 0.0], (idx.size, 1)))
    events = _gnss_check(g, L, lam, h, velocities=velocities)
    jump = _of(events, "gnss_jump")
    assert [(e.t_start, e.t_end) for e in jump] == [(g.time[k - 1], g.time[k])]
    assert "20" in jump[0].detail
    assert _findings(events) == jump


def test_gnss_fix_quality_drop_and_no_fix(sim):
    g = sim.gnss
    fix = g.fix.copy()
    fix[30:36] = 5                         # RTK float in an RTK fixed log
    fix[80:82] = 0                         # no fix
    events = _gnss_check(g, g.L_a, g.lambda_a, g.h_a, fix=fix)
    drops = _of(events, "fix_drop")
    assert [(e.t_start, e.t_end, e.severity) for e in drops] == [
        (g.time[30], g.time[35], "warning"), (g.time[80], g.time[81], "error")]
    assert drops[1].action == "excluded"


def test_gnss_gap(sim):
    g = sim.gnss
    keep = np.r_[0:40, 46:len(g)]
    events = check_gnss(g.time[keep], g.L_a[keep], g.lambda_a[keep], g.h_a[keep],
                        v_ea_n=g.v_ea_n[keep], sigma_r_n=g.sigma_r_n[keep],
                        sigma_v_n=g.sigma_v_n[keep])
    # reported, as an outage (info): no samples is not bad data, the filter coasts
    assert [(e.type, e.t_start, e.t_end, e.samples, e.severity) for e in events
            if e.type == "gap"] == [("gap", g.time[39], g.time[46], 6, "info")]
    assert _findings(events) == []


# ------------------------------------------------------------------------------------------
# magnetometer


def test_mag_field_anomaly_and_model_bounds(sim):
    m = sim.mag
    m_b = m.m_b.copy()
    a, b = int(np.searchsorted(m.time, 150.0)), int(np.searchsorted(m.time, 153.0))
    m_b[a:b] *= 1.4                                       # a 40 % stronger field for 3 s
    intensity = float(np.median(np.linalg.norm(m.m_b, axis=1)))
    events = check_mag(m.time, m_b, intensity_T=intensity)
    field = _of(events, "mag_field")
    assert [(e.t_start, e.t_end) for e in field] == [(m.time[a], m.time[b - 1])]
    assert _findings(events) == field
    # an uncalibrated hard iron of 30 uT moves every sample out of bounds; calibrated it is fine
    hard = np.array([30e-6, 0.0, 0.0])
    assert _of(check_mag(m.time, m.m_b + hard, intensity_T=intensity), "mag_field")
    assert check_mag(m.time, m.m_b + hard, intensity_T=intensity, hard_iron_b=hard) == []


# ------------------------------------------------------------------------------------------
# the raw reader keeps what the run's reader refuses


def _write_raw(tmp_path, t, gyro, accel):
    from insproc.timeseries import ImuData

    # write a valid file, then edit its lines (ImuData itself refuses bad rows)
    path = tmp_path / "imu.csv"
    write_imu(ImuData(time=np.arange(t.size, dtype=float), gyro=gyro, accel=accel,
                      kind="increment"), path)
    lines = path.read_text().splitlines()
    body = [",".join([repr(float(tt))] + line.split(",")[1:]) for tt, line in zip(t, lines[1:])]
    path.write_text("\n".join([lines[0]] + body) + "\n")
    return path


def test_raw_reader_reports_what_read_imu_refuses(sim, spec, tmp_path):
    from insproc.errors import DataError
    from insproc.io.csv import read_imu

    t, gyro, accel = _imu_arrays(sim)
    n = 3000
    t, gyro, accel = t[:n].copy(), gyro[:n], accel[:n]
    t_orig = t.copy()
    t[1000] = t[999]                                       # duplicate
    t[[2000, 2001]] = t[[2001, 2000]]                      # out of order
    path = _write_raw(tmp_path, t, gyro, accel)
    text = path.read_text().splitlines()          # time, dtheta_x/y/z, dvel_x/y/z
    cells = text[1501].split(",")
    cells[4] = "nan"
    text[1501] = ",".join(cells)
    cells = text[1601].split(",")
    cells[5] = ""
    text[1601] = ",".join(cells)
    text[2501] = "0.1,0.2,garbage"
    path.write_text("\n".join(text) + "\n")
    with pytest.raises(DataError):
        read_imu(path)
    raw = read_imu_raw(path)
    report = check_inputs(raw, imu_spec=spec, extra_events=raw.events)
    kinds = report.counts_by_type()
    # the three samples left out (duplicate, late, unreadable) leave one-sample gaps
    assert kinds == {"nan": 2, "gap": 3, "duplicate_time": 1, "time_backwards": 1,
                     "malformed_line": 1}
    assert sorted(e.t_end for e in _of(report.events, "gap")) == [
        t_orig[1001], t_orig[2001], t_orig[2501]]
    bad = _of(report.events, "malformed_line")[0]
    assert bad.line == 2502 and bad.t_start == t[2499] and bad.t_end == t[2501]
    nan = sorted((e.channel, e.t_start) for e in _of(report.events, "nan"))
    assert nan == [("dvel_x", t[1500]), ("dvel_y", t[1600])]


def test_raw_reader_agrees_with_read_imu_on_a_valid_log():
    """The sample excerpt (raw logger format, a rotated mounting): same samples, sensor axes."""
    import yaml

    from insproc.io.csv import read_imu
    from tests.conftest import REPO

    config = yaml.safe_load((REPO / "configs" / "examples" / "drive-0708-sample.yaml").read_text())
    path = REPO / "sample_data" / "drive-0708" / "imu_1934_head.csv"
    fmt = config["imu"]["format"]
    imu, raw = read_imu(path, fmt), read_imu_raw(path, fmt)
    np.testing.assert_array_equal(raw.time, imu.time)
    np.testing.assert_allclose(raw.gyro @ raw.C_s_b.T, imu.gyro, rtol=0, atol=1e-15)
    np.testing.assert_allclose(raw.accel @ raw.C_s_b.T, imu.accel, rtol=0, atol=1e-14)
    assert not np.allclose(raw.gyro, imu.gyro)             # the mounting is not the identity
    assert [e.type for e in raw.events] == ["skipped_line"]


def test_incomplete_last_and_first_lines(tmp_path):
    rows = [f"0.{100 + k % 7:03d},0.027,1.013,-0.671,3.082,0.198,{261906 + 10 * k}"
            for k in range(300)]
    fmt = {"header": False, "columns": {"accel_x": 0, "accel_y": 1, "accel_z": 2, "gyro_x": 3,
                                        "gyro_y": 4, "gyro_z": 5, "time": 6},
           "units": {"accel": "g", "gyro": "deg/s", "time": "ms"}}
    path = tmp_path / "imu.csv"
    # a logger cut in the middle of the last line (no newline) and of the first one
    path.write_text("\n".join(["0.027,1.013,-0.671,3.082,0.198,261896"] + rows + [rows[-1][:20]]))
    raw = read_imu_raw(path, fmt)
    cut = _of(raw.events, "incomplete_line")
    assert [(e.line, e.t_start) for e in cut] == [(1, 261.906), (302, pytest.approx(264.896))]
    assert "skip_rows" in cut[0].detail and "skip_last_rows" in cut[1].detail
    assert raw.time.size == 300
    # with skip_rows / skip_last_rows the same lines are notes
    raw = read_imu_raw(path, {**fmt, "skip_rows": 1, "skip_last_rows": 1})
    assert [(e.type, e.severity, e.line, "looks incomplete" in e.detail) for e in raw.events] == [
        ("skipped_line", "info", 1, True), ("skipped_line", "info", 302, True)]
    # a cell with fewer decimals than the fixed format of its column
    path.write_text("\n".join(rows + ["0.1,0.027,1.013,-0.671,3.082,0.198,264906"]) + "\n")
    cut = _of(read_imu_raw(path, fmt).events, "incomplete_line")
    assert [e.line for e in cut] == [301] and "decimals" in cut[0].detail
    # complete edge lines give nothing
    path.write_text("\n".join(rows) + "\n")
    assert read_imu_raw(path, fmt).events == ()


# ------------------------------------------------------------------------------------------
# events and reports


def test_report_is_json_ready_and_counts_all_events(sim, spec):
    import json

    t, gyro, accel = _imu_arrays(sim)
    keep = np.ones(t.size, bool)
    keep[np.arange(5000, 6000, 10)] = False                  # 100 one-sample gaps
    th = InputCheckThresholds(max_events_per_kind=5)
    report = check_inputs(sim.imu.take(keep), sim.gnss, imu_spec=spec, thresholds=th)
    record = json.loads(json.dumps(report.to_dict(), allow_nan=False))
    assert record["counts_by_type"] == {"gap": 100}
    assert record["verdict"] == "warnings"
    gaps = [e for e in record["events"] if e["type"] == "gap"]
    assert len(gaps) == 6 and "95 more" in gaps[-1]["detail"]
    assert set(record["events"][0]) == {"sensor", "channel", "t_start", "t_end", "type",
                                        "severity", "action", "detail", "samples", "line"}
    mask = exclusion_mask(report.events, "imu", t)
    assert not mask.any()                                    # gaps are bridged, not excluded


def test_event_helpers():
    a = IntegrityEvent("imu", "gyro_x", 2.0, 1.0, "stuck", "error", "flagged", "x", 3)
    assert (a.t_start, a.t_end) == (1.0, 2.0)
    b = IntegrityEvent("gnss", "fix", float("nan"), 5.0, "fix_drop", "warning", "flagged", "y")
    assert b.to_dict()["t_start"] is None
    assert verdict([]) == "clean" and verdict([b]) == "warnings" and verdict([a, b]) == "errors"
    summary = events_summary([a, b, a])
    assert summary["counts_by_type"] == {"stuck": 2, "fix_drop": 1}
    assert len(cap_events([a] * 4, 2)) == 3
    with pytest.raises(ValueError):
        IntegrityEvent("imu", "x", 0, 0, "stuck", "fatal", "flagged", "")
    assert set(EVENT_TYPES) >= {"nan", "gap", "stuck", "gnss_jump", "mag_field"}
    mask = exclusion_mask([dataclasses.replace(a, action="excluded")], "imu", np.array([0.5, 1.5, 2.5]))
    assert mask.tolist() == [False, True, False]


def test_chi_square_quantile_against_scipy():
    stats = pytest.importorskip("scipy.stats")
    for p in (0.5, 1e-3, 1e-7, 1e-10):
        assert chi2_3_isf(p) == pytest.approx(stats.chi2.isf(p, 3), rel=1e-10)


def test_thresholds_are_validated():
    with pytest.raises(ValueError):
        InputCheckThresholds(gap_factor=0.5)
    with pytest.raises(ValueError):
        InputCheckThresholds(stuck_min_duration=float("nan"))


# ------------------------------------------------------------------------------------------
# false alarms on a clean hour


@pytest.mark.slow
def test_at_most_one_false_alarm_in_a_clean_hour():
    """One hour of the consumer car (100 Hz IMU, 1.5 m GNSS, magnetometer), no outages."""
    import yaml

    from insproc.cli.common import scenario_error_loader
    from insproc.pipeline.scenario import resolve_scenario, run_scenario
    from tests.conftest import REPO

    data = yaml.safe_load((REPO / "configs" / "scenarios" / "car-consumer.yaml").read_text())
    data["segments"] = data["segments"] * 4
    data["gnss"].pop("outages", None)
    data["seed"] = 11
    result = run_scenario(resolve_scenario(data), load_errors=scenario_error_loader)
    assert result.truth.duration > 3600.0
    report = check_inputs(result.imu, result.gnss, result.mag, imu_spec=load_grade("consumer"))
    assert len(report.findings) <= 1, report.findings


def test_a_counter_crossing_a_power_of_ten_is_not_a_cut_line(tmp_path):
    rows = [f"0.100,0.027,1.013,-0.671,3.082,0.198,{10000 + 10 * k}" for k in range(100)]
    fmt = {"header": False, "columns": {"accel_x": 0, "accel_y": 1, "accel_z": 2, "gyro_x": 3,
                                        "gyro_y": 4, "gyro_z": 5, "time": 6},
           "units": {"accel": "g", "gyro": "deg/s", "time": "ms"}}
    path = tmp_path / "imu.csv"
    path.write_text("\n".join(["0.100,0.027,1.013,-0.671,3.082,0.198,9990"] + rows) + "\n")
    assert read_imu_raw(path, fmt).events == ()
    path.write_text("\n".join(["0.100,0.027,1.013,-0.671,3.082,0.198,999"] + rows) + "\n")
    assert [e.type for e in read_imu_raw(path, fmt).events] == ["incomplete_line"]


def test_exclusion_mask_removes_the_records_an_event_names():
    """A repeated or backward time, a NaN time or a NaN value removes that record alone, not
    the good records of the event's span (the records around a NaN time, the earlier record
    of a repeated time, the records between the lowest and the latest time of a step back)."""
    t = np.array([0.0, 0.1, 0.2, 0.2, 0.3, 0.4, 0.35, 0.5, np.nan, 0.7, 0.8, 0.9])
    x = np.ones((t.size, 6))
    x[10, 2] = np.nan
    events = check_time(t, sensor="imu")
    assert {e.type for e in events} >= {"duplicate_time", "time_backwards", "nan"}
    events.append(IntegrityEvent("imu", "gyro_z", 0.8, 0.8, "nan", "error", "excluded", "", 1))
    assert np.flatnonzero(exclusion_mask(events, "imu", t, x)).tolist() == [3, 6, 8, 10]
    # a reader's events name records it has left out already: nothing more goes
    reader = [IntegrityEvent("imu", "*", 0.1, 0.9, "repaired", "warning", "excluded", "", 4),
              IntegrityEvent("imu", "line", 0.2, 0.3, "malformed_line", "error", "excluded", "", 1)]
    assert not exclusion_mask(reader, "imu", t, x).any()
