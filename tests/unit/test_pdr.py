"""Pedestrian dead reckoning, piece by piece, on synthetic signals with known answers."""

import numpy as np
import pytest

from insproc.attitude import euler_to_dcm
from insproc.errors import ConfigError
from insproc.nav import pdr
from insproc.pipeline.config import resolve_config
from insproc.pipeline.pdr import step_model_from_config

G = 9.80665
RATE = 100.0
#: a detected peak is within one sample of the synthetic one [s]
ATOL_T_S = 1.0 / RATE + 1e-9


def walking_signal(rng=None, f_step=1.8, A=2.5, bouts=((2.0, 20), (15.0, 20)),
                   duration=27.0, noise=0.0):
    """|f| = g - A cos(2 pi f (t - t_b)) over each bout (t_b, number of steps): from a trough
    to a trough, peaks at t_b + (k + 1/2) / f; g at rest; the specific force is vertical
    (level body)."""
    t = np.arange(0.0, duration, 1.0 / RATE)
    a = np.zeros(t.size)
    peaks = []
    for t0, n in bouts:
        t1 = t0 + n / f_step
        sel = (t >= t0) & (t <= t1)
        a[sel] = -A * np.cos(2 * np.pi * f_step * (t[sel] - t0))
        peaks.append(t0 + (np.arange(n) + 0.5) / f_step)
    f = np.zeros((t.size, 3))
    f[:, 2] = -(G + a)
    if noise:
        f += noise * rng.normal(size=f.shape)
    return t, f, np.concatenate(peaks)


def test_peaks_are_the_steps():
    t, f, peaks = walking_signal()
    steps = pdr.detect_steps(t, f, pdr.DetectorSettings(g=G))
    assert len(steps) == peaks.size
    np.testing.assert_allclose(steps.time, peaks, atol=ATOL_T_S)


def test_noise_and_rest_give_no_steps(rng):
    t = np.arange(0.0, 60.0, 1.0 / RATE)
    f = np.zeros((t.size, 3))
    f[:, 2] = -G
    f += 0.1 * rng.normal(size=f.shape)          # consumer accelerometer noise, 100 Hz
    assert len(pdr.detect_steps(t, f)) == 0


def test_a_double_hump_is_one_step():
    """Two peaks with no valley between them (heel strike and push-off of one step)."""
    t = np.arange(0.0, 10.0, 1.0 / RATE)
    f_step = 1.5
    ph = (t * f_step) % 1.0
    a = 2.0 * np.exp(-((ph - 0.3) / 0.05) ** 2) + 1.8 * np.exp(-((ph - 0.45) / 0.05) ** 2) \
        - 1.0 * np.exp(-((ph - 0.8) / 0.08) ** 2)
    f = np.zeros((t.size, 3))
    f[:, 2] = -(G + a)
    steps = pdr.detect_steps(t, f, pdr.DetectorSettings(g=G, window_s=0.05))
    assert len(steps) == pytest.approx(10 * f_step, abs=1)
    np.testing.assert_allclose(np.diff(steps.time), 1.0 / f_step, atol=2 * ATOL_T_S)


def test_features_frequency_variance_and_bouts():
    t, f, peaks = walking_signal(f_step=2.0, A=2.0)
    steps = pdr.detect_steps(t, f, pdr.DetectorSettings(g=G))
    s = pdr.step_features(steps, t, f, max_interval_s=1.5)
    np.testing.assert_allclose(s.frequency, 2.0, rtol=0.03)
    assert list(np.unique(s.bout)) == [0, 1]
    first = np.flatnonzero(np.diff(np.concatenate([[-1], s.bout])) != 0)
    np.testing.assert_allclose(s.start[first], s.time[first] - 0.5, atol=0.02)
    # a cosine of amplitude A over one period: variance A^2 / 2 (inside the bouts)
    mid = s.sigma2_f[(s.time > 4) & (s.time < 9)]
    np.testing.assert_allclose(mid, 2.0**2 / 2, rtol=0.05)
    np.testing.assert_array_equal(s.dh, 0.0)


