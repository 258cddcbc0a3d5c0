"""Simulation: a truth trajectory from motion segments and the exact sensor outputs along it.

The truth is analytic (:mod:`insproc.sensors.motion`): horizontal speed, course and vertical
speed are smooth functions of time with exact derivatives; the attitude follows from them by a
platform model (car: body roll and pitch from the accelerations, tyre sideslip; aircraft:
coordinated turns; ship: wave motion; pedestrian: level, or with a gait the motion of a
body-worn or foot-mounted IMU over the walked path, :mod:`insproc.sensors.gait`).  Latitude
and longitude are
integrated by RK4 on a sub-grid of 16 points per IMU interval; height is integrated in closed
form.

The ideal IMU outputs are computed from the truth by inverting the navigation equations
(Groves eqs. 35-44 read backwards):

    omega_ib_b = omega_nb_b + C_n_b (omega_ie_n + omega_en_n)
    f_ib_b     = C_n_b (dv_eb_n/dt - g_n + (omega_en_n + 2 omega_ie_n) x v_eb_n)

with omega_nb_b from the Euler-angle rates.  Increments are the integrals of these over each
IMU interval by Simpson's rule on 8 sub-intervals, so coning and sculling are physical: the
strapdown's compensation algorithms meet the same non-commutativity as with a real IMU.
Gravity is the WGS84 normal gravity of eq. 43, the model of the NED mechanization.

GNSS antenna positions and velocities are the truth moved through the lever arm (Groves book
eqs. 14.115-14.116), with noise, outages and outliers; the magnetometer sees a constant
Earth field (declination, inclination, intensity) through the attitude, with hard- and
soft-iron errors, noise and anomalies; the wheel odometry reads the vehicle frame's forward
speed, with a scale-factor error and white noise.  Randomness comes only from a Generator
passed in.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numba
import numpy as np

from insproc import earth
from insproc.attitude import euler_to_dcm
from insproc.sensors.gait import DEFAULT_GAITS, DEFAULT_STAIR_HEIGHT, GaitBuilder, GaitProfile, GaitSpec
from insproc.sensors.motion import MotionProfile
from insproc.timeseries import GnssData, ImuData, MagData, OdometryData, Trajectory

__all__ = [
    "AttitudeModel",
    "Segment",
    "build_profile",
    "build_gait_profile",
    "simulate_imu",
    "simulate_gnss",
    "simulate_mag",
    "simulate_odometry",
    "OdometrySimSpec",
    "GnssSimSpec",
    "MagSimSpec",
    "SEGMENT_TYPES",
    "PLATFORMS",
]

SEGMENT_TYPES = ("stationary", "accelerate", "cruise", "turn", "climb", "figure_of_eight", "stop",
                 "walk", "run", "stairs", "stand")
PLATFORMS = ("car", "aircraft", "pedestrian", "ship")
#: sub-intervals per IMU interval for the increments (Simpson's rule; even)
SUBSTEPS = 8


@dataclass(frozen=True)
class Segment:
    """One motion segment (SI).  Which fields matter depends on ``type``.

    type : one of SEGMENT_TYPES
    duration : [s] (stationary, cruise; optional for the others)
    speed : target horizontal speed [m/s] (accelerate)
    acceleration : mean |acceleration| [m/s^2] (accelerate, stop)
    angle : turn angle [rad], + = clockwise seen from above (turn)
    rate : turn rate [rad/s] (turn, figure_of_eight) or vertical speed [m/s] (climb)
    radius : turn radius [m] (turn, figure_of_eight; the rate is speed / radius)
    height : height change [m] (climb)
    transition : ramp time of rates [s] (walk, run, stairs, stand: of the change of gait)
    loops : figure-of-eight repetitions
    step_length : [m] (walk, run; stairs: the tread); step_frequency : [Hz] (walk, run, stairs)
    step_height : rise of one stair [m], negative = down (stairs); steps : count (walk, run,
    stairs: instead of duration or height)

    Pedestrian segments: ``walk`` and ``run`` change the gait over ``transition`` to the given
    step length and frequency (speed = their product) and hold it for ``duration`` or
    ``steps``; ``stairs`` does the same with the vertical speed rise * frequency for ``steps``
    stairs (or ``height``); ``stand`` stops over ``transition`` and stays for ``duration``.
    """

    type: str
    duration: float | None = None
    speed: float | None = None
    acceleration: float | None = None
    angle: float | None = None
    rate: float | None = None
    radius: float | None = None
    height: float | None = None
    transition: float = 1.0
    loops: int = 1
    step_length: float | None = None
    step_frequency: float | None = None
    step_height: float | None = None
    steps: int | None = None


def build_profile(segments: list[Segment], t0: float = 0.0, speed0: float = 0.0,
                  course0: float = 0.0) -> MotionProfile:
    """Chain segments into a :class:`MotionProfile`.

    Raises
    ------
    ValueError
        A segment that cannot be flown as given (message says which and why).
    """
    return _build(segments, t0, speed0, course0, None)


def build_gait_profile(segments: list[Segment], spec: GaitSpec, rng: np.random.Generator | None,
                       t0: float = 0.0, course0: float = 0.0) -> tuple[MotionProfile, GaitProfile]:
    """Chain segments into the walked path and the gait over it (:mod:`insproc.sensors.gait`).

    Every change of speed is a change of gait: ``walk``/``run``/``stairs`` segments give
    step length and frequency, ``accelerate`` keeps the step length and changes the
    frequency, ``stop`` and ``stand`` end the walking bout on a step event.  ``rng`` draws
    the per-step variation (None: none).

    Returns
    -------
    MotionProfile, GaitProfile
        The path, and the gait with its step events (``GaitProfile.steps``).

    Raises
    ------
    ValueError
        A segment that cannot be walked as given.
    """
    builder = GaitBuilder(spec, t0, rng)
    prof = _build(segments, t0, 0.0, course0, builder)
    return prof, builder.finish(prof, prof.t_end)


def _speed_change(prof, gb, t, T, s, target, kind=None, L=None, f=None):
    """A change of speed (and with a gait builder, of gait): returns (start, duration)."""
    if gb is None:
        prof.speed.add(t, T, target - s)
        return t, T
    if kind is None:                      # accelerate / stop: keep the step length
        L = gb.L if gb.walking else gb.spec.step_length
        kind = gb.kind if gb.walking else "walking"
        f = target / L if target > 0 else 0.0
    return gb.change(prof, t, T, s, target, kind, L, f)


def _build(segments, t0, speed0, course0, gb: GaitBuilder | None) -> MotionProfile:
    prof = MotionProfile(t0=t0, course0=course0)
    prof.speed.base = speed0
    t = t0
    s = speed0
    for i, seg in enumerate(segments):
        where = f"segment {i} ({seg.type})"
        tr = seg.transition
        if seg.type == "stationary":
            if s != 0.0:
                raise ValueError(f"{where}: the speed is {s:g} m/s; add a stop segment first")
            _need(seg.duration, where, "duration")
            t += seg.duration
        elif seg.type == "cruise":
            _need(seg.duration, where, "duration")
            t += seg.duration
        elif seg.type in ("accelerate", "stop"):
            target = 0.0 if seg.type == "stop" else _need(seg.speed, where, "speed")
            if target < 0:
                raise ValueError(f"{where}: speed must be >= 0")
            dv = target - s
            if dv == 0.0:
                continue
            if seg.duration is not None:
                T = seg.duration
            else:
                a = _need(seg.acceleration, where, "acceleration or duration")
                T = abs(dv) / a
            t, T = _speed_change(prof, gb, t, T, s, target)
            t += T
            s = target
        elif seg.type in ("walk", "run"):
            kind = "walking" if seg.type == "walk" else "running"
            L, f = DEFAULT_GAITS[kind]
            if gb is not None and kind == "walking":
                L, f = gb.spec.step_length, gb.spec.step_frequency
            L = L if seg.step_length is None else seg.step_length
            f = f if seg.step_frequency is None else seg.step_frequency
            if seg.duration is not None:
                hold = seg.duration
            elif seg.steps is not None:
                hold = seg.steps / f
            else:
                raise ValueError(f"{where}: 'duration' or 'steps' is required")
            t, T = _speed_change(prof, gb, t, tr, s, L * f, kind, L, f)
            t += T + hold
            s = L * f
        elif seg.type == "stand":
            if s != 0.0 or (gb is not None and gb.walking):
                t, T = _speed_change(prof, gb, t, tr, s, 0.0, "standing", 0.0, 0.0)
                t += T
                s = 0.0
            t += seg.duration or 0.0
        elif seg.type == "stairs":
            L, f = DEFAULT_GAITS["stairs"]
            L = L if seg.step_length is None else seg.step_length
            f = f if seg.step_frequency is None else seg.step_frequency
            rise = abs(seg.step_height) if seg.step_height is not None else DEFAULT_STAIR_HEIGHT
            if seg.height is not None:
                if seg.height == 0.0:
                    raise ValueError(f"{where}: height must not be 0")
                sign = np.sign(seg.height)
                count = max(1, int(round(abs(seg.height) / rise)))
                rise = abs(seg.height) / count
            elif seg.steps is not None:
                count = seg.steps
                sign = -1.0 if (seg.step_height or 1.0) < 0 else 1.0
            else:
                raise ValueError(f"{where}: 'height' or 'steps' is required")
            hold = count / f - tr
            if hold < 0:
                raise ValueError(f"{where}: too few stairs for the transition time")
            t, T = _speed_change(prof, gb, t, tr, s, L * f, "stairs", L, f)
            w = sign * rise * f
            prof.up.add(t, tr, w)
            prof.up.add(t + tr + hold, tr, -w)
            t += 2 * tr + hold
            s = L * f
        elif seg.type == "turn":
            angle = _need(seg.angle, where, "angle")
            if seg.rate is not None:
                rate = abs(seg.rate)
            elif seg.radius is not None:
                if s <= 0:
                    raise ValueError(f"{where}: a turn by radius needs speed")
                rate = s / seg.radius
            else:
                raise ValueError(f"{where}: give rate or radius")
            t = _turn(prof, t, np.sign(angle) * rate, abs(angle), tr, where)
        elif seg.type == "figure_of_eight":
            if seg.rate is not None:
                rate = abs(seg.rate)
            elif seg.radius is not None and s > 0:
                rate = s / seg.radius
            else:
                raise ValueError(f"{where}: give rate, or radius with speed")
            for _ in range(max(1, seg.loops)):
                t = _turn(prof, t, rate, 2 * np.pi, tr, where)
                t = _turn(prof, t, -rate, 2 * np.pi, tr, where)
        elif seg.type == "climb":
            dh = _need(seg.height, where, "height")
            vz = abs(_need(seg.rate, where, "rate (vertical speed)"))
            hold = abs(dh) / vz - tr
            if hold < 0:
                raise ValueError(f"{where}: height change too small for the vertical speed and transition")
            w = np.sign(dh) * vz
            prof.up.add(t, tr, w)
            prof.up.add(t + tr + hold, tr, -w)
            t += 2 * tr + hold
        else:
            raise ValueError(f"{where}: unknown type; types are {', '.join(SEGMENT_TYPES)}")
    prof.t_end = t
    return prof


def _need(value, where: str, name: str):
    if value is None:
        raise ValueError(f"{where}: '{name}' is required")
    return value


def _turn(prof: MotionProfile, t: float, rate: float, angle: float, tr: float, where: str) -> float:
    """Ramp the turn rate to ``rate``, hold, ramp back: turns by ``angle`` [rad] in total."""
    hold = angle / abs(rate) - tr
    if hold < 0:
        raise ValueError(f"{where}: angle too small for the rate and transition time")
    prof.turn_rate.add(t, tr, rate)
    prof.turn_rate.add(t + tr + hold, tr, -rate)
    return t + 2 * tr + hold


@dataclass(frozen=True)
class AttitudeModel:
    """How the body attitude follows the motion (SI coefficients).

    platform : car | aircraft | pedestrian | ship
    roll_per_lat_accel : car body roll [rad per m/s^2] (rolls out of the turn)
    pitch_per_long_accel : car squat [rad per m/s^2] (nose up when accelerating)
    sideslip_per_lat_accel : car sideslip [rad per m/s^2] (nose into the turn)
    angle_of_attack : aircraft pitch above the flight path [rad]
    wave_roll, wave_pitch : ship roll/pitch amplitudes [rad]; wave_period [s]
    mounting : (3,) roll, pitch, yaw of the IMU on the vehicle [rad] (IMU-to-vehicle misalignment)
    """

    platform: str = "car"
    roll_per_lat_accel: float = np.radians(0.5)
    pitch_per_long_accel: float = np.radians(0.3)
    sideslip_per_lat_accel: float = np.radians(0.25)
    angle_of_attack: float = np.radians(2.0)
    wave_roll: float = np.radians(3.0)
    wave_pitch: float = np.radians(1.0)
    wave_period: float = 8.0
    mounting: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def euler_and_rates(self, t: np.ndarray, k: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Roll, pitch, yaw of the vehicle body [rad] and their time derivatives, (n, 3) each."""
        s, ds, d2s = k["s"], k["ds"], k["d2s"]
        chi, dchi, d2chi = k["chi"], k["dchi"], k["d2chi"]
        up, dup = k["up"], k["dup"]
        a_lat = s * dchi
        da_lat = ds * dchi + s * d2chi
        n2 = s * s + up * up
        with np.errstate(invalid="ignore", divide="ignore"):
            gamma = np.arctan2(up, s)
            dgamma = np.where(n2 > 0, (dup * s - up * ds) / np.where(n2 > 0, n2, 1.0), 0.0)
        zero = np.zeros_like(s)
        if self.platform == "car":
            roll = -self.roll_per_lat_accel * a_lat
            droll = -self.roll_per_lat_accel * da_lat
            pitch = gamma + self.pitch_per_long_accel * ds
            dpitch = dgamma + self.pitch_per_long_accel * d2s
            yaw = chi + self.sideslip_per_lat_accel * a_lat
            dyaw = dchi + self.sideslip_per_lat_accel * da_lat
        elif self.platform == "aircraft":
            g = 9.80665
            roll = np.arctan(a_lat / g)
            droll = (da_lat / g) / (1.0 + (a_lat / g) ** 2)
            pitch = gamma + self.angle_of_attack
            dpitch = dgamma
            yaw, dyaw = chi, dchi
        elif self.platform == "ship":
            w = 2 * np.pi / self.wave_period
            roll = self.wave_roll * np.sin(w * t)
            droll = self.wave_roll * w * np.cos(w * t)
            pitch = gamma + self.wave_pitch * np.sin(0.7 * w * t + 1.0)
            dpitch = dgamma + self.wave_pitch * 0.7 * w * np.cos(0.7 * w * t + 1.0)
            yaw, dyaw = chi, dchi
        elif self.platform == "pedestrian":
            roll, droll = zero, zero
            pitch, dpitch = gamma, dgamma
            yaw, dyaw = chi, dchi
        else:
            raise ValueError(f"unknown platform {self.platform!r}; platforms are {', '.join(PLATFORMS)}")
        return np.stack([roll, pitch, yaw], -1), np.stack([droll, dpitch, dyaw], -1)


