"""insproc batch: a simulated fleet on local processes and on a Dask LocalCluster, the corrupt
log isolated, resumption, the baseline comparison, and each log's folder equal to `insproc run`."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest

from insproc.cli.main import cli

N_LOGS = 20          # good logs; one corrupt log more
CORRUPT = "car-99"
# A 25 s car log at 100 Hz: stationary start (alignment), acceleration, a turn; 1 Hz GNSS.
SCENARIO = """\
name: batch-car
seed: 1
start: {time: 0 s, position: [51.5, -0.1, 50], heading: 30 deg, speed: 0 m/s}
platform: car
imu: {rate: 100 Hz, kind: increment, grade: tactical}
gnss: {rate: 1 Hz, lever_arm: [0.5, -0.3, -1.2], sigma: [0.02, 0.02, 0.04], velocity_sigma: 0.02 m/s}
segments:
  - stationary: {duration: 8 s}
  - accelerate: {speed: 8 m/s, acceleration: 1.0 m/s^2}
  - turn: {angle: 90 deg, rate: 15 deg/s}
  - cruise: {duration: 3 s}
"""
BASE_CONFIG = "imu: {grade: tactical}\ngnss: {lever_arm: [0.5, -0.3, -1.2]}\n"
RUN_FILES = {"trajectory.csv", "forward.csv", "states.csv", "innovations.csv", "run.json"}


def invoke(runner, args):
    return runner.invoke(cli, args, catch_exceptions=False)


def summary(outroot: Path) -> dict:
    return json.loads((outroot / "summary.json").read_text())


def rows_by_name(outroot: Path) -> dict[str, dict]:
    return {r["name"]: r for r in summary(outroot)["logs"]}


@pytest.fixture(scope="module")
def runner():
    from click.testing import CliRunner

    return CliRunner()


@pytest.fixture(scope="module")
def fleet(tmp_path_factory, runner):
    """20 simulated car logs (one folder each: imu.csv, gnss.csv, truth.csv) and a corrupt one."""
    root = tmp_path_factory.mktemp("fleet")
    scenario = root / "scenario.yaml"
    scenario.write_text(SCENARIO)
    logs = root / "logs"
    for seed in range(N_LOGS):
        result = invoke(runner, ["simulate", str(scenario), "-o", str(logs / f"car-{seed:02d}"),
                                 "--seed", str(seed + 1), "--quiet"])
        assert result.exit_code == 0, result.output
    bad = logs / CORRUPT
    bad.mkdir()
    shutil.copy(logs / "car-00" / "gnss.csv", bad / "gnss.csv")
    # the header and garbage: nothing a run could repair (records it can leave out are not
    # a failure: see tests/cli/test_run_cli.py)
    lines = (logs / "car-00" / "imu.csv").read_text().splitlines()[:1]
    (bad / "imu.csv").write_text("\n".join(lines + ["0.41,0.0,0.0,garbage,0.0,0.0,-0.098"]) + "\n")
    base = root / "base.yaml"
    base.write_text(BASE_CONFIG)
    return SimpleNamespace(root=root, logs=logs, base=base)


@pytest.fixture(scope="module")
def batches(fleet, runner):
    """The fleet on 2 local processes and on a Dask LocalCluster with 2 workers."""
    out = {}
    for key, extra in (("processes", []), ("dask", ["--scheduler", "local"])):
        outroot = fleet.root / f"out-{key}"
        result = invoke(runner, ["batch", str(fleet.logs), "--config", str(fleet.base),
                                 "-o", str(outroot), "--jobs", "2", "--no-plots", "--json", *extra])
        assert result.exit_code == 1, result.output
        out[key] = SimpleNamespace(root=outroot, result=result, doc=json.loads(result.stdout))
    return out


def test_fleet_on_processes_and_dask_gives_identical_results(batches):
    a, b = batches["processes"], batches["dask"]
    assert a.doc["engine"] == {"scheduler": "processes", "workers": 2}
    assert b.doc["engine"] == {"scheduler": "dask-local", "workers": 2}
    rows_a, rows_b = rows_by_name(a.root), rows_by_name(b.root)
    assert sorted(rows_a) == sorted(rows_b) == sorted([f"car-{i:02d}" for i in range(N_LOGS)] + [CORRUPT])
    for name, row in rows_a.items():
        if name == CORRUPT:
            continue
        assert row["status"] == "ok", row
        traj = (a.root / name / "trajectory.csv").read_bytes()
        assert traj == (b.root / name / "trajectory.csv").read_bytes(), name
        for col, value in row.items():
            if col != "wall_s":
                assert rows_b[name][col] == value, (name, col)
    # simulated logs with their truth: the reference metrics are there, and sensible
    ok = [r for r in rows_a.values() if r["status"] == "ok"]
    assert all(0 < r["rms_h_m"] < 0.5 and 0 < r["max_sigma_h_m"] < 1.0 for r in ok)
    assert all(r["epochs"] == 2601 and r["duration_s"] == 26.0 and r["filter_epochs"] > 0 for r in ok)
    for root in (a.root, b.root):   # nothing half-written left behind
        assert not [p.name for p in root.iterdir() if p.name.endswith((".staging", ".old"))]


def test_corrupt_log_is_reported_and_the_rest_complete(batches, fleet):
    for batch in batches.values():
        doc = batch.doc
        assert doc["counts"] == {"logs": N_LOGS + 1, "ok": N_LOGS, "suspect": 0, "failed": 1,
                                 "error": 0, "processed": N_LOGS + 1, "reused": 0}
        bad = rows_by_name(batch.root)[CORRUPT]
        assert bad["status"] == "failed" and bad["output"] is None
        assert bad["error"] == (f"{fleet.logs / CORRUPT / 'imu.csv'}:2: column 'dtheta_z': "
                                "'garbage' is not a number (cells must be decimal numbers "
                                "such as 1.25 or -3e-05)")
        assert sorted(p.name for p in (batch.root / CORRUPT).iterdir()) == ["batch.json"]
        for i in range(N_LOGS):
            files = {p.name for p in (batch.root / f"car-{i:02d}").iterdir()}
            assert RUN_FILES | {"batch.json"} <= files
        with open(batch.root / "summary.csv", newline="") as fh:
            table = list(csv.DictReader(fh))
        assert [r["name"] for r in table] == [f"car-{i:02d}" for i in range(N_LOGS)] + [CORRUPT]
        assert table[-1]["status"] == "failed" and "garbage" in table[-1]["error"]
        stderr = batch.result.stderr
        assert f"batch: {N_LOGS + 1} logs: {N_LOGS} ok, 1 failed" in stderr
        assert f"insproc: warning: {CORRUPT}: failed: " in stderr     # exit 1: said also with --quiet
        assert "\r" not in stderr                                       # no progress off a terminal


def test_rerun_does_no_work(batches, fleet, runner):
    a = batches["processes"]
    stamps = {p: p.stat().st_mtime_ns for p in a.root.glob("*/*")}
    result = invoke(runner, ["batch", str(fleet.logs), "--config", str(fleet.base), "-o", str(a.root),
                             "--jobs", "2", "--no-plots", "--json"])
    assert result.exit_code == 1, result.output
    doc = json.loads(result.stdout)
    assert doc["counts"]["processed"] == 0 and doc["counts"]["reused"] == N_LOGS + 1
    assert {p: p.stat().st_mtime_ns for p in a.root.glob("*/*")} == stamps
    before = {r["name"]: {k: v for k, v in r.items() if k != "action"} for r in a.doc["logs"]}
    after = {r["name"]: {k: v for k, v in r.items() if k != "action"} for r in doc["logs"]}
    assert after == before
    # the same batch against the other engine's as a baseline: nothing changed
    result = invoke(runner, ["batch", str(fleet.logs), "--config", str(fleet.base), "-o", str(a.root),
                             "--no-plots", "--baseline", str(batches["dask"].root)])
    assert result.exit_code == 1, result.output
    assert "no metric worse than its tolerance" in result.stderr
    assert summary(a.root)["baseline"]["regressions"] == []


def test_baseline_detects_an_injected_regression(batches, fleet, runner, tmp_path):
    """A copy of the batch where one log's GNSS sigmas are scaled up: only that log is redone
    (its config changed), and the comparison fails on its sigmas."""
    a = batches["processes"]
    outroot = tmp_path / "out"
    shutil.copytree(a.root, outroot)
    rows = []
    for i in range(N_LOGS):
        d = fleet.logs / f"car-{i:02d}"
        if i == 5:
            rows.append(f"  - {{name: car-05, imu: {d}/imu.csv, gnss: {d}/gnss.csv, "
                        f"reference: {d}/truth.csv, set: {{gnss.sigma_scale: 5}}}}")
        else:
            rows.append(f"  - {d}")
    manifest = tmp_path / "fleet.yaml"
    manifest.write_text(f"config: {fleet.base}\nlogs:\n" + "\n".join(rows) + "\n")
    result = invoke(runner, ["batch", str(manifest), "-o", str(outroot), "--jobs", "1",
                             "--no-plots", "--baseline", str(a.root), "--json"])
    assert result.exit_code == 1, result.output
    doc = json.loads(result.stdout)
    assert doc["counts"]["processed"] == 1 and doc["counts"]["reused"] == N_LOGS - 1
    regressions = doc["baseline"]["regressions"]
    assert regressions and {r["name"] for r in regressions} == {"car-05"}
    assert "final_sigma_h_m" in {r["metric"] for r in regressions}
    assert {n["kind"] for n in doc["baseline"]["notes"]} == {"absent"}  # the corrupt log
    assert "regression(s) against" in result.stderr and "car-05: final_sigma_h_m" in result.stderr
    # a loose enough tolerance lets it pass (the log is reused this time)
    result = invoke(runner, ["batch", str(manifest), "-o", str(outroot), "--no-plots",
                             "--baseline", str(a.root), "--tolerance", "1000%",
                             "--tolerance", "nis_inconsistency=50"])
    assert result.exit_code == 0, result.output


def test_a_log_folder_holds_what_run_writes(fleet, runner, tmp_path):
    """The folder of a log has the files of `insproc run` on the same log, the same bytes for
    the tables, and run.json differing only in time stamps, command line and timings."""
    log = fleet.logs / "car-03"
    outroot = tmp_path / "batch"
    result = invoke(runner, ["batch", str(log), "--config", str(fleet.base), "-o", str(outroot),
                             "--jobs", "1", "--no-plots", "--quiet"])
    assert result.exit_code == 0, result.output
    assert result.stderr == ""
    run_out = tmp_path / "run"
    result = invoke(runner, ["run", str(fleet.base), "--imu", str(log / "imu.csv"), "--gnss",
                             str(log / "gnss.csv"), "--truth", str(log / "truth.csv"),
                             "-o", str(run_out), "--no-plots", "--quiet"])
    assert result.exit_code == 0, result.output
    mine = sorted(p.relative_to(outroot / "car-03") for p in (outroot / "car-03").rglob("*"))
    theirs = sorted(p.relative_to(run_out) for p in run_out.rglob("*"))
    assert mine == sorted(theirs + [Path("batch.json")])
    for name in RUN_FILES - {"run.json"}:
        assert (outroot / "car-03" / name).read_bytes() == (run_out / name).read_bytes(), name
    a = json.loads((outroot / "car-03" / "run.json").read_text())
    b = json.loads((run_out / "run.json").read_text())
    for rec in (a, b):
        del rec["created_utc"], rec["command"], rec["stats"]["timings"], rec["stats"]["epochs_per_s"]
        del rec["stats"]["smoother"]["backward_s"]
    outputs_a, outputs_b = a.pop("outputs"), b.pop("outputs")     # the reports hold times
    assert outputs_a.keys() == outputs_b.keys()
    assert all(outputs_a[name] == outputs_b[name] for name in RUN_FILES - {"run.json"})
    assert a == b


def test_manifest_resumption_force_and_a_bad_row(fleet, runner, tmp_path):
    """A CSV manifest: a row with an invalid override fails alone, addressed to its line; a
    changed input is redone, the rest (the failed row too) reused; --force redoes all."""
    logs = tmp_path / "logs"
    for name in ("car-00", "car-01"):
        shutil.copytree(fleet.logs / name, logs / name)
    manifest = tmp_path / "fleet.csv"
    manifest.write_text("name,imu,gnss,gnss.sigma_scale\n"
                        "a,logs/car-00/imu.csv,logs/car-00/gnss.csv,\n"
                        "b,logs/car-01/imu.csv,logs/car-01/gnss.csv,1.5\n"
                        "bad,logs/car-01/imu.csv,logs/car-01/gnss.csv,-1\n")
    outroot = tmp_path / "out"
    args = ["batch", str(manifest), "--config", str(fleet.base), "-o", str(outroot), "--jobs", "1",
            "--no-plots", "--json"]
    doc = json.loads(invoke(runner, args).stdout)
    rows = {r["name"]: r for r in doc["logs"]}
    assert doc["counts"]["processed"] == 3
    assert rows["a"]["status"] == rows["b"]["status"] == "ok"
    assert rows["a"]["rms_h_m"] is None                       # no reference in this manifest
    assert rows["bad"]["status"] == "failed"
    assert rows["bad"]["error"].startswith(f"{manifest}:4: value -1 is out of range")

    gnss = logs / "car-01" / "gnss.csv"
    gnss.write_text("\n".join(gnss.read_text().splitlines()[:-3]) + "\n")   # three fixes fewer
    (outroot / ".a.0badf00d.staging").mkdir()                                # an interrupted log
    doc = json.loads(invoke(runner, args).stdout)
    assert {r["name"]: r["action"] for r in doc["logs"]} == {"a": "reused", "b": "processed",
                                                            "bad": "processed"}
    assert not (outroot / ".a.0badf00d.staging").exists()
    doc = json.loads(invoke(runner, args).stdout)
    assert doc["counts"]["processed"] == 0
    doc = json.loads(invoke(runner, args + ["--force"]).stdout)
    assert doc["counts"]["processed"] == 3


@pytest.mark.parametrize("extra,fragment", [
    (["--scheduler", "nowhere"], "--scheduler: 'nowhere' is not a scheduler address"),
    (["--tolerance", "x=1%"], "--tolerance: unknown metric 'x'"),
    (["--baseline", "/nonexistent/batch"], "no summary.json in the baseline folder"),
])
def test_bad_options_are_one_line_errors(fleet, runner, tmp_path, extra, fragment):
    result = invoke(runner, ["batch", str(fleet.logs / "car-00"), "-o", str(tmp_path / "o"), *extra])
    assert result.exit_code == 2
    assert result.stderr.strip().count("\n") == 0 and fragment in result.stderr
    assert not (tmp_path / "o").exists()


def test_bad_manifest_stops_before_any_work(runner, tmp_path):
    manifest = tmp_path / "m.yaml"
    manifest.write_text("logs:\n  - {name: ../../etc, imu: x.csv}\n")
    result = invoke(runner, ["batch", str(manifest), "-o", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert f"{manifest}:2: log name '../../etc' must be a plain folder name" in result.stderr
    assert not (tmp_path / "o").exists()


def test_positions_only_reference_in_a_manifest(fleet, runner, tmp_path):
    """A manifest's reference may be positions only (time, lat, lon, height, as RTK fixes
    are): the batch gives its position metrics, equal to those of the full truth, and no
    attitude metric."""
    log = fleet.logs / "car-02"
    lines = (log / "truth.csv").read_text().splitlines()
    head = lines[0].split(",")
    cols = [head.index(c) for c in ("time", "lat", "lon", "height")]
    rows = [",".join(line.split(",")[c] for c in cols) for line in lines[1:]]
    (tmp_path / "rtk.csv").write_text("time,lat,lon,height\n" + "\n".join(rows) + "\n")
    manifest = tmp_path / "fleet.yaml"
    manifest.write_text(
        f"config: {fleet.base}\nlogs:\n"
        f"  - {{name: full, imu: {log}/imu.csv, gnss: {log}/gnss.csv, reference: {log}/truth.csv}}\n"
        f"  - {{name: rtk, imu: {log}/imu.csv, gnss: {log}/gnss.csv, reference: {tmp_path}/rtk.csv}}\n")
    doc = json.loads(invoke(runner, ["batch", str(manifest), "-o", str(tmp_path / "out"), "--jobs",
                                     "1", "--no-plots", "--json"]).stdout)
    rows = {r["name"]: r for r in doc["logs"]}
    assert rows["rtk"]["status"] == "ok", rows["rtk"]
    assert rows["rtk"]["rms_h_m"] == pytest.approx(rows["full"]["rms_h_m"], rel=1e-3)
    assert rows["full"]["rms_yaw_deg"] is not None and rows["rtk"]["rms_yaw_deg"] is None
