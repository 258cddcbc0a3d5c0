"""Alignment of logs without a usable heading at the start: the GNSS track.

1. A car log that starts in motion (10 m/s, no static period; consumer IMU, 1.5 m GNSS with
   0.1 m/s velocity): heading from the GNSS track within 2 deg, roll and pitch from the
   specific force less the GNSS acceleration (it is climbing and accelerating), and the run
   that follows converges as if it had been given the true attitude at that epoch.
2. A log that starts at rest and then drives off: the track heading carried back to the
   start by the gyros, so that the run starts at rest.
3. The tilt equations on exact data (hypothesis round trip).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from insproc import earth
from insproc.attitude import dcm_to_euler, euler_to_dcm
from insproc.nav.alignment import level, level_in_motion
from insproc.pipeline.align import align
from insproc.pipeline.config import resolve_config
from insproc.pipeline.run import RunInputs, imu_spec, run
from tests.integration.filter_harness import simulate

LAT, LON, H = 51.5, -0.1, 50.0
MOVING = [{"accelerate": {"speed": "12 m/s", "acceleration": "0.5 m/s^2"}},
          {"climb": {"height": "8 m", "rate": "1 m/s"}},
          {"turn": {"angle": "90 deg", "rate": "6 deg/s"}},
          {"cruise": {"duration": "40 s"}},
          {"turn": {"angle": "-120 deg", "radius": "70 m"}},
          {"cruise": {"duration": "60 s"}}]
BASE = {"imu": {"grade": "consumer"},
        "zupt": {"accel_threshold": "0.3 m/s^2", "gyro_threshold": "2 deg/s"}}


def wrap_deg(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


@pytest.fixture(scope="module")
def moving():
    _, sim = simulate("car-consumer.yaml", 5, segments=MOVING,
                      start={"time": "0 s", "position": [LAT, LON, H], "heading": "30 deg",
                             "speed": "10 m/s"},
                      gnss={"outages": []})
    return sim


def _truth_at(truth, t):
    k = int(np.argmin(np.abs(truth.time - t)))
    return k, np.degrees(dcm_to_euler(truth.C_b_n[k]))


def test_a_log_that_starts_moving_is_aligned_from_the_track(moving):
    cfg = resolve_config(BASE)
    rec = align(cfg, moving.imu, moving.gnss, imu_spec(cfg), np.radians(LAT))
    assert rec["method"][0].startswith("in-motion levelling")
    assert rec["method"][1].startswith("heading from the GNSS track")
    assert "does not start with" in rec["notes"][0]
    _, e = _truth_at(moving.truth, rec["yaw_time"])
    yaw_err = float(wrap_deg(rec["yaw_deg"] - e[2]))
    print(f"in motion at {rec['yaw_time']:.1f} s: heading error {yaw_err:.3f} deg, roll "
          f"{rec['roll_deg'] - e[0]:.3f}, pitch {rec['pitch_deg'] - e[1]:.3f} deg")
    assert abs(yaw_err) < 2.0
    # roll and pitch against the truth, inside the predicted 3 sigma (consumer accelerometer
    # biases of about 10 mg, i.e. 0.6 deg, dominate)
    assert abs(rec["roll_deg"] - e[0]) < 3 * rec["sigma_roll_deg"]
    assert abs(rec["pitch_deg"] - e[1]) < 3 * rec["sigma_pitch_deg"]


def test_the_run_after_an_in_motion_alignment_converges_as_if_aligned(moving):
    import yaml

    car = yaml.safe_load((Path(__file__).resolve().parents[2] / "configs" / "platforms"
                          / "car.yaml").read_text())
    car["zupt"].update(BASE["zupt"])
    # the car preset (NHC, sideslip, sensor errors); the forward filter converging
    forward = {**car, "imu": BASE["imu"], "smoother": {"method": "none"}}
    aligned = run(resolve_config(forward), RunInputs(imu=moving.imu, gnss=moving.gnss))
    rec = aligned.info["initial_state"]["alignment"]
    t0 = rec["run_starts_at"]
    assert aligned.trajectory.time[0] == pytest.approx(t0)
    k0, e0 = _truth_at(moving.truth, t0)
    given_truth = run(resolve_config({**forward, "init": {"attitude": [float(a) for a in e0]},
                                      "time": {"start": f"{t0!r} s"}}),
                      RunInputs(imu=moving.imu, gnss=moving.gnss))
    results = []
    for res in (aligned, given_truth):
        tr = res.trajectory
        sel = np.searchsorted(moving.truth.time, tr.time)
        yaw = np.degrees(dcm_to_euler(tr.C_b_n)[:, 2])
        yaw_true = np.degrees(dcm_to_euler(moving.truth.C_b_n[sel])[:, 2])
        dyaw = np.abs(wrap_deg(yaw - yaw_true))
        dr = earth.llh_to_ned_offset(tr.L_b, tr.lambda_b, tr.h_b, moving.truth.L_b[sel],
                                     moving.truth.lambda_b[sel], moving.truth.h_b[sel])
        late = tr.time > t0 + 60.0
        results.append((float(np.sqrt(np.mean(dyaw[late] ** 2))),
                        float(np.sqrt(np.mean(np.sum(dr[late, :2] ** 2, axis=1))))))
    (yaw_a, pos_a), (yaw_t, pos_t) = results
    print(f"after 60 s: heading RMS {yaw_a:.3f} / {yaw_t:.3f} deg, horizontal RMS {pos_a:.3f} / "
          f"{pos_t:.3f} m (self-aligned / true attitude)")
    # after a minute the self-aligned run is where the truth-started one is
    assert yaw_a < 1.0 and abs(yaw_a - yaw_t) < 0.1
    assert pos_a < 1.0 and abs(pos_a - pos_t) < 0.1


def test_a_stationary_start_gets_the_track_heading_carried_back():
    segments = [{"stationary": {"duration": "30 s"}},
                {"accelerate": {"speed": "8 m/s", "acceleration": "1 m/s^2"}},
                {"turn": {"angle": "70 deg", "rate": "8 deg/s"}},
                {"accelerate": {"speed": "14 m/s", "acceleration": "1 m/s^2"}},
                {"cruise": {"duration": "30 s"}}]
    _, sim = simulate("car-consumer.yaml", 2, segments=segments, gnss={"outages": []})
    cfg = resolve_config({**BASE, "init": {"position": [LAT, LON, H]}})
    rec = align(cfg, sim.imu, sim.gnss, imu_spec(cfg), np.radians(LAT))
    assert "carried back" in rec["method"][1] and rec["method"][2].startswith("fine alignment")
    assert rec["yaw_time"] == rec["window"][0] == sim.imu.time[0]
    e0 = np.degrees(dcm_to_euler(sim.truth.C_b_n[0]))
    err = float(wrap_deg(rec["yaw_deg"] - e0[2]))
    print(f"carried back: heading error {err:.3f} deg, sigma {rec['sigma_yaw_deg']:.2f} deg")
    # the car turned 70 deg between rest and the first track epochs: the gyros carried it
    assert abs(err) < 1.0 and abs(err) < 3 * rec["sigma_yaw_deg"]
    # the heading of the first track epoch itself would be 70 deg off
    assert abs(wrap_deg(rec["yaw_deg"] - 100.0)) > 60.0


@settings(max_examples=200, deadline=None)
@given(roll=st.floats(-30, 30), pitch=st.floats(-30, 30), yaw=st.floats(-180, 180),
       a_n=st.lists(st.floats(-4, 4), min_size=3, max_size=3))
def test_level_in_motion_inverts_the_specific_force(roll, pitch, yaw, a_n):
    g = 9.81
    C_b_n = euler_to_dcm(np.radians([roll, pitch, yaw]))
    f_b = C_b_n.T @ (np.asarray(a_n) - np.array([0.0, 0.0, g]))
    r, p = level_in_motion(f_b, np.asarray(a_n), np.radians(yaw), g)
    assert np.degrees(r) == pytest.approx(roll, abs=1e-7)
    assert np.degrees(p) == pytest.approx(pitch, abs=1e-7)
    # no acceleration: the levelling of eq. 58
    f0 = C_b_n.T @ np.array([0.0, 0.0, -g])
    np.testing.assert_allclose(level_in_motion(f0, np.zeros(3), np.radians(yaw), g), level(f0),
                               atol=1e-10)
