"""Measurement models of the INS error-state Kalman filter: one pure function per update.

Every function takes the *nominal* (uncorrected) navigation solution of the INS and the
measured quantity, and returns a :class:`Measurement` ``(name, z, H, R, labels)``, or
``None`` when the update does not apply at that epoch (no horizontal magnetic field, a
missing GNSS velocity, ...).  The contract, common to all of them (navlie's measurement
models; Groves 2015 sec. V; book ch. 14):

- ``z`` is the *innovation*, measured minus predicted, ``(m,)``, in the units stated by
  each function (metres NED for positions, m/s for velocities, rad/s for angular rates,
  rad for angles wrapped to (-pi, pi]);
- ``H`` ``(m, n)`` is its first-order sensitivity to the error state of
  :mod:`insproc.estimation.states`: if the nominal solution is the truth perturbed by the
  errors ``x`` (estimate minus truth; :func:`insproc.estimation.correction.inject_error`,
  IMU outputs carrying the residual biases ``b_a``, ``b_g``), then for a noiseless
  measurement ``z = H x + O(|x|^2)``.  With ``x = 0`` after every closed-loop correction,
  the Kalman innovation ``z - H x`` of :func:`insproc.kalman.update` is ``z``;
- ``R`` ``(m, m)`` is the measurement-noise covariance in the units of ``z``;
- ``labels`` name the components (``("n", "e", "d")``, ``("x", "y", "z")``, ...).

Error conventions (states.py): ``C~_b_n = exp([dpsi x]) C_b_n``, ``v~ = v + dv``,
curvilinear position errors ``(dL, dlambda, dh)``, ``omega~_ib_b = omega_ib_b + b_g
(+ diag(omega) s_g + M(m_g) omega)``, the lever-arm state ``l~_ba_b = l_ba_b + dl`` and the
mounting state ``C~_b_v = exp([dm x]) C_b_v`` (a small rotation resolved in the vehicle
frame; the states.py docstring does not fix the mounting convention, this module does).

Positions: the innovation is in NED metres, not in curvilinear form as Groves writes it (his
book eqs. 14.110-14.115).  The curvilinear position error maps into NED metres by
``T = diag(R_N + h, (R_E + h) cos L, -1)`` (the inverse of his ``T_r(n)``, which scales NED
metres into curvilinear position), so ``H_pos = -T``; R is then simply
``diag(sigma_N^2, sigma_E^2, sigma_D^2)``.  Working in metres keeps the innovation
covariance near unity instead of 1e-14 rad^2, and the NED offsets are computed exactly
through ECEF (:func:`insproc.earth.llh_to_ned_offset`), so a noiseless measurement at the
truth gives a zero innovation to rounding for any lever arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from insproc import earth
from insproc.attitude import dcm_to_euler, skew
from insproc.estimation.states import StateLayout, cross_pattern

__all__ = [
    "Measurement",
    "gnss_position",
    "gnss_velocity",
    "zupt",
    "zero_position",
    "zaru",
    "nhc",
    "suspension_pitch_regressor",
    "odometry_velocity",
    "magnetic_heading",
    "heading_constraint",
    "height_constraint",
    "yaw_sensitivity",
    "wrap_angle",
    "NHC_COMPONENTS",
    "MIN_HORIZONTAL_FIELD_RATIO",
    "MAX_HEADING_PITCH",
]

#: Components of the vehicle-frame velocity that the non-holonomic constraints can use.
NHC_COMPONENTS = ("y", "z")
#: Components of the vehicle-frame velocity that odometry can measure.
ODOMETRY_COMPONENTS = ("x", "y", "z")
#: magnetic_heading returns None below this ratio of horizontal to total field (the heading
#: is then ill-conditioned: inclination above ~84 deg, or a strong local anomaly).
MIN_HORIZONTAL_FIELD_RATIO = 0.1
#: heading_constraint returns None beyond this |pitch| [rad] (yaw undefined at +-90 deg).
MAX_HEADING_PITCH = np.radians(85.0)


@dataclass(frozen=True, eq=False)
class Measurement:
    """One Kalman-filter measurement: innovation, measurement matrix, noise covariance.

    Attributes
    ----------
    name : str
        What it is ("gnss_pos", "gnss_vel", "zupt", "zero_pos", "zaru", "nhc", "mag_heading",
        "heading", "height").
    z : (m,) ndarray
        Innovation, measured minus predicted, in the units of the measurement.
    H : (m, n) ndarray
        Measurement matrix: ``z ~= H x`` for the error state ``x`` (estimate minus truth).
    R : (m, m) ndarray
        Measurement-noise covariance [units of z squared].
    labels : tuple of str
        One label per component of z.

    The arrays are float64 copies and read-only.
    """

    name: str
    z: np.ndarray
    H: np.ndarray
    R: np.ndarray
    labels: tuple[str, ...]

    def __post_init__(self) -> None:
        z = np.array(self.z, dtype=float).reshape(-1)
        H = np.array(self.H, dtype=float)
        R = np.array(self.R, dtype=float)
        m = z.shape[0]
        if H.ndim != 2 or H.shape[0] != m:
            raise ValueError(f"{self.name}: H must have shape ({m}, n), got {H.shape}")
        if R.shape != (m, m):
            raise ValueError(f"{self.name}: R must have shape ({m}, {m}), got {R.shape}")
        labels = tuple(str(s) for s in self.labels)
        if len(labels) != m:
            raise ValueError(f"{self.name}: {len(labels)} labels for {m} components")
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(H)) and np.all(np.isfinite(R))):
            raise ValueError(f"{self.name}: z, H and R must be finite")
        for a in (z, H, R):
            a.flags.writeable = False
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "H", H)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "labels", labels)

    @property
    def size(self) -> int:
        """Number of components m."""
        return int(self.z.shape[0])


# --------------------------------------------------------------------------------------------
# helpers



def _cross3(a, b) -> np.ndarray:
    """Cross product of two (3,) vectors (np.cross is slow on single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])

