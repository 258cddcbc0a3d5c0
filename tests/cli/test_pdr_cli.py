"""insproc pdr end to end: simulate a walk, dead-reckon it, files and errors."""

import json

import numpy as np
import polars as pl
import pytest

from insproc.cli.main import cli
from tests.cli.test_run_cli import assert_no_outputs, assert_one_line_error

SCENARIO = """\
name: short-walk
seed: 4
start: {position: [52.2, 0.12, 20], heading: 60 deg}
platform: pedestrian
gait: {mount: body, step_length: 0.75 m, step_frequency: 1.85 Hz}
imu: {rate: 100 Hz, kind: rate, grade: consumer}
gnss: {rate: 1 Hz, sigma: [3, 3, 6], velocity_sigma: 0.2 m/s, fix: 1}
mag: {rate: 20 Hz, declination: 0 deg, inclination: 67 deg, intensity: 49 uT, noise: 0.5 uT}
segments:
  - stationary: {duration: 10 s}
  - walk: {duration: 50 s}
  - turn: {angle: 90 deg, rate: 45 deg/s}
  - walk: {duration: 30 s, step_length: 0.62 m, step_frequency: 1.6 Hz}
  - turn: {angle: -90 deg, rate: 45 deg/s}
  - walk: {duration: 30 s, step_length: 0.85 m, step_frequency: 2.05 Hz}
  - stand: {duration: 5 s}
"""


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    from click.testing import CliRunner

    root = tmp_path_factory.mktemp("pdr")
    scen = root / "walk.yaml"
    scen.write_text(SCENARIO)
    result = CliRunner().invoke(cli, ["simulate", str(scen), "-o", str(root / "sim"), "--quiet"])
    assert result.exit_code == 0, result.output
    return root / "sim"


def args(sim, out, *extra):
    return ["pdr", "--imu", str(sim / "imu.csv"), "--gnss", str(sim / "gnss.csv"),
            "--mag", str(sim / "mag.csv"), "--platform", "pedestrian-body", "--imu-grade",
            "consumer", "-o", str(out), *extra]


def test_pdr_writes_steps_track_and_record(cli_runner, sim, tmp_path):
    out = tmp_path / "pdr"
    result = cli_runner.invoke(cli, args(sim, out, "--json"))
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert sorted(p.name for p in out.iterdir()) == ["pdr.json", "steps.csv", "track.csv"]
    truth = pl.read_csv(sim / "steps_truth.csv")
    steps = pl.read_csv(out / "steps.csv")
    assert list(steps.columns) == ["time", "length", "heading", "motion", "north", "east", "lat",
                                   "lon", "sigma_n", "sigma_e", "frequency", "accel_sd", "mode"]
    assert abs(steps.height - truth.height) <= 2
    assert summary["steps"] == steps.height and summary["calibrated"]
    distance = truth["length"].sum()
    assert steps["length"].sum() == pytest.approx(distance, rel=0.05)
    assert set(steps["motion"].unique()) == {"walking"}
    assert np.all(np.diff(steps["time"].to_numpy()) > 0)
    track = pl.read_csv(out / "track.csv")
    assert track["time"][0] == 0.0
    assert np.diff(track["time"].to_numpy()) == pytest.approx(0.1)
    assert set(track["motion"].unique()) == {"walking", "standing"}
    assert track["distance"][-1] == pytest.approx(steps["length"].sum(), rel=1e-9)
    record = json.loads((out / "pdr.json").read_text())
    assert record["info"]["calibration"]["fitted"]
    assert record["stats"]["steps"] == steps.height
    # the heading of the first leg, 60 deg (magnetic heading at the start, no declination)
    first = steps.filter((pl.col("time") > 15) & (pl.col("time") < 50))["heading"].to_numpy()
    assert np.median(first) == pytest.approx(60.0, abs=4.0)


def test_fixed_step_length_from_the_command_line(cli_runner, sim, tmp_path):
    out = tmp_path / "pdr"
    result = cli_runner.invoke(cli, args(sim, out, "--step-model", "fixed", "--step-length",
                                         "0.8", "--quiet"))
    assert result.exit_code == 0, result.output
    steps = pl.read_csv(out / "steps.csv")
    assert np.all(steps["length"].to_numpy() == 0.8)


