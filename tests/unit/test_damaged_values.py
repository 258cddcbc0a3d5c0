"""Values no sensor can report are damaged records (left out, severity error); a GNSS
outlier a receiver can report stays a warning."""

import math

import numpy as np
import pytest

from insproc.integrity.inputs import H_MAX, MAG_MAX_T, check_gnss, check_mag
from insproc.units import DEG


def _track(n=60):
    t = np.arange(n, dtype=float)
    L = np.full(n, 45.0 * DEG) + t * 1e-7          # ~0.6 m/s north
    lam = np.full(n, 7.0 * DEG)
    h = np.full(n, 250.0)
    return t, L, lam, h


@pytest.mark.parametrize("column, value, channel", [
    (1, 1e308, "lon"), (1, 400.0 * DEG, "lon"), (2, 1e7, "height"), (2, -5e4, "height")])
def test_impossible_fixes_are_damaged_records(column, value, channel):
    t, L, lam, h = _track()
    cols = [L, lam, h]
    cols[column][30] = value
    events = check_gnss(t, *cols, sigma_r_n=np.full((t.size, 3), 0.5))
    out = [e for e in events if e.type == "out_of_range"]
    assert len(out) == 1 and out[0].channel == channel
    assert out[0].severity == "error" and out[0].action == "excluded" and out[0].samples == 1
    assert not [e for e in events if e.type == "gnss_outlier"]     # not tested twice


def test_a_multipath_jump_is_an_outlier_not_damage():
    t, L, lam, h = _track()
    lam[30] += 50.0 / (6378137.0 * math.cos(45.0 * DEG))          # 50 m east for one epoch
    events = check_gnss(t, L, lam, h, sigma_r_n=np.full((t.size, 3), 0.5))
    assert not [e for e in events if e.type == "out_of_range"]
    jumps = [e for e in events if e.type == "gnss_outlier"]
    assert len(jumps) == 1 and jumps[0].severity == "warning"


def test_heights_of_real_flights_are_kept():
    t, L, lam, h = _track()
    h[:] = 0.9 * H_MAX
    assert not [e for e in check_gnss(t, L, lam, h) if e.type == "out_of_range"]


def test_a_magnetometer_beyond_any_range_is_damaged():
    t = np.arange(100) / 10.0
    m = np.tile([2e-5, 0.0, 4.3e-5], (100, 1))
    m[50] = [1e308, 0.0, 0.0]
    m[60] = [0.0, 2.0 * MAG_MAX_T, 0.0]
    out = [e for e in check_mag(t, m) if e.type == "out_of_range"]
    assert sum(e.samples for e in out) == 2 and all(e.severity == "error" for e in out)
