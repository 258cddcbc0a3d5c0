"""insproc inspect on simulated car logs written in twelve foreign layouts, and on the real
drive in ../shared/data/drive-0708.

Each layout changes units (deg/s, rad/s, g, m/s^2), axes (FRD, FLU, RFU, RBD and the upside
down BRU and LBU), kind (rates, increments), header (names or none), delimiter and clock (seconds, ms
ticks, Unix time, GPS seconds of week).  Inspect must find every one of them, and for four of
them the printed config must make `insproc run` give the trajectory of the canonical file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

from insproc.cli.main import cli
from tests.conftest import SHARED_DATA

DRIVE = SHARED_DATA / "drive-0708"

SCENARIO = """
name: inspect-layouts
seed: {seed}
start: {{time: 0 s, position: [51.5, -0.1, 50], heading: 30 deg, speed: 0 m/s}}
platform: car
imu: {{rate: 100 Hz, kind: {kind}, grade: {grade}}}
gnss: {{rate: 1 Hz, sigma: [1.5, 1.5, 3.0], velocity_sigma: 0.1 m/s}}
segments:
  - stationary: {{duration: 20 s}}
  - accelerate: {{speed: 12 m/s, acceleration: 1.5 m/s^2}}
  - cruise: {{duration: 5 s}}
  - turn: {{angle: 90 deg, rate: 10 deg/s}}
  - cruise: {{duration: 5 s}}
  - turn: {{angle: -90 deg, radius: 60 m}}
  - stop: {{acceleration: 2 m/s^2}}
  - stationary: {{duration: 5 s}}
