"""Physical plausibility of a log's quantities before a run: is it a navigation log in SI units?

One module for ``insproc run`` and ``insproc check`` (and every command that reads an IMU):
:func:`check_physical` refuses what no run can use (a :class:`~insproc.errors.DataError`, one
line, exit status 2 in both) and returns as findings what a run would process but flag
(:class:`~insproc.integrity.events.IntegrityEvent` of severity ``error``: exit status 1 in
both).  Every message names the config key that fixes it.

Refusals
--------
no IMU samples
    an MCAP or bag whose IMU topic holds no message; fewer than two IMU samples (inside the
    processing window): there is nothing to integrate.
time units
    the sample interval of an IMU lies between 1e-4 s and 1 s (1 Hz .. 10 kHz); a median
    interval above :data:`MAX_INTERVAL_S` (2 s) or below :data:`MIN_INTERVAL_S` (10 us), or
    a span above :data:`MAX_SPAN_S` (1e7 s, 116 days), is a time column in another unit:
    milliseconds read as seconds make a 100 Hz log a 0.1 Hz one (intervals of 10 s),
    nanoseconds intervals of 1e7 s and a span of 1e9 s or more.  The unit whose scale gives
    a rate of 1 Hz .. 10 kHz is named (``imu.format`` ``units: {time: ms}``).
specific force
    an IMU on or near the Earth's surface measures a specific force whose magnitude is close
    to gravity most of the time: at rest exactly so, and moving with a land vehicle, a walker,
    a ship or an aircraft in ordinary flight within a few tenths of g of it (Groves 2015 sec.
    II: the specific force is the acceleration less gravity).  The median magnitude over the
    log is therefore within [0.5 g, 2 g] for any real log; outside, the accelerometer is in
    g read as m/s^2 (the median is 1), in mg (1000), or reads zero
    (:func:`check_specific_force`).
angular rate at rest
    at rest a gyro triad measures the Earth rate, 7.29e-5 rad/s (Groves 2015 eq. 37), plus
    its bias: over the stationary samples of the log's first 10 minutes (the ``zupt.*``
    detector with a 10 deg/s rate threshold) the mean rate about the horizontal (across the
    mean specific force, so that a slow steady turn taken for rest does not count) is within
    the Earth rate plus the bias the guard allows (``integrity.guard_bias_sigmas``, 15,
    times the 1-sigma bias of the grade or imu.errors, Groves 2015 Table 2).  A mean beyond
    that bound (and beyond ten Earth rates) that falls within it once divided by 180/pi
    (57.3) is a gyro in deg/s read as rad/s: a tactical IMU (10 deg/h) at rest reads 15-70
    deg/h, read so 850-4000 deg/h against a bound of 275 deg/h.  Without a bias sigma
    nothing is concluded at rest: an uncalibrated MEMS gyro may read several deg/s there.
    Moving, rates read so are beyond the grade's range (Groves 2015 Table 1) or the
    platform's envelope (:data:`insproc.integrity.solution.ENVELOPES`: 180 deg/s for a car)
    on the 99th percentile, where the rates divided by 57.3 are not: also refused.
GNSS sigmas
    a position or velocity sigma of the GNSS log that is zero, negative, infinite or beyond
    :data:`MAX_SIGMA` (NaN means "not given": the configured sigma is used): the first one
    is named with its line.
GNSS overlap
    a GNSS log none of whose epochs lies within 1 s of the IMU's span: both spans are named
    (``imu.time_offset``, ``*.format`` ``time`` offsets put them on one clock).

Findings
--------
sample rate
    a strapdown integrates the sampled rates; the motion between samples must be slow
    against the interval.  Groves' book (ch. 5, the iteration rates of the navigation
    equations) puts the attitude update of a vehicle's strapdown at 50 to 200 Hz, for its
    dynamics and vibration (coning and sculling).  Below :data:`MIN_RATE_HZ` of the platform
    (50 Hz for a car or an aircraft; 100 Hz foot-mounted, whose stance phases last 0.2 s;
    25 Hz on a walker's body or in the hand; 20 Hz for a slow robot or rover and when no
    platform is given, the rate of such logs as the 30 Hz Husky robot's; 10 Hz on a ship) a
    run finishes, but its trajectory is suspect: a finding.  Measured on a simulated car
    (tactical IMU, 15 m/s, two 90 deg turns at 15 deg/s, no vibration: a benign case) with a
    20 s GNSS outage in the turns, the forward solution's largest horizontal error is 2.6 m
    at 100 Hz, 2.6 m at 10 Hz and 3.6 m at 2 Hz (smoothed 0.29, 0.34, 0.52 m): smooth
    simulated motion hides what a real car's vibration does at low rates; a 1 Hz log is
    no strapdown input.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from insproc.earth import llh_to_ecef
from insproc.errors import DataError, InsprocError
from insproc.integrity.events import IntegrityEvent
from insproc.timeseries import ImuData
from insproc.units import G0

__all__ = [
    "MAX_INTERVAL_S",
    "MAX_SIGMA",
    "MAX_SPAN_S",
    "MIN_INTERVAL_S",
    "MIN_RATE_HZ",
    "SPECIFIC_FORCE_RANGE",
    "check_angular_rate",
    "check_gnss_sigmas",
    "check_imu_samples",
    "check_overlap",
    "check_physical",
    "check_sample_rate",
    "check_specific_force",
    "check_time_units",
]

#: The median specific-force magnitude of a real log, as a range in units of G0.
SPECIFIC_FORCE_RANGE = (0.5, 2.0)
#: Units a median outside the range may come from: (name, one unit in m/s^2).
_LIKELY_UNITS = (("g", G0), ("mg", G0 * 1e-3), ("Gal", 0.01))

#: Median IMU sample intervals beyond these are a time column in another unit [s].
MAX_INTERVAL_S = 2.0
MIN_INTERVAL_S = 1e-5
#: An IMU log spanning more than this is a time column in another unit [s] (116 days).
MAX_SPAN_S = 1e7
#: Time units a time column may be in, for the hint: (name, one unit in s).
_TIME_UNITS = (("ms", 1e-3), ("us", 1e-6), ("ns", 1e-9), ("s", 1.0))
#: Plausible IMU sample intervals [s] (10 kHz .. 1 Hz), for naming a time unit.
_PLAUSIBLE_INTERVAL_S = (1e-4, 1.0)

#: Largest GNSS sigma that is one: position [m] (the Earth's radius), velocity [m/s] (a
#: satellite's orbital speed); beyond, the file holds no sigma (1e300: the filter's
#: innovation covariance loses its precision).
MAX_SIGMA = {"position": 6.4e6, "velocity": 1e4}
#: Lowest IMU rate for the strapdown per platform preset (configs/platforms) [Hz]; below it
#: a run is flagged.  Other platforms and none: :data:`DEFAULT_MIN_RATE_HZ`.
MIN_RATE_HZ = {"car": 50.0, "aircraft": 50.0, "robot": 20.0, "rover": 20.0, "ship": 10.0,
               "pedestrian-foot": 100.0, "pedestrian-body": 25.0, "pedestrian-handheld": 25.0}
DEFAULT_MIN_RATE_HZ = 20.0

#: Angular-rate threshold of the rest detector of the gyro check [rad/s]: a gyro in deg/s
#: read as rad/s at rest stays below it.
_REST_GYRO_THRESHOLD = np.radians(10.0)
#: Fewest stationary samples (in seconds) the rest test needs [s], searched for in this
#: long a start of the log [s] (where a log's rest is; the whole of a 4 h log takes seconds).
_MIN_REST_S = 2.0
_REST_SEARCH_S = 600.0
#: Radians per degree, the factor of a gyro in deg/s read as rad/s.
_DEG = np.pi / 180.0


def check_specific_force(imu: ImuData) -> float:
    """The median specific-force magnitude of ``imu`` [m/s^2]; DataError when it is no
    accelerometer's on Earth in m/s^2 (outside SPECIFIC_FORCE_RANGE times G0).

    Raises
    ------
    DataError
        With the median, and the unit it would be gravity in (``imu.format`` units: accel),
        or that the accelerometer reads zero.
    """
    f_b, _ = imu.as_rates()
    norm = np.linalg.norm(f_b, axis=1)
    norm = norm[np.isfinite(norm)]
    if norm.size == 0:
        raise DataError("the IMU log has no finite specific force", source=imu.source)
    median = float(np.median(norm))
    lo, hi = SPECIFIC_FORCE_RANGE
    if lo * G0 <= median <= hi * G0:
        return median
    if median < 1e-6:
        cause = "the accelerometer reads zero (no accelerometer data in these columns?)"
        hint = "check the accelerometer columns of imu.format"
    else:
        fits = [name for name, unit in _LIKELY_UNITS
                if lo * G0 <= median * unit <= hi * G0]
        cause = (f"gravity in {' or '.join(fits)} ({median:.4g} {fits[0]} = "
                 f"{median * dict(_LIKELY_UNITS)[fits[0]]:.3g} m/s^2)" if fits
                 else "no unit makes it gravity")
        hint = (f"set imu.format units: {{accel: {fits[0]}}}" if fits
                else "check the accelerometer columns and their unit (imu.format)")
    raise DataError(f"the median specific force is {median:.4g} m/s^2, not gravity "
                    f"({G0:.2f} m/s^2 within {lo:g}..{hi:g} g): {cause}",
                    source=imu.source, hint=hint)


#: Shortest IMU log a run aligns itself from [s]: the shortest rest the platform presets
#: level over (alignment.min_static of the body-worn and hand-held ones) is 1 s.
MIN_ALIGN_SPAN_S = 1.0


def check_imu_samples(imu: ImuData | None, *, file=None, topic: str | None = None,
                      start: float | None = None, end: float | None = None) -> ImuData:
    """The IMU log inside the processing window [start, end]; DataError when there is no IMU
    log (an MCAP or bag whose IMU topic holds no message: ``imu`` None for ``file``) or fewer
    than two samples inside the window."""
    if imu is None:
        where = f" (topic {topic})" if topic else ""
        raise DataError(f"the log has no IMU messages{where}", source=None if file is None
                        else str(file), hint="name the topic of the IMU messages (imu.topic) or "
                                             "give an IMU log (imu.file)")
    inside = imu.between(start, end) if (start is not None or end is not None) else imu
    if len(inside) < 2:
        span = (f"the IMU log covers {imu.time[0]:.3f} .. {imu.time[-1]:.3f} s" if len(imu)
                else "the IMU log has no samples")
        raise DataError(
            "fewer than two IMU samples inside the processing window "
            f"[{start if start is not None else '-inf'}, {end if end is not None else 'inf'}] s "
            f"({span})", source=imu.source,
            hint="check time.start / time.end against the log's time base" if len(imu) >= 2
            else "an IMU log needs at least two samples")
    return inside


def _time_unit_hint(dt: float) -> str:
    """The hint of a time column whose median interval ``dt`` [s] is implausible."""
    lo, hi = _PLAUSIBLE_INTERVAL_S
    for name, unit in _TIME_UNITS:
        if lo <= dt * unit <= hi and unit != 1.0:
            return (f"a time column in {name} read as s? set imu.format units: {{time: {name}}}"
                    f" ({1.0 / (dt * unit):.4g} Hz then)")
    if dt < lo:
        return "a time column in s read in a smaller unit? check imu.format units: {time: ...}"
    return "check the time column and its unit (imu.format units: {time: ...})"


def check_time_units(imu: ImuData) -> float:
    """The median sample interval of ``imu`` [s]; DataError when the intervals or the span
    are no IMU's in seconds (a time column in ms, us or ns read as s)."""
    t = np.asarray(imu.time, dtype=float)
    t = t[np.isfinite(t)]
    dt_all = np.diff(t)
    dt_all = dt_all[dt_all > 0]
    if dt_all.size == 0:
        return float("nan")
    dt = float(np.median(dt_all))
    span = float(t[-1] - t[0])
    if dt > MAX_INTERVAL_S or dt < MIN_INTERVAL_S:
        raise DataError(f"the IMU samples are {dt:.4g} s apart (median; {1.0 / dt:.4g} Hz), no "
                        f"IMU's rate ({1.0 / MAX_INTERVAL_S:g} Hz .. {1.0 / MIN_INTERVAL_S:g} Hz)",
                        source=imu.source, hint=_time_unit_hint(dt))
    if span > MAX_SPAN_S:
        raise DataError(f"the IMU log spans {span:.4g} s ({span / 86400.0:.4g} days), more than "
                        f"{MAX_SPAN_S:g} s, with samples {dt:.4g} s apart (median): time "
                        "stamps far off the rest of the log", source=imu.source,
                        hint="check the time column (time.start / time.end select a window)")
    return dt


