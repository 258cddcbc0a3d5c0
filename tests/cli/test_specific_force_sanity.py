"""A log whose accelerometer is no accelerometer on Earth in m/s^2 (all zero; in g; in mg)
is refused before the run with one line naming the file and the unit that would make it
gravity; a real log in m/s^2, at rest or moving, passes (insproc.integrity.physical)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from insproc.cli.main import cli
from insproc.errors import DataError
from insproc.integrity.physical import check_specific_force
from insproc.timeseries import ImuData
from insproc.units import G0


def _imu(scale: float, n: int = 2000, seed: int = 1) -> ImuData:
    """A level IMU at rest then accelerating at 3 m/s^2 ahead, accelerometer in 1/scale."""
    rng = np.random.default_rng(seed)
    f = np.tile([0.0, 0.0, -G0], (n, 1)) + rng.normal(0.0, 0.05, (n, 3))
    f[n // 2:, 0] += 3.0
    return ImuData(time=0.01 * np.arange(1, n + 1), gyro=rng.normal(0.0, 1e-3, (n, 3)),
                   accel=f * scale, source="imu.csv")


def test_a_real_log_passes_at_rest_and_moving():
    assert check_specific_force(_imu(1.0)) == pytest.approx(G0, rel=0.05)


@pytest.mark.parametrize("scale, unit", [(1.0 / G0, "g"), (1e3 / G0, "mg"), (100.0, "mg or Gal")])
def test_an_accelerometer_in_another_unit_is_named(scale, unit):
    with pytest.raises(DataError, match=f"gravity in {unit} ") as exc:
        check_specific_force(_imu(scale))
    assert f"accel: {unit.split()[0]}" in exc.value.hint


def test_an_all_zero_log_is_one_line_and_nothing_written(tmp_path):
    lines = ["time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z"]
    lines += [f"{0.01 * k:.2f},0,0,0,0,0,0" for k in range(1, 2001)]
    (tmp_path / "zero.csv").write_text("\n".join(lines) + "\n")
    res = CliRunner().invoke(cli, ["run", "--imu", str(tmp_path / "zero.csv"), "--imu-grade",
                                   "consumer", "--init-pos", "45,7,100", "-o", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and len(res.stderr.strip().splitlines()) == 1
    assert f"{tmp_path / 'zero.csv'}: the median specific force is 0 m/s^2" in res.stderr
    assert not (tmp_path / "o").exists()
