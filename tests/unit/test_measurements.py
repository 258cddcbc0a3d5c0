"""Measurement models: zero innovation on noiseless data, finite-difference Jacobians, shapes.

Every test follows the contract of :mod:`insproc.estimation.measurements`: a nominal INS
solution that is the truth perturbed by the errors ``x`` (estimate minus truth, applied
exactly as :mod:`insproc.estimation.states` and ``test_system_model`` define them:
``C~ = exp([dpsi x]) C`` by :func:`inject_error`, curvilinear position offsets, gyro outputs
that carry ``b_g`` / scale / cross-coupling errors, ``l~ = l + dl``,
``C~_b_v = exp([dm x]) C_b_v``) must give, with a noiseless measurement built from the truth
by exact geometry, an innovation ``z = H x`` to first order.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from insproc import earth
from insproc.attitude import dcm_to_euler, euler_to_dcm, rotvec_to_dcm, skew
from insproc.estimation import measurements as me
from insproc.estimation.correction import inject_error
from insproc.estimation.states import INS15, StateLayout

#: Relative agreement of z(x) with H x (second-order terms ~ |x| <= 1e-4 relative).
RTOL_LINEAR = 1e-3
#: Rounding floor of each innovation type, in its units (ECEF positions ~6.4e6 m -> 1e-9 m).
ATOL_Z = {"gnss_pos": 1e-8, "gnss_vel": 1e-13, "zupt": 1e-15, "zero_pos": 1e-8,
          "zaru": 1e-18, "nhc": 1e-13, "mag_heading": 1e-14, "heading": 1e-14,
          "height": 1e-12}
#: Noiseless innovations at the truth: positions [m], velocities [m/s], rates [rad/s], angles.
ATOL_TRUTH = {"gnss_pos": 1e-7, "gnss_vel": 1e-12, "zupt": 0.0, "zero_pos": 1e-8,
              "zaru": 1e-18, "nhc": 1e-12, "mag_heading": 1e-12, "heading": 1e-12,
              "height": 0.0}

#: Perturbation per block [state units] (central differences and random errors).
STEPS = {"att": 1e-4, "vel": 1e-3, "pos": (1e-7, 1e-7, 1e-2), "b_a": 1e-3, "b_g": 1e-5,
         "s_a": 1e-4, "s_g": 1e-4, "m_a": 1e-4, "m_g": 1e-4, "l_ba_b": 1e-3, "mount": 1e-4}

LAYOUTS = {
    "ins15": INS15,
    "lever": StateLayout.from_options(lever_arm=True),
    "mount": StateLayout.from_options(mounting=True),
    "full": StateLayout.from_options(accel_scale=True, gyro_scale=True,
                                     accel_cross_coupling=True, gyro_cross_coupling=True,
                                     lever_arm=True, mounting=True),
}


@dataclass(frozen=True)
class Truth:
    L: float
    lam: float
    h: float
    v: np.ndarray          # v_eb_n [m/s]
    C: np.ndarray          # C_b_n
    omega: np.ndarray      # true omega_ib_b [rad/s]
    l_ba: np.ndarray       # GNSS lever arm [m]
    l_bv: np.ndarray       # vehicle reference point lever arm [m]
    C_b_v: np.ndarray      # IMU body -> vehicle


def _truth(L_deg, lam_deg, h, v, euler, omega):
    return Truth(np.radians(L_deg), np.radians(lam_deg), h, np.asarray(v, float),
                 euler_to_dcm(np.asarray(euler, float)), np.asarray(omega, float),
                 np.array([1.2, -0.4, -1.5]), np.array([-1.5, 0.3, 0.8]),
                 euler_to_dcm(np.array([0.02, -0.03, 0.05])))


#: Equator nearly level; high latitude turning with a rotated body; southern hemisphere with a
#: strongly rotated, rotating body.
STATES = {
    "equator_level": _truth(0.0, 6.0, 0.0, [5.0, 1.0, 0.0], [0.0, 0.0, 0.3], [0.0, 0.0, 0.05]),
    "lat80_turning": _truth(80.0, -120.0, 1500.0, [12.0, -8.0, 0.3], [0.15, -0.1, 2.0],
                            [0.02, -0.03, 0.4]),
    "south_rotated": _truth(-40.0, 150.0, -50.0, [-6.0, 20.0, -1.5], [0.9, -0.6, -2.7],
                            [0.3, -0.2, 0.1]),
}


def _cross_matrix(m6):
    mxy, mxz, myx, myz, mzx, mzy = m6
    return np.array([[0.0, mxy, mxz], [myx, 0.0, myz], [mzx, mzy, 0.0]])


@dataclass
class Nominal:
    L: float
    lam: float
    h: float
    v: np.ndarray
    C: np.ndarray
    omega: np.ndarray
    l_ba: np.ndarray
    C_b_v: np.ndarray


def nominal(t: Truth, x: np.ndarray, layout: StateLayout, omega_true=None) -> Nominal:
    """The truth perturbed by x, every error as states.py defines it."""
    L, lam, h, v, C = inject_error(t.L, t.lam, t.h, t.v, t.C, x, layout)
    sl = layout.slices
    w = t.omega if omega_true is None else omega_true
    w_e = w + x[sl["b_g"]]
    if "s_g" in layout:
        w_e = w_e + x[sl["s_g"]] * w
    if "m_g" in layout:
        w_e = w_e + _cross_matrix(x[sl["m_g"]]) @ w
    l_ba = t.l_ba + (x[sl["l_ba_b"]] if "l_ba_b" in layout else 0.0)
    C_b_v = rotvec_to_dcm(x[sl["mount"]]) @ t.C_b_v if "mount" in layout else t.C_b_v
    return Nominal(L, lam, h, v, C, w_e, l_ba, C_b_v)


# --------------------------------------------------------------------------------------------
# one "case" per measurement function: how to make the truth it needs, its noiseless data,
# and how to call it on a nominal state


def _antenna_llh(t: Truth):
    """Antenna position from the truth and the lever arm by exact geometry (ECEF)."""
    r_a = earth.llh_to_ecef(t.L, t.lam, t.h) + earth.C_e_n(t.L, t.lam).T @ (t.C @ t.l_ba)
    return earth.ecef_to_llh(r_a)


def _antenna_velocity(t: Truth):
    w_eb = t.omega - t.C.T @ earth.earth_rate_ned(t.L)
    return t.v + t.C @ np.cross(w_eb, t.l_ba)


def _at_rest(t: Truth) -> Truth:
    return replace(t, v=np.zeros(3), omega=t.C.T @ earth.earth_rate_ned(t.L))


def _nhc_truth(t: Truth) -> Truth:
    """Velocity such that the vehicle reference point moves along the vehicle x axis only."""
    w_eb = t.omega - t.C.T @ earth.earth_rate_ned(t.L)
    u_b = t.C_b_v.T @ np.array([np.linalg.norm(t.v), 0.0, 0.0])
    return replace(t, v=t.C @ (u_b - np.cross(w_eb, t.l_bv)))


DECLINATION = np.radians(-7.0)
INCLINATION = np.radians(62.0)


def _field_n(inclination=INCLINATION, declination=DECLINATION):
    ci, si = np.cos(inclination), np.sin(inclination)
    return 48e-6 * np.array([ci * np.cos(declination), ci * np.sin(declination), si])


@dataclass(frozen=True)
class Case:
    name: str
    prepare: object        # Truth -> Truth
    data: object           # Truth -> data
    call: object           # (Nominal, data, layout) -> Measurement
    m: int


CASES = {
    "gnss_pos": Case(
        "gnss_pos", lambda t: t, _antenna_llh,
        lambda n, d, lay: me.gnss_position(n.L, n.lam, n.h, n.C, d[0], d[1], d[2],
                                           [0.5, 0.6, 1.1], n.l_ba, lay), 3),
    "gnss_vel": Case(
        "gnss_vel", lambda t: t, _antenna_velocity,
        lambda n, d, lay: me.gnss_velocity(n.L, n.h, n.v, n.C, n.omega, d, [0.05, 0.05, 0.1],
                                           n.l_ba, lay), 3),
    "zupt": Case(
        "zupt", _at_rest, lambda t: None,
        lambda n, d, lay: me.zupt(n.v, 0.01, lay), 3),
    "zero_pos": Case(
        "zero_pos", _at_rest, lambda t: (t.L, t.lam, t.h),
        lambda n, d, lay: me.zero_position(n.L, n.lam, n.h, d[0], d[1], d[2], 0.02, lay), 3),
    "zaru": Case(
        "zaru", _at_rest, lambda t: None,
        lambda n, d, lay: me.zaru(n.omega, n.C, n.L, 1e-4, lay), 3),
    "nhc": Case(
        "nhc", _nhc_truth, lambda t: None,
        lambda n, d, lay: me.nhc(n.v, n.C, n.omega, n.C_b_v, np.array([-1.5, 0.3, 0.8]),
                                 0.1, 0.05, lay, L_b=n.L), 2),
    "mag_heading": Case(
        "mag_heading", lambda t: t, lambda t: t.C.T @ _field_n(),
        lambda n, d, lay: me.magnetic_heading(n.C, d, DECLINATION, np.radians(2.0), lay), 1),
    "heading": Case(
        "heading", lambda t: t, lambda t: dcm_to_euler(t.C)[2],
        lambda n, d, lay: me.heading_constraint(n.C, d, np.radians(1.0), lay), 1),
    "height": Case(
        "height", lambda t: t, lambda t: t.h,
        lambda n, d, lay: me.height_constraint(n.h, d, 0.1, lay), 1),
}


def _steps(layout: StateLayout) -> np.ndarray:
    return np.concatenate([np.broadcast_to(np.asarray(STEPS[name], float), (size,))
                           for name, size in layout.blocks])


def _innovation(case: Case, t: Truth, x: np.ndarray, layout: StateLayout):
    d = case.data(t)
    m = case.call(nominal(t, x, layout), d, layout)
    assert m is not None
    return m


# --------------------------------------------------------------------------------------------
# (a) noiseless data at the truth: zero innovation


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("name", CASES)
def test_noiseless_truth_gives_zero_innovation(name, state):
    case = CASES[name]
    for layout in LAYOUTS.values():
        t = case.prepare(STATES[state])
        m = _innovation(case, t, np.zeros(layout.size), layout)
        np.testing.assert_allclose(m.z, 0.0, rtol=0, atol=ATOL_TRUTH[name])


# --------------------------------------------------------------------------------------------
# (b), (d) finite-difference Jacobians, for every layout


@pytest.mark.parametrize("layout_name", LAYOUTS)
@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("name", CASES)
def test_innovation_is_H_x_for_random_errors(name, state, layout_name, rng):
    case, layout = CASES[name], LAYOUTS[layout_name]
    t = case.prepare(STATES[state])
    for _ in range(3):
        x = rng.normal(size=layout.size) * _steps(layout)
        m = _innovation(case, t, x, layout)
        Hx = m.H @ x
        # relative to the size of the first-order terms (|H| |x|), which may partly cancel
        scale = np.linalg.norm(np.abs(m.H) @ np.abs(x))
        assert np.linalg.norm(m.z - Hx) <= RTOL_LINEAR * scale + ATOL_Z[name], (m.z, Hx)


@pytest.mark.parametrize("layout_name", LAYOUTS)
@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("name", CASES)
def test_each_column_of_H_matches_a_central_difference(name, state, layout_name):
    case, layout = CASES[name], LAYOUTS[layout_name]
    t = case.prepare(STATES[state])
    H0 = _innovation(case, t, np.zeros(layout.size), layout).H
    steps = _steps(layout)
    for j in range(layout.size):
        dx = np.zeros(layout.size)
        dx[j] = steps[j]
        zp = _innovation(case, t, dx, layout).z
        zm = _innovation(case, t, -dx, layout).z
        fd = (zp - zm) / (2.0 * steps[j])
        tol = RTOL_LINEAR * np.linalg.norm(H0[:, j]) + ATOL_Z[name] / steps[j]
        assert np.linalg.norm(fd - H0[:, j]) <= tol, \
            f"{name} column {layout.labels[j]}: FD {fd}, H {H0[:, j]}"


# --------------------------------------------------------------------------------------------
# (c) shapes and labels


LABELS = {"gnss_pos": ("n", "e", "d"), "gnss_vel": ("n", "e", "d"), "zupt": ("n", "e", "d"),
          "zero_pos": ("n", "e", "d"), "zaru": ("x", "y", "z"), "nhc": ("y", "z"),
          "mag_heading": ("heading",), "heading": ("heading",), "height": ("h",)}


@pytest.mark.parametrize("layout_name", LAYOUTS)
@pytest.mark.parametrize("name", CASES)
def test_shapes_names_and_labels(name, layout_name):
    case, layout = CASES[name], LAYOUTS[layout_name]
    t = case.prepare(STATES["lat80_turning"])
    m = _innovation(case, t, np.zeros(layout.size), layout)
    assert isinstance(m, me.Measurement)
    assert m.name == name
    assert m.z.shape == (case.m,) and m.size == case.m
    assert m.H.shape == (case.m, layout.size)
    assert m.R.shape == (case.m, case.m)
    assert m.labels == LABELS[name]
    np.testing.assert_array_equal(m.R, m.R.T)
    assert np.all(np.linalg.eigvalsh(m.R) > 0)
    assert not m.z.flags.writeable and not m.H.flags.writeable
    # states a measurement cannot see have zero columns
    assert np.all(m.H[:, layout.slices["b_a"]] == 0.0)
    if "s_a" in layout:
        assert np.all(m.H[:, layout.slices["s_a"]] == 0.0)


def test_R_is_the_square_of_the_sigmas():
    t = STATES["equator_level"]
    L_a, lam_a, h_a = _antenna_llh(t)
    m = me.gnss_position(t.L, t.lam, t.h, t.C, L_a, lam_a, h_a, [0.5, 0.6, 1.1], t.l_ba, INS15)
    np.testing.assert_allclose(m.R, np.diag([0.25, 0.36, 1.21]), rtol=1e-15)
    m = me.zupt(np.zeros(3), 0.02, INS15)
    np.testing.assert_allclose(m.R, 4e-4 * np.eye(3), rtol=1e-15)
    m = me.nhc(t.v, t.C, t.omega, t.C_b_v, t.l_bv, 0.1, 0.05, INS15)
    np.testing.assert_allclose(m.R, np.diag([0.01, 0.0025]), rtol=1e-15)


# --------------------------------------------------------------------------------------------
# closed forms and special cases


def test_known_blocks_of_H():
    """Signs that follow directly from the conventions, stated once in closed form."""
    lay = LAYOUTS["full"]
    sl = lay.slices
    t = STATES["lat80_turning"]
    R_N, R_E = earth.radii_of_curvature(t.L)
    L_a, lam_a, h_a = _antenna_llh(t)
    H = me.gnss_position(t.L, t.lam, t.h, t.C, L_a, lam_a, h_a, 1.0, t.l_ba, lay).H
    np.testing.assert_allclose(H[:, sl["pos"]],
                               -np.diag([R_N + t.h, (R_E + t.h) * np.cos(t.L), -1.0]))
    np.testing.assert_allclose(H[:, sl["att"]], skew(t.C @ t.l_ba))
    np.testing.assert_allclose(H[:, sl["l_ba_b"]], -t.C)
    H = me.zupt(np.zeros(3), 1.0, lay).H
    np.testing.assert_array_equal(H[:, sl["vel"]], -np.eye(3))
    H = me.zaru(np.zeros(3), t.C, t.L, 1.0, lay).H
    np.testing.assert_array_equal(H[:, sl["b_g"]], -np.eye(3))
    H = me.height_constraint(10.0, 12.0, 1.0, lay).H
    assert H[0, lay.index("hgt")] == -1.0 and np.count_nonzero(H) == 1


def test_innovation_signs_are_measured_minus_predicted():
    # INS 0.3 m/s north at rest: the ZUPT innovation is -0.3 north
    np.testing.assert_array_equal(me.zupt([0.3, 0.0, 0.0], 0.1, INS15).z, [-0.3, 0.0, 0.0])
    # INS 2 m too high: height innovation -2 m; GNSS 1 m north of the INS: +1 m north
    assert me.height_constraint(102.0, 100.0, 1.0, INS15).z[0] == pytest.approx(-2.0)
    L = np.radians(50.0)
    R_N, _ = earth.radii_of_curvature(L)
    m = me.gnss_position(L, 0.0, 0.0, np.eye(3), L + 1.0 / R_N, 0.0, 0.0, 1.0, np.zeros(3),
                         INS15)
    np.testing.assert_allclose(m.z, [1.0, 0.0, 0.0], atol=1e-6)


def test_yaw_sensitivity_closed_form_and_fd():
    np.testing.assert_allclose(me.yaw_sensitivity(euler_to_dcm([0.3, 0.0, 1.0])), [0, 0, 1],
                               atol=1e-15)
    for euler in ([0.2, 0.5, -2.0], [-1.0, -0.7, 3.0], [0.0, 1.2, 0.4]):
        C = euler_to_dcm(euler)
        fd = np.empty(3)
        for k in range(3):
            d = np.zeros(3)
            d[k] = 1e-6
            fd[k] = (dcm_to_euler(rotvec_to_dcm(d) @ C)[2]
                     - dcm_to_euler(rotvec_to_dcm(-d) @ C)[2]) / 2e-6
        tp = np.tan(euler[1])
        np.testing.assert_allclose(me.yaw_sensitivity(C),
                                   [tp * np.cos(euler[2]), tp * np.sin(euler[2]), 1.0],
                                   rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(fd, me.yaw_sensitivity(C), rtol=1e-6)


def test_magnetic_heading_H_for_a_level_body_and_horizontal_field():
    """Level body, horizontal field: H_att = -(0, 0, 1), the negative yaw sensitivity."""
    C = euler_to_dcm([0.0, 0.0, 0.8])
    m_b = C.T @ _field_n(inclination=0.0)
    m = me.magnetic_heading(C, m_b, DECLINATION, 0.01, INS15)
    np.testing.assert_allclose(m.H[0, :3], -me.yaw_sensitivity(C), atol=1e-15)
    np.testing.assert_allclose(m.H[0, :3], [0.0, 0.0, -1.0], atol=1e-15)
    assert abs(m.z[0]) < 1e-14


def test_magnetic_heading_tilt_coupling_is_tan_inclination():
    """With a dipping field the roll/pitch errors enter through tan(I), whatever the body."""
    for euler in ([0.0, 0.0, 0.8], [0.4, -0.3, 2.5]):
        C = euler_to_dcm(euler)
        m = me.magnetic_heading(C, C.T @ _field_n(), DECLINATION, 0.01, INS15)
        tI = np.tan(INCLINATION)
        np.testing.assert_allclose(
            m.H[0, :3], [tI * np.cos(DECLINATION), tI * np.sin(DECLINATION), -1.0], rtol=1e-12)


def test_magnetic_heading_equals_declination_minus_apparent_field_azimuth(rng):
    """Eq. 62 levelled with the INS roll/pitch == declination - azimuth of C~_b_n m_b."""
    for _ in range(20):
        C = euler_to_dcm(rng.uniform([-1, -1.2, -np.pi], [1, 1.2, np.pi]))
        m_b = rng.normal(size=3)
        m_n = C @ m_b
        if np.hypot(m_n[0], m_n[1]) < 0.2 * np.linalg.norm(m_b):
            continue
        m = me.magnetic_heading(C, m_b, 0.1, 0.01, INS15)
        expected = me.wrap_angle(0.1 - np.arctan2(m_n[1], m_n[0]))
        assert m.z[0] == pytest.approx(expected, abs=1e-12)


def test_heading_innovations_wrap_to_minus_pi_pi():
    C = euler_to_dcm([0.0, 0.0, np.radians(179.0)])
    m = me.heading_constraint(C, np.radians(-179.0), 0.01, INS15)
    assert m.z[0] == pytest.approx(np.radians(2.0), abs=1e-12)
    # magnetometer reading the heading -179 deg while the INS says 179 deg
    m_b = euler_to_dcm([0.0, 0.0, np.radians(-179.0)]).T @ _field_n(declination=0.0)
    m = me.magnetic_heading(C, m_b, 0.0, 0.01, INS15)
    assert m.z[0] == pytest.approx(np.radians(2.0), abs=1e-9)
    assert me.wrap_angle(np.pi) == pytest.approx(np.pi)
    assert me.wrap_angle(-np.pi) == pytest.approx(np.pi)


def test_not_applicable_returns_none():
    t = STATES["equator_level"]
    C = t.C
    # vertical field: no heading
    assert me.magnetic_heading(C, C.T @ np.array([0.0, 0.0, 5e-5]), 0.0, 0.01, INS15) is None
    assert me.magnetic_heading(C, np.zeros(3), 0.0, 0.01, INS15) is None
    # pitch near 90 deg: no heading constraint
    assert me.heading_constraint(euler_to_dcm([0.0, np.radians(89.0), 0.0]), 0.0, 0.01,
                                 INS15) is None
    # missing GNSS values
    assert me.gnss_velocity(t.L, t.h, t.v, C, t.omega, None, 0.1, t.l_ba, INS15) is None
    assert me.gnss_velocity(t.L, t.h, t.v, C, t.omega, [np.nan, 0, 0], 0.1, t.l_ba,
                            INS15) is None
    assert me.gnss_position(t.L, t.lam, t.h, C, np.nan, t.lam, t.h, 1.0, t.l_ba, INS15) is None


def test_gnss_velocity_model_matches_the_differentiated_antenna_position():
    """Independent oracle for book eq. 14.116: d/dt of r_ea_e = r_eb_e + C_b_e l."""
    t = STATES["south_rotated"]
    C_e_n = earth.C_e_n(t.L, t.lam)
    C_b_e = C_e_n.T @ t.C
    w_ie_e = np.array([0.0, 0.0, earth.OMEGA_IE])
    w_eb_b = t.omega - C_b_e.T @ w_ie_e

    def r_antenna_minus_r0(s):  # relative to r0, so that rounding stays ~1e-15 m
        return C_e_n.T @ t.v * s + C_b_e @ rotvec_to_dcm(w_eb_b * s) @ t.l_ba

    ds = 1e-4
    v_a_e = (r_antenna_minus_r0(ds) - r_antenna_minus_r0(-ds)) / (2 * ds)
    m = me.gnss_velocity(t.L, t.h, t.v, t.C, t.omega, C_e_n @ v_a_e, 0.1, t.l_ba, INS15)
    np.testing.assert_allclose(m.z, 0.0, atol=1e-9)   # truncation |w|^3 |l| ds^2 / 6 ~ 2e-10


def test_nhc_components_and_earth_rate_option():
    t = _nhc_truth(STATES["lat80_turning"])
    both = me.nhc(t.v, t.C, t.omega, t.C_b_v, t.l_bv, 0.1, 0.05, INS15, L_b=t.L)
    vert = me.nhc(t.v, t.C, t.omega, t.C_b_v, t.l_bv, 0.1, 0.05, INS15, components=("z",),
                  L_b=t.L)
    assert vert.labels == ("z",) and vert.z.shape == (1,)
    np.testing.assert_array_equal(vert.H[0], both.H[1])
    assert vert.R[0, 0] == pytest.approx(0.05 ** 2)
    # without the latitude, the Earth-rate part of the lever-arm velocity is neglected
    approx = me.nhc(t.v, t.C, t.omega, t.C_b_v, t.l_bv, 0.1, 0.05, INS15)
    assert np.all(np.abs(approx.z) <= earth.OMEGA_IE * np.linalg.norm(t.l_bv) + 1e-12)
    with pytest.raises(ValueError, match="components"):
        me.nhc(t.v, t.C, t.omega, t.C_b_v, t.l_bv, 0.1, 0.05, INS15, components=("x",))
    with pytest.raises(ValueError, match="components"):
        me.nhc(t.v, t.C, t.omega, t.C_b_v, t.l_bv, 0.1, 0.05, INS15, components=())


def test_nhc_earth_rate_terms_at_creeping_speed():
    """At 2 cm/s the Earth-rate lever-arm terms (~1e-4 m/s/rad) are a visible part of H_att."""
    case, layout = CASES["nhc"], LAYOUTS["full"]
    t = case.prepare(replace(STATES["lat80_turning"], v=np.array([0.02, 0.0, 0.0]),
                             omega=np.array([1e-4, -2e-4, 3e-4])))
    H0 = _innovation(case, t, np.zeros(layout.size), layout).H
    for j in range(layout.slices["att"].start, layout.slices["att"].stop):
        dx = np.zeros(layout.size)
        dx[j] = 1e-4
        fd = (_innovation(case, t, dx, layout).z - _innovation(case, t, -dx, layout).z) / 2e-4
        np.testing.assert_allclose(fd, H0[:, j], rtol=1e-4, atol=1e-10)


def test_nhc_mounting_column_sees_yaw_and_pitch_misalignment():
    """Moving forward at s: a yaw mounting error shows in y (-s), a pitch one in z (+s)."""
    lay = LAYOUTS["mount"]
    t = _nhc_truth(replace(STATES["equator_level"], l_bv=np.zeros(3)))
    m = me.nhc(t.v, t.C, t.omega, t.C_b_v, t.l_bv, 0.1, 0.1, lay, L_b=t.L)
    s = np.linalg.norm(t.v)
    np.testing.assert_allclose(m.H[:, lay.slices["mount"]], [[0, 0, -s], [0, s, 0]],
                               atol=1e-9)


@pytest.mark.parametrize("call", [
    lambda: me.zupt(np.zeros(2), 0.1, INS15),
    lambda: me.zupt(np.zeros(3), -0.1, INS15),
    lambda: me.zupt(np.zeros(3), [0.1, 0.1], INS15),
    lambda: me.zaru(np.zeros(3), np.eye(2), 0.0, 0.1, INS15),
    lambda: me.gnss_position(0.0, 0.0, 0.0, np.eye(3), 0.0, 0.0, 0.0, 1.0, np.zeros(4), INS15),
    lambda: me.gnss_velocity(0.0, 0.0, np.zeros(3), np.eye(3), np.zeros(3), np.zeros(2), 1.0,
                             np.zeros(3), INS15),
    lambda: me.height_constraint(np.zeros(2), 0.0, 1.0, INS15),
    lambda: me.zupt([np.nan, 0.0, 0.0], 0.1, INS15),
])
def test_bad_shapes_and_values_raise(call):
    with pytest.raises(ValueError):
        call()


def test_layout_must_be_a_state_layout():
    with pytest.raises(TypeError):
        me.zupt(np.zeros(3), 0.1, 15)


def test_measurement_validates_itself():
    with pytest.raises(ValueError, match="H"):
        me.Measurement("x", np.zeros(2), np.zeros((3, 15)), np.eye(2), ("a", "b"))
    with pytest.raises(ValueError, match="R"):
        me.Measurement("x", np.zeros(2), np.zeros((2, 15)), np.eye(3), ("a", "b"))
    with pytest.raises(ValueError, match="labels"):
        me.Measurement("x", np.zeros(2), np.zeros((2, 15)), np.eye(2), ("a",))


@pytest.mark.parametrize("a_x", [-3.0, -0.5, 0.8, 2.5])
def test_suspension_pitch_model_explains_the_body_pitch_on_the_suspension(a_x):
    """A car on a 2 deg slope at 12 m/s, its body pitched by k a_x on the suspension (k = 0.3
    deg per m/s^2), the velocity along the road: the vertical NHC's innovation is v_z = v
    sin(k a_x) without the model, and what is left with it is second order."""
    from insproc.attitude import euler_to_dcm
    from insproc.earth import gravity_ned
    from insproc.estimation.measurements import nhc, suspension_pitch_regressor

    k, slope, v = np.radians(0.3), np.radians(2.0), 12.0
    L, h = np.radians(40.0), 1600.0
    g_n = gravity_ned(L, h)
    v_n = v * np.array([np.cos(slope), 0.0, -np.sin(slope)])            # along the road
    a_n = a_x * np.array([np.cos(slope), 0.0, -np.sin(slope)])
    C = euler_to_dcm(np.array([0.0, slope + k * a_x, 0.0]))            # C_b_n
    f_b = C.T @ (a_n - g_n)
    m = nhc(v_n, C, np.zeros(3), np.eye(3), np.zeros(3), 0.1, 0.1, INS15, ("z",))
    va = suspension_pitch_regressor(v_n, C, f_b, np.eye(3), g_n)
    assert m.z[0] == pytest.approx(-v * np.sin(k * a_x), rel=1e-9)      # the violation
    assert va == pytest.approx(v * a_x * np.cos(k * a_x) ** 2, rel=1e-9)
    assert abs(m.z[0] + k * va) < 1e-3 * abs(m.z[0])                   # explained
