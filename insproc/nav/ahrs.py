"""Attitude and heading reference system (AHRS): gyro-integrated attitude, levelled by the
specific force and headed by the magnetometer.

Groves (2015) secs. V.C-D and VII: a low-grade IMU cannot navigate on its own, but it can
keep its attitude when two references correct the gyros:

- levelling: at rest or in unaccelerated motion the accelerometers measure the reaction to
  gravity, ``f_ib_b = -C_n_b g_n``, whose direction gives roll and pitch (eq. 58);
- magnetic heading: the levelled magnetometer output gives the heading (eqs. 62-63).

Both references are wrong during manoeuvres (the specific force then includes the vehicle's
acceleration: a coordinated turn tilts it with the wings, a speed change with the nose) and
the magnetic one near iron or currents.  The gyros bridge those periods; their errors, and
the references', are what the two filters trade against each other.

Two filters
-----------
``complementary`` (Groves 2015 eqs. 64-65)
    The gyro-integrated attitude is pulled toward the levelling roll and pitch and toward the
    magnetic heading by first-order corrections, ``x(+) = x(-) + (dt / tau) (x_ref - x(-))``
    per update (eq. 64 for roll and pitch with ``tau_level``, eq. 65 for the heading with
    ``tau_heading``, the heading difference wrapped).  An integral term (``tau_bias``) turns
    the persistent part of the corrections into a gyro-bias estimate, so that a constant
    bias leaves no steady-state error.  It estimates no accelerometer bias, so its roll and
    pitch keep the levelling error ``b_a / g`` of eq. 58.  Its 1-sigma is not a filter
    covariance but the error covariance of its fixed gains: the Kalman filter's error model
    below (the same state, transition and measurement rows) propagated with the corrections
    the complementary filter makes (a covariance analysis of a suboptimal filter, Joseph
    form), so that it grows while a reference is refused and shrinks at the loop's own pace
    once it is back; its quiet-motion limit is the steady-state error model of the
    first-order loop (:func:`complementary_sigma`).  The part of it that comes from the
    starting gyro-bias error is kept apart (``AhrsResult.sigma_start_bias``): with no
    verified bias it is what the filter cannot correct in a long manoeuvre.
``kf`` (error-state Kalman filter; the attitude and gyro-bias rows of the tutorial's
system model, sec. V, eqs. 67-93)
    State: attitude error ``delta psi`` (estimate minus truth, small angles resolved in n:
    ``C_b_n(est) = (I + [delta psi x]) C_b_n(true)``), residual gyro biases ``b_g`` and, as
    options, the residual horizontal accelerometer biases ``b_a`` and the gyro scale-factor
    and cross-coupling matrix ``M_g`` (eq. 4).  System model:
    ``d delta psi / dt = -Omega_ie^n delta psi + C_b_n (b_g + M_g omega_ib_b)`` (the Earth
    rate term only when a latitude is given), biases random walks, ``M_g`` constant.
    Measurements, each with the closed-loop correction of the estimates after it:

    - levelling: the direction of the mean specific force over the update interval,
      ``u = f / |f|``, against ``-C_n_b e_D`` (eq. 58 in vector form), two components across
      ``u`` so that no Euler angle is involved:
      ``u_meas - u_pred = C_n_b [e_D x] delta psi + (I - u u^T) b_a / |f|``;
    - along-track levelling, while a manoeuvre closes the levelling: with no acceleration
      along the nose, ``f_x = g sin(pitch)`` whatever the bank (a coordinated turn or a
      cornering car tilts the specific force across the nose only); with the magnetometer
      it keeps all three axes observed through a turn;
    - gait-cycle levelling, while walking (``gait_windows``: from step event to step event,
      whole gait cycles): a walker's velocity at the end of a cycle is the one at its start,
      so the mean specific force over it resolved in n with the filter's attitude is
      ``-g_n`` to within the velocity change over the window's length, whatever the hand,
      the pocket or the trunk carrying the device did in between (the gyros carry the
      attitude through the swing); its horizontal components over ``g`` measure the tilt
      (:func:`_gait_model`).  Walking closes the manoeuvre gate almost always (the limb's
      accelerations and rates), so without it a hand-held device's tilt is the gyros'
      alone between rests;
    - magnetic heading (eqs. 62-63) computed with the filter's roll and pitch; to first
      order ``-delta psi_D + tan(I) (cos D delta psi_N + sin D delta psi_E)``: a tilt error
      about the magnetic north axis tips the vertical field into the horizontal
      (inclination I, declination D).

    The horizontal accelerometer biases are observable through changes of heading: their
    levelling error is fixed in the body frame, a tilt error of the gyro-carried attitude is
    fixed in n.  The gyro scale factors and cross-couplings are observable from what the
    references say after a turn.

Gating
------
Levelling is skipped while the mean specific force over the update interval differs from the
reference gravity by more than ``level_accel_threshold`` or the bias-corrected angular rate
exceeds ``level_rate_threshold``, and for ``level_holdoff`` after that (:func:`level_gate`);
in the Kalman filter its noise also grows with both
(``R = sigma^2 (1 + (df / a_0)^2 + (w / w_0)^2)``), and innovation tests reject the rest:
the normalised innovation squared of each update, and that of the running mean of the
normalised innovations (time constant ``level_window``).  A sustained acceleration barely
changes ``|f|`` (0.3 m/s^2 ahead adds 0.005 m/s^2 while it tilts the specific force by
1.8 deg); its innovations are small one by one but coherent, and the running mean catches
them.  The complementary filter has a disagreement test instead.  A gait-cycle window in
which the heading turned by more than ``gait_max_turn`` is not used (the centripetal
acceleration of a turn does not average out); the others take the innovation test, with the
noise ``gait_sigma``.

Magnetometer samples are rejected when the field magnitude or its dip (computed with the
filter's attitude) differ from the reference field by more than ``mag_intensity_tolerance``
/ ``mag_dip_tolerance`` (:func:`field_gate`; in the Kalman filter the dip tolerance is
widened by 3 sigma of the filter's tilt about the magnetic east axis, since the dip is
computed with that tilt: a tilt the gyros carried off would otherwise shut the magnetometer
out for good, and with it the tilt correction it brings), and by the innovation (or disagreement) test,
which also sees anomalies that leave magnitude and dip nearly unchanged (a horizontal
field across the Earth's).  The reference field is the model's (World Magnetic Model, when
the position and the date are known) or learned: measured over the initial window, then
followed slowly by the accepted samples.  When a reference has been refused for longer
than ``reacquire_after`` (levelling: while the motion is quiet) the next one is accepted
whatever its test, since the filter may have drifted beyond the gate.

Start
-----
Roll and pitch are levelled (eq. 58) and the heading taken from the magnetometer (eqs.
62-63) over the first ``init_window`` seconds.  The gyro biases start from the mean rate of
a still window at the start of the log only when a stationary test flags it (accelerometers
and gyros quiet), it is long enough and its rate is plausible for the grade
(:func:`gyro_bias_start`): a platform already turning steadily has quiet gyros too, and a
2.5 deg/s turn taken for a bias is 9,000 deg/h.  Otherwise they start from zero with the
grade's sigma, and the initial tilt gets the levelling noise of an update in the window's
motion, uncorrelated with the accelerometer bias (a turn's centripetal acceleration tilts
the initial levelling, and is no accelerometer bias).  The complementary filter, which
cannot estimate the bias in a turn, then looks for the first verified still window anywhere
in the log (:func:`gyro_bias_later`: a stop, or steady straight motion that the stationary
test passes) and runs again from the first sample with its bias (the sigma grown by the
bias random walk up to the window); with a learned field it also starts from the field
measured over that window (levelled at rest), not from the initial window's, whose dip the
turn's tilt falsifies.

Earth and transport rates
-------------------------
With no position the Earth rate (15 deg/h) and the transport rate are neglected, as the
tutorial does for an AHRS: both are far below a consumer gyro's bias, which the filters
estimate anyway.  With a latitude the Earth rate is removed from the gyro output
(``omega_nb_b = omega_ib_b - C_n_b omega_ie_n``, eq. 37); the transport rate (eq. 38), which
needs the velocity, stays neglected (below 3 deg/h at 100 m/s).

Conventions: body FRD, NED, SI; ``m_b`` calibrated magnetometer output [T]; the per-epoch
loops are numba kernels on float64 arrays (compiled once, cached on disk), the wrappers
readable numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numba
import numpy as np

from insproc.attitude import euler_to_dcm
from insproc.earth import OMEGA_IE
from insproc.kalman import chi2_threshold
from insproc.nav.alignment import apply_mag_calibration, level, magnetic_heading
from insproc.timeseries import ImuData, MagData

__all__ = [
    "AhrsSettings",
    "FieldReference",
    "AhrsResult",
    "METHODS",
    "level_direction_residual",
    "along_track_residual",
    "mag_heading_jacobian",
    "level_gate",
    "field_gate",
    "complementary_sigma",
    "initial_attitude",
    "initial_attitude_gait",
    "GyroBiasStart",
    "gyro_bias_start",
    "gyro_bias_later",
    "still_thresholds",
    "run_ahrs",
]

METHODS = ("kf", "complementary")
#: Standard gravity [m/s^2]: the reference |f| when no position is given.
G_STANDARD = 9.80665

# State layout of the Kalman filter (fixed; disabled groups keep zero covariance).
_PSI = 0
_BG = 3
_BA = 6
_MG = 9
N_STATES = 18

# Leveling / magnetometer status codes written per update (for the record).
LEVEL_USED = 1
LEVEL_GATED = 2        # manoeuvre (|f| or rate) or hold-off
LEVEL_REJECTED = 3     # innovation / disagreement test
MAG_USED = 1
MAG_FIELD = 2          # field magnitude or dip test
MAG_REJECTED = 3       # innovation / disagreement test


@dataclass(frozen=True)
class AhrsSettings:
    """Tuning of the AHRS (SI).

    Attributes
    ----------
    method : {"kf", "complementary"}
    update_interval : float
        Levelling update interval: the specific force is averaged over it [s].
    init_window : float
        Initial levelling and magnetic heading over the first samples of this length [s].
    level_sigma : float
        Kalman filter: 1-sigma of the levelling direction per update [rad] (accelerometer
        noise and the small unmodelled accelerations).
    level_accel_threshold : float
        Manoeuvre gate: largest ``| |f| - g |`` for levelling [m/s^2].
    level_rate_threshold : float
        Manoeuvre gate: largest bias-corrected angular rate for levelling [rad/s].
    level_holdoff : float
        Levelling stays off this long after the manoeuvre gate closed it [s].
    level_gate : float
        Kalman filter: chi-square probability of the levelling innovation tests.
    level_window : float
        Kalman filter: time constant of the running mean of the normalised levelling
        innovations, tested with the same probability [s] (catches sustained accelerations,
        whose innovations are small one by one but coherent).
    along_track : bool
        While the manoeuvre gate is closed, keep the along-track levelling (the nose-axis
        specific force gives the pitch in turns at constant speed).
    level_disagreement : float
        Complementary filter: largest difference of the levelling roll or pitch from the
        filter's [rad].
    gait_sigma : float
        Kalman filter: 1-sigma of the gait-cycle levelling per window and axis [rad] (the
        walker's velocity change over the window, over g).
    gait_max_turn : float
        Gait-cycle levelling: windows in which the heading changed by more than this are
        not used (a turn's centripetal acceleration does not average out) [rad].
    mag_sigma : float
        1-sigma of the magnetic heading [rad].
    mag_intensity_tolerance : float
        Largest ``| |m| / F - 1 |`` of a sample against the reference field [-].
    mag_dip_tolerance : float
        Largest ``|dip - I|`` [rad].
    mag_gate : float
        Kalman filter: chi-square probability of the heading innovation test (1 dof).
    mag_disagreement : float
        Complementary filter: largest magnetic-minus-filter heading difference [rad].
    mag_tilt_correction : bool
        Kalman filter: the heading update may also correct the tilt (the optimal gain; its
        innovation depends on the tilt through ``tan I``).  False restricts its gain to the
        heading, the gyro biases and scale factors.
    field_learning_time : float
        Time constant with which a learned reference field follows the accepted samples [s];
        0 = fixed after the initial window.
    reacquire_after : float
        A reference refused this long (levelling: in quiet motion) is accepted again
        whatever its test, since the filter may have drifted beyond the gate [s].
    tau_level, tau_heading : float
        Complementary filter time constants of eqs. 64 and 65 [s].
    tau_bias : float
        Complementary filter: time constant of the bias integral, gain ``1 / tau_bias^2``
        (``2 tau_level`` is critical damping) [s].
    init_gyro_bias : bool
        Start both filters from the gyro bias measured over a verified still window at the
        start of the log (:func:`gyro_bias_start`); without one they start from zero with
        the grade's 1-sigma ``gyro_bias_sd``.
    bias_start_window : float
        Shortest still window at the start of the log whose mean angular rate is taken as
        the gyro bias [s] (it must also be long enough for the mean's noise
        ``sqrt(S_g / T)`` to be below half of ``gyro_bias_sd``).
    still_edge : float
        How much of a rest the stationary test's window cuts off where motion begins (half
        its window) [s]: a still window is long enough when the rest it stands for, its
        samples' span (one sample interval each) plus this at each end next to motion,
        reaches ``bias_start_window``.
    bias_start_sigmas : float
        The mean rate of the still window less the Earth rate must be within this many
        1-sigma of the grade's bias (``gyro_bias_sd`` and the window's noise) on every axis,
        else it is not taken for a bias (a slow turn, a turntable) [-].
    gyro_noise_psd, gyro_bias_sd, gyro_bias_psd : float
        Angle random walk PSD [rad^2/s], initial bias 1-sigma [rad/s], bias random walk PSD
        [rad^2/s^3].
    accel_noise_psd, accel_bias_sd, accel_bias_psd : float
        Velocity random walk PSD [m^2/s^3], bias 1-sigma [m/s^2] (including the cross-coupling
        of gravity), bias random walk PSD [m^2/s^5].
    estimate_accel_bias : bool
        Kalman filter: estimate the horizontal (body x, y) accelerometer biases.
    estimate_gyro_errors : bool
        Kalman filter: estimate the gyro scale factors and cross-couplings (9 states).
    gyro_scale_sd, gyro_misalignment_sd : float
        Initial 1-sigma of those [-].
    """

    method: str = "kf"
    update_interval: float = 0.1
    init_window: float = 1.0
    level_sigma: float = math.radians(0.5)
    level_accel_threshold: float = 0.3
    level_rate_threshold: float = math.radians(1.0)
    level_holdoff: float = 2.0
    level_gate: float = 0.999
    level_window: float = 2.0
    along_track: bool = True
    level_disagreement: float = math.radians(10.0)
    gait_sigma: float = math.radians(1.5)
    gait_max_turn: float = math.radians(10.0)
    mag_sigma: float = math.radians(2.0)
    mag_intensity_tolerance: float = 0.05
    mag_dip_tolerance: float = math.radians(3.0)
    mag_gate: float = 0.999
    mag_disagreement: float = math.radians(30.0)
    mag_tilt_correction: bool = True
    field_learning_time: float = 120.0
    reacquire_after: float = 30.0
    tau_level: float = 20.0
    tau_heading: float = 10.0
    tau_bias: float = 60.0
    init_gyro_bias: bool = True
    bias_start_window: float = 2.0
    still_edge: float = 0.0
    bias_start_sigmas: float = 4.0
    gyro_noise_psd: float = math.radians(1.0 / 60.0) ** 2
    gyro_bias_sd: float = math.radians(200.0 / 3600.0)
    gyro_bias_psd: float = 4e-11
    accel_noise_psd: float = (1000e-6 * 9.80665) ** 2
    accel_bias_sd: float = 0.14
    accel_bias_psd: float = 1e-6
    estimate_accel_bias: bool = True
    estimate_gyro_errors: bool = True
    gyro_scale_sd: float = 0.03
    gyro_misalignment_sd: float = 0.01

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method {self.method!r} is not one of {', '.join(METHODS)}")
        for name in ("update_interval", "init_window", "level_sigma", "level_accel_threshold",
                     "level_rate_threshold", "level_window", "mag_sigma",
                     "mag_intensity_tolerance", "mag_dip_tolerance", "tau_level", "tau_heading",
                     "tau_bias", "level_disagreement", "mag_disagreement", "gait_sigma",
                     "gait_max_turn",
                     "bias_start_window", "bias_start_sigmas"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        for name in ("level_holdoff", "still_edge", "field_learning_time", "reacquire_after",
                     "gyro_noise_psd",
                     "gyro_bias_sd", "gyro_bias_psd", "accel_noise_psd", "accel_bias_sd",
                     "accel_bias_psd", "gyro_scale_sd", "gyro_misalignment_sd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0, got {value!r}")
        for name in ("level_gate", "mag_gate"):
            value = getattr(self, name)
            if not 0.0 < value < 1.0:
                raise ValueError(f"{name} must be a probability in (0, 1), got {value!r}")


@dataclass(frozen=True)
class FieldReference:
    """The Earth's magnetic field the magnetometer is tested and headed against (SI).

    Attributes
    ----------
    declination : float
        D [rad], east of true north positive.
    intensity : float or None
        F [T]; None = learned from the initial window.
    inclination : float or None
        I [rad], down positive; None = learned from the initial window.
    """

    declination: float = 0.0
    intensity: float | None = None
    inclination: float | None = None

    @property
    def learned(self) -> bool:
        return self.intensity is None or self.inclination is None


# ============================================================================================
# small compiled helpers (scalar arithmetic, no allocation in the loops)


@numba.njit(cache=True)
def _mm(A, B):  # pragma: no cover - compiled
    """``A @ B`` of small matrices, plain loops (quicker to compile than the BLAS binding)."""
    n, k = A.shape
    m = B.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for q in range(k):
            a = A[i, q]
            if a != 0.0:
                for j in range(m):
                    out[i, j] += a * B[q, j]
    return out


@numba.njit(cache=True)
def _mmt(A, B):  # pragma: no cover - compiled
    """``A @ B.T`` of small matrices."""
    n, k = A.shape
    m = B.shape[0]
    out = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for q in range(k):
                acc += A[i, q] * B[j, q]
            out[i, j] = acc
    return out


@numba.njit(cache=True)
def _mv(A, v):  # pragma: no cover - compiled
    """``A @ v``."""
    n, k = A.shape
    out = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for q in range(k):
            acc += A[i, q] * v[q]
        out[i] = acc
    return out


@numba.njit(cache=True)
def _rodrigues(rx, ry, rz, out):  # pragma: no cover - compiled
    """``out = exp([r x])`` (Groves eq. 36, exact Rodrigues form, series below 1e-4 rad)."""
    a2 = rx * rx + ry * ry + rz * rz
    if a2 < 1e-8:
        k1 = 1.0 - a2 / 6.0
        k2 = 0.5 - a2 / 24.0
    else:
        a = math.sqrt(a2)
        k1 = math.sin(a) / a
        k2 = (1.0 - math.cos(a)) / a2
    out[0, 0] = 1.0 - k2 * (ry * ry + rz * rz)
    out[0, 1] = -k1 * rz + k2 * rx * ry
    out[0, 2] = k1 * ry + k2 * rx * rz
    out[1, 0] = k1 * rz + k2 * rx * ry
    out[1, 1] = 1.0 - k2 * (rx * rx + rz * rz)
    out[1, 2] = -k1 * rx + k2 * ry * rz
    out[2, 0] = -k1 * ry + k2 * rx * rz
    out[2, 1] = k1 * rx + k2 * ry * rz
    out[2, 2] = 1.0 - k2 * (rx * rx + ry * ry)


@numba.njit(cache=True)
def _euler_of(C, out):  # pragma: no cover - compiled
    """Roll, pitch, yaw of ``C_b_n`` (Groves eq. 33)."""
    out[0] = math.atan2(C[2, 1], C[2, 2])
    out[1] = math.atan2(-C[2, 0], math.hypot(C[2, 1], C[2, 2]))
    out[2] = math.atan2(C[1, 0], C[0, 0])


@numba.njit(cache=True)
def _dcm_of(roll, pitch, yaw, C):  # pragma: no cover - compiled
    """``C_b_n`` of roll, pitch, yaw (Groves eq. 34, transposed)."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sy, cy = math.sin(yaw), math.cos(yaw)
    C[0, 0] = cp * cy
    C[0, 1] = -cr * sy + sr * sp * cy
    C[0, 2] = sr * sy + cr * sp * cy
    C[1, 0] = cp * sy
    C[1, 1] = cr * cy + sr * sp * sy
    C[1, 2] = -sr * cy + cr * sp * sy
    C[2, 0] = -sp
    C[2, 1] = sr * cp
    C[2, 2] = cr * cp


