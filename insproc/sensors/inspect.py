"""What an IMU log of unknown layout holds: columns, clock, units, kind and axes.

Every finding is decided from the physics of a vehicle IMU, never from a file's say-so alone,
and carries a value, a confidence in [0, 1] and the evidence in words.  A finding whose
confidence is below :data:`DECIDED_CONFIDENCE` (or whose value is None) is *undecided*: the
report says so and what would decide it.

Method
------
Column roles (:func:`find_roles`).  The time column is the one that increases monotonically
with the most regular spacing.  Sensor columns come in triads of consecutive columns.  At rest
an accelerometer triad measures gravity: the norm of its block means is large compared with
its noise (signal-to-noise ratio of hundreds to thousands), varies by a few per cent only
over a drive (``|f| = sqrt(g^2 + a^2)``) and fits an accelerometer unit (9.8 m/s^2, 1 g,
1000 mg, or ``g dt`` per increment); a gyro triad measures the Earth rate plus a bias at rest
(a ratio near or below one) and its norm grows by orders of magnitude in turns.  A candidate
pair is also checked against the physics of a vehicle: in turns the lateral specific force of
the accelerometer follows the yaw rate of the gyro.  A magnetometer triad has a constant norm
of an Earth-field size (22-67 uT in some unit) whose direction turns with the heading.
Header names (``gyro_x``, ``AccZ``, ``wz``, ``dvel_y``, ...) decide the roles when they are
recognisable, and the data are checked against them.

Clock, kind and accelerometer units (:func:`decide_time_and_accel`), decided jointly.  A time
unit (s, ms, us, ns) turns the median spacing into a sample rate, which must be plausible for
an IMU (10 Hz .. 4 kHz; ``rate_hz`` when given).  The static specific-force magnitude ``M``
(file units) is ``g`` for rates in m/s^2, 1 for g, 1000 for mg and ``g dt`` for velocity
increments in m/s, so increments tie the accelerometer to the clock: ``dt = M / g``.  Every
pair (time unit, accelerometer hypothesis) is scored and the best pair wins.

Stationary periods (:func:`stationary_blocks`).  Units are not known when the rest periods
are needed, so the test is scale free: half-second blocks whose accelerometer and gyro
spread are within three times the quietest tenth of the log, whose mean angular rate is that
of the quiet blocks and whose specific-force norm is within 0.3 % (an acceleration of about
0.75 m/s^2) of the norm of those blocks.  (The physical-threshold detector of
:mod:`insproc.estimation.detectors` needs SI units and an IMU grade.)  Constant velocity in a
straight line passes this test too, as it passes any IMU-only test; with GNSS such periods
are left out where the antenna moves.

Gyro units (:func:`decide_gyro_units`).  Evidence, summed per hypothesis (rad/s, deg/s,
deg/h): the peak turn rate in motion (vehicles turn at 0.05-2 rad/s); the speed that the
lateral acceleration implies in turns (``a_lat = v omega_down``: ``v`` must be 1.5-45 m/s);
the ratio of the yaw rate to the GNSS course rate when a GNSS file is given; the gyro rates
against the turning of the gravity direction (not for a walker, whose step accelerations
turn the specific force far faster than the trunk tilts); the static mean
against the Earth rate (7.292e-5 rad/s = 0.0042 deg/s = 15 deg/h; a hypothesis that puts a
gyro at rest clearly below the Earth rate is implausible, one that matches it supports,
a larger one says the bias dominates and decides nothing); and the static noise level.

Axes (:func:`decide_axes`).  The static specific force points up, so ``d = -f/|f|`` is the
down direction in sensor axes.  In turns the lateral specific force is ``v omega_d`` towards
the right (Groves' body frame, forward-right-down) for a vehicle driving forward: the
horizontal direction that best predicts ``omega_d`` (a ridge regression of the yaw rate on
the horizontal specific force, which discounts the longitudinal accelerations that come with
turns better than the plain sum of ``omega_d f_h``) points right; forward is
``right x down``.  The first
acceleration out of the first rest period, forward for a car, checks the sign.  With GNSS,
the regression of the horizontal specific force on the GNSS along-track and centripetal
accelerations gives forward and right directly.  The sensor-to-body matrix ``C_s_b`` (rows:
forward, right, down in sensor axes) is given by the nearest named convention (FRD, FLU, RFU,
BRU, ...) and by the mounting angles left over.

Time against GNSS (:func:`gnss_time_offset`): the one estimator of
:func:`insproc.sensors.clock.motion_time_offset` (which ``imu.estimate_time_offset`` uses in
a run) over every shift of the overlap.  The IMU yaw rate about the down direction is
cross-correlated with the GNSS course rate, with its sign (a negative peak is no match), and
the horizontal specific-force magnitude with the GNSS horizontal acceleration; for a walker
the heading is then matched with the course; windows along the log give a clock drift.  The
confidence compares the peak with the correlations at every other shift and with the
second-best peak; an estimate's confidence is that times the chance that its error is below
:data:`OFFSET_TOLERANCE_S` (a peak that stands out but has a sigma of a second decides
nothing).  The offset that the time bases of both files imply is the prior: 0 on one time
scale (Unix and Unix, GPS and GPS, two clocks from 0), the GPS-UTC leap seconds (18 s since
2017) between UTC and GPS time; an estimate within three sigma (at least 0.05 s) of it is
not significant and that exact value is used, so only a significant estimate is proposed.

Magnetometer units (:func:`decide_mag_units`): the field magnitude against the Earth's
22-67 uT in uT, nT, gauss or mG.

All inputs are numpy arrays in file units; nothing here opens a file.
"""

from __future__ import annotations

import datetime as _dt
import itertools
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from insproc import earth
from insproc.errors import DataError
from insproc.units import DEG, G0

__all__ = [
    "DECIDED_CONFIDENCE",
    "MIN_SAMPLES",
    "ROS_IMU_CONVENTION",
    "Finding",
    "GnssMotion",
    "Inspection",
    "Roles",
    "Sampling",
    "axes_name",
    "decide_axes",
    "decide_gyro_units",
    "decide_mag_units",
    "decide_time_and_accel",
    "find_roles",
    "gnss_motion",
    "gnss_time_offset",
    "gps_utc_offset",
    "inspect_imu",
    "inspect_table",
    "sampling",
    "stationary_blocks",
    "stationary_periods",
    "time_base",
]

#: A finding with at least this confidence is decided.
DECIDED_CONFIDENCE = 0.8
#: Fewest samples that can be inspected.
MIN_SAMPLES = 100
#: Unix time of the GPS epoch, 1980-01-06 00:00:00 UTC [s].
GPS_EPOCH_UNIX_S = 315964800.0
#: One GPS week [s].
WEEK_S = 604800.0
#: (Unix time from which it applies [s], GPS - UTC [s]): the leap seconds since 1999.
GPS_UTC_LEAPS = ((915148800.0, 13), (1136073600.0, 14), (1230768000.0, 15),
                 (1341100800.0, 16), (1435708800.0, 17), (1483228800.0, 18))
#: Plausible IMU sample rates [Hz].
RATE_RANGE_HZ = (10.0, 4000.0)
#: Time units of a time column and their factor to seconds.
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
#: Gyro units (rates) and their factor to rad/s; increments use rad and deg.
GYRO_UNITS = {"rad/s": 1.0, "deg/s": DEG, "deg/h": DEG / 3600.0}
INCREMENT_GYRO_UNITS = {"rad/s": "rad", "deg/s": "deg", "deg/h": "deg"}
#: Speeds of a platform in turns [m/s] (a walker or a rover from 0.5, a car up to 45): the
#: speed implied by a_lat / omega must fall in here.
TURN_SPEED_RANGE = (0.5, 45.0)
#: Speeds of a walker or runner in turns [m/s] (the log's vertical force at step frequencies).
WALK_SPEED_RANGE = (0.3, 8.0)
#: Peak angular rates of a vehicle in motion [rad/s] (log-normal centre and spread factor).
PEAK_RATE_RAD_S = (0.5, 6.0)
#: Per-sample gyro noise of a real IMU at rest [rad/s] (navigation grade .. MEMS on an engine).
GYRO_NOISE_RANGE = (3e-7, 0.1)
#: An estimated IMU-GNSS offset this close to the one the time bases imply is taken as it [s].
SNAP_TOLERANCE_S = 0.05
#: An IMU-GNSS offset whose error may exceed this [s] is not a decided one (one metre at
#: 4 m/s; the confidence of an estimate is that of its correlation peak times the chance that
#: its error is below it).
OFFSET_TOLERANCE_S = 0.25
#: Score of "none of the hypotheses" (about three standard deviations from every one).
_OTHER = -4.5


# ============================================================================================
# findings and scoring


@dataclass(frozen=True)
class Finding:
    """One detected property of a log.

    Attributes
    ----------
    value : any
        The decision (None: nothing fits).
    confidence : float
        In [0, 1]: the weight of the chosen hypothesis against the alternatives.
    evidence : str
        What the decision rests on, in words (and what is missing when it is undecided).
    alternatives : dict
        Runner-up values and their confidences.
    """

    value: Any
    confidence: float
    evidence: str
    alternatives: dict = field(default_factory=dict)

    @property
    def decided(self) -> bool:
        return self.value is not None and self.confidence >= DECIDED_CONFIDENCE

    def to_dict(self) -> dict:
        return {"value": _jsonable(self.value), "confidence": round(float(self.confidence), 3),
                "decided": self.decided, "evidence": self.evidence,
                "alternatives": {str(k): round(float(v), 3) for k, v in self.alternatives.items()}}


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def _log_ratio_score(measured: float, expected: float, tolerance: float) -> float:
    """-0.5 (ln(measured / expected) / ln(tolerance))^2: 0 at a match, -0.5 at one tolerance."""
    if not (measured > 0 and expected > 0):
        return -50.0
    return -0.5 * (math.log(measured / expected) / math.log(tolerance)) ** 2


def _range_score(x: float, lo: float, hi: float, per_decade2: float = 8.0) -> float:
    """0 inside [lo, hi]; -per_decade2 * (decades outside)^2 beyond."""
    if not x > 0:
        return -50.0
    if x < lo:
        return -per_decade2 * math.log10(lo / x) ** 2
    if x > hi:
        return -per_decade2 * math.log10(x / hi) ** 2
    return 0.0


def _softmax(scores: dict) -> dict:
    keys = list(scores)
    s = np.array([scores[k] for k in keys], dtype=float)
    s = np.where(np.isfinite(s), s, -1e9)
    p = np.exp(s - s.max())
    p /= p.sum()
    return dict(zip(keys, p))


def _decide(scores: dict, evidence: str, *, other: float | None = _OTHER,
            none_text: str = "") -> Finding:
    """The hypothesis of highest score, its softmax probability and the runners-up."""
    table = dict(scores)
    if other is not None:
        table[None] = other
    prob = _softmax(table)
    best = max(prob, key=prob.get)
    alts = {k: v for k, v in sorted(prob.items(), key=lambda kv: -kv[1])
            if k != best and k is not None and v >= 0.01}
    if best is None:
        return Finding(None, 0.0, (evidence + " " + none_text).strip(), alts)
    return Finding(best, float(prob[best]), evidence, alts)


# ============================================================================================
# sampling


@dataclass(frozen=True)
class Sampling:
    """Spacing of a time column in file units.

    Attributes
    ----------
    spacing : float
        Median positive interval [file units].
    jitter : float
        Standard deviation of the regular intervals (within 0.5-1.5 spacing) over the spacing.
    gaps, duplicates, backwards : int
        Intervals above 1.5 spacing; zero; negative.
    integer : bool
        Every value is a whole number (a tick counter).
    first, last : float
        First and last value [file units].
    histogram : dict
        The most frequent intervals (file units -> fraction), for integer clocks.
    """

    spacing: float
    jitter: float
    gaps: int
    duplicates: int
    backwards: int
    integer: bool
    first: float
    last: float
    n: int
    histogram: dict


