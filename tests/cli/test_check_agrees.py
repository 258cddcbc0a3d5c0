"""`insproc check` and `insproc run` give the same class of verdict on the same inputs: exit 2
(refused, one line naming the file and the key that fixes it) where the run refuses, 1 where
the run flags, 0 where it finishes without findings (insproc.integrity.physical, one module
for both; check reads through the run's readers, RTKLIB .pos included)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl
import pytest
from click.testing import CliRunner

from insproc.cli.main import cli
from insproc.units import G0
from tests.conftest import REPO, SHARED_DATA

SCENARIO = """
name: check-agrees
seed: 5
start: {time: 0 s, position: [45, 7, 250], heading: 0 deg}
platform: car
imu: {rate: 100 Hz, kind: rate, grade: tactical}
gnss: {rate: 1 Hz, sigma: 0.5 m, velocity_sigma: 0.05 m/s}
segments:
  - stationary: {duration: 10 s}
  - accelerate: {speed: 10 m/s, acceleration: 1 m/s^2}
  - turn: {angle: 90 deg, rate: 10 deg/s}
  - cruise: {duration: 20 s}
"""


@pytest.fixture(scope="module")
def sim(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("agrees")
    (root / "scenario.yaml").write_text(SCENARIO)
    res = CliRunner().invoke(cli, ["simulate", str(root / "scenario.yaml"), "-o",
                                   str(root / "sim"), "--quiet"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return root / "sim"


def _imu(sim: Path, path: Path, edit) -> Path:
    df = edit(pl.read_csv(sim / "imu.csv"))
    df.write_csv(path)
    return path


def _gnss(sim: Path, path: Path, edit) -> Path:
    edit(pl.read_csv(sim / "gnss.csv")).write_csv(path)
    return path


ACCEL = ["accel_x", "accel_y", "accel_z"]
GYRO = ["gyro_x", "gyro_y", "gyro_z"]


def _mcap_without_imu(sim: Path, path: Path) -> Path:
    from tests.mcap_helpers import navsat_msg, write_log

    gnss = pl.read_csv(sim / "gnss.csv")
    t0 = 1_700_000_000.0
    fixes = [(t0 + t, navsat_msg(t0 + t, lat, lon, h, cov_type=2))
             for t, lat, lon, h in gnss.select("time", "lat", "lon", "height").iter_rows()]
    return write_log(path, {"/imu/data": ("sensor_msgs/msg/Imu", []),
                            "/fix": ("sensor_msgs/msg/NavSatFix", fixes)})


def _nmea(sim: Path, tmp: Path) -> tuple[Path, Path]:
    """The simulated drive with its fixes as NMEA GGA + RMC sentences on 2025-07-08 from
    19:34:00 UTC, and the IMU log on GPS time (seconds of week: 243258 s at the start)."""
    def sentence(body: str) -> str:
        c = 0
        for ch in body:
            c ^= ord(ch)
        return f"${body}*{c:02X}"

    def dm(value: float, width: int) -> str:
        deg = int(abs(value))
        return f"{deg:0{width}d}{(abs(value) - deg) * 60:07.4f}"

    lines = []
    for t, lat, lon, h, vn, ve in pl.read_csv(sim / "gnss.csv").select(
            "time", "lat", "lon", "height", "vel_n", "vel_e").iter_rows():
        hms = f"19{34 + int(t) // 60:02d}{int(t) % 60:02d}.00"
        fix = f"{dm(lat, 2)},N,{dm(lon, 3)},E"
        knots, course = np.hypot(vn, ve) * 3600 / 1852, np.degrees(np.arctan2(ve, vn)) % 360
        lines.append(sentence(f"GPRMC,{hms},A,{fix},{knots:.3f},{course:.2f},080725,,,A"))
        lines.append(sentence(f"GNGGA,{hms},{fix},4,20,0.7,{h:.3f},M,0.0,M,1.0,0000"))
    (tmp / "gnss.nmea").write_text("\n".join(lines) + "\n")
    imu = _imu(sim, tmp / "imu.csv", lambda f: f.with_columns(pl.col("time") + 243258.0))
    return imu, tmp / "gnss.nmea"


#: case -> (inputs maker (sim, tmp) -> (imu, gnss), expected exit status, stderr fragments);
#: expected None: the run's (not a refusal), whatever it is
CASES = {
    "clean": (lambda s, d: (s / "imu.csv", s / "gnss.csv"), 0, []),
    "accel-in-g": (lambda s, d: (_imu(s, d / "imu.csv", lambda f: f.with_columns(
        [pl.col(c) / G0 for c in ACCEL])), s / "gnss.csv"), 2,
        ["imu.csv: the median specific force is 1 m/s^2", "units: {accel: g}"]),
    "gyro-in-deg-per-s": (lambda s, d: (_imu(s, d / "imu.csv", lambda f: f.with_columns(
        [pl.col(c) * (180.0 / np.pi) for c in GYRO])), s / "gnss.csv"), 2,
        ["imu.csv: at rest the gyros read", "deg/s read as rad/s", "units: {gyro: deg/s}"]),
    "time-in-ns": (lambda s, d: (_imu(s, d / "imu.csv", lambda f: f.with_columns(
        (pl.col("time") * 1e9 + 1.7e18).round().cast(pl.Int64))), s / "gnss.csv"), 2,
        ["imu.csv: the IMU samples are 1e+07 s apart", "units: {time: ns}"]),
    "time-in-ms": (lambda s, d: (_imu(s, d / "imu.csv", lambda f: f.with_columns(
        pl.col("time") * 1e3)), s / "gnss.csv"), 2,
        ["imu.csv: the IMU samples are 10 s apart", "units: {time: ms}"]),
    "imu-1-hz": (lambda s, d: (_imu(s, d / "imu.csv", lambda f: f.gather_every(100)),
                               s / "gnss.csv"), 1, ["the IMU samples at 1 Hz, below the 20 Hz"]),
    "imu-one-row": (lambda s, d: (_imu(s, d / "imu.csv", lambda f: f.head(1)), s / "gnss.csv"),
                    2, ["imu.csv: fewer than two IMU samples"]),
    "imu-all-zero": (lambda s, d: (_imu(s, d / "imu.csv", lambda f: f.with_columns(
        [pl.lit(0.0).alias(c) for c in GYRO + ACCEL])), s / "gnss.csv"), 2,
        ["imu.csv: the median specific force is 0 m/s^2", "reads zero"]),
    "gnss-negative-sigmas": (lambda s, d: (s / "imu.csv", _gnss(s, d / "gnss.csv", lambda f:
        f.with_columns(pl.when(pl.col("time") >= 5.0).then(-0.5).otherwise(pl.col("sigma_n"))
                       .alias("sigma_n")))), 2,
        ["gnss.csv:7: a GNSS position sigma of -0.5 at t=5.000 s", "46 epochs"]),
    "gnss-not-overlapping": (lambda s, d: (s / "imu.csv", _gnss(s, d / "gnss.csv", lambda f:
        f.with_columns(pl.col("time") + 1000.0))), 2,
        [("gnss.csv: the GNSS log (1000.000 .. 1050.000 s) does not overlap the IMU log "
          "(0.000 .. 50.000 s)")]),
    "gnss-sigma-1e300": (lambda s, d: (s / "imu.csv", _gnss(s, d / "gnss.csv", lambda f:
        f.with_columns(pl.when(pl.col("time") == 20.0).then(1e300).otherwise(pl.col("sigma_e"))
                       .alias("sigma_e")))), 2,
        ["gnss.csv:22: a GNSS position sigma of 1e+300 at t=20.000 s"]),
    "gnss-nmea": (_nmea, None, []),
    "mcap-without-imu-messages": (lambda s, d: (_mcap_without_imu(s, d / "log.mcap"), None), 2,
                                  ["log.mcap: the log has no IMU messages", "imu.topic"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_check_and_run_agree(sim, tmp_path, case):
    make, expected, fragments = CASES[case]
    imu, gnss = make(sim, tmp_path)
    inputs = ["--imu", str(imu)] + ([] if gnss is None else ["--gnss", str(gnss)]) + \
        ["--imu-grade", "tactical"]
    runner = CliRunner()
    ran = runner.invoke(cli, ["run", *inputs, "-o", str(tmp_path / "out"), "--no-plots",
                              "--quiet"])
    checked = runner.invoke(cli, ["check", *inputs])
    if expected is None:
        assert ran.exit_code in (0, 1), ran.output
        expected = ran.exit_code
    for name, res in (("run", ran), ("check", checked)):
        assert res.exception is None or isinstance(res.exception, SystemExit), \
            (name, res.exception)
        assert res.exit_code == expected, (name, res.output)
        if expected == 2:
            lines = res.stderr.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("insproc: error: "), (name, lines)
        for fragment in fragments:
            assert fragment in res.stderr, (name, fragment, res.stderr)
    if expected == 2:
        assert not (tmp_path / "out").exists()
    else:
        assert (tmp_path / "out" / "run.json").exists()


DRIVE = SHARED_DATA / "drive-0708"


@pytest.mark.skipif(not (DRIVE / "gnss_1934_sf.pos").exists(), reason="real drive not present")
def test_check_reads_the_drive_as_run_does(cli_runner):
    """The whole drive's config (consumer IMU in g, deg/s and ms; RTKLIB .pos) reads and passes
    the physical checks; the finding is the run's: the logger's stale records left out."""
    res = cli_runner.invoke(cli, ["check", str(REPO / "configs" / "examples" / "drive-0708.yaml")])
    assert res.exit_code == 1, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "imu_1934.csv:17: 1138 stale records" in lines[0], lines
    assert "gnss: " in res.stdout and "gnss_1934_sf.pos" in res.stdout
