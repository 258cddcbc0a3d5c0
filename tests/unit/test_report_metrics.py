"""report.metrics: errors of a simulated trajectory against its truth with injected offsets,
time alignment, lever arm, outage windows, consistency."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import yaml

from insproc import earth
from insproc.attitude import euler_to_dcm
from insproc.errors import DataError
from insproc.pipeline.scenario import resolve_scenario, run_scenario
from insproc.report.metrics import (
    EXPECTED_INSIDE, compare, euler_error, horizontal_stats, interpolate_trajectory,
    position_nees,
)
from insproc.timeseries import Trajectory

# Named tolerances, with their units.
ATOL_OFFSET_M = 1e-6         # 1 um: a constant offset survives the curvilinear differences
ATOL_OFFSET_DEG = 1e-9       # an Euler offset survives the DCM round trip
ATOL_INTERP_POS_M = 1e-4     # Hermite position from a 10 Hz reference (linear would give ~1 mm)
ATOL_INTERP_VEL_M_S = 5e-3   # linear velocity between 10 Hz samples, 0.9 m/s^2 turning
ATOL_INTERP_ATT_DEG = 0.05   # rotation-vector attitude across the yaw-rate steps
ATOL_LEVER_POS_M = 1e-5      # lever arm applied in curvilinear form (second order ~1e-7 m)
ATOL_LEVER_VEL_M_S = 5e-4    # Earth and transport rates left out of the lever-arm velocity

SCENARIO = """\
name: report-test
seed: 3
start: {position: [45, 7, 100], heading: 10 deg}
imu: {rate: 50 Hz, kind: rate}
gnss: {rate: 1 Hz, sigma: 0.5 m, lever_arm: [0.5, -0.3, -1.2], outages: [[12, 18], [30, 36]]}
segments:
  - stationary: {duration: 5 s}
  - accelerate: {speed: 5 m/s, acceleration: 1 m/s^2}
  - turn: {angle: 90 deg, rate: 10 deg/s}
  - cruise: {duration: 10 s}
  - turn: {angle: -60 deg, radius: 30 m}
  - cruise: {duration: 5 s}
