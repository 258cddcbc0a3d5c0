"""The IMU clock against GNSS time, from the motion both sensors see.

A logger that stamps the IMU samples on its own clock (or late, after a buffer) leaves the
IMU and GNSS records offset in time by tens of milliseconds to seconds (or by a whole epoch:
a tick counter, UTC against GPS time); at 15 m/s every 10 ms is 15 cm of disagreement, which
the filter then has to explain with attitude and sensor errors.  The offset shows in the
motion: the yaw rate the gyros measure about the down axis is the rate of change of the
GNSS course (positive in right turns, both in a north-east-down frame), and the horizontal
specific force is the horizontal acceleration of the track (plus a constant gravity leak
from the tilt, which the correlation ignores).

:func:`motion_time_offset` is the one estimator (``inspect`` and ``imu.estimate_time_offset``
call it).  For each GNSS source (the receiver's velocities and the positions' least-squares
slope, no lag) and differentiation span it

1. forms the course rate ``(v_N a_E - v_E a_N) / v^2`` and the horizontal acceleration
   ``|a_h|`` over the epochs where the antenna moves; the moving threshold comes from the
   log (a quarter of its brisk speed, at least three times its velocity noise, within
   0.2 .. 2 m/s: :func:`moving_speed_threshold`), so a walker at 1.3 m/s counts as moving;
2. smooths the IMU yaw rate and horizontal specific force over the same span (the gait's
   oscillation, at 1.6-2 Hz, averages out) and correlates them with the GNSS signals at every
   lag of a grid (masked normalised cross-correlation by FFT; every lag of the overlap, or
   ``+-max_shift``);
3. combines the two signals weighted by how far each one's own peak stands out, keeping the
   sign: the yaw rate correlates *positively* with the course rate at the true offset, so a
   negative peak is no match (it is what a mirrored axis or a lag half a turn away gives);
4. refines the peak at the GNSS epochs (parabola through the best three shifts), then matches
   the integrated yaw rate with the GNSS course itself around it (least squares over
   stretches of moving epochs, each with its own heading offset and gyro-bias slope, both
   smoothed over a second twice so that a walker's sway at the stride frequency cancels:
   the rates' peak is biased by the sway's phase in the turns), combined with the
   horizontal force's own peak (a car's sideslip biases the heading match, not the force).

The confidence compares the peak with the correlations at the other lags: ``z``, the peak's
distance from their median in robust standard deviations, and the gap to the second-best
peak more than a few seconds away.  The sigma is the larger of the curvature bound
``sigma^2 = (1 - rho^2) / (N rho |rho''|)`` (N independent epochs, one per smoothing span)
and half the difference of the two halves of the log, and at least the scatter of the other
decided differentiation spans' offsets about it (few turns: the noise distorts their shape
differently in each bandwidth).  The decided candidate of smallest sigma is returned (its sigma at least half its difference from the other GNSS source's,
when the two disagree beyond their sigmas); ``t_gnss = t_imu + offset``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from insproc import earth
from insproc.sensors.gnss_track import slope as _slope
from insproc.sensors.gnss_track import track_velocity as _track_velocity
from insproc.timeseries import moving_mean

__all__ = [
    "OFFSET_DECIDED",
    "ClockOffset",
    "gait_fraction",
    "gnss_velocity_latency",
    "imu_time_offset",
    "motion_time_offset",
    "moving_speed_threshold",
    "white_noise_sigma",
]

#: Confidence at which an offset is decided.
OFFSET_DECIDED = 0.8
#: Smallest sigma of an offset [s]: the effects of the platform a delay does not model.
SIGMA_FLOOR_S = 0.005
#: The heading of a tyred vehicle differs from its course by the sideslip, about in
#: proportion to the lateral acceleration v omega: in the heading match it reads as a lead of
#: about this much per m/s of speed [s / (m/s)] (a car's 0.2 deg per m/s^2: 40 ms at 12 m/s;
#: a walker's 1.4 m/s: 4 ms); counted in the heading estimate's sigma.
SLIP_LEAD_S_PER_M_S = 0.003
#: A log whose vertical specific force has this fraction of its variance at step
#: frequencies is a walker's.
GAIT_FRACTION = 0.4
#: Differentiation spans tried [s] (short for centimetre GNSS, long for metre GNSS).
SPANS_S = (1.0, 2.0, 4.0, 8.0)


@dataclass(frozen=True)
class ClockOffset:
    """An IMU clock offset from the motion.

    ``offset`` [s] (t_gnss = t_imu + offset; None when the motion does not decide it),
    ``correlation`` at the peak, ``sigma`` [s], ``epochs`` (moving GNSS epochs used), ``note``
    when not decided; ``second`` (best correlation more than ``exclusion`` s from the peak),
    ``z`` (the peak against the correlations at other lags, robust standard deviations),
    ``confidence`` in [0, 1]; ``source`` ("velocities" or "positions"), ``span`` [s],
    ``min_speed`` [m/s], ``weights`` of the signals (yaw rate, horizontal force);
    ``drift`` (t_gnss = offset0 + (1 + drift) t_imu) with ``drift_sigma`` and ``offset0``
    when measurable, ``windows`` [(t_imu, offset)]; ``others``: the best estimate of the other
    GNSS source, as (source, offset, sigma, confidence), for a cross-check.
    """

    offset: float | None
    correlation: float
    sigma: float | None
    epochs: int
    note: str = ""
    second: float = 0.0
    z: float = 0.0
    confidence: float = 0.0
    source: str = ""
    span: float | None = None
    min_speed: float | None = None
    exclusion: float = 3.0
    weights: tuple = ()
    drift: float | None = None
    drift_sigma: float | None = None
    offset0: float | None = None
    windows: tuple = ()
    others: tuple = field(default=())
    method: str = "rate"


def white_noise_sigma(x: np.ndarray) -> float:
    """Standard deviation of the white noise on a smooth series sampled at a constant
    interval: the robust spread of its second differences over sqrt(6)."""
    d2 = np.diff(np.asarray(x, float), 2)
    d2 = d2[np.isfinite(d2)]
    if d2.size < 10:
        return 0.0
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


def moving_speed_threshold(speed: np.ndarray, speed_noise: float = 0.0) -> float:
    """The speed above which a GNSS epoch counts as moving [m/s], from the log's speeds: a
    quarter of its 90th percentile (a brisk walk of 1.6 m/s gives 0.4 m/s) within 0.2 .. 2 m/s,
    and at least three times the speed noise (``speed_noise`` [m/s], the velocity noise per
    axis: the course is then good to a third of a radian)."""
    s = np.asarray(speed, float)
    s = s[np.isfinite(s)]
    if s.size == 0:
        return 2.0
    return float(max(3.0 * speed_noise, np.clip(0.25 * np.percentile(s, 90), 0.2, 2.0)))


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


def _xcorr(a: np.ndarray, b: np.ndarray, nfft: int, na: int, nb: int) -> np.ndarray:
    """c[L] = sum_i a[i] b[i + L] for L = -(na - 1) .. nb - 1."""
    c = np.fft.irfft(np.conj(np.fft.rfft(a, nfft)) * np.fft.rfft(b, nfft), nfft)
    return np.concatenate([c[nfft - (na - 1):], c[:nb]]) if na > 1 else c[:nb]


def _masked_ncc(x: np.ndarray, y: np.ndarray, min_overlap: int):
    """Normalised cross-correlation of x and y (NaN = missing) at every integer lag L,
    pairing x[i] with y[i + L], over the pairs present in both (NaN below ``min_overlap``),
    and the number of those pairs."""
    mx, my = np.isfinite(x).astype(float), np.isfinite(y).astype(float)
    x0 = np.where(mx > 0, x - np.nanmean(x), 0.0)
    y0 = np.where(my > 0, y - np.nanmean(y), 0.0)
    na, nb = x.size, y.size
    nfft = 1 << math.ceil(math.log2(na + nb))
    n = np.rint(_xcorr(mx, my, nfft, na, nb))
    sx = _xcorr(x0, my, nfft, na, nb)
    sy = _xcorr(mx, y0, nfft, na, nb)
    sxx = _xcorr(x0 * x0, my, nfft, na, nb)
    syy = _xcorr(mx, y0 * y0, nfft, na, nb)
    sxy = _xcorr(x0, y0, nfft, na, nb)
    nn = np.maximum(n, 1.0)
    vx = sxx - sx * sx / nn
    vy = syy - sy * sy / nn
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = (sxy - sx * sy / nn) / np.sqrt(vx * vy)
    scale = max(float(np.max(sxx, initial=0.0)) * float(np.max(syy, initial=0.0)), 1e-300)
    bad = (n < min_overlap) | (vx * vy <= 1e-12 * scale)
    rho[bad] = np.nan
    return np.clip(rho, -1.0, 1.0), np.where(bad, 0.0, n)


def _robust_z(peak: float, rest: np.ndarray) -> float:
    rest = rest[np.isfinite(rest)]
    if rest.size < 10:
        return 0.0
    med = float(np.median(rest))
    sd = 1.4826 * float(np.median(np.abs(rest - med)))
    return float((peak - med) / max(sd, 1e-6))


def _peak_stats(rho: np.ndarray, delta: np.ndarray, inside: np.ndarray, n_eff: np.ndarray):
    """The peak of a correlation function inside the searched shifts, among the shifts whose
    overlap holds at least half the most independent pairs (``n_eff``): (index, peak, half
    width of its main lobe [s] (out to the first minimum on either side, at least 3 s), the
    best correlation beyond the lobe, and the peak's z: its significance ``atanh(rho)
    sqrt(n_eff - 3)`` against that of every shift beyond the lobe, in robust standard
    deviations (a short overlap's correlations scatter more and count less))."""
    full = n_eff >= 0.5 * float(np.max(n_eff, initial=0.0))
    r_in = np.where(inside & full, rho, np.nan)
    if not np.any(np.isfinite(r_in)):
        r_in = np.where(inside, rho, np.nan)
    k = int(np.nanargmax(r_in))
    peak = float(rho[k])
    lo, hi = k, k
    while lo > 0 and np.isfinite(rho[lo - 1]) and rho[lo - 1] <= rho[lo]:
        lo -= 1
    while hi < rho.size - 1 and np.isfinite(rho[hi + 1]) and rho[hi + 1] <= rho[hi]:
        hi += 1
    exclusion = float(max(3.0, delta[k] - delta[lo], delta[hi] - delta[k]))
    far = np.abs(delta - delta[k]) > exclusion
    sec = far & inside & full & np.isfinite(rho)
    second = float(np.max(rho[sec])) if np.any(sec) else 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        S = np.arctanh(np.clip(rho, -0.999, 0.999)) * np.sqrt(np.maximum(n_eff - 3.0, 1.0))
    return k, peak, exclusion, second, _robust_z(float(S[k]), S[far])


def _confidence(peak: float, second: float, z: float) -> float:
    """How sure the peak is the offset: it stands out of the other lags' correlations (z of
    6 or more) and above the second-best peak (by 0.15 or more), and correlates."""
    return float(np.clip((z - 3.0) / 3.0, 0, 1) * np.clip((peak - second) / 0.15, 0, 1)
                 * np.clip((peak - 0.1) / 0.3, 0, 1))


@dataclass
class _Signals:
    """The GNSS signals of one source and span at their epochs, and the IMU signals
    smoothed alike (at the IMU times)."""

    t_g: np.ndarray
    gnss: list          # [course rate, |a_h|] with NaN where not moving
    imu: list           # [yaw rate, |f_h|] smoothed
    t_i: np.ndarray
    dt_g: float
    width: float        # the smoothing span [s] (one independent epoch)
    used: int
    course: np.ndarray | None = None     # GNSS course [rad], NaN where not moving
    heading: np.ndarray | None = None    # integral of the (unsmoothed) yaw rate at t_i
    speed: np.ndarray | None = None      # GNSS speed [m/s]


def _masked_mean(y: np.ndarray, n: int) -> np.ndarray:
    """A centred moving mean over n epochs applied twice (a triangle of 2 n - 1 epochs), NaN
    where an epoch in it is missing."""
    fin = np.isfinite(y)
    k = np.convolve(np.ones(n), np.ones(n))          # two passes: odd length, centred
    num = np.convolve(np.where(fin, y, 0.0), k, mode="same")
    cnt = np.convolve(fin.astype(float), k, mode="same")
    out = np.full(y.shape, np.nan)
    full = cnt >= k.sum() - 0.5
    out[full] = num[full] / cnt[full]
    return out


def _signals(t_i, yaw, f_h, t_g, v_n, v_e, m, dt_g, min_speed, width,
             gait: bool = False) -> _Signals:
    a_n, a_e = _slope(v_n, t_g, m, dt_g), _slope(v_e, t_g, m, dt_g)
    speed = np.hypot(v_n, v_e)
    with np.errstate(invalid="ignore", divide="ignore"):
        course_rate = (v_n * a_e - v_e * a_n) / (speed * speed)
    a_h = np.hypot(a_n, a_e)
    moving = speed >= min_speed
    course_rate[~moving] = np.nan
    a_h[~moving] = np.nan
    dt_i = float(np.median(np.diff(t_i)))
    n_avg = max(1, round(width / dt_i)) | 1
    yaw_s, f_s = moving_mean(yaw, n_avg), moving_mean(f_h, n_avg)
    n_sway = round(SWAY_SPAN_S / dt_g)
    if gait and n_sway >= 2:    # a walker's sway, alike on both sides (GNSS at 2 Hz or more)
        n_i = max(1, round(n_sway * dt_g / dt_i)) | 1      # odd: centred
        yaw_s = moving_mean(moving_mean(yaw_s, n_i), n_i)
        f_s = moving_mean(moving_mean(f_s, n_i), n_i)
        course_rate = _masked_mean(course_rate, n_sway)
        a_h = _masked_mean(a_h, n_sway)
    course = np.where(moving, np.arctan2(v_e, v_n), np.nan)
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (yaw[1:] + yaw[:-1]) * np.diff(t_i))])
    return _Signals(t_g, [course_rate, a_h], [yaw_s, f_s],
                    t_i, dt_g, width, int(np.count_nonzero(np.isfinite(course_rate))),
                    course, heading, speed)


