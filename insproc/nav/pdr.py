"""Pedestrian dead reckoning: steps from the accelerometer, their lengths, a heading, a track
(Groves 2015 sec. VIII; book sec. 6.4).

A body-worn IMU (trunk, waist, pocket) sees each step as a peak of the specific-force
magnitude: the trunk is lowest, and decelerates upward hardest, at heel strike.  PDR counts
the steps, gives each a length from a model, a direction from an attitude source, and adds
them up::

    r_k = r_(k-1) + l_k (cos psi_k, sin psi_k)          (north, east)

Step detection (:func:`detect_steps`)
    ``a = lowpass(|f_ib_b|) - g`` (zero-phase Butterworth at ``cutoff_hz``); a step is a
    sample where ``a`` exceeds ``peak_threshold`` and is the largest value within the
    recognition window of +-``window_s`` around it, at least ``min_interval_s`` after the
    previous step, and after ``a`` has fallen below ``-valley_threshold`` since that step
    (a peak-valley cycle per step, so that a double hump of one step is not two steps).

Hand-held devices (:func:`gait_modes`, :func:`swing_steps`)
    A phone in a swinging hand or a trouser pocket hangs on a limb that swings about the
    shoulder or the hip once per stride: its specific force is dominated by the limb's
    centripetal and tangential accelerations (the magnitude never falls below g, so the
    peak-valley cycle of the trunk is not there) and its gyros by the swing, a near
    sinusoidal rotation about one axis at half the step frequency.  The record is cut into
    blocks of ``block_s``; in each, the principal axis of the low-passed angular rate over
    +-``window_s / 2`` is the swing axis; a block is of the ``swing`` mode when the rate about
    it has an rms above ``swing_rate`` [rad/s], carries most of the rotation
    (``swing_share`` of the rate variance), changes sign at least twice a stride and the
    device is never at rest for long (a foot-mounted IMU, whose swings also turn about one
    axis, rests in every stride), else of the ``trunk`` mode.  In the swing mode a step is a
    reversal of the limb: a zero crossing of the rate about the swing axis, after the rate
    passed ``swing_hysteresis`` of its rms with the other sign (two steps per swing: the
    limb is at its forward and its backward extreme at the heel strikes).  In the trunk mode
    the peak detection above applies.

Step features (:func:`step_features`)
    The step frequency ``f_k = 1 / (t_k - t_(k-1))`` (the first step of a bout takes the
    interval of the next one), the variance ``sigma_f^2`` of ``|f_ib_b|`` over the step, the
    height change ``dh_k`` of the step when a height source (barometer, GNSS) is given, and the
    heading over the step (mean of the heading source between the two events).

Step length (:func:`step_lengths`; tutorial eq. 102)
    ``l_k = c_0 + c_f f_k + c_s sigma_f^2 + c_h |dh_k|``: a linear model in the step
    frequency, the specific-force variance and a slope term (the height change of the step),
    with coefficients per motion type.  The variance term measures the trunk's bounce; in
    the swing mode the variance is that of the limb's motion, so swing-mode steps take the
    frequency and slope terms only (their row has ``sigma_f^2 = 0``): the walker's step
    length as a function of the cadence holds for every way of carrying the device.  They are fitted per user by least squares from GNSS
    where available (:func:`fit_step_model`), with the prior coefficients as a weak
    regularisation; a fixed step length is the special case ``c_0 = l``.

Motion type (:func:`classify_steps`)
    running when the step frequency is above ``run_frequency`` or the specific-force standard
    deviation above ``run_sigma``; stairs when a height source shows a height rate above
    ``stairs_rate`` over the step; otherwise walking.  Between walking bouts (no step for
    ``max_interval_s``) the user is standing.  Each type has its own coefficients.

Heading (:func:`gyro_mag_heading`)
    The PDR takes the heading per IMU sample from any attitude source (the INS, an AHRS).  For
    a stand-alone PDR, :func:`gyro_mag_heading` integrates the gyro's rate about the vertical
    (the gravity direction from the low-passed specific force) from an initial heading, with
    the gyro bias from the stationary periods, and, with a magnetometer, pulls it towards the
    levelled magnetic heading (eqs. 62-63) with time constant ``tau_s``.

Track (:func:`dead_reckon`)
    Position at every step with a 2x2 covariance: each step adds its length variance along
    the step and its heading error across it; the heading error is a first-order Gauss-Markov
    process (1-sigma from the heading source, correlation time ``heading_tau_s``), so heading
    errors act on many consecutive steps as a real drift does.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numba
import numpy as np

__all__ = [
    "MOTION_TYPES",
    "DetectorSettings",
    "ClassifierSettings",
    "StepModel",
    "Steps",
    "Track",
    "detect_steps",
    "gait_modes",
    "gait_windows",
    "swing_steps",
    "GAIT_MODES",
    "step_features",
    "classify_steps",
    "step_lengths",
    "fit_step_model",
    "gnss_window_distances",
    "gyro_mag_heading",
    "dead_reckon",
    "circular_mean",
]

#: motion types of the classifier ("standing": no step in progress)
MOTION_TYPES = ("walking", "running", "stairs", "standing")
#: prior step-length coefficients (c_0 [m], c_f [m/Hz], c_s [m/(m/s^2)^2], c_h [m/m]) per type
PRIOR_COEFFICIENTS = {"walking": (0.25, 0.25, 0.0, 0.0), "running": (0.3, 0.3, 0.0, 0.0),
                      "stairs": (0.3, 0.0, 0.0, 0.0)}
#: 1-sigma of one step's random length variation, as a share of the length [-]
RANDOM_STEP_SIGMA = 0.04
#: the walking direction of the step-length fit: the GNSS course averaged over this [s]
COURSE_SMOOTH_S = 2.0
#: shortest rest of a foot-mounted IMU's stance in the gait-mode test [s]
MIN_REST_S = 0.08
#: time constant of the pull of the gyro-carried down direction to the specific force [s]
DOWN_TAU_S = 5.0
#: gait modes of the step detector (module docstring)
GAIT_MODES = ("trunk", "swing")
#: 1-sigma of the prior coefficients (the regularisation of the fit); the variance term's is
#: tight: the variance grows with the cadence, so a free c_s trades against c_f, and what it
#: takes is the trunk's bounce, not carried over to a hand, a pocket or another device
PRIOR_SIGMA = (0.5, 0.3, 0.002, 0.5)
G0 = 9.80665


@dataclass(frozen=True)
class DetectorSettings:
    """Step detector settings (SI).

    cutoff_hz : low-pass corner of |f_ib_b| [Hz]; peak_threshold : [m/s^2] above g;
    valley_threshold : [m/s^2] below g between steps; window_s : recognition window, +- [s];
    min_interval_s : shortest step [s]; max_interval_s : longest step inside a bout [s];
    g : specific-force magnitude at rest [m/s^2] (None: the median of |f| while at rest, or
    of the whole record)
    swing_rate : rms rate about the swing axis of a swing-mode block [rad/s];
    swing_share : its share of the rate variance [-]; swing_hysteresis : share of the rms
    the rate must pass between two reversals [-]; block_s, mode_window_s : mode blocks and
    their analysis window [s]
    """

    cutoff_hz: float = 5.0
    peak_threshold: float = 0.6
    valley_threshold: float = 0.3
    window_s: float = 0.15
    min_interval_s: float = 0.25
    max_interval_s: float = 1.5
    g: float | None = None
    swing_rate: float = 0.5
    swing_share: float = 0.7
    swing_hysteresis: float = 0.3
    block_s: float = 1.0
    mode_window_s: float = 3.0


@dataclass(frozen=True)
class ClassifierSettings:
    """Motion-type thresholds: run_frequency [Hz], run_sigma [m/s^2] (std of |f| over a step),
    stairs_rate [m/s] (height rate over a step, needs a height source)."""

    run_frequency: float = 2.4
    run_sigma: float = 6.0
    stairs_rate: float = 0.12


@dataclass(frozen=True)
class StepModel:
    """Step-length coefficients per motion type (tutorial eq. 102).

    coefficients : dict type -> (c_0 [m], c_f [m/Hz], c_s [m/(m/s^2)^2], c_h [m/m])
    sigma : dict type -> 1-sigma of one step's length [m]
    covariance : dict type -> (4, 4) covariance of the fitted coefficients (fitted types only)
    fitted : dict type -> number of GNSS windows the fit used (0: prior)
    scale_sigma : 1-sigma of the model's systematic relative length error [-]
    heading_offset : walking direction minus the heading source [rad] (e.g. the yaw of the
        IMU on the body; fitted from the GNSS course)
    """

    coefficients: dict = field(default_factory=lambda: dict(PRIOR_COEFFICIENTS))
    sigma: dict = field(default_factory=lambda: {"walking": 0.05, "running": 0.08,
                                                 "stairs": 0.03})
    covariance: dict = field(default_factory=dict)
    fitted: dict = field(default_factory=dict)
    heading_offset: float = 0.0
    scale_sigma: float = 0.1

    @classmethod
    def fixed(cls, length: float, sigma: float | None = None) -> "StepModel":
        """Every step ``length`` [m] (stairs too), 1-sigma ``sigma`` (default 10 %)."""
        s = 0.1 * length if sigma is None else sigma
        return cls(coefficients={k: (length, 0.0, 0.0, 0.0) for k in PRIOR_COEFFICIENTS},
                   sigma={k: s for k in PRIOR_COEFFICIENTS}, scale_sigma=0.1)

    def to_dict(self) -> dict:
        """JSON-ready form (coefficients as lists)."""
        return {"coefficients": {k: [float(c) for c in v] for k, v in self.coefficients.items()},
                "sigma_m": {k: float(v) for k, v in self.sigma.items()},
                "fitted_windows": {k: int(v) for k, v in self.fitted.items()},
                "heading_offset_rad": float(self.heading_offset),
                "scale_sigma": float(self.scale_sigma)}


@dataclass
class Steps:
    """Detected steps (one row per step; SI).

    time [s] (the peak), index (IMU sample), frequency [Hz], sigma2_f [(m/s^2)^2],
    dh [m] (height change; 0 without a height source), bout (index of the walking bout),
    start [s] (start of the step: the previous step, or time - 1/frequency for the first of a
    bout), kind (motion type), heading [rad], length [m], sigma_length [m], mode (gait mode
    of the detection: trunk | swing)
    """

    time: np.ndarray
    index: np.ndarray
    mode: np.ndarray | None = None
    frequency: np.ndarray | None = None
    sigma2_f: np.ndarray | None = None
    dh: np.ndarray | None = None
    bout: np.ndarray | None = None
    start: np.ndarray | None = None
    kind: np.ndarray | None = None
    heading: np.ndarray | None = None
    length: np.ndarray | None = None
    sigma_length: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.time.size)


@dataclass
class Track:
    """Dead-reckoned positions after each step: north, east [m] from the start, their 2x2
    covariance (k, 2, 2) [m^2], and the heading-error 1-sigma [rad]."""

    time: np.ndarray
    north: np.ndarray
    east: np.ndarray
    P: np.ndarray
    sigma_heading: np.ndarray

    @property
    def sigma_n(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.P[:, 0, 0], 0.0))

    @property
    def sigma_e(self) -> np.ndarray:
        return np.sqrt(np.maximum(self.P[:, 1, 1], 0.0))

    def at(self, t: np.ndarray, steps: Steps) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """North, east, sigma_n, sigma_e at times ``t``, moving linearly through each step
        (from its start to its event) and resting between steps."""
        t = np.asarray(t, dtype=float)
        n0 = np.concatenate([[0.0], self.north])
        e0 = np.concatenate([[0.0], self.east])
        sn = np.concatenate([[0.0], self.sigma_n])
        se = np.concatenate([[0.0], self.sigma_e])
        k = np.searchsorted(steps.time, t, side="right")      # steps completed by t
        out = [a[k].copy() for a in (n0, e0, sn, se)]
        inside = k < len(steps)
        kk = k[inside]
        s0, s1 = steps.start[kk], steps.time[kk]
        moving = t[inside] > s0
        u = np.where(moving, (t[inside] - s0) / np.maximum(s1 - s0, 1e-9), 0.0)
        for a, src in zip(out, (n0, e0, sn, se)):
            v = a[inside]
            a[inside] = v + u * (src[kk + 1] - src[kk])
        return tuple(out)


def _lowpass(x: np.ndarray, dt: float, cutoff_hz: float) -> np.ndarray:
    """Zero-phase second-order Butterworth (scipy.signal.filtfilt); none above Nyquist."""
    from scipy.signal import butter, filtfilt

    nyq = 0.5 / dt
    if cutoff_hz >= 0.95 * nyq or x.size < 16:
        return x.copy()
    b, a = butter(2, cutoff_hz / nyq)
    return filtfilt(b, a, x, padlen=min(3 * max(a.size, b.size), x.size - 1))


@numba.njit(cache=True)
def _peak_valley(a, n_win, n_min, th_peak, th_valley):  # pragma: no cover - compiled
    """Indices of the step peaks in ``a`` (module docstring: peak above th_peak, largest in
    +-n_win samples, n_min after the last one, a valley below -th_valley in between)."""
    n = a.shape[0]
    out = np.empty(n, dtype=np.int64)
    m = 0
    armed = True
    last = -n_min - 1
    for i in range(1, n - 1):
        if armed:
            if a[i] > th_peak and a[i] > a[i - 1] and i - last >= n_min:
                lo = max(0, i - n_win)
                hi = min(n, i + n_win + 1)
                best = True
                for j in range(lo, hi):
                    if a[j] > a[i]:
                        best = False
                        break
                if best:
                    out[m] = i
                    m += 1
                    last = i
                    armed = False
        elif a[i] < -th_valley:
            armed = True
    return out[:m]


def detect_steps(time, f_ib_b, settings: DetectorSettings = DetectorSettings(),
                 stationary=None, omega_ib_b=None) -> Steps:
    """Steps from the specific-force magnitude by peak detection with a recognition window,
    and (with the gyros) from the reversals of a swinging limb (module docstring).

    Parameters
    ----------
    time : (n,) array_like
        IMU sample times [s], increasing.
    f_ib_b : (n, 3) array_like
        Specific force, body [m/s^2] (rates, not increments).
    settings : DetectorSettings
    stationary : (n,) bool, optional
        Rest flags; the reference magnitude g is the median of |f| over them when given.
    omega_ib_b : (n, 3) array_like, optional
        Angular rate, body [rad/s]: with it the gait mode of each block is found
        (:func:`gait_modes`) and swing-mode blocks take the limb's reversals as steps.

    Returns
    -------
    Steps
        ``time``, ``index`` and ``mode`` filled.
    """
    t = np.asarray(time, dtype=float)
    f = np.asarray(f_ib_b, dtype=float)
    if t.ndim != 1 or f.shape != (t.size, 3) or t.size < 3:
        raise ValueError("time (n,) and f_ib_b (n, 3) with n >= 3 are needed")
    dt = float(np.median(np.diff(t)))
    norm = np.linalg.norm(f, axis=1)
    if settings.g is not None:
        g = settings.g
    elif stationary is not None and np.count_nonzero(stationary) > 10:
        g = float(np.median(norm[np.asarray(stationary, bool)]))
    else:
        g = float(np.median(norm))
    a = _lowpass(norm, dt, settings.cutoff_hz) - g
    idx = _peak_valley(a, max(1, int(round(settings.window_s / dt))),
                       max(1, int(round(settings.min_interval_s / dt))),
                       settings.peak_threshold, settings.valley_threshold)
    mode = np.full(idx.size, "trunk", dtype=object)
    if omega_ib_b is not None:
        swing, rate, level = gait_modes(t, omega_ib_b, settings, stationary=stationary)
        if np.any(swing):
            sw = swing_steps(t, rate, swing, level, settings)
            idx = np.concatenate([idx[~swing[idx]], sw])
            mode = np.concatenate([np.full(idx.size - sw.size, "trunk", dtype=object),
                                   np.full(sw.size, "swing", dtype=object)])
            order = np.argsort(idx, kind="stable")
            idx, mode = idx[order], mode[order]
            # where the modes meet: no two steps closer than the shortest step
            n_min = max(1, int(round(settings.min_interval_s / dt)))
            keep = np.ones(idx.size, bool)
            last = -n_min - 1
            for k in range(idx.size):
                if idx[k] - last < n_min:
                    keep[k] = False
                else:
                    last = idx[k]
            idx, mode = idx[keep], mode[keep]
    return Steps(time=t[idx], index=idx, mode=mode)


def gait_modes(time, omega_ib_b, settings: DetectorSettings = DetectorSettings(),
               stationary=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Swing-mode flags per sample and the low-passed rate about the swing axis [rad/s].

    Blocks of ``settings.block_s``: the principal axis of the rate (low-passed at 3 Hz,
    mean removed) over ``mode_window_s`` around the block is its swing axis (its sign kept
    from block to block); the block is of the swing mode when the rms about it exceeds
    ``swing_rate``, it holds ``swing_share`` of the rate variance, the rate changes sign at
    once in every 1.5 s of the window about a mean below half the rms (a turn does not
    reverse) and the device does not come to rest twice in the window (a foot rests in
    every stride: the ``stationary`` flags or a rate (low-passed at 10 Hz) below 0.1 rad/s for
    MIN_REST_S; a limb
    reverses in an instant).

    Returns the flags (n,), the rate about the swing axis (n,) and the rms of the rate of
    each sample's block (n,) [rad/s].
    """
    t = np.asarray(time, dtype=float)
    w = np.asarray(omega_ib_b, dtype=float)
    n = t.size
    dt = float(np.median(np.diff(t)))
    wl = np.column_stack([_lowpass(w[:, i], dt, 3.0) for i in range(3)])
    still = np.zeros(n, bool) if stationary is None else np.asarray(stationary, bool)
    w10 = np.column_stack([_lowpass(w[:, i], dt, 10.0) for i in range(3)])
    rest = np.linalg.norm(w10, axis=1) < 0.1
    nb = max(1, int(np.ceil((t[-1] - t[0]) / settings.block_s)))
    edges = np.searchsorted(t, t[0] + np.arange(nb + 1) * settings.block_s)
    edges[-1] = n
    half = 0.5 * (settings.mode_window_s - settings.block_s)
    n_rest = max(1, int(round(MIN_REST_S / dt)))
    rate = np.zeros(n)
    level = np.zeros(n)
    swing = np.zeros(n, bool)
    e_prev = None
    for b in range(nb):
        i0, i1 = edges[b], edges[b + 1]
        if i1 <= i0:
            continue
        j0 = int(np.searchsorted(t, t[i0] - half))
        j1 = int(np.searchsorted(t, t[i1 - 1] + half, side="right"))
        x = wl[j0:j1]
        if x.shape[0] < 10:
            continue
        C = np.cov(x.T)
        lam, vec = np.linalg.eigh(C)
        e = vec[:, 2]
        if e_prev is not None and e @ e_prev < 0:
            e = -e
        e_prev = e
        r = x @ e
        rate[i0:i1] = wl[i0:i1] @ e
        rms = float(np.sqrt(max(lam[2], 0.0)))
        level[i0:i1] = rms
        share = float(lam[2] / max(np.sum(lam), 1e-12))
        crossings = int(np.count_nonzero(np.diff(np.signbit(r))))     # a turn does not cross
        need = (t[j1 - 1] - t[j0]) / 1.5
        # a foot rests in every stride: two or more rests in the window (a walk that starts
        # or ends has one)
        at_rest = _rest_runs(rest[j0:j1] | still[j0:j1], n_rest) >= 2
        swing[i0:i1] = (rms > settings.swing_rate and share > settings.swing_share
                        and crossings >= need and abs(float(np.mean(r))) < 0.5 * rms
                        and not at_rest)
    return swing, rate, level


