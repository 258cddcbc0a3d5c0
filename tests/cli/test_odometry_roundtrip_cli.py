"""`insproc convert` bag -> CSV -> `insproc run --odometry`: the same trajectory as from the bag.

The simulated robot of configs/scenarios/robot-odometry.yaml (86 s, IMU 100 Hz, GNSS 4 Hz,
wheel odometry 10 Hz) packed as ROS messages (sensor_msgs/Imu in FLU, NavSatFix and a GNSS
twist, nav_msgs/Odometry in base_link FLU) into an MCAP and a ROS 1 bag, on Unix time.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from insproc.cli.main import cli
from tests.mcap_helpers import imu_msg, navsat_msg, odom_msg, twist_msg, write_log
from tests.rosbag_helpers import mcap_messages, write_ros1_bag

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "configs" / "scenarios" / "robot-odometry.yaml"
T0 = 1_700_000_000.0
FLU = np.array([1.0, -1.0, -1.0])        # FRD <-> FLU
RUN = ["--imu-grade", "consumer", "--platform", "robot", "--gnss-outage",
       f"{T0 + 40:.0f},{T0 + 70:.0f}", "--no-plots", "--no-smooth", "--quiet"]


def invoke(cli_runner, args):
    return cli_runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """The robot as an MCAP and a ROS 1 bag (the same messages)."""
    from insproc.cli.common import scenario_error_loader
    from insproc.io.configfile import load_config_file
    from insproc.pipeline.scenario import resolve_scenario, run_scenario

    sim = run_scenario(resolve_scenario(load_config_file(SCENARIO)[0]),
                       load_errors=scenario_error_loader)
    imu, gnss, odo = sim.imu, sim.gnss, sim.odometry
    imu_msgs = [(T0 + t, imu_msg(T0 + t, w * FLU, f * FLU))
                for t, w, f in zip(imu.time, imu.gyro, imu.accel)]
    sig = gnss.sigma_r_n
    fixes = [(T0 + t, navsat_msg(T0 + t, np.degrees(L), np.degrees(lam), h,
                                 cov=(s[1]**2, 0, 0, 0, s[0]**2, 0, 0, 0, s[2]**2), cov_type=2))
             for t, L, lam, h, s in zip(gnss.time, gnss.L_a, gnss.lambda_a, gnss.h_a, sig)]
    twists = [(T0 + t, twist_msg(T0 + t, (v[1], v[0], -v[2]), var=tuple(s**2 for s in sv)))
              for t, v, sv in zip(gnss.time, gnss.v_ea_n, gnss.sigma_v_n)]
    wheels = [(T0 + t, odom_msg(T0 + t, (v, 0.0, 0.0), var=s**2))
              for t, v, s in zip(odo.time, odo.v_b[:, 0], odo.sigma_v_b[:, 0])]
    folder = tmp_path_factory.mktemp("robot_bag")
    mcap = write_log(folder / "robot.mcap", {
        "/imu/data": ("sensor_msgs/msg/Imu", imu_msgs),
        "/fix": ("sensor_msgs/msg/NavSatFix", fixes),
        "/fix_velocity": ("geometry_msgs/msg/TwistWithCovarianceStamped", twists),
        "/odom": ("nav_msgs/msg/Odometry", wheels)})
    bag = write_ros1_bag(folder / "robot.bag", mcap_messages(mcap))
    return {"mcap": mcap, "bag": bag, "odometry_samples": len(odo)}


def _run(cli_runner, out: Path, *inputs):
    res = invoke(cli_runner, ["run", *inputs, *RUN, "-o", out])
    assert res.exit_code == 0, res.output
    return json.loads((out / "run.json").read_text())


@pytest.mark.parametrize("kind", ["mcap", "bag"])
def test_convert_then_run_is_the_bag_bit_for_bit(cli_runner, tmp_path, logs, kind):
    """The run from the log, from the log with its odometry as odometry.csv, and from the
    converted CSVs alone write the same trajectory.csv, byte for byte; the odometry is used
    (every update accepted) and changes the trajectory (a run without it differs)."""
    log = logs[kind]
    csv_dir = tmp_path / "csv"
    res = invoke(cli_runner, ["convert", log, csv_dir])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in csv_dir.iterdir()) == ["gnss.csv", "imu.csv", "odometry.csv"]

    ref = _run(cli_runner, tmp_path / "log", log)
    odo = ref["stats"]["filter"]["measurements"]["odometry"]
    assert ref["info"]["aiding"]["odometry"] and odo["rejected"] == 0
    assert odo["accepted"] == logs["odometry_samples"] - 1       # all but the first
    expected = (tmp_path / "log" / "trajectory.csv").read_bytes()

    mixed = _run(cli_runner, tmp_path / "mixed", log, "--odometry", csv_dir / "odometry.csv")
    assert mixed["inputs"]["odometry"]["samples"] == logs["odometry_samples"]
    assert (tmp_path / "mixed" / "trajectory.csv").read_bytes() == expected

    _run(cli_runner, tmp_path / "csvs", csv_dir / "imu.csv", "--gnss", csv_dir / "gnss.csv",
         "--odometry", csv_dir / "odometry.csv")
    assert (tmp_path / "csvs" / "trajectory.csv").read_bytes() == expected

    _run(cli_runner, tmp_path / "no_odometry", csv_dir / "imu.csv", "--gnss", csv_dir / "gnss.csv")
    assert (tmp_path / "no_odometry" / "trajectory.csv").read_bytes() != expected
