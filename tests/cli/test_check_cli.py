"""insproc check: exit status 0 clean / 1 findings / 2 unusable input, --json, and the real
drive in ../shared/data/drive-0708 with the committed sample config."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from insproc.cli.main import cli
from tests.conftest import REPO, SHARED_DATA

DRIVE = SHARED_DATA / "drive-0708"
SAMPLE_CONFIG = REPO / "configs" / "examples" / "drive-0708-sample.yaml"

SCENARIO = """
name: check-cli
seed: 5
start: {time: 0 s, position: [45, 7, 250], heading: 0 deg}
platform: car
imu: {rate: 100 Hz, kind: rate, grade: tactical}
gnss: {rate: 1 Hz, sigma: 0.02 m, velocity_sigma: 0.02 m/s}
mag: {rate: 10 Hz, declination: 2.6 deg, inclination: 62 deg, intensity: 47.6 uT, noise: 0.2 uT}
segments:
  - stationary: {duration: 10 s}
  - accelerate: {speed: 10 m/s, acceleration: 1 m/s^2}
  - turn: {angle: 90 deg, rate: 10 deg/s}
  - cruise: {duration: 10 s}
"""


def invoke(cli_runner, args):
    return cli_runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    from click.testing import CliRunner

    root = tmp_path_factory.mktemp("check-sim")
    (root / "scenario.yaml").write_text(SCENARIO)
    result = CliRunner().invoke(cli, ["simulate", str(root / "scenario.yaml"), "-o",
                                      str(root / "sim"), "--quiet"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    return root / "sim"


def sim_args(sim: Path, imu: Path | None = None) -> list:
    return ["check", "--imu", imu or sim / "imu.csv", "--gnss", sim / "gnss.csv",
            "--mag", sim / "mag.csv", "--imu-grade", "tactical"]


def assert_one_line_error(result, *fragments):
    assert result.exit_code == 2, result.output
    text = result.stderr.strip()
    assert text.count("\n") == 0 and text.startswith("insproc: error: "), text
    assert result.stdout == ""
    for frag in fragments:
        assert frag in text, text


# ------------------------------------------------------------------------------------------
# exit status


def test_clean_logs_exit_0(cli_runner, simulated):
    result = invoke(cli_runner, sim_args(simulated))
    assert result.exit_code == 0, result.output
    assert "verdict: clean (exit status 0)" in result.stdout
    for name in ("imu:", "gnss:", "mag:"):
        assert name in result.stdout


def test_findings_exit_1_and_json_parses(cli_runner, simulated, tmp_path):
    lines = (simulated / "imu.csv").read_text().splitlines()
    lines.insert(500, lines[500])                         # a duplicated record
    del lines[1200:1400]                                  # a 2 s gap
    bad = tmp_path / "imu.csv"
    bad.write_text("\n".join(lines) + "\n")
    result = invoke(cli_runner, sim_args(simulated, bad) + ["--json"])
    assert result.exit_code == 1, result.output
    record = json.loads(result.stdout)
    assert record["verdict"] == "errors" and record["exit_status"] == 1
    # as the run reads it: the record left out by the reader's repair, said as "repaired"
    assert record["counts_by_type"] == {"gap": 1, "duplicate_time": 1, "repaired": 1}
    dup = next(e for e in record["events"] if e["type"] == "duplicate_time")
    t_dup = float(lines[500].split(",")[0])
    assert dup["t_start"] == dup["t_end"] == t_dup and "repeats" in dup["detail"]
    gap = next(e for e in record["events"] if e["type"] == "gap")
    assert gap["t_end"] - gap["t_start"] == pytest.approx(2.01, abs=1e-6)
    assert set(record) >= {"sensors", "thresholds", "counts_by_severity", "events"}
    # the table says the same
    text = invoke(cli_runner, sim_args(simulated, bad)).stdout
    assert "duplicate_time" in text and "verdict: errors (exit status 1)" in text


def test_run_repairs_what_check_reports(cli_runner, simulated, tmp_path):
    lines = (simulated / "imu.csv").read_text().splitlines()
    lines[300], lines[301] = lines[301], lines[300]      # out of order
    bad = tmp_path / "imu.csv"
    bad.write_text("\n".join(lines) + "\n")
    result = invoke(cli_runner, sim_args(simulated, bad) + ["--json"])
    assert result.exit_code == 1
    assert "time_backwards" in json.loads(result.stdout)["counts_by_type"]
    # the run leaves the out-of-order record out, records it, and goes on to the end
    out = tmp_path / "out"
    run = invoke(cli_runner, ["run", "--imu", bad, "-o", out, "--init-pos", "45,7,250",
                              "--init-att", "0,0,0"])
    assert run.exit_code == 1, run.output        # finished, the record left out said on stderr
    assert f"{bad}:302: 1 record with time going backwards left out" in run.stderr
    integrity = json.loads((out / "integrity.json").read_text())
    types = integrity["input"]["counts_by_type"]
    assert "time_backwards" in types and types.get("repaired") == 1
    from insproc.io.csv import read_imu, read_trajectory

    traj, imu = read_trajectory(out / "trajectory.csv"), read_imu(simulated / "imu.csv")
    assert len(imu) - 3 <= len(traj) < len(imu) and traj.time[-1] == imu.time[-1]


def test_notes_only_exit_0(cli_runner, simulated, tmp_path):
    lines = (simulated / "imu.csv").read_text().splitlines()
    rng = np.random.default_rng(1)
    body = []
    for k, line in enumerate(lines[1:]):
        cells = line.split(",")
        cells[0] = repr(float(cells[0]) + float(rng.uniform(-0.002, 0.002)))  # +-20 % jitter
        body.append(",".join(cells))
    jittered = tmp_path / "imu.csv"
    jittered.write_text("\n".join([lines[0]] + body) + "\n")
    result = invoke(cli_runner, sim_args(simulated, jittered) + ["--json"])
    record = json.loads(result.stdout)
    assert record["counts_by_type"] == {"time_jitter": 1}
    assert result.exit_code == 0 and record["verdict"] == "clean"


def test_magnetometer_model_and_calibration(cli_runner, simulated, tmp_path):
    """A hard iron of 30 uT in the log: out of the model's bounds unless mag.hard_iron says so."""
    lines = (simulated / "mag.csv").read_text().splitlines()
    body = []
    for line in lines[1:]:
        cells = line.split(",")
        cells[1] = repr(float(cells[1]) + 30.0)                       # mag_x [uT]
        body.append(",".join(cells))
    mag = tmp_path / "mag.csv"
    mag.write_text("\n".join([lines[0]] + body) + "\n")
    args = ["check", "--mag", mag, "--init-pos", "45,7,250", "--json"]
    record = json.loads(invoke(cli_runner, args).stdout)
    assert record["counts_by_type"].get("mag_field", 0) >= 1
    assert "WMM" in record["sensors"]["mag"]["model"]
    config = tmp_path / "c.yaml"
    config.write_text("mag:\n  hard_iron: [30, 0, 0]   # uT\ntime:\n  date: 2025-07-08\n")
    result = invoke(cli_runner, ["check", config] + args[1:])
    assert result.exit_code == 0, result.stdout
    assert "2025.5" in json.loads(result.stdout)["sensors"]["mag"]["model"]


