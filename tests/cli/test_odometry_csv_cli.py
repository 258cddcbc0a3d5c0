"""Wheel odometry from CSV logs: `insproc simulate` writes odometry.csv, `insproc run --odometry`
reads it (the simulated robot of configs/scenarios/robot-odometry.yaml, 86 s at 100 Hz, a 30 s
GNSS outage with a turn), and bad rows are said as for the IMU."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from insproc import earth
from insproc.cli.main import cli
from insproc.io.csv import read_odometry, read_trajectory

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "configs" / "scenarios" / "robot-odometry.yaml"
OUTAGE = (40.0, 70.0)      # s: cruise, the first turn, cruise


def invoke(cli_runner, args):
    return cli_runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def robot(tmp_path_factory):
    from click.testing import CliRunner

    out = tmp_path_factory.mktemp("robot") / "sim"
    res = CliRunner().invoke(cli, ["simulate", str(SCENARIO), "-o", str(out), "--quiet"],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return out


def run_robot(cli_runner, sim: Path, out: Path, *extra):
    res = invoke(cli_runner, ["run", sim / "imu.csv", "--gnss", sim / "gnss.csv",
                              "--imu-grade", "consumer", "--platform", "robot",
                              "--gnss-outage", f"{OUTAGE[0]:g},{OUTAGE[1]:g}", "--no-plots",
                              "--no-smooth", "--quiet", "-o", out, *extra])
    return res


def outage_error(out: Path, truth_path: Path) -> float:
    """Largest horizontal position error [m] inside the outage, against the truth."""
    traj, truth = read_trajectory(out / "trajectory.csv"), read_trajectory(truth_path)
    assert np.array_equal(traj.time, truth.time)
    dr = earth.llh_to_ned_offset(traj.L_b, traj.lambda_b, traj.h_b, truth.L_b, truth.lambda_b,
                                 truth.h_b)
    inside = (truth.time >= OUTAGE[0]) & (truth.time <= OUTAGE[1])
    return float(np.hypot(dr[inside, 0], dr[inside, 1]).max())


def test_simulate_writes_the_forward_speed_with_its_errors(robot):
    """odometry.csv at 10 Hz: the forward speed of the truth (body x, no mounting) within its
    noise (the residual's scatter 0.05 m/s +- 10 %, mean within 4 sigma of 0); scenario.json
    says what was injected."""
    odo = read_odometry(robot / "odometry.csv")
    truth = read_trajectory(robot / "truth.csv")
    record = json.loads((robot / "scenario.json").read_text())["odometry"]
    assert record == {"samples": len(odo), "rate_hz": 10.0, "sigma_m_s": 0.05,
                      "scale_factor": 0.0}
    assert np.allclose(np.diff(odo.time), 0.1)
    assert np.isnan(odo.v_b[:, 1:]).all() and np.all(odo.sigma_v_b[:, 0] == 0.05)
    k = np.searchsorted(truth.time, odo.time)
    assert np.allclose(truth.time[k], odo.time)
    forward = np.einsum("nji,nj->ni", truth.C_b_n[k], truth.v_eb_n[k])[:, 0]
    residual = odo.v_b[:, 0] - forward
    assert 0.045 < residual.std() < 0.055
    assert abs(residual.mean()) < 4 * 0.05 / np.sqrt(len(odo))
    assert forward.max() > 0.99                     # it drives at 1 m/s


def test_run_with_odometry_csv_bounds_the_outage(cli_runner, robot, tmp_path):
    """`insproc run --odometry odometry.csv`: every wheel-speed update used (consistent, mean
    NIS 0.7-1.3) and the 30 s outage's error at least 2x smaller than without it."""
    worst = {}
    for name, extra in (("without", ()), ("with", ("--odometry", robot / "odometry.csv"))):
        out = tmp_path / name
        res = run_robot(cli_runner, robot, out, *extra)
        assert res.exit_code == 0, res.output
        worst[name] = outage_error(out, robot / "truth.csv")
        record = json.loads((out / "run.json").read_text())
        if name == "with":
            assert record["inputs"]["odometry"]["samples"] == 861
            assert record["info"]["aiding"]["odometry"]
            stats = record["stats"]["filter"]["measurements"]["odometry"]
            assert stats["accepted"] > 800 and stats["rejected"] == 0
            assert 0.7 < stats["mean_nis"] < 1.3
        else:
            assert "odometry" not in record["inputs"]
    assert worst["with"] * 2 <= worst["without"], worst


def test_bad_odometry_rows_are_said_as_for_the_imu(cli_runner, robot, tmp_path):
    """A NaN speed and a repeated time in odometry.csv: the run leaves those records out,
    says so on stderr with the file and line (exit 1, as for the IMU), and uses the rest."""
    sim = tmp_path / "sim"
    shutil.copytree(robot, sim)
    path = sim / "odometry.csv"
    lines = path.read_text().splitlines()
    cells = lines[101].split(",")                   # line 102: t = 10.0 s
    lines[101] = ",".join([cells[0], "NaN", *cells[2:]])
    lines[301] = lines[300]                         # line 302 repeats line 301 (t = 29.9 s)
    path.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    res = run_robot(cli_runner, sim, out, "--odometry", path)
    assert res.exit_code == 1, res.output
    said = [ln for ln in res.stderr.splitlines() if ln.startswith("insproc: warning:")]
    assert any("odometry.csv:102: 1 record with NaN left out" in ln for ln in said), res.stderr
    assert any("odometry.csv:302: 1 record repeating" in ln for ln in said), res.stderr
    record = json.loads((out / "run.json").read_text())
    assert record["inputs"]["odometry"]["samples"] == 859
    assert record["stats"]["filter"]["measurements"]["odometry"]["accepted"] > 800
