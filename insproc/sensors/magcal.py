"""Hard- and soft-iron calibration of a magnetometer from a "swinging" log (ellipsoid fit).

Groves book sec. 6.1.1: the measured flux density is ``m = (I + S) u + b`` with ``u`` the
Earth's field in body axes (|u| = F, the field intensity), ``S`` the soft-iron (scale-factor
and cross-coupling) matrix and ``b`` the hard-iron offset.  Turned through many orientations
the measurements lie on the ellipsoid ``(m - b)^T M (m - b) = 1`` with
``M = ((I + S)(I + S)^T)^-1 / F^2``.

:func:`fit_ellipsoid` finds it by linear least squares on the general quadric
``m^T Q m + p^T m + c = 0`` (the smallest right singular vector of the design matrix, after
centring and scaling the data); :func:`calibrate` turns it into ``b`` and a symmetric
``S = sqrtm(M^-1) / F - I`` (only ``(I + S)(I + S)^T`` is observable; a symmetric soft-iron matrix
is the physical case) with ``F`` the model intensity when given, else the scale that makes
``det(I + S) = 1``.
The quality figures are the RMS of ``|calibrated| / F - 1`` and the orientation coverage: the
eigenvalues of the scatter matrix of the calibrated unit vectors (1/3 each for a full sphere);
a log whose smallest eigenvalue is below ``min_coverage`` (the directions fill little more
than a plane) is refused, since the ellipsoid is then not determined along that axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MagCalibration", "fit_ellipsoid", "calibrate", "MIN_COVERAGE"]

#: Smallest eigenvalue of the unit-direction scatter matrix accepted (a sphere gives 1/3).
MIN_COVERAGE = 0.05


def fit_ellipsoid(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre ``b`` (3,) and shape ``M`` (3, 3) of the ellipsoid ``(m - b)^T M (m - b) = 1``.

    Raises ValueError when fewer than 9 samples or when the fit is not an ellipsoid.
    """
    m = np.asarray(m, dtype=float)
    if m.ndim != 2 or m.shape[1] != 3 or m.shape[0] < 9:
        raise ValueError("an ellipsoid fit needs at least 9 samples of 3 components")
    mu = m.mean(axis=0)
    scale = float(np.sqrt(np.mean(np.sum((m - mu) ** 2, axis=1)))) or 1.0
    x, y, z = ((m - mu) / scale).T
    D = np.column_stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z, x, y, z, np.ones_like(x)])
    _, _, Vt = np.linalg.svd(D, full_matrices=False)
    a, b_, c, d, e, f, g, h, i, j = Vt[-1]
    Q = np.array([[a, d, e], [d, b_, f], [e, f, c]])
    p = np.array([g, h, i])
    if np.linalg.det(Q) < 0:                      # the sign of a quadric is free
        Q, p, j = -Q, -p, -j
    w = np.linalg.eigvalsh(Q)
    if not np.all(w > 0):
        raise ValueError("the samples do not lie on an ellipsoid")
    centre = -0.5 * np.linalg.solve(Q, p)
    k = float(centre @ Q @ centre - j)
    if k <= 0:
        raise ValueError("the samples do not lie on an ellipsoid")
    M = Q / k
    return mu + scale * centre, M / scale**2


@dataclass
class MagCalibration:
    """hard_iron b [T] (3,); soft_iron S [-] (3, 3); intensity F [T] used for the scale;
    residual: RMS of |calibrated| / F - 1 [-]; coverage: eigenvalues of the unit-direction
    scatter (ascending, sum 1); samples: count."""

    hard_iron: np.ndarray
    soft_iron: np.ndarray
    intensity: float
    residual: float
    coverage: np.ndarray
    samples: int


def calibrate(m: np.ndarray, intensity: float | None = None,
              min_coverage: float = MIN_COVERAGE) -> MagCalibration:
    """Hard- and soft-iron calibration from magnetometer samples over many orientations.

    Parameters
    ----------
    m : (n, 3) measured flux density [T]
    intensity : float, optional
        The Earth's field intensity there [T] (World Magnetic Model); default: the fitted
        mean radius (the soft-iron scale is then relative).
    min_coverage : float
        Refuse (ValueError) below this smallest eigenvalue of the direction scatter.
    """
    from scipy.linalg import sqrtm

    m = np.asarray(m, dtype=float)
    m = m[np.all(np.isfinite(m), axis=1)]
    # coverage before the fit: a log turned about one axis only lies on a circle
    d = m - m.mean(axis=0)
    d = d[np.linalg.norm(d, axis=1) > 0]
    pre = np.sort(np.linalg.eigvalsh((d / np.linalg.norm(d, axis=1)[:, None]).T
                                     @ (d / np.linalg.norm(d, axis=1)[:, None]) / max(len(d), 1)))
    if len(d) < 9 or pre[0] < min_coverage:
        raise ValueError(f"the log covers too few orientations (direction scatter eigenvalues "
                         f"{', '.join(f'{c:.3f}' for c in pre)}; at least {min_coverage:g} needed "
                         "in every direction): turn the sensor through all attitudes")
    b, M = fit_ellipsoid(m)
    A = np.real(sqrtm(np.linalg.inv(M)))           # F (I + S), symmetric
    A = 0.5 * (A + A.T)
    u_unit = np.linalg.solve(A, (m - b).T).T       # u / F: |u_unit| ~ 1
    # without the model's intensity the scale is taken so that det(I + S) = 1
    F = float(intensity) if intensity is not None else float(np.cbrt(np.linalg.det(A)))
    S = A / F - np.eye(3)
    u = u_unit / np.linalg.norm(u_unit, axis=1)[:, None]
    cov = np.sort(np.linalg.eigvalsh(u.T @ u / u.shape[0]))
    if cov[0] < min_coverage:
        raise ValueError(f"the log covers too few orientations (direction scatter eigenvalues "
                         f"{', '.join(f'{c:.3f}' for c in cov)}; at least {min_coverage:g} needed "
                         "in every direction): turn the sensor through all attitudes")
    residual = float(np.sqrt(np.mean((np.linalg.norm(u_unit, axis=1) - 1.0) ** 2)))
    return MagCalibration(hard_iron=b, soft_iron=S, intensity=F, residual=residual,
                          coverage=cov, samples=int(m.shape[0]))