def sampling(time_raw) -> Sampling:
    """Spacing, jitter, gaps and integer-ness of a time column (file units)."""
    x = np.asarray(time_raw, dtype=float)
    if x.ndim != 1 or x.size < 2 or not np.all(np.isfinite(x)):
        raise ValueError("time_raw must be 1-D, finite, with at least two values")
    dx = np.diff(x)
    pos = dx[dx > 0]
    if pos.size == 0:
        raise DataError("the time column never increases")
    m = float(np.median(pos))
    regular = pos[(pos > 0.5 * m) & (pos < 1.5 * m)]
    jitter = float(np.std(regular) / m) if regular.size > 1 else 0.0
    integer = bool(np.all(x == np.round(x)) and np.all(np.abs(x) < 2.0**53))
    hist: dict = {}
    if integer:
        values, counts = np.unique(dx, return_counts=True)
        order = np.argsort(-counts)[:5]
        hist = {float(values[i]): float(counts[i] / dx.size) for i in order}
    return Sampling(m, jitter, int(np.sum(dx > 1.5 * m)), int(np.sum(dx == 0)),
                    int(np.sum(dx < 0)), integer, float(x[0]), float(x[-1]), int(x.size), hist)


# ============================================================================================
# block statistics


def _block_stats(v: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """Means and standard deviations over consecutive blocks of ``size`` rows."""
    k = v.shape[0] // size
    b = v[: k * size].reshape(k, size, *v.shape[1:])
    return b.mean(axis=1), b.std(axis=1)


def _roles_block(n: int) -> int:
    return int(min(100, max(5, n // 300)))


# ============================================================================================
# column roles


@dataclass(frozen=True)
class Roles:
    """Which table columns hold what (0-based indices).

    ``gyro`` and ``accel`` are the angular and linear triads in file order x, y, z (rates or
    increments: the kind is decided later); ``mag`` an optional magnetometer triad; ``extra``
    the other numeric columns; ``finding`` the decision with its evidence.
    """

    time: int
    gyro: tuple[int, int, int]
    accel: tuple[int, int, int]
    mag: tuple[int, int, int] | None
    extra: tuple[int, ...]
    finding: Finding


@dataclass(frozen=True, eq=False)
class _Triad:
    cols: tuple[int, int, int]
    snr: float
    spread: float
    turn_deg: float
    level: float
    mean: np.ndarray = field(repr=False)        # block means (k, 3)
    quiet: np.ndarray = field(repr=False)       # quiet blocks (k,)


def _triad_features(V: np.ndarray, size: int, cols: tuple[int, int, int]) -> _Triad:
    mean, sd = _block_stats(V, size)
    sd_tot = np.sqrt(np.sum(sd**2, axis=1))
    norm = np.linalg.norm(mean, axis=1)
    quiet = sd_tot <= np.percentile(sd_tot, 25)
    level = float(np.median(norm[quiet]))
    noise = float(np.median(sd_tot[quiet])) + 1e-300
    snr = level / noise
    spread = float((np.percentile(norm, 97) - np.percentile(norm, 3)) / max(level, 1e-300))
    u = mean[quiet] / np.maximum(norm[quiet], 1e-300)[:, None]
    ref = np.median(u, axis=0)
    ref /= max(np.linalg.norm(ref), 1e-300)
    ang = np.degrees(np.arccos(np.clip(u @ ref, -1.0, 1.0)))
    return _Triad(cols, snr, spread, float(np.percentile(ang, 90)), level, mean, quiet)


def _pair_turn_rho(a: _Triad, g: _Triad) -> float:
    """Correlation of the lateral specific force of triad ``a`` with the yaw rate of triad
    ``g`` in turns (about 1 for the right accelerometer-gyro pair of a vehicle, 0 without
    turns or for a wrong pair)."""
    quiet = a.quiet & g.quiet
    if quiet.sum() < 3:
        return 0.0
    f0 = a.mean[quiet].mean(axis=0)
    if not np.linalg.norm(f0) > 0:
        return 0.0
    d = -f0 / np.linalg.norm(f0)
    r = (g.mean - g.mean[quiet].mean(axis=0)) @ d
    fh = a.mean - np.outer(a.mean @ d, d)
    moving = ~quiet
    if moving.sum() < 5:
        return 0.0
    thr = 0.1 * np.percentile(np.abs(r[moving]), 99)
    turning = moving & (np.abs(r) > thr)
    if turning.sum() < 5 or thr <= 0:
        return 0.0
    c = (r[turning, None] * fh[turning]).sum(axis=0)
    if not np.linalg.norm(c) > 0:
        return 0.0
    lat = fh[turning] @ (c / np.linalg.norm(c))
    if np.std(lat) == 0 or np.std(r[turning]) == 0:
        return 0.0
    return float(np.corrcoef(r[turning], lat)[0, 1])


def _accel_plausibility(level: float, spacing: float | None) -> float:
    """How well a static norm fits some accelerometer unit (0: a match, down to -6).

    Rates in m/s^2, g or mg, or velocity increments over the time column's spacing read in
    any time unit (``spacing`` in file units; None: rates only).
    """
    expected = [G0, 1.0, 1e3]
    if spacing is not None:
        expected += [G0 * spacing * f for f in TIME_UNITS.values()]
    best = max(_log_ratio_score(level, e, 1.08) for e in expected)
    return max(-6.0, best)


def _accel_score(t: _Triad, spacing: float | None = None) -> float:
    return math.log10(max(t.snr, 1e-3)) - 2.0 * max(0.0, min(t.spread, 10.0) - 0.5) \
        - (1.5 if t.turn_deg > 30.0 else 0.0) + _accel_plausibility(t.level, spacing)


def _mag_score(t: _Triad) -> float:
    """A magnetometer triad: constant norm of an Earth-field size whose direction turns."""
    units = max(_range_score(t.level * f, 22e-6, 67e-6, per_decade2=8.0)
                for f in (1e-6, 1e-9, 1e-4, 1e-7))
    return 0.5 * math.log10(max(t.snr, 1e-3)) + (2.0 if t.turn_deg > 20.0 else 0.0) \
        - 4.0 * max(0.0, t.spread - 0.3) + 0.5 * max(units, -6.0)


def _gyro_score(t: _Triad) -> float:
    return min(t.spread, 5.0) - 0.5 * math.log10(max(t.snr, 1e-3) + 1.0)


def _time_candidates(values: np.ndarray) -> list[tuple[float, int, str]]:
    out = []
    for j in range(values.shape[1]):
        x = values[:, j]
        fin = np.isfinite(x)
        if fin.mean() < 0.99:
            continue
        x = x[fin]
        dx = np.diff(x)
        if dx.size < 2 or not (np.mean(dx > 0) >= 0.99 and x[-1] > x[0]):
            continue
        pos = dx[dx > 0]
        m = float(np.median(pos))
        reg = pos[(pos > 0.5 * m) & (pos < 1.5 * m)]
        jitter = float(np.std(reg) / m) if reg.size > 1 else 1.0
        score = -jitter - 5.0 * float(np.mean(dx <= 0))
        counter = bool(np.all(dx == 1.0))
        if counter:
            score -= 1.0
        out.append((score, j, "a sample counter (steps of exactly 1)" if counter else
                    f"increasing, spacing {m:.6g} with relative jitter {jitter:.2g}"))
    return sorted(out, reverse=True)


def find_roles(values, name_roles: dict | None = None, names: list[str] | None = None) -> Roles:
    """Time column, gyro and accelerometer triads (and a magnetometer) of a numeric table.

    Parameters
    ----------
    values : (n, m) array_like
        The table, file units (NaN where a cell is not a number).
    name_roles : dict, optional
        Roles recognised from header names: ``time`` -> index, ``gyro``/``accel``/``mag`` ->
        three indices in x, y, z order (:func:`insproc.io.sniff.name_roles`).
    names : list of str, optional
        Header names, for the evidence.

    Returns
    -------
    Roles

    Raises
    ------
    DataError
        No monotonic column, or fewer than six sensor columns.
    """
    V = np.asarray(values, dtype=float)
    m = V.shape[1]
    name_roles = dict(name_roles or {})

    def label(j: int) -> str:
        return f"column {j}" + (f" ({names[j]!r})" if names and j < len(names) else "")

    cands = _time_candidates(V)
    evidence = []
    if "time" in name_roles and any(c[1] == name_roles["time"] for c in cands):
        t_col = name_roles["time"]
        evidence.append(f"time: {label(t_col)} by its header name, and it increases")
    elif cands:
        t_col = cands[0][1]
        evidence.append(f"time: {label(t_col)}, {cands[0][2]}")
        if len(cands) > 1:
            evidence.append("other increasing columns: "
                            + ", ".join(label(c[1]) for c in cands[1:4]))
    else:
        raise DataError("no column increases monotonically: the log has no time column",
                        hint="a time column (seconds, milliseconds or clock ticks) is needed")
    monotonic = {c[1] for c in cands}
    t_values = V[:, t_col][np.isfinite(V[:, t_col])]
    t_steps = np.diff(t_values)
    spacing = float(np.median(t_steps[t_steps > 0])) if np.any(t_steps > 0) else None
    sensor = [j for j in range(m) if j != t_col and j not in monotonic
              and np.mean(np.isfinite(V[:, j])) >= 0.99 and np.nanstd(V[:, j]) > 0]

    if "gyro" in name_roles and "accel" in name_roles:
        gyro, accel = tuple(name_roles["gyro"]), tuple(name_roles["accel"])
        mag = tuple(name_roles["mag"]) if "mag" in name_roles else None
        used = {t_col, *gyro, *accel, *(mag or ())}
        evidence.append(f"gyro: {', '.join(label(j) for j in gyro)}; accelerometer: "
                        f"{', '.join(label(j) for j in accel)}, by their header names")
        if mag:
            evidence.append(f"magnetometer: {', '.join(label(j) for j in mag)}")
        conf = 0.97
        rows = np.all(np.isfinite(V[:, [*gyro, *accel]]), axis=1)
        size = _roles_block(int(rows.sum()))
        if rows.sum() >= 3 * size:
            ta = _triad_features(V[rows][:, list(accel)], size, accel)
            tg = _triad_features(V[rows][:, list(gyro)], size, gyro)
            if _accel_score(tg, spacing) + _gyro_score(ta) > \
                    _accel_score(ta, spacing) + _gyro_score(tg):
                conf = 0.5
                evidence.append("but the data look the other way round (the columns named "
                                "gyro hold a gravity-like constant vector): check the header")
        extra = tuple(j for j in range(m) if j not in used)
        return Roles(t_col, gyro, accel, mag, extra, Finding(
            {"time": t_col, "gyro": list(gyro), "accel": list(accel),
             "mag": list(mag) if mag else None}, conf, "; ".join(evidence)))

    if len(sensor) < 6:
        raise DataError(f"found {len(sensor)} varying numeric columns besides time; an IMU log "
                        "needs 3 gyro and 3 accelerometer columns")
    rows = np.all(np.isfinite(V[:, sensor]), axis=1)
    size = _roles_block(int(rows.sum()))
    if rows.sum() < 3 * size:
        raise DataError("too few complete rows to tell the columns apart")
    W = V[rows]
    triads = [_triad_features(W[:, [sensor[i], sensor[i + 1], sensor[i + 2]]], size,
                              (sensor[i], sensor[i + 1], sensor[i + 2]))
              for i in range(len(sensor) - 2)]
    pos = {t.cols: i for i, t in enumerate(triads)}
    options: dict = {}
    mags = [t for t in triads if _mag_score(t) > 1.5]
    for a in triads:
        for g in triads:
            if set(a.cols) & set(g.cols):
                continue
            aligned = (pos[a.cols] - pos[g.cols]) % 3 == 0
            base = (_accel_score(a, spacing) + _gyro_score(g) + (1.0 if aligned else 0.0)
                    + 4.0 * max(0.0, _pair_turn_rho(a, g)))
            options[(a.cols, g.cols, None)] = base
            for mt in mags:
                if set(mt.cols) & (set(a.cols) | set(g.cols)):
                    continue
                options[(a.cols, g.cols, mt.cols)] = base + _mag_score(mt)
    best = _decide(options, "", other=None)
    a_cols, g_cols, mag = best.value
    ta = triads[pos[a_cols]]
    tg = triads[pos[g_cols]]
    evidence.append(
        f"accelerometer: {', '.join(label(j) for j in a_cols)} (a constant vector at rest: "
        f"|mean| / noise = {ta.snr:.3g}, its norm varies {100 * ta.spread:.3g} % over the log)")
    evidence.append(
        f"gyro: {', '.join(label(j) for j in g_cols)} (|mean| / noise at rest = {tg.snr:.3g}, "
        f"its norm grows {tg.spread:.3g}x its rest value in motion)")
    rho = _pair_turn_rho(ta, tg)
    if rho > 0.3:
        evidence.append(f"in turns the lateral specific force follows the yaw rate of these "
                        f"gyro columns (correlation {rho:.2f})")
    if mag is not None:
        tm = triads[pos[mag]]
        evidence.append(f"magnetometer: {', '.join(label(j) for j in mag)} (a constant norm "
                        f"whose direction turns by {tm.turn_deg:.0f} deg with the heading)")
    used = {t_col, *a_cols, *g_cols, *(mag or ())}
    extra = tuple(j for j in range(m) if j not in used)
    if extra:
        evidence.append("not used: " + ", ".join(label(j) for j in extra))
    return Roles(t_col, tuple(g_cols), tuple(a_cols), mag, extra, Finding(
        {"time": t_col, "gyro": list(g_cols), "accel": list(a_cols),
         "mag": list(mag) if mag else None}, best.confidence, "; ".join(evidence),
        {str(k): v for k, v in best.alternatives.items()}))


# ============================================================================================
# clock, kind and accelerometer units


_ACCEL_HYPOTHESES = (
    # (label, kind, unit, SI factor of the file unit)
    ("rate m/s^2", "rate", "m/s^2", 1.0),
    ("rate g", "rate", "g", G0),
    ("rate mg", "rate", "mg", G0 * 1e-3),
    ("increment m/s", "increment", "m/s", 1.0),
)


def _static_norm(accel_raw: np.ndarray, gyro_raw: np.ndarray, size: int) -> tuple[float, int]:
    """Median specific-force norm over the quiet blocks [file units], and their count."""
    fm, fs = _block_stats(accel_raw, size)
    _, ws = _block_stats(gyro_raw, size)
    f_sd = np.sqrt(np.sum(fs**2, axis=1))
    w_sd = np.sqrt(np.sum(ws**2, axis=1))
    quiet = (f_sd <= 3 * np.percentile(f_sd, 10) + 1e-300) & \
            (w_sd <= 3 * np.percentile(w_sd, 10) + 1e-300)
    if quiet.sum() == 0:
        quiet = f_sd <= np.percentile(f_sd, 25)
    return float(np.median(np.linalg.norm(fm[quiet], axis=1))), int(quiet.sum())


def decide_time_and_accel(samp: Sampling, static_norm: float, *, rate_hz: float | None = None,
                          gravity: float = G0, time_unit_hint: str | None = None,
                          kind_hint: str | None = None,
                          accel_unit_hint: str | None = None) -> dict[str, Finding]:
    """Time unit, sample rate, IMU kind and accelerometer unit, decided jointly.

    Parameters
    ----------
    samp : Sampling
        Of the time column.
    static_norm : float
        Specific-force norm at rest [file units].
    rate_hz : float, optional
        The sample rate, when the user knows it [Hz].
    gravity : float
        Local gravity [m/s^2].
    time_unit_hint, kind_hint, accel_unit_hint : str, optional
        From header names (``"ms"``; ``"increment"``; ``"g"``): a mild preference.

    Returns
    -------
    dict
        ``time_unit`` (value ``{"unit": "ms", "scale": 1.0}``: ``t = scale * to_si(raw,
        unit)``), ``sample_rate`` [Hz], ``kind`` ("rate" / "increment"), ``accel_units``.
    """
    time_opts: dict[str, tuple[str, float]] = {u: (u, 1.0) for u in TIME_UNITS}
    if rate_hz is not None:
        dt = 1.0 / rate_hz
        named = [u for u, f in TIME_UNITS.items() if abs(samp.spacing * f / dt - 1) < 0.05]
        if not named:
            time_opts["scale"] = ("s", dt / samp.spacing)
    inc_dt = static_norm / gravity                    # the interval, if these are increments
    if samp.integer and samp.spacing == 1.0 and inc_dt > 0 and not any(
            abs(samp.spacing * f / inc_dt - 1) < 0.1 for f in TIME_UNITS.values()):
        time_opts["counter"] = ("s", inc_dt / samp.spacing)    # a sample counter
    joint: dict = {}
    notes = {}
    for tkey, (unit, scale) in time_opts.items():
        dt_s = samp.spacing * TIME_UNITS[unit] * scale
        rate = 1.0 / dt_s
        ts = _range_score(rate, *RATE_RANGE_HZ)
        if rate_hz is not None:
            ts += _log_ratio_score(rate, rate_hz, 1.02)
        if tkey in ("scale", "counter"):
            ts -= 3.0                                  # an unusual clock needs clear support
        if time_unit_hint is not None and tkey == time_unit_hint:
            ts += 3.0
        for label, kind, aunit, factor in _ACCEL_HYPOTHESES:
            expected = gravity / factor * (dt_s if kind == "increment" else 1.0)
            s = ts + _log_ratio_score(static_norm, expected, 1.06)
            if tkey == "counter" and kind != "increment":
                s -= 50.0
            if kind_hint is not None and kind == kind_hint:
                s += 2.0
            if accel_unit_hint is not None and aunit == accel_unit_hint:
                s += 1.0
            joint[(tkey, label)] = s
            notes[(tkey, label)] = (rate, expected)
    counter_like = samp.integer and samp.spacing == 1.0 and samp.jitter == 0.0 and \
        time_unit_hint is None
    if counter_like and rate_hz is None:
        # steps of exactly 1: a 1 kHz ms clock, or a sample counter at an unknown rate (the
        # accelerometer reading is the same as with the best clock)
        top = max(joint, key=joint.get)[0]
        for (label, *_rest) in _ACCEL_HYPOTHESES:
            if top != "counter" and (top, label) in joint:
                joint[("counter?", label)] = joint[(top, label)] - 0.5
    joint_prob = _softmax({**joint, None: _OTHER})

    def marginal(index: int) -> dict:
        out: dict = {}
        for key, p in joint_prob.items():
            if key is None:
                continue
            out[key[index]] = out.get(key[index], 0.0) + p
        return out

    best = max((k for k in joint if k is not None and k[0] != "counter?"),
               key=lambda k: joint[k])
    tkey, alabel = best
    unit, scale = time_opts[tkey]
    rate, expected = notes[best]
    mt, ma = marginal(0), marginal(1)
    p_none = joint_prob[None]
    kind = next(h[1] for h in _ACCEL_HYPOTHESES if h[0] == alabel)
    aunit = next(h[2] for h in _ACCEL_HYPOTHESES if h[0] == alabel)
    kinds: dict = {}
    for (label, k, _, _) in _ACCEL_HYPOTHESES:
        kinds[k] = kinds.get(k, 0.0) + ma.get(label, 0.0)

    spacing_txt = f"median spacing {samp.spacing:.6g} (file units)"
    if samp.integer:
        spacing_txt += ", whole numbers"
    others = ", ".join(
        f"{u}: {1.0 / (samp.spacing * TIME_UNITS[u2] * sc):.4g} Hz"
        for u, (u2, sc) in time_opts.items() if u != tkey)
    if counter_like and rate_hz is None:
        others += ("; steps of exactly 1 may also be a sample counter at any rate "
                   "(give --rate)")
    t_ev = f"{spacing_txt}; read as {tkey} it is {rate:.6g} Hz (the alternatives give {others})"
    if rate_hz is not None:
        t_ev += f"; the given rate is {rate_hz:g} Hz"
    if tkey == "counter":
        t_ev += (f"; the velocity increments at rest ({static_norm:.4g} per sample) make the "
                 f"interval {inc_dt:.4g} s")
    if tkey in ("scale", "counter"):
        t_ev += f"; time.scale {scale:.9g} turns it into seconds"
    a_ev = (f"static specific-force norm {static_norm:.6g} (file units); {alabel} "
            f"predicts {expected:.6g}")
    alts = []
    for label, kind2, aunit2, factor in _ACCEL_HYPOTHESES:
        if label == alabel:
            continue
        dt_s = samp.spacing * TIME_UNITS[unit] * scale
        e = gravity / factor * (dt_s if kind2 == "increment" else 1.0)
        alts.append(f"{label} {e:.4g}")
    a_ev += " (" + ", ".join(alts) + f" at {rate:.4g} Hz)"
    if kind == "increment":
        a_ev += f": increments over {1e3 / rate:.4g} ms"
    nonefit = p_none > 0.5

    def fin(value, prob, ev, alts_map):
        if nonefit:
            return Finding(None, 0.0, ev + "; no hypothesis fits the data", {})
        return Finding(value, float(prob), ev,
                       {k: v for k, v in alts_map.items() if k != value and v >= 0.01})

    time_alts = {k: v for k, v in mt.items()}
    return {
        "time_unit": fin({"unit": unit, "scale": scale} if tkey in ("scale", "counter")
                         else {"unit": unit, "scale": 1.0}, mt[tkey], t_ev,
                         {k: v for k, v in time_alts.items() if k != tkey}),
        "sample_rate": fin(rate, mt[tkey], t_ev, {}),
        "kind": fin(kind, kinds[kind], a_ev, kinds),
        "accel_units": fin(aunit, ma[alabel], a_ev,
                           {h[2] + (" (increments)" if h[1] == "increment" else ""): ma[h[0]]
                            for h in _ACCEL_HYPOTHESES if h[0] != alabel}),
    }


# ============================================================================================
# time base


def _unix_date(t: float) -> str:
    try:
        return _dt.datetime.fromtimestamp(t, _dt.UTC).strftime("%Y-%m-%d %H:%M:%S")
    except (OverflowError, OSError, ValueError):
        return "?"


def gps_utc_offset(unix_s: float) -> int:
    """GPS - UTC [s] (leap seconds) at a Unix time (13 before 2006; 18 since 2017)."""
    leap = 13
    for start, value in GPS_UTC_LEAPS:
        if unix_s >= start:
            leap = value
    return leap


def time_base(first_s: float, last_s: float, integer: bool, unit: str,
              reference_unix_s: float | None = None) -> Finding:
    """What a time column counts from.

    Parameters
    ----------
    first_s, last_s : float
        First and last time after the unit conversion [s].
    integer : bool
        The raw values are whole numbers (a tick counter).
    unit : str
        The time unit decided (``"ms"``).
    reference_unix_s : float, optional
        "Now" [Unix s]: dates after it are implausible (default: the current time).

    Returns
    -------
    Finding
        Value one of ``"relative"`` (seconds from the start of the log), ``"tick"`` (a
        counter since power-up, offset unknown), ``"gps_week_seconds"``, ``"unix"`` (UTC),
        ``"gps"`` (continuous GPS seconds since 1980-01-06), ``"arbitrary"``.
    """
    now = reference_unix_s if reference_unix_s is not None else \
        _dt.datetime.now(_dt.UTC).timestamp()
    scores: dict = {}
    ev = []
    span = last_s - first_s
    if 0.0 <= first_s < 2.0:
        scores["relative"] = 3.0
        ev.append(f"starts at {first_s:.6g} s: seconds from the start of the log")
    lo_unix = 946684800.0                                    # 2000-01-01
    if lo_unix <= first_s <= now + 86400.0:
        age = (now - first_s) / (365.25 * 86400.0)
        scores["unix"] = 2.0 + 0.5 * (1.0 - min(age, 20.0) / 20.0)
        ev.append(f"read as Unix time it starts {_unix_date(first_s)} UTC")
    gps_as_unix = first_s + GPS_EPOCH_UNIX_S - gps_utc_offset(first_s + GPS_EPOCH_UNIX_S)
    if lo_unix <= gps_as_unix <= now + 86400.0:
        age = (now - gps_as_unix) / (365.25 * 86400.0)
        scores["gps"] = 2.0 + 0.5 * (1.0 - min(age, 20.0) / 20.0)
        ev.append(f"read as GPS seconds since 1980-01-06 it starts {_unix_date(gps_as_unix)}")
    if integer and unit != "s" and "unix" not in scores and "gps" not in scores:
        scores["tick"] = 3.0 if "relative" not in scores else 2.5
        ev.append(f"whole numbers of {unit}: a tick clock (offset to GPS time unknown)")
    if first_s >= 2.0 and last_s <= WEEK_S + 1.0 and "tick" not in scores:
        scores["gps_week_seconds"] = 1.0
        scores["arbitrary"] = 0.8
        day = int(first_s // 86400)
        hms = first_s - 86400 * day
        ev.append(f"in 0..604800 s: GPS seconds of week (day {day}, "
                  f"{int(hms // 3600):02d}:{int(hms % 3600 // 60):02d}) or seconds from an "
                  "arbitrary start; a GNSS file decides")
    if not scores:
        scores["arbitrary"] = 1.0
        ev.append(f"starts at {first_s:.6g} s: no known epoch")
    ev.append(f"span {span:.6g} s")
    return _decide(scores, "; ".join(ev), other=None)


# ============================================================================================
# stationary detection (scale free)


def stationary_blocks(accel: np.ndarray, gyro: np.ndarray, size: int) -> np.ndarray:
    """Blocks of ``size`` samples at rest, by a test that needs no units (module docstring).

    Parameters
    ----------
    accel, gyro : (n, 3) ndarray
        Specific force and angular rate (or increments) in any units.
    size : int
        Block length [samples] (half a second).

    Returns
    -------
    (n // size,) bool ndarray
    """
    fm, fs = _block_stats(accel, size)
    wm, ws = _block_stats(gyro, size)
    f_sd = np.sqrt(np.sum(fs**2, axis=1))
    w_sd = np.sqrt(np.sum(ws**2, axis=1))
    fa = np.percentile(f_sd, 10) + 1e-300
    wa = np.percentile(w_sd, 10) + 1e-300
    quiet = (f_sd <= 3 * fa) & (w_sd <= 3 * wa)
    if not quiet.any():
        return quiet
    norm = np.linalg.norm(fm, axis=1)
    sq = math.sqrt(size)
    w_ref = np.median(wm[quiet], axis=0)
    dw = np.linalg.norm(wm - w_ref, axis=1)
    still = quiet & (dw <= 5 * wa / sq)
    g_q = np.median(norm[still]) if still.any() else np.median(norm[quiet])
    # |f| = sqrt(g^2 + a^2): 0.3 % of g is an acceleration of about 0.75 m/s^2
    return still & (np.abs(norm - g_q) <= 0.003 * g_q + 4 * fa / sq)


def stationary_periods(block_static: np.ndarray, block_start_s: np.ndarray,
                       block_end_s: np.ndarray, min_duration_s: float = 2.0
                       ) -> list[tuple[float, float]]:
    """Runs of stationary blocks lasting at least ``min_duration_s``: [(start, end)] [s]."""
    out = []
    k = block_static.size
    i = 0
    while i < k:
        if not block_static[i]:
            i += 1
            continue
        j = i
        while j + 1 < k and block_static[j + 1]:
            j += 1
        if block_end_s[j] - block_start_s[i] >= min_duration_s:
            out.append((float(block_start_s[i]), float(block_end_s[j])))
        i = j + 1
    return out


# ============================================================================================
# GNSS motion


@dataclass(frozen=True)
class GnssMotion:
    """Horizontal motion of the antenna from a GNSS file, per epoch.

    ``time`` [s], ``speed`` [m/s], ``course_rate`` [rad/s] (zero below 1.5 m/s),
    ``a_along`` and ``a_centripetal`` [m/s^2] (centripetal positive in right turns),
    ``a_horizontal`` = hypot of the two, ``latitude`` [rad] (median), ``interval`` [s];
    ``from_positions``: the velocities were differentiated from the positions.
    """

    time: np.ndarray
    speed: np.ndarray
    course_rate: np.ndarray
    a_along: np.ndarray
    a_centripetal: np.ndarray
    latitude: float
    height: float
    interval: float
    from_positions: bool = False
    L_a: np.ndarray | None = None
    lambda_a: np.ndarray | None = None
    v_ea_n: np.ndarray | None = None
    course: np.ndarray | None = None

    @property
    def a_horizontal(self) -> np.ndarray:
        return np.hypot(self.a_along, self.a_centripetal)


def gnss_motion(time, L_a, lambda_a, h_a, v_ea_n=None) -> GnssMotion:
    """Speed, course rate and accelerations from GNSS positions (and velocities when given).

    Without velocities they come from the positions, smoothed by local quadratic fits over
    about 3 s (a Savitzky-Golay filter: no lag).

    Parameters
    ----------
    time : (n,) array_like
        [s], increasing.
    L_a, lambda_a, h_a : (n,) array_like
        Latitude, longitude [rad], height [m].
    v_ea_n : (n, 3) array_like, optional
        NED velocity [m/s]; default: from the positions (central differences).
    """
    t = np.asarray(time, float)
    L = np.asarray(L_a, float)
    lam = np.asarray(lambda_a, float)
    h = np.asarray(h_a, float)
    if t.size < 5:
        raise DataError("the GNSS file has fewer than five epochs")
    given = v_ea_n is not None and bool(np.all(np.isfinite(v_ea_n)))
    if given:
        v = np.asarray(v_ea_n, float)
        vn, ve = v[:, 0], v[:, 1]
    else:
        # local quadratic fits over about 3 s (Savitzky-Golay) smooth the position noise
        from scipy.signal import savgol_filter

        R_N, R_E = earth.radii_of_curvature(L)
        north = (np.unwrap(L) - L[0]) * (np.asarray(R_N) + h)
        east = (np.unwrap(lam) - lam[0]) * (np.asarray(R_E) + h) * np.cos(L)
        dt_g = float(np.median(np.diff(t)))
        half = int(max(1, round(1.5 / dt_g)))
        if t.size > 2 * half + 1:
            vn = savgol_filter(north, 2 * half + 1, 2, deriv=1, delta=dt_g)
            ve = savgol_filter(east, 2 * half + 1, 2, deriv=1, delta=dt_g)
        else:
            vn = np.gradient(north, t)
            ve = np.gradient(east, t)
    speed = np.hypot(vn, ve)
    course = np.unwrap(np.arctan2(ve, vn))
    rate = np.gradient(course, t)
    rate[speed < 1.5] = 0.0
    a_along = np.gradient(speed, t)
    return GnssMotion(t, speed, rate, a_along, speed * rate, float(np.median(L)),
                      float(np.median(h)), float(np.median(np.diff(t))),
                      from_positions=not given, L_a=L, lambda_a=lam,
                      v_ea_n=np.asarray(v_ea_n, float) if given else None, course=course)


def gnss_time_offset(t_imu_s: np.ndarray, yaw_rate: np.ndarray, f_horizontal: np.ndarray,
                     gm: GnssMotion, *, windows: bool = True,
                     f_vertical: np.ndarray | None = None):
    """Offset (and drift) of the IMU clock against GNSS time from the motion of both: the
    estimator of :func:`insproc.sensors.clock.motion_time_offset` over every shift of the
    overlap (a tick clock's or another time base's offset is unknown).

    Parameters
    ----------
    t_imu_s : (n,) ndarray
        IMU times [s] on its own clock.
    yaw_rate : (n,) ndarray
        Angular rate about the down axis (positive turning right), any units.
    f_horizontal : (n,) ndarray
        Norm of the horizontal specific force [m/s^2].
    gm : GnssMotion
        With its positions (and velocities) (:func:`gnss_motion`).
    windows : bool
        Also estimate the offset in five windows along the log (the drift).
    f_vertical : (n,) ndarray, optional
        Specific force along the down axis (a walker's gait is told by it).

    Returns
    -------
    dict
        ``offset`` (``t_gnss = offset + t_imu``) [s] or None, ``rho`` (peak correlation),
        ``second`` (best correlation beyond the peak's lobe), ``sigma`` [s], ``confidence``,
        and when a drift is measurable ``drift`` (``t_gnss = offset0 + (1 + drift) t_imu``),
        ``offset0``, ``drift_sigma``; ``windows`` [(t_imu, offset)]; ``estimate``: the
        :class:`~insproc.sensors.clock.ClockOffset` itself.
    """
    from insproc.sensors.clock import motion_time_offset

    if gm.L_a is None and gm.v_ea_n is None:
        raise ValueError("gnss_time_offset needs a GnssMotion from gnss_motion (positions)")
    est = motion_time_offset(t_imu_s, yaw_rate, f_horizontal, gm.time, gm.L_a, gm.lambda_a,
                             gm.v_ea_n, max_shift=None, drift=windows, f_vertical=f_vertical)
    out: dict = {"offset": est.offset, "rho": est.correlation, "second": est.second,
                 "sigma": est.sigma, "confidence": est.confidence, "estimate": est}
    if windows:
        out["windows"] = list(est.windows)
    if est.drift is not None:
        out.update(drift=est.drift, drift_sigma=est.drift_sigma, offset0=est.offset0)
    return out


def _course_ratio(t_s: np.ndarray, yaw: np.ndarray, gm: GnssMotion, offset: float,
                  min_speed: float, span: float = 2.0) -> float | None:
    """IMU heading change over GNSS course change [file units per rad]: the yaw rate
    integrated over ``span`` against the course change over the same epochs (least squares
    of the heading change on the course change would be diluted by the GNSS noise; the
    course change on the heading change is not), over the moving epochs; None without
    turns."""
    if gm.course is None:
        return None
    t_g = gm.time - offset
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (yaw[1:] + yaw[:-1]) * np.diff(t_s))])
    ok = (t_g > t_s[0]) & (t_g < t_s[-1]) & (gm.speed >= min_speed)
    j = np.searchsorted(gm.time, gm.time + span - 0.25 * gm.interval)
    valid = j < gm.time.size
    i_idx = np.flatnonzero(valid & ok)
    j_idx = j[i_idx]
    good = ok[j_idx] & (np.abs(gm.time[j_idx] - gm.time[i_idx] - span) < 0.6 * gm.interval + 1e-9)
    i_idx, j_idx = i_idx[good], j_idx[good]
    if i_idx.size < 10:
        return None
    d_chi = np.angle(np.exp(1j * (gm.course[j_idx] - gm.course[i_idx])))
    d_psi = np.interp(t_g[j_idx], t_s, psi) - np.interp(t_g[i_idx], t_s, psi)
    if np.count_nonzero(np.abs(d_chi) > 0.2) < 3 or float(d_psi @ d_psi) <= 0:
        return None
    k = float(d_psi @ d_chi) / float(d_psi @ d_psi)
    return 1.0 / k if k > 0 else None


def _tilt_ratio(w_rate: np.ndarray, f_si: np.ndarray, size: int, dt: float,
                moving: np.ndarray) -> tuple[float | None, float | None]:
    """The gyro rates against the rate at which the gravity direction turns in the sensor
    axes (``du/dt = -omega x u`` for the specific-force direction ``u`` while the
    accelerations are small): (file units per rad/s, correlation), from 0.5 s blocks in
    motion; (None, correlation or None) when the sensor hardly tilts."""
    fm, _ = _block_stats(f_si, size)
    wm, _ = _block_stats(w_rate, size)
    if fm.shape[0] < 8 or moving.size != fm.shape[0]:
        return None, None
    u = fm / np.maximum(np.linalg.norm(fm, axis=1), 1e-300)[:, None]
    du = (u[2:] - u[:-2]) / (2.0 * size * dt)
    pred = -np.cross(wm[1:-1], u[1:-1])
    sel = moving[1:-1] & moving[2:] & moving[:-2]
    if sel.sum() < 10:
        return None, None
    a, b = pred[sel].ravel(), du[sel].ravel()
    if float(a @ a) <= 0 or float(b @ b) <= 0:
        return None, None
    rho = float(a @ b / math.sqrt(float(a @ a) * float(b @ b)))
    # the gravity direction must turn by more than its noise: 1 deg/s at least
    if float(np.sqrt(np.mean(b * b))) < math.radians(1.0) or rho <= 0:
        return None, rho
    k = float(a @ b) / float(a @ a)               # rad/s per file unit
    return (1.0 / k if k > 0 else None), rho


# ============================================================================================
# gyro units


def decide_gyro_units(*, static_mean: np.ndarray | None, static_sd: float | None,
                      static_count: int, peak_motion: float | None,
                      turn_speed_raw: float | None, turn_rho: float | None,
                      gnss_ratio: float | None, tilt_ratio: float | None = None,
                      tilt_rho: float | None = None, down: np.ndarray | None = None,
                      latitude: float | None = None, increments: bool = False,
                      unit_hint: str | None = None,
                      turn_speed_range: tuple[float, float] = TURN_SPEED_RANGE) -> Finding:
    """Gyro units from the evidence of the module docstring.

    Parameters
    ----------
    static_mean : (3,) ndarray or None
        Mean angular rate at rest [file units per second].
    static_sd : float or None
        Per-sample standard deviation at rest (norm over the axes) [file units per second].
    static_count : int
        Samples at rest.
    peak_motion : float or None
        99.5th percentile of ``|omega - static_mean|`` in motion [file units / s].
    turn_speed_raw : float or None
        ``sum(a_lat omega_d) / sum(omega_d^2)`` over turns [m/s^2 per file unit].
    turn_rho : float or None
        Correlation of ``a_lat`` with ``omega_d`` over the turns.
    gnss_ratio : float or None
        IMU heading change over GNSS course change [file units per rad].
    tilt_ratio, tilt_rho : float or None
        Gyro rates over the rate at which the gravity direction turns in the sensor axes
        [file units per rad/s], and the correlation of the two.
    down : (3,) ndarray, optional
        Down direction in sensor axes (with ``latitude``: the vertical Earth-rate check).
    latitude : float, optional
        [rad], from a GNSS file.
    increments : bool
        Name the units of increments (rad, deg).
    unit_hint : str, optional
        A unit named in the header (a mild preference).
    turn_speed_range : (float, float)
        Plausible speeds in turns [m/s]: :data:`TURN_SPEED_RANGE`, or
        :data:`WALK_SPEED_RANGE` for a walker's log.

    Returns
    -------
    Finding
        Value ``"rad/s"``, ``"deg/s"`` or ``"deg/h"`` (increments: ``"rad"``, ``"deg"``).
    """
    scores = {u: 0.0 for u in GYRO_UNITS}
    ev = []
    if peak_motion is not None and peak_motion > 0:
        for u, f in GYRO_UNITS.items():
            scores[u] += 0.6 * _log_ratio_score(peak_motion * f, PEAK_RATE_RAD_S[0],
                                                PEAK_RATE_RAD_S[1])
        ev.append(f"peak rate in motion {peak_motion:.4g} (file units): "
                  f"{peak_motion:.3g} rad/s or {peak_motion * DEG:.3g} rad/s as deg/s")
    if turn_speed_raw is not None and turn_rho is not None and turn_rho > 0.4:
        for u, f in GYRO_UNITS.items():
            scores[u] += _range_score(turn_speed_raw / f, *turn_speed_range, per_decade2=10.0)
        ev.append(f"in turns a_lat / omega = {turn_speed_raw:.4g} m/s^2 per file unit "
                  f"(correlation {turn_rho:.2f}): speed {turn_speed_raw:.3g} m/s as rad/s, "
                  f"{turn_speed_raw / DEG:.3g} m/s as deg/s")
    elif turn_speed_raw is not None:
        ev.append("lateral acceleration and yaw rate are not correlated enough to use")
    gnss_scores = {u: 0.0 for u in GYRO_UNITS}
    if gnss_ratio is not None and gnss_ratio > 0:
        for u, f in GYRO_UNITS.items():
            gnss_scores[u] = 2.0 * _log_ratio_score(gnss_ratio * f, 1.0, 1.25)
            scores[u] += gnss_scores[u]
        ev.append(f"yaw rate / GNSS course rate = {gnss_ratio:.4g} (1 for rad/s, "
                  f"{1 / DEG:.4g} for deg/s)")
    if tilt_ratio is not None and tilt_rho is not None and tilt_rho >= 0.5:
        for u, f in GYRO_UNITS.items():
            scores[u] += _log_ratio_score(tilt_ratio * f, 1.0, 1.5)
        ev.append(f"gyro rate / rate at which the gravity direction turns in the sensor axes = "
                  f"{tilt_ratio:.4g} (correlation {tilt_rho:.2f}; 1 for rad/s, "
                  f"{1 / DEG:.4g} for deg/s)")
    motion = dict(scores)                 # what the motion says, before the rest periods
    if gnss_ratio is not None and gnss_ratio > 0:
        imu_only = {u: motion[u] - gnss_scores[u] for u in motion}
        i_best = max(imu_only, key=imu_only.get)
        g_best = max(gnss_scores, key=gnss_scores.get)
        i_gap = imu_only[i_best] - max(v for k, v in imu_only.items() if k != i_best)
        if i_best != g_best and i_gap >= 2.0:
            ev.append(f"the GNSS course says {g_best}, the IMU's own motion {i_best}: the "
                      "GNSS course, which measures the scale, decides")
            for u in scores:
                scores[u] -= imu_only[u]
            motion = dict(gnss_scores)
    if static_mean is not None and static_sd is not None and static_count > 0:
        m_raw = float(np.linalg.norm(static_mean))
        se_raw = static_sd / math.sqrt(max(static_count / 10.0, 1.0))
        parts = []
        for u, f in GYRO_UNITS.items():
            m, se = m_raw * f, se_raw * f
            r = m / earth.OMEGA_IE
            if se > 0.25 * earth.OMEGA_IE:
                parts.append(f"{u}: too noisy ({se / earth.OMEGA_IE:.2g} Earth rates of "
                             "uncertainty)")
                continue
            if r < 0.5 and se < 0.1 * earth.OMEGA_IE:
                scores[u] -= 3.0
                parts.append(f"{u}: {r:.2g} Earth rates, below the Earth rate (implausible)")
            elif 0.75 <= r <= 1.33:
                scores[u] += 1.5
                parts.append(f"{u}: {r:.3g} Earth rates (matches)")
                if down is not None and latitude is not None:
                    vert = float(static_mean @ down) * f
                    want = -earth.OMEGA_IE * math.sin(latitude)
                    if abs(vert - want) < 0.2 * earth.OMEGA_IE:
                        scores[u] += 1.0
                        parts.append(f"{u}: its vertical part matches -Omega sin(L)")
            elif m > 0.1:
                scores[u] -= 2.0
                parts.append(f"{u}: {m:.3g} rad/s at rest (an implausible bias)")
            else:
                parts.append(f"{u}: {r:.3g} Earth rates (the bias dominates)")
        ev.append(f"static mean {m_raw:.4g} (file units) against the Earth rate "
                  f"{earth.OMEGA_IE:.4g} rad/s = {earth.OMEGA_IE / DEG:.4g} deg/s: "
                  + "; ".join(parts))
    static = {u: scores[u] - motion[u] for u in scores}
    if static_sd is not None and static_sd > 0:
        for u, f in GYRO_UNITS.items():
            scores[u] += 0.5 * _range_score(static_sd * f, *GYRO_NOISE_RANGE, per_decade2=4.0)
        ev.append(f"noise at rest {static_sd:.3g} (file units)")
    # the rest periods compare a bias-laden mean with the Earth rate; the motion measures the
    # scale itself: when they disagree, the motion decides and the report says so
    m_best = max(motion, key=motion.get)
    s_best = max(static, key=static.get)
    m_gap = motion[m_best] - max(v for k, v in motion.items() if k != m_best)
    s_gap = static[s_best] - max(v for k, v in static.items() if k != s_best)
    if m_best != s_best and m_gap >= 2.0 and s_gap > 0.0:
        for u in scores:
            scores[u] -= static[u]
        ev.append(f"the motion says {m_best}, the rest periods {s_best} (a gyro bias that "
                  "happens to be near the Earth rate in the other unit): the motion decides")
    if unit_hint in scores:
        scores[unit_hint] += 1.0
        ev.append(f"the header names {unit_hint}")
    if not ev:
        return Finding(None, 0.0, "no rest period and no motion: nothing to decide the gyro "
                       "units from")
    if all(abs(v) < 1e-9 for v in scores.values()):
        return Finding(None, 1.0 / len(scores), "; ".join(ev) + "; none of it separates the "
                       "units (a static log whose gyro bias or noise hides the Earth rate)")
    f = _decide(scores, "; ".join(ev))
    value = f.value
    if value is not None and increments:
        value = INCREMENT_GYRO_UNITS[value]
    ev2 = f.evidence
    if f.value is not None and f.confidence < DECIDED_CONFIDENCE:
        ev2 += "; not decided: a log with turns (or --gnss, or a longer rest with a better " \
               "gyro) would decide"
    return Finding(value, f.confidence, ev2, f.alternatives)


# ============================================================================================
# magnetometer units


#: Magnetometer units and their factor to tesla.
MAG_UNITS = {"uT": 1e-6, "nT": 1e-9, "gauss": 1e-4, "mG": 1e-7, "T": 1.0}
#: Range of the geomagnetic field intensity at the Earth's surface [T].
MAG_FIELD_RANGE_T = (22e-6, 67e-6)


def decide_mag_units(level: float) -> Finding:
    """Magnetometer units from the field magnitude (22-67 uT anywhere on Earth).

    Parameters
    ----------
    level : float
        Median norm of the magnetometer triad [file units].
    """
    scores = {u: _range_score(level * f, *MAG_FIELD_RANGE_T, per_decade2=40.0)
              for u, f in MAG_UNITS.items()}
    return _decide(scores, f"field magnitude {level:.4g} (file units); the Earth's field is "
                   f"22-67 uT ({level * 1e-6 / 1e-6:.4g} uT if uT, {level * 1e-4 / 1e-6:.4g} uT "
                   "if gauss)", none_text="no unit puts it in the Earth's range (a "
                   "disturbed or uncalibrated magnetometer?)")


# ============================================================================================
# axes


#: Ridge weight (a fraction of the mean variance) of the lateral-axis regression.
RIDGE = 0.05
_LETTERS = {(0, 1): "F", (0, -1): "B", (1, 1): "R", (1, -1): "L", (2, 1): "D", (2, -1): "U"}


def _rotations() -> list[np.ndarray]:
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            P = np.zeros((3, 3))
            for i, (j, s) in enumerate(zip(perm, signs)):
                P[i, j] = s
            if np.linalg.det(P) > 0:
                out.append(P)
    return out


_SIGNED_PERMUTATIONS = _rotations()


def axes_name(C_s_b: np.ndarray) -> tuple[str, np.ndarray, float]:
    """Nearest named axis convention of a sensor-to-body matrix.

    Returns
    -------
    name : str
        Three letters: where the sensor x, y, z axes point (``"FLU"``).
    P : (3, 3) ndarray
        Its signed-permutation matrix.
    angle_deg : float
        Rotation angle between ``C_s_b`` and ``P`` [deg].
    """
    best, best_tr = None, -np.inf
    for P in _SIGNED_PERMUTATIONS:
        tr = float(np.trace(P.T @ C_s_b))
        if tr > best_tr:
            best, best_tr = P, tr
    assert best is not None
    letters = ""
    for j in range(3):
        i = int(np.argmax(np.abs(best[:, j])))
        letters += _LETTERS[(i, int(np.sign(best[i, j])))]
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (best_tr - 1.0) / 2.0))))
    return letters, best, angle


