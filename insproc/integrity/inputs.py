"""Input integrity checks: what is wrong with the sensor logs before any navigation is done.

Groves (2015, sec. IX) starts integrity monitoring at the sensors: faults are cheapest to
catch where they enter, before the strapdown integrates them into position errors.  These
checks look at each log on its own (IMU, GNSS, magnetometer), on plain arrays, and describe
every finding as an :class:`~insproc.integrity.events.IntegrityEvent` with its time span,
severity and the action the data call for.  They never modify the data.

Checks (all thresholds in :class:`InputCheckThresholds`)
--------------------------------------------------------
time (every log)
    non-finite times; duplicated times and time going backwards (the samples that are not
    after every earlier one are excluded, the rest form the strictly increasing time base
    of the other checks; a step back that is a tick counter's wrap or a clock reset, as
    :func:`insproc.integrity.timebase.repair_time` finds them, is named so); gaps longer than ``gap_factor`` x the nominal (median) interval;
    stretches whose median interval differs from the nominal one by more than
    ``rate_change_tolerance`` (a rate change); a jitter note when the 1st-99th percentile of
    the intervals strays more than ``jitter_tolerance`` from the nominal one.
IMU
    NaN/infinite values; values beyond the operating range ``*_range`` of the
    :class:`~insproc.sensors.spec.ImuErrorSpec` (impossible for the sensor: a wrong unit or
    corrupt data) and values at the range limit (saturation, within one quantization level);
    without a range, flat tops at a channel's extreme (clipping at an unknown limit); a
    channel stuck at one value for ``stuck_min_duration`` and ``stuck_min_samples``; a triad
    outputting exact zeros (the specific force is never zero on Earth, so two all-zero
    accelerometer samples suffice; a gyro triad must be zero as long as a stuck channel);
    whole records repeating the previous one far more often than chance (stale samples).
    Increments are compared with the range as rates (increment / interval).
GNSS
    NaN and latitude beyond +-90 deg; position jumps: each epoch is predicted from the last
    accepted one with the trapezoidal integral of the receiver's velocities (Groves book
    sec. 14.2: the velocity is the time derivative of the position), or, without velocities,
    by constant-velocity extrapolation within an acceleration envelope ``gnss_max_accel``;
    an epoch whose residual fails the chi-square test (false-alarm probability
    ``gnss_false_alarm_probability`` per epoch, 3 degrees of freedom, with the file's sigmas
    times the configured scale) and exceeds ``gnss_min_jump`` is a candidate: when a later
    epoch within ``gnss_outlier_window`` returns to the predicted track, the candidates are
    outliers (excluded), else the track has stepped (a jump, flagged); fix quality below the
    log's most common one, and fewer than ``gnss_min_sats`` satellites.
magnetometer
    NaN, stuck channels, zero output, repeated records, and the field magnitude
    (after the configured hard/soft-iron calibration) outside ``mag_intensity_tolerance`` of
    the World Magnetic Model intensity at the log's position and date.

Default thresholds give at most one false alarm per hour on clean simulated logs: none at all
on one hour of each shipped scenario (car with tactical and consumer IMUs, aircraft, ship,
pedestrian, static; ``insproc simulate`` then ``insproc check``), where the closest margins
were the whole-record repeats of a quantized tactical IMU at rest (2.5 times chance, limit
10) and the GNSS residuals of 1 Hz RTK-like fixes in turns (0.46 m, limit 1 m).

Frames: ranges, saturation and stuck values belong to one sensor axis each, so the IMU and
magnetometer checks should see sensor-axis values (as :mod:`insproc.io.rawcsv` gives them);
body-frame containers are equivalent when the mounting is a signed permutation (canonical
files: the identity).

:func:`check_inputs` runs everything on loaded containers (:class:`~insproc.timeseries.ImuData`,
:class:`~insproc.timeseries.GnssData`, :class:`~insproc.timeseries.MagData`, or any object with
the same attributes, such as the unvalidated logs of :mod:`insproc.io.rawcsv`) and returns an
:class:`InputCheckReport` whose :meth:`~InputCheckReport.to_dict` is JSON-ready.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np

from insproc.earth import C_e_n, llh_to_ecef
from insproc.errors import ConfigError
from insproc.integrity.events import (
    IntegrityEvent,
    cap_events,
    counts_by_severity,
    counts_by_type,
    verdict,
)
from insproc.integrity.timebase import repair_time
from insproc.integrity.timebase import runs_of as _runs
from insproc.sensors.spec import ImuErrorSpec
from insproc.units import DEG, G0

__all__ = [
    "InputCheckThresholds",
    "InputCheckReport",
    "check_time",
    "check_imu",
    "check_gnss",
    "check_mag",
    "check_inputs",
    "exclusion_mask",
]

#: Sensor order of reports.
SENSOR_ORDER = ("imu", "gnss", "mag")


@dataclass(frozen=True)
class InputCheckThresholds:
    """Thresholds of the input checks (SI units; defaults give <= 1 false alarm per hour).

    Attributes
    ----------
    gap_factor : float [-]
        A gap is an interval longer than this times the nominal (median) interval.
    rate_window : float [s]
        Length of the stretches over which the median interval is compared with the nominal.
    rate_min_samples : int
        At least this many intervals per stretch.
    rate_change_tolerance : float [-]
        Relative difference of a stretch's median interval that is a rate change.
    jitter_tolerance : float [-]
        Relative spread (1st-99th percentile) of the regular intervals reported as jitter.
    stuck_min_duration : float [s]
        A channel repeating one value for at least this long (and ``stuck_min_samples``) is stuck.
    stuck_min_samples : int
        ... and for at least this many samples,
    stuck_context : float [s]
        ... and improbably long for the channel's repeat rate over this span around it,
    stuck_chance : float [-]
        ... that is, less likely than this by chance.
    stuck_noiseless : float [-]
        A channel whose samples repeat the previous one this often over the whole log has no
        noise to speak of (error-free simulation, very coarse quantization): no stuck test.
    zero_min_samples : int
        Consecutive all-zero accelerometer (or magnetometer) samples that are a null output.
    repeated_min_count : int
        Fewest whole-record repeats reported.
    repeated_chance_factor : float [-]
        Whole-record repeats are reported when they are this many times more frequent than
        the channels' own repeat rates predict (independent channels).
    saturation_min_samples : int
        Samples at the range limit that make a saturation event.
    clip_min_samples : int
        Without a range: consecutive samples at a channel's extreme that look clipped.
    clip_min_sigma : float [-]
        ... and that extreme lies this many robust sigmas from the channel's median.
    gnss_false_alarm_probability : float [-]
        Probability per epoch that the chi-square jump test rejects a fault-free epoch.
    gnss_min_jump : float [m]
        Smallest position residual that is a jump or an outlier (receivers' sigmas are often
        optimistic).
    gnss_max_accel : float [m/s^2]
        Motion envelope of the constant-velocity prediction (logs without velocities).
    gnss_outlier_window : float [s]
        Longest burst of outliers after which the track must return.
    gnss_max_test_gap : float [s]
        Epochs further apart are not tested against each other (an outage: the velocities'
        integral across it is not a prediction).
    gnss_min_sats : int
        Fewer satellites are a fix-quality drop.
    mag_intensity_tolerance : float [-]
        Largest relative difference of the field magnitude from the model's.
    max_events_per_kind : int
        Events listed per (sensor, channel, type) in reports; the rest are merged.
    """

    gap_factor: float = 1.5
    rate_window: float = 1.0
    rate_min_samples: int = 10
    rate_change_tolerance: float = 0.1
    jitter_tolerance: float = 0.05
    stuck_min_duration: float = 1.0
    stuck_min_samples: int = 10
    stuck_context: float = 2.0
    stuck_chance: float = 1e-9
    stuck_noiseless: float = 0.9
    zero_min_samples: int = 2
    repeated_min_count: int = 10
    repeated_chance_factor: float = 10.0
    saturation_min_samples: int = 1
    clip_min_samples: int = 5
    clip_min_sigma: float = 5.0
    gnss_false_alarm_probability: float = 1e-7
    gnss_min_jump: float = 1.0
    gnss_max_accel: float = 5.0
    gnss_outlier_window: float = 10.0
    gnss_max_test_gap: float = 5.0
    gnss_min_sats: int = 4
    mag_intensity_tolerance: float = 0.15
    max_events_per_kind: int = 50

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not isinstance(value, (int, float)) or isinstance(value, bool) \
                    or not math.isfinite(value) or value <= 0:
                raise ValueError(f"threshold {name} must be a positive finite number, not {value!r}")
        if self.gap_factor <= 1.0:
            raise ValueError("gap_factor must be greater than 1")
        if not self.gnss_false_alarm_probability < 1.0:
            raise ValueError("gnss_false_alarm_probability must be below 1")


# ============================================================================================
# helpers


#: Heights an antenna can report [m]: the Dead Sea shore to beyond any aircraft or balloon.
H_MIN, H_MAX = -1.0e4, 1.0e5
#: Largest field a magnetometer reads [T]: consumer parts saturate at 1-5 mT (10-50 gauss).
MAG_MAX_T = 1.0e-2


def _quiet(func):
    """Run ``func`` with NumPy's floating-point warnings off (logs may hold any number)."""
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with np.errstate(all="ignore"):
            return func(*args, **kwargs)
    return wrapper