@numba.njit(cache=True)
def _wrap(a):  # pragma: no cover - compiled
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def _orthonormalise(C):  # pragma: no cover - compiled
    """One step of the symmetric correction C <- C - 0.5 (C C^T - I) C (book eq. 5.79)."""
    E = _mmt(C, C)
    for i in range(3):
        E[i, i] -= 1.0
    C -= 0.5 * _mm(E, C)


@numba.njit(cache=True)
def _level_basis(u, b1, b2):  # pragma: no cover - compiled
    """Two unit vectors orthogonal to the unit vector ``u`` and to each other."""
    # cross u with the body axis least aligned with it
    ax = abs(u[0])
    ay = abs(u[1])
    az = abs(u[2])
    if ax <= ay and ax <= az:
        e0, e1, e2 = 1.0, 0.0, 0.0
    elif ay <= az:
        e0, e1, e2 = 0.0, 1.0, 0.0
    else:
        e0, e1, e2 = 0.0, 0.0, 1.0
    c0 = u[1] * e2 - u[2] * e1
    c1 = u[2] * e0 - u[0] * e2
    c2 = u[0] * e1 - u[1] * e0
    nc = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    b1[0], b1[1], b1[2] = c0 / nc, c1 / nc, c2 / nc
    b2[0] = u[1] * b1[2] - u[2] * b1[1]
    b2[1] = u[2] * b1[0] - u[0] * b1[2]
    b2[2] = u[0] * b1[1] - u[1] * b1[0]


@numba.njit(cache=True)
def _inv_small(S):  # pragma: no cover - compiled
    """Inverse of a 1x1 or 2x2 innovation covariance (closed form)."""
    m = S.shape[0]
    out = np.empty((m, m))
    if m == 1:
        out[0, 0] = 1.0 / S[0, 0]
        return out
    det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
    out[0, 0] = S[1, 1] / det
    out[0, 1] = -S[0, 1] / det
    out[1, 0] = -S[1, 0] / det
    out[1, 1] = S[0, 0] / det
    return out


@numba.njit(cache=True)
def _feed_back(x, R_step, C, b_g, b_a, M):  # pragma: no cover - compiled
    """Closed-loop feedback of an update's error state ``x``: the attitude rotated by the
    estimated error (``C <- R(-x_att) C``, returned), the gyro and accelerometer biases and
    the gyro scale/cross-coupling matrix corrected in place."""
    _rodrigues(-x[0], -x[1], -x[2], R_step)
    for i in range(3):
        b_g[i] += x[_BG + i]
        b_a[i] += x[_BA + i]
        for q in range(3):
            M[i, q] += x[_MG + 3 * i + q]
    return _mm(R_step, C)


@numba.njit(cache=True)
def _joseph(P, H, R, z, x):  # pragma: no cover - compiled
    """Kalman update of a zero error state: ``x = K z``, Joseph-form ``P`` (book sec. 3.4.2).

    Returns the normalised innovation squared ``z^T S^-1 z``.
    """
    n = P.shape[0]
    PHt = _mmt(P, H)
    S = _mm(H, PHt) + R
    Si = _inv_small(S)
    K = _mm(PHt, Si)
    nis = z @ _mv(Si, z)
    x[:] = _mv(K, z)
    IKH = np.eye(n) - _mm(K, H)
    P[:, :] = _mmt(_mm(IKH, P), IKH) + _mmt(_mm(K, R), K)
    P[:, :] = 0.5 * (P + P.T)
    return nis


#: States a magnetometer update may correct when its tilt correction is off: the heading,
#: the gyro biases and the gyro scale factors / cross-couplings (not the tilt, not b_a).
_MAG_FREE = np.array([0.0, 0.0, 1.0] + [1.0] * 3 + [0.0] * 3 + [1.0] * 9)


@numba.njit(cache=True)
def _joseph_restricted(P, H, R, z, x, free):  # pragma: no cover - compiled
    """Kalman update with the gain of the states where ``free == 0`` set to zero.

    The Joseph form ``(I - K H) P (I - K H)^T + K R K^T`` holds for any gain, so the
    covariance stays right for this suboptimal one; the zeroed states keep their estimate.
    """
    n = P.shape[0]
    PHt = _mmt(P, H)
    S = _mm(H, PHt) + R
    Si = _inv_small(S)
    K = _mm(PHt, Si)
    for i in range(n):
        if free[i] == 0.0:
            K[i, :] = 0.0
    nis = z @ _mv(Si, z)
    x[:] = _mv(K, z)
    IKH = np.eye(n) - _mm(K, H)
    P[:, :] = _mmt(_mm(IKH, P), IKH) + _mmt(_mm(K, R), K)
    P[:, :] = 0.5 * (P + P.T)
    return nis


@numba.njit(cache=True)
def _nis(P, H, R, z):  # pragma: no cover - compiled
    S = _mmt(_mm(H, P), H) + R
    return z @ _mv(_inv_small(S), z)


@numba.njit(cache=True)
def _whiten(P, H, R, z, nu):  # pragma: no cover - compiled
    """Normalised innovation ``nu = L^-1 z`` with ``S = H P H^T + R = L L^T``; returns the NIS."""
    S = _mmt(_mm(H, P), H) + R
    m = z.shape[0]
    L = np.zeros((m, m))                       # Cholesky factor of the 1x1 or 2x2 S
    L[0, 0] = math.sqrt(S[0, 0])
    if m == 2:
        L[1, 0] = S[1, 0] / L[0, 0]
        L[1, 1] = math.sqrt(max(S[1, 1] - L[1, 0] * L[1, 0], 0.0))
    for i in range(m):
        acc = z[i]
        for q in range(i):
            acc -= L[i, q] * nu[q]
        nu[i] = acc / L[i, i]
    out = 0.0
    for i in range(m):
        out += nu[i] * nu[i]
    return out


@numba.njit(cache=True)
def _euler_sigma(C, P, out):  # pragma: no cover - compiled
    """1-sigma of roll, pitch, yaw from the covariance of the attitude error resolved in n.

    ``delta euler = E(roll, pitch) C_n_b delta psi`` with E the matrix that turns body rates
    into Euler-angle rates: a rotation ``delta psi`` of n is ``C_n_b delta psi`` of b.
    """
    e = np.empty(3)
    _euler_of(C, e)
    sr, cr = math.sin(e[0]), math.cos(e[0])
    cp = math.cos(e[1])
    tp = math.tan(e[1])
    if abs(cp) < 1e-9:
        out[:] = np.nan
        return
    E = np.array([[1.0, sr * tp, cr * tp], [0.0, cr, -sr], [0.0, sr / cp, cr / cp]])
    J = _mmt(E, C)
    Pa = np.ascontiguousarray(P[0:3, 0:3])
    V = _mmt(_mm(J, Pa), J)
    for i in range(3):
        out[i] = math.sqrt(max(V[i, i], 0.0))


