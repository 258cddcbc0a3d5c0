"""Rebuild this excerpt from the full drive in ../shared/data/drive-0708 (provenance).

- imu_1934_head.csv: the first 12,001 lines of imu_1934.csv, unchanged (raw sensor format:
  no header; acc_x, acc_y, acc_z in g; gyro_x, gyro_y, gyro_z in deg/s; t_ms tick clock).
- gnss.csv: the RTKLIB solution epochs of the same window written in the canonical GNSS layout
  of the data contract (time = GPS seconds of week; Q 1 -> fix 4 RTK fixed, Q 2 -> fix 5 RTK
  float; vel_d = -vu; sigma_d = sdu).

Run from the repository root: python sample_data/drive-0708/make_excerpt.py
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

HERE = Path(__file__).resolve().parent
SOURCE = HERE.parents[2] / "shared" / "data" / "drive-0708"
IMU_LINES = 12001
GPS_EPOCH = dt.datetime(1980, 1, 6)
GPS_WEEK = 2374


def imu_time(t_ms: float) -> float:
    """The drive's documented tick-clock to GPS-seconds-of-week map (its README)."""
    return 242999.736608 + 1.000291666797 * t_ms / 1000.0


GNSS_HEADER = ("time,lat,lon,height,sigma_n,sigma_e,sigma_d,vel_n,vel_e,vel_d,"
               "sigma_vn,sigma_ve,sigma_vd,num_sats,fix")


def convert_pos(lines: list[str], t_lo: float, t_hi: float) -> list[str]:
    """RTKLIB .pos lines -> canonical GNSS CSV lines (header first) of the epochs in [t_lo, t_hi].

    Times are GPS seconds of week (week 2374); Q 1 -> fix 4, Q 2 -> fix 5, other -> 1.
    """
    out = [GNSS_HEADER]
    for line in lines:
        if line.startswith("%") or not line.strip():
            continue
        p = line.split()
        stamp = dt.datetime.strptime(p[0] + " " + p[1], "%Y/%m/%d %H:%M:%S.%f")
        sow = round((stamp - GPS_EPOCH).total_seconds() - GPS_WEEK * 604800, 3)
        if not t_lo <= sow <= t_hi:
            continue
        lat, lon, h, q, ns, sdn, sde, sdu = p[2:10]
        vn, ve, vu, sdvn, sdve, sdvu = p[15:21]
        fix = {"1.0000000": "4", "2.0000000": "5"}.get(q, "1")
        out.append(",".join([repr(sow), lat, lon, h, sdn, sde, sdu, vn, ve,
                             repr(-float(vu) + 0.0), sdvn, sdve, sdvu, str(int(float(ns))), fix]))
    return out


def main() -> None:
    lines = (SOURCE / "imu_1934.csv").read_text().splitlines()[:IMU_LINES]
    (HERE / "imu_1934_head.csv").write_text("\n".join(lines) + "\n")
    t_lo = imu_time(float(lines[1].split(",")[6])) - 1.0
    t_hi = imu_time(float(lines[-1].split(",")[6])) + 1.0
    out = convert_pos((SOURCE / "gnss_1934_sf.pos").read_text().splitlines(), t_lo, t_hi)
    (HERE / "gnss.csv").write_text("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