def wrap_angle(a):
    """Angle(s) wrapped into (-pi, pi] [rad]."""
    a = np.asarray(a, dtype=float)
    w = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return float(w) if w.ndim == 0 else w


def _vec(value, name: str, size: int = 3) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a}")
    return a


def _dcm(value, name: str) -> np.ndarray:
    C = np.asarray(value, dtype=float)
    if C.shape != (3, 3):
        raise ValueError(f"{name} must have shape (3, 3), got {C.shape}")
    if not np.all(np.isfinite(C)):
        raise ValueError(f"{name} must be finite")
    return C


def _scalar(value, name: str) -> float:
    a = np.asarray(value, dtype=float)
    if a.shape != ():
        raise ValueError(f"{name} must be a scalar, got shape {a.shape}")
    if not np.isfinite(a):
        raise ValueError(f"{name} must be finite, got {float(a)}")
    return float(a)


def _sigmas(value, name: str, size: int) -> np.ndarray:
    """A scalar or (size,) 1-sigma, > 0 and finite, as a (size,) array."""
    a = np.asarray(value, dtype=float)
    if a.ndim > 1 or (a.ndim == 1 and a.shape[0] != size):
        raise ValueError(f"{name} must be a scalar or have shape ({size},), got {a.shape}")
    a = np.broadcast_to(a, (size,)).astype(float)
    if not np.all(np.isfinite(a) & (a > 0.0)):
        raise ValueError(f"{name} must be finite and > 0, got {a}")
    return a


def _layout(layout) -> StateLayout:
    if not isinstance(layout, StateLayout):
        raise TypeError(f"layout must be a StateLayout, got {type(layout).__name__}")
    return layout


def _curvilinear_to_ned(L_b: float, h_b: float) -> np.ndarray:
    """``T = diag(R_N + h, (R_E + h) cos L, -1)``: (dL, dlambda, dh) -> NED metres."""
    R_N, R_E = earth.radii_of_curvature(L_b)
    return np.diag([R_N + h_b, (R_E + h_b) * np.cos(L_b), -1.0])


def _earth_rate_dL(L_b: float) -> np.ndarray:
    """d omega_ie_n / dL [rad/s per rad] (derivative of Groves eq. 37)."""
    return earth.OMEGA_IE * np.array([-np.sin(L_b), 0.0, -np.cos(L_b)])




def _add_gyro_columns(H: np.ndarray, A: np.ndarray, omega_ib_b: np.ndarray,
                      layout: StateLayout) -> None:
    """Add ``A @ d omega~/dx`` for the gyro error states (b_g, and s_g, m_g when present).

    ``A`` (m, 3) is the sensitivity of the innovation to the gyro output; the output error is
    ``b_g + diag(omega) s_g + M(m_g) omega`` (states.py, error model eq. 4).
    """
    sl = layout.slices
    H[:, sl["b_g"]] += A
    if "s_g" in layout:
        H[:, sl["s_g"]] += A * omega_ib_b[None, :]
    if "m_g" in layout:
        H[:, sl["m_g"]] += A @ cross_pattern(omega_ib_b)


# --------------------------------------------------------------------------------------------
# GNSS


