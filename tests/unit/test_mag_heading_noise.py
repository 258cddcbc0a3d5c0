"""The magnetic-heading H must not carry the magnetometer noise (measurements.magnetic_heading:
H at the predicted field).  With its tilt row taken from the measured field, the E-tilt
entry and the innovation share the noise across the field and their product has a mean of
one sign, a bias of every update's tilt correction."""

from __future__ import annotations

import numpy as np

from insproc.attitude import euler_to_dcm
from insproc.estimation import measurements as me
from insproc.estimation.states import INS15

INCLINATION = np.radians(67.0)
DECLINATION = np.radians(0.5)
FIELD_T = 49e-6
NOISE_T = 0.5e-6                 # per axis: 1.5 deg of heading on the 19 uT horizontal field


def test_tilt_row_is_uncorrelated_with_the_heading_noise():
    rng = np.random.default_rng(3)
    m_n = FIELD_T * np.array([np.cos(INCLINATION) * np.cos(DECLINATION),
                              np.cos(INCLINATION) * np.sin(DECLINATION), np.sin(INCLINATION)])
    n = 4000
    h_e, z = np.empty(n), np.empty(n)
    for k in range(n):
        C = euler_to_dcm(rng.normal(0.0, np.radians(3.0), 3) + [0.0, 0.0, np.radians(30.0)])
        m_b = C.T @ m_n + rng.normal(0.0, NOISE_T, 3)
        m = me.magnetic_heading(C, m_b, DECLINATION, np.radians(1.5), INS15)
        h_e[k], z[k] = m.H[0, 1], m.z[0]
    assert 1.2 < np.degrees(np.std(z)) < 1.8
    # the mean of H_E z over independent draws: zero within 4 standard errors (it was
    # -tan(I) (sigma / H_h)^2 = -1.6e-3, 44 standard errors, with H from the measurement)
    prod = h_e * z
    assert abs(prod.mean()) < 4.0 * prod.std() / np.sqrt(n)
    # and the tilt row is the field's: tan(I) on the north tilt, tan(I) sin(D) on the east
    tan_i = np.tan(INCLINATION)
    assert abs(np.mean(h_e) - tan_i * np.sin(DECLINATION)) < 1e-3