#: Samples of a long log taken at a time by the element-wise tests (their temporaries
#: stay small: the 4 h 200 Hz IMU has 2.9 M).
_BLOCK = 1 << 16


def _same(*xs: np.ndarray) -> np.ndarray:
    """``same[k]``: sample k + 1 equals sample k (to a few ulps; NaN never equals), (n - 1, ...);
    of several (n, m_i) arrays: their columns side by side, (n - 1, sum m_i)."""
    n = xs[0].shape[0]
    tail = xs[0].shape[1:] if len(xs) == 1 else (sum(x.shape[1] for x in xs),)
    out = np.empty((max(n - 1, 0),) + tail, bool)
    with np.errstate(invalid="ignore", over="ignore"):
        for s in range(0, n - 1, _BLOCK):
            e = min(n - 1, s + _BLOCK)
            c = 0
            for x in xs:
                a, b = x[s + 1:e + 1], x[s:e]
                d = np.abs(a - b)
                m = np.abs(a)
                np.maximum(m, np.abs(b), out=m)
                m *= 1e-12
                if len(xs) == 1:
                    np.less_equal(d, m, out=out[s:e])
                else:
                    np.less_equal(d, m, out=out[s:e, c:c + x.shape[1]])
                    c += x.shape[1]
    return out


class _Rows:
    """The rows of (n, m_i) arrays side by side, made only for the rows asked for
    (``rows[i]`` as ``np.hstack(arrays)[i]``, without the whole stack)."""

    def __init__(self, *arrays: np.ndarray) -> None:
        self.arrays = arrays
        self.shape = (arrays[0].shape[0], sum(x.shape[1] for x in arrays))

    def __getitem__(self, index):
        return np.hstack([x[index] for x in self.arrays])


def _abs_max(x: np.ndarray) -> float:
    """``nanmax(|x|)`` taken block by block (0 when no value is finite)."""
    with np.errstate(invalid="ignore"):
        if not np.isfinite(x).any():
            return 0.0
        return max(float(np.nanmax(np.abs(x[s:s + _BLOCK]))) if np.isfinite(x[s:s + _BLOCK]).any()
                   else -np.inf for s in range(0, x.shape[0], _BLOCK))


def _samples_in(duration: float, interval: float, least: int, most: int) -> int:
    """Samples in ``duration`` at ``interval``, at least ``least``, at most ``most``."""
    n = duration / interval if interval > 0 else math.inf
    return int(max(least, min(n, most))) if math.isfinite(n) else int(max(least, most))


def _t(t: float | None) -> str:
    return "?" if t is None or not math.isfinite(t) else f"{t:.3f} s"


def _ms(dt: float) -> str:
    return f"{dt * 1e3:.4g} ms"


def _show(value: float, unit: str) -> str:
    """A value in SI as shown to a person (angular rates in deg/s, specific force also in g)."""
    if unit == "rad/s":
        return f"{value / DEG:.6g} deg/s"
    if unit == "rad":
        return f"{value / DEG:.6g} deg"
    if unit == "m/s^2":
        return f"{value:.6g} m/s^2 ({value / G0:.4g} g)"
    if unit == "m/s":
        return f"{value:.6g} m/s"
    if unit == "T":
        return f"{value * 1e6:.6g} uT"
    return f"{value:.6g} {unit}".strip()


def _event(sensor: str, channel: str, t0: float | None, t1: float | None, kind: str,
           severity: str, action: str, detail: str, samples: int = 0) -> IntegrityEvent:
    return IntegrityEvent(sensor=sensor, channel=channel, t_start=t0, t_end=t1, type=kind,
                          severity=severity, action=action, detail=detail, samples=samples)