def gnss_position(L_b: float, lambda_b: float, h_b: float, C_b_n: np.ndarray,
                  L_a: float, lambda_a: float, h_a: float, sigma_r_n, l_ba_b: np.ndarray,
                  layout: StateLayout) -> Measurement | None:
    """GNSS antenna position, with lever arm (tutorial eqs. 84-90; book eqs. 14.110-14.115).

    The predicted antenna position is the INS position moved through the lever arm,
    ``r_ea = r_eb + C_n_e C_b_n l_ba_b`` (book eq. 14.115, here exact through ECEF), and the
    innovation is the NED offset, resolved at the INS position, of the measured antenna from
    the predicted one::

        z = C_e_n(L_b, lambda_b) (r_ea_e(GNSS) - r_eb_e(INS)) - C_b_n l_ba_b      [m, NED]

    Its sensitivity to the error state (NED-metre form of Groves' H; see the module
    docstring)::

        H_att = [(C_b_n l_ba_b) x],  H_pos = -diag(R_N + h, (R_E + h) cos L, -1),
        H_lever = -C_b_n  (when the layout has the lever-arm state)

    (the rotation of the NED frame over the position error, a term of relative size
    ``|l| / R_E`` ~ 1e-7, is neglected as by Groves).

    Parameters
    ----------
    L_b, lambda_b : float
        INS (nominal) latitude and longitude of the body (IMU) origin [rad].
    h_b : float
        INS ellipsoidal height [m].
    C_b_n : (3, 3) array_like
        INS body-to-NED matrix.
    L_a, lambda_a : float
        Measured antenna latitude and longitude [rad].
    h_a : float
        Measured antenna ellipsoidal height [m].
    sigma_r_n : float or (3,) array_like
        1-sigma position noise, north, east, down [m].
    l_ba_b : (3,) array_like
        Lever arm from the IMU to the antenna, body frame (FRD) [m] (the current estimate
        when the layout has the lever-arm state).
    layout : StateLayout

    Returns
    -------
    Measurement or None
        ``name="gnss_pos"``, z [m] NED, labels ("n", "e", "d"); None when the measured
        position is not finite (a missing fix).
    """
    layout = _layout(layout)
    L_b, lambda_b, h_b = (_scalar(L_b, "L_b"), _scalar(lambda_b, "lambda_b"),
                          _scalar(h_b, "h_b"))
    C = _dcm(C_b_n, "C_b_n")
    l = _vec(l_ba_b, "l_ba_b")
    sig = _sigmas(sigma_r_n, "sigma_r_n", 3)
    meas = np.array([L_a, lambda_a, h_a], dtype=float)
    if meas.shape != (3,):
        raise ValueError("L_a, lambda_a and h_a must be scalars")
    if not np.all(np.isfinite(meas)):
        return None
    d_n = earth.llh_to_ned_offset(meas[0], meas[1], meas[2], L_b, lambda_b, h_b)
    l_n = C @ l
    z = d_n - l_n                                          # measured - predicted
    H = np.zeros((3, layout.size))
    sl = layout.slices
    H[:, sl["att"]] = skew(l_n)                            # lever-arm attitude coupling
    H[:, sl["pos"]] = -_curvilinear_to_ned(L_b, h_b)
    if "l_ba_b" in layout:
        H[:, sl["l_ba_b"]] = -C
    return Measurement("gnss_pos", z, H, np.diag(sig * sig), ("n", "e", "d"))


def gnss_velocity(L_b: float, h_b: float, v_eb_n: np.ndarray, C_b_n: np.ndarray,
                  omega_ib_b: np.ndarray, v_ea_n, sigma_v_n, l_ba_b: np.ndarray,
                  layout: StateLayout) -> Measurement | None:
    """GNSS antenna velocity, with lever arm (book eq. 14.116; tutorial sec. V).

    Predicted antenna velocity w.r.t. the Earth (book eq. 14.116)::

        v_ea_n = v_eb_n + C_b_n (omega_ib_b x l_ba_b) - Omega_ie_n C_b_n l_ba_b

    which is exact: it is ``v_eb_n + C_b_n (omega_eb_b x l)`` with
    ``omega_eb_b = omega_ib_b - C_n_b omega_ie_n``.  The innovation ``z = v_ea_n(GNSS) -
    v_ea_n(INS)`` [m/s, NED] has (exact first order)::

        H_vel = -I
        H_att = [(C_b_n (omega_ib_b x l)) x] - [omega_ie_n x][(C_b_n l) x]
        H_bg  = C_b_n [l x]          (and the gyro scale / cross-coupling columns)
        H_lat = -[(C_b_n l) x] d omega_ie_n / dL
        H_lever = -C_b_n [omega_ib_b x] + [omega_ie_n x] C_b_n

    Groves' attitude block is ``[(C (omega x l) - Omega_ie C l) x]``; it differs from the
    exact attitude term above by ``[(C l) x][omega_ie x]``, an Earth-rate term (< 7.3e-5 m/s
    per rad per m of lever arm) kept here so that the Jacobian is exact.

    Parameters
    ----------
    L_b : float
        INS latitude [rad] (for the Earth rate).
    h_b : float
        INS height [m]; validated but not needed by the model (the transport rate does not
        enter the lever-arm velocity w.r.t. the Earth).  Kept so that both GNSS models take
        the same nominal-state arguments.
    v_eb_n : (3,) array_like
        INS velocity, NED [m/s].
    C_b_n : (3, 3) array_like
        INS body-to-NED matrix.
    omega_ib_b : (3,) array_like
        Compensated gyro output (angular rate w.r.t. inertial space), body [rad/s].
    v_ea_n : (3,) array_like or None
        Measured antenna velocity, NED [m/s]; None or non-finite: no update.
    sigma_v_n : float or (3,) array_like
        1-sigma velocity noise N, E, D [m/s].
    l_ba_b : (3,) array_like
        IMU-to-antenna lever arm, body [m].
    layout : StateLayout

    Returns
    -------
    Measurement or None
        ``name="gnss_vel"``, z [m/s] NED, labels ("n", "e", "d").
    """
    layout = _layout(layout)
    L_b = _scalar(L_b, "L_b")
    _scalar(h_b, "h_b")
    v = _vec(v_eb_n, "v_eb_n")
    C = _dcm(C_b_n, "C_b_n")
    w_b = _vec(omega_ib_b, "omega_ib_b")
    l = _vec(l_ba_b, "l_ba_b")
    sig = _sigmas(sigma_v_n, "sigma_v_n", 3)
    if v_ea_n is None:
        return None
    v_a = np.asarray(v_ea_n, dtype=float)
    if v_a.shape != (3,):
        raise ValueError(f"v_ea_n must have shape (3,), got {v_a.shape}")
    if not np.all(np.isfinite(v_a)):
        return None
    w_ie = earth.earth_rate_ned(L_b)
    l_n = C @ l
    wl_n = C @ _cross3(w_b, l)
    predicted = v + wl_n - _cross3(w_ie, l_n)            # book eq. 14.116
    z = v_a - predicted
    H = np.zeros((3, layout.size))
    sl = layout.slices
    H[:, sl["vel"]] = -np.eye(3)
    H[:, sl["att"]] = skew(wl_n) - skew(w_ie) @ skew(l_n)
    H[:, sl["pos"].start] = -skew(l_n) @ _earth_rate_dL(L_b)
    _add_gyro_columns(H, C @ skew(l), w_b, layout)
    if "l_ba_b" in layout:
        H[:, sl["l_ba_b"]] = -C @ skew(w_b) + skew(w_ie) @ C
    return Measurement("gnss_vel", z, H, np.diag(sig * sig), ("n", "e", "d"))