def _omega_nb_b(euler: np.ndarray, euler_dot: np.ndarray) -> np.ndarray:
    """Body rate w.r.t. NED from Euler angles and their rates (zyx order)."""
    phi, theta = euler[:, 0], euler[:, 1]
    dphi, dtheta, dpsi = euler_dot[:, 0], euler_dot[:, 1], euler_dot[:, 2]
    sp, cp = np.sin(phi), np.cos(phi)
    st, ct = np.sin(theta), np.cos(theta)
    return np.stack([dphi - dpsi * st,
                     dtheta * cp + dpsi * sp * ct,
                     -dtheta * sp + dpsi * cp * ct], -1)


@numba.njit(cache=True)
def _rk4_latlon(L0, lam0, vN, vE, h, step):
    """RK4 of dL/dt = v_N/(R_N+h), dlambda/dt = v_E/((R_E+h) cos L).

    vN, vE, h are sampled every step/2 (length 2m+1); returns L, lambda at every step (m+1).
    """
    m = (vN.shape[0] - 1) // 2
    L = np.empty(m + 1)
    lam = np.empty(m + 1)
    L[0] = L0
    lam[0] = lam0
    a = earth.R_0
    e2 = earth.E2
    for k in range(m):
        Lk = L[k]
        lk = lam[k]
        dL = np.zeros(4)
        dl = np.zeros(4)
        for stage in range(4):
            if stage == 0:
                j, Ls = 2 * k, Lk
            elif stage == 1:
                j, Ls = 2 * k + 1, Lk + 0.5 * step * dL[0]
            elif stage == 2:
                j, Ls = 2 * k + 1, Lk + 0.5 * step * dL[1]
            else:
                j, Ls = 2 * k + 2, Lk + step * dL[2]
            s = np.sin(Ls)
            d = 1.0 - e2 * s * s
            R_E = a / np.sqrt(d)
            R_N = a * (1.0 - e2) / (d * np.sqrt(d))
            dL[stage] = vN[j] / (R_N + h[j])
            dl[stage] = vE[j] / ((R_E + h[j]) * np.cos(Ls))
        L[k + 1] = Lk + step / 6.0 * (dL[0] + 2 * dL[1] + 2 * dL[2] + dL[3])
        lam[k + 1] = lk + step / 6.0 * (dl[0] + 2 * dl[1] + 2 * dl[2] + dl[3])
    return L, lam


