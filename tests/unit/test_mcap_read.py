"""Reading ROS 2 / Foxglove MCAP logs into ImuData, GnssData, MagData and OdometryData."""

from __future__ import annotations

import json

import numpy as np
import pytest

from insproc.errors import DataError
from insproc.io.mcap_input import FLU_TO_FRD, McapOptions, read_mcap
from tests.conftest import SHARED_DATA
from tests.mcap_helpers import (imu_msg, mag_msg, navsat_msg, odom_msg, twist_msg,
                                write_log)

HUSKY = SHARED_DATA / "husky-mcap" / "husky_gps_imu_odom.mcap"
T0 = 1_700_000_000.0
IMU_T = "sensor_msgs/msg/Imu"


def _imu_series(n=50, dt=0.01):
    t = T0 + dt * np.arange(n)
    gyro = np.column_stack([0.01 * np.arange(n), -0.02 * np.ones(n), 0.03 * np.sin(t - T0)])
    accel = np.column_stack([0.1 * np.ones(n), -0.2 * np.ones(n), 9.8 + 0.01 * np.arange(n)])
    return t, gyro, accel


def _imu_log(tmp_path, name="imu.mcap", **kw):
    t, g, a = _imu_series()
    msgs = [(tk, imu_msg(tk, gk, ak)) for tk, gk, ak in zip(t, g, a)]
    return write_log(tmp_path / name, {"/imu": (IMU_T, msgs)}, **kw), t, g, a


@pytest.mark.parametrize("compression,chunked", [("zstd", True), ("lz4", True),
                                                 ("none", True), ("none", False)])
def test_imu_flu_to_frd_every_container_layout(tmp_path, compression, chunked):
    path, t, g, a = _imu_log(tmp_path, compression=compression, chunked=chunked)
    log = read_mcap(path)
    assert len(log.imu) == t.size
    np.testing.assert_allclose(log.imu.time, t, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(log.imu.gyro, g @ FLU_TO_FRD.T)
    np.testing.assert_array_equal(log.imu.accel, a @ FLU_TO_FRD.T)
    assert log.imu.kind == "rate"
    assert log.imu.accel[0, 2] < -9.0          # REP-145 +g up -> data contract -g on down
    info = log.info["imu"]
    assert info["topic"] == "/imu" and info["frame_id"] == "imu_link" and info["used"] == t.size
    np.testing.assert_allclose(info["sigma_gyro"], [0.02] * 3)
    assert log.gnss is None and log.mag is None and log.odometry is None


def test_mount_matrix_and_log_time(tmp_path):
    t, g, a = _imu_series()
    msgs = [(tk, imu_msg(tk, gk, ak)) for tk, gk, ak in zip(t, g, a)]
    path = write_log(tmp_path / "x.mcap", {"/imu": (IMU_T, msgs)}, log_delay_ns=25_000_000)
    C_s_b = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])   # RUB
    log = read_mcap(path, McapOptions(C_s_b_imu=C_s_b, time="log"))
    np.testing.assert_array_equal(log.imu.gyro, g @ C_s_b.T)
    np.testing.assert_allclose(log.imu.time, t + 0.025, atol=1e-6)


def test_big_endian_messages(tmp_path):
    t, g, a = _imu_series(10)
    msgs = [(tk, imu_msg(tk, gk, ak, little=bool(k % 2))) for k, (tk, gk, ak) in enumerate(zip(t, g, a))]
    log = read_mcap(write_log(tmp_path / "be.mcap", {"/imu": (IMU_T, msgs)}))
    np.testing.assert_array_equal(log.imu.gyro, g @ FLU_TO_FRD.T)


def test_gnss_covariance_enu_to_ned_status_and_velocity(tmp_path):
    t = T0 + 0.5 * np.arange(6)
    fixes = [
        (t[0], navsat_msg(t[0], 45.0, 7.0, 250.0, cov=(4, 0, 0, 0, 1, 0, 0, 0, 9), cov_type=2)),
        (t[1], navsat_msg(t[1], 45.1, 7.1, 251.0, cov_type=0)),                # unknown
        (t[2], navsat_msg(t[2], 45.2, 7.2, 252.0, cov=(0,) * 9, cov_type=2)),    # zeros
        (t[3], navsat_msg(t[3], 45.3, 7.3, 253.0, status=-1)),                 # no fix
        (t[4], navsat_msg(t[4], 0.0, 0.0, 0.0)),                               # all zero
        (t[5], navsat_msg(t[5], float("nan"), 7.5, 255.0)),                    # NaN
    ]
    vel = [(t[0], twist_msg(t[0], (1.0, 2.0, 3.0))), (t[1] + 0.2, twist_msg(t[1] + 0.2, (9, 9, 9)))]
    path = write_log(tmp_path / "g.mcap", {"/fix": ("sensor_msgs/msg/NavSatFix", fixes),
                                            "/vel": ("geometry_msgs/msg/TwistWithCovarianceStamped", vel)})
    log = read_mcap(path, McapOptions(topics={"gnss_velocity": "/vel"}))
    g = log.gnss
    assert len(g) == 3
    np.testing.assert_allclose(np.degrees(g.L_a), [45.0, 45.1, 45.2])
    np.testing.assert_allclose(g.h_a, [250.0, 251.0, 252.0])
    np.testing.assert_allclose(g.sigma_r_n[0], [1.0, 2.0, 3.0])        # N from C[4], E from C[0]
    assert np.all(np.isnan(g.sigma_r_n[1:]))                          # unknown -> config default
    np.testing.assert_array_equal(g.fix, [1.0, 1.0, 1.0])
    np.testing.assert_allclose(g.v_ea_n[0], [2.0, 1.0, -3.0])         # ENU -> NED
    np.testing.assert_allclose(g.sigma_v_n[0], [0.1, 0.1, 0.2])
    assert np.all(np.isnan(g.v_ea_n[1:]))                             # no velocity at that time
    assert log.info["gnss"]["dropped"] == {"nan": 1, "no_fix": 1, "zero": 1}


