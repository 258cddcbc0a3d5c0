"""read_odometry / write_odometry: the canonical layout round trip and foreign layouts
(odometry.format: columns, units, axes)."""

from __future__ import annotations

import numpy as np
import pytest

from insproc.errors import ConfigError, DataError
from insproc.io.csv import read_odometry, write_odometry
from insproc.timeseries import OdometryData


def test_canonical_round_trip_bit_for_bit(tmp_path):
    rng = np.random.default_rng(3)
    n = 50
    t = 1_700_000_000.0 + 0.1 * np.arange(n)
    v = rng.normal(size=(n, 3))
    v[::7, 1:] = np.nan                                   # forward speed only on some rows
    odo = OdometryData(time=t, v_b=v, sigma_v_b=rng.uniform(0.01, 0.1, (n, 3)),
                       omega_b=rng.normal(size=(n, 3)))
    write_odometry(odo, tmp_path / "odometry.csv")
    back = read_odometry(tmp_path / "odometry.csv")
    for name in ("time", "v_b", "sigma_v_b", "omega_b"):
        np.testing.assert_array_equal(getattr(back, name), getattr(odo, name), err_msg=name)


def test_wheel_speed_log_in_km_per_hour_and_flu_axes(tmp_path):
    """time in ms, a forward speed in km/h and a lateral one (FLU: left positive), a sigma:
    36 km/h forward and 3.6 km/h to the left are 10 m/s forward and -1 m/s right (FRD)."""
    p = tmp_path / "wheels.txt"
    p.write_text("# wheel speeds\nstamp;speed;side;sd\n1000;36;3.6;0.36\n1100;18;0;0.36\n")
    fmt = {"columns": {"time": "stamp", "vel_x": "speed", "vel_y": "side", "sigma_vel_x": "sd"},
           "units": {"time": "ms", "velocity": "km/h", "sigma_vel": "km/h"},
           "axes": "FLU", "delimiter": ";", "comment": "#"}
    odo = read_odometry(p, fmt)
    np.testing.assert_allclose(odo.time, [1.0, 1.1])
    np.testing.assert_allclose(odo.v_b[:, :2], [[10.0, -1.0], [5.0, 0.0]])
    assert np.isnan(odo.v_b[:, 2]).all() and odo.omega_b is None
    np.testing.assert_allclose(odo.sigma_v_b[:, 0], 0.1)
    assert np.isnan(odo.sigma_v_b[:, 1:]).all()


def test_a_general_rotation_rotates_the_sigmas_as_a_covariance(tmp_path):
    """Odometry axes yawed 30 deg from the vehicle's: v_b = C_s_b v_s, sigma_b the square roots
    of diag(C_s_b diag(sigma_s^2) C_s_b^T)."""
    p = tmp_path / "odometry.csv"
    p.write_text("time,vel_x,vel_y,vel_z,sigma_vel_x,sigma_vel_y,sigma_vel_z\n"
                 "0,1,0,0,0.1,0.2,0.3\n1,2,0,0,0.1,0.2,0.3\n")
    odo = read_odometry(p, {"axes": {"euler_deg": [0, 0, 30]}})
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    np.testing.assert_allclose(odo.v_b[0], [c, -s, 0.0], atol=1e-15)
    np.testing.assert_allclose(odo.sigma_v_b[0], [np.hypot(0.1 * c, 0.2 * s),
                                                  np.hypot(0.1 * s, 0.2 * c), 0.3])


def test_bad_layouts_name_the_key_and_the_line(tmp_path):
    p = tmp_path / "odometry.csv"
    p.write_text("time,vel_x\n0,1\n0.1,\n")
    with pytest.raises(DataError) as exc:
        read_odometry(p)
    assert exc.value.line == 3
    with pytest.raises(ConfigError) as exc:
        read_odometry(p, {"columns": {"lat": "x"}})
    assert "odometry.format.columns.lat" in str(exc.value)
    with pytest.raises(ConfigError) as exc:
        read_odometry(p, {"units": {"velocity": "deg"}})
    assert "odometry.format.units.velocity" in str(exc.value)
