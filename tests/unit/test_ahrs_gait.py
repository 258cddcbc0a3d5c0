"""The gait-cycle levelling's measurement rows and windows."""

from __future__ import annotations

import numpy as np

from insproc.attitude import euler_to_dcm
from insproc.nav import ahrs
from insproc.nav.pdr import gait_windows


def _rot(phi: np.ndarray) -> np.ndarray:
    """exp([phi x]) (Rodrigues)."""
    a = float(np.linalg.norm(phi))
    K = np.array([[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]])
    return np.eye(3) + np.sin(a) / a * K + (1.0 - np.cos(a)) / a**2 * K @ K


def test_gait_rows_predict_the_tilt_of_a_swinging_device():
    """A device rotating through a swing over the window, its attitude wrong by a small
    rotation delta psi (resolved in n) and its accelerometers biased: the mean specific force
    resolved with the wrong attitude has the horizontal components the rows predict."""
    g = 9.81
    t = np.arange(0.0, 2.0, 0.01)
    C_true = euler_to_dcm(np.column_stack([np.radians(75.0) + 0.3 * np.sin(2 * np.pi * 1.0 * t),
                                           0.5 * np.sin(2 * np.pi * 1.0 * t + 1.0),
                                           np.full(t.size, 1.0)]))
    a_n = np.column_stack([0.8 * np.sin(2 * np.pi * 2.0 * t), np.zeros(t.size),
                           2.0 * np.cos(2 * np.pi * 2.0 * t)])       # whole gait cycles: zero mean
    f_n = a_n - np.array([0.0, 0.0, g])
    b_a = np.array([0.1, -0.15, 0.08])
    f_b = np.einsum("kji,kj->ki", C_true, f_n) + b_a
    dpsi = np.radians([0.7, -0.4, 2.0])
    C_est = np.einsum("ij,kjl->kil", _rot(dpsi), C_true)
    dt = 0.01
    f_sum = np.einsum("kij,kj->i", C_est, f_b) * dt
    C_sum = C_est.sum(axis=0) * dt
    z, H = np.zeros(2), np.zeros((2, ahrs.N_STATES))
    ahrs._gait_model(f_sum, C_sum, dt * t.size, g, z, H)
    x = np.zeros(ahrs.N_STATES)
    x[0:3] = dpsi
    x[6:9] = b_a
    # first order: the rest is of the order of the squared angles
    assert np.allclose(z, H @ x, atol=np.radians(0.05)), (np.degrees(z), np.degrees(H @ x))
    assert np.linalg.norm(z) > np.radians(0.5)


def test_gait_windows_are_whole_steps_inside_bouts():
    steps = np.concatenate([np.arange(0.0, 10.0, 0.55), 20.0 + np.arange(0.0, 3.0, 0.5)])
    w = gait_windows(steps, min_duration=2.0, max_interval=1.5)
    assert w.shape[1] == 2 and len(w) >= 3
    assert np.all(w[:, 1] - w[:, 0] >= 2.0 - 1e-9)
    assert np.all(np.isin(w, steps))                  # from step event to step event
    assert np.all(w[1:, 0] >= w[:-1, 1])              # back to back, no overlap
    assert not np.any((w[:, 0] < 10.0) & (w[:, 1] > 10.0))   # never across a pause
    assert w[0, 0] == steps[1]                        # the first step of a bout starts none
