"""insproc allan on a static log: the spec it writes is read by the grade loader, with the
white noise it was made with."""

import json

import numpy as np
import pytest
import yaml

from insproc.cli.main import cli
from insproc.io.csv import write_imu
from insproc.sensors.grades import spec_from_dict
from insproc.timeseries import ImuData

pytest.importorskip("allantools")


def test_allan_writes_a_spec_run_accepts(cli_runner, tmp_path):
    rng = np.random.default_rng(2)
    dt, n = 0.01, 120000                        # 20 min at 100 Hz
    N_g, N_a = np.radians(0.3) / 60.0, 100e-6 * 9.80665        # 0.3 deg/sqrt(h), 100 ug/sqrt(Hz)
    t = np.arange(n) * dt
    gyro = rng.normal(size=(n, 3)) * N_g / np.sqrt(dt) + np.array([1e-4, -2e-4, 5e-5])
    accel = rng.normal(size=(n, 3)) * N_a / np.sqrt(dt) + np.array([0.0, 0.0, -9.81])
    write_imu(ImuData(time=t, gyro=gyro, accel=accel, kind="rate"), tmp_path / "imu.csv")
    out = tmp_path / "spec.yaml"
    r = cli_runner.invoke(cli, ["allan", "--imu", str(tmp_path / "imu.csv"), "-o", str(out),
                                "--plot", str(tmp_path / "allan.png"), "--json"])
    assert r.exit_code == 0, r.output
    record = json.loads(r.stdout)
    spec = spec_from_dict(yaml.safe_load(out.read_text()), key="imu.errors")
    np.testing.assert_allclose(np.sqrt(spec.gyro_noise_psd), N_g, rtol=0.1)
    np.testing.assert_allclose(np.sqrt(spec.accel_noise_psd), N_a, rtol=0.1)
    assert record["axes"]["gyroscope_x"]["noise_si"] == pytest.approx(N_g, rel=0.1)
    png = (tmp_path / "allan.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000
    again = cli_runner.invoke(cli, ["allan", "--imu", str(tmp_path / "imu.csv"), "-o", str(out)])
    assert again.exit_code == 2 and "exists" in again.output


def test_allan_refuses_a_short_log(cli_runner, tmp_path):
    t = np.arange(1000) * 0.01
    accel = np.tile([0.0, 0.0, -9.81], (1000, 1))         # at rest (all zero: refused so)
    write_imu(ImuData(time=t, gyro=np.zeros((1000, 3)), accel=accel, kind="rate"),
              tmp_path / "imu.csv")
    r = cli_runner.invoke(cli, ["allan", "--imu", str(tmp_path / "imu.csv"), "-o", str(tmp_path / "s.yaml")])
    assert r.exit_code == 2 and "at least a minute" in r.output