def _gyro_rest_bound(spec, sigmas: float) -> float:
    """Largest mean |omega_ib_b| of a gyro triad at rest that is a gyro of ``spec`` in rad/s
    [rad/s]: the Earth rate plus the fixed bias and ``sigmas`` times the bias 1-sigma
    (run-to-run and in-run) on each axis."""
    from insproc.earth import OMEGA_IE

    fixed = float(np.linalg.norm(np.broadcast_to(np.asarray(spec.gyro_bias, float), (3,))))
    sd = np.broadcast_to(np.asarray(spec.gyro_bias_sd, float), (3,))
    gm = np.broadcast_to(np.asarray(spec.gyro_bias_gm_sd, float), (3,))
    return OMEGA_IE + fixed + sigmas * float(np.linalg.norm(np.sqrt(sd ** 2 + gm ** 2)))


def check_angular_rate(imu: ImuData, config=None, *, spec=None, gnss=None,
                       platform: str | None = None, rest=None) -> None:
    """DataError when the gyros are in deg/s read as rad/s.

    At rest (with an IMU spec that gives a gyro bias 1-sigma): the mean rate over the
    stationary samples, its part across the mean specific force (about the horizontal:
    a slow steady turn is about the vertical), beyond ten times the Earth rate and beyond the Earth rate plus the bias
    the guard allows (``integrity.guard_bias_sigmas``, 15, times the spec's bias 1-sigma),
    but within the latter divided by 57.3.  Without such a spec nothing is concluded at rest:
    an uncalibrated MEMS gyro may read several deg/s there.  Moving: the 99th
    percentile of |omega_ib_b| beyond the platform's envelope or the grade's range (no
    gyro outputs beyond its range), but within them divided by 57.3."""
    from insproc.earth import OMEGA_IE
    from insproc.integrity.solution import ENVELOPES

    f_b, w_b = imu.as_rates()
    ok = np.isfinite(w_b).all(axis=1) & np.isfinite(f_b).all(axis=1)
    if np.count_nonzero(ok) < 2:
        return
    dt = float(imu.sample_interval)
    hint = "set imu.format units: {gyro: deg/s}"
    if spec is not None and np.any(np.asarray(spec.gyro_bias_sd, float) > 0):
        head = int(np.searchsorted(imu.time, float(imu.time[0]) + _REST_SEARCH_S))
        head = max(head, 2)
        with np.errstate(over="ignore", invalid="ignore"):     # a 1e308 cell: not at rest
            rest = _rest_mask(imu.take(slice(0, head)), rest) & ok[:head]
        if np.count_nonzero(rest) * dt >= _MIN_REST_S:
            sigmas = 15.0 if config is None else float(config["integrity.guard_bias_sigmas"])
            # the rate about the horizontal, across the mean specific force (gravity at
            # rest): a vehicle that turns slowly with a steady specific force, which the
            # detector may take for rest, turns about the vertical
            w_mean = np.mean(w_b[:head][rest], axis=0)
            up = np.mean(f_b[:head][rest], axis=0)
            up = up / max(float(np.linalg.norm(up)), 1e-12)
            rate = float(np.linalg.norm(w_mean - (w_mean @ up) * up))
            bound = _gyro_rest_bound(spec, sigmas)
            if rate > max(bound, 10.0 * OMEGA_IE) and rate * _DEG <= bound:
                raise DataError(
                    f"at rest the gyros read {rate:.4g} rad/s ({np.degrees(rate) * 3600:.4g} "
                    f"deg/h) about the horizontal, {rate / OMEGA_IE:.0f}x the Earth rate and "
                    "beyond the "
                    f"{np.degrees(bound) * 3600:.3g} deg/h of the Earth rate and {sigmas:g} "
                    f"sigma of the {spec.name} gyro bias: a gyro in deg/s read as rad/s "
                    f"({rate:.4g} deg/s = {rate * 3600:.4g} deg/h)", source=imu.source,
                    hint=hint + ", or the imu.grade / imu.errors of this IMU")
    limit = ENVELOPES.get(_envelope_of(platform), ENVELOPES["any"])["rate"]
    what = "the platform's envelope" if platform else "any platform's envelope"
    if spec is not None:
        rng = np.asarray(spec.gyro_range, dtype=float)
        if np.all(np.isfinite(rng)) and float(np.min(rng)) < limit:
            limit, what = float(np.min(rng)), f"the {spec.name} gyro range"
    high = float(np.percentile(np.linalg.norm(w_b[ok], axis=1), 99.0))
    if high > limit and high * _DEG <= limit:
        raise DataError(
            f"1 % of the gyro rates exceed {high:.4g} rad/s ({np.degrees(high):.4g} deg/s), "
            f"beyond {np.degrees(limit):.4g} deg/s ({what}): a gyro in deg/s read as rad/s "
            f"({high:.4g} deg/s)", source=imu.source,
            hint=hint + (", or the imu.grade / imu.errors of this IMU" if spec is not None
                         else ""))


