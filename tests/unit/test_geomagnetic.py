"""insproc.geomagnetic: the World Magnetic Model against NOAA's published WMM2025 test values,
unit conversions, model choice by date, validity flags, and decimal years.

Reference values
----------------
REPORT_TABLE: "Test Values for WMM2025" (NOAA NCEI, December 2024; WMM2025testvalues.pdf, the
table of the WMM2025 technical report: 80N 0E, 0N 120E, 80S 240E at 0 and 100 km, 2025.0 and
2027.5).  Copied here as reproduced in the GeoMagSharp project's validation test
(StreckerCM/GeoMagSharp, tests/GeoMagSharp.Tests/WMM2025ValidationTest.cs); its D column was
checked against four other independent reproductions of the same table.  Values rounded to
0.1 nT and 0.01 deg.

TEST_VALUES_FILE: rows of NOAA's WMM2025_TEST_VALUES.txt (100 points, 2025.0 to 2029.5, as
shipped in NOAA/CIRES's own package repository, CIRES-Geomagnetism/wmm,
wmm/WMM2025_FINAL_TEST_VALUES.txt).  Values rounded to 1 nT and 0.01 deg.
"""

from __future__ import annotations

import datetime as dt
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from insproc import geomagnetic as gm

# Tolerances: half a unit of the last published digit, plus 10 % margin.
ATOL_REPORT_NT = 0.055          # table rounded to 0.1 nT
ATOL_REPORT_DEG = 0.0055        # table rounded to 0.01 deg
ATOL_FILE_NT = 0.55             # file rounded to 1 nT
ATOL_FILE_DEG = 0.0055          # file rounded to 0.01 deg
ATOL_CONSISTENCY = 1e-12        # rad, relative: float64 closed forms

NT = 1e-9

#   year    h_km  lat  lon   X        Y        Z         H        F        I       D
REPORT_TABLE = [
    (2025.0, 0, 80, 0, 6521.6, 145.9, 54791.5, 6523.2, 55178.5, 83.21, 1.28),
    (2025.0, 0, 0, 120, 39677.8, -109.6, -10580.2, 39677.9, 41064.3, -14.93, -0.16),
    (2025.0, 0, -80, 240, 6117.5, 15751.9, -52022.5, 16898.1, 54698.2, -72.00, 68.78),
    (2025.0, 100, 80, 0, 6216.0, 92.4, 52598.8, 6216.7, 52964.9, 83.26, 0.85),
    (2025.0, 100, 0, 120, 37688.6, -96.2, -10152.1, 37688.7, 39032.1, -15.08, -0.15),
    (2025.0, 100, -80, 240, 5907.6, 14780.3, -49540.7, 15917.1, 52035.0, -72.19, 68.21),
    (2027.5, 0, 80, 0, 6500.8, 294.5, 54869.4, 6507.5, 55253.9, 83.24, 2.59),
    (2027.5, 0, 0, 120, 39701.6, -167.4, -10381.8, 39702.0, 41036.9, -14.65, -0.24),
    (2027.5, 0, -80, 240, 6200.7, 15730.3, -51783.7, 16908.3, 54474.2, -71.92, 68.49),
    (2027.5, 100, 80, 0, 6196.7, 233.8, 52670.5, 6201.1, 53034.3, 83.29, 2.16),
    (2027.5, 100, 0, 120, 37711.5, -148.7, -9969.8, 37711.8, 39007.4, -14.81, -0.23),
    (2027.5, 100, -80, 240, 5984.0, 14760.1, -49317.7, 15927.0, 51825.7, -72.10, 67.93),
]

#   year    h_km lat   lon    D        I       H      X      Y       Z       F
TEST_VALUES_FILE = [
    (2025.0, 28, 89, -121, -99.77, 88.47, 1504, -255, -1482, 56194, 56214),
    (2025.0, 65, 43, 93, 0.50, 64.10, 24301, 24300, 211, 50038, 55627),
    (2025.0, 3, -50, -103, 27.96, -54.89, 22106, 19527, 10363, -31438, 38432),
    (2025.5, 69, 38, -144, 12.93, 56.97, 23096, 22511, 5168, 35526, 42374),
    (2025.5, 50, -70, -133, 57.21, -71.94, 16657, 9022, 14002, -51085, 53732),
    (2026.0, 83, 86, -46, -30.61, 86.84, 3000, 2582, -1528, 54279, 54362),
    (2026.5, 12, -79, 115, -137.58, -77.37, 13023, -9614, -8786, -58104, 59546),
    (2027.0, 54, 54, 178, 0.63, 65.46, 20617, 20616, 225, 45150, 49634),
    (2027.5, 0, -13, -59, -17.49, -15.26, 22401, 21366, -6733, -6112, 23220),
    (2028.0, 75, 79, 125, -18.59, 87.42, 2582, 2448, -823, 57309, 57367),
    (2028.5, 11, 34, 0, 1.57, 46.77, 29089, 29078, 798, 30946, 42471),
    (2029.0, 50, 87, -154, -73.48, 89.07, 907, 258, -869, 55992, 56000),
    (2029.0, 57, 34, -13, -1.89, 45.74, 28257, 28242, -933, 28997, 40489),
    (2029.5, 64, 22, -132, 10.23, 43.76, 26015, 25601, 4620, 24914, 36021),
]


