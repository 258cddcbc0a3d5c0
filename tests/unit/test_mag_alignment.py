"""Magnetic heading (Groves 2015 eqs. 62-63), hard/soft-iron calibration, the field anomaly
test and the predicted heading sigma (insproc.nav.alignment)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from insproc.attitude import euler_to_dcm
from insproc.estimation import measurements as meas
from insproc.estimation.states import INS15
from insproc.nav.alignment import (
    apply_mag_calibration,
    check_mag_field,
    field_intensity_and_dip,
    levelled_field,
    mag_heading_align,
    magnetic_heading,
    predict_mag_heading_sigma,
)

ATOL_HEADING_RAD = 1e-9         # closed form on exact data
ATOL_FIELD_T = 1e-18            # float64 on ~5e-5 T
F_T = 49.1e-6                   # London 2025: intensity [T]
INC = np.radians(66.5)          # inclination
DEC = np.radians(1.0)           # declination


def field_n(F=F_T, inc=INC, dec=DEC):
    """Field in NED from intensity, inclination, declination (the simulator's form)."""
    return F * np.array([np.cos(inc) * np.cos(dec), np.cos(inc) * np.sin(dec), np.sin(inc)])


def body_field(euler, m_n):
    return euler_to_dcm(euler).T @ m_n                    # m_b = C_n_b m_n


def wrap(a):
    return np.arctan2(np.sin(a), np.cos(a))


# --- calibration -------------------------------------------------------------------------

def test_calibration_inverts_the_simulator_model(rng):
    S = np.array([[0.03, 0.01, -0.02], [0.01, -0.04, 0.015], [-0.02, 0.015, 0.02]])
    b = np.array([8.0, -4.0, 6.0]) * 1e-6
    m_true = rng.normal(size=(50, 3)) * 30e-6
    m_meas = m_true @ (np.eye(3) + S).T + b               # as sensors.simulate.simulate_mag
    before = m_meas.copy()
    np.testing.assert_allclose(apply_mag_calibration(m_meas, b, S), m_true, rtol=0, atol=ATOL_FIELD_T * 10)
    np.testing.assert_array_equal(m_meas, before)          # input not modified
    np.testing.assert_allclose(apply_mag_calibration(m_meas[3], b, S), m_true[3], rtol=0, atol=ATOL_FIELD_T * 10)


def test_calibration_parts_are_optional():
    m = np.array([10e-6, -20e-6, 40e-6])
    np.testing.assert_array_equal(apply_mag_calibration(m), m)
    np.testing.assert_allclose(apply_mag_calibration(m, hard_iron=[1e-6, 0, 0]), m - [1e-6, 0, 0])
    np.testing.assert_allclose(apply_mag_calibration(m, soft_iron=0.1 * np.eye(3)), m / 1.1)


@pytest.mark.parametrize("kwargs", [
    {"m_b": np.zeros(2)}, {"m_b": np.zeros((2, 2))}, {"m_b": np.zeros(3), "hard_iron": np.zeros(2)},
    {"m_b": np.zeros(3), "soft_iron": np.zeros(3)}, {"m_b": np.zeros(3), "soft_iron": -np.eye(3)},
])
def test_calibration_rejects_bad_shapes_and_singular_matrices(kwargs):
    with pytest.raises(ValueError):
        apply_mag_calibration(**kwargs)


# --- heading ------------------------------------------------------------------------------

@pytest.mark.parametrize("euler_deg", [
    (0, 0, 0), (0, 0, 90), (0, 0, -90), (0, 0, 180), (1, -2, 37), (10, 5, -135),
    (-30, 20, 170), (0, 60, 45), (45, -45, -10),
])
@pytest.mark.parametrize("dec_deg", [0.0, 1.0, -15.0])
def test_heading_on_exact_data(euler_deg, dec_deg):
    e = np.radians(euler_deg)
    m_b = body_field(e, field_n(dec=np.radians(dec_deg)))
    psi = magnetic_heading(m_b, e[0], e[1], np.radians(dec_deg))
    assert wrap(psi - e[2]) == pytest.approx(0.0, abs=ATOL_HEADING_RAD)
    assert -np.pi < psi <= np.pi


@settings(max_examples=300, deadline=None)
@given(roll=st.floats(-np.pi, np.pi), pitch=st.floats(-1.4, 1.4), yaw=st.floats(-np.pi, np.pi),
       inc=st.floats(-1.4, 1.4), dec=st.floats(-np.pi, np.pi), F=st.floats(20e-6, 70e-6))
def test_heading_round_trip(roll, pitch, yaw, inc, dec, F):
    """Any attitude (pitch away from +-90 deg), any field with a horizontal part."""
    m_b = body_field([roll, pitch, yaw], field_n(F, inc, dec))
    psi = magnetic_heading(m_b, roll, pitch, dec)
    assert abs(wrap(psi - yaw)) < 1e-8
    F_m, dip = field_intensity_and_dip(m_b, roll, pitch)
    assert F_m == pytest.approx(F, rel=1e-12)
    assert dip == pytest.approx(inc, abs=1e-9)
    m_l = levelled_field(m_b, roll, pitch)                 # = C_z(yaw)^T m_n
    Cz = euler_to_dcm([0.0, 0.0, yaw])
    np.testing.assert_allclose(m_l, Cz.T @ field_n(F, inc, dec), rtol=0, atol=1e-12 * F)


def test_heading_agrees_with_the_filter_measurement_model():
    """Independent code with the same equations: the mag heading innovation at the true
    attitude is zero (estimation.measurements.magnetic_heading, eqs. 62-63)."""
    layout = INS15
    for e in ([0.1, -0.2, 0.6], [-0.5, 0.3, -2.5], [0.0, 0.0, 3.0]):
        C = euler_to_dcm(e)
        m_b = C.T @ field_n()
        m = meas.magnetic_heading(C, m_b, DEC, np.radians(2.0), layout)
        assert m.z[0] == pytest.approx(0.0, abs=1e-12)
        assert magnetic_heading(m_b, e[0], e[1], DEC) == pytest.approx(e[2], abs=1e-12)


def test_levelled_field_accepts_sample_arrays(rng):
    m = rng.normal(size=(5, 3))
    out = levelled_field(m, 0.2, -0.1)
    assert out.shape == (5, 3)
    np.testing.assert_allclose(out[2], levelled_field(m[2], 0.2, -0.1))
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), np.linalg.norm(m, axis=1))