def _envelope_of(platform: str | None) -> str:
    from insproc.integrity.solution import PLATFORM_ENVELOPES

    return PLATFORM_ENVELOPES.get(str(platform), "any")


def _rest_mask(imu: ImuData, rest) -> np.ndarray:
    """Stationary samples for the gyro test: ``rest(imu, gyro_threshold)`` (the run's
    configured detector) with the angular-rate threshold raised to 10 deg/s; without one the
    detector's defaults."""
    from insproc.estimation.detectors import stationary_mask

    if rest is not None:
        return rest(imu, _REST_GYRO_THRESHOLD)
    f_b, w_b = imu.as_rates()
    return stationary_mask(imu.time, f_b, w_b, window_s=0.5, accel_threshold=0.05,
                           gyro_threshold=_REST_GYRO_THRESHOLD)


def check_sample_rate(imu: ImuData, platform: str | None = None) -> list[IntegrityEvent]:
    """A finding (severity error, flagged) when the IMU samples slower than the strapdown of
    the platform needs (:data:`MIN_RATE_HZ`); none otherwise."""
    dt = float(imu.sample_interval)
    if not np.isfinite(dt) or dt <= 0:
        return []
    rate = 1.0 / dt
    need = MIN_RATE_HZ.get(str(platform), DEFAULT_MIN_RATE_HZ)
    if rate >= need * 0.99:
        return []
    what = f"a {platform}" if platform else "any platform (none given: platform)"
    fix = "set platform, or give a faster IMU log"
    if rate * 1e3 >= need and rate <= 1.0 / 0.5:       # a 1 kHz IMU with its time in ms
        fix += "; or a time column in ms read as s: imu.format units: {time: ms}"
    return [IntegrityEvent(
        sensor="imu", channel="time", t_start=float(imu.time[0]), t_end=float(imu.time[-1]),
        type="sample_rate", severity="error", action="flagged", samples=len(imu),
        detail=(f"the IMU samples at {rate:.3g} Hz, below the {need:g} Hz the strapdown of "
                f"{what} needs (Groves: 50-200 Hz for a vehicle): the trajectory between GNSS "
                f"fixes is suspect ({fix})"))]