@numba.njit(cache=True)
def _level_model(C, f, z, H):  # pragma: no cover - compiled
    """Levelling measurement: innovation ``z`` (2,) and its rows ``H`` (2, 18).

    The direction of the specific force ``u = f / |f|`` against the prediction
    ``-C_n_b e_D`` (eq. 58 in vector form), in two components across ``u``::

        u - u_pred = C_n_b [e_D x] delta psi + (I - u u^T) b_a / |f|

    Returns ``|f|``.
    """
    fn = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
    u = np.empty(3)
    b1 = np.empty(3)
    b2 = np.empty(3)
    for i in range(3):
        u[i] = f[i] / fn
    _level_basis(u, b1, b2)
    # predicted direction -C_n_b e_D = -(row 3 of C_b_n)
    r0 = u[0] + C[2, 0]
    r1 = u[1] + C[2, 1]
    r2 = u[2] + C[2, 2]
    z[0] = b1[0] * r0 + b1[1] * r1 + b1[2] * r2
    z[1] = b2[0] * r0 + b2[1] * r1 + b2[2] * r2
    # C_n_b [e_D x] = [C_n_b e_E, -C_n_b e_N, 0], and C_n_b e_i is row i of C_b_n
    H[:, :] = 0.0
    for c in range(3):
        if c == 0:
            g0, g1, g2 = C[1, 0], C[1, 1], C[1, 2]
        elif c == 1:
            g0, g1, g2 = -C[0, 0], -C[0, 1], -C[0, 2]
        else:
            g0, g1, g2 = 0.0, 0.0, 0.0
        H[0, _PSI + c] = b1[0] * g0 + b1[1] * g1 + b1[2] * g2
        H[1, _PSI + c] = b2[0] * g0 + b2[1] * g1 + b2[2] * g2
        H[0, _BA + c] = b1[c] / fn
        H[1, _BA + c] = b2[c] / fn
    return fn


@numba.njit(cache=True)
def _track_model(C, f, g, z, H):  # pragma: no cover - compiled
    """Along-track levelling: the specific force along the body's x axis (nose, forward).

    With no acceleration along the nose, ``f_x = -g C_b_n[2, 0] = g sin(pitch)`` whatever
    the bank and the turn (a coordinated turn or a cornering car tilts the specific force
    across the nose only), so ``z = f_x / g + C_b_n[2, 0]``, and with the nose direction
    ``u_x = C_b_n e_x``: ``z = u_x,E delta psi_N - u_x,N delta psi_E + b_a,x / g``.
    """
    z[0] = f[0] / g + C[2, 0]
    H[:, :] = 0.0
    H[0, _PSI + 0] = C[1, 0]
    H[0, _PSI + 1] = -C[0, 0]
    H[0, _BA + 0] = 1.0 / g


@numba.njit(cache=True)
def _gait_model(f_n_sum, C_sum, t_w, g, z, H):  # pragma: no cover - compiled
    """Gait-cycle levelling: the mean specific force over whole gait cycles, resolved in n.

    A walker's velocity at the end of a stride is the one at its start, whatever the limb
    carrying the device did in between (at a step event a swinging hand or thigh is at an
    extreme, at rest relative to the trunk), so the mean of ``f_n = a_n - g_n`` over the
    cycle (Groves 2015 eq. 58 in vector form, applied to the mean) is ``-g_n`` plus the
    trunk's velocity change over the window's length.  With ``f_n`` resolved with the
    filter's attitude ``C_b_n(est) = (I + [delta psi x]) C_b_n``, its horizontal components
    over ``g`` are::

        z_N = (f_D delta psi_E - f_E delta psi_D + (C_mean b_a)_N) / g
        z_E = (f_N delta psi_D - f_D delta psi_N + (C_mean b_a)_E) / g

    with ``f`` the mean and ``C_mean`` the mean attitude over the window (the accelerometer
    biases rotate with the device).  ``f_n_sum`` and ``C_sum`` are the window's sums of
    ``C_b_n f dt`` and ``C_b_n dt`` over ``t_w``.
    """
    fN = f_n_sum[0] / t_w
    fE = f_n_sum[1] / t_w
    fD = f_n_sum[2] / t_w
    z[0] = fN / g
    z[1] = fE / g
    H[:, :] = 0.0
    H[0, _PSI + 1] = fD / g
    H[0, _PSI + 2] = -fE / g
    H[1, _PSI + 0] = -fD / g
    H[1, _PSI + 2] = fN / g
    for c in range(3):
        H[0, _BA + c] = C_sum[0, c] / (t_w * g)
        H[1, _BA + c] = C_sum[1, c] / (t_w * g)


@numba.njit(cache=True)
def _mag_model(m_n, declination, inclination, z, H):  # pragma: no cover - compiled
    """Magnetic heading measurement: innovation ``z`` (1,) and its row ``H`` (1, 18).

    Groves 2015 eqs. 62-63 with the filter's roll and pitch: ``psi_mb + D - psi``.  With
    ``m_n = C_b_n m_b`` (the sample resolved with the filter's attitude) eq. 62 is the
    heading of the levelled field, so the difference equals ``D - atan2(m_E, m_N)``; no Euler
    angle is needed.  To first order it is
    ``-delta psi_D + tan(I) (cos D delta psi_N + sin D delta psi_E)``.
    """
    z[0] = _wrap(declination - math.atan2(m_n[1], m_n[0]))
    tanI = math.tan(inclination)
    H[:, :] = 0.0
    H[0, _PSI + 0] = tanI * math.cos(declination)
    H[0, _PSI + 1] = tanI * math.sin(declination)
    H[0, _PSI + 2] = -1.0


@numba.njit(cache=True)
def _accumulate_transition(C, w, dt, acc_C, acc_CM):  # pragma: no cover - compiled
    """Add one IMU interval to the transition-matrix integrals of the attitude error:
    ``d delta psi / dt = C_b_n (b_g + M_g omega)`` gives ``acc_C = sum C_b_n dt`` (the
    bias column) and ``acc_CM[:, 3 c + q] = sum C_b_n[:, c] omega_q dt`` (the M_g columns)."""
    for r in range(3):
        for c in range(3):
            acc_C[r, c] += C[r, c] * dt
            for q in range(3):
                acc_CM[r, 3 * c + q] += C[r, c] * w[q] * dt


@numba.njit(cache=True)
def _transition(Phi, acc_C, acc_CM, t_acc, omega_ie_n, earth_on):  # pragma: no cover - compiled
    """Transition matrix of the error state over ``t_acc`` from the integrals of
    :func:`_accumulate_transition` (first order; ``-Omega_ie^n delta psi`` when the Earth
    rate is removed, Groves 2015 sec. V)."""
    for r in range(N_STATES):
        for c in range(N_STATES):
            Phi[r, c] = 1.0 if r == c else 0.0
    if earth_on:
        Phi[0, 1] += omega_ie_n[2] * t_acc
        Phi[0, 2] -= omega_ie_n[1] * t_acc
        Phi[1, 0] -= omega_ie_n[2] * t_acc
        Phi[1, 2] += omega_ie_n[0] * t_acc
        Phi[2, 0] += omega_ie_n[1] * t_acc
        Phi[2, 1] -= omega_ie_n[0] * t_acc
    for r in range(3):
        for c in range(3):
            Phi[_PSI + r, _BG + c] = acc_C[r, c]
        for c in range(9):
            Phi[_PSI + r, _MG + c] = acc_CM[r, c]


@numba.njit(cache=True)
def _propagate(P, Phi, q_psd, P0, t_acc):  # pragma: no cover - compiled
    """``Phi P Phi^T + Q`` with the system noise ``q_psd t_acc`` on the states of ``P0``
    (a state with zero initial variance is not modelled and stays zero)."""
    P = _mmt(_mm(Phi, P), Phi)
    for i in range(N_STATES):
        if P0[i, i] > 0.0:
            P[i, i] += q_psd[i] * t_acc
    return P


@numba.njit(cache=True)
def _joseph_gain(P, H, R, K):  # pragma: no cover - compiled
    """Covariance after an update with a given gain ``K``:
    ``(I - K H) P (I - K H)^T + K R K^T`` (Joseph form, right for any gain; Groves book
    sec. 3.4.2).  With ``R = 0`` it carries a part of the error that the measurement noise
    does not feed."""
    n = P.shape[0]
    IKH = np.eye(n) - _mm(K, H)
    P = _mmt(_mm(IKH, P), IKH) + _mmt(_mm(K, R), K)
    return 0.5 * (P + P.T)


@numba.njit(cache=True)
def _tilt_gain(C, H, k_att, k_bias_dt, K):  # pragma: no cover - compiled
    """Gain ``K`` (18, m) of a complementary-filter correction in the error state.

    The filter moves the attitude by the fraction ``k_att`` of the rotation the reference
    implies, ``G z`` with ``G`` the pseudo-inverse of the attitude columns of ``H`` (the
    minimum rotation that explains the innovation: the horizontal tilt for a levelling,
    the heading for a magnetometer row restricted to its down column), and its gyro bias by
    ``k_bias_dt`` times that rotation resolved in the body frame, ``C_n_b G z``.  With the
    error state of the Kalman filter (``x <- x - K z``) that is ``K_psi = k_att G`` and
    ``K_bg = k_bias_dt C_n_b G``; the other rows are zero: the filter estimates nothing else.
    """
    m = H.shape[0]
    Hp = np.ascontiguousarray(H[:, _PSI:_PSI + 3])
    Si = _inv_small(_mmt(Hp, Hp))
    G = np.zeros((3, m))                     # Hp^T (Hp Hp^T)^-1
    for r in range(3):
        for c in range(m):
            for q in range(m):
                G[r, c] += Hp[q, r] * Si[q, c]
    K[:, :] = 0.0
    for r in range(3):
        for c in range(m):
            K[_PSI + r, c] = k_att * G[r, c]
            acc = 0.0
            for q in range(3):
                acc += C[q, r] * G[q, c]
            K[_BG + r, c] = k_bias_dt * acc


# Indices of the parameter vector of the kernels.
_I_INTERVAL = 0
_I_LEVEL_SIGMA = 1
_I_ACCEL_THR = 2
_I_RATE_THR = 3
_I_HOLDOFF = 4
_I_LEVEL_GATE = 5
_I_MAG_SIGMA = 6
_I_F_TOL = 7
_I_DIP_TOL = 8
_I_MAG_GATE = 9
_I_F_REF = 10
_I_I_REF = 11
_I_DECL = 12
_I_LEARN_TAU = 13
_I_REACQUIRE = 14
_I_G_REF = 15
_I_TAU_LEVEL = 16
_I_TAU_HEADING = 17
_I_TAU_BIAS = 18
_I_MAG_TILT = 19
_I_WINDOW = 20
_I_TRACK = 21
_I_GAIT_SIGMA = 22
_I_GAIT_TURN = 23
_N_PARAMS = 24

# Counters written by the kernels.
_C_LEVEL = 0        # + status - 1: used, gated, rejected
_C_MAG = 3          # + status - 1: used, field test, rejected
_C_LEVEL_REACQ = 6
_C_MAG_REACQ = 7
_C_TRACK = 8        # + 0 used, + 1 rejected
_C_GAIT = 10        # + 0 used, + 1 turning, + 2 rejected
_N_COUNTS = 13


@numba.njit(cache=True)
def _mag_field_test(C, m, prm, state, P):  # pragma: no cover - compiled
    """Field magnitude and dip of the calibrated sample ``m`` (resolved in n with the
    filter's attitude) against the reference; writes ``m_n`` into ``state[0:3]`` and the
    dip into ``state[3]``.  Returns True when the sample passes.

    The dip is computed with the filter's tilt, so its error holds the tilt error about the
    magnetic east axis ``e = (-sin D, cos D, 0)``: the tolerance is widened by 3 sigma of it,
    ``sqrt(tol^2 + 9 e^T P_psi e)`` (``P`` the attitude-error covariance; zeros: none), else
    a tilt the gyros carried off through a manoeuvre shuts out the magnetometer for good."""
    mn0 = C[0, 0] * m[0] + C[0, 1] * m[1] + C[0, 2] * m[2]
    mn1 = C[1, 0] * m[0] + C[1, 1] * m[1] + C[1, 2] * m[2]
    mn2 = C[2, 0] * m[0] + C[2, 1] * m[1] + C[2, 2] * m[2]
    F = math.sqrt(mn0 * mn0 + mn1 * mn1 + mn2 * mn2)
    dip = math.atan2(mn2, math.hypot(mn0, mn1))
    state[0], state[1], state[2], state[3] = mn0, mn1, mn2, dip
    sD, cD = math.sin(prm[_I_DECL]), math.cos(prm[_I_DECL])
    var = sD * sD * P[0, 0] - 2.0 * sD * cD * P[0, 1] + cD * cD * P[1, 1]
    tol = math.sqrt(prm[_I_DIP_TOL] ** 2 + 9.0 * max(var, 0.0))
    return (abs(F / prm[_I_F_REF] - 1.0) <= prm[_I_F_TOL]
            and abs(dip - prm[_I_I_REF]) <= tol)


@numba.njit(cache=True)
def _quiet(f_norm, w_norm, g_ref, accel_threshold, rate_threshold):  # pragma: no cover - compiled
    """The manoeuvre gate: ``| |f| - g | <= a_max`` and ``|omega| <= omega_max``."""
    return abs(f_norm - g_ref) <= accel_threshold and w_norm <= rate_threshold


