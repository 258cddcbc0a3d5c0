"""The date of a log for the World Magnetic Model: time.date, else Unix (or continuous GPS)
IMU stamps; and the declination's source said as it is (default 0, not configured)."""

from __future__ import annotations

import datetime as dt
import math

import numpy as np
import pytest

from insproc import geomagnetic
from insproc.pipeline.align import declination_for, log_date
from insproc.pipeline.config import resolve_config

L, LAM, H = math.radians(52.2), math.radians(0.12), 30.0
T_UNIX = 1.7e9                                  # 2023-11-14 22:13:20 UTC
YEAR = 2023 + (dt.date(2023, 11, 14).timetuple().tm_yday - 1 + 22.2 / 24) / 365.0


def test_the_date_from_unix_stamps():
    cfg = resolve_config({})
    year, src = log_date(cfg, T_UNIX + np.arange(0.0, 200.0, 0.01))
    assert year == pytest.approx(YEAR, abs=1e-3) and "Unix" in src


def test_gps_stamps_give_the_date_and_clocks_from_zero_do_not():
    cfg = resolve_config({})
    gps = T_UNIX - 315964800.0 + 18.0                       # the same instant in GPS time
    year, _ = log_date(cfg, np.array([gps, gps + 100.0]))
    # read as Unix time it is 2013, as GPS time 2023: not decided, no date
    assert year is None or year == pytest.approx(YEAR, abs=1e-3)
    assert log_date(cfg, np.arange(0.0, 100.0, 0.01))[0] is None
    assert log_date(cfg, np.array([345600.0, 345700.0]))[0] is None    # seconds of week


def test_time_date_wins():
    cfg = resolve_config({"time": {"date": "2020-07-01"}})
    year, src = log_date(cfg, np.array([T_UNIX, T_UNIX + 1]))
    assert year == pytest.approx(2020.5, abs=0.01) and src == "time.date"


def test_auto_declination_uses_the_wmm_at_the_stamps_date():
    cfg = resolve_config({})
    D, _, source, wmm = declination_for(cfg, L, LAM, H, np.array([T_UNIX, T_UNIX + 100.0]))
    want = geomagnetic.geomagnetic_field(L, LAM, H, YEAR).declination
    assert wmm is not None and D == pytest.approx(want, abs=1e-6)
    assert abs(math.degrees(D)) > 0.3                      # not the default 0
    assert "IMU time stamps" in source


def test_the_default_declination_is_said_to_be_the_default():
    D, _, source, _ = declination_for(resolve_config({}), L, LAM, H, np.array([0.0, 10.0]))
    assert D == 0.0 and source == "mag.declination (default 0, not configured)"
    cfg = resolve_config({"mag": {"declination": "1.5 deg"}})
    D, _, source, _ = declination_for(cfg, L, LAM, H, np.array([0.0, 10.0]))
    assert D == pytest.approx(math.radians(1.5)) and source == "mag.declination (configured)"


def test_ahrs_and_pdr_take_the_date_of_unix_stamps_too():
    """`insproc ahrs` (its reference field) and `insproc pdr` (its declination) use the WMM
    at the date of Unix IMU stamps, as the alignment does, not the default 0."""
    from insproc.pipeline.ahrs import _field_reference

    cfg = resolve_config({"init": {"position": [52.2, 0.12, 30.0]}})
    t = T_UNIX + np.arange(0.0, 60.0, 0.01)
    ref, _, note = _field_reference(cfg, True, t)
    wmm = geomagnetic.geomagnetic_field(L, LAM, H, YEAR)
    assert ref.declination == pytest.approx(wmm.declination, abs=math.radians(0.01))
    assert abs(ref.declination) > math.radians(0.3) and "Unix" in note
    ref0, _, note0 = _field_reference(cfg, True, np.arange(0.0, 60.0, 0.01))
    assert ref0.declination == 0.0 and "default 0, not configured" in note0
