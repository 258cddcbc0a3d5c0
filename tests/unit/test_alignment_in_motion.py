"""The pieces of the in-motion alignment: body rotations from the gyros, heading from courses."""

from __future__ import annotations

import numpy as np
import pytest

from insproc.attitude import rotvec_to_dcm
from insproc.nav.alignment import body_rotations, circular_mean, heading_from_courses


def test_body_rotations_compose_successive_turns_in_the_body_frame():
    """90 deg about z in 100 steps, then 30 deg about the new x in 50: D = R_z(90) R_x(30)
    (each later turn about the body's axes of then), and D_k resolves the body frame at k in
    that at the start."""
    a, b = np.radians(90.0), np.radians(30.0)
    alpha = np.vstack([np.tile([0.0, 0.0, a / 100], (100, 1)), np.tile([b / 50, 0.0, 0.0], (50, 1))])
    D = body_rotations(alpha)
    assert D.shape == (151, 3, 3)
    np.testing.assert_allclose(D[0], np.eye(3))
    np.testing.assert_allclose(D[100], rotvec_to_dcm(np.array([0.0, 0.0, a])), atol=1e-12)
    expect = rotvec_to_dcm(np.array([0.0, 0.0, a])) @ rotvec_to_dcm(np.array([b, 0.0, 0.0]))
    np.testing.assert_allclose(D[-1], expect, atol=1e-12)
    # the body x axis after the yaw turn points along the start's y axis
    np.testing.assert_allclose(D[100] @ np.array([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("yaw0_deg", [0.0, 179.0, -150.0])
def test_heading_from_courses_recovers_the_heading_through_a_turn(yaw0_deg):
    """Courses = heading at the reference + the gyros' heading change + 8 deg noise (a walker's
    course at 1.4 m/s with 0.2 m/s velocity noise): the mean within 4 sigma of sqrt(n)."""
    rng = np.random.default_rng(3)
    n = 60
    psi_rel = np.radians(np.linspace(0.0, 40.0, n))
    sd = np.radians(8.0)
    course = np.angle(np.exp(1j * (np.radians(yaw0_deg) + psi_rel + rng.normal(0.0, sd, n))))
    yaw, res = heading_from_courses(course, psi_rel)
    err = np.angle(np.exp(1j * (yaw - np.radians(yaw0_deg))))
    assert abs(err) < 4.0 * sd / np.sqrt(n)
    assert np.std(res) == pytest.approx(sd, rel=0.3)
    # the mean of 179 and -179 deg is 180 deg, not 0
    assert abs(abs(circular_mean(np.radians([179.0, -179.0]))) - np.pi) < 1e-12
