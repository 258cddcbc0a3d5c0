"""`insproc run --truth`: the reference's layout is checked before the run, its rows are read
after it (for the report only); a damaged row is still one line, exit 2, and no result set."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from insproc.cli.main import cli
from insproc.io.csv import read_trajectory
from insproc.report.metrics import ned_position_error
from tests.cli.test_run_cli import assert_no_outputs, assert_one_line_error

SCENARIO = """\
name: truth-late
seed: 5
start: {position: [47.3, 8.5, 420], heading: 10 deg}
imu: {rate: 50 Hz, kind: rate, grade: tactical}
gnss: {rate: 1 Hz, sigma: 0.3 m, lever_arm: [0.5, -0.3, -1.2]}
segments:
  - stationary: {duration: 5 s}
  - accelerate: {speed: 8 m/s, acceleration: 2 m/s^2}
  - turn: {angle: 90 deg, rate: 9 deg/s}
  - cruise: {duration: 10 s}
"""


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    root = tmp_path_factory.mktemp("truth_late")
    (root / "scenario.yaml").write_text(SCENARIO)
    res = CliRunner().invoke(cli, ["simulate", str(root / "scenario.yaml"), "-o",
                                   str(root / "sim"), "--quiet"])
    assert res.exit_code == 0, res.output
    return root


def _run(sim, truth, out, *extra):
    return CliRunner().invoke(cli, [
        "run", "--imu", str(sim / "sim" / "imu.csv"), "--gnss", str(sim / "sim" / "gnss.csv"),
        "--lever-arm", "0.5,-0.3,-1.2", "--imu-grade", "tactical", "--quiet",
        "--truth", str(truth), "-o", str(out), *extra])


@pytest.mark.parametrize("plots", [[], ["--no-plots"]], ids=["figures", "no-plots"])
def test_statistics_against_the_truth(sim, tmp_path, plots):
    res = _run(sim, sim / "sim" / "truth.csv", tmp_path / "out", *plots)
    assert res.exit_code in (0, 1), res.output
    truth = read_trajectory(sim / "sim" / "truth.csv")
    sol = read_trajectory(tmp_path / "out" / "trajectory.csv")
    k = np.searchsorted(truth.time, sol.time)        # the solution starts after alignment
    assert np.array_equal(truth.time[k], sol.time)
    dr = ned_position_error(sol.L_b, sol.lambda_b, sol.h_b, truth.L_b[k], truth.lambda_b[k],
                            truth.h_b[k])
    st = json.loads((tmp_path / "out" / "report.json").read_text())["comparison"]["stats"]
    rms = float(np.sqrt(np.mean(dr[:, 0] ** 2 + dr[:, 1] ** 2)))
    assert st["position"]["horizontal"]["rms_m"] == pytest.approx(rms, rel=1e-9)
    assert rms < 2.0                    # the filter with 0.3 m fixes stays on the truth


def test_a_damaged_row_is_refused_without_results(sim, tmp_path):
    lines = (sim / "sim" / "truth.csv").read_text().splitlines(keepends=True)
    k = len(lines) // 2
    lines[k] = lines[k].replace(",", ",abc", 1)
    bad = tmp_path / "truth.csv"
    bad.write_text("".join(lines))
    res = _run(sim, bad, tmp_path / "out")
    assert_one_line_error(res, f"truth.csv:{k + 1}", "not a number")
    assert_no_outputs(tmp_path / "out")


def test_a_header_without_positions_is_refused_before_the_run(sim, tmp_path):
    bad = tmp_path / "truth.csv"
    bad.write_text("a,b,c\n1,2,3\n2,3,4\n")
    res = _run(sim, bad, tmp_path / "out")
    assert_one_line_error(res, "truth.csv", "neither a trajectory")
    assert_no_outputs(tmp_path / "out")