"""
INIT = ["--init-pos", "51.5,-0.1,50", "--init-att", "0,0,30"]
TICK0_MS = 123_456                     # the tick clock's value at t = 0
UNIX0_S = 1_752_003_258.0              # 2025-07-08 19:34:18 UTC
LEAP_S = 18                            # GPS - UTC in 2025
SOW0_S = 345_600.5                     # GPS seconds of week at t = 0 (layout L12)

# trajectory agreement of a foreign layout with the canonical file
ATOL_LATLON_DEG = 1e-10                # ~1e-5 m
ATOL_HEIGHT_M = 1e-5
ATOL_VEL_M_S = 1e-6
ATOL_ANGLE_DEG = 1e-6
ATOL_TIME_S = 1e-9
# the Unix layout: float64 Unix seconds resolve 2.4e-7 s, so its samples are stamped to that
ATOL_UNIX_LATLON_DEG = 1e-9            # ~0.1 mm
ATOL_UNIX_HEIGHT_M = 1e-5
ATOL_UNIX_VEL_M_S = 1e-5
ATOL_UNIX_ANGLE_DEG = 1e-5
ATOL_UNIX_TIME_S = 1e-6


@dataclass(frozen=True)
class Layout:
    name: str
    kind: str                  # rate | increment
    gyro: str                  # file unit of the gyro column (rates) or dtheta (increments)
    accel: str                 # g | m/s^2 (rates); m/s (increments)
    axes: str
    header: tuple | None       # names in column order
    clock: str                 # s | ms_tick | unix | sow
    delimiter: str
    order: str                 # roles in column order: t, g (gyro), a (accel)


LAYOUTS = [
    Layout("L01-frd-rad-ms2-header", "rate", "rad/s", "m/s^2", "FRD",
           ("t", "wx", "wy", "wz", "ax", "ay", "az"), "s", ",", "tga"),
    Layout("L02-frd-deg-g-camel-header", "rate", "deg/s", "g", "FRD",
           ("timestamp", "GyroX", "GyroY", "GyroZ", "AccX", "AccY", "AccZ"), "s", ",", "tga"),
    Layout("L03-flu-deg-ms2-noheader-tick", "rate", "deg/s", "m/s^2", "FLU", None, "ms_tick",
           ",", "tga"),
    Layout("L04-rfu-rad-g-semicolon", "rate", "rad/s", "g", "RFU",
           ("time", "ax", "ay", "az", "gx", "gy", "gz"), "s", ";", "tag"),
    Layout("L05-rbd-rad-g-noheader-tab", "rate", "rad/s", "g", "RBD", None, "s", "\t", "tga"),
    Layout("L06-frd-increments-header", "increment", "rad", "m/s", "FRD",
           ("t", "dthx", "dthy", "dthz", "dvx", "dvy", "dvz"), "s", ",", "tga"),
    Layout("L07-flu-increments-deg-noheader-tick", "increment", "deg", "m/s", "FLU", None,
           "ms_tick", ",", "tga"),
    Layout("L08-rfu-increments-noheader-whitespace", "increment", "rad", "m/s", "RFU", None,
           "s", " ", "gat"),
    Layout("L09-frd-g-deg-noheader-tick-last", "rate", "deg/s", "g", "FRD", None, "ms_tick",
           ",", "agt"),
    Layout("L10-bru-upside-down-deg-g-header-tick", "rate", "deg/s", "g", "BRU",
           ("ms", "acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z"), "ms_tick", ",", "tag"),
    Layout("L11-flu-rad-ms2-unix", "rate", "rad/s", "m/s^2", "FLU",
           ("Time", "wx", "wy", "wz", "fx", "fy", "fz"), "unix", ",", "tga"),
    Layout("L12-lbu-upside-down-rad-g-noheader-sow", "rate", "rad/s", "g", "LBU", None, "sow",
           ",", "tga"),
]
BY_NAME = {lay.name: lay for lay in LAYOUTS}
_FACTOR = {"rad/s": 1.0, "deg/s": np.pi / 180, "rad": 1.0, "deg": np.pi / 180, "g": 9.80665,
           "m/s^2": 1.0, "m/s": 1.0}
_TIME_UNIT = {"s": "s", "ms_tick": "ms", "unix": "s", "sow": "s"}
_TIME_BASE = {"s": "relative", "ms_tick": "tick", "unix": "unix", "sow": "gps_week_seconds"}


def invoke(args):
    from click.testing import CliRunner

    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def simulate(root: Path, kind: str, grade: str, seed: int) -> Path:
    (root / f"{kind}.yaml").write_text(SCENARIO.format(kind=kind, grade=grade, seed=seed))
    res = invoke(["simulate", root / f"{kind}.yaml", "-o", root / kind, "--quiet"])
    assert res.exit_code == 0, res.output
    return root / kind


def clock(lay: Layout, t: np.ndarray) -> list[str]:
    if lay.clock == "ms_tick":
        return [str(int(v)) for v in np.round(t * 1000.0).astype(np.int64) + TICK0_MS]
    shift = {"s": 0.0, "unix": UNIX0_S, "sow": SOW0_S}[lay.clock]
    return [repr(float(v)) for v in t + shift]


def write_layout(lay: Layout, imu, path: Path) -> Path:
    """The canonical samples (SI, FRD) in the sensor axes and file units of a layout."""
    from insproc.io.columnmap import parse_axes

    _, C_s_b = parse_axes(lay.axes)
    gyro = imu.gyro @ C_s_b / _FACTOR[lay.gyro]             # rows: v_s = C_s_b^T v_b
    accel = imu.accel @ C_s_b / _FACTOR[lay.accel]
    t = clock(lay, imu.time)
    blocks = {"t": [[x] for x in t],
              "g": [[repr(float(v)) for v in row] for row in gyro],
              "a": [[repr(float(v)) for v in row] for row in accel]}
    rows = []
    for k in range(len(t)):
        cells = []
        for role in lay.order:
            cells += blocks[role][k]
        rows.append(lay.delimiter.join(cells))
    if lay.header:
        rows.insert(0, lay.delimiter.join(lay.header))
    path.write_text("\n".join(rows) + "\n")
    return path


def expected_roles(lay: Layout) -> dict:
    cols, j = {}, 0
    for role in lay.order:
        if role == "t":
            cols["time"] = j
            j += 1
        else:
            cols["gyro" if role == "g" else "accel"] = [j, j + 1, j + 2]
            j += 3
    return cols


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    from insproc.io.csv import read_gnss, read_imu, write_gnss
    from insproc.timeseries import GnssData

    root = tmp_path_factory.mktemp("inspect-layouts")
    rates = simulate(root, "rate", "consumer", 7)
    incr = simulate(root, "increment", "tactical", 8)
    imu = {"rate": read_imu(rates / "imu.csv"), "increment": read_imu(incr / "imu.csv")}
    files = {}
    for lay in LAYOUTS:
        files[lay.name] = write_layout(lay, imu[lay.kind], root / f"{lay.name}.csv")
    # GNSS of the rate drive on GPS seconds of week, for the Unix and GPS-week layouts
    gnss = read_gnss(rates / "gnss.csv")
    gps_unix = UNIX0_S - 315_964_800.0 + LEAP_S
    sow_unix = gps_unix % 604_800.0
    fields = {k: getattr(gnss, k) for k in ("L_a", "lambda_a", "h_a", "sigma_r_n", "v_ea_n",
                                             "sigma_v_n", "num_sats", "fix")}
    write_gnss(GnssData(time=gnss.time + sow_unix, **fields), root / "gnss_unix_sow.csv")
    write_gnss(GnssData(time=gnss.time + SOW0_S, **fields), root / "gnss_sow.csv")
    return {"root": root, "rates": rates, "incr": incr, "files": files, "sow_unix": sow_unix}


def inspect_json(path: Path, *extra) -> dict:
    res = invoke(["inspect", path, "--json", *extra])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


@pytest.fixture(scope="module")
def reports(world):
    return {name: inspect_json(path) for name, path in world["files"].items()}


@pytest.mark.parametrize("name", [lay.name for lay in LAYOUTS])
def test_inspect_finds_the_layout(reports, name):
    lay = BY_NAME[name]
    r = reports[name]
    f = r["findings"]
    value = {k: v["value"] for k, v in f.items()}
    roles = value["roles"]
    assert {k: roles[k] for k in ("time", "gyro", "accel")} == expected_roles(lay)
    assert value["kind"] == lay.kind
    assert value["time_unit"] == {"unit": _TIME_UNIT[lay.clock], "scale": 1.0}
    assert value["sample_rate"] == pytest.approx(100.0, rel=1e-6)
    assert value["time_base"] == _TIME_BASE[lay.clock]
    assert value["axes"] == lay.axes
    assert r["units"]["time"] == _TIME_UNIT[lay.clock]
    if lay.kind == "rate":
        assert value["accel_units"] == lay.accel
        assert value["gyro_units"] == lay.gyro
        assert r["units"] == {"time": _TIME_UNIT[lay.clock], "gyro": lay.gyro,
                              "accel": lay.accel}
    else:
        assert value["accel_units"] == "m/s"
        assert value["gyro_units"] == lay.gyro
        assert r["units"] == {"time": _TIME_UNIT[lay.clock], "dtheta": lay.gyro, "dvel": "m/s"}
    # every finding decided, except that GPS seconds of week and a start at an arbitrary
    # second look the same without a GNSS file (test_gps_week_seconds_decided_by_gnss)
    undecided = set(r["undecided"]) - ({"time_base"} if lay.clock == "sow" else set())
    assert undecided == set(), {k: f[k]["evidence"] for k in undecided}
    assert r["verified"]["ok"], r["verified"]
    # the first rest period (0 .. 20 s of the drive) is found
    first = f["stationary"]["value"][0]
    t0 = {"s": 0.0, "ms_tick": TICK0_MS / 1000, "unix": UNIX0_S, "sow": SOW0_S}[lay.clock]
    assert first[0] == pytest.approx(t0, abs=0.02) and 19.0 < first[1] - first[0] < 21.0


def test_the_snippet_is_the_column_map_of_the_layout(reports):
    r = reports["L03-flu-deg-ms2-noheader-tick"]
    fmt = r["config"]["imu"]["format"]
    assert fmt == {"header": False,
                   "columns": {"time": 0, "gyro_x": 1, "gyro_y": 2, "gyro_z": 3,
                               "accel_x": 4, "accel_y": 5, "accel_z": 6},
                   "kind": "rate", "units": {"time": "ms", "gyro": "deg/s", "accel": "m/s^2"},
                   "axes": "FLU"}
    assert yaml.safe_load(r["snippet"])["imu"]["format"] == fmt
    r = reports["L10-bru-upside-down-deg-g-header-tick"]
    assert r["config"]["imu"]["format"]["columns"]["gyro_x"] == "gyr_x"
    assert r["config"]["imu"]["format"]["header"] is True
    assert reports["L04-rfu-rad-g-semicolon"]["config"]["imu"]["format"]["delimiter"] == ";"
    assert reports["L08-rfu-increments-noheader-whitespace"]["config"]["imu"]["format"][
        "delimiter"] == "whitespace"


def run(config: Path, out: Path, *extra) -> object:
    from insproc.io.csv import read_trajectory

    res = invoke(["run", config, "-o", out, "--no-plots", "--quiet", *extra])
    assert res.exit_code == 0, res.output
    return read_trajectory(out / "trajectory.csv")


def snippet_config(report: dict, path: Path) -> Path:
    path.write_text(report["snippet"])
    return path


def canonical_config(imu: Path, path: Path, gnss: Path | None = None) -> Path:
    text = f"imu: {{file: {imu}}}\n" + (f"gnss: {{file: {gnss}}}\n" if gnss else "")
    path.write_text(text)
    return path


def assert_same_trajectory(a, b, shift_s: float, *, latlon=ATOL_LATLON_DEG,
                           vel=ATOL_VEL_M_S, angle=ATOL_ANGLE_DEG, time=ATOL_TIME_S,
                           height=ATOL_HEIGHT_M):
    assert len(a) == len(b)
    np.testing.assert_allclose(a.time - shift_s, b.time, rtol=0, atol=time)
    np.testing.assert_allclose(np.degrees(a.L_b), np.degrees(b.L_b), rtol=0, atol=latlon)
    np.testing.assert_allclose(np.degrees(a.lambda_b), np.degrees(b.lambda_b), rtol=0,
                               atol=latlon)
    np.testing.assert_allclose(a.h_b, b.h_b, rtol=0, atol=height)
    np.testing.assert_allclose(a.v_eb_n, b.v_eb_n, rtol=0, atol=vel)
    ea, eb = np.degrees(a.euler()), np.degrees(b.euler())
    d = (ea - eb + 180.0) % 360.0 - 180.0
    np.testing.assert_allclose(d, 0.0, atol=angle)
    # the drive moved: the comparison is not between two standing solutions
    assert np.max(np.linalg.norm(b.v_eb_n, axis=1)) > 10.0


#: the time base each clock adds to the simulated times (see clock())
_CLOCK_SHIFT_S = {"s": 0.0, "ms_tick": TICK0_MS / 1000, "unix": UNIX0_S, "sow": SOW0_S}


@pytest.mark.parametrize("name", [lay.name for lay in LAYOUTS])
def test_snippet_runs_like_the_canonical_file_ins_only(world, reports, tmp_path, name):
    """Every layout: the printed snippet makes `insproc run` (INS only from the same initial
    state) give the canonical file's trajectory, on the layout's own time base."""
    lay = BY_NAME[name]
    source = "incr" if lay.kind == "increment" else "rates"
    ref = run(canonical_config(world[source] / "imu.csv", tmp_path / "canon.yaml"),
              tmp_path / "canon", *INIT)
    got = run(snippet_config(reports[name], tmp_path / "snippet.yaml"), tmp_path / "layout",
              *INIT)
    shift = _CLOCK_SHIFT_S[lay.clock]
    # float64 stamps near 1.7e9 s (Unix) resolve 2.4e-7 s: the trajectory then agrees to the
    # velocity times that resolution (the height, through the free vertical channel, to 0.1 mm)
    tol = {"time": ATOL_UNIX_TIME_S, "latlon": ATOL_UNIX_LATLON_DEG, "vel": ATOL_UNIX_VEL_M_S,
           "angle": ATOL_UNIX_ANGLE_DEG, "height": 1e-4} if lay.clock == "unix" else {}
    assert_same_trajectory(got, ref, shift, **tol)


def test_snippet_runs_like_the_canonical_file_with_gnss(world, reports, tmp_path):
    """RBD, tab-separated, no header: the snippet plus the canonical GNSS file."""
    rates = world["rates"]
    grade = ["--imu-grade", "consumer", "--init-att", "0,0,30"]
    ref = run(canonical_config(rates / "imu.csv", tmp_path / "canon.yaml", rates / "gnss.csv"),
              tmp_path / "canon", *grade)
    cfg = snippet_config(reports["L05-rbd-rad-g-noheader-tab"], tmp_path / "snippet.yaml")
    got = run(cfg, tmp_path / "layout", "--gnss", rates / "gnss.csv", *grade)
    assert_same_trajectory(got, ref, 0.0)


def test_unix_imu_against_gps_week_gnss_finds_the_leap_seconds(world, tmp_path):
    """IMU stamped in Unix time (UTC), GNSS in GPS seconds of week: inspect --gnss finds the
    offset, names the 18 leap seconds, and the snippet (with its gnss file) runs like the
    canonical pair."""
    gnss = world["root"] / "gnss_unix_sow.csv"
    r = inspect_json(world["files"]["L11-flu-rad-ms2-unix"], "--gnss", gnss)
    f = r["findings"]
    assert f["gps_utc"]["value"] == LEAP_S and f["gps_utc"]["decided"]
    want = world["sow_unix"] - UNIX0_S
    assert f["gnss_time_offset"]["decided"]
    assert f["gnss_time_offset"]["value"]["offset"] == pytest.approx(want, abs=1e-6)
    assert r["config"]["gnss"]["file"] == str(gnss.resolve())
    rates = world["rates"]
    grade = ["--imu-grade", "consumer", "--init-att", "0,0,30"]
    ref = run(canonical_config(rates / "imu.csv", tmp_path / "canon.yaml", rates / "gnss.csv"),
              tmp_path / "canon", *grade)
    got = run(snippet_config(r, tmp_path / "snippet.yaml"), tmp_path / "layout", *grade)
    assert_same_trajectory(got, ref, world["sow_unix"], latlon=ATOL_UNIX_LATLON_DEG,
                           vel=ATOL_UNIX_VEL_M_S, angle=ATOL_UNIX_ANGLE_DEG,
                           time=ATOL_UNIX_TIME_S, height=ATOL_UNIX_HEIGHT_M)


def test_gps_week_seconds_decided_by_gnss(world):
    r = inspect_json(world["files"]["L12-lbu-upside-down-rad-g-noheader-sow"], "--gnss",
                     world["root"] / "gnss_sow.csv")
    f = r["findings"]
    assert f["time_base"]["value"] == "gps_week_seconds" and f["time_base"]["decided"]
    assert f["gnss_time_offset"]["value"] == {"offset": 0.0, "scale": 1.0}
    assert r["undecided"] == []


def test_tick_clock_offset_from_gnss(world):
    """A ms tick clock against GNSS seconds: the offset from the motion, to a tenth of a
    GNSS interval."""
    r = inspect_json(world["files"]["L09-frd-g-deg-noheader-tick-last"], "--gnss",
                     world["rates"] / "gnss.csv")
    off = r["findings"]["gnss_time_offset"]
    assert off["decided"]
    assert off["value"]["offset"] == pytest.approx(-TICK0_MS / 1000, abs=0.1)
    assert off["value"]["scale"] == 1.0
    assert r["time_offset"] == off["value"]["offset"]


# ---------------------------------------------------------------------------------------------
# the real drive


@pytest.mark.skipif(not (DRIVE / "imu_1934.csv").exists(),
                    reason="shared drive-0708 log not present")
def test_drive_0708_found_without_being_told():
    """g, deg/s, the ms tick clock and the axes of configs/examples/drive-0708-sample.yaml
    (euler_deg [180, -6.79, 185.35]: sensor x back, y right, z up = BRU, pitched 6.8 deg)."""
    from insproc.io.columnmap import parse_axes
    from insproc.sensors.inspect import axes_name
    from tests.conftest import REPO

    cfg = yaml.safe_load((REPO / "configs" / "examples" / "drive-0708-sample.yaml").read_text())
    fmt = cfg["imu"]["format"]
    r = inspect_json(DRIVE / "imu_1934.csv")
    f = r["findings"]
    value = {k: v["value"] for k, v in f.items()}
    assert r["undecided"] == []
    assert value["accel_units"] == fmt["units"]["accel"] == "g"
    assert value["gyro_units"] == fmt["units"]["gyro"] == "deg/s"
    assert value["time_unit"] == {"unit": fmt["units"]["time"], "scale": 1.0}
    # the ms tick clock, put on GPS time by the RTKLIB time tag beside it: at mid-log
    # (t_ms = 536 s) within 0.1 s of the README's map less its -0.125 s IMU latency (the tag
    # gives the receive times, which the latency precedes)
    assert value["time_base"] == "gps_week_seconds"
    assert "tick clock" in f["time_base"]["evidence"]
    tag = value["time_tag"]
    assert f["time_tag"]["decided"] and tag["week"] == 2374
    readme = 242999.736608 + 1.000291666797 * 536.0
    assert tag["offset"] + tag["scale"] * 536.0 == pytest.approx(readme + 0.125, abs=0.1)
    assert value["sample_rate"] == pytest.approx(100.0, rel=1e-3)
    assert value["kind"] == "rate"
    roles = value["roles"]
    cols = fmt["columns"]
    assert roles["time"] == cols["time"]
    assert roles["accel"] == [cols[f"accel_{a}"] for a in "xyz"]
    assert roles["gyro"] == [cols[f"gyro_{a}"] for a in "xyz"]
    _, C_config = parse_axes(fmt["axes"])
    assert value["axes"] == axes_name(C_config)[0] == "BRU"
    # the mounting pitch from gravity at rest matches the configured -6.79 deg
    assert r["euler_deg"][1] == pytest.approx(-6.79, abs=0.5)
    assert 400 < f["jitter"]["value"] * 1e6 < 800               # ~0.57 ms of tick jitter [us]
    assert r["verified"]["ok"]


@pytest.mark.skipif(not (DRIVE / "imu_1934.csv").exists(),
                    reason="shared drive-0708 log not present")
def test_drive_0708_with_its_gnss():
    """With the RTK solution: the tick clock's offset to GPS seconds of week, the gyro units
    from the course rate, and the mounting yaw to a few degrees of the configured 185.35."""
    r = inspect_json(DRIVE / "imu_1934.csv", "--gnss", DRIVE / "gnss_1934_sf.pos")
    f = r["findings"]
    assert r["undecided"] == [], r["undecided"]
    off = f["gnss_time_offset"]["value"]
    # the README's map at mid-log (t_ms = 536 s): 242999.736608 + 0.000291666797 * 536
    assert off["offset"] + (off["scale"] - 1.0) * 536.0 == pytest.approx(242999.893, abs=0.1)
    assert f["axes"]["value"] == "BRU"
    yaw = (r["euler_deg"][2] - 185.35 + 180.0) % 360.0 - 180.0
    assert abs(yaw) < 3.0
    assert "course rate" in f["gyro_units"]["evidence"]


SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "drive-0708"


def test_drive_0708_sample_excerpt():
    """The committed first 120 s of the drive (configs/examples/drive-0708-sample.yaml)."""
    r = inspect_json(SAMPLE / "imu_1934_head.csv")
    v = {k: f["value"] for k, f in r["findings"].items()}
    assert (v["accel_units"], v["gyro_units"], v["time_base"], v["axes"]) == \
        ("g", "deg/s", "tick", "BRU")
    assert v["time_unit"] == {"unit": "ms", "scale": 1.0} and r["undecided"] == []
    r = inspect_json(SAMPLE / "imu_1934_head.csv", "--gnss", SAMPLE / "gnss.csv")
    off = r["findings"]["gnss_time_offset"]
    assert off["decided"]
    assert off["value"]["offset"] + 322.0 * (off["value"]["scale"] - 1.0) == pytest.approx(
        242999.736608 + 0.000291666797 * 322.0, abs=0.2)


# ---------------------------------------------------------------------------------------------
# gyro biases at the Earth rate, ROS message logs, a tick clock with its RTKLIB time tag


@pytest.fixture(scope="module")
def tactical(tmp_path_factory):
    """A tactical-grade rate log of the drive (quiet enough at rest that its mean, gyro bias
    included, is compared with the Earth rate)."""
    from insproc.io.csv import read_imu

    root = tmp_path_factory.mktemp("inspect-bias")
    out = simulate(root, "rate", "tactical", 9)
    return root, out, read_imu(out / "imu.csv")


def _with_bias(imu, bias_rad_s: float, path: Path) -> Path:
    """The FRD rad/s log with a constant gyro bias of that magnitude (an oblique axis)."""
    from dataclasses import replace

    from insproc.io.csv import write_imu

    u = np.array([0.6, -0.48, 0.64]) / np.linalg.norm([0.6, -0.48, 0.64])
    write_imu(replace(imu, gyro=imu.gyro + bias_rad_s * u), path)
    return path


@pytest.mark.parametrize("bias", ["earth_rate_rad_s", "earth_rate_in_deg_s"])
@pytest.mark.parametrize("with_gnss", [False, True])
def test_a_gyro_bias_at_the_earth_rate_does_not_fool_the_units(tactical, bias, with_gnss):
    """rad/s logs whose gyro bias is the Earth rate (7.29e-5 rad/s), or the number the Earth
    rate has in deg/s (0.00418: the rest periods then match deg/s): the turns (a_lat / omega
    gives the speed) and the GNSS course decide rad/s, and the report says when the rest
    periods disagree."""
    from insproc import earth

    root, out, imu = tactical
    b = earth.OMEGA_IE if bias == "earth_rate_rad_s" else earth.OMEGA_IE / (np.pi / 180)
    log = _with_bias(imu, b, root / f"{bias}.csv")
    r = inspect_json(log, *(("--gnss", out / "gnss.csv") if with_gnss else ()))
    g = r["findings"]["gyro_units"]
    assert g["value"] == "rad/s" and g["decided"], g["evidence"]
    if bias == "earth_rate_in_deg_s":
        assert "the motion decides" in g["evidence"]
    assert r["units"]["gyro"] == "rad/s"


def _ros_log(tmp: Path, imu, kind: str, t0: float = UNIX0_S) -> Path:
    """The drive as sensor_msgs/Imu messages (FLU message frame, Unix header stamps) in an
    MCAP, a ROS 2 bag folder or a ROS 1 bag."""
    from tests.mcap_helpers import imu_msg, write_log

    flu = np.diag([1.0, -1.0, -1.0])
    msgs = [(t0 + t, imu_msg(t0 + t, w, f)) for t, w, f in
            zip(imu.time, imu.gyro @ flu, imu.accel @ flu)]
    log = write_log(tmp / "imu.mcap", {"/imu/data": ("sensor_msgs/msg/Imu", msgs)})
    if kind == "mcap":
        return log
    helpers = pytest.importorskip("tests.rosbag_helpers")
    pytest.importorskip("rosbags")
    if kind == "ros2":
        return helpers.write_ros2_bag(tmp / "bag2", helpers.mcap_messages(log))
    return helpers.write_ros1_bag(tmp / "imu.bag", helpers.mcap_messages(log))


@pytest.mark.parametrize("kind", ["mcap", "ros1", "ros2"])
def test_ros_imu_messages_are_read_by_their_convention(world, tmp_path, kind):
    """sensor_msgs/Imu is rad/s, m/s^2, Unix time and FLU by definition (REP-103, REP-145):
    inspect says so, with that reason, instead of guessing (the consumer gyro's rest periods
    alone leave rad/s undecided)."""
    from insproc.io.csv import read_imu

    imu = read_imu(world["rates"] / "imu.csv")
    r = inspect_json(_ros_log(tmp_path, imu, kind))
    f = r["findings"]
    want = {"gyro_units": "rad/s", "accel_units": "m/s^2", "kind": "rate",
            "time_base": "unix", "axes": "FLU"}
    for name, value in want.items():
        assert f[name]["value"] == value and f[name]["decided"], (name, f[name])
        assert "sensor_msgs/Imu convention" in f[name]["evidence"]
    assert f["time_unit"]["value"] == {"unit": "s", "scale": 1.0}
    assert f["stationary"]["value"][0][0] == pytest.approx(UNIX0_S, abs=0.02)
    assert r["config"]["imu"]["format"]["axes"] == "FLU"


#: GPS week and seconds of week of the tick-clock log's t = 0 (its logger starts 0.5 s before)
TAG_WEEK, TAG_SOW0 = 2374, 345_600.5


def write_rtklib_tag(path: Path, start_gps_1970_s: float, records, tick_f: int = 987_654):
    """An RTKLIB time-tag file as a 64-bit stream logger writes it: the 64-byte header
    ("TIMETAG RTKLIB <version>", the start tick in its last 4 bytes), the start time (time_t
    and fraction, GPS time counted from 1970), then (tick [ms] since the start, file size
    after the chunk) per chunk."""
    import struct

    whole = int(start_gps_1970_s)
    head = b"TIMETAG RTKLIB 2.4.3".ljust(60, b"\0") + struct.pack("<I", tick_f)
    body = struct.pack("<qd", whole, start_gps_1970_s - whole)
    body += b"".join(struct.pack("<IQ", tick, fpos) for tick, fpos in records)
    path.write_bytes(head + body)
    return path


@pytest.fixture(scope="module")
def tagged(world):
    """The rate drive as a ms tick-clock log (no header) with a .tag beside it: chunks of ten
    rows written 4-30 ms after their last sample."""
    lay = BY_NAME["L03-flu-deg-ms2-noheader-tick"]
    log = world["root"] / "tagged.csv"
    from insproc.io.csv import read_imu

    imu = read_imu(world["rates"] / "imu.csv")
    write_layout(lay, imu, log)
    lines = log.read_bytes().splitlines(keepends=True)
    ends = np.cumsum([len(x) for x in lines])
    rng = np.random.default_rng(11)
    start = 315_964_800.0 + TAG_WEEK * 604_800.0 + TAG_SOW0 - 0.5
    recs = [(round((imu.time[k] + rng.uniform(0.004, 0.030) + 0.5) * 1000.0), int(ends[k]))
            for k in range(9, len(lines), 10)]
    write_rtklib_tag(Path(str(log) + ".tag"), start, recs)
    return log, imu


def test_a_tick_clock_log_with_its_rtklib_time_tag(tagged, tmp_path):
    """LOG.tag beside a tick-clock log: inspect reads it as the map of the ticks to GPS
    seconds of week (within the chunks' 4 ms least latency), the snippet names it, and the
    log read through the snippet is on GPS time."""
    log, imu = tagged
    r = inspect_json(log)
    f = r["findings"]
    tag = f["time_tag"]
    assert tag["decided"], tag["evidence"]
    want = TAG_SOW0 - TICK0_MS / 1000.0                # t_gps = offset + t_ticks [s]
    assert tag["value"]["offset"] == pytest.approx(want, abs=0.01)
    assert tag["value"]["scale"] == pytest.approx(1.0, abs=1e-4)
    assert tag["value"]["week"] == TAG_WEEK
    assert f["time_base"]["value"] == "gps_week_seconds" and f["time_base"]["decided"]
    fmt = r["config"]["imu"]["format"]
    assert fmt["time"] == {"tag": log.name + ".tag"}
    assert r["verified"]["ok"], r["verified"]
    from insproc.io.columnmap import ColumnMap
    from insproc.io.csv import read_imu

    got = read_imu(log, ColumnMap.from_dict(fmt))
    np.testing.assert_allclose(got.time, TAG_SOW0 + imu.time, rtol=0, atol=0.01)


def test_the_time_tag_from_the_config_and_its_errors(tagged, tmp_path):
    from insproc.errors import ConfigError, DataError
    from insproc.io.columnmap import ColumnMap
    from insproc.io.csv import read_imu

    log, _ = tagged
    fmt = {"header": False, "columns": {"time": 0, "gyro_x": 1, "gyro_y": 2, "gyro_z": 3,
                                        "accel_x": 4, "accel_y": 5, "accel_z": 6},
           "units": {"time": "ms", "gyro": "deg/s"}, "axes": "FLU",
           "time": {"tag": str(log) + ".tag"}}
    got = read_imu(log, ColumnMap.from_dict(fmt))
    assert got.time[0] == pytest.approx(TAG_SOW0, abs=0.01)
    with pytest.raises(ConfigError, match="tag alone"):
        ColumnMap.from_dict({**fmt, "time": {"tag": "x.tag", "offset": "1 s"}})
    bad = tmp_path / "bad.tag"
    bad.write_bytes(b"not a tag file at all, but long enough to be read" * 3)
    with pytest.raises(DataError, match="TIMETAG"):
        read_imu(log, ColumnMap.from_dict({**fmt, "time": {"tag": str(bad)}}))