def _kinematic_state(profile: MotionProfile, model: AttitudeModel, t: np.ndarray, h0: float,
                     gait: GaitProfile | None = None):
    if gait is not None:
        return gait.kinematics(profile, t, h0)
    k = profile.kinematics(t)
    s, chi = k["s"], k["chi"]
    cchi, schi = np.cos(chi), np.sin(chi)
    v = np.stack([s * cchi, s * schi, -k["up"]], -1)
    dv = np.stack([k["ds"] * cchi - s * schi * k["dchi"], k["ds"] * schi + s * cchi * k["dchi"],
                   -k["dup"]], -1)
    euler, euler_dot = model.euler_and_rates(t, k)
    return v, dv, h0 + k["dh"], euler, euler_dot


def _sensor_outputs(L, h, v, dv, euler, euler_dot, C_v_b):
    """omega_ib_b, f_ib_b and C_b_n at a set of epochs (the inverted navigation equations)."""
    C_vb_n = euler_to_dcm(euler)                  # vehicle body -> NED
    C_b_n = C_vb_n @ C_v_b.T                      # IMU body -> NED
    C_n_b = np.swapaxes(C_b_n, -1, -2)
    w_ie = earth.earth_rate_ned(L)
    w_en = earth.transport_rate_ned(L, h, v)
    w_nb_v = _omega_nb_b(euler, euler_dot)        # in vehicle axes
    w_nb_b = w_nb_v @ C_v_b.T                     # C_v_b @ w for each row
    omega = w_nb_b + np.einsum("nij,nj->ni", C_n_b, w_ie + w_en)
    g = earth.gravity_ned(L, h)
    a = dv - g + np.cross(w_en + 2.0 * w_ie, v)
    f = np.einsum("nij,nj->ni", C_n_b, a)
    return omega, f, C_b_n


