"""insproc simulate: files, determinism, bad scenarios, and simulate -> run round trip via CSV."""

import json

import numpy as np
import pytest

from insproc import earth
from insproc.cli.main import cli
from tests.cli.test_run_cli import assert_no_outputs, assert_one_line_error

SCENARIO = """\
name: small
seed: 5
start: {position: [45, 7, 100], heading: 10 deg}
imu: {rate: 100 Hz, grade: GRADE}
gnss: {rate: 1 Hz, sigma: 0.5 m, lever_arm: [0.2, 0, -1], outliers: {count: 2, magnitude: 50 m}}
mag: {declination: 2 deg}
segments:
  - stationary: {duration: 5 s}
  - accelerate: {speed: 5 m/s, acceleration: 1 m/s^2}
  - turn: {angle: 90 deg, rate: 10 deg/s}
  - cruise: {duration: 10 s}
"""


def write_scenario(tmp_path, grade="tactical", text=None):
    p = tmp_path / "scenario.yaml"
    p.write_text(text if text is not None else SCENARIO.replace("GRADE", grade))
    return p


def test_simulate_writes_all_files(cli_runner, tmp_path):
    scen = write_scenario(tmp_path)
    out = tmp_path / "sim"
    result = cli_runner.invoke(cli, ["simulate", str(scen), "-o", str(out), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["seed"] == 5 and summary["imu_samples"] == 3001  # 30 s at 100 Hz
    assert sorted(p.name for p in out.iterdir()) == ["gnss.csv", "imu.csv", "mag.csv",
                                                      "scenario.json", "truth.csv"]
    record = json.loads((out / "scenario.json").read_text())
    assert record["imu"]["grade"] == "tactical"
    assert len(record["gnss"]["outliers"]) == 2
    assert record["scenario"]["name"] == "small"


def test_same_seed_same_bytes(cli_runner, tmp_path):
    scen = write_scenario(tmp_path)
    outs = []
    for name, seed in (("a", "11"), ("b", "11"), ("c", "12")):
        out = tmp_path / name
        assert cli_runner.invoke(cli, ["simulate", str(scen), "-o", str(out), "--seed", seed,
                                       "--quiet"]).exit_code == 0
        outs.append(out)
    for f in ("imu.csv", "gnss.csv", "mag.csv", "truth.csv"):
        assert (outs[0] / f).read_bytes() == (outs[1] / f).read_bytes()
    assert (outs[0] / "imu.csv").read_bytes() != (outs[2] / "imu.csv").read_bytes()


@pytest.mark.parametrize("text,fragments", [
    ("name: x\nsegmnets: []\n", ["scenario.yaml:2", "segmnets", "segments"]),
    ("segments:\n  - turn: {angle: 90 deg, rat: 1 deg/s}\n", ["scenario.yaml:2", "segments[0].turn.rat"]),
    ("segments:\n  - hover: {duration: 1 s}\n", ["segments[0]", "hover"]),
    ("segments:\n  - stationary: {duration: -1 s}\n", ["segments[0].stationary.duration"]),
    ("segments:\n  - accelerate: {speed: 5 m/s, acceleration: 1 m/s^2}\n  - stationary: {duration: 1 s}\n",
     ["segments[1]", "stop"]),
    ("imu: {grade: navy}\nsegments:\n  - stationary: {duration: 1 s}\n", ["scenario.yaml:1", "imu.grade", "navy"]),
    ("start: {position: [95, 0, 0]}\nsegments:\n  - stationary: {duration: 1 s}\n", ["start.position"]),
])
def test_bad_scenarios(cli_runner, tmp_path, text, fragments):
    scen = write_scenario(tmp_path, text=text)
    out = tmp_path / "sim"
    result = cli_runner.invoke(cli, ["simulate", str(scen), "-o", str(out)])
    assert_one_line_error(result, *fragments)
    assert_no_outputs(out)


def test_simulate_then_run_reproduces_the_truth(cli_runner, tmp_path):
    """Error-free IMU through CSV files and `insproc run` (INS only) stays on the truth."""
    from insproc.io.csv import read_trajectory

    scen = write_scenario(tmp_path, grade="none")
    sim = tmp_path / "sim"
    assert cli_runner.invoke(cli, ["simulate", str(scen), "-o", str(sim), "--quiet"]).exit_code == 0
    truth = read_trajectory(sim / "truth.csv")
    e = np.degrees(truth.euler()[0])
    out = tmp_path / "run"
    result = cli_runner.invoke(cli, [
        "run", "--imu", str(sim / "imu.csv"), "-o", str(out), "--quiet",
        "--init-pos", f"{float(np.degrees(truth.L_b[0]))!r},{float(np.degrees(truth.lambda_b[0]))!r},{float(truth.h_b[0])!r}",
        "--init-att", ",".join(repr(float(x)) for x in e)])
    assert result.exit_code == 0, result.output
    traj = read_trajectory(out / "trajectory.csv")
    assert np.array_equal(traj.time, truth.time)
    ned = earth.llh_to_ned_offset(traj.L_b, traj.lambda_b, traj.h_b, truth.L_b, truth.lambda_b, truth.h_b)
    assert np.abs(ned).max() < 1e-3


def test_simulate_then_run_with_the_filter(cli_runner, tmp_path):
    """simulate -> run with GNSS through the CLI: filter outputs written, solution on the truth."""
    from insproc.io.csv import read_trajectory

    text = SCENARIO.replace("GRADE", "tactical").replace("sigma: 0.5 m", "sigma: 0.05 m").replace(
        ", outliers: {count: 2, magnitude: 50 m}", ", outages: [[20, 26]]")
    scen = write_scenario(tmp_path, text=text)
    sim = tmp_path / "sim"
    assert cli_runner.invoke(cli, ["simulate", str(scen), "-o", str(sim), "--quiet"]).exit_code == 0
    truth = read_trajectory(sim / "truth.csv")
    e = np.degrees(truth.euler()[0])
    out = tmp_path / "run"
    result = cli_runner.invoke(cli, [
        "run", "--imu", str(sim / "imu.csv"), "--gnss", str(sim / "gnss.csv"), "-o", str(out),
        "--imu-grade", "tactical", "--lever-arm", "0.2,0,-1", "--platform", "car", "--json",
        "--init-pos", f"{float(np.degrees(truth.L_b[0]))!r},{float(np.degrees(truth.lambda_b[0]))!r},{float(truth.h_b[0])!r}",
        "--init-att", ",".join(repr(float(x)) for x in e), "--gnss-outage", "10,12",
        "--truth", str(sim / "truth.csv")])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == [
        "figures", "forward.csv", "innovations.csv", "integrity.json", "report.html",
        "report.json", "report.md", "run.json", "states.csv", "trajectory.csv"]
    for png in ("track.png", "navigation.png", "position_error.png"):
        data = (out / "figures" / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20000  # drawn, not blank
    record = json.loads((out / "run.json").read_text())
    assert record["info"]["aiding"]["nhc"] and record["info"]["gnss_outages"][0]["epochs_removed"] == 3
    assert record["stats"]["filter"]["measurements"]["gnss_pos"]["accepted"] >= 18
    traj = read_trajectory(out / "trajectory.csv")
    ned = earth.llh_to_ned_offset(traj.L_b, traj.lambda_b, traj.h_b, truth.L_b, truth.lambda_b, truth.h_b)
    # the run's report against --truth: the same horizontal RMS as computed here
    report = json.loads((out / "report.json").read_text())
    rms = report["comparison"]["stats"]["position"]["horizontal"]["rms_m"]
    assert rms == pytest.approx(float(np.sqrt(np.mean(np.sum(ned[:, :2] ** 2, axis=1)))), rel=1e-3)
    assert np.hypot(ned[:, 0], ned[:, 1]).max() < 0.5
    assert traj.sigma_r_n is not None and "gyro_bias_z" in traj.extra
    header = (out / "innovations.csv").read_text().splitlines()[0]
    assert header == "time,type,component,innovation,sigma,normalised,accepted"


def test_run_aligns_itself_when_no_attitude_is_given(cli_runner, tmp_path):
    """No --init-att: levelling over the stationary start, heading from the GNSS track
    (tactical gyros cannot gyrocompass) carried back to the start, where the run starts."""
    from insproc.io.csv import read_trajectory

    text = SCENARIO.replace("GRADE", "tactical").replace("sigma: 0.5 m", "sigma: 0.05 m").replace(
        ", outliers: {count: 2, magnitude: 50 m}", "").replace("speed: 5 m/s", "speed: 8 m/s").replace(
        "stationary: {duration: 5 s}", "stationary: {duration: 12 s}")
    scen = write_scenario(tmp_path, text=text)
    sim = tmp_path / "sim"
    assert cli_runner.invoke(cli, ["simulate", str(scen), "-o", str(sim), "--quiet"]).exit_code == 0
    out = tmp_path / "run"
    result = cli_runner.invoke(cli, ["run", "--imu", str(sim / "imu.csv"), "--gnss", str(sim / "gnss.csv"),
                                     "-o", str(out), "--imu-grade", "tactical", "--lever-arm", "0.2,0,-1",
                                     "--platform", "car", "--quiet"])
    assert result.exit_code == 0, result.output
    record = json.loads((out / "run.json").read_text())
    init = record["info"]["initial_state"]
    assert init["attitude"].startswith("alignment (levelling; heading from the GNSS track")
    assert "carried back" in init["attitude"] and "run_starts_at" not in init["alignment"]
    truth = read_trajectory(sim / "truth.csv")
    traj = read_trajectory(out / "trajectory.csv")
    k = np.searchsorted(truth.time, traj.time)
    yaw_err = np.degrees(np.angle(np.exp(1j * (traj.euler()[:, 2] - truth.euler()[k, 2]))))
    assert abs(yaw_err[0]) < 2.0                      # track heading within 2 deg
    assert np.abs(yaw_err[-100:]).max() < 0.5         # and the run converges