@numba.njit(cache=True)
def _learn_field(prm, F, dip, dt):  # pragma: no cover - compiled
    tau = prm[_I_LEARN_TAU]
    if tau > 0.0:
        a = min(1.0, dt / tau)
        prm[_I_F_REF] += a * (F - prm[_I_F_REF])
        prm[_I_I_REF] += a * (dip - prm[_I_I_REF])


@numba.njit(cache=True)
def _kf_kernel(time, omega_ib_b, f_ib_b, mag_time, m_b, omega_ie_n, C_b_n0, b_g0, P0, q_psd,
               prm, out_every, o_euler, o_sigma, o_level, o_mag, o_b_g, o_b_a, counts,
               gait_t0, gait_t1):  # pragma: no cover - compiled
    """Error-state Kalman filter AHRS over the whole log (see the module docstring).

    Parameters
    ----------
    time : (n,) IMU sample times [s]
    omega_ib_b, f_ib_b : (n, 3) angular rate [rad/s] and specific force [m/s^2]
    mag_time : (m,) magnetometer times [s]; m_b : (m, 3) calibrated flux density [T]
    omega_ie_n : (3,) Earth rate in n [rad/s] (zeros: neglected)
    C_b_n0 : (3, 3) initial attitude
    b_g0 : (3,) initial gyro bias estimate [rad/s]
    P0 : (18, 18) initial error covariance (zero rows/columns: states not estimated)
    q_psd : (18,) system-noise PSD of each state
    prm : (_N_PARAMS,) settings (modified: the learned reference field)
    out_every : outputs at samples 0, out_every, 2 out_every, ...
    o_* : outputs (roll, pitch, yaw; their sigma; level and mag status; b_g; b_a)
    counts : (_N_COUNTS,) update counters
    gait_t0, gait_t1 : (w,) start and end times of the gait-cycle windows [s], in time
        order, not overlapping (:func:`_gait_model`)
    """
    n = time.shape[0]
    nm = mag_time.shape[0]
    nw = gait_t0.shape[0]
    wi = 0
    w_open = False
    fw_sum = np.zeros(3)
    Cw_sum = np.zeros((3, 3))
    tw = 0.0
    turn_w = 0.0
    fw_meas = np.zeros(3)               # the window just closed (the next may open at once)
    Cw_meas = np.zeros((3, 3))
    tw_meas = 0.0
    turn_meas = 0.0
    C = C_b_n0.copy()
    P = P0.copy()
    b_g = b_g0.copy()
    b_a = np.zeros(3)
    M = np.zeros((3, 3))
    x = np.zeros(N_STATES)
    Phi = np.eye(N_STATES)
    R_step = np.empty((3, 3))
    R2 = np.zeros((2, 2))
    R1 = np.zeros((1, 1))
    H2 = np.zeros((2, N_STATES))
    H1 = np.zeros((1, N_STATES))
    z2 = np.zeros(2)
    z1 = np.zeros(1)
    w = np.zeros(3)
    wr = np.zeros(3)
    acc_C = np.zeros((3, 3))
    acc_CM = np.zeros((3, 9))
    f_sum = np.zeros(3)
    w_sum = np.zeros(3)
    mstate = np.zeros(4)
    nu = np.zeros(2)
    nu_mean = np.zeros(2)
    nu1 = np.zeros(1)
    nu_mean_t = 0.0
    alpha = min(1.0, prm[_I_INTERVAL] / prm[_I_WINDOW])
    window_scale = (2.0 - alpha) / alpha
    sig = np.zeros(3)
    eul = np.zeros(3)
    earth_on = omega_ie_n[0] != 0.0 or omega_ie_n[1] != 0.0 or omega_ie_n[2] != 0.0
    interval = prm[_I_INTERVAL]
    t_acc = 0.0
    n_sum = 0
    t_level = time[0] + interval
    j = 0
    while j < nm and mag_time[j] < time[0]:
        j += 1
    t_level_ok = time[0]
    t_mag_ok = time[0]
    t_mag_prev = time[0]
    holdoff_until = -1e300
    level_status = 0
    mag_status = 0
    for k in range(n):
        # corrected angular rate omega_nb_b (Earth rate removed when known, eq. 37)
        for i in range(3):
            wr[i] = omega_ib_b[k, i] - b_g[i]
        for i in range(3):
            w[i] = wr[i] - (M[i, 0] * wr[0] + M[i, 1] * wr[1] + M[i, 2] * wr[2])
        if earth_on:
            for i in range(3):
                w[i] -= C[0, i] * omega_ie_n[0] + C[1, i] * omega_ie_n[1] + C[2, i] * omega_ie_n[2]
        if k > 0:
            dt = time[k] - time[k - 1]
            _accumulate_transition(C, w, dt, acc_C, acc_CM)
            t_acc += dt
            _rodrigues(w[0] * dt, w[1] * dt, w[2] * dt, R_step)          # eq. 36
            C = _mm(C, R_step)
            if k % 64 == 0:
                _orthonormalise(C)
        for i in range(3):
            f_sum[i] += f_ib_b[k, i]
            w_sum[i] += w[i]
        n_sum += 1
        do_gait = False
        if w_open and k > 0:
            dt = time[k] - time[k - 1]
            for r in range(3):
                fw_sum[r] += dt * (C[r, 0] * (f_ib_b[k, 0] - b_a[0]) + C[r, 1] * (f_ib_b[k, 1] - b_a[1])
                                   + C[r, 2] * (f_ib_b[k, 2] - b_a[2]))
                for c in range(3):
                    Cw_sum[r, c] += C[r, c] * dt
            turn_w += dt * (C[2, 0] * w[0] + C[2, 1] * w[1] + C[2, 2] * w[2])
            tw += dt
            if time[k] >= gait_t1[wi] - 1e-9:
                do_gait = tw > 0.0
                fw_meas[:] = fw_sum
                Cw_meas[:, :] = Cw_sum
                tw_meas = tw
                turn_meas = turn_w
                w_open = False
                wi += 1
        if not w_open:
            while wi < nw and gait_t1[wi] <= time[k] + 1e-9:
                wi += 1
            if wi < nw and time[k] >= gait_t0[wi] - 1e-9:
                w_open = True
                fw_sum[:] = 0.0
                Cw_sum[:, :] = 0.0
                tw = 0.0
                turn_w = 0.0

        do_mag = j < nm and mag_time[j] <= time[k]
        do_level = time[k] >= t_level - 1e-9
        if (do_mag or do_level or do_gait) and t_acc > 0.0:
            # covariance propagation over the time since the last update
            _transition(Phi, acc_C, acc_CM, t_acc, omega_ie_n, earth_on)
            P = _propagate(P, Phi, q_psd, P0, t_acc)
            acc_C[:, :] = 0.0
            acc_CM[:, :] = 0.0
            t_acc = 0.0

        while j < nm and mag_time[j] <= time[k]:
            m = m_b[j]
            ok = _mag_field_test(C, m, prm, mstate, P)
            dt_m = mag_time[j] - t_mag_prev
            t_mag_prev = mag_time[j]
            j += 1
            if not ok:
                mag_status = MAG_FIELD
                counts[_C_MAG + MAG_FIELD - 1] += 1
                continue
            _mag_model(mstate, prm[_I_DECL], prm[_I_I_REF], z1, H1)
            R1[0, 0] = prm[_I_MAG_SIGMA] ** 2
            reacq = time[k] - t_mag_ok > prm[_I_REACQUIRE]
            if _nis(P, H1, R1, z1) > prm[_I_MAG_GATE] and not reacq:
                mag_status = MAG_REJECTED
                counts[_C_MAG + MAG_REJECTED - 1] += 1
                continue
            if reacq and _nis(P, H1, R1, z1) > prm[_I_MAG_GATE]:
                counts[_C_MAG_REACQ] += 1
            if prm[_I_MAG_TILT] > 0.0:
                _joseph(P, H1, R1, z1, x)
            else:
                _joseph_restricted(P, H1, R1, z1, x, _MAG_FREE)
            C = _feed_back(x, R_step, C, b_g, b_a, M)
            mag_status = MAG_USED
            counts[_C_MAG + MAG_USED - 1] += 1
            t_mag_ok = time[k]
            F = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
            _learn_field(prm, F, mstate[3], dt_m)

        if do_gait:
            # gait-cycle levelling (_gait_model), unless the walker turned in the window
            if abs(turn_meas) > prm[_I_GAIT_TURN]:
                counts[_C_GAIT + 1] += 1
            else:
                _gait_model(fw_meas, Cw_meas, tw_meas, prm[_I_G_REF], z2, H2)
                R2[0, 0] = prm[_I_GAIT_SIGMA] ** 2
                R2[1, 1] = R2[0, 0]
                R2[0, 1] = 0.0
                R2[1, 0] = 0.0
                nis = _nis(P, H2, R2, z2)
                reacq = time[k] - t_level_ok > prm[_I_REACQUIRE]
                if nis > prm[_I_LEVEL_GATE] and not reacq:
                    counts[_C_GAIT + 2] += 1
                else:
                    if nis > prm[_I_LEVEL_GATE]:
                        counts[_C_LEVEL_REACQ] += 1
                    _joseph(P, H2, R2, z2, x)
                    C = _feed_back(x, R_step, C, b_g, b_a, M)
                    counts[_C_GAIT] += 1
                    t_level_ok = time[k]
                    level_status = LEVEL_USED

        if do_level:
            t_level += interval
            fn = 0.0
            wn = 0.0
            for i in range(3):
                f_sum[i] /= n_sum
                w_sum[i] /= n_sum
                fn += f_sum[i] * f_sum[i]
                wn += w_sum[i] * w_sum[i]
            fn = math.sqrt(fn)              # |f| of the raw output: the gate and g_ref
            wn = math.sqrt(wn)
            for i in range(3):
                f_sum[i] -= b_a[i]
            df = abs(fn - prm[_I_G_REF])
            quiet = _quiet(fn, wn, prm[_I_G_REF], prm[_I_ACCEL_THR], prm[_I_RATE_THR])
            if not quiet:
                holdoff_until = time[k] + prm[_I_HOLDOFF]
            if not quiet or time[k] < holdoff_until:
                level_status = LEVEL_GATED
                counts[_C_LEVEL + LEVEL_GATED - 1] += 1
                nu_mean[:] = 0.0
                if prm[_I_TRACK] > 0.0:
                    _track_model(C, f_sum, prm[_I_G_REF], z1, H1)
                    R1[0, 0] = prm[_I_LEVEL_SIGMA] ** 2
                    nis = _whiten(P, H1, R1, z1, nu1)
                    nu_mean_t += alpha * (nu1[0] - nu_mean_t)
                    nis = max(nis, nu_mean_t * nu_mean_t * window_scale)
                    if nis > prm[_I_TRACK]:
                        counts[_C_TRACK + 1] += 1
                    else:
                        _joseph(P, H1, R1, z1, x)
                        C = _feed_back(x, R_step, C, b_g, b_a, M)
                        counts[_C_TRACK] += 1
            else:
                nu_mean_t = 0.0
                _level_model(C, f_sum, z2, H2)
                infl = 1.0 + (df / prm[_I_ACCEL_THR]) ** 2 + (wn / prm[_I_RATE_THR]) ** 2
                R2[0, 0] = prm[_I_LEVEL_SIGMA] ** 2 * infl
                R2[1, 1] = R2[0, 0]
                reacq = time[k] - t_level_ok > prm[_I_REACQUIRE]
                nis = _whiten(P, H2, R2, z2, nu)
                # a sustained acceleration gives small but coherent innovations: test their
                # running mean too (its variance is alpha / (2 - alpha) for white ones)
                for i in range(2):
                    nu_mean[i] += alpha * (nu[i] - nu_mean[i])
                nis_mean = (nu_mean[0] ** 2 + nu_mean[1] ** 2) * window_scale
                nis = max(nis, nis_mean)
                if nis > prm[_I_LEVEL_GATE] and not reacq:
                    level_status = LEVEL_REJECTED
                    counts[_C_LEVEL + LEVEL_REJECTED - 1] += 1
                else:
                    if nis > prm[_I_LEVEL_GATE]:
                        counts[_C_LEVEL_REACQ] += 1
                    _joseph(P, H2, R2, z2, x)
                    C = _feed_back(x, R_step, C, b_g, b_a, M)
                    level_status = LEVEL_USED
                    counts[_C_LEVEL + LEVEL_USED - 1] += 1
                    t_level_ok = time[k]
            f_sum[:] = 0.0
            w_sum[:] = 0.0
            n_sum = 0

        if k % out_every == 0:
            o = k // out_every
            _euler_of(C, eul)
            _euler_sigma(C, P, sig)
            for i in range(3):
                o_euler[o, i] = eul[i]
                o_sigma[o, i] = sig[i]
                o_b_g[o, i] = b_g[i]
                o_b_a[o, i] = b_a[i]
            o_level[o] = level_status
            o_mag[o] = mag_status


