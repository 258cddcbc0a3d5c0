"""Tests of insproc.io.csv: canonical layouts, round trips, inputs that must fail well."""

from __future__ import annotations

import gzip
import io
import sys
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import insproc.io.csv as csv_io
from insproc.attitude import euler_to_dcm
from insproc.errors import ConfigError, DataError
from insproc.io.columnmap import ColumnMap
from insproc.io.csv import (
    read_gnss,
    read_imu,
    read_mag,
    read_trajectory,
    write_gnss,
    write_imu,
    write_mag,
    write_trajectory,
)
from insproc.timeseries import GnssData, ImuData, MagData, Trajectory

FIXTURE_OK = [HealthCheck.function_scoped_fixture]  # tmp_path is reused: files are rewritten
RTOL_UNIT = 1e-15  # through a deg <-> rad or uT <-> T conversion: about an ulp
ATOL_DCM = 1e-15  # C_b_n rebuilt from Euler angles written in degrees

IMU_HEADER = "time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n"
IMU_ROWS = [
    "0.0,0.1,0.2,0.3,0.01,0.02,-9.8\n",
    "0.005,0.1,0.2,0.3,0.01,0.02,-9.8\n",
    "0.01,0.1,0.2,0.3,0.01,0.02,-9.8\n",
]


def imu_text(*rows: str, header: str = IMU_HEADER) -> str:
    return header + "".join(rows)


# ------------------------------------------------------------------------------------------
# fixtures: synthetic containers


@pytest.fixture
def imu(rng) -> ImuData:
    n = 500
    return ImuData(
        time=1.0e5 + np.arange(n) / 200.0,
        gyro=rng.normal(0.0, 0.1, (n, 3)),
        accel=rng.normal(0.0, 1.0, (n, 3)) + [0.0, 0.0, -9.80665],
        kind="rate",
        temp=np.where(np.arange(n) % 7 == 0, np.nan, 25.0 + rng.normal(0, 1, n)),
    )


@pytest.fixture
def gnss(rng) -> GnssData:
    n = 50
    sig = np.abs(rng.normal(1.0, 0.2, (n, 3)))
    sig[3] = np.nan
    vel = rng.normal(0, 10, (n, 3))
    vel[5, 2] = np.nan
    sats = rng.integers(4, 20, n).astype(float)
    sats[7] = np.nan
    return GnssData(
        time=np.arange(n) * 1.0,
        L_a=np.radians(51.0 + rng.normal(0, 1e-3, n)),
        lambda_a=np.radians(-1.0 + rng.normal(0, 1e-3, n)),
        h_a=100.0 + rng.normal(0, 1, n),
        sigma_r_n=sig, v_ea_n=vel, sigma_v_n=sig / 10.0, num_sats=sats,
        fix=np.full(n, 4.0),
    )


@pytest.fixture
def mag(rng) -> MagData:
    n = 100
    return MagData(time=np.arange(n) * 0.01, m_b=rng.normal(0, 5e-5, (n, 3)))


@pytest.fixture
def trajectory(rng) -> Trajectory:
    n = 200
    euler = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.5, 1.5, n),
                             rng.uniform(-np.pi, np.pi, n)])
    euler[0] = [0.0, 0.0, np.pi]  # yaw exactly 180 deg is written as -180
    return Trajectory(
        time=np.arange(n) * 0.1, L_b=np.radians(np.full(n, 45.0)) + rng.normal(0, 1e-6, n),
        lambda_b=np.radians(np.full(n, 7.0)) + rng.normal(0, 1e-6, n),
        h_b=rng.normal(50, 1, n), v_eb_n=rng.normal(0, 5, (n, 3)), C_b_n=euler_to_dcm(euler),
        sigma_r_n=np.abs(rng.normal(1, 0.1, (n, 3))),
        sigma_v_n=np.abs(rng.normal(0.1, 0.01, (n, 3))),
        sigma_euler=np.abs(rng.normal(0.01, 0.001, (n, 3))),
        extra={"gyro_bias_x": rng.normal(0, 1e-5, n), "status": np.arange(n) % 3 * 1.0},
    )


def assert_imu_equal(a: ImuData, b: ImuData) -> None:
    assert a.kind == b.kind
    for name in ("time", "gyro", "accel", "temp"):
        x, y = getattr(a, name), getattr(b, name)
        if x is None:
            assert y is None
        else:
            np.testing.assert_array_equal(x, y, err_msg=name)