def test_mag_tesla_and_odometry_flu_to_frd(tmp_path):
    t = T0 + 0.1 * np.arange(5)
    mags = [(tk, mag_msg(tk, (2e-5, 1e-6, -4e-5))) for tk in t]
    odo = [(tk, odom_msg(tk, (1.0, 0.1, 0.0), (0.0, 0.0, 0.2))) for tk in t]
    path = write_log(tmp_path / "m.mcap", {"/mag": ("sensor_msgs/msg/MagneticField", mags),
                                            "/odom": ("nav_msgs/msg/Odometry", odo)})
    log = read_mcap(path)
    np.testing.assert_allclose(log.mag.m_b, [[2e-5, -1e-6, 4e-5]] * 5)   # T, FRD
    np.testing.assert_allclose(log.odometry.v_b, [[1.0, -0.1, 0.0]] * 5)
    np.testing.assert_allclose(log.odometry.omega_b, [[0.0, 0.0, -0.2]] * 5)
    np.testing.assert_allclose(log.odometry.sigma_v_b, np.sqrt(0.001))
    assert log.info["odometry"]["frame_id"] == "odom"


def test_bad_messages_are_counted_and_dropped(tmp_path):
    t, g, a = _imu_series(20)
    msgs = [(tk, imu_msg(tk, gk, ak)) for tk, gk, ak in zip(t, g, a)]
    msgs[3] = (t[3], imu_msg(t[3], (np.nan, 0, 0), a[3]))                 # NaN
    msgs[5] = (t[5], imu_msg(t[5], (0, 0, 0), (0, 0, 0)))                 # all zero
    msgs[7] = (t[7], imu_msg(t[7], g[7], a[7], frame="other"))            # wrong frame
    msgs[9] = (t[9], msgs[9][1][:60])                                     # cut short
    msgs[11] = (t[11], imu_msg(t[10], g[11], a[11]))                      # repeated stamp
    msgs[13], msgs[14] = (t[13], imu_msg(t[14], g[14], a[14])), (t[14], imu_msg(t[13], g[13], a[13]))
    log = read_mcap(write_log(tmp_path / "bad.mcap", {"/imu": (IMU_T, msgs)}))
    info = log.info["imu"]
    assert info["dropped"] == {"frame_id": 1, "malformed": 1, "nan": 1, "repeated_time": 1,
                               "zero": 1}
    assert info["used"] == len(log.imu) == 15
    assert info["reordered"] == 1
    assert np.all(np.diff(log.imu.time) > 0)


def test_location_fix_json(tmp_path):
    t = T0 + np.arange(3.0)
    rows = [(tk, json.dumps({"timestamp": {"sec": int(tk), "nsec": 0}, "frame_id": "gps",
                             "latitude": 45.0 + k, "longitude": 7.0, "altitude": 100.0,
                             "position_covariance": [4, 0, 0, 0, 1, 0, 0, 0, 9],
                             "position_covariance_type": 2}).encode())
            for k, tk in enumerate(t)]
    rows.append((t[-1] + 1, b"{not json"))
    log = read_mcap(write_log(tmp_path / "lf.mcap", {"/loc": ("foxglove.LocationFix", rows, "json")}))
    np.testing.assert_allclose(np.degrees(log.gnss.L_a), [45, 46, 47])
    np.testing.assert_allclose(log.gnss.sigma_r_n, [[1.0, 2.0, 3.0]] * 3)
    assert log.info["gnss"]["dropped"] == {"malformed": 1}


