"""An AHRS run: a run config with an ``ahrs:`` section -> attitude of an IMU + magnetometer log.

The inputs and the sensor models come from the same config keys as ``insproc run``
(:mod:`insproc.pipeline.config`): ``imu.file``/``imu.format``, ``mag.file``/``mag.format``,
``imu.grade``/``imu.errors`` (the noise model), ``mag.hard_iron``/``mag.soft_iron`` (the
calibration ``insproc magcal`` writes), ``mag.declination``/``mag.declination_source``,
``mag.sigma``, ``mag.intensity_tolerance``, ``mag.dip_tolerance``, ``init.position``,
``init.attitude``, ``time.start``/``time.end``/``time.date`` and ``output.rate``.  The AHRS's
own tuning is the ``ahrs:`` section, every key with its default, unit and help in
:data:`AHRS_OPTIONS` (values may carry units, ``rate_threshold: 1 deg/s``).

Reference field
    With ``init.position`` and ``time.date`` the World Magnetic Model gives the declination
    (as ``mag.declination_source`` says), the intensity and the inclination the samples are
    tested against.  Otherwise the declination is ``mag.declination`` and the intensity and
    inclination are learned: measured over the initial window, then followed slowly by the
    accepted samples (``ahrs.field_learning_time``).  A direction-only magnetometer (unit
    vectors, :attr:`insproc.timeseries.MagData.direction_only`) is given the reference
    intensity (or :data:`NOMINAL_INTENSITY_T`), so that ``mag.sigma`` weighs it as a field:
    its heading and dip are used, its magnitude tests nothing.
Gyro-bias start
    The gyro biases start from the mean angular rate of the still window at the start of
    the log when there is one: flagged at rest by the alignment's stationary test (the
    zupt.* keys, with thresholds no lower than the IMU's noise needs), at least
    ``ahrs.bias_window`` long, and with a mean rate (less the Earth rate) within
    ``ahrs.bias_sigmas`` of the grade's gyro bias.  Otherwise from zero with the grade's
    sigma: a log that starts in a steady turn has quiet gyros, and its rate is no bias.
    The complementary filter, which cannot learn the bias in a turn, then takes it from the
    first such window later in the log and runs again from the start
    (:func:`insproc.nav.ahrs.gyro_bias_later`).  ``info["gyro_bias_start"]`` records which,
    and why.
Gait-cycle levelling
    With ``ahrs.gait_levelling`` (default on) the steps of ``insproc pdr``'s detector (the
    pdr.* detector keys) cut the walking bouts into windows of whole gait cycles at least
    ``ahrs.gait_window`` long (:func:`gait_windows`); the Kalman filter levels with their
    mean specific force (noise ``ahrs.gait_sigma``, turns beyond ``ahrs.gait_max_turn``
    left out).  A log with no walk has no window.
Findings
    An estimated bias far beyond the grade (the guard of ``insproc run``,
    :func:`bias_findings`, thresholds ``integrity.guard_bias_sigmas`` and
    ``integrity.guard_bias_share``) is a finding of severity error, and so is a
    complementary-filter heading that the unverified gyro bias may have spoilt by more
    than ``ahrs.heading_limit`` at 3 sigma (:func:`heading_findings`; recorded in
    ``info["heading_from_start_bias"]``): ``AhrsRun.findings``, and the verdict in
    ``info["guard"]``; the command writes everything and exits 1.  Both are off with
    ``integrity.guard: false``.
Earth rate
    Removed from the gyro output when ``init.position`` gives the latitude and
    ``ahrs.earth_rate`` is true; neglected otherwise (Groves 2015 sec. V.C: an AHRS needs no
    position).  The transport rate is always neglected.

:func:`attitude_report` turns a result (and a reference trajectory) into the report documents
and figures that :func:`insproc.io.report_files.write_report` writes.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Any

import numpy as np

from insproc.errors import ConfigError, DataError
from insproc.nav.ahrs import METHODS, AhrsResult, AhrsSettings, FieldReference, run_ahrs
from insproc.pipeline.config import Option, RunConfig
from insproc.report.document import Report
from insproc.timeseries import ImuData, MagData, Trajectory
from insproc.units import parse_quantity

__all__ = ["AHRS_OPTIONS", "resolve_ahrs_options", "ahrs_settings", "AhrsRun", "run_ahrs_log",
           "bias_findings", "heading_findings", "HEADING_SIGMAS", "still_samples",
           "attitude_table", "attitude_errors", "attitude_report", "attitude_figure",
           "high_dynamic_mask"]

_D = AhrsSettings()
#: the field magnitude given to a direction-only magnetometer without a model field [T]
NOMINAL_INTENSITY_T = 50e-6

#: The keys of the ``ahrs:`` section: (option, AhrsSettings field or None).
AHRS_OPTIONS: tuple[tuple[Option, str | None], ...] = (
    (Option("ahrs.method", "kf", "kf (error-state Kalman filter) or complementary (Groves 2015 eqs. 64-65)",
            "choice", choices=METHODS), "method"),
    (Option("ahrs.interval", _D.update_interval, "levelling update interval; the specific force is averaged over it [s]",
            "quantity", unit="s", minimum=0.0, exclusive_minimum=True), "update_interval"),
    (Option("ahrs.init_window", _D.init_window, "initial levelling and magnetic heading over the first samples of this length [s]",
            "quantity", unit="s", minimum=0.0, exclusive_minimum=True), "init_window"),
    (Option("ahrs.level_sigma", math.degrees(_D.level_sigma), "kf: 1-sigma of the levelling direction per update [deg]",
            "quantity", unit="deg", minimum=0.0, exclusive_minimum=True), "level_sigma"),
    (Option("ahrs.accel_threshold", _D.level_accel_threshold, "manoeuvre gate: levelling only while ||f| - g| is below this [m/s^2]",
            "quantity", unit="m/s^2", minimum=0.0, exclusive_minimum=True), "level_accel_threshold"),
    (Option("ahrs.rate_threshold", math.degrees(_D.level_rate_threshold), "manoeuvre gate: levelling only while the angular rate is below this [deg/s]",
            "quantity", unit="deg/s", minimum=0.0, exclusive_minimum=True), "level_rate_threshold"),
    (Option("ahrs.holdoff", _D.level_holdoff, "levelling stays off this long after a manoeuvre [s]",
            "quantity", unit="s", minimum=0.0), "level_holdoff"),
    (Option("ahrs.gate", _D.level_gate, "kf: chi-square probability of the levelling and heading innovation tests",
            "float", minimum=0.0, exclusive_minimum=True, maximum=0.999999999), None),
    (Option("ahrs.window", _D.level_window, "kf: time constant of the running mean of the levelling innovations, tested too (sustained accelerations) [s]",
            "quantity", unit="s", minimum=0.0, exclusive_minimum=True), "level_window"),
    (Option("ahrs.along_track", _D.along_track, "during manoeuvres keep the pitch from the nose-axis specific force (turns at constant speed)",
            "bool"), "along_track"),
    (Option("ahrs.gait_levelling", True, "kf: level with the mean specific force over whole gait cycles while walking (steps of the pdr detector)",
            "bool"), None),
    (Option("ahrs.gait_window", 2.0, "gait-cycle levelling: shortest window, from step event to step event [s]",
            "quantity", unit="s", minimum=0.0, exclusive_minimum=True), None),
    (Option("ahrs.gait_sigma", math.degrees(_D.gait_sigma), "kf: 1-sigma of the gait-cycle levelling per window (the walker's velocity change over it, over g) [deg]",
            "quantity", unit="deg", minimum=0.0, exclusive_minimum=True), "gait_sigma"),
    (Option("ahrs.gait_max_turn", math.degrees(_D.gait_max_turn), "gait-cycle levelling: windows turning by more than this are not used [deg]",
            "quantity", unit="deg", minimum=0.0, exclusive_minimum=True), "gait_max_turn"),
    (Option("ahrs.level_disagreement", math.degrees(_D.level_disagreement), "complementary: largest levelling-minus-filter roll or pitch used [deg]",
            "quantity", unit="deg", minimum=0.0, exclusive_minimum=True), "level_disagreement"),
    (Option("ahrs.mag_disagreement", math.degrees(_D.mag_disagreement), "complementary: largest magnetic-minus-filter heading used [deg]",
            "quantity", unit="deg", minimum=0.0, exclusive_minimum=True), "mag_disagreement"),
    (Option("ahrs.mag_tilt_correction", _D.mag_tilt_correction, "kf: the heading update may correct the tilt as well (its innovation depends on it through tan I)",
            "bool"), "mag_tilt_correction"),
    (Option("ahrs.field_learning_time", _D.field_learning_time, "time constant of a learned reference field (0: fixed after the initial window) [s]",
            "quantity", unit="s", minimum=0.0), "field_learning_time"),
    (Option("ahrs.reacquire_after", _D.reacquire_after, "a reference refused this long is accepted again whatever its test [s]",
            "quantity", unit="s", minimum=0.0), "reacquire_after"),
    (Option("ahrs.tau_level", _D.tau_level, "complementary: time constant of the levelling correction (eq. 64) [s]",
            "quantity", unit="s", minimum=0.0, exclusive_minimum=True), "tau_level"),
    (Option("ahrs.tau_heading", _D.tau_heading, "complementary: time constant of the heading correction (eq. 65) [s]",
            "quantity", unit="s", minimum=0.0, exclusive_minimum=True), "tau_heading"),
    (Option("ahrs.tau_bias", _D.tau_bias, "complementary: time constant of the gyro-bias integral (gain 1/tau^2) [s]",
            "quantity", unit="s", minimum=0.0, exclusive_minimum=True), "tau_bias"),
    (Option("ahrs.init_gyro_bias", _D.init_gyro_bias, "start the gyro biases from the mean angular rate of a still window at the start of the log (the stationary test, long enough, plausible for the grade); else from zero with the grade's sigma",
            "bool"), "init_gyro_bias"),
    (Option("ahrs.bias_window", _D.bias_start_window, "shortest still window at the start of the log whose mean angular rate starts the gyro biases [s]",
            "quantity", unit="s", minimum=0.0, exclusive_minimum=True), "bias_start_window"),
    (Option("ahrs.bias_sigmas", _D.bias_start_sigmas, "the still window's mean rate less the Earth rate must be within this many 1-sigma of the grade's gyro bias to start the biases",
            "float", minimum=0.0, exclusive_minimum=True), "bias_start_sigmas"),
    (Option("ahrs.accel_bias", _D.estimate_accel_bias, "kf: estimate the horizontal accelerometer biases (observable through heading changes)",
            "bool"), "estimate_accel_bias"),
    (Option("ahrs.gyro_errors", _D.estimate_gyro_errors, "kf: estimate the gyro scale factors and cross-couplings (9 states)",
            "bool"), "estimate_gyro_errors"),
    (Option("ahrs.earth_rate", True, "remove the Earth rate when init.position gives the latitude (else it is neglected)",
            "bool"), None),
    (Option("ahrs.heading_limit", 5.0, "complementary: without a gyro bias verified at rest, a heading error the unknown bias leaves beyond this at 3 sigma is a finding (exit 1) [deg]",
            "quantity", unit="deg", minimum=0.0, exclusive_minimum=True), None),
)
_BY_KEY = {opt.key.split(".", 1)[1]: (opt, attr) for opt, attr in AHRS_OPTIONS}


def resolve_ahrs_options(section: Any) -> dict[str, Any]:
    """Validate the ``ahrs:`` section (a mapping, or None) -> ``{name: SI value}`` for every key.

    Raises
    ------
    ConfigError
        Unknown key (with the nearest one), wrong type, unit or range; ``source`` is the key
        path (``ahrs.rate_threshold``).
    """
    if section is None:
        section = {}
    if not isinstance(section, dict):
        raise ConfigError("expected a mapping of AHRS settings", source="ahrs")
    out: dict[str, Any] = {}
    for name in section:
        if name not in _BY_KEY:
            near = difflib.get_close_matches(str(name), list(_BY_KEY), n=1, cutoff=0.5)
            raise ConfigError(f"unknown key 'ahrs.{name}'", source=f"ahrs.{name}",
                              hint=f"did you mean 'ahrs.{near[0]}'?" if near else
                              "keys are " + ", ".join(_BY_KEY))
    for name, (opt, _attr) in _BY_KEY.items():
        out[name] = _convert(opt, section.get(name, opt.default))
    return out


def _convert(opt: Option, value: Any) -> Any:
    key = opt.key
    if opt.kind == "choice":
        if not isinstance(value, str) or value not in opt.choices:
            raise ConfigError(f"{value!r} is not one of {', '.join(opt.choices)}", source=key)
        return value
    if opt.kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"expected true or false, got {value!r}", source=key)
        return value
    if opt.kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"expected a number, got {value!r}", source=key)
        x = float(value)
        shown = x
    else:
        x = parse_quantity(value, expect=opt.unit, default_unit=opt.unit, key=key)
        shown = x / parse_quantity(1.0, expect=opt.unit, default_unit=opt.unit, key=key)
    lo, hi = opt.minimum, opt.maximum
    if not math.isfinite(x) or (lo is not None and (shown < lo or (opt.exclusive_minimum and shown <= lo))) \
            or (hi is not None and shown > hi):
        bounds = []
        if lo is not None:
            bounds.append(f"{'>' if opt.exclusive_minimum else '>='} {lo:g}")
        if hi is not None:
            bounds.append(f"<= {hi:g}")
        raise ConfigError(f"value {value!r} is out of range", source=key,
                          hint=f"must be {' and '.join(bounds)} {opt.unit or ''}".strip())
    return x


def ahrs_settings(config: RunConfig, options: dict[str, Any], spec=None) -> AhrsSettings:
    """AhrsSettings from the run config (noise model, magnetometer keys) and the ``ahrs`` options.

    Parameters
    ----------
    config : RunConfig
    options : dict
        From :func:`resolve_ahrs_options`.
    spec : ImuErrorSpec, optional
        The IMU's error spec; default from ``imu.grade`` / ``imu.errors``.

    The accelerometer bias sigma that the levelling sees is the bias and the cross-coupling
    of gravity together, ``sqrt(b_a^2 + (m_a g)^2)`` (largest axis).
    """
    from insproc.pipeline.run import imu_spec

    if spec is None:
        spec = imu_spec(config)
    g = 9.80665

    def worst(a) -> float:
        return float(np.max(np.abs(np.asarray(a, dtype=float))))

    kw: dict[str, Any] = {attr: options[name] for name, (_opt, attr) in _BY_KEY.items()
                          if attr is not None}
    kw.update(
        level_gate=options["gate"], mag_gate=options["gate"],
        mag_sigma=config["mag.sigma"],
        mag_intensity_tolerance=config["mag.intensity_tolerance"],
        mag_dip_tolerance=config["mag.dip_tolerance"],
        gyro_noise_psd=worst(spec.gyro_noise_psd),
        gyro_bias_sd=math.hypot(worst(spec.gyro_bias_sd), worst(spec.gyro_bias)),
        gyro_bias_psd=worst(spec.gyro_bias_psd),
        accel_noise_psd=worst(spec.accel_noise_psd),
        accel_bias_sd=math.sqrt(worst(spec.accel_bias_sd) ** 2 + worst(spec.accel_bias) ** 2
                                + (worst(spec.accel_misalignment_sd) * g) ** 2),
        accel_bias_psd=worst(spec.accel_bias_psd),
        gyro_scale_sd=worst(spec.gyro_scale_sd),
        gyro_misalignment_sd=worst(spec.gyro_misalignment_sd),
        still_edge=0.5 * float(config["zupt.window"]),     # the rest test's window (still_samples)
    )
    try:
        return AhrsSettings(**kw)
    except ValueError as exc:
        raise ConfigError(str(exc), source="imu.errors") from None


@dataclass
class AhrsRun:
    """An AHRS run: the result, the settings, a JSON-ready record of what was done, and the
    findings a user must see (:func:`bias_findings`: severity error, the command exits 1)."""

    result: AhrsResult
    settings: AhrsSettings
    info: dict = field(default_factory=dict)
    findings: list = field(default_factory=list)


def bias_findings(result: AhrsResult, spec, thresholds=None) -> list:
    """The AHRS's bias estimates against the IMU's grade: findings of severity error.

    The guard of ``insproc run`` (:func:`insproc.integrity.guard.check_sensor_errors`): an
    estimated bias beyond ``thresholds.bias_sigmas`` of the grade's 1-sigma (run-to-run plus
    the in-run random walk grown since the start) on ``thresholds.bias_share`` of the output
    epochs or at the end is no error the grade allows but a motion taken for one (a turn at
    the start taken for a gyro bias) or a wrong grade, and the attitude built on it is
    suspect.

    Parameters
    ----------
    result : AhrsResult
    spec : ImuErrorSpec
    thresholds : insproc.integrity.guard.GuardThresholds, optional
        Default: the guard's defaults (a run config's: :func:`insproc.pipeline.run.guard_thresholds`).

    Returns
    -------
    list of IntegrityEvent
    """
    from insproc.integrity.guard import GuardThresholds, check_sensor_errors

    return check_sensor_errors(result.time, result.b_a, result.b_g, spec,
                               thresholds=GuardThresholds() if thresholds is None else thresholds)


#: The heading limit of :func:`heading_findings` holds at this many sigma.
HEADING_SIGMAS = 3.0


def heading_findings(result: AhrsResult, limit: float) -> list:
    """A complementary-filter heading that the unknown gyro bias may have spoilt: a finding.

    The complementary filter (Groves 2015 eqs. 64-65) has no bias estimate but its slow
    integral term, so while the levelling is refused (a turn, an acceleration) its tilt
    drifts with the gyro bias, and the tilt error passes into the magnetic heading by the
    tangent of the dip (eqs. 62-63).  When the biases were not measured at rest
    (``info["gyro_bias_start"]["verified"]`` false), the part of the filter's heading sigma
    that comes from the starting bias error (``result.sigma_start_bias``: the grade's bias
    sigma carried by the loop's error covariance through the refused levelling, the dip and
    the loop's later corrections) is compared with ``limit``: beyond it at
    :data:`HEADING_SIGMAS` sigma, anywhere in the log, the heading is suspect.

    The rest of the sigma (the accelerometer bias's levelling error through the dip, the
    magnetometer noise, the declination) stays out of the test: it is there with a verified
    bias too, and for a consumer IMU at a dip of 60 deg and more it alone is near 5 deg at 3
    sigma.

    Parameters
    ----------
    result : AhrsResult
        Of the complementary filter (the Kalman filter estimates the biases: no finding).
    limit : float
        [rad] (``ahrs.heading_limit``).

    Returns
    -------
    list of IntegrityEvent
        Empty, or one of severity error (type ``heading_uncertain``) naming the refused
        levelling, the predicted heading error and ``--method kf``.
    """
    from insproc.integrity.events import IntegrityEvent
    from insproc.nav.ahrs import LEVEL_USED

    start = result.info.get("gyro_bias_start") or {}
    if result.sigma_start_bias is None or start.get("verified", True) or not len(result.time):
        return []
    predicted = HEADING_SIGMAS * result.sigma_start_bias[:, 2]
    k = int(np.argmax(predicted))
    if not predicted[k] > limit:
        return []
    t = result.time
    # the longest stretch without a used levelling update up to that epoch
    refused = (result.level_status[:k + 1] != LEVEL_USED).astype(np.int8)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], refused, [0]])))
    starts, ends = edges[::2], np.minimum(edges[1::2], k)
    best, span = 0.0, (float(t[0]), float(t[0]))
    if starts.size:
        j = int(np.argmax(t[ends] - t[starts]))
        span = (float(t[starts[j]]), float(t[ends[j]]))
        best = span[1] - span[0]
    beyond = predicted > limit
    first, last = int(np.argmax(beyond)), int(len(beyond) - 1 - np.argmax(beyond[::-1]))
    detail = (f"complementary filter: the gyro biases were not measured at rest and the "
              f"levelling was refused for {best:.0f} s ({span[0]:.1f} .. {span[1]:.1f} s, a "
              f"manoeuvre); the unknown bias may leave {math.degrees(predicted[k]):.1f} deg of "
              f"heading error at {HEADING_SIGMAS:g} sigma ({t[k]:.1f} s), beyond "
              f"ahrs.heading_limit {math.degrees(limit):g} deg: use --method kf, which "
              f"estimates the gyro biases")
    return [IntegrityEvent(sensor="imu", channel="gyro", t_start=float(t[first]),
                           t_end=float(t[last]), type="heading_uncertain", severity="error",
                           action="flagged", detail=detail, samples=int(beyond.sum()))]


def still_samples(config: RunConfig, imu: ImuData, settings: AhrsSettings) -> np.ndarray:
    """Rest flags for the gyro-bias start: the alignment's stationary test
    (:func:`insproc.pipeline.align.stationary_samples`, the zupt.* keys) with thresholds no
    lower than the IMU's noise needs at rest (:func:`insproc.nav.ahrs.still_thresholds`)."""
    from insproc.nav.ahrs import still_thresholds
    from insproc.pipeline.align import stationary_samples

    accel, gyro = still_thresholds(settings, imu.sample_interval)
    return stationary_samples(config, imu, accel_threshold=accel, gyro_threshold=gyro)


def gait_windows(config: RunConfig, imu: ImuData, options: dict[str, Any]) -> np.ndarray:
    """Windows over whole gait cycles for the gait-cycle levelling: the steps of ``insproc
    pdr``'s detector (the pdr.* detector keys; trunk peaks or a swinging limb's reversals)
    cut into windows of at least ``ahrs.gait_window`` inside walking bouts
    (:func:`insproc.nav.pdr.gait_windows`); none when the log holds no walk."""
    from insproc.nav import pdr
    from insproc.pipeline.pdr import detect_steps

    if len(imu) < 10:
        return np.zeros((0, 2))
    steps, _, det = detect_steps(config, imu)
    return pdr.gait_windows(steps.time, min_duration=options["gait_window"],
                            max_interval=det.max_interval_s)


def _field_reference(config: RunConfig, have_position: bool,
                     t_imu_s=None) -> tuple[FieldReference, float, str]:
    """The reference field, its declination sigma and a note of where it came from; the date
    of the WMM is ``time.date``, else that of the IMU time stamps when they are a wall clock
    (:func:`insproc.pipeline.align.log_date`)."""
    from insproc import geomagnetic
    from insproc.pipeline.align import DECLINATION_SIGMA_DEFAULT, declination_for, log_date

    date, _ = log_date(config, t_imu_s)
    if have_position and date is not None:
        L, lam, h = config.init.L_b, config.init.lambda_b, config.init.h_b
        D, sigma_D, source, wmm = declination_for(config, L, lam, h, t_imu_s)
        if wmm is None:
            wmm = geomagnetic.geomagnetic_field(L, lam, h, date)
        return (FieldReference(declination=D, intensity=wmm.intensity, inclination=wmm.inclination),
                sigma_D, f"intensity and inclination from {wmm.describe()}; declination from {source}")
    choice = config["mag.declination_source"]
    if choice == "wmm":
        raise ConfigError("mag.declination_source: wmm needs the position and the date of the log",
                          source="time.date" if have_position else "init.position",
                          hint="give init.position and time.date, or mag.declination_source: config")
    return (FieldReference(declination=float(config["mag.declination"])),
            float(DECLINATION_SIGMA_DEFAULT),
            "declination from mag.declination ("
            + ("configured" if isinstance((config.raw or {}).get("mag"), dict)
               and "declination" in config.raw["mag"] or float(config["mag.declination"]) != 0.0
               else "default 0, not configured")
            + "); intensity and inclination learned from the initial window")


def _output_every(imu: ImuData, rate: float | None) -> int:
    if rate is None or len(imu) < 2:
        return 1
    imu_rate = 1.0 / imu.sample_interval
    if rate > imu_rate * 1.0001:
        raise ConfigError(f"output rate {rate:g} Hz is above the IMU rate ({imu_rate:.6g} Hz)",
                          source="output.rate")
    return max(1, int(round(imu_rate / rate)))


def run_ahrs_log(config: RunConfig, options: dict[str, Any], imu: ImuData,
                 mag: MagData | None) -> AhrsRun:
    """Run the configured AHRS on loaded IMU and magnetometer data.

    The gyro biases start from a still window at the start of the log when the stationary
    test (:func:`still_samples`) and :func:`insproc.nav.ahrs.gyro_bias_start` verify one
    (the complementary filter: else from the first one later in the log); the bias
    estimates are then checked against the grade (:func:`bias_findings`, with the
    ``integrity.guard*`` keys of ``insproc run``) and a complementary filter's heading
    against ``ahrs.heading_limit`` (:func:`heading_findings`), and the findings go to
    ``AhrsRun.findings`` and ``info["guard"]`` (the verdict, ``ok`` or ``suspect``, as in a
    run's integrity.json).

    Raises
    ------
    ConfigError
        No noise model (``imu.grade``), bad settings.
    DataError
        Too few IMU samples in the time window, no magnetometer sample inside the IMU's span.
    """
    from insproc.pipeline.run import guard_record, guard_thresholds, imu_spec

    spec = imu_spec(config)
    settings = ahrs_settings(config, options, spec)
    imu = imu.between(config.start, config.end)
    if len(imu) < 2 or imu.duration < settings.init_window:
        raise DataError(f"{len(imu)} IMU samples ({imu.duration:.3g} s) in the time window; the "
                        f"AHRS needs at least the initial window of {settings.init_window:g} s",
                        imu.source, hint="check time.start / time.end and the log")
    notes: list[str] = []
    if mag is not None:
        mag = mag.between(imu.time[0], imu.time[-1])
        if len(mag) == 0:
            raise DataError("no magnetometer sample inside the IMU log's time span "
                            f"({imu.time[0]:.3f} .. {imu.time[-1]:.3f} s)", mag.source,
                            hint="the two logs must share one time base")
        if mag.time[0] > imu.time[0] + settings.init_window + 1.0:
            notes.append(f"the magnetometer starts {mag.time[0] - imu.time[0]:.1f} s after the IMU: "
                         "the initial heading comes from its first samples")
    else:
        notes.append("no magnetometer: the heading is carried by the gyros from "
                     + ("init.attitude" if config.init.euler is not None else "0"))
    have_position = config.init.has_position
    field_ref, sigma_D, field_note = _field_reference(config, have_position, imu.time)
    if mag is not None and mag.direction_only:
        # unit vectors: the magnetic heading and the dip only; they are given the model's
        # intensity (or a nominal one) so that mag.sigma [T] weighs them; the intensity test
        # then passes whatever the true field's magnitude (it has nothing to test)
        F = field_ref.intensity if field_ref.intensity is not None else NOMINAL_INTENSITY_T
        mag = mag.with_intensity(F)
        notes.append(f"the magnetometer gives unit vectors (direction only): scaled to "
                     f"{F * 1e6:.4g} uT, no field-magnitude test")
    hard = None if config["mag.hard_iron"] is None else np.asarray(config["mag.hard_iron"], float)
    soft = None if config["mag.soft_iron"] is None else np.asarray(config["mag.soft_iron"], float)
    L_b = config.init.L_b if (have_position and options["earth_rate"]) else None
    init_euler = None if config.init.euler is None else np.asarray(config.init.euler, float)
    every = _output_every(imu, config.output_rate)
    still = still_samples(config, imu, settings) if settings.init_gyro_bias else None
    gait = gait_windows(config, imu, options) if options["gait_levelling"] else None
    result = run_ahrs(imu, mag, settings, field_ref=field_ref, hard_iron=hard, soft_iron=soft,
                      L_b=L_b, init_euler=init_euler, declination_sigma=sigma_D,
                      output_every=every, still=still, gait_windows=gait)
    findings = []
    if config["integrity.guard"]:
        findings = bias_findings(result, spec, guard_thresholds(config)) \
            + heading_findings(result, options["heading_limit"])
    info = {
        **result.info,
        "reference_field": field_note if mag is not None else None,
        "mag_calibration": ("hard iron" if hard is not None else "")
        + (" + " if hard is not None and soft is not None else "")
        + ("soft iron" if soft is not None else "") or "none configured (mag.hard_iron, mag.soft_iron)",
        "output_every_imu_samples": every,
        "notes": notes,
        "heading_from_start_bias": None if result.sigma_start_bias is None else {
            "max_deg": math.degrees(HEADING_SIGMAS * float(np.max(result.sigma_start_bias[:, 2]))),
            "sigmas": HEADING_SIGMAS, "limit_deg": math.degrees(options["heading_limit"]),
            "tested": not result.info["gyro_bias_start"]["verified"]},
        "guard": guard_record(config, findings),
    }
    return AhrsRun(result=result, settings=settings, info=info, findings=findings)


# ============================================================================================
# outputs: the attitude table, errors against a reference, the report


def attitude_table(result: AhrsResult) -> dict[str, np.ndarray]:
    """attitude.csv columns: time [s]; roll, pitch, yaw and their 1-sigma [deg] (yaw in
    [-180, 180)); level_used, mag_used (0/1); gyro_bias_x/y/z [rad/s]; accel_bias_x/y/z
    [m/s^2] (SI, as the data contract's bias columns)."""
    deg = np.degrees(result.euler)
    sig = np.degrees(result.sigma_euler)
    cols: dict[str, np.ndarray] = {"time": result.time}
    for i, name in enumerate(("roll", "pitch", "yaw")):
        cols[name] = deg[:, i]
    for i, name in enumerate(("roll", "pitch", "yaw")):
        cols[f"sigma_{name}"] = sig[:, i]
    cols["level_used"] = result.level_used.astype(bool)
    cols["mag_used"] = result.mag_used.astype(bool)
    for i, a in enumerate("xyz"):
        cols[f"gyro_bias_{a}"] = result.b_g[:, i]
    for i, a in enumerate("xyz"):
        cols[f"accel_bias_{a}"] = result.b_a[:, i]
    return cols


def high_dynamic_mask(time: np.ndarray, reference: Trajectory, *, rate_threshold: float,
                      accel_threshold: float) -> np.ndarray:
    """Epochs of high dynamics by the reference: body rate above ``rate_threshold`` [rad/s]
    or ``| |a - g| - g |`` (the specific-force magnitude from the reference's velocity
    against gravity, eq. 43) above ``accel_threshold`` [m/s^2], at ``time``."""
    from insproc import earth
    from insproc.report.metrics import body_rate_from_attitude

    w = np.linalg.norm(body_rate_from_attitude(reference.time, reference.C_b_n), axis=1)
    a_n = np.gradient(reference.v_eb_n, reference.time, axis=0) if len(reference) > 2 \
        else np.zeros_like(reference.v_eb_n)
    g_n = earth.gravity_ned(reference.L_b, reference.h_b)
    df = np.abs(np.linalg.norm(a_n - g_n, axis=1) - np.linalg.norm(g_n, axis=1))
    hd = (w > rate_threshold) | (df > accel_threshold)
    return np.interp(time, reference.time, hd.astype(float)) > 0.5


def attitude_errors(result: AhrsResult, reference: Trajectory, *,
                    rate_threshold: float = math.radians(2.0),
                    accel_threshold: float = 0.3) -> dict[str, Any]:
    """Roll, pitch and yaw errors of the result against a reference trajectory.

    The reference is interpolated at the result's epochs inside its span
    (:func:`insproc.report.metrics.interpolate_trajectory`); errors are Euler-angle
    differences with roll and yaw wrapped to [-180, 180) deg.  Statistics (mean, std, RMS,
    largest magnitude, fraction inside 1/2/3 sigma) over all compared epochs, over the
    high-dynamic ones (:func:`high_dynamic_mask`) and over the quiet rest.

    Returns
    -------
    dict
        ``{"info": {...}, "stats": {"all"|"high_dynamic"|"quiet": {"roll"|"pitch"|"yaw": ...}},
        "time": (k,), "error_deg": (k, 3), "sigma_deg": (k, 3), "high_dynamic": (k,)}``.

    Raises
    ------
    DataError
        The reference covers less than half of the result's epochs.
    """
    from insproc.report.metrics import axis_stats, euler_error, inside_sigma, interpolate_trajectory

    t = result.time
    inside = (t >= reference.time[0]) & (t <= reference.time[-1])
    if inside.sum() < max(2, 0.5 * t.size):
        raise DataError(f"the reference ({reference.time[0]:.3f} .. {reference.time[-1]:.3f} s) covers "
                        f"{int(inside.sum())} of the {t.size} attitude epochs "
                        f"({t[0]:.3f} .. {t[-1]:.3f} s)", reference.source,
                        hint="the reference must share the logs' time base and span")
    ref = interpolate_trajectory(reference, t[inside])
    err = euler_error(result.C_b_n[inside], ref.C_b_n)
    sig = result.sigma_euler[inside]
    hd = high_dynamic_mask(t[inside], reference, rate_threshold=rate_threshold,
                           accel_threshold=accel_threshold)
    stats: dict[str, Any] = {}
    for name, sel in (("all", np.ones(hd.shape, bool)), ("high_dynamic", hd), ("quiet", ~hd)):
        group: dict[str, Any] = {"epochs": int(sel.sum())}
        for i, ax in enumerate(("roll", "pitch", "yaw")):
            d = axis_stats(err[sel, i], "deg", 180.0 / math.pi)
            d.update(inside_sigma(err[sel, i], sig[sel, i]))
            group[ax] = d
        stats[name] = group
    return {
        "info": {"reference_epochs": len(reference), "compared_epochs": int(inside.sum()),
                 "attitude_epochs": int(t.size),
                 "high_dynamic_definition": f"reference body rate above {math.degrees(rate_threshold):g} "
                 f"deg/s or ||f| - g| above {accel_threshold:g} m/s^2"},
        "stats": stats,
        "time": t[inside],
        "error_deg": np.degrees(err),
        "sigma_deg": np.degrees(sig),
        "high_dynamic": hd,
    }


def attitude_figure(fig, result: AhrsResult):
    """Roll and pitch, yaw [deg] against time, with the updates used marked under them."""
    from insproc.report.figures import COLORS, decimate_index

    t0 = float(result.time[0])
    t = result.time - t0
    deg = np.degrees(result.euler)
    ax1 = fig.add_subplot(3, 1, 1)
    for i, name in enumerate(("roll", "pitch")):
        idx = decimate_index(deg[:, i])
        ax1.plot(t[idx], deg[idx, i], color=COLORS[i], lw=1.0, label=name)
    ax1.set_ylabel("roll, pitch [deg]")
    ax1.set_title("Attitude of the AHRS")
    ax2 = fig.add_subplot(3, 1, 2, sharex=ax1)
    yaw = deg[:, 2].copy()
    yaw[1:][np.abs(np.diff(yaw)) > 180.0] = np.nan          # no line across a wrap
    idx = np.union1d(decimate_index(yaw), np.flatnonzero(np.isnan(yaw))[:500])
    ax2.plot(t[idx], yaw[idx], color=COLORS[2], lw=1.0, label="yaw")
    ax2.set_ylabel("yaw [deg]")
    ax3 = fig.add_subplot(3, 1, 3, sharex=ax1)
    for row, (flag, name, color) in enumerate(((result.level_used, "levelling used", COLORS[0]),
                                                (result.mag_used, "magnetometer used", COLORS[1]))):
        idx = decimate_index(flag.astype(float))
        ax3.fill_between(t[idx], row, row + 0.8 * flag[idx], step="post", color=color, lw=0,
                         label=name)
    ax3.set_yticks([0.4, 1.4], ["level", "mag"])
    ax3.set_ylim(-0.1, 1.9)
    ax3.set_xlabel(f"time since {t0:.3f} s [s]")
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right", ncol=3)
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.08, top=0.92, hspace=0.35)
    return fig