# --------------------------------------------------------------------------------------------
# stationary updates


def zupt(v_eb_n: np.ndarray, sigma, layout: StateLayout) -> Measurement:
    """Zero-velocity update (tutorial eqs. 94-95).

    At rest the true velocity is zero, so ``z = 0 - v_eb_n(INS)`` [m/s, NED] and
    ``H_vel = -I`` (eq. 95 with the estimate-minus-truth convention).

    Parameters
    ----------
    v_eb_n : (3,) array_like
        INS velocity, NED [m/s].
    sigma : float or (3,) array_like
        1-sigma of the zero-velocity pseudo-measurement [m/s] (see
        :func:`insproc.estimation.detectors.zupt_sigma_from_threshold`).
    layout : StateLayout

    Returns
    -------
    Measurement
        ``name="zupt"``, labels ("n", "e", "d").
    """
    layout = _layout(layout)
    v = _vec(v_eb_n, "v_eb_n")
    sig = _sigmas(sigma, "sigma", 3)
    H = np.zeros((3, layout.size))
    H[:, layout.slices["vel"]] = -np.eye(3)
    return Measurement("zupt", -v, H, np.diag(sig * sig), ("n", "e", "d"))


def zero_position(L_b: float, lambda_b: float, h_b: float, L_ref: float, lambda_ref: float,
                  h_ref: float, sigma, layout: StateLayout) -> Measurement:
    """Zero position change while stationary (tutorial eqs. 96-97).

    The body has not moved from the reference position (e.g. the INS position when the
    stationary interval began): ``z`` is the NED offset of the reference from the INS
    position, resolved at the INS position [m] (exact, through ECEF), and
    ``H_pos = -diag(R_N + h, (R_E + h) cos L, -1)`` (NED-metre form of eq. 97).

    Parameters
    ----------
    L_b, lambda_b, h_b : float
        INS position [rad], [rad], [m].
    L_ref, lambda_ref, h_ref : float
        Reference position [rad], [rad], [m].
    sigma : float or (3,) array_like
        1-sigma N, E, D [m].
    layout : StateLayout

    Returns
    -------
    Measurement
        ``name="zero_pos"``, labels ("n", "e", "d").
    """
    layout = _layout(layout)
    L_b, lambda_b, h_b = (_scalar(L_b, "L_b"), _scalar(lambda_b, "lambda_b"),
                          _scalar(h_b, "h_b"))
    ref = [_scalar(L_ref, "L_ref"), _scalar(lambda_ref, "lambda_ref"), _scalar(h_ref, "h_ref")]
    sig = _sigmas(sigma, "sigma", 3)
    z = earth.llh_to_ned_offset(ref[0], ref[1], ref[2], L_b, lambda_b, h_b)
    H = np.zeros((3, layout.size))
    H[:, layout.slices["pos"]] = -_curvilinear_to_ned(L_b, h_b)
    return Measurement("zero_pos", z, H, np.diag(sig * sig), ("n", "e", "d"))


def zaru(omega_ib_b_measured_mean: np.ndarray, C_b_n: np.ndarray, L_b: float, sigma,
         layout: StateLayout) -> Measurement:
    """Zero angular-rate update (tutorial eqs. 98-99).

    At rest the body does not rotate w.r.t. the Earth, so the compensated gyro output should
    equal the Earth rate in body axes.  The pseudo-measurement is ``omega_eb_b = 0``::

        z = 0 - (omega_ib_b(meas) - C_n_b omega_ie_n) = C_n_b omega_ie_n - omega_ib_b(meas)

    [rad/s, body axes], with (first order)::

        H_bg  = -I    (and -diag(omega) / -D(omega) for gyro scale / cross-coupling states)
        H_att = C_n_b [omega_ie_n x],   H_lat = C_n_b d omega_ie_n / dL

    The attitude and latitude terms are of Earth-rate size (7.3e-5 rad/s per rad); Groves'
    eq. 99 keeps only the bias block.

    Parameters
    ----------
    omega_ib_b_measured_mean : (3,) array_like
        Compensated gyro output averaged over the stationary window, body [rad/s].
    C_b_n : (3, 3) array_like
        INS body-to-NED matrix.
    L_b : float
        INS latitude [rad].
    sigma : float or (3,) array_like
        1-sigma [rad/s] (noise of the window mean plus residual motion).
    layout : StateLayout

    Returns
    -------
    Measurement
        ``name="zaru"``, labels ("x", "y", "z").
    """
    layout = _layout(layout)
    w = _vec(omega_ib_b_measured_mean, "omega_ib_b_measured_mean")
    C = _dcm(C_b_n, "C_b_n")
    L_b = _scalar(L_b, "L_b")
    sig = _sigmas(sigma, "sigma", 3)
    w_ie = earth.earth_rate_ned(L_b)
    z = C.T @ w_ie - w
    H = np.zeros((3, layout.size))
    sl = layout.slices
    H[:, sl["att"]] = C.T @ skew(w_ie)
    H[:, sl["pos"].start] = C.T @ _earth_rate_dL(L_b)
    _add_gyro_columns(H, -np.eye(3), w, layout)
    return Measurement("zaru", z, H, np.diag(sig * sig), ("x", "y", "z"))