def _bad_sigmas(s: np.ndarray, largest: float) -> np.ndarray:
    """Sigmas that are zero, negative, infinite or beyond ``largest`` (NaN: not given)."""
    with np.errstate(invalid="ignore"):
        return ~np.isnan(s) & ~(np.isfinite(s) & (s > 0) & (s <= largest))


def _first_bad_sigma(gnss) -> tuple[int, str, float] | None:
    """Index, name and value of the first sigma that is no sigma (:data:`MAX_SIGMA`)."""
    first = None
    for name, attr in (("position", "sigma_r_n"), ("velocity", "sigma_v_n")):
        s = getattr(gnss, attr, None)
        if s is None:
            continue
        s = np.asarray(s, dtype=float)
        bad = _bad_sigmas(s, MAX_SIGMA[name])
        rows = np.flatnonzero(bad.any(axis=1)) if s.ndim == 2 else np.flatnonzero(bad)
        if rows.size and (first is None or rows[0] < first[0]):
            k = int(rows[0])
            row = s[k] if s.ndim == 2 else np.atleast_1d(s[k])
            first = (k, name, float(row[np.flatnonzero(bad[k])[0]] if s.ndim == 2 else row[0]))
    return first


def check_gnss_sigmas(gnss, *, lines=None) -> None:
    """DataError naming the first GNSS epoch whose position or velocity sigma is zero,
    negative, infinite or beyond :data:`MAX_SIGMA` (NaN is "not given").  ``lines``: the
    line of each epoch in its file
    (None: the epoch is named by its number and time)."""
    bad = _first_bad_sigma(gnss)
    if bad is None:
        return
    k, name, value = bad
    s = np.asarray(getattr(gnss, "sigma_r_n" if name == "position" else "sigma_v_n"), float)
    wrong = _bad_sigmas(s, MAX_SIGMA[name])
    count = int(np.count_nonzero(wrong.any(axis=-1) if s.ndim == 2 else wrong))
    line = None
    if lines is not None and k < len(lines):
        line = int(lines[k])
    where = "" if line is not None else f" (epoch {k + 1})"
    raise DataError(f"a GNSS {name} sigma of {value:g}{where} at t={float(gnss.time[k]):.3f} s: "
                    f"a sigma must be positive and finite, at most {MAX_SIGMA[name]:g} "
                    f"{'m' if name == 'position' else 'm/s'} ({count} epoch"
                    f"{'s' if count != 1 else ''} so)", source=getattr(gnss, "source", None),
                    line=line, hint="check the sigma columns and their unit (gnss.format); "
                                    "leave a sigma empty for gnss.sigma / gnss.velocity_sigma")