def _field(year, h_km, lat_deg, lon_deg):
    return gm.geomagnetic_field(math.radians(lat_deg), math.radians(lon_deg), h_km * 1000.0, year)


@pytest.mark.parametrize("row", REPORT_TABLE, ids=lambda r: f"{r[0]}-{r[1]}km-{r[2]}N-{r[3]}E")
def test_wmm2025_report_test_values(row):
    year, h_km, lat, lon, X, Y, Z, H, F, I_deg, D_deg = row
    f = _field(year, h_km, lat, lon)
    assert f.model == "WMM-2025" and f.within_validity
    np.testing.assert_allclose(f.field_ned_T / NT, [X, Y, Z], rtol=0, atol=ATOL_REPORT_NT)
    assert f.horizontal_intensity / NT == pytest.approx(H, abs=ATOL_REPORT_NT)
    assert f.intensity / NT == pytest.approx(F, abs=ATOL_REPORT_NT)
    assert math.degrees(f.inclination) == pytest.approx(I_deg, abs=ATOL_REPORT_DEG)
    assert math.degrees(f.declination) == pytest.approx(D_deg, abs=ATOL_REPORT_DEG)


@pytest.mark.parametrize("row", TEST_VALUES_FILE, ids=lambda r: f"{r[0]}-{r[2]}N-{r[3]}E")
def test_wmm2025_test_values_file(row):
    year, h_km, lat, lon, D_deg, I_deg, H, X, Y, Z, F = row
    f = _field(year, h_km, lat, lon)
    assert math.degrees(f.declination) == pytest.approx(D_deg, abs=ATOL_FILE_DEG)
    assert math.degrees(f.inclination) == pytest.approx(I_deg, abs=ATOL_FILE_DEG)
    np.testing.assert_allclose(f.field_ned_T / NT, [X, Y, Z], rtol=0, atol=ATOL_FILE_NT)
    assert f.horizontal_intensity / NT == pytest.approx(H, abs=ATOL_FILE_NT)
    assert f.intensity / NT == pytest.approx(F, abs=ATOL_FILE_NT)


def test_units_are_si_in_and_out():
    """Height in metres, angles in radians, field in tesla; 240 E is -120 E."""
    a = gm.geomagnetic_field(math.radians(-80), math.radians(240), 100e3, 2025.0)
    b = gm.geomagnetic_field(math.radians(-80), math.radians(-120), 100e3, 2025.0)
    np.testing.assert_allclose(a.field_ned_T, b.field_ned_T, rtol=1e-12, atol=0)
    assert 1e-5 < a.intensity < 1e-4                                 # tens of uT, in T
    ground = gm.geomagnetic_field(math.radians(-80), math.radians(240), 0.0, 2025.0)
    assert ground.intensity > a.intensity                            # 100 km up is weaker


@settings(max_examples=60, deadline=None)
@given(lat=st.floats(-89.0, 89.0), lon=st.floats(-180.0, 360.0), h=st.floats(-500.0, 20e3),
       year=st.floats(2010.0, 2029.99))
def test_angles_and_intensity_are_consistent_with_the_vector(lat, lon, h, year):
    f = gm.geomagnetic_field(math.radians(lat), math.radians(lon), h, year)
    X, Y, Z = f.field_ned_T
    assert f.declination == pytest.approx(math.atan2(Y, X), abs=ATOL_CONSISTENCY)
    assert f.inclination == pytest.approx(math.atan2(Z, math.hypot(X, Y)), abs=ATOL_CONSISTENCY)
    assert f.intensity == pytest.approx(math.sqrt(X * X + Y * Y + Z * Z), rel=ATOL_CONSISTENCY)
    assert f.horizontal_intensity == pytest.approx(math.hypot(X, Y), rel=ATOL_CONSISTENCY)
    # and the vector from the angles (the simulator's form)
    ci, si = math.cos(f.inclination), math.sin(f.inclination)
    rebuilt = f.intensity * np.array([ci * math.cos(f.declination), ci * math.sin(f.declination), si])
    np.testing.assert_allclose(rebuilt, f.field_ned_T, rtol=0, atol=1e-12 * f.intensity)


def test_the_convenience_functions_agree_with_the_record():
    args = (math.radians(51.5), math.radians(-0.13), 30.0, 2025.4)
    f = gm.geomagnetic_field(*args)
    np.testing.assert_array_equal(gm.field_ned(*args), f.field_ned_T)
    assert gm.declination(*args) == f.declination
    assert gm.inclination(*args) == f.inclination
    assert gm.intensity(*args) == f.intensity
    assert "WMM-2025" in f.describe() and "deg" in f.describe()


