"""Tests of the batch machinery: planning, metrics, baseline comparison, manifests and sources,
per-log folders, and the process engine (isolation of a worker that dies)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from insproc.errors import ConfigError, InsprocError
from insproc.io import batch_files as F
from insproc.io import manifest as M
from insproc.pipeline import batch as B

FP = {"insproc": "1", "config_sha256": "c", "inputs": {"imu": "i"}, "options": {"plots": True}}


# ------------------------------------------------------------------------------------ planning

@pytest.mark.parametrize("record,complete,force,expected", [
    (None, False, False, (True, "new")),
    ({"status": "ok", "fingerprint": FP}, True, False, (False, "unchanged")),
    ({"status": "ok", "fingerprint": FP}, True, True, (True, "forced")),
    ({"status": "ok", "fingerprint": FP}, False, False, (True, "outputs incomplete")),
    ({"status": "failed", "fingerprint": FP}, True, False, (False, "unchanged")),
    ({"status": "error", "fingerprint": FP}, True, False, (True, "retrying an unexpected error")),
    ({"status": "ok", "fingerprint": {**FP, "config_sha256": "d"}}, True, False, (True, "config changed")),
    ({"status": "ok", "fingerprint": {**FP, "inputs": {"imu": "j"}}}, True, False, (True, "inputs changed")),
    ({"status": "ok", "fingerprint": {**FP, "insproc": "0"}}, True, False, (True, "insproc version changed")),
    ({"status": "ok", "fingerprint": {**FP, "options": {"plots": False}}}, True, False, (True, "options changed")),
    ({"status": None, "fingerprint": FP}, True, False, (True, "earlier record incomplete")),
])
def test_decide(record, complete, force, expected):
    assert B.decide(record, FP, complete=complete, force=force) == expected


# ------------------------------------------------------------------------------------- metrics

def test_trajectory_metrics_from_sigmas():
    s = np.array([[3.0, 4.0, 1.0], [6.0, 8.0, 2.0], [0.3, 0.4, 0.5]])  # horizontal 5, 10, 0.5 m
    e = np.radians(np.array([[1.0, 1.0, 2.0]] * 3))
    m = B.trajectory_metrics(3, s, e)
    assert m["epochs"] == 3
    assert m["final_sigma_h_m"] == pytest.approx(0.5, abs=1e-12)
    assert m["max_sigma_h_m"] == pytest.approx(10.0, abs=1e-12)
    assert m["final_sigma_v_m"] == pytest.approx(0.5, abs=1e-12)
    assert m["final_sigma_yaw_deg"] == pytest.approx(2.0, abs=1e-12)


def test_trajectory_metrics_without_sigmas_are_none():
    m = B.trajectory_metrics(10, None, None)
    assert m["epochs"] == 10 and m["final_sigma_h_m"] is None and m["max_sigma_h_m"] is None


def test_filter_metrics_from_run_stats():
    stats = {"duration_s": 35.0, "filter": {"filter_epochs": 350, "measurements": {
        "gnss_pos": {"accepted": 30, "rejected": 2, "mean_nis": 4.5, "expected_nis": 3.0},
        "zupt": {"accepted": 8, "rejected": 0, "mean_nis": 1.0, "expected_nis": 3.0}}}}
    m = B.filter_metrics(stats)
    assert (m["filter_epochs"], m["accepted"], m["rejected"]) == (350, 38, 2)
    assert m["rejected_fraction"] == pytest.approx(2 / 40, abs=1e-15)
    assert m["max_nis_ratio"] == pytest.approx(1.5, abs=1e-15)
    assert m["nis_inconsistency"] == pytest.approx(np.log(3.0), abs=1e-15)  # zupt: 1/3
    ins_only = B.filter_metrics({"duration_s": 1.0})
    assert ins_only["filter_epochs"] is None and ins_only["max_nis_ratio"] is None


def test_reference_metrics_from_error_stats():
    stats = {"position": {"horizontal": {"rms_m": 0.1, "max_m": 0.3}, "vertical": {"rms_m": 0.2}},
             "attitude": {"yaw": {"rms_deg": 0.05}}}
    assert B.reference_metrics(stats) == {"rms_h_m": 0.1, "max_h_m": 0.3, "rms_v_m": 0.2,
                                          "rms_yaw_deg": 0.05}
    assert set(B.reference_metrics(None).values()) == {None}


def test_summary_row_and_statistics():
    rec = {"name": "a", "status": "ok", "wall_s": 1.5, "mode": "m",
           "metrics": {"epochs": 10, "max_sigma_h_m": 2.0}}
    row = B.summary_row(rec, "processed")
    assert set(row) == set(B.SUMMARY_COLUMNS)
    assert row["max_sigma_h_m"] == 2.0 and row["output"] == "a" and row["action"] == "processed"
    rows = [row, {**row, "name": "b", "max_sigma_h_m": 4.0},
            {**row, "name": "c", "status": "failed", "max_sigma_h_m": 99.0}]
    st = B.batch_statistics(rows)
    assert st["max_sigma_h_m"] == {"logs": 2, "min": 2.0, "median": 3.0, "max": 4.0, "worst": "b"}
    assert "worst" not in st["epochs"]


# ------------------------------------------------------------------------------------ baseline

def _row(name, status="ok", **metrics):
    return {"name": name, "status": status, **metrics}


def test_baseline_comparison_finds_each_kind():
    base = [_row("a", max_sigma_h_m=1.0, rms_h_m=0.10), _row("b", rms_h_m=0.5),
            _row("c", rms_h_m=0.5), _row("gone", rms_h_m=1.0), _row("zero", rejected_fraction=0.0)]
    now = [_row("a", max_sigma_h_m=1.09, rms_h_m=0.12),   # +9 % within, +20 % worse
           _row("b", rms_h_m=None),                        # missing
           _row("c", status="failed"),                     # status
           _row("new", rms_h_m=3.0),
           _row("zero", rejected_fraction=0.01)]           # up from 0
    found = B.compare_with_baseline(now, base, tolerance=0.10)
    kinds = [(f.name, f.kind, f.metric) for f in found]
    assert kinds == [("a", "worse", "rms_h_m"), ("b", "missing", "rms_h_m"), ("c", "status", None),
                     ("new", "new", None), ("zero", "worse", "rejected_fraction"),
                     ("gone", "absent", None)]
    assert [f.regression for f in found] == [True, True, True, False, True, False]
    assert found[0].change == pytest.approx(0.2, abs=1e-12)
    assert "rms_h_m 0.1 -> 0.12 (+20.0 %, tolerance 10 %)" in found[0].describe()
    assert "up from 0" in found[4].describe()
    json.dumps([f.as_dict() for f in found])


def test_baseline_per_metric_tolerance_and_improvement():
    base = [_row("a", max_sigma_h_m=1.0, rms_h_m=0.10)]
    now = [_row("a", max_sigma_h_m=1.3, rms_h_m=0.01)]       # sigma +30 %, RMS better
    assert [f.metric for f in B.compare_with_baseline(now, base)] == ["max_sigma_h_m"]
    assert B.compare_with_baseline(now, base, per_metric={"max_sigma_h_m": 0.5}) == []


@pytest.mark.parametrize("values,expected", [
    ((), (0.10, {})),
    (("5%",), (0.05, {})),
    (("0.2",), (0.2, {})),
    (("rms_h_m=1 %", "0"), (0.0, {"rms_h_m": 0.01})),
])
def test_parse_tolerances(values, expected):
    default, per = B.parse_tolerances(values)
    assert default == pytest.approx(expected[0], abs=1e-15)
    assert per == pytest.approx(expected[1], abs=1e-15)


def test_parse_tolerances_errors():
    with pytest.raises(ConfigError, match="unknown metric 'rms_hm'") as exc:
        B.parse_tolerances(["rms_hm=5%"])
    assert "rms_h_m" in str(exc.value)
    with pytest.raises(ConfigError):
        B.parse_tolerances(["-5%"])
    with pytest.raises(ConfigError):
        B.parse_tolerances(["lots"])


def test_progress_line_counts_and_throughput():
    now = [0.0]
    p = B.Progress(10, reused=2, clock=lambda: now[0])
    p.add("ok")
    p.add("failed")
    now[0] = 30.0
    assert (p.done, p.remaining, p.failed) == (4, 6, 1)
    assert p.logs_per_min == pytest.approx(4.0, abs=1e-12)
    assert p.line() == ("batch: 4/10 done (2 reused), 1 failed, 6 remaining, 4.0 logs/min, "
                        "about 90 s left")


# ------------------------------------------------------------------------------------- sources

def _folder_log(root: Path, name: str, truth: bool = True) -> Path:
    d = root / name
    d.mkdir(parents=True)
    (d / "imu.csv").write_text("time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n")
    (d / "gnss.csv").write_text("time,lat,lon,height\n")
    if truth:
        (d / "truth.csv").write_text("time\n")
    return d


def test_folder_of_logs_and_single_folder(tmp_path):
    logs = tmp_path / "logs"
    _folder_log(logs, "b")
    _folder_log(logs, "a", truth=False)
    (logs / "notes").mkdir()                      # no imu.csv: ignored
    specs = M.expand_sources([str(logs)])
    assert [s.name for s in specs] == ["a", "b"]
    b = specs[1]
    assert b.overrides == {"imu.file": str((logs / "b" / "imu.csv").absolute()),
                           "gnss.file": str((logs / "b" / "gnss.csv").absolute())}
    assert b.reference == str((logs / "b" / "truth.csv").absolute())
    assert specs[0].reference is None
    assert [s.name for s in M.expand_sources([str(logs / "a")])] == ["a"]


def test_glob_config_and_csv_sources(tmp_path):
    logs = tmp_path / "logs"
    for n in ("x", "y"):
        _folder_log(logs, n)
    cfg = tmp_path / "drive 1.yaml"
    cfg.write_text("imu: {file: logs/x/imu.csv}\n")
    raw = tmp_path / "raw-2.csv"
    raw.write_text("t,gx\n")
    base = tmp_path / "base.yaml"
    base.write_text("imu: {grade: tactical}\n")
    specs = M.expand_sources([str(logs / "*" / "imu.csv"), str(cfg), str(raw)], base_config=str(base))
    assert [s.name for s in specs] == ["x", "y", "drive_1", "raw-2"]
    assert specs[2].configs == (str(base.absolute()), str(cfg.absolute()))
    assert specs[3].overrides == {"imu.file": str(raw.absolute())}
    assert all(s.configs[0] == str(base.absolute()) for s in specs)


def test_source_errors(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        M.expand_sources([str(tmp_path / "missing.csv")])
    with pytest.raises(ConfigError, match="no file matches"):
        M.expand_sources([str(tmp_path / "*.csv")])
    with pytest.raises(ConfigError, match="no logs found"):
        M.expand_sources([str(tmp_path)])
    (tmp_path / "a").mkdir()
    _folder_log(tmp_path / "a", "same")
    _folder_log(tmp_path / "b", "same")
    with pytest.raises(ConfigError, match="two logs are named 'same'"):
        M.expand_sources([str(tmp_path / "a"), str(tmp_path / "b")])


def test_outroot_is_never_a_source(tmp_path):
    _folder_log(tmp_path, "log1")
    out = tmp_path / "out"
    _folder_log(out, "log1-copy")  # an earlier output folder with an imu.csv in it
    names = [s.name for s in M.expand_sources([str(tmp_path)], outroot=out)]
    assert names == ["log1"]


def test_yaml_manifest(tmp_path):
    _folder_log(tmp_path / "logs", "c")
    (tmp_path / "fleet.yaml").write_text("imu: {grade: tactical}\n")
    (tmp_path / "own.yaml").write_text("imu: {file: logs/c/imu.csv}\n")
    man = tmp_path / "m.yaml"
    man.write_text(
        "config: fleet.yaml\n"
        "logs:\n"
        "  - name: car-01\n"
        "    imu: logs/c/imu.csv\n"
        "    reference: logs/c/truth.csv\n"
        "    set: {gnss.lever_arm: [0.5, -0.3, -1.2], imu: {grade: consumer}, mag.file: m.csv}\n"
        "  - config: own.yaml\n"
        "  - logs/c\n")
    a, b, c = M.expand_sources([str(man)])
    fleet, own = str((tmp_path / "fleet.yaml").absolute()), str((tmp_path / "own.yaml").absolute())
    assert a.name == "car-01" and a.configs == (fleet,)
    assert a.overrides == {"gnss.lever_arm": [0.5, -0.3, -1.2], "imu.grade": "consumer",
                           "mag.file": str((tmp_path / "m.csv").absolute()),
                           "imu.file": str((tmp_path / "logs/c/imu.csv").absolute())}
    assert a.reference == str((tmp_path / "logs/c/truth.csv").absolute())
    assert a.origin == f"{man}:3" and a.overrides_origin == a.origin
    assert b.name == "own" and b.configs == (fleet, own)
    assert c.name == "c" and c.configs == (fleet,)


def test_csv_manifest_cells_are_yaml_scalars(tmp_path):
    man = tmp_path / "fleet.csv"
    man.write_text("# fleet\nname,imu,gnss,imu.grade,gnss.lever_arm,zupt.enabled,filter.gate\n"
                   "d1,a/imu.csv,a/gnss.csv,tactical,\"0.5,-0.3,-1.2\",true,\n"
                   "d2,b/imu.csv,,consumer,,false,0.999\n")
    d1, d2 = M.expand_sources([str(man)])
    assert d1.overrides == {"imu.grade": "tactical", "gnss.lever_arm": "0.5,-0.3,-1.2",
                            "zupt.enabled": True,
                            "imu.file": str((tmp_path / "a/imu.csv").absolute()),
                            "gnss.file": str((tmp_path / "a/gnss.csv").absolute())}
    assert d2.overrides["zupt.enabled"] is False and d2.overrides["filter.gate"] == 0.999
    assert "gnss.file" not in d2.overrides
    assert d2.origin == f"{man}:4"


@pytest.mark.parametrize("name", ["../escape", "/abs/olute", "a/b", ".hidden", "..", "summary.csv",
                                  "sp ace", ""])
def test_manifest_names_never_leave_outroot(tmp_path, name):
    man = tmp_path / "m.yaml"
    man.write_text(f"logs:\n  - {{name: {json.dumps(name)}, imu: x.csv}}\n")
    with pytest.raises(ConfigError) as exc:
        M.expand_sources([str(man)])
    assert str(man) in str(exc.value) and ":2:" in str(exc.value)


@pytest.mark.parametrize("text,fragment", [
    ("logs:\n  - {name: a, imu: x.csv, refrence: t.csv}\n", "unknown manifest key 'refrence'"),
    ("logs:\n  - {name: a, imu: x.csv, set: {gnss.lever_amr: 1}}\n", "did you mean 'gnss.lever_arm'"),
    ("logs:\n  - {name: a}\n", "needs an 'imu' file or a 'config'"),
    ("logs:\n  - {name: a, imu: '-'}\n", "standard input"),
    ("logs: x\n", "'logs' must be a list"),
    ("logs: []\nextra: 1\n", "unknown manifest key 'extra'"),
    ("logs:\n  - &a {name: a, imu: x.csv}\n  - *a\n", "aliases are not allowed"),
    ("logs:\n  - !!python/object:os.system {name: a}\n", "could not determine a constructor"),
])
def test_manifest_errors_name_the_file_and_line(tmp_path, text, fragment):
    man = tmp_path / "m.yaml"
    man.write_text(text)
    with pytest.raises(ConfigError) as exc:
        M.expand_sources([str(man)])
    assert fragment in str(exc.value) and str(man) in str(exc.value)


def test_csv_manifest_unknown_column(tmp_path):
    man = tmp_path / "m.csv"
    man.write_text("name,imu,imu.grde\na,x.csv,tactical\n")
    with pytest.raises(ConfigError, match="did you mean 'imu.grade'"):
        M.expand_sources([str(man)])


def test_derived_names_are_safe(tmp_path):
    assert M.derived_name(tmp_path / "run 3.yaml") == "run_3"
    assert M.derived_name(tmp_path / ".x.csv") == "x"
    assert M.derived_name(tmp_path / "summary.csv.yaml") == "summary.csv_"
    assert M.derived_name(tmp_path / "d7" / "imu.csv.gz") == "d7"
    for n in ("run_3", "x", "summary.csv_", "d7"):
        assert M.check_log_name(n, "test") == n


# ------------------------------------------------------------------------ config layers, checksums

def test_config_layers_lowest_first_with_paths_per_file(tmp_path):
    (tmp_path / "fleet").mkdir()
    base = tmp_path / "fleet" / "base.yaml"
    base.write_text("imu: {grade: tactical, file: imu.csv}\ngnss: {lever_arm: [1, 2, 3]}\n")
    own = tmp_path / "own.yaml"
    own.write_text("imu: {grade: consumer}\ngnss: {file: g.csv}\n")
    spec = B.LogSpec("a", "test", configs=(str(base), str(own)), overrides={"gnss.lever_arm": [0, 0, 1]})
    data, files = M.config_data(spec)
    assert data == {"imu": {"grade": "consumer", "file": str((tmp_path / "fleet" / "imu.csv").absolute())},
                    "gnss": {"lever_arm": [0, 0, 1], "file": str((tmp_path / "g.csv").absolute())}}
    assert [p for p, _ in files] == [str(own), str(base)]


def test_fingerprint_follows_inputs_and_config(tmp_path):
    imu = tmp_path / "imu.csv"
    imu.write_text("time\n1\n")
    cfg = tmp_path / "c.yaml"
    cfg.write_text("imu: {file: imu.csv, grade: tactical}\n")
    spec = B.LogSpec("a", "t", configs=(str(cfg),))
    fp = M.fingerprint(spec, plots=True)
    assert fp["inputs"] == {"imu": M.sha256_file(imu)}
    assert M.fingerprint(spec, plots=True) == fp
    assert M.fingerprint(spec, plots=False) != fp
    imu.write_text("time\n2\n")
    assert M.fingerprint(spec, plots=True)["inputs"] != fp["inputs"]
    cfg.write_text("imu: {file: imu.csv, grade: consumer}\n")
    assert M.fingerprint(spec, plots=True)["config_sha256"] != fp["config_sha256"]
    cfg.write_text("imu: [unclosed\n")                 # never raises
    broken = M.fingerprint(spec, plots=True)
    assert broken["config_sha256"].startswith("files:")


# ---------------------------------------------------------------------------------- log folders

def test_log_folder_swaps_whole_folders(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    f1 = F.LogFolder(out, "a")
    (f1.open() / "trajectory.csv").write_text("one")
    assert not (out / "a").exists()
    f1.commit()
    f2 = F.LogFolder(out, "a")
    (f2.open() / "other.csv").write_text("two")
    f2.commit()
    assert sorted(p.name for p in (out / "a").iterdir()) == ["other.csv"]
    assert sorted(p.name for p in out.iterdir()) == ["a"]
    f3 = F.LogFolder(out, "a")
    (f3.open() / "x").write_text("3")
    f3.abort()
    assert sorted(p.name for p in out.iterdir()) == ["a"]


def test_log_folder_refuses_symlinks(tmp_path):
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    out.mkdir()
    elsewhere.mkdir()
    os.symlink(elsewhere, out / "a")
    with pytest.raises(InsprocError, match="symbolic link"):
        F.LogFolder(out, "a").open()
    assert list(elsewhere.iterdir()) == []
    assert F.read_record(out, "a") is None


def test_recover_after_an_interrupt(tmp_path):
    out = tmp_path / "out"
    (out / ".a.1234abcd.old").mkdir(parents=True)        # stopped between the two renames
    (out / ".a.1234abcd.old" / "trajectory.csv").write_text("kept")
    (out / ".b.99999999.staging").mkdir()                 # a log in flight
    (out / "c").mkdir()
    (out / ".c.00000000.old").mkdir()                     # c was committed: the old one goes
    F.recover(out)
    assert sorted(p.name for p in out.iterdir()) == ["a", "c"]
    assert (out / "a" / "trajectory.csv").read_text() == "kept"


def test_outputs_complete_checks_sizes(tmp_path):
    d = tmp_path / "a"
    d.mkdir()
    (d / "trajectory.csv").write_text("12345")
    (d / "figures").mkdir()
    (d / "figures" / "track.png").write_bytes(b"png")
    (d / "batch.json").write_text("{}")
    (d / ".scratch").write_text("x")
    record = {"outputs": F.output_sizes(d)}
    assert record["outputs"] == {"figures/track.png": 3, "trajectory.csv": 5}
    assert F.outputs_complete(tmp_path, "a", record)
    (d / "trajectory.csv").write_text("123")
    assert not F.outputs_complete(tmp_path, "a", record)
    assert not F.outputs_complete(tmp_path, "a", {"outputs": {"../x": 1}})
    assert not F.outputs_complete(tmp_path, "a", {"outputs": {"/etc/passwd": 1}})
    assert not F.outputs_complete(tmp_path, "a", {})


def test_summary_files_and_baseline_reading(tmp_path):
    rows = [{"name": "a", "status": "ok", "wall_s": 1.25, "error": None},
            {"name": "b", "status": "failed", "error": "imu.csv:3: bad, really"}]
    csv_path, json_path = F.write_summary(tmp_path, ("name", "status", "error", "wall_s"), rows,
                                          {"logs": rows, "x": float("nan")})
    assert csv_path.read_text() == ('name,status,error,wall_s\na,ok,,1.25\n'
                                    'b,failed,"imu.csv:3: bad, really",\n')
    doc = F.read_summary(tmp_path)
    assert doc["logs"] == rows and doc["x"] is None
    assert not [p for p in tmp_path.iterdir() if ".tmp-" in p.name]
    with pytest.raises(ConfigError, match="no summary.json"):
        F.read_summary(tmp_path / "nothing")
    (tmp_path / "summary.json").write_text("[1]")
    with pytest.raises(ConfigError, match="not the summary"):
        F.read_summary(tmp_path)


def test_one_batch_at_a_time(tmp_path):
    with F.BatchLock(tmp_path):
        with pytest.raises(ConfigError, match="another insproc batch"):
            with F.BatchLock(tmp_path):
                pass
    with F.BatchLock(tmp_path):
        pass


# ------------------------------------------------------------------------------- process engine

def square_or_die(job):
    """A job for the engine: dies (as a segfault would) on 13, else the square and the worker's
    thread settings."""
    if job == 13:
        os._exit(3)
    return {"value": job * job, "threads": os.environ.get("OPENBLAS_NUM_THREADS")}


def test_process_engine_isolates_a_worker_that_dies():
    results, failures = {}, {}
    B.execute(square_or_die, [1, 2, 13, 4, 5], workers=2,
              on_result=lambda j, v: results.__setitem__(j, v),
              on_failure=lambda j, m: failures.__setitem__(j, m))
    assert {j: v["value"] for j, v in results.items()} == {1: 1, 2: 4, 4: 16, 5: 25}
    assert {v["threads"] for v in results.values()} == {"1"}
    assert list(failures) == [13] and "worker process died" in failures[13]


def test_no_jobs_no_engine():
    B.execute(square_or_die, [], workers=2, scheduler="tcp://192.0.2.1:1",
              on_result=None, on_failure=None)


def test_a_fifo_as_a_manifest_or_an_input_never_blocks(tmp_path):
    """A named pipe is never opened to look at it: not a manifest, no checksum."""
    import os

    from insproc.io.manifest import _file_sha, _is_csv_manifest

    fifo = tmp_path / "m.csv"
    os.mkfifo(fifo)
    assert _is_csv_manifest(fifo) is False          # would block on open
    assert _file_sha(str(fifo)) is None
