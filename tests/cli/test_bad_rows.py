"""Every command that takes an IMU log handles bad records as `insproc run` does: a log with
NaN records (two episodes far apart), a line that is no number and a repeated time stamp is
read, those records are left out and every good record between them is kept, and each command
says so on stderr in the same words (the file, the line of the first such record, the count),
exit status 1.  And every such command takes a CSV log, a ROS bag or an MCAP as its positional
argument, as `insproc run log.bag` does.

The log is `insproc simulate`'s: a walker standing 62 s (long enough for an Allan analysis),
then walking, with a consumer IMU at 100 Hz, GNSS and a magnetometer."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from insproc.cli.main import cli

SCENARIO = """\
name: bad-rows
seed: 8
start: {position: [52.2, 0.12, 20], heading: 40 deg}
platform: pedestrian
gait: {mount: body, step_length: 0.75 m, step_frequency: 1.85 Hz}
imu: {rate: 100 Hz, kind: rate, grade: consumer}
gnss: {rate: 1 Hz, sigma: [3, 3, 6], velocity_sigma: 0.2 m/s, fix: 1}
mag: {rate: 20 Hz, declination: 0 deg, inclination: 67 deg, intensity: 49 uT, noise: 0.5 uT}
segments:
  - stationary: {duration: 62 s}
  - walk: {duration: 15 s}
