"""The guard against suspect solutions: findings that make a finished run exit with status 1.

The input and solution checks (:mod:`insproc.integrity.inputs`, :mod:`insproc.integrity.solution`)
describe everything they notice, down to a NIS window or a 4-sigma bias, as warnings in
``integrity.json``.  The guard asks a narrower question of the finished run: do its own checks
doubt the solution as a whole?  Each test reads finished arrays only and gives findings of
severity ``error`` (:class:`~insproc.integrity.events.IntegrityEvent`, action ``flagged``,
``sensor`` the aiding type or ``imu`` / ``solution``, ``detail`` one sentence with the cause and
the figure).  Thresholds: :class:`GuardThresholds` (config keys ``integrity.guard.*``).

Tests
-----
inputs left out (:func:`check_left_out`, type ``inputs_left_out``)
    An input (IMU, GNSS, magnetometer) of at least ``min_updates`` records of which the input
    checks (and the reader of a repaired log) left out more than ``rejected_share``: the run
    was made from a small part of it.  A GNSS sigma declared far too small shows here first:
    the input checks' outlier test uses it and refuses most good fixes.
rejected updates (:func:`check_rejections`, type ``rejected_updates``)
    An aiding type (``gnss_pos``, ``gnss_vel``, ``zupt``, ``zaru``, ``nhc``, ``odometry``,
    ``mag_heading``, the pedestrian constraints, ...) whose innovation gate rejected more than
    ``rejected_share`` of at least ``min_updates`` updates: the filter ignored most of what
    that sensor said, either because its sigma is far too small (the innovations look
    impossible) or because the measurements are faulty or modelled wrongly (slipping wheels,
    a mounting, lever arm or clock offset the filter does not know).  The share is that of
    the updates, not of the components: an update is rejected as a whole.
innovation consistency (:func:`check_consistency`, type ``nis_consistency``)
    The normalised innovations of a consistent filter are N(0, 1): their windowed NIS per
    component lies in its chi-square band (Groves book sec. 3.4 on tuning; Bar-Shalom, Li &
    Kirubarajan 2001 sec. 5.4).  A type fails when its NIS is above the band in at least
    ``nis_share`` of its windows *and* the tuning diagnostics (insproc.report.diagnostics, the
    RMS of the normalised innovations, gross outliers left out) put its sigma at least
    ``sigma_too_small`` times too small; or below the band in that share of windows and the
    sigma ``sigma_too_large`` times too large.  The factor is the diagnostics' own (passed in:
    this layer does not import the report), not a second estimator.  Sigmas somewhat too large
    are the rule for pseudo-measurements (ZUPT, NHC: 3-11x on the shipped real logs) and only
    make the solution conservative, hence the high default on that side.  Not so the GNSS
    position's: the only absolute position of the run, given almost no weight, leaves the
    position to the dead reckoning between fixes (a 10x too large sigma doubles the
    horizontal RMS of the simulated car and walk of tests/integration/test_noise_matrix.py),
    so that type fails from ``gnss_position_too_large`` (7x: the diagnostics see a sigma
    10x too large as about 9x, and one 5x too large, a receiver's conservative sigma, as
    under 5x).
sensor errors beyond the spec (:func:`check_sensor_errors`, types ``bias_beyond_spec``,
``scale_factor_beyond_spec``)
    An estimated accelerometer or gyro bias beyond ``bias_sigmas`` times the spec's 1-sigma
    (run-to-run plus in-run growth, :func:`insproc.integrity.solution.bias_spec_sigma`) over
    at least ``bias_share`` of the filter epochs, or at the end of the run; an estimated scale
    factor beyond ``scale_sigmas`` times ``*_scale_sd`` where the filter has the states.  Far
    beyond the spec means a wrong grade, a wrong unit or axis map, or a failing sensor; the
    warnings of ``check_biases`` already note 4-sigma excursions.
forward and smoothed solutions apart (:func:`check_smoother_separation`, type
``smoother_separation``)
    The RTS smoother corrects the forward solution with the later measurements; for a
    consistent filter the difference has covariance P_forward - P_smoothed (Rauch, Tung &
    Striebel 1965; Groves book sec. 3.4.2) and so lies within a few forward sigmas.  The test
    normalises the horizontal difference with the forward horizontal covariance itself,
    q^2 = d^T P_f^-1 d: P_f - P_s <= P_f, so q understates the true normalised separation and a
    flagged epoch is at least that many sigmas off.  The run fails when q > ``smoother_sigmas``
    on at least ``smoother_share`` of the epochs: the forward covariance was too optimistic or
    the smoother undid a fault the forward filter followed.

:func:`guard_findings` runs all of them; :func:`input_summaries` condenses the input checks'
events into one finding per kind of left-out, bridged or erroneous input (the lines
``insproc run`` prints).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from insproc import earth
from insproc.integrity.events import SEVERITIES, IntegrityEvent

__all__ = ["GUARD_TYPES", "GuardThresholds", "check_left_out", "check_rejections",
           "check_consistency", "check_declared_noise",
           "check_sensor_errors", "check_smoother_separation", "guard_findings",
           "sigma_factors", "input_summaries", "verdict_of"]

#: Event types of the guard and their meaning.
GUARD_TYPES: dict[str, str] = {
    "inputs_left_out": "most records of an input left out by the input checks",
    "rejected_updates": "most updates of an aiding type rejected by the innovation gate",
    "nis_consistency": "the windowed NIS of a type outside its chi-square band over most of "
                       "the run, its sigma far off by the tuning diagnostics",
    "bias_beyond_spec": "an estimated bias far beyond the IMU spec",
    "scale_factor_beyond_spec": "an estimated scale factor far beyond the IMU spec",
    "smoother_separation": "forward and smoothed solutions many sigmas apart over much of the run",
    "sigma_below_floor": "declared measurement sigmas below their aiding type's physical floor, "
                         "raised to it (a warning)",
    "sigma_scaled": "a type's measurement noise scaled by the adaptive noise, its declared "
                    "sigma too small for part of the run (a warning)",
}

_RANK = {s: i for i, s in enumerate(SEVERITIES)}


@dataclass(frozen=True)
class GuardThresholds:
    """Thresholds of the guard (see the module docstring; the defaults keep the shipped real
    logs and the simulated scenarios clean).

    Attributes
    ----------
    min_updates : int
        Fewest updates of a type for the rejection test.
    rejected_share : float [-]
        A type fails when more than this share of its updates was rejected.
    nis_share : float [-]
        Share of a type's NIS windows outside the band (on one side) that fails it.
    min_windows : int
        Fewest NIS windows of a type for the consistency test.
    sigma_too_small, sigma_too_large : float [-]
        Sigma factor of the tuning diagnostics that, with the NIS windows, fails a type.
    gnss_position_too_large : float [-]
        ... a sigma too large of the GNSS position (the lower of it and ``sigma_too_large``).
    bias_sigmas : float [-]
        An estimated bias beyond this many spec sigmas is far beyond the spec.
    bias_share : float [-]
        ... when it is so on at least this share of the filter epochs (or at the end).
    scale_sigmas : float [-]
        An estimated scale factor beyond this many ``*_scale_sd`` is far beyond the spec.
    smoother_sigmas : float [-]
        Forward-smoothed horizontal separation, in forward sigmas, that counts an epoch.
    smoother_share : float [-]
        Share of the epochs so counted that fails the run.
    """

    min_updates: int = 20
    rejected_share: float = 0.5
    nis_share: float = 0.5
    min_windows: int = 3
    sigma_too_small: float = 3.0
    sigma_too_large: float = 30.0
    gnss_position_too_large: float = 7.0
    bias_sigmas: float = 15.0
    bias_share: float = 0.1
    scale_sigmas: float = 15.0
    smoother_sigmas: float = 5.0
    smoother_share: float = 0.5

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise ValueError(f"guard threshold {name} must be a positive number, not {value!r}")
        for name in ("rejected_share", "nis_share", "bias_share", "smoother_share"):
            if getattr(self, name) > 1.0:
                raise ValueError(f"guard threshold {name} is a share: at most 1")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "GuardThresholds":
        """From ``{field: value}`` (unknown keys are an error, missing ones the defaults)."""
        unknown = set(values) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown guard thresholds {sorted(unknown)}")
        return cls(**{k: (int(v) if k in ("min_updates", "min_windows") else float(v))
                      for k, v in values.items()})


def _pct(x: float) -> str:
    return f"{100.0 * x:.0f} %"


def _finding(sensor: str, channel: str, kind: str, detail: str, t0=None, t1=None,
             samples: int = 0, severity: str = "error") -> IntegrityEvent:
    """A guard finding on a whole aiding type or sensor (severity error unless said)."""
    return IntegrityEvent(sensor=sensor, channel=channel, t_start=t0, t_end=t1, type=kind,
                          severity=severity, action="flagged", detail=detail, samples=samples)


#: Said with a scaled GNSS sigma: an IMU clock offset against the GNSS (or a velocity
#: latency) makes GNSS innovations that look like a sigma too small, growing with the motion.
_CLOCK_HINT = ("; if the declared sigma is right, the IMU and GNSS clocks may be offset "
               "(insproc inspect IMU --gnss GNSS, or imu.estimate_time_offset: true)")


def check_declared_noise(noise_floor: Mapping | None = None,
                         adaptive: Mapping | None = None) -> list[IntegrityEvent]:
    """Warnings for what the forward filter did to the declared measurement noise: sigmas
    raised to their physical floor (``stats["filter"]["noise_floor"]``,
    insproc.estimation.noise_floor) and R scaled by the adaptive noise
    (``stats["filter"]["adaptive"]``, insproc.estimation.adaptive).  Both are handled in the
    run; they are said because the log or the config declared the noise wrong.

    Returns
    -------
    list of IntegrityEvent
        Severity ``warning``: one per type raised, one per type scaled.
    """
    out = []
    for name, f in (noise_floor or {}).items():
        raised, n = int(f.get("raised") or 0), int(f.get("updates") or 0)
        if raised == 0:
            continue
        ratio = f.get("smallest_ratio")
        low = f", the smallest {1.0 / ratio:.1f}x below it" if ratio else ""
        out.append(_finding(
            name, "*", "sigma_below_floor", samples=raised, severity="warning",
            detail=f"declared sigma below its physical floor on {raised} of {n} updates "
                   f"({_pct(raised / max(n, 1))}){low}: raised to the floor"))
    windows = (adaptive or {}).get("windows") or ()
    for name, s in ((adaptive or {}).get("summary") or {}).items():
        if not s.get("scaled_windows"):
            continue
        mine = [w for w in windows if w.get("type") == name and w.get("factor", 1.0) > 1.0]
        t0 = min((w["start"] for w in mine), default=None)
        t1 = max((w["end"] for w in mine), default=None)
        out.append(_finding(
            name, "*", "sigma_scaled", t0=t0, t1=t1, samples=int(s["scaled_windows"]),
            severity="warning",
            detail=f"declared sigma too small in {s['scaled_windows']} of {s['windows']} "
                   f"windows ({s.get('scaled_s', 0.0):.0f} s): the adaptive noise scaled it by "
                   f"up to {s.get('max_factor', 1.0):.1f}x (run.json stats.filter.adaptive)"
                   + (_CLOCK_HINT if name in ("gnss_pos", "gnss_vel") else "")))
    return out


# ============================================================================================
# the tuning diagnostics' sigma factors


def sigma_factors(diagnostics: Mapping | None) -> dict[str, dict[str, float]]:
    """Per measurement type, the largest sigma factor of the tuning diagnostics
    (:func:`insproc.report.diagnostics.tuning_diagnostics`) in each direction:
    ``{type: {"too small": f, "too large": f}}`` (f >= 1).

    A type's own findings (``measurement_sigma``, ``ambiguous``; a component's too) come
    first; the common GNSS finding (``gnss_sigma``, type ``gnss``) stands in for
    ``gnss_pos`` and ``gnss_vel`` without one.
    """
    out: dict[str, dict[str, float]] = {}
    common: dict[str, float] = {}
    for f in (diagnostics or {}).get("findings") or ():
        factor, direction = f.get("factor"), f.get("direction")
        if factor is None or direction not in ("too small", "too large"):
            continue
        if f.get("kind") in ("measurement_sigma", "ambiguous") and f.get("type"):
            d = out.setdefault(str(f["type"]), {})
            d[direction] = max(d.get(direction, 0.0), float(factor))
        elif f.get("kind") == "gnss_sigma":
            common[direction] = max(common.get(direction, 0.0), float(factor))
    for name in ("gnss_pos", "gnss_vel"):
        if common and name in ((diagnostics or {}).get("types") or {}) and name not in out:
            out[name] = dict(common)
    return out


# ============================================================================================
# the tests


def check_left_out(counts: Mapping[str, Sequence[int]], events: Iterable[IntegrityEvent] = (), *,
                   thresholds: GuardThresholds = GuardThresholds()) -> list[IntegrityEvent]:
    """Inputs most of whose records the input checks left out.

    Parameters
    ----------
    counts : mapping
        Per input, ``(records, left out)``.
    events : iterable of IntegrityEvent
        The input checks' events, to name the kinds that left the records out.
    thresholds : GuardThresholds
        ``min_updates`` (fewest records) and ``rejected_share``.

    Returns
    -------
    list of IntegrityEvent
    """
    by_kind: dict[str, dict[str, int]] = {}
    for e in events:
        if e.action == "excluded" and e.type != "repaired":
            kinds = by_kind.setdefault(e.sensor, {})
            kinds[e.type] = kinds.get(e.type, 0) + e.samples
    out = []
    for name, (n, gone) in counts.items():
        n, gone = int(n), int(gone)
        if n < thresholds.min_updates or gone <= thresholds.rejected_share * n:
            continue
        kinds = sorted((by_kind.get(name) or {}).items(), key=lambda kv: -kv[1])
        most = kinds[0][0] if kinds else None
        how = f", most as {most}" if most else ""
        if most in ("gnss_outlier", "gnss_jump"):
            why = ("the declared GNSS sigma (gnss.sigma, gnss.sigma_scale or the file's) may be "
                   "far too small for the outlier test, or the fixes are faulty")
        else:
            why = "the log is broken over most of its length (see the lines above)"
        out.append(_finding(name, "*", "inputs_left_out", samples=gone,
                            detail=f"{gone} of {n} records left out by the input checks "
                                   f"({_pct(gone / n)}){how}: {why}"))
    return out


def check_rejections(measurements: Mapping[str, Mapping] | None, *,
                     innovations: Mapping[str, np.ndarray] | None = None,
                     factors: Mapping[str, Mapping[str, float]] | None = None,
                     thresholds: GuardThresholds = GuardThresholds()) -> list[IntegrityEvent]:
    """Aiding types with most of their updates rejected by the innovation gate.

    Parameters
    ----------
    measurements : mapping
        The forward filter's statistics per type (``stats["filter"]["measurements"]``): its
        ``accepted`` and ``rejected`` update counts.
    innovations : mapping, optional
        The innovations table (``time``, ``type``), for the time span of each finding.
    factors : mapping, optional
        :func:`sigma_factors`, to say what the tuning diagnostics make of the type's sigma.
    thresholds : GuardThresholds

    Returns
    -------
    list of IntegrityEvent
    """
    out = []
    spans = _type_spans(innovations)
    for name, m in (measurements or {}).items():
        acc, rej = int(m.get("accepted") or 0), int(m.get("rejected") or 0)
        n = acc + rej
        if n < thresholds.min_updates or rej <= thresholds.rejected_share * n:
            continue
        small = (factors or {}).get(name, {}).get("too small")
        why = (f"the tuning diagnostics put its sigma at {small:.1f}x too small" if small
               else "its sigma is too small for these measurements")
        t0, t1 = spans.get(name, (None, None))
        out.append(_finding(
            name, "*", "rejected_updates", t0=t0, t1=t1, samples=rej,
            detail=f"{rej} of {n} updates rejected ({_pct(rej / n)}) by the innovation gate: "
                   f"{why}, or the measurements are faulty or not what the filter models "
                   "(slip, a mounting, lever arm or time offset); the solution did without them"))
    return out


def _type_spans(innovations) -> dict[str, tuple[float, float]]:
    if not innovations or len(innovations.get("time", ())) == 0:
        return {}
    t = np.asarray(innovations["time"], dtype=float)
    kind = np.asarray(innovations["type"]).astype(str)
    return {name: (float(t[kind == name].min()), float(t[kind == name].max()))
            for name in dict.fromkeys(kind.tolist())}


def check_consistency(diagnostics: Mapping | None, *,
                      thresholds: GuardThresholds = GuardThresholds()) -> list[IntegrityEvent]:
    """Types whose windowed NIS is outside its chi-square band over most of the run, with
    the tuning diagnostics' sigma factor far from 1 on the same side.

    Parameters
    ----------
    diagnostics : mapping
        :func:`insproc.report.diagnostics.tuning_diagnostics` of the run: per type its
        ``windows`` (``nis_per_component``, ``band_low``, ``band_high``, ``start_s``,
        ``end_s``) and the findings with their factors.
    thresholds : GuardThresholds

    Returns
    -------
    list of IntegrityEvent
    """
    out = []
    factors = sigma_factors(diagnostics)
    for name, entry in ((diagnostics or {}).get("types") or {}).items():
        w = entry.get("windows") or {}
        nis = np.asarray(w.get("nis_per_component", ()), dtype=float)
        if nis.size < thresholds.min_windows:
            continue
        lo = np.asarray(w["band_low"], dtype=float)
        hi = np.asarray(w["band_high"], dtype=float)
        start = np.asarray(w["start_s"], dtype=float)
        end = np.asarray(w["end_s"], dtype=float)
        too_large = thresholds.sigma_too_large if name != "gnss_pos" else \
            min(thresholds.sigma_too_large, thresholds.gnss_position_too_large)
        for side, bad, limit, word in (("too small", nis > hi, thresholds.sigma_too_small, "above"),
                                       ("too large", nis < lo, too_large, "below")):
            share = float(np.mean(bad))
            factor = factors.get(name, {}).get(side)
            if share < thresholds.nis_share or factor is None or factor < limit:
                continue
            cause = ("the filter trusts these measurements (or its own prediction) too much"
                     if side == "too small" else
                     "the filter gives these measurements almost no weight" +
                     (" and its position is dead reckoning" if name == "gnss_pos" else ""))
            out.append(_finding(
                name, "*", "nis_consistency", t0=float(start[bad][0]), t1=float(end[bad][-1]),
                samples=int(np.count_nonzero(bad)),
                detail=f"NIS {word} its chi-square band in {np.count_nonzero(bad)} of {nis.size} "
                       f"windows ({_pct(share)}; median {np.median(nis):.3g} per component, "
                       f"expected 1): its sigma looks {factor:.1f}x {side}: {cause}"))
    return out


def check_sensor_errors(time: np.ndarray, b_a: np.ndarray, b_g: np.ndarray, spec, *,
                        labels: Sequence[str] = (), M_a=None, M_g=None,
                        thresholds: GuardThresholds = GuardThresholds()) -> list[IntegrityEvent]:
    """Estimated biases and scale factors far beyond the IMU spec.

    Parameters
    ----------
    time : (N,) filter epochs [s]
    b_a, b_g : (N, 3) estimated accelerometer [m/s^2] and gyro [rad/s] biases
    spec : ImuErrorSpec
        The run's IMU spec (bias_sd, bias_psd, bias_gm_sd, scale_sd, M).
    labels : sequence of str
        The filter's state labels: scale factors are tested where ``sa_x`` ... or ``sg_x``
        ... are among them.
    M_a, M_g : (3, 3), optional
        The final estimated scale-factor and cross-coupling matrices (Groves eq. 4); the
        scale-factor error is their diagonal minus the spec's fixed ``M``.
    thresholds : GuardThresholds

    Returns
    -------
    list of IntegrityEvent
    """
    from insproc.integrity.solution import bias_spec_sigma

    t = np.asarray(time, dtype=float)
    out = []
    if t.size == 0:
        return out
    sig_a, sig_g = bias_spec_sigma(t, spec)
    k = thresholds.bias_sigmas
    for name, est, sig, unit, scale in (("accel", b_a, sig_a, "mg", 1e3 / 9.80665),
                                        ("gyro", b_g, sig_g, "deg/h", np.degrees(1.0) * 3600.0)):
        est = np.asarray(est, dtype=float)
        for i, axis in enumerate("xyz"):
            s = sig[:, i]
            if not np.all(s > 0):
                continue
            ratio = np.abs(est[:, i]) / s
            bad = ratio > k
            share = float(np.mean(bad))
            if not (share >= thresholds.bias_share or bad[-1]):
                continue
            j = int(np.argmax(ratio))
            out.append(_finding(
                "imu", f"{name}_{axis}", "bias_beyond_spec", t0=float(t[bad][0]),
                t1=float(t[bad][-1]), samples=int(np.count_nonzero(bad)),
                detail=f"estimated {name} bias {axis} up to {est[j, i] * scale:.4g} {unit}, "
                       f"{ratio[j]:.1f}x the spec's sigma ({s[j] * scale:.3g} {unit}), beyond "
                       f"{k:g} sigma on {_pct(share)} of the filter epochs"
                       f"{' and at the end' if bad[-1] else ''}: a wrong IMU grade, unit or "
                       "axis map, or a failing sensor"))
    ks = thresholds.scale_sigmas
    for name, M, M0, sd, prefix in (("accel", M_a, spec.accel_M, spec.accel_scale_sd, "sa_"),
                                    ("gyro", M_g, spec.gyro_M, spec.gyro_scale_sd, "sg_")):
        if M is None or not any(str(lab).startswith(prefix) for lab in labels):
            continue
        s_est = np.diag(np.asarray(M, dtype=float)) - np.diag(np.asarray(M0, dtype=float))
        sd = np.broadcast_to(np.asarray(sd, dtype=float), (3,))
        for i, axis in enumerate("xyz"):
            if f"{prefix}{axis}" not in labels or not sd[i] > 0:
                continue
            ratio = abs(s_est[i]) / sd[i]
            if ratio <= ks:
                continue
            out.append(_finding(
                "imu", f"{name}_scale_{axis}", "scale_factor_beyond_spec", t0=float(t[-1]),
                t1=float(t[-1]), samples=1,
                detail=f"estimated {name} scale-factor error {axis} {s_est[i] * 1e6:.4g} ppm at "
                       f"the end, {ratio:.1f}x the spec's sigma ({sd[i] * 1e6:.4g} ppm), beyond "
                       f"{ks:g} sigma: a wrong unit or IMU grade, or a failing sensor"))
    return out


def check_smoother_separation(time: np.ndarray, dr_n: np.ndarray, P_r_n_forward: np.ndarray, *,
                              thresholds: GuardThresholds = GuardThresholds()
                              ) -> list[IntegrityEvent]:
    """Forward and smoothed solutions many forward sigmas apart over much of the run.

    Parameters
    ----------
    time : (N,) filter epochs [s]
    dr_n : (N, 2 or 3) forward minus smoothed position, NED [m]
    P_r_n_forward : (N, 3, 3) or (N, 2, 2) the forward NED position covariance [m^2]
    thresholds : GuardThresholds

    Returns
    -------
    list of IntegrityEvent
        At most one, sensor ``solution``, channel ``position``.
    """
    t = np.asarray(time, dtype=float)
    d = np.asarray(dr_n, dtype=float)[:, :2]
    P = np.asarray(P_r_n_forward, dtype=float)[:, :2, :2]
    if t.size == 0:
        return []
    det = P[:, 0, 0] * P[:, 1, 1] - P[:, 0, 1] * P[:, 1, 0]
    ok = np.isfinite(det) & (det > 0) & np.all(np.isfinite(d), axis=1)
    if not ok.any():
        return []
    t, d, P, det = t[ok], d[ok], P[ok], det[ok]
    # q^2 = d^T P^-1 d with the 2 x 2 inverse in closed form
    q2 = (P[:, 1, 1] * d[:, 0] ** 2 - 2.0 * P[:, 0, 1] * d[:, 0] * d[:, 1]
          + P[:, 0, 0] * d[:, 1] ** 2) / det
    q = np.sqrt(np.maximum(q2, 0.0))
    k = thresholds.smoother_sigmas
    bad = q > k
    share = float(np.mean(bad))
    if share < thresholds.smoother_share:
        return []
    dist = np.hypot(d[:, 0], d[:, 1])
    j = int(np.argmax(q))
    return [_finding(
        "solution", "position", "smoother_separation", t0=float(t[bad][0]), t1=float(t[bad][-1]),
        samples=int(np.count_nonzero(bad)),
        detail=f"forward and smoothed positions more than {k:g} forward sigma apart horizontally "
               f"on {_pct(share)} of the filter epochs (up to {dist.max():.3g} m; {q[j]:.1f} sigma "
               f"at t = {t[j]:.3f} s): the forward filter's covariance is too optimistic, or the "
               "smoother undid a fault the forward filter followed")]


def forward_minus_smoothed_ned(L_b: np.ndarray, h_b: np.ndarray, d_llh: np.ndarray) -> np.ndarray:
    """Curvilinear position differences (dL, dlambda [rad], dh [m]) at latitude ``L_b`` and
    height ``h_b`` -> NED [m] (Groves book eq. 2.119: dr_n = diag(R_N + h, (R_E + h) cos L, -1)
    d(L, lambda, h))."""
    L = np.asarray(L_b, dtype=float)
    h = np.asarray(h_b, dtype=float)
    d = np.asarray(d_llh, dtype=float)
    R_N, R_E = earth.radii_of_curvature(L)
    return np.column_stack([(R_N + h) * d[:, 0], (R_E + h) * np.cos(L) * d[:, 1], -d[:, 2]])


def guard_findings(*, measurements=None, innovations=None, diagnostics=None, epochs=None,
                   spec=None, scale_cross_coupling=None, separation=None, noise_floor=None,
                   adaptive=None,
                   thresholds: GuardThresholds = GuardThresholds()) -> list[IntegrityEvent]:
    """All tests of the guard on a finished run (each skipped without its inputs).

    Parameters
    ----------
    measurements : mapping, optional
        ``stats["filter"]["measurements"]`` of the run.
    innovations : mapping, optional
        The innovations table.
    diagnostics : mapping, optional
        The tuning diagnostics of the run's innovations.
    epochs : mapping, optional
        The states at the filter epochs (``time``, ``b_a``, ``b_g``, ``labels``).
    spec : ImuErrorSpec, optional
    scale_cross_coupling : mapping, optional
        ``{"M_a": (3, 3), "M_g": (3, 3)}``: the final estimates.
    separation : tuple, optional
        ``(time, dr_n, P_r_n_forward)`` for :func:`check_smoother_separation`.
    noise_floor, adaptive : mapping, optional
        ``stats["filter"]["noise_floor"]`` and ``["adaptive"]``: warnings of
        :func:`check_declared_noise`.
    thresholds : GuardThresholds

    Returns
    -------
    list of IntegrityEvent
    """
    factors = sigma_factors(diagnostics)
    out = check_rejections(measurements, innovations=innovations, factors=factors,
                           thresholds=thresholds)
    rejected = {e.sensor for e in out}
    # a type whose updates were mostly rejected is said once
    out += [e for e in check_consistency(diagnostics, thresholds=thresholds)
            if e.sensor not in rejected]
    if epochs is not None and spec is not None and len(epochs.get("time", ())):
        scc = scale_cross_coupling or {}
        out += check_sensor_errors(epochs["time"], epochs["b_a"], epochs["b_g"], spec,
                                   labels=tuple(epochs.get("labels", ())), M_a=scc.get("M_a"),
                                   M_g=scc.get("M_g"), thresholds=thresholds)
    if separation is not None:
        out += check_smoother_separation(*separation, thresholds=thresholds)
    out += check_declared_noise(noise_floor, adaptive)
    return out


# ============================================================================================
# the input checks' events, one finding per kind

#: How a kind of left-out record is called in a finding ("3 records with NaN left out"):
#: (one, several).
_NOUNS = {
    "nan": ("record with NaN", "records with NaN"),
    "duplicate_time": ("record repeating the previous time stamp",
                       "records repeating the previous time stamp"),
    "time_backwards": ("record with time going backwards", "records with time going backwards"),
    "repeated_sample": ("stale record (the previous values repeated)",
                        "stale records (the previous values repeated)"),
    "malformed_line": ("unreadable line", "unreadable lines"),
    "incomplete_line": ("incomplete line", "incomplete lines"),
    "stuck": ("sample of a stuck channel", "samples of a stuck channel"),
    "zero_output": ("sample of zero output", "samples of zero output"),
    "out_of_range": ("sample out of the sensor's range", "samples out of the sensor's range"),
    "saturation": ("saturated sample", "saturated samples"),
    "gnss_outlier": ("GNSS outlier", "GNSS outliers"),
}


def _count(n: int, kind: str, sensor: str) -> str:
    one, many = _NOUNS.get(kind, (f"record ({kind})", f"records ({kind})"))
    if kind == "dropped_message":
        one, many = f"{sensor} message", f"{sensor} messages"
    return f"{n} {one if n == 1 else many}"


def input_summaries(events: Iterable[IntegrityEvent]) -> list[IntegrityEvent]:
    """One event per (sensor, type) of the input checks' events that left records out,
    bridged a gap, or are of severity ``error``: the worst severity, the summed samples, the
    first time and the first known line, and a ``detail`` such as "3 records with NaN left
    out (first at t=12.340 s)".  The reader's summary of a repaired log (type ``repaired``)
    and notes (``info``) are not repeated.

    Returns
    -------
    list of IntegrityEvent
        In the order of the first event of each kind.
    """
    groups: dict[tuple[str, str], list[IntegrityEvent]] = {}
    for e in events:
        if e.type == "repaired" or e.severity == "info":
            continue
        if e.action in ("excluded", "bridged") or e.severity == "error":
            groups.setdefault((e.sensor, e.type), []).append(e)
    out = []
    for (sensor, kind), group in groups.items():
        worst = max((e.severity for e in group), key=_RANK.__getitem__)
        starts = [e.t_start for e in group if e.t_start is not None]
        ends = [e.t_end for e in group if e.t_end is not None]
        lines = [e.line for e in group if e.line is not None]
        first = min(starts) if starts else None
        at = f" (first at t={first:.3f} s)" if first is not None else ""
        samples = sum(e.samples for e in group)
        action = group[0].action
        if kind == "gap":
            longest = max(((e.t_end or 0.0) - (e.t_start or 0.0)) for e in group)
            detail = (f"{len(group)} gap{'s' if len(group) != 1 else ''} in the {sensor} log "
                      f"bridged{at}, the longest {longest:.3g} s")
        elif action == "excluded":
            detail = f"{_count(samples, kind, sensor)} left out{at}"
        else:
            detail = (f"{samples} sample{'s' if samples != 1 else ''} flagged ({kind}){at}: "
                      f"{group[0].detail}")
        out.append(IntegrityEvent(
            sensor=sensor, channel=group[0].channel if len(group) == 1 else "*",
            t_start=first, t_end=max(ends) if ends else None, type=kind, severity=worst,
            action=action if all(e.action == action for e in group) else "flagged",
            detail=detail, samples=samples, line=min(lines) if lines else None))
    return out


def verdict_of(findings: Iterable) -> str:
    """``"suspect"`` when any finding has severity ``error``, else ``"ok"``."""
    return "suspect" if any(getattr(f, "severity", None) == "error" for f in findings) else "ok"