def assert_exact(a, b, names) -> None:
    for name in names:
        x, y = getattr(a, name), getattr(b, name)
        if x is None or y is None:
            assert x is None and y is None, name
            continue
        assert x.tobytes() == y.tobytes() or np.array_equal(x, y, equal_nan=True), name


# ------------------------------------------------------------------------------------------
# round trips


def test_imu_round_trip_is_bit_exact(tmp_path, imu):
    path = tmp_path / "imu.csv"
    write_imu(imu, path)
    header = path.read_text().splitlines()[0]
    assert header == "time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z,temp"
    back = read_imu(path)
    assert_imu_equal(back, imu)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left


def test_imu_increments_round_trip(tmp_path, imu):
    inc = ImuData(time=imu.time, gyro=imu.gyro * 0.005, accel=imu.accel * 0.005, kind="increment")
    path = tmp_path / "imu.csv"
    write_imu(inc, path)
    assert path.read_text().startswith("time,dtheta_x,dtheta_y,dtheta_z,dvel_x,dvel_y,dvel_z\n")
    assert_imu_equal(read_imu(path), inc)


def test_gnss_round_trip(tmp_path, gnss):
    path = tmp_path / "gnss.csv"
    write_gnss(gnss, path)
    text = path.read_text()
    assert text.splitlines()[0] == ("time,lat,lon,height,sigma_n,sigma_e,sigma_d,vel_n,vel_e,"
                                    "vel_d,sigma_vn,sigma_ve,sigma_vd,num_sats,fix")
    assert text.splitlines()[1].endswith(",4")  # integers stay integers
    back = read_gnss(path)
    assert_exact(back, gnss, ["time", "h_a", "sigma_r_n", "v_ea_n", "sigma_v_n", "num_sats",
                              "fix"])
    # lat/lon go through degrees: equal to about an ulp, then exactly reproduced
    np.testing.assert_allclose(back.L_a, gnss.L_a, rtol=RTOL_UNIT, atol=0)
    np.testing.assert_allclose(back.lambda_a, gnss.lambda_a, rtol=RTOL_UNIT, atol=0)
    write_gnss(back, path)
    assert_exact(read_gnss(path), back, ["L_a", "lambda_a"])


def test_mag_round_trip(tmp_path, mag):
    path = tmp_path / "mag.csv"
    write_mag(mag, path)
    back = read_mag(path)
    np.testing.assert_array_equal(back.time, mag.time)
    # an SI value need not be the image of any decimal in uT: equal to about an ulp
    np.testing.assert_allclose(back.m_b, mag.m_b, rtol=RTOL_UNIT, atol=0)
    # ... but the values read from a file are, and they are reproduced exactly
    write_mag(back, path)
    np.testing.assert_array_equal(read_mag(path).m_b, back.m_b)


def test_trajectory_round_trip(tmp_path, trajectory):
    path = tmp_path / "trajectory.csv"
    write_trajectory(trajectory, path)
    lines = path.read_text().splitlines()
    assert lines[0] == ("time,lat,lon,height,vel_n,vel_e,vel_d,roll,pitch,yaw,sigma_n,sigma_e,"
                        "sigma_d,sigma_vn,sigma_ve,sigma_vd,sigma_roll,sigma_pitch,sigma_yaw,"
                        "gyro_bias_x,status")
    yaw = np.array([float(line.split(",")[9]) for line in lines[1:]])
    assert np.all((yaw >= -180.0) & (yaw < 180.0)) and yaw[0] == -180.0
    back = read_trajectory(path)
    assert_exact(back, trajectory, ["time", "h_b", "v_eb_n", "sigma_r_n", "sigma_v_n"])
    for name in ("L_b", "lambda_b", "sigma_euler"):
        np.testing.assert_allclose(getattr(back, name), getattr(trajectory, name),
                                   rtol=RTOL_UNIT, atol=0, err_msg=name)
    np.testing.assert_allclose(back.C_b_n, trajectory.C_b_n, rtol=0, atol=ATOL_DCM)
    # what was read from a file is written and read back exactly (the DCM to rounding)
    write_trajectory(back, path)
    again = read_trajectory(path)
    assert_exact(again, back, ["time", "L_b", "lambda_b", "h_b", "v_eb_n", "sigma_r_n",
                               "sigma_v_n", "sigma_euler"])
    np.testing.assert_allclose(again.C_b_n, back.C_b_n, rtol=0, atol=ATOL_DCM)
    assert set(back.extra) == {"gyro_bias_x", "status"}
    for key, values in trajectory.extra.items():
        np.testing.assert_array_equal(back.extra[key], values)


