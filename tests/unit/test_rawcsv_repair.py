"""A CSV log with bad records (NaN, a repeated time) in episodes far apart, repaired for a
run (io.rawcsv.repaired_*): the bad records alone are left out, one event per episode names
its own records, and the input checks' exclusion keeps every good record."""

from __future__ import annotations

import numpy as np
import pytest

from insproc.integrity.inputs import exclusion_mask
from insproc.io.rawcsv import repaired_gnss, repaired_imu, repaired_mag

DT = 0.01               # s, 100 Hz


@pytest.fixture(scope="module")
def imu_csv(tmp_path_factory):
    """10 s at 100 Hz; NaN in rows 100-102 (all values) and 700 (one value), row 400 again."""
    rng = np.random.default_rng(5)
    t = DT * np.arange(1000)
    x = np.column_stack([rng.normal(0, 0.01, (t.size, 3)), rng.normal(0, 0.1, (t.size, 3))])
    x[:, 5] -= 9.81
    rows = [f"{ti:.2f}," + ",".join(f"{v:.6f}" for v in xi) for ti, xi in zip(t, x)]
    for k in (100, 101, 102):
        rows[k] = f"{t[k]:.2f}," + ",".join(["nan"] * 6)
    cells = rows[700].split(",")
    cells[3] = "NaN"
    rows[700] = ",".join(cells)
    rows.insert(401, rows[400])
    path = tmp_path_factory.mktemp("rawcsv") / "imu.csv"
    path.write_text("time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n" + "\n".join(rows) + "\n")
    return path, t


def test_imu_episodes_left_out_alone(imu_csv):
    path, t = imu_csv
    imu, events = repaired_imu(path)
    assert len(imu) == t.size - 4                      # 1001 records read, 5 left out
    bad = {100, 101, 102, 700}
    assert np.allclose(imu.time, t[[k for k in range(t.size) if k not in bad]])
    repaired = [(e.t_start, e.t_end, e.samples) for e in events if e.type == "repaired"]
    assert np.allclose(repaired, [(1.00, 1.02, 3), (4.00, 4.00, 1), (7.00, 7.00, 1)])
    nan = [(e.t_start, e.t_end, e.samples) for e in events if e.type == "nan"]
    assert np.allclose(nan, [(1.00, 1.02, 3), (7.00, 7.00, 1)])
    assert not exclusion_mask(events, "imu", imu.time, np.hstack([imu.gyro, imu.accel])).any()


def test_gnss_and_mag_records_far_apart(tmp_path):
    t = 0.5 + np.arange(200, dtype=float)
    mag = [f"{ti},20.0,1.0,45.0" for ti in t]
    gnss = [f"{ti},52.2,0.12,20.0" for ti in t]
    for rows in (mag, gnss):
        for k in (20, 150):
            cells = rows[k].split(",")
            cells[1] = "nan"
            rows[k] = ",".join(cells)
    (tmp_path / "mag.csv").write_text("time,mag_x,mag_y,mag_z\n" + "\n".join(mag) + "\n")
    (tmp_path / "gnss.csv").write_text("time,lat,lon,height\n" + "\n".join(gnss) + "\n")
    for sensor, (data, events) in (("mag", repaired_mag(tmp_path / "mag.csv")),
                                   ("gnss", repaired_gnss(tmp_path / "gnss.csv"))):
        assert np.array_equal(data.time, np.delete(t, [20, 150])), sensor
        for kind in ("repaired", "nan"):
            spans = [(e.t_start, e.t_end, e.samples) for e in events if e.type == kind]
            assert spans == [(t[20], t[20], 1), (t[150], t[150], 1)], (sensor, kind)
        assert not exclusion_mask(events, sensor, data.time).any()
