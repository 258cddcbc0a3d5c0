"""A command's positional argument (insproc.cli.logs.is_log / log_argument): a YAML config
stays the config; a CSV log (by its name, or by content when the name says nothing) becomes
the IMU log (magcal: the magnetometer log)."""

from __future__ import annotations

import gzip

import pytest

from insproc.cli.logs import is_log, log_argument

CSV = "time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n0.00,0,0,0,0,0,-9.8\n"
YAML = "# a run\nimu:\n  file: imu.csv\n  grade: consumer\n"


@pytest.mark.parametrize("name, text, log", [
    ("run.yaml", YAML, False), ("run.yml", CSV, False), ("run", YAML, False),
    ("run.cfg", "---\nimu: {file: imu.csv}\n", False),
    ("imu.csv", CSV, True), ("imu.txt", CSV, True), ("imu", CSV, True),
    ("imu.log", "# logger v2\n\n0.00 0 0 0 0 0 -9.8\n", True),
])
def test_a_config_or_a_log(tmp_path, name, text, log):
    path = tmp_path / name
    path.write_text(text)
    assert is_log(str(path)) is log


def test_gzip_missing_and_standard_input(tmp_path):
    path = tmp_path / "imu.bin"
    path.write_bytes(gzip.compress(CSV.encode()))
    assert is_log(str(path)) and is_log(str(tmp_path / "x.csv.gz")) is False   # missing
    assert not is_log("-") and not is_log(str(tmp_path))


def test_log_argument_names_the_input(tmp_path):
    path = tmp_path / "static.csv"
    path.write_text(CSV)
    overrides, origin = {}, {}
    assert log_argument(str(path), overrides, origin) is None
    assert overrides == {"imu.file": str(path)} and origin == {"imu.file": "CONFIG"}
    overrides = {"mag.file": "given.csv"}
    assert log_argument(str(path), overrides, {}, key="mag.file") is None
    assert overrides == {"mag.file": "given.csv"}          # the command line's wins
    (tmp_path / "run.yaml").write_text(YAML)
    assert log_argument(str(tmp_path / "run.yaml"), {}, {}) == str(tmp_path / "run.yaml")
