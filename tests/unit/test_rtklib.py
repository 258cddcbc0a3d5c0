"""RTKLIB .pos solution files read as GNSS data."""

import datetime as dt
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from insproc import earth
from insproc.errors import DataError
from insproc.io.csv import read_gnss

POS = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "drive-0708" / "gnss_1934_sf.pos"
HEADER_LLH = ("%  GPST                  latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)"
              "   sdu(m)  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio    vn(m/s)    ve(m/s)    vu(m/s)"
              "      sdvn     sdve     sdvu    sdvne    sdveu    sdvun")


def _write(tmp_path, lines, name="sol.pos"):
    p = tmp_path / name
    p.write_text("\n".join(["% program   : RTKPOST ver.2.4.3",
                            "% obs start : 2025/07/08 19:34:18.5 GPST (week2374 243258.5s)"] + lines) + "\n")
    return p


def test_calendar_gpst_latlon_with_velocities(tmp_path):
    p = _write(tmp_path, [HEADER_LLH,
                          "2025/07/08 19:34:18.499   40.096626800 -105.147448300  1601.4740   1  21"
                          "   0.0099   0.0099   0.0100   0.0000   0.0000   0.0000   0.00    0.0"
                          "    0.0100   -0.0020    0.0090   0.0587   0.0587   0.0587 0 0 0",
                          "2025/07/08 19:34:18.749   40.096626800 -105.147448300  1601.4760   2  20"
                          "   0.0099   0.0099   0.0100   0.0000   0.0000   0.0000   0.00    0.0"
                          "    0.0010    0.0020   -0.0060   0.0559   0.0559   0.0559 0 0 0"])
    g = read_gnss(p)
    assert g.time.tolist() == [243258.499, 243258.749]           # GPS seconds of week 2374
    assert g.L_a[0] == pytest.approx(np.radians(40.0966268), abs=1e-15)
    assert g.fix.tolist() == [4.0, 5.0] and g.num_sats.tolist() == [21.0, 20.0]
    np.testing.assert_allclose(g.v_ea_n[0], [0.01, -0.002, -0.009])  # up -> down
    np.testing.assert_allclose(g.sigma_r_n[0], [0.0099, 0.0099, 0.01])


def test_week_tow_utc_and_ecef(tmp_path):
    x, y, z = earth.llh_to_ecef(np.radians(51.5), np.radians(-0.1), 50.0)
    head = "%  UTC                   x-ecef(m)      y-ecef(m)      z-ecef(m)   Q  ns   sdx(m)   sdy(m)   sdz(m)"
    p = _write(tmp_path, [head, f"2374 243240.000 {x:.4f} {y:.4f} {z:.4f} 5 9 1.0 1.0 1.0"])
    g = read_gnss(p)
    assert g.time[0] == pytest.approx(243240.0 + 18.0)            # UTC -> GPS time
    assert np.degrees(g.L_a[0]) == pytest.approx(51.5, abs=1e-8) and g.h_a[0] == pytest.approx(50.0, abs=1e-3)
    assert g.fix[0] == 1.0 and g.v_ea_n is None
    assert np.all(np.isfinite(g.sigma_r_n))


def test_malformed_line_names_the_line(tmp_path):
    p = _write(tmp_path, [HEADER_LLH, "2025/07/08 19:34:18.499 40.0 -105.0 1601.0 1 21 0.01 0.01 0.01",
                          "2025/07/08 19:34:18.749 forty -105.0 1601.0 1 21 0.01 0.01 0.01"])
    with pytest.raises(DataError) as err:
        read_gnss(p)
    assert "sol.pos:5" in str(err.value)
    with pytest.raises(DataError, match="no RTKLIB column header"):
        read_gnss(_write(tmp_path, ["1 2 3"], name="bad.pos"))


@pytest.mark.skipif(not POS.exists(), reason="shared drive-0708 log not present")
def test_the_real_drive_solution_file():
    g = read_gnss(POS)
    assert len(g) == 2197 and int(np.sum(g.fix == 4)) == 2189 and int(np.sum(g.fix == 5)) == 8
    assert g.time[0] == pytest.approx(243258.499) and np.all(np.diff(g.time) > 0)


@settings(max_examples=300, deadline=None)
@given(st.datetimes(min_value=dt.datetime(1980, 1, 6), max_value=dt.datetime(2100, 1, 1)),
       st.sampled_from([0, 1, 2, 3, 6]))
def test_calendar_stamps_read_as_datetime_reads_them(stamp, digits):
    """The .pos calendar time stamps (GPST) against datetime.strptime's reading."""
    from insproc.io.rtklib import _DATE, _GPS_EPOCH, _calendar_seconds

    date = stamp.strftime("%Y/%m/%d")
    clock = stamp.strftime("%H:%M:%S") + ("." + stamp.strftime("%f")[:digits] if digits else "")
    fmt = "%Y/%m/%d %H:%M:%S.%f" if digits else "%Y/%m/%d %H:%M:%S"
    td = dt.datetime.strptime(date + " " + clock, fmt) - _GPS_EPOCH
    assert _calendar_seconds(_DATE.fullmatch(date), clock) == \
        (td.days * 86400 + td.seconds, td.microseconds * 1e-6)
    with pytest.raises(ValueError):
        _calendar_seconds(_DATE.fullmatch(date), "24:00:00")