@numba.njit(cache=True)
def _cf_kernel(time, omega_ib_b, f_ib_b, mag_time, m_b, omega_ie_n, C_b_n0, b_g0, P0, P_b0,
               q_psd, prm, out_every, o_euler, o_sigma, o_sigma_b, o_level, o_mag, o_b_g,
               counts):  # pragma: no cover - compiled
    """Complementary filter AHRS (Groves 2015 eqs. 64-65) over the whole log.

    Per levelling update (interval ``dt``, when the motion is quiet and the levelling roll
    and pitch of eq. 58 agree with the filter's within ``level_disagreement``)::

        roll(+)  = roll(-)  + (dt / tau_level) (roll_L  - roll(-))         eq. 64
        pitch(+) = pitch(-) + (dt / tau_level) (pitch_L - pitch(-))

    and per magnetometer sample (interval ``dt_m``; field test and disagreement test)::

        psi(+) = psi(-) + (dt_m / tau_heading) wrap(psi_M - psi(-))          eq. 65

    with ``psi_M`` of eqs. 62-63 at the filter's roll and pitch.  During manoeuvres the pitch
    alone is pulled toward the along-track levelling ``asin(f_x / g)``.  Each correction
    ``e`` (as a body-frame rotation) also drives the gyro bias, ``b_g -= dt e / tau_bias^2``:
    with ``tau_bias = 2 tau`` the loop is critically damped.

    Error covariance (the sigma): the filter's gains are fixed, so its error obeys the
    linear error model of the Kalman filter (same state, transition and measurement rows)
    with the complementary gains of :func:`_tilt_gain` in place of the Kalman gains; ``P``
    propagates as ``Phi P Phi^T + Q`` and, at each correction the filter makes,
    ``(I - K H) P (I - K H)^T + K R K^T``.  ``P0`` holds the starting attitude error, the
    gyro-bias error, the accelerometer biases (the levelling error the filter keeps) and the
    gyro scale factors and cross-couplings (which it does not estimate either).  ``P_b``
    carries the part of it that comes from the starting gyro-bias error ``P_b0`` alone (no
    system or measurement noise): the model is linear, so ``P - P_b`` is the rest.

    Outputs as :func:`_kf_kernel`, with ``o_sigma_b`` the Euler-angle 1-sigma of ``P_b``.
    """
    n = time.shape[0]
    nm = mag_time.shape[0]
    C = C_b_n0.copy()
    b_g = b_g0.copy()
    P = P0.copy()
    P_b = P_b0.copy()
    P_none = np.zeros((3, 3))
    Phi = np.eye(N_STATES)
    R_step = np.empty((3, 3))
    R1 = np.zeros((1, 1))
    R2 = np.zeros((2, 2))
    Z1 = np.zeros((1, 1))
    Z2 = np.zeros((2, 2))
    H1 = np.zeros((1, N_STATES))
    H1d = np.zeros((1, N_STATES))
    H2 = np.zeros((2, N_STATES))
    K1 = np.zeros((N_STATES, 1))
    K2 = np.zeros((N_STATES, 2))
    z1 = np.zeros(1)
    z2 = np.zeros(2)
    acc_C = np.zeros((3, 3))
    acc_CM = np.zeros((3, 9))
    t_acc = 0.0
    w = np.zeros(3)
    f_sum = np.zeros(3)
    w_sum = np.zeros(3)
    mstate = np.zeros(4)
    eul = np.zeros(3)
    sig = np.zeros(3)
    earth_on = omega_ie_n[0] != 0.0 or omega_ie_n[1] != 0.0 or omega_ie_n[2] != 0.0
    interval = prm[_I_INTERVAL]
    k_level = min(1.0, interval / prm[_I_TAU_LEVEL])
    k_bias = 1.0 / prm[_I_TAU_BIAS] ** 2
    n_sum = 0
    t_level = time[0] + interval
    j = 0
    while j < nm and mag_time[j] < time[0]:
        j += 1
    t_level_ok = time[0]
    t_mag_ok = time[0]
    t_mag_prev = time[0]
    holdoff_until = -1e300
    level_status = 0
    mag_status = 0
    for k in range(n):
        for i in range(3):
            w[i] = omega_ib_b[k, i] - b_g[i]
        if earth_on:
            for i in range(3):
                w[i] -= C[0, i] * omega_ie_n[0] + C[1, i] * omega_ie_n[1] + C[2, i] * omega_ie_n[2]
        if k > 0:
            dt = time[k] - time[k - 1]
            _accumulate_transition(C, w, dt, acc_C, acc_CM)
            t_acc += dt
            _rodrigues(w[0] * dt, w[1] * dt, w[2] * dt, R_step)          # eq. 36
            C = _mm(C, R_step)
            if k % 64 == 0:
                _orthonormalise(C)
        for i in range(3):
            f_sum[i] += f_ib_b[k, i]
            w_sum[i] += w[i]
        n_sum += 1

        do_mag = j < nm and mag_time[j] <= time[k]
        do_level = time[k] >= t_level - 1e-9
        if (do_mag or do_level) and t_acc > 0.0:
            _transition(Phi, acc_C, acc_CM, t_acc, omega_ie_n, earth_on)
            P = _propagate(P, Phi, q_psd, P0, t_acc)
            P_b = _mmt(_mm(Phi, P_b), Phi)
            acc_C[:, :] = 0.0
            acc_CM[:, :] = 0.0
            t_acc = 0.0

        while j < nm and mag_time[j] <= time[k]:
            m = m_b[j]
            ok = _mag_field_test(C, m, prm, mstate, P_none)  # the fixed tolerance
            dt_m = mag_time[j] - t_mag_prev
            t_mag_prev = mag_time[j]
            j += 1
            if not ok:
                mag_status = MAG_FIELD
                counts[_C_MAG + MAG_FIELD - 1] += 1
                continue
            # eqs. 62-63: psi_M - psi = D - atan2(m_E, m_N) with m_n = C_b_n m_b
            e_psi = _wrap(prm[_I_DECL] - math.atan2(mstate[1], mstate[0]))
            reacq = time[k] - t_mag_ok > prm[_I_REACQUIRE]
            if abs(e_psi) > prm[_I_MAG_GATE] and not reacq:
                mag_status = MAG_REJECTED
                counts[_C_MAG + MAG_REJECTED - 1] += 1
                continue
            if abs(e_psi) > prm[_I_MAG_GATE]:
                counts[_C_MAG_REACQ] += 1
            k_h = min(1.0, max(dt_m, 0.0) / prm[_I_TAU_HEADING])
            # error model: the innovation's row (the tilt leaks in through tan I), the gain
            # of a heading-only correction
            _mag_model(mstate, prm[_I_DECL], prm[_I_I_REF], z1, H1)
            H1d[:, :] = 0.0
            H1d[0, _PSI + 2] = -1.0
            _tilt_gain(C, H1d, k_h, k_bias * max(dt_m, 0.0), K1)
            R1[0, 0] = prm[_I_MAG_SIGMA] ** 2
            P = _joseph_gain(P, H1, R1, K1)
            P_b = _joseph_gain(P_b, H1, Z1, K1)
            dpsi = k_h * e_psi                                               # eq. 65
            _rodrigues(0.0, 0.0, dpsi, R_step)       # a turn of n about down: yaw only
            C = _mm(R_step, C)
            # bias: the heading correction as a body-frame rotation, C_n_b e_D dpsi
            for i in range(3):
                b_g[i] -= k_bias * dt_m * e_psi * C[2, i]
            mag_status = MAG_USED
            counts[_C_MAG + MAG_USED - 1] += 1
            t_mag_ok = time[k]
            F = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
            _learn_field(prm, F, mstate[3], dt_m)

        if do_level:
            t_level += interval
            fn = 0.0
            wn = 0.0
            for i in range(3):
                f_sum[i] /= n_sum
                w_sum[i] /= n_sum
                fn += f_sum[i] * f_sum[i]
                wn += w_sum[i] * w_sum[i]
            fn = math.sqrt(fn)
            wn = math.sqrt(wn)
            quiet = _quiet(fn, wn, prm[_I_G_REF], prm[_I_ACCEL_THR], prm[_I_RATE_THR])
            if not quiet:
                holdoff_until = time[k] + prm[_I_HOLDOFF]
            _euler_of(C, eul)
            e_roll = 0.0
            e_pitch = 0.0
            use = False
            if not quiet or time[k] < holdoff_until:
                level_status = LEVEL_GATED
                counts[_C_LEVEL + LEVEL_GATED - 1] += 1
                if prm[_I_TRACK] > 0.0:
                    # along-track levelling: pitch from the nose-axis specific force
                    sp = min(1.0, max(-1.0, f_sum[0] / prm[_I_G_REF]))
                    e_pitch = _wrap(math.asin(sp) - eul[1])
                    if abs(e_pitch) <= prm[_I_LEVEL_GATE]:
                        use = True
                        counts[_C_TRACK] += 1
                        _track_model(C, f_sum, prm[_I_G_REF], z1, H1)
                        _tilt_gain(C, H1, k_level, k_bias * interval, K1)
                        R1[0, 0] = prm[_I_LEVEL_SIGMA] ** 2
                        P = _joseph_gain(P, H1, R1, K1)
                        P_b = _joseph_gain(P_b, H1, Z1, K1)
                    else:
                        e_pitch = 0.0
                        counts[_C_TRACK + 1] += 1
            else:
                # levelling, eq. 58
                pitch_l = math.atan2(f_sum[0], math.hypot(f_sum[1], f_sum[2]))
                roll_l = math.atan2(-f_sum[1], -f_sum[2])
                e_roll = _wrap(roll_l - eul[0])
                e_pitch = _wrap(pitch_l - eul[1])
                reacq = time[k] - t_level_ok > prm[_I_REACQUIRE]
                if max(abs(e_roll), abs(e_pitch)) > prm[_I_LEVEL_GATE] and not reacq:
                    level_status = LEVEL_REJECTED
                    counts[_C_LEVEL + LEVEL_REJECTED - 1] += 1
                    e_roll = 0.0
                    e_pitch = 0.0
                else:
                    if max(abs(e_roll), abs(e_pitch)) > prm[_I_LEVEL_GATE]:
                        counts[_C_LEVEL_REACQ] += 1
                    use = True
                    level_status = LEVEL_USED
                    counts[_C_LEVEL + LEVEL_USED - 1] += 1
                    t_level_ok = time[k]
                    _level_model(C, f_sum, z2, H2)
                    _tilt_gain(C, H2, k_level, k_bias * interval, K2)
                    infl = 1.0 + ((fn - prm[_I_G_REF]) / prm[_I_ACCEL_THR]) ** 2 \
                        + (wn / prm[_I_RATE_THR]) ** 2
                    R2[0, 0] = prm[_I_LEVEL_SIGMA] ** 2 * infl
                    R2[1, 1] = R2[0, 0]
                    P = _joseph_gain(P, H2, R2, K2)
                    P_b = _joseph_gain(P_b, H2, Z2, K2)
            if use:
                _dcm_of(eul[0] + k_level * e_roll, eul[1] + k_level * e_pitch, eul[2], C)  # eq. 64
                # bias: the Euler-angle correction as a body-frame rotation
                sr, cr = math.sin(eul[0]), math.cos(eul[0])
                b_g[0] -= k_bias * interval * e_roll
                b_g[1] -= k_bias * interval * cr * e_pitch
                b_g[2] += k_bias * interval * sr * e_pitch
            f_sum[:] = 0.0
            w_sum[:] = 0.0
            n_sum = 0

        if k % out_every == 0:
            o = k // out_every
            _euler_of(C, eul)
            for i in range(3):
                o_euler[o, i] = eul[i]
                o_b_g[o, i] = b_g[i]
            _euler_sigma(C, P, sig)
            for i in range(3):
                o_sigma[o, i] = sig[i]
            _euler_sigma(C, P_b, sig)
            for i in range(3):
                o_sigma_b[o, i] = sig[i]
            o_level[o] = level_status
            o_mag[o] = mag_status


# ============================================================================================
# measurement models and gates, callable from Python (the kernels use the same code)