def attitude_error_figure(fig, errors: dict[str, Any]):
    """Roll, pitch and yaw error [deg] against time with the +-3 sigma envelope, high-dynamic
    epochs shaded."""
    from insproc.report.figures import COLORS, decimate_index

    t0 = float(errors["time"][0])
    t = errors["time"] - t0
    err, sig, hd = errors["error_deg"], errors["sigma_deg"], errors["high_dynamic"]
    edges = np.flatnonzero(np.diff(np.concatenate([[0], hd.astype(int), [0]])))
    spans = list(zip(edges[::2], edges[1::2]))
    ax0 = None
    for i, name in enumerate(("roll", "pitch", "yaw")):
        ax = fig.add_subplot(3, 1, i + 1, sharex=ax0)
        ax0 = ax0 or ax
        idx = decimate_index(err[:, i])
        s = sig[:, i]
        if np.any(np.isfinite(s)):
            j = np.union1d(idx, decimate_index(np.nan_to_num(s)))
            ax.fill_between(t[j], -3 * s[j], 3 * s[j], color=COLORS[5], alpha=0.3, lw=0,
                            label="±3σ")
        ax.plot(t[idx], err[idx, i], color=COLORS[i], lw=1.0, label=f"{name} error")
        for k, (a, b) in enumerate(spans):
            ax.axvspan(t[a], t[min(b, len(t) - 1)], color="#000000", alpha=0.08, lw=0,
                       label="high dynamics" if k == 0 else None)
        ax.axhline(0.0, color="black", lw=0.6)
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right", ncol=3)
        if i == 0:
            ax.set_title("Attitude error (AHRS - reference, roll and yaw wrapped)")
    ax.set_xlabel(f"time since {t0:.3f} s [s]")
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.08, top=0.92, hspace=0.35)
    return fig