#: GNSS motion over a log [m] beyond which an IMU that never changes is frozen, not at rest.
FROZEN_MOTION_M = 10.0


def check_frozen(imu: ImuData, gnss) -> None:
    """DataError when every IMU channel holds one value over the whole log while the GNSS
    positions move more than :data:`FROZEN_MOTION_M` (a dead or frozen sensor repeating its
    last output; a real IMU is never bit-constant in motion, an error-free simulation at
    rest may be)."""
    if gnss is None or len(gnss) < 2 or len(imu) < 10:
        return
    g, a = np.asarray(imu.gyro), np.asarray(imu.accel)
    if not (np.all(g == g[0]) and np.all(a == a[0])):
        return
    ok = np.isfinite(gnss.L_a) & np.isfinite(gnss.lambda_a) & np.isfinite(gnss.h_a)
    if np.count_nonzero(ok) < 2:
        return
    r = np.asarray(llh_to_ecef(gnss.L_a[ok], gnss.lambda_a[ok], gnss.h_a[ok]))
    moved = float(np.max(np.linalg.norm(r - r[0], axis=1)))
    if moved > FROZEN_MOTION_M:
        raise DataError(f"every IMU sample repeats one value over the whole log "
                        f"({imu.duration:.3g} s) while the GNSS moves {moved:.3g} m: the IMU is "
                        "frozen (a dead sensor, or its values not read)", source=imu.source,
                        hint="check the IMU's columns (imu.format) and the sensor")


