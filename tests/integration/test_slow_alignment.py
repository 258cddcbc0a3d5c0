"""Self-alignment of slow platforms: walkers, a rover, a robot (no init.attitude given).

Every case runs ``insproc run``'s Python function (pipeline.run.run) on a simulated log with
the platform preset only (and the IMU grade), and compares the yaw of both solutions, the
forward filter's (forward.csv) and the smoothed one (trajectory.csv), with the truth 30 s
after the motion began and its RMS from then on (acceptance: within 5 deg), and the
alignment's own heading with the truth at its epoch (within 3 of its sigmas and 5 deg).  The
forward filter holds the heading of a walker that starts walking only with the pedestrian
aiding of its preset: the trunk's non-holonomic constraint (pedestrian-body), the magnetic
heading updates of a hand-held device (pedestrian-handheld); the GNSS velocity of a straight
walk hardly observes it.

- walker, body-worn consumer IMU, GNSS at 4 Hz (1.5 m, 0.1 m/s), no magnetometer: 2 s at
  rest (the course of a straight stretch carried back to the start by the gyros) and none
  (in motion: the samples resolved in the body frame of the alignment epoch);
- hand-held (texting, swinging, pocket; the device's yaw against the walking direction
  unknown, preset pedestrian-handheld): magnetic heading at rest and in motion; texting with
  alignment.course_heading: forward and no magnetometer: the course; swinging without a
  magnetometer: one line saying what each method lacked, on `insproc run` too;
- rover at 0.5 m/s (car attitude model), already moving: in motion;
- robot at 1 m/s with wheel odometry simulated from the truth (10 Hz, 5 cm/s);
- robot whose IMU messages carry an orientation (a ROS driver's) and no course to use;
- a car log that starts crawling below 5 m/s and stops for 10 s: levelled over the
  quasi-static window, the run starts there.
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from insproc.attitude import dcm_to_euler
from insproc.errors import AlignmentError
from insproc.pipeline.config import resolve_config
from insproc.pipeline.run import RunInputs, run
from insproc.timeseries import OdometryData
from tests.integration.filter_harness import SCENARIOS, simulate

PLATFORMS = SCENARIOS.parent / "platforms"
YAW_LIMIT_DEG = 5.0
AFTER_MOTION_S = 30.0


def wrap_deg(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def _config(platform: str, **sections) -> dict:
    """The platform preset and the consumer grade; ``sections`` merged in."""
    data = yaml.safe_load((PLATFORMS / f"{platform}.yaml").read_text())
    data["imu"] = {"grade": "consumer"}
    for key, value in sections.items():
        data[key] = {**data.get(key, {}), **value}
    return data


def _odometry(truth, sigma=0.05, seed=7):
    """Forward wheel speed at 10 Hz from the truth (as tests/integration/test_odometry_aiding)."""
    rng = np.random.default_rng(seed)
    k = np.arange(0, len(truth), 10)
    forward = np.einsum("nji,nj->ni", truth.C_b_n[k], truth.v_eb_n[k])[:, 0]
    nan = np.full(k.size, np.nan)
    return OdometryData(time=truth.time[k],
                        v_b=np.column_stack([forward + rng.normal(0.0, sigma, k.size), nan, nan]))


def _yaw_errors(traj, truth) -> np.ndarray:
    sel = np.searchsorted(truth.time, traj.time).clip(0, len(truth) - 1)
    return wrap_deg(np.degrees(dcm_to_euler(traj.C_b_n)[:, 2] - dcm_to_euler(truth.C_b_n[sel])[:, 2]))


def _measure(sim, config: dict, odometry=None, mag=True):
    """Run without init.attitude: (alignment record, alignment yaw error [deg], and per
    solution, smoothed (trajectory.csv) then forward (forward.csv), its yaw error 30 s after
    the motion began and its RMS yaw error from then on [deg]); the figures are printed."""
    res = run(resolve_config(config), RunInputs(imu=sim.imu, gnss=sim.gnss,
                                                mag=sim.mag if mag else None, odometry=odometry))
    rec = res.info["initial_state"]["alignment"]
    truth = sim.truth
    k = int(np.argmin(np.abs(truth.time - rec["yaw_time"])))
    align_err = float(wrap_deg(rec["yaw_deg"] - np.degrees(dcm_to_euler(truth.C_b_n[k])[2])))
    speed = np.hypot(truth.v_eb_n[:, 0], truth.v_eb_n[:, 1])
    t_move = float(truth.time[int(np.argmax(speed > 0.1))])
    figures = []
    for traj in (res.trajectory.thin(10), res.forward.thin(10)):
        d = _yaw_errors(traj, truth)
        late = traj.time >= t_move + AFTER_MOTION_S
        figures.append((float(d[int(np.argmax(late))]), float(np.sqrt(np.mean(d[late] ** 2)))))
    (at, rms), (at_f, rms_f) = figures
    print(f"\n{rec['method'][-1][:50]}...: alignment yaw error {align_err:+.2f} deg (sigma "
          f"{rec['sigma_yaw_deg']:.2f}); after {AFTER_MOTION_S:g} s of motion: smoothed {at:+.2f} "
          f"(RMS from then on {rms:.2f}), forward {at_f:+.2f} ({rms_f:.2f}) deg")
    return rec, align_err, figures


def _check(rec, align_err, figures):
    assert abs(align_err) < min(YAW_LIMIT_DEG, 3.0 * rec["sigma_yaw_deg"])
    for solution, (at, rms) in zip(("smoothed", "forward"), figures):
        assert abs(at) < YAW_LIMIT_DEG, (solution, at)
        assert rms < YAW_LIMIT_DEG, (solution, rms)


def _walker(name: str, rest: bool, seed=None, **changes):
    data = yaml.safe_load((SCENARIOS / name).read_text())
    segments = data["segments"][:4]
    if not rest:
        segments = segments[1:]
    return simulate(name, seed, segments=segments, **changes)[1]


@pytest.mark.parametrize("rest", [True, False], ids=["2s-rest", "walking-start"])
def test_body_worn_walker_aligns_from_the_course(rest):
    sim = _walker("walker-body.yaml", rest)
    rec, *figures = _measure(sim, _config("pedestrian-body"))
    heading = rec["method"][-1]
    assert heading.startswith("heading from the GNSS track")
    assert ("carried back" in heading) == rest
    assert (rec["yaw_time"] == sim.imu.time[0]) == rest
    _check(rec, *figures)


@pytest.mark.parametrize("mount", ["texting", "swinging", "pocket"])
@pytest.mark.parametrize("rest", [True, False], ids=["2s-rest", "walking-start"])
def test_hand_held_walker_aligns_from_the_magnetometer(mount, rest):
    """The device's yaw against the walking direction is unknown (+32 deg swinging, -63 deg
    in the pocket): the course is not used, the magnetometer gives the heading."""
    sim = _walker(f"pedestrian-handheld-{mount}.yaml", rest, gnss={"outages": []})
    rec, *figures = _measure(sim, _config("pedestrian-handheld", mag={"declination": "0.5 deg"}))
    assert rec["method"][-1].startswith("magnetic heading")
    assert rec["method"][0].startswith("levelling") == rest
    _check(rec, *figures)


def test_body_worn_nhc_sigmas_cover_the_gait():
    """The pedestrian NHC of the pedestrian-body preset against the simulated trunk: its
    velocity across the body x axis (sway, bounce, the yaw sway turning x off the path) is
    within the preset's sigmas at every instant, and its mean over a second within what the
    filter's updates in a second claim (sigma / sqrt(updates)): the constraint's time
    correlation at the step frequency is covered."""
    cfg = resolve_config(_config("pedestrian-body"))
    assert cfg["nhc.enabled"]
    truth = _walker("walker-body.yaml", False).truth
    v_b = np.einsum("nji,nj->ni", truth.C_b_n, truth.v_eb_n)
    walking = np.hypot(truth.v_eb_n[:, 0], truth.v_eb_n[:, 1]) >= cfg["nhc.min_speed"]
    per_second = int(round(1.0 / float(np.median(np.diff(truth.time)))))
    across = v_b[walking][:, 1:]
    means = across[: across.shape[0] // per_second * per_second].reshape(-1, per_second, 2).mean(1)
    updates = 1.0 / cfg["filter.interval"]
    for i, key in enumerate(("nhc.sigma_lateral", "nhc.sigma_vertical")):
        assert np.std(across[:, i]) < cfg[key], key
        assert np.sqrt(np.mean(means[:, i] ** 2)) < cfg[key] / np.sqrt(updates), key


@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("mount", ["body", "pocket"])
def test_walking_start_on_other_walks(mount, seed):
    """Other realisations of a walk that starts walking (IMU errors, GNSS noise, gait): the
    body-worn IMU with the course, a phone in the pocket with its magnetometer; both
    solutions' yaw within the limit (the forward one held by the preset's pedestrian aiding)."""
    if mount == "body":
        sim = _walker("walker-body.yaml", False, seed)
        rec, *figures = _measure(sim, _config("pedestrian-body"))
    else:
        sim = _walker("pedestrian-handheld-pocket.yaml", False, seed, gnss={"outages": []})
        rec, *figures = _measure(sim, _config("pedestrian-handheld",
                                              mag={"declination": "0.5 deg"}))
    _check(rec, *figures)


def test_texting_walker_with_the_course_forward_needs_no_magnetometer():
    sim = _walker("pedestrian-handheld-texting.yaml", True, gnss={"outages": []})
    rec, *figures = _measure(sim, _config("pedestrian-handheld",
                                          alignment={"course_heading": "forward"}), mag=False)
    assert rec["method"][-1].startswith("heading from the GNSS track")
    _check(rec, *figures)


def test_swinging_device_without_a_magnetometer_says_what_each_method_lacked():
    sim = _walker("pedestrian-handheld-swinging.yaml", True, gnss={"outages": []})
    with pytest.raises(AlignmentError) as exc:
        run(resolve_config(_config("pedestrian-handheld")), RunInputs(imu=sim.imu, gnss=sim.gnss))
    line = str(exc.value)
    assert "\n" not in line
    for fragment in ("gyrocompassing refused", "alignment.course_heading: unknown",
                     "no magnetometer log (mag.file)"):
        assert fragment in line, line


def test_rover_at_half_a_metre_per_second_aligns_in_motion():
    _, sim = simulate("rover-slow.yaml")
    rec, *figures = _measure(sim, _config("rover"))
    assert rec["method"][0].startswith("in-motion levelling")
    _check(rec, *figures)


@pytest.fixture(scope="module")
def robot():
    return simulate("robot-odometry.yaml")[1]


def test_robot_with_wheel_odometry(robot):
    rec, *figures = _measure(robot, _config("robot"), odometry=_odometry(robot.truth))
    assert any("wheel odometry's forward speed" in n for n in rec["notes"])
    assert rec["yaw_time"] == robot.imu.time[0]
    _check(rec, *figures)


def test_robot_heading_from_the_orientation_in_its_imu_messages(robot):
    """A driver's orientation with a 2 deg yaw error and its covariance declared: the only
    heading when the course may not be used."""
    from dataclasses import replace

    k = np.searchsorted(robot.truth.time, robot.imu.time).clip(0, len(robot.truth) - 1)
    euler = dcm_to_euler(robot.truth.C_b_n[k]) + np.radians([0.0, 0.0, 2.0])
    imu = replace(robot.imu, euler_reported=euler,
                  sigma_euler_reported=np.full(euler.shape, np.radians(3.0)))
    sim = replace(robot, imu=imu)
    rec, align_err, figures = _measure(sim, _config("robot",
                                                    alignment={"course_heading": "unknown"}))
    assert rec["method"][-1].startswith("heading from the orientation in the IMU messages")
    assert rec["sigma_yaw_deg"] == pytest.approx(3.0)
    assert abs(align_err - 2.0) < 0.5
    _check(rec, align_err, figures)


def test_car_levelled_over_a_stop_after_the_start():
    """A car log that starts crawling at 3 m/s (below the car's 5 m/s) and stops for 10 s:
    levelled over the stop, the course after it carried back there; the run starts there."""
    segments = [{"cruise": {"duration": "8 s"}}, {"stop": {"acceleration": "1 m/s^2"}},
                {"stationary": {"duration": "10 s"}},
                {"accelerate": {"speed": "10 m/s", "acceleration": "1 m/s^2"}},
                {"cruise": {"duration": "50 s"}}]
    _, sim = simulate("car-consumer.yaml", 2, segments=segments, gnss={"outages": []},
                      start={"time": "0 s", "position": [51.5, -0.1, 50], "heading": "30 deg",
                             "speed": "3 m/s"})
    cfg = _config("car", zupt={"accel_threshold": "0.3 m/s^2", "gyro_threshold": "2 deg/s"})
    rec, *figures = _measure(sim, cfg, mag=False)
    assert "quasi-static window" in rec["notes"][0]
    assert 10.0 < rec["run_starts_at"] < 13.0
    assert "carried back" in rec["method"][1]
    _check(rec, *figures)


@pytest.fixture(scope="module")
def swinging_logs(tmp_path_factory):
    """CSV logs of a swinging hand-held device without a magnetometer (insproc simulate)."""
    from click.testing import CliRunner

    from insproc.cli.main import cli

    data = yaml.safe_load((SCENARIOS / "pedestrian-handheld-swinging.yaml").read_text())
    data.pop("mag")
    data["segments"] = data["segments"][:2]
    data["gnss"]["outages"] = []
    root = tmp_path_factory.mktemp("swinging")
    (root / "scenario.yaml").write_text(yaml.safe_dump(data))
    r = CliRunner().invoke(cli, ["simulate", str(root / "scenario.yaml"), "-o", str(root / "sim"),
                                 "--quiet"])
    assert r.exit_code == 0, r.output
    return root / "sim"


@pytest.mark.parametrize("grade", [True, False], ids=["no-heading", "no-grade"])
def test_insproc_run_says_why_it_cannot_align(cli_runner, swinging_logs, tmp_path, grade):
    """The one line names what each method lacked, not only that init.attitude is missing."""
    from insproc.cli.main import cli

    args = ["run", "--imu", str(swinging_logs / "imu.csv"), "--gnss", str(swinging_logs / "gnss.csv"),
            "--platform", "pedestrian-handheld", "-o", str(tmp_path / "out")]
    r = cli_runner.invoke(cli, args + (["--imu-grade", "consumer"] if grade else []))
    assert r.exit_code == 2, r.output
    text = r.stderr.strip()
    assert text.count("\n") == 0 and text.startswith("insproc: error: "), text
    if grade:
        for fragment in ("no heading", "alignment.course_heading: unknown",
                         "no magnetometer log (mag.file)"):
            assert fragment in text, text
    else:
        assert "initial attitude not given, and the log cannot be aligned: no IMU noise model" \
            in text, text


def test_robot_driving_backwards_gets_its_heading_reversed_by_the_odometry():
    """The IMU's x axis points backwards (mounted turned 180 deg): the course is 180 deg from
    its heading, and the wheel odometry's negative forward speed says so."""
    _, sim = simulate("robot-odometry.yaml", attitude_model={"mounting": [0.0, 0.0, 180.0]})
    odometry = _odometry(sim.truth)
    assert np.median(odometry.v_b[:, 0]) < -0.5
    rec, *figures = _measure(sim, _config("robot"), odometry=odometry)
    assert any("reversed at" in n for n in rec["notes"])
    _check(rec, *figures)
