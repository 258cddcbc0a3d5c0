"""Allan deviation and the noise-model fit: against allantools (an independent oracle) and
on a simulated 2-hour static log with known white noise, bias random walk and Gauss-Markov
bias."""

import numpy as np
import pytest

from insproc.sensors.allan import fit_noise_model, gm_avar, overlapping_adev

allantools = pytest.importorskip("allantools")


def test_overlapping_adev_equals_allantools():
    rng = np.random.default_rng(1)
    x = rng.normal(size=20000) * 0.01 + np.cumsum(rng.normal(size=20000)) * 1e-5
    tau, adev, _ = overlapping_adev(x, 0.01)
    t2, ad2, _, _ = allantools.oadev(x, rate=100.0, data_type="freq", taus=tau)
    np.testing.assert_allclose(t2, tau)
    np.testing.assert_allclose(adev, ad2, rtol=1e-10)


def test_gauss_markov_allan_variance_limits():
    s, T = 2.0, 50.0
    tau = np.array([1e-4, 1e-2, 1e4, 1e6])
    av = gm_avar(tau, s, T)
    np.testing.assert_allclose(av[:2], 2 * s**2 / T * tau[:2] / 3, rtol=1e-3)   # random walk
    np.testing.assert_allclose(av[2:], 2 * s**2 * T / tau[2:], rtol=2e-2)       # white


@pytest.mark.parametrize("seed", [1, 4])
def test_fit_recovers_a_simulated_static_gyro(seed):
    """2 h at 100 Hz of white noise N (the angle random walk), a bias random walk K and a
    Gauss-Markov bias s, T: N within 10 %, the bias instability s within 30 % (the issue's
    figures); K, the least determined term in 2 h (a handful of clusters at the longest
    averaging times), within 50 %."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(seed)
    dt, n = 0.01, 720000
    N, K, s, T = 2e-4, 5e-6, 2e-4, 10.0
    white = rng.normal(size=n) * N / np.sqrt(dt)
    rw = np.cumsum(rng.normal(size=n)) * K * np.sqrt(dt)
    a = np.exp(-dt / T)
    gm = lfilter([1.0], [1.0, -a], rng.normal(size=n) * s * np.sqrt(1 - a * a))
    tau, adev, edf = overlapping_adev(white + rw + gm, dt)
    fit = fit_noise_model(tau, adev, edf)
    print(f"N {fit.noise / N:.3f}, K {fit.bias_random_walk / K:.3f}, s {fit.bias_instability / s:.3f}, "
          f"T {fit.bias_correlation_time / T:.3f} (fitted / true); residual {fit.residual_rms:.4f}")
    assert fit.noise == pytest.approx(N, rel=0.10)
    assert fit.bias_instability == pytest.approx(s, rel=0.30)
    assert fit.bias_random_walk == pytest.approx(K, rel=0.50)
