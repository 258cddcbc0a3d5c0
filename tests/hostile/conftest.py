"""A small clean simulated log shared by the hostile-input cases, and its clean run."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from insproc.cli.main import cli

#: 20 s at 100 Hz IMU, 1 Hz GNSS, 10 Hz magnetometer: a car at rest, then driving.
SCENARIO = """
name: hostile
seed: 7
start: {time: 0 s, position: [45, 7, 250], heading: 0 deg}
platform: car
imu: {rate: 100 Hz, kind: rate, grade: tactical}
gnss: {rate: 1 Hz, sigma: 0.5 m, velocity_sigma: 0.1 m/s}
mag: {rate: 10 Hz, declination: 2.6 deg, inclination: 62 deg, intensity: 47.6 uT, noise: 0.2 uT}
segments:
  - stationary: {duration: 10 s}
  - accelerate: {speed: 5 m/s, acceleration: 1 m/s^2}
  - cruise: {duration: 5 s}
"""


@pytest.fixture(scope="session")
def hostile_sim(tmp_path_factory) -> Path:
    """The clean logs: imu.csv, gnss.csv, mag.csv, truth.csv (made once per session)."""
    root = tmp_path_factory.mktemp("hostile-sim")
    (root / "scenario.yaml").write_text(SCENARIO)
    result = CliRunner().invoke(cli, ["simulate", str(root / "scenario.yaml"), "-o",
                                      str(root / "sim"), "--quiet"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return root / "sim"


@pytest.fixture(scope="session")
def hostile_env(tmp_path_factory, hostile_sim) -> dict:
    """The clean logs, the output folder of their clean run, and a folder for the cases."""
    from tests.hostile.cases import base_inputs

    root = tmp_path_factory.mktemp("hostile-clean-run")
    out = root / "out"
    result = CliRunner().invoke(cli, ["run", *base_inputs(hostile_sim), "-o", str(out),
                                      "--no-plots", "--quiet"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    cases = tmp_path_factory.mktemp("hostile-cases")
    return {"sim": hostile_sim, "clean_out": out, "cases": cases, "copytree": shutil.copytree}