def gait_windows(step_time, *, min_duration: float = 2.0, max_interval: float = 1.5,
                 skip_first: int = 1) -> np.ndarray:
    """Windows over whole gait cycles: from a step event to the first one at least
    ``min_duration`` later, back to back, inside walking bouts (no step interval above
    ``max_interval``).

    At each step event the walker's gait is at the same phase (a trunk's heel strike, a
    swinging limb's reversal), so over such a window the device's mean acceleration is the
    walker's velocity change over its length (the AHRS's gait-cycle levelling,
    :func:`insproc.nav.ahrs.run_ahrs`).  The first ``skip_first`` steps of each bout, where
    the walker still speeds up, start no window.

    Parameters
    ----------
    step_time : (k,) step event times [s], increasing (:func:`detect_steps`)

    Returns
    -------
    (w, 2) ndarray
        Start and end times [s].
    """
    t = np.asarray(step_time, dtype=float)
    out = []
    if t.size < 2:
        return np.zeros((0, 2))
    bout_start = np.concatenate([[True], np.diff(t) > max_interval])
    i = 0
    since = 0
    while i < t.size - 1:
        if bout_start[i]:
            since = 0
        if since < skip_first:
            since += 1
            i += 1
            continue
        j = i + 1
        while j < t.size and not bout_start[j] and t[j] - t[i] < min_duration:
            j += 1
        if j >= t.size or bout_start[j]:
            i = j
            continue
        out.append((t[i], t[j]))
        i = j
    return np.asarray(out, dtype=float).reshape(-1, 2)