"""
OUTAGES = ((12.0, 18.0), (30.0, 36.0))
LEVER_ARM_M = np.array([0.5, -0.3, -1.2])


@pytest.fixture(scope="module")
def sim():
    scen = resolve_scenario(yaml.safe_load(SCENARIO))
    return run_scenario(scen)


@pytest.fixture(scope="module")
def truth(sim):
    return sim.truth


def offset_copy(truth: Trajectory, north_m=0.0, east_m=0.0, down_m=0.0, yaw_deg=0.0,
                **changes) -> Trajectory:
    """A copy of the truth moved by NED offsets [m] (arrays or scalars) and turned in yaw."""
    R_N, R_E = earth.radii_of_curvature(truth.L_b)
    h = truth.h_b
    euler = truth.euler()
    euler[:, 2] += np.radians(yaw_deg)
    return replace(truth, L_b=truth.L_b + north_m / (R_N + h),
                   lambda_b=truth.lambda_b + east_m / ((R_E + h) * np.cos(truth.L_b)),
                   h_b=h - down_m, C_b_n=euler_to_dcm(euler), **changes)


def test_injected_offsets_give_exactly_those_figures(truth):
    traj = offset_copy(truth, north_m=1.0, yaw_deg=0.5)
    comp = compare(traj, truth, outages=OUTAGES)
    st = comp.stats
    assert len(comp) == len(truth) and comp.info["overlap_fraction"] == 1.0
    north = st["position"]["north"]
    assert north["mean_m"] == pytest.approx(1.0, abs=ATOL_OFFSET_M)
    assert north["rms_m"] == pytest.approx(1.0, abs=ATOL_OFFSET_M)
    assert north["max_abs_m"] == pytest.approx(1.0, abs=ATOL_OFFSET_M)
    assert north["std_m"] < ATOL_OFFSET_M
    for axis in ("east", "down"):
        assert st["position"][axis]["max_abs_m"] < ATOL_OFFSET_M
    for key in ("rms_m", "mean_m", "cep50_m", "cep95_m", "max_m"):
        assert st["position"]["horizontal"][key] == pytest.approx(1.0, abs=ATOL_OFFSET_M), key
    assert st["position"]["vertical"]["max_abs_m"] < ATOL_OFFSET_M
    yaw = st["attitude"]["yaw"]
    assert yaw["mean_deg"] == pytest.approx(0.5, abs=ATOL_OFFSET_DEG)
    assert yaw["rms_deg"] == pytest.approx(0.5, abs=ATOL_OFFSET_DEG)
    assert yaw["max_abs_deg"] == pytest.approx(0.5, abs=ATOL_OFFSET_DEG)
    for axis in ("roll", "pitch"):
        assert st["attitude"][axis]["max_abs_deg"] < ATOL_OFFSET_DEG
    for axis in ("north", "east", "down"):
        assert st["velocity"][axis]["max_abs_m_s"] == 0.0
    # the same figures in every outage window
    assert [(o["start_s"], o["end_s"]) for o in st["outages"]] == list(OUTAGES)
    for o in st["outages"]:
        assert o["horizontal"]["max_m"] == pytest.approx(1.0, abs=ATOL_OFFSET_M)
        assert o["yaw_max_abs_deg"] == pytest.approx(0.5, abs=ATOL_OFFSET_DEG)


def test_errors_agree_with_the_exact_ned_offset(truth, rng):
    """Curvilinear differences vs the ECEF offset rotated into n (independent path)."""
    n = len(truth)
    dn, de, dd = (rng.normal(0.0, 2.0, n) for _ in range(3))
    traj = offset_copy(truth, dn, de, dd)
    comp = compare(traj, truth)
    exact = earth.llh_to_ned_offset(traj.L_b, traj.lambda_b, traj.h_b, truth.L_b, truth.lambda_b,
                                    truth.h_b)
    np.testing.assert_allclose(comp.dr_n, exact, atol=1e-5)   # second order: |d|^2 / R
    np.testing.assert_allclose(comp.dr_n, np.column_stack([dn, de, dd]), atol=ATOL_OFFSET_M)


def test_cep50_cep95_are_numpy_percentiles(truth, rng):
    n = len(truth)
    traj = offset_copy(truth, rng.normal(0.0, 1.5, n), rng.normal(0.3, 0.7, n))
    comp = compare(traj, truth)
    hor = np.hypot(comp.dr_n[:, 0], comp.dr_n[:, 1])
    h = comp.stats["position"]["horizontal"]
    assert h["cep50_m"] == np.percentile(hor, 50)
    assert h["cep95_m"] == np.percentile(hor, 95)
    assert h["max_m"] == hor.max()
    assert h["rms_m"] == pytest.approx(np.sqrt(np.mean(hor**2)), rel=1e-12)
    assert h["cep50_m"] < h["cep95_m"] < h["max_m"]


def test_outage_table_lists_each_window(truth):
    """A north drift of 1 cm/s: each window's maximum is its end value."""
    drift = 0.01 * (truth.time - truth.time[0])
    traj = offset_copy(truth, north_m=drift)
    windows = list(OUTAGES) + [(100.0, 110.0)]          # the last lies after the trajectory
    comp = compare(traj, truth, outages=windows)
    table = comp.stats["outages"]
    assert [o["index"] for o in table] == [1, 2, 3]
    assert [(o["start_s"], o["end_s"]) for o in table] == windows
    for o, (a, b) in zip(table, windows):
        inside = (truth.time >= a) & (truth.time <= b)
        assert o["epochs"] == int(inside.sum())
        assert o["duration_s"] == b - a
        if o["epochs"]:
            end = drift[inside][-1]
            assert o["horizontal"]["max_m"] == pytest.approx(end, abs=ATOL_OFFSET_M)
            assert o["horizontal_end_m"] == pytest.approx(end, abs=ATOL_OFFSET_M)
            assert o["horizontal"]["rms_m"] == pytest.approx(np.sqrt(np.mean(drift[inside] ** 2)),
                                                             abs=ATOL_OFFSET_M)
    assert table[2]["epochs"] == 0 and table[2]["horizontal"]["max_m"] is None
    outside = comp.stats["outside_outages"]
    assert outside["epochs"] == len(truth) - table[0]["epochs"] - table[1]["epochs"]


