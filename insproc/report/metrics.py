"""Errors of a trajectory against a reference: alignment, statistics, outage windows, consistency.

A finished trajectory (an insproc output) is compared with a reference (truth, or a better
solution) in four steps:

1. the reference is moved from the GNSS antenna to the IMU when its positions are the
   antenna's (``l_ba_b``: position through the reference attitude, velocity with the
   lever-arm rotation term; the GNSS lever-arm relations of Groves' book, eqs. 14.110-14.116,
   solved for the IMU);
2. the reference is interpolated at the trajectory epochs it spans (cubic Hermite position
   from the reference velocity, linear velocity, attitude along the relative rotation
   vector), so that the two may have different rates and only partly overlap; epochs that
   fall in a gap of the reference are left out, and a comparison that would cover less than
   ``min_overlap`` of the trajectory's epochs is refused with a :class:`DataError`;
3. north/east/down position errors [m] from curvilinear differences scaled by the WGS84
   radii of curvature at the reference (Groves eq. 39), velocity errors NED [m/s] and
   roll/pitch/yaw errors [rad] (differences of the Euler angles, roll and yaw wrapped to
   [-pi, pi));
4. statistics: per axis mean, standard deviation, RMS and largest magnitude; horizontal RMS,
   CEP50 and CEP95 (the 50th and 95th percentiles of the horizontal error) and maximum;
   vertical (height) error; the same per outage window; and, where the trajectory carries its
   1-sigma columns, the fraction of epochs inside 1, 2 and 3 sigma per axis and the position
   NEES with its chi-square band.

A *positions-only* reference (a :class:`~insproc.timeseries.GnssData`: RTK fixes, an RTKLIB
``.pos`` or NMEA file, any time/lat/lon/height table; see :mod:`insproc.io.reference`) is
compared the other way round, by :func:`compare_positions`: the solution is interpolated at
the reference epochs (it has the velocity and attitude the Hermite interpolation needs), so a
gap of the reference is never bridged; reference epochs in a gap of the solution are left out;
a lever arm moves the reference to the IMU through the *solution's* attitude (the reference
has none); velocity and attitude errors are omitted (``None`` with the reason in
``stats["omitted"]``), never zero-filled.

Errors are trajectory minus reference throughout.  Arrays are SI; the statistics dictionaries
are JSON-ready, in metres, metres per second and degrees, with the unit in every key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from insproc import earth
from insproc.attitude import dcm_to_euler, dcm_to_rotvec, rotvec_to_dcm
from insproc.errors import DataError
from insproc.timeseries import Trajectory

__all__ = [
    "DEFAULT_MIN_OVERLAP",
    "GAP_FACTOR",
    "SIGMA_LEVELS",
    "EXPECTED_INSIDE",
    "NEES_CONFIDENCE",
    "Comparison",
    "compare",
    "compare_positions",
    "reference_gaps",
    "OMITTED_POSITIONS_ONLY",
    "reference_at_imu",
    "positions_at_imu",
    "interpolate_trajectory",
    "overlap_index",
    "ned_position_error",
    "euler_error",
    "wrap_angle",
    "axis_stats",
    "horizontal_stats",
    "window_stats",
    "inside_sigma",
    "inside_counts",
    "inside_fractions",
    "position_nees",
    "nees_values",
    "nees_summary",
    "ComparisonBuilder",
    "finite_or_none",
    "normalise_windows",
]

#: Smallest fraction of the trajectory's epochs that the reference must cover by default.
DEFAULT_MIN_OVERLAP = 0.5
#: A reference gap wider than this many median reference intervals is not interpolated across.
GAP_FACTOR = 5.0
#: Sigma multiples of the consistency check.
SIGMA_LEVELS = (1, 2, 3)
#: Probability that a zero-mean normal error lies inside k sigma.
EXPECTED_INSIDE = {k: math.erf(k / math.sqrt(2.0)) for k in SIGMA_LEVELS}
#: Two-sided confidence of the NEES bands.
NEES_CONFIDENCE = 0.95

_AXES_NED = ("north", "east", "down")
_AXES_EULER = ("roll", "pitch", "yaw")
_DEG = 180.0 / math.pi


def finite_or_none(value: Any) -> float | None:
    """A Python float, or None for NaN/inf/None (JSON has no NaN)."""
    if value is None:
        return None
    x = float(value)
    return x if math.isfinite(x) else None


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi) [rad]."""
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


# ============================================================================================
# reference handling


def body_rate_from_attitude(time: np.ndarray, C_b_n: np.ndarray) -> np.ndarray:
    """Angular rate of b w.r.t. n resolved in b, omega_nb_b [rad/s], from a DCM series.

    The rotation vector of ``C_b_n[k]^T C_b_n[k+1]`` over each interval gives the mean rate
    at the interval's middle; the rate at the samples is interpolated linearly between the
    middles (held at the ends).

    Parameters
    ----------
    time : (n,) float64
        Epochs [s], strictly increasing.
    C_b_n : (n, 3, 3) float64
        Body-to-NED matrices.

    Returns
    -------
    (n, 3) ndarray
        omega_nb_b [rad/s] (zeros for fewer than two samples).
    """
    n = time.shape[0]
    if n < 2:
        return np.zeros((n, 3))
    rel = dcm_to_rotvec(np.swapaxes(C_b_n[:-1], -1, -2) @ C_b_n[1:])
    rate = rel / np.diff(time)[:, None]
    mid = 0.5 * (time[:-1] + time[1:])
    return np.column_stack([np.interp(time, mid, rate[:, i]) for i in range(3)])