def _as_2d(value: Any, n: int, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.shape[0] != n:
        raise ValueError(f"{name} has {a.shape[0]} rows, time has {n}")
    return a


# ============================================================================================
# time


@dataclass(frozen=True)
class _TimeBase:
    keep: np.ndarray          # (n,) bool: rows forming the strictly increasing time base
    nominal: float            # nominal (median) interval [s]; NaN with fewer than 2 samples


def _time_breaks(t: np.ndarray) -> dict:
    """Breaks of a time base (insproc.integrity.timebase.repair_time) by their first record."""

    return {b.index: b for b in repair_time(t).breaks if b.kind in ("wrap", "reset")}


def _break_cause(breaks: dict, first: int) -> str | None:
    """What a run of records not after the latest time starting at ``first`` is, when it
    starts at a break of the time base: a tick counter's wrap or a clock reset."""
    b = breaks.get(first)
    if b is None:
        return None
    if b.kind == "wrap":
        return (f"here; it is a tick counter's wrap (modulus {b.modulus:.9g} s), which "
                "insproc run unwraps")
    return ("here; it is a clock reset (a step back the log does not return from), which "
            "insproc run continues across (insproc.integrity.timebase)")


@_quiet
def _time_checks(time: np.ndarray, sensor: str, th: InputCheckThresholds,
                 values: np.ndarray | None = None) -> tuple[list[IntegrityEvent], _TimeBase]:
    t = np.asarray(time, dtype=np.float64)
    n = t.size
    events: list[IntegrityEvent] = []
    finite = np.isfinite(t)
    idx = np.flatnonzero(finite)
    for s, e in zip(*_runs(~finite)):
        before = t[s - 1] if s > 0 else None
        after = t[e + 1] if e + 1 < n else None
        events.append(_event(sensor, "time", before, after, "nan", "error", "excluded",
                             f"time is not a finite number on {e - s + 1} sample(s)", e - s + 1))
    tf = t[idx]
    keep = np.zeros(n, dtype=bool)
    if tf.size == 0:
        return events, _TimeBase(keep, float("nan"))
    prev_max = np.empty_like(tf)
    prev_max[0] = -np.inf
    if tf.size > 1:
        prev_max[1:] = np.maximum.accumulate(tf)[:-1]
    ok = tf > prev_max
    keep[idx[ok]] = True
    ok_pos = np.flatnonzero(ok)
    breaks = None                       # the time base's breaks, when a long run needs them
    for s, e in zip(*_runs(~ok)):
        seg = tf[s:e + 1]
        latest = float(prev_max[s])
        count = e - s + 1
        if np.all(seg == latest):
            same_values = ""
            if values is not None:
                ref = idx[ok_pos[np.searchsorted(ok_pos, s) - 1]]
                rows = values[idx[s:e + 1]]
                identical = bool(np.all((rows == values[ref]) | (np.isnan(rows) & np.isnan(values[ref]))))
                same_values = (" with identical values (a duplicated record)" if identical
                               else " with different values")
            events.append(_event(
                sensor, "time", latest, latest, "duplicate_time", "error", "excluded",
                f"time {latest:.6f} s repeats on {count} sample(s){same_values}; the repeats "
                "are excluded (insproc run needs strictly increasing times)", count))
        else:
            low = float(np.min(seg))
            cause = None
            if count > 1:
                breaks = _time_breaks(t) if breaks is None else breaks
                cause = _break_cause(breaks, int(idx[s]))
            events.append(_event(
                sensor, "time", low, latest, "time_backwards", "error", "excluded",
                f"time goes back from {latest:.6f} s to {float(seg[0]):.6f} s "
                f"({latest - float(seg[0]):.6g} s); {count} sample(s) not after the latest time "
                "are excluded " + (cause or "(sort the log by time, or fix the logger's clock)"),
                count))
    tk = tf[ok]
    if tk.size < 2:
        return events, _TimeBase(keep, float("nan"))
    dt = np.diff(tk)
    nominal = float(np.median(dt))
    base = _TimeBase(keep, nominal)
    # rate changes: the median interval of stretches of about rate_window
    W = _samples_in(th.rate_window, nominal, int(th.rate_min_samples), dt.size + 1)
    changed: list[tuple[float, float]] = []
    if dt.size >= 2 * W:
        nb = dt.size // W
        med = np.median(dt[: nb * W].reshape(nb, W), axis=1)
        rest = dt[nb * W:]
        if rest.size >= max(3, W // 2):
            med = np.append(med, np.median(rest))
        off = np.abs(med / nominal - 1.0) > th.rate_change_tolerance
        for s, e in zip(*_runs(off)):
            lo, hi = s * W, min((e + 1) * W, dt.size)
            m = float(np.median(dt[lo:hi]))
            t0, t1 = float(tk[lo]), float(tk[hi])
            changed.append((t0, t1, m, W * max(m, nominal)))
            events.append(_event(
                sensor, "time", t0, t1, "rate_change", "warning", "flagged",
                f"sample interval {_ms(m)} ({1.0 / m:.4g} Hz) instead of the nominal "
                f"{_ms(nominal)} ({1.0 / nominal:.4g} Hz) from {_t(t0)} to {_t(t1)}",
                hi - lo))
    # gaps (in and next to a rate change, intervals of the changed rate are not gaps)
    gap = np.flatnonzero(dt > th.gap_factor * nominal)
    for i in gap:
        t0, t1 = float(tk[i]), float(tk[i + 1])
        if any(a - margin <= t0 and t1 <= b + margin
               and abs(dt[i] / m - 1.0) <= th.rate_change_tolerance for a, b, m, margin in changed):
            continue
        missing = _samples_in(float(dt[i]), nominal, 2, 10 ** 15) - 1
        # a GNSS log without epochs for a while is an outage, not bad data (the filter coasts)
        events.append(_event(
            sensor, "time", t0, t1, "gap", "info" if sensor == "gnss" else "warning", "bridged",
            f"no samples for {dt[i]:.6g} s (about {missing} missing at {_ms(nominal)})", missing))
    # jitter: the spread of the regular intervals
    regular = dt[dt <= th.gap_factor * nominal]
    if regular.size >= 10:
        q01, q99 = (float(q) for q in np.quantile(regular, [0.01, 0.99]))
        spread = max(1.0 - q01 / nominal, q99 / nominal - 1.0)
        if spread > th.jitter_tolerance:
            stray = int(np.count_nonzero(np.abs(regular / nominal - 1.0) > th.jitter_tolerance))
            events.append(_event(
                sensor, "time", float(tk[0]), float(tk[-1]), "time_jitter", "info", "flagged",
                f"sample intervals scatter from {_ms(q01)} to {_ms(q99)} (1st-99th percentile) "
                f"around the nominal {_ms(nominal)}; {stray} of {regular.size} intervals are "
                f"more than {th.jitter_tolerance * 100:g} % off", stray))
    return events, base


def check_time(time: np.ndarray, *, sensor: str = "imu",
               thresholds: InputCheckThresholds | None = None) -> list[IntegrityEvent]:
    """Time-stamp checks of one log: NaN, duplicates, time going backwards, gaps, rate, jitter.

    Parameters
    ----------
    time : (n,) array_like
        Sample times [s] in file order (not necessarily increasing).
    sensor : str
        Name of the log for the events.
    thresholds : InputCheckThresholds, optional

    Returns
    -------
    list of IntegrityEvent
    """
    events, _ = _time_checks(np.asarray(time, dtype=np.float64), sensor,
                             thresholds or InputCheckThresholds())
    return events


# ============================================================================================
# value checks shared by the sensors


def _nan_events(t: np.ndarray, x: np.ndarray, names: Sequence[str], sensor: str) -> list[IntegrityEvent]:
    events = []
    for j, name in enumerate(names):
        bad = ~np.isfinite(x[:, j])
        for s, e in zip(*_runs(bad)):
            seg = x[s:e + 1, j]
            kinds = [k for k, found in (("NaN", np.isnan(seg).any()), ("infinite", np.isinf(seg).any()))
                     if found]
            events.append(_event(sensor, name, float(t[s]), float(t[e]), "nan", "error", "excluded",
                                 f"{name} is {' or '.join(kinds)} on {e - s + 1} sample(s)", e - s + 1))
    return events


def _stuck_spans(t: np.ndarray, x: np.ndarray, th: InputCheckThresholds,
                 same: np.ndarray | None = None) -> list[tuple[int, int]]:
    """(first, last) sample of each run of one repeated value long enough to be stuck.

    Long enough: ``stuck_min_samples`` and ``stuck_min_duration``, and improbable for this
    channel: a coarsely quantized sensor at rest repeats its value for a long time by
    itself, so the run must be unlikely (``p^length < stuck_chance``) at the rate ``p`` at
    which the channel repeats that same value in the ``stuck_context`` seconds around the
    run (or any value, where the value is rare there).
    """
    if x.size < 2:
        return []
    if same is None:
        same = _same(x)
    p_log = float(np.mean(same))
    if p_log >= th.stuck_noiseless:
        return []           # error-free (simulated) or very coarsely quantized data
    out = []
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    ctx = max(1, int(round(th.stuck_context / max(dt, 1e-12))))
    starts, ends = _runs(same)
    long_enough = (ends - starts + 2 >= th.stuck_min_samples) & \
        (t[np.minimum(ends + 1, t.size - 1)] - t[starts] >= th.stuck_min_duration)
    for s, e in zip(starts[long_enough], ends[long_enough]):
        first, last = int(s), int(e) + 1
        length = last - first + 1
        # the rate at which this very value repeats itself nearby (a quantized value near
        # zero stays put far more often than the channel's values on average)
        v = x[first]
        stays = []
        for a, b in ((max(0, first - ctx), first), (last + 1, min(x.size, last + 1 + ctx))):
            seg = x[a:b]
            if seg.size > 1:
                at = seg[:-1] == v
                stays.append((np.count_nonzero(at & (seg[1:] == v)), np.count_nonzero(at)))
        n_at = sum(c for _, c in stays)
        if n_at >= 20:
            p = sum(k for k, _ in stays) / n_at
        else:
            around = np.r_[same[max(0, first - ctx):first], same[last:last + ctx]]
            p = float(np.mean(around)) if around.size else 0.5
        # never below the channel's repeat rate over the whole log (error-free or coarsely
        # quantized data repeat everywhere: a repeat is then no evidence of a fault)
        p = float(np.clip(max(p, p_log), 1e-3, 0.999))
        if (length - 1) * np.log(p) < np.log(th.stuck_chance):
            out.append((first, last))
    return out


def _stuck_and_zero(t: np.ndarray, x: np.ndarray, names: Sequence[str], triad: str, unit: str,
                    sensor: str, th: InputCheckThresholds, zero_needs_stuck: bool,
                    same: np.ndarray | None = None) -> list[IntegrityEvent]:
    """Null output of a triad and stuck channels (not repeated inside a null-output span)."""
    events = []
    zero_spans: list[tuple[int, int]] = []
    with np.errstate(invalid="ignore"):
        all_zero = np.all(x == 0.0, axis=1)
    for s, e in zip(*_runs(all_zero)):
        s, e = int(s), int(e)
        if zero_needs_stuck:
            ok = e - s + 1 >= th.stuck_min_samples and t[e] - t[s] >= th.stuck_min_duration
        else:
            ok = e - s + 1 >= th.zero_min_samples
        if ok:
            zero_spans.append((s, e))
            events.append(_event(sensor, triad, float(t[s]), float(t[e]), "zero_output", "error",
                                 "excluded", f"all {triad} channels output exactly 0 for "
                                 f"{e - s + 1} samples ({t[e] - t[s]:.6g} s): a null output",
                                 e - s + 1))
    scale = _abs_max(x)
    alive_tol = 1e-6 * scale     # rounding or slow physics of error-free data: not sensor noise
    for j, name in enumerate(names):
        others = [k for k in range(x.shape[1]) if k != j]
        for s, e in _stuck_spans(t, x[:, j], th, None if same is None else same[:, j]):
            if any(zs <= s and e <= ze for zs, ze in zero_spans):
                continue
            # one channel frozen while its triad lives; all frozen together is a sensor at
            # rest without noise (error-free data) or a frozen record (repeated_sample)
            seg = x[s:e + 1][:, others]
            seg = seg[np.all(np.isfinite(seg), axis=1)]
            if others and (seg.shape[0] < 2 or not np.any(np.ptp(seg, axis=0) > alive_tol)):
                continue
            events.append(_event(sensor, name, float(t[s]), float(t[e]), "stuck", "error", "excluded",
                                 f"{name} repeats {_show(float(x[s, j]), unit)} for {e - s + 1} "
                                 f"samples ({t[e] - t[s]:.6g} s)", e - s + 1))
    return events


def _repeated_records(t: np.ndarray, x: np.ndarray, sensor: str, th: InputCheckThresholds,
                      nominal: float, exclude: list[tuple[float, float]],
                      same: np.ndarray | None = None, drop: bool = False) -> list[IntegrityEvent]:
    """Whole records equal to the previous one, when far more frequent than chance.

    ``drop``: the repeats are excluded (action ``excluded``; :func:`exclusion_mask` given the
    log's values removes exactly the repeated records, not the event's span).  A stale IMU
    record is the previous measurement read again: kept, it holds the previous rate over an
    interval whose own measurement is lost; dropped, the strapdown's trapezoid spans the
    neighbours (on the real drive-0708 log, with 2 % stale records, the forward 60 s outage
    errors fall by a quarter).
    """
    if x.shape[0] < 3:
        return []
    if same is None:
        same = _same(x)
    rec = same.all(axis=1)
    for a, b in exclude:                      # stuck or null spans are reported already
        rec &= ~((t[1:] >= a) & (t[1:] <= b))
    count = int(np.count_nonzero(rec))
    if count < th.repeated_min_count:
        return []
    # Chance: the product of the channels' own repeat rates, estimated per stretch of about
    # rate_window (a sensor at rest repeats more often than a moving one).
    W = _samples_in(th.rate_window, nominal, 50, same.shape[0])
    nb = -(-same.shape[0] // W)
    pad = nb * W - same.shape[0]
    other = np.pad(~rec, (0, pad))
    hits = np.pad(same & ~rec[:, None], ((0, pad), (0, 0))).reshape(nb, W, -1).sum(axis=1)
    n_other = other.reshape(nb, W).sum(axis=1)
    size = np.full(nb, W)
    size[-1] = W - pad
    with np.errstate(invalid="ignore", divide="ignore"):
        p = np.where(n_other[:, None] > 0, hits / np.maximum(n_other, 1)[:, None], 1.0)
    expected = float(np.sum(size * np.prod(p, axis=1)))
    if count <= th.repeated_chance_factor * expected:
        return []
    rows = np.flatnonzero(rec) + 1
    dt_rep = float(np.median(t[rows] - t[rows - 1]))
    chance = (f"about {expected:.2g} expected by chance" if expected >= 0.01
              else "far fewer than one expected by chance")
    return [_event(
        sensor, "*", float(t[rows[0]]), float(t[rows[-1]]), "repeated_sample", "warning",
        "excluded" if drop else "flagged",
        f"{count} samples ({100.0 * count / (x.shape[0] - 1):.3g} %) repeat the previous record "
        f"in every channel, {chance}: stale samples re-sent by "
        f"the logger; they come {_ms(dt_rep)} after the previous one (nominal {_ms(nominal)})"
        + ("; they are dropped (the strapdown integrates across them)" if drop else ""),
        count)]


def _range_events(t: np.ndarray, x_rate: np.ndarray, names: Sequence[str], limit: np.ndarray,
                  level: np.ndarray, unit: str, sensor: str, th: InputCheckThresholds,
                  suffix: str = "") -> list[IntegrityEvent]:
    """Values beyond the operating range and at its limit; flat tops without a range."""
    events = []
    for j, channel in enumerate(names):
        name = channel + suffix
        x = x_rate[:, j]
        lim = float(limit[j])
        if math.isfinite(lim):
            tol = float(level[j]) + 1e-9 * lim
            with np.errstate(invalid="ignore"):
                ax = np.abs(x)
                over = ax > lim + tol
                at = (ax >= lim - tol) & ~over
            for s, e in zip(*_runs(over)):
                peak = float(np.nanmax(ax[s:e + 1]))
                events.append(_event(sensor, channel, float(t[s]), float(t[e]), "out_of_range", "error",
                                     "excluded", f"{name} reaches {_show(peak, unit)}, beyond the "
                                     f"sensor's range of +-{_show(lim, unit)} (a wrong unit or "
                                     "corrupt data?)", e - s + 1))
            for s, e in zip(*_runs(at)):
                if e - s + 1 < th.saturation_min_samples:
                    continue
                sign = "+" if x[s] > 0 else "-"
                events.append(_event(sensor, channel, float(t[s]), float(t[e]), "saturation", "error",
                                     "flagged", f"{name} saturates at {sign}{_show(lim, unit)} (the "
                                     f"range limit) for {e - s + 1} sample(s)", e - s + 1))
            continue
        finite = x[np.isfinite(x)]
        if finite.size < 4 * th.clip_min_samples:
            continue
        med = float(np.median(finite))
        sigma = 1.4826 * float(np.median(np.abs(finite - med)))
        if sigma <= 0.0:
            continue
        # A run of equal values must be unlikely in this channel: with a fraction p of
        # repeated consecutive values (quantization), runs of N arise by chance about
        # n p^(N - 1) times; require N with that below 1e-3.
        p = float(np.mean(_same(finite)))
        if p >= 1.0:
            continue
        need = th.clip_min_samples
        if p > 0.0:
            need = max(need, int(math.ceil(1.0 + math.log(1e-3 / finite.size) / math.log(p))))
        for extreme in (float(finite.max()), float(finite.min())):
            if abs(extreme - med) <= th.clip_min_sigma * sigma:
                continue
            for s, e in zip(*_runs(x == extreme)):
                if e - s + 1 >= need:
                    events.append(_event(
                        sensor, channel, float(t[s]), float(t[e]), "saturation", "warning", "flagged",
                        f"{name} stays at its extreme {_show(extreme, unit)} for {e - s + 1} "
                        "samples: clipped at a range limit? (no range in the IMU spec)", e - s + 1))
    return events


# ============================================================================================
# IMU


_IMU_NAMES = {
    "rate": (("gyro_x", "gyro_y", "gyro_z"), ("accel_x", "accel_y", "accel_z"), "rad/s", "m/s^2"),
    "increment": (("dtheta_x", "dtheta_y", "dtheta_z"), ("dvel_x", "dvel_y", "dvel_z"), "rad", "m/s"),
}


@_quiet
def _imu(time, gyro, accel, kind, spec, th, sensor) -> tuple[list[IntegrityEvent], dict]:
    t = np.asarray(time, dtype=np.float64).ravel()
    n = t.size
    g = _as_2d(gyro, n, "gyro")
    a = _as_2d(accel, n, "accel")
    if kind not in _IMU_NAMES:
        raise ValueError(f"IMU kind {kind!r} is not rate or increment")
    g_names, a_names, g_unit, a_unit = _IMU_NAMES[kind]
    events, base = _time_checks(t, sensor, th, values=_Rows(g, a))
    if base.keep.all():     # the usual case: the log itself, not a copy of it
        tk, gk, ak = t, g, a
    else:
        tk, gk, ak = t[base.keep], g[base.keep], a[base.keep]
    events += _nan_events(tk, gk, g_names, sensor) + _nan_events(tk, ak, a_names, sensor)
    if tk.size >= 2:
        if kind == "increment":
            dt = np.diff(tk, prepend=tk[0] - base.nominal)
            regular = (dt > 0.5 * base.nominal) & (dt < 1.5 * base.nominal)
            dt = np.where(regular, dt, base.nominal)[:, None]
            g_rate, a_rate = gk / dt, ak / dt
        else:
            g_rate, a_rate = gk, ak
        if spec is not None:
            g_lim, a_lim = spec.gyro_range, spec.accel_range
            g_lv, a_lv = spec.gyro_quantization, spec.accel_quantization
        else:
            g_lim = a_lim = np.full(3, np.inf)
            g_lv = a_lv = np.zeros(3)
        as_rate = " (as a rate)" if kind == "increment" else ""
        events += _range_events(tk, g_rate, g_names, g_lim, g_lv, "rad/s", sensor, th, as_rate)
        events += _range_events(tk, a_rate, a_names, a_lim, a_lv, "m/s^2", sensor, th, as_rate)
        same = _same(gk, ak) if gk.shape[0] >= 2 else None   # shared by the two tests
        stuck = (_stuck_and_zero(tk, gk, g_names, "gyro" if kind == "rate" else "dtheta", g_unit,
                                 sensor, th, zero_needs_stuck=True,
                                 same=None if same is None else same[:, :3])
                 + _stuck_and_zero(tk, ak, a_names, "accel" if kind == "rate" else "dvel", a_unit,
                                   sensor, th, zero_needs_stuck=False,
                                   same=None if same is None else same[:, 3:]))
        events += stuck
        spans = [(e.t_start, e.t_end) for e in stuck]
        events += _repeated_records(tk, _Rows(gk, ak), sensor, th, base.nominal, spans,
                                    same=same, drop=True)
    summary = _summary(t, base, kind=kind)
    return events, summary


def check_imu(time: np.ndarray, gyro: np.ndarray, accel: np.ndarray, *, kind: str = "rate",
              spec: ImuErrorSpec | None = None, thresholds: InputCheckThresholds | None = None,
              sensor: str = "imu") -> list[IntegrityEvent]:
    """Input checks of an IMU log (time base, NaN, range and saturation, stuck, null, repeats).

    Parameters
    ----------
    time : (n,) array_like
        Sample times [s] in file order.
    gyro : (n, 3) array_like
        Angular rates [rad/s] (``kind="rate"``) or attitude increments [rad], per sensor axis.
    accel : (n, 3) array_like
        Specific force [m/s^2] or velocity increments [m/s], per sensor axis.
    kind : {"rate", "increment"}
    spec : ImuErrorSpec, optional
        Supplies the operating range (``gyro_range``, ``accel_range``, per axis; inf: unknown)
        and the quantization level (the tolerance of the saturation test).
    thresholds : InputCheckThresholds, optional
    sensor : str
        Name of the log for the events.

    Returns
    -------
    list of IntegrityEvent
    """
    events, _ = _imu(time, gyro, accel, kind, spec, thresholds or InputCheckThresholds(), sensor)
    return events


# ============================================================================================
# GNSS


_FIX_NAMES = {0: "no fix", 1: "single point", 2: "DGNSS", 4: "RTK fixed", 5: "RTK float"}
#: quality rank of the fix codes of the data contract (0 best); other codes rank as 3.5
_FIX_RANK = {4: 0.0, 5: 1.0, 2: 2.0, 1: 3.0, 0: 9.0}


def _fix_name(code: float) -> str:
    c = int(code)
    return f"{_FIX_NAMES.get(c, 'code')} ({c})"


def _fix_events(t, fix, num_sats, sensor, th) -> list[IntegrityEvent]:
    events = []
    if fix is not None:
        f = np.asarray(fix, dtype=np.float64)
        known = np.isfinite(f)
        if known.any():
            codes, counts = np.unique(f[known], return_counts=True)
            usual = float(codes[np.argmax(counts)])
            rank = np.array([_FIX_RANK.get(int(c), 3.5) if np.isfinite(c) else -1.0 for c in f])
            worse = rank > _FIX_RANK.get(int(usual), 3.5)
            for s, e in zip(*_runs(worse)):
                seg = f[s:e + 1]
                worst = float(seg[np.argmax(rank[s:e + 1])])
                none = bool(np.any(seg == 0))
                events.append(_event(
                    sensor, "fix", float(t[s]), float(t[e]), "fix_drop",
                    "error" if none else "warning", "excluded" if none else "flagged",
                    f"fix quality {_fix_name(worst)} instead of the usual {_fix_name(usual)} on "
                    f"{e - s + 1} epoch(s)" + ("; epochs without a fix are excluded" if none else ""),
                    e - s + 1))
    if num_sats is not None:
        ns = np.asarray(num_sats, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            few = np.isfinite(ns) & (ns < th.gnss_min_sats)
        for s, e in zip(*_runs(few)):
            events.append(_event(
                sensor, "num_sats", float(t[s]), float(t[e]), "fix_drop", "warning", "flagged",
                f"only {int(np.nanmin(ns[s:e + 1]))} satellites (fewer than {th.gnss_min_sats}) on "
                f"{e - s + 1} epoch(s)", e - s + 1))
    return events


def chi2_3_isf(p: float) -> float:
    """Quantile x with P(chi-square with 3 degrees of freedom > x) = p.

    The survival function of 3 degrees of freedom has the closed form
    ``Q(x) = erfc(sqrt(x / 2)) + sqrt(2 x / pi) exp(-x / 2)``, inverted here by bisection.

    Parameters
    ----------
    p : float
        Tail probability, 0 < p < 1.

    Returns
    -------
    float
    """
    if not 0.0 < p < 1.0:
        raise ValueError(f"p must be inside (0, 1), not {p!r}")

    def q(x: float) -> float:
        return math.erfc(math.sqrt(x / 2.0)) + math.sqrt(2.0 * x / math.pi) * math.exp(-x / 2.0)

    lo, hi = 0.0, 1.0
    while q(hi) > p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if q(mid) > p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


class _JumpTest:
    """Consistency of GNSS positions with velocities or a motion envelope (vectorised)."""

    def __init__(self, t, L, lam, h, v, sr, sv, th):
        self.t = t
        self.r = llh_to_ecef(L, lam, h)
        self.C = C_e_n(L, lam)
        self.var_r = sr ** 2
        self.th = th
        self.gate = chi2_3_isf(th.gnss_false_alarm_probability)
        m = t.size
        self.S = np.zeros((m, 3))
        self.Q = np.zeros((m, 3))
        self.missing = np.zeros(m, dtype=np.int64)
        self.has_velocity = v is not None
        if v is not None and m > 1:
            dt = np.diff(t)[:, None]
            step = 0.5 * (v[1:] + v[:-1]) * dt                  # trapezoidal integral of v
            var = 0.25 * dt ** 2 * (sv[1:] ** 2 + sv[:-1] ** 2)
            bad = ~np.all(np.isfinite(step) & np.isfinite(var), axis=1)
            step[bad] = 0.0
            var[bad] = 0.0
            self.S[1:] = np.cumsum(step, axis=0)
            self.Q[1:] = np.cumsum(var, axis=0)
            self.missing[1:] = np.cumsum(bad)
        elif m > 1:
            self.missing[1:] = np.arange(1, m)

    def __call__(self, jp: np.ndarray, j: np.ndarray, k: np.ndarray):
        """(inconsistent, residual NED [m], normalised residual, used velocities) per triple."""
        jp, j, k = (np.atleast_1d(np.asarray(a, dtype=np.int64)) for a in (jp, j, k))
        d = np.einsum("nij,nj->ni", self.C[j], self.r[k] - self.r[j])
        use_v = (self.missing[k] - self.missing[j]) == 0
        pred = self.S[k] - self.S[j]
        var = self.var_r[j] + self.var_r[k] + (self.Q[k] - self.Q[j])
        allowance = np.zeros(j.size)
        cv = ~use_v & (jp >= 0)
        if cv.any():
            jpc, jc, kc = np.maximum(jp[cv], 0), j[cv], k[cv]
            tau = (self.t[kc] - self.t[jc]) / (self.t[jc] - self.t[jpc])
            d_prev = np.einsum("nij,nj->ni", self.C[jc], self.r[jc] - self.r[jpc])
            pred[cv] = d_prev * tau[:, None]
            var[cv] = (self.var_r[kc] + self.var_r[jc] * (1.0 + tau[:, None]) ** 2
                       + self.var_r[jpc] * tau[:, None] ** 2)
            allowance[cv] = (0.5 * self.th.gnss_max_accel * (self.t[kc] - self.t[jc])
                             * (self.t[kc] - self.t[jpc]))
        e = d - pred
        # across a long gap (an outage) the prediction is not good enough to test against
        testable = (use_v | (jp >= 0)) & (self.t[k] - self.t[j] <= self.th.gnss_max_test_gap)
        with np.errstate(divide="ignore", invalid="ignore"):
            z2 = np.sum(e ** 2 / np.maximum(var, 1e-12), axis=1)
        size = np.linalg.norm(e, axis=1)
        bad = testable & (z2 > self.gate) & (size > self.th.gnss_min_jump + allowance)
        return bad, e, np.sqrt(z2), use_v


def _jump_events(t, L, lam, h, v, sr, sv, sensor, th) -> list[IntegrityEvent]:
    m = t.size
    if m < 2:
        return []
    test = _JumpTest(t, L, lam, h, v, sr, sv, th)
    k_all = np.arange(1, m)
    flags, _, _, _ = test(k_all - 2, k_all - 1, k_all)
    candidates = k_all[flags]
    events = []
    j, jp, k = 0, -1, 1
    while k < m:
        if j == k - 1 and jp == k - 2:
            pos = int(np.searchsorted(candidates, k))
            if pos == candidates.size:
                break
            c = int(candidates[pos])
            j, jp, k = c - 1, c - 2, c
            bad, e, z, used_v = test(jp, j, k)
        else:
            bad, e, z, used_v = test(jp, j, k)
        if not bad[0]:
            jp, j, k = j, k, k + 1
            continue
        # outliers when a later epoch is back on the track (consistent with it, and with at
        # most half the candidate's residual), else a step
        size = float(np.linalg.norm(e[0]))
        back = None
        q = k + 1
        while q < m and t[q] - t[k] <= th.gnss_outlier_window:
            bad_q, e_q, _, _ = test(jp, j, q)
            if not bad_q[0] and float(np.linalg.norm(e_q[0])) < 0.5 * size:
                back = q
                break
            q += 1
        how = ("the receiver's velocities" if used_v[0] else
               f"a {th.gnss_max_accel:g} m/s^2 motion envelope (no velocities)")
        if back is not None:
            events.append(_event(
                sensor, "position", float(t[k]), float(t[back - 1]), "gnss_outlier", "warning",
                "excluded", f"{back - k} epoch(s) off the track by {size:.4g} m (N {e[0, 0]:+.3g}, "
                f"E {e[0, 1]:+.3g}, D {e[0, 2]:+.3g} m; {z[0]:.3g} sigma) predicted with {how}; "
                f"the track resumes at {t[back]:.3f} s", back - k))
            jp, j, k = j, back, back + 1
        else:
            events.append(_event(
                sensor, "position", float(t[j]), float(t[k]), "gnss_jump", "warning", "flagged",
                f"position steps by {size:.4g} m (N {e[0, 0]:+.3g}, E {e[0, 1]:+.3g}, "
                f"D {e[0, 2]:+.3g} m; {z[0]:.3g} sigma) between {t[j]:.3f} and {t[k]:.3f} s, "
                f"inconsistent with {how}; the positions stay shifted", 1))
            jp, j, k = -1, k, k + 1
    return events


def _sigmas(value, n: int, default, scale: float) -> np.ndarray:
    d = np.broadcast_to(np.asarray(default, dtype=np.float64), (3,))
    if value is None:
        out = np.tile(d, (n, 1))
    else:
        out = _as_2d(value, n, "sigma").copy()
        bad = ~(np.isfinite(out) & (out > 0))
        out[bad] = np.broadcast_to(d, out.shape)[bad]
    return out * float(scale)


@_quiet
def _gnss(time, L_a, lambda_a, h_a, v_ea_n, sigma_r_n, sigma_v_n, num_sats, fix,
          default_sigma_r_n, default_sigma_v_n, sigma_scale, th, sensor):
    t = np.asarray(time, dtype=np.float64).ravel()
    n = t.size
    pos = np.column_stack([_as_2d(x, n, nm)[:, 0] for x, nm in
                           ((L_a, "L_a"), (lambda_a, "lambda_a"), (h_a, "h_a"))])
    v = None if v_ea_n is None else _as_2d(v_ea_n, n, "v_ea_n")
    values = pos if v is None else np.hstack([pos, v])
    events, base = _time_checks(t, sensor, th, values=values)
    keep = base.keep
    tk, pk = t[keep], pos[keep]
    events += _nan_events(tk, pk, ("lat", "lon", "height"), sensor)
    with np.errstate(invalid="ignore"):
        beyond = np.abs(pk[:, 0]) > math.pi / 2
    for s, e in zip(*_runs(beyond)):
        events.append(_event(sensor, "lat", float(tk[s]), float(tk[e]), "out_of_range", "error",
                             "excluded", f"latitude {float(pk[s, 0]) / DEG:.6g} deg is outside "
                             "[-90, 90] deg (latitude and longitude swapped, or a wrong unit?)",
                             e - s + 1))
    with np.errstate(invalid="ignore"):       # values no antenna on Earth can report
        lon_out = (np.abs(pk[:, 1]) > 2.0 * math.pi) & ~beyond
        h_out = ((pk[:, 2] < H_MIN) | (pk[:, 2] > H_MAX)) & ~beyond & ~lon_out
    for mask, channel, what in ((lon_out, "lon", "longitude {:.6g} deg is outside [-360, 360] deg"),
                                (h_out, "height", "height {:.6g} m is outside "
                                 f"[{H_MIN:g}, {H_MAX:g}] m")):
        for s, e in zip(*_runs(mask)):
            value = float(pk[s, 1]) / DEG if channel == "lon" else float(pk[s, 2])
            events.append(_event(sensor, channel, float(tk[s]), float(tk[e]), "out_of_range",
                                 "error", "excluded", what.format(value) + " (a damaged "
                                 "record or a wrong unit)", e - s + 1))
    beyond = beyond | lon_out | h_out
    usable = np.all(np.isfinite(pk), axis=1) & ~beyond
    sr = _sigmas(sigma_r_n, n, default_sigma_r_n, sigma_scale)[keep]
    sv = _sigmas(sigma_v_n, n, default_sigma_v_n, sigma_scale)[keep]
    vk = None if v is None else v[keep]
    if vk is not None and not np.isfinite(vk).any():
        vk = None
    u = usable
    events += _jump_events(tk[u], pk[u, 0], pk[u, 1], pk[u, 2],
                           None if vk is None else vk[u], sr[u], sv[u], sensor, th)
    events += _fix_events(tk, None if fix is None else np.asarray(fix, float).ravel()[keep],
                          None if num_sats is None else np.asarray(num_sats, float).ravel()[keep],
                          sensor, th)
    if tk.size >= 3:
        events += _repeated_records(tk, values[keep], sensor, th, base.nominal, [])
    return events, _summary(t, base)


def check_gnss(time: np.ndarray, L_a: np.ndarray, lambda_a: np.ndarray, h_a: np.ndarray, *,
               v_ea_n: np.ndarray | None = None, sigma_r_n: np.ndarray | None = None,
               sigma_v_n: np.ndarray | None = None, num_sats: np.ndarray | None = None,
               fix: np.ndarray | None = None, default_sigma_r_n=(1.0, 1.0, 2.0),
               default_sigma_v_n=(0.1, 0.1, 0.2), sigma_scale: float = 1.0,
               thresholds: InputCheckThresholds | None = None,
               sensor: str = "gnss") -> list[IntegrityEvent]:
    """Input checks of a GNSS log (time base, NaN, jumps and outliers, fix quality, repeats).

    Parameters
    ----------
    time : (n,) array_like
        Epoch times [s] in file order.
    L_a, lambda_a : (n,) array_like
        Antenna latitude and longitude [rad].
    h_a : (n,) array_like
        Antenna ellipsoidal height [m].
    v_ea_n : (n, 3) array_like, optional
        Antenna velocity NED [m/s] (NaN where absent); without it, positions are checked
        against a constant-velocity prediction within ``gnss_max_accel``.
    sigma_r_n, sigma_v_n : (n, 3) array_like, optional
        1-sigma position [m] and velocity [m/s] NED (NaN or absent: the defaults).
    num_sats, fix : (n,) array_like, optional
        Satellites used; fix quality (0 none, 1 single, 2 DGNSS, 4 RTK fixed, 5 RTK float).
    default_sigma_r_n, default_sigma_v_n : (3,) array_like
        Sigmas where the log has none [m], [m/s].
    sigma_scale : float
        Factor on every sigma (the run's ``gnss.sigma_scale``).
    thresholds : InputCheckThresholds, optional
    sensor : str

    Returns
    -------
    list of IntegrityEvent
    """
    events, _ = _gnss(time, L_a, lambda_a, h_a, v_ea_n, sigma_r_n, sigma_v_n, num_sats, fix,
                      default_sigma_r_n, default_sigma_v_n, sigma_scale,
                      thresholds or InputCheckThresholds(), sensor)
    return events


# ============================================================================================
# magnetometer


@_quiet
def _mag(time, m_b, intensity_T, hard_iron_b, soft_iron, th, sensor, direction_only=False):
    t = np.asarray(time, dtype=np.float64).ravel()
    n = t.size
    m = _as_2d(m_b, n, "m_b")
    events, base = _time_checks(t, sensor, th, values=m)
    tk, mk = t[base.keep], m[base.keep]
    names = ("mag_x", "mag_y", "mag_z")
    events += _nan_events(tk, mk, names, sensor)
    if tk.size >= 2:
        stuck = _stuck_and_zero(tk, mk, names, "mag", "T", sensor, th, zero_needs_stuck=False)
        events += stuck
        events += _repeated_records(tk, mk, sensor, th, base.nominal,
                                    [(e.t_start, e.t_end) for e in stuck])
    limit = 10.0 if direction_only else MAG_MAX_T           # unit vectors have no unit
    with np.errstate(invalid="ignore", over="ignore"):
        huge = np.linalg.norm(mk, axis=1) > limit
    for s, e in zip(*_runs(huge)):
        size = float(np.linalg.norm(mk[s]))
        events.append(_event(
            sensor, "field", float(tk[s]), float(tk[e]), "out_of_range", "error", "excluded",
            (f"sample of length {size:.3g} on {e - s + 1} sample(s) of unit vectors"
             if direction_only else
             f"field magnitude {size:.3g} T on {e - s + 1} sample(s), beyond any "
             f"magnetometer's range ({MAG_MAX_T:g} T; the Earth's field is about 5e-05 T)")
            + ": a damaged record or a wrong unit", e - s + 1))
    if intensity_T is not None and tk.size:
        b = np.zeros(3) if hard_iron_b is None else np.asarray(hard_iron_b, dtype=float)
        S = np.zeros((3, 3)) if soft_iron is None else np.asarray(soft_iron, dtype=float)
        try:
            m_cal = np.linalg.solve(np.eye(3) + S, (mk - b).T).T    # m = (I + S)^-1 (m_meas - b)
        except np.linalg.LinAlgError:
            raise ConfigError("the soft-iron matrix S makes I + S singular",
                              source="mag.soft_iron") from None
        with np.errstate(invalid="ignore"):
            ratio = np.linalg.norm(m_cal, axis=1) / float(intensity_T) - 1.0
            bad = (np.abs(ratio) > th.mag_intensity_tolerance) & ~huge     # said above
        for s, e in zip(*_runs(bad)):
            worst = float(ratio[s + int(np.nanargmax(np.abs(ratio[s:e + 1])))])
            events.append(_event(
                sensor, "field", float(tk[s]), float(tk[e]), "mag_field", "warning", "excluded",
                f"field magnitude off the model's {float(intensity_T) * 1e6:.4g} uT by up to "
                f"{worst * 100:+.3g} % (limit {th.mag_intensity_tolerance * 100:g} %) on "
                f"{e - s + 1} sample(s): a local anomaly or an uncalibrated magnetometer",
                e - s + 1))
    return events, _summary(t, base)


def check_mag(time: np.ndarray, m_b: np.ndarray, *, intensity_T: float | None = None,
              hard_iron_b: np.ndarray | None = None, soft_iron: np.ndarray | None = None,
              thresholds: InputCheckThresholds | None = None,
              sensor: str = "mag") -> list[IntegrityEvent]:
    """Input checks of a magnetometer log (time base, NaN, stuck, null, repeats, magnitude).

    Parameters
    ----------
    time : (n,) array_like
        Sample times [s] in file order.
    m_b : (n, 3) array_like
        Measured flux density [T] per axis.
    intensity_T : float, optional
        Model field intensity [T] (World Magnetic Model, :mod:`insproc.geomagnetic`); without
        it the magnitude is not checked.
    hard_iron_b : (3,) array_like, optional
        Hard-iron offset b [T]; calibration ``m = (I + S)^-1 (m_meas - b)``.
    soft_iron : (3, 3) array_like, optional
        Soft-iron matrix S [-].
    thresholds : InputCheckThresholds, optional
    sensor : str

    Returns
    -------
    list of IntegrityEvent
    """
    events, _ = _mag(time, m_b, intensity_T, hard_iron_b, soft_iron,
                     thresholds or InputCheckThresholds(), sensor)
    return events


# ============================================================================================
# all inputs


def _summary(t: np.ndarray, base: _TimeBase, **extra: Any) -> dict[str, Any]:
    tk = t[base.keep]
    nominal = base.nominal if math.isfinite(base.nominal) else None
    rate = 1.0 / nominal if nominal else None
    duration = float(tk[-1] - tk[0]) if tk.size > 1 else 0.0
    return {
        "samples": int(t.size),
        "used_samples": int(tk.size),
        "start": float(tk[0]) if tk.size else None,
        "end": float(tk[-1]) if tk.size else None,
        "duration_s": duration if math.isfinite(duration) else None,
        "nominal_interval_s": nominal,
        "rate_hz": rate if rate is not None and math.isfinite(rate) else None,
        **extra,
    }


def _event_order(e: IntegrityEvent) -> tuple:
    sensor = SENSOR_ORDER.index(e.sensor) if e.sensor in SENSOR_ORDER else len(SENSOR_ORDER)
    return (sensor, e.sensor, -math.inf if e.t_start is None else e.t_start, e.type, e.channel)


@dataclass(frozen=True)
class InputCheckReport:
    """Result of :func:`check_inputs`: the events, per-log summaries, the thresholds used.

    Attributes
    ----------
    events : tuple of IntegrityEvent
        Every finding, ordered by sensor then time.
    sensors : dict of str -> dict
        Per log: samples, used_samples, start, end, duration_s, nominal_interval_s, rate_hz
        and notes (source, frame, model field), JSON-ready.
    thresholds : InputCheckThresholds
    """

    events: tuple[IntegrityEvent, ...]
    sensors: dict[str, dict]
    thresholds: InputCheckThresholds = field(default_factory=InputCheckThresholds)

    @property
    def findings(self) -> tuple[IntegrityEvent, ...]:
        """The warnings and errors."""
        return tuple(e for e in self.events if e.is_finding)

    @property
    def verdict(self) -> str:
        """``"clean"``, ``"warnings"`` or ``"errors"``."""
        return verdict(self.events)

    def counts_by_type(self) -> dict[str, int]:
        return counts_by_type(self.events)

    def to_dict(self, *, max_per_kind: int | None = None) -> dict[str, Any]:
        """JSON-ready dict: verdict, counts by type and severity, sensors, thresholds, events.

        ``max_per_kind`` (default: the thresholds' ``max_events_per_kind``) caps the listed
        events per (sensor, channel, type); the counts are of all events.
        """
        cap = self.thresholds.max_events_per_kind if max_per_kind is None else max_per_kind
        return {
            "verdict": self.verdict,
            "counts_by_type": counts_by_type(self.events),
            "counts_by_severity": counts_by_severity(self.events),
            "sensors": self.sensors,
            "thresholds": asdict(self.thresholds),
            "events": [e.to_dict() for e in cap_events(self.events, cap)],
        }


def _optional(obj: Any, name: str) -> Any:
    return getattr(obj, name, None)


@_quiet
def check_inputs(
    imu: Any = None, gnss: Any = None, mag: Any = None, *,
    imu_spec: ImuErrorSpec | None = None,
    thresholds: InputCheckThresholds | None = None,
    position: tuple[float, float, float] | None = None,
    decimal_year: float | None = None,
    mag_hard_iron_b: np.ndarray | None = None,
    mag_soft_iron: np.ndarray | None = None,
    gnss_sigma_scale: float = 1.0,
    gnss_default_sigma_r_n=(1.0, 1.0, 2.0),
    gnss_default_sigma_v_n=(0.1, 0.1, 0.2),
    extra_events: Sequence[IntegrityEvent] = (),
) -> InputCheckReport:
    """Run every input check on the logs given.

    Parameters
    ----------
    imu : ImuData or an object with ``time``, ``gyro``, ``accel``, ``kind``, optional
        (``frame`` and ``source`` are used when present).
    gnss : GnssData or an object with its attributes (``time``, ``L_a``, ``lambda_a``,
        ``h_a``, optional ``v_ea_n``, ``sigma_r_n``, ``sigma_v_n``, ``num_sats``, ``fix``), optional
    mag : MagData or an object with ``time`` and ``m_b`` [T], optional
    imu_spec : ImuErrorSpec, optional
        Operating range and quantization of the IMU.
    thresholds : InputCheckThresholds, optional
    position : (L [rad], lambda [rad], h [m]), optional
        Where the magnetic model is evaluated; default: the median GNSS position.
    decimal_year : float, optional
        Date of the log for the magnetic model; default: the newest model's epoch (the
        intensity changes by about 0.1 % per year).
    mag_hard_iron_b : (3,) [T], mag_soft_iron : (3, 3) [-], optional
        Magnetometer calibration applied before the magnitude test.
    gnss_sigma_scale : float
        Factor on the GNSS sigmas (``gnss.sigma_scale``).
    gnss_default_sigma_r_n, gnss_default_sigma_v_n : (3,)
        GNSS sigmas where the log has none [m], [m/s] (``gnss.sigma``, ``gnss.velocity_sigma``).
    extra_events : sequence of IntegrityEvent
        Events found elsewhere (e.g. bad lines found by the reader), merged in.

    Returns
    -------
    InputCheckReport
    """
    th = thresholds or InputCheckThresholds()
    events: list[IntegrityEvent] = list(extra_events)
    sensors: dict[str, dict] = {}
    if imu is not None:
        ev, summary = _imu(imu.time, imu.gyro, imu.accel, getattr(imu, "kind", "rate"),
                           imu_spec, th, "imu")
        summary["frame"] = getattr(imu, "frame", "body FRD")
        summary["source"] = _optional(imu, "source")
        summary["range_from_spec"] = imu_spec is not None and bool(
            np.all(np.isfinite(imu_spec.gyro_range)) or np.all(np.isfinite(imu_spec.accel_range)))
        events += ev
        sensors["imu"] = summary
    if gnss is not None:
        ev, summary = _gnss(gnss.time, gnss.L_a, gnss.lambda_a, gnss.h_a, _optional(gnss, "v_ea_n"),
                            _optional(gnss, "sigma_r_n"), _optional(gnss, "sigma_v_n"),
                            _optional(gnss, "num_sats"), _optional(gnss, "fix"),
                            gnss_default_sigma_r_n, gnss_default_sigma_v_n, gnss_sigma_scale,
                            th, "gnss")
        summary["source"] = _optional(gnss, "source")
        events += ev
        sensors["gnss"] = summary
    if mag is not None:
        intensity = None
        note = "field magnitude not checked: no position (give init.position or a GNSS log)"
        where = position
        if getattr(mag, "direction_only", False):        # unit vectors: no magnitude to test
            where, gnss_where = None, None
            note = "field magnitude not checked: the samples are unit vectors (direction only)"
        else:
            gnss_where = gnss
        if where is None and gnss_where is not None:
            llh = np.column_stack([np.asarray(gnss.L_a, float), np.asarray(gnss.lambda_a, float),
                                   np.asarray(gnss.h_a, float)])
            llh = llh[np.all(np.isfinite(llh), axis=1) & (np.abs(llh[:, 0]) <= math.pi / 2)]
            if llh.size:
                where = tuple(float(x) for x in np.median(llh, axis=0))
        if where is not None:
            from insproc.geomagnetic import MODELS, geomagnetic_field

            year = float(MODELS[-1][0]) if decimal_year is None else float(decimal_year)
            try:
                model = geomagnetic_field(where[0], where[1], where[2], year)
            except (ValueError, ArithmeticError) as exc:
                note = f"field magnitude not checked: no model field at the position ({exc})"
            else:
                intensity = model.intensity
                note = model.describe() + ("" if decimal_year is not None else
                                           " (no date given: the model's epoch is used)")
        ev, summary = _mag(mag.time, mag.m_b, intensity, mag_hard_iron_b, mag_soft_iron, th, "mag",
                           direction_only=bool(getattr(mag, "direction_only", False)))
        summary["frame"] = getattr(mag, "frame", "body FRD")
        summary["source"] = _optional(mag, "source")
        summary["model"] = note
        events += ev
        sensors["mag"] = summary
    events.sort(key=_event_order)
    return InputCheckReport(events=tuple(events), sensors=sensors, thresholds=th)


def exclusion_mask(events: Sequence[IntegrityEvent], sensor: str, time: np.ndarray,
                   values: np.ndarray | None = None) -> np.ndarray:
    """Samples of a log that an event whose action is ``excluded`` removes.

    An event removes the records it names, not every record of its time span:

    - ``duplicate_time`` and ``time_backwards`` (channel ``time``): the records of the span
      whose time is not after every earlier record's;
    - ``nan`` of the time: the records without a finite time;
    - ``nan`` of values, given ``values``: the records of the span with a non-finite value;
    - ``repeated_sample``: the records of the span equal to the previous one in every
      channel (given ``values``; without them nothing);
    - a reader's ``repaired`` event and the lines it could not read (channel ``line``):
      nothing, those records are not in the log the reader returns;
    - any other (an outlier, a field or range test): every record of [t_start, t_end].

    Parameters
    ----------
    events : sequence of IntegrityEvent
    sensor : str
        The log (``"imu"``, ``"gnss"``, ``"mag"``).
    time : (n,) array_like
        Its sample times [s].
    values : (n, m) array_like, optional
        Its samples (all channels), for ``repeated_sample`` and ``nan`` events.

    Returns
    -------
    (n,) bool ndarray
        True where an event removes the sample.
    """
    t = np.asarray(time, dtype=np.float64)
    out = np.zeros(t.shape, dtype=bool)
    x = None if values is None else np.asarray(values, dtype=np.float64).reshape(t.size, -1)
    with np.errstate(invalid="ignore"):
        late = t > np.maximum.accumulate(np.r_[-np.inf, np.where(np.isfinite(t), t, -np.inf)[:-1]])
    for e in events:
        if e.sensor != sensor or e.action != "excluded" or e.type == "repaired" or \
                e.channel == "line":
            continue
        if e.type == "nan" and e.channel == "time":
            out |= ~np.isfinite(t)
            continue
        if e.t_start is None or e.t_end is None:
            continue
        span = (t >= e.t_start) & (t <= e.t_end)
        if e.type == "repeated_sample":
            if x is not None and t.size >= 2:
                out[1:] |= _same(x).all(axis=1) & span[1:]
            continue
        if e.type in ("duplicate_time", "time_backwards") and e.channel == "time":
            out |= span & ~late
        elif e.type == "nan" and x is not None:
            out |= span & ~np.isfinite(x).all(axis=1)
        else:
            out |= span
    return out
