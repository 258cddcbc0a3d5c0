"""Time stamps that are not monotonic, through `insproc run` (insproc.integrity.timebase and
the segments of insproc.pipeline.run).

One simulated drive (a car, tactical IMU at 100 Hz, 10 Hz GNSS with velocities; 20 s at rest,
then 14 turns of 30-90 deg: enough motion for the clock offset after a break) is run clean
and with its stamps edited as a logger would break them.  A repaired log must give the clean
log's trajectory (within 1 mm); a break the run cannot bridge gives segments, each
re-aligned; every repair is said on stderr; the exit status is 1 exactly when data were
left out."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from insproc.cli.main import cli

ANGLES = (45, -70, 30, -90, 60, -40, 80, -50, 35, -65, 90, -30, 55, -85)
CRUISE = (2, 5, 3, 7, 4, 2, 6, 3, 5, 2, 4, 6, 3, 5)
SCENARIO = """\
name: time-breaks
seed: 11
start: {time: 1000 s, position: [48.1, 11.6, 520], heading: 20 deg, speed: 0 m/s}
platform: car
imu: {rate: 100 Hz, kind: rate, grade: tactical}
gnss: {rate: 10 Hz, sigma: [0.05, 0.05, 0.1], velocity_sigma: 0.02 m/s}
segments:
  - stationary: {duration: 20 s}
  - accelerate: {speed: 10 m/s, acceleration: 1 m/s^2}
""" + "".join(f"  - turn: {{angle: {a} deg, rate: 15 deg/s}}\n  - cruise: {{duration: {c} s}}\n"
              for a, c in zip(ANGLES, CRUISE))
#: the record (0-based, after the header) where the breaks are put: t = 1030 s, driving
BREAK = 3000
U32_US = 2**32 * 1e-6        # 4294.967296 s
U16_MS = 2**16 * 1e-3        # 65.536 s


def invoke(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    root = tmp_path_factory.mktemp("time_breaks")
    (root / "s.yaml").write_text(SCENARIO)
    r = invoke("simulate", root / "s.yaml", "-o", root / "sim", "--quiet")
    assert r.exit_code == 0, r.output
    return root


def _table(path: Path) -> tuple[str, np.ndarray]:
    lines = path.read_text().splitlines()
    return lines[0], np.array([[float(c) for c in ln.split(",")] for ln in lines[1:]])


def _write(path: Path, header: str, rows: np.ndarray, time: np.ndarray | None = None,
           time_text: list[str] | None = None) -> Path:
    cells = [[repr(float(v)) for v in r] for r in rows]
    for k, row in enumerate(cells):
        if time_text is not None:
            row[0] = time_text[k]
        elif time is not None:
            row[0] = repr(float(time[k]))
    path.write_text(header + "\n" + "\n".join(",".join(r) for r in cells) + "\n")
    return path


def run(sim: Path, name: str, imu: Path, gnss: Path | None, *extra) -> tuple:
    out = sim / f"out_{name}"
    args = ["run", "--imu", imu, "-o", out, "--imu-grade", "tactical", "--no-plots", "--quiet",
            "--overwrite"]
    if gnss is not None:
        args += ["--gnss", gnss]
    r = invoke(*args, *extra)
    traj = _table(out / "trajectory.csv")[1] if (out / "trajectory.csv").exists() else None
    return r, traj, out


def warnings(r) -> list[str]:
    return [ln for ln in r.stderr.splitlines() if ln.startswith("insproc: ")]


@pytest.fixture(scope="module")
def clean(sim):
    r, traj, _ = run(sim, "clean", sim / "sim" / "imu.csv", sim / "sim" / "gnss.csv")
    assert r.exit_code == 0, r.stderr
    return traj


def _metres(a: np.ndarray, b: np.ndarray) -> float:
    """Largest horizontal and vertical difference of two trajectories' positions [m]."""
    d_lat = np.radians(a[:, 1] - b[:, 1]) * 6.37e6
    d_lon = np.radians(a[:, 2] - b[:, 2]) * 6.37e6 * np.cos(np.radians(a[:, 1]))
    return float(np.max(np.abs(np.column_stack([d_lat, d_lon, a[:, 3] - b[:, 3]]))))


