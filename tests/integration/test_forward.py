"""Forward filter on simulated data with exact truth (issue acceptance figures).

Tactical car: configs/scenarios/car-15min.yaml (tactical IMU at 200 Hz, 1 Hz GNSS at 2 cm
with a 1.4 m lever arm, two 60 s outages that contain turns, stops).  The filter estimates
the 15 states of eq. 67 plus accelerometer and gyro scale factors and cross-couplings (33).
"Outside the outages" excludes the 2 s after each outage (the first two GNSS epochs that
pull the solution back).
"""

import numpy as np
import pytest

from insproc.estimation.forward import FilterSettings, run_forward
from insproc.estimation.states import StateLayout
from insproc.sensors.grades import load_grade
from tests.integration.filter_harness import errors, outside, simulate, stationary, true_init

pytestmark = pytest.mark.slow

FULL = StateLayout.from_options(accel_scale=True, gyro_scale=True, accel_cross_coupling=True,
                                gyro_cross_coupling=True)
TACTICAL_INIT = dict(init_sigma_r_n=(0.1,) * 3, init_sigma_v_n=(0.05,) * 3,
                     init_sigma_euler=tuple(np.radians([0.1, 0.1, 0.5])))


def settings(scen, **kw):
    return FilterSettings(spec=load_grade("tactical"), layout=FULL, l_ba_b=scen.gnss.l_ba_b,
                          **TACTICAL_INIT, **kw)


@pytest.fixture(scope="module")
def car():
    return simulate("car-15min.yaml", 1)


@pytest.fixture(scope="module")
def car_gnss_only(car):
    scen, sim = car
    return run_forward(sim.imu, true_init(sim.truth), settings(scen), gnss=sim.gnss)


def _split(scen, sim, res):
    dr, dv, dpsi = errors(res.trajectory, sim.truth)
    t = sim.truth.time
    out = outside(t, [(a, b + 2.0) for a, b in scen.gnss.outages])
    inside = [(t >= a) & (t <= b) for a, b in scen.gnss.outages]
    return dr, out, inside


def test_tactical_car_accuracy_and_consistency(car, car_gnss_only):
    scen, sim = car
    res = car_gnss_only
    dr, out, inside = _split(scen, sim, res)
    sig = res.trajectory.sigma_r_n
    h = np.hypot(dr[:, 0], dr[:, 1])
    assert np.sqrt(np.mean(h[out] ** 2)) <= 0.02                     # m, horizontal RMS
    nees = ((dr / sig) ** 2).sum(axis=1)
    assert 1.5 <= nees[out].mean() <= 6.0                             # 3 expected
    for axis in range(3):
        assert np.mean(np.abs(dr[out, axis]) < 2 * sig[out, axis]) >= 0.90
    for w in inside:                                                  # outages: inside 3 sigma
        assert np.mean(np.all(np.abs(dr[w, :2]) < 3 * sig[w, :2], axis=1)) >= 0.99
        # and better than the peers' 3.9-5.2 m on their comparable scenario
        assert h[w].max() < 3.0


def test_tactical_car_biases_within_three_sigma_at_the_end(car, car_gnss_only):
    scen, sim = car
    e = sim.record["imu"]["errors"]
    true_ba = np.array(e["errors"]["b_a_m_per_s2"]) + np.array(e["accel"]["in_run_bias_end_m_per_s2"])
    true_bg = np.array(e["errors"]["b_g_rad_per_s"]) + np.array(e["gyro"]["in_run_bias_end_rad_per_s"])
    # the g-dependent gyro bias G_g f (not a state) adds to the bias the filter sees: with the
    # specific force close to (0, 0, -g) for a car, that is a constant G_g (0, 0, -g)
    G_g = np.array(e["errors"]["G_g_rad_per_s_per_m_per_s2"])
    true_bg = true_bg + G_g @ np.array([0.0, 0.0, -9.81])
    ep = car_gnss_only.epochs
    assert np.all(np.abs(ep["b_a"][-1] - true_ba) < 3 * ep["sigma_b_a"][-1])
    assert np.all(np.abs(ep["b_g"][-1] - true_bg) < 3 * ep["sigma_b_g"][-1])


def test_tactical_car_with_vehicle_constraints(car):
    scen, sim = car
    st = stationary(sim.imu)
    res = run_forward(sim.imu, true_init(sim.truth), settings(scen, nhc=True, zupt=True, zaru=True),
                      gnss=sim.gnss, stationary=st)
    dr, out, inside = _split(scen, sim, res)
    h = np.hypot(dr[:, 0], dr[:, 1])
    for w in inside:
        assert h[w].max() <= 2.0                                      # m, acceptance
    assert np.sqrt(np.mean(h[out] ** 2)) <= 0.02
    assert res.stats["measurements"]["nhc"]["accepted"] > 1000