# --------------------------------------------------------------------------------------------
# vehicle constraints


def _vehicle_velocity(v, C, w_b, C_bv, l, L_b, layout):
    """Velocity of the vehicle reference point in the vehicle frame (eq. 100) and its
    Jacobian with respect to the error state (the part NHC and odometry share).

    ``v`` v_eb_n, ``C`` C_b_n, ``w_b`` omega_ib_b, ``C_bv`` C_b_v, ``l`` l_bv_b; ``L_b``
    latitude [rad] to take the Earth rate out of the gyro output (None: keep it).
    """
    C_nb = C.T
    w_eb = w_b
    if L_b is not None:
        L_b = _scalar(L_b, "L_b")
        w_ie = earth.earth_rate_ned(L_b)
        w_eb = w_b - C_nb @ w_ie
    v_v = C_bv @ (C_nb @ v + _cross3(w_eb, l))            # eq. 100
    Hf = np.zeros((3, layout.size))
    sl = layout.slices
    Hf[:, sl["vel"]] = -C_bv @ C_nb
    Hf[:, sl["att"]] = -C_bv @ C_nb @ skew(v)
    if L_b is not None:
        Hf[:, sl["att"]] -= C_bv @ skew(l) @ C_nb @ skew(w_ie)
        Hf[:, sl["pos"].start] = -C_bv @ skew(l) @ C_nb @ _earth_rate_dL(L_b)
    _add_gyro_columns(Hf, C_bv @ skew(l), w_b, layout)
    if "mount" in layout:
        Hf[:, sl["mount"]] = skew(v_v)
    return v_v, Hf


def nhc(v_eb_n: np.ndarray, C_b_n: np.ndarray, omega_ib_b: np.ndarray, C_b_v: np.ndarray,
        l_bv_b: np.ndarray, sigma_lateral: float, sigma_vertical: float,
        layout: StateLayout, components: tuple[str, ...] = NHC_COMPONENTS, *,
        L_b: float | None = None) -> Measurement:
    """Non-holonomic constraints of a land vehicle (tutorial eqs. 100-101).

    The velocity of the vehicle reference point (e.g. the middle of the rear axle, at lever
    arm ``l_bv_b`` from the IMU), resolved in the vehicle frame v (x forward, y right, z
    down), has no lateral (y) or vertical (z) component::

        v_ev_v = C_b_v (C_n_b v_eb_n + omega_eb_b x l_bv_b),
        omega_eb_b = omega_ib_b - C_n_b omega_ie_n   (omega_ib_b alone if L_b is None)

    and ``z = 0 - v_ev_v[components]`` [m/s].  With ``u_b = C_n_b v + omega_eb_b x l`` and
    the conventions of the module docstring (first order)::

        H_vel   = -C_b_v C_n_b
        H_att   = -C_b_v C_n_b [v_eb_n x]  - C_b_v [l x] C_n_b [omega_ie_n x]
        H_bg    = C_b_v [l x]             (and the gyro scale / cross-coupling columns)
        H_lat   = -C_b_v [l x] C_n_b d omega_ie_n / dL
        H_mount = [v_ev_v x]              (mounting error C~_b_v = exp([dm x]) C_b_v)

    keeping the rows of ``components``; the Earth-rate terms only when ``L_b`` is given.

    Parameters
    ----------
    v_eb_n : (3,) array_like
        INS velocity of the IMU, NED [m/s].
    C_b_n : (3, 3) array_like
        INS body-to-NED matrix.
    omega_ib_b : (3,) array_like
        Compensated gyro output, body [rad/s].
    C_b_v : (3, 3) array_like
        IMU-body-to-vehicle rotation (mounting): ``v_v = C_b_v @ v_b``; the current estimate
        when the layout has mounting states.
    l_bv_b : (3,) array_like
        Lever arm from the IMU to the vehicle reference point, body frame [m].
    sigma_lateral, sigma_vertical : float
        1-sigma of the lateral (y) and vertical (z) constraints [m/s].
    layout : StateLayout
    components : tuple of {"y", "z"}
        Which constraints to apply, in this order (e.g. ``("z",)`` to drop the lateral one
        in sharp turns, where the tyres slip).
    L_b : float, optional
        INS latitude [rad].  When given, the Earth rate is removed from the gyro output
        before forming the lever-arm velocity (exact); when None, ``omega_ib_b`` is used as
        Groves does (error < 7.3e-5 m/s per metre of lever arm).

    Returns
    -------
    Measurement
        ``name="nhc"``, labels = components.
    """
    layout = _layout(layout)
    v = _vec(v_eb_n, "v_eb_n")
    C = _dcm(C_b_n, "C_b_n")
    w_b = _vec(omega_ib_b, "omega_ib_b")
    C_bv = _dcm(C_b_v, "C_b_v")
    l = _vec(l_bv_b, "l_bv_b")
    sig_all = {"y": _sigmas(sigma_lateral, "sigma_lateral", 1)[0],
               "z": _sigmas(sigma_vertical, "sigma_vertical", 1)[0]}
    comps = tuple(components)
    if not comps or any(c not in NHC_COMPONENTS for c in comps) or len(set(comps)) != len(comps):
        raise ValueError(f"components must be a non-empty selection of {NHC_COMPONENTS} "
                         f"without repeats, got {components!r}")
    rows = [{"y": 1, "z": 2}[c] for c in comps]
    v_v, Hf = _vehicle_velocity(v, C, w_b, C_bv, l, L_b, layout)
    sig = np.array([sig_all[c] for c in comps])
    return Measurement("nhc", -v_v[rows], Hf[rows], np.diag(sig * sig), comps)   # eq. 101


