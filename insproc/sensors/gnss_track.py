"""Velocities of a GNSS track from its positions: the least-squares slope over a window.

A log whose GNSS gives positions only (a ROS ``sensor_msgs/NavSatFix`` without a twist, a CSV
with position columns) still shows the motion: the slope of a straight line fitted by least
squares to the 2m + 1 positions around each epoch (no lag) is the mean velocity over the
window.  For white position noise of 1-sigma ``sigma_r`` at interval ``dt`` its 1-sigma is

    sigma_v = sigma_r / (dt sqrt(sum_k k^2)) = sqrt(12) sigma_r / (dt sqrt(n (n^2 - 1)))
            ~ sqrt(12) sigma_r / (T sqrt(n)),     n = 2m + 1, T = 2m dt,

and the errors of epochs closer than the window are correlated (they share positions):
over a stretch of duration S there are about ``S / T + 1`` independent ones.  Integrated
over a longer interval the slope velocities telescope to the difference of two smoothed
positions at its ends, each with 1-sigma ``sigma_r sqrt(sum_l w_l^2)``
(:func:`slope_end_sigma`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from insproc import earth
from insproc.timeseries import GnssData

__all__ = ["PositionVelocity", "mean_slope_gain", "slope", "slope_end_sigma", "slope_sigma",
           "span_for_speed", "track_velocity", "velocity_from_positions"]

#: Spans tried for a track velocity, shortest first [s].
SPANS_S = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0)
#: Position 1-sigma where the log declares none [m] (gnss.sigma's default).
DEFAULT_SIGMA_R = 1.0


def slope(x: np.ndarray, t: np.ndarray, m: int, dt: float) -> np.ndarray:
    """Least-squares slope over 2m + 1 samples at interval dt (NaN within m of the ends and
    where the window spans a gap in ``t``)."""
    k = np.arange(-m, m + 1, dtype=float)
    kernel = k[::-1] / (np.sum(k * k) * dt)
    out = np.full(x.shape, np.nan)
    if x.size > 2 * m:
        out[m:-m] = np.convolve(x, kernel, mode="valid")
        gap = (t[2 * m:] - t[:-2 * m]) > (2 * m + 0.5) * dt
        out[m:-m][gap] = np.nan
    return out


def track_velocity(t_g: np.ndarray, L_a, lambda_a, span: float):
    """North and east velocity of a GNSS track from its positions (least-squares slope over
    ``span``, no lag), the slope's half-width in epochs and the epoch interval."""
    dt_g = float(np.median(np.diff(t_g)))
    m = max(1, round(0.5 * span / dt_g))
    L = np.unwrap(np.asarray(L_a, float))
    lam = np.unwrap(np.asarray(lambda_a, float))
    R_N, R_E = earth.radii_of_curvature(float(np.median(L)))
    v_n = slope((L - L[0]) * R_N, t_g, m, dt_g)
    v_e = slope((lam - lam[0]) * R_E * np.cos(float(np.median(L))), t_g, m, dt_g)
    return v_n, v_e, m, dt_g


def slope_sigma(sigma_r, m: int, dt: float):
    """1-sigma of the least-squares slope over 2m + 1 positions of 1-sigma ``sigma_r`` at
    interval ``dt`` (white noise) [m/s]."""
    k = np.arange(-m, m + 1, dtype=float)
    return np.asarray(sigma_r, dtype=float) / (dt * np.sqrt(float(np.sum(k * k))))


def slope_end_sigma(sigma_r, m: int):
    """1-sigma of the smoothed position that the slope velocities, summed over an interval
    longer than their window, leave at each of its ends [m].

    The sum over epochs of the slope kernel ``k / sum(k^2)`` weighs the positions near an end
    by ``w_l = sum_(j >= l) j / sum(k^2)``, l = -m .. m, weights that add up to one."""
    k = np.arange(-m, m + 1, dtype=float)
    w = np.cumsum((k / np.sum(k * k))[::-1])[::-1]
    return np.asarray(sigma_r, dtype=float) * float(np.sqrt(np.sum(w * w)))


def mean_slope_gain(m: int, n: int) -> float:
    """1-sigma of the mean of ``n`` consecutive slope velocities (half-width ``m``) over that
    of one, for white position noise.

    The mean is a weighted sum of the positions, the kernels of the epochs added: those of
    overlapping windows cancel inside the stretch, so that over ``n`` epochs well beyond the
    window it is about the difference of the smoothed positions at the two ends over the
    duration (``sqrt(2) slope_end_sigma / (n dt)``), far below one slope over
    ``sqrt(S / T + 1)``."""
    n = max(1, int(n))
    k = np.arange(-m, m + 1, dtype=float)
    kernel = k / np.sum(k * k)
    c = np.zeros(n + 2 * m)
    for i in range(n):
        c[i:i + 2 * m + 1] += kernel
    return float(np.linalg.norm(c) / (n * np.linalg.norm(kernel)))