def test_csv_read_write_read_is_bit_exact(tmp_path):
    """A file in degrees and microtesla: read -> write -> read gives the same SI arrays."""
    gnss_text = ("time,lat,lon,height\n"
                 "0.1,51.123456789012,-0.987654321,45.25\n"
                 "0.2,-33.3333333333333,151.2,1e-3\n")
    mag_text = "time,mag_x,mag_y,mag_z\n0,21.7,-1.3e-2,43.99999\n1,0.1,0.2,0.3\n"
    for text, read, write in ((gnss_text, read_gnss, write_gnss), (mag_text, read_mag, write_mag)):
        src = tmp_path / "in.csv"
        src.write_text(text)
        first = read(src)
        write(first, tmp_path / "out.csv")
        second = read(tmp_path / "out.csv")
        for name in ("time", "L_a", "lambda_a", "h_a", "m_b"):
            if hasattr(first, name):
                np.testing.assert_array_equal(getattr(second, name), getattr(first, name))


def test_trajectory_extra_columns_keep_inf_and_nan(tmp_path):
    text = ("time,lat,lon,height,vel_n,vel_e,vel_d,roll,pitch,yaw,flag\n"
            "0,1,2,3,0,0,0,0,0,0,inf\n1,1,2,3,0,0,0,0,0,90,\n")
    (tmp_path / "t.csv").write_text(text)
    traj = read_trajectory(tmp_path / "t.csv")
    assert np.isinf(traj.extra["flag"][0]) and np.isnan(traj.extra["flag"][1])
    np.testing.assert_allclose(traj.C_b_n[1], euler_to_dcm([0, 0, np.pi / 2]), atol=1e-16)


def test_gzip_input_is_detected_by_content(tmp_path, imu):
    plain = tmp_path / "imu.csv"
    write_imu(imu, plain)
    packed = tmp_path / "imu_but_gzipped.csv"
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    assert_imu_equal(read_imu(packed), imu)


def test_multi_member_gzip(tmp_path):
    text = imu_text(*IMU_ROWS).encode()
    half = len(IMU_HEADER) + len(IMU_ROWS[0])
    (tmp_path / "m.gz").write_bytes(gzip.compress(text[:half]) + gzip.compress(text[half:])
                                    + b"\x00" * 8)
    assert len(read_imu(tmp_path / "m.gz")) == 3


def test_gzip_bomb_is_capped(tmp_path):
    bomb = tmp_path / "bomb.csv"
    # 64 MiB of zeros compress to ~64 KiB; the header would promise nothing useful
    compressor = zlib.compressobj(9, zlib.DEFLATED, 31)
    chunk = (b"0" * 1023 + b"\n") * 1024
    bomb.write_bytes(b"".join([compressor.compress(chunk) for _ in range(64)]) + compressor.flush())
    assert bomb.stat().st_size < 1 << 20
    with pytest.raises(DataError) as info:
        read_imu(bomb, max_bytes=4 << 20)
    assert "exceed the limit" in info.value.message and info.value.source == str(bomb)


def test_plain_file_above_the_cap(tmp_path):
    (tmp_path / "big.csv").write_text(imu_text(*IMU_ROWS))
    with pytest.raises(DataError, match="exceed the limit"):
        read_imu(tmp_path / "big.csv", max_bytes=50)


@pytest.mark.parametrize("cut", [5, 20, -3])
def test_truncated_gzip(tmp_path, cut):
    data = gzip.compress(imu_text(*IMU_ROWS).encode())
    (tmp_path / "t.gz").write_bytes(data[:cut])
    with pytest.raises(DataError) as info:
        read_imu(tmp_path / "t.gz")
    assert "gzip" in info.value.message and info.value.source == str(tmp_path / "t.gz")


def test_corrupt_gzip_and_trailing_garbage(tmp_path):
    data = bytearray(gzip.compress(imu_text(*IMU_ROWS).encode()))
    data[15] ^= 0xFF
    (tmp_path / "c.gz").write_bytes(bytes(data))
    with pytest.raises(DataError, match="gzip"):
        read_imu(tmp_path / "c.gz")
    (tmp_path / "g.gz").write_bytes(gzip.compress(imu_text(*IMU_ROWS).encode()) + b"garbage")
    with pytest.raises(DataError, match="after the end of the gzip stream"):
        read_imu(tmp_path / "g.gz")


def _fake_stdin(monkeypatch, data: bytes) -> None:
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(data), encoding="utf-8"))