def suspension_pitch_regressor(v_eb_n: np.ndarray, C_b_n: np.ndarray, f_ib_b: np.ndarray,
                               C_b_v: np.ndarray, g_n: np.ndarray) -> float:
    """``v_x a_x`` of the vertical NHC's suspension-pitch model (the ``dive`` state).

    A car's body pitches on its suspension under longitudinal acceleration (nose down
    braking, up accelerating), by ``theta = k a_x`` for a vehicle constant ``k`` [rad per
    m/s^2]; the IMU's x axis then leaves the velocity, which follows the road, and the body z
    axis (down) takes ``v_z = v_x sin(theta) = k v_x a_x`` of it (small angles).  With the
    state the vertical constraint's innovation is ``z = -v_z + k v_x a_x`` and the state's
    column ``+v_x a_x`` (the module's convention: ``z = H x`` for the error ``x = k^ - k``),
    linear in ``k`` alone (the attitude enters ``a_x`` through gravity only at second order).
    Vehicle frame: ``v_v = C_b_v C_n_b v_eb_n``; ``a_v = C_b_v (f_ib_b + C_n_b g_n)``.

    Parameters
    ----------
    v_eb_n : (3,) velocity, NED [m/s]; C_b_n : (3, 3); f_ib_b : (3,) compensated specific
        force, body [m/s^2]; C_b_v : (3, 3) mounting; g_n : (3,) gravity, NED [m/s^2].

    Returns
    -------
    float
        ``v_x a_x`` [m^2/s^3].
    """
    C_nb = np.asarray(C_b_n, dtype=float).T
    C_bv = np.asarray(C_b_v, dtype=float)
    v_v = C_bv @ (C_nb @ np.asarray(v_eb_n, dtype=float))
    a_v = C_bv @ (np.asarray(f_ib_b, dtype=float) + C_nb @ np.asarray(g_n, dtype=float))
    return float(v_v[0] * a_v[0])


def odometry_velocity(v_eb_n: np.ndarray, C_b_n: np.ndarray, omega_ib_b: np.ndarray,
                      C_b_v: np.ndarray, l_bv_b: np.ndarray, v_ev_v_measured, sigma,
                      layout: StateLayout, components: tuple[str, ...] = ("x",), *,
                      scale_factor: float = 0.0, L_b: float | None = None) -> Measurement | None:
    """Odometry: the measured velocity of the vehicle reference point, vehicle frame.

    Wheel odometry (Groves 2015 sec. VI; book sec. 6.3) measures the speed of the vehicle
    reference point (the wheel axle at lever arm ``l_bv_b`` from the IMU) along the vehicle's
    forward axis, and a planar odometry message its whole velocity in the vehicle frame.  The
    prediction is that of the non-holonomic constraints (tutorial eq. 100)::

        v_ev_v = C_b_v (C_n_b v_eb_n + omega_eb_b x l_bv_b),
        omega_eb_b = omega_ib_b - C_n_b omega_ie_n   (omega_ib_b alone if L_b is None)

    with a known odometer scale-factor error ``k``, ``v_measured = (1 + k) v_ev_v``, and
    ``z = v_measured[components] - (1 + k) v_ev_v[components]`` [m/s].  ``H`` is ``(1 + k)``
    times the Jacobian of :func:`nhc` (the same rows for x, y and z: velocity, attitude,
    latitude, gyro bias and scale / cross-coupling, mounting).  With the odometer scale-factor
    state ``odo_k`` in the layout, ``k`` is its current estimate and the state's column is
    ``-v_ev_v[components]`` (dz / dk for an estimate-minus-truth error).

    Parameters
    ----------
    v_eb_n, C_b_n, omega_ib_b, C_b_v, l_bv_b
        As for :func:`nhc`.
    v_ev_v_measured : (3,) array_like
        Measured velocity of the reference point, vehicle frame FRD [m/s]; NaN where the
        odometer does not measure (a wheel speed: y and z NaN).
    sigma : float or (3,) array_like
        1-sigma per component [m/s].
    layout : StateLayout
    components : tuple of {"x", "y", "z"}
        Which components to use, in this order; those measured as NaN are left out.
    scale_factor : float
        Known odometer scale-factor error ``k`` (e.g. from a calibration) [-].
    L_b : float, optional
        INS latitude [rad], for the Earth-rate part of the lever-arm velocity.

    Returns
    -------
    Measurement or None
        ``name="odometry"``, labels = the components used; None when none is measured.
    """
    layout = _layout(layout)
    v = _vec(v_eb_n, "v_eb_n")
    C = _dcm(C_b_n, "C_b_n")
    w_b = _vec(omega_ib_b, "omega_ib_b")
    C_bv = _dcm(C_b_v, "C_b_v")
    l = _vec(l_bv_b, "l_bv_b")
    meas_v = np.array(v_ev_v_measured, dtype=float).reshape(-1)
    if meas_v.shape != (3,) or np.any(np.isinf(meas_v)):
        raise ValueError(f"v_ev_v_measured must be 3 numbers (NaN where not measured), got {meas_v}")
    sig3 = _sigmas(sigma, "sigma", 3)
    k = _scalar(scale_factor, "scale_factor")
    comps = tuple(components)
    if not comps or any(c not in ODOMETRY_COMPONENTS for c in comps) or len(set(comps)) != len(comps):
        raise ValueError(f"components must be a non-empty selection of {ODOMETRY_COMPONENTS} "
                         f"without repeats, got {components!r}")
    rows = [i for i in ("xyz".index(c) for c in comps) if np.isfinite(meas_v[i])]
    if not rows:
        return None
    v_v, Hf = _vehicle_velocity(v, C, w_b, C_bv, l, L_b, layout)
    z = meas_v[rows] - (1.0 + k) * v_v[rows]
    sig = sig3[rows]
    H = (1.0 + k) * Hf[rows]
    if "odo_k" in layout:                 # scale-factor error state (estimate minus truth)
        H[:, layout.slices["odo_k"].start] = -v_v[rows]
    return Measurement("odometry", z, H, np.diag(sig * sig), tuple("xyz"[i] for i in rows))