def _rest_runs(q: np.ndarray, n_min: int) -> int:
    """Number of runs of True in q at least n_min samples long."""
    d = np.diff(np.concatenate([[0], q.astype(np.int8), [0]]))
    a, b = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return int(np.count_nonzero(b - a >= n_min))


def swing_steps(time, rate, swing, level, settings: DetectorSettings = DetectorSettings()) -> np.ndarray:
    """Sample indices of the limb's reversals inside the swing-mode samples: zero crossings
    of ``rate`` after it passed ``swing_hysteresis`` times ``level`` (the rms of the rate
    around each sample, :func:`gait_modes`) with the sign before the crossing."""
    t = np.asarray(time, dtype=float)
    r = np.asarray(rate, dtype=float)
    sw = np.asarray(swing, bool)
    if not np.any(sw):
        return np.zeros(0, np.int64)
    dt = float(np.median(np.diff(t)))
    h = settings.swing_hysteresis * np.asarray(level, dtype=float)
    n_min = max(1, int(round(settings.min_interval_s / dt)))
    return _reversals(r, sw, h, n_min)


@numba.njit(cache=True)
def _reversals(r, sw, h, n_min):  # pragma: no cover - compiled
    """Zero crossings of r inside sw, each after |r| > h with the sign before it."""
    n = r.shape[0]
    out = np.empty(n, dtype=np.int64)
    m = 0
    armed = 0                      # +1: passed +h since the last crossing, -1: passed -h
    last = -n_min - 1
    for i in range(1, n):
        if not sw[i]:
            armed = 0
            continue
        down = r[i - 1] > 0.0 >= r[i]
        up = r[i - 1] < 0.0 <= r[i]
        if (down and armed == 1) or (up and armed == -1):
            k = i if abs(r[i]) < abs(r[i - 1]) else i - 1
            if k - last >= n_min:
                out[m] = k
                m += 1
                last = k
            armed = 0
        if r[i] > h[i]:
            armed = 1
        elif r[i] < -h[i]:
            armed = -1
    return out[:m]