@pytest.mark.parametrize("year,model", [
    (2012.3, "WMM-2010"), (2015.0, "WMM-2015v2"), (2019.99, "WMM-2015v2"), (2020.0, "WMM-2020"),
    (2024.99, "WMM-2020"), (2025.0, "WMM-2025"), (2029.99, "WMM-2025")])
def test_the_model_is_chosen_by_the_date(year, model):
    f = gm.geomagnetic_field(math.radians(45.0), 0.0, 0.0, year)
    assert f.model == model
    assert f.valid_from <= year < f.valid_to
    assert f.within_validity and f.warning is None


@pytest.mark.parametrize("year,model", [(2031.5, "WMM-2025"), (2030.0, "WMM-2025"), (2005.0, "WMM-2010")])
def test_outside_the_life_span_it_still_computes_but_says_so(year, model):
    f = gm.geomagnetic_field(math.radians(45.0), 0.0, 0.0, year)
    assert f.model == model
    assert not f.within_validity
    assert "outside the life span" in f.warning and model in f.warning
    assert np.all(np.isfinite(f.field_ned_T)) and 2e-5 < f.intensity < 7e-5
    assert f.declination_sigma is None                # no error model outside the life span


def test_height_outside_the_model_and_polar_zones_are_flagged():
    high = gm.geomagnetic_field(math.radians(45.0), 0.0, 900e3, 2026.0)
    assert not high.within_validity and "850 km" in high.warning
    blackout = _field(2025.0, 28, 89, -121)            # H = 1504 nT in the test values
    assert blackout.within_validity and "blackout zone" in blackout.warning
    caution = _field(2026.0, 83, 86, -46)              # H = 3000 nT
    assert "caution zone" in caution.warning


def test_declination_sigma_is_the_wmm2025_error_model():
    f = gm.geomagnetic_field(math.radians(51.5), math.radians(-0.13), 30.0, 2026.0)
    H_nT = f.horizontal_intensity / NT
    expected = math.sqrt(0.26**2 + (5417.0 / H_nT) ** 2)            # deg, WMM2025 report
    assert math.degrees(f.declination_sigma) == pytest.approx(expected, rel=1e-12)
    assert math.degrees(f.inclination_sigma) == pytest.approx(0.20)
    assert f.intensity_sigma == pytest.approx(138e-9)


@pytest.mark.parametrize("bad", [(math.nan, 0.0, 0.0, 2026.0), (0.0, 0.0, math.inf, 2026.0),
                                 (math.radians(91.0), 0.0, 0.0, 2026.0)])
def test_bad_arguments_raise(bad):
    with pytest.raises(ValueError):
        gm.geomagnetic_field(*bad)


@pytest.mark.parametrize("value,expected", [
    (dt.date(2025, 1, 1), 2025.0),
    (dt.date(2024, 7, 2), 2024.5),                                   # 182 of 366 days
    (dt.date(2025, 7, 2), 2025.0 + 182 / 365),
    (dt.datetime(2025, 1, 1, 12, 0, 0), 2025.0 + 0.5 / 365),
    (dt.datetime(2025, 1, 1, 13, 0, 0, tzinfo=dt.timezone(dt.timedelta(hours=1))), 2025.0 + 0.5 / 365),
    ("2025-06-01", 2025.0 + 151 / 365),
    ("2025-01-01T12:00:00Z", 2025.0 + 0.5 / 365),
    (2027.25, 2027.25),
    (2027, 2027.0),
])
def test_decimal_year(value, expected):
    assert gm.decimal_year(value) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("bad", ["June 2025", "2025-13-01", 1850.0, math.nan, True, None])
def test_decimal_year_rejects_what_is_not_a_date(bad):
    with pytest.raises(ValueError):
        gm.decimal_year(bad)


def test_decimal_year_from_unix_and_gps():
    assert gm.decimal_year_from_unix(1735689600.0) == pytest.approx(2025.0, abs=1e-12)   # 2025-01-01
    # GPS week 2347 starts on 2024-12-29T00:00:00 GPS; 3 days + 18 leap seconds later is
    # 2025-01-01T00:00:00 UTC
    assert gm.decimal_year_from_gps(2347, 3 * 86400.0 + 18.0) == pytest.approx(2025.0, abs=1e-12)
    assert gm.decimal_year_from_gps(2347, 3 * 86400.0, leap_seconds=0) == pytest.approx(2025.0, abs=1e-12)


def test_repeated_calls_give_the_same_field():
    """The loaded model is cached and reused: no state leaks from one call into the next."""
    first = gm.field_ned(0.3, 0.2, 100.0, 2026.0)
    gm.field_ned(-1.2, 2.2, 5000.0, 2026.9)
    gm.field_ned(1.5, -2.2, 0.0, 2025.1)
    np.testing.assert_array_equal(gm.field_ned(0.3, 0.2, 100.0, 2026.0), first)
