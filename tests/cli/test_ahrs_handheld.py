"""`insproc ahrs` on the simulated hand-held walks (configs/scenarios/pedestrian-handheld-*):
a consumer phone held texting, swinging in the hand and in a trouser pocket, the command of a
user's trial (consumer grade, a position, no date: the field learned).

Two starts per mode, against the simulation's truth:

- at 1.0 s, inside the 2 s rest, which is then too short for a verified gyro bias: the
  tilt is the gyros' alone while walking unless the gait cycles level it (before the
  gait-cycle levelling: texting roll/pitch RMS 4.0/5.2 deg, the dip test refusing 2,092 of
  its 4,029 magnetometer samples);
- at 2.5 s, walking from the first sample: the initial window's levelling is tilted by the
  limb's motion (before: swinging 8.4/17.3/15.1 deg roll/pitch/yaw RMS, 1 magnetometer
  sample used; pocket 10.2/7.4/13.2 deg, 141 used).

Acceptance: roll and pitch RMS within 2 deg, yaw within 3.5 deg, the magnetometer used on 95 %
of its samples, and the errors within 3 sigma on 80 % of the epochs (85-100 % measured)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from insproc.cli.main import cli

ROOT = Path(__file__).resolve().parents[2]
MODES = ("texting", "swinging", "pocket")


@pytest.fixture(scope="module")
def sims(tmp_path_factory):
    out = {}
    for mode in MODES:
        d = tmp_path_factory.mktemp(f"sim-{mode}")
        scen = ROOT / "configs" / "scenarios" / f"pedestrian-handheld-{mode}.yaml"
        r = CliRunner().invoke(cli, ["simulate", str(scen), "-o", str(d / "sim"), "--quiet"],
                               catch_exceptions=False)
        assert r.exit_code == 0, r.output
        out[mode] = d / "sim"
    return out


def ahrs_of(sim: Path, out: Path, start: float) -> dict:
    r = CliRunner().invoke(cli, ["ahrs", "--imu", str(sim / "imu.csv"), "--mag",
                                 str(sim / "mag.csv"), "--imu-grade", "consumer",
                                 "--init-pos", "52.2,0.12,20", "--start", str(start),
                                 "--truth", str(sim / "truth.csv"), "-o", str(out),
                                 "--no-plots", "--quiet"], catch_exceptions=False)
    assert r.exit_code in (0, 1), r.output
    return json.loads((out / "ahrs.json").read_text())


@pytest.mark.parametrize("start", [1.0, 2.5])
@pytest.mark.parametrize("mode", MODES)
def test_handheld_attitude_within_a_few_degrees(sims, tmp_path, mode, start):
    doc = ahrs_of(sims[mode], tmp_path / "o", start)
    info, err = doc["info"], doc["stats"]["errors"]["all"]
    rms = {ax: err[ax]["rms_deg"] for ax in ("roll", "pitch", "yaw")}
    assert rms["roll"] <= 2.0 and rms["pitch"] <= 2.0 and rms["yaw"] <= 3.5, (mode, start, rms)
    mag = info["mag_updates"]
    n_mag = mag["used"] + mag["field_test_failed"] + mag["rejected"]
    assert mag["used"] >= 0.95 * n_mag, (mode, start, mag)
    gait = info["gait_updates"]
    assert gait["used"] >= 0.8 * gait["windows"] > 50, gait
    for ax in ("roll", "pitch", "yaw"):
        assert err[ax]["within_3_sigma"] >= 0.8, (mode, start, ax, err[ax])
    if start > 2.0:
        assert info["initial"]["from"].startswith("the first gait cycle"), info["initial"]