def _axis_text(v: np.ndarray) -> str:
    i = int(np.argmax(np.abs(v)))
    return ("+" if v[i] > 0 else "-") + "xyz"[i]


def decide_axes(*, f_static: np.ndarray | None, static_source: str, t_blocks: np.ndarray,
                f_blocks: np.ndarray, w_blocks: np.ndarray, moving: np.ndarray,
                departure: tuple[int, int] | None, gnss_fr: tuple | None = None,
                walker: bool = False) -> dict:
    """Down axis, forward axis and the sensor-to-body matrix (module docstring).

    Parameters
    ----------
    f_static : (3,) ndarray or None
        Mean specific force at rest, sensor axes [m/s^2].
    static_source : str
        Where the rest samples come from, for the evidence.
    t_blocks : (k,) ndarray
        Block times [s].
    f_blocks : (k, 3) ndarray
        Block means of the specific force [m/s^2], sensor axes.
    w_blocks : (k, 3) ndarray
        Block means of the angular rate, sensor axes (any units; bias removed).
    moving : (k,) bool ndarray
        Blocks in motion.
    departure : (int, int) or None
        Block range of the first seconds after the first rest period.
    gnss_fr : tuple, optional
        ``(F, R, quality_text, r2)`` from the GNSS regression (sensor axes).
    walker : bool
        The log is a walker's (:func:`insproc.sensors.clock.gait_fraction`): the departure
        does not test the forward sign (the trunk leans as it walks off).

    Returns
    -------
    dict
        ``down``, ``forward``, ``axes`` Findings; ``C_s_b`` (3, 3); ``euler_deg`` (3,)
        mounting angles (``C_s_b = euler_to_dcm(radians(euler_deg)).T``); ``right``;
        ``turn`` dict (``speed_raw``, ``rho``) for the gyro units.
    """
    from insproc.attitude import dcm_to_euler, orthonormalize

    out: dict = {"turn": {"speed_raw": None, "rho": None}}
    if f_static is None or not np.all(np.isfinite(f_static)) or np.linalg.norm(f_static) == 0:
        f = Finding(None, 0.0, "no rest period to measure gravity in")
        out.update(down=f, forward=f, axes=f, C_s_b=None, euler_deg=None, right=None)
        return out
    d = -f_static / np.linalg.norm(f_static)
    ax = _axis_text(d)
    tilt = math.degrees(math.acos(min(1.0, float(np.max(np.abs(d))))))
    d_conf = 0.99 if tilt < 30 else 0.7
    word = {"+z": "z down", "-z": "z up (upside down against FRD)", "+x": "x down",
            "-x": "x up", "+y": "y down", "-y": "y up"}[ax]
    out["down"] = Finding(ax, d_conf, (
        f"specific force at rest {np.round(f_static, 4).tolist()} m/s^2 ({static_source}) "
        f"points up: sensor {word}, tilted {tilt:.2f} deg from the axis"))

    fh = f_blocks - np.outer(f_blocks @ d, d)
    r = w_blocks @ d
    ev = []
    F = R = None
    conf = 0.0
    mv = moving & np.all(np.isfinite(fh), axis=1) & np.isfinite(r)
    if mv.sum() >= 5:
        rm = np.abs(r[mv])
        thr = max(0.1 * np.percentile(rm, 99), 1e-300)
        turning = mv & (np.abs(r) > thr)
        if turning.sum() >= 5:
            # the horizontal direction that best predicts the yaw rate: a ridge regression
            # of the yaw rate on the horizontal specific force, so that longitudinal
            # accelerations that come with the turns weigh less than in the plain
            # covariance, while a component that is only noise is not amplified
            e1 = np.cross(d, np.eye(3)[int(np.argmin(np.abs(d)))])
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(d, e1)
            X = np.column_stack([fh[turning] @ e1, fh[turning] @ e2])
            X = X - X.mean(axis=0)
            y = r[turning] - r[turning].mean()
            S = X.T @ X
            beta = np.linalg.solve(S + RIDGE * 0.5 * np.trace(S) * np.eye(2), X.T @ y)
            c = beta[0] * e1 + beta[1] * e2
            if np.linalg.norm(c) > 0:
                Rdir = c / np.linalg.norm(c)
                lat = fh[turning] @ Rdir
                rho = float(np.corrcoef(r[turning], lat)[0, 1]) if turning.sum() > 2 else 0.0
                speed_raw = float((lat @ r[turning]) / (r[turning] @ r[turning]))
                out["turn"] = {"speed_raw": speed_raw, "rho": rho}
                if rho > 0.3:
                    R = Rdir
                    F = np.cross(R, d)
                    conf = float(np.clip((rho - 0.2) / 0.4, 0.0, 1.0)) * 0.95
                    ev.append(f"in {int(turning.sum())} turning blocks the lateral specific "
                              f"force follows the yaw rate (correlation {rho:.2f}): right is "
                              f"{_axis_text(R)}, forward = right x down = {_axis_text(F)}")
        if F is None:
            cov = np.cov(fh[mv].T)
            _, vec = np.linalg.eigh(cov)
            F = vec[:, -1] - (vec[:, -1] @ d) * d
            F /= np.linalg.norm(F)
            conf = 0.5
            ev.append(f"no usable turns: forward taken along the largest horizontal "
                      f"acceleration ({_axis_text(F)}); its sign from the departure only")
        if departure is not None and walker and R is not None:
            ev.append("a walker (most of the vertical force at step frequencies): the "
                      "trunk's lean when walking off makes the departure no test of the sign")
        elif departure is not None:
            a0, a1 = departure
            dep = float(np.mean(fh[a0:a1] @ F)) if a1 > a0 else 0.0
            if abs(dep) > 0.05:
                if dep > 0:
                    ev.append(f"the first departure accelerates forward ({dep:.2f} m/s^2)")
                    conf = min(0.99, conf + 0.3 * (1 - conf)) if R is not None else 0.8
                else:
                    if R is None:
                        F = -F
                        ev.append(f"the first departure accelerates along {_axis_text(F)} "
                                  f"({-dep:.2f} m/s^2): forward")
                        conf = 0.8
                    else:
                        ev.append(f"but the first departure accelerates backwards "
                                  f"({dep:.2f} m/s^2): reversing out, or the gyro axes do "
                                  "not match the accelerometer axes")
                        conf *= 0.6
    if gnss_fr is not None:
        Fg, _, qtext, r2 = gnss_fr
        Fg = Fg - (Fg @ d) * d
        if np.linalg.norm(Fg) > 0 and r2 > 0.3:
            Fg /= np.linalg.norm(Fg)
            agree = F is not None and float(Fg @ F) > 0.9
            ev.append(f"GNSS: {qtext}; forward {_axis_text(Fg)}"
                      + (" (agrees)" if agree else ""))
            if F is not None and float(Fg @ F) < 0.5:
                ev.append("the IMU-only estimate disagrees: the GNSS one is used")
            F = Fg
            conf = max(conf, 0.97 if agree else 0.9) * min(1.0, r2 / 0.5)
            R = np.cross(d, F)
    if F is None:
        f = Finding(None, 0.0, "no motion: the forward axis cannot be found from a static log "
                    "(give a log with driving, or --gnss)")
        # a guess that keeps the measured down axis: forward along the first other sensor axis
        k = int(np.argmax(np.abs(d)))
        e = np.zeros(3)
        e[0 if k != 0 else 1] = 1.0
        Cg = np.vstack([e, np.cross(np.sign(d[k]) * np.eye(3)[k], e), np.sign(d[k]) * np.eye(3)[k]])
        name, _, _ = axes_name(Cg)
        out.update(forward=f, axes=Finding(name, 0.3, out["down"].evidence + "; " + f.evidence
                                           + f"; {name} is a guess that keeps the down axis"),
                   C_s_b=None, euler_deg=None, right=None)
        return out
    F = F - (F @ d) * d
    F /= np.linalg.norm(F)
    R = np.cross(d, F)
    C = orthonormalize(np.vstack([F, R, d]))
    name, P, angle = axes_name(C)
    euler = np.degrees(dcm_to_euler(C.T))
    out["forward"] = Finding(_axis_text(F), conf, "; ".join(ev))
    ax_conf = min(d_conf, conf)
    txt = (f"down {ax}, forward {_axis_text(F)}: sensor x, y, z point {name[0]}, {name[1]}, "
           f"{name[2]} ({name}); the mounting is {angle:.1f} deg from {name} "
           f"(euler_deg {np.round(euler, 2).tolist()})")
    if angle > 20:
        txt += ("; that is far from a named convention: either the sensor is turned on its "
                "mount (then give axes: {matrix: " + str(np.round(C, 4).tolist()) + "}) or "
                "the motion was too poor to measure the forward direction well")
        out["axes"] = Finding(name, ax_conf * 0.7, txt)
    else:
        out["axes"] = Finding(name, ax_conf, txt)
    out.update(C_s_b=C, euler_deg=euler, right=R, name_matrix=P, name_angle=angle)
    return out