def step_features(steps: Steps, time, f_ib_b, *, max_interval_s: float = 1.5,
                  height_time=None, height=None) -> Steps:
    """Frequency, specific-force variance, bouts and (with a height source) height change of
    each step (see the module docstring).

    Parameters
    ----------
    steps : Steps
        From :func:`detect_steps`.
    time, f_ib_b : IMU times [s] and specific force [m/s^2].
    max_interval_s : float
        A longer gap starts a new walking bout [s].
    height_time, height : (m,) array_like, optional
        A height source (barometer, GNSS; any smooth height) [s], [m].

    Returns
    -------
    Steps
        A copy with frequency, sigma2_f, dh, bout and start.
    """
    t = np.asarray(time, dtype=float)
    norm = np.linalg.norm(np.asarray(f_ib_b, dtype=float), axis=1)
    ts = steps.time
    n = ts.size
    if n == 0:
        z = np.zeros(0)
        return replace(steps, frequency=z, sigma2_f=z, dh=z, bout=np.zeros(0, int), start=z)
    gap = np.diff(ts)
    new_bout = np.concatenate([[True], gap > max_interval_s])
    bout = np.cumsum(new_bout) - 1
    interval = np.empty(n)
    interval[1:] = gap
    # the first step of a bout: the interval of the next step of the bout (else the median)
    med = float(np.median(gap[gap <= max_interval_s])) if np.any(gap <= max_interval_s) else 0.55
    for k in np.flatnonzero(new_bout):
        nxt = k + 1
        interval[k] = gap[k] if nxt < n and not new_bout[nxt] else med
    start = ts - interval
    c1 = np.concatenate([[0.0], np.cumsum(norm)])
    c2 = np.concatenate([[0.0], np.cumsum(norm * norm)])
    lo = np.searchsorted(t, start, side="right")
    hi = np.searchsorted(t, ts, side="right")
    cnt = np.maximum(hi - lo, 1)
    mean = (c1[hi] - c1[lo]) / cnt
    var = np.maximum((c2[hi] - c2[lo]) / cnt - mean * mean, 0.0)
    dh = np.zeros(n)
    if height is not None and height_time is not None:
        ht = np.asarray(height_time, dtype=float)
        hv = np.asarray(height, dtype=float)
        dh = np.interp(ts, ht, hv) - np.interp(start, ht, hv)
    return replace(steps, frequency=1.0 / interval, sigma2_f=var, dh=dh, bout=bout, start=start)


