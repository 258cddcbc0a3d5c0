"""The IMU clock against GNSS time, from the motion both sensors see.

A logger that stamps the IMU samples on its own clock (or late, after a buffer) leaves the
IMU and GNSS records offset in time by tens to hundreds of milliseconds; at 15 m/s every
10 ms is 15 cm of disagreement, which the filter then has to explain with attitude and
sensor errors.  The offset shows in the motion: the yaw rate the gyros measure is the rate
of change of the course the GNSS positions describe, and the horizontal specific force is
the horizontal acceleration of the track (plus a constant gravity leak from the tilt, which
the correlation ignores).

:func:`imu_time_offset` differentiates the GNSS positions (least-squares slope over a window,
no lag), smooths the IMU signals over the same span, and finds the shift that correlates
them best within ``max_shift`` (parabolic refinement of the peak); ``t_gnss = t_imu + offset``.
The GNSS velocities are not used: a receiver's velocity solution may lag its positions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from insproc import earth
from insproc.timeseries import moving_mean

__all__ = ["ClockOffset", "imu_time_offset", "gnss_velocity_latency"]


@dataclass(frozen=True)
class ClockOffset:
    """``offset`` [s] (t_gnss = t_imu + offset; None when the motion does not decide it),
    ``correlation`` at the peak, ``sigma`` [s] (from the peak's curvature and the number of
    independent epochs), ``epochs`` used, and a ``note`` when not decided."""

    offset: float | None
    correlation: float
    sigma: float | None
    epochs: int
    note: str = ""


def _slope(x: np.ndarray, t: np.ndarray, m: int, dt: float) -> np.ndarray:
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


def _track_velocity(t_g: np.ndarray, L_a, lambda_a, span: float):
    """North and east velocity of a GNSS track from its positions (least-squares slope over
    ``span``, no lag), the slope's half-width in epochs and the epoch interval."""
    dt_g = float(np.median(np.diff(t_g)))
    m = max(1, int(round(0.5 * span / dt_g)))
    L = np.unwrap(np.asarray(L_a, float))
    lam = np.unwrap(np.asarray(lambda_a, float))
    R_N, R_E = earth.radii_of_curvature(float(np.median(L)))
    v_n = _slope((L - L[0]) * R_N, t_g, m, dt_g)
    v_e = _slope((lam - lam[0]) * R_E * np.cos(float(np.median(L))), t_g, m, dt_g)
    return v_n, v_e, m, dt_g