def _sigma_r(gnss: GnssData) -> np.ndarray:
    """Horizontal position 1-sigma per axis at each epoch [m] (DEFAULT_SIGMA_R where absent)."""
    if gnss.sigma_r_n is None:
        return np.full(len(gnss), DEFAULT_SIGMA_R)
    s = np.sqrt(0.5 * (gnss.sigma_r_n[:, 0] ** 2 + gnss.sigma_r_n[:, 1] ** 2))
    ok = np.isfinite(s) & (s > 0)
    fill = float(np.median(s[ok])) if ok.any() else DEFAULT_SIGMA_R
    return np.where(ok, s, fill)


def span_for_speed(gnss: GnssData, speed: float, share: float = 1.0 / 3.0,
                   longest: float = SPANS_S[-1]) -> float:
    """The shortest span of :data:`SPANS_S` (at most ``longest``) whose slope sigma is at most
    ``share`` of ``speed`` [m/s] (a course good to ``share`` rad); ``longest`` when none is."""
    if len(gnss) < 3:
        return float(longest)
    dt = float(np.median(np.diff(gnss.time)))
    s_r = float(np.median(_sigma_r(gnss)))
    spans = [s for s in SPANS_S if s <= longest] or [float(longest)]
    for span in spans:
        m = max(1, round(0.5 * span / dt))
        if float(slope_sigma(s_r, m, dt)) <= share * speed:
            return float(span)
    return float(spans[-1])


@dataclass(frozen=True)
class PositionVelocity:
    """GNSS velocities from the positions' slope.

    gnss : the GNSS log with ``v_ea_n`` and ``sigma_v_n`` filled in (NaN near the ends and
    across gaps); span : the window [s]; m : its half-width in epochs; dt : the epoch
    interval [s]; sigma_r : the median horizontal position 1-sigma used [m]; line : what was
    done, for the notes.
    """

    gnss: GnssData
    span: float
    m: int
    dt: float
    sigma_r: float
    line: str


def velocity_from_positions(gnss: GnssData, span: float) -> PositionVelocity:
    """NED velocities of a GNSS log from its positions: the least-squares slope over
    ``span`` [s] (no lag), each with its 1-sigma from the position sigmas (module docstring;
    the positions' own sigma in the window, taken as white)."""
    t = np.asarray(gnss.time, dtype=float)
    v_n, v_e, m, dt = track_velocity(t, gnss.L_a, gnss.lambda_a, span)
    v_d = -slope(np.asarray(gnss.h_a, dtype=float), t, m, dt)
    s_h = _sigma_r(gnss)
    if gnss.sigma_r_n is not None and np.any(np.isfinite(gnss.sigma_r_n[:, 2])):
        s_d = np.where(np.isfinite(gnss.sigma_r_n[:, 2]), gnss.sigma_r_n[:, 2], 2.0 * s_h)
    else:
        s_d = 2.0 * s_h
    # the sigma of the positions in each window (their rms), through the slope
    k = np.ones(2 * m + 1) / (2 * m + 1)
    rms_h = np.sqrt(np.convolve(s_h**2, k, mode="same"))
    rms_d = np.sqrt(np.convolve(s_d**2, k, mode="same"))
    sv_h = slope_sigma(rms_h, m, dt)
    sv_d = slope_sigma(rms_d, m, dt)
    v = np.column_stack([v_n, v_e, v_d])
    bad = ~np.all(np.isfinite(v), axis=1)
    sig = np.column_stack([sv_h, sv_h, sv_d])
    sig[bad] = np.nan
    v[bad] = np.nan
    s_r = float(np.median(s_h))
    line = (f"GNSS velocities from the positions (no velocities in the log): least-squares "
            f"slope over {2 * m * dt:.2g} s ({2 * m + 1} epochs), sigma "
            f"{float(np.median(sv_h)):.2g} m/s per axis from the position sigma {s_r:.2g} m")
    return PositionVelocity(gnss=replace(gnss, v_ea_n=v, sigma_v_n=sig), span=float(2 * m * dt),
                            m=int(m), dt=float(dt), sigma_r=s_r, line=line)