def test_gnss_outliers_are_rejected_and_nothing_else():
    scen, clean = simulate("car-15min.yaml", 1, gnss={"outages": []})
    _, dirty = simulate("car-15min.yaml", 1, gnss={"outages": [], "outliers": {"count": 10, "magnitude": "50 m"}})
    rms = {}
    for name, sim in (("clean", clean), ("dirty", dirty)):
        res = run_forward(sim.imu, true_init(sim.truth), settings(scen), gnss=sim.gnss)
        dr, _, _ = errors(res.trajectory, sim.truth)
        rms[name] = np.sqrt(np.mean(dr[:, 0] ** 2 + dr[:, 1] ** 2))
        inn = res.innovations
        pos = inn["type"] == "gnss_pos"
        rejected = np.unique(inn["time"][pos & ~inn["accepted"]])
        if name == "clean":
            assert rejected.size == 0
        else:
            outliers = np.array([o["time"] for o in sim.record["gnss"]["outliers"]])
            assert outliers.size == 10
            assert np.array_equal(np.sort(rejected), np.sort(outliers))
    assert rms["dirty"] == pytest.approx(rms["clean"], rel=0.10)


def test_long_stationary_period_with_zupt_and_zero_position():
    """10 min at rest, no GNSS: ZUPT + ZARU + zero-position keep the position within 0.1 m."""
    scen, sim = simulate("static-10min.yaml", 2,
                         imu={"rate": "100 Hz", "kind": "increment", "grade": "tactical"})
    mask = stationary(sim.imu, accel=0.1, gyro=np.radians(0.5))
    assert mask.mean() > 0.99
    s = FilterSettings(spec=load_grade("tactical"), zupt=True, zaru=True, zero_position=True,
                       init_sigma_r_n=(0.01,) * 3, init_sigma_v_n=(0.01,) * 3,
                       init_sigma_euler=tuple(np.radians([0.1, 0.1, 1.0])))
    res = run_forward(sim.imu, true_init(sim.truth), s, stationary=mask)
    dr, _, _ = errors(res.trajectory, sim.truth)
    assert np.abs(dr).max() < 0.1
    for name in ("zupt", "zaru", "zero_pos"):
        assert res.stats["measurements"][name]["rejected"] == 0


def test_lever_arm_estimated_from_zero(car):
    """The 1.4 m antenna lever arm, configured as zero, is estimated as a state."""
    scen, sim = car
    layout = StateLayout.from_options(accel_scale=True, gyro_scale=True, accel_cross_coupling=True,
                                      gyro_cross_coupling=True, lever_arm=True)
    s = FilterSettings(spec=load_grade("tactical"), layout=layout, l_ba_b=(0.0, 0.0, 0.0),
                       init_sigma_lever_arm=1.5, **TACTICAL_INIT)
    res = run_forward(sim.imu, true_init(sim.truth), s, gnss=sim.gnss)
    est = np.array(res.stats["lever_arm_m"])
    sd = np.sqrt(res.epochs["P_diag"][-1][layout.slices["l_ba_b"]])
    truth = np.array(scen.gnss.l_ba_b)
    assert np.all(np.abs(est - truth) < np.maximum(3 * sd, 0.01))
    assert np.abs(est - truth).max() < 0.1


def test_outage_sigma_agrees_with_predict(car):
    """15-state filter: its position sigma at the end of each 60 s outage agrees within 30 %
    with `predict` for the same grade along the same trajectory, started from the filter's
    own (diagonal) uncertainties at the start of the outage."""
    from insproc.estimation.predict import predict_errors

    scen, sim = car
    spec = load_grade("tactical")
    s = FilterSettings(spec=spec, l_ba_b=scen.gnss.l_ba_b, **TACTICAL_INIT)
    res = run_forward(sim.imu, true_init(sim.truth), s, gnss=sim.gnss)
    tr, ep = res.trajectory, res.epochs
    for a, b in scen.gnss.outages:
        d = ep["P_diag"][int(np.searchsorted(ep["time"], a))]
        i0, i1 = int(np.searchsorted(tr.time, a)), int(np.searchsorted(tr.time, b))
        init = {"position": tr.sigma_r_n[i0], "velocity": tr.sigma_v_n[i0],
                "attitude": np.sqrt(d[0:3]), "accel_bias": np.sqrt(d[9:12]),
                "gyro_bias": np.sqrt(d[12:15])}
        pred = predict_errors(spec, b - a, dt=0.1, trajectory=sim.truth.take(slice(i0, i1 + 1)),
                              initial_sigma=init)
        ratio = np.hypot(*tr.sigma_r_n[i1, :2]) / np.hypot(*pred.sigma_r_n[-1, :2])
        assert 1 / 1.3 <= ratio <= 1.3