def reference_at_imu(reference: Trajectory, l_ba_b: Sequence[float]) -> Trajectory:
    """A reference given at the GNSS antenna, moved to the IMU (body-frame origin).

    Position: r_b = r_a - C_b_n l_ba_b, applied in curvilinear form with the radii of
    curvature (Groves eq. 39); velocity: v_eb_n = v_ea_n - C_b_n (omega_nb_b x l_ba_b), with
    omega_nb_b from the reference attitude (:func:`body_rate_from_attitude`; the Earth and
    transport rates, below 1e-4 m/s per metre of lever arm, are left out).

    Parameters
    ----------
    reference : Trajectory
        Antenna positions and velocities, attitude of the body.
    l_ba_b : (3,) array_like
        Lever arm from the IMU to the antenna, body frame FRD [m].

    Returns
    -------
    Trajectory
        The reference at the IMU (sigmas and extra columns dropped).
    """
    l = np.asarray(l_ba_b, dtype=float).reshape(3)
    C = reference.C_b_n
    L_b, lambda_b, h_b = positions_at_imu(reference.L_b, reference.lambda_b, reference.h_b, C, l)
    omega_nb_b = body_rate_from_attitude(reference.time, C)
    v_eb_n = reference.v_eb_n - np.einsum("nij,nj->ni", C, np.cross(omega_nb_b, l))
    return Trajectory(time=reference.time, L_b=L_b, lambda_b=lambda_b, h_b=h_b,
                      v_eb_n=v_eb_n, C_b_n=C, source=reference.source)