@pytest.mark.parametrize("case", ["missing", "empty", "no-input", "bad-config", "no-column",
                                  "all-garbage"])
def test_unusable_input_exits_2(cli_runner, simulated, tmp_path, case):
    args = {"missing": ["check", "--imu", tmp_path / "nope.csv"],
            "no-input": ["check"]}.get(case)
    if case == "empty":
        (tmp_path / "imu.csv").write_text("")
        args = ["check", "--imu", tmp_path / "imu.csv"]
    elif case == "bad-config":
        (tmp_path / "c.yaml").write_text("imu:\n  file: imu.csv\n  grade: superb\n")
        args = ["check", tmp_path / "c.yaml"]
    elif case == "no-column":
        (tmp_path / "imu.csv").write_text("time,gyro_x\n0,1\n")
        args = ["check", "--imu", tmp_path / "imu.csv"]
    elif case == "all-garbage":
        (tmp_path / "imu.csv").write_text(
            "time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n" + "x,y\n" * 20)
        args = ["check", "--imu", tmp_path / "imu.csv"]
    fragments = {"missing": ["not found"], "empty": ["no data rows"], "no-input": ["no input log"],
                 "bad-config": ["superb"], "no-column": ["not found"],
                 "all-garbage": ["line has 2 fields but the header has 7"]}[case]
    assert_one_line_error(invoke(cli_runner, args), *fragments)