def check_overlap(imu: ImuData, gnss, *, tolerance: float = 1.0, offset: float = 0.0,
                  what: str = "GNSS") -> None:
    """DataError when no epoch of the aiding log ``gnss`` (GNSS, or ``what`` names another:
    the magnetometer's) lies within ``tolerance`` [s] of the IMU's span, the IMU times plus
    ``offset`` [s] (imu.time_offset; both spans named)."""
    if gnss is None or not len(gnss):
        return
    t0, t1 = float(imu.time[0]) + offset, float(imu.time[-1]) + offset
    tg = np.asarray(gnss.time, dtype=float)
    if np.any((tg >= t0 - tolerance) & (tg <= t1 + tolerance)):
        return
    shifted = f", with imu.time_offset {offset:g} s" if offset else ""
    key = "gnss" if what == "GNSS" else "mag"
    raise DataError(f"the {what} log ({tg[0]:.3f} .. {tg[-1]:.3f} s) does not overlap the IMU log "
                    f"({t0:.3f} .. {t1:.3f} s{shifted})", source=getattr(gnss, "source", None),
                    hint=f"put both on one clock (imu.format / {key}.format time: {{offset: ...}}, "
                         f"imu.time_offset) or choose the {what} log of this drive")


def _lines_of(rows: dict | None, name: str):
    """The lines of the records of input ``name`` (insproc.cli.commands.run._LogLines), or
    None."""
    log = (rows or {}).get(name)
    if log is None:
        return None
    try:
        return log.lines()
    except (OSError, ValueError, InsprocError):     # for the message only: none, no failure
        return None


