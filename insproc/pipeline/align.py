"""Initial alignment of a run: which methods apply to this log, in which order.

The thresholds are the ``alignment.*`` keys (:class:`AlignLimits`), which the platform
presets set: a car levels over 5 s at rest and takes the course above 5 m/s as its heading;
a walker, a rover or a robot levels over 1-2 s (or over a quasi-static window found within
``alignment.search`` of the start; the run then starts there) and takes the course at
walking speed, its sigma the velocity sigma over the speed, averaged over a straight
stretch (``alignment.track_straightness``) and carried back through the gyros.

Stationary window at the start of the log (the stationary detector), levelling over it,
gyrocompassing when the IMU's gyros are good enough at this latitude (else the reason is
recorded), then, with a magnetometer log, the magnetic heading over the same window
(Groves 2015 eqs. 62-63), and otherwise the heading from the GNSS track: the course of the
GNSS velocities above a speed threshold (for a land vehicle without sideslip the heading),
carried back to the start of the log by the attitude the gyros integrate from the levelled
start, so that the run still starts at rest and uses the stationary period.  With wheel
odometry the course is taken only where the odometry's forward speed agrees with the GNSS
speed (reversed where it drives backwards); with ``alignment.course_heading: unknown`` (a
hand-held device swinging or in a pocket) not at all.  Last, the orientation that the IMU
messages carry (``ImuData.euler_reported``, a ROS driver's), with its covariance.  A log that
does not start at rest is aligned in motion (:func:`_align_in_motion`): the samples of a few
seconds resolved in the body frame of the alignment epoch by the gyros, roll and pitch from
their specific force less the acceleration the GNSS velocities show, the heading from the
courses of a straight stretch (else the magnetometer, else the messages' orientation); the
run starts there.

GNSS positions only
    A log without GNSS velocities (a NavSatFix without a twist, CSV position columns) gets
    the positions' least-squares slope (:mod:`insproc.sensors.gnss_track`) for the course, the
    speed tests and the in-motion levelling's acceleration, over the shortest span whose
    sigma is a third of ``alignment.track_min_speed`` (at most half
    ``alignment.track_window``), each velocity's sigma from the position sigma; the course
    sigma of a stretch counts their shared positions (:func:`_course_sigma`).

Magnetic heading
    The samples of the stationary window are calibrated with ``mag.hard_iron`` and
    ``mag.soft_iron`` when they are configured, levelled with the roll and pitch, and tested
    against the World Magnetic Model: the measured magnitude must be within
    ``mag.intensity_tolerance`` of the model's intensity and the dip within
    ``mag.dip_tolerance`` of its inclination.  When the test fails the reason goes to the
    notes and the GNSS track heading is tried instead.
Declination (``mag.declination_source``)
    The IMU time (GPS seconds of week) has no date, and the WMM needs one: ``time.date``.
    ``wmm``: the WMM at the position and ``time.date`` (an error without it); ``config``: the
    value of ``mag.declination``; ``auto`` (default): ``wmm`` when ``time.date`` is given,
    else ``config``.  Without ``time.date`` the anomaly test still runs, against the WMM at
    :data:`FIELD_CHECK_YEAR`: the main field's magnitude and dip change by well under 1 % and
    0.1 deg a year at most places, far inside the test's limits.
The position for the WMM is ``init.position`` when configured, else the GNSS fix nearest the
start of the log.

No heading
    When gyrocompassing is refused, the magnetometer is missing or refused and there is no
    GNSS track, the levelling still stands: :func:`align` with ``require_heading=False``
    (``insproc align``) returns roll and pitch with their sigmas, yaw null and
    ``heading_refused``, what each heading method lacked, and :func:`alignment_findings`
    makes that a finding (exit status 1).  A run cannot start without a heading:
    ``require_heading=True`` raises AlignmentError with the same line.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from insproc import geomagnetic
from insproc.earth import OMEGA_IE
from insproc.errors import AlignmentError, ConfigError
from insproc.estimation.detectors import stationary_mask
from insproc.nav.alignment import MagHeading, coarse_align, mag_heading_align
from insproc.pipeline.config import RunConfig
from insproc.timeseries import GnssData, ImuData, MagData

__all__ = ["align", "stationary_samples", "declination_for", "log_date", "no_heading_line", "heading_refusal",
           "alignment_findings", "tilt_findings", "rest_thresholds"]

#: Longest time a track heading is carried back to a stationary start by the gyros [s].
MAX_CARRY_S = 600.0
#: Heading sigma for the vehicle's sideslip and the IMU's mounting about the vertical [rad].
TRACK_SIDESLIP_SIGMA = np.radians(1.0)
#: Roll/pitch sigma for body motion inside the in-motion levelling window [rad].
MOTION_TILT_SIGMA = np.radians(0.5)
#: Blocks in which the direction of the specific force is tested over the stationary start [s].
STATIC_BLOCK_S = 1.0
#: Largest turn of the specific force from its direction at rest inside the window [rad].
STATIC_TILT_LIMIT = np.radians(0.3)
#: GNSS speed above which the vehicle is not at rest [m/s].
STATIC_GNSS_SPEED = 0.3
#: Shortest stationary start the fine alignment runs over [s].
MIN_FINE_S = 10.0
#: The fine alignment's heading replaces the coarse one when its sigma is below this share
#: of the coarse sigma (else the gyros did not see the Earth rate and it only adds drift).
FINE_HEADING_GAIN = 0.8
#: Fewest magnetometer samples in the stationary window for a magnetic heading.
MIN_MAG_SAMPLES = 5
#: Date of the WMM for the anomaly test when time.date is not given [decimal year].
FIELD_CHECK_YEAR = 2027.5
#: Assumed declination 1-sigma where no error model applies (configured value, WMM2010) [rad].
DECLINATION_SIGMA_DEFAULT = np.radians(0.5)
#: Assumed declination 1-sigma of a WMM extrapolated outside its life span [rad].
DECLINATION_SIGMA_EXTRAPOLATED = np.radians(1.0)
#: Share of the forward speed the wheel odometry must show of the GNSS speed for the course
#: to be taken along the body's x axis (less: the wheels slip, or the platform moves sideways).
ODOMETRY_AGREEMENT = 0.5
#: Period over which the residuals of a walker's courses are correlated (its gait's sway) [s].
TRACK_CORRELATION_S = 1.0
#: What the orientation of the IMU messages lacked, when the reader gives the field.
REPORTED_LACK = ("heading from the IMU messages' orientation not possible: none at the "
                 "alignment epoch (NaN)")


@dataclass(frozen=True)
class AlignLimits:
    """The alignment thresholds of a run (``alignment.*`` keys; SI).

    The platform presets carry them: a car levels over 5 s at rest and takes its heading
    from the course above 5 m/s; a walker, a rover or a robot over 1-2 s (or a quasi-static
    window found later) and from the course at walking speed, averaged over a straight
    stretch.
    """

    min_static: float = 5.0
    search: float = 60.0
    track_min_speed: float = 5.0
    track_window: float = 10.0
    track_straightness: float | None = None
    level_window: float = 2.0
    course_forward: bool = True
    reported_sigma: float = float(np.radians(10.0))
    #: window of the GNSS velocities when they are the positions' slope (0: the receiver's) [s]
    velocity_span: float = 0.0

    @classmethod
    def from_config(cls, config: RunConfig) -> "AlignLimits":
        return cls(min_static=float(config["alignment.min_static"]),
                   search=float(config["alignment.search"]),
                   track_min_speed=float(config["alignment.track_min_speed"]),
                   track_window=float(config["alignment.track_window"]),
                   track_straightness=None if config["alignment.track_straightness"] is None
                   else float(config["alignment.track_straightness"]),
                   level_window=float(config["alignment.level_window"]),
                   course_forward=config["alignment.course_heading"] == "forward",
                   reported_sigma=float(config["alignment.reported_sigma"]))


def rest_thresholds(spec, sample_interval: float) -> tuple[float, float]:
    """Stationary-test thresholds that the IMU's own output passes at rest [m/s^2], [rad/s].

    At rest the test's statistics (:mod:`insproc.estimation.detectors`) are the spread of the
    specific force, ``sqrt(3 (S_a / dt + q_a^2 / 12))`` for white noise of PSD ``S_a`` sampled
    every ``dt`` and a quantization step ``q_a``, and the RMS angular rate, likewise from
    ``S_g`` and ``q_g``, plus the Earth rate.  The thresholds are twice the noise terms (the
    windowed estimates scatter): a consumer IMU at 100 Hz with 0.1 m/s^2 steps passes its
    own rest at 0.35 m/s^2, where a platform preset's 0.2 m/s^2 flags a quarter of it as
    moving.  The configured zupt.* thresholds are raised to these, never lowered.
    """
    dt = float(sample_interval)
    if not (np.isfinite(dt) and dt > 0.0):
        return 0.0, 0.0
    q_a = float(np.max(getattr(spec, "accel_quantization", 0.0)))
    q_g = float(np.max(getattr(spec, "gyro_quantization", 0.0)))
    accel = 2.0 * np.sqrt(3.0 * (float(np.max(spec.accel_noise_psd)) / dt + q_a**2 / 12.0))
    gyro = 2.0 * np.sqrt(3.0 * (float(np.max(spec.gyro_noise_psd)) / dt + q_g**2 / 12.0)) + OMEGA_IE
    return float(accel), float(gyro)


def stationary_samples(config: RunConfig, imu: ImuData, gnss: GnssData | None = None, *,
                       accel_threshold: float | None = None,
                       gyro_threshold: float | None = None) -> np.ndarray:
    """Per-sample rest flags from the configured stationary detector (zupt.* keys).

    ``accel_threshold`` [m/s^2] and ``gyro_threshold`` [rad/s] raise the configured
    thresholds to at least these (e.g. to what the IMU's noise needs at rest).

    With ``gnss`` (velocities), samples within one GNSS interval of an epoch whose horizontal
    speed exceeds STATIC_GNSS_SPEED and 3 times its sigma are not at rest whatever the IMU shows: a
    gentle pull-away barely changes the specific force's spread, and zero-velocity updates
    applied while the vehicle moves hold the solution back (its speed then stays below
    zupt.max_speed, so nothing else stops them) until the GNSS updates fail their gate.
    """
    f_b, w_b = imu.as_rates()
    still = stationary_mask(imu.time, f_b, w_b, window_s=config["zupt.window"],
                            accel_threshold=max(config["zupt.accel_threshold"],
                                                accel_threshold or 0.0),
                            gyro_threshold=max(config["zupt.gyro_threshold"],
                                               gyro_threshold or 0.0))
    if gnss is None or gnss.v_ea_n is None or len(gnss) < 2 or not still.any():
        return still
    speed = np.linalg.norm(np.nan_to_num(gnss.v_ea_n[:, :2], nan=0.0), axis=1)
    sv = np.full(len(gnss), 0.1) if gnss.sigma_v_n is None else \
        np.nan_to_num(np.linalg.norm(gnss.sigma_v_n[:, :2], axis=1), nan=0.1)
    moving = gnss.time[speed > np.maximum(STATIC_GNSS_SPEED, 3.0 * sv)]
    if moving.size == 0:
        return still
    dt_g = float(np.median(np.diff(gnss.time)))
    lo = np.searchsorted(imu.time, moving - dt_g, side="left")
    hi = np.searchsorted(imu.time, moving + dt_g, side="right")
    cover = np.zeros(imu.time.size + 1, dtype=np.int64)
    np.add.at(cover, lo, 1)
    np.add.at(cover, hi, -1)
    return still & ~(np.cumsum(cover[:-1]) > 0)


def _wmm_position(config: RunConfig, imu: ImuData, gnss: GnssData | None) -> tuple[float, float] | None:
    """Longitude [rad] and ellipsoidal height [m] for the WMM: init.position, else the GNSS fix
    nearest the start of the log; None when neither is there."""
    if config.init.has_position:
        return float(config.init.lambda_b), float(config.init.h_b)
    if gnss is not None and len(gnss):
        j = int(np.argmin(np.abs(gnss.time - imu.time[0])))
        return float(gnss.lambda_a[j]), float(gnss.h_a[j])
    return None


def log_date(config: RunConfig, t_imu_s=None) -> tuple[float | None, str]:
    """The date of the log [decimal year] and where it comes from: ``time.date``, else the
    IMU time stamps when their time base is a wall clock (Unix time, or continuous GPS
    seconds since 1980-01-06; :func:`insproc.sensors.inspect.time_base` decides, and GPS
    seconds of week or a clock from 0 give no date); (None, reason) without one.

    Parameters
    ----------
    config : RunConfig
    t_imu_s : array_like or float, optional
        IMU times [s] as read (first and last are used).
    """
    date = config["time.date"]
    if date is not None:
        return float(date), "time.date"
    if t_imu_s is None:
        return None, "no time.date"
    from insproc.sensors.inspect import GPS_EPOCH_UNIX_S, gps_utc_offset, time_base

    t = np.atleast_1d(np.asarray(t_imu_s, dtype=float))
    t = t[np.isfinite(t)]
    if t.size == 0:
        return None, "no time.date"
    tb = time_base(float(t[0]), float(t[-1]), False, "s")
    if tb.decided and tb.value == "unix":
        return (geomagnetic.decimal_year_from_unix(float(t[0])),
                "the IMU time stamps (Unix time)")
    if tb.decided and tb.value == "gps":
        unix = float(t[0]) + GPS_EPOCH_UNIX_S
        return (geomagnetic.decimal_year_from_unix(unix - gps_utc_offset(unix)),
                "the IMU time stamps (GPS time)")
    return None, f"no time.date, and the IMU time stamps carry no date ({tb.value})"


def declination_for(config: RunConfig, L_b: float, lambda_b: float | None,
                    h_b: float | None, t_imu_s=None
                    ) -> tuple[float, float, str, geomagnetic.GeomagneticField | None]:
    """The declination of the magnetic heading as configured (``mag.declination_source``).

    Parameters
    ----------
    config : RunConfig
    L_b, lambda_b : float
        Latitude and longitude [rad] (lambda_b may be None when the WMM is not needed).
    h_b : float
        Ellipsoidal height [m].
    t_imu_s : array_like, optional
        IMU times [s]: the date when ``time.date`` is not given (:func:`log_date`).

    Returns
    -------
    declination : float
        [rad], east positive.
    sigma : float
        Its 1-sigma [rad]: the WMM error model, else an assumed value.
    source : str
        Where it came from, for the record.
    field : GeomagneticField or None
        The WMM field at ``time.date`` when it was used.

    Raises
    ------
    ConfigError
        ``wmm`` without ``time.date``, or the WMM needed and no longitude known.
    """
    choice = config["mag.declination_source"]
    date, date_from = log_date(config, t_imu_s)
    if choice == "auto":
        choice = "wmm" if date is not None else "config"
    if choice == "config":
        raw_mag = (getattr(config, "raw", None) or {}).get("mag")
        configured = (isinstance(raw_mag, dict) and "declination" in raw_mag) or \
            float(config["mag.declination"]) != 0.0
        return (float(config["mag.declination"]), float(DECLINATION_SIGMA_DEFAULT),
                "mag.declination (configured)" if configured else
                "mag.declination (default 0, not configured)", None)
    if date is None:
        raise ConfigError("mag.declination_source: wmm needs the date of the log", source="time.date",
                          hint="give time.date (YYYY-MM-DD), or mag.declination_source: config")
    if lambda_b is None or h_b is None:
        raise ConfigError("the World Magnetic Model needs the position of the log", source="init.position",
                          hint="give init.position or a GNSS log, or mag.declination_source: config")
    wmm = geomagnetic.geomagnetic_field(L_b, lambda_b, h_b, date)
    sigma = wmm.declination_sigma
    if sigma is None:
        sigma = DECLINATION_SIGMA_DEFAULT if wmm.within_validity else DECLINATION_SIGMA_EXTRAPOLATED
    source = (f"{wmm.model} at {np.degrees(L_b):.4f}, {np.degrees(lambda_b):.4f} deg, {h_b:.0f} m "
              f"on {date:.3f} ({date_from})")
    return float(wmm.declination), float(sigma), source, wmm


def _mag_heading(config: RunConfig, imu: ImuData, gnss: GnssData | None, mag: MagData,
                 window: tuple[float, float], roll: float, pitch: float, tilt_sigma: float,
                 L_b: float, m_b: np.ndarray | None = None) -> tuple[dict, MagHeading | None, list[str]]:
    """Magnetic heading over the stationary window: (record entries, MagHeading or None, notes).

    ``m_b``: the samples to use instead of those inside the window (in motion: resolved in
    the body frame of the alignment epoch)."""
    notes: list[str] = []
    rec: dict = {}
    samples = mag.m_b[(mag.time >= window[0]) & (mag.time <= window[1])] if m_b is None else m_b
    n = int(samples.shape[0])
    rec["mag_samples"] = n
    if n < MIN_MAG_SAMPLES:
        notes.append(f"magnetic heading not possible: {n} magnetometer samples in the stationary "
                     f"window {window[0]:.3f} .. {window[1]:.3f} s (at least {MIN_MAG_SAMPLES} needed)")
        return rec, None, notes
    pos = _wmm_position(config, imu, gnss)
    lam, h = (None, None) if pos is None else pos
    D, sigma_D, source, wmm = declination_for(config, L_b, lam, h, imu.time)
    rec["declination_deg"] = float(np.degrees(D))
    rec["declination_source"] = source
    rec["sigma_declination_deg"] = float(np.degrees(sigma_D))
    check_against = ""
    if wmm is None and pos is not None:
        wmm = geomagnetic.geomagnetic_field(L_b, lam, h, FIELD_CHECK_YEAR)
        check_against = (f"{wmm.model} at {FIELD_CHECK_YEAR:g} (time.date not given; the field's "
                         "magnitude and dip change slowly)")
    elif wmm is not None:
        check_against = f"{wmm.model} at {wmm.decimal_year:.3f}"
    if wmm is None:
        notes.append("magnetic heading rejected: no position for the field model, so the field "
                     "cannot be tested for anomalies (give init.position)")
        return rec, None, notes
    if wmm.warning:
        notes.append(f"World Magnetic Model: {wmm.warning}")
    hard, soft = config["mag.hard_iron"], config["mag.soft_iron"]
    direction_only = bool(getattr(mag, "direction_only", False))
    intensity_tolerance = config["mag.intensity_tolerance"]
    if direction_only:
        # unit vectors (a driver that normalises the field): the direction gives the heading
        # and the dip test; the magnitude was never measured, so the intensity test and an
        # iron calibration (in flux density) do not apply
        norm = np.linalg.norm(samples, axis=1, keepdims=True)
        samples = samples / np.where(norm > 0.0, norm, 1.0) * wmm.intensity
        hard = soft = None
        intensity_tolerance = np.inf
        notes.append("magnetometer gives directions only (unit vectors): the heading and the dip "
                     "test use them, the field-magnitude test and mag.hard_iron / mag.soft_iron "
                     "do not apply")
    parts = [name for name, v in (("hard iron", hard), ("soft iron", soft)) if v is not None]
    rec["mag_calibration"] = (" + ".join(parts) + " (mag.hard_iron, mag.soft_iron)") if parts else \
        ("not applicable: directions only" if direction_only
         else "none configured (mag.hard_iron, mag.soft_iron)")
    res = mag_heading_align(samples, roll, pitch, declination=D,
                            model_intensity=wmm.intensity, model_inclination=wmm.inclination,
                            tilt_sigma=tilt_sigma, declination_sigma=sigma_D,
                            hard_iron=None if hard is None else np.asarray(hard),
                            soft_iron=None if soft is None else np.asarray(soft),
                            intensity_tolerance=intensity_tolerance,
                            dip_tolerance=config["mag.dip_tolerance"])
    rec["mag_field_check"] = {
        "ok": res.ok,
        "model": check_against,
        "intensity_uT": res.intensity * 1e6,
        "model_intensity_uT": wmm.intensity * 1e6,
        "intensity_difference_percent": (res.intensity / wmm.intensity - 1.0) * 100.0,
        "intensity_tolerance_percent": None if direction_only else
        round(config["mag.intensity_tolerance"] * 100.0, 9),
        "dip_deg": float(np.degrees(res.inclination)),
        "model_inclination_deg": float(np.degrees(wmm.inclination)),
        "dip_difference_deg": float(np.degrees(res.inclination - wmm.inclination)),
        "dip_tolerance_deg": round(float(np.degrees(config["mag.dip_tolerance"])), 9),
        "noise_uT": res.noise_sd * 1e6,
    }
    rec["mag_heading_deg"] = float(np.degrees(res.yaw))
    rec["sigma_mag_heading_deg"] = float(np.degrees(res.sigma_yaw))
    if not res.ok:
        bad = [t.removesuffix(": anomaly") for t in res.notes if t.endswith(": anomaly")]
        notes.append("magnetic heading rejected by the anomaly test against " + check_against + ": "
                     + "; ".join(bad)
                     + ("" if parts or direction_only else "; no magnetometer calibration is "
                        "configured (mag.hard_iron, mag.soft_iron)"))
        return rec, None, notes
    notes.append("magnetic field check passed: " + "; ".join(res.notes))
    return rec, res, notes


def _trim_static(imu: ImuData, f_b: np.ndarray, k: int,
                 gnss: GnssData | None) -> tuple[int, list[str]]:
    """Shorten the stationary start [0, k) to where the vehicle is really at rest.

    The stationary detector tests the specific force's magnitude and the angular rate, and a
    smooth straight acceleration barely changes the magnitude (1.5 m/s^2 ahead adds 0.11
    m/s^2 to g) while it tips the specific force by 9 deg: levelled over, it would tilt the
    alignment.  Two tests cut the window: the direction of the specific force, in blocks of
    STATIC_BLOCK_S, must stay within STATIC_TILT_LIMIT of the first blocks' mean; and the
    horizontal GNSS speed must stay below STATIC_GNSS_SPEED and 5 times its sigma (the window ends
    STATIC_BLOCK_S before the first faster epoch).
    """
    notes: list[str] = []
    if k < 2:
        return k, notes
    t = imu.time
    k0 = k
    if gnss is not None and gnss.v_ea_n is not None and len(gnss):
        speed = np.linalg.norm(np.nan_to_num(gnss.v_ea_n[:, :2], nan=0.0), axis=1)
        sv = np.full(len(gnss), 0.1) if gnss.sigma_v_n is None else \
            np.nan_to_num(np.linalg.norm(gnss.sigma_v_n[:, :2], axis=1), nan=0.1)
        limit = np.maximum(STATIC_GNSS_SPEED, 5.0 * sv)      # not a noise peak
        moving = np.flatnonzero((speed > limit) & (gnss.time >= t[0]) & (gnss.time < t[k - 1]))
        if moving.size:
            k = min(k, int(np.searchsorted(t, gnss.time[moving[0]] - STATIC_BLOCK_S)))
            if k < k0:
                notes.append(f"stationary start cut at {t[max(k - 1, 0)]:.3f} s: GNSS speed "
                             f"{speed[moving[0]]:.2f} m/s at {gnss.time[moving[0]]:.3f} s")
    dt = float(np.median(np.diff(t[:k]))) if k > 2 else 1.0
    per = max(1, int(round(STATIC_BLOCK_S / max(dt, 1e-6))))
    nb = k // per
    if nb >= 3:
        blocks = f_b[: nb * per].reshape(nb, per, 3).mean(axis=1)
        ref = blocks[: max(2, min(5, nb // 4))].mean(axis=0)
        u = blocks / np.linalg.norm(blocks, axis=1)[:, None]
        ang = np.arccos(np.clip(u @ (ref / np.linalg.norm(ref)), -1.0, 1.0))
        bad = np.flatnonzero(ang > STATIC_TILT_LIMIT)
        if bad.size:
            k_new = int(bad[0]) * per
            if k_new < k:
                notes.append(f"stationary start cut at {t[max(k_new - 1, 0)]:.3f} s: the specific "
                             f"force turned {np.degrees(ang[bad[0]]):.2f} deg (more than "
                             f"{np.degrees(STATIC_TILT_LIMIT):g} deg) from its direction at rest")
                k = k_new
    return k, notes


@dataclass
class _Track:
    """The GNSS track stretch whose courses give the heading."""

    idx: np.ndarray          # indices into the GNSS log
    speed: np.ndarray        # horizontal speeds [m/s]
    course: np.ndarray       # course of the body's x axis [rad] (reversed where it drove backwards)
    notes: list
    velocity_span: float = 0.0   # window of velocities from the positions' slope [s] (0: receiver's)


def _heading_change(imu: ImuData, f_b: np.ndarray, w_b: np.ndarray, search: float,
                    rate_bias: float = 0.0):
    """Heading change the gyros integrate from the start of the log, as a function of time.

    The angular rate about the body's down direction (the mean specific force over the
    first ``search`` seconds points up, ``d_b = -f/|f|``), less ``rate_bias`` [rad/s],
    integrated by trapezoids.  For the straightness test of a track stretch only: a tilted
    or swaying body makes it approximate, not the attitude of the alignment itself.
    """
    n = max(2, int(np.searchsorted(imu.time, imu.time[0] + max(search, 1.0))))
    f_mean = np.mean(f_b[:n], axis=0)
    d_b = -f_mean / max(float(np.linalg.norm(f_mean)), 1e-9)
    rate = w_b @ d_b - rate_bias
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(imu.time))])
    return lambda t: np.interp(t, imu.time, psi)


def _odometry_direction(odometry, gnss: GnssData, idx: np.ndarray,
                        speed: np.ndarray) -> tuple[np.ndarray, np.ndarray, str] | None:
    """Forward speeds of the wheel odometry at the track epochs, where they agree with the GNSS.

    Returns (kept indices into ``idx``, the sign of the forward speed there, a method line),
    None when the odometry covers none of the epochs.
    """
    v_x = odometry.v_b[:, 0]
    ok = np.isfinite(v_x)
    if np.count_nonzero(ok) < 2:
        return None
    t_o, v_o = odometry.time[ok], v_x[ok]
    t = gnss.time[idx]
    inside = (t >= t_o[0]) & (t <= t_o[-1])
    if not inside.any():
        return None
    v_at = np.interp(t, t_o, v_o)
    agree = inside & (np.abs(v_at) >= ODOMETRY_AGREEMENT * speed)
    keep = np.flatnonzero(agree)
    if keep.size == 0:
        return keep, np.zeros(0), ""
    sign = np.sign(v_at[keep])
    back = int(np.count_nonzero(sign < 0))
    line = (f"the wheel odometry's forward speed ({np.mean(np.abs(v_at[keep])):.2f} m/s against the "
            f"GNSS speed {np.mean(speed[keep]):.2f} m/s) puts the body's x axis along the course"
            + (f", reversed at {back} epochs driven backwards" if back else ""))
    return keep, sign, line


def _track_epochs(gnss: GnssData | None, imu: ImuData, lim: AlignLimits | None = None,
                  heading_change=None, odometry=None) -> _Track | None:
    """The GNSS track stretch whose courses give the heading; None when there is none.

    The first GNSS velocity inside the IMU record at or above ``alignment.track_min_speed``
    and the ones after it within ``alignment.track_window`` that are also above it.  With
    ``alignment.track_straightness`` the stretch ends where the heading the gyros integrate
    (``heading_change``) has turned more than that from its first epoch, or at a gap of the
    GNSS; a stretch shorter than half the window is passed over for the next.  With wheel
    odometry the course is that of the body's x axis only where the odometry's forward
    speed agrees with the GNSS speed; where it is negative the course is reversed.
    """
    lim = lim or AlignLimits()
    if gnss is None or gnss.v_ea_n is None or not len(gnss):
        return None
    v = gnss.v_ea_n
    speed = np.hypot(v[:, 0], v[:, 1])
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(speed) & (speed >= lim.track_min_speed) & (gnss.time > imu.time[0]) & \
            (gnss.time < imu.time[-1])
    cand = np.flatnonzero(ok)
    if cand.size == 0:
        return None
    tg = gnss.time
    if lim.track_straightness is None or heading_change is None:
        idx = cand[tg[cand] <= tg[cand[0]] + lim.track_window]
    else:
        psi = heading_change(tg)
        dt_g = float(np.median(np.diff(tg))) if len(gnss) > 1 else 1.0
        idx = None
        s = 0
        while s < cand.size:
            sel = [cand[s]]
            for nxt in cand[s + 1:]:
                if tg[nxt] - tg[sel[-1]] > 2.5 * dt_g or tg[nxt] > tg[cand[s]] + lim.track_window \
                        or abs(psi[nxt] - psi[cand[s]]) > lim.track_straightness:
                    break
                sel.append(nxt)
            if tg[sel[-1]] - tg[cand[s]] >= 0.5 * lim.track_window:
                idx = np.asarray(sel)
                break
            s += max(1, len(sel) // 2)
        if idx is None:
            return None
    course = np.arctan2(v[idx, 1], v[idx, 0])
    notes: list[str] = []
    if odometry is not None and len(odometry):
        found = _odometry_direction(odometry, gnss, idx, speed[idx])
        if found is not None:
            keep, sign, line = found
            if keep.size == 0:
                return None
            idx, course = idx[keep], np.where(sign < 0, course[keep] + np.pi, course[keep])
            course = np.angle(np.exp(1j * course))
            notes.append(line)
    return _Track(idx=idx, speed=speed[idx], course=course, notes=notes,
                  velocity_span=lim.velocity_span)


def _velocity_sigma(gnss: GnssData, idx: np.ndarray) -> np.ndarray:
    """Horizontal GNSS velocity 1-sigma at the epochs ``idx`` [m/s] (0.1 m/s when not given)."""
    if gnss.sigma_v_n is None:
        return np.full(idx.size, 0.1)
    sv = np.hypot(gnss.sigma_v_n[idx, 0], gnss.sigma_v_n[idx, 1])
    return np.where(np.isfinite(sv), sv, 0.1)


def _course_sigma(gnss: GnssData, track: _Track, residuals: np.ndarray) -> tuple[float, float]:
    """1-sigma of the mean course over the stretch [rad]: (velocity noise across the speed,
    averaged over the epochs; the spread of the residuals over the independent periods).

    The course error is the velocity noise across the track (for noise alike in north and
    east, the horizontal sigma over sqrt(2)) over the speed.  Velocities from the positions'
    slope over ``track.velocity_span`` share positions: their mean over the stretch is
    about the difference of the smoothed positions at its ends
    (:func:`insproc.sensors.gnss_track.mean_slope_gain`), and both the predicted noise and the
    residuals' spread (noise alone: the window averages the gait's sway out) average down
    by that gain rather than over independent epochs."""
    n = track.idx.size
    span = float(gnss.time[track.idx[-1]] - gnss.time[track.idx[0]])
    across = _velocity_sigma(gnss, track.idx) / np.sqrt(2.0) / track.speed
    if track.velocity_span > 0.0:
        from insproc.sensors.gnss_track import mean_slope_gain

        dt = float(np.median(np.diff(gnss.time))) if len(gnss) > 1 else 1.0
        gain = mean_slope_gain(max(1, round(0.5 * track.velocity_span / dt)),
                               int(round(span / dt)) + 1)
        s_track = float(np.sqrt(np.mean(across**2)) * gain)
        s_spread = float(np.std(residuals) * gain) if n > 1 else 0.0
        return s_track, s_spread
    s_track = float(np.sqrt(np.mean(across**2) / n))
    n_eff = max(1.0, min(float(n), span / TRACK_CORRELATION_S + 1.0))
    s_spread = float(np.std(residuals) / np.sqrt(n_eff)) if n > 1 else 0.0
    return s_track, s_spread


def _track_heading_at_start(config: RunConfig, imu: ImuData, gnss: GnssData, spec, L_b: float,
                            roll: float, pitch: float, static: slice,
                            track: _Track, lim: AlignLimits) -> tuple[float, float, str, list[str]]:
    """Heading at the start of the log from the GNSS track, carried back by the gyros.

    Returns yaw [rad], its predicted 1-sigma [rad], the method line and notes.  The sigma
    combines the track (velocity noise across the speed, averaged over the epochs, and a
    fixed TRACK_SIDESLIP_SIGMA for sideslip and mounting that does not average out), the
    vertical gyro bias left after averaging at rest (sqrt(S_g / T)) over the time carried,
    and the gyro scale factor over the angle turned.
    """
    from insproc.nav.alignment import carry_heading_back
    from insproc.nav.increments import compute_increments

    idx = track.idx
    t_track = gnss.time[idx]
    last = int(np.searchsorted(imu.time, t_track[-1])) + 2
    piece = imu.take(slice(0, min(last, len(imu))))
    inc = compute_increments(piece, coning_sculling=config.coning_sculling)
    _, w_b = piece.as_rates()          # the stationary start lies inside the piece
    pos = _wmm_position(config, imu, gnss)
    lam, h = pos if pos is not None else (0.0, 0.0)
    yaw, res = carry_heading_back(inc.dt, inc.alpha_ib_b, inc.upsilon_ib_b, piece.time, roll,
                                  pitch, L_b, lam, h, w_b[static], t_track, track.course)
    T_static = float(imu.time[static.stop - 1] - imu.time[0])
    carried = float(np.mean(t_track) - imu.time[0])
    # angle turned: |heading change| summed over blocks of about a second (noise averages out)
    dpsi = (w_b[: len(piece) - 1, 2] - np.mean(w_b[static, 2])) * inc.dt
    per_s = max(1, int(round(1.0 / max(float(np.median(inc.dt)), 1e-6))))
    edges = np.arange(0, dpsi.size, per_s)
    turned = float(np.sum(np.abs(np.add.reduceat(dpsi, edges)))) if dpsi.size else 0.0
    s_track, s_spread = _course_sigma(gnss, track, res)
    s_bias = float(np.sqrt(np.max(spec.gyro_noise_psd) / max(T_static, 1e-3))) * carried
    s_scale = float(np.max(spec.gyro_scale_sd)) * turned
    sigma = float(np.sqrt(s_track**2 + s_spread**2 + TRACK_SIDESLIP_SIGMA**2 + s_bias**2 + s_scale**2))
    method = (f"heading from the GNSS track ({idx.size} epochs from t = {t_track[0]:.3f} s), "
              f"carried back {carried:.1f} s to the start by the gyros")
    notes = [f"track heading: the course of the GNSS velocities at or above "
             f"{lim.track_min_speed:g} m/s over {t_track[-1] - t_track[0]:.1f} s, each carried back "
             f"to the start by the attitude integrated from the levelled start (gyro biases as "
             f"measured at rest); spread {np.degrees(np.std(res)):.2f} deg; sigma parts [deg]: "
             f"track {np.degrees(s_track):.2f}, spread {np.degrees(s_spread):.2f}, sideslip/mounting "
             f"{np.degrees(TRACK_SIDESLIP_SIGMA):.2f}, gyro bias over {carried:.0f} s "
             f"{np.degrees(s_bias):.2f}, gyro scale factor over {np.degrees(turned):.0f} deg turned "
             f"{np.degrees(s_scale):.2f}"] + list(track.notes)
    return yaw, sigma, method, notes


def _reported_heading(imu: ImuData, t0: float, t1: float,
                      lim: AlignLimits) -> tuple[float, float, str] | None:
    """Yaw of the orientation the IMU messages carry (a ROS driver's filter), averaged over
    [t0, t1] (the nearest sample when none is inside): (yaw, 1-sigma, method line) or None.

    The sigma is the messages' own (their covariance) where they declare one, else
    ``alignment.reported_sigma``."""
    euler = getattr(imu, "euler_reported", None)
    if euler is None:
        return None
    yaw = np.asarray(euler, dtype=float)[:, 2]
    sel = np.flatnonzero((imu.time >= t0) & (imu.time <= t1) & np.isfinite(yaw))
    if sel.size == 0:
        finite = np.flatnonzero(np.isfinite(yaw))
        if finite.size == 0:
            return None
        sel = finite[[int(np.argmin(np.abs(imu.time[finite] - t0)))]]
        if abs(imu.time[sel[0]] - t0) > 1.0:
            return None
    from insproc.nav.alignment import circular_mean

    psi = circular_mean(yaw[sel])
    sig = getattr(imu, "sigma_euler_reported", None)
    s = np.asarray(sig, dtype=float)[sel, 2] if sig is not None else np.full(sel.size, np.nan)
    declared = np.isfinite(s) & (s > 0)
    sigma = float(np.sqrt(np.mean(s[declared] ** 2))) if declared.any() else lim.reported_sigma
    line = (f"heading from the orientation in the IMU messages ({sel.size} samples at "
            f"{imu.time[sel[0]]:.3f} s; sigma {np.degrees(sigma):.2g} deg "
            + ("as the messages declare it)" if declared.any() else
               "(alignment.reported_sigma: the messages declare no covariance)"))
    return psi, sigma, line


def _align_in_motion(config: RunConfig, imu: ImuData, gnss: GnssData | None, spec, L_b: float,
                     f_b: np.ndarray, w_b: np.ndarray, why: str, lim: AlignLimits,
                     mag: MagData | None = None, odometry=None,
                     require_heading: bool = True) -> dict:
    """In-motion alignment of a log that does not start at rest (a vehicle driving, a walker).

    The alignment epoch t_j is the first epoch of the GNSS track stretch (or, when the
    course cannot give the heading, the first GNSS velocity of the log).  The gyros give the
    body's attitude over the following seconds relative to that at t_j (D(t),
    nav.alignment.body_rotations), so that samples taken while the body turns, sways or
    swings are all resolved in the body frame at t_j:

    - roll and pitch (Groves 2015 eq. 58 with the vehicle's acceleration removed,
      nav.alignment.level_in_motion) from the mean of ``D(t) f_ib_b(t)`` over
      ``alignment.level_window`` less the mean GNSS acceleration over the same epochs (at
      walking speed several strides: the gait's accelerations average out);
    - the heading at t_j from the courses of the stretch less the heading change D(t) shows
      (nav.alignment.heading_from_courses), else from the magnetometer samples rotated into
      the body frame at t_j (eqs. 62-63), else from the IMU messages' orientation.

    The run starts at t_j.
    """
    from insproc import earth
    from insproc.attitude import dcm_to_euler, euler_to_dcm
    from insproc.nav.alignment import (CoarseAlignment, body_rotations, heading_from_courses,
                                       level, level_in_motion)
    from insproc.nav.increments import compute_increments

    if gnss is None or gnss.v_ea_n is None or not len(gnss):
        raise AlignmentError(
            f"{why}, and there is no GNSS velocity for an in-motion alignment "
            + ("(no GNSS log: gnss.file)" if gnss is None or not len(gnss) else
               "(the GNSS log has no velocities)"),
            source=imu.source, hint="give init.attitude, or start the log with the platform still")
    heading_change = _heading_change(imu, f_b, w_b, lim.search)
    refusals: dict[str, str] = {"gyrocompassing": f"gyrocompassing not possible: {why}"}
    track = None
    if lim.course_forward or odometry is not None:
        track = _track_epochs(gnss, imu, lim, heading_change, odometry)
        if track is None:
            refusals["gnss_track"] = _no_track_reason(gnss, imu, lim, odometry)
    else:
        refusals["gnss_track"] = ("heading from the GNSS track not possible: the body's x axis "
                                  "is not along the course (alignment.course_heading: unknown)")
    v, tg = gnss.v_ea_n, gnss.time
    if track is not None:
        j = int(track.idx[0])
    else:
        fin = np.flatnonzero(np.all(np.isfinite(v), axis=1) & (tg >= imu.time[0]) &
                             (tg < imu.time[-1] - lim.level_window))
        if fin.size == 0:
            raise AlignmentError(f"{why}, and no GNSS velocities inside the IMU log for an "
                                 "in-motion levelling", source=gnss.source, hint="give init.attitude")
        j = int(fin[0])
    t_j = float(tg[j])
    b = j
    while b < len(gnss) - 1 and tg[b] - tg[j] < lim.level_window:
        b += 1
    if b == j or not np.all(np.isfinite(v[[j, b]])):
        raise AlignmentError("in-motion alignment needs two GNSS velocities after "
                             f"t = {t_j:.3f} s", source=gnss.source, hint="give init.attitude")
    t_end = float(tg[b]) if track is None else max(float(tg[b]), float(tg[track.idx[-1]]))
    i0 = int(np.searchsorted(imu.time, t_j, side="left"))
    i1 = min(len(imu), int(np.searchsorted(imu.time, t_end, side="right")) + 1)
    if i1 - i0 < 3:
        raise AlignmentError(f"no IMU samples between the GNSS epochs {t_j:.3f} and {t_end:.3f} s",
                             source=imu.source, hint="give init.attitude")
    piece = imu.take(slice(i0, i1))
    D = body_rotations(compute_increments(piece, coning_sculling=config.coning_sculling).alpha_ib_b)
    f_p = f_b[i0:i1]
    lev = (piece.time >= tg[j]) & (piece.time <= tg[b])
    f_j = np.mean(np.einsum("nij,nj->ni", D[lev], f_p[lev]), axis=0)
    a_n = (v[b] - v[j]) / (tg[b] - tg[j])
    g = float(earth.gravity_ned(L_b, float(gnss.h_a[j]))[2])

    def nearest(t):
        return np.clip(np.searchsorted(piece.time, t), 0, len(piece) - 1)

    def rel_yaw(t, roll, pitch):
        C = euler_to_dcm(np.array([roll, pitch, 0.0])) @ D[nearest(t)]
        return dcm_to_euler(C)[:, 2]

    roll, pitch = level(f_j)
    notes = [why + ": aligned in motion"] + ([] if track is None else list(track.notes))
    method_heading = None
    yaw = sigma_yaw = None
    mag_rec: dict = {}
    t_win = (float(tg[j]), float(tg[b]))
    spread = 0.0
    if track is not None:
        t_tr = tg[track.idx]
        for _ in range(2):
            yaw, res = heading_from_courses(track.course, rel_yaw(t_tr, roll, pitch))
            roll, pitch = level_in_motion(f_j, a_n, yaw, g, pitch_hint=pitch)
        s_track, s_spread = _course_sigma(gnss, track, res)
        held = float(np.mean(t_tr - t_j))
        s_bias = float(np.max(spec.gyro_bias_sd)) * held
        turned = float(np.max(np.abs(rel_yaw(t_tr, roll, pitch)))) if t_tr.size else 0.0
        s_scale = float(np.max(spec.gyro_scale_sd)) * turned
        sigma_yaw = float(np.sqrt(s_track**2 + s_spread**2 + TRACK_SIDESLIP_SIGMA**2 + s_bias**2
                                  + s_scale**2))
        spread = float(np.std(res))
        method_heading = (f"heading from the GNSS track at t = {t_j:.3f} s ({track.idx.size} epochs "
                          f"over {t_tr[-1] - t_tr[0]:.1f} s, brought to t = {t_j:.3f} s by the gyros)")
        notes.append(f"track heading: the course of the GNSS velocities at or above "
                     f"{lim.track_min_speed:g} m/s, less the heading change the gyros integrate from "
                     f"t = {t_j:.3f} s; spread {np.degrees(spread):.2f} deg; sigma parts [deg]: "
                     f"track {np.degrees(s_track):.2f}, spread {np.degrees(s_spread):.2f}, "
                     f"sideslip/mounting {np.degrees(TRACK_SIDESLIP_SIGMA):.2f}, gyro bias "
                     f"{np.degrees(s_bias):.2f}, gyro scale factor {np.degrees(s_scale):.2f}")
    if yaw is None and mag is not None and len(mag):
        sel = (mag.time >= t_win[0]) & (mag.time <= t_win[1])
        m_j = np.einsum("nij,nj->ni", D[nearest(mag.time[sel])], mag.m_b[sel])
        tilt0 = float(np.hypot(float(np.max(spec.accel_bias_sd)) / g, MOTION_TILT_SIGMA))
        for _ in range(2):
            mag_rec, mres, mag_notes = _mag_heading(config, imu, gnss, mag, t_win, roll, pitch,
                                                    tilt0, L_b, m_b=m_j)
            if mres is None:
                break
            yaw, sigma_yaw = mres.yaw, mres.sigma_yaw
            roll, pitch = level_in_motion(f_j, a_n, yaw, g, pitch_hint=pitch)
        notes.extend(mag_notes)
        if yaw is not None:
            method_heading = ("magnetic heading (eqs. 62-63) over the levelling window, the samples "
                              "rotated by the gyros into the body frame at t = "
                              f"{t_j:.3f} s; declination from " + mag_rec["declination_source"])
        else:
            refusals["magnetic_heading"] = mag_notes[-1]
    elif yaw is None:
        refusals["magnetic_heading"] = "magnetic heading not possible: no magnetometer log (mag.file)"
    reported = _reported_heading(imu, t_j, t_j + 0.1, lim)
    if yaw is None and reported is not None:
        yaw, sigma_yaw, method_heading = reported
        roll, pitch = level_in_motion(f_j, a_n, yaw, g, pitch_hint=pitch)
    elif yaw is None:
        if getattr(imu, "euler_reported", None) is not None:
            refusals["reported_orientation"] = REPORTED_LACK
    elif reported is not None:
        notes.append(f"the IMU messages' orientation says yaw {np.degrees(reported[0]):.2f} deg "
                     f"({np.degrees(np.angle(np.exp(1j * (reported[0] - yaw)))):+.2f} deg from "
                     "the heading chosen)")
    sv = _velocity_sigma(gnss, np.array([j, b]))
    s_acc = float(np.hypot(*sv) / (tg[b] - tg[j]))
    tilt = float(np.sqrt((float(np.max(spec.accel_bias_sd)) ** 2 + s_acc**2) / g**2
                         + MOTION_TILT_SIGMA**2
                         + (float(np.max(spec.gyro_bias_sd)) * 0.5 * (tg[b] - tg[j])) ** 2))
    level_line = (f"in-motion levelling (eq. 58 with the GNSS acceleration removed, "
                  f"{tg[j]:.3f} .. {tg[b]:.3f} s, the specific force resolved in the body frame "
                  f"at t = {t_j:.3f} s by the gyros)")
    level_note = (f"roll and pitch from the mean specific force less the mean GNSS acceleration "
                  f"({', '.join(f'{x:.3f}' for x in a_n)} m/s^2 NED); their sigma includes "
                  f"{np.degrees(MOTION_TILT_SIGMA):.1f} deg for body motion inside the window")
    if yaw is None:
        if require_heading:
            raise heading_refusal(refusals, imu.source)
        res0 = CoarseAlignment(roll=roll, pitch=pitch, yaw=None, sigma_roll=tilt, sigma_pitch=tilt,
                               sigma_yaw=None, method=level_line, window=t_win)
        notes.append(level_note + " (the acceleration resolved without a heading: taken as zero)")
        notes.append(no_heading_line(refusals))
        return _levelled_only(res0, refusals, mag_rec, notes, L_b)
    return {
        "method": [level_line, method_heading],
        "window": [float(tg[j]), float(tg[b])],
        "roll_deg": float(np.degrees(roll)),
        "pitch_deg": float(np.degrees(pitch)),
        "yaw_deg": float(np.degrees(yaw)),
        "attitude_time": t_j,
        "yaw_time": t_j,
        "sigma_roll_deg": float(np.degrees(tilt)),
        "sigma_pitch_deg": float(np.degrees(tilt)),
        "sigma_yaw_deg": float(np.degrees(sigma_yaw)),
        "latitude_deg": float(np.degrees(L_b)),
        **mag_rec,
        "notes": notes + [level_note, "the run starts at the alignment epoch"],
    }


def no_heading_line(refusals: dict[str, str]) -> str:
    """One line naming what each heading method lacked: ``no heading: <gyrocompassing>;
    <magnetic heading>; <GNSS track>``."""
    return "no heading: " + "; ".join(refusals.values())


def heading_refusal(refusals: dict[str, str], source) -> AlignmentError:
    """The error of a run that needs a heading and has none (:func:`no_heading_line`)."""
    if "course_heading: unknown" in refusals.get("gnss_track", ""):
        hint = ("give a magnetometer log (mag.file) or init.attitude (yaw); a device held in "
                "front may set alignment.course_heading: forward")
    else:
        hint = "give init.attitude (yaw), a magnetometer log or a GNSS log with motion"
    return AlignmentError(no_heading_line(refusals), source=source, hint=hint)


def alignment_findings(record: dict, platform: str | None = None) -> list:
    """What a user must see of an alignment record: no heading is a finding of severity
    error (:class:`insproc.integrity.events.IntegrityEvent`, type ``no_heading``, sensor
    ``alignment``), its detail the line of :func:`no_heading_line`; a land platform levelled
    on its side a warning (:func:`tilt_findings`); else none."""
    from insproc.integrity.events import IntegrityEvent

    tilt = tilt_findings(record, platform)
    refusals = record.get("heading_refused")
    if record.get("yaw_deg") is not None or not refusals:
        return tilt
    t0, t1 = record["window"]
    return [IntegrityEvent(sensor="alignment", channel="yaw", t_start=t0, t_end=t1,
                           type="no_heading", severity="error", action="flagged",
                           detail=no_heading_line(refusals) + " (roll and pitch are recorded, "
                           "yaw is null)")] + tilt


#: Platforms that stand on the ground while they align, and the largest roll or pitch they
#: take there [deg]: a car on a 30 % slope pitches 17 deg, a robot on a steep ramp or a
#: kerb about 30; a levelling beyond 60 deg is the IMU's axes, not the ground.
LAND_PLATFORMS = ("car", "robot", "rover")
LAND_TILT_DEG = 60.0


def tilt_findings(record: dict, platform: str | None, *, constrained: bool = False) -> list:
    """A land platform levelled on its side or nose: the IMU's axes are not the vehicle's.

    A car, robot or rover at rest has its z axis within :data:`LAND_TILT_DEG` of the local
    vertical; a levelling beyond that (an IMU mounted on its side, a ROS driver's axes read
    as FRD) makes the attitude, and with it every vehicle constraint, that of the sensor
    case.  Returns one :class:`insproc.integrity.events.IntegrityEvent` (type ``imu_axes``,
    sensor ``alignment``): severity error when ``constrained`` (NHC or odometry use the body
    axes as the vehicle's), else warning; none for other platforms or a plausible tilt."""
    from insproc.integrity.events import IntegrityEvent

    roll, pitch = record.get("roll_deg"), record.get("pitch_deg")
    if platform not in LAND_PLATFORMS or roll is None or pitch is None or \
            max(abs(roll), abs(pitch)) <= LAND_TILT_DEG:
        return []
    phi, theta = np.radians(roll), np.radians(pitch)
    # the body axis closest to the local vertical (down): the third row of C_n_b (Groves eq. 2.22)
    down_b = np.array([-np.sin(theta), np.sin(phi) * np.cos(theta), np.cos(phi) * np.cos(theta)])
    i = int(np.argmax(np.abs(down_b)))
    axis = ("+" if down_b[i] > 0 else "-") + "xyz"[i]
    t0, t1 = record.get("window") or (None, None)
    return [IntegrityEvent(
        sensor="alignment", channel="attitude", t_start=t0, t_end=t1, type="imu_axes",
        severity="error" if constrained else "warning", action="flagged",
        detail=f"the IMU levels at roll {roll:.1f} deg, pitch {pitch:.1f} deg at rest: a "
               f"{platform} does not stand on its side; its {axis} axis points down, so the "
               "IMU's axes are not the vehicle's (x forward, y right, z down): give "
               "imu.format.axes (the sensor axes' directions in the vehicle, e.g. RUB)"
               + (" (else the vehicle constraints act on the sensor case)" if constrained else ""))]


def _track_velocities(gnss: GnssData | None,
                      lim: AlignLimits) -> tuple[GnssData | None, AlignLimits, str]:
    """The GNSS log with velocities for the course and the in-motion levelling.

    A log with positions only (a NavSatFix without a twist, CSV position columns) gets the
    positions' least-squares slope (:func:`insproc.sensors.gnss_track.velocity_from_positions`)
    over the shortest span whose sigma is a third of ``alignment.track_min_speed`` or less
    (at most half ``alignment.track_window``), each with its sigma from the position sigma;
    the record's first note says so.  Returns (GNSS log, limits with the span, the note or
    "" when the log is used as it is)."""
    from insproc.sensors.gnss_track import span_for_speed, velocity_from_positions

    if gnss is None or len(gnss) < 5:
        return gnss, lim, ""
    if gnss.v_ea_n is not None and np.any(np.all(np.isfinite(gnss.v_ea_n[:, :2]), axis=1)):
        return gnss, lim, ""
    span = span_for_speed(gnss, lim.track_min_speed, longest=max(1.0, 0.5 * lim.track_window))
    pv = velocity_from_positions(gnss, span)
    if not np.any(np.isfinite(pv.gnss.v_ea_n[:, 0])):
        return gnss, lim, ""
    return pv.gnss, replace(lim, velocity_span=pv.span), \
        pv.line + " for the course and the in-motion levelling"


def _no_track_reason(gnss: GnssData | None, imu: ImuData, lim: AlignLimits | None = None,
                     odometry=None) -> str:
    lim = lim or AlignLimits()
    lack = ("heading from the GNSS track not possible: no GNSS velocity above "
            f"{lim.track_min_speed:g} m/s (alignment.track_min_speed)")
    if gnss is None or not len(gnss):
        return lack + " (no GNSS log: gnss.file)"
    if gnss.v_ea_n is None:
        return lack + " (the GNSS log has no velocities)"
    speed = np.hypot(gnss.v_ea_n[:, 0], gnss.v_ea_n[:, 1])
    inside = (gnss.time > imu.time[0]) & (gnss.time < imu.time[-1]) & np.isfinite(speed)
    if inside.any() and np.nanmax(speed[inside]) >= lim.track_min_speed:
        why = (f"no stretch of {0.5 * lim.track_window:g} s (half alignment.track_window) above "
               f"{lim.track_min_speed:g} m/s")
        if lim.track_straightness is not None:
            why += (f" turning less than {np.degrees(lim.track_straightness):g} deg "
                    "(alignment.track_straightness)")
        if odometry is not None and len(odometry):
            why += (f" with the wheel odometry's forward speed at least {ODOMETRY_AGREEMENT:g} x "
                    "the GNSS speed")
        return "heading from the GNSS track not possible: " + why
    return lack + f" inside the IMU log ({imu.time[0]:.3f} .. {imu.time[-1]:.3f} s)"


def _levelled_only(res, refusals: dict[str, str], mag_rec: dict, notes: list[str],
                   L_b: float) -> dict:
    """The record of an alignment that levelled but found no heading: roll and pitch with
    their sigmas (the accelerometer-bias limit, Groves 2015 eq. 58), yaw null with what each
    heading method lacked."""
    notes.append("fine alignment not run: no heading")
    return {
        "method": [res.method],
        "window": list(res.window),
        "roll_deg": float(np.degrees(res.roll)),
        "pitch_deg": float(np.degrees(res.pitch)),
        "yaw_deg": None,
        "attitude_time": float(res.window[0]),
        "yaw_time": None,
        "sigma_roll_deg": float(np.degrees(res.sigma_roll)),
        "sigma_pitch_deg": float(np.degrees(res.sigma_pitch)),
        "sigma_yaw_deg": None,
        "latitude_deg": float(np.degrees(L_b)),
        "heading_refused": dict(refusals),
        **mag_rec,
        "notes": notes,
    }


def _quasi_static_start(config: RunConfig, imu: ImuData, f_b: np.ndarray, still: np.ndarray,
                        gnss: GnssData | None, lim: AlignLimits) -> tuple[int, int, list] | None:
    """The first quasi-static window of at least ``alignment.min_static`` that begins within
    ``alignment.search`` of the start of the log (after the start): (index of its first
    sample, its length in samples, the notes of its trimming); None when there is none.

    The windows are the runs of the stationary detector with the GNSS speed (``still``, from
    :func:`stationary_samples` with the GNSS: a steady crawl looks still to the IMU alone),
    shortened as the stationary start is (:func:`_trim_static`)."""
    edge = np.flatnonzero(still[1:] & ~still[:-1]) + 1
    edge = edge[imu.time[edge] <= imu.time[0] + lim.search]
    for a in edge:
        rest = ~still[a:]
        n = int(np.argmax(rest)) if rest.any() else len(rest)
        if n < 2 or imu.time[a + n - 1] - imu.time[a] < lim.min_static:
            continue
        k, notes = _trim_static(imu.take(slice(a, None)), f_b[a:], n, gnss)
        if k >= 2 and imu.time[a + k - 1] - imu.time[a] >= lim.min_static:
            return int(a), int(k), notes
    return None


def align(config: RunConfig, imu: ImuData, gnss: GnssData | None, spec, L_b: float,
          mag: MagData | None = None, *, require_heading: bool = True, odometry=None,
          _static: tuple[int, list] | None = None, _span: float = 0.0) -> dict:
    """Align from the log; returns the alignment record (degrees at this edge, for JSON).

    The thresholds are the ``alignment.*`` keys (:class:`AlignLimits`; the platform presets
    set them).  Levelling over the rest at the start of the log when it lasts
    ``alignment.min_static``, else over the first quasi-static window as long within
    ``alignment.search`` of the start (the record then starts there), else in motion
    (:func:`_align_in_motion`).  The heading, in this order: gyrocompassing, the magnetic
    heading, the GNSS track (its course at or above ``alignment.track_min_speed``, averaged
    over a straight stretch and carried back by the gyros; with wheel odometry only where
    it moves along the body's x axis, reversed where it drives backwards; not at all with
    ``alignment.course_heading: unknown``), the orientation the IMU messages carry
    (``ImuData.euler_reported``, a ROS driver's).

    Parameters
    ----------
    config : RunConfig
    imu : ImuData
    gnss : GnssData or None
    spec : ImuErrorSpec
        For the predicted sigmas and the gyrocompassing decision.
    L_b : float
        Latitude [rad].
    mag : MagData, optional
        Magnetometer log: magnetic heading when gyrocompassing is refused.
    require_heading : bool
        True (a run, which cannot start without one): no way to get the heading raises.
        False (``insproc align``): the record then has roll and pitch with their sigmas,
        ``yaw_deg`` None and ``heading_refused`` ``{method: what it lacked}`` for
        gyrocompassing, the magnetic heading and the GNSS track (:func:`alignment_findings`
        makes it a finding).
    odometry : OdometryData, optional
        Wheel odometry: the direction of travel along the body's x axis for the track heading.

    Raises
    ------
    AlignmentError
        No stationary start and no GNSS track for an in-motion alignment, or (with
        ``require_heading``) no way to get the heading: one line naming what each heading
        method lacked (:func:`no_heading_line`).
    ConfigError
        The WMM declination is asked for (``mag.declination_source``) without ``time.date``.
    """
    lim = replace(AlignLimits.from_config(config), velocity_span=_span)
    if _static is None:
        gnss, lim, derived = _track_velocities(gnss, lim)
        if derived:
            rec = align(config, imu, gnss, spec, L_b, mag, require_heading=require_heading,
                        odometry=odometry, _static=None, _span=lim.velocity_span)
            rec["notes"].insert(0, derived)
            rec["gnss_velocity_from_positions"] = {"span_s": lim.velocity_span}
            return rec
    f_b, w_b = imu.as_rates()
    rest = rest_thresholds(spec, imu.sample_interval)
    if _static is not None:             # a quasi-static window found later, now at the start
        k, trim_notes = _static
    else:
        still = stationary_samples(config, imu, accel_threshold=rest[0], gyro_threshold=rest[1])
        k = int(np.argmax(~still)) if not still.all() else len(still)
        k, trim_notes = _trim_static(imu, f_b, k, gnss)
    if k < 2 or imu.time[k - 1] - imu.time[0] < lim.min_static:
        why = f"the log does not start with {lim.min_static:g} s at rest (alignment.min_static)"
        found = _quasi_static_start(config, imu, f_b,
                                    stationary_samples(config, imu, gnss, accel_threshold=rest[0],
                                                       gyro_threshold=rest[1]), gnss, lim)
        if found is not None:
            a, k_a, notes_a = found
            rec = align(config, imu.take(slice(a, None)), gnss, spec, L_b, mag,
                        require_heading=require_heading, odometry=odometry, _static=(k_a, notes_a),
                        _span=lim.velocity_span)
            rec["notes"].insert(0, f"{why}: levelled over the quasi-static window from "
                                f"t = {imu.time[a]:.3f} s (within alignment.search, "
                                f"{lim.search:g} s); the run starts there")
            return rec
        return _align_in_motion(config, imu, gnss, spec, L_b, f_b, w_b, why, lim, mag=mag,
                                odometry=odometry, require_heading=require_heading)
    sl = slice(0, k)
    res = coarse_align(imu.time[sl], f_b[sl], w_b[sl], L_b,
                       accel_bias_sd=float(np.max(spec.accel_bias_sd)),
                       accel_noise_psd=float(np.max(spec.accel_noise_psd)),
                       gyro_bias_sd=float(np.max(spec.gyro_bias_sd)),
                       gyro_noise_psd=float(np.max(spec.gyro_noise_psd)))
    notes = trim_notes + list(res.notes)
    method = [res.method]
    yaw, sigma_yaw = res.yaw, res.sigma_yaw
    yaw_time = float(res.window[0])
    mag_rec: dict = {}
    refusals = {"gyrocompassing": res.notes[0] if res.notes else "gyrocompassing refused"}
    if yaw is None and mag is not None and len(mag):
        mag_rec, mres, mag_notes = _mag_heading(config, imu, gnss, mag, res.window, res.roll,
                                                res.pitch, res.sigma_roll, L_b)
        notes.extend(mag_notes)
        if mres is not None:
            yaw, sigma_yaw = mres.yaw, mres.sigma_yaw
            method.append("magnetic heading (eqs. 62-63), declination from "
                          + mag_rec["declination_source"])
        else:
            refusals["magnetic_heading"] = mag_notes[-1]
    elif yaw is None:
        refusals["magnetic_heading"] = ("magnetic heading not possible: no magnetometer log "
                                        "(mag.file)")
    if yaw is None:
        track = None
        if lim.course_forward or odometry is not None:
            w_static = float(np.mean(w_b[sl], axis=0) @ (-np.mean(f_b[sl], axis=0))
                             / max(float(np.linalg.norm(np.mean(f_b[sl], axis=0))), 1e-9))
            track = _track_epochs(gnss, imu, lim,
                                  _heading_change(imu, f_b, w_b, lim.search, w_static), odometry)
            if track is None:
                refusals["gnss_track"] = _no_track_reason(gnss, imu, lim, odometry)
        else:
            refusals["gnss_track"] = ("heading from the GNSS track not possible: the body's x "
                                      "axis is not along the course (alignment.course_heading: "
                                      "unknown)")
        reported = None if track is not None else \
            _reported_heading(imu, float(res.window[0]), float(res.window[1]), lim)
        if track is None and reported is not None:
            yaw, sigma_yaw, line = reported
            method.append(line)
        elif track is None:
            if getattr(imu, "euler_reported", None) is not None:
                refusals["reported_orientation"] = REPORTED_LACK
            if require_heading:
                raise heading_refusal(refusals, imu.source)
            notes.append(no_heading_line(refusals))
            return _levelled_only(res, refusals, mag_rec, notes, L_b)
        elif gnss.time[track.idx[-1]] - imu.time[0] <= MAX_CARRY_S:
            yaw, sigma_yaw, line, track_notes = _track_heading_at_start(
                config, imu, gnss, spec, L_b, res.roll, res.pitch, sl, track, lim)
            method.append(line)
            notes.extend(track_notes)
        else:
            j = int(track.idx[0])
            yaw = float(track.course[0])
            sigma_yaw = float(np.hypot(_velocity_sigma(gnss, track.idx[:1])[0] / track.speed[0],
                                       TRACK_SIDESLIP_SIGMA))
            method.append(f"heading from the GNSS track at t = {gnss.time[j]:.3f} s")
            yaw_time = float(gnss.time[j])
            notes.append(f"the first track epoch is more than {MAX_CARRY_S:g} s after the start, "
                         "too far to carry its heading back: the run starts at it")
    rec = {
        "method": method,
        "window": list(res.window),
        "roll_deg": float(np.degrees(res.roll)),
        "pitch_deg": float(np.degrees(res.pitch)),
        "yaw_deg": float(np.degrees(yaw)),
        "attitude_time": float(res.window[0]),
        "yaw_time": yaw_time,
        "sigma_roll_deg": float(np.degrees(res.sigma_roll)),
        "sigma_pitch_deg": float(np.degrees(res.sigma_pitch)),
        "sigma_yaw_deg": float(np.degrees(sigma_yaw)),
        "latitude_deg": float(np.degrees(L_b)),
        **mag_rec,
        "notes": notes,
    }
    T = float(imu.time[k - 1] - imu.time[0])
    if config["alignment.fine"] and yaw_time == rec["attitude_time"] and T >= MIN_FINE_S:
        _fine_align(config, imu, gnss, spec, L_b, sl, rec)
    elif config["alignment.fine"]:
        notes.append("fine alignment not run: " + (
            f"the stationary start lasts {T:.1f} s (at least {MIN_FINE_S:g} s needed)"
            if T < MIN_FINE_S else "the heading is that of a later epoch"))
    return rec


def _fine_align(config: RunConfig, imu: ImuData, gnss: GnssData | None, spec, L_b: float,
                static: slice, rec: dict) -> None:
    """Fine alignment over the stationary start (Groves 2015 sec. V; book sec. 5.6.3).

    The forward error-state filter runs over the stationary samples from the coarse attitude
    with the coarse sigmas, updated by zero velocity (eqs. 94-95), zero position (96-97) and
    zero angular rate relative to the Earth (98-99, with the Earth rate resolved through the
    attitude).  The velocity error that a tilt or heading error makes grow through gravity
    and the Earth rate is what it observes: roll and pitch to the accelerometer-bias limit
    as levelling does, the heading from the Earth rate (indirect gyrocompassing) to the limit
    the gyro biases set, and the biases that are separable from them.  Updates ``rec`` in
    place: the refined attitude and the sigmas of the filter's covariance, the coarse values
    under ``coarse``, the bias estimates under ``fine_alignment``.
    """
    from dataclasses import replace

    from insproc.attitude import dcm_to_euler, euler_to_dcm
    from insproc.estimation.forward import run_forward
    from insproc.estimation.states import INS15
    from insproc.nav.mechanization import NavState
    from insproc.pipeline.run import filter_settings

    piece = imu.take(static)
    pos = _wmm_position(config, imu, gnss)
    lam, h = pos if pos is not None else (0.0, 0.0)
    euler0 = np.radians([rec["roll_deg"], rec["pitch_deg"], rec["yaw_deg"]])
    sig0 = np.radians([rec["sigma_roll_deg"], rec["sigma_pitch_deg"], rec["sigma_yaw_deg"]])
    # the gyro biases as measured at rest (mean rate less the Earth rate through the coarse
    # attitude) start the filter, so that its attitude does not first drift with them
    from insproc import earth

    C0 = euler_to_dcm(euler0)
    _, w_b = piece.as_rates()
    b_g0 = np.mean(w_b, axis=0) - C0.T @ earth.earth_rate_ned(L_b)
    spec0 = replace(spec, gyro_bias=np.asarray(b_g0, dtype=float))
    settings = replace(
        filter_settings(config, spec0), layout=INS15, zupt=True, zaru=True, zero_position=True,
        nhc=False, mag_heading=False, gnss_position=False, gnss_velocity=False,
        zupt_max_speed=np.inf, init_sigma_euler=tuple(float(s) for s in sig0),
        init_sigma_r_n=(0.01, 0.01, 0.01), init_sigma_v_n=(0.01, 0.01, 0.01))
    init = NavState(float(piece.time[0]), L_b, lam, h, np.zeros(3), C0)
    out = run_forward(piece, init, settings, stationary=np.ones(len(piece), bool))
    ep = out.epochs
    C_end = out.trajectory.C_b_n[-1]
    euler = dcm_to_euler(C_end)
    sig = np.asarray(ep["sigma_euler"][-1], dtype=float)
    rec["coarse"] = {key: rec[key] for key in ("roll_deg", "pitch_deg", "yaw_deg", "sigma_roll_deg",
                                               "sigma_pitch_deg", "sigma_yaw_deg")}
    rec.update({"roll_deg": float(np.degrees(euler[0])), "pitch_deg": float(np.degrees(euler[1])),
                "sigma_roll_deg": float(np.degrees(min(sig0[0], sig[0]))),
                "sigma_pitch_deg": float(np.degrees(min(sig0[1], sig[1])))})
    refined = sig[2] < FINE_HEADING_GAIN * sig0[2]
    if refined:
        rec.update({"yaw_deg": float(np.degrees(euler[2])), "sigma_yaw_deg": float(np.degrees(sig[2]))})
    else:
        rec["notes"].append(
            f"fine alignment kept the coarse heading: its own heading sigma "
            f"{np.degrees(sig[2]):.3g} deg is not below {FINE_HEADING_GAIN:g} x the coarse "
            f"{np.degrees(sig0[2]):.3g} deg (the gyros cannot see the Earth rate well enough)")
    T = float(piece.time[-1] - piece.time[0])
    rec["fine_alignment"] = {
        "duration_s": T,
        "heading_refined": bool(refined),
        "yaw_deg": float(np.degrees(euler[2])),
        "sigma_yaw_deg": float(np.degrees(sig[2])),
        "filter_epochs": int(ep["time"].size),
        "accel_bias_m_s2": [float(v) for v in ep["b_a"][-1]],
        "gyro_bias_rad_s": [float(v) for v in ep["b_g"][-1]],
        "sigma_accel_bias_m_s2": [float(v) for v in ep["sigma_b_a"][-1]],
        "sigma_gyro_bias_rad_s": [float(v) for v in ep["sigma_b_g"][-1]],
        "stats": {name: {k: v for k, v in st.items() if k in ("accepted", "rejected")}
                  for name, st in out.stats.get("measurements", {}).items()}
        if isinstance(out.stats.get("measurements"), dict) else {},
    }
    rec["method"].append(f"fine alignment (quasi-stationary Kalman filter: zero velocity, zero "
                         f"position and zero angular rate over {T:.1f} s)")