def positions_at_imu(L_a: np.ndarray, lambda_a: np.ndarray, h_a: np.ndarray, C_b_n: np.ndarray,
                     l_ba_b: Sequence[float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Antenna positions moved to the IMU through an attitude: r_b = r_a - C_b_n l_ba_b.

    The inverse of the lever-arm relation r_a = r_b + C_b_n l_ba_b (Groves' tutorial
    eqs. 84-90, book eqs. 14.110-14.115, as in the GNSS position measurement), applied in
    curvilinear form with the radii of curvature at the antenna (Groves eq. 39).

    Parameters
    ----------
    L_a, lambda_a, h_a : (n,) float64
        Antenna latitude, longitude [rad] and ellipsoidal height [m].
    C_b_n : (n, 3, 3) float64
        Body-to-NED attitude at the same epochs (the reference's, or the solution's when the
        reference has none).
    l_ba_b : (3,) array_like
        Lever arm from the IMU to the antenna, body FRD [m].

    Returns
    -------
    L_b, lambda_b, h_b : (n,) ndarray
        The IMU's latitude, longitude (wrapped to [-pi, pi)) [rad] and height [m].
    """
    l = np.asarray(l_ba_b, dtype=float).reshape(3)
    d_n = C_b_n @ l
    R_N, R_E = earth.radii_of_curvature(L_a)
    L_b = L_a - d_n[:, 0] / (R_N + h_a)
    lambda_b = lambda_a - d_n[:, 1] / ((R_E + h_a) * np.cos(L_a))
    return L_b, wrap_angle(lambda_b), h_a + d_n[:, 2]


def overlap_index(time: np.ndarray, reference_time: np.ndarray,
                  max_gap_s: float | None = None) -> np.ndarray:
    """Indices of the epochs ``time`` at which the reference can be interpolated.

    An epoch is usable when it lies inside the reference's span and the two reference
    samples around it are at most ``max_gap_s`` apart (or it coincides with one of them).

    Parameters
    ----------
    time : (n,) float64
        Trajectory epochs [s].
    reference_time : (m,) float64
        Reference epochs [s], m >= 2.
    max_gap_s : float, optional
        Widest reference interval interpolated across [s]; default :data:`GAP_FACTOR` times
        the median reference interval.

    Returns
    -------
    (k,) int ndarray
    """
    rt = reference_time
    if max_gap_s is None:
        max_gap_s = GAP_FACTOR * float(np.median(np.diff(rt)))
    inside = (time >= rt[0]) & (time <= rt[-1])
    k = np.clip(np.searchsorted(rt, time, side="right") - 1, 0, rt.size - 2)
    gap = rt[k + 1] - rt[k]
    on_sample = (time == rt[k]) | (time == rt[k + 1])
    return np.flatnonzero(inside & ((gap <= max_gap_s) | on_sample))


def interpolate_trajectory(reference: Trajectory, time: np.ndarray) -> Trajectory:
    """The reference at arbitrary epochs inside its span.

    Position: cubic Hermite in latitude, longitude and height with the derivatives from the
    reference velocity (dL/dt = v_N / (R_N + h), dlambda/dt = v_E / ((R_E + h) cos L),
    dh/dt = -v_D, the curvilinear rates of the position update, Groves eq. 44), exact at the
    reference samples; velocity: linear; attitude: ``C_a exp(u [rho x])`` with ``rho`` the
    rotation vector from one reference sample to the next.

    Parameters
    ----------
    reference : Trajectory
        At least two epochs.
    time : (k,) float64
        Strictly increasing epochs inside the reference's span [s].

    Returns
    -------
    Trajectory
        Without sigmas or extra columns.
    """
    t = np.asarray(time, dtype=float)
    rt = reference.time
    if rt.size < 2:
        raise DataError("the reference has fewer than two epochs", reference.source)
    k = np.clip(np.searchsorted(rt, t, side="right") - 1, 0, rt.size - 2)
    dt = rt[k + 1] - rt[k]
    u = (t - rt[k]) / dt
    h00 = (1.0 + 2.0 * u) * (1.0 - u) ** 2
    h10 = u * (1.0 - u) ** 2
    h01 = u * u * (3.0 - 2.0 * u)
    h11 = u * u * (u - 1.0)
    L, h, v = reference.L_b, reference.h_b, reference.v_eb_n
    lam = np.unwrap(reference.lambda_b)
    R_N, R_E = earth.radii_of_curvature(L)
    dL = v[:, 0] / (R_N + h)
    dlam = v[:, 1] / ((R_E + h) * np.cos(L))
    dh = -v[:, 2]

    def hermite(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        return h00 * x[k] + h10 * dt * dx[k] + h01 * x[k + 1] + h11 * dt * dx[k + 1]

    C_a = reference.C_b_n[k]
    rho = dcm_to_rotvec(np.swapaxes(C_a, -1, -2) @ reference.C_b_n[k + 1])
    C = C_a @ rotvec_to_dcm(rho * u[:, None])
    return Trajectory(time=t, L_b=hermite(L, dL), lambda_b=wrap_angle(hermite(lam, dlam)),
                      h_b=hermite(h, dh), v_eb_n=v[k] + (v[k + 1] - v[k]) * u[:, None], C_b_n=C,
                      source=reference.source)


# ============================================================================================
# error arrays


def ned_position_error(L: np.ndarray, lam: np.ndarray, h: np.ndarray,
                       L_ref: np.ndarray, lam_ref: np.ndarray, h_ref: np.ndarray) -> np.ndarray:
    """North/east/down position error from curvilinear differences [m].

    dr_N = (L - L_ref)(R_N + h_ref), dr_E = (lambda - lambda_ref)(R_E + h_ref) cos L_ref,
    dr_D = -(h - h_ref), with the radii of curvature at the reference (Groves eq. 39); the
    longitude difference is wrapped to [-pi, pi).

    Returns
    -------
    (n, 3) ndarray
        Error resolved in n [m].
    """
    R_N, R_E = earth.radii_of_curvature(L_ref)
    d_lam = wrap_angle(lam - lam_ref)
    return np.column_stack([(L - L_ref) * (R_N + h_ref),
                            d_lam * (R_E + h_ref) * np.cos(L_ref),
                            -(h - h_ref)])


def euler_error(C_b_n: np.ndarray, C_b_n_ref: np.ndarray) -> np.ndarray:
    """Roll, pitch and yaw error [rad]: differences of the Euler angles (Groves eq. 33), roll
    and yaw wrapped to [-pi, pi)."""
    d = dcm_to_euler(C_b_n) - dcm_to_euler(C_b_n_ref)
    d[:, 0] = wrap_angle(d[:, 0])
    d[:, 2] = wrap_angle(d[:, 2])
    return d


# ============================================================================================
# statistics


def axis_stats(error: np.ndarray, unit: str, scale: float = 1.0) -> dict:
    """Mean, standard deviation, RMS and largest magnitude of a 1-D error (NaN ignored).

    Parameters
    ----------
    error : (n,) float64
        SI error.
    unit : str
        Key suffix (``"m"``, ``"m_s"``, ``"deg"``).
    scale : float
        Factor from SI to ``unit``.
    """
    e = np.asarray(error, dtype=float)
    e = e[np.isfinite(e)] * scale
    if e.size == 0:
        return {f"mean_{unit}": None, f"std_{unit}": None, f"rms_{unit}": None,
                f"max_abs_{unit}": None}
    return {f"mean_{unit}": float(e.mean()), f"std_{unit}": float(e.std()),
            f"rms_{unit}": float(np.sqrt(np.mean(e * e))), f"max_abs_{unit}": float(np.abs(e).max())}


def horizontal_stats(horizontal: np.ndarray, unit: str = "m") -> dict:
    """RMS, mean, CEP50, CEP95 (50th and 95th percentiles, ``numpy.percentile``) and maximum
    of a horizontal error magnitude."""
    e = np.asarray(horizontal, dtype=float)
    e = e[np.isfinite(e)]
    keys = ("rms", "mean", "cep50", "cep95", "max")
    if e.size == 0:
        return {f"{k}_{unit}": None for k in keys}
    p50, p95 = np.percentile(e, [50.0, 95.0])
    return {f"rms_{unit}": float(np.sqrt(np.mean(e * e))), f"mean_{unit}": float(e.mean()),
            f"cep50_{unit}": float(p50), f"cep95_{unit}": float(p95), f"max_{unit}": float(e.max())}


def inside_counts(error: np.ndarray, sigma: np.ndarray,
                  levels: Iterable[int] = SIGMA_LEVELS) -> tuple[int, list[int]]:
    """Epochs where the sigma is finite and positive, and how many of them have
    ``|error| <= k sigma`` for each level (the counts behind :func:`inside_sigma`; counts of
    consecutive pieces of a series add up to those of the whole)."""
    e = np.asarray(error, dtype=float)
    s = np.asarray(sigma, dtype=float)
    ok = np.isfinite(e) & np.isfinite(s) & (s > 0)
    ae, so = np.abs(e[ok]), s[ok]
    return int(ok.sum()), [int(np.count_nonzero(ae <= k * so)) for k in levels]


def inside_fractions(epochs: int, counts: Sequence[int],
                     levels: Iterable[int] = SIGMA_LEVELS) -> dict:
    """The dict of :func:`inside_sigma` from :func:`inside_counts`."""
    out: dict[str, Any] = {"epochs": int(epochs)}
    for k, c in zip(levels, counts):
        out[f"within_{k}_sigma"] = float(c / epochs) if epochs else None
    return out


def inside_sigma(error: np.ndarray, sigma: np.ndarray,
                 levels: Iterable[int] = SIGMA_LEVELS) -> dict:
    """Fraction of epochs with ``|error| <= k sigma`` for each level, over the epochs where the
    sigma is finite and positive."""
    levels = tuple(levels)
    return inside_fractions(*inside_counts(error, sigma, levels), levels)


def nees_values(dr_n: np.ndarray, sigma_r_n: np.ndarray) -> np.ndarray:
    """Position NEES_k = sum_i (dr_i / sigma_i)^2 at the epochs where every sigma is finite and
    positive and the error finite (see :func:`position_nees`); (k,) in epoch order."""
    s = np.asarray(sigma_r_n, dtype=float)
    e = np.asarray(dr_n, dtype=float)
    ok = np.all(np.isfinite(s) & (s > 0) & np.isfinite(e), axis=1)
    return np.sum((e[ok] / s[ok]) ** 2, axis=1)


def position_nees(dr_n: np.ndarray, sigma_r_n: np.ndarray,
                  confidence: float = NEES_CONFIDENCE) -> dict:
    """Position normalised estimation error squared and its chi-square bands.

    NEES_k = sum_i (dr_i / sigma_i)^2 over north, east, down, from the 1-sigma columns (the
    trajectory carries no cross-covariances, so the covariance is taken as diagonal).  For a
    consistent estimator NEES_k ~ chi-square(3): the per-epoch band holds ``confidence`` of
    the epochs; the band of the mean holds the mean of N *independent* epochs (successive
    epochs of a filter are correlated, so it is a lower bound on the spread).
    """
    return nees_summary(nees_values(dr_n, sigma_r_n), confidence)


def nees_summary(nees: np.ndarray, confidence: float = NEES_CONFIDENCE) -> dict:
    """The dict of :func:`position_nees` from the NEES values of :func:`nees_values`."""
    from insproc.stats import chi2_ppf

    dof = 3
    lo_p, hi_p = (1.0 - confidence) / 2.0, (1.0 + confidence) / 2.0
    lo, hi = (float(x) for x in chi2_ppf([lo_p, hi_p], dof))
    n = int(nees.size)
    out: dict[str, Any] = {"dof": dof, "epochs": n, "expected_mean": float(dof),
                           "confidence": confidence, "epoch_band": [lo, hi]}
    if n == 0:
        out.update(mean=None, median=None, fraction_inside_epoch_band=None,
                   fraction_above_epoch_band=None, mean_band_independent=None)
        return out
    m_lo, m_hi = (float(x) / n for x in chi2_ppf([lo_p, hi_p], dof * n))
    out.update(mean=float(nees.mean()), median=float(np.median(nees)),
               fraction_inside_epoch_band=float(np.mean((nees >= lo) & (nees <= hi))),
               fraction_above_epoch_band=float(np.mean(nees > hi)),
               mean_band_independent=[m_lo, m_hi])
    return out


def window_stats(time: np.ndarray, dr_n: np.ndarray, dv_n: np.ndarray | None,
                 d_euler: np.ndarray | None, start: float, end: float) -> dict:
    """Errors inside one window ``start <= t <= end`` (an outage): horizontal RMS, CEP50/95,
    maximum and the value at the window's last epoch, vertical, velocity and yaw maxima
    (None for a reference without velocity or attitude)."""
    mask = (time >= start) & (time <= end)
    n = int(mask.sum())
    out: dict[str, Any] = {"start_s": float(start), "end_s": float(end),
                           "duration_s": float(end - start), "epochs": n}
    if n == 0:
        out.update(horizontal=horizontal_stats(np.empty(0)), horizontal_end_m=None,
                   vertical_max_abs_m=None, velocity_horizontal_max_m_s=None, yaw_max_abs_deg=None,
                   covered_s=0.0)
        return out
    t = time[mask]
    hor = np.hypot(dr_n[mask, 0], dr_n[mask, 1])
    out.update(
        covered_s=float(t[-1] - t[0]),
        horizontal=horizontal_stats(hor),
        horizontal_end_m=float(hor[-1]),
        vertical_max_abs_m=float(np.abs(dr_n[mask, 2]).max()),
        velocity_horizontal_max_m_s=None if dv_n is None else
        float(np.hypot(dv_n[mask, 0], dv_n[mask, 1]).max()),
        yaw_max_abs_deg=None if d_euler is None else float(np.abs(d_euler[mask, 2]).max() * _DEG),
    )
    return out


# ============================================================================================
# the comparison


@dataclass(frozen=True, eq=False)
class Comparison:
    """A trajectory compared with a reference at the common epochs.

    Attributes
    ----------
    time : (n,) float64
        Compared epochs [s]: the trajectory's, or a positions-only reference's.
    dr_n : (n, 3) float64
        Position error north, east, down [m] (trajectory - reference).
    dv_n : (n, 3) float64 or None
        Velocity error NED [m/s]; None against a positions-only reference.
    d_euler : (n, 3) float64 or None
        Roll, pitch, yaw error [rad], roll and yaw wrapped to [-pi, pi); None against a
        positions-only reference.
    sigma_r_n, sigma_v_n, sigma_euler : (n, 3) float64 or None
        The trajectory's 1-sigma at the compared epochs [m, m/s, rad].
    outages : tuple of (start, end)
        Windows evaluated separately [s].
    info : dict
        How the comparison was made (spans, overlap, reference point), JSON-ready.
    stats : dict
        The statistics, JSON-ready (units in the keys).
    """

    time: np.ndarray
    dr_n: np.ndarray
    dv_n: np.ndarray | None
    d_euler: np.ndarray | None
    sigma_r_n: np.ndarray | None
    sigma_v_n: np.ndarray | None
    sigma_euler: np.ndarray | None
    outages: tuple[tuple[float, float], ...] = ()
    info: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def horizontal_m(self) -> np.ndarray:
        """Horizontal position error magnitude [m], (n,)."""
        return np.hypot(self.dr_n[:, 0], self.dr_n[:, 1])

    def to_dict(self, arrays: bool = False) -> dict:
        """JSON-ready dict: ``info`` and ``stats``, and with ``arrays`` every error series
        (SI, NaN as None)."""
        out: dict[str, Any] = {"info": self.info, "stats": self.stats}
        if arrays:
            def col(a):
                return [finite_or_none(x) for x in np.asarray(a, dtype=float).ravel()]
            out["arrays"] = {"time_s": col(self.time)}
            for name, a in (("dr_n_m", self.dr_n), ("dv_n_m_s", self.dv_n),
                            ("d_euler_rad", self.d_euler), ("sigma_r_n_m", self.sigma_r_n),
                            ("sigma_v_n_m_s", self.sigma_v_n), ("sigma_euler_rad", self.sigma_euler)):
                if a is not None:
                    out["arrays"][name] = [col(a[:, i]) for i in range(3)]
        return out


def normalise_windows(outages: Iterable[Sequence[float]]) -> tuple[tuple[float, float], ...]:
    """Outage windows as sorted ``(start, end)`` float pairs; DataError unless start < end."""
    windows = []
    for w in outages:
        a, b = (float(x) for x in w)
        if not (math.isfinite(a) and math.isfinite(b)) or b <= a:
            raise DataError(f"outage window ({a}, {b}) is not START < END")
        windows.append((a, b))
    return tuple(sorted(windows))


def _span(t: np.ndarray) -> str:
    return f"{t[0]:.3f} .. {t[-1]:.3f} s"


def compare(
    trajectory: Trajectory,
    reference: Trajectory,
    *,
    outages: Iterable[Sequence[float]] = (),
    l_ba_b: Sequence[float] | None = None,
    min_overlap: float = DEFAULT_MIN_OVERLAP,
    max_gap_s: float | None = None,
) -> Comparison:
    """Compare a trajectory with a reference (see the module docstring).

    Parameters
    ----------
    trajectory : Trajectory
        The solution under test; its sigma columns, when present, give the consistency.
    reference : Trajectory or GnssData
        The reference, at the IMU, or at the GNSS antenna when ``l_ba_b`` is given; a
        positions-only reference (GnssData) is compared by :func:`compare_positions`.
    outages : iterable of (start, end)
        Windows [s] evaluated separately (GNSS outages).
    l_ba_b : (3,) array_like, optional
        Lever arm from the IMU to the antenna, body FRD [m]: the reference positions and
        velocities are the antenna's and are moved to the IMU through the reference attitude
        (through the solution's attitude for a positions-only reference).
    min_overlap : float
        Smallest fraction of the trajectory's epochs that must be compared, in [0, 1].
    max_gap_s : float, optional
        Widest reference interval interpolated across [s] (default :data:`GAP_FACTOR` median
        reference intervals).

    Returns
    -------
    Comparison

    Raises
    ------
    DataError
        The reference has fewer than two epochs, the two do not overlap in time, or they
        overlap on less than ``min_overlap`` of the trajectory's epochs.
    """
    if isinstance(reference, ReferencePieces):
        reference = reference.whole()
    if not isinstance(reference, Trajectory):
        return compare_positions(trajectory, reference, outages=outages, l_ba_b=l_ba_b,
                                 min_overlap=min_overlap, max_gap_s=max_gap_s)
    builder = ComparisonBuilder(reference, len(trajectory), outages=outages, l_ba_b=l_ba_b,
                                min_overlap=min_overlap, max_gap_s=max_gap_s)
    if len(trajectory) == 0:
        raise DataError("the trajectory has no epochs", trajectory.source)
    builder.add(trajectory)
    return builder.finish()


class ReferencePieces:
    """A full reference in consecutive pieces (:func:`insproc.io.csv.read_trajectory_pieces`),
    for :class:`ComparisonBuilder`, which lets each piece go once the trajectory has passed
    it (:meth:`release_before`): a long truth is then never whole in memory beside the
    comparison's arrays.  It answers as a :class:`~insproc.timeseries.Trajectory` would for
    ``len``, ``time``, ``source``, ``take`` (a slice) and, while no piece is let go, the
    other fields (each a concatenation)."""

    def __init__(self, pieces: Sequence[Trajectory]) -> None:
        if not pieces:
            raise ValueError("no pieces")
        self.pieces: list[Trajectory | None] = list(pieces)
        self.starts = np.cumsum([0] + [len(q) for q in pieces])
        self.time = np.concatenate([q.time for q in pieces])
        self.time.flags.writeable = False
        self.source = pieces[0].source

    def __len__(self) -> int:
        return int(self.time.size)

    def _field(self, name: str) -> Any:
        return None if getattr(self._first(), name) is None else getattr(self.whole(), name)

    def _first(self) -> Trajectory:
        if self.pieces[0] is None:
            raise ValueError("the reference's first rows were let go (ReferencePieces)")
        return self.pieces[0]

    L_b = property(lambda self: self._field("L_b"))
    lambda_b = property(lambda self: self._field("lambda_b"))
    h_b = property(lambda self: self._field("h_b"))
    v_eb_n = property(lambda self: self._field("v_eb_n"))
    C_b_n = property(lambda self: self._field("C_b_n"))
    sigma_r_n = property(lambda self: self._field("sigma_r_n"))
    sigma_v_n = property(lambda self: self._field("sigma_v_n"))
    sigma_euler = property(lambda self: self._field("sigma_euler"))
    extra = property(lambda self: self.whole().extra)

    def whole(self) -> Trajectory:
        """The reference as one Trajectory (ValueError once a piece was let go)."""
        return self.take(slice(None))

    def take(self, index: slice) -> Trajectory:
        """The rows of ``index`` (a slice, any step) as one Trajectory of copies."""
        if not isinstance(index, slice):
            raise TypeError("ReferencePieces.take takes a slice")
        start, stop, step = index.indices(len(self))
        parts = []
        for k, piece in enumerate(self.pieces):
            s0, s1 = int(self.starts[k]), int(self.starts[k + 1])
            lo, hi = max(start, s0), min(stop, s1)
            if lo >= hi:
                continue
            first = start + -(-(lo - start) // step) * step     # the first row of the step
            if first >= hi:
                continue
            if piece is None:
                raise ValueError("rows of the reference already let go were asked for "
                                 "(ReferencePieces)")
            parts.append(piece.take(slice(first - s0, hi - s0, step)))
        if not parts:
            return self._first().take(slice(0, 0))
        return Trajectory.concatenate(parts)

    def release_before(self, row: int) -> None:
        """Let go of the pieces that end at or before ``row``."""
        for k in range(len(self.pieces)):
            if self.starts[k + 1] <= row:
                self.pieces[k] = None
            else:
                break


class ComparisonBuilder:
    """:func:`compare` of a trajectory given piece by piece (a long trajectory rendered in
    chunks, never whole in memory): :meth:`add` each piece in time order, then :meth:`finish`.

    Each piece is compared at its epochs that the reference covers (:func:`overlap_index`,
    an epoch-wise test), against the reference interpolated there from the slice of the
    reference around the piece (the same values as from the whole reference; a longitude
    that wraps at +-180 deg before the slice may differ in the last bit).  The errors are
    kept in float64; the trajectory's sigmas are kept in ``sigma_dtype`` (float32 halves
    their memory: they then serve the figures only), while the consistency counts and the
    NEES values are taken from each piece's float64 sigmas, so that the statistics are those
    of the whole trajectory to the bit.

    Parameters
    ----------
    reference : Trajectory
        See :func:`compare`.
    rows : int
        The trajectory's length (an upper bound on the compared epochs; the arrays are
        allocated once).
    outages, l_ba_b, min_overlap, max_gap_s :
        See :func:`compare`.
    sigma_dtype : numpy dtype
        Type of the kept sigma arrays.
    """

    def __init__(self, reference: Trajectory, rows: int, *, outages: Iterable[Sequence[float]] = (),
                 l_ba_b: Sequence[float] | None = None, min_overlap: float = DEFAULT_MIN_OVERLAP,
                 max_gap_s: float | None = None, sigma_dtype=np.float64) -> None:
        if not 0.0 <= min_overlap <= 1.0:
            raise ValueError(f"min_overlap must be in [0, 1], not {min_overlap!r}")
        self.windows = normalise_windows(outages)
        if len(reference) < 2:
            raise DataError("the reference has fewer than two epochs", reference.source)
        self.reference, self.l_ba_b, self.min_overlap = reference, l_ba_b, float(min_overlap)
        if l_ba_b is not None and isinstance(reference, ReferencePieces):
            reference = reference.whole()
        self.ref = reference if l_ba_b is None else reference_at_imu(reference, l_ba_b)
        rt = self.ref.time
        self.max_gap_s = GAP_FACTOR * float(np.median(np.diff(rt))) if max_gap_s is None \
            else max_gap_s
        self.rows, self.sigma_dtype = int(rows), sigma_dtype
        self.n_traj = 0             # trajectory epochs seen
        self.n = 0                  # compared epochs kept
        self.span = None            # first and last trajectory epoch [s]
        self.arrays: dict[str, np.ndarray | None] | None = None
        self.counts: dict[str, list] = {}
        self.nees: list[np.ndarray] = []
        self._whole: Trajectory | None = None

    def _allocate(self, piece: Trajectory) -> None:
        m = self.rows
        self.arrays = {"time": np.empty(m), "dr_n": np.empty((m, 3)), "dv_n": np.empty((m, 3)),
                       "d_euler": np.empty((m, 3))}
        for name in ("sigma_r_n", "sigma_v_n", "sigma_euler"):
            self.arrays[name] = None if getattr(piece, name) is None else \
                np.empty((m, 3), dtype=self.sigma_dtype)
        for group in ("position", "velocity", "attitude"):
            self.counts[group] = [[0, [0] * len(SIGMA_LEVELS)] for _ in range(3)]

    def add(self, piece: Trajectory) -> None:
        """Compare the next piece (its epochs after those of the pieces before)."""
        n_piece = len(piece)
        if n_piece == 0:
            return
        if self.span is None:
            self.span = [float(piece.time[0]), float(piece.time[-1])]
        self.span[1] = float(piece.time[-1])
        self.n_traj += n_piece
        rt = self.ref.time
        idx = overlap_index(piece.time, rt, self.max_gap_s)
        if idx.size == 0:
            return
        if self.arrays is None:
            self._allocate(piece)
            if idx.size == n_piece == self.rows:    # the whole trajectory in one piece:
                self._whole = piece                 # its own time and sigma arrays
                for name in ("time", "sigma_r_n", "sigma_v_n", "sigma_euler"):
                    self.arrays[name] = getattr(piece, name)
        part = piece.take(idx) if idx.size != n_piece else piece
        t = part.time
        lo = int(np.clip(np.searchsorted(rt, t[0], side="right") - 1, 0, rt.size - 2))
        hi = int(np.clip(np.searchsorted(rt, t[-1], side="right") - 1, 0, rt.size - 2))
        ref = self.ref if lo == 0 and hi + 2 >= rt.size and isinstance(self.ref, Trajectory) \
            else self.ref.take(slice(lo, min(hi + 3, rt.size)))
        ref_i = interpolate_trajectory(ref, t)
        if isinstance(self.ref, ReferencePieces):   # the pieces behind this one: let go
            self.ref.release_before(lo)
        dr = ned_position_error(part.L_b, part.lambda_b, part.h_b, ref_i.L_b, ref_i.lambda_b,
                                ref_i.h_b)
        dv = part.v_eb_n - ref_i.v_eb_n
        de = euler_error(part.C_b_n, ref_i.C_b_n)
        a, b = self.n, self.n + t.size
        if b > self.rows:
            raise ValueError(f"more than the {self.rows} rows announced")
        out = self.arrays
        whole = self._whole is piece
        if not whole:
            out["time"][a:b] = t
        out["dr_n"][a:b], out["dv_n"][a:b], out["d_euler"][a:b] = dr, dv, de
        for group, err, name in (("position", dr, "sigma_r_n"), ("velocity", dv, "sigma_v_n"),
                                 ("attitude", de, "sigma_euler")):
            sig = getattr(part, name)
            if out[name] is None or sig is None:
                continue
            if not whole:
                out[name][a:b] = sig
            for i in range(3):
                n, c = inside_counts(err[:, i], sig[:, i])
                acc = self.counts[group][i]
                acc[0] += n
                acc[1] = [x + y for x, y in zip(acc[1], c)]
            if group == "position":
                self.nees.append(nees_values(dr, sig))
        self.n = b

    def finish(self, stats: bool = True) -> Comparison:
        """The :class:`Comparison` of the pieces added (DataError as :func:`compare`);
        ``stats=False``: without its statistics (``stats`` empty; :meth:`stats_of` gives
        them later, when the caller has let the reference go)."""
        ref, where = self.ref, self.reference.source
        if self.n_traj == 0:
            raise DataError("the trajectory has no epochs", None)
        span = f"{self.span[0]:.3f} .. {self.span[1]:.3f} s"
        fraction = self.n / self.n_traj
        if self.n == 0:
            raise DataError(
                f"the trajectory ({span}) and the reference "
                f"({_span(ref.time)}) do not overlap in time", where,
                hint="both files must use the same time base")
        if fraction < self.min_overlap:
            raise DataError(
                f"the reference covers {100 * fraction:.1f} % of the trajectory's epochs "
                f"(trajectory {span}, reference {_span(ref.time)}), "
                f"less than the required {100 * self.min_overlap:.0f} %", where,
                hint="check the time bases, or lower the required overlap (--min-overlap)")
        if self._whole is not None:
            arrays = dict(self.arrays)
        else:
            keep = self.n
            arrays = {k: None if v is None else (v[:keep] if keep > 0.9 * self.rows
                                                 else v[:keep].copy())
                      for k, v in self.arrays.items()}
        self.arrays = None
        t = arrays["time"]
        l_ba_b = self.l_ba_b
        info = {
            "trajectory_epochs": self.n_traj,
            "trajectory_span_s": list(self.span),
            "reference_epochs": len(self.reference),
            "reference_span_s": [float(self.reference.time[0]), float(self.reference.time[-1])],
            "reference_rate_hz": float(1.0 / np.median(np.diff(self.reference.time))),
            "compared_epochs": int(self.n),
            "compared_span_s": [float(t[0]), float(t[-1])],
            "overlap_fraction": float(fraction),
            "min_overlap": float(self.min_overlap),
            "reference_point": "imu" if l_ba_b is None else "antenna",
            "lever_arm_b_m": None if l_ba_b is None else [float(x) for x in np.ravel(l_ba_b)],
            "lever_arm_attitude": None if l_ba_b is None else "reference",
            "reference_kind": "full",
            "compared_at": "trajectory epochs",
            "interpolation": "reference at the trajectory epochs: Hermite position, linear "
                             "velocity, rotation-vector attitude",
            "error_sign": "trajectory - reference",
        }
        comp = Comparison(time=t, dr_n=arrays["dr_n"], dv_n=arrays["dv_n"],
                          d_euler=arrays["d_euler"], sigma_r_n=arrays["sigma_r_n"],
                          sigma_v_n=arrays["sigma_v_n"], sigma_euler=arrays["sigma_euler"],
                          outages=self.windows, info=info)
        consistency = {}
        for group, axes, name in (("position", _AXES_NED, "sigma_r_n"),
                                  ("velocity", _AXES_NED, "sigma_v_n"),
                                  ("attitude", _AXES_EULER, "sigma_euler")):
            consistency[group] = None if arrays[name] is None else {
                axis: inside_fractions(*self.counts[group][i]) for i, axis in enumerate(axes)}
        consistency["position_nees"] = None if arrays["sigma_r_n"] is None else nees_summary(
            np.concatenate(self.nees) if self.nees else np.empty(0))
        self.nees = []
        self.consistency = consistency
        if stats:
            object.__setattr__(comp, "stats", error_stats(comp, consistency))
        return comp

    def stats_of(self, comp: Comparison) -> Comparison:
        """``comp`` (from ``finish(stats=False)``) with its statistics."""
        object.__setattr__(comp, "stats", error_stats(comp, self.consistency))
        return comp


def error_stats(comp: Comparison, consistency: dict | None = None) -> dict:
    """The statistics dictionary of a comparison (see :class:`Comparison`).

    ``consistency``: the per-axis inside-sigma fractions and the position NEES (keys
    ``position``, ``velocity``, ``attitude``, ``position_nees``) when already computed (by
    :class:`ComparisonBuilder`, from the full-precision sigmas); else from the comparison's
    sigma arrays."""
    dr, dv, de = comp.dr_n, comp.dv_n, comp.d_euler
    position = {name: axis_stats(dr[:, i], "m") for i, name in enumerate(_AXES_NED)}
    position["horizontal"] = horizontal_stats(comp.horizontal_m)
    position["vertical"] = axis_stats(-dr[:, 2], "m")  # height error, up positive
    position["3d"] = horizontal_stats(np.linalg.norm(dr, axis=1))
    velocity = attitude = None
    if dv is not None:
        velocity = {name: axis_stats(dv[:, i], "m_s") for i, name in enumerate(_AXES_NED)}
        velocity["horizontal"] = horizontal_stats(np.hypot(dv[:, 0], dv[:, 1]), "m_s")
    if de is not None:
        attitude = {name: axis_stats(de[:, i], "deg", _DEG) for i, name in enumerate(_AXES_EULER)}

    outages = [dict(index=k + 1, **window_stats(comp.time, dr, dv, de, a, b))
               for k, (a, b) in enumerate(comp.outages)]
    outside = None
    if comp.outages:
        keep = np.ones(len(comp), bool)
        for a, b in comp.outages:
            keep &= ~((comp.time >= a) & (comp.time <= b))
        outside = {"epochs": int(keep.sum()),
                   "horizontal": horizontal_stats(comp.horizontal_m[keep]),
                   "vertical": axis_stats(-dr[keep, 2], "m")}

    given = consistency
    consistency = {
        "levels": list(SIGMA_LEVELS),
        "expected": {f"within_{k}_sigma": EXPECTED_INSIDE[k] for k in SIGMA_LEVELS},
    }
    if given is not None:
        consistency.update({k: given[k] for k in ("position", "velocity", "attitude",
                                                   "position_nees")})
    else:
        for group, err, sig, axes in (("position", dr, comp.sigma_r_n, _AXES_NED),
                                      ("velocity", dv, comp.sigma_v_n, _AXES_NED),
                                      ("attitude", de, comp.sigma_euler, _AXES_EULER)):
            consistency[group] = None if sig is None or err is None else {
                name: inside_sigma(err[:, i], sig[:, i]) for i, name in enumerate(axes)}
        consistency["position_nees"] = None if comp.sigma_r_n is None else \
            position_nees(dr, comp.sigma_r_n)
    out = {"position": position, "velocity": velocity, "attitude": attitude,
           "outages": outages, "outside_outages": outside, "consistency": consistency}
    omitted = comp.info.get("omitted")
    if omitted:
        out["omitted"] = dict(omitted)
    return out


#: Fix quality code of an RTK fixed solution (the data contract's ``fix``).
RTK_FIXED = 4
#: Why the velocity and attitude errors are missing against a positions-only reference.
OMITTED_POSITIONS_ONLY = {
    "velocity": "the reference has positions only: no velocity errors",
    "attitude": "the reference has positions only: no attitude errors",
}


def reference_gaps(time: np.ndarray, max_gap_s: float | None = None) -> list[list[float]]:
    """``[start, end]`` of every interval of a series wider than ``max_gap_s`` [s] (default
    :data:`GAP_FACTOR` median intervals)."""
    t = np.asarray(time, dtype=float)
    if t.size < 2:
        return []
    dt = np.diff(t)
    limit = GAP_FACTOR * float(np.median(dt)) if max_gap_s is None else float(max_gap_s)
    k = np.flatnonzero(dt > limit)
    return [[float(t[i]), float(t[i + 1])] for i in k]


def compare_positions(
    trajectory: Trajectory,
    reference: Any,
    *,
    outages: Iterable[Sequence[float]] = (),
    l_ba_b: Sequence[float] | None = None,
    min_overlap: float = DEFAULT_MIN_OVERLAP,
    max_gap_s: float | None = None,
) -> Comparison:
    """Compare a trajectory with a positions-only reference at the reference's epochs.

    The solution is interpolated at each reference epoch inside its span
    (:func:`interpolate_trajectory`: Hermite position from the solution's velocity,
    rotation-vector attitude); a reference epoch inside a gap of the solution (an interval
    wider than :data:`GAP_FACTOR` median solution intervals) is left out, and nothing is
    interpolated across a gap of the reference since only its own epochs are compared.  With
    a lever arm the reference (the antenna's) is moved to the IMU through the solution's
    attitude at that epoch, r_b = r_a - C_b_n l_ba_b (:func:`positions_at_imu`).  A reference
    with a fix-quality column that has RTK fixed epochs among others is compared at its RTK
    fixed epochs only (float and single epochs are metres off; they become gaps).  Velocity
    and attitude errors are omitted: ``dv_n`` and ``d_euler`` are None, ``stats["velocity"]``
    and ``stats["attitude"]`` None, the reason in ``stats["omitted"]``.

    Parameters
    ----------
    trajectory : Trajectory
        The solution under test; its position sigmas, when present, interpolated linearly at
        the reference epochs, give the position consistency.
    reference : GnssData
        Reference positions (``time``, ``L_a``, ``lambda_a``, ``h_a``), at the IMU, or at the
        antenna when ``l_ba_b`` is given.
    outages, l_ba_b, min_overlap : see :func:`compare`
        ``min_overlap`` is the fraction of the trajectory's epochs inside the reference's
        covered spans (its intervals up to ``max_gap_s``).
    max_gap_s : float, optional
        Widest reference interval counted as covered [s] (default :data:`GAP_FACTOR` median
        reference intervals): it sets the coverage and the gaps the report lists.

    Returns
    -------
    Comparison
        At the compared reference epochs.

    Raises
    ------
    DataError
        Fewer than two reference epochs, no compared epoch, or less than ``min_overlap``
        coverage.
    """
    if not 0.0 <= min_overlap <= 1.0:
        raise ValueError(f"min_overlap must be in [0, 1], not {min_overlap!r}")
    windows = normalise_windows(outages)
    where = reference.source
    if len(reference) < 2:
        raise DataError("the reference has fewer than two epochs", where)
    if len(trajectory) < 2:
        raise DataError("the trajectory has fewer than two epochs", trajectory.source)
    fix_note = None
    fix = getattr(reference, "fix", None)
    if fix is not None and np.any(fix == RTK_FIXED) and not np.all(fix == RTK_FIXED):
        keep = fix == RTK_FIXED                     # float and single epochs become gaps
        fix_note = (f"RTK fixed epochs only: {int(keep.sum())} of {len(reference)} "
                    "(the others are left out as gaps)")
        if max_gap_s is None:                       # the gaps of the fixed epochs' own rate
            max_gap_s = GAP_FACTOR * float(np.median(np.diff(reference.time)))
        reference = reference.take(np.flatnonzero(keep))
        if len(reference) < 2:
            raise DataError("the reference has fewer than two RTK fixed epochs", where)
    rt = reference.time
    n_traj = len(trajectory)
    covered = overlap_index(trajectory.time, rt, max_gap_s)
    fraction = covered.size / n_traj
    idx = overlap_index(rt, trajectory.time)       # reference epochs the solution spans
    if idx.size == 0:
        raise DataError(
            f"the trajectory ({_span(trajectory.time)}) and the reference "
            f"({_span(rt)}) do not overlap in time", where,
            hint="both files must use the same time base")
    if fraction < min_overlap:
        raise DataError(
            f"the reference covers {100 * fraction:.1f} % of the trajectory's epochs "
            f"(trajectory {_span(trajectory.time)}, reference {_span(rt)}), "
            f"less than the required {100 * min_overlap:.0f} %", where,
            hint="check the time bases, or lower the required overlap (--min-overlap)")
    t = rt[idx]
    sol = interpolate_trajectory(trajectory, t)
    L_ref, lam_ref, h_ref = reference.L_a[idx], reference.lambda_a[idx], reference.h_a[idx]
    if l_ba_b is not None:
        L_ref, lam_ref, h_ref = positions_at_imu(L_ref, lam_ref, h_ref, sol.C_b_n, l_ba_b)
    dr = ned_position_error(sol.L_b, sol.lambda_b, sol.h_b, L_ref, lam_ref, h_ref)
    sigma_r_n = None
    if trajectory.sigma_r_n is not None:
        sigma_r_n = np.column_stack([np.interp(t, trajectory.time, trajectory.sigma_r_n[:, i])
                                     for i in range(3)])
    gaps = reference_gaps(rt, max_gap_s)
    info = {
        "trajectory_epochs": n_traj,
        "trajectory_span_s": [float(trajectory.time[0]), float(trajectory.time[-1])],
        "reference_epochs": len(reference),
        "reference_span_s": [float(rt[0]), float(rt[-1])],
        "reference_rate_hz": float(1.0 / np.median(np.diff(rt))),
        "reference_gaps_s": gaps,
        "compared_epochs": int(idx.size),
        "compared_span_s": [float(t[0]), float(t[-1])],
        "overlap_fraction": float(fraction),
        "min_overlap": float(min_overlap),
        "reference_point": "imu" if l_ba_b is None else "antenna",
        "lever_arm_b_m": None if l_ba_b is None else [float(x) for x in np.ravel(l_ba_b)],
        "lever_arm_attitude": None if l_ba_b is None else "solution",
        "reference_kind": "positions",
        "compared_at": "reference epochs",
        "interpolation": "solution at the reference epochs: Hermite position from the "
                         "solution velocity, rotation-vector attitude; never across a "
                         "reference gap",
        "reference_fix": fix_note or "all epochs",
        "omitted": dict(OMITTED_POSITIONS_ONLY),
        "error_sign": "trajectory - reference",
    }
    comp = Comparison(time=t, dr_n=dr, dv_n=None, d_euler=None, sigma_r_n=sigma_r_n,
                      sigma_v_n=None, sigma_euler=None, outages=windows, info=info)
    object.__setattr__(comp, "stats", error_stats(comp))
    return comp