def classify_steps(steps: Steps, settings: ClassifierSettings = ClassifierSettings(),
                   has_height: bool = False) -> Steps:
    """Motion type of each step (module docstring): running, stairs or walking."""
    f = steps.frequency
    sig = np.sqrt(steps.sigma2_f)
    kind = np.full(f.shape, "walking", dtype=object)
    if has_height:
        rate = np.abs(steps.dh) * f
        kind[rate > settings.stairs_rate] = "stairs"
    if steps.mode is not None:          # a swinging limb's |f| is not the trunk's
        sig = np.where(np.asarray(steps.mode).astype(str) == "swing", 0.0, sig)
    kind[(f > settings.run_frequency) | (sig > settings.run_sigma)] = "running"
    return replace(steps, kind=kind)


def _design(steps: Steps) -> np.ndarray:
    """Rows (1, f, sigma_f^2, |dh|) of the step-length model, (k, 4); sigma_f^2 = 0 for the
    steps of the swing mode (module docstring)."""
    var = steps.sigma2_f
    if steps.mode is not None:
        var = np.where(np.asarray(steps.mode).astype(str) == "swing", 0.0, var)
    return np.column_stack([np.ones(len(steps)), steps.frequency, var, np.abs(steps.dh)])


def step_lengths(steps: Steps, model: StepModel) -> Steps:
    """Length of each step from the model of its motion type (eq. 102), and the 1-sigma of
    its random part (the systematic part is ``model.scale_sigma``, see :func:`dead_reckon`)."""
    X = _design(steps)
    length = np.empty(len(steps))
    sigma = np.empty(len(steps))
    for k in np.unique(steps.kind):
        sel = steps.kind == k
        c = np.asarray(model.coefficients.get(k, model.coefficients["walking"]), dtype=float)
        length[sel] = X[sel] @ c
        sigma[sel] = model.sigma.get(k, model.sigma.get("walking", 0.05))
    return replace(steps, length=np.maximum(length, 0.0), sigma_length=sigma)


def circular_mean(angles: np.ndarray, axis=None) -> np.ndarray:
    """Mean direction of angles [rad] in (-pi, pi]."""
    return np.arctan2(np.mean(np.sin(angles), axis=axis), np.mean(np.cos(angles), axis=axis))


def step_headings(steps: Steps, time, heading) -> Steps:
    """Heading of each step: the circular mean of the heading source over the step."""
    t = np.asarray(time, dtype=float)
    psi = np.unwrap(np.asarray(heading, dtype=float))
    c = np.concatenate([[0.0], np.cumsum(psi)])
    lo = np.searchsorted(t, steps.start, side="right")
    hi = np.searchsorted(t, steps.time, side="right")
    cnt = np.maximum(hi - lo, 1)
    mean = (c[hi] - c[lo]) / cnt
    empty = hi <= lo
    mean[empty] = np.interp(steps.time[empty], t, psi)
    return replace(steps, heading=np.angle(np.exp(1j * mean)))


def gnss_window_distances(steps: Steps, gnss_time, v_ea_n, *, window_s: float = 10.0,
                          min_speed: float = 0.3, heading_offset: float = 0.0,
                          walking_direction: str = "course", velocity_span: float = 0.0,
                          max_turn: float | None = None):
    """Least-squares rows for the step-length fit from GNSS velocities.

    The record is cut into windows of ``window_s`` between GNSS epochs; inside each, the
    distance walked is the trapezoidal integral of the GNSS velocity projected onto the
    walking direction (the GNSS course averaged over ``COURSE_SMOOTH_S``: a hand-held
    device's heading is not the walking direction, and the GNSS noise across it does not
    lengthen the walk), and the model's prediction is the sum of the step
    lengths weighted by the share of each step inside the window (steps taken as uniform in
    speed).  Windows with a bout boundary, a change of motion type, a GNSS gap or a speed
    below ``min_speed`` are left out.

    ``walking_direction``: ``course`` (the GNSS course, as above) or ``heading`` (the steps'
    heading plus ``heading_offset``).  Velocities whose noise is not small against the
    walking speed (a positions-only log: the positions' slope) make the course follow their
    noise, and the projection onto it then lengthens every window by about
    ``sigma_perp^2 / (2 v^2)``; the heading source's direction is independent of the GNSS
    noise, and a heading error ``e`` only shortens the window by ``1 - cos e``.

    Velocities that are the positions' slope over ``velocity_span`` [s] are chords of the
    path: through a turn their mean is shorter than the walk.  With ``max_turn`` [rad] a
    window whose steps' heading turns more than that over the window and half the span on
    either side is left out.

    Returns
    -------
    X : (w, 4) window sums of the model rows; D : (w,) GNSS distances [m]; var_D : (w,)
    their variances [m^2] (from the GNSS velocity noise, if known, else 0.1 m/s);
    kind : (w,) motion type of each window; n_epochs : (w,)
    """
    tg = np.asarray(gnss_time, dtype=float)
    v = np.asarray(v_ea_n, dtype=float)
    ok = np.all(np.isfinite(v[:, :2]), axis=1)
    tg, v = tg[ok], v[ok]
    rows, D, var, kinds, counts = [], [], [], [], []
    if len(steps) < 2 or tg.size < 3:
        return np.zeros((0, 4)), np.zeros(0), np.zeros(0), np.zeros(0, object), np.zeros(0, int)
    dtg = float(np.median(np.diff(tg)))
    per = max(2, int(round(window_s / dtg)))
    # the walking direction: the GNSS course over a stride or more (COURSE_SMOOTH_S), so that
    # neither a device turning on its limb nor the heading source's errors shorten the walk
    k_s = max(1, int(round(COURSE_SMOOTH_S / dtg)))
    ker = np.ones(k_s) / k_s
    if walking_direction == "heading":
        psi = np.interp(tg, steps.time, np.unwrap(steps.heading)) + heading_offset
        u_g = np.column_stack([np.cos(psi), np.sin(psi)])
    else:
        v_s = np.column_stack([np.convolve(v[:, i], ker, mode="same") for i in (0, 1)])
        u_g = v_s / np.maximum(np.linalg.norm(v_s, axis=1, keepdims=True), 1e-9)
    Xs = _design(steps)
    s0, s1 = steps.start, steps.time
    for i0 in range(0, tg.size - per, per):
        i1 = i0 + per
        ta, tb = tg[i0], tg[i1]
        seg = slice(i0, i1 + 1)
        if np.max(np.diff(tg[seg])) > 1.5 * dtg:
            continue
        ov = np.clip(np.minimum(s1, tb) - np.maximum(s0, ta), 0.0, None) / np.maximum(s1 - s0, 1e-9)
        inside = ov > 0
        if inside.sum() < 3:
            continue
        if np.unique(steps.bout[inside]).size != 1 or np.unique(steps.kind[inside]).size != 1:
            continue
        # the window must lie inside the bout: steps covering both of its ends
        if not (np.any((s0 <= ta) & (s1 >= ta)) and np.any((s0 <= tb) & (s1 >= tb))):
            continue
        if max_turn is not None:
            near = (s1 >= ta - 0.5 * velocity_span) & (s0 <= tb + 0.5 * velocity_span)
            psi_w = np.unwrap(steps.heading[near])
            if psi_w.size and float(np.max(psi_w) - np.min(psi_w)) > max_turn:
                continue
        along = v[seg, 0] * u_g[seg, 0] + v[seg, 1] * u_g[seg, 1]
        if np.mean(along) < min_speed:
            continue
        dist = float(np.trapezoid(along, tg[seg])) if hasattr(np, "trapezoid") else \
            float(np.trapz(along, tg[seg]))
        rows.append(ov[inside] @ Xs[inside])
        D.append(dist)
        var.append(per * dtg * dtg)          # scaled later by the velocity variance
        kinds.append(steps.kind[inside][0])
        counts.append(per + 1)
    return (np.array(rows).reshape(-1, 4), np.array(D), np.array(var),
            np.array(kinds, dtype=object), np.array(counts, dtype=int))