"""
#: the lines (1-based, the header is line 1) of the damages, far apart
NAN_LINES = (1201, 1202, 1203)
TEXT_LINE = 2501
REPEAT_LINE = 4001
#: a second NaN episode (one value), far from the first (a line of the damaged file)
NAN2_LINE = 6501

#: the commands that take an IMU log, and the arguments each needs besides it
COMMANDS = {
    "run": lambda out, sim: ["run", "-o", out, "--no-plots", "--no-smooth",
                             "--init-att", f"0,0,{sim['yaw']}", "--gnss", sim["gnss"]],
    "ahrs": lambda out, sim: ["ahrs", "-o", out, "--no-plots", "--mag", sim["mag"]],
    "pdr": lambda out, sim: ["pdr", "-o", out, "--gnss", sim["gnss"], "--mag", sim["mag"]],
    "allan": lambda out, sim: ["allan", "-o", Path(out) / "spec.yaml"],
    "check": lambda out, sim: ["check"],
    "align": lambda out, sim: ["align", "-o", out, "--mag", sim["mag"]],
}
#: every command is given the log, its grade, the start position and the platform
COMMON = ("--imu-grade", "consumer", "--platform", "pedestrian-body")


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    root = tmp_path_factory.mktemp("bad_rows")
    (root / "s.yaml").write_text(SCENARIO)
    r = CliRunner().invoke(cli, ["simulate", str(root / "s.yaml"), "-o", str(root / "sim"),
                                 "--quiet"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    sim = root / "sim"
    truth = (sim / "truth.csv").read_text().splitlines()
    first = dict(zip(truth[0].split(","), truth[1].split(",")))
    lines = (sim / "imu.csv").read_text().splitlines()
    for k in NAN_LINES:
        cells = lines[k - 1].split(",")
        cells[2] = "nan"
        lines[k - 1] = ",".join(cells)
    cells = lines[TEXT_LINE - 1].split(",")
    cells[4] = "0.1x"
    lines[TEXT_LINE - 1] = ",".join(cells)
    lines.insert(REPEAT_LINE - 1, lines[REPEAT_LINE - 2])       # the record before, again
    cells = lines[NAN2_LINE - 1].split(",")
    cells[5] = "NaN"
    lines[NAN2_LINE - 1] = ",".join(cells)
    (root / "bad.csv").write_text("\n".join(lines) + "\n")
    t = {k: float(lines[k - 1].split(",")[0])
         for k in (*NAN_LINES, TEXT_LINE - 1, REPEAT_LINE, NAN2_LINE)}
    return {"imu": str(sim / "imu.csv"), "bad": str(root / "bad.csv"), "gnss": str(sim / "gnss.csv"),
            "mag": str(sim / "mag.csv"), "yaw": first["yaw"], "t": t,
            "pos": f"{first['lat']},{first['lon']},{first['height']}"}


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def said(result) -> list[str]:
    return [ln for ln in result.stderr.splitlines() if "left out" in ln]


@pytest.fixture(scope="module")
def run_lines(sim, tmp_path_factory):
    """What `insproc run` says of the damaged log: the wording every command must share."""
    out = tmp_path_factory.mktemp("run_ref")
    r = invoke(*COMMANDS["run"](out / "o", sim), "--imu", sim["bad"], *COMMON,
               "--init-pos", sim["pos"], "--quiet")
    assert r.exit_code == 1, r.output
    return said(r)


def test_run_says_each_kind_once_with_file_line_and_count(run_lines, sim):
    bad = sim["bad"]
    assert run_lines == [
        f"insproc: warning: {bad}:{NAN_LINES[0]}: 4 records with NaN left out "
        f"(first at t={sim['t'][NAN_LINES[0]]:.3f} s)",
        # an unreadable line is dated by the record before it
        f"insproc: warning: {bad}:{TEXT_LINE}: 1 unreadable line left out "
        f"(first at t={sim['t'][TEXT_LINE - 1]:.3f} s)",
        f"insproc: warning: {bad}:{REPEAT_LINE}: 1 record repeating the previous time stamp "
        f"left out (first at t={sim['t'][REPEAT_LINE]:.3f} s)",
    ], "\n".join(run_lines)


@pytest.mark.parametrize("command", [c for c in COMMANDS if c != "run"])
def test_every_command_leaves_out_and_says_the_same(command, sim, run_lines, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    r = invoke(*COMMANDS[command](out / "o", sim), "--imu", sim["bad"], *COMMON,
               "--init-pos", sim["pos"])
    assert r.exit_code == 1, r.output
    assert "Traceback" not in r.output and "not a finite number" not in r.output
    assert said(r) == run_lines, r.stderr
    # the clean log: nothing said, nothing left out
    clean = invoke(*COMMANDS[command](tmp_path / "clean", sim), "--imu", sim["imu"], *COMMON,
                   "--init-pos", sim["pos"])
    assert clean.exit_code == 0 and clean.stderr == "", clean.output


def good_times(sim) -> np.ndarray:
    """Times of the records of the damaged log that are good (the clean log's, less the
    records damaged), from the first damage to the last."""
    t = np.loadtxt(sim["imu"], delimiter=",", skiprows=1, usecols=0)
    bad = [sim["t"][k] for k in (*NAN_LINES, NAN2_LINE)] + [
        float(np.loadtxt(sim["imu"], delimiter=",", skiprows=TEXT_LINE - 1, max_rows=1)[0])]
    t = t[(t >= min(bad)) & (t <= max(bad))]
    return t[~np.isin(np.round(t, 6), np.round(bad, 6))]


@pytest.mark.parametrize("command", ["run", "ahrs"])
def test_every_good_record_between_the_episodes_is_kept(command, sim, tmp_path):
    """The epochs written between the first and the last damage are the good records there,
    every one (the damaged ones alone left out), and the gaps bridged are one or two sample
    intervals long."""
    import polars as pl

    r = invoke(*COMMANDS[command](tmp_path / "o", sim), "--imu", sim["bad"], *COMMON,
               "--init-pos", sim["pos"], "--quiet")
    assert r.exit_code == 1, r.output
    table = "forward.csv" if (tmp_path / "o" / "forward.csv").is_file() else \
        "trajectory.csv" if command == "run" else "attitude.csv"
    t = pl.read_csv(tmp_path / "o" / table)["time"].to_numpy()
    want = good_times(sim)
    got = t[(t >= want[0] - 1e-6) & (t <= want[-1] + 1e-6)]
    assert got.size == want.size and np.allclose(got, want, atol=1e-6), (got.size, want.size)
    gaps = [ln for ln in r.stderr.splitlines() if "gaps in the imu log bridged" in ln]
    assert len(gaps) == 1 and "the longest 0.04 s" in gaps[0], r.stderr


def test_gnss_fixes_far_apart_left_out_alone(sim, tmp_path):
    """Two GNSS fixes with NaN, far apart: those two are left out (one event each, its own
    time and one record), every other fix is used, and the finding names the first."""
    lines = Path(sim["gnss"]).read_text().splitlines()
    for k in (21, 51):
        cells = lines[k - 1].split(",")
        cells[1] = "nan"
        lines[k - 1] = ",".join(cells)
    bad = tmp_path / "gnss_bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    t = {k: float(lines[k - 1].split(",")[0]) for k in (21, 51)}
    r = invoke(*COMMANDS["run"](tmp_path / "run", {**sim, "gnss": bad}), "--imu", sim["imu"],
               *COMMON, "--init-pos", sim["pos"], "--quiet")
    assert r.exit_code == 1, r.output
    assert said(r) == [f"insproc: warning: {bad}:21: 2 records with NaN left out "
                       f"(first at t={t[21]:.3f} s)"], r.stderr
    assert "inputs_left_out" not in r.stderr and "records left out by the input" not in r.stderr
    record = json.loads((tmp_path / "run" / "integrity.json").read_text())
    repaired = [e for e in record["input"]["events"] if e["type"] == "repaired"]
    assert [(e["t_start"], e["t_end"], e["samples"]) for e in repaired] == \
        [(t[21], t[21], 1), (t[51], t[51], 1)]
    n = len(lines) - 1
    assert record["input"]["sensors"]["gnss"]["used_samples"] == n - 2


@pytest.mark.parametrize("command", ["run", "ahrs", "pdr", "allan", "check", "align", "magcal"])
def test_every_command_takes_a_csv_log_as_its_argument(command, sim, tmp_path):
    """`insproc allan static.csv -o spec.yaml` (the README's usage): a CSV log given as the
    positional argument is the IMU log (magcal's: the magnetometer log), not a config, for
    every command that takes a log."""
    if command == "magcal":             # read as the log; a body-worn walk is no calibration
        r = invoke("magcal", sim["mag"], "-o", tmp_path / "cal.yaml", "--intensity", "49")
        assert r.exit_code == 2 and f"{sim['mag']}: the samples do not lie" in r.output, r.output
        return
    args = {"run": ["-o", tmp_path / "o", "--no-plots", "--no-smooth", "--gnss", sim["gnss"]],
            "ahrs": ["-o", tmp_path / "o", "--no-plots"], "pdr": ["-o", tmp_path / "o"],
            "allan": ["-o", tmp_path / "spec.yaml"], "check": [],
            "align": ["-o", tmp_path / "o", "--mag", sim["mag"]]}[command]
    r = invoke(command, sim["imu"], *args, *COMMON, "--init-pos", sim["pos"])
    assert "config file is" not in r.output and "a config must" not in r.output, r.output
    assert r.exit_code == 0 and r.stderr == "", r.output
    if command == "allan":
        import yaml

        spec = yaml.safe_load((tmp_path / "spec.yaml").read_text())
        assert spec, spec


def imu_tools_bag(sim, path, unit: str = "gauss"):
    """The simulated log as a ROS 1 bag of an imu_tools driver: sensor_msgs/Imu in FLU and a
    Vector3Stamped magnetometer in gauss or as unit vectors."""
    from tests.mcap_helpers import imu_msg, vector3_msg, write_log
    from tests.rosbag_helpers import mcap_messages, write_ros1_bag

    imu = np.loadtxt(sim["imu"], delimiter=",", skiprows=1)
    mag = np.loadtxt(sim["mag"], delimiter=",", skiprows=1)       # uT
    flu = np.array([1.0, -1.0, -1.0])                     # FRD -> FLU (REP-103)
    m = mag[:, 1:4] * 1e-2 if unit == "gauss" else \
        mag[:, 1:4] / np.linalg.norm(mag[:, 1:4], axis=1, keepdims=True)
    mcap = write_log(path.with_suffix(".mcap"), {
        "/imu/data_raw": ("sensor_msgs/msg/Imu", [
            (t, imu_msg(t, tuple(w * flu), tuple(f * flu)))
            for t, w, f in zip(imu[:, 0], imu[:, 1:4], imu[:, 4:7])]),
        "/imu/mag": ("geometry_msgs/msg/Vector3Stamped", [
            (t, vector3_msg(t, tuple(v * flu))) for t, v in zip(mag[:, 0], m)])})
    return write_ros1_bag(path, mcap_messages(mcap)), len(mag)


def test_unit_vector_magnetometer_feeds_ahrs(sim, tmp_path):
    """Unit vectors give the heading the gauss field gives (the magnitude is no part of it),
    within 5 deg of the truth, and pass the field tests (they have no magnitude to fail)."""
    import polars as pl

    yaw = {}
    for unit in ("gauss", "unit"):
        bag, _ = imu_tools_bag(sim, tmp_path / f"{unit}.bag", unit)
        r = invoke("ahrs", bag, "-o", tmp_path / unit, "--no-plots", *COMMON,
                   "--init-pos", sim["pos"])
        assert r.exit_code == 0 and r.stderr == "", r.output
        att = pl.read_csv(tmp_path / unit / "attitude.csv")
        assert att["mag_used"].mean() > 0.9
        yaw[unit] = att["yaw"].to_numpy()
    truth = pl.read_csv(Path(sim["imu"]).parent / "truth.csv")
    assert np.max(np.abs(yaw["unit"] - yaw["gauss"])) < 0.5
    assert abs(yaw["unit"][100] - truth["yaw"][0]) < 5.0


@pytest.mark.parametrize("command", ["ahrs", "pdr", "allan", "check", "align", "magcal",
                                     "inspect"])
def test_every_command_takes_a_log_as_its_argument(command, sim, tmp_path):
    bag, n_mag = imu_tools_bag(sim, tmp_path / "log.bag")
    extra = {"ahrs": ["-o", tmp_path / "o", "--no-plots"],
             "pdr": ["-o", tmp_path / "o"], "allan": ["-o", tmp_path / "spec.yaml"],
             "check": [], "align": ["-o", tmp_path / "o"], "inspect": [],
             "magcal": ["-o", tmp_path / "cal.yaml", "--intensity", "49"]}[command]
    common = () if command in ("magcal", "inspect") else (*COMMON, "--init-pos", sim["pos"])
    r = invoke(command, bag, *extra, *common)
    if command == "magcal":         # read from the bag; a body-worn walk is no calibration
        assert r.exit_code == 2 and f"{bag} /imu/mag: the samples do not lie" in r.output
        return
    assert r.exit_code == 0 and r.stderr == "", r.output
    if command == "ahrs":           # the gauss field, read as such, passes the field tests
        record = json.loads((tmp_path / "o" / "ahrs.json").read_text())
        assert record["inputs"]["mag"]["file"] == str(bag)
        assert record["inputs"]["mag"]["samples"] == n_mag
        assert record["info"]["mounting"]["mag"]["units"].startswith("gauss ")
    if command == "inspect":        # the ROS convention (REP-103/145): rad/s and m/s^2
        assert "accel_units: m/s^2" in r.output and "gyro_units: rad/s" in r.output


def test_magnetometer_records_left_out_alike_in_run_and_magcal(sim, tmp_path):
    """A magnetometer log (turned through many attitudes, for magcal) with NaN records and a
    repeated time stamp: run and magcal leave them out and say it in the same words."""
    from insproc.io.csv import write_mag
    from insproc.timeseries import MagData
    from tests.unit.test_magcal import swing

    _, m = swing(np.random.default_rng(3), 700)
    write_mag(MagData(time=0.05 + 0.1 * np.arange(len(m)), m_b=m), tmp_path / "mag.csv")
    lines = (tmp_path / "mag.csv").read_text().splitlines()
    for k in (101, 102, 601):                           # two episodes, far apart
        cells = lines[k - 1].split(",")
        cells[1] = "nan"
        lines[k - 1] = ",".join(cells)
    lines.insert(300, lines[299])                       # line 301 repeats line 300
    bad = tmp_path / "bad_mag.csv"
    bad.write_text("\n".join(lines) + "\n")
    t = {k: float(lines[k - 1].split(",")[0]) for k in (101, 301)}
    want = [f"insproc: warning: {bad}:101: 3 records with NaN left out (first at t={t[101]:.3f} s)",
            f"insproc: warning: {bad}:301: 1 record repeating the previous time stamp left out "
            f"(first at t={t[301]:.3f} s)"]
    r = invoke(*COMMANDS["run"](tmp_path / "run", sim), "--imu", sim["imu"], *COMMON,
               "--init-pos", sim["pos"], "--mag", bad, "--quiet")
    # the run also leaves out what its field test refuses (the field is uncalibrated), which
    # magcal, whose log it is to calibrate, does not
    assert r.exit_code == 1 and [w for w in said(r) if "(mag_field)" not in w] == want, r.output
    r = invoke("magcal", "--mag", bad, "--intensity", "48.9", "-o", tmp_path / "cal.yaml")
    assert r.exit_code == 1 and said(r) == want, r.output
    # every good record calibrates: the 700 records less the 3 with NaN (the repeat is extra)
    head = (tmp_path / "cal.yaml").read_text().splitlines()[1]
    assert head.startswith(f"# {len(m) - 3} samples,"), head


def test_unit_vector_magnetometer_aligns_a_run(sim, tmp_path):
    """`insproc run` on the imu_tools bag with unit vectors and no init.attitude: the magnetic
    heading of the alignment (the direction, no intensity test) equals the gauss field's and
    the truth's within the alignment's own 3 sigma."""
    yaw, sigma = {}, {}
    for unit in ("gauss", "unit"):
        bag, _ = imu_tools_bag(sim, tmp_path / f"{unit}.bag", unit)
        r = invoke("run", bag, "-o", tmp_path / unit, "--no-plots", "--no-smooth", *COMMON,
                   "--init-pos", sim["pos"], "--quiet")
        assert r.exit_code == 0, r.output
        alignment = json.loads((tmp_path / unit / "run.json").read_text())["info"]["initial_state"]["alignment"]
        assert any("magnetic heading" in m for m in alignment["method"]), alignment["method"]
        yaw[unit], sigma[unit] = alignment["yaw_deg"], alignment["sigma_yaw_deg"]
    assert abs(yaw["unit"] - yaw["gauss"]) < 0.1
    assert abs((yaw["unit"] - float(sim["yaw"]) + 180.0) % 360.0 - 180.0) < 3.0 * sigma["unit"]