def _same_trajectory(traj, clean, time_offset: float = 0.0) -> float:
    assert traj.shape == clean.shape
    assert np.max(np.abs(traj[:, 0] + time_offset - clean[:, 0])) < 1e-6
    return _metres(traj, clean)


def test_a_u32_microsecond_wrap_is_unwrapped(sim, clean):
    """IMU and GNSS stamped by one u32 us counter that wraps at 4294.967296 s, 45 s in."""
    shift = U32_US - 1045.0
    files = {}
    for name in ("imu", "gnss"):
        header, rows = _table(sim / "sim" / f"{name}.csv")
        files[name] = _write(sim / f"u32_{name}.csv", header, rows,
                             time=np.mod(rows[:, 0] + shift, U32_US))
    r, traj, out = run(sim, "u32", files["imu"], files["gnss"])
    assert r.exit_code == 1, r.stderr
    said = warnings(r)
    assert sum("tick counter's wrap" in w for w in said) == 2, said     # IMU and GNSS
    assert _same_trajectory(traj, clean, -shift) < 1e-3
    events = json.loads((out / "integrity.json").read_text())["input"]["events"]
    wraps = [e for e in events if e["type"] == "time_wrap"]
    assert {e["action"] for e in wraps} == {"unwrapped"} and len(wraps) == 2


def test_a_u16_millisecond_wrap_is_unwrapped(sim, clean):
    """Stamps of a u16 ms counter: the 156 s log wraps twice (every 65.536 s)."""
    files = {}
    for name in ("imu", "gnss"):
        header, rows = _table(sim / "sim" / f"{name}.csv")
        ms = np.round(rows[:, 0] * 1000.0).astype(np.int64) % 2**16
        files[name] = _write(sim / f"u16_{name}.csv", header, rows,
                             time_text=[f"{m / 1000:.3f}" for m in ms])
    r, traj, _ = run(sim, "u16", files["imu"], files["gnss"])
    assert r.exit_code == 1, r.stderr
    wraps = int(np.round(clean[-1, 0] * 1000)) // 2**16 - int(np.round(clean[0, 0] * 1000)) // 2**16
    assert wraps >= 2
    assert sum("tick counter's wrap" in w for w in warnings(r)) == 2 * wraps
    offset = clean[0, 0] - traj[0, 0]
    assert offset / U16_MS == pytest.approx(round(offset / U16_MS), abs=1e-9)
    assert _same_trajectory(traj, clean, offset) < 1e-3


def test_a_logger_reset_of_every_sensor_continues_both(sim, clean):
    """IMU and GNSS step back by 500 s at the same moment (the logger restarted)."""
    files = {}
    for name in ("imu", "gnss"):
        header, rows = _table(sim / "sim" / f"{name}.csv")
        t = rows[:, 0].copy()
        t[t >= 1030.0 - 1e-9] -= 500.0
        files[name] = _write(sim / f"reset_{name}.csv", header, rows, time=t)
    r, traj, out = run(sim, "reset_all", files["imu"], files["gnss"])
    assert r.exit_code == 1, r.stderr
    said = warnings(r)
    assert len(said) == 1 and "a logger reset" in said[0], said
    assert _same_trajectory(traj, clean) < 1e-3


def test_an_imu_reset_with_gnss_on_its_own_clock_is_shifted_by_the_motion(sim, clean):
    """The IMU alone steps back 800 s and loses 0.25 s of records: continued by its interval
    it would be 0.25 s early; the motion against the GNSS finds the rest (within 10 ms)."""
    header, rows = _table(sim / "sim" / "imu.csv")
    lost = 25
    keep = np.r_[np.arange(BREAK), np.arange(BREAK + lost, len(rows))]
    t = rows[:, 0].copy()
    t[BREAK:] -= 800.0
    imu = _write(sim / "imu_only_reset.csv", header, rows[keep], time=t[keep])
    r, traj, _ = run(sim, "imu_only", imu, sim / "sim" / "gnss.csv")
    assert r.exit_code == 1, r.stderr
    said = [w for w in warnings(r) if "clock reset" in w]
    assert len(said) == 1, warnings(r)
    # the output epochs are the IMU's: after the break, their times against the truth's
    after = traj[:, 0] > 1030.0
    true_time = clean[keep][:, 0]
    error = traj[after, 0] - true_time[after[: len(true_time)]] if len(traj) == len(true_time) \
        else None
    assert error is not None
    assert np.max(np.abs(error)) < 0.010, (error.min(), error.max())


