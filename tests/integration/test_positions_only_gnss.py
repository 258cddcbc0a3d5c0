"""GNSS with positions only (a NavSatFix without a twist, CSV position columns): the course,
the speed and the acceleration for the alignment and the PDR calibration come from the
positions' least-squares slope (insproc.sensors.gnss_track), with sigmas from the position sigma.

Acceptance: the walker (2 s at rest and walking start), the robot with wheel odometry and
the texting walk (course forward, no magnetometer; phone GNSS 3 m and RTK 2 cm) align
themselves: yaw of both solutions within 5 deg 30 s after the motion began (the figures of
tests/integration/test_slow_alignment.py, printed); ``insproc pdr`` on the texting walk with
positions only: distance within 3 % of the true path.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from insproc import earth
from insproc.pipeline.config import resolve_config
from insproc.pipeline.pdr import run_pdr
from tests.integration.filter_harness import simulate
from tests.integration.test_slow_alignment import _check, _config, _measure, _odometry, _walker

DISTANCE_LIMIT = 0.03


def positions_only(sim):
    """The simulation with its GNSS velocities removed."""
    return replace(sim, gnss=replace(sim.gnss, v_ea_n=None, sigma_v_n=None))


def _from_positions(rec):
    assert rec["notes"][0].startswith("GNSS velocities from the positions"), rec["notes"][0]
    assert rec["method"][-1].startswith("heading from the GNSS track"), rec["method"]


@pytest.mark.parametrize("rest", [True, False], ids=["2s-rest", "walking-start"])
def test_body_worn_walker_aligns_from_positions(rest):
    sim = positions_only(_walker("walker-body.yaml", rest))
    rec, *figures = _measure(sim, _config("pedestrian-body"))
    _from_positions(rec)
    assert ("carried back" in rec["method"][-1]) == rest
    _check(rec, *figures)


def test_robot_with_odometry_aligns_from_positions():
    sim = positions_only(simulate("robot-odometry.yaml")[1])
    rec, *figures = _measure(sim, _config("robot"), odometry=_odometry(sim.truth))
    _from_positions(rec)
    assert any("wheel odometry" in n for n in rec["notes"])
    _check(rec, *figures)


@pytest.mark.parametrize("sigma", [3.0, 0.02], ids=["phone-3m", "rtk-2cm"])
def test_texting_walker_aligns_from_positions(sigma):
    sim = positions_only(_walker("pedestrian-handheld-texting.yaml", True, gnss={
        "outages": [], "sigma": [sigma, sigma, 2 * sigma]}))
    rec, *figures = _measure(sim, _config("pedestrian-handheld",
                                          alignment={"course_heading": "forward"}), mag=False)
    _from_positions(rec)
    _check(rec, *figures)


@pytest.fixture(scope="module")
def texting():
    return simulate("pedestrian-handheld-texting.yaml")[1]


def _path_length(truth) -> float:
    ned = earth.llh_to_ned_offset(truth.L_b, truth.lambda_b, truth.h_b, truth.L_b[0],
                                  truth.lambda_b[0], truth.h_b[0])
    return float(np.sum(np.hypot(np.diff(ned[:, 0]), np.diff(ned[:, 1]))))


def _pdr(sim, gnss):
    cfg = _config("pedestrian-handheld", mag={"declination": "0.5 deg"})
    return run_pdr(resolve_config(cfg), sim.imu, gnss, sim.mag)


def test_pdr_calibrated_from_positions_gets_the_distance(texting):
    truth_m = _path_length(texting.truth)
    res = _pdr(texting, positions_only(texting).gnss)
    cal = res.info["calibration"]
    ratio = res.stats["distance_m"] / truth_m - 1.0
    with_v = _pdr(texting, texting.gnss)
    ratio_v = with_v.stats["distance_m"] / truth_m - 1.0
    print(f"\npdr distance from positions {100 * ratio:+.2f} % (with velocities "
          f"{100 * ratio_v:+.2f} %); heading offset {cal['heading_offset_deg']:+.2f} +- "
          f"{cal['sigma_heading_offset_deg']:.2f} deg (truth 0 +- 3), projected on the "
          f"{cal['walking_direction']}; scale sigma {100 * res.model.scale_sigma:.2f} %")
    assert cal["fitted"] and cal["source"].startswith("GNSS velocities from the positions")
    assert abs(ratio) < DISTANCE_LIMIT
    assert abs(ratio_v) < DISTANCE_LIMIT
    assert abs(cal["heading_offset_deg"]) < 3.0 * cal["sigma_heading_offset_deg"] + 3.0
    assert not res.findings


def test_pdr_fit_from_poor_positions_is_a_finding(texting):
    """Positions of 20 m 1-sigma cannot size the steps nor turn the heading: said."""
    g = positions_only(texting).gnss
    rng = np.random.default_rng(3)
    R_N, R_E = earth.radii_of_curvature(float(g.L_a[0]))
    noise = rng.normal(0.0, 20.0, (len(g), 2))
    poor = replace(g, L_a=g.L_a + noise[:, 0] / R_N,
                   lambda_a=g.lambda_a + noise[:, 1] / (R_E * np.cos(g.L_a)),
                   sigma_r_n=np.tile([20.0, 20.0, 40.0], (len(g), 1)))
    res = _pdr(texting, poor)
    print("\n" + "\n".join(f.detail for f in res.findings))
    assert res.findings
    assert all(f.type == "pdr_calibration" and f.severity == "error" for f in res.findings)


@pytest.mark.parametrize("kind", ["mcap", "ros1"])
def test_one_twist_beside_the_fixes_is_named_not_read(tmp_path, kind, caplog):
    """A TwistWithCovarianceStamped is the GNSS velocity only from gnss.velocity_topic (the
    type is also a body-frame odometry's): the one such topic of a log is named, with how to
    read it, and the fixes stay positions-only; named, it is read."""
    from insproc.io.mcap_input import McapOptions, read_log
    from tests.mcap_helpers import imu_msg, navsat_msg, twist_msg, write_log
    from tests.rosbag_helpers import mcap_messages, write_ros1_bag

    t0 = 1_700_000_000.0
    t = t0 + 0.01 * np.arange(50)
    tg = t0 + 0.1 * np.arange(5)
    path = write_log(tmp_path / "log.mcap", {
        "/imu": ("sensor_msgs/msg/Imu", [(tk, imu_msg(tk, (0, 0, 0.01), (0, 0, 9.81))) for tk in t]),
        "/gnss/fix": ("sensor_msgs/msg/NavSatFix",
                      [(tk, navsat_msg(tk, 45.0 + 1e-6 * k, 7.0, 250.0)) for k, tk in enumerate(tg)]),
        "/gnss/vel": ("geometry_msgs/msg/TwistWithCovarianceStamped",
                      [(tk, twist_msg(tk, (0.0, 0.1, 0.0))) for tk in tg])})
    if kind == "ros1":
        path = write_ros1_bag(tmp_path / "log.bag", mcap_messages(path))
    with caplog.at_level("WARNING"):
        log = read_log(path, McapOptions())
    assert log.gnss.v_ea_n is None
    assert log.info["gnss_velocity"]["not_read"] == "/gnss/vel"
    assert "gnss.velocity_topic: /gnss/vel" in caplog.text
    named = read_log(path, McapOptions(topics={"gnss_velocity": "/gnss/vel"}))
    np.testing.assert_allclose(named.gnss.v_ea_n[:, 0], 0.1)
