"""Gyro units when the pieces of evidence disagree (sensors.inspect.decide_gyro_units)."""

from __future__ import annotations

import math

import numpy as np

from insproc import earth
from insproc.sensors import inspect as ins

DEG = math.pi / 180.0


def test_a_bias_at_the_earth_rate_in_the_other_unit_loses_to_the_turns():
    """A rad/s gyro resting at 0.00418 (the Earth rate's number in deg/s), turning a car at
    12 m/s: the rest periods alone say deg/s, the turns rad/s; the report says so."""
    rest = np.array([0.6, -0.48, 0.64]) / np.linalg.norm([0.6, -0.48, 0.64]) * earth.OMEGA_IE / DEG
    f = ins.decide_gyro_units(static_mean=rest, static_sd=3e-5, static_count=2000,
                              peak_motion=0.2, turn_speed_raw=12.0, turn_rho=0.95,
                              gnss_ratio=None)
    assert f.value == "rad/s" and f.decided
    assert "the motion says rad/s, the rest periods deg/s" in f.evidence


def test_the_gnss_course_decides_against_the_imus_own_motion():
    """Turns whose lateral force implies 0.02 m/s as rad/s (1.15 m/s as deg/s) against a GNSS
    course that changes one file unit per radian: the GNSS, which measures the scale, decides
    rad/s and the report names the disagreement."""
    f = ins.decide_gyro_units(static_mean=None, static_sd=None, static_count=0,
                              peak_motion=None, turn_speed_raw=0.02, turn_rho=0.9,
                              gnss_ratio=1.0)
    assert f.value == "rad/s" and f.decided
    assert "the GNSS course says rad/s, the IMU's own motion deg/s" in f.evidence