def test_the_800_s_step_back_with_gnss_keeps_the_whole_log(sim, clean):
    """The defect of an IMU log stepping back 800 s: never most of the log dropped."""
    header, rows = _table(sim / "sim" / "imu.csv")
    t = rows[:, 0].copy()
    t[BREAK:] -= 800.0
    imu = _write(sim / "back800.csv", header, rows, time=t)
    r, traj, out = run(sim, "back800", imu, sim / "sim" / "gnss.csv")
    assert r.exit_code == 1, r.stderr
    assert any("clock reset" in w for w in warnings(r))
    assert _same_trajectory(traj, clean) < 1e-3
    run_json = json.loads((out / "run.json").read_text())
    assert run_json["stats"]["imu_samples"] == len(rows)


def test_the_800_s_step_back_without_gnss_is_a_segment_said_and_exit_1(sim, clean):
    """Without GNSS nothing relates the clocks: a new segment, which cannot be aligned
    without GNSS: left out, said, exit 1."""
    header, rows = _table(sim / "sim" / "imu.csv")
    t = rows[:, 0].copy()
    t[BREAK:] -= 800.0
    imu = _write(sim / "back800_alone.csv", header, rows, time=t)
    truth = _table(sim / "sim" / "truth.csv")
    names = truth[0].split(",")
    first = dict(zip(names, truth[1][0]))
    r, traj, out = run(sim, "back800_alone", imu, None,
                       "--init-pos", f"{first['lat']},{first['lon']},{first['height']}",
                       "--init-att", f"{first['roll']},{first['pitch']},{first['yaw']}",
                       "--init-vel", "0,0,0")
    assert r.exit_code == 1, r.stderr
    said = warnings(r)
    assert any("cannot be related" in w for w in said), said
    assert any("segment 2 of 2" in w and "left out" in w for w in said), said
    assert traj[-1, 0] < 1030.0 and len(traj) == BREAK
    assert json.loads((out / "integrity.json").read_text())["segments"] == {
        "count": 2, "processed": 1, "left_out": 1}


def test_a_3_h_gap_gives_two_segments_each_aligned(sim, clean):
    files = {}
    for name in ("imu", "gnss"):
        header, rows = _table(sim / "sim" / f"{name}.csv")
        t = rows[:, 0].copy()
        t[t >= 1030.0 - 1e-9] += 3 * 3600.0
        files[name] = _write(sim / f"gap_{name}.csv", header, rows, time=t)
    r, traj, out = run(sim, "gap3h", files["imu"], files["gnss"])
    assert r.exit_code == 1, r.stderr
    said = warnings(r)
    assert any("2 segments" in w for w in said), said
    info = json.loads((out / "run.json").read_text())
    assert info["stats"]["segments"] == {"count": 2, "processed": 2, "left_out": 0}
    seg = info["info"]["segments"]
    assert seg[1]["start"] >= 1030.0 + 3 * 3600.0
    assert all("alignment" in s["initial_state"]["attitude"] for s in seg)
    # the second segment, re-aligned while driving, against the truth (shifted by the gap)
    second = traj[traj[:, 0] > 1030.0 + 3 * 3600.0]
    ref = clean[np.isin(np.round(clean[:, 0] * 100), np.round((second[:, 0] - 10800.0) * 100))]
    assert len(ref) == len(second) > 5000
    assert _metres(second, ref) < 1.0


def test_a_1e300_time_stamp_is_left_out_exit_1(sim, clean):
    header, rows = _table(sim / "sim" / "imu.csv")
    text = [repr(float(v)) for v in rows[:, 0]]
    text[-1] = "1e300"
    imu = _write(sim / "last_1e300.csv", header, rows, time_text=text)
    r, traj, _ = run(sim, "e300", imu, sim / "sim" / "gnss.csv")
    assert r.exit_code == 1, r.stderr
    said = warnings(r)
    assert len(said) == 1 and "time_outlier" in said[0], said
    # the reference: the log without its last record (the smoother starts from the end)
    shorter = _write(sim / "shorter.csv", header, rows[:-1])
    r, reference, _ = run(sim, "shorter", shorter, sim / "sim" / "gnss.csv")
    assert r.exit_code == 0, r.stderr
    assert _same_trajectory(traj, reference) < 1e-3