def test_time_window(cli_runner, simulated, tmp_path):
    lines = (simulated / "imu.csv").read_text().splitlines()
    del lines[1200:1400]                                  # a gap at about 12-14 s
    bad = tmp_path / "imu.csv"
    bad.write_text("\n".join(lines) + "\n")
    result = invoke(cli_runner, sim_args(simulated, bad) + ["--start", "15", "--json"])
    assert result.exit_code == 0
    assert json.loads(result.stdout)["sensors"]["imu"]["start"] >= 15.0


# ------------------------------------------------------------------------------------------
# the real drive


def _convert_pos(tmp_path: Path) -> Path:
    """The drive's RTKLIB solution as a canonical GNSS CSV (the sample's own conversion)."""
    spec = importlib.util.spec_from_file_location(
        "drive0708_excerpt", REPO / "sample_data" / "drive-0708" / "make_excerpt.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    lines = (DRIVE / "gnss_1934_sf.pos").read_text().splitlines()
    out = tmp_path / "gnss_1934_sf.csv"
    out.write_text("\n".join(module.convert_pos(lines, -1e12, 1e12)) + "\n")
    return out


def _stale_records(path: Path, skip_first: int = 1) -> int:
    """Lines whose six sensor values repeat the previous line's (the file's own count)."""
    rows = np.loadtxt(path, delimiter=",")[skip_first:]
    return int(np.all(rows[1:, :6] == rows[:-1, :6], axis=1).sum())


@pytest.mark.skipif(not (DRIVE / "imu_1934.csv").exists(), reason="real drive data not present")
def test_real_drive_anomalies(cli_runner, tmp_path):
    gnss = _convert_pos(tmp_path)
    result = invoke(cli_runner, ["check", SAMPLE_CONFIG, "--imu", DRIVE / "imu_1934.csv",
                                 "--gnss", gnss, "--json"])
    assert result.exit_code == 1, result.output
    record = json.loads(result.stdout)
    events = record["events"]
    by = {(e["sensor"], e["type"]): e for e in events}
    # the logger re-sends stale IMU records, 9 ms after the previous one
    stale = by[("imu", "repeated_sample")]
    assert stale["samples"] == _stale_records(DRIVE / "imu_1934.csv") > 1000
    # the IMU time stamps scatter around 10 ms (a note, not a finding)
    jitter = by[("imu", "time_jitter")]
    assert jitter["severity"] == "info" and "10 ms" in jitter["detail"]
    # the first line is skipped by the config's skip_rows; the last line is complete
    skipped = by[("imu", "skipped_line")]
    assert skipped["line"] == 1 and "skip_rows" in skipped["detail"]
    assert ("imu", "incomplete_line") not in by
    # RTK float epochs in an RTK fixed solution
    q = np.loadtxt(gnss, delimiter=",", skiprows=1, usecols=14)
    drop = by[("gnss", "fix_drop")]
    assert drop["samples"] == int(np.sum(q == 5)) == 8
    assert record["counts_by_severity"]["error"] == 0
    assert record["sensors"]["imu"]["samples"] == len((DRIVE / "imu_1934.csv").read_text().splitlines()) - 1


@pytest.mark.skipif(not (DRIVE / "imu_1934.csv").exists(), reason="real drive data not present")
def test_real_drive_cut_lines(cli_runner, tmp_path):
    """The raw logger format with a first and a last line cut short, as a logger leaves them."""
    config = yaml.safe_load(SAMPLE_CONFIG.read_text())
    fmt = config["imu"]["format"]
    fmt.pop("skip_rows")
    lines = (DRIVE / "imu_1934.csv").read_text().splitlines()[:3001]
    imu = tmp_path / "imu.csv"
    imu.write_text(lines[0][7:] + "\n" + "\n".join(lines[1:-1]) + "\n" + lines[-1][:-3])
    config["imu"]["file"] = str(imu)
    config["gnss"]["file"] = str(_convert_pos(tmp_path))
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(config))
    result = invoke(cli_runner, ["check", tmp_path / "c.yaml", "--json"])
    record = json.loads(result.stdout)
    cut = [e for e in record["events"] if e["type"] == "incomplete_line"]
    assert [e["line"] for e in cut] == [1, 3001]
    assert "skip_rows" in cut[0]["detail"] and "skip_last_rows" in cut[1]["detail"]
    assert "the file does not end with a newline" in cut[1]["detail"]
    assert result.exit_code == 1
    # with skip_rows and skip_last_rows the same lines are notes
    fmt.update(skip_rows=1, skip_last_rows=1)
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(config))
    record = json.loads(invoke(cli_runner, ["check", tmp_path / "c.yaml", "--json"]).stdout)
    skipped = [(e["line"], e["severity"], "looks incomplete" in e["detail"])
               for e in record["events"] if e["type"] == "skipped_line"]
    assert skipped == [(1, "info", True), (3001, "info", True)]
    assert "incomplete_line" not in record["counts_by_type"]


