"""One pedestrian-dead-reckoning run (``insproc pdr``): the order of the steps.

Rest detection (zupt.* detector keys) -> step detection on the specific-force magnitude ->
step features -> motion type -> heading (a given heading series, or the gyros about the
vertical from the initial heading with the magnetometer) -> heading offset and step-length
coefficients fitted from the GNSS velocities (pdr.calibrate) -> step lengths -> track with
sigma.  See :mod:`insproc.nav.pdr` for the methods (Groves 2015 sec. VIII, eq. 102).

Knows nothing of files: inputs arrive as containers, the result leaves as a
:class:`PdrResult` whose tables the io layer writes.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from insproc import earth
from insproc.errors import ConfigError, DataError
from insproc.estimation.pedestrian import STEP_SPEED_MODE_SIGMA, StepSpeedData
from insproc.nav import pdr
from insproc.pipeline.config import RunConfig
from insproc.timeseries import GnssData, ImuData, MagData

__all__ = ["PdrResult", "run_pdr", "detect_steps", "step_model_from_config", "MIN_CALIBRATION_S"]

#: GNSS velocities must cover at least this much walking for a fit [s]
MIN_CALIBRATION_S = 60.0
#: heading of the gyros between magnetometer pulls: assumed residual bias [rad/s]
RESIDUAL_GYRO_BIAS = np.radians(20.0) / 3600.0
#: walking speed for the span of velocities from GNSS positions [m/s]
WALKING_SPEED = 1.2
#: a fitted heading offset with a larger 1-sigma (after its prior: no better than a
#: magnetometer's 5 deg) is a finding [rad]
OFFSET_SIGMA_LIMIT = np.radians(5.0)
#: a fitted step-length model with a larger scale 1-sigma is a finding [-]: 5 %, where a PDR
#: distance is expected within 2-5 % (a 200 s hand-held walk with 4 Hz phone GNSS fits to
#: 2-3 %; 20 m fixes to 14 %)
SCALE_SIGMA_LIMIT = 0.05
#: largest turn of a step-length window with velocities from the positions' slope [rad]
SLOPE_WINDOW_TURN = np.radians(15.0)
#: a walk with more than this share of its steps in the swing mode (a swinging hand, a
#: trouser pocket: the device's yaw 30-60 deg off the walking direction) needs its heading
#: offset learned from the GNSS or given (pdr.heading_offset), else it is a finding [-]
SWING_SHARE_OFFSET = 0.2


@dataclass
class PdrResult:
    """Steps, track and model of a PDR run.

    steps : nav.pdr.Steps (with kind, heading, length); track : nav.pdr.Track after each step;
    model : the step-length model used; start : (L_b, lambda_b, h_b) of the track origin
    [rad, rad, m]; info, stats : JSON-ready records; time_span : (t0, t1) of the IMU record.
    """

    steps: pdr.Steps
    track: pdr.Track
    model: pdr.StepModel
    start: tuple[float, float, float]
    time_span: tuple[float, float]
    info: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    findings: list = field(default_factory=list)

    def _latlon(self, north: np.ndarray, east: np.ndarray):
        L0, lam0, h0 = self.start
        R_N, R_E = earth.radii_of_curvature(L0)
        return L0 + north / (R_N + h0), lam0 + east / ((R_E + h0) * np.cos(L0))

    def steps_table(self) -> dict[str, np.ndarray]:
        """steps.csv columns: time [s], length [m], heading [deg], motion, north, east [m],
        lat, lon [deg], sigma_n, sigma_e [m], frequency [Hz], accel_sd [m/s^2], mode (gait
        mode of the detection: trunk | swing)."""
        s, tk = self.steps, self.track
        L, lam = self._latlon(tk.north, tk.east)
        return {"time": s.time, "length": s.length,
                "heading": np.degrees(np.angle(np.exp(1j * s.heading))) % 360.0,
                "motion": s.kind, "north": tk.north, "east": tk.east,
                "lat": np.degrees(L), "lon": np.degrees(lam),
                "sigma_n": tk.sigma_n, "sigma_e": tk.sigma_e,
                "frequency": s.frequency, "accel_sd": np.sqrt(s.sigma2_f),
                "mode": s.mode if s.mode is not None else np.full(len(s), "trunk", dtype=object)}

    def track_table(self, rate: float) -> dict[str, np.ndarray]:
        """track.csv columns at ``rate`` [Hz] over the IMU record: time, north, east, lat, lon,
        sigma_n, sigma_e, heading [deg] (of the step in progress or the last one), motion
        (standing between steps), distance [m] walked so far."""
        t0, t1 = self.time_span
        t = t0 + np.arange(int(np.floor((t1 - t0) * rate + 1e-9)) + 1) / rate
        s = self.steps
        N, E, sn, se = self.track.at(t, s)
        L, lam = self._latlon(N, E)
        k = np.searchsorted(s.time, t, side="right")            # steps completed
        n = len(s)
        in_step = (k < n) & (t > (s.start[np.minimum(k, n - 1)] if n else t))
        motion = np.full(t.shape, "standing", dtype=object)
        heading = np.full(t.shape, np.nan)
        dist = np.zeros(t.shape)
        if n:
            kk = np.minimum(k, n - 1)
            motion[in_step] = s.kind[kk[in_step]]
            last = np.maximum(k - 1, 0)
            use = np.where(in_step, kk, last)
            heading = np.degrees(np.angle(np.exp(1j * s.heading[use]))) % 360.0
            heading[(k == 0) & ~in_step] = np.degrees(np.angle(np.exp(1j * s.heading[0]))) % 360.0
            cum = np.concatenate([[0.0], np.cumsum(s.length)])
            u = np.where(in_step, (t - s.start[kk]) / np.maximum(s.time[kk] - s.start[kk], 1e-9), 0.0)
            dist = cum[k] + np.clip(u, 0.0, 1.0) * np.where(in_step, s.length[kk], 0.0)
        return {"time": t, "north": N, "east": E, "lat": np.degrees(L), "lon": np.degrees(lam),
                "sigma_n": sn, "sigma_e": se, "heading": heading, "motion": motion,
                "distance": dist}


def step_model_from_config(config: RunConfig) -> pdr.StepModel:
    """The prior step-length model: fixed length, configured coefficients, or the default."""
    if config["pdr.step_model"] == "fixed":
        return pdr.StepModel.fixed(config["pdr.step_length"])
    given = config["pdr.coefficients"]
    model = pdr.StepModel()
    if given is None:
        return model
    coef = dict(model.coefficients)
    for kind, value in given.items():
        key = f"pdr.coefficients.{kind}"
        if kind not in coef:
            raise ConfigError(f"unknown motion type '{kind}'", source=key,
                              hint="types are " + ", ".join(coef))
        if not isinstance(value, (list, tuple)) or not 1 <= len(value) <= 4 or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
                for v in value):
            raise ConfigError("expected a list of 1 to 4 numbers [c0, cf, cs, ch] (SI)",
                              source=key)
        coef[kind] = tuple(float(v) for v in value) + (0.0,) * (4 - len(value))
    return replace(model, coefficients=coef, scale_sigma=0.03)


def _initial_heading(config: RunConfig, imu: ImuData, f_b, mag: MagData | None, still,
                     declination: float) -> tuple[float, float, str]:
    """Initial heading [rad], its 1-sigma [rad] and where it came from."""
    if config.init.euler is not None:
        return float(config.init.euler[2]), float(config["init.sigma_attitude"][2]), "init.attitude"
    if mag is not None and len(mag):
        t_end = imu.time[0] + 5.0
        if np.any(still):
            first = np.flatnonzero(~still)
            t_end = imu.time[first[0]] if first.size and first[0] > 0 else t_end
        sel = (mag.time >= imu.time[0]) & (mag.time <= max(t_end, imu.time[0] + 1.0))
        if np.count_nonzero(sel) >= 3:
            down = pdr.level_down_b(imu.time, f_b)
            d = down[np.clip(np.searchsorted(imu.time, mag.time[sel]), 0, len(imu) - 1)]
            psi = pdr.magnetic_heading_b(mag.m_b[sel], d, declination)
            return float(pdr.circular_mean(psi)), np.radians(5.0), \
                "magnetic heading at the start (eqs. 62-63)"
    return 0.0, np.pi, "none (0; corrected by the GNSS heading offset)"


def _start_position(config: RunConfig, imu: ImuData, gnss: GnssData | None):
    if config.init.has_position:
        return (config.init.L_b, config.init.lambda_b, config.init.h_b), "init.position"
    if gnss is not None and len(gnss):
        k = int(np.argmin(np.abs(gnss.time - imu.time[0])))
        if abs(gnss.time[k] - imu.time[0]) <= 5.0:
            return (float(gnss.L_a[k]), float(gnss.lambda_a[k]), float(gnss.h_a[k])), \
                f"GNSS fix at t = {gnss.time[k]:.3f} s"
    raise ConfigError("start position not given and no GNSS fix within 5 s of the first IMU "
                      "epoch", source="init.position",
                      hint="set init.position: [lat_deg, lon_deg, height_m] or --init-pos")


@dataclass(frozen=True)
class _CalibrationVelocity:
    """GNSS velocities for the PDR calibration: v (n, 3) NED [m/s], sigma_v (per axis, m/s),
    source (for the record), span (their window when they are the positions' slope, else 0)
    [s], end_sigma (the smoothed position's 1-sigma at a window end, for the positions'
    slope; else None) [m]."""

    v: np.ndarray
    sigma_v: float
    source: str
    span: float = 0.0
    end_sigma: float | None = None


def _gnss_velocity(gnss: GnssData, window_s: float) -> _CalibrationVelocity:
    """GNSS NED velocities and their horizontal sigma; from the positions when the log has
    none: their least-squares slope (:mod:`insproc.sensors.gnss_track`) over the shortest span
    whose sigma is a third of a walking speed (at most half ``pdr.calibration_window``),
    with the sigma of the position sigma."""
    from insproc.sensors.gnss_track import slope_end_sigma, span_for_speed, velocity_from_positions

    if gnss.v_ea_n is not None and np.any(np.all(np.isfinite(gnss.v_ea_n[:, :2]), axis=1)):
        s = 0.2
        if gnss.sigma_v_n is not None and np.any(np.isfinite(gnss.sigma_v_n[:, 0])):
            s = float(np.nanmedian(gnss.sigma_v_n[:, :2]))
        # the velocities' own scatter from epoch to epoch bounds a declared sigma that is too
        # large (a walker's speed changes little in a GNSS interval), and replaces one more
        # than 2x below it (too small: the fit would take its windows as exact)
        dv = np.diff(gnss.v_ea_n[:, :2], axis=0)
        dt = np.diff(gnss.time)
        ok = np.all(np.isfinite(dv), axis=1) & (dt <= 1.5 * np.median(dt))
        if np.count_nonzero(ok) >= 20:
            scatter = 1.4826 * float(np.median(np.abs(dv[ok]))) / np.sqrt(2.0)
            s = float(scatter if s < 0.5 * scatter else min(s, scatter))
        return _CalibrationVelocity(gnss.v_ea_n, s, "GNSS velocities")
    span = span_for_speed(gnss, WALKING_SPEED, longest=max(1.0, 0.5 * window_s))
    pv = velocity_from_positions(gnss, span)
    s = float(np.nanmedian(pv.gnss.sigma_v_n[:, :2]))
    return _CalibrationVelocity(pv.gnss.v_ea_n, s, pv.line, span=pv.span,
                                end_sigma=float(slope_end_sigma(pv.sigma_r, pv.m)))


def _walking_direction(cv: _CalibrationVelocity, dt_g: float, speed: float,
                       heading_sigma: float) -> tuple[str, float, float]:
    """What the step-length fit projects the GNSS velocities onto: the one whose error
    biases the window distances least (:func:`insproc.nav.pdr.gnss_window_distances`):
    the GNSS course, lengthened by ``sigma_s^2 / (2 v^2)`` (sigma_s the velocity noise
    after the course smoothing), or the steps' heading, shortened by ``sigma_psi^2 / 2``.
    Returns (choice, the two relative biases)."""
    k_s = max(1, int(round(pdr.COURSE_SMOOTH_S / dt_g)))
    sigma_s = cv.sigma_v if cv.span > 0.0 else cv.sigma_v / np.sqrt(k_s)
    b_course = float(sigma_s**2 / (2.0 * max(speed, 0.1) ** 2))
    b_heading = float(heading_sigma**2 / 2.0)
    return ("heading" if b_heading < b_course else "course"), b_course, b_heading


def detect_steps(config: RunConfig, imu: ImuData):
    """The steps of the log by the configured detector (the pdr.* detector keys, the zupt.*
    rest test): ``(steps, still, settings)`` (:func:`insproc.nav.pdr.detect_steps`: trunk
    peaks and valleys, or a swinging limb's reversals)."""
    from insproc.estimation.detectors import stationary_mask

    f_b, w_b = imu.as_rates()
    still = stationary_mask(imu.time, f_b, w_b, window_s=config["zupt.window"],
                            accel_threshold=max(config["zupt.accel_threshold"], 0.01),
                            gyro_threshold=config["zupt.gyro_threshold"])
    det = pdr.DetectorSettings(peak_threshold=config["pdr.peak_threshold"],
                               valley_threshold=config["pdr.valley_threshold"],
                               window_s=config["pdr.window"],
                               min_interval_s=config["pdr.min_step_interval"],
                               max_interval_s=config["pdr.max_step_interval"])
    return pdr.detect_steps(imu.time, f_b, det, stationary=still, omega_ib_b=w_b), still, det


def run_pdr(config: RunConfig, imu: ImuData, gnss: GnssData | None = None,
            mag: MagData | None = None, *, heading=None, height=None) -> PdrResult:
    """Pedestrian dead reckoning over one log.

    Parameters
    ----------
    config : RunConfig
        pdr.*, zupt.* (rest detector), init.*, mag.* and time.* keys.
    imu : ImuData
        Body-worn IMU.
    gnss : GnssData, optional
        For the start position and the calibration.
    mag : MagData, optional
        For the heading.
    heading : (time (m,), psi (m,) [rad], sigma (m,) [rad] or None), optional
        A heading series from another attitude source (INS, AHRS), used instead of the
        built-in gyro/magnetometer heading.
    height : (time (m,), h (m,) [m]), optional
        A smooth height source (barometer) for the slope term and the stairs class.

    Returns
    -------
    PdrResult

    Raises
    ------
    DataError
        No step found, or too little data.
    ConfigError
        Missing start position, calibration demanded without GNSS velocities.
    """
    from insproc.nav.alignment import apply_mag_calibration
    from insproc.pipeline.align import declination_for

    imu = imu.between(config.start, config.end)
    if len(imu) < 10:
        raise DataError("fewer than ten IMU samples inside the processing window",
                        source=imu.source, hint="check time.start / time.end")
    f_b, w_b = imu.as_rates()
    steps, still, det = detect_steps(config, imu)
    if len(steps) < 2:
        raise DataError(f"{len(steps)} step(s) found in the IMU log: nothing to dead-reckon",
                        source=imu.source,
                        hint="is the IMU body-worn and the log of a walk? lower pdr.peak_threshold")
    h_t = h_v = None
    if height is not None:
        h_t, h_v = (np.asarray(a, dtype=float) for a in height)
    steps = pdr.step_features(steps, imu.time, f_b, max_interval_s=det.max_interval_s,
                              height_time=h_t, height=h_v)
    steps = pdr.classify_steps(steps, pdr.ClassifierSettings(
        run_frequency=config["pdr.run_frequency"]), has_height=height is not None)

    start, start_from = _start_position(config, imu, gnss)
    declination, _, dec_source, _ = declination_for(config, start[0], start[1], start[2],
                                                    imu.time)
    m_cal = None
    if mag is not None and len(mag):
        hard, soft = config["mag.hard_iron"], config["mag.soft_iron"]
        m_cal = replace(mag, m_b=apply_mag_calibration(
            mag.m_b, None if hard is None else np.asarray(hard),
            None if soft is None else np.asarray(soft)))
    if heading is not None:
        ht, hpsi = np.asarray(heading[0], float), np.asarray(heading[1], float)
        psi = np.interp(imu.time, ht, np.unwrap(hpsi))
        sig = np.interp(imu.time, ht, np.asarray(heading[2], float)) if len(heading) > 2 and \
            heading[2] is not None else np.full(len(imu), np.radians(3.0))
        heading_from = "given heading series"
        psi0_from = heading_from
    else:
        psi0, s_psi0, psi0_from = _initial_heading(config, imu, f_b, m_cal, still, declination)
        spec = None
        try:
            from insproc.pipeline.run import imu_spec

            spec = imu_spec(config)
        except ConfigError:
            pass
        psd = float(np.mean(spec.gyro_noise_psd)) if spec is not None else (np.radians(1.0) / 60.0) ** 2
        psi, sig = pdr.gyro_mag_heading(
            imu.time, f_b, w_b, psi0, stationary=still,
            mag_time=None if m_cal is None else m_cal.time,
            m_b=None if m_cal is None else m_cal.m_b, declination=declination,
            tau_s=config["pdr.heading_tau"], L_b=start[0], gyro_noise_psd=psd,
            gyro_bias_sd=RESIDUAL_GYRO_BIAS, psi0_sigma=s_psi0)
        heading_from = "gyros about the vertical" + (" + magnetometer" if m_cal is not None else "")
    steps = pdr.step_headings(steps, imu.time, psi)

    model = step_model_from_config(config)
    calibration: dict = {"mode": config["pdr.calibrate"], "fitted": False}
    want = config["pdr.calibrate"]
    fit_ok = want != "none" and config["pdr.step_model"] == "model" and gnss is not None and \
        len(gnss) > 3
    if want == "gnss" and not fit_ok:
        raise ConfigError("a calibration from GNSS needs a GNSS log and pdr.step_model: model",
                          source="pdr.calibrate", hint="give the GNSS log or set pdr.calibrate: auto")
    given_offset = config["pdr.heading_offset"]
    offset = 0.0 if given_offset is None else float(given_offset)
    if given_offset is not None:
        calibration.update(heading_offset_deg=float(np.degrees(offset)),
                           heading_offset_from="pdr.heading_offset (configured)")
    findings: list = []
    if fit_ok:
        g = gnss.between(float(imu.time[0]), float(imu.time[-1]))
        cv = _gnss_velocity(g, config["pdr.calibration_window"]) if len(g) > 5 else None
        walking_s = float(np.sum(1.0 / steps.frequency))
        if cv is not None and walking_s >= MIN_CALIBRATION_S:
            v, s_v = cv.v, cv.sigma_v
            off, s_off = pdr.gnss_heading_offset(steps, g.time, v, correlation_s=cv.span,
                                                 with_sigma=True)
            # the offset against its prior: none with the initial heading's own sigma; none
            # known for a swinging hand or a pocket, whose yaw is 30-60 deg off the walk
            s_prior = s_psi0 if heading is None and not _mostly_swing(steps) else np.pi
            if given_offset is not None:
                s_post = 0.0                     # the user's: not fitted
            elif off is None:
                offset, s_post = 0.0, float(s_prior)
            else:
                w = s_prior**2 / (s_prior**2 + s_off**2)
                offset, s_post = float(w * off), float(np.sqrt(w) * s_off)
            speed = np.hypot(v[:, 0], v[:, 1])
            moving = speed[np.isfinite(speed) & (speed > 0.5)]
            v_walk = float(np.median(moving)) if moving.size else WALKING_SPEED
            # the heading's error after the offset: what grew since the start (the initial
            # error is common to every step, and the offset takes it out) and the offset's
            s_grown = np.sqrt(np.maximum(np.interp(steps.time, imu.time, sig) ** 2 - sig[0] ** 2, 0.0))
            s_head = float(np.hypot(np.median(s_grown), s_post))
            direction, b_course, b_heading = _walking_direction(
                cv, float(np.median(np.diff(g.time))), v_walk, s_head)
            fitted = pdr.fit_step_model(steps, g.time, v, sigma_v=s_v,
                                        window_s=config["pdr.calibration_window"], prior=model,
                                        heading_offset=offset, walking_direction=direction,
                                        end_sigma=cv.end_sigma, velocity_span=cv.span,
                                        max_turn=SLOPE_WINDOW_TURN if cv.span > 0.0 else None)
            if any(fitted.fitted.values()):
                model = fitted
                calibration.update(fitted=True, source=cv.source, velocity_sigma_m_s=s_v,
                                   windows=dict(fitted.fitted))
            calibration.update(
                heading_offset_deg=float(np.degrees(offset)),
                heading_offset_from="pdr.heading_offset (configured)" if given_offset is not None
                else "GNSS" if off is not None else "none (0)",
                sigma_heading_offset_deg=float(np.degrees(s_post)),
                measured_heading_offset_deg=None if off is None else float(np.degrees(off)),
                sigma_measured_heading_offset_deg=None if off is None else float(np.degrees(s_off)),
                walking_direction=direction,
                distance_bias_percent={"course": 100.0 * b_course, "heading": 100.0 * b_heading})
            findings.extend(_calibration_findings(calibration, model, steps))
        elif want == "gnss":
            raise ConfigError(f"too little GNSS for the calibration ({walking_s:.0f} s of "
                              f"walking, {MIN_CALIBRATION_S:.0f} s needed)", source="pdr.calibrate")
    findings.extend(_offset_findings(calibration, steps, given_offset is not None, findings,
                                     gnss is not None and len(gnss) > 0))
    steps = replace(steps, heading=steps.heading + offset)
    steps = pdr.step_lengths(steps, model)
    s_step = np.interp(steps.time, imu.time, sig)
    if heading is None and offset != 0.0 and psi0_from.startswith("none"):
        s_step = np.minimum(s_step, np.radians(5.0))
    track = pdr.dead_reckon(steps, sigma_heading=s_step, scale_sigma=model.scale_sigma)
    kinds, counts = np.unique(steps.kind.astype(str), return_counts=True)
    info = {"mode": "pedestrian dead reckoning (steps from the specific-force magnitude, or "
                    "a swinging limb's reversals)",
            "start": {"from": start_from, "lat_deg": float(np.degrees(start[0])),
                      "lon_deg": float(np.degrees(start[1])), "height_m": float(start[2])},
            "heading": {"from": heading_from, "initial": psi0_from,
                        "declination_deg": float(np.degrees(declination)),
                        "declination_from": dec_source},
            "step_model": config["pdr.step_model"], "calibration": calibration,
            "model": model.to_dict(),
            "window": {"start": float(imu.time[0]), "end": float(imu.time[-1])}}
    stats = {"steps": len(steps), "distance_m": float(steps.length.sum()),
             "bouts": int(steps.bout.max() + 1), "motion": {str(k): int(c) for k, c in zip(kinds, counts)},
             "gait_modes": {str(k): int(c) for k, c in zip(*np.unique(
                 np.asarray(steps.mode).astype(str), return_counts=True))},
             "mean_step_length_m": float(steps.length.mean()),
             "mean_step_frequency_hz": float(np.mean(steps.frequency)),
             "final_north_m": float(track.north[-1]), "final_east_m": float(track.east[-1]),
             "final_sigma_m": float(np.hypot(track.sigma_n[-1], track.sigma_e[-1])),
             "stationary_fraction": float(np.mean(still)), "duration_s": imu.duration}
    return PdrResult(steps=steps, track=track, model=model, start=start,
                     time_span=(float(imu.time[0]), float(imu.time[-1])), info=info, stats=stats,
                     findings=findings)


def _calibration_findings(calibration: dict, model: pdr.StepModel, steps: pdr.Steps) -> list:
    """Findings (severity error, type ``pdr_calibration``) of a poorly determined fit: a
    heading offset whose 1-sigma is above OFFSET_SIGMA_LIMIT, or a fitted step model whose
    scale 1-sigma is above SCALE_SIGMA_LIMIT."""
    out = []
    s_off = np.radians(calibration["sigma_heading_offset_deg"])
    if s_off > OFFSET_SIGMA_LIMIT:
        out.append(_finding(
            steps, "heading", "pdr_calibration",
            f"heading offset {calibration['heading_offset_deg']:+.1f} deg poorly determined "
            f"from the GNSS ({calibration.get('source', 'GNSS')}): 1-sigma "
            f"{calibration['sigma_heading_offset_deg']:.1f} deg (above "
            f"{np.degrees(OFFSET_SIGMA_LIMIT):g} deg); give init.attitude or a "
            "magnetometer, or GNSS velocities"))
    if calibration.get("fitted") and model.scale_sigma > SCALE_SIGMA_LIMIT:
        out.append(_finding(
            steps, "step_length", "pdr_calibration",
            f"step lengths poorly determined from the GNSS ({calibration['source']}): "
            f"scale 1-sigma {100.0 * model.scale_sigma:.1f} % (above "
            f"{100.0 * SCALE_SIGMA_LIMIT:g} %); a longer walk with GNSS, or "
            "pdr.calibrate: none with pdr.coefficients"))
    return out


def _swing_steps(steps: pdr.Steps) -> int:
    """How many steps are of the swing mode (steps.csv ``mode``)."""
    if steps.mode is None or len(steps) == 0:
        return 0
    return int(np.count_nonzero(np.asarray(steps.mode).astype(str) == "swing"))


def _mostly_swing(steps: pdr.Steps) -> bool:
    """More than :data:`SWING_SHARE_OFFSET` of the steps are of the swing mode."""
    return _swing_steps(steps) > SWING_SHARE_OFFSET * len(steps)


def _finding(steps: pdr.Steps, channel: str, kind: str, detail: str):
    """A finding of severity error over the walk (``insproc.integrity.events``)."""
    from insproc.integrity.events import IntegrityEvent

    return IntegrityEvent(sensor="pdr", channel=channel, t_start=float(steps.time[0]),
                          t_end=float(steps.time[-1]), type=kind, severity="error",
                          action="flagged", detail=detail)


def _offset_findings(calibration: dict, steps: pdr.Steps, given: bool, findings: list,
                     have_gnss: bool) -> list:
    """A heading offset left at 0 for a device whose yaw is not along the walk: a finding.

    Swing-mode steps (steps.csv ``mode``: a phone in a swinging hand, about -30 deg off the
    walking direction, or in a trouser pocket, about +60 deg) are headed by the device's yaw
    plus the offset; when more than :data:`SWING_SHARE_OFFSET` of the steps are of that mode
    and the offset was neither given (``pdr.heading_offset``) nor learned from the GNSS
    (none, too short, ``pdr.calibrate: none``, or no offset found), the track runs off at
    that angle (a 245 m swinging walk: 65 m at its end).  One finding of severity error,
    type ``pdr_heading_offset``; none when the GNSS fit's own offset finding
    (:func:`_calibration_findings`) already says the offset is poorly determined."""
    n = len(steps)
    n_swing = _swing_steps(steps)
    if given or n == 0 or n_swing <= SWING_SHARE_OFFSET * n:
        return []
    if calibration.get("measured_heading_offset_deg") is not None:
        return []                                # learned (a poor one has its own finding)
    if any(f.type == "pdr_calibration" and f.channel == "heading" for f in findings):
        return []
    if not have_gnss:
        why = "there is no GNSS"
    elif calibration.get("mode") == "none":
        why = "pdr.calibrate is none"
    elif "heading_offset_deg" not in calibration:
        why = "the GNSS covers too little of the walk for a fit"
    else:
        why = "the GNSS gave no walking direction to fit it to"
    return [_finding(
        steps, "heading", "pdr_heading_offset",
        f"{n_swing} of {n} steps are of a swinging hand or a pocket (steps.csv mode "
        f"swing), whose yaw is not along the walk, and the heading offset could not be "
        f"learned: {why}; the track is headed by the device's yaw (offset 0); give "
        f"pdr.heading_offset [deg] or a GNSS log")]


def step_speeds(config: RunConfig, imu: ImuData, gnss: GnssData | None = None,
                mag: MagData | None = None) -> StepSpeedData:
    """PDR strides as mean-speed measurements for the integrated filter (pdr.aiding; the
    model in :mod:`insproc.estimation.pedestrian`): consecutive pairs of steps of one bout,
    one gait mode and one motion type, each the stride length over its duration, at the
    end of the stride.  The step model is calibrated from the GNSS given (pass the GNSS the
    filter uses: without evaluation outages).

    1-sigma: the two steps' random length error (``sigma_length``) and the model's
    systematic scale error (``scale_sigma`` times the speed), over the duration, with the
    gait mode's share (:data:`~insproc.estimation.pedestrian.STEP_SPEED_MODE_SIGMA`) in
    quadrature."""
    res = run_pdr(config, imu, gnss, mag)
    st = res.steps
    n = len(st)
    mode = np.asarray(st.mode if st.mode is not None else np.full(n, "trunk")).astype(str)
    kind = np.asarray(st.kind).astype(str)
    sig_len = np.asarray(st.sigma_length if st.sigma_length is not None else
                         np.full(n, 0.05), float)
    t_end, t0, speed, sigma = [], [], [], []
    k = 0
    while k + 1 < n:
        a, b = k, k + 1
        same = (st.bout[a] == st.bout[b] and mode[a] == mode[b] and kind[a] == kind[b]
                and kind[a] != "standing")
        if not same:
            k += 1
            continue
        T = float(st.time[b] - st.start[a])
        if T > 0.3 and np.isfinite(st.length[a] + st.length[b]):
            s = float(st.length[a] + st.length[b]) / T
            rand = float(np.hypot(sig_len[a], sig_len[b])) / T
            sys_ = res.model.scale_sigma * s
            t_end.append(float(st.time[b]))
            t0.append(float(st.start[a]))
            speed.append(s)
            sigma.append(float(np.sqrt(rand**2 + sys_**2 + STEP_SPEED_MODE_SIGMA[mode[a]]**2)))
        k += 2
    m = len(t_end)
    nan = np.full(m, np.nan)
    return StepSpeedData(time=np.array(t_end), v_b=np.column_stack([np.array(speed), nan, nan])
                         .reshape(m, 3), sigma_v_b=np.column_stack([np.array(sigma), nan, nan])
                         .reshape(m, 3), window_start=np.array(t0), source="PDR strides")