def fit_step_model(steps: Steps, gnss_time, v_ea_n, *, sigma_v: float = 0.1,
                   window_s: float = 10.0, prior: StepModel | None = None,
                   min_windows: int = 3, heading_offset: float = 0.0,
                   walking_direction: str = "course",
                   end_sigma: float | None = None, velocity_span: float = 0.0,
                   max_turn: float | None = None) -> StepModel:
    """Fit the step-length coefficients per motion type by least squares from GNSS velocities.

    Each window of :func:`gnss_window_distances` is one equation ``X_w c = D_w`` with variance
    ``sigma_v^2 T_w dt_g`` (white velocity noise integrated over the window); the prior
    coefficients with :data:`PRIOR_SIGMA` regularise it (so that a frequency range too narrow
    to separate the terms leaves them at the prior).  Types with fewer than ``min_windows``
    windows keep the prior.  The 1-sigma of one step is the rms of the window residuals
    beyond the GNSS noise, per step.

    Parameters
    ----------
    steps : Steps
        With features, kinds and headings.
    gnss_time, v_ea_n : GNSS epochs [s] and NED velocities [m/s].
    sigma_v : float
        1-sigma of the GNSS horizontal velocity [m/s].
    walking_direction : str
        What the velocities are projected onto (:func:`gnss_window_distances`).
    end_sigma : float, optional
        For velocities that are the positions' slope: the 1-sigma of the smoothed position
        at each window end [m] (:func:`insproc.sensors.gnss_track.slope_end_sigma`); their sum
        over a window is the difference of the two, variance ``2 end_sigma^2``, in place of
        the white-noise ``sigma_v^2 T_w dt_g``.
    velocity_span, max_turn : float, optional
        Windows turning more than ``max_turn`` are left out (:func:`gnss_window_distances`).
    """
    prior = prior or StepModel()
    X, D, var, kinds, _ = gnss_window_distances(steps, gnss_time, v_ea_n, window_s=window_s,
                                                heading_offset=heading_offset,
                                                walking_direction=walking_direction,
                                                velocity_span=velocity_span, max_turn=max_turn)
    var = var * sigma_v * sigma_v if end_sigma is None else np.full(var.shape, 2.0 * end_sigma**2)
    coef = dict(prior.coefficients)
    sig = dict(prior.sigma)
    cov = dict(prior.covariance)
    fitted = {k: 0 for k in coef}
    P0 = np.diag(np.asarray(PRIOR_SIGMA, dtype=float) ** 2)
    has_h = bool(np.any(steps.dh != 0))
    if not has_h:
        P0[3, 3] = 1e-12
    for k in np.unique(kinds):
        sel = kinds == k
        if sel.sum() < min_windows:
            continue
        Xk, Dk, Rk = X[sel], D[sel], var[sel]
        c0 = np.asarray(prior.coefficients.get(k, PRIOR_COEFFICIENTS["walking"]), dtype=float)
        # scale the columns for conditioning, solve the regularised normal equations
        W = 1.0 / Rk
        Pinv = np.linalg.inv(P0)
        A = Xk.T @ (W[:, None] * Xk) + Pinv
        b = Xk.T @ (W * Dk) + Pinv @ c0
        Ainv = np.linalg.inv(A)
        c = Ainv @ b
        coef[k] = tuple(float(v) for v in c)
        # the random part of one step's length is far below the GNSS noise of a window: keep
        # a share of the mean length; the coefficient covariance carries the systematic part
        sig[k] = float(RANDOM_STEP_SIGMA * np.mean(Dk / np.maximum(Xk[:, 0], 1.0)))
        cov[k] = Ainv
        fitted[k] = int(sel.sum())
    # systematic relative error: the coefficients' uncertainty over the windows' mean row
    scale = prior.scale_sigma
    rel = []
    for k, n_w in fitted.items():
        if n_w:
            sel = kinds == k
            xm = X[sel].sum(axis=0) / X[sel, 0].sum()
            rel.append(np.sqrt(xm @ cov[k] @ xm) / max(float(xm @ np.asarray(coef[k])), 1e-3))
    if rel:
        scale = float(max(rel))
    return StepModel(coefficients=coef, sigma=sig, covariance=cov, fitted=fitted,
                     heading_offset=heading_offset, scale_sigma=scale)