# --------------------------------------------------------------------------------------------
# heading and height


def yaw_sensitivity(C_b_n: np.ndarray) -> np.ndarray:
    """Row ``d psi / d delta_psi_nb_n`` of the yaw angle to the attitude error.

    With ``C~ = (I + [dpsi x]) C`` and yaw ``psi = atan2(C_21, C_11)`` (Groves eq. 33)::

        d psi = dpsi_D + tan(theta) (cos(psi) dpsi_N + sin(psi) dpsi_E)

    i.e. the row ``(tan(theta) cos(psi), tan(theta) sin(psi), 1)``; for a level body it is
    ``(0, 0, 1)``.  Undefined at gimbal lock (|pitch| = 90 deg).

    Parameters
    ----------
    C_b_n : (3, 3) array_like

    Returns
    -------
    (3,) ndarray
        [rad/rad].
    """
    C = _dcm(C_b_n, "C_b_n")
    c2 = C[0, 0] ** 2 + C[1, 0] ** 2                      # cos^2(theta)
    if not c2 > 0.0:
        raise ValueError("yaw is undefined at gimbal lock (pitch = +-90 deg)")
    k = -C[2, 0] / c2                                      # tan(theta) / cos(theta)
    return np.array([k * C[0, 0], k * C[1, 0], 1.0])


