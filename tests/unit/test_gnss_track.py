"""Velocities from GNSS positions (insproc.sensors.gnss_track): the slope and its sigmas against
Monte-Carlo draws of white position noise on a straight track."""

from __future__ import annotations

import numpy as np
import pytest

from insproc import earth
from insproc.sensors.gnss_track import (mean_slope_gain, slope, slope_end_sigma, slope_sigma,
                                    velocity_from_positions)
from insproc.timeseries import GnssData

DT = 0.25
M = 8
SIGMA_R = 1.5


@pytest.fixture(scope="module")
def draws():
    """2000 noise draws of 200 epochs (a line at 1.3 m/s plus white noise)."""
    rng = np.random.default_rng(11)
    t = DT * np.arange(200)
    x = 1.3 * t + rng.normal(0.0, SIGMA_R, (2000, t.size))
    v = np.array([slope(row, t, M, DT) for row in x])
    return t, v


def test_slope_is_unbiased_and_its_sigma_is_the_line_fits(draws):
    _, v = draws
    inner = v[:, M:-M]
    assert np.mean(inner) == pytest.approx(1.3, abs=0.01)
    measured = float(np.std(inner[:, 50]))
    predicted = float(slope_sigma(SIGMA_R, M, DT))
    n, T = 2 * M + 1, 2 * M * DT
    assert predicted == pytest.approx(np.sqrt(12.0) * SIGMA_R / (T * np.sqrt(n)), rel=0.1)
    assert measured == pytest.approx(predicted, rel=0.05)


@pytest.mark.parametrize("n", [5, 40, 120])
def test_mean_of_slopes_averages_down_by_the_gain(draws, n):
    _, v = draws
    mean = np.mean(v[:, 20:20 + n], axis=1)
    assert float(np.std(mean)) == pytest.approx(mean_slope_gain(M, n) * float(slope_sigma(SIGMA_R, M, DT)),
                                                rel=0.06)


def test_summed_slopes_leave_the_end_sigma(draws):
    _, v = draws
    d = np.sum(v[:, 20:140], axis=1) * DT          # 30 s, far beyond the 4 s window
    assert float(np.std(d)) == pytest.approx(np.sqrt(2.0) * slope_end_sigma(SIGMA_R, M), rel=0.06)


def test_velocity_from_positions_of_a_gnss_log():
    rng = np.random.default_rng(2)
    t = DT * np.arange(400)
    L0, lam0 = np.radians(48.0), np.radians(11.0)
    R_N, R_E = earth.radii_of_curvature(L0)
    n, e = 0.8 * t + rng.normal(0, 0.5, t.size), -0.6 * t + rng.normal(0, 0.5, t.size)
    g = GnssData(time=t, L_a=L0 + n / R_N, lambda_a=lam0 + e / (R_E * np.cos(L0)),
                 h_a=np.full(t.size, 500.0), sigma_r_n=np.tile([0.5, 0.5, 1.0], (t.size, 1)))
    pv = velocity_from_positions(g, 4.0)
    ok = np.isfinite(pv.gnss.v_ea_n[:, 0])
    assert pv.span == pytest.approx(4.0)
    err = pv.gnss.v_ea_n[ok, :2] - [0.8, -0.6]
    assert np.std(err, axis=0) == pytest.approx(pv.gnss.sigma_v_n[ok][0, :2], rel=0.2)
    assert abs(float(np.mean(err[:, 0]))) < 0.05
