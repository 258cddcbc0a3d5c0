"""ROS conventions of the message readers: geometry_msgs/Vector3Stamped magnetometers (the
imu_tools convention, with no unit: tesla, gauss, unit vectors) and the orientation a
sensor_msgs/Imu message carries (REP-103/145: the sensor frame in ENU).

The logs are packed by hand (tests.mcap_helpers) and converted to ROS 1 bags by rosbags;
the expected attitudes are worked out from the frames, not from the reader."""

from __future__ import annotations

import numpy as np
import pytest

from insproc.errors import DataError
from insproc.io.mcap_input import McapOptions, read_log
from tests.mcap_helpers import imu_msg, vector3_msg, write_log
from tests.rosbag_helpers import mcap_messages, quat_xyzw_from_rpy, write_ros1_bag

T0 = 1.7e9
#: the Earth's field in a level FLU sensor facing north: 20 uT north, 40 uT down [T]
M_FLU = np.array([20e-6, 0.0, -40e-6])


def _log(path, mag_values, *, mag_topic="/imu/mag", orientation=None, cov=None, n=100):
    t = T0 + np.arange(n) * 0.01
    imu = [(tk, imu_msg(tk, (0.0, 0.0, 0.0), (0.0, 0.0, 9.81), orientation=orientation,
                        orientation_cov=cov)) for tk in t]
    channels = {"/imu/data": ("sensor_msgs/msg/Imu", imu)}
    if mag_values is not None:
        channels[mag_topic] = ("geometry_msgs/msg/Vector3Stamped",
                               [(tk, vector3_msg(tk, mag_values)) for tk in t[::2]])
    return write_log(path, channels)


@pytest.mark.parametrize("unit, factor", [("T", 1.0), ("uT", 1e6), ("nT", 1e9), ("gauss", 1e4)])
def test_vector3_magnetometer_units_from_the_magnitude(tmp_path, unit, factor):
    mcap = _log(tmp_path / "m.mcap", M_FLU * factor)
    bag = write_ros1_bag(tmp_path / "m.bag", mcap_messages(mcap))
    for path in (mcap, bag):
        log = read_log(path)
        # FLU -> FRD: y and z change sign; the field in tesla whatever the unit
        np.testing.assert_allclose(log.mag.m_b, np.tile([20e-6, 0.0, 40e-6], (50, 1)),
                                   rtol=1e-12)
        assert not log.mag.direction_only
        assert log.info["mag"]["units"].startswith(unit + " ")
        assert log.info["mag"]["type"] == "geometry_msgs/msg/Vector3Stamped"


def test_unit_vectors_are_a_direction_only(tmp_path):
    u = M_FLU / np.linalg.norm(M_FLU)
    mcap = _log(tmp_path / "u.mcap", u)
    log = read_log(write_ros1_bag(tmp_path / "u.bag", mcap_messages(mcap)))
    assert log.mag.direction_only
    np.testing.assert_allclose(np.linalg.norm(log.mag.m_b, axis=1), 1.0, rtol=1e-12)
    assert "unit vectors" in log.info["mag"]["units"]
    sliced = log.mag.between(T0 + 0.2, T0 + 0.5)
    assert sliced.direction_only and len(sliced) == 16
    scaled = log.mag.with_intensity(48e-6)
    np.testing.assert_allclose(np.linalg.norm(scaled.m_b, axis=1), 48e-6, rtol=1e-12)
    np.testing.assert_allclose(scaled.m_b / 48e-6, log.mag.m_b, atol=1e-15)
    assert scaled.direction_only


def test_a_magnitude_of_no_unit_is_one_line(tmp_path):
    with pytest.raises(DataError, match="fits no unit"):
        read_log(_log(tmp_path / "x.mcap", M_FLU * 1e2))     # 0.0045: 4.5 mT, 0.45 uT


def test_vector3_only_by_type_on_a_mag_topic(tmp_path):
    log = read_log(_log(tmp_path / "v.mcap", M_FLU, mag_topic="/imu/angular_velocity"))
    assert log.mag is None
    named = read_log(tmp_path / "v.mcap", McapOptions(topics={"mag": "/imu/angular_velocity"}))
    assert named.mag is not None and len(named.mag) == 50


def test_imu_orientation_as_body_attitude_in_ned(tmp_path):
    # the FLU sensor rolled 0.1 rad (left side up), pitched -0.2 rad about its left axis
    # (nose up), turned 0.5 rad anticlockwise from east: FRD body in NED roll +0.1 (right
    # side down), pitch +0.2 (nose up), heading 90 deg - 0.5 rad
    q = quat_xyzw_from_rpy(0.1, -0.2, 0.5)
    cov = [0.01, 0, 0, 0, 0.0004, 0, 0, 0, 0.04]
    mcap = _log(tmp_path / "o.mcap", None, orientation=tuple(q), cov=cov)
    bag = write_ros1_bag(tmp_path / "o.bag", mcap_messages(mcap))
    for path in (mcap, bag):
        imu = read_log(path).imu
        want = [0.1, 0.2, np.pi / 2 - 0.5]
        np.testing.assert_allclose(imu.euler_reported, np.tile(want, (100, 1)), atol=1e-9)
        np.testing.assert_allclose(imu.sigma_euler_reported, np.tile([0.1, 0.02, 0.2], (100, 1)),
                                   rtol=1e-12)
        part = imu.take(slice(10, 20))
        assert part.euler_reported.shape == (10, 3) and part.sigma_euler_reported.shape == (10, 3)


def test_orientation_absent_or_without_covariance(tmp_path):
    none = read_log(_log(tmp_path / "n.mcap", None)).imu           # covariance -1 first
    assert none.euler_reported is None and none.sigma_euler_reported is None
    q = quat_xyzw_from_rpy(0.0, 0.0, np.pi / 2)                    # level, facing north
    unknown = read_log(_log(tmp_path / "z.mcap", None, orientation=tuple(q))).imu
    np.testing.assert_allclose(unknown.euler_reported, 0.0, atol=1e-12)
    assert np.isnan(unknown.sigma_euler_reported).all()            # all-zero covariance
