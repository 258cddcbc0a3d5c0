"""The guard's lower threshold for a GNSS position sigma too large
(GuardThresholds.gnss_position_too_large): the simulated innovations of a sigma declared 10x
too large fail gnss_pos, and leave odometry (whose too-large sigma only makes the solution
conservative) to the general sigma_too_large."""

from __future__ import annotations

import numpy as np
import pytest

from insproc.integrity.guard import GuardThresholds, check_consistency
from insproc.report.diagnostics import tuning_diagnostics


def _diagnostics(rng, name: str, scale: float, seconds: float = 300.0, rate: float = 1.0):
    """Diagnostics of one-component innovations N(0, scale^2) when normalised, measurement
    noise 95 % of their predicted variance."""
    t = np.arange(0.0, seconds, 1.0 / rate)
    nu = rng.normal(0.0, scale, t.size)
    inn = {"time": t, "type": np.full(t.size, name, dtype=object),
           "component": np.full(t.size, "n", dtype=object), "innovation": nu,
           "sigma": np.ones(t.size), "normalised": nu, "accepted": np.ones(t.size, bool)}
    return tuning_diagnostics(inn, measurements={name: {"noise_share": {"n": 0.95}}})


@pytest.fixture
def rng():
    return np.random.default_rng(5)


def test_gnss_position_sigma_10x_too_large_fails(rng):
    found = check_consistency(_diagnostics(rng, "gnss_pos", 0.1))
    assert [(e.sensor, e.type, e.severity) for e in found] == [("gnss_pos", "nis_consistency",
                                                                 "error")]
    factor = float(found[0].detail.split("sigma looks ")[1].split("x")[0])
    assert factor == pytest.approx(10.0, rel=0.2)
    assert "dead reckoning" in found[0].detail


def test_other_types_and_small_factors_are_left_alone(rng):
    assert check_consistency(_diagnostics(rng, "odometry", 0.1)) == []
    assert check_consistency(_diagnostics(rng, "gnss_pos", 1 / 4.0)) == []
    # the general threshold stays the upper bound
    assert check_consistency(_diagnostics(rng, "gnss_pos", 0.1),
                             thresholds=GuardThresholds(gnss_position_too_large=50.0)) == []