def gnss_heading_offset(steps: Steps, gnss_time, v_ea_n, *, min_speed: float = 0.5,
                        correlation_s: float = 0.0, with_sigma: bool = False):
    """Walking direction minus the heading source at the GNSS epochs inside bouts, moving
    faster than ``min_speed``: the direction of the mean GNSS velocity rotated by minus the
    steps' heading (each epoch weighed by its speed, so that velocity noise, whatever its
    size against the speed, averages out instead of turning the mean).

    With ``with_sigma`` returns (offset, 1-sigma): the scatter of the rotated velocities
    across their mean over the mean speed, over the independent epochs (one per
    ``correlation_s``, the velocities' own window when they are the positions' slope); it
    holds the velocity noise, the heading source's errors and the walker's sway.  None (or
    (None, None)) with fewer than ten such epochs."""
    tg = np.asarray(gnss_time, dtype=float)
    v = np.asarray(v_ea_n, dtype=float)
    speed = np.hypot(v[:, 0], v[:, 1])
    k = np.searchsorted(steps.time, tg)
    inside = (k > 0) & (k < len(steps))
    kk = np.clip(k, 1, max(len(steps) - 1, 1))
    same_bout = inside & (steps.bout[kk] == steps.bout[kk - 1]) if len(steps) > 1 else inside
    ok = same_bout & (speed > min_speed) & np.all(np.isfinite(v[:, :2]), axis=1)
    if ok.sum() < 10:
        return (None, None) if with_sigma else None
    psi = np.interp(tg[ok], steps.time, np.unwrap(steps.heading))
    z = (v[ok, 0] + 1j * v[ok, 1]) * np.exp(-1j * psi)
    mean = complex(np.mean(z))
    offset = float(np.angle(mean))
    if not with_sigma:
        return offset
    across = np.imag(z * np.exp(-1j * offset))
    dt = float(np.median(np.diff(tg))) if tg.size > 1 else 1.0
    n_eff = max(1.0, z.size * dt / max(dt, correlation_s))
    sigma = float(np.std(across) / (max(abs(mean), 1e-9) * np.sqrt(n_eff)))
    return offset, sigma


@numba.njit(cache=True)
def _heading_kernel(dt, w_down, psi0, mag_idx, mag_psi, mag_ok, k_mag):  # pragma: no cover
    """psi_k = psi_(k-1) + w_down_k dt_k, pulled by k_mag * wrap(psi_mag - psi) at the
    magnetometer samples (mag_idx: IMU sample of each, increasing)."""
    n = w_down.shape[0]
    psi = np.empty(n)
    p = psi0
    j = 0
    m = mag_idx.shape[0]
    for i in range(n):
        if i > 0:
            p += w_down[i] * dt[i]
        while j < m and mag_idx[j] <= i:
            if mag_ok[j]:
                d = mag_psi[j] - p
                d = np.arctan2(np.sin(d), np.cos(d))
                p += k_mag[j] * d
            j += 1
        psi[i] = p
    return psi


def level_down_b(time, f_ib_b, smooth_s: float = 1.0, omega_ib_b=None,
                 tau_s: float = DOWN_TAU_S) -> np.ndarray:
    """Unit down vector in body axes (n, 3): the low-passed specific force, or, with the
    gyros, the down direction carried by the angular rate and pulled toward the specific
    force's with time constant ``tau_s`` (a complementary filter, Groves 2015 eq. 64 in
    vector form): a device that swings on a limb tilts faster than a low-pass can follow,
    and its limb's accelerations average out over the pull's seconds, not within a stride."""
    t = np.asarray(time, dtype=float)
    f = np.asarray(f_ib_b, dtype=float)
    dt = float(np.median(np.diff(t)))
    if omega_ib_b is not None:
        w = np.asarray(omega_ib_b, dtype=float)
        k = min(1.0, dt / tau_s)
        # start from the specific force averaged over the first second
        n0 = max(1, min(t.size, int(round(1.0 / dt))))
        d0 = -f[:n0].mean(axis=0)
        return _track_down(np.diff(t, prepend=t[0]), w, f, d0 / np.linalg.norm(d0), k)
    fl = np.column_stack([_lowpass(f[:, i], dt, 1.0 / smooth_s) for i in range(3)])
    return -fl / np.linalg.norm(fl, axis=1, keepdims=True)


@numba.njit(cache=True)
def _track_down(dt, w, f, d0, k):  # pragma: no cover - compiled
    """d_k: d_(k-1) turned by -omega dt (a nav-fixed vector seen from the turning body),
    then pulled by k toward -f/|f|, normalised."""
    n = w.shape[0]
    out = np.empty((n, 3))
    d = d0.copy()
    for i in range(n):
        if i > 0:
            rx, ry, rz = w[i, 0] * dt[i], w[i, 1] * dt[i], w[i, 2] * dt[i]
            # d <- d - r x d (first order), r small at the IMU rate
            cx = ry * d[2] - rz * d[1]
            cy = rz * d[0] - rx * d[2]
            cz = rx * d[1] - ry * d[0]
            d[0] -= cx
            d[1] -= cy
            d[2] -= cz
        fn = np.sqrt(f[i, 0] ** 2 + f[i, 1] ** 2 + f[i, 2] ** 2)
        if fn > 0.0:
            for j in range(3):
                d[j] += k * (-f[i, j] / fn - d[j])
        dn = np.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        for j in range(3):
            d[j] /= dn
            out[i, j] = d[j]
    return out


def magnetic_heading_b(m_b: np.ndarray, down_b: np.ndarray, declination: float) -> np.ndarray:
    """Levelled magnetic heading (Groves eqs. 62-63) with roll and pitch from ``down_b``."""
    roll = np.arctan2(down_b[:, 1], down_b[:, 2])
    pitch = -np.arcsin(np.clip(down_b[:, 0], -1.0, 1.0))
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    psi = np.arctan2(-m_b[:, 1] * cr + m_b[:, 2] * sr,                                  # eq. 62
                     m_b[:, 0] * cp + m_b[:, 1] * sr * sp + m_b[:, 2] * cr * sp)
    return psi + declination                                                            # eq. 63