# ============================================================================================
# the whole inspection


@dataclass(frozen=True)
class Inspection:
    """Everything found in one log.

    Attributes
    ----------
    findings : dict of str -> Finding
        ``roles``, ``time_unit``, ``sample_rate``, ``jitter``, ``time_base``, ``kind``,
        ``accel_units``, ``gyro_units``, ``down``, ``forward``, ``axes``, ``stationary``,
        and with GNSS ``gnss_time_offset``, ``gps_utc``.
    roles : Roles or None
        Table columns (None for arrays given by role, e.g. from an MCAP).
    kind : str
        ``"rate"`` or ``"increment"`` (the best guess when undecided).
    units : dict
        Unit group -> unit for the column map (``time``, ``gyro``/``dtheta``,
        ``accel``/``dvel``).
    time_scale, time_offset : float
        ``t = time_offset + time_scale * to_si(raw, units["time"])`` [s].
    axes : str or dict
        The ``axes`` value of the column map (``"FLU"`` or ``{"matrix": ...}``).
    C_s_b : (3, 3) ndarray or None
        Measured sensor-to-body matrix.
    euler_deg : (3,) ndarray or None
        Measured mounting angles.
    stationary : list of (float, float)
        Rest periods [s] in the output time (after scale and offset).
    """

    findings: dict
    roles: Roles | None
    kind: str
    units: dict
    time_scale: float
    time_offset: float
    axes: Any
    C_s_b: np.ndarray | None
    euler_deg: np.ndarray | None
    stationary: list

    mag_units: str | None = None

    def undecided(self) -> list[str]:
        return [k for k, f in self.findings.items() if not f.decided]

    def to_dict(self) -> dict:
        return {
            "findings": {k: f.to_dict() for k, f in self.findings.items()},
            "undecided": self.undecided(),
            "kind": self.kind, "units": dict(self.units),
            "time_scale": self.time_scale, "time_offset": self.time_offset,
            "axes": _jsonable(self.axes),
            "C_s_b": None if self.C_s_b is None else np.round(self.C_s_b, 6).tolist(),
            "euler_deg": None if self.euler_deg is None else
            np.round(self.euler_deg, 3).tolist(),
            "stationary_periods": [[round(a, 3), round(b, 3)] for a, b in self.stationary],
            "mag_units": self.mag_units,
        }