def magnetic_heading(C_b_n: np.ndarray, m_b: np.ndarray, declination: float, sigma: float,
                     layout: StateLayout, *,
                     min_horizontal_ratio: float = MIN_HORIZONTAL_FIELD_RATIO
                     ) -> Measurement | None:
    """Magnetic heading vs INS yaw (tutorial eqs. 62-63; book sec. 6.1.1).

    The magnetometer output is levelled with the INS roll phi and pitch theta (eq. 62)::

        psi_mb = atan2(-m_y cos(phi) + m_z sin(phi),
                       m_x cos(theta) + m_y sin(phi) sin(theta) + m_z cos(phi) sin(theta))

    and the declination added (eq. 63), ``psi_nb(mag) = psi_mb + declination``; the innovation
    is ``z = wrap(psi_nb(mag) - psi_nb(INS))`` [rad], in (-pi, pi].

    Sensitivity.  Because the levelling uses the INS roll and pitch, the "measured" heading
    depends on the attitude error too.  Writing ``m~_n = C~_b_n m_b = (I + [dpsi x]) m_n``
    (the field resolved in the INS's NED frame), eq. 62 is exactly
    ``psi_mb = psi_INS - atan2(m~_E, m~_N)``, so ``z = declination - atan2(m~_E, m~_N)``
    and, with ``H_h = hypot(m_N, m_E)`` and ``m_D`` the vertical field::

        H_att = (m_D m_N / H_h^2,  m_D m_E / H_h^2,  -1)
              = -yaw_sensitivity(C_b_n) + (levelling term through roll and pitch)

    = ``(tan(I) cos(D), tan(I) sin(D), -1)`` for inclination I and declination D: the INS
    attitude cancels (the tan(theta) terms of :func:`yaw_sensitivity` are cancelled by the
    levelling), and for a horizontal field it is ``-(0, 0, 1)``, the negative of the yaw
    sensitivity of a level body.  The tilt terms (``tan I`` is 1.7 at 60 deg inclination)
    are what couples roll and pitch errors into a compass heading; dropping them, as a
    yaw-only ``H = -(0, 0, 1)`` does, is exact only for a horizontal field.

    H is evaluated at the predicted field, as an EKF's measurement matrix is evaluated at
    the predicted state and not at the measurement (book sec. 3.4.1): horizontal along the
    declination, with the dip ``tan(I) = m~_D / hypot(m~_N, m~_E)`` of the measured field.
    Taken from the measured ``m~_n``, the tilt row would carry the noise across the field,
    ``H_E = tan(I) dm_E / H_h``, the very noise of the innovation (``nu = -dm_E / H_h``):
    the E-tilt correction ``K_E nu`` then has the mean ``-P_EE tan(I) (sigma_m / H_h)^2 / S``
    per update, of one sign whatever the noise (about the field's horizontal normal in
    general).  At 10 Hz on a body walking straight that builds up degrees of tilt, held by
    an accelerometer bias of the same effect, which the next turn releases as a horizontal
    acceleration error of g times the tilt.  The dip's noise (``dm_N``, ``dm_D``) is
    uncorrelated with the innovation to first order.

    Parameters
    ----------
    C_b_n : (3, 3) array_like
        INS body-to-NED matrix.
    m_b : (3,) array_like
        Calibrated magnetometer output, body frame (any unit, e.g. [T]).
    declination : float
        Magnetic declination, east of true north positive [rad].
    sigma : float
        1-sigma of the magnetic heading [rad].
    layout : StateLayout
    min_horizontal_ratio : float
        Return None when the horizontal field is below this fraction of the total field
        (or the field is zero).

    Returns
    -------
    Measurement or None
        ``name="mag_heading"``, z [rad], labels ("heading",).
    """
    layout = _layout(layout)
    C = _dcm(C_b_n, "C_b_n")
    m = _vec(m_b, "m_b")
    D = _scalar(declination, "declination")
    sig = _sigmas(sigma, "sigma", 1)
    m_n = C @ m
    h2 = m_n[0] ** 2 + m_n[1] ** 2
    total = float(np.linalg.norm(m))
    if not total > 0.0 or np.sqrt(h2) < min_horizontal_ratio * total:
        return None
    roll, pitch, yaw = dcm_to_euler(C)
    sr, cr = np.sin(roll), np.cos(roll)
    sp, cp = np.sin(pitch), np.cos(pitch)
    psi_mb = np.arctan2(-m[1] * cr + m[2] * sr,                                    # eq. 62
                        m[0] * cp + m[1] * sr * sp + m[2] * cr * sp)
    z = wrap_angle(psi_mb + D - yaw)                                               # eq. 63
    tan_dip = m_n[2] / np.sqrt(h2)
    H = np.zeros((1, layout.size))
    H[0, layout.slices["att"]] = [tan_dip * np.cos(D), tan_dip * np.sin(D), -1.0]
    return Measurement("mag_heading", [z], H, np.diag(sig * sig), ("heading",))


def heading_constraint(C_b_n: np.ndarray, psi_ref: float, sigma: float,
                       layout: StateLayout) -> Measurement | None:
    """Constant-heading constraint (pedestrian navigation, tutorial sec. VII.D).

    While walking straight (e.g. along a corridor) the heading equals a reference heading:
    ``z = wrap(psi_ref - psi_INS)`` [rad] and ``H_att = -yaw_sensitivity(C_b_n)``
    (``-(0, 0, 1)`` for a level body).

    Parameters
    ----------
    C_b_n : (3, 3) array_like
        INS body-to-NED matrix.
    psi_ref : float
        Reference heading (yaw) [rad].
    sigma : float
        1-sigma [rad].
    layout : StateLayout

    Returns
    -------
    Measurement or None
        ``name="heading"``, labels ("heading",); None when |pitch| > MAX_HEADING_PITCH.
    """
    layout = _layout(layout)
    C = _dcm(C_b_n, "C_b_n")
    psi_ref = _scalar(psi_ref, "psi_ref")
    sig = _sigmas(sigma, "sigma", 1)
    _, pitch, yaw = dcm_to_euler(C)
    if abs(pitch) > MAX_HEADING_PITCH:
        return None
    H = np.zeros((1, layout.size))
    H[0, layout.slices["att"]] = -yaw_sensitivity(C)
    return Measurement("heading", [wrap_angle(psi_ref - yaw)], H, np.diag(sig * sig),
                       ("heading",))


def height_constraint(h_b: float, h_ref: float, sigma: float,
                      layout: StateLayout) -> Measurement:
    """Constant-height constraint (pedestrian on one floor, tutorial sec. VII.D).

    ``z = h_ref - h_INS`` [m, up positive] and ``H_hgt = -1``.

    Parameters
    ----------
    h_b : float
        INS ellipsoidal height [m].
    h_ref : float
        Reference height [m].
    sigma : float
        1-sigma [m].
    layout : StateLayout

    Returns
    -------
    Measurement
        ``name="height"``, labels ("h",).
    """
    layout = _layout(layout)
    h_b = _scalar(h_b, "h_b")
    h_ref = _scalar(h_ref, "h_ref")
    sig = _sigmas(sigma, "sigma", 1)
    H = np.zeros((1, layout.size))
    H[0, layout.slices["pos"].start + 2] = -1.0
    return Measurement("height", [h_ref - h_b], H, np.diag(sig * sig), ("h",))
