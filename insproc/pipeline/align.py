"""Initial alignment of a run: which methods apply to this log, in which order.

Stationary window at the start of the log (the stationary detector), levelling over it,
gyrocompassing when the IMU's gyros are good enough at this latitude (else the reason is
recorded), then, with a magnetometer log, the magnetic heading over the same window
(Groves 2015 eqs. 62-63), and otherwise the heading from the GNSS track (the course of the
first GNSS velocity above a speed threshold; for a land vehicle without sideslip the heading).
Fine alignment is not part of this yet.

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
"""

from __future__ import annotations

import numpy as np

from insproc import geomagnetic
from insproc.errors import AlignmentError, ConfigError
from insproc.estimation.detectors import stationary_mask
from insproc.nav.alignment import MagHeading, coarse_align, heading_from_track, mag_heading_align
from insproc.pipeline.config import RunConfig
from insproc.timeseries import GnssData, ImuData, MagData

__all__ = ["align", "stationary_samples", "declination_for"]

MIN_STATIC_S = 5.0
TRACK_MIN_SPEED = 5.0
#: Fewest magnetometer samples in the stationary window for a magnetic heading.
MIN_MAG_SAMPLES = 5
#: Date of the WMM for the anomaly test when time.date is not given [decimal year].
FIELD_CHECK_YEAR = 2027.5
#: Assumed declination 1-sigma where no error model applies (configured value, WMM2010) [rad].
DECLINATION_SIGMA_DEFAULT = np.radians(0.5)
#: Assumed declination 1-sigma of a WMM extrapolated outside its life span [rad].
DECLINATION_SIGMA_EXTRAPOLATED = np.radians(1.0)


def stationary_samples(config: RunConfig, imu: ImuData) -> np.ndarray:
    """Per-sample rest flags from the configured stationary detector (zupt.* keys)."""
    f_b, w_b = imu.as_rates()
    return stationary_mask(imu.time, f_b, w_b, window_s=config["zupt.window"],
                           accel_threshold=config["zupt.accel_threshold"],
                           gyro_threshold=config["zupt.gyro_threshold"])


def _wmm_position(config: RunConfig, imu: ImuData, gnss: GnssData | None) -> tuple[float, float] | None:
    """Longitude [rad] and ellipsoidal height [m] for the WMM: init.position, else the GNSS fix
    nearest the start of the log; None when neither is there."""
    if config.init.has_position:
        return float(config.init.lambda_b), float(config.init.h_b)
    if gnss is not None and len(gnss):
        j = int(np.argmin(np.abs(gnss.time - imu.time[0])))
        return float(gnss.lambda_a[j]), float(gnss.h_a[j])
    return None