def level_direction_residual(C_b_n: np.ndarray, f_ib_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Levelling innovation and measurement matrix (see :func:`_level_model`).

    Parameters
    ----------
    C_b_n : (3, 3) array_like
        Predicted attitude.
    f_ib_b : (3,) array_like
        Mean specific force (accelerometer biases removed) [m/s^2], body frame.

    Returns
    -------
    z : (2,) ndarray
        Measured minus predicted direction of the specific force, two components across it.
    H : (2, 18) ndarray
        Rows for the error state (attitude error in n, residual gyro and accelerometer
        biases, gyro scale factors and cross-couplings).
    """
    z = np.zeros(2)
    H = np.zeros((2, N_STATES))
    _level_model(np.ascontiguousarray(C_b_n, dtype=float), np.asarray(f_ib_b, dtype=float).copy(),
                 z, H)
    return z, H


def along_track_residual(C_b_n: np.ndarray, f_ib_b: np.ndarray, g: float) -> tuple[float, np.ndarray]:
    """Along-track levelling innovation ``f_x / g + C_b_n[2, 0]`` and its row of H
    (see :func:`_track_model`).

    Parameters
    ----------
    C_b_n : (3, 3) predicted attitude
    f_ib_b : (3,) mean specific force (accelerometer biases removed) [m/s^2]
    g : float, gravity magnitude [m/s^2]
    """
    z = np.zeros(1)
    H = np.zeros((1, N_STATES))
    _track_model(np.ascontiguousarray(C_b_n, dtype=float), np.asarray(f_ib_b, dtype=float).copy(),
                 float(g), z, H)
    return float(z[0]), H[0]


def mag_heading_jacobian(C_b_n: np.ndarray, m_b: np.ndarray, declination: float,
                         inclination: float) -> tuple[float, np.ndarray]:
    """Magnetic heading innovation ``psi_mb + D - psi`` (eqs. 62-63) and its row of H.

    Parameters
    ----------
    C_b_n : (3, 3) array_like
        Predicted attitude.
    m_b : (3,) array_like
        Calibrated flux density, body frame (any unit).
    declination, inclination : float
        D and I of the Earth's field [rad].

    Returns
    -------
    z : float
        [rad], wrapped to [-pi, pi).
    H : (18,) ndarray
    """
    m_n = np.asarray(C_b_n, dtype=float) @ np.asarray(m_b, dtype=float)
    z = np.zeros(1)
    H = np.zeros((1, N_STATES))
    _mag_model(m_n, float(declination), float(inclination), z, H)
    return float(z[0]), H[0]


def level_gate(f_ib_b_mean: np.ndarray, omega_nb_b_mean: np.ndarray, g_ref: float,
               accel_threshold: float, rate_threshold: float) -> bool:
    """Is the motion quiet enough for levelling?  ``| |f| - g | <= a_max`` and
    ``|omega| <= omega_max`` (the manoeuvre gate of the module docstring).

    Parameters
    ----------
    f_ib_b_mean : (3,) mean specific force over the update interval [m/s^2]
    omega_nb_b_mean : (3,) mean bias-corrected angular rate [rad/s]
    g_ref : float
        Reference gravity magnitude [m/s^2].
    accel_threshold : float [m/s^2]
    rate_threshold : float [rad/s]
    """
    return bool(_quiet(float(np.linalg.norm(f_ib_b_mean)), float(np.linalg.norm(omega_nb_b_mean)),
                       float(g_ref), float(accel_threshold), float(rate_threshold)))


def field_gate(C_b_n: np.ndarray, m_b: np.ndarray, intensity: float, inclination: float,
               intensity_tolerance: float, dip_tolerance: float) -> bool:
    """Does a calibrated magnetometer sample look like the reference field?

    Its magnitude within ``intensity_tolerance`` (relative) of ``intensity`` and its dip,
    ``atan2(m_D, |m_NE|)`` of ``m_n = C_b_n m_b``, within ``dip_tolerance`` of the reference
    inclination.
    """
    prm = np.zeros(_N_PARAMS)
    prm[_I_F_REF] = intensity
    prm[_I_I_REF] = inclination
    prm[_I_F_TOL] = intensity_tolerance
    prm[_I_DIP_TOL] = dip_tolerance
    return bool(_mag_field_test(np.ascontiguousarray(C_b_n, dtype=float),
                                np.asarray(m_b, dtype=float).copy(), prm, np.zeros(4),
                                np.zeros((3, 3))))


# ============================================================================================
# initialisation and the wrapper


@dataclass
class InitialAttitude:
    """Attitude from the initial window: levelling (eq. 58) and magnetic heading (eqs. 62-63)."""

    roll: float
    pitch: float
    yaw: float
    g_ref: float
    intensity: float | None
    inclination: float | None
    quiet: bool
    mag_samples: int


def initial_attitude(time: np.ndarray, f_ib_b: np.ndarray, omega_ib_b: np.ndarray,
                     mag_time: np.ndarray | None, m_b: np.ndarray | None, window: float,
                     declination: float, rate_threshold: float) -> InitialAttitude:
    """Level over the first ``window`` seconds and head with the magnetometer samples in it.

    Parameters
    ----------
    time : (n,) IMU times [s]; f_ib_b, omega_ib_b : (n, 3) [m/s^2], [rad/s]
    mag_time : (m,) or None; m_b : (m, 3) calibrated flux density [T] or None
    window : float [s]
    declination : float [rad]
    rate_threshold : float
        The window counts as quiet when its mean angular rate is below this [rad/s] (then its
        mean |f| is a usable gravity reference).

    Returns
    -------
    InitialAttitude
        yaw 0 when there is no magnetometer sample in the window; the measured field
        magnitude [T] and dip [rad] (None without magnetometer).
    """
    sel = time <= time[0] + window
    f_mean = f_ib_b[sel].mean(axis=0)
    roll, pitch = level(f_mean)                                             # eq. 58
    quiet = bool(np.linalg.norm(omega_ib_b[sel].mean(axis=0)) <= rate_threshold
                 or np.linalg.norm(np.std(omega_ib_b[sel], axis=0)) <= rate_threshold)
    g_ref = float(np.mean(np.linalg.norm(f_ib_b[sel], axis=1)))
    yaw, F, dip, n_mag = 0.0, None, None, 0
    if mag_time is not None and m_b is not None and len(mag_time):
        msel = mag_time <= mag_time[0] + window
        msel &= mag_time <= time[0] + window + 1.0
        n_mag = int(msel.sum())
        if n_mag:
            m_mean = m_b[msel].mean(axis=0)
            yaw = magnetic_heading(m_mean, roll, pitch, declination)           # eqs. 62-63
            m_n = euler_to_dcm(np.array([roll, pitch, yaw])) @ m_mean
            F = float(np.linalg.norm(m_mean))
            dip = float(np.arctan2(m_n[2], np.hypot(m_n[0], m_n[1])))
    return InitialAttitude(roll=roll, pitch=pitch, yaw=yaw, g_ref=g_ref, intensity=F,
                           inclination=dip, quiet=quiet, mag_samples=n_mag)


def initial_attitude_gait(time: np.ndarray, f_ib_b: np.ndarray, omega_ib_b: np.ndarray,
                          mag_time: np.ndarray | None, m_b: np.ndarray | None,
                          window: tuple[float, float], declination: float) -> InitialAttitude:
    """The attitude at the first sample of a log that starts walking: levelled (eq. 58) with
    the mean specific force over a gait-cycle window and headed (eqs. 62-63) with the mean
    magnetometer sample over it, both resolved in the body frame of the first sample with
    the gyros (eq. 36; bias and Earth rate neglected over these few seconds).

    Over whole gait cycles the walker's acceleration averages out (the gait-cycle levelling
    of the module docstring), where the mean over the first second of a swinging hand or a
    pocket is tilted by the limb's motion by tens of degrees.

    Parameters
    ----------
    time, f_ib_b, omega_ib_b, mag_time, m_b, declination : as :func:`initial_attitude`
    window : (float, float)
        The gait-cycle window [s], starting within the first seconds of the log.

    Returns
    -------
    InitialAttitude
        ``quiet`` False, ``g_ref`` the window's mean |f| in the first body frame.
    """
    t = np.asarray(time, dtype=float)
    k1 = int(np.searchsorted(t, window[1], side="right"))
    C = np.eye(3)
    C_all = np.empty((k1, 3, 3))
    C_all[0] = C
    R = np.empty((3, 3))
    for k in range(1, k1):
        dt = t[k] - t[k - 1]
        w = omega_ib_b[k]
        _rodrigues(w[0] * dt, w[1] * dt, w[2] * dt, R)
        C = C @ R
        C_all[k] = C
    sel = (t[:k1] >= window[0])
    f0 = np.einsum("kij,kj->i", C_all[sel], f_ib_b[:k1][sel]) / max(int(sel.sum()), 1)
    roll, pitch = level(f0)                                                 # eq. 58
    yaw, F, dip, n_mag = 0.0, None, None, 0
    if mag_time is not None and m_b is not None and len(mag_time):
        msel = (mag_time >= window[0]) & (mag_time <= window[1])
        n_mag = int(msel.sum())
        if n_mag:
            k = np.clip(np.searchsorted(t[:k1], mag_time[msel]), 0, k1 - 1)
            m_mean = np.einsum("kij,kj->i", C_all[k], m_b[msel]) / n_mag
            yaw = magnetic_heading(m_mean, roll, pitch, declination)           # eqs. 62-63
            m_n = euler_to_dcm(np.array([roll, pitch, yaw])) @ m_mean
            F = float(np.linalg.norm(m_n))
            dip = float(np.arctan2(m_n[2], np.hypot(m_n[0], m_n[1])))
    return InitialAttitude(roll=roll, pitch=pitch, yaw=yaw, g_ref=float(np.linalg.norm(f0)),
                           intensity=F, inclination=dip, quiet=False, mag_samples=n_mag)


#: A log whose first gait-cycle window starts within this of its first sample starts
#: walking: its attitude comes from that window (:func:`initial_attitude_gait`) [s].
GAIT_START_S = 3.0


@dataclass(frozen=True)
class GyroBiasStart:
    """Where the filters' gyro-bias estimate starts (:func:`gyro_bias_start`).

    Attributes
    ----------
    b_g : (3,) ndarray
        Starting estimate [rad/s], body frame (zeros when no still window was verified).
    sigma : float
        Its 1-sigma per axis [rad/s]: the grade's ``gyro_bias_sd``, or what is left after
        averaging over the still window.
    verified : bool
        True when ``b_g`` is the mean rate of a verified still window.
    window : (float, float) or None
        First and last time of the still window [s].
    mean_rate : (3,) ndarray or None
        Mean angular rate over the window [rad/s].
    reason : str
        One sentence for the record: what was measured, or why it was not used.
    later : bool
        The window is not at the start of the log (:func:`gyro_bias_later`): the filter
        was run again from the first sample with its bias.
    """

    b_g: np.ndarray
    sigma: float
    verified: bool
    window: tuple[float, float] | None
    mean_rate: np.ndarray | None
    reason: str
    later: bool = False

    def to_dict(self) -> dict:
        """JSON-ready record (deg/h at this edge)."""
        per_h = math.degrees(1.0) * 3600.0
        return {"verified": self.verified,
                "gyro_bias_deg_per_h": (self.b_g * per_h).tolist(),
                "sigma_deg_per_h": self.sigma * per_h,
                "window_s": None if self.window is None else list(self.window),
                "mean_rate_deg_per_h": None if self.mean_rate is None
                else (self.mean_rate * per_h).tolist(),
                "later_in_the_log": self.later,
                "reason": self.reason}


def gyro_bias_start(time: np.ndarray, omega_ib_b: np.ndarray, still: np.ndarray | None,
                    settings: AhrsSettings, *, expected_rate_b: np.ndarray | None = None,
                    earth_rate_sigma: float = 0.0) -> GyroBiasStart:
    """The gyro bias the filters start from: the mean rate of a verified still window.

    At rest the gyros measure their bias plus the Earth rate (Groves 2015 eq. 61's
    ``omega_ib_b = C_n_b omega_ie_n`` plus the bias of eq. 3), so the mean rate of a window at
    rest, less the Earth rate, is the bias to within the noise averaged over it,
    ``sqrt(S_g / T)``.  A window that turns slowly and steadily (a vehicle already in a
    turn, a turntable) has quiet gyros too, and its mean rate would be taken for a bias of
    thousands of deg/h.  So the window must

    1. start at the first sample and be flagged at rest by the stationary test ``still``
       (both the accelerometers and the gyros quiet: the caller's detector, e.g.
       :func:`insproc.estimation.detectors.stationary_mask`);
    2. last at least ``settings.bias_start_window`` and long enough for the mean's noise to
       be below half of the grade's ``gyro_bias_sd`` (else it says little more than the grade);
    3. give a mean rate within ``settings.bias_start_sigmas`` 1-sigma of the grade's bias on
       every axis: ``|mean - expected| <= k sqrt(sd^2 + S_g / T) + earth_rate_sigma``.

    Otherwise the estimate starts at zero with the grade's sigma ``gyro_bias_sd``.

    Parameters
    ----------
    time : (n,) IMU sample times [s]
    omega_ib_b : (n, 3) angular rate [rad/s], body frame
    still : (n,) bool or None
        Per-sample rest flags; None: no window is verified.
    settings : AhrsSettings
        ``gyro_bias_sd``, ``gyro_noise_psd``, ``gyro_bias_psd``, ``bias_start_window``,
        ``bias_start_sigmas``, ``init_gyro_bias``.
    expected_rate_b : (3,) optional
        The Earth rate the gyros see at rest, resolved in the body frame,
        ``C_n_b omega_ie_n`` [rad/s]; None or zeros when the filter neglects it (the bias
        estimate then carries it).
    earth_rate_sigma : float
        Uncertainty of ``expected_rate_b`` per axis [rad/s]: the Earth rate's magnitude
        when it is neglected, or when the heading that resolves it is unknown.

    Returns
    -------
    GyroBiasStart
    """
    sd = settings.gyro_bias_sd
    zero = GyroBiasStart(np.zeros(3), sd, False, None, None, "")
    per_h = math.degrees(1.0) * 3600.0
    grade = f"gyro biases start at zero with the grade's 1-sigma of {sd * per_h:.4g} deg/h"
    if not settings.init_gyro_bias:
        return replace(zero, reason=f"ahrs.init_gyro_bias is off: {grade}")
    if still is None:
        return replace(zero, reason=f"no stationary test was given: {grade}")
    t = np.asarray(time, dtype=float)
    still = np.asarray(still, dtype=bool)
    if still.shape != t.shape:
        raise ValueError(f"still must have the shape of time {t.shape}, got {still.shape}")
    if not still[0]:
        return replace(zero, reason="the log does not start at rest (the stationary test fails "
                                    f"at its first sample): {grade}")
    k = int(np.argmin(still)) if not still.all() else still.size
    found = _window_bias(t, omega_ib_b, 0, k, settings, expected_rate_b, earth_rate_sigma)
    if isinstance(found, GyroBiasStart):
        return found
    window, mean, why = found
    return replace(zero, window=window, mean_rate=mean,
                   reason=f"the log starts with {why}: {grade}" if mean is None
                   else f"{why}; {grade}")


def _window_bias(t: np.ndarray, omega_ib_b: np.ndarray, k0: int, k1: int,
                 settings: AhrsSettings, expected_rate_b: np.ndarray | None,
                 earth_rate_sigma: float):
    """The tests 2 and 3 of :func:`gyro_bias_start` on the still samples ``k0 .. k1 - 1``.

    Returns the verified :class:`GyroBiasStart` (its sigma with the bias random walk from
    the first sample of the log to the window's end), or ``(window, mean_rate, why)`` of a
    window that fails (``mean_rate`` None when it is too short).
    """
    sd = settings.gyro_bias_sd
    per_h = math.degrees(1.0) * 3600.0
    T = float(t[k1 - 1] - t[k0])
    S_g = settings.gyro_noise_psd
    T_noise = S_g / (0.5 * sd) ** 2 if sd > 0 else 0.0
    T_min = max(settings.bias_start_window, T_noise)
    window = (float(t[k0]), float(t[k1 - 1]))
    # the rest the still samples stand for: one sample interval each, and the part of the
    # rest the stationary test's window cuts off at each end next to motion
    dt = float(np.median(np.diff(t[k0:k1]))) if k1 - k0 > 1 else 0.0
    T_rest = T + dt + settings.still_edge * (int(k0 > 0) + int(k1 < t.size))
    if T_rest < settings.bias_start_window or T < T_noise:
        return window, None, f"only {T:.3g} s at rest (at least {T_min:.3g} s needed)"
    mean = np.asarray(omega_ib_b[k0:k1], dtype=float).mean(axis=0)
    expected = np.zeros(3) if expected_rate_b is None else np.asarray(expected_rate_b, float)
    tol = settings.bias_start_sigmas * math.sqrt(sd**2 + S_g / T) + earth_rate_sigma
    off = np.abs(mean - expected)
    if np.any(off > tol):
        return window, mean, (
            f"the mean angular rate at rest {window[0]:.3f} .. {window[1]:.3f} s is "
            f"{float(np.max(off)) * per_h:.4g} deg/h on its worst axis, beyond "
            f"{settings.bias_start_sigmas:g} sigma of the grade's bias ({tol * per_h:.4g} deg/h): "
            f"not taken for a bias (a slow turn?)")
    span = float(t[k1 - 1] - t[0])
    sigma = math.sqrt(S_g / T + settings.gyro_bias_psd * span + earth_rate_sigma**2)
    return GyroBiasStart(mean - expected, sigma, True, window, mean,
                         f"mean angular rate at rest over {window[0]:.3f} .. {window[1]:.3f} s "
                         f"({T:.1f} s)" + (", less the Earth rate" if np.any(expected) else
                                           " (the Earth rate neglected: the bias carries it)"),
                         later=k0 > 0)


def gyro_bias_later(time: np.ndarray, omega_ib_b: np.ndarray, still: np.ndarray,
                    settings: AhrsSettings, *, expected_rate_b: np.ndarray | None = None,
                    earth_rate_sigma: float = 0.0) -> GyroBiasStart | None:
    """The first verified still window anywhere in the log (not at its start), or None.

    The same tests as :func:`gyro_bias_start` on each stretch of samples that the stationary
    test flags at rest, in time order: long enough, and a mean rate plausible for the grade.
    The bias it gives is that of the window's time; its sigma adds the bias random walk
    from the first sample of the log to the window's end, ``S_bgd (t_end - t_0)``, so that
    a filter started with it at the first sample carries the right uncertainty.

    Parameters
    ----------
    time, omega_ib_b, settings : as :func:`gyro_bias_start`
    still : (n,) bool
        Per-sample rest flags of the stationary test.
    expected_rate_b : (n, 3) optional
        The Earth rate the gyros would see at rest at each sample, ``C_n_b omega_ie_n``
        (with the attitude of a first pass) [rad/s]; None: neglected.
    earth_rate_sigma : float
        Uncertainty of it per axis [rad/s].

    Returns
    -------
    GyroBiasStart or None
        With ``later`` True.
    """
    t = np.asarray(time, dtype=float)
    still = np.asarray(still, dtype=bool)
    if still.shape != t.shape:
        raise ValueError(f"still must have the shape of time {t.shape}, got {still.shape}")
    edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(np.int8), [0]])))
    for k0, k1 in zip(edges[::2], edges[1::2]):
        if k0 == 0:
            continue                            # the start window: gyro_bias_start's
        expected = None if expected_rate_b is None else \
            np.asarray(expected_rate_b[k0:k1], dtype=float).mean(axis=0)
        found = _window_bias(t, omega_ib_b, int(k0), int(k1), settings, expected,
                             earth_rate_sigma)
        if isinstance(found, GyroBiasStart):
            return found
    return None


def still_thresholds(settings: AhrsSettings, sample_interval: float) -> tuple[float, float]:
    """Stationary-test thresholds that the IMU's own noise passes at rest [m/s^2], [rad/s].

    The test's statistics at rest (:mod:`insproc.estimation.detectors`) are the spread of the
    specific force, ``sqrt(3 S_a / dt)`` for white noise of PSD ``S_a`` sampled every ``dt``,
    and the RMS angular rate, ``sqrt(3 S_g / dt)`` plus the bias and the Earth rate.  The
    thresholds are twice the noise terms (the windowed estimates scatter by a few per cent),
    plus ``bias_start_sigmas`` times the grade's bias on each gyro axis and the Earth rate:
    a consumer IMU at 100 Hz gets 0.34 m/s^2 and 1.0 deg/s, so that a vehicle turning at
    2.5 deg/s is not at rest.

    Parameters
    ----------
    settings : AhrsSettings
    sample_interval : float
        IMU sample interval [s].
    """
    dt = float(sample_interval)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"sample_interval must be > 0, got {sample_interval!r}")
    accel = 2.0 * math.sqrt(3.0 * settings.accel_noise_psd / dt)
    gyro = (2.0 * math.sqrt(3.0 * settings.gyro_noise_psd / dt)
            + math.sqrt(3.0) * settings.bias_start_sigmas * settings.gyro_bias_sd + OMEGA_IE)
    return accel, gyro


def complementary_sigma(settings: AhrsSettings, g: float, horizontal_intensity: float | None,
                        inclination: float | None, mag_interval: float | None,
                        declination_sigma: float) -> tuple[float, float]:
    """Steady-state 1-sigma of the complementary filter's tilt and heading [rad].

    A first-order loop ``x' = (y - x) / tau`` driven by the gyro errors and pulled to a
    reference ``y`` that is updated every ``dt`` with white error ``sigma_y`` has the
    stationary variance ``sigma_y^2 dt / (2 tau) + S_g tau / 2`` (reference noise low-passed,
    angle random walk high-passed); a systematic reference error passes unchanged.  Tilt:
    ``sigma_y = sqrt(S_a / dt) / g``, systematic ``b_a / g`` (accelerometer bias and the
    cross-coupling of gravity).  Heading: ``sigma_y`` = magnetometer noise over the
    horizontal field, systematic the declination error and the tilt error times ``tan I``.
    The integral (bias) loop removes a constant gyro bias and is not modelled.

    Parameters
    ----------
    settings : AhrsSettings
    g : float
        Gravity magnitude [m/s^2].
    horizontal_intensity : float or None
        H [T]; None: no magnetometer (heading sigma inf).
    inclination : float or None
        I [rad].
    mag_interval : float or None
        Interval of the magnetometer samples [s].
    declination_sigma : float
        [rad].
    """
    S_g = settings.gyro_noise_psd
    dt = settings.update_interval
    tau = settings.tau_level
    ref = settings.accel_noise_psd / dt / g**2
    tilt = math.sqrt(ref * dt / (2 * tau) + S_g * tau / 2 + (settings.accel_bias_sd / g) ** 2)
    if horizontal_intensity is None or inclination is None or mag_interval is None:
        return tilt, math.inf
    tau_h = settings.tau_heading
    ref_h = settings.mag_sigma**2
    heading = math.sqrt(ref_h * mag_interval / (2 * tau_h) + S_g * tau_h / 2 + declination_sigma**2
                        + (tilt * math.tan(abs(inclination))) ** 2)
    return tilt, heading


@dataclass
class AhrsResult:
    """Attitude at the output epochs.

    Attributes
    ----------
    time : (k,) [s]
    euler : (k, 3) roll, pitch, yaw [rad]
    sigma_euler : (k, 3) their 1-sigma [rad] (the filter's, or the steady-state model's)
    level_used, mag_used : (k,) bool
        The last levelling / magnetometer update before the epoch was used.
    level_status, mag_status : (k,) int8
        0 none yet, 1 used, 2 gated (manoeuvre / field test), 3 rejected (innovation or
        disagreement test).
    b_g : (k, 3) gyro bias estimate [rad/s]
    b_a : (k, 3) accelerometer bias estimate [m/s^2] (zeros when not estimated)
    sigma_start_bias : (k, 3) or None
        Complementary filter: the part of ``sigma_euler`` that comes from the error of the
        starting gyro bias (its 1-sigma ``info["gyro_bias_start"]``) [rad]; None for the
        Kalman filter.
    info : dict
        JSON-ready record: method, initial alignment, reference field, counts.
    """

    time: np.ndarray
    euler: np.ndarray
    sigma_euler: np.ndarray
    level_used: np.ndarray
    mag_used: np.ndarray
    level_status: np.ndarray
    mag_status: np.ndarray
    b_g: np.ndarray
    b_a: np.ndarray
    info: dict = field(default_factory=dict)
    sigma_start_bias: np.ndarray | None = None

    @property
    def C_b_n(self) -> np.ndarray:
        return euler_to_dcm(self.euler)


def _initial_covariance(settings: AhrsSettings, C0: np.ndarray, f0: np.ndarray,
                        yaw_sigma: float, gyro_bias_sigma: float,
                        motion_tilt_sigma: float = 0.0, accel_z: bool = False) -> np.ndarray:
    """P0 of the Kalman filter.

    The initial attitude is levelled, so its tilt error is the accelerometer bias's
    (``H_psi delta psi = -H_a b_a``): the two are correlated from the start.  Only the x and
    y components of ``b_a`` are estimated: along the body's (near vertical) z axis a bias
    changes |f|, hardly its direction.  With ``accel_z`` (a walk with gait-cycle windows: a
    hand-held device is carried at any angle, a pocket's z axis lies near horizontal) the z
    component is estimated too.  A window that is not verified at rest may also hold
    an acceleration (a turn's centripetal one): ``motion_tilt_sigma`` [rad] is added to the
    tilt uncorrelated with ``b_a``, so that the filter does not read that levelling error as
    an accelerometer bias.
    """
    P = np.zeros((N_STATES, N_STATES))
    _, H = level_direction_residual(C0, f0)
    H_psi = H[:, _PSI:_PSI + 3]
    H_a = H[:, _BA:_BA + 3]
    A = -np.linalg.pinv(H_psi) @ H_a                      # delta psi = A b_a, tilt part
    P_a = settings.accel_bias_sd**2 * np.diag([1.0, 1.0, 1.0 if accel_z else 0.0])
    P[_PSI:_PSI + 3, _PSI:_PSI + 3] = A @ P_a @ A.T
    if settings.estimate_accel_bias:
        P[_BA:_BA + 3, _BA:_BA + 3] = P_a
        P[_PSI:_PSI + 3, _BA:_BA + 3] = A @ P_a
        P[_BA:_BA + 3, _PSI:_PSI + 3] = (A @ P_a).T
    P[2, 2] += yaw_sigma**2
    P[0, 0] += motion_tilt_sigma**2
    P[1, 1] += motion_tilt_sigma**2
    # a floor so that the tilt is never taken as exact (noise of the initial average)
    P[0, 0] += (1e-3) ** 2
    P[1, 1] += (1e-3) ** 2
    P[_BG:_BG + 3, _BG:_BG + 3] = gyro_bias_sigma**2 * np.eye(3)
    if settings.estimate_gyro_errors:
        v = np.full(9, settings.gyro_misalignment_sd**2)
        v[[0, 4, 8]] = settings.gyro_scale_sd**2
        P[_MG:_MG + 9, _MG:_MG + 9] = np.diag(v)
    return P


def _window_field(time: np.ndarray, f_ib_b: np.ndarray, mag_time: np.ndarray, m_b: np.ndarray,
                  window: tuple[float, float]) -> tuple[float, float] | None:
    """Intensity [T] and inclination [rad] of the field over a still window: the mean
    magnetometer sample levelled with the window's own levelling (eq. 58), its magnitude
    and dip (the heading is not needed); None without samples in the window."""
    sel = (mag_time >= window[0]) & (mag_time <= window[1])
    if not sel.any():
        return None
    f_mean = f_ib_b[(time >= window[0]) & (time <= window[1])].mean(axis=0)
    roll, pitch = level(f_mean)
    m_n = euler_to_dcm(np.array([roll, pitch, 0.0])) @ m_b[sel].mean(axis=0)
    return float(np.linalg.norm(m_n)), float(np.arctan2(m_n[2], np.hypot(m_n[0], m_n[1])))


def run_ahrs(imu: ImuData, mag: MagData | None, settings: AhrsSettings = AhrsSettings(), *,
             field_ref: FieldReference = FieldReference(), hard_iron: np.ndarray | None = None,
             soft_iron: np.ndarray | None = None, L_b: float | None = None,
             g_ref: float | None = None, init_euler: np.ndarray | None = None,
             declination_sigma: float = math.radians(0.5), output_every: int = 1,
             still: np.ndarray | None = None,
             gait_windows: np.ndarray | None = None) -> AhrsResult:
    """Attitude and heading of a log from its IMU and (optionally) magnetometer samples.

    Parameters
    ----------
    imu : ImuData
        Rates or increments, body FRD.
    mag : MagData or None
        Magnetometer samples [T], body FRD; None: the heading is carried by the gyros only
        (from ``init_euler`` or 0).
    settings : AhrsSettings
    field_ref : FieldReference
        Declination, and the reference intensity and inclination (None: learned).
    hard_iron, soft_iron : optional
        Magnetometer calibration (see :func:`insproc.nav.alignment.apply_mag_calibration`).
    L_b : float, optional
        Latitude [rad]: the Earth rate is then removed from the gyro output; None: neglected.
    g_ref : float, optional
        Reference gravity magnitude [m/s^2] for the manoeuvre gate; None: the mean |f| of the
        initial window when it is quiet, else standard gravity.
    init_euler : (3,) optional
        Initial roll, pitch, yaw [rad]; None: from the initial window.
    declination_sigma : float
        1-sigma of the declination [rad] (complementary filter's heading sigma).
    output_every : int
        Output every k-th IMU sample.
    still : (n,) bool, optional
        Per-IMU-sample rest flags of a stationary test (both the accelerometers and the gyros
        quiet).  The gyro biases start from the mean rate of the still window at the start
        of the log when it passes :func:`gyro_bias_start`; None: from zero with the grade's
        sigma.
    gait_windows : (w, 2) array_like, optional
        Start and end times [s] of windows over whole gait cycles (from step event to step
        event of one walking bout: :func:`insproc.nav.pdr.gait_windows`), in time order; the
        Kalman filter levels with their mean specific force (the gait-cycle levelling of
        the module docstring).  None: none.

    Returns
    -------
    AhrsResult
        ``info["gyro_bias_start"]`` records where the gyro biases started and why.
    """
    from insproc import earth

    f_b, w_b = imu.as_rates()
    f_b = np.ascontiguousarray(f_b, dtype=float)
    w_b = np.ascontiguousarray(w_b, dtype=float)
    t = np.ascontiguousarray(imu.time, dtype=float)
    if len(t) < 2:
        raise ValueError("the AHRS needs at least two IMU samples")
    if mag is not None and len(mag):
        m_b = np.ascontiguousarray(apply_mag_calibration(mag.m_b, hard_iron, soft_iron))
        m_t = np.ascontiguousarray(mag.time, dtype=float)
    else:
        m_b = np.zeros((0, 3))
        m_t = np.zeros(0)
    init = initial_attitude(t, f_b, w_b, m_t if len(m_t) else None, m_b if len(m_t) else None,
                            settings.init_window, field_ref.declination,
                            max(settings.level_rate_threshold, math.radians(2.0)))
    gw = np.zeros((0, 2)) if gait_windows is None else np.asarray(gait_windows, dtype=float)
    gw = gw.reshape(-1, 2)
    if gw.shape[0] > 1 and np.any(gw[1:, 0] < gw[:-1, 1] - 1e-9):
        raise ValueError("gait_windows must be in time order and not overlap")
    gait_start = (init_euler is None and gw.shape[0] > 0 and gw[0, 0] <= t[0] + GAIT_START_S
                  and (still is None or not bool(np.asarray(still)[0])))
    f0 = f_b[t <= t[0] + settings.init_window].mean(axis=0)
    if gait_start:
        # a log that starts walking: the first gait cycle levels and heads it
        init = initial_attitude_gait(t, f_b, w_b, m_t if len(m_t) else None,
                                     m_b if len(m_t) else None, (float(gw[0, 0]), float(gw[0, 1])),
                                     field_ref.declination)
        f0 = -init.g_ref * euler_to_dcm(np.array([init.roll, init.pitch, 0.0]))[2]
    euler0 = np.array([init.roll, init.pitch, init.yaw]) if init_euler is None \
        else np.asarray(init_euler, dtype=float)
    C0 = euler_to_dcm(euler0)
    if g_ref is None:
        if L_b is not None:
            g_model = float(np.linalg.norm(earth.gravity_ned(L_b, 0.0)))
        else:
            g_model = G_STANDARD
        g_ref = init.g_ref if init.quiet else g_model
    F_ref = field_ref.intensity if field_ref.intensity is not None else init.intensity
    I_ref = field_ref.inclination if field_ref.inclination is not None else init.inclination
    have_mag = len(m_t) > 0 and F_ref is not None and I_ref is not None
    omega_ie_n = earth.earth_rate_ned(L_b) if L_b is not None else np.zeros(3)

    prm = np.zeros(_N_PARAMS)
    prm[_I_INTERVAL] = settings.update_interval
    prm[_I_LEVEL_SIGMA] = settings.level_sigma
    prm[_I_ACCEL_THR] = settings.level_accel_threshold
    prm[_I_RATE_THR] = settings.level_rate_threshold
    prm[_I_HOLDOFF] = settings.level_holdoff
    prm[_I_LEVEL_GATE] = chi2_threshold(settings.level_gate, 2) if settings.method == "kf" \
        else settings.level_disagreement
    prm[_I_MAG_SIGMA] = settings.mag_sigma
    prm[_I_F_TOL] = settings.mag_intensity_tolerance
    prm[_I_DIP_TOL] = settings.mag_dip_tolerance
    prm[_I_MAG_GATE] = chi2_threshold(settings.mag_gate, 1) if settings.method == "kf" \
        else settings.mag_disagreement
    prm[_I_F_REF] = F_ref if have_mag else 1.0
    prm[_I_I_REF] = I_ref if have_mag else 0.0
    prm[_I_DECL] = field_ref.declination
    learned = field_ref.learned
    prm[_I_LEARN_TAU] = settings.field_learning_time if learned else 0.0
    prm[_I_REACQUIRE] = settings.reacquire_after
    prm[_I_G_REF] = g_ref
    prm[_I_TAU_LEVEL] = settings.tau_level
    prm[_I_TAU_HEADING] = settings.tau_heading
    prm[_I_TAU_BIAS] = settings.tau_bias
    prm[_I_MAG_TILT] = 1.0 if settings.mag_tilt_correction else 0.0
    prm[_I_WINDOW] = settings.level_window
    prm[_I_TRACK] = chi2_threshold(settings.level_gate, 1) if settings.along_track else 0.0
    prm[_I_GAIT_SIGMA] = settings.gait_sigma
    prm[_I_GAIT_TURN] = settings.gait_max_turn
    gait_t0 = np.ascontiguousarray(gw[:, 0])
    gait_t1 = np.ascontiguousarray(gw[:, 1])

    every = max(1, int(output_every))
    k_out = np.arange(0, len(t), every)
    n_out = k_out.size
    o_euler = np.zeros((n_out, 3))
    o_sigma = np.zeros((n_out, 3))
    o_level = np.zeros(n_out, dtype=np.int8)
    o_mag = np.zeros(n_out, dtype=np.int8)
    o_b_g = np.zeros((n_out, 3))
    o_b_a = np.zeros((n_out, 3))
    counts = np.zeros(_N_COUNTS, dtype=np.int64)
    if not have_mag:
        m_t, m_b = np.zeros(0), np.zeros((0, 3))
    tilt0 = math.hypot(settings.accel_bias_sd, 0.0) / g_ref
    if have_mag:
        yaw_sigma = math.hypot(settings.mag_sigma, math.tan(abs(I_ref)) * tilt0)
    else:
        yaw_sigma = math.pi if init_euler is None else math.radians(5.0)
    # the Earth rate through the initial attitude: unknown when neglected, and its horizontal
    # part when the heading is (no magnetometer, no initial attitude)
    heading_known = have_mag or init_euler is not None
    start = gyro_bias_start(t, w_b, still, settings,
                            expected_rate_b=C0.T @ omega_ie_n if L_b is not None else None,
                            earth_rate_sigma=0.0 if L_b is not None and heading_known
                            else OMEGA_IE)
    b_g0 = np.ascontiguousarray(start.b_g, dtype=float)
    if settings.method == "complementary":
        prm[_I_TRACK] = 1.0 if settings.along_track else 0.0
    motion_tilt = 0.0
    if gait_start:
        # the gait cycle's velocity change, and the gyro bias over the window
        motion_tilt = math.hypot(settings.gait_sigma,
                                 start.sigma * float(gw[0, 1] - t[0]))
    elif not start.verified and init_euler is None:
        # the levelling noise of an update in the window's motion (the manoeuvre
        # inflation of the module docstring): its acceleration is unknown
        f_n = float(np.linalg.norm(f0))
        w_n = float(np.linalg.norm(w_b[t <= t[0] + settings.init_window].mean(axis=0)))
        motion_tilt = settings.level_sigma * math.sqrt(
            1.0 + ((f_n - g_ref) / settings.level_accel_threshold) ** 2
            + (w_n / settings.level_rate_threshold) ** 2)
    q = np.zeros(N_STATES)
    q[_PSI:_PSI + 3] = settings.gyro_noise_psd
    q[_BG:_BG + 3] = settings.gyro_bias_psd
    q[_BA:_BA + 3] = settings.accel_bias_psd
    sigma_start_bias = None
    if settings.method == "kf":
        P0 = _initial_covariance(settings, C0, f0, yaw_sigma, start.sigma, motion_tilt,
                                 accel_z=gw.shape[0] > 0)
        _kf_kernel(t, w_b, f_b, m_t, m_b, omega_ie_n, C0, b_g0, P0, q, prm, every, o_euler,
                   o_sigma, o_level, o_mag, o_b_g, o_b_a, counts, gait_t0, gait_t1)
        sigma_note = "1-sigma from the Kalman filter's covariance"
    else:
        # the errors the complementary filter keeps are in its error model whatever the
        # Kalman filter's options: the accelerometer biases' levelling error, the gyro scale
        # factors and cross-couplings
        cf_settings = replace(settings, estimate_accel_bias=True, estimate_gyro_errors=True)
        prm0 = prm.copy()

        def complementary_pass(start: GyroBiasStart, field_start=None):
            prm[:] = prm0                        # the learned field starts again
            if field_start is not None:
                prm[_I_F_REF], prm[_I_I_REF] = field_start
            counts[:] = 0
            P0 = _initial_covariance(cf_settings, C0, f0, yaw_sigma, start.sigma, motion_tilt)
            P_b0 = np.zeros((N_STATES, N_STATES))
            P_b0[_BG:_BG + 3, _BG:_BG + 3] = P0[_BG:_BG + 3, _BG:_BG + 3]
            sb = np.zeros((n_out, 3))
            _cf_kernel(t, w_b, f_b, m_t, m_b, omega_ie_n, C0,
                       np.ascontiguousarray(start.b_g, dtype=float), P0, P_b0, q, prm, every,
                       o_euler, o_sigma, sb, o_level, o_mag, o_b_g, counts)
            return sb

        sigma_start_bias = complementary_pass(start)
        if not start.verified and still is not None and settings.init_gyro_bias:
            # a still window later in the log: its bias, and the filter again from the start
            expected = None
            if L_b is not None:
                C_out = euler_to_dcm(o_euler)
                k_near = np.minimum(np.arange(len(t)) // every, n_out - 1)
                expected = np.einsum("kji,j->ki", C_out, omega_ie_n)[k_near]
            later = gyro_bias_later(t, w_b, still, settings, expected_rate_b=expected,
                                    earth_rate_sigma=0.0 if L_b is not None and heading_known
                                    else OMEGA_IE)
            if later is not None:
                start = replace(later, reason=(
                    f"{later.reason}, later in the log: the filter was run again from the "
                    f"first sample with it (at the start: {start.reason})"))
                field_start = None
                if have_mag and learned:
                    field_start = _window_field(t, f_b, m_t, m_b, start.window)
                sigma_start_bias = complementary_pass(start, field_start)
        if have_mag:
            # the declination's error passes into the heading unchanged (the model has none)
            o_sigma[:, 2] = np.hypot(o_sigma[:, 2], declination_sigma)
        sigma_note = ("1-sigma from the error covariance of the complementary loop: its fixed "
                      "gains applied to the Kalman filter's error model (gyro noise, bias, "
                      "scale factors and cross-couplings; levelling and magnetometer noise; "
                      "the accelerometer biases' levelling error), and the declination's "
                      "sigma; not a filter covariance (the steady-state error model of "
                      "complementary_sigma is its quiet-motion limit)")
    info = {
        "method": settings.method,
        "sigma": sigma_note,
        "initial": {"roll_deg": math.degrees(euler0[0]), "pitch_deg": math.degrees(euler0[1]),
                    "yaw_deg": math.degrees(euler0[2]),
                    "from": "init_euler" if init_euler is not None else
                    f"the first gait cycle ({gw[0, 0]:.2f} .. {gw[0, 1]:.2f} s; the log starts "
                    "walking): levelling (eq. 58) and magnetic heading (eqs. 62-63) of its mean "
                    "in the first body frame" if gait_start else
                    "levelling (eq. 58) and magnetic heading (eqs. 62-63) over the initial window"
                    if have_mag else "levelling (eq. 58), heading 0 (no magnetometer)",
                    "window_quiet": init.quiet},
        "gyro_bias_start": start.to_dict(),
        "g_ref_m_s2": g_ref,
        "earth_rate": "removed (latitude given)" if L_b is not None else "neglected (no position)",
        "field": None if not have_mag else {
            "declination_deg": math.degrees(field_ref.declination),
            "intensity_uT_initial": F_ref * 1e6, "inclination_deg_initial": math.degrees(I_ref),
            "intensity_uT_final": prm[_I_F_REF] * 1e6,
            "inclination_deg_final": math.degrees(prm[_I_I_REF]),
            "reference": "learned" if learned else "given"},
        "levelling_updates": {"used": int(counts[0]), "gated": int(counts[1]),
                              "rejected": int(counts[2]), "reacquired": int(counts[_C_LEVEL_REACQ])},
        "along_track_updates": {"used": int(counts[_C_TRACK]), "rejected": int(counts[_C_TRACK + 1])},
        "gait_updates": {"windows": int(gw.shape[0]), "used": int(counts[_C_GAIT]),
                         "turning": int(counts[_C_GAIT + 1]),
                         "rejected": int(counts[_C_GAIT + 2]),
                         "applied": settings.method == "kf"},
        "mag_updates": {"used": int(counts[3]), "field_test_failed": int(counts[4]),
                        "rejected": int(counts[5]), "reacquired": int(counts[_C_MAG_REACQ])},
        "gyro_bias_final_deg_per_h": (o_b_g[-1] * 180 / math.pi * 3600).tolist(),
        "accel_bias_final_m_s2": o_b_a[-1].tolist(),
    }
    return AhrsResult(time=t[k_out], euler=o_euler, sigma_euler=o_sigma,
                      level_used=o_level == LEVEL_USED, mag_used=o_mag == MAG_USED,
                      level_status=o_level, mag_status=o_mag, b_g=o_b_g, b_a=o_b_a, info=info,
                      sigma_start_bias=sigma_start_bias)