def _num(x: Any, digits: int = 3) -> str:
    if x is None or not math.isfinite(float(x)):
        return "–"
    return f"{float(x):.{digits}f}"


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(float(value)) else None
    return value


@dataclass(frozen=True, eq=False)
class AttitudeReport(Report):
    """The report of an AHRS run (the documents of :class:`insproc.report.document.Report`
    with an attitude-only content)."""

    def summary_lines(self) -> list[str]:
        s = self.sections
        a = s["attitude"]
        lines = [f"attitude: {a['epochs']} epochs, {_num(a['start_s'])} .. {_num(a['end_s'])} s "
                 f"({self.info.get('method')})",
                 f"levelling updates used {s['updates']['levelling']['used']}, gated "
                 f"{s['updates']['levelling']['gated']}, rejected {s['updates']['levelling']['rejected']}; "
                 f"magnetometer used {s['updates']['magnetometer']['used']}, field test failed "
                 f"{s['updates']['magnetometer']['field_test_failed']}, rejected "
                 f"{s['updates']['magnetometer']['rejected']}"]
        gait = s["updates"].get("gait")
        if gait and gait.get("windows") and gait.get("applied"):
            lines[1] += (f"; gait cycles used {gait['used']} of {gait['windows']} (turning "
                         f"{gait['turning']}, rejected {gait['rejected']})")
        comp = s.get("errors")
        if comp is not None:
            for group, label in (("all", "all epochs"), ("high_dynamic", "high dynamics")):
                g = comp["stats"][group]
                if g["epochs"]:
                    lines.append(f"{label} ({g['epochs']}): roll/pitch/yaw RMS "
                                 f"{_num(g['roll']['rms_deg'])}/{_num(g['pitch']['rms_deg'])}/"
                                 f"{_num(g['yaw']['rms_deg'])} deg, max "
                                 f"{_num(g['roll']['max_abs_deg'])}/{_num(g['pitch']['max_abs_deg'])}/"
                                 f"{_num(g['yaw']['max_abs_deg'])} deg")
        return lines[:5]

    def _blocks(self) -> list[tuple]:
        s = self.sections
        b: list[tuple] = [("h1", self.title),
                          ("p", f"{self.created_utc}. Attitude of the body (IMU) frame w.r.t. NED, "
                                "roll, pitch, yaw in degrees; errors are AHRS minus reference.")]
        b += [("h2", "Summary"), ("ul", self.summary_lines())]
        rows = []
        for key, value in self.info.items():
            if isinstance(value, dict):
                for k2, v2 in value.items():
                    rows.append([f"{key}.{k2}", _cell(v2)])
            else:
                rows.append([key, _cell(value)])
        b += [("h2", "Run"), ("table", ["item", "value"], rows)]
        comp = s.get("errors")
        if comp is not None:
            b += [("h2", "Errors against the reference"),
                  ("p", f"{comp['info']['compared_epochs']} of {comp['info']['attitude_epochs']} "
                        f"epochs compared; high dynamics: {comp['info']['high_dynamic_definition']}.")]
            rows = []
            for group in ("all", "high_dynamic", "quiet"):
                g = comp["stats"][group]
                for ax in ("roll", "pitch", "yaw"):
                    d = g[ax]
                    rows.append([group.replace("_", " "), ax, g["epochs"], _num(d["mean_deg"]),
                                 _num(d["std_deg"]), _num(d["rms_deg"]), _num(d["max_abs_deg"]),
                                 _pct(d["within_1_sigma"]), _pct(d["within_3_sigma"])])
            b.append(("table", ["epochs", "axis", "count", "mean [deg]", "std [deg]", "RMS [deg]",
                                "max |.| [deg]", "within 1σ", "within 3σ"], rows))
        if self.figures:
            b.append(("h2", "Figures"))
            b += [("figure", f) for f in self.figures]
        return b