# --- anomaly test ---------------------------------------------------------------------------

def test_field_check_passes_on_the_earth_field():
    e = np.radians([1.0, -2.0, 37.0])
    ok, notes = check_mag_field(body_field(e, field_n()), e[0], e[1], F_T, INC)
    assert ok
    assert len(notes) == 2 and "49.10 uT against the model's 49.10 uT" in notes[0]
    assert "dip 66.50 deg against the model's 66.50 deg" in notes[1]


def test_field_check_flags_magnitude_and_dip_with_the_figures():
    e = np.radians([0.0, 0.0, 0.0])
    strong = body_field(e, field_n(F=1.2 * F_T))                       # +20 %
    ok, notes = check_mag_field(strong, 0.0, 0.0, F_T, INC)
    assert not ok and "58.92 uT against the model's 49.10 uT (+20.0 %, limit 5 %): anomaly" in notes[0]
    assert not notes[1].endswith("anomaly")
    steep = body_field(e, field_n(inc=INC + np.radians(6.0)))
    ok, notes = check_mag_field(steep, 0.0, 0.0, F_T, INC)
    assert not ok and "dip 72.50 deg against the model's 66.50 deg (+6.00 deg, limit 3 deg): anomaly" in notes[1]
    # the limits are keyword arguments
    ok, _ = check_mag_field(steep, 0.0, 0.0, F_T, INC, dip_tolerance=np.radians(7.0))
    assert ok
    ok, _ = check_mag_field(strong, 0.0, 0.0, F_T, INC, intensity_tolerance=0.25)
    assert ok


def test_field_check_of_samples_uses_their_mean(rng):
    e = np.radians([3.0, 1.0, -60.0])
    m = body_field(e, field_n()) + rng.normal(size=(200, 3)) * 0.3e-6
    ok, notes = check_mag_field(m, e[0], e[1], F_T, INC)
    assert ok
    assert check_mag_field(m.mean(axis=0), e[0], e[1], F_T, INC) == (ok, notes)


@pytest.mark.parametrize("axis", range(6))
def test_an_uncalibrated_hard_iron_of_20_percent_along_a_body_axis_is_flagged(axis):
    e = np.radians([1.0, -2.0, 37.0])
    b = np.zeros(3)
    b[axis % 3] = (0.2 if axis < 3 else -0.2) * F_T
    ok, notes = check_mag_field(body_field(e, field_n()) + b, e[0], e[1], F_T, INC)
    assert not ok, notes