def test_reference_at_another_rate_is_interpolated(truth):
    ref = truth.take(slice(None, None, 5))                 # 10 Hz against the 50 Hz trajectory
    comp = compare(truth, ref)
    assert comp.info["compared_epochs"] == np.sum(truth.time <= ref.time[-1])
    assert comp.info["reference_rate_hz"] == pytest.approx(10.0)
    st = comp.stats
    assert st["position"]["3d"]["max_m"] < ATOL_INTERP_POS_M
    assert st["velocity"]["horizontal"]["max_m_s"] < ATOL_INTERP_VEL_M_S
    for axis in ("roll", "pitch", "yaw"):
        assert st["attitude"][axis]["max_abs_deg"] < ATOL_INTERP_ATT_DEG
    # exact at the reference's own samples
    at = interpolate_trajectory(ref, ref.time)
    np.testing.assert_array_equal(at.L_b, ref.L_b)
    np.testing.assert_allclose(at.C_b_n, ref.C_b_n, atol=1e-15)


def test_partial_overlap_and_gaps(truth):
    t = truth.time
    late = truth.between(t[0] + 0.3 * truth.duration, None).take(slice(None, None, 5))
    comp = compare(truth, late)
    expected = np.sum((t >= late.time[0]) & (t <= late.time[-1]))
    assert comp.info["compared_epochs"] == expected
    assert comp.info["overlap_fraction"] == pytest.approx(expected / len(truth))
    assert comp.time[0] >= late.time[0]
    # a 5 s hole in the reference is not interpolated across
    hole = (late.time > 25.0) & (late.time < 30.0)
    comp2 = compare(truth, late.take(~hole))
    assert not np.any((comp2.time > 25.05) & (comp2.time < 29.95))
    assert comp2.info["compared_epochs"] < expected - 4.5 * 50


def test_too_little_overlap_is_refused(truth):
    t = truth.time
    short = truth.between(None, t[0] + 0.3 * truth.duration)
    with pytest.raises(DataError, match=r"covers 30\.\d % .* less than the required 50 %"):
        compare(truth, short)
    assert compare(truth, short, min_overlap=0.25).info["overlap_fraction"] == pytest.approx(0.3, abs=0.01)
    shifted = replace(truth, time=truth.time + 1000.0)
    with pytest.raises(DataError, match="do not overlap in time") as exc:
        compare(truth, shifted)
    assert "\n" not in str(exc.value) and "1000.000" in str(exc.value)


def test_reference_at_the_antenna(sim, truth):
    """Antenna positions made through ECEF (independent of the curvilinear form used inside),
    antenna velocity from the error-free gyro rates."""
    l = LEVER_ARM_M
    r_e = earth.llh_to_ecef(truth.L_b, truth.lambda_b, truth.h_b)
    C_n_e = np.swapaxes(earth.C_e_n(truth.L_b, truth.lambda_b), -1, -2)
    L_a, lambda_a, h_a = earth.ecef_to_llh(r_e + np.einsum("nij,nj->ni", C_n_e, truth.C_b_n @ l))
    v_a = truth.v_eb_n + np.einsum("nij,nj->ni", truth.C_b_n, np.cross(sim.imu.gyro, l))
    antenna = Trajectory(time=truth.time, L_b=L_a, lambda_b=lambda_a, h_b=h_a, v_eb_n=v_a,
                         C_b_n=truth.C_b_n)
    comp = compare(truth, antenna, l_ba_b=l)
    assert comp.info["reference_point"] == "antenna"
    assert comp.stats["position"]["3d"]["max_m"] < ATOL_LEVER_POS_M
    assert np.abs(comp.dv_n).max() < ATOL_LEVER_VEL_M_S
    plain = compare(truth, antenna)          # without the lever arm: off by the lever arm
    assert plain.stats["position"]["3d"]["max_m"] == pytest.approx(np.linalg.norm(l), rel=1e-6)
    assert np.abs(plain.dv_n).max() > 0.05