def test_sample_config_runs_fast(cli_runner):
    import time

    t0 = time.perf_counter()
    result = invoke(cli_runner, ["check", SAMPLE_CONFIG])
    elapsed = time.perf_counter() - t0
    assert result.exit_code in (0, 1), result.output
    assert "verdict:" in result.stdout
    assert elapsed < 10.0


def test_check_reads_message_logs(cli_runner, tmp_path):
    """`insproc check` on an MCAP log: the messages decoded as the run decodes them, the
    checks on them, and the messages the reader dropped reported (one event per reason);
    `insproc run` records the same events in integrity.json."""
    from tests.mcap_helpers import imu_msg, write_log

    t0, dt, n = 1_700_000_000.0, 0.01, 3000
    t = t0 + dt * np.arange(n)
    rng = np.random.default_rng(1)
    gyro = rng.normal(0.0, 1e-3, (n, 3))
    accel = np.array([0.0, 0.0, 9.81]) + rng.normal(0.0, 1e-2, (n, 3))     # FLU, at rest
    msgs = [(tk, imu_msg(tk, gk, ak)) for tk, gk, ak in zip(t, gyro, accel)]
    msgs[100] = (t[100], imu_msg(t[100], (np.nan, 0, 0), accel[100]))
    msgs[200] = (t[200], imu_msg(t[200], (0, 0, 0), (0, 0, 0)))
    msgs[300] = (t[300], msgs[300][1][:60])
    for k in range(1000, 1400):                                            # 4 s stuck gyro x
        msgs[k] = (t[k], imu_msg(t[k], (gyro[1000, 0], gyro[k, 1], gyro[k, 2]), accel[k]))
    log = write_log(tmp_path / "bad.mcap", {"/imu": ("sensor_msgs/msg/Imu", msgs)})
    result = invoke(cli_runner, ["check", "--imu", log, "--json"])
    assert result.exit_code == 1, result.output
    record = json.loads(result.stdout)
    by = {}
    for e in record["events"]:
        by.setdefault(e["type"], []).append(e)
    drops = {e["detail"].rsplit(": ", 1)[1]: e["samples"] for e in by["dropped_message"]}
    assert drops == {"nan": 1, "zero": 1, "malformed": 1}
    assert all(e["sensor"] == "imu" and e["action"] == "excluded" for e in by["dropped_message"])
    stuck = by["stuck"][0]
    assert stuck["channel"] == "gyro_x" and stuck["t_start"] == pytest.approx(t[1000], abs=0.02)
    assert record["sensors"]["imu"]["samples"] == n - 3
    # the run reports the dropped messages too
    out = tmp_path / "out"
    result = invoke(cli_runner, ["run", "--imu", log, "-o", out, "--quiet", "--no-plots",
                                 "--init-att", "0,0,0", "--init-pos", "40,-105,1600"])
    assert result.exit_code == 1, result.output   # the stuck gyro's samples: an error finding
    assert "3 imu messages left out" in result.stderr
    events = json.loads((out / "integrity.json").read_text())["input"]["events"]
    assert sorted(e["detail"].rsplit(": ", 1)[1] for e in events
                  if e["type"] == "dropped_message") == ["malformed", "nan", "zero"]


@pytest.mark.skipif(not (SHARED_DATA / "husky-mcap").exists(), reason="husky log not present")
def test_check_husky_log_is_clean(cli_runner):
    result = invoke(cli_runner, ["check", REPO / "configs" / "examples" / "husky-mcap.yaml", "--json"])
    assert result.exit_code == 0, result.output
    record = json.loads(result.stdout)
    assert record["verdict"] == "clean" and record["sensors"]["imu"]["samples"] > 10000