def test_truncated_file_is_one_data_error(tmp_path):
    path, *_ = _imu_log(tmp_path)
    data = path.read_bytes()
    end_of_data = data.rindex(b"\x0f\x04" + bytes(7))   # the DataEnd record: messages before it
    for cut in (4, 8, 20, 200, end_of_data // 3, end_of_data // 2, end_of_data - 3):
        p = tmp_path / f"cut{cut}.mcap"
        p.write_bytes(data[:cut])
        with pytest.raises(DataError) as err:
            read_mcap(p)
        assert "\n" not in str(err.value)


def test_corrupt_bytes_never_raise_anything_but_data_error(tmp_path, rng):
    path, *_ = _imu_log(tmp_path, compression="none")
    data = np.frombuffer(path.read_bytes(), dtype=np.uint8)
    for k in range(30):
        bad = data.copy()
        idx = rng.integers(8, len(bad), size=8)
        bad[idx] = rng.integers(0, 256, size=8, dtype=np.uint8)
        p = tmp_path / f"corrupt{k}.mcap"
        p.write_bytes(bytes(bad))
        try:
            read_mcap(p)
        except DataError:
            pass


def test_not_mcap_missing_topic_wrong_schema_ambiguous(tmp_path):
    p = tmp_path / "plain.mcap"
    p.write_text("time,gyro_x\n")
    with pytest.raises(DataError, match="not an MCAP"):
        read_mcap(p)
    path, *_ = _imu_log(tmp_path)
    with pytest.raises(DataError, match="topic /nope is not in the log") as err:
        read_mcap(path, McapOptions(topics={"imu": "/nope"}))
    assert "/imu (sensor_msgs/msg/Imu)" in str(err.value)
    with pytest.raises(DataError, match="no gnss messages"):
        read_mcap(path, McapOptions(required=("gnss",)))
    t = T0 + np.arange(3.0)
    odd = write_log(tmp_path / "odd.mcap", {
        "/imu": ("my_msgs/msg/Strange", [(tk, b"\0\1\0\0") for tk in t]),
        "/a": (IMU_T, [(tk, imu_msg(tk, (0, 0, 1), (0, 0, 9.8))) for tk in t]),
        "/b": (IMU_T, [(tk, imu_msg(tk, (0, 0, 1), (0, 0, 9.8))) for tk in t])})
    with pytest.raises(DataError, match="carries my_msgs/msg/Strange"):
        read_mcap(odd, McapOptions(topics={"imu": "/imu"}))
    with pytest.raises(DataError, match="several imu topics: /a, /b"):
        read_mcap(odd)
    assert len(read_mcap(odd, McapOptions(topics={"imu": "/b"})).imu) == 3


def test_no_usable_message_on_a_named_topic(tmp_path):
    t = T0 + np.arange(3.0)
    path = write_log(tmp_path / "z.mcap", {"/imu": (IMU_T, [(tk, imu_msg(tk, (0, 0, 0), (0, 0, 0)))
                                                             for tk in t])})
    with pytest.raises(DataError, match="no usable imu message on /imu"):
        read_mcap(path, McapOptions(topics={"imu": "/imu"}))


@pytest.mark.skipif(not HUSKY.exists(), reason="shared husky-mcap log not present")
def test_husky_log_matches_rosbags():
    """Every IMU, fix and odometry value as rosbags deserialises it (an independent decoder)."""
    rosbags = pytest.importorskip("rosbags.highlevel")
    log = read_mcap(HUSKY)
    ref: dict[str, list] = {"/imu/data": [], "/fix": [], "/husky_velocity_controller/odom": []}
    with rosbags.AnyReader([HUSKY]) as rd:
        for con, _ts, raw in rd.messages():
            m = rd.deserialize(raw, con.msgtype)
            t = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
            if con.topic == "/imu/data":
                w, f = m.angular_velocity, m.linear_acceleration
                ref[con.topic].append([t, w.x, w.y, w.z, f.x, f.y, f.z])
            elif con.topic == "/fix":
                ref[con.topic].append([t, m.latitude, m.longitude, m.altitude])
            else:
                v = m.twist.twist.linear
                ref[con.topic].append([t, v.x, v.y, v.z])
    imu = np.array(ref["/imu/data"])
    assert len(log.imu) == 11865 == len(imu)
    np.testing.assert_array_equal(log.imu.time, imu[:, 0])
    np.testing.assert_array_equal(log.imu.gyro, imu[:, 1:4] @ FLU_TO_FRD.T)
    np.testing.assert_array_equal(log.imu.accel, imu[:, 4:7] @ FLU_TO_FRD.T)
    fix = np.array(ref["/fix"])
    np.testing.assert_array_equal(np.degrees(log.gnss.L_a), np.degrees(np.radians(fix[:, 1])))
    np.testing.assert_array_equal(log.gnss.h_a, fix[:, 3])
    odo = np.array(ref["/husky_velocity_controller/odom"])
    np.testing.assert_array_equal(log.odometry.v_b, odo[:, 1:4] * [1, -1, -1])
    np.testing.assert_allclose(log.gnss.sigma_r_n[0], [0.9, 0.9, 1.8])