def test_no_overwrite_without_the_flag(cli_runner, sim, tmp_path):
    out = tmp_path / "pdr"
    assert cli_runner.invoke(cli, args(sim, out, "--quiet")).exit_code == 0
    before = (out / "steps.csv").read_bytes()
    assert_one_line_error(cli_runner.invoke(cli, args(sim, out)), "steps.csv")
    assert (out / "steps.csv").read_bytes() == before
    assert cli_runner.invoke(cli, args(sim, out, "--overwrite", "--quiet")).exit_code == 0


@pytest.mark.parametrize("case", ["no_imu", "bad_imu", "no_start", "bad_key", "no_steps",
                                  "calibrate_without_gnss", "bad_coefficients"])
def test_bad_inputs_one_line_exit_2_nothing_written(cli_runner, sim, tmp_path, case):
    out = tmp_path / "pdr"
    cfg = tmp_path / "pdr.yaml"
    if case == "no_imu":
        cmd, frags = ["pdr", "-o", str(out)], ["imu.file"]
    elif case == "bad_imu":
        bad = tmp_path / "imu.csv"
        bad.write_text("time,gyro_x\n0,1\n")
        cmd, frags = ["pdr", "--imu", str(bad), "-o", str(out)], ["imu.csv"]
    elif case == "no_start":
        cmd = ["pdr", "--imu", str(sim / "imu.csv"), "--platform", "pedestrian-body",
               "-o", str(out)]
        frags = ["init.position"]
    elif case == "bad_key":
        cfg.write_text("pdr:\n  step_lenght: 0.7 m\n")
        cmd, frags = ["pdr", str(cfg), "--imu", str(sim / "imu.csv"), "-o", str(out)], \
            ["pdr.yaml:2", "step_length"]
    elif case == "no_steps":
        imu = tmp_path / "still.csv"
        t = np.arange(0.0, 20.0, 0.01)
        pl.DataFrame({"time": t, "gyro_x": 0 * t, "gyro_y": 0 * t, "gyro_z": 0 * t,
                      "accel_x": 0 * t, "accel_y": 0 * t, "accel_z": -9.81 + 0 * t}).write_csv(imu)
        cmd, frags = ["pdr", "--imu", str(imu), "--init-pos", "52,0,10", "-o", str(out)], \
            ["0 step(s)"]
    elif case == "calibrate_without_gnss":
        cmd = ["pdr", "--imu", str(sim / "imu.csv"), "--init-pos", "52,0,10", "--calibrate",
               "gnss", "--platform", "pedestrian-body", "-o", str(out)]
        frags = ["--calibrate", "GNSS"]
    else:
        cfg.write_text("pdr:\n  coefficients: {walking: [0.3, fast]}\n")
        cmd = ["pdr", str(cfg), "--imu", str(sim / "imu.csv"), "--gnss", str(sim / "gnss.csv"),
               "--platform", "pedestrian-body", "-o", str(out)]
        frags = ["pdr.coefficients.walking"]
    result = cli_runner.invoke(cli, cmd)
    assert_one_line_error(result, *frags)
    assert_no_outputs(out)


def test_pdr_of_a_phone_in_a_swinging_hand(cli_runner, tmp_path):
    """The hand-held scenario as a user runs it: simulate, then pdr; the steps are found as
    a swinging limb's (steps.csv mode) and their number is the truth's within 3 %."""
    from pathlib import Path

    scen = Path(__file__).resolve().parents[2] / "configs" / "scenarios" / \
        "pedestrian-handheld-swinging.yaml"
    sim = tmp_path / "sim"
    result = cli_runner.invoke(cli, ["simulate", str(scen), "-o", str(sim), "--quiet"])
    assert result.exit_code == 0, result.output
    out = tmp_path / "pdr"
    result = cli_runner.invoke(cli, args(sim, out))
    assert result.exit_code == 0, result.output
    truth = pl.read_csv(sim / "steps_truth.csv")
    steps = pl.read_csv(out / "steps.csv")
    assert abs(steps.height / truth.height - 1.0) <= 0.03
    assert (steps["mode"] == "swing").mean() > 0.95
    record = json.loads((out / "pdr.json").read_text())
    assert record["stats"]["gait_modes"]["swing"] == int((steps["mode"] == "swing").sum())