def test_height_change_and_classes():
    t, f, _ = walking_signal(f_step=1.6)
    climb = 0.27 * np.clip(t - 15.0, 0.0, 20 / 1.6)          # the second bout climbs stairs
    steps = pdr.step_features(pdr.detect_steps(t, f, pdr.DetectorSettings(g=G)), t, f,
                              height_time=t, height=climb)
    c = pdr.classify_steps(steps, has_height=True)
    assert np.all(c.kind[c.time > 15.7] == "stairs")
    assert np.all(c.kind[c.time < 15.0] == "walking")
    np.testing.assert_allclose(c.dh[c.time > 15.7], 0.27 / 1.6, rtol=0.03)
    fast = pdr.classify_steps(pdr.step_features(pdr.detect_steps(
        *walking_signal(f_step=2.9)[:2], pdr.DetectorSettings(g=G)), *walking_signal(f_step=2.9)[:2]))
    assert np.all(fast.kind == "running")


def synthetic_steps(rng, n=400, kind="walking"):
    """Steps of known frequency, variance and heading in bouts of 50."""
    T = 1.0 / rng.uniform(1.5, 2.2, n)
    time = 5.0 + np.cumsum(T) + 3.0 * (np.arange(n) // 50)
    start = time - T
    bout = np.arange(n) // 50
    s = pdr.Steps(time=time, index=np.arange(n), frequency=1.0 / T,
                  sigma2_f=rng.uniform(1.0, 8.0, n), dh=np.zeros(n), bout=bout, start=start,
                  kind=np.full(n, kind, dtype=object),
                  heading=np.radians(30.0) + 0.5 * np.sin(np.arange(n) / 40.0))
    return s


def test_step_length_model_eq_102():
    s = pdr.Steps(time=np.array([1.0, 2.0, 3.0]), index=np.arange(3),
                  frequency=np.array([1.5, 2.0, 3.0]), sigma2_f=np.array([1.0, 4.0, 20.0]),
                  dh=np.array([0.0, 0.17, 0.0]), kind=np.array(["walking", "stairs", "running"],
                                                              dtype=object))
    model = pdr.StepModel(coefficients={"walking": (0.2, 0.3, 0.01, 0.0),
                                        "stairs": (0.3, 0.0, 0.0, -0.1),
                                        "running": (0.5, 0.2, -0.005, 0.0)})
    got = pdr.step_lengths(s, model).length
    np.testing.assert_allclose(got, [0.2 + 0.45 + 0.01, 0.3 - 0.017, 0.5 + 0.6 - 0.1],
                               rtol=1e-12)
    fixed = pdr.step_lengths(s, pdr.StepModel.fixed(0.7))
    np.testing.assert_array_equal(fixed.length, 0.7)
    np.testing.assert_allclose(fixed.sigma_length, 0.07)


def gnss_for(steps, lengths, rate=1.0, sigma_v=0.0, rng=None):
    """GNSS velocities of a walker moving uniformly through each step along its heading."""
    tg = np.arange(steps.start[0], steps.time[-1], 1.0 / rate)
    k = np.searchsorted(steps.time, tg)
    inside = (k < len(steps)) & (tg > steps.start[np.minimum(k, len(steps) - 1)])
    kk = np.minimum(k, len(steps) - 1)
    speed = np.where(inside, lengths[kk] * steps.frequency[kk], 0.0)
    v = np.column_stack([speed * np.cos(steps.heading[kk]), speed * np.sin(steps.heading[kk]),
                         np.zeros(tg.size)])
    if sigma_v:
        v[:, :2] += sigma_v * rng.normal(size=(tg.size, 2))
    return tg, v


def test_fit_recovers_the_coefficients(rng):
    s = synthetic_steps(rng)
    truth = (0.15, 0.3, 0.004, 0.0)
    L = truth[0] + truth[1] * s.frequency + truth[2] * s.sigma2_f
    tg, v = gnss_for(s, L, rate=5.0)
    model = pdr.fit_step_model(s, tg, v, sigma_v=0.01, window_s=4.0)
    assert model.fitted["walking"] > 30
    np.testing.assert_allclose(model.coefficients["walking"][:3], truth[:3], rtol=0.05, atol=2e-4)
    est = pdr.step_lengths(s, model).length
    assert est.sum() == pytest.approx(L.sum(), rel=2e-3)
    # other motion types, without windows, keep the prior
    assert model.coefficients["running"] == pdr.PRIOR_COEFFICIENTS["running"]
    assert model.fitted["running"] == 0
    assert model.scale_sigma < 0.01


def test_fit_with_gnss_noise_gets_the_distance(rng):
    s = synthetic_steps(rng, n=800)
    L = 0.25 + 0.25 * s.frequency
    tg, v = gnss_for(s, L, sigma_v=0.2, rng=rng)
    prior = pdr.StepModel.fixed(0.6)
    prior = pdr.StepModel(coefficients={**pdr.PRIOR_COEFFICIENTS,
                                        "walking": (0.6, 0.0, 0.0, 0.0)})
    model = pdr.fit_step_model(s, tg, v, sigma_v=0.2, prior=prior)
    est = pdr.step_lengths(s, model).length
    assert abs(est.sum() / L.sum() - 1.0) < 0.01
    assert abs(est.sum() / L.sum() - 1.0) < 3.0 * model.scale_sigma + 1e-3


def test_heading_offset_from_gnss(rng):
    s = synthetic_steps(rng)
    L = np.full(len(s), 0.7)
    tg, v = gnss_for(s, L, rate=2.0)
    shifted = pdr.Steps(**{**s.__dict__, "heading": s.heading - np.radians(7.0)})
    assert pdr.gnss_heading_offset(shifted, tg, v) == pytest.approx(np.radians(7.0), abs=1e-3)


def test_gyro_heading_with_bias_from_rest_and_magnetometer():
    """Level body turning about the vertical; the gyro has a bias that the rests reveal."""
    t = np.arange(0.0, 120.0, 1.0 / RATE)
    rate_true = np.where((t > 10) & (t < 100), 0.02 * np.sin(0.1 * (t - 10)), 0.0)
    psi_true = 0.4 + np.concatenate([[0.0], np.cumsum(0.5 * (rate_true[1:] + rate_true[:-1])
                                                        / RATE)])
    bias = np.radians(200.0 / 3600.0)
    f = np.tile([0.0, 0.0, -G], (t.size, 1))
    w = np.zeros((t.size, 3))
    w[:, 2] = rate_true + bias
    still = (t < 10) | (t > 100)
    psi, sig = pdr.gyro_mag_heading(t, f, w, 0.4, stationary=still)
    assert np.abs(psi - psi_true).max() < np.radians(0.1)
    psi_nobias, _ = pdr.gyro_mag_heading(t, f, w, 0.4)
    assert np.abs(psi_nobias - psi_true).max() > np.radians(5.0)
    # a wrong start heading is pulled to the magnetic one (level: m_b = C_n_b m_n)
    tm = t[::5]
    m_n = np.array([20e-6, 0.0, 45e-6])
    C = euler_to_dcm(np.column_stack([0 * tm, 0 * tm, np.interp(tm, t, psi_true)]))
    m_b = np.einsum("nji,j->ni", C, m_n)
    psi_m, _ = pdr.gyro_mag_heading(t, f, w, 0.4 + np.radians(20.0), stationary=still,
                                    mag_time=tm, m_b=m_b, tau_s=5.0)
    assert np.abs(psi_m - psi_true)[t > 40].max() < np.radians(0.1)


def test_magnetic_heading_levelled():
    """Tilted body: the levelled heading is the yaw, plus the declination (eqs. 62-63)."""
    euler = np.array([[0.2, -0.1, 1.0], [-0.3, 0.25, -2.5]])
    C = euler_to_dcm(euler)
    m_n = np.array([18e-6, 0.0, 44e-6])
    m_b = np.einsum("nji,j->ni", C, m_n)
    down_b = C[:, 2, :]                            # row 3 of C_b_n: down resolved in b
    psi = pdr.magnetic_heading_b(m_b, down_b, np.radians(2.0))
    np.testing.assert_allclose(np.angle(np.exp(1j * (psi - euler[:, 2] - np.radians(2.0)))),
                               0.0, atol=1e-12)


def test_dead_reckoning_and_its_covariance():
    n, L = 100, 0.7
    s = pdr.Steps(time=np.arange(1.0, n + 1) * 0.5, index=np.arange(n),
                  start=np.arange(0.0, n) * 0.5 + 0.0, heading=np.zeros(n),
                  length=np.full(n, L), sigma_length=np.full(n, 0.03))
    sig_psi = np.radians(2.0)
    tk = pdr.dead_reckon(s, sigma_heading=np.full(n, sig_psi), heading_tau_s=1e9,
                         scale_sigma=0.02)
    np.testing.assert_allclose(tk.north, L * np.arange(1, n + 1), rtol=1e-12)
    np.testing.assert_allclose(tk.east, 0.0, atol=1e-12)
    D = L * n
    # a constant heading error turns the whole track; the scale error stretches it
    assert tk.sigma_e[-1] == pytest.approx(sig_psi * D, rel=1e-6)
    assert tk.sigma_n[-1] == pytest.approx(np.hypot(0.03 * np.sqrt(n), 0.02 * D), rel=1e-6)
    # positions between the events move through the step, rest between steps
    N, E, sn, _ = tk.at(np.array([0.25, 0.5, 0.75, 60.0]), s)
    np.testing.assert_allclose(N, [0.35, 0.7, 1.05, D])
    assert sn[0] < sn[1]


def test_circular_mean_across_pi():
    assert abs(np.angle(np.exp(1j * (pdr.circular_mean(np.radians([179.0, -179.0])) - np.pi)))) \
        < 1e-12


def test_step_model_from_config():
    m = step_model_from_config(resolve_config({"pdr": {"coefficients": {"walking": [0.1, 0.3]}}}))
    assert m.coefficients["walking"] == (0.1, 0.3, 0.0, 0.0)
    m = step_model_from_config(resolve_config({"pdr": {"step_model": "fixed",
                                                       "step_length": "75 cm"}}))
    assert m.coefficients["running"] == (0.75, 0.0, 0.0, 0.0)
    for bad, source in (({"hopping": [0.7]}, "pdr.coefficients.hopping"),
                        ({"walking": [0.7, "x"]}, "pdr.coefficients.walking"),
                        ({"walking": [1, 2, 3, 4, 5]}, "pdr.coefficients.walking")):
        with pytest.raises(ConfigError) as err:
            step_model_from_config(resolve_config({"pdr": {"coefficients": bad}}))
        assert err.value.source == source


def pendulum(f_step=1.8, amp=2.5, duration=20.0, t_walk=(2.0, 18.0), axis=(0.3, 0.9, 0.3),
             rng=None):
    """The rate of a limb swinging about one body axis at half the step frequency, its
    reversals (the limb at an extreme) at t_walk[0] + k / f_step."""
    t = np.arange(0.0, duration, 1.0 / RATE)
    a, b = t_walk
    inside = (t >= a) & (t <= b)
    r = np.where(inside, amp * np.sin(np.pi * f_step * (t - a)), 0.0)
    e = np.asarray(axis) / np.linalg.norm(axis)
    w = r[:, None] * e[None, :]
    if rng is not None:
        w = w + 0.01 * rng.normal(size=w.shape)
    rev = a + np.arange(1, int(np.floor((b - a) * f_step)) + 1) / f_step
    return t, w, rev[rev < b - 0.1]


def test_swinging_limb_reversals_are_the_steps(rng):
    """A swing at the stride frequency gives two steps per swing, at its reversals; the
    specific force (|f| never below g here) has no peak-valley cycle."""
    t, w, rev = pendulum(rng=rng)
    f = np.zeros((t.size, 3))
    walking = (t >= 2.0) & (t <= 18.0)
    f[:, 2] = -(G + walking * (2.0 + np.sin(2 * np.pi * 1.8 * t)))  # centripetal: above g
    steps = pdr.detect_steps(t, f, pdr.DetectorSettings(g=G), omega_ib_b=w)
    assert set(steps.mode.astype(str)) == {"swing"}
    inner = rev[(rev > 3.0) & (rev < 17.0)]
    got = steps.time[(steps.time > 3.0) & (steps.time < 17.0)]
    assert got.size == inner.size
    np.testing.assert_allclose(got, inner, atol=ATOL_T_S)
    assert len(pdr.detect_steps(t, f, pdr.DetectorSettings(g=G))) <= 1  # without the gyros


def test_turns_and_feet_are_not_swings():
    """A turn (one sign of rate) and a foot (rests in every stride) are not a swinging limb."""
    t = np.arange(0.0, 20.0, 1.0 / RATE)
    w = np.zeros((t.size, 3))
    w[(t > 5) & (t < 8), 2] = np.radians(60.0)
    swing, _, _ = pdr.gait_modes(t, w)
    assert not swing.any()
    # a foot: a 0.6 s swing of 4 rad/s, then 0.5 s at rest, every stride
    phase = np.mod(t, 1.1)
    foot = np.where(phase < 0.6, 4.0 * np.sin(2 * np.pi * phase / 0.6), 0.0)
    w = np.column_stack([np.zeros_like(t), foot, np.zeros_like(t)])
    swing, _, _ = pdr.gait_modes(t, w)
    assert not swing.any()


def test_swing_steps_take_no_variance_term():
    """The specific-force variance of a swinging limb is not the trunk's bounce: a swing-mode
    step's length is c0 + cf f whatever its variance."""
    steps = pdr.Steps(time=np.array([1.0, 1.5]), index=np.array([100, 150]),
                      mode=np.array(["trunk", "swing"], dtype=object),
                      frequency=np.array([2.0, 2.0]), sigma2_f=np.array([4.0, 4.0]),
                      dh=np.zeros(2), kind=np.array(["walking", "walking"], dtype=object))
    model = pdr.StepModel(coefficients={"walking": (0.2, 0.2, 0.05, 0.0)})
    out = pdr.step_lengths(steps, model)
    np.testing.assert_allclose(out.length, [0.2 + 0.4 + 0.2, 0.2 + 0.4])


def test_stride_speed_measurement_jacobian():
    """z = s - |v_bar_h| and H_vel = -u_h: a velocity error along the walk changes z by
    minus it, one across it not at all (first order)."""
    from insproc.estimation.pedestrian import step_speed
    from insproc.estimation.states import INS15

    v = np.array([1.2, 0.5, 0.05])
    m = step_speed(v, 1.4, 0.1, INS15)
    assert m.z[0] == pytest.approx(1.4 - np.hypot(1.2, 0.5))
    u = np.array([1.2, 0.5, 0.0]) / np.hypot(1.2, 0.5)
    dv = 1e-4 * u
    z2 = step_speed(v + dv, 1.4, 0.1, INS15).z[0]
    sv = INS15.slices["vel"]
    assert z2 - m.z[0] == pytest.approx(float(m.H[0, sv] @ dv), rel=1e-6)
    across = 1e-4 * np.array([-u[1], u[0], 0.0])
    assert abs(step_speed(v + across, 1.4, 0.1, INS15).z[0] - m.z[0]) < 1e-8
    assert step_speed(np.array([0.1, 0.0, 0.0]), 1.4, 0.1, INS15) is None