def test_yaw_error_is_wrapped():
    n = 200
    yaw = np.radians(np.linspace(170.0, 190.0, n))           # crosses +-180
    euler = np.column_stack([np.zeros(n), np.zeros(n), yaw])
    euler_t = euler + np.radians([0.0, 0.0, 0.5])
    d = euler_error(euler_to_dcm(euler_t), euler_to_dcm(euler))
    np.testing.assert_allclose(np.degrees(d[:, 2]), 0.5, atol=1e-9)
    d = euler_error(euler_to_dcm(euler - np.radians([0, 0, 0.5])), euler_to_dcm(euler))
    np.testing.assert_allclose(np.degrees(d[:, 2]), -0.5, atol=1e-9)


def with_sigmas(truth, rng, scale_sigma=1.0):
    """Position errors drawn from N(0, sigma) with sigma varying along the run, the sigma
    column scaled by ``scale_sigma`` (1: consistent; < 1: over-confident)."""
    n = len(truth)
    sigma = np.column_stack([np.linspace(0.5, 2.0, n), np.linspace(1.0, 0.3, n), np.full(n, 1.5)])
    err = rng.normal(size=(n, 3)) * sigma
    traj = offset_copy(truth, err[:, 0], err[:, 1], err[:, 2], sigma_r_n=sigma * scale_sigma)
    return traj, err, sigma


def test_consistency_of_a_consistent_solution(truth, rng):
    traj, err, sigma = with_sigmas(truth, rng)
    comp = compare(traj, truth)
    cons = comp.stats["consistency"]
    n = len(truth)
    for i, axis in enumerate(("north", "east", "down")):
        d = cons["position"][axis]
        assert d["epochs"] == n
        for k in (1, 2, 3):
            counted = np.mean(np.abs(err[:, i]) <= k * sigma[:, i])   # from the injected errors
            assert abs(d[f"within_{k}_sigma"] - counted) <= 1 / n
            # binomial spread over ~2100 epochs: 4 sigma < 0.045
            assert abs(d[f"within_{k}_sigma"] - EXPECTED_INSIDE[k]) < 0.045
    assert cons["velocity"] is None and cons["attitude"] is None
    nees = cons["position_nees"]
    assert nees["epochs"] == n and nees["dof"] == 3
    lo, hi = nees["mean_band_independent"]
    assert lo < nees["mean"] < hi                       # independent epochs: the band holds
    assert abs(nees["fraction_inside_epoch_band"] - 0.95) < 0.025


def test_consistency_flags_an_over_confident_solution(truth, rng):
    traj, _, _ = with_sigmas(truth, rng, scale_sigma=0.5)
    nees = compare(traj, truth).stats["consistency"]["position_nees"]
    assert nees["mean"] == pytest.approx(12.0, rel=0.1)   # 3 / 0.5^2
    assert nees["mean"] > nees["mean_band_independent"][1]
    assert nees["fraction_above_epoch_band"] > 0.3


def test_nees_band_matches_the_chi_square_table():
    """chi-square(3) 2.5 % and 97.5 % points, from the standard table: 0.2158 and 9.3484."""
    nees = position_nees(np.zeros((1, 3)), np.ones((1, 3)))
    assert nees["epoch_band"] == pytest.approx([0.2158, 9.3484], abs=1e-4)
    assert nees["mean"] == 0.0
    assert position_nees(np.zeros((2, 3)), np.full((2, 3), np.nan))["mean"] is None


def test_horizontal_stats_of_nothing_and_nan():
    assert horizontal_stats(np.empty(0))["cep95_m"] is None
    s = horizontal_stats(np.array([1.0, np.nan, 3.0]))
    assert s["max_m"] == 3.0 and s["cep50_m"] == 2.0


def test_comparison_is_json_ready(truth, rng):
    traj, _, _ = with_sigmas(truth, rng)
    comp = compare(traj, truth, outages=OUTAGES)
    text = json.dumps(comp.to_dict(), allow_nan=False)
    back = json.loads(text)
    assert back["stats"]["position"]["horizontal"]["cep95_m"] == comp.stats["position"]["horizontal"]["cep95_m"]
    arrays = json.loads(json.dumps(comp.to_dict(arrays=True), allow_nan=False))["arrays"]
    assert len(arrays["time_s"]) == len(comp) and len(arrays["dr_n_m"]) == 3
    assert math.isclose(arrays["dr_n_m"][0][5], comp.dr_n[5, 0])