def _clean_rows(time_raw, gyro_raw, accel_raw):
    t = np.asarray(time_raw, float)
    w = np.asarray(gyro_raw, float)
    f = np.asarray(accel_raw, float)
    ok = np.isfinite(t) & np.all(np.isfinite(w), axis=1) & np.all(np.isfinite(f), axis=1)
    t, w, f = t[ok], w[ok], f[ok]
    # keep the strictly increasing samples (a repeated or backward stamp is dropped)
    keep = np.ones(t.size, bool)
    if t.size:
        run_max = np.maximum.accumulate(t)
        keep[1:] = t[1:] > run_max[:-1]
    return t[keep], w[keep], f[keep], int((~ok).sum()), int((~keep).sum())


def inspect_imu(time_raw, gyro_raw, accel_raw, *, rate_hz: float | None = None,
                gnss: GnssMotion | None = None, gnss_time_base: Finding | None = None,
                gnss_check: GnssMotion | None = None, hints: dict | None = None, reference_unix_s: float | None = None,
                roles: Roles | None = None, convention: dict | None = None) -> Inspection:
    """Inspect IMU samples of unknown units, kind, clock and axes.

    Parameters
    ----------
    time_raw : (n,) array_like
        Time column in file units.
    gyro_raw, accel_raw : (n, 3) array_like
        Angular and linear triads in file units and sensor axes (rates or increments).
    rate_hz : float, optional
        The sample rate, when known [Hz].
    gnss : GnssMotion, optional
        Motion from a GNSS file of the same drive (:func:`gnss_motion`).
    gnss_time_base : Finding, optional
        The time base of the GNSS file (:func:`time_base`), for the GPS-UTC offset.
    gnss_check : GnssMotion, optional
        The same GNSS motion from the positions alone (when ``gnss`` uses the file's
        velocities): a cross-check of the time offset.
    hints : dict, optional
        From header names: ``time_unit``, ``kind``, ``accel_unit``.
    reference_unix_s : float, optional
        "Now" for the time-base plausibility [Unix s].
    roles : Roles, optional
        Kept in the result.
    convention : dict, optional
        What the message type defines (:data:`ROS_IMU_CONVENTION`): those findings are
        facts (confidence 1, the convention as the reason) and the data only cross-check them.

    Returns
    -------
    Inspection

    Raises
    ------
    DataError
        Fewer than :data:`MIN_SAMPLES` usable samples.
    """
    hints = dict(hints or {})
    t_raw, w_raw, f_raw, n_bad, n_order = _clean_rows(time_raw, gyro_raw, accel_raw)
    if t_raw.size < MIN_SAMPLES:
        raise DataError(f"{t_raw.size} usable samples: too short to inspect (at least "
                        f"{MIN_SAMPLES} are needed)")
    findings: dict[str, Finding] = {}
    if roles is not None:
        findings["roles"] = roles.finding
    samp = sampling(t_raw)
    gravity = G0
    if gnss is not None:
        gravity = float(earth.gravity_ned(gnss.latitude, gnss.height)[2])

    # 1. clock, kind and accelerometer units
    size0 = _roles_block(t_raw.size)
    norm0, _ = _static_norm(f_raw, w_raw, size0)
    tk = decide_time_and_accel(samp, norm0, rate_hz=rate_hz, gravity=gravity,
                               time_unit_hint=hints.get("time_unit"),
                               kind_hint=hints.get("kind"),
                               accel_unit_hint=hints.get("accel_unit"))
    tu = tk["time_unit"].value or {"unit": "s", "scale": 1.0}
    unit, scale = tu["unit"], tu["scale"]
    t_s = t_raw * TIME_UNITS[unit] * scale
    dt = samp.spacing * TIME_UNITS[unit] * scale
    rate = 1.0 / dt
    size = max(5, round(0.5 * rate))
    if t_raw.size < 4 * size:
        size = max(2, t_raw.size // 8)
    findings["time_unit"] = tk["time_unit"]
    findings["sample_rate"] = tk["sample_rate"]
    jit_ev = (f"interval {dt * 1e3:.4g} ms, standard deviation {samp.jitter * dt * 1e3:.3g} "
              f"ms ({100 * samp.jitter:.3g} %)")
    if samp.histogram:
        jit_ev += "; most frequent steps: " + ", ".join(
            f"{k:g} ({100 * v:.0f} %)" for k, v in samp.histogram.items())
    jit_ev += f"; {samp.gaps} gaps > 1.5 intervals"
    if n_order or samp.duplicates or samp.backwards:
        jit_ev += f"; {n_order} repeated or backward stamps left out"
    if n_bad:
        jit_ev += f"; {n_bad} rows with missing values left out"
    findings["jitter"] = Finding(samp.jitter * dt, findings["time_unit"].confidence, jit_ev)
    findings["kind"] = tk["kind"]
    findings["accel_units"] = tk["accel_units"]
    kind = tk["kind"].value or "rate"
    a_unit = tk["accel_units"].value or "m/s^2"
    a_factor = {"m/s^2": 1.0, "g": G0, "mg": G0 * 1e-3, "m/s": 1.0}[a_unit]

    # rates in file units per second (increments divided by the interval)
    per = 1.0 / dt if kind == "increment" else 1.0
    w_rate = w_raw * per
    f_si = f_raw * a_factor * per

    # 2. rest periods
    static = stationary_blocks(f_si, w_rate, size)
    kb = static.size
    b_start = t_s[np.arange(kb) * size]
    b_end = t_s[np.minimum(np.arange(kb) * size + size - 1, t_s.size - 1)]
    periods = stationary_periods(static, b_start, b_end)
    fm, _ = _block_stats(f_si, size)
    wm, ws_ = _block_stats(w_rate, size)
    first_run = None
    if periods:
        a, b = periods[0]
        first_run = (b_start >= a) & (b_end <= b) & static
    if first_run is not None and first_run.sum() >= 4:
        sel = first_run
        source = f"first rest period, {periods[0][0]:.3f} .. {periods[0][1]:.3f} s"
    elif static.any():
        sel = static
        source = f"{int(static.sum())} rest blocks"
    else:
        sel = None
        source = "no rest"
    f_static = fm[sel].mean(axis=0) if sel is not None else None
    w_static = wm[static].mean(axis=0) if static.any() else None
    w_sd = float(np.median(np.sqrt(np.sum(ws_[static] ** 2, axis=1)))) if static.any() else None
    # per-sample noise of one axis, for the Earth-rate test (the norm over three axes / sqrt 3)
    w_sd_axis = w_sd / math.sqrt(3.0) if w_sd is not None else None

    # 3. axes
    moving = ~static
    departure = None
    if periods:
        end0 = periods[0][1]
        k0 = int(np.searchsorted(b_start, end0))
        departure = (k0, min(kb, k0 + max(2, round(4.0 / (size * dt)))))
    wb = wm - (w_static if w_static is not None else 0.0)
    walker = False
    if f_static is not None:
        from insproc.sensors.clock import GAIT_FRACTION, gait_fraction

        d0 = -f_static / max(float(np.linalg.norm(f_static)), 1e-300)
        walker = gait_fraction(t_s, f_si @ d0) >= GAIT_FRACTION
    gnss_fr = None
    offset_info = None
    d_guess = None if f_static is None else -f_static / max(np.linalg.norm(f_static), 1e-300)
    if gnss is not None and d_guess is not None:
        yaw_all = (w_rate - (w_static if w_static is not None else 0.0)) @ d_guess
        fh_all = f_si - np.outer(f_si @ d_guess, d_guess)
        fh_norm = np.linalg.norm(fh_all, axis=1)
        offset_info = gnss_time_offset(t_s, yaw_all, fh_norm, gnss,
                                       f_vertical=f_si @ d_guess)["estimate"]
        if offset_info.offset is not None and offset_info.confidence >= 0.5:
            delta = offset_info.offset
            # regression of the horizontal specific force on the GNSS accelerations
            t_g = gnss.time - delta
            ok = (t_g > t_s[0] + 1) & (t_g < t_s[-1] - 1) & (gnss.speed > 0.5)
            if ok.sum() >= 10:
                half = 0.5 * gnss.interval
                idx0 = np.searchsorted(t_s, t_g[ok] - half)
                idx1 = np.searchsorted(t_s, t_g[ok] + half)
                c = np.concatenate([[np.zeros(3)], np.cumsum(fh_all, axis=0)])
                cnt = np.maximum(idx1 - idx0, 1)
                fh_g = (c[idx1] - c[idx0]) / cnt[:, None]
                X = np.column_stack([gnss.a_along[ok], gnss.a_centripetal[ok],
                                     np.ones(ok.sum())])
                B, *_ = np.linalg.lstsq(X, fh_g, rcond=None)
                pred = X @ B
                ss = float(np.sum((fh_g - fh_g.mean(axis=0)) ** 2))
                r2 = 1.0 - float(np.sum((fh_g - pred) ** 2)) / ss if ss > 0 else 0.0
                text = (f"the horizontal specific force follows the GNSS along-track and "
                        f"centripetal accelerations (R^2 {r2:.2f}, gains "
                        f"{np.linalg.norm(B[0]):.2f} and {np.linalg.norm(B[1]):.2f})")
                gnss_fr = (B[0], B[1], text, r2)
    ax = decide_axes(f_static=f_static, static_source=source, t_blocks=b_start, f_blocks=fm,
                     w_blocks=wb, moving=moving, departure=departure, gnss_fr=gnss_fr,
                     walker=walker)
    findings["down"] = ax["down"]
    findings["forward"] = ax["forward"]
    findings["axes"] = ax["axes"]

    # 4. gyro units
    peak = None
    if moving.sum() >= 3 and w_static is not None:
        dev = np.linalg.norm(w_rate - w_static, axis=1)
        mv_samples = np.repeat(moving, size)
        mv_samples = np.concatenate([mv_samples, np.zeros(t_s.size - mv_samples.size, bool)])
        if mv_samples.any():
            peak = float(np.percentile(dev[mv_samples], 99.5))
            if w_sd is not None and peak < 5 * w_sd:
                peak = None
    gnss_ratio = None
    if gnss is not None and offset_info is not None and offset_info.offset is not None \
            and offset_info.confidence >= 0.5 and d_guess is not None:
        yaw = (w_rate - (w_static if w_static is not None else 0.0)) @ d_guess
        gnss_ratio = _course_ratio(t_s, yaw, gnss, offset_info.offset,
                                   offset_info.min_speed or 3.0)
    # a walker's step accelerations (a quarter of g at 2 Hz) turn the specific force far
    # faster than the trunk tilts: the gravity direction is no test of a walker's gyro scale
    tilt = (None, None) if walker else \
        _tilt_ratio(w_rate - (w_static if w_static is not None else 0.0), f_si, size, dt,
                    moving)
    findings["gyro_units"] = decide_gyro_units(
        static_mean=w_static, static_sd=w_sd_axis, static_count=int(static.sum()) * size,
        peak_motion=peak, turn_speed_raw=ax["turn"]["speed_raw"], turn_rho=ax["turn"]["rho"],
        gnss_ratio=gnss_ratio, tilt_ratio=tilt[0], tilt_rho=tilt[1], down=d_guess,
        latitude=gnss.latitude if gnss is not None else None,
        increments=kind == "increment", unit_hint=hints.get("gyro_unit"),
        turn_speed_range=WALK_SPEED_RANGE if walker else TURN_SPEED_RANGE)

    # 5. time base and GNSS offset
    tb = time_base(float(t_s[0]), float(t_s[-1]), samp.integer and unit != "s", unit,
                   reference_unix_s)
    findings["time_base"] = tb
    offset = 0.0
    t_scale = scale
    if offset_info is not None:
        if offset_info.offset is None:
            findings["gnss_time_offset"] = Finding(
                None, 0.0, "the IMU and GNSS logs share no motion to correlate"
                + (f" ({offset_info.note})" if offset_info.note else ""))
        else:
            oi = offset_info
            conf = oi.confidence
            ev = ("the IMU yaw rate matches the GNSS course rate"
                  + (" (and the horizontal specific force the track acceleration)"
                     if len(oi.weights) > 1 and oi.weights[1] > 0 else "")
                  + f", from the GNSS {oi.source}, with a positive correlation {oi.correlation:.2f} "
                  f"(next best {oi.second:.2f} more than {oi.exclusion:.3g} s away; "
                  f"{oi.z:.1f} sd above the correlations at other shifts; GNSS epochs at "
                  f"{oi.min_speed:.2g} m/s or more) at t_gnss = t_imu + {oi.offset:.4f} s "
                  f"(+- {oi.sigma:.3f} s")
            ev += ", heading against course)" if oi.method.startswith("heading") else ")"
            for src, o_off, o_sig, o_conf in oi.others:
                if o_conf >= DECIDED_CONFIDENCE:
                    diff = o_off - oi.offset
                    ev += f"; from the GNSS {src} {o_off:.4f} +- {o_sig:.3f} s"
                    if abs(diff) > 3.0 * math.hypot(o_sig, oi.sigma):
                        ev += (f": {diff:+.3f} s from it (a receiver's velocities may lag, or "
                               "lead, its positions)")
            offset_info = {"offset": oi.offset, "sigma": oi.sigma, "windows": list(oi.windows)}
            if oi.drift is not None:
                offset_info.update(drift=oi.drift, drift_sigma=oi.drift_sigma,
                                   offset0=oi.offset0)
            value: dict = {"offset": offset_info["offset"], "scale": 1.0}
            gu, nominal = _gps_utc_finding(tb, gnss_time_base, float(t_s[0]),
                                           offset_info["offset"], conf, offset_info["sigma"])
            if "drift" in offset_info:
                drift = offset_info["drift"]
                value = {"offset": offset_info["offset0"], "scale": 1.0 + drift}
                ev += (f"; the IMU clock drifts {drift * 1e6:.1f} +- "
                       f"{offset_info['drift_sigma'] * 1e6:.1f} ppm against GNSS time "
                       f"(offsets in windows: "
                       + ", ".join(f"{w[1]:.3f}" for w in offset_info["windows"]) + ")")
            else:
                if offset_info.get("windows"):
                    ev += "; no significant drift between windows (" + ", ".join(
                        f"{w[1]:.3f}" for w in offset_info["windows"]) + ")"
                tol = max(3.0 * offset_info["sigma"], SNAP_TOLERANCE_S)
                if nominal is not None and abs(offset_info["offset"] - nominal) <= tol:
                    value = {"offset": nominal, "scale": 1.0}
                    ev += (f"; not significant against the {nominal:.3f} s that the time bases "
                           f"imply (within {tol:.3f} s, three sigma): that exact value is used")
                    base_conf = [f.confidence for f in (tb, gnss_time_base) if f is not None]
                    conf = max(conf, min(base_conf)) if base_conf else conf
                else:
                    # an estimate is proposed as decided only when it is also precise
                    p_ok = _precision(offset_info["sigma"])
                    if p_ok < 0.995:
                        ev += (f"; confidence {conf:.2f} of the peak times {p_ok:.2f}, the "
                               f"chance that {offset_info['sigma']:.3f} s of sigma keep the "
                               f"error below {OFFSET_TOLERANCE_S:g} s")
                    conf = conf * p_ok
            findings["gnss_time_offset"] = Finding(value, conf, ev)
            if conf >= DECIDED_CONFIDENCE:
                offset = value["offset"]
                t_scale = scale * value["scale"]
            if conf < DECIDED_CONFIDENCE:
                pass
            elif gu.value is not None or tb.value in ("unix", "gps"):
                findings["gps_utc"] = gu
            else:
                findings["gnss_time_offset"] = Finding(
                    value, conf, ev + "; " + gu.evidence.rsplit("; ", 1)[-1])
            if (conf >= DECIDED_CONFIDENCE and value["offset"] == 0.0 and value["scale"] == 1.0
                    and gnss_time_base is not None
                    and gnss_time_base.value == "gps_week_seconds"
                    and tb.value in ("gps_week_seconds", "arbitrary")):
                findings["time_base"] = Finding(
                    "gps_week_seconds", 0.95, tb.evidence + "; the GNSS file, in GPS seconds of "
                    "week, runs on the same clock: GPS seconds of week", tb.alternatives)

    # 6. rest periods in the output time (with GNSS: those where the antenna stands still)
    periods_out = [(offset + a * (t_scale / scale), offset + b * (t_scale / scale))
                   for a, b in periods]
    dropped = 0
    synced = offset_info is not None and "gnss_time_offset" in findings and \
        findings["gnss_time_offset"].decided
    # the GNSS speed at rest is its noise: about its lowest tenth over the log, unless the
    # log hardly stops (a walk): then a rest is well below the log's median speed
    v_thr = 0.5 if gnss is None else \
        max(0.5, min(3.0 * float(np.percentile(gnss.speed, 10)),
                     0.6 * float(np.median(gnss.speed))))
    if synced and gnss is not None:
        kept = []
        for a, b in periods_out:
            inside = (gnss.time >= a) & (gnss.time <= b)
            if inside.any() and float(np.percentile(gnss.speed[inside], 25)) > v_thr:
                dropped += 1
                continue
            kept.append((a, b))
        periods_out = kept
    if periods_out:
        txt = (f"{len(periods_out)} rest periods of at least 2 s (scale-free test on 0.5 s "
               f"blocks): " + ", ".join(f"{a:.2f}..{b:.2f}" for a, b in periods_out[:8])
               + (" ..." if len(periods_out) > 8 else "") + " s")
        if synced:
            txt += (f"; {dropped} quiet periods left out where the GNSS speed is above "
                    f"{v_thr:.2g} m/s three quarters of the time (moving)" if dropped else
                    "; the GNSS speed agrees")
        else:
            txt += "; constant velocity in a straight line looks the same to an IMU"
        findings["stationary"] = Finding(periods_out, 0.9, txt)
    else:
        findings["stationary"] = Finding([], 0.5, "no rest period of 2 s or more found")

    units = {"time": unit}
    gf = findings["gyro_units"]
    # undecided: the most probable unit, never a default the evidence did not choose (the
    # snippet marks it UNDECIDED, or leaves it to the user when nothing is probable)
    g_unit = gf.value if gf.value is not None else next(iter(gf.alternatives), None)
    if g_unit is not None and gf.value is None and kind == "increment":
        g_unit = INCREMENT_GYRO_UNITS.get(g_unit, g_unit)
    if kind == "increment":
        if g_unit is not None:
            units["dtheta"] = g_unit
        units["dvel"] = "m/s"
    else:
        if g_unit is not None:
            units["gyro"] = g_unit
        units["accel"] = a_unit
    axes_value = ax["axes"].value if ax["axes"].value is not None else "FRD"
    if convention is not None:
        findings, units, kind, axes_value = _apply_convention(convention, findings, units,
                                                              kind, axes_value, float(t_s[0]))
    return Inspection(findings, roles, kind, units, float(t_scale), float(offset), axes_value,
                      ax.get("C_s_b"), ax.get("euler_deg"), periods_out)


#: What a sensor_msgs/Imu message is by definition (REP-103, REP-145): rates in rad/s,
#: specific force in m/s^2, header stamps in Unix time, the message frame x forward, y left,
#: z up (the reader turns it into FRD, or takes the log's transform base_link -> frame).
ROS_IMU_CONVENTION = {"reason": "sensor_msgs/Imu convention (REP-103, REP-145)",
                      "kind": "rate", "gyro": "rad/s", "accel": "m/s^2", "time_unit": "s",
                      "time_base": "unix", "axes": "FLU"}


def _apply_convention(conv: dict, findings: dict, units: dict, kind: str, axes_value,
                      t0_s: float):
    """The findings a message convention fixes, each with what the data said beside it."""
    why = conv.get("reason", "the message convention")
    out = dict(findings)

    def fact(name: str, value, text: str) -> None:
        seen = findings.get(name)
        ev = f"{why}: {text}"
        if seen is not None:
            agree = seen.value == value or (isinstance(seen.value, dict)
                                            and seen.value.get("unit") == value)
            ev += (f"; the data agree ({seen.value}, confidence {seen.confidence:.2f})" if agree
                   else f"; the data alone said {seen.value} (confidence "
                        f"{seen.confidence:.2f}): {seen.evidence}")
        out[name] = Finding(value, 1.0, ev)

    if "kind" in conv:
        fact("kind", conv["kind"], "angular rates and linear accelerations")
        kind = conv["kind"]
    if "gyro" in conv:
        fact("gyro_units", conv["gyro"], "angular_velocity in rad/s")
        units = {**units, "gyro": conv["gyro"]}
        units.pop("dtheta", None)
    if "accel" in conv:
        fact("accel_units", conv["accel"], "linear_acceleration in m/s^2")
        units = {**units, "accel": conv["accel"]}
        units.pop("dvel", None)
    if "time_unit" in conv:
        seen = findings.get("time_unit")
        out["time_unit"] = Finding({"unit": conv["time_unit"], "scale": 1.0}, 1.0,
                                   f"{why}: header stamps in seconds and nanoseconds"
                                   + (f"; the data: {seen.evidence}" if seen else ""))
    if "time_base" in conv:
        if t0_s >= 946684800.0:                    # 2000-01-01: a wall clock
            fact("time_base", conv["time_base"], f"header stamps in Unix time (UTC), from "
                 f"{_unix_date(t0_s)}")
        else:
            fact("time_base", "relative", f"header stamps in Unix time, but these start at "
                 f"{t0_s:.3f} s: a simulated clock (ROS use_sim_time)")
    if "axes" in conv:
        fact("axes", conv["axes"], "the message frame is x forward, y left, z up (FLU); the "
             "reader turns it into the body frame FRD, or takes the log's transform from "
             "base_link to it when the log has one")
        axes_value = conv["axes"]
        for name in ("down", "forward"):
            f = findings.get(name)
            if f is not None and not f.decided:
                out[name] = Finding(f.value, 1.0, f"{why} fixes the axes; the data alone: "
                                    + f.evidence, f.alternatives)
    return out, units, kind, axes_value


def _gps_utc_finding(imu_base: Finding, gnss_base: Finding | None, t0_imu: float,
                     offset: float, conf: float,
                     sigma: float = 0.0) -> tuple[Finding, float | None]:
    """What the IMU-GNSS offset says about UTC and GPS time.

    Returns the finding and the nominal offset that the two time bases imply (an exact
    epoch difference plus 0 or the leap seconds; None when the bases have no known
    relation, or when the estimate is significantly away from every such value), with
    ``t_gnss = t_imu + offset``.  On one time scale (Unix and Unix, GPS and GPS) the
    nominal difference is 0; between UTC and GPS time it is the leap seconds.  The
    estimate ``offset`` (1-sigma ``sigma`` [s]) matches a nominal value within
    ``max(0.5 s, 3 sigma)``; the nearest one in sigmas is taken.
    """
    ib = imu_base.value
    gb = gnss_base.value if gnss_base is not None else None
    ev = f"IMU time base {ib}, GNSS time base {gb}; offset {offset:.3f} s"
    if ib in ("unix", "gps") and gb in ("gps_week_seconds", "unix", "gps"):
        t_g = t0_imu + offset
        imu_gps = t0_imu - GPS_EPOCH_UNIX_S if ib == "unix" else t0_imu   # no leap seconds
        if gb == "gps_week_seconds":
            ref = imu_gps + WEEK_S * round((t_g - imu_gps) / WEEK_S)
        elif gb == "unix":
            ref = imu_gps + GPS_EPOCH_UNIX_S
        else:
            ref = imu_gps
        # diff: seconds the GNSS clock is ahead of the IMU clock read on the same scale
        diff = t_g - ref
        leap = gps_utc_offset(t0_imu if ib == "unix" else t0_imu + GPS_EPOCH_UNIX_S)
        # what the two bases imply first: one scale (0) or UTC against GPS time (the leap)
        utc_gps = (ib == "unix") != (gb in ("gps_week_seconds", "gps"))
        order = (leap, 0, -leap) if utc_gps else (0, leap, -leap)
        tol = max(0.5, 3.0 * sigma)
        near = [c for c in order if abs(diff - c) <= tol]
        if not near:
            return Finding(None, 0.0, ev + f"; {diff:.3f} s beyond the epoch difference "
                           f"(+- {sigma:.3f} s): not a leap-second offset"), None
        # the prior first when the data cannot tell the candidates apart
        c = near[0] if len(near) > 1 and tol > 0.25 * leap else \
            min(near, key=lambda c: abs(diff - c))
        res = f"residual {diff - c:+.3f} s +- {sigma:.3f} s"
        if c == 0:
            return Finding(0, conf, ev + "; the two clocks are on the same time scale ("
                           + res + ")"), ref - t0_imu
        if c == leap:
            return Finding(leap, conf, ev + f"; {diff:.3f} s beyond the epoch difference: "
                           f"GPS - UTC = {leap} s leap seconds (the IMU stamps are UTC, the "
                           f"GNSS time is GPS; {res})"), ref + leap - t0_imu
        return Finding(-leap, conf, ev + f"; {diff:.3f} s: the IMU stamps are GPS time, "
                       f"the GNSS time UTC ({leap} s leap seconds; {res})"), ref - leap - t0_imu
    same = {"relative", "arbitrary", "gps_week_seconds"}
    if ib in same and gb in same:
        return Finding(None, 0.0, ev + "; both clocks count seconds without a known epoch: "
                       "no leap-second offset to infer"), 0.0
    return Finding(None, 0.0, ev + "; the GPS-UTC offset cannot be told from a clock without "
                   "an epoch"), None


def _precision(sigma: float) -> float:
    """Chance that a normal error of 1-sigma ``sigma`` [s] is below
    :data:`OFFSET_TOLERANCE_S` (1 for a sigma of a fifth of it or less)."""
    if not sigma > 0:
        return 1.0
    p = math.erf(OFFSET_TOLERANCE_S / (sigma * math.sqrt(2.0)))
    return 1.0 if p > 0.9999 else float(p)


def inspect_table(values, *, name_roles: dict | None = None, names: list[str] | None = None,
                  hints: dict | None = None, **kwargs) -> Inspection:
    """:func:`find_roles` then :func:`inspect_imu` on a numeric table (file units).

    Parameters
    ----------
    values : (n, m) array_like
    name_roles, names : optional
        See :func:`find_roles`.
    hints : dict, optional
        See :func:`inspect_imu`.
    **kwargs
        Passed to :func:`inspect_imu`.
    """
    V = np.asarray(values, dtype=float)
    if V.ndim != 2 or V.shape[0] < MIN_SAMPLES:
        raise DataError(f"{V.shape[0] if V.ndim == 2 else 0} rows: too short to inspect "
                        f"(at least {MIN_SAMPLES} are needed)")
    roles = find_roles(V, name_roles, names)
    result = inspect_imu(V[:, roles.time], V[:, list(roles.gyro)], V[:, list(roles.accel)],
                         hints=hints, roles=roles, **kwargs)
    if roles.mag is None:
        return result
    M = V[:, list(roles.mag)]
    ok = np.all(np.isfinite(M), axis=1)
    mu = decide_mag_units(float(np.median(np.linalg.norm(M[ok], axis=1))))
    findings = dict(result.findings)
    findings["mag_units"] = mu
    return replace(result, findings=findings, mag_units=mu.value or "uT")