def _corr_rows(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Correlation coefficient of every row of ``A`` (m, k) with ``b`` (k,), over the pairs
    finite in both (NaN with fewer than 20 pairs or no spread)."""
    ok = np.isfinite(A) & np.isfinite(b)[None, :]
    n = np.count_nonzero(ok, axis=1)
    nn = np.maximum(n, 1)
    Az = np.where(ok, A, 0.0)
    bz = np.where(ok, b[None, :], 0.0)
    da = np.where(ok, Az - (Az.sum(axis=1) / nn)[:, None], 0.0)
    db = np.where(ok, bz - (bz.sum(axis=1) / nn)[:, None], 0.0)
    d = np.sqrt(np.einsum("ij,ij->i", da, da) * np.einsum("ij,ij->i", db, db))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(d > 0, np.einsum("ij,ij->i", da, db) / np.where(d > 0, d, 1.0), np.nan)
    r[n < 20] = np.nan
    return r


def imu_time_offset(t_imu: np.ndarray, omega_ib_b: np.ndarray, f_ib_b: np.ndarray,
                    t_gnss: np.ndarray, L_a: np.ndarray, lambda_a: np.ndarray, *,
                    max_shift: float = 1.0, step: float = 0.005,
                    spans: tuple[float, ...] = (1.0, 2.0, 4.0, 8.0), min_speed: float = 2.0,
                    min_correlation: float = 0.6) -> ClockOffset:
    """Offset of the IMU clock against GNSS time from the vehicle's motion.

    Parameters
    ----------
    t_imu : (n,) IMU sample times [s]; omega_ib_b, f_ib_b : (n, 3) rates and specific force,
        body frame with z down (FRD: the yaw rate is about z) [rad/s, m/s^2].
    t_gnss, L_a, lambda_a : (k,) GNSS epochs [s] and positions [rad].
    max_shift : largest offset searched [s]; step : search grid [s]; spans : differentiation
        windows of the GNSS positions tried [s] (the one that correlates best is used: short
        for centimetre positions, long for metre ones); min_speed : epochs slower than this
        are left out (the course is undefined) [m/s]; min_correlation : below it the offset
        is undecided.
    """
    best = None
    for span in spans:
        est = _offset_for_span(t_imu, omega_ib_b, f_ib_b, t_gnss, L_a, lambda_a, max_shift, step,
                               span, min_speed, min_correlation)
        if best is None or (est.offset is not None and (best.offset is None
                                                        or est.correlation > best.correlation)):
            best = est
        elif best.offset is None and est.correlation > best.correlation:
            best = est
    return best


def _offset_for_span(t_imu, omega_ib_b, f_ib_b, t_gnss, L_a, lambda_a, max_shift, step, span,
                     min_speed, min_correlation) -> ClockOffset:
    t_g = np.asarray(t_gnss, float)
    if t_g.size < 40:
        return ClockOffset(None, 0.0, None, int(t_g.size), "fewer than 40 GNSS epochs")
    v_n, v_e, m, dt_g = _track_velocity(t_g, L_a, lambda_a, span)
    speed = np.hypot(v_n, v_e)
    a_n, a_e = _slope(v_n, t_g, m, dt_g), _slope(v_e, t_g, m, dt_g)
    course_rate = (v_n * a_e - v_e * a_n) / np.where(speed > 0, speed * speed, np.nan)
    a_h = np.hypot(a_n, a_e)
    moving = speed >= min_speed
    course_rate[~moving] = np.nan
    a_h[~moving] = np.nan
    # the IMU signals smoothed over the span of the two GNSS differentiations
    t_i = np.asarray(t_imu, float)
    dt_i = float(np.median(np.diff(t_i)))
    n_avg = max(1, int(round(2 * m * dt_g / dt_i)))
    yaw = moving_mean(np.asarray(omega_ib_b, float)[:, 2], n_avg)
    f_h = moving_mean(np.hypot(f_ib_b[:, 0], f_ib_b[:, 1]), n_avg)
    def rho_of(shifts: np.ndarray) -> np.ndarray:
        """Mean of the yaw-rate and the horizontal-force correlations at each shift (the
        finite ones), all shifts at once."""
        T = (t_g[None, :] - shifts[:, None]).ravel()
        x_y = np.interp(T, t_i, yaw, left=np.nan, right=np.nan).reshape(shifts.size, -1)
        x_a = np.interp(T, t_i, f_h, left=np.nan, right=np.nan).reshape(shifts.size, -1)
        pair = np.vstack([_corr_rows(x_y, course_rate), _corr_rows(x_a, a_h)])
        fin = np.isfinite(pair)
        k = fin.sum(axis=0)
        return np.where(k > 0, np.where(fin, pair, 0.0).sum(axis=0) / np.maximum(k, 1), np.nan)

    used = int(np.count_nonzero(np.isfinite(course_rate)))
    # a coarse search over +-max_shift, then the step grid around its best shift
    coarse = np.arange(-max_shift, max_shift + 2.0 * step, 4.0 * step)
    rho_c = rho_of(coarse)
    if not np.any(np.isfinite(rho_c)):
        return ClockOffset(None, 0.0, None, used, "no overlap of moving GNSS epochs with the IMU")
    kc = int(np.nanargmax(rho_c))
    if kc == 0 or kc == coarse.size - 1:
        return ClockOffset(None, float(rho_c[kc]), None, used,
                           f"the best shift is at the edge of +-{max_shift} s")
    shifts = coarse[kc] + step * np.arange(-4, 5)
    rho = rho_of(shifts)
    k = int(np.nanargmax(rho))
    peak = float(rho[k])
    if peak < min_correlation:
        return ClockOffset(None, peak, None, used,
                           f"the motion correlates too little (peak {peak:.2f} < {min_correlation})")
    if k == 0 or k == shifts.size - 1 or not np.all(np.isfinite(rho[k - 1:k + 2])):
        return ClockOffset(None, peak, None, used, "no clear peak of the correlation")
    y0, y1, y2 = rho[k - 1], rho[k], rho[k + 1]
    curv = y0 - 2 * y1 + y2
    frac = 0.5 * (y0 - y2) / curv if curv < 0 else 0.0
    offset = float(shifts[k] + frac * step)
    # the peak's width against the number of independent epochs (one per differentiation span)
    n_indep = max(1.0, used * dt_g / (2 * m * dt_g))
    sigma = float(np.sqrt(max(1e-12, (1 - peak * peak) / n_indep) / max(-curv / step**2, 1e-12)))
    return ClockOffset(offset, peak, max(sigma, step / 2), used)


def gnss_velocity_latency(t_gnss: np.ndarray, L_a: np.ndarray, lambda_a: np.ndarray,
                          v_ea_n: np.ndarray, *, max_latency: float = 0.5, step: float = 0.005,
                          span: float = 1.0, min_speed: float = 2.0) -> ClockOffset:
    """How long before its time stamp a receiver's velocity describes the motion.

    A receiver that filters its velocity (a Kalman filter with a dynamics model, as RTKLIB's)
    reports the velocity of a moment before the epoch of its position.  The reported
    horizontal velocity is compared with the positions' slope (least squares over ``span``,
    no lag) shifted by each candidate latency in [0, ``max_latency``]; the latency with the
    smallest RMS difference over the moving epochs, parabolically refined, is returned as
    ``offset`` (``v_reported(t) = v(t - offset)``); ``correlation`` is the fraction of the
    velocity differences' variance it removes.
    """
    t_g = np.asarray(t_gnss, float)
    v = np.asarray(v_ea_n, float)
    if t_g.size < 40 or v.ndim != 2 or not np.any(np.isfinite(v[:, 0])):
        return ClockOffset(None, 0.0, None, int(t_g.size), "fewer than 40 GNSS epochs with velocities")
    v_n, v_e, _, _ = _track_velocity(t_g, L_a, lambda_a, span)
    moving = (np.hypot(v_n, v_e) >= min_speed) & np.all(np.isfinite(v[:, :2]), axis=1)
    if np.count_nonzero(moving) < 40:
        return ClockOffset(None, 0.0, None, int(np.count_nonzero(moving)), "too few moving epochs")
    lags = np.arange(0.0, max_latency + 0.5 * step, step)
    rms = np.full(lags.size, np.nan)
    for j, lag in enumerate(lags):
        pn = np.interp(t_g - lag, t_g, v_n, left=np.nan, right=np.nan)
        pe = np.interp(t_g - lag, t_g, v_e, left=np.nan, right=np.nan)
        d = np.hypot(v[:, 0] - pn, v[:, 1] - pe)[moving]
        d = d[np.isfinite(d)]
        rms[j] = np.sqrt(np.mean(d * d)) if d.size >= 20 else np.nan
    k = int(np.nanargmin(rms))
    frac = 0.0
    if 0 < k < lags.size - 1 and np.all(np.isfinite(rms[k - 1:k + 2])):
        y0, y1, y2 = rms[k - 1] ** 2, rms[k] ** 2, rms[k + 1] ** 2
        curv = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / curv if curv > 0 else 0.0
    latency = float(lags[k] + frac * step)
    explained = float(1.0 - (rms[k] / rms[0]) ** 2) if rms[0] > 0 else 0.0
    note = "" if 0 < k < lags.size - 1 else f"at the edge of [0, {max_latency}] s"
    return ClockOffset(latency if not note else None, explained, step, int(np.count_nonzero(moving)),
                       note)
