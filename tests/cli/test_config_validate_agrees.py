"""`insproc config validate` refuses what `insproc run` refuses before it reads a log
(pipeline.config.check_before_data): the same line, at the key's line of the config."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from insproc.cli.main import cli

IMU_CSV = ("time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n"
           + "".join(f"{0.01 * k:.2f},0.0001,-0.0002,0.0001,0.01,-0.02,-9.81\n"
                     for k in range(1, 1001)))
GNSS_CSV = ("time,lat,lon,height,sigma_n,sigma_e,sigma_d\n"
            + "".join(f"{k:.1f},45.0,7.0,250.0,0.5,0.5,1.0\n" for k in range(11)))

#: case -> (config text, the key and message of the refusal)
CASES = {
    # was accepted by validate, refused by run when it built the filter's IMU spec
    "imu-errors-without-unit": (
        ("imu:\n  file: imu.csv\n  grade: tactical\n  errors:\n    gyroscope: {noise: 5}\n"
         "gnss: {file: gnss.csv}\n"), "imu.errors.gyroscope.noise", "5 has no unit"),
    # was accepted by validate; run crashed (ZeroDivisionError in the smoother: no process
    # noise without the accelerometer noise)
    "imu-errors-without-noise": (
        ("imu:\n  file: imu.csv\n  errors:\n    gyroscope: {noise: 0.1 deg/sqrt(h)}\n"
         "gnss: {file: gnss.csv}\ninit: {attitude: [0, 0, 0]}\n"),
        "imu.errors.accelerometer.noise", "the filter needs the accelerometer noise"),
    "clock-offset-without-gnss": (
        "imu: {file: imu.csv, grade: tactical, estimate_time_offset: true}\n",
        "imu.estimate_time_offset", "needs a GNSS log"),
    "pdr-coefficients": (
        ("imu: {file: imu.csv, grade: tactical}\ngnss: {file: gnss.csv}\n"
         "pdr:\n  coefficients: {hopping: [0.7]}\n"), "pdr.coefficients.hopping",
        "unknown motion type 'hopping'"),
    "eci-with-the-filter": (
        ("imu: {file: imu.csv, grade: tactical}\ngnss: {file: gnss.csv}\n"
         "nav: {mechanization: eci}\n"),
        "nav.mechanization", "the filter runs on the NED mechanization"),
    "missing-file": ("imu: {file: imu.csv, grade: tactical}\nmag: {file: nothere.csv}\n",
                     "mag.file", "nothere.csv' not found"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_validate_refuses_what_run_refuses(tmp_path, case):
    text, key, message = CASES[case]
    (tmp_path / "imu.csv").write_text(IMU_CSV)
    (tmp_path / "gnss.csv").write_text(GNSS_CSV)
    config = tmp_path / "c.yaml"
    config.write_text(text)
    runner = CliRunner()
    validated = runner.invoke(cli, ["config", "validate", str(config)])
    ran = runner.invoke(cli, ["run", str(config), "-o", str(tmp_path / "out"), "--no-plots",
                              "--quiet"])
    for name, res in (("validate", validated), ("run", ran)):
        assert res.exception is None or isinstance(res.exception, SystemExit), (name, res)
        assert res.exit_code == 2, (name, res.output)
        err = res.stderr.strip()
        assert "\n" not in err and err.startswith(f"insproc: error: {config}:"), (name, err)
        assert key in err and message in err, (name, err)
    assert validated.stderr == ran.stderr           # the same line, at the key's line
    assert not (tmp_path / "out").exists()


def test_a_good_config_is_ok(tmp_path):
    (tmp_path / "imu.csv").write_text(IMU_CSV)
    (tmp_path / "gnss.csv").write_text(GNSS_CSV)
    config = tmp_path / "c.yaml"
    config.write_text("imu: {file: imu.csv, grade: tactical}\ngnss: {file: gnss.csv}\n")
    res = CliRunner().invoke(cli, ["config", "validate", str(config)])
    assert res.exit_code == 0 and f"{config}: ok" in res.output
