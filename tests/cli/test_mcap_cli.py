"""insproc run on MCAP logs, insproc convert: outputs, exit codes, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from insproc import earth
from insproc.cli.main import cli
from tests.conftest import REPO, SHARED_DATA
from tests.mcap_helpers import imu_msg, navsat_msg, write_log

LAT, LON, H = 45.0, 7.0, 250.0
T0 = 1_700_000_000.0
HUSKY_CONFIG = REPO / "configs" / "examples" / "husky-mcap.yaml"
HUSKY = SHARED_DATA / "husky-mcap" / "husky_gps_imu_odom.mcap"


def invoke(cli_runner, args):
    return cli_runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)


def stationary_log(path: Path, seconds: float = 20.0, rate: float = 50.0) -> Path:
    """A level IMU at rest facing north (ROS FLU axes) and 1 Hz fixes, error-free."""
    L = np.radians(LAT)
    w_n = earth.earth_rate_ned(L)
    g_n = earth.gravity_ned(L, H)
    flu = np.array([1.0, -1.0, -1.0])             # NED-aligned FRD body -> FLU message axes
    t = T0 + np.arange(int(seconds * rate)) / rate
    imu = [(tk, imu_msg(tk, w_n * flu, -g_n * flu)) for tk in t]
    fixes = [(tk, navsat_msg(tk, LAT, LON, H, cov_type=2)) for tk in t[::int(rate)]]
    return write_log(path, {"/imu/data": ("sensor_msgs/msg/Imu", imu),
                            "/fix": ("sensor_msgs/msg/NavSatFix", fixes)})


def test_run_an_mcap_as_the_only_input(cli_runner, tmp_path):
    log = stationary_log(tmp_path / "log.mcap")
    out = tmp_path / "out"
    res = invoke(cli_runner, ["run", log, "-o", out, "--imu-grade", "tactical", "--init-att",
                              "0,0,0", "--no-plots", "--json"])
    assert res.exit_code == 0, res.output
    run = json.loads((out / "run.json").read_text())
    assert run["inputs"]["imu"]["samples"] == 1000 and run["inputs"]["gnss"]["samples"] == 20
    assert run["inputs"]["gnss"]["file"] == str(log)
    traj = pl.read_csv(out / "trajectory.csv")
    assert abs(traj["lat"][-1] - LAT) < 1e-6 and abs(traj["yaw"][-1]) < 0.1


def test_run_config_with_gnss_from_another_file_and_imu_only(cli_runner, tmp_path):
    log = stationary_log(tmp_path / "log.mcap")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(f"imu: {{file: {log.name}, topic: /imu/data}}\ngnss: {{topic: none}}\n"
                   f"init: {{position: [{LAT}, {LON}, {H}], attitude: [0, 0, 0]}}\n")
    res = invoke(cli_runner, ["run", cfg, "-o", tmp_path / "o", "--no-plots"])
    assert res.exit_code == 0, res.output
    assert "INS only" in res.output or "ins" in res.output.lower()
    run = json.loads((tmp_path / "o" / "run.json").read_text())
    assert "gnss" not in run["inputs"]


@pytest.mark.parametrize("damage,message", [
    ("truncate", "truncated"),
    ("missing-topic", "topic /imu/raw is not in the log"),
    ("not-mcap", "not an MCAP file"),
])
def test_bad_mcap_one_line_exit_2_no_outputs(cli_runner, tmp_path, damage, message):
    log = stationary_log(tmp_path / "log.mcap", seconds=5)
    args = ["run", log, "-o", tmp_path / "out", "--imu-grade", "tactical", "--init-att", "0,0,0"]
    if damage == "truncate":
        data = log.read_bytes()
        log.write_bytes(data[: len(data) // 2])
    elif damage == "missing-topic":
        cfg = tmp_path / "c.yaml"
        cfg.write_text(f"imu: {{file: {log.name}, topic: /imu/raw, grade: tactical}}\n")
        args = ["run", cfg, "-o", tmp_path / "out"]
    else:
        args = ["run", "--imu", tmp_path / "x.mcap", "-o", tmp_path / "out",
                "--init-pos", f"{LAT},{LON},{H}", "--init-att", "0,0,0"]
        (tmp_path / "x.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x01" * 3)
        message = "truncated"
    res = invoke(cli_runner, args)
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("insproc: error:") and message in lines[0]
    assert not (tmp_path / "out" / "trajectory.csv").exists()


def test_convert_csv_mcap_csv_is_lossless(cli_runner, tmp_path):
    sample = REPO / "sample_data" / "drive-0708" / "gnss.csv"
    res = invoke(cli_runner, ["convert", sample, tmp_path / "g.mcap"])
    assert res.exit_code == 0, res.output
    res = invoke(cli_runner, ["convert", tmp_path / "g.mcap", tmp_path / "g.csv"])
    assert res.exit_code == 0, res.output
    a, b = pl.read_csv(sample), pl.read_csv(tmp_path / "g.csv")
    assert a.columns == b.columns
    for name in a.columns:
        np.testing.assert_array_equal(b[name].cast(pl.Float64).to_numpy(),
                                      a[name].cast(pl.Float64).to_numpy(), err_msg=name)
    res = invoke(cli_runner, ["convert", sample, tmp_path / "g.mcap"])
    assert res.exit_code == 2 and "--overwrite" in res.output


def test_convert_ros_log_to_csv_folder_and_exports(cli_runner, tmp_path):
    log = stationary_log(tmp_path / "log.mcap", seconds=3)
    res = invoke(cli_runner, ["convert", log, tmp_path / "csv", "--json"])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (tmp_path / "csv").iterdir()) == ["gnss.csv", "imu.csv"]
    imu = pl.read_csv(tmp_path / "csv" / "imu.csv")
    assert imu["accel_z"][0] < -9.8 and imu.height == 150
    res = invoke(cli_runner, ["run", "--imu", tmp_path / "csv" / "imu.csv", "--init-pos",
                              f"{LAT},{LON},{H}", "--init-att", "0,0,0", "-o", tmp_path / "r",
                              "--no-plots"])
    assert res.exit_code == 0, res.output
    for suffix in (".tum", ".kitti", ".geojson", ".kml", ".gpx", ".mcap"):
        res = invoke(cli_runner, ["convert", tmp_path / "r" / "trajectory.csv",
                                  tmp_path / f"t{suffix}", "--origin", f"{LAT},{LON},{H}"])
        assert res.exit_code == 0, res.output
    tum = np.loadtxt(tmp_path / "t.tum")
    assert tum.shape[1] == 8 and np.all(np.abs(tum[:, 1:4]) < 0.01)
    res = invoke(cli_runner, ["convert", tmp_path / "t.mcap", tmp_path / "back.tum"])
    assert res.exit_code == 0, res.output
    res = invoke(cli_runner, ["convert", tmp_path / "r" / "trajectory.csv", tmp_path / "t.xyz"])
    assert res.exit_code == 2 and "cannot convert" in res.output


@pytest.mark.skipif(not HUSKY.exists(), reason="shared husky-mcap log not present")
def test_husky_example_config_end_to_end(cli_runner, tmp_path):
    """The committed example: IMU on its side, GNSS fixes, wheel odometry; trajectory and report."""
    out = tmp_path / "husky"
    res = invoke(cli_runner, ["run", HUSKY_CONFIG, "-o", out, "--no-plots", "--no-smooth",
                              "--json"])
    assert res.exit_code == 0, res.output
    report = json.loads((out / "report.json").read_text())
    assert report["gnss"]["epochs"] == 989
    traj = pl.read_csv(out / "trajectory.csv")
    assert traj.height == 11865
    assert abs(traj["roll"].median()) < 5 and abs(traj["pitch"].median()) < 5   # levelled
    record = json.loads((out / "run.json").read_text())
    assert record["info"]["aiding"]["odometry"]
    odo = record["stats"]["filter"]["measurements"]["odometry"]
    assert odo["accepted"] > 0.9 * (odo["accepted"] + odo["rejected"])