def check_physical(config, imu: ImuData | None, gnss=None, *, rows: dict | None = None,
                   spec: Any = None, mag=None, rest=None) -> list[IntegrityEvent]:
    """Every physical check of a run's inputs, in the order a user fixes them; the refusals
    raise, the findings are returned.

    Parameters
    ----------
    config : RunConfig
        The run's config (the processing window, the platform, the IMU spec, the rest
        detector).
    imu : ImuData or None
        The IMU log as read (None: an MCAP or bag without IMU messages; with no IMU log
        configured, the GNSS sigmas alone are checked).
    gnss : GnssData, optional
    mag : MagData, optional
        Its span is checked against the IMU's, as the GNSS log's.
    rows : dict, optional
        Per input, the lines of its records (the readers' ``rows``), for the line of a GNSS
        sigma.
    spec : ImuErrorSpec or None, optional
        The IMU spec (of imu.grade / imu.errors; insproc.pipeline.run.physical_checks gives
        the config's).
    rest : callable(imu, gyro_threshold) -> bool array, optional
        The run's stationary detector (default: the detector's defaults).

    Returns
    -------
    list of IntegrityEvent
        The findings (the sample rate), severity ``error``.

    Raises
    ------
    DataError
        Unusable input: one line with the file and the key that fixes it.
    """
    platform = config.raw.get("platform") if config is not None else None
    start = None if config is None else config.start
    end = None if config is None else config.end
    file = None if config is None else config.imu.file
    topic = None if config is None else config["imu.topic"]
    if imu is None and file is None:            # no IMU log configured (insproc check)
        if gnss is not None:
            check_gnss_sigmas(gnss, lines=_lines_of(rows, "gnss"))
        return []
    imu = check_imu_samples(imu, file=file, topic=topic, start=start, end=end)
    if config is not None and config.init.euler is None and imu.duration < MIN_ALIGN_SPAN_S:
        raise DataError(f"the IMU log covers {imu.duration:.3g} s ({len(imu)} samples): too "
                        f"short to align (at least {MIN_ALIGN_SPAN_S:g} s)", source=imu.source,
                        hint="give a longer log, or init.attitude")
    with np.errstate(over="ignore", invalid="ignore"):    # a 1e308 value is the checks' own
        check_time_units(imu)
        check_specific_force(imu)
        check_angular_rate(imu, config, spec=spec, gnss=gnss, platform=platform, rest=rest)
    if gnss is not None:
        check_gnss_sigmas(gnss, lines=_lines_of(rows, "gnss"))
        check_frozen(imu, gnss)
        search = config["imu.time_offset_search"] if config is not None and \
            config["imu.estimate_time_offset"] else 0.0
        offset = float((config["imu.time_offset"] or 0.0) if config is not None else 0.0)
        check_overlap(imu, gnss, tolerance=1.0 + (search or 0.0), offset=offset)
    if mag is not None:                 # the magnetometer shares the IMU's clock
        check_overlap(imu, mag, what="magnetometer")
    return check_sample_rate(imu, platform)