def simulate_imu(
    profile: MotionProfile,
    model: AttitudeModel,
    L0: float,
    lambda0: float,
    h0: float,
    rate: float,
    kind: str = "increment",
    *,
    chunk: int = 20000,
    on_progress: Callable[[int, int], None] | None = None,
    gait: GaitProfile | None = None,
) -> tuple[Trajectory, ImuData]:
    """Truth trajectory at the IMU sample times and the ideal (error-free) IMU outputs.

    Parameters
    ----------
    profile : MotionProfile
        From :func:`build_profile`; the simulation runs from ``profile.t0`` to ``profile.t_end``.
    model : AttitudeModel
        Platform attitude model (and IMU mounting).
    L0, lambda0 : float
        Initial latitude and longitude [rad].
    h0 : float
        Initial height [m].
    rate : float
        IMU sample rate [Hz].
    kind : {"increment", "rate"}
        Output increments over each interval (time[k-1], time[k]] or instantaneous rates.
    chunk : int
        IMU intervals per block (bounds the memory of the sub-grid).
    gait : GaitProfile, optional
        From :func:`build_gait_profile` with ``profile``: the motion is that of the
        body-worn or foot-mounted IMU of the walk (``model`` then only gives the mounting).

    Returns
    -------
    truth : Trajectory
        At the IMU sample times (body = IMU frame).
    imu : ImuData
        Ideal outputs at the same times.
    """
    if kind not in ("increment", "rate"):
        raise ValueError("kind must be 'increment' or 'rate'")
    tau = 1.0 / rate
    n = int(np.floor((profile.t_end - profile.t0) * rate + 1e-9)) + 1
    C_v_b = euler_to_dcm(np.asarray(model.mounting, dtype=float)).T  # vehicle -> IMU body
    out_t = profile.t0 + np.arange(n) * tau
    out_L = np.empty(n)
    out_lam = np.empty(n)
    out_h = np.empty(n)
    out_v = np.empty((n, 3))
    out_C = np.empty((n, 3, 3))
    gyro = np.empty((n, 3))
    accel = np.empty((n, 3))

    # The first increment covers (t0 - tau, t0]: the motion before t0 is the initial state held.
    v0, _, _, _, _ = _kinematic_state(profile, model, np.array([profile.t0]), h0, gait)
    R_N, R_E = earth.radii_of_curvature(L0)
    L_start = L0 - v0[0, 0] * tau / (R_N + h0)
    lam_start = lambda0 - v0[0, 1] * tau / ((R_E + h0) * np.cos(L0))
    weights = np.ones(SUBSTEPS + 1)
    weights[1:-1:2] = 4.0
    weights[2:-1:2] = 2.0
    weights *= (tau / SUBSTEPS) / 3.0

    # Block b covers IMU samples [k0, k1); its sub-grid starts at the interval before k0.
    k0 = 0
    L_cur, lam_cur = L_start, lam_start
    while k0 < n:
        k1 = min(n, k0 + chunk)
        m = k1 - k0                              # intervals ending at samples k0..k1-1
        half = (tau / SUBSTEPS) / 2.0
        t_half = out_t[k0] - tau + np.arange(2 * SUBSTEPS * m + 1) * half
        # Ramps start at or after t0; before t0 the channels are constant, so evaluate at
        # max(t, t0) for kinematics and integrate position from the shifted start.
        t_eval = np.maximum(t_half, profile.t0)
        v, dv, h, euler, euler_dot = _kinematic_state(profile, model, t_eval, h0, gait)
        if k0 == 0:
            # before t0 the body moves with the initial velocity only (no ramps)
            pre = t_half < profile.t0
            h = np.where(pre, h0 - v0[0, 2] * (t_half - profile.t0), h)
        L_nodes, lam_nodes = _rk4_latlon(L_cur, lam_cur, v[:, 0].copy(), v[:, 1].copy(),
                                         h.copy(), 2 * half)
        sel = slice(0, None, 2)
        omega, f, C_b_n = _sensor_outputs(L_nodes, h[sel], v[sel], dv[sel], euler[sel],
                                          euler_dot[sel], C_v_b)
        # Nodes: SUBSTEPS per interval; interval j spans nodes [j*S, (j+1)*S].
        ends = np.arange(1, m + 1) * SUBSTEPS
        if kind == "increment":
            idx = (ends[:, None] - SUBSTEPS) + np.arange(SUBSTEPS + 1)[None, :]
            gyro[k0:k1] = np.einsum("k,jkc->jc", weights, omega[idx])
            accel[k0:k1] = np.einsum("k,jkc->jc", weights, f[idx])
        else:
            gyro[k0:k1] = omega[ends]
            accel[k0:k1] = f[ends]
        out_L[k0:k1] = L_nodes[ends]
        out_lam[k0:k1] = lam_nodes[ends]
        out_h[k0:k1] = h[sel][ends]
        out_v[k0:k1] = v[sel][ends]
        out_C[k0:k1] = C_b_n[ends]
        L_cur, lam_cur = L_nodes[-1], lam_nodes[-1]
        k0 = k1
        if on_progress is not None:
            on_progress(k0, n)

    truth = Trajectory(time=out_t, L_b=out_L, lambda_b=out_lam, h_b=out_h, v_eb_n=out_v, C_b_n=out_C)
    imu = ImuData(time=out_t, gyro=gyro, accel=accel, kind=kind)
    return truth, imu