def declination_for(config: RunConfig, L_b: float, lambda_b: float | None,
                    h_b: float | None) -> tuple[float, float, str, geomagnetic.GeomagneticField | None]:
    """The declination of the magnetic heading as configured (``mag.declination_source``).

    Parameters
    ----------
    config : RunConfig
    L_b, lambda_b : float
        Latitude and longitude [rad] (lambda_b may be None when the WMM is not needed).
    h_b : float
        Ellipsoidal height [m].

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
    date = config["time.date"]
    if choice == "auto":
        choice = "wmm" if date is not None else "config"
    if choice == "config":
        return (float(config["mag.declination"]), float(DECLINATION_SIGMA_DEFAULT),
                "mag.declination (configured)", None)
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
              f"on {date:.3f} (time.date)")
    return float(wmm.declination), float(sigma), source, wmm


def _mag_heading(config: RunConfig, imu: ImuData, gnss: GnssData | None, mag: MagData,
                 window: tuple[float, float], roll: float, pitch: float, tilt_sigma: float,
                 L_b: float) -> tuple[dict, MagHeading | None, list[str]]:
    """Magnetic heading over the stationary window: (record entries, MagHeading or None, notes)."""
    notes: list[str] = []
    rec: dict = {}
    sel = (mag.time >= window[0]) & (mag.time <= window[1])
    n = int(np.count_nonzero(sel))
    rec["mag_samples"] = n
    if n < MIN_MAG_SAMPLES:
        notes.append(f"magnetic heading not possible: {n} magnetometer samples in the stationary "
                     f"window {window[0]:.3f} .. {window[1]:.3f} s (at least {MIN_MAG_SAMPLES} needed)")
        return rec, None, notes
    pos = _wmm_position(config, imu, gnss)
    lam, h = (None, None) if pos is None else pos
    D, sigma_D, source, wmm = declination_for(config, L_b, lam, h)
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
    parts = [name for name, v in (("hard iron", hard), ("soft iron", soft)) if v is not None]
    rec["mag_calibration"] = (" + ".join(parts) + " (mag.hard_iron, mag.soft_iron)") if parts else \
        "none configured (mag.hard_iron, mag.soft_iron)"
    res = mag_heading_align(mag.m_b[sel], roll, pitch, declination=D,
                            model_intensity=wmm.intensity, model_inclination=wmm.inclination,
                            tilt_sigma=tilt_sigma, declination_sigma=sigma_D,
                            hard_iron=None if hard is None else np.asarray(hard),
                            soft_iron=None if soft is None else np.asarray(soft),
                            intensity_tolerance=config["mag.intensity_tolerance"],
                            dip_tolerance=config["mag.dip_tolerance"])
    rec["mag_field_check"] = {
        "ok": res.ok,
        "model": check_against,
        "intensity_uT": res.intensity * 1e6,
        "model_intensity_uT": wmm.intensity * 1e6,
        "intensity_difference_percent": (res.intensity / wmm.intensity - 1.0) * 100.0,
        "intensity_tolerance_percent": round(config["mag.intensity_tolerance"] * 100.0, 9),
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
                     + ("" if parts else "; no magnetometer calibration is configured "
                        "(mag.hard_iron, mag.soft_iron)"))
        return rec, None, notes
    notes.append("magnetic field check passed: " + "; ".join(res.notes))
    return rec, res, notes


def align(config: RunConfig, imu: ImuData, gnss: GnssData | None, spec, L_b: float,
          mag: MagData | None = None) -> dict:
    """Align from the log; returns the alignment record (degrees at this edge, for JSON).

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

    Raises
    ------
    AlignmentError
        No stationary start for levelling, or no way to get the heading.
    ConfigError
        The WMM declination is asked for (``mag.declination_source``) without ``time.date``.
    """
    f_b, w_b = imu.as_rates()
    still = stationary_samples(config, imu)
    k = int(np.argmax(~still)) if not still.all() else len(still)
    if k < 2 or imu.time[k - 1] - imu.time[0] < MIN_STATIC_S:
        raise AlignmentError(
            f"the log does not start with {MIN_STATIC_S:g} s at rest, so it cannot be levelled",
            source=imu.source, hint="give init.attitude, or start the log with the vehicle still")
    sl = slice(0, k)
    res = coarse_align(imu.time[sl], f_b[sl], w_b[sl], L_b,
                       accel_bias_sd=float(np.max(spec.accel_bias_sd)),
                       accel_noise_psd=float(np.max(spec.accel_noise_psd)),
                       gyro_bias_sd=float(np.max(spec.gyro_bias_sd)),
                       gyro_noise_psd=float(np.max(spec.gyro_noise_psd)))
    notes = list(res.notes)
    method = [res.method]
    yaw, sigma_yaw = res.yaw, res.sigma_yaw
    yaw_time = float(res.window[0])
    mag_rec: dict = {}
    refusals = [notes[0] if notes else "gyrocompassing refused"]
    if yaw is None and mag is not None and len(mag):
        mag_rec, mres, mag_notes = _mag_heading(config, imu, gnss, mag, res.window, res.roll,
                                                res.pitch, res.sigma_roll, L_b)
        notes.extend(mag_notes)
        if mres is not None:
            yaw, sigma_yaw = mres.yaw, mres.sigma_yaw
            method.append("magnetic heading (eqs. 62-63), declination from "
                          + mag_rec["declination_source"])
        else:
            refusals.append(mag_notes[-1])
    if yaw is None:
        track = None
        if gnss is not None and gnss.v_ea_n is not None:
            track = heading_from_track(np.nan_to_num(gnss.v_ea_n, nan=0.0), TRACK_MIN_SPEED)
        if track is None:
            raise AlignmentError("no heading: " + "; ".join(refusals)
                                 + f"; and no GNSS velocity above {TRACK_MIN_SPEED:g} m/s",
                                 source=imu.source, hint="give init.attitude (yaw)")
        yaw, j = track
        sv = 0.1 if gnss.sigma_v_n is None or not np.all(np.isfinite(gnss.sigma_v_n[j])) \
            else float(np.hypot(*gnss.sigma_v_n[j, :2]))
        sigma_yaw = float(np.hypot(sv / np.hypot(*gnss.v_ea_n[j, :2]), np.radians(1.0)))
        method.append(f"heading from the GNSS track at t = {gnss.time[j]:.3f} s")
        yaw_time = float(gnss.time[j])
        notes.append("the track heading is the course of the first GNSS velocity above "
                     f"{TRACK_MIN_SPEED:g} m/s (1 deg added to its sigma for sideslip and mounting); "
                     "it is the heading at yaw_time, not at the start of the log")
    return {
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