def _cell(v: Any) -> str:
    if isinstance(v, float):
        return _num(v, 4)
    if isinstance(v, (list, tuple)):
        return ", ".join(_num(x, 4) if isinstance(x, float) else str(x) for x in v)
    return "–" if v is None else str(v)


def _pct(x: Any) -> str:
    return "–" if x is None else f"{100.0 * float(x):.1f} %"


def attitude_report(run: AhrsRun, reference: Trajectory | None = None, *, figures: bool = True,
                    title: str = "insproc ahrs", dpi: int = 100) -> AttitudeReport:
    """Statistics and figures of an AHRS run (errors only with a reference).

    Raises
    ------
    DataError
        The reference does not cover the run (see :func:`attitude_errors`).
    """
    from insproc.report.document import ReportFigure

    res = run.result
    errors = attitude_errors(res, reference) if reference is not None else None
    sections: dict[str, Any] = {
        "attitude": {"epochs": int(res.time.size), "start_s": float(res.time[0]),
                     "end_s": float(res.time[-1]),
                     "level_used_fraction": float(np.mean(res.level_used)),
                     "mag_used_fraction": float(np.mean(res.mag_used))},
        "updates": {"levelling": res.info["levelling_updates"],
                    "along_track": res.info.get("along_track_updates"),
                    "gait": res.info.get("gait_updates"),
                    "magnetometer": res.info["mag_updates"]},
        "errors": None if errors is None else {"info": errors["info"], "stats": errors["stats"]},
    }
    rendered: list = []
    if figures:
        from matplotlib.figure import Figure

        from insproc.report.figures import render_png

        specs = [("attitude", "Attitude", "Roll, pitch and yaw of the AHRS against time, and "
                  "when the levelling and the magnetometer were used.",
                  (11, 8), lambda f: attitude_figure(f, res))]
        if errors is not None:
            specs.append(("attitude_error", "Attitude error", "Roll, pitch and yaw error against "
                          "the reference with the AHRS's ±3σ; high-dynamic epochs shaded.",
                          (11, 8.5), lambda f: attitude_error_figure(f, errors)))
        for name, fig_title, caption, size, build in specs:
            fig = build(Figure(figsize=size, dpi=dpi))
            rendered.append(ReportFigure(name, fig_title, caption, render_png(fig, dpi=dpi)))
    return AttitudeReport(title=title, info=_jsonable(dict(run.info)), sections=_jsonable(sections),
                          comparison=None, figures=tuple(rendered),
                          created_utc=datetime.now(timezone.utc).isoformat(timespec="seconds"))


def with_method(options: dict[str, Any], method: str | None) -> dict[str, Any]:
    """The options with ``method`` replaced (None: unchanged)."""
    if method is None:
        return options
    if method not in METHODS:
        raise ConfigError(f"{method!r} is not one of {', '.join(METHODS)}", source="--method")
    return {**options, "method": method}

