"""The forward pass: closed-loop error-state Kalman filter around the strapdown INS.

Groves (2015) secs. VI-VII; book ch. 14.  One loop function, :func:`run_forward`, owns the
navigation state, the error covariance and the preallocated history (style habit 4):

1. Between filter epochs (every ``interval``, and at every aiding epoch) the compiled NED
   strapdown integrates the bias-compensated increments (eqs. 35-44, sec. VI.E).
2. At each filter epoch the error covariance is propagated over the interval with the system
   model of eqs. 72-83 evaluated at the current solution and the interval's mean specific
   force (:mod:`insproc.estimation.propagation`).
3. The measurements of that epoch are processed one after the other (Joseph-form updates with
   a chi-square innovation gate, :func:`insproc.kalman.update`): GNSS position and velocity
   with lever arm, predicted at the exact GNSS time by interpolating the solution between the
   two IMU epochs around it (no half-interval timing error); ZUPT/ZARU while stationary;
   the land-vehicle non-holonomic constraints while moving (the lateral one skipped above a
   yaw-rate threshold, since tyres slip sideways in turns); magnetometer heading.
4. The estimated errors are fed back (eqs. 91-93): position, velocity and attitude corrected,
   biases accumulated into the IMU compensation, error state reset to zero.

Knows nothing of files or config formats: settings arrive as a :class:`FilterSettings`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from insproc import earth, kalman
from insproc.errors import NumericalError
from insproc.estimation import measurements as meas
from insproc.estimation.adaptive import AdaptiveNoise
from insproc.estimation.noise_floor import FloorCheck
from insproc.estimation.pedestrian import (PedestrianSettings, StanceConstraints, StepSpeedAiding,
                                           StepSpeedData)
from insproc.estimation.correction import lever_arm_update
from insproc.estimation.history import NOMINAL, HistoryBuffer, MemoryStore
from insproc.estimation.propagation import (advance_plain, core_noise, feed_back,
                                             gnss_position_velocity, joseph_update, layout_offsets,
                                             mean_compensated, nhc_model, propagate_core,
                                             record_nominal, rotate_in_place, shift_window,
                                             suspension_pitch_term)
from insproc.estimation.states import INS15, StateLayout
from insproc.estimation.vibration import gyro_noise_factor, vibration_level
from insproc.nav.increments import compute_increments
from insproc.nav.mechanization import NavState, ned_kernel
from insproc.sensors.spec import ImuErrorSpec
from insproc.timeseries import GnssData, ImuData, MagData, OdometryData, Trajectory

__all__ = ["FilterSettings", "ForwardResult", "run_forward", "MEASUREMENT_TYPES", "euler_sigma"]

MEASUREMENT_TYPES = ("gnss_pos", "gnss_vel", "zupt", "zaru", "zero_pos", "nhc", "mag_heading",
                     "odometry")


@dataclass(frozen=True)
class FilterSettings:
    """Everything the forward filter needs besides the data (SI units).

    Attributes
    ----------
    spec : ImuErrorSpec
        IMU noise model (noise PSDs, bias sds as initial uncertainties, bias PSDs / GM).
    layout : StateLayout
        Error-state layout (default: the 15 states of eq. 67).
    interval : float
        Filter epoch interval [s]: covariance propagation and continuous constraints.
    gate_probability : float or None
        Chi-square gate of every update (None: accept all).
    max_rejections : int
        After this many consecutive rejected GNSS position (or velocity) updates the next one
        is accepted anyway (the filter may have diverged in an outage rather than the GNSS
        being wrong; with the velocities refused for good a diverged heading never recovers).
    l_ba_b : (3,) GNSS antenna lever arm, body FRD [m].
    gnss_position, gnss_velocity : bool
        Use these GNSS measurements.
    gnss_sigma_r_n, gnss_sigma_v_n : (3,)
        Sigmas used where the GNSS file has none [m, m/s].
    gnss_sigma_scale : float
        Factor on every GNSS sigma (files' sigmas are often optimistic).
    fix_scale : dict of int -> float
        Extra sigma factor by fix quality (0 none, 1 single, 2 DGNSS, 4 RTK fixed, 5 float).
    init_sigma_r_n, init_sigma_v_n, init_sigma_euler : (3,)
        Initial 1-sigma of position [m], velocity [m/s], roll/pitch/yaw [rad].
    init_sigma_lever_arm [m], init_sigma_mounting [rad; scalar or roll, pitch, yaw],
    init_sigma_sideslip [rad per m/s^2],
    init_sigma_g_sensitivity [rad/s per m/s^2]
        Initial 1-sigma of the optional lever-arm, mounting, sideslip and g-sensitivity states.
    zupt, zaru, zero_position : bool
        Stationary updates (need the ``stationary`` mask of run_forward).
    zupt_sigma [m/s], zaru_sigma [rad/s], zero_position_sigma [m]
    zupt_max_speed : [m/s] stationary updates only while the solution is slower than this:
        a body cruising straight at constant speed looks stationary to an IMU-only detector
    nhc : bool
        Land-vehicle non-holonomic constraints (eqs. 100-101).
    nhc_sigma_lateral, nhc_sigma_vertical : [m/s]
    nhc_yaw_rate_threshold : [rad/s] above it the lateral constraint is skipped, or, with
        ``nhc_turn_sigma`` set, kept with its sigma raised by ``nhc_turn_sigma * |a_lat|``
        [m/s per m/s^2] (tyre sideslip grows with the lateral acceleration v * yaw rate)
    nhc_min_speed : [m/s] below it no NHC (ZUPT covers rest)
    l_bv_b : (3,) lever arm from the IMU to the vehicle reference point (rear axle) [m]
    C_b_v : (3, 3) IMU-to-vehicle rotation (mounting)
    mag_heading : bool; declination [rad]; mag_sigma [rad]
    odometry : bool
        Odometry updates (``run_forward(odometry=...)``): the vehicle-frame velocity of the
        reference point at ``l_bv_b``, through the mounting ``C_b_v``.
    odometry_sigma : [m/s] where the odometry data has none; odometry_components: which of
        x, y, z to use; odometry_scale_factor: known odometer scale-factor error [-]
    odometry_sigma_scale : float
        Factor on the odometry data's own sigmas (not on ``odometry_sigma``).
    odometry_source : {"wheel", "pdr"}
        What the odometry measurements are: wheel odometry, or PDR step speeds (which enter
        through the same model); chooses their noise floor.
    gnss_velocity_sigma_scale : float
        Factor on the GNSS velocity sigmas, on top of ``gnss_sigma_scale``.
    platform : str, optional
        Platform preset name (car, pedestrian-foot, ...), for the platform rows of the noise
        floor (:data:`insproc.estimation.noise_floor.NOISE_FLOOR`).
    noise_floor : bool
        Raise every declared measurement sigma below its physical floor to it
        (:mod:`insproc.estimation.noise_floor`; counted in ``stats["noise_floor"]``).
    adaptive : bool
        Adaptive measurement noise (:mod:`insproc.estimation.adaptive`): per aiding type, a
        window whose robust NIS ratio says the declared sigma is too small scales that type's
        R for the following updates (recorded in ``stats["adaptive"]``).  False, with
        ``noise_floor`` False too: the filter of before, bit for bit.
    adaptive_window : [s] length of an adaptive window
    adaptive_threshold : robust NIS ratio above which a type's R is scaled
    adaptive_max_factor : largest sigma factor of the adaptation (R at most its square)
    hold_height : bool
        Hold the vertical channel in the strapdown (for runs with no height aiding at all).
    noise_scale : float
        Factor on the IMU noise PSDs of Q.
    gnss_velocity_latency : float
        The GNSS velocities describe the motion this long before their time stamp [s] (a
        receiver's filtered velocity lags its position): they are predicted as
        ``v(t) - latency * a_n`` with the interval's acceleration.
    vibration_noise : bool
        Scale the gyro noise PSD per filter interval by the vibration power of the angular
        rates relative to the record's median, at least 1 (:mod:`insproc.estimation.vibration`).
    zaru_gyro_threshold : float or None
        ZARU's extra test [rad/s]: only when the interval's mean rate w.r.t. the Earth is below
        it (None: with every stationary epoch).
    pedestrian : PedestrianSettings or None
        Heading and height constraints at the start of every stance phase of a foot-mounted
        INS (:mod:`insproc.estimation.pedestrian`).
    """

    spec: ImuErrorSpec
    layout: StateLayout = INS15
    interval: float = 0.1
    gate_probability: float | None = 0.9999
    max_rejections: int = 5
    l_ba_b: tuple = (0.0, 0.0, 0.0)
    gnss_position: bool = True
    gnss_velocity: bool = True
    gnss_sigma_r_n: tuple = (1.0, 1.0, 2.0)
    gnss_sigma_v_n: tuple = (0.1, 0.1, 0.2)
    gnss_sigma_scale: float = 1.0
    fix_scale: dict = field(default_factory=lambda: {0: 100.0, 1: 1.0, 2: 1.0, 4: 1.0, 5: 1.0})
    init_sigma_r_n: tuple = (1.0, 1.0, 1.0)
    init_sigma_v_n: tuple = (0.1, 0.1, 0.1)
    init_sigma_euler: tuple = (np.radians(1.0), np.radians(1.0), np.radians(5.0))
    init_sigma_lever_arm: float = 1.0
    init_sigma_mounting: float = np.radians(2.0)
    init_sigma_sideslip: float = np.radians(1.0)
    init_sigma_odometer_scale: float = 0.02
    init_sigma_suspension_pitch: float = 0.01
    init_sigma_g_sensitivity: float = 5e-5
    zupt: bool = False
    zaru: bool = False
    zero_position: bool = False
    zupt_sigma: float = 0.01
    zupt_max_speed: float = 1.0
    zaru_sigma: float = np.radians(0.01)
    zero_position_sigma: float = 0.01
    nhc: bool = False
    nhc_sigma_lateral: float = 0.1
    nhc_sigma_vertical: float = 0.1
    nhc_yaw_rate_threshold: float = 0.05
    nhc_turn_sigma: float | None = None
    nhc_min_speed: float = 0.5
    l_bv_b: tuple = (0.0, 0.0, 0.0)
    C_b_v: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    mag_heading: bool = False
    declination: float = 0.0
    mag_sigma: float = np.radians(2.0)
    odometry: bool = False
    odometry_sigma: float = 0.05
    odometry_components: tuple = ("x",)
    odometry_scale_factor: float = 0.0
    odometry_sigma_scale: float = 1.0
    odometry_source: str = "wheel"
    gnss_velocity_sigma_scale: float = 1.0
    platform: str | None = None
    noise_floor: bool = True
    adaptive: bool = True
    adaptive_window: float = 10.0
    adaptive_threshold: float = 4.0
    adaptive_max_factor: float = 10.0
    hold_height: bool = False
    noise_scale: float = 1.0
    vibration_noise: bool = False
    gnss_velocity_latency: float = 0.0
    coning_sculling: bool = True
    zaru_gyro_threshold: float | None = None
    pedestrian: PedestrianSettings | None = None


def _at_filter_rate(times: np.ndarray, t: np.ndarray, interval: float):
    """Epochs of an aiding log inside the IMU record, thinned to about one per filter interval:
    (their indices in the log, the IMU samples they map to)."""
    sel = np.flatnonzero((times > t[0]) & (times <= t[-1]))
    idx = np.searchsorted(t, times[sel], side="left")
    step = max(1, int(round(interval / max(np.median(np.diff(times)) if times.size > 1 else 1.0, 1e-9))))
    return sel[::step], idx[::step]


#: A GNSS position after this long without an accepted one is taken as re-acquisition: it is
#: accepted with the covariance inflated to fit it, rather than gated against a prior that a
#: poor model may have made overconfident in the outage [s].
REACQUIRE_AFTER_S = 10.0


@dataclass
class ForwardResult:
    """Forward-filter output.

    trajectory : Trajectory at every IMU epoch, with sigma_r_n, sigma_v_n, sigma_euler
        (linearly interpolated between filter epochs) and bias columns in ``extra``; None
        when run with ``keep_trajectory=False``.
    epochs : dict of arrays at the filter epochs (time, biases, their sigmas, P diagonal,
        NED position / velocity / Euler sigmas; ``P_r_n``, ``P_r_n_prior``: the NED position
        covariance [m^2] after and before the epoch's updates, for protection levels).
    innovations : dict of arrays, one row per measurement component (time, type, component,
        innovation, sigma, normalised, accepted).
    stats : counts and NIS statistics per measurement type.
    increments : the IMU increments the pass integrated (nav.increments), kept when it
        recorded a store, so that the smoother re-runs the strapdown on the same ones.
    """

    trajectory: Trajectory | None
    epochs: dict
    innovations: dict
    stats: dict
    increments: object = None


class _Innovations:
    """Append-only columnar record of every measurement component."""

    def __init__(self) -> None:
        # one entry per update (the arrays are built once, at the end)
        self._time: list[float] = []
        self._name: list[str] = []
        self._labels: list[tuple] = []
        self._nu: list[np.ndarray] = []
        self._S_diag: list[np.ndarray] = []
        self._accepted: list[bool] = []
        self._nis: list[float] = []
        self._R_diag: list[np.ndarray] = []
        self._loglik: list[float] = []

    def add(self, t: float, m, res, factor: float = 1.0) -> None:
        """One update; ``factor``: the adaptive factor its R was used with."""
        self._time.append(t)
        self._name.append(m.name)
        self._labels.append(m.labels)
        self._nu.append(res.nu)
        self._S_diag.append(res.S.diagonal())
        self._accepted.append(res.accepted)
        self._nis.append(res.nis)
        r = _r_diag(m)
        self._R_diag.append(r if factor == 1.0 else r * factor)
        self._loglik.append(_log_likelihood(res.S, res.nis))

    def arrays(self) -> dict:
        """One row per measurement component."""
        sizes = np.array([len(lab) for lab in self._labels], dtype=np.int64)
        if sizes.size == 0:
            empty = np.empty(0)
            return {"time": empty, "type": np.empty(0, dtype=object),
                    "component": np.empty(0, dtype=object), "innovation": empty,
                    "sigma": empty, "normalised": empty, "accepted": np.empty(0, dtype=bool)}
        nu = np.concatenate(self._nu).astype(float)
        sigma = np.sqrt(np.concatenate(self._S_diag).astype(float))
        return {"time": np.repeat(np.asarray(self._time, dtype=float), sizes),
                "type": np.repeat(np.asarray(self._name, dtype=object), sizes),
                "component": np.array([c for lab in self._labels for c in lab], dtype=object),
                "innovation": nu, "sigma": sigma, "normalised": nu / sigma,
                "accepted": np.repeat(np.asarray(self._accepted, dtype=bool), sizes)}

    def stats(self) -> dict:
        """Per measurement type: updates accepted and rejected, degrees of freedom, the
        mean NIS of the accepted updates (the ones the filter used) against its expectation,
        the innovation log-likelihood summed over all its updates (see
        :func:`_log_likelihood`), and per component the mean share of the measurement noise
        in the predicted innovation variance, R_ii / S_ii, over the accepted updates."""
        out = {}
        names = np.asarray(self._name, dtype=object)
        nis = np.asarray(self._nis, dtype=float)
        acc = np.asarray(self._accepted, dtype=bool)
        loglik = np.asarray(self._loglik, dtype=float)
        for name in dict.fromkeys(self._name):
            sel = names == name
            k = int(np.flatnonzero(sel)[-1])
            dof = len(self._labels[k])
            used = nis[sel & acc]
            share: dict = {}
            for i in np.flatnonzero(sel & acc):
                for c, r, s in zip(self._labels[i], self._R_diag[i], self._S_diag[i]):
                    share.setdefault(c, []).append(r / s if s > 0 else np.nan)
            out[name] = {"accepted": int(np.count_nonzero(sel & acc)),
                         "rejected": int(np.count_nonzero(sel & ~acc)), "dof": dof,
                         "mean_nis": float(used.mean()) if used.size else None,
                         "expected_nis": float(dof),
                         "log_likelihood": float(np.sum(loglik[sel])),
                         "noise_share": {c: float(np.nanmean(v)) for c, v in share.items()}}
        return out


_LOG_2PI = math.log(2.0 * math.pi)


def _log_likelihood(S: np.ndarray, nis: float) -> float:
    """Gaussian log-likelihood of one update's innovation ``nu`` with predicted covariance
    ``S``: -0.5 (ln det S + nu^T S^-1 nu + m ln 2 pi), ``nis`` = nu^T S^-1 nu.  Summed over a
    run it is the log-likelihood of the measurement sequence by the prediction-error
    decomposition (Mehra 1970; adaptive INS/GNSS filtering: Mohamed & Schwarz 1999; Groves
    book ch. 3).  -inf when det S <= 0 (S is positive definite after a successful update)."""
    m = S.shape[0]
    if not math.isfinite(nis):
        return -math.inf
    if m <= 3:                        # the small cases in closed form: this runs per update
        a = S.tolist()
        if m == 1:
            det = a[0][0]
        elif m == 2:
            det = a[0][0] * a[1][1] - a[0][1] * a[1][0]
        else:
            det = (a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
                   - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
                   + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]))
        if not det > 0.0:
            return -math.inf
        logdet = math.log(det)
    else:
        sign, logdet = np.linalg.slogdet(S)
        if sign <= 0:
            return -math.inf
    return -0.5 * (float(logdet) + nis + m * _LOG_2PI)


def effective_noise_spec(spec: ImuErrorSpec, dt: float) -> ImuErrorSpec:
    """The spec with quantization folded into the white-noise PSDs.

    Quantization with residual carry-over (sensors.imu_model) adds a uniform error of one level
    q per sample that does not accumulate: white noise of variance q^2/12 per sample, i.e. a
    PSD of q^2 dt / 12 at sample interval dt.  For a tactical gyro (2e-4 rad/s at 200 Hz) that
    is twice its angle random walk, so leaving it out makes the filter overconfident.
    """
    qa = np.asarray(spec.accel_quantization, dtype=float)
    qg = np.asarray(spec.gyro_quantization, dtype=float)
    return spec.replace(accel_noise_psd=np.asarray(spec.accel_noise_psd) + qa * qa * dt / 12.0,
                        gyro_noise_psd=np.asarray(spec.gyro_noise_psd) + qg * qg * dt / 12.0)


def _initial_covariance(settings: FilterSettings, init: NavState) -> np.ndarray:
    lay = settings.layout
    s = lay.slices
    P = np.zeros((lay.size, lay.size))
    R_N, R_E = earth.radii_of_curvature(init.L_b)
    sr = np.asarray(settings.init_sigma_r_n, dtype=float)
    P[s["pos"], s["pos"]] = np.diag((sr / [R_N + init.h_b, (R_E + init.h_b) * np.cos(init.L_b), 1.0]) ** 2)
    P[s["vel"], s["vel"]] = np.diag(np.asarray(settings.init_sigma_v_n, dtype=float) ** 2)
    # roll/pitch/yaw sigmas -> attitude-error sigmas: level approximation (tilt about N, E; yaw about D)
    P[s["att"], s["att"]] = np.diag(np.asarray(settings.init_sigma_euler, dtype=float) ** 2)
    spec = settings.spec
    P[s["b_a"], s["b_a"]] = np.diag(np.asarray(spec.accel_bias_sd) ** 2 + np.asarray(spec.accel_bias_gm_sd) ** 2)
    P[s["b_g"], s["b_g"]] = np.diag(np.asarray(spec.gyro_bias_sd) ** 2 + np.asarray(spec.gyro_bias_gm_sd) ** 2)
    for name in ("s_a", "s_g"):
        if name in lay:
            sd = spec.accel_scale_sd if name == "s_a" else spec.gyro_scale_sd
            P[s[name], s[name]] = np.diag(np.maximum(np.asarray(sd), 1e-6) ** 2)
    for name in ("m_a", "m_g"):
        if name in lay:
            sd = spec.accel_misalignment_sd if name == "m_a" else spec.gyro_misalignment_sd
            P[s[name], s[name]] = np.eye(6) * max(float(np.max(sd)), 1e-6) ** 2
    if "l_ba_b" in lay:
        P[s["l_ba_b"], s["l_ba_b"]] = np.eye(3) * settings.init_sigma_lever_arm**2
    if "mount" in lay:
        sd = np.broadcast_to(np.asarray(settings.init_sigma_mounting, dtype=float), (3,))
        P[s["mount"], s["mount"]] = np.diag(sd ** 2)
    if "slip" in lay:
        P[s["slip"], s["slip"]] = settings.init_sigma_sideslip ** 2
    if "odo_k" in lay:
        P[s["odo_k"], s["odo_k"]] = settings.init_sigma_odometer_scale ** 2
    if "dive" in lay:
        P[s["dive"], s["dive"]] = settings.init_sigma_suspension_pitch ** 2
    if "G_g" in lay:
        P[s["G_g"], s["G_g"]] = np.eye(9) * settings.init_sigma_g_sensitivity ** 2
    return P


def euler_sigma(P_att: np.ndarray, C_b_n: np.ndarray) -> np.ndarray:
    """1-sigma roll, pitch, yaw [rad] from attitude-error covariances, for a stack (k, 3, 3).

    ``delta_psi_nb_n = T d_euler`` with T's columns the NED axes of roll (C_b_n e_1), pitch
    ((-sin yaw, cos yaw, 0)) and yaw ((0, 0, 1)) errors (see predict.euler_error_matrix);
    the Euler covariance is ``T^-1 P T^-T`` (singular at pitch +-90 deg: pseudo-inverse there).
    """
    yaw = np.arctan2(C_b_n[:, 1, 0], C_b_n[:, 0, 0])
    T = np.zeros(C_b_n.shape)
    T[:, :, 0] = C_b_n[:, :, 0]
    T[:, 0, 1] = -np.sin(yaw)
    T[:, 1, 1] = np.cos(yaw)
    T[:, 2, 2] = 1.0
    det = np.linalg.det(T)
    ok = np.abs(det) > 1e-9
    Ti = np.empty_like(T)
    if ok.all():
        Ti[:] = np.linalg.inv(T)
    else:
        Ti[ok] = np.linalg.inv(T[ok])
        Ti[~ok] = np.linalg.pinv(T[~ok])
    cov = Ti @ P_att @ np.swapaxes(Ti, -1, -2)
    return np.sqrt(np.maximum(np.diagonal(cov, axis1=-2, axis2=-1), 0.0))


def run_forward(
    imu: ImuData,
    init: NavState,
    settings: FilterSettings,
    *,
    gnss: GnssData | None = None,
    mag: MagData | None = None,
    stationary: np.ndarray | None = None,
    odometry: OdometryData | None = None,
    on_progress: Callable[[int, int], None] | None = None,
    store=None,
    keep_trajectory: bool = True,
) -> ForwardResult:
    """Run the forward filter over an IMU record.

    Parameters
    ----------
    imu : ImuData
        The IMU record; the solution starts at ``imu.time[0]`` from ``init``.
    init : NavState
        Initial navigation state.
    settings : FilterSettings
    gnss : GnssData, optional
        Antenna solutions; epochs outside the IMU span are ignored.
    mag : MagData, optional
        Magnetometer samples (for ``settings.mag_heading``).
    odometry : OdometryData, optional
        Vehicle-frame velocities (for ``settings.odometry``), at most one per filter interval.
    stationary : (n,) bool, optional
        Per IMU sample: the body is at rest (from a detector); drives ZUPT/ZARU/zero-position.
    on_progress : callable(done, total), optional
        IMU epochs done.
    store : optional
        Where the per-epoch history for the RTS smoother goes (estimation.history.MemoryStore
        or io.store.DiskStore); None: not kept.
    keep_trajectory : bool
        Return the IMU-rate trajectory.  False (with a store, from which the smoother
        re-creates it): the IMU-rate solution lives only in a short moving window, so memory
        does not grow with the log, and ``ForwardResult.trajectory`` is None.

    Returns
    -------
    ForwardResult
    """
    lay = settings.layout
    offsets = layout_offsets(lay)
    n = len(imu)
    t = imu.time
    inc = compute_increments(imu, coning_sculling=settings.coning_sculling)
    tau = float(np.median(inc.dt)) if len(inc) else 1.0
    k_f = max(1, int(round(settings.interval / tau)))
    spec_q = effective_noise_spec(settings.spec, tau)
    S_g_factor = None
    if settings.vibration_noise and len(inc):
        S_g_factor = gyro_noise_factor(vibration_level(inc.alpha_ib_b / inc.dt[:, None], tau))

    # epochs: every k_f samples, every aiding epoch (mapped to the first IMU sample at/after it)
    marks = [np.arange(k_f, n, k_f), [n - 1]]
    g_idx = np.empty(0, dtype=int)
    if gnss is not None and len(gnss):
        ok = (gnss.time > t[0]) & (gnss.time <= t[-1])
        g_sel = np.flatnonzero(ok)
        g_idx = np.searchsorted(t, gnss.time[g_sel], side="left")
        marks.append(g_idx)
    m_idx = np.empty(0, dtype=int)
    if mag is not None and settings.mag_heading and len(mag):
        m_sel, m_idx = _at_filter_rate(mag.time, t, settings.interval)
        marks.append(m_idx)
    o_idx = np.empty(0, dtype=int)
    if odometry is not None and settings.odometry and len(odometry):
        o_sel, o_idx = _at_filter_rate(odometry.time, t, settings.interval)
        marks.append(o_idx)
    events = np.unique(np.concatenate([np.asarray(x, dtype=int) for x in marks]))
    events = events[(events > 0) & (events < n)]

    if not keep_trajectory and store is None:
        raise ValueError("keep_trajectory=False needs a store")
    W = n if keep_trajectory else min(n, max(4096, 4 * k_f + 4))
    o_pos = np.empty((W, 3))
    o_vel = np.empty((W, 3))
    o_C = np.empty((W, 3, 3))
    ob = 0
    pos = np.array([init.L_b, init.lambda_b, init.h_b], dtype=float)
    vel = np.array(init.v_eb_n, dtype=float)
    C = np.array(init.C_b_n, dtype=float)
    o_pos[0], o_vel[0], o_C[0] = pos, vel, C
    b_a = np.array(settings.spec.accel_bias, dtype=float)
    b_g = np.array(settings.spec.gyro_bias, dtype=float)
    M_a = np.array(settings.spec.accel_M, dtype=float)
    M_g = np.array(settings.spec.gyro_M, dtype=float)
    G_g = np.zeros((3, 3))
    P = _initial_covariance(settings, init)
    Phi = np.empty((lay.size, lay.size))
    noise = core_noise(spec_q, settings.noise_scale)

    ne = events.size + 1
    e_time = np.empty(ne)
    e_idx = np.empty(ne, dtype=int)
    e_bias = np.empty((ne, 6))
    e_Pdiag = np.empty((ne, lay.size))
    e_P_att = np.empty((ne, 3, 3))
    e_P_pos = np.empty((ne, 3, 3))          # position block after / before the updates
    e_P_pos_prior = np.full((ne, 3, 3), np.nan)
    e_C = np.empty((ne, 3, 3))

    e_Lh = np.empty((ne, 2))

    def record(k: int, idx: int) -> None:
        e_time[k] = t[idx]
        e_idx[k] = idx
        e_bias[k, :3] = b_a
        e_bias[k, 3:] = b_g
        e_Pdiag[k] = P.diagonal()
        e_Lh[k, 0] = pos[0]
        e_Lh[k, 1] = pos[2]
        e_P_att[k] = P[0:3, 0:3]
        e_P_pos[k] = P[6:9, 6:9]
        e_C[k] = C

    record(0, 0)
    rec = store is not None
    hb = HistoryBuffer(lay.size, store if rec else MemoryStore(), capacity=2048 if rec else 1)
    l_ba = np.array(settings.l_ba_b, dtype=float)
    C_b_v = np.array(settings.C_b_v, dtype=float)
    slip_k = 0.0
    odo_k = float(settings.odometry_scale_factor)
    dive_k = 0.0                           # suspension pitch per m/s^2 (the dive state)
    o_dive = lay.slices["dive"].start if "dive" in lay else -1

    def history_tail(q0: int, q1: int) -> None:
        hb.nominal[q0:q1, NOMINAL["l_ba_b"]] = l_ba
        hb.nominal[q0:q1, NOMINAL["C_b_v"]] = C_b_v.ravel()
        hb.nominal[q0:q1, NOMINAL["slip"]] = slip_k
        hb.nominal[q0:q1, NOMINAL["odo_k"]] = odo_k

    def history_row(r: int, idx: int, x_fed, P_prior_r, Phi_r) -> None:
        q = hb.room(r)
        record_nominal(hb.nominal[q], pos, vel, C, b_a, b_g, M_a, M_g, G_g)
        history_tail(q, q + 1)
        hb.time[q], hb.index[q] = t[idx], idx
        hb.updated[q] = x_fed is not None
        hb.dx[q] = 0.0 if x_fed is None else x_fed
        hb.Phi[q] = Phi_r
        hb.P_prior[q] = P_prior_r
        hb.P_post[q] = P
        hb.fill = q + 1

    if rec:
        history_row(0, 0, None, P, np.eye(lay.size))
    innov = _Innovations()
    floors = FloorCheck(settings.platform, enabled=settings.noise_floor)
    adapt = AdaptiveNoise(settings.adaptive_window, settings.adaptive_threshold,
                          settings.adaptive_max_factor) if settings.adaptive else None
    lam = adapt.factor if adapt is not None else {}     # R factor per type (absent: 1)
    odo_kind = "pdr" if settings.odometry_source == "pdr" else "odometry"
    odo_used = np.array([c in settings.odometry_components for c in "xyz"])
    sr_default = np.asarray(settings.gnss_sigma_r_n, dtype=float)
    sv_default = np.asarray(settings.gnss_sigma_v_n, dtype=float)
    l_bv = np.asarray(settings.l_bv_b, dtype=float)
    f_b = np.empty(3)
    w_b = np.empty(3)
    compiled_gnss = "l_ba_b" not in lay   # the compiled GNSS models have no lever-arm column
    g_ptr = 0
    m_ptr = 0
    rejections = 0
    vel_rejections = 0
    last_pos_time = float(t[0])
    zero_ref = None
    stance = StanceConstraints(settings.pedestrian) \
        if settings.pedestrian is not None and settings.pedestrian.active else None
    step_aid = StepSpeedAiding(odometry) if isinstance(odometry, StepSpeedData) else None
    cur = 0
    progress_every = max(1, events.size // 200)

    # Epochs that need Python (a measurement may be processed there); the others run compiled.
    needs = np.zeros(events.size, bool)
    if settings.nhc:
        needs[:] = True
    else:
        needs |= np.isin(events, g_idx) | np.isin(events, m_idx)
        if stationary is not None and (settings.zupt or settings.zaru or settings.zero_position):
            needs |= stationary[events]
    needs |= np.isin(events, o_idx)
    if S_g_factor is not None:
        needs[:] = True          # the compiled stretches use the fixed PSD
    o_ptr = 0
    plain_end = np.empty(events.size, dtype=np.int64)  # first index >= k that needs Python
    nxt = events.size
    for k in range(events.size - 1, -1, -1):
        if needs[k]:
            nxt = k
        plain_end[k] = nxt
    hold = bool(settings.hold_height)
    v_lag = float(settings.gnss_velocity_latency)
    o_mount = lay.slices["mount"].start if "mount" in lay else -1
    o_slip = lay.slices["slip"].start if "slip" in lay else -1

    k0 = 0
    while k0 < events.size:
        if not needs[k0]:
            k1 = int(plain_end[k0])
            if rec:
                hb.room(k0 + 1)
                k1 = min(k1, hb.base + hb.capacity - 1)
            cur, ob = advance_plain(events, k0, k1, cur, t, inc.dt, inc.alpha_ib_b, inc.upsilon_ib_b,
                                    pos, vel, C, o_pos, o_vel, o_C, ob, hold, b_a, b_g, M_a, M_g, P, Phi,
                                    noise.S_g, noise.S_a, noise.q_ba, noise.q_bg, noise.tau_a,
                                    noise.tau_g, e_time, e_idx, e_bias, e_Pdiag, e_Lh, e_P_att, e_P_pos, e_C,
                                    *offsets, G_g, rec, hb.base, hb.time, hb.index, hb.nominal,
                                    hb.dx, hb.updated, hb.Phi, hb.P_prior)
            cur, ob = int(cur), int(ob)
            if rec:
                history_tail(k0 + 1 - hb.base, k1 + 1 - hb.base)
                hb.fill = k1 + 1 - hb.base
            if on_progress is not None:
                on_progress(int(events[k1 - 1]), n - 1)
            k0 = k1
            continue
        k_e, e = k0 + 1, int(events[k0])
        k0 += 1
        # 1. strapdown from cur to e
        sl = slice(cur, e)
        ob = int(shift_window(o_pos, o_vel, o_C, ob, cur, e))
        ned_kernel(inc.dt[sl], inc.alpha_ib_b[sl], inc.upsilon_ib_b[sl], pos, vel, C,
                   o_pos[cur + 1 - ob: e + 1 - ob], o_vel[cur + 1 - ob: e + 1 - ob],
                   o_C[cur + 1 - ob: e + 1 - ob], settings.hold_height, cur, b_a, b_g, M_a, M_g, G_g)
        span = t[e] - t[cur]
        mean_compensated(inc.upsilon_ib_b, cur, e, span, b_a, M_a, f_b)
        mean_compensated(inc.alpha_ib_b, cur, e, span, b_g, M_g, w_b)
        w_b -= G_g @ f_b
        # 2. covariance propagation
        S_g = noise.S_g if S_g_factor is None else noise.S_g * S_g_factor[e - 1]
        propagate_core(P, pos[0], pos[2], vel, C, f_b, span, S_g, noise.S_a,
                       noise.q_ba, noise.q_bg, noise.tau_a, noise.tau_g, Phi, w_b, *offsets)
        P_prior_e = P.copy() if rec else None
        e_P_pos_prior[k_e] = P[6:9, 6:9]
        x = np.zeros(lay.size)
        updated = False
        # 3a. GNSS epochs mapped to this IMU epoch, predicted at their exact time
        while g_ptr < g_idx.size and g_idx[g_ptr] == e:
            j = g_sel[g_ptr]
            g_ptr += 1
            tg = gnss.time[j]
            u = (tg - t[e - 1]) / (t[e] - t[e - 1])
            p_g = o_pos[e - 1 - ob] + u * (o_pos[e - ob] - o_pos[e - 1 - ob])
            v_g = o_vel[e - 1 - ob] + u * (o_vel[e - ob] - o_vel[e - 1 - ob])
            if v_lag != 0.0:      # the velocity of ``v_lag`` before the stamp: v - a_n v_lag
                v_g = v_g - v_lag * (C @ f_b + earth.gravity_ned(pos[0], pos[2]))
            scale = settings.gnss_sigma_scale
            if gnss.fix is not None and np.isfinite(gnss.fix[j]):
                scale *= settings.fix_scale.get(int(gnss.fix[j]), 1.0)
            sr = sr_default
            if gnss.sigma_r_n is not None and np.all(np.isfinite(gnss.sigma_r_n[j])):
                sr = gnss.sigma_r_n[j]
            use_vel = settings.gnss_velocity and gnss.v_ea_n is not None and \
                bool(np.all(np.isfinite(gnss.v_ea_n[j])))
            sv = sv_default
            if use_vel and gnss.sigma_v_n is not None and np.all(np.isfinite(gnss.sigma_v_n[j])):
                sv = gnss.sigma_v_n[j]
            m_pos = m_vel = None
            if settings.gnss_position:
                s_pos = floors.apply("gnss_pos", np.asarray(sr) * scale)
            if use_vel:
                s_vel = floors.apply("gnss_vel", np.asarray(sv) * (scale *
                                                                   settings.gnss_velocity_sigma_scale))
            if compiled_gnss:
                z6, H6 = gnss_position_velocity(
                    p_g[0], p_g[1], p_g[2], v_g, C, w_b, gnss.L_a[j], gnss.lambda_a[j], gnss.h_a[j],
                    gnss.v_ea_n[j] if use_vel else _NAN3, l_ba, lay.size, use_vel,
                    offsets[1], offsets[3])
                if settings.gnss_position:
                    m_pos = _Meas("gnss_pos", z6[:3], H6[:3], s_pos ** 2)
                if use_vel:
                    m_vel = _Meas("gnss_vel", z6[3:], H6[3:], s_vel ** 2)
            else:
                if settings.gnss_position:
                    m_pos = meas.gnss_position(p_g[0], p_g[1], p_g[2], C, gnss.L_a[j],
                                               gnss.lambda_a[j], gnss.h_a[j], s_pos, l_ba, lay)
                if use_vel:
                    m_vel = meas.gnss_velocity(p_g[0], p_g[2], v_g, C, w_b, gnss.v_ea_n[j],
                                               s_vel, l_ba, lay)
            # the first fix after an outage: its innovation shows the outage's drift (the
            # covariance is inflated for it below), not the GNSS noise
            reacquire = m_pos is not None and tg - last_pos_time > REACQUIRE_AFTER_S
            if m_pos is not None:
                gate = settings.gate_probability \
                    if rejections < settings.max_rejections and not reacquire else None
                if reacquire and settings.gate_probability is not None:
                    # the GNSS comes back after an outage: an inconsistent fix then says
                    # rather that the filter diverged (a poor model in the outage) than that
                    # the GNSS failed.  Inflate the covariance (once: the fix is then
                    # accepted) until this fix is consistent with it, so that it and the next
                    # ones correct attitude and velocity too.  (After max_rejections refusals
                    # in a row the next fix is accepted as it is.)
                    probe = _update(x, P, m_pos, settings.gate_probability, tg,
                                    lam.get("gnss_pos", 1.0))
                    limit = kalman.chi2_threshold(settings.gate_probability, m_pos.z.shape[0])
                    if not probe.accepted and np.isfinite(probe.nis) and probe.nis > limit:
                        # the navigation states (attitude, velocity, position) and their
                        # correlations only: the sensor-error states did not diverge, and
                        # inflating them too leaves P ill-conditioned after a few outages
                        T = np.ones(lay.size)
                        T[:9] = np.sqrt(min(probe.nis / limit, 1e4))
                        P = P * np.outer(T, T)
                f_pos = lam.get("gnss_pos", 1.0)
                res = _update(x, P, m_pos, gate, tg, f_pos)
                innov.add(tg, m_pos, res, f_pos)
                if adapt is not None and not reacquire:
                    adapt.observe("gnss_pos", tg, res.nu, res.S, _r_diag(m_pos))
                rejections = 0 if res.accepted else rejections + 1
                if res.accepted:
                    x, P, updated = res.x, res.P, True
                    last_pos_time = tg
            if m_vel is not None:
                gate = settings.gate_probability if vel_rejections < settings.max_rejections else None
                f_vel = lam.get("gnss_vel", 1.0)
                res = _update(x, P, m_vel, gate, tg, f_vel)
                innov.add(tg, m_vel, res, f_vel)
                if adapt is not None and not reacquire:
                    adapt.observe("gnss_vel", tg, res.nu, res.S, _r_diag(m_vel))
                vel_rejections = 0 if res.accepted else vel_rejections + 1
                if res.accepted:
                    x, P, updated = res.x, res.P, True
        te = t[e]
        # 3b. stationary updates / vehicle constraints (at filter epochs)
        still = stationary is not None and bool(stationary[e]) and \
            float(np.sqrt(vel @ vel)) < settings.zupt_max_speed
        if still:
            if settings.zupt:
                m = meas.zupt(vel, floors.apply("zupt", settings.zupt_sigma), lay)
                x, P, updated = _apply(x, P, m, settings.gate_probability, te, innov, updated,
                                       adapt)
            if settings.zaru and _zaru_test(settings.zaru_gyro_threshold, w_b, C, pos[0]):
                # the interval's mean rate carries the gyro white noise: S_g / span per axis
                s_zaru = np.sqrt(settings.zaru_sigma**2 + np.asarray(spec_q.gyro_noise_psd) / span)
                m = meas.zaru(w_b, C, pos[0], s_zaru, lay)
                x, P, updated = _apply(x, P, m, settings.gate_probability, te, innov, updated)
            if stance is not None and (k0 < 2 or not bool(stationary[int(events[k0 - 2])])):
                # the first epoch of a stance phase: pedestrian heading / height constraints
                for m in stance.at_stance(pos, C, lay):
                    x, P, updated = _apply(x, P, m, settings.gate_probability, te, innov, updated)
            if settings.zero_position:
                if zero_ref is None:
                    zero_ref = pos.copy()
                m = meas.zero_position(pos[0], pos[1], pos[2], zero_ref[0], zero_ref[1], zero_ref[2],
                                       settings.zero_position_sigma, lay)
                x, P, updated = _apply(x, P, m, settings.gate_probability, te, innov, updated)
        else:
            zero_ref = None
            speed = np.hypot(vel[0], vel[1])
            if settings.nhc and speed >= settings.nhc_min_speed:
                sig_lat = settings.nhc_sigma_lateral
                comps = ("y", "z")
                if "slip" in lay:
                    pass  # the sideslip state models the lateral velocity in turns
                elif abs(w_b[2]) > settings.nhc_yaw_rate_threshold:
                    if settings.nhc_turn_sigma is None:
                        comps = ("z",)
                    else:
                        sig_lat = np.hypot(sig_lat, settings.nhc_turn_sigma * speed * abs(w_b[2]))
                lateral = len(comps) == 2
                z_c, H_c = nhc_model(vel, C, w_b, C_b_v, l_bv, lay.size, lateral, offsets[1],
                                     offsets[3], o_mount, o_slip, slip_k)
                if o_dive >= 0:     # the vertical row: v_z = k v_x a_x
                    va = suspension_pitch_term(vel, C, f_b, C_b_v, pos[0], pos[2])
                    z_c[-1] += dive_k * va
                    H_c[-1, o_dive] = va
                sig_v = settings.nhc_sigma_vertical
                r_c = np.array([sig_lat * sig_lat, sig_v * sig_v]) if lateral \
                    else np.array([sig_v * sig_v])
                m = _Meas("nhc", z_c, H_c, r_c, comps)
                x, P, updated = _apply(x, P, m, settings.gate_probability, te, innov, updated)
        # 3c. magnetometer heading
        while m_ptr < m_idx.size and m_idx[m_ptr] == e:
            j = m_sel[m_ptr]
            m_ptr += 1
            m = meas.magnetic_heading(C, mag.m_b[j], settings.declination,
                                      floors.apply("mag_heading", settings.mag_sigma), lay)
            x, P, updated = _apply(x, P, m, settings.gate_probability, mag.time[j], innov, updated,
                                   adapt)
        # 3d. odometry: the vehicle-frame velocity of the reference point
        while o_ptr < o_idx.size and o_idx[o_ptr] == e:
            j = o_sel[o_ptr]
            o_ptr += 1
            so = settings.odometry_sigma
            if odometry.sigma_v_b is not None:
                # the data's own sigma per component, the configured one where it has none
                s_j = odometry.sigma_v_b[j]
                own = np.isfinite(s_j) & (s_j > 0)
                if own.all():
                    so = s_j * settings.odometry_sigma_scale
                elif own.any():
                    so = np.where(own, s_j * settings.odometry_sigma_scale, so)
            if floors.enabled:
                v_j = odometry.v_b[j]
                speed = float(np.sqrt(np.nansum(v_j * v_j)))
                if np.ndim(so) == 0:
                    so = floors.apply(odo_kind, so, speed)
                else:               # the components measured only
                    used = odo_used & np.isfinite(v_j)
                    so = np.array(so, dtype=float)
                    so[used] = floors.apply(odo_kind, so[used], speed)
            if step_aid is not None:                          # PDR strides: a mean speed
                m = step_aid.measure(j, t, o_vel, o_C, ob, e, so, P, lay)
            else:
                m = meas.odometry_velocity(vel, C, w_b, C_b_v, l_bv, odometry.v_b[j], so, lay,
                                           settings.odometry_components,
                                           scale_factor=odo_k)
            x, P, updated = _apply(x, P, m, settings.gate_probability, odometry.time[j], innov,
                                   updated, adapt)
        # 4. closed-loop feedback (eqs. 91-93)
        if updated:
            feed_back(pos, vel, C, b_a, b_g, M_a, M_g, G_g, x, *offsets)
            if "l_ba_b" in lay:
                l_ba = lever_arm_update(l_ba, x, lay)
            if o_mount >= 0:        # correction.mounting_update, compiled
                rotate_in_place(C_b_v, -x[o_mount], -x[o_mount + 1], -x[o_mount + 2])
            if "slip" in lay:
                slip_k -= float(x[lay.slices["slip"]][0])
            if "odo_k" in lay:
                odo_k -= float(x[lay.slices["odo_k"]][0])
            if o_dive >= 0:
                dive_k -= float(x[o_dive])
            o_pos[e - ob], o_vel[e - ob], o_C[e - ob] = pos, vel, C
        record(k_e, e)
        if rec:
            history_row(k_e, e, x if updated else None, P_prior_e, Phi)
        cur = e
        if on_progress is not None and (k_e % progress_every == 0 or k_e == events.size):
            on_progress(int(e), n - 1)

    if rec:
        hb.flush()
        store.meta.update({"labels": list(lay.labels), "interval_s": k_f * tau,
                           "hold_height": hold, "coning_sculling": bool(settings.coning_sculling)})

    # sigmas at every IMU epoch: linear interpolation between filter epochs
    k = slice(0, events.size + 1)
    ti = e_time[k]

    def interp(a):
        a = a[k] if a.shape[0] != ti.size else a
        return np.column_stack([np.interp(t, ti, a[:, i]) for i in range(a.shape[1])])

    e_sig_att = euler_sigma(e_P_att[k], e_C[k])
    R_N, R_E = earth.radii_of_curvature(e_Lh[k, 0])
    sd_pos = np.sqrt(np.maximum(e_Pdiag[k][:, lay.slices["pos"]], 0.0))
    e_sig_r = sd_pos * np.column_stack([R_N + e_Lh[k, 1], (R_E + e_Lh[k, 1]) * np.cos(e_Lh[k, 0]),
                                        np.ones(events.size + 1)])
    e_sig_v = np.sqrt(np.maximum(e_Pdiag[k][:, lay.slices["vel"]], 0.0))
    # NED position covariance [m^2] after / before each epoch's updates (protection levels)
    s_ned = np.column_stack([R_N + e_Lh[k, 1], (R_E + e_Lh[k, 1]) * np.cos(e_Lh[k, 0]),
                             -np.ones(events.size + 1)])
    to_ned = s_ned[:, :, None] * s_ned[:, None, :]
    P_pos_prior = e_P_pos_prior[k]
    no_update = np.isnan(P_pos_prior[:, 0, 0])
    P_pos_prior[no_update] = e_P_pos[k][no_update]
    traj = None
    if keep_trajectory:
        biases = interp(e_bias)
        extra = {f"accel_bias_{a}": biases[:, i] for i, a in enumerate("xyz")}
        extra.update({f"gyro_bias_{a}": biases[:, 3 + i] for i, a in enumerate("xyz")})
        traj = Trajectory(time=t, L_b=o_pos[:, 0], lambda_b=o_pos[:, 1], h_b=o_pos[:, 2],
                          v_eb_n=o_vel, C_b_n=o_C, sigma_r_n=interp(e_sig_r),
                          sigma_v_n=interp(e_sig_v), sigma_euler=interp(e_sig_att), extra=extra)
    sig = np.sqrt(np.maximum(e_Pdiag[k], 0.0))
    epochs = {"time": ti, "index": e_idx[k], "b_a": e_bias[k, :3], "b_g": e_bias[k, 3:],
              "sigma_b_a": sig[:, lay.slices["b_a"]], "sigma_b_g": sig[:, lay.slices["b_g"]],
              "P_diag": e_Pdiag[k], "labels": lay.labels,
              "sigma_r_n": e_sig_r, "sigma_v_n": e_sig_v, "sigma_euler": e_sig_att,
              "P_r_n": e_P_pos[k] * to_ned, "P_r_n_prior": P_pos_prior * to_ned}
    stats = {"filter_epochs": int(events.size), "interval_s": k_f * tau,
             "measurements": innov.stats(), "states": lay.size}
    if floors.enabled:
        stats["noise_floor"] = floors.record()
    if adapt is not None:
        stats["adaptive"] = adapt.record()
    if stance is not None:
        stats["pedestrian"] = dict(stance.stats)
    if "l_ba_b" in lay:
        stats["lever_arm_m"] = [float(v) for v in l_ba]
    if "mount" in lay:
        from insproc.attitude import dcm_to_euler

        stats["mounting_deg"] = [float(v) for v in np.degrees(dcm_to_euler(C_b_v))]
    if "slip" in lay:
        stats["sideslip_rad_per_m_s2"] = slip_k
    if "odo_k" in lay:
        stats["odometer_scale_factor"] = odo_k
    if o_dive >= 0:
        stats["suspension_pitch_rad_per_m_s2"] = dive_k
    stats["scale_cross_coupling"] = {"M_a": M_a.tolist(), "M_g": M_g.tolist()}
    if "G_g" in lay:
        stats["g_sensitivity_rad_per_s_per_m_s2"] = G_g.tolist()
    return ForwardResult(trajectory=traj, epochs=epochs, innovations=innov.arrays(), stats=stats,
                         increments=inc if rec else None)




_NAN3 = np.full(3, np.nan)


class _Meas:
    """A measurement from the compiled models: like measurements.Measurement, R diagonal."""

    __slots__ = ("name", "z", "H", "r_diag", "labels")

    def __init__(self, name, z, H, r_diag, labels=("n", "e", "d")):
        self.name, self.z, self.H = name, z, H
        if not (isinstance(r_diag, np.ndarray) and r_diag.shape == z.shape and r_diag.dtype == float
                and r_diag.flags.c_contiguous):
            r_diag = np.ascontiguousarray(np.broadcast_to(r_diag, (z.shape[0],)), dtype=float)
        self.r_diag = r_diag
        self.labels = labels


class _Result:
    """What an update gives back: the fields of kalman.UpdateResult that the loop uses."""

    __slots__ = ("x", "P", "nu", "S", "nis", "accepted")

    def __init__(self, x, P, nu, S, nis, accepted):
        self.x, self.P, self.nu, self.S, self.nis, self.accepted = x, P, nu, S, nis, accepted


def _r_diag(m) -> np.ndarray:
    """The measurement-noise diagonal of a measurement (either kind)."""
    return m.r_diag if isinstance(m, _Meas) else np.ascontiguousarray(np.diag(m.R))


def _update(x, P, m, gate, time, factor: float = 1.0) -> _Result:
    """Compiled Joseph update (estimation.propagation.joseph_update, the twin of kalman.update);
    ``factor``: on the measurement's R (the adaptive noise's; 1: R as declared)."""
    threshold = np.inf if gate is None else kalman.chi2_threshold(gate, m.z.shape[0])
    x_new = x.copy()
    P_new = P.copy()
    try:
        r_diag = _r_diag(m)
        if factor != 1.0:
            r_diag = r_diag * factor
        accepted, nis, nu, S = joseph_update(x_new, P_new, np.ascontiguousarray(m.z),
                                             np.ascontiguousarray(m.H), r_diag, threshold)
    except np.linalg.LinAlgError:
        raise NumericalError(f"{m.name} update: innovation covariance not positive definite",
                             time=time) from None
    if not accepted:
        return _Result(x, P, nu, S, nis, False)
    return _Result(x_new, P_new, nu, S, nis, True)


def _apply(x, P, m, gate, time, innov: _Innovations, updated: bool,
           adapt: AdaptiveNoise | None = None):
    """One update, recorded; with ``adapt``, its R scaled by the type's adaptive factor and
    its innovation seen by the adaptation (accepted or not)."""
    if m is None:
        return x, P, updated
    factor = 1.0 if adapt is None else adapt.factor.get(m.name, 1.0)
    res = _update(x, P, m, gate, time, factor)
    innov.add(time, m, res, factor)
    if adapt is not None:
        adapt.observe(m.name, time, res.nu, res.S, _r_diag(m))
    if res.accepted:
        return res.x, res.P, True
    return x, P, updated


def _zaru_test(threshold: float | None, w_b: np.ndarray, C_b_n: np.ndarray, L_b: float) -> bool:
    """ZARU's own test (tutorial sec. VII.B): the interval's mean angular rate w.r.t. the Earth
    is below ``threshold`` [rad/s] (a body can be at rest in position while it rotates, e.g.
    a foot rolling over its toes); None: no extra test."""
    if threshold is None:
        return True
    w_eb = w_b - C_b_n.T @ earth.earth_rate_ned(L_b)
    return float(np.sqrt(w_eb @ w_eb)) < threshold
