"""insproc ahrs: end to end on a simulated log (the first two minutes of the
ahrs-consumer-10min scenario: straight flight, a 180 deg coordinated turn, straight flight),
outputs, the magcal calibration file, and one-line errors with nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from insproc.cli.main import cli
from tests.cli.test_run_cli import assert_no_outputs, assert_one_line_error

SCEN = Path(__file__).resolve().parents[2] / "configs" / "scenarios" / "ahrs-consumer-10min.yaml"
HARD_IRON_UT = [6.0, -4.0, 9.0]
SOFT_IRON = [[0.03, 0.01, -0.02], [0.01, -0.04, 0.015], [-0.02, 0.015, 0.02]]
#: a shorter log than the acceptance's: one turn, no time to learn the accelerometer biases
ATT_RMS_LIMIT_DEG = 1.5


def _simulate(tmp_path_factory, name, **mag):
    from click.testing import CliRunner

    d = tmp_path_factory.mktemp(name)
    data = yaml.safe_load(SCEN.read_text())
    data["segments"] = data["segments"][:3]
    data["mag"].update(mag)
    (d / "s.yaml").write_text(yaml.safe_dump(data))
    r = CliRunner().invoke(cli, ["simulate", str(d / "s.yaml"), "-o", str(d / "sim"), "--quiet"])
    assert r.exit_code == 0, r.output
    return d / "sim"


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    return _simulate(tmp_path_factory, "ahrs")


@pytest.fixture(scope="module")
def iron_logs(tmp_path_factory):
    return _simulate(tmp_path_factory, "ahrs_iron", hard_iron=HARD_IRON_UT, soft_iron=SOFT_IRON)


def _config(tmp_path, name="ahrs.yaml", **sections):
    cfg = {"imu": {"grade": "consumer"}, "mag": {"declination": "2.5 deg"},
           "output": {"rate": "10 Hz"}}
    for k, v in sections.items():
        cfg[k] = {**cfg.get(k, {}), **v}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(cfg))
    return path


def _args(logs, cfg, out, *extra):
    return ["ahrs", str(cfg), "--imu", str(logs / "imu.csv"), "--mag", str(logs / "mag.csv"),
            "-o", str(out), *extra]


def test_ahrs_writes_attitude_report_and_record(cli_runner, logs, tmp_path):
    from insproc.io.csv import read_trajectory
    from insproc.io.report_files import read_states

    out = tmp_path / "out"
    r = cli_runner.invoke(cli, _args(logs, _config(tmp_path), out, "--truth",
                                     str(logs / "truth.csv"), "--json"))
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert summary["method"] == "kf"
    for name in ("attitude.csv", "ahrs.json", "report.md", "report.html", "report.json",
                 "figures/attitude.png", "figures/attitude_error.png"):
        assert (out / name).is_file(), name
    cols = read_states(out / "attitude.csv")
    for name in ("roll", "pitch", "yaw", "sigma_roll", "sigma_pitch", "sigma_yaw", "level_used",
                 "mag_used", "gyro_bias_x", "accel_bias_y"):
        assert name in cols, name
    assert np.allclose(np.diff(cols["time"]), 0.1)                    # output.rate: 10 Hz
    assert set(np.unique(cols["level_used"])) <= {0.0, 1.0}
    assert 0.2 < cols["level_used"].mean() < 0.9 and cols["mag_used"].mean() > 0.95
    # degrees at the file edge, against the truth (yaw wrapped)
    truth = read_trajectory(logs / "truth.csv")
    idx = np.searchsorted(truth.time, cols["time"])
    ref = np.degrees(truth.euler()[idx])
    err = np.column_stack([cols["roll"], cols["pitch"], cols["yaw"]]) - ref
    err[:, 2] = (err[:, 2] + 180.0) % 360.0 - 180.0
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert np.all(rms < ATT_RMS_LIMIT_DEG), rms
    # the report's statistics are those errors
    stats = summary["errors"]["all"]
    np.testing.assert_allclose([stats[a]["rms_deg"] for a in ("roll", "pitch", "yaw")], rms, atol=0.02)
    record = json.loads((out / "ahrs.json").read_text())
    assert record["info"]["method"] == "kf"
    assert record["config"]["imu"]["grade"] == "consumer"
    assert record["inputs"]["imu"]["sha256"] and record["inputs"]["mag"]["samples"] > 1000
    report = json.loads((out / "report.json").read_text())
    assert report["errors"]["stats"]["high_dynamic"]["epochs"] > 0
    assert "high dynamics" in (out / "report.md").read_text()


def test_ahrs_complementary_and_text_summary(cli_runner, logs, tmp_path):
    out = tmp_path / "cf"
    r = cli_runner.invoke(cli, _args(logs, _config(tmp_path), out, "--method", "complementary",
                                     "--no-plots"))
    assert r.exit_code == 0, r.output
    assert "complementary" in r.stdout and "levelling updates used" in r.stdout
    assert not (out / "figures").exists()
    record = json.loads((out / "ahrs.json").read_text())
    assert "steady-state" in record["info"]["sigma"]


def test_ahrs_section_settings_are_used(cli_runner, logs, tmp_path):
    cfg = _config(tmp_path, ahrs={"rate_threshold": "100 deg/s", "accel_threshold": "5 m/s^2",
                                  "holdoff": "0 s"})
    r = cli_runner.invoke(cli, _args(logs, cfg, tmp_path / "o", "--quiet"))
    record = json.loads((tmp_path / "o" / "ahrs.json").read_text())
    opts = record["info"]["ahrs_options"]
    assert opts["rate_threshold"] == pytest.approx(np.radians(100.0))
    assert record["info"]["levelling_updates"]["gated"] == 0          # nothing is a manoeuvre now
    assert record["config"]["ahrs"]["rate_threshold"] == "100 deg/s"
    # levelled through the turn, the centripetal acceleration is taken for an accelerometer
    # bias far beyond the grade: the guard's finding, one stderr line, exit 1
    assert r.exit_code == 1, r.output
    assert r.stdout == ""
    lines = r.stderr.splitlines()
    assert lines and all(line.startswith("insproc: warning: imu: estimated accel bias") for line in lines)
    assert record["info"]["guard"]["verdict"] == "suspect"
    assert [f["channel"] for f in record["info"]["guard"]["findings"]] == ["accel_y"]
    # the guard's own switch, as for insproc run
    cfg = _config(tmp_path, "off.yaml", ahrs={"rate_threshold": "100 deg/s", "accel_threshold":
                                              "5 m/s^2", "holdoff": "0 s"},
                  integrity={"guard": False})
    r = cli_runner.invoke(cli, _args(logs, cfg, tmp_path / "off", "--quiet"))
    assert r.exit_code == 0 and r.stderr == "", r.output
    assert json.loads((tmp_path / "off" / "ahrs.json").read_text())["info"]["guard"]["enabled"] is False


def test_ahrs_takes_the_magcal_calibration(cli_runner, iron_logs, tmp_path):
    cal = tmp_path / "cal.yaml"
    cal.write_text(yaml.safe_dump({"mag": {"hard_iron": HARD_IRON_UT, "soft_iron": SOFT_IRON}}))
    # without it the field test refuses the magnetometer most of the time
    r0 = cli_runner.invoke(cli, _args(iron_logs, _config(tmp_path), tmp_path / "raw", "--json",
                                      "--truth", str(iron_logs / "truth.csv"), "--no-plots"))
    assert r0.exit_code == 0, r0.output
    r1 = cli_runner.invoke(cli, _args(iron_logs, _config(tmp_path), tmp_path / "cal", "--json",
                                      "--calibration", str(cal), "--truth",
                                      str(iron_logs / "truth.csv"), "--no-plots"))
    assert r1.exit_code == 0, r1.output
    rec0 = json.loads((tmp_path / "raw" / "ahrs.json").read_text())
    rec1 = json.loads((tmp_path / "cal" / "ahrs.json").read_text())
    assert rec1["info"]["mag_calibration"] == "hard iron + soft iron"
    assert rec1["info"]["mag_updates"]["used"] > 0.95 * rec1["inputs"]["mag"]["samples"]
    yaw_cal = json.loads(r1.stdout)["errors"]["all"]["yaw"]["rms_deg"]
    yaw_raw = json.loads(r0.stdout)["errors"]["all"]["yaw"]["rms_deg"]
    assert yaw_cal < ATT_RMS_LIMIT_DEG < yaw_raw
    assert rec0["info"]["mag_calibration"].startswith("none")
    # the same calibration inside the config file
    cfg = _config(tmp_path, "withcal.yaml", mag={"hard_iron": HARD_IRON_UT, "soft_iron": SOFT_IRON})
    r2 = cli_runner.invoke(cli, _args(iron_logs, cfg, tmp_path / "cfg", "--json", "--no-plots"))
    assert r2.exit_code == 0, r2.output
    rec2 = json.loads((tmp_path / "cfg" / "ahrs.json").read_text())
    assert rec2["info"]["mag_updates"] == rec1["info"]["mag_updates"]


def test_existing_outputs_need_overwrite(cli_runner, logs, tmp_path):
    out = tmp_path / "o"
    assert cli_runner.invoke(cli, _args(logs, _config(tmp_path), out, "--quiet",
                                        "--no-plots")).exit_code == 0
    before = (out / "attitude.csv").read_bytes()
    r = cli_runner.invoke(cli, _args(logs, _config(tmp_path), out, "--no-plots"))
    assert_one_line_error(r, "output exists", "--overwrite")
    assert (out / "attitude.csv").read_bytes() == before
    assert cli_runner.invoke(cli, _args(logs, _config(tmp_path), out, "--quiet", "--no-plots",
                                        "--overwrite")).exit_code == 0


def _bad(cli_runner, args, out, *fragments):
    r = cli_runner.invoke(cli, args)
    text = assert_one_line_error(r, *fragments)
    assert_no_outputs(out)
    return text


def test_bad_inputs_are_one_line_errors_and_write_nothing(cli_runner, logs, tmp_path):
    out = tmp_path / "bad"
    cfg = _config(tmp_path)
    # no IMU
    _bad(cli_runner, ["ahrs", str(cfg), "--mag", str(logs / "mag.csv"), "-o", str(out)], out,
         "imu.file", "no IMU log")
    # a missing file
    _bad(cli_runner, ["ahrs", str(cfg), "--imu", str(tmp_path / "nope.csv"), "-o", str(out)], out,
         "nope.csv")
    # no noise model
    nogrades = tmp_path / "nograde.yaml"
    nogrades.write_text("mag:\n  declination: 2.5 deg\n")
    _bad(cli_runner, _args(logs, nogrades, out), out, "imu.grade")
    # a misspelt ahrs key: the file and the line, and the nearest key
    typo = tmp_path / "typo.yaml"
    typo.write_text("imu:\n  grade: consumer\nahrs:\n  method: kf\n  rate_treshold: 2 deg/s\n")
    _bad(cli_runner, _args(logs, typo, out), out, f"{typo}:5", "ahrs.rate_treshold",
         "did you mean 'ahrs.rate_threshold'")
    # a value of the wrong dimension
    unit = tmp_path / "unit.yaml"
    unit.write_text("imu:\n  grade: consumer\nahrs:\n  tau_level: 3 m\n")
    _bad(cli_runner, _args(logs, unit, out), out, f"{unit}:4", "ahrs.tau_level")
    # a magnetometer log from another time base
    shifted = tmp_path / "mag_shifted.csv"
    lines = (logs / "mag.csv").read_text().splitlines()
    rows = [",".join([repr(float(x.split(",")[0]) + 1e5)] + x.split(",")[1:]) for x in lines[1:]]
    shifted.write_text("\n".join([lines[0], *rows]) + "\n")
    _bad(cli_runner, ["ahrs", str(cfg), "--imu", str(logs / "imu.csv"), "--mag", str(shifted),
                      "-o", str(out)], out, "magnetometer log", "does not overlap the IMU log")
    # a reference that does not cover the log
    truth = tmp_path / "truth_short.csv"
    tl = (logs / "truth.csv").read_text().splitlines()
    truth.write_text("\n".join(tl[:200]) + "\n")
    _bad(cli_runner, _args(logs, cfg, out, "--truth", str(truth)), out, "the reference")
    # a calibration file with more than the calibration
    cal = tmp_path / "cal_bad.yaml"
    cal.write_text(yaml.safe_dump({"mag": {"hard_iron": HARD_IRON_UT}, "imu": {"grade": "tactical"}}))
    _bad(cli_runner, _args(logs, cfg, out, "--calibration", str(cal)), out, "mag.hard_iron and "
         "mag.soft_iron only", "imu")
    # a bad calibration value: the calibration file's line
    cal2 = tmp_path / "cal_bad2.yaml"
    cal2.write_text("mag:\n  hard_iron: [1, 2]\n")
    _bad(cli_runner, _args(logs, cfg, out, "--calibration", str(cal2)), out, f"{cal2}:2")
    # an unknown method
    r = cli_runner.invoke(cli, _args(logs, cfg, out, "--method", "ukf"))
    assert r.exit_code == 2 and "ukf" in r.output
    assert_no_outputs(out)