def test_consumer_car_with_vehicle_constraints_and_magnetometer():
    """Consumer MEMS IMU, 1.5 m GNSS, magnetometer, NHC with the sideslip and suspension-pitch
    states: heading RMS <= 1 deg after convergence; in the 60 s outages max error <= 6 m and
    >= 3x smaller than without the constraints; the simulated car's sideslip (0.25 deg) and
    squat (0.3 deg per m/s^2) estimated within 30 %."""
    scen, sim = simulate("car-consumer.yaml", 3)
    spec = load_grade("consumer")
    init = dict(init_sigma_r_n=(1.5,) * 3, init_sigma_v_n=(0.1,) * 3,
                init_sigma_euler=tuple(np.radians([1.0, 1.0, 3.0])))
    maxima = {}
    for name, kw in (("gnss", {}), ("car", dict(nhc=True, mag_heading=True,
                                                 declination=np.radians(0.5)))):
        layout = StateLayout.from_options(accel_scale=True, gyro_scale=True, accel_cross_coupling=True,
                                          gyro_cross_coupling=True, sideslip=name == "car",
                                          suspension_pitch=name == "car")
        s = FilterSettings(spec=spec, layout=layout, l_ba_b=scen.gnss.l_ba_b, **init, **kw)
        res = run_forward(sim.imu, true_init(sim.truth), s, gnss=sim.gnss, mag=sim.mag)
        dr, out, inside = _split(scen, sim, res)
        h = np.hypot(dr[:, 0], dr[:, 1])
        maxima[name] = np.array([h[w].max() for w in inside])
        if name == "car":
            t = sim.truth.time
            yaw = res.trajectory.euler()[:, 2] - sim.truth.euler()[:, 2]
            yaw = np.angle(np.exp(1j * yaw))
            assert np.degrees(np.sqrt(np.mean(yaw[t > 100] ** 2))) <= 1.0
            assert res.stats["sideslip_rad_per_m_s2"] == pytest.approx(np.radians(0.25), rel=0.3)
            assert scen.attitude.pitch_per_long_accel == np.radians(0.3)     # the simulated squat
            assert res.stats["suspension_pitch_rad_per_m_s2"] == \
                pytest.approx(scen.attitude.pitch_per_long_accel, rel=0.3)
    print(f"60 s outage maxima: GNSS only {maxima['gnss']}, with NHC + magnetometer "
          f"{maxima['car']}; squat {np.degrees(res.stats['suspension_pitch_rad_per_m_s2']):.3f} "
          f"deg per m/s^2, sideslip {np.degrees(res.stats['sideslip_rad_per_m_s2']):.3f} deg")
    assert np.all(maxima["car"] <= 6.0)
    assert np.all(maxima["gnss"] >= 3 * maxima["car"])


def test_gyro_g_sensitivity_states_estimate_what_is_observable():
    """The 9 G_g states are weakly observable on a car drive (the sigmas fall to 70-100 % of
    their initial value), but consistent: every element within 3 sigma of the simulated matrix."""
    scen, sim = simulate("car-consumer.yaml", 3)
    layout = StateLayout.from_options(accel_scale=True, gyro_scale=True, accel_cross_coupling=True,
                                      gyro_cross_coupling=True, g_sensitivity=True)
    s = FilterSettings(spec=load_grade("consumer"), layout=layout, l_ba_b=scen.gnss.l_ba_b,
                       init_sigma_r_n=(1.5,) * 3, init_sigma_v_n=(0.1,) * 3,
                       init_sigma_euler=tuple(np.radians([1.0, 1.0, 3.0])))
    res = run_forward(sim.imu, true_init(sim.truth), s, gnss=sim.gnss)
    est = np.array(res.stats["g_sensitivity_rad_per_s_per_m_s2"]).ravel()
    truth = np.array(sim.record["imu"]["errors"]["errors"]["G_g_rad_per_s_per_m_per_s2"]).ravel()
    sd = np.sqrt(res.epochs["P_diag"][-1][layout.slices["G_g"]])
    assert np.all(np.abs(est - truth) < 3 * sd)
    assert np.sum(sd < 0.8 * s.init_sigma_g_sensitivity) >= 2   # something is learnt