def gyro_mag_heading(time, f_ib_b, omega_ib_b, psi0: float, *, stationary=None,
                     mag_time=None, m_b=None, declination: float = 0.0, tau_s: float = 20.0,
                     L_b: float | None = None, gyro_noise_psd: float = 0.0,
                     gyro_bias_sd: float = 0.0, mag_sigma: float = np.radians(3.0),
                     psi0_sigma: float = np.radians(2.0)):
    """Heading [rad] at every IMU sample from the gyros about the vertical and (optionally) the
    magnetometer, and its 1-sigma (module docstring).

    Parameters
    ----------
    time, f_ib_b, omega_ib_b : IMU record (rates) [s], [m/s^2], [rad/s].
    psi0 : float
        Heading at the first sample [rad] (an aligned start).
    stationary : (n,) bool, optional
        Rest flags: the gyro bias about the vertical is the mean rate over each rest period,
        interpolated between them (none: no bias correction).
    mag_time, m_b : magnetometer samples [s] and field in body axes (calibrated).
    declination : [rad]; tau_s : time constant of the pull to the magnetic heading [s].
    L_b : latitude [rad] to take the Earth rate out (None: left in).
    gyro_noise_psd : [rad^2/s], gyro_bias_sd : [rad/s] residual bias, mag_sigma : [rad],
        psi0_sigma : [rad] of the initial heading: for the sigma.

    Returns
    -------
    psi : (n,) [rad] unwrapped; sigma : (n,) [rad]
    """
    t = np.asarray(time, dtype=float)
    w = np.asarray(omega_ib_b, dtype=float)
    down = level_down_b(t, f_ib_b, omega_ib_b=w)
    w_down = np.einsum("ij,ij->i", w, down)
    if L_b is not None:
        w_down = w_down + 7.292115e-5 * np.sin(L_b)     # omega_ie_n . down = -Omega sin L
    if stationary is not None and np.any(stationary):
        st = np.asarray(stationary, bool)
        edges = np.diff(np.concatenate([[0], st.astype(np.int8), [0]]))
        a, b = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        mid, val = [], []
        for i, j in zip(a, b):
            if j - i >= 10:
                mid.append(0.5 * (t[i] + t[j - 1]))
                val.append(float(np.mean(w_down[i:j])))
        if mid:
            w_down = w_down - np.interp(t, mid, val)
            w_down[st] = 0.0                                 # at rest the heading holds
    dt = np.diff(t, prepend=t[0])
    mag_idx = np.zeros(0, np.int64)
    mag_psi = np.zeros(0)
    mag_ok = np.zeros(0, np.bool_)
    k_mag = np.zeros(0)
    if mag_time is not None and m_b is not None and len(mag_time):
        mt = np.asarray(mag_time, dtype=float)
        inside = (mt >= t[0]) & (mt <= t[-1])
        mt = mt[inside]
        mb = np.asarray(m_b, dtype=float)[inside]
        mag_idx = np.searchsorted(t, mt).astype(np.int64)
        d_m = down[np.clip(mag_idx, 0, t.size - 1)]
        mag_psi = magnetic_heading_b(mb, d_m, declination)
        mag_ok = np.all(np.isfinite(mag_psi[:, None]), axis=1)
        dtm = float(np.median(np.diff(mt))) if mt.size > 1 else 1.0
        k_mag = np.full(mt.size, min(1.0, dtm / tau_s))
    psi = _heading_kernel(dt, w_down, float(psi0), mag_idx, mag_psi, mag_ok, k_mag)
    # sigma: random walk of the gyro noise plus the residual bias, bounded by the magnetometer
    el = t - t[0]
    var = psi0_sigma**2 + gyro_noise_psd * el + (gyro_bias_sd * el) ** 2
    if mag_idx.size:
        var = 1.0 / (1.0 / np.maximum(var, 1e-12) + 1.0 / (mag_sigma**2))
    return psi, np.sqrt(var)


def dead_reckon(steps: Steps, *, sigma_heading=None, heading_tau_s: float = 60.0,
                scale_sigma: float = 0.0) -> Track:
    """Positions after every step and their covariance (module docstring).

    The error state is (dN, dE, dpsi, ds): each step adds its random length error along the
    step (``sigma_length``), the heading error turns it (first-order Gauss-Markov, 1-sigma
    ``sigma_heading``, correlation time ``heading_tau_s``), and a relative step-length scale
    error ``ds`` (1-sigma ``scale_sigma``: the systematic error of the step-length model)
    acts on every step alike.

    Parameters
    ----------
    steps : Steps
        With ``heading`` [rad], ``length`` [m] and ``sigma_length`` [m].
    sigma_heading : (k,) array_like, optional
        1-sigma of the heading at each step [rad] (default 2 deg).
    heading_tau_s : float
        Correlation time of the heading error [s].
    scale_sigma : float
        1-sigma of the step-length scale error [-].
    """
    n = len(steps)
    s_psi = np.full(n, np.radians(2.0)) if sigma_heading is None else \
        np.asarray(sigma_heading, dtype=float)
    N = np.empty(n)
    E = np.empty(n)
    P_out = np.empty((n, 2, 2))
    P = np.zeros((4, 4))                        # dN, dE, dpsi, ds
    if n:
        P[2, 2] = s_psi[0] ** 2
    P[3, 3] = scale_sigma**2
    x = np.zeros(2)
    t_prev = steps.time[0] if n else 0.0
    for k in range(n):
        L, psi = steps.length[k], steps.heading[k]
        c, s = np.cos(psi), np.sin(psi)
        dt = max(steps.time[k] - t_prev, 0.0)
        t_prev = steps.time[k]
        phi = np.exp(-dt / heading_tau_s)
        F = np.array([[1.0, 0.0, -L * s, L * c], [0.0, 1.0, L * c, L * s],
                      [0.0, 0.0, phi, 0.0], [0.0, 0.0, 0.0, 1.0]])
        P = F @ P @ F.T
        P[2, 2] += (1.0 - phi * phi) * s_psi[k] ** 2
        g = np.array([c, s, 0.0, 0.0])
        P += np.outer(g, g) * steps.sigma_length[k] ** 2
        x += L * np.array([c, s])
        N[k], E[k] = x
        P_out[k] = P[:2, :2]
    return Track(time=steps.time.copy(), north=N, east=E, P=P_out, sigma_heading=s_psi)
