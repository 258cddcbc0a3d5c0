"""inspect on the shapes of real logs: a body-worn walker (configs/scenarios/walker-body.yaml,
97 s, consumer IMU, GNSS at 4 Hz) written as a foreign CSV (deg/s, g, a ms tick clock, units
in the header, and without them), and as ROS messages would stamp it (Unix time on both
clocks, GNSS positions only).  The gyro units must be decided deg/s by the evidence, an
undecided unit never written as a decided one, and on one time base the offset the bases
imply (0) is kept unless the estimate is significant against its sigma."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from insproc.cli.main import cli
from insproc.sensors import inspect as ins
from insproc.units import G0

SCENARIO = Path(__file__).resolve().parents[2] / "configs" / "scenarios" / "walker-body.yaml"
UNIX0 = 1.7e9                       # header stamps of the bag: Unix time of the log's t = 0
TICK0_MS = 123456


def invoke(args):
    from click.testing import CliRunner

    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    from insproc.io.csv import read_gnss, read_imu

    root = tmp_path_factory.mktemp("walker-body")
    res = invoke(["simulate", SCENARIO, "-o", root / "sim", "--quiet"])
    assert res.exit_code == 0, res.output
    imu = read_imu(root / "sim" / "imu.csv")
    raw = np.genfromtxt(root / "sim" / "imu.csv", delimiter=",", skip_header=1)
    t, w, f = raw[:, 0], raw[:, 1:4], raw[:, 4:7]
    with open(root / "v2.csv", "w") as fh:                    # deg/s, g, ms ticks, ';'
        fh.write("Time (ms);AccX [g];AccY [g];AccZ [g];GyrX [deg/s];GyrY [deg/s];GyrZ [deg/s]\n")
        for i in range(t.size):
            a, g = f[i] / G0, np.degrees(w[i])
            fh.write(f"{round(TICK0_MS + t[i] * 1000)};{a[0]:.6f};{a[1]:.6f};{a[2]:.6f};"
                     f"{g[0]:.4f};{g[1]:.4f};{g[2]:.4f}\n")
    with open(root / "v3.csv", "w") as fh:                    # deg/s FLU, no units named
        fh.write("stamp,imu.gyro.x,imu.gyro.y,imu.gyro.z,imu.acc.x,imu.acc.y,imu.acc.z\n")
        for i in range(t.size):
            g = np.degrees(w[i])
            fh.write(f"{t[i]:.3f},{g[0]:.4f},{-g[1]:.4f},{-g[2]:.4f},"
                     f"{f[i, 0]:.5f},{-f[i, 1]:.5f},{-f[i, 2]:.5f}\n")
    return {"root": root, "t": t, "w": w, "f": f, "imu": imu,
            "gnss": read_gnss(root / "sim" / "gnss.csv")}


def _json(args) -> dict:
    res = invoke([*args, "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


@pytest.mark.parametrize("layout,with_gnss", [("v2", True), ("v2", False), ("v3", True),
                                              ("v3", False)])
def test_a_walkers_gyro_in_deg_s_is_decided(walk, layout, with_gnss):
    args = ["inspect", walk["root"] / f"{layout}.csv"]
    if with_gnss:
        args += ["--gnss", walk["root"] / "sim" / "gnss.csv"]
    r = _json(args)
    gu = r["findings"]["gyro_units"]
    assert gu["value"] == "deg/s" and gu["decided"], gu["evidence"]
    assert r["config"]["imu"]["format"]["units"]["gyro"] == "deg/s"
    assert "gyro: deg/s" in r["snippet"]
    if with_gnss:
        # the walk stops only in its first 2 s: no quiet stretch of walking is a rest
        periods = r["findings"]["stationary"]["value"]
        assert all(b < 5.0 for a, b in periods), periods


def test_an_undecided_gyro_unit_is_not_written_as_decided(walk):
    from dataclasses import replace

    from insproc.io import sniff

    table = sniff.read_table(walk["root"] / "v3.csv")
    roles, hints = sniff.name_roles(table.names)
    res = ins.inspect_table(table.values, name_roles=roles, names=table.names, hints=hints)
    units = {k: v for k, v in res.units.items() if k != "gyro"}
    blind = replace(res, findings={**res.findings, "gyro_units": ins.Finding(None, 0.0, "-")},
                    units=units)
    fmt = sniff.imu_format(table, blind)
    text = sniff.config_snippet("v3.csv", fmt, blind)
    assert "gyro: rad/s" not in text
    assert "units.gyro: UNDECIDED" in text
    guess = replace(blind, findings={**blind.findings, "gyro_units": ins.Finding(
        None, 0.0, "-", {"deg/s": 0.4})}, units={**units, "gyro": "deg/s"})
    text = sniff.config_snippet("v3.csv", sniff.imu_format(table, guess), guess)
    line = next(ln for ln in text.splitlines() if "units:" in ln)
    assert "gyro: deg/s" in line and "best guess" in line and "UNDECIDED" in line


def _ros_like(walk, imu_shift_s: float):
    """The walk as ROS messages stamp it: Unix header stamps on both, FLU, GNSS positions
    (the IMU stamped ``imu_shift_s`` early: t_gnss = t_imu + imu_shift_s)."""
    g = walk["gnss"]
    t_g = g.time + UNIX0
    gm = ins.gnss_motion(t_g, g.L_a, g.lambda_a, g.h_a, None)
    gbase = ins.time_base(float(t_g[0]), float(t_g[-1]), False, "s")
    flu = np.array([1.0, -1.0, -1.0])
    return ins.inspect_imu(walk["t"] + UNIX0 - imu_shift_s, walk["w"] * flu, walk["f"] * flu,
                           gnss=gm, gnss_time_base=gbase, convention=ins.ROS_IMU_CONVENTION)


def test_unix_stamps_on_both_keep_the_zero_offset(walk):
    res = _ros_like(walk, 0.0)
    f = res.findings["gnss_time_offset"]
    assert f.decided and f.value == {"offset": 0.0, "scale": 1.0}, f.evidence
    assert "not significant" in f.evidence
    assert res.time_offset == 0.0
    assert res.findings["gps_utc"].value == 0
    # the rest periods in the IMU's own stamps: none before the first one
    assert all(a >= walk["t"][0] + UNIX0 - 0.01 for a, _ in res.stationary), res.stationary


def test_a_significant_offset_on_one_time_base_is_proposed(walk):
    res = _ros_like(walk, 3.0)
    f = res.findings["gnss_time_offset"]
    est_sigma = float(f.evidence.split("(+- ")[1].split(" s")[0])
    assert f.value["offset"] != 0.0 and abs(f.value["offset"] - 3.0) < 3 * est_sigma, \
        f.evidence
    # a sigma of more than a tenth of a second is not a confidence of 1
    if est_sigma > 0.15:
        assert f.confidence < 0.95


def test_the_confidence_of_an_imprecise_estimate_says_so():
    assert ins._precision(0.02) == 1.0
    assert ins._precision(1.107) < 0.2
    assert 0.45 < ins._precision(0.371) < 0.55
