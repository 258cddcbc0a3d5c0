"""insproc.integrity.physical: each check refuses the unit error it is for and passes real
quantities (a gyro at rest measures the Earth rate plus its bias, Groves 2015 eq. 37 and
Table 2; IMU rates of 1 Hz .. 10 kHz)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from insproc.earth import earth_rate_ned
from insproc.errors import DataError
from insproc.integrity.physical import (
    check_angular_rate,
    check_gnss_sigmas,
    check_sample_rate,
    check_time_units,
)
from insproc.sensors.grades import spec_from_dict
from insproc.timeseries import ImuData
from insproc.units import G0

DEG_H = np.radians(1.0) / 3600.0          # 1 deg/h in rad/s
L = np.radians(45.0)


def _rest_then_turn(bias_b: np.ndarray, *, turn_rate: float = np.radians(20.0),
                    scale: float = 1.0, n: int = 3000, rate_hz: float = 100.0,
                    seed: int = 3) -> ImuData:
    """A level IMU at rest facing north for 20 s, then turning at ``turn_rate`` about down;
    gyro noise 0.01 deg/s per sample, the gyro output times ``scale``."""
    rng = np.random.default_rng(seed)
    w = np.tile(earth_rate_ned(L) + bias_b, (n, 1)) + rng.normal(0.0, np.radians(0.01), (n, 3))
    w[2000:, 2] += turn_rate
    f = np.tile([0.0, 0.0, -G0], (n, 1)) + rng.normal(0.0, 0.005, (n, 3))
    return ImuData(time=np.arange(n) / rate_hz, gyro=w * scale, accel=f, source="imu.csv")


@pytest.fixture(scope="module")
def tactical():
    return spec_from_dict({"grade": "tactical"})


@pytest.fixture(scope="module")
def consumer():
    return spec_from_dict({"grade": "consumer"})


def test_a_gyro_in_rad_s_passes(tactical):
    check_angular_rate(_rest_then_turn(np.array([10.0, -10.0, 10.0]) * DEG_H), spec=tactical,
                       platform="car")


def test_a_gyro_in_deg_s_is_refused_at_rest(tactical):
    imu = _rest_then_turn(np.array([10.0, -10.0, 10.0]) * DEG_H, turn_rate=0.0,
                          scale=180.0 / np.pi)
    with pytest.raises(DataError, match="at rest the gyros read .* deg/s read as rad/s") as exc:
        check_angular_rate(imu, spec=tactical)
    assert "units: {gyro: deg/s}" in exc.value.hint


def test_a_consumer_gyro_with_a_large_bias_is_not_refused(consumer):
    """1 deg/s of bias (18 sigma of the consumer grade per axis, 10 sigma as a vector) is a
    bad gyro, not a unit: the rest test allows 15 sigma per axis."""
    check_angular_rate(_rest_then_turn(np.array([0.6, -0.6, 0.5]) * np.radians(1.0),
                                       turn_rate=0.0), spec=consumer)


def test_without_a_spec_rest_says_nothing_but_a_turn_does():
    imu = _rest_then_turn(np.array([10.0, -10.0, 10.0]) * DEG_H, turn_rate=0.0,
                          scale=180.0 / np.pi)
    check_angular_rate(imu, spec=None)                    # an uncalibrated MEMS could read so
    turning = _rest_then_turn(np.zeros(3), turn_rate=np.radians(20.0), scale=180.0 / np.pi)
    with pytest.raises(DataError, match=r"beyond 180 deg/s \(the platform.s envelope\): a gyro"):
        check_angular_rate(turning, spec=None, platform="car")
    check_angular_rate(_rest_then_turn(np.zeros(3), turn_rate=np.radians(20.0)), spec=None,
                       platform="car")


@pytest.mark.parametrize("unit, scale", [("ms", 1e3), ("us", 1e6), ("ns", 1e9)])
def test_time_in_another_unit_is_named(unit, scale):
    t = np.arange(1000) * 0.01 * scale
    imu = ImuData(time=t, gyro=np.zeros((1000, 3)), accel=np.tile([0, 0, -G0], (1000, 1)),
                  source="imu.csv")
    with pytest.raises(DataError, match="no IMU's rate") as exc:
        check_time_units(imu)
    assert f"units: {{time: {unit}}} (100 Hz then)" in exc.value.hint


def test_real_rates_pass_and_an_absurd_stamp_is_named():
    for rate in (1.0, 100.0, 2000.0):
        t = np.arange(500) / rate
        imu = ImuData(time=t, gyro=np.zeros((500, 3)), accel=np.tile([0, 0, -G0], (500, 1)))
        assert check_time_units(imu) == pytest.approx(1.0 / rate)
    t = np.arange(500) * 0.01
    t[-1] = 1e300
    imu = ImuData(time=t, gyro=np.zeros((500, 3)), accel=np.tile([0, 0, -G0], (500, 1)))
    with pytest.raises(DataError, match="time stamps far off the rest of the log"):
        check_time_units(imu)


@pytest.mark.parametrize("rate, platform, flagged", [
    (30.0, "car", True), (100.0, "car", False), (30.0, None, False), (1.0, None, True),
    (50.0, "pedestrian-foot", True), (10.0, "ship", False)])
def test_the_sample_rate_against_the_platform(rate, platform, flagged):
    t = np.arange(200) / rate
    imu = ImuData(time=t, gyro=np.zeros((200, 3)), accel=np.tile([0, 0, -G0], (200, 1)))
    found = check_sample_rate(imu, platform)
    assert bool(found) == flagged
    if flagged:
        assert found[0].severity == "error" and found[0].type == "sample_rate"


@pytest.mark.parametrize("bad, ok", [(0.0, False), (-1.0, False), (np.inf, False),
                                     (1e300, False), (np.nan, True), (30.0, True)])
def test_gnss_sigmas(bad, ok):
    sigma = np.full((5, 3), 0.5)
    sigma[3, 1] = bad
    gnss = SimpleNamespace(time=np.arange(5.0), sigma_r_n=sigma, sigma_v_n=None, source="g.csv")
    if ok:
        check_gnss_sigmas(gnss, lines=[2, 3, 4, 5, 6])
        return
    with pytest.raises(DataError, match="a GNSS position sigma of .* at t=3.000 s") as exc:
        check_gnss_sigmas(gnss, lines=[2, 3, 4, 5, 6])
    assert exc.value.line == 5 and str(exc.value).startswith("g.csv:5: ")


def _gnss_track(speed: float, n: int = 21):
    from insproc.timeseries import GnssData

    t = np.arange(n, dtype=float)
    return GnssData(time=t, L_a=L + speed * t / 6.378e6, lambda_a=np.zeros(n),
                    h_a=np.full(n, 100.0))


@pytest.mark.parametrize("speed, refused", [(5.0, True), (0.0, False)])
def test_an_imu_frozen_while_the_gnss_moves_is_refused(speed, refused):
    """Every sample one value: at rest it may be an error-free simulation; at 5 m/s it is a
    dead sensor."""
    from insproc.integrity.physical import check_frozen

    n = 2001
    imu = ImuData(time=np.arange(n) / 100.0, gyro=np.tile([1e-4, 0.0, 2e-5], (n, 1)),
                  accel=np.tile([0.1, 0.0, -G0], (n, 1)), source="imu.csv")
    if refused:
        with pytest.raises(DataError, match="frozen"):
            check_frozen(imu, _gnss_track(speed))
    else:
        check_frozen(imu, _gnss_track(speed))
    moving = _rest_then_turn(np.zeros(3))
    check_frozen(moving, _gnss_track(5.0, n=30))          # a real IMU varies: no refusal