def test_stdin_and_stdout(monkeypatch, tmp_path, imu):
    path = tmp_path / "imu.csv"
    write_imu(imu, path)
    data = path.read_bytes()
    _fake_stdin(monkeypatch, data)
    assert_imu_equal(read_imu("-"), imu)
    _fake_stdin(monkeypatch, gzip.compress(data))
    assert_imu_equal(read_imu("-"), imu)
    raw = io.BytesIO()
    monkeypatch.setattr(sys, "stdout", io.TextIOWrapper(raw, encoding="utf-8"))
    write_imu(imu, "-")
    assert raw.getvalue() == data
    assert list(tmp_path.iterdir()) == [path]


def test_stdin_errors_are_attributed_to_stdin(monkeypatch):
    _fake_stdin(monkeypatch, imu_text(IMU_ROWS[0], "0.005,x,0,0,0,0,0\n").encode())
    with pytest.raises(DataError) as info:
        read_imu("-")
    assert info.value.source == "<stdin>" and info.value.line == 3


def test_text_only_stdin(monkeypatch):
    monkeypatch.setattr(sys, "stdin", io.StringIO(imu_text(*IMU_ROWS)))
    assert len(read_imu("-")) == 3


def test_failed_write_leaves_no_file(tmp_path, imu, monkeypatch):
    import polars as pl

    def broken(self, file, **kwargs):
        file.write(b"time,gyro_x\n1,2\n")
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(pl.DataFrame, "write_csv", broken)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_imu(imu, tmp_path / "imu.csv")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_the_old_file(tmp_path, imu, monkeypatch):
    import polars as pl

    target = tmp_path / "imu.csv"
    target.write_text("old")

    def broken(self, file, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(pl.DataFrame, "write_csv", broken)
    with pytest.raises(DataError, match="No space left on device"):
        write_imu(imu, target)
    assert target.read_text() == "old" and list(tmp_path.iterdir()) == [target]


def test_writer_rejects_clashing_extra_columns(tmp_path, trajectory):
    from dataclasses import replace

    bad = replace(trajectory, extra={"lat": trajectory.h_b})
    with pytest.raises(ValueError, match="clashes"):
        write_trajectory(bad, tmp_path / "t.csv")


# ------------------------------------------------------------------------------------------
# tolerated variations


@pytest.mark.parametrize(
    "text",
    [
        imu_text(*IMU_ROWS),
        "\ufeff" + imu_text(*IMU_ROWS),
        imu_text(*IMU_ROWS).replace("\n", "\r\n"),
        imu_text(*IMU_ROWS).replace(",", " , "),
        imu_text(*IMU_ROWS).replace(",", "\t,"),
        " time ,gyro_x, gyro_y ,gyro_z,accel_x,accel_y,accel_z\n" + "".join(IMU_ROWS),
        imu_text(*IMU_ROWS) + "\n\n\n",
        imu_text(IMU_ROWS[0], "\n", IMU_ROWS[1], "   \n", IMU_ROWS[2]),
        imu_text(*IMU_ROWS).rstrip("\n"),
        imu_text(*[r.replace("0.1,", '"0.1",') for r in IMU_ROWS]),
        '"time","gyro_x","gyro_y","gyro_z","accel_x","accel_y","accel_z"\n' + "".join(IMU_ROWS),
        "time,temp,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z,status\n"
        + "".join(r.replace(",", ",,", 1).rstrip("\n") + ",ok\n" for r in IMU_ROWS),
    ],
    ids=["plain", "bom", "crlf", "spaces", "tabs", "header spaces", "trailing blank lines",
         "blank lines", "no final newline", "quoted cell", "quoted header", "extra columns"],
)
def test_accepted_variations(tmp_path, text):
    path = tmp_path / "imu.csv"
    path.write_text(text)
    imu = read_imu(path)
    np.testing.assert_array_equal(imu.time, [0.0, 0.005, 0.01])
    np.testing.assert_array_equal(imu.gyro[2], [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(imu.accel[1], [0.01, 0.02, -9.8])


@pytest.mark.parametrize(
    "text, cm",
    [
        (imu_text(*IMU_ROWS), None),
        ("\ufeff" + imu_text(*IMU_ROWS).replace("\n", "\r\n"), None),
        (imu_text(*IMU_ROWS).replace(",", ", "), None),
        ("# c\n" + imu_text(IMU_ROWS[0], "# c\n", *IMU_ROWS[1:]), {"comment": "#"}),
        (imu_text(*IMU_ROWS).replace(",", "   "), {"delimiter": "whitespace"}),
        (imu_text(*IMU_ROWS).replace(",", ";"), {"delimiter": ";"}),
        (imu_text(*IMU_ROWS) + "\n\n", None),
        (imu_text(*[r.rstrip("\n") + ",\n" for r in IMU_ROWS],
                  header=IMU_HEADER.rstrip("\n") + ",temp\n"), None),
    ],
    ids=["canonical", "bom crlf", "spaces", "comments", "whitespace", "semicolon", "blank end",
         "empty last cells"],
)
def test_common_layouts_take_the_fast_path(tmp_path, monkeypatch, text, cm):
    def no_slow_path(*args, **kwargs):
        raise AssertionError("the exact parser should not be needed")

    monkeypatch.setattr(csv_io, "_slow_parse", no_slow_path)
    path = tmp_path / "imu.csv"
    path.write_text(text)
    imu = read_imu(path, ColumnMap.from_dict(cm))
    np.testing.assert_array_equal(imu.time, [0.0, 0.005, 0.01])


def test_gnss_optional_columns_may_be_empty(tmp_path):
    text = ("time,lat,lon,height,sigma_n,sigma_e,sigma_d,fix\n"
            "1,45,7,100,1,1,2,4\n2,45,7,100,,,,\n3,45,7,100,NaN,nan,1,\n")
    (tmp_path / "g.csv").write_text(text)
    g = read_gnss(tmp_path / "g.csv")
    assert np.isnan(g.sigma_r_n[1]).all() and np.isnan(g.sigma_r_n[2, :2]).all()
    np.testing.assert_array_equal(g.fix, [4.0, np.nan, np.nan])
    assert g.v_ea_n is None and g.num_sats is None
    assert g.L_a[0] == np.radians(45.0) or g.L_a[0] == 45.0 * (np.pi / 180.0)


# ------------------------------------------------------------------------------------------
# inputs that must fail, with a specific message, the file and the line


BAD_IMU = [
    # (id, text, line, message, hint)
    ("empty", "", None, "no data rows", "header row"),
    ("blank", "\n  \n\n", None, "no data rows", None),
    ("header only", IMU_HEADER, None, "no data rows", None),
    ("missing column", "time,wx,wy,wz,ax,ay,az\n" + IMU_ROWS[0], 1,
     "column 'gyro_x' not found; columns are time, wx, wy, wz, ax, ay, az",
     "add a column map (imu.format.columns) to the config"),
    ("partial set", "time,gyro_x,gyro_y,accel_x,accel_y,accel_z\n0,1,2,3,4,5\n", 1,
     "column 'gyro_z' not found", None),
    ("not a number", imu_text(IMU_ROWS[0], "0.005,0.1,0.2,0.3,0.01,abc,-9.8\n"), 3,
     "column 'accel_y': 'abc' is not a number", None),
    ("nan", imu_text(IMU_ROWS[0], IMU_ROWS[1], "0.01,0.1,0.2,0.3,0.01,0.02,nan\n"), 4,
     "column 'accel_z': nan is not a finite number", "finite"),
    ("inf", imu_text(IMU_ROWS[0], "0.005,-inf,0.2,0.3,0.01,0.02,1\n"), 3,
     "column 'gyro_x': -inf is not a finite number", None),
    ("empty cell", imu_text(IMU_ROWS[0], "0.005,0.1,,0.3,0.01,0.02,-9.8\n"), 3,
     "column 'gyro_y' is empty", None),
    ("time backwards", imu_text(IMU_ROWS[0], IMU_ROWS[2], IMU_ROWS[1]), 4,
     "time 0.005 is before the previous row's time 0.01", "strictly increasing"),
    ("time repeats", imu_text(IMU_ROWS[0], IMU_ROWS[1], IMU_ROWS[1]), 4,
     "time 0.005 repeats the previous row's time 0.005", "strictly increasing"),
    ("time nan", imu_text(IMU_ROWS[0], "nan,0.1,0.2,0.3,0.01,0.02,-9.8\n"), 3,
     "column 'time': nan is not a finite number", None),
    ("short row", imu_text(IMU_ROWS[0], "0.005,0.1,0.2,0.3,0.01\n"), 3,
     "line has 5 fields but the header has 7", "delimiter"),
    ("long row", imu_text(IMU_ROWS[0], "0.005,0.1,0.2,0.3,0.01,0.02,-9.8,1\n"), 3,
     "line has 8 fields but the header has 7", None),
    ("trailing delimiter", imu_text(IMU_ROWS[0], "0.005,0.1,0.2,0.3,0.01,0.02,-9.8,\n"), 3,
     "line has 8 fields", None),
    ("both kinds", "time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z,dtheta_x,dtheta_y,"
     "dtheta_z,dvel_x,dvel_y,dvel_z\n0,1,2,3,4,5,6,7,8,9,10,11,12\n", 1,
     "both rate (gyro_*, accel_*) and increment (dtheta_*, dvel_*) columns are present",
     "imu.format.kind"),
    ("neither kind", "time,temp\n0,1\n", 1, "column 'gyro_x' not found", None),
    ("duplicate column", "time,gyro_x,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n"
     "0,1,1,2,3,4,5,6\n", 1, "column 'gyro_x' appears 2 times", None),
    ("error after comment-like line", imu_text("# note\n", IMU_ROWS[0]), 2,
     "line has 1 field but the header has 7", "set imu.format.comment"),
    ("underscore number", imu_text("1_000,0,0,0,0,0,0\n"), 2, "'1_000' is not a number", None),
    ("temp inf", "time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z,temp\n0,0,0,0,0,0,0,inf\n",
     2, "column 'temp': inf is not a finite number", "empty"),
    ("first of two errors", imu_text(IMU_ROWS[1], IMU_ROWS[0], "x,0,0,0,0,0,0\n"), 3,
     "time 0.0 is before", None),
]


@pytest.mark.parametrize("name, text, line, message, hint", BAD_IMU, ids=[b[0] for b in BAD_IMU])
def test_bad_imu_files(tmp_path, name, text, line, message, hint):
    path = tmp_path / "imu.csv"
    path.write_text(text)
    with pytest.raises(DataError) as info:
        read_imu(path)
    err = info.value
    assert message in err.message
    assert err.source == str(path)
    assert err.line == line
    if hint is not None:
        assert hint in err.hint
    assert "\n" not in str(err) and "Traceback" not in str(err)


def test_error_line_counts_physical_lines(tmp_path):
    text = ("# produced by logger\n\n" + IMU_HEADER + IMU_ROWS[0] + "% c\n\n" + IMU_ROWS[1]
            + "0.01,0.1,0.2,0.3,0.01,0.02,bad\n")
    path = tmp_path / "imu.csv"
    path.write_text(text.replace("\n", "\r\n"))
    with pytest.raises(DataError) as info:
        read_imu(path, ColumnMap.from_dict({"comment": "#"}))
    assert info.value.line == 5  # "% c" is not a comment with prefix '#'
    with pytest.raises(DataError) as info:
        read_imu(path, ColumnMap.from_dict({"comment": "%"}))
    assert info.value.line == 1  # the '#' line is now the header
    path.write_text(text.replace("% c", "# c"))
    with pytest.raises(DataError) as info:
        read_imu(path, ColumnMap.from_dict({"comment": "#"}))
    assert info.value.line == 8 and "'bad' is not a number" in info.value.message


def test_not_utf8(tmp_path):
    path = tmp_path / "imu.csv"
    path.write_bytes(imu_text(IMU_ROWS[0]).encode() + b"0.005,0.1,\xff0.2,0.3,0.01,0.02,-9.8\n")
    with pytest.raises(DataError) as info:
        read_imu(path)
    assert "not UTF-8" in info.value.message and info.value.line == 3
    assert "UTF-8" in info.value.hint


def test_latin1_in_an_ignored_column_is_still_an_error(tmp_path):
    path = tmp_path / "imu.csv"
    path.write_bytes((IMU_HEADER.rstrip() + ",note\n").encode()
                     + IMU_ROWS[0].rstrip().encode() + b",caf\xe9\n")
    with pytest.raises(DataError) as info:
        read_imu(path)
    assert info.value.line == 2


def test_file_not_found(tmp_path):
    path = tmp_path / "missing.csv"
    with pytest.raises(DataError) as info:
        read_imu(path)
    err = info.value
    assert err.message == f"file {str(path)!r} not found"
    assert err.source == str(path) and err.line is None


def test_directory(tmp_path):
    with pytest.raises(DataError) as info:
        read_gnss(tmp_path)
    assert "is a directory" in info.value.message and info.value.source == str(tmp_path)


def test_permission_denied(tmp_path, monkeypatch):
    path = tmp_path / "imu.csv"
    path.write_text(imu_text(*IMU_ROWS))

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    import insproc.io.limits as limits

    monkeypatch.setattr(limits, "open", denied, raising=False)
    with pytest.raises(DataError) as info:
        read_imu(path)
    assert "permission denied" in info.value.message and info.value.source == str(path)


def test_unknown_unit_in_a_column_map_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError) as info:
        read_imu(tmp_path / "x.csv", ColumnMap.from_dict({"units": {"gyro": "dps"}}))
    assert info.value.source == "imu.format.units.gyro"
    assert "unknown unit symbol 'dps'" in info.value.message


def test_gnss_errors(tmp_path):
    path = tmp_path / "gnss.csv"
    path.write_text("time,lat,lon,height,vel_n,vel_e\n0,45,7,1,0,0\n")
    with pytest.raises(DataError) as info:
        read_gnss(path)
    assert "column 'vel_d' not found (vel_n, vel_e, vel_d go together)" in info.value.message
    path.write_text("time,lat,lon,height\n0,45,7,1\n1,95,7,1\n")
    with pytest.raises(DataError) as info:
        read_gnss(path)
    assert info.value.line == 3 and "outside [-90, 90] deg" in info.value.message
    path.write_text("time,lat,lon,height,sigma_n,sigma_e,sigma_d\n0,45,7,1,1,inf,1\n")
    with pytest.raises(DataError) as info:
        read_gnss(path)
    assert info.value.line == 2 and "'sigma_e': inf is not a finite number" in info.value.message


def test_trajectory_errors(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("time,lat,lon,height,vel_n,vel_e,vel_d,roll,pitch\n0,1,2,3,0,0,0,0,0\n")
    with pytest.raises(DataError) as info:
        read_trajectory(path)
    assert "column 'yaw' not found" in info.value.message and info.value.line == 1
    path.write_text("time,lat,lon,height,vel_n,vel_e,vel_d,roll,pitch,yaw,status\n"
                    "0,1,2,3,0,0,0,0,0,0,FIX\n")
    with pytest.raises(DataError) as info:
        read_trajectory(path)
    assert "column 'status': 'FIX' is not a number" in info.value.message


def test_absurdly_long_line(tmp_path):
    path = tmp_path / "imu.csv"
    path.write_bytes(imu_text(IMU_ROWS[0]).encode() + b"1" * (csv_io.MAX_LINE_BYTES + 10) + b"\n")
    with pytest.raises(DataError) as info:
        read_imu(path)
    assert "longer than" in info.value.message and info.value.line == 3


def test_absurdly_long_header(tmp_path):
    path = tmp_path / "imu.csv"
    path.write_bytes(b"a," * (csv_io.MAX_COLUMNS + 5) + b"\n1\n")
    with pytest.raises(DataError) as info:
        read_imu(path)
    assert "columns, more than" in info.value.message and info.value.line == 1


def test_mostly_garbage(tmp_path, rng):
    path = tmp_path / "imu.csv"
    garbage = rng.integers(0, 256, 2_000_000, dtype=np.uint8).tobytes()
    path.write_bytes(imu_text(*IMU_ROWS).encode() + garbage)
    with pytest.raises(DataError) as info:
        read_imu(path)
    assert info.value.line is not None and info.value.line >= 5


# ------------------------------------------------------------------------------------------
# properties


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=60, deadline=None, suppress_health_check=FIXTURE_OK)
@given(data=st.data())
def test_random_finite_arrays_survive_write_read(tmp_path, data):
    n = data.draw(st.integers(1, 20))
    time = np.array(sorted(data.draw(st.sets(finite, min_size=n, max_size=n))))
    values = np.array(data.draw(st.lists(st.lists(finite, min_size=6, max_size=6),
                                         min_size=n, max_size=n)))
    imu = ImuData(time=time, gyro=values[:, :3], accel=values[:, 3:], kind="rate")
    path = tmp_path / "imu.csv"
    write_imu(imu, path)
    back = read_imu(path)
    assert back.time.tobytes() == imu.time.tobytes() or np.array_equal(back.time, imu.time)
    np.testing.assert_array_equal(back.gyro, imu.gyro)
    np.testing.assert_array_equal(back.accel, imu.accel)
    # signs of zeros survive too
    assert np.array_equal(np.signbit(back.gyro), np.signbit(imu.gyro))


@settings(max_examples=40, deadline=None, suppress_health_check=FIXTURE_OK)
@given(data=st.data())
def test_random_gnss_survives_write_read(tmp_path, data):
    n = data.draw(st.integers(1, 10))
    time = np.array(sorted(data.draw(st.sets(finite, min_size=n, max_size=n))))
    lat = np.array(data.draw(st.lists(st.floats(-np.pi / 2, np.pi / 2), min_size=n, max_size=n)))
    lon = np.array(data.draw(st.lists(st.floats(-10.0, 10.0), min_size=n, max_size=n)))
    h = np.array(data.draw(st.lists(finite, min_size=n, max_size=n)))
    gnss = GnssData(time=time, L_a=lat, lambda_a=lon, h_a=h)
    path = tmp_path / "gnss.csv"
    write_gnss(gnss, path)
    back = read_gnss(path)
    np.testing.assert_array_equal(back.h_a, h)
    np.testing.assert_allclose(back.L_a, lat, rtol=RTOL_UNIT, atol=1e-300)
    np.testing.assert_allclose(back.lambda_a, lon, rtol=RTOL_UNIT, atol=1e-300)


def _canonical_bytes() -> bytes:
    return imu_text(*IMU_ROWS, "0.015,1e-3,-2.5E+2,0,0,0,-9.81\n").encode()


@st.composite
def hostile_bytes(draw):
    base = _canonical_bytes()
    choice = draw(st.integers(0, 3))
    if choice == 0:
        return draw(st.binary(max_size=300))
    if choice == 1:
        return base[: draw(st.integers(0, len(base)))]
    if choice == 2:
        data = bytearray(base)
        for _ in range(draw(st.integers(1, 6))):
            pos = draw(st.integers(0, len(data) - 1))
            data[pos] = draw(st.integers(0, 255))
        return bytes(data)
    packed = gzip.compress(base)
    return packed[: draw(st.integers(0, len(packed)))]


@settings(max_examples=200, deadline=None, suppress_health_check=FIXTURE_OK)
@given(blob=hostile_bytes(), reader=st.sampled_from(["imu", "gnss", "mag", "trajectory", "map"]))
def test_hostile_bytes_raise_only_insproc_errors(tmp_path, blob, reader):
    path = tmp_path / "fuzz.csv"
    path.write_bytes(blob)
    read = {
        "imu": read_imu, "gnss": read_gnss, "mag": read_mag, "trajectory": read_trajectory,
        "map": lambda p: read_imu(p, ColumnMap.from_dict(
            {"header": False, "delimiter": "whitespace", "comment": "#",
             "columns": {f: i for i, f in enumerate(["time", "gyro_x", "gyro_y", "gyro_z",
                                                     "accel_x", "accel_y", "accel_z"])}})),
    }[reader]
    try:
        read(path)
    except (DataError, ConfigError) as exc:
        assert exc.source == str(path)
        assert "\n" not in str(exc)


_PIECES = [b",", b" ", b"\n", b"\r\n", b"\t", b'"', b"nan", b"inf", b"#", b"", b"-", b"e", b"1",
           b".", b"\xef\xbb\xbf", b"\n\n", b",,", b"\x00"]


_TEMP_HEADER = IMU_HEADER.replace("accel_z\n", "accel_z,temp\n").encode()
_TEMP_BODY = b"".join(
    f"{k * 0.005!r},0.1,-0.2,3e-3,0.01,0.02,-9.8,{t}\n".encode()
    for k, t in enumerate(["20", "", "21.5", "nan", "", "22"]))


@st.composite
def mutated_canonical(draw):
    data = bytearray(_TEMP_HEADER + _TEMP_BODY)
    for _ in range(draw(st.integers(1, 4))):
        # mostly in the data rows, sometimes in the header
        low = 0 if draw(st.integers(0, 9)) == 0 else len(_TEMP_HEADER)
        pos = draw(st.integers(low, len(data)))
        if draw(st.booleans()):
            data[pos:pos] = draw(st.sampled_from(_PIECES))
        else:
            del data[pos:pos + draw(st.integers(1, 3))]
    return bytes(data)


def _read_both(path, cm):
    """(result or error type) from the normal reader and from the exact parser alone."""
    outcomes = []
    for force_slow in (False, True):
        with pytest.MonkeyPatch.context() as mp:
            if force_slow:
                mp.setattr(csv_io, "_fast_parse", lambda *a, **k: None)
            try:
                outcomes.append(read_imu(path, cm))
            except (DataError, ConfigError) as exc:
                outcomes.append((type(exc), exc.message, exc.line))
    return outcomes


@settings(max_examples=150, deadline=None, suppress_health_check=FIXTURE_OK)
@given(blob=mutated_canonical(), comment=st.sampled_from([None, "#"]))
def test_fast_and_exact_parsers_agree(tmp_path, blob, comment):
    path = tmp_path / "imu.csv"
    path.write_bytes(blob)
    fast, slow = _read_both(path, ColumnMap.from_dict({"comment": comment}))
    if isinstance(slow, tuple) or isinstance(fast, tuple):
        assert fast == slow
    else:
        assert_imu_equal(fast, slow)