def test_the_check_cannot_see_a_horizontal_offset_across_the_field():
    """The limitation of any magnitude-and-dip test: an offset horizontal and at right angles
    to the horizontal field changes the magnitude by 2 % and the dip by 2.4 deg for 20 % of
    the field, while the heading turns by atan(0.2 F / H), 27 deg here."""
    e = np.radians([0.0, 0.0, 37.0])
    m_n = field_n()
    across_n = 0.2 * F_T * np.array([-np.sin(DEC), np.cos(DEC), 0.0])
    m_b = body_field(e, m_n) + euler_to_dcm(e).T @ across_n
    ok, _ = check_mag_field(m_b, e[0], e[1], F_T, INC)
    assert ok
    err = wrap(magnetic_heading(m_b, e[0], e[1], DEC) - e[2])
    assert np.degrees(abs(err)) == pytest.approx(np.degrees(np.arctan(0.2 / np.cos(INC))), abs=1e-6)


# --- predicted sigma --------------------------------------------------------------------------

def test_predicted_sigma_closed_forms():
    H = F_T * np.cos(INC)
    tilt = np.radians(0.5)
    assert predict_mag_heading_sigma(0.0, 1, H, INC, tilt, declination_sigma=0.0) == pytest.approx(tilt * np.tan(INC))
    assert predict_mag_heading_sigma(1e-6, 100, H, INC, 0.0, declination_sigma=0.0) == pytest.approx(1e-7 / H)
    assert predict_mag_heading_sigma(0.0, 1, H, INC, 0.0, declination_sigma=0.01) == pytest.approx(0.01)
    assert predict_mag_heading_sigma(0.0, 1, H, INC, 0.0, declination_sigma=0.0, hard_iron_sd=1e-6) == \
        pytest.approx(1e-6 / H)
    both = predict_mag_heading_sigma(1e-6, 100, H, INC, tilt, declination_sigma=0.01)
    assert both == pytest.approx(np.sqrt((1e-7 / H) ** 2 + (tilt * np.tan(INC)) ** 2 + 0.01**2))
    assert predict_mag_heading_sigma(1e-6, 10, 0.0, np.pi / 2, tilt) == float("inf")


def test_predicted_sigma_matches_a_monte_carlo(rng):
    """Random tilt errors and magnetometer noise: the spread of the heading errors is the
    predicted sigma (within the 4 % sampling error of 2000 trials, 3 sigma)."""
    e = np.radians([2.0, -1.0, 120.0])
    m_b = body_field(e, field_n())
    tilt, noise, n = np.radians(0.4), 0.5e-6, 50
    errs = []
    for _ in range(2000):
        samples = m_b + rng.normal(size=(n, 3)) * noise
        r, p = e[0] + rng.normal() * tilt, e[1] + rng.normal() * tilt
        errs.append(wrap(magnetic_heading(samples.mean(axis=0), r, p, DEC) - e[2]))
    sd = float(np.std(errs))
    pred = predict_mag_heading_sigma(noise, n, F_T * np.cos(INC), INC, tilt, declination_sigma=0.0)
    assert sd == pytest.approx(pred, rel=0.1)


# --- the combination ---------------------------------------------------------------------------

def test_mag_heading_align_calibrates_tests_and_levels(rng):
    e = np.radians([1.0, -2.0, 37.0])
    S = np.array([[0.03, 0.01, -0.02], [0.01, -0.04, 0.015], [-0.02, 0.015, 0.02]])
    b = 0.2 * F_T * np.array([0.6, -0.5, 0.62]) / np.linalg.norm([0.6, -0.5, 0.62])
    m_true = body_field(e, field_n()) + rng.normal(size=(300, 3)) * 0.3e-6
    m_meas = m_true @ (np.eye(3) + S).T + b
    kw = dict(declination=DEC, model_intensity=F_T, model_inclination=INC, tilt_sigma=np.radians(0.5))
    res = mag_heading_align(m_meas, e[0], e[1], hard_iron=b, soft_iron=S, **kw)
    assert res.ok and res.n_samples == 300
    assert abs(wrap(res.yaw - e[2])) < np.radians(0.05)
    assert res.noise_sd == pytest.approx(0.3e-6, rel=0.1)
    assert res.sigma_yaw == pytest.approx(predict_mag_heading_sigma(
        res.noise_sd, 300, F_T * np.cos(INC), INC, np.radians(0.5), declination_sigma=np.radians(0.4)))
    raw = mag_heading_align(m_meas, e[0], e[1], **kw)        # no calibration: the anomaly test fires
    assert not raw.ok
    assert any(t.endswith(": anomaly") for t in raw.notes)
