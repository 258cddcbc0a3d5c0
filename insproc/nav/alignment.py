"""Coarse alignment from a stationary window: levelling and direct gyrocompassing.

Groves (2015) sec. IV.B (book sec. 5.6).  At rest the accelerometers measure the reaction to
gravity and the gyros the Earth's rotation, both resolved in the body frame:

- levelling (eq. 58): ``theta = atan(f_x / sqrt(f_y^2 + f_z^2))``,
  ``phi = atan2(-f_y, -f_z)`` from the mean specific force;
- direct gyrocompassing (eq. 61): ``psi = atan2(sin(phi) w_z - cos(phi) w_y,
  cos(theta) w_x + sin(phi) sin(theta) w_y + cos(phi) sin(theta) w_z)`` from the mean angular
  rate, which points along the Earth's rotation axis.

The heading that gyrocompassing gives is only as good as the gyros: a gyro bias b_g (or the
noise averaged over the window, sqrt(S_g / T)) rotates the measured Earth-rate vector by
about ``b_g / (omega_ie cos L)``.  :func:`predict_gyrocompass_sigma` computes that, so that a
caller can refuse gyrocompassing (tactical and consumer gyros) and say why.

Magnetic heading (eqs. 62-63) is the alternative for such IMUs.  The magnetometer output is
first calibrated (:func:`apply_mag_calibration`, the inverse of the hard/soft-iron model
``m_meas = (I + S) m + b_hi``), then levelled with the roll and pitch of eq. 58; the direction
of its horizontal part is the magnetic heading ``psi_mb`` (eq. 62), and the true heading is
``psi_nb = psi_mb + D`` with the declination D east positive (eq. 63).  Body FRD, NED, and
``m_b = C_n_b m_n``, as in the simulator.  Its error budget
(:func:`predict_mag_heading_sigma`) is the magnetometer noise across the horizontal field,
the tilt error times ``tan(inclination)`` (a levelling error tips the large vertical field into
the horizontal), and the declination error of the field model.  A local anomaly or an
uncalibrated hard iron changes the measured field's magnitude and dip against the model's;
:func:`check_mag_field` tests both.  It cannot see every error: an offset at right angles to
the field and horizontal leaves both nearly unchanged while it turns the heading.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from insproc import earth
from insproc.attitude import dcm_to_euler, euler_to_dcm
from insproc.nav.mechanization import ned_kernel

__all__ = ["level", "gyrocompass", "predict_gyrocompass_sigma", "predict_level_sigma",
           "heading_from_track", "level_in_motion", "carry_heading_back", "body_rotations",
           "circular_mean", "heading_from_courses", "CoarseAlignment",
           "coarse_align",
           "apply_mag_calibration", "levelled_field", "magnetic_heading", "field_intensity_and_dip",
           "check_mag_field", "predict_mag_heading_sigma", "MagHeading", "mag_heading_align"]


def level(f_ib_b_mean: np.ndarray) -> tuple[float, float]:
    """Roll and pitch [rad] from the mean specific force at rest (Groves eq. 58)."""
    f = np.asarray(f_ib_b_mean, dtype=float)
    pitch = float(np.arctan2(f[0], np.hypot(f[1], f[2])))
    roll = float(np.arctan2(-f[1], -f[2]))
    return roll, pitch


def gyrocompass(omega_ib_b_mean: np.ndarray, roll: float, pitch: float) -> float:
    """Heading [rad] from the mean angular rate at rest and the levelled attitude (eq. 61)."""
    w = np.asarray(omega_ib_b_mean, dtype=float)
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    return float(np.arctan2(sr * w[2] - cr * w[1], cp * w[0] + sr * sp * w[1] + cr * sp * w[2]))


def predict_level_sigma(accel_bias_sd: float, accel_noise_psd: float, duration: float,
                        g: float = 9.81) -> float:
    """1-sigma roll/pitch error of levelling [rad]: (accelerometer bias and averaged noise) / g."""
    return float(np.sqrt(accel_bias_sd**2 + accel_noise_psd / duration) / g)


def predict_gyrocompass_sigma(gyro_bias_sd: float, gyro_noise_psd: float, duration: float,
                              L_b: float, tilt_sigma: float = 0.0) -> float:
    """1-sigma heading error of direct gyrocompassing [rad].

    The horizontal Earth rate omega_ie cos L is the signal; a gyro error of
    sqrt(b_g^2 + S_g / T) across it turns the heading by that over the signal, and a tilt
    error delta turns the vertical Earth rate into the horizontal by delta tan L.

    Returns inf at the poles.
    """
    signal = earth.OMEGA_IE * np.cos(L_b)
    if signal <= 0:
        return float("inf")
    gyro = np.sqrt(gyro_bias_sd**2 + gyro_noise_psd / duration) / signal
    return float(np.hypot(gyro, tilt_sigma * np.tan(abs(L_b))))


def heading_from_track(v_eb_n: np.ndarray, min_speed: float = 5.0) -> tuple[float, int] | None:
    """Course over ground [rad] of the first velocity above ``min_speed``, and its index.

    For a land vehicle without sideslip the heading equals the course (in-motion alignment
    from the GNSS track).  None when the speed never reaches ``min_speed``.
    """
    v = np.asarray(v_eb_n, dtype=float)
    speed = np.hypot(v[:, 0], v[:, 1])
    idx = np.flatnonzero(speed >= min_speed)
    if idx.size == 0:
        return None
    k = int(idx[0])
    return float(np.arctan2(v[k, 1], v[k, 0])), k


def level_in_motion(f_ib_b_mean: np.ndarray, a_eb_n_mean: np.ndarray, yaw: float,
                    g: float, pitch_hint: float = 0.0) -> tuple[float, float]:
    """Roll and pitch [rad] while moving: eq. 58 with the vehicle's acceleration removed.

    In motion the accelerometers measure ``f_ib_b = C_n_b (a_eb_n - g_b_n)`` (Coriolis and
    transport terms neglected, below 1 mm/s^2 at road speeds), so with the acceleration
    ``a_eb_n`` from the GNSS velocities and the heading from the GNSS track the two tilt
    angles are those that rotate ``f_n = a_eb_n - g_b_n`` into the measured ``f_ib_b``.  With
    ``C_n_b = C1(roll) C2(pitch) C3(yaw)`` (Groves eq. 2.22) and ``h = C3(yaw) f_n``:
    ``f_x = h_1 cos(pitch) - h_3 sin(pitch)`` gives the pitch (of the two roots, the one
    nearer ``pitch_hint``) and the remaining rotation about x the roll.  With ``a_eb_n = 0``
    it is eq. 58.

    Parameters
    ----------
    f_ib_b_mean : (3,) mean specific force over the window [m/s^2], body FRD
    a_eb_n_mean : (3,) mean acceleration over the same window [m/s^2], NED
    yaw : heading [rad]
    g : gravity magnitude [m/s^2]
    pitch_hint : float
        Picks between the two pitch roots [rad].
    """
    f = np.asarray(f_ib_b_mean, dtype=float)
    f_n = np.asarray(a_eb_n_mean, dtype=float) - np.array([0.0, 0.0, g])
    cy, sy = np.cos(yaw), np.sin(yaw)
    h1, h2, h3 = cy * f_n[0] + sy * f_n[1], -sy * f_n[0] + cy * f_n[1], f_n[2]
    R = np.hypot(h1, h3)
    beta = np.arctan2(h3, h1)
    c = float(np.clip(f[0] / R, -1.0, 1.0))
    roots = (np.arccos(c) - beta, -np.arccos(c) - beta)
    pitch = min(roots, key=lambda th: abs(np.angle(np.exp(1j * (th - pitch_hint)))))
    pitch = float(np.angle(np.exp(1j * pitch)))
    u = h1 * np.sin(pitch) + h3 * np.cos(pitch)
    roll = float(np.arctan2(u * f[1] - h2 * f[2], h2 * f[1] + u * f[2]))
    return roll, pitch


def carry_heading_back(dt: np.ndarray, alpha_ib_b: np.ndarray, upsilon_ib_b: np.ndarray,
                       sample_time: np.ndarray, roll: float, pitch: float, L_b: float,
                       lambda_b: float, h_b: float, omega_ib_b_static: np.ndarray,
                       track_time: np.ndarray, track_course: np.ndarray,
                       iterations: int = 3) -> tuple[float, np.ndarray]:
    """Heading at the start of a record from GNSS track headings later in it.

    A log that starts at rest can be levelled but, with gyros too poor to gyrocompass and no
    magnetometer, not headed; the GNSS track gives the heading only once the vehicle moves.
    The gyros carry that heading back to the start: the attitude is integrated (NED strapdown,
    eqs. 35-44) from the start with the levelled roll and pitch and a trial heading psi_0,
    the gyro biases removed as measured at rest (the mean rate less the Earth rate resolved
    with the trial attitude), and each track course ``chi_j`` at ``t_j`` then says
    ``psi_0 + (chi_j - psi(t_j))``.  The circular mean over the track epochs is the next
    trial; a few iterations settle the Earth-rate part, which depends on psi_0.

    Parameters
    ----------
    dt, alpha_ib_b, upsilon_ib_b : increments of the record from its start (nav.increments)
    sample_time : (n + 1,) times of the samples [s]
    roll, pitch : levelled attitude at the start [rad]
    L_b, lambda_b, h_b : position [rad, rad, m]
    omega_ib_b_static : (m, 3) angular rates over the stationary start [rad/s]
    track_time, track_course : (k,) GNSS epochs inside the record and their course [rad]
    iterations : int

    Returns
    -------
    yaw : float
        Heading at the start [rad].
    residuals : (k,) ndarray
        Course minus carried heading at each track epoch with the final yaw [rad] (their
        spread measures how well the gyros and the track agree).
    """
    track_time = np.asarray(track_time, dtype=float)
    track_course = np.asarray(track_course, dtype=float)
    j = np.clip(np.searchsorted(sample_time, track_time), 1, sample_time.size - 1)
    j -= (track_time - sample_time[j - 1]) < (sample_time[j] - track_time)
    m = int(j.max())
    w_static = np.mean(np.asarray(omega_ib_b_static, dtype=float), axis=0)
    w_ie_n = earth.earth_rate_ned(L_b)
    z3, z33 = np.zeros(3), np.zeros((3, 3))
    yaw = float(np.arctan2(np.mean(np.sin(track_course)), np.mean(np.cos(track_course))))
    res = np.zeros(track_time.size)
    for _ in range(max(1, int(iterations))):
        C0 = euler_to_dcm(np.array([roll, pitch, yaw]))
        b_g = w_static - C0.T @ w_ie_n
        pos, vel, C = np.array([L_b, lambda_b, h_b]), np.zeros(3), C0.copy()
        o_pos, o_vel, o_C = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3, 3))
        ned_kernel(dt[:m], alpha_ib_b[:m], upsilon_ib_b[:m], pos, vel, C, o_pos, o_vel, o_C,
                   True, 0, z3, b_g, z33, z33, z33)
        psi = dcm_to_euler(o_C[j - 1])[:, 2]
        d = np.angle(np.exp(1j * (track_course - psi)))
        shift = float(np.arctan2(np.mean(np.sin(d)), np.mean(np.cos(d))))
        yaw = float(np.angle(np.exp(1j * (yaw + shift))))
        res = np.angle(np.exp(1j * (d - shift)))
    return yaw, res


def body_rotations(alpha_ib_b: np.ndarray) -> np.ndarray:
    """Attitude of the body at each sample relative to the first, from the gyros alone.

    ``D_k = C_{b_k}^{b_0} = prod_i C_{b_i+1}^{b_i}`` with each interval's ``C_b(+)_b(-)`` the
    Rodrigues matrix of its attitude increment (Groves eq. 36): ``D_k v`` resolves a vector
    measured in the body frame at sample k in the body frame at sample 0.  The Earth's and
    the transport rate are neglected (below 0.005 deg/s), as are the gyro biases: over the
    few seconds of an in-motion alignment window a consumer gyro's 200 deg/h turns it by
    about 0.3 deg, which the caller's sigma includes.

    Parameters
    ----------
    alpha_ib_b : (n, 3) array_like
        Attitude increments of the n intervals [rad] (nav.increments).

    Returns
    -------
    (n + 1, 3, 3) ndarray
        ``D_0 = I``.
    """
    from insproc.attitude import orthonormalize, rotvec_to_dcm

    step = rotvec_to_dcm(np.asarray(alpha_ib_b, dtype=float).reshape(-1, 3))
    D = np.empty((step.shape[0] + 1, 3, 3))
    D[0] = np.eye(3)
    for k in range(step.shape[0]):
        D[k + 1] = D[k] @ step[k]
    return orthonormalize(D) if D.shape[0] > 1 else D


def circular_mean(angles: np.ndarray, weights: np.ndarray | None = None) -> float:
    """Mean direction [rad] of angles [rad] (the angle of the mean unit vector)."""
    a = np.asarray(angles, dtype=float)
    w = np.ones_like(a) if weights is None else np.asarray(weights, dtype=float)
    return float(np.arctan2(np.sum(w * np.sin(a)), np.sum(w * np.cos(a))))


def heading_from_courses(course: np.ndarray, psi_rel: np.ndarray,
                         weights: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """Heading at a reference epoch from GNSS courses over ground at later epochs.

    Each course ``chi_i`` at ``t_i``, less the heading change ``psi_rel_i`` that the gyros
    integrate from the reference epoch to ``t_i``, says the heading at the reference epoch
    (for a body whose x axis moves along the course on average: a land vehicle without
    sideslip, a walker's trunk).  Their weighted circular mean is the heading; at walking
    speed the course of each epoch is noisy (course sigma = velocity sigma / speed) and
    swings with the gait's lateral sway, both of which average out over the stretch.

    Returns
    -------
    yaw : float
        [rad]
    residuals : ndarray
        ``chi_i - psi_rel_i - yaw`` wrapped to (-pi, pi] [rad].
    """
    d = np.angle(np.exp(1j * (np.asarray(course, dtype=float) - np.asarray(psi_rel, dtype=float))))
    yaw = circular_mean(d, weights)
    return yaw, np.angle(np.exp(1j * (d - yaw)))


@dataclass
class CoarseAlignment:
    """Result of a stationary coarse alignment (radians; sigmas predicted from the spec)."""

    roll: float
    pitch: float
    yaw: float | None
    sigma_roll: float
    sigma_pitch: float
    sigma_yaw: float | None
    method: str
    window: tuple[float, float]
    notes: list[str] = field(default_factory=list)


def coarse_align(time: np.ndarray, f_ib_b: np.ndarray, omega_ib_b: np.ndarray, L_b: float, *,
                 accel_bias_sd: float, accel_noise_psd: float, gyro_bias_sd: float,
                 gyro_noise_psd: float, max_heading_sigma: float = np.radians(2.0)) -> CoarseAlignment:
    """Level, and gyrocompass when the gyros allow it, over a stationary window.

    Parameters
    ----------
    time : (n,) float64
        Sample times of the stationary window [s].
    f_ib_b, omega_ib_b : (n, 3) float64
        Specific force [m/s^2] and angular rate [rad/s] samples at rest, body frame.
    L_b : float
        Latitude [rad].
    accel_bias_sd, accel_noise_psd, gyro_bias_sd, gyro_noise_psd : float
        The IMU spec (per axis; the largest axis is used) for the predicted sigmas.
    max_heading_sigma : float
        Gyrocompassing is used only when its predicted heading sigma is below this [rad].

    Returns
    -------
    CoarseAlignment
        ``yaw`` is None (with the reason in ``notes``) when gyrocompassing is refused.
    """
    T = float(time[-1] - time[0]) if len(time) > 1 else 0.0
    roll, pitch = level(np.mean(f_ib_b, axis=0))
    tilt = predict_level_sigma(accel_bias_sd, accel_noise_psd, max(T, 1e-3))
    sig_yaw = predict_gyrocompass_sigma(gyro_bias_sd, gyro_noise_psd, max(T, 1e-3), L_b, tilt)
    result = CoarseAlignment(roll=roll, pitch=pitch, yaw=None, sigma_roll=tilt, sigma_pitch=tilt,
                             sigma_yaw=None, method="levelling", window=(float(time[0]), float(time[-1])))
    if sig_yaw <= max_heading_sigma:
        result.yaw = gyrocompass(np.mean(omega_ib_b, axis=0), roll, pitch)
        result.sigma_yaw = sig_yaw
        result.method = "levelling + gyrocompassing"
    else:
        result.notes.append(
            f"gyrocompassing refused: predicted heading sigma {np.degrees(sig_yaw):.3g} deg "
            f"(gyro bias {np.degrees(gyro_bias_sd) * 3600:.3g} deg/h against the horizontal Earth "
            f"rate {np.degrees(earth.OMEGA_IE * np.cos(L_b)) * 3600:.3g} deg/h over {T:.0f} s) is "
            f"above the {np.degrees(max_heading_sigma):.3g} deg limit")
    return result


# --- magnetic heading (Groves 2015 eqs. 62-63) ---------------------------------------------


def apply_mag_calibration(m_b: np.ndarray, hard_iron: np.ndarray | None = None,
                          soft_iron: np.ndarray | None = None) -> np.ndarray:
    """Remove hard- and soft-iron errors from magnetometer output.

    The inverse of the simulator's model ``m_meas = (I + S) m_true + b_hi``
    (:func:`insproc.sensors.simulate.simulate_mag`):
    ``m_true = (I + S)^-1 (m_meas - b_hi)`` (Groves book sec. 6.1.1).

    Parameters
    ----------
    m_b : (3,) or (n, 3) array_like
        Measured flux density, body frame [T].
    hard_iron : (3,) array_like, optional
        Hard-iron offset b_hi, body frame [T]; None = zero.
    soft_iron : (3, 3) array_like, optional
        Soft-iron (and scale-factor / cross-coupling) matrix S [-]; None = zero.

    Returns
    -------
    ndarray, same shape as ``m_b``
        Calibrated flux density [T].  The input is not modified.

    Raises
    ------
    ValueError
        Wrong shapes, or ``I + S`` singular.
    """
    m = np.asarray(m_b, dtype=float)
    if m.shape[-1:] != (3,) or m.ndim not in (1, 2):
        raise ValueError(f"m_b must have shape (3,) or (n, 3), got {m.shape}")
    out = m.copy()
    if hard_iron is not None:
        b = np.asarray(hard_iron, dtype=float)
        if b.shape != (3,):
            raise ValueError(f"hard_iron must have shape (3,), got {b.shape}")
        out = out - b
    if soft_iron is not None:
        S = np.asarray(soft_iron, dtype=float)
        if S.shape != (3, 3):
            raise ValueError(f"soft_iron must have shape (3, 3), got {S.shape}")
        A = np.eye(3) + S
        if not np.isfinite(np.linalg.cond(A)) or np.linalg.cond(A) > 1e12:
            raise ValueError("I + soft_iron is singular")
        out = np.linalg.solve(A, out.T).T
    return out


def levelled_field(m_b: np.ndarray, roll: float, pitch: float) -> np.ndarray:
    """The body-frame field rotated into the level frame of the same heading.

    ``m_l = C_y(pitch) C_x(roll) m_b``: its x and y are the horizontal components along the
    body's forward and right directions projected on the horizontal plane (the terms of Groves
    eq. 62), z the down component.  With ``m_b = C_n_b m_n`` and heading psi,
    ``m_l = C_z(psi)^T m_n``.

    Parameters
    ----------
    m_b : (3,) or (n, 3) array_like
        Flux density, body frame (any unit).
    roll, pitch : float
        Attitude from levelling [rad].

    Returns
    -------
    ndarray, same shape as ``m_b``
    """
    m = np.asarray(m_b, dtype=float)
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    x, y, z = m[..., 0], m[..., 1], m[..., 2]
    yz = sr * y + cr * z
    return np.stack([cp * x + sp * yz, cr * y - sr * z, -sp * x + cp * yz], axis=-1)


def magnetic_heading(m_b_mean: np.ndarray, roll: float, pitch: float,
                     declination: float = 0.0) -> float:
    """True heading [rad] from a calibrated magnetometer at a known roll and pitch.

    Groves (2015) eq. 62, the magnetic heading::

        psi_mb = atan2(-m_y cos(roll) + m_z sin(roll),
                       m_x cos(pitch) + m_y sin(roll) sin(pitch) + m_z cos(roll) sin(pitch))

    and eq. 63, ``psi_nb = psi_mb + D`` with the declination D (east of true north positive).

    Parameters
    ----------
    m_b_mean : (3,) array_like
        Calibrated flux density, body FRD (any unit; e.g. the mean over a stationary window).
    roll, pitch : float
        Attitude [rad] (from levelling, eq. 58).
    declination : float
        Magnetic declination D [rad], east positive.

    Returns
    -------
    float
        Heading psi_nb in (-pi, pi] [rad].
    """
    m = np.asarray(m_b_mean, dtype=float)
    if m.shape != (3,):
        raise ValueError(f"m_b_mean must have shape (3,), got {m.shape}")
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    psi_mb = np.arctan2(-m[1] * cr + m[2] * sr,                                   # eq. 62
                        m[0] * cp + m[1] * sr * sp + m[2] * cr * sp)
    psi_nb = psi_mb + declination                                                  # eq. 63
    return float(np.arctan2(np.sin(psi_nb), np.cos(psi_nb)))


def field_intensity_and_dip(m_b_mean: np.ndarray, roll: float, pitch: float) -> tuple[float, float]:
    """Magnitude (unit of ``m_b``) and dip [rad, down positive] of a measured field.

    The dip is ``atan2(m_down, |m_horizontal|)`` of the levelled field
    (:func:`levelled_field`), comparable with the model's inclination.
    """
    m_l = levelled_field(np.asarray(m_b_mean, dtype=float), roll, pitch)
    return float(np.linalg.norm(m_l)), float(np.arctan2(m_l[2], np.hypot(m_l[0], m_l[1])))


def check_mag_field(m_b: np.ndarray, roll: float, pitch: float, model_intensity: float,
                    model_inclination: float, *, intensity_tolerance: float = 0.05,
                    dip_tolerance: float = np.radians(3.0)) -> tuple[bool, list[str]]:
    """Anomaly test: does the measured field look like the Earth's field of the model?

    Compares the magnitude and the dip of the (calibrated) measured field with the model's
    intensity and inclination.  A local anomaly (steel, motors, currents) or an uncalibrated
    hard/soft iron changes them; the heading from such a field is wrong.

    Parameters
    ----------
    m_b : (3,) or (n, 3) array_like
        Calibrated flux density [T], body frame: a mean, or samples at rest (their mean is
        tested).
    roll, pitch : float
        Attitude [rad].
    model_intensity : float
        Model total intensity [T] (e.g. the WMM's).
    model_inclination : float
        Model inclination [rad], down positive.
    intensity_tolerance : float
        Largest accepted ``| |m| / F - 1 |`` [-] (default 5 %: the WMM's intensity error is
        about 0.3 %, crustal anomalies and calibration residuals a few %).
    dip_tolerance : float
        Largest accepted ``|dip - I|`` [rad] (default 3 deg: the WMM's inclination error is
        about 0.2 deg, and a levelling error tilts the measured dip by up to itself, about
        1.5 deg for a consumer IMU).

    Notes
    -----
    With these limits an offset of 20 % of the field is detected for about 96 % of its
    directions (85 % with 10 % and 5 deg); the blind directions are close to horizontal and at
    right angles to the horizontal field, where the heading error is largest (up to 30 deg at
    an inclination of 66 deg).  Passing the test is no proof of a clean field.

    Returns
    -------
    ok : bool
    notes : list of str
        One line per test, naming the measured and the model value (uT and deg).
    """
    m = np.asarray(m_b, dtype=float)
    if m.ndim == 2:
        m = m.mean(axis=0)
    F, dip = field_intensity_and_dip(m, roll, pitch)
    ratio = F / model_intensity - 1.0
    d_dip = dip - model_inclination
    ok_f = bool(abs(ratio) <= intensity_tolerance)
    ok_i = bool(abs(d_dip) <= dip_tolerance)
    notes = [
        f"field magnitude {F * 1e6:.2f} uT against the model's {model_intensity * 1e6:.2f} uT "
        f"({ratio * 100:+.1f} %, limit {intensity_tolerance * 100:g} %)"
        + ("" if ok_f else ": anomaly"),
        f"dip {np.degrees(dip):.2f} deg against the model's {np.degrees(model_inclination):.2f} deg "
        f"({np.degrees(d_dip):+.2f} deg, limit {np.degrees(dip_tolerance):g} deg)"
        + ("" if ok_i else ": anomaly"),
    ]
    return ok_f and ok_i, notes


def predict_mag_heading_sigma(mag_noise_sd: float, n_samples: int, horizontal_intensity: float,
                              inclination: float, tilt_sigma: float, *,
                              declination_sigma: float = np.radians(0.4),
                              hard_iron_sd: float = 0.0) -> float:
    """1-sigma error of the magnetic heading of eqs. 62-63 [rad].

    Root sum of squares of

    - the averaged magnetometer noise across the horizontal field,
      ``(sigma_m / sqrt(n)) / H`` (white noise assumed);
    - a residual hard-iron error (per axis) across it, ``sigma_b / H``;
    - the levelling error, ``sigma_tilt tan|I|``: a tilt error delta turns the vertical
      field ``F sin I`` into the horizontal by ``delta F sin I``, against ``H = F cos I``;
    - the declination error of the field model (WMM: about 0.3-0.5 deg at mid latitudes).

    Parameters
    ----------
    mag_noise_sd : float
        Magnetometer noise per axis and sample [T].
    n_samples : int
        Samples averaged.
    horizontal_intensity : float
        H [T].
    inclination : float
        I [rad].
    tilt_sigma : float
        Roll/pitch 1-sigma [rad].
    declination_sigma : float
        Declination 1-sigma [rad].
    hard_iron_sd : float
        Residual hard-iron 1-sigma per axis after calibration [T].

    Returns
    -------
    float
        inf when there is no horizontal field.
    """
    if not horizontal_intensity > 0.0 or abs(inclination) >= np.pi / 2:
        return float("inf")
    noise = mag_noise_sd / np.sqrt(max(int(n_samples), 1)) / horizontal_intensity
    hard = hard_iron_sd / horizontal_intensity
    tilt = tilt_sigma * np.tan(abs(inclination))
    return float(np.sqrt(noise**2 + hard**2 + tilt**2 + declination_sigma**2))


@dataclass
class MagHeading:
    """Magnetic heading over a stationary window (radians, tesla).

    ``ok`` is the result of the anomaly test; ``yaw`` is computed either way (for the record)
    but should only be used when ``ok``.
    """

    yaw: float
    sigma_yaw: float
    ok: bool
    intensity: float
    inclination: float
    noise_sd: float
    n_samples: int
    notes: list[str] = field(default_factory=list)


def mag_heading_align(m_b: np.ndarray, roll: float, pitch: float, *, declination: float,
                      model_intensity: float, model_inclination: float, tilt_sigma: float,
                      declination_sigma: float = np.radians(0.4),
                      hard_iron: np.ndarray | None = None, soft_iron: np.ndarray | None = None,
                      intensity_tolerance: float = 0.05,
                      dip_tolerance: float = np.radians(3.0)) -> MagHeading:
    """Calibrate, test and level magnetometer samples at rest into a heading (eqs. 62-63).

    Parameters
    ----------
    m_b : (n, 3) array_like
        Measured flux density at rest, body frame [T] (n >= 1).
    roll, pitch : float
        Attitude from levelling [rad].
    declination : float
        Declination [rad], east positive.
    model_intensity, model_inclination : float
        Model field [T] and inclination [rad] for the anomaly test.
    tilt_sigma : float
        Levelling 1-sigma [rad], for the predicted heading sigma.
    declination_sigma : float
        Declination 1-sigma [rad].
    hard_iron, soft_iron : optional
        Calibration (see :func:`apply_mag_calibration`); None = not applied.
    intensity_tolerance, dip_tolerance : float
        Anomaly-test limits (see :func:`check_mag_field`).

    Returns
    -------
    MagHeading
    """
    m = apply_mag_calibration(np.atleast_2d(np.asarray(m_b, dtype=float)), hard_iron, soft_iron)
    m_mean = m.mean(axis=0)
    n = m.shape[0]
    noise = float(np.sqrt(np.mean(np.var(m, axis=0, ddof=1)))) if n > 1 else 0.0
    ok, notes = check_mag_field(m_mean, roll, pitch, model_intensity, model_inclination,
                                intensity_tolerance=intensity_tolerance, dip_tolerance=dip_tolerance)
    F, dip = field_intensity_and_dip(m_mean, roll, pitch)
    yaw = magnetic_heading(m_mean, roll, pitch, declination)
    sigma = predict_mag_heading_sigma(noise, n, model_intensity * np.cos(model_inclination),
                                      model_inclination, tilt_sigma,
                                      declination_sigma=declination_sigma)
    return MagHeading(yaw=yaw, sigma_yaw=sigma, ok=ok, intensity=F, inclination=dip,
                      noise_sd=noise, n_samples=n, notes=notes)