@dataclass(frozen=True)
class GnssSimSpec:
    """GNSS simulation settings (SI).

    rate : [Hz]; time_offset : GNSS epochs at t0 + offset + k / rate [s]
    l_ba_b : (3,) antenna lever arm, body FRD [m]
    sigma_r_n : (3,) position noise 1-sigma N, E, D [m]; sigma_v_n : (3,) velocity noise [m/s]
    outages : list of (start, end) [s] without GNSS
    outliers : list of (time, (dN, dE, dD) [m]) offsets added at the epoch nearest each time
    fix : fix-quality code written for every epoch
    """

    rate: float = 1.0
    time_offset: float = 0.0
    l_ba_b: tuple[float, float, float] = (0.0, 0.0, 0.0)
    sigma_r_n: tuple[float, float, float] = (0.02, 0.02, 0.04)
    sigma_v_n: tuple[float, float, float] = (0.02, 0.02, 0.04)
    outages: tuple[tuple[float, float], ...] = ()
    outliers: tuple[tuple[float, tuple[float, float, float]], ...] = ()
    fix: int = 4
    num_sats: int = 12
    velocity: bool = True


def _interp_truth(truth: Trajectory, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """Truth at arbitrary times inside its span: cubic Hermite position, linear velocity and
    attitude (rotation-vector interpolation of the relative rotation)."""
    from insproc.attitude import dcm_to_rotvec, rotvec_to_dcm

    k = np.clip(np.searchsorted(truth.time, t, side="right") - 1, 0, len(truth) - 2)
    t_a, t_b = truth.time[k], truth.time[k + 1]
    dt = t_b - t_a
    u = (t - t_a) / dt
    h00 = 2 * u**3 - 3 * u**2 + 1
    h10 = u**3 - 2 * u**2 + u
    h01 = -2 * u**3 + 3 * u**2
    h11 = u**3 - u**2
    R_N, R_E = earth.radii_of_curvature(truth.L_b)
    dL = truth.v_eb_n[:, 0] / (R_N + truth.h_b)
    dlam = truth.v_eb_n[:, 1] / ((R_E + truth.h_b) * np.cos(truth.L_b))
    dh = -truth.v_eb_n[:, 2]
    def herm(x, dx):
        return h00 * x[k] + h10 * dt * dx[k] + h01 * x[k + 1] + h11 * dt * dx[k + 1]
    L = herm(truth.L_b, dL)
    lam = herm(truth.lambda_b, dlam)
    h = herm(truth.h_b, dh)
    v = truth.v_eb_n[k] + (truth.v_eb_n[k + 1] - truth.v_eb_n[k]) * u[:, None]
    C_a = truth.C_b_n[k]
    rel = dcm_to_rotvec(np.swapaxes(C_a, -1, -2) @ truth.C_b_n[k + 1])
    C = C_a @ rotvec_to_dcm(rel * u[:, None])
    omega_eb_b = rel / dt[:, None]  # body rate w.r.t. n over the interval (resolved in b)
    return L, lam, h, v, C, omega_eb_b


def simulate_gnss(truth: Trajectory, spec: GnssSimSpec, rng: np.random.Generator) -> tuple[GnssData, dict]:
    """GNSS antenna solutions along the truth, with noise, outages and outliers.

    Returns
    -------
    GnssData, dict
        The epochs (outage epochs removed) and a JSON-ready record of the faults injected.
    """
    t0, t1 = truth.time[0], truth.time[-1]
    start = t0 + spec.time_offset
    n = int(np.floor((t1 - start) * spec.rate + 1e-9)) + 1
    t = start + np.arange(n) / spec.rate
    t = t[(t >= t0) & (t <= t1)]
    keep = np.ones(t.shape, bool)
    for a, b in spec.outages:
        keep &= ~((t >= a) & (t <= b))
    L, lam, h, v, C, w_nb_b = _interp_truth(truth, t)
    l = np.asarray(spec.l_ba_b, dtype=float)
    d_n = C @ l
    R_N, R_E = earth.radii_of_curvature(L)
    L_a = L + d_n[:, 0] / (R_N + h)
    lam_a = lam + d_n[:, 1] / ((R_E + h) * np.cos(L))
    h_a = h - d_n[:, 2]
    # antenna velocity: v_ea = v_eb + C_b_n (omega_eb_b x l); omega_eb ~ omega_nb here
    # (the transport-rate and Earth-rate parts of the lever-arm velocity are < 1e-7 m/s).
    v_a = v + np.einsum("nij,nj->ni", C, np.cross(w_nb_b, l))
    sr = np.asarray(spec.sigma_r_n, dtype=float)
    sv = np.asarray(spec.sigma_v_n, dtype=float)
    noise_r = rng.normal(size=(t.size, 3)) * sr
    noise_v = rng.normal(size=(t.size, 3)) * sv
    outlier_record = []
    for time, offset in spec.outliers:
        j = int(np.argmin(np.abs(t - time)))
        noise_r[j] += np.asarray(offset, dtype=float)
        outlier_record.append({"time": float(t[j]), "offset_ned_m": [float(x) for x in offset],
                               "removed_by_outage": bool(not keep[j])})
    L_m = L_a + noise_r[:, 0] / (R_N + h)
    lam_m = lam_a + noise_r[:, 1] / ((R_E + h) * np.cos(L))
    h_m = h_a - noise_r[:, 2]
    sel = keep
    gnss = GnssData(
        time=t[sel], L_a=L_m[sel], lambda_a=lam_m[sel], h_a=h_m[sel],
        sigma_r_n=np.tile(sr, (int(sel.sum()), 1)),
        v_ea_n=(v_a + noise_v)[sel] if spec.velocity else None,
        sigma_v_n=np.tile(sv, (int(sel.sum()), 1)) if spec.velocity else None,
        num_sats=np.full(int(sel.sum()), float(spec.num_sats)),
        fix=np.full(int(sel.sum()), float(spec.fix)),
    )
    record = {"epochs": int(sel.sum()), "removed_by_outages": int((~keep).sum()),
              "outages": [[float(a), float(b)] for a, b in spec.outages], "outliers": outlier_record}
    return gnss, record


@dataclass(frozen=True)
class MagSimSpec:
    """Magnetometer simulation settings (SI: tesla, radians).

    rate : [Hz]; declination, inclination : [rad]; intensity : [T]
    hard_iron : (3,) [T] in b; soft_iron : (3, 3) [-] (m_b = (I + S) C_n_b m_n + b_hi)
    noise : 1-sigma per axis [T]
    anomalies : list of (start, end, (N, E, D) [T]) extra field in n during the window
    """

    rate: float = 10.0
    declination: float = 0.0
    inclination: float = np.radians(60.0)
    intensity: float = 50e-6
    hard_iron: tuple[float, float, float] = (0.0, 0.0, 0.0)
    soft_iron: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    noise: float = 0.1e-6
    anomalies: tuple = ()


def simulate_mag(truth: Trajectory, spec: MagSimSpec, rng: np.random.Generator) -> tuple[MagData, dict]:
    """Magnetometer output along the truth."""
    t0, t1 = truth.time[0], truth.time[-1]
    n = int(np.floor((t1 - t0) * spec.rate + 1e-9)) + 1
    t = t0 + np.arange(n) / spec.rate
    _, _, _, _, C, _ = _interp_truth(truth, t)
    ci, si = np.cos(spec.inclination), np.sin(spec.inclination)
    m_n = spec.intensity * np.array([ci * np.cos(spec.declination), ci * np.sin(spec.declination), si])
    m_n_t = np.tile(m_n, (n, 1))
    for a, b, extra in spec.anomalies:
        m_n_t[(t >= a) & (t <= b)] += np.asarray(extra, dtype=float)
    m_b = np.einsum("nji,nj->ni", C, m_n_t)
    m_b = m_b @ (np.eye(3) + np.asarray(spec.soft_iron, dtype=float)).T
    m_b = m_b + np.asarray(spec.hard_iron, dtype=float) + rng.normal(size=(n, 3)) * spec.noise
    record = {"field_ned_T": [float(x) for x in m_n],
              "anomalies": [[float(a), float(b), [float(x) for x in e]] for a, b, e in spec.anomalies]}
    return MagData(time=t, m_b=m_b), record


@dataclass(frozen=True)
class OdometrySimSpec:
    """Wheel-odometry simulation settings (SI).

    rate : [Hz]; sigma : 1-sigma white noise of the forward speed [m/s]
    scale_factor : odometer scale-factor error k [-]: the odometry reads (1 + k) times the
        speed (the ``odometry.scale_factor`` of a run)
    """

    rate: float = 10.0
    sigma: float = 0.05
    scale_factor: float = 0.0


def simulate_odometry(truth: Trajectory, spec: OdometrySimSpec, rng: np.random.Generator,
                      mounting: tuple[float, float, float] = (0.0, 0.0, 0.0)
                      ) -> tuple[OdometryData, dict]:
    """Wheel odometry along the truth: the forward speed of the vehicle frame at the IMU.

    ``v_x = (1 + k) x_v . v_eb_n + w``, with ``x_v`` the vehicle's forward axis in n
    (``C_v_n = C_b_n C_v_b``, ``C_v_b`` from the IMU ``mounting`` roll, pitch, yaw [rad], as
    :func:`simulate_imu` builds it), ``k`` the scale-factor error and ``w ~ N(0, sigma^2)``;
    ``vel_y``, ``vel_z`` are NaN (a wheel-speed source), ``sigma_vel_x`` is ``sigma``.
    """
    t0, t1 = truth.time[0], truth.time[-1]
    n = int(np.floor((t1 - t0) * spec.rate + 1e-9)) + 1
    t = t0 + np.arange(n) / spec.rate
    _, _, _, v_n, C_b_n, _ = _interp_truth(truth, t)
    C_v_b = euler_to_dcm(np.asarray(mounting, dtype=float)).T     # vehicle -> IMU body
    v_v = np.einsum("ji,nkj,nk->ni", C_v_b, C_b_n, v_n)           # C_v_b^T C_b_n^T v_eb_n
    speed = (1.0 + spec.scale_factor) * v_v[:, 0] + rng.normal(size=n) * spec.sigma
    nan = np.full(n, np.nan)
    odometry = OdometryData(time=t, v_b=np.column_stack([speed, nan, nan]),
                            sigma_v_b=np.column_stack([np.full(n, spec.sigma), nan, nan]))
    record = {"samples": int(n), "rate_hz": float(spec.rate), "sigma_m_s": float(spec.sigma),
              "scale_factor": float(spec.scale_factor)}
    return odometry, record
