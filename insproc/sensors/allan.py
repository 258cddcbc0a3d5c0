"""Allan deviation of inertial sensors and the noise model it implies (Groves book sec. 4.4.3;
IEEE Std 952-1997 annex C).

:func:`overlapping_adev` computes the overlapping Allan deviation of a rate (or specific
force) record from its cumulative sum (the integrated angle or velocity), for averaging times
on a logarithmic grid, with the equivalent number of degrees of freedom for error bars.

:func:`fit_noise_model` fits the Allan variance of the error model insproc simulates and
filters with, term by term (IEEE 952):

    sigma^2(tau) = N^2 / tau                                  white noise (angle/velocity random walk)
                 + K^2 tau / 3                                in-run random walk (rate random walk)
                 + GM(tau; s, T)                              first-order Gauss-Markov bias
    GM(tau) = (2 s^2 T / tau) [1 - (T / (2 tau)) (3 - 4 e^(-tau/T) + e^(-2 tau/T))]

by weighted least squares on log sigma (each point weighted by its degrees of freedom), so
that N, K, the Gauss-Markov 1-sigma ``s`` (the "bias instability" of insproc's spec) and its
correlation time T come out together even where the terms overlap.  N is the datasheet noise
[unit/sqrt(s)], K the bias random walk [unit/s/sqrt(s)].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

__all__ = ["overlapping_adev", "AllanFit", "fit_noise_model", "gm_avar"]


def overlapping_adev(x: np.ndarray, dt: float, taus_per_decade: int = 8,
                     min_clusters: int = 9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Overlapping Allan deviation of one channel.

    Parameters
    ----------
    x : (n,) rate samples [unit] at interval ``dt`` [s]
    taus_per_decade : averaging times per decade (m = 1, ..., n // min_clusters)
    min_clusters : fewest independent clusters at the longest averaging time

    Returns
    -------
    tau : (k,) averaging times [s]; adev : (k,) [unit]; edf : (k,) equivalent degrees of
    freedom of each estimate (Greenhalgh's approximation for white noise, at least 1).
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    theta = np.r_[0.0, np.cumsum(x)] * dt            # integrated angle / velocity
    m_max = max(1, n // min_clusters)
    m = np.unique(np.round(np.logspace(0, np.log10(m_max), int(taus_per_decade * np.log10(max(m_max, 2))) + 1)).astype(int))
    tau = m * dt
    adev = np.empty(m.size)
    for i, mm in enumerate(m):
        d = theta[2 * mm:] - 2.0 * theta[mm:-mm] + theta[:-2 * mm]
        adev[i] = np.sqrt(np.sum(d * d) / (2.0 * tau[i] ** 2 * d.size))
    N = n + 1
    edf = (3.0 * (N - 1) / (2.0 * m) - 2.0 * (N - 2) / N) * 4.0 * m**2 / (4.0 * m**2 + 5.0)
    return tau, adev, np.maximum(edf, 1.0)


def gm_avar(tau: np.ndarray, s: float, T: float) -> np.ndarray:
    """Allan variance of a first-order Gauss-Markov process of 1-sigma s and correlation time T."""
    tau = np.asarray(tau, dtype=float)
    r = tau / T
    with np.errstate(divide="ignore", invalid="ignore"):
        full = (2.0 * s**2 / r) * (1.0 - (3.0 - 4.0 * np.exp(-r) + np.exp(-2.0 * r)) / (2.0 * r))
    return np.where(r < 1e-3, 2.0 * s**2 * r / 3.0, full)   # small tau: a random walk, 2 s^2 / T


@dataclass
class AllanFit:
    """Noise terms fitted to an Allan deviation curve.

    noise : white-noise density N [unit/sqrt(s)]; bias_random_walk : K [unit/s/sqrt(s)];
    bias_instability : Gauss-Markov 1-sigma s [unit]; bias_correlation_time : T [s];
    minimum : (tau, adev) at the curve's minimum (the classic "bias instability" reading is
    adev_min / 0.664 for a flicker floor); residual_rms : of log10(adev) [-].
    """

    noise: float
    bias_random_walk: float
    bias_instability: float
    bias_correlation_time: float
    minimum: tuple[float, float]
    residual_rms: float


def fit_noise_model(tau: np.ndarray, adev: np.ndarray, edf: np.ndarray | None = None) -> AllanFit:
    """Fit white noise, bias random walk and a Gauss-Markov bias to an Allan deviation curve."""
    tau = np.asarray(tau, dtype=float)
    adev = np.asarray(adev, dtype=float)
    w = np.sqrt(np.ones_like(tau) if edf is None else np.asarray(edf, dtype=float))
    k_min = int(np.argmin(adev))
    N0 = adev[0] * np.sqrt(tau[0])
    K0 = max(adev[-1] * np.sqrt(3.0 / tau[-1]), 1e-30)
    s0 = max(adev[k_min] / 0.62, 1e-30)
    T0 = max(tau[k_min] / 1.89, tau[0])

    def model(p):
        N, K, s, T = np.exp(p)
        return N**2 / tau + K**2 * tau / 3.0 + gm_avar(tau, s, T)

    def resid(p):
        return w * 0.5 * (np.log10(model(p)) - 2.0 * np.log10(adev))

    best = None
    for K_start in (K0, K0 * 1e-3):
        for s_start in (s0, s0 * 1e-2):
            p0 = np.log([N0, K_start, s_start, T0])
            lo = np.log([N0 * 1e-3, 1e-30, 1e-30, tau[0] / 10.0])
            hi = np.log([N0 * 1e3, K0 * 1e3, s0 * 1e3, tau[-1] * 10.0])
            res = least_squares(resid, np.clip(p0, lo + 1e-9, hi - 1e-9), bounds=(lo, hi),
                                x_scale="jac")
            if best is None or res.cost < best.cost:
                best = res
    N, K, s, T = np.exp(best.x)
    rms = float(np.sqrt(np.mean((0.5 * (np.log10(model(best.x)) - 2.0 * np.log10(adev))) ** 2)))
    return AllanFit(noise=float(N), bias_random_walk=float(K), bias_instability=float(s),
                    bias_correlation_time=float(T), minimum=(float(tau[k_min]), float(adev[k_min])),
                    residual_rms=rms)