#: Step frequencies of walking and running [Hz].
STEP_BAND_HZ = (1.2, 3.2)


def gait_fraction(t: np.ndarray, f_vertical: np.ndarray) -> float:
    """Fraction of the vertical specific force's variance (0.3-8 Hz) that lies at step
    frequencies (:data:`STEP_BAND_HZ`): near one for a walker's trunk, small for a car."""
    t = np.asarray(t, float)
    x = np.asarray(f_vertical, float)
    if t.size < 256:
        return 0.0
    dt = float(np.median(np.diff(t)))
    n = int(min(t.size, 2 ** math.floor(math.log2(max(8.0 / dt, 16)))))   # ~8 s segments
    segs = [x[i:i + n] for i in range(0, x.size - n + 1, n // 2)]
    if not segs:
        return 0.0
    win = np.hanning(n)
    p = np.mean([np.abs(np.fft.rfft((sg - sg.mean()) * win)) ** 2 for sg in segs], axis=0)
    fr = np.fft.rfftfreq(n, dt)
    band = (fr >= 0.3) & (fr <= 8.0)
    step = (fr >= STEP_BAND_HZ[0]) & (fr <= STEP_BAND_HZ[1])
    tot = float(p[band].sum())
    return float(p[step].sum() / tot) if tot > 0 else 0.0


def _stretches(t: np.ndarray, ok: np.ndarray, max_gap: float, max_len: float,
               straight: np.ndarray | None = None) -> np.ndarray:
    """Labels of the stretches of ``ok`` epochs: a new one after a gap of more than
    ``max_gap`` s, or after ``max_len`` s where the track goes ``straight``; each stretch
    begins and ends going straight (a turn cut by a gap is left out); -1 elsewhere."""
    lab = np.full(t.size, -1)
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return lab
    st = np.ones(t.size, bool) if straight is None else straight
    cur, start = 0, t[idx[0]]
    lab[idx[0]] = 0
    for a, b in itertools.pairwise(idx):
        if t[b] - t[a] > max_gap or (t[b] - start > max_len and st[b]):
            cur += 1
            start = t[b]
        lab[b] = cur
    for j in range(cur + 1):
        sel = np.flatnonzero(lab == j)
        s_ok = sel[st[sel]]
        if s_ok.size == 0:
            lab[sel] = -1
            continue
        lab[sel[(sel < s_ok[0]) | (sel > s_ok[-1])]] = -1
    return lab


def _detrend(x: np.ndarray, t: np.ndarray, lab: np.ndarray, n_lab: int) -> np.ndarray:
    """x less a straight line fitted in every stretch (rows with lab >= 0)."""
    out = np.zeros_like(x)
    for j in range(n_lab):
        sel = lab == j
        if not sel.any():
            continue
        tt = t[sel] - t[sel].mean()
        xs = x[sel] - x[sel].mean()
        d = float(tt @ tt)
        out[sel] = xs - (tt * (float(tt @ xs) / d) if d > 0 else 0.0)
    return out


#: Span of the smoothing of the heading and the course [s], applied twice (a triangle of twice
#: this span, whose zeros fall on 1 and 2 Hz): the sway of a trunk at the stride frequency
#: (0.8-1 Hz) and its bounce at the step frequency (1.6-2 Hz) are left at a few per cent.
SWAY_SPAN_S = 1.0


def _smooth_stretches(x: np.ndarray, lab: np.ndarray, J: int, n: int) -> np.ndarray:
    """A moving mean of n epochs applied twice inside every stretch (NaN where the window
    leaves the stretch)."""
    out = np.full(x.shape, np.nan)
    if n <= 1:
        return x.copy()
    k = np.ones(n) / n
    for j in range(J):
        idx = np.flatnonzero(lab == j)
        if idx.size < 2 * n + 1:
            continue
        v = np.convolve(np.convolve(x[idx], k, mode="valid"), k, mode="valid")
        lo = n - 1                      # the valid part is centred: 2 (n - 1) / 2 on each side
        out[idx[lo:lo + v.size]] = v
    return out


def _heading_refine(sig: _Signals, center: float, half: float, n: int = 81):
    """The shift at which the integrated IMU yaw rate best follows the GNSS course (least
    squares over stretches of moving epochs of at most 60 s, each with its own heading offset
    and gyro-bias slope, one common scale for the gyro units): (shift, sigma, explained
    variance) or None.

    The course itself, unlike its rate, carries no gait oscillation worth mentioning: the
    trunk's yaw sway and the path course agree at the true shift, where the rates' peak is
    biased by the sway's phase in the turns.
    """
    if sig.course is None:
        return None
    ok = np.isfinite(sig.course)
    rate = np.abs(sig.gnss[0])
    thr = 0.2 * float(np.nanpercentile(rate, 95)) if np.any(np.isfinite(rate)) else np.inf
    straight = np.isfinite(rate) & (rate < thr)
    lab = _stretches(sig.t_g, ok, max(2.0, 4 * sig.dt_g), 60.0, straight)
    counts = np.bincount(lab[lab >= 0])
    good = np.flatnonzero(counts >= 8)
    keep = np.isin(lab, good)
    if keep.sum() < 40:
        return None
    remap = -np.ones(lab.max() + 1, int)
    remap[good] = np.arange(good.size)
    t = sig.t_g[keep]
    lab = remap[lab[keep]]
    J = good.size
    chi = np.empty(t.size)
    for j in range(J):                      # unwrap within each stretch
        sel = lab == j
        chi[sel] = np.unwrap(sig.course[keep][sel])
    n_sm = max(1, round(SWAY_SPAN_S / sig.dt_g))
    chi_s = _smooth_stretches(chi, lab, J, n_sm)
    fin = np.isfinite(chi_s)
    if fin.sum() < 40:
        return None
    t, lab, chi_s, chi = t[fin], lab[fin], chi_s[fin], chi[fin]
    # the course noise (and a lever arm's effect on it) grows as 1 / v: weights v^2
    sw = np.asarray(sig.speed[keep], float)[fin]
    sw = sw / float(np.median(sw))
    y = _detrend(chi_s, t, lab, J) * sw
    yy = float(y @ y)
    if yy <= 0:
        return None
    shifts = center + np.linspace(-half, half, n)
    rss = np.full(n, np.nan)
    t_all, lab_all = sig.t_g[keep], remap[_stretches(sig.t_g, ok, max(2.0, 4 * sig.dt_g),
                                                            60.0, straight)[keep]]


    def imu_heading(shift: float) -> np.ndarray:
        psi = np.interp(t_all - shift, sig.t_i, sig.heading)
        return _detrend(_smooth_stretches(psi, lab_all, J, n_sm)[fin], t, lab, J) * sw

    inside = (t - center - half >= sig.t_i[0]) & (t - center + half <= sig.t_i[-1])
    if inside.sum() < 40:
        return None
    for i, s in enumerate(shifts):
        x = imu_heading(s)
        x = np.where(inside, x, 0.0)
        xx = float(x @ x)
        if xx <= 0:
            continue
        xy = float(x @ y)
        if xy <= 0:                         # the heading turns the other way: no match
            continue
        rss[i] = yy - xy * xy / xx
    if not np.any(np.isfinite(rss)):
        return None
    k = int(np.nanargmin(rss))
    step = shifts[1] - shifts[0]
    if not (0 < k < n - 1 and np.all(np.isfinite(rss[k - 1:k + 2]))):
        return None
    y0, y1, y2 = rss[k - 1:k + 2]
    curv = (y0 - 2 * y1 + y2) / step**2
    if curv <= 0:
        return None
    frac = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    shift = float(shifts[k] + frac * step)
    # residual autocorrelation: the effective number of independent residuals
    x = np.where(inside, imu_heading(shift), 0.0)
    y = np.where(inside, y, 0.0)
    res = y - x * (float(x @ y) / float(x @ x))
    r1 = float(res[1:] @ res[:-1]) / max(float(res @ res), 1e-300)
    r1 = float(np.clip(r1, 0.0, 0.95))
    inflate = max((1 + r1) / (1 - r1), 2.0 * n_sm)   # the triangle's span in epochs
    dof = max(1, int(inside.sum()) - 2 * J - 1)
    s2 = float(res @ res) / dof
    sigma = math.sqrt(2.0 * s2 * inflate / curv)
    return shift, sigma, 1.0 - float(y1) / yy


def _rho_at(sig: _Signals, shifts: np.ndarray, weights: tuple, sel=None) -> np.ndarray:
    """Weighted correlation of the IMU signals at t_g - shift with the GNSS ones, every
    shift at once (``sel``: the GNSS epochs to use)."""
    t_g = sig.t_g if sel is None else sig.t_g[sel]
    T = (t_g[None, :] - shifts[:, None]).ravel()
    num = np.zeros(shifts.size)
    den = np.zeros(shifts.size)
    for w, x, y in zip(weights, sig.imu, sig.gnss):
        if w <= 0:
            continue
        yy = y if sel is None else y[sel]
        X = np.interp(T, sig.t_i, x, left=np.nan, right=np.nan).reshape(shifts.size, -1)
        r = _corr_rows(X, yy)
        ok = np.isfinite(r)
        num += np.where(ok, w * np.nan_to_num(r), 0.0)
        den += np.where(ok, w, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)


def _refine(sig: _Signals, weights, center: float, half: float, n: int = 41, sel=None):
    """Best shift in center +- half (a grid of n, then parabola): (shift, peak, curvature
    [1/s^2]) or None."""
    shifts = center + np.linspace(-half, half, n)
    rho = _rho_at(sig, shifts, weights, sel)
    if not np.any(np.isfinite(rho)):
        return None
    k = int(np.nanargmax(rho))
    step = shifts[1] - shifts[0]
    if 0 < k < n - 1 and np.all(np.isfinite(rho[k - 1:k + 2])):
        y0, y1, y2 = rho[k - 1:k + 2]
        curv = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / curv if curv < 0 else 0.0
        return float(shifts[k] + frac * step), float(y1), float(curv / step**2)
    return float(shifts[k]), float(rho[k]), 0.0


def _candidate(t_i, yaw, f_h, t_g, v_n, v_e, m, dt_g, *, source, span, width, min_speed,
               max_shift, gait=False) -> tuple[ClockOffset, _Signals | None]:
    sig = _signals(t_i, yaw, f_h, t_g, v_n, v_e, m, dt_g, min_speed, width, gait)
    if sig.used < 20:
        return ClockOffset(None, 0.0, None, sig.used, "no overlap of moving GNSS epochs with the "
                           f"IMU (fewer than 20 epochs at {min_speed:.2g} m/s or more)",
                           source=source, span=span, min_speed=min_speed), None
    # 1. every lag of a grid: IMU bins against the GNSS signals interpolated on the grid
    h = float(min(0.1, max(0.02, dt_g / 4.0)))
    ti0, tg0 = float(t_i[0]), float(t_g[0])
    ni = int((t_i[-1] - ti0) / h) + 1
    ng = int((t_g[-1] - tg0) / h) + 1
    idx = np.clip(((t_i - ti0) / h).astype(np.int64), 0, ni - 1)
    cnt = np.bincount(idx, minlength=ni)
    tgrid = tg0 + h * np.arange(ng)
    j = np.clip(np.searchsorted(t_g, tgrid), 1, t_g.size - 1)
    near = np.minimum(tgrid - t_g[j - 1], t_g[j] - tgrid) <= 0.75 * dt_g
    rhos, zs, ns = [], [], []
    for x, y in zip(sig.imu, sig.gnss):
        with np.errstate(invalid="ignore", divide="ignore"):
            xb = np.bincount(idx, weights=x, minlength=ni) / cnt
        fin = np.isfinite(y)
        yg = np.interp(tgrid, t_g[fin], y[fin]) if fin.sum() > 1 else np.full(ng, np.nan)
        ok = near & fin[j - 1] & fin[j]
        yg[~ok] = np.nan
        min_ov = int(max(10.0 * sig.width / h, 0.3 * np.count_nonzero(ok)))
        r, n = _masked_ncc(xb, yg, min_ov)
        rhos.append(r)
        ns.append(n * h / sig.width)            # independent pairs
    lags = np.arange(-(ni - 1), ng)
    delta = tg0 - ti0 + lags * h
    inside = np.ones(lags.size, bool) if max_shift is None else np.abs(delta) <= max_shift
    for r, n in zip(rhos, ns):
        zs.append(_peak_stats(r, delta, inside, n)[4] if np.any(np.isfinite(r)) else 0.0)
    # the signals weighted by how far their own peak stands out (z^2, from z = 3); the yaw
    # rate alone when neither does
    weights = tuple(max(0.0, z - 3.0) ** 2 for z in zs)
    if sum(weights) == 0.0:
        weights = (1.0, 0.0)
    num = sum(w * np.nan_to_num(r) for w, r in zip(weights, rhos))
    den = sum(w * np.isfinite(r) for w, r in zip(weights, rhos))
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = np.where(inside & (den > 0), num / np.where(den > 0, den, 1.0), np.nan)
    base = {"source": source, "span": span, "min_speed": min_speed, "weights": weights}
    if not np.any(np.isfinite(rho)):
        return ClockOffset(None, 0.0, None, sig.used, "no overlap of moving GNSS epochs with the "
                           "IMU", **base), None
    with np.errstate(invalid="ignore", divide="ignore"):
        rho_all = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)
    k, peak, exclusion, second, z = _peak_stats(rho_all, delta, inside, ns[0])
    base.update(second=max(second, 0.0), z=z, exclusion=exclusion)
    if peak <= 0.0:
        return ClockOffset(None, peak, None, sig.used, "the yaw rate does not correlate "
                           "positively with the course rate at any shift", **base), None
    if max_shift is not None and abs(delta[k]) > max_shift - 2 * h:
        return ClockOffset(None, peak, None, sig.used, f"the best shift is at the edge of "
                           f"+-{max_shift:g} s", **base), None
    # 2. at the GNSS epochs, around the grid's peak
    fine = _refine(sig, weights, float(delta[k]), 2.0 * h)
    if fine is None:
        return ClockOffset(None, peak, None, sig.used, "no clear peak of the correlation",
                           **base), None
    offset, peak, curv = fine
    head = _heading_refine(sig, offset, max(0.5, 4 * h)) if gait else None
    base["second"] = max(second, 0.0)
    conf = _confidence(peak, second, z)
    note = ""
    if weights[0] == 0.0:       # the horizontal force alone: the yaw rate must not contradict
        r_yaw = _rho_at(sig, np.array([offset]), (1.0, 0.0))[0]
        if np.isfinite(r_yaw) and r_yaw < -0.3:
            conf = min(conf, 0.5)
            note = (f"the yaw rate correlates negatively ({r_yaw:.2f}) with the course rate at "
                    "the horizontal force's best shift: a mirrored gyro axis?")
    n_indep = max(1.0, sig.used * dt_g / sig.width)
    if curv < 0 and peak > 0:
        s_curv = math.sqrt(max(1e-12, 1.0 - peak * peak) / (n_indep * peak * -curv))
    else:
        s_curv = h
    # the two halves of the log
    halves = []
    mid = float(np.median(sig.t_g[np.isfinite(sig.gnss[0])]))
    for sel in (sig.t_g < mid, sig.t_g >= mid):
        r = _refine(sig, weights, offset, max(0.5, 4 * h), 41, sel)
        if r is not None and r[1] > 0.3:
            halves.append(r[0])
    s_split = 0.5 * abs(halves[0] - halves[1]) if len(halves) == 2 else 0.0
    sigma = float(max(s_curv, s_split, 0.001))
    if head is not None and head[2] > 0.5 and abs(head[0] - offset) < 2.0 * h + 3.0 * sigma:
        # the yaw rate's information through the heading; the horizontal force's (unbiased by
        # a car's sideslip, which the heading is not) through its own correlation peak
        v_typ = float(np.nanmedian(np.where(np.isfinite(sig.gnss[0]), sig.speed, np.nan)))
        parts = [(head[0], math.hypot(max(head[1], 0.001), SLIP_LEAD_S_PER_M_S * v_typ))]
        if weights[1] > 0:
            rf = _refine(sig, (0.0, 1.0), offset, 2.0 * h)
            if rf is not None and rf[2] < 0 and rf[1] > 0:
                s_f = math.sqrt(max(1e-12, 1.0 - rf[1] ** 2) / (n_indep * rf[1] * -rf[2]))
                parts.append((rf[0], max(s_f, max(s_split, 0.001))))
        wts = np.array([1.0 / p[1] ** 2 for p in parts])
        vals = np.array([p[0] for p in parts])
        offset = float(wts @ vals / wts.sum())
        sigma = float(1.0 / math.sqrt(wts.sum()))
        if len(parts) == 2 and abs(vals[0] - vals[1]) > 2.0 * math.hypot(parts[0][1], parts[1][1]):
            sigma = max(sigma, 0.5 * abs(vals[0] - vals[1]))   # what a delay does not model
        base["method"] = "heading" if len(parts) == 1 else "heading and horizontal force"
    return ClockOffset(offset, peak, sigma, sig.used, note, confidence=conf, **base), sig


def _drift(est: ClockOffset, sig: _Signals) -> ClockOffset:
    """The offset in five windows along a long overlap, and a drift when it is significant."""
    t0 = max(float(sig.t_i[0]), float(sig.t_g[0]) - est.offset)
    t1 = min(float(sig.t_i[-1]), float(sig.t_g[-1]) - est.offset)
    if t1 - t0 < 200.0:
        return est
    edges = np.linspace(t0, t1, 6)
    wins = []
    for a, b in itertools.pairwise(edges):
        tt = sig.t_g - est.offset
        r = _refine(sig, est.weights, est.offset, 0.5, 41, (tt >= a) & (tt < b))
        if r is None or r[1] < 0.5:
            continue
        r2 = _refine(sig, est.weights, r[0], 0.03, 13, (tt >= a) & (tt < b))
        wins.append((0.5 * (a + b), (r2 or r)[0]))
    est = replace(est, windows=tuple(wins))
    if len(wins) < 3:
        return est
    tw = np.array([w[0] for w in wins])
    dw = np.array([w[1] for w in wins])
    A = np.column_stack([np.ones_like(tw), tw - tw.mean()])
    coef, *_ = np.linalg.lstsq(A, dw, rcond=None)
    res = dw - A @ coef
    s2 = float(res @ res) / max(1, tw.size - 2)
    cov = s2 * np.linalg.inv(A.T @ A)
    drift, drift_sd = float(coef[1]), float(math.sqrt(max(cov[1, 1], 0.0)))
    if abs(drift) > 20e-6 and abs(drift) > 4 * drift_sd:
        return replace(est, drift=drift, drift_sigma=drift_sd,
                       offset0=float(coef[0] - drift * tw.mean()),
                       sigma=float(max(0.005, math.sqrt(s2))))
    return est


def _span_scatter(best: ClockOffset, cands: list) -> float:
    """How far the other decided spans of the chosen source put the offset [s]: the
    inverse-variance weighted RMS of their offsets about the chosen one.  They see the same
    motion through other bandwidths; when their offsets scatter beyond their sigmas (a few
    turns, whose shape the noise distorts: a robot's two turns gave 0.062 +- 0.019 s at a 1 s
    span, -0.005, -0.058 and -0.089 s at 2, 4 and 8 s), the curvature bound is too small and
    this scatter is the honest sigma."""
    same = [c[0] for c in cands if c[0].source == best.source and c[0].offset is not None
            and c[0].confidence >= OFFSET_DECIDED and c[0].sigma]
    if len(same) < 2:
        return 0.0
    w = np.array([1.0 / max(e.sigma, SIGMA_FLOOR_S) ** 2 for e in same])
    d = np.array([e.offset - best.offset for e in same])
    return float(math.sqrt(float(w @ (d * d)) / float(w.sum())))


def motion_time_offset(t_imu: np.ndarray, yaw_rate: np.ndarray, f_horizontal: np.ndarray,
                       t_gnss: np.ndarray, L_a: np.ndarray | None = None,
                       lambda_a: np.ndarray | None = None, v_ea_n: np.ndarray | None = None, *,
                       max_shift: float | None = None, spans: tuple[float, ...] = SPANS_S,
                       min_speed: float | None = None, velocity_latency: float = 0.0,
                       f_vertical: np.ndarray | None = None,
                       drift: bool = False) -> ClockOffset:
    """Offset of the IMU clock against GNSS time from the motion (see the module docstring).

    Parameters
    ----------
    t_imu : (n,) IMU times [s], increasing; yaw_rate : (n,) angular rate about the down axis
        (positive turning right; any units, only its shape is used); f_horizontal : (n,)
        norm of the horizontal specific force [m/s^2].
    t_gnss : (k,) GNSS epochs [s]; L_a, lambda_a : (k,) positions [rad] (optional with
        velocities); v_ea_n : (k, 3) NED velocities [m/s], optional.
    max_shift : largest |offset| searched [s]; None: every shift of the overlap.
    spans : differentiation spans tried [s].
    min_speed : epochs slower than this are left out [m/s]; None: from the log's speeds
        (:func:`moving_speed_threshold`).
    velocity_latency : the velocities describe the motion this long before their stamps [s].
    f_vertical : (n,) specific force along the down axis [m/s^2], optional: when most of its
        variance lies at step frequencies (:func:`gait_fraction` above
        :data:`GAIT_FRACTION`: a walker) the rates' peak is refined by the heading match.
    drift : also estimate a clock drift from windows along the log.
    """
    t_g = np.asarray(t_gnss, float)
    if t_g.size < 40:
        return ClockOffset(None, 0.0, None, int(t_g.size), "fewer than 40 GNSS epochs")
    t_i = np.asarray(t_imu, float)
    yaw = np.asarray(yaw_rate, float)
    f_h = np.asarray(f_horizontal, float)
    ok = np.isfinite(t_i) & np.isfinite(yaw) & np.isfinite(f_h)
    walking = False
    if f_vertical is not None:
        f_v = np.asarray(f_vertical, float)
        walking = gait_fraction(t_i[ok & np.isfinite(f_v)],
                                f_v[ok & np.isfinite(f_v)]) >= GAIT_FRACTION
    t_i, yaw, f_h = t_i[ok], yaw[ok], f_h[ok]
    if t_i.size < 100:
        return ClockOffset(None, 0.0, None, 0, "fewer than 100 IMU samples")
    dt_g = float(np.median(np.diff(t_g)))
    sources = []
    if v_ea_n is not None:
        v = np.asarray(v_ea_n, float)
        if v.ndim == 2 and np.count_nonzero(np.all(np.isfinite(v[:, :2]), axis=1)) >= 40:
            sources.append(("velocities", t_g - velocity_latency, v[:, 0], v[:, 1]))
    if L_a is not None and lambda_a is not None:
        sources.append(("positions", t_g, None, None))
    cands = []
    for source, tt, vn0, ve0 in sources:
        for span in spans:
            if source == "velocities":
                m = max(1, round(0.5 * span / dt_g))
                vn, ve = vn0, ve0
                width = 1.55 * m * dt_g        # the least-squares slope as a moving mean
            else:
                vn, ve, m, _ = _track_velocity(t_g, L_a, lambda_a, span)
                width = 2.19 * m * dt_g        # two slopes in a row
            if t_g.size <= 4 * m + 2:
                continue
            if source == "velocities":
                noise = white_noise_sigma(vn)
            else:                              # the position noise through the slope
                R_N = earth.radii_of_curvature(float(np.median(L_a)))[0]
                k = np.arange(-m, m + 1, dtype=float)
                noise = white_noise_sigma(np.asarray(L_a, float) * R_N) / (
                    dt_g * math.sqrt(float(np.sum(k * k))))
            v_min = min_speed if min_speed is not None else \
                moving_speed_threshold(np.hypot(vn, ve), noise)
            cands.append(_candidate(t_i, yaw, f_h, tt, vn, ve, m, dt_g, source=source,
                                    span=span, width=width, min_speed=v_min,
                                    max_shift=max_shift, gait=walking))
    if not cands:
        return ClockOffset(None, 0.0, None, int(t_g.size), "no GNSS positions or velocities")

    def key(c):
        est = c[0]
        if est.offset is None:
            return (0, est.correlation, 0.0)
        if est.confidence >= OFFSET_DECIDED:    # the most precise of the decided (sigmas
            # below the floor are alike), then the best correlated
            return (2, -max(est.sigma, SIGMA_FLOOR_S), est.correlation)
        return (1, est.confidence, 0.0)

    best, sig = max(cands, key=key)
    others = []
    for src in ("velocities", "positions"):
        if src == best.source:
            continue
        mine = [c[0] for c in cands if c[0].source == src and c[0].offset is not None]
        if mine:
            o = max(mine, key=lambda e: (e.confidence >= OFFSET_DECIDED, -e.sigma))
            others.append((src, o.offset, o.sigma, o.confidence))
    best = replace(best, others=tuple(others))
    if best.offset is not None:
        # what the match cannot tell from a delay: a lever arm ahead of the IMU leads the
        # course by l_x / v, a car's sideslip follows the turn (a few ms each); and the
        # difference to the other GNSS source when both decide
        floor = max(SIGMA_FLOOR_S, _span_scatter(best, cands))
        for _, o_off, o_sig, o_conf in others:
            d = abs(o_off - best.offset)
            if o_conf >= OFFSET_DECIDED and d > 3.0 * math.hypot(o_sig, best.sigma):
                floor = max(floor, 0.5 * d)     # the sources disagree beyond their sigmas
        best = replace(best, sigma=float(max(best.sigma, floor)))
    if best.offset is not None and best.confidence < OFFSET_DECIDED and not best.note:
        best = replace(best, note=f"the peak does not stand out (correlation {best.correlation:.2f}, "
                       f"next best {best.second:.2f}, {best.z:.1f} sd above the other lags)")
    if drift and best.offset is not None and sig is not None:
        # the drift from the windows of each source's decided estimate: the one whose window
        # offsets scatter least about their line
        tries = [_drift(best, sig)]
        for src in ("velocities", "positions"):
            mine = [c for c in cands if c[0].source == src and c[0].source != best.source
                    and c[0].offset is not None and c[0].confidence >= OFFSET_DECIDED]
            if mine:
                e, sg = max(mine, key=key)
                tries.append(_drift(e, sg))
        with_drift = [e for e in tries if e.drift is not None]
        if with_drift:
            d = min(with_drift, key=lambda e: e.drift_sigma)
            best = replace(best, drift=d.drift, drift_sigma=d.drift_sigma, offset0=d.offset0,
                           windows=d.windows, sigma=max(best.sigma, d.sigma))
        else:
            best = replace(best, windows=tries[0].windows)
    return best


def imu_time_offset(t_imu: np.ndarray, omega_ib_b: np.ndarray, f_ib_b: np.ndarray,
                    t_gnss: np.ndarray, L_a: np.ndarray, lambda_a: np.ndarray,
                    v_ea_n: np.ndarray | None = None, *, max_shift: float | None = 10.0,
                    min_speed: float | None = None, velocity_latency: float = 0.0,
                    spans: tuple[float, ...] = SPANS_S) -> ClockOffset:
    """:func:`motion_time_offset` of body-frame IMU samples (rates [rad/s], specific force
    [m/s^2]): the yaw rate about, and the specific force across, the down direction of the
    mean specific force (so a tilted mounting is no matter)."""
    w = np.asarray(omega_ib_b, float)
    f = np.asarray(f_ib_b, float)
    ok = np.all(np.isfinite(f), axis=1)
    f_mean = f[ok].mean(axis=0) if ok.any() else np.array([0.0, 0.0, -1.0])
    d = -f_mean / max(float(np.linalg.norm(f_mean)), 1e-300)
    yaw = w @ d
    f_h = np.linalg.norm(f - np.outer(f @ d, d), axis=1)
    return motion_time_offset(t_imu, yaw, f_h, t_gnss, L_a, lambda_a, v_ea_n,
                              max_shift=max_shift, min_speed=min_speed, f_vertical=f @ d,
                              velocity_latency=velocity_latency, spans=spans)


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
