"""RTS smoother over the closed-loop forward filter (issue acceptance figures).

Tactical car: configs/scenarios/car-15min.yaml with the 33-state filter of test_forward
(two 60 s outages with turns).  Consumer car: configs/scenarios/car-consumer.yaml with NHC
(sideslip state) and 30 s outages.
"""

import numpy as np
import pytest

from insproc.estimation import smoother
from insproc.estimation.forward import FilterSettings, run_forward
from insproc.estimation.history import MemoryStore
from insproc.estimation.states import StateLayout
from insproc.nav.increments import compute_increments
from insproc.sensors.grades import load_grade
from tests.integration.filter_harness import errors, simulate, true_init
from tests.integration.test_forward import settings

pytestmark = pytest.mark.slow


def forward_and_smoothed(sim, s, **kw):
    store = MemoryStore()
    res = run_forward(sim.imu, true_init(sim.truth), s, gnss=sim.gnss, store=store, **kw)
    ep = smoother.rts(store)
    inc = compute_increments(sim.imu, coning_sculling=s.coning_sculling)
    tr = smoother.trajectory_between(0, ep.index.size - 1, sim.imu.time, inc, ep, s.layout,
                                     hold_height=s.hold_height)
    return res, ep, tr


@pytest.fixture(scope="module")
def tactical():
    scen, sim = simulate("car-15min.yaml", 1)
    s = settings(scen)
    return (scen, sim, s) + forward_and_smoothed(sim, s)


def test_store_reproduces_the_forward_solution_exactly(tactical):
    scen, sim, s, res, ep, _ = tactical
    inc = compute_increments(sim.imu, coning_sculling=True)
    fw = smoother.trajectory_between(0, ep.index.size - 1, sim.imu.time, inc, ep, s.layout,
                                     hold_height=False, smoothed=False)
    np.testing.assert_array_equal(fw.L_b, res.trajectory.L_b)
    np.testing.assert_array_equal(fw.v_eb_n, res.trajectory.v_eb_n)
    np.testing.assert_array_equal(fw.C_b_n, res.trajectory.C_b_n)


def test_tactical_outages_accuracy_and_consistency(tactical):
    scen, sim, s, res, ep, tr = tactical
    t = sim.truth.time
    inside = [(t >= a) & (t <= b) for a, b in scen.gnss.outages]
    f_dr, f_dv, f_dpsi = errors(res.trajectory, sim.truth)
    s_dr, s_dv, s_dpsi = errors(tr, sim.truth)
    f_h, s_h = np.hypot(f_dr[:, 0], f_dr[:, 1]), np.hypot(s_dr[:, 0], s_dr[:, 1])
    for w in inside:
        assert s_h[w].max() <= 0.25 * f_h[w].max()
    rms = lambda a: np.sqrt(np.mean(np.sum(a * a, axis=1)))  # noqa: E731
    assert rms(s_dr) <= rms(f_dr)
    assert rms(s_dv) <= rms(f_dv)
    assert rms(s_dpsi) <= rms(f_dpsi)
    # smoothed sigma never above the forward sigma (epochs and IMU rate)
    f_sig = np.sqrt(res.epochs["P_diag"])
    assert np.all(np.sqrt(ep.P_diag) <= f_sig * (1 + 1e-9) + 1e-15)
    for name in ("sigma_r_n", "sigma_v_n", "sigma_euler"):
        assert np.all(getattr(tr, name) <= getattr(res.trajectory, name) * (1 + 1e-9) + 1e-15)
    # consistency: inside 3 smoothed sigma on >= 99 % of epochs, per axis
    for err, sig in ((s_dr, tr.sigma_r_n), (s_dv, tr.sigma_v_n)):
        assert np.all(np.mean(np.abs(err) < 3 * sig, axis=0) >= 0.99)
    # attitude: error vector about N, E, D against roll/pitch/yaw sigmas (level vehicle)
    att_sig = np.sqrt(ep.P_diag[:, :3])
    e_idx = ep.index
    assert np.all(np.mean(np.abs(s_dpsi[e_idx]) < 3 * att_sig, axis=0) >= 0.99)


def test_smoothed_biases_are_good_from_the_start(tactical):
    scen, sim, s, res, ep, _ = tactical
    e = sim.record["imu"]["errors"]
    true_ba = np.array(e["errors"]["b_a_m_per_s2"]) + np.array(e["accel"]["in_run_bias_start_m_per_s2"])
    true_bg = (np.array(e["errors"]["b_g_rad_per_s"]) + np.array(e["gyro"]["in_run_bias_start_rad_per_s"])
               + np.array(e["errors"]["G_g_rad_per_s_per_m_per_s2"]) @ [0.0, 0.0, -9.81])
    lay = s.layout
    nom = smoother.smoothed_nominal(ep.nominal, ep.delta, lay)
    k = int(np.searchsorted(ep.time, ep.time[0] + 30.0))          # 30 s into the run
    sig_s = np.sqrt(ep.P_diag[k])
    b_s = nom[k, 15:21]
    truth = np.concatenate([true_ba, true_bg])
    assert np.all(np.abs(b_s - truth) < 2 * sig_s[9:15])
    # the forward filter has not converged there: its sigmas are several times larger
    f_sig = np.sqrt(res.epochs["P_diag"][k, 9:15])
    assert np.median(f_sig / sig_s[9:15]) > 2.0


@pytest.mark.parametrize("sideslip", [False, True])
def test_consumer_car_with_nhc_short_outages(sideslip):
    """Plain NHC (lateral constraint skipped in turns): smoothed max <= 30 % of the forward max
    in both 30 s outages.  With the sideslip state the forward filter itself is within about
    1 m of the floor that the 1.5 m GNSS noise sets for the smoother (0.3 m RMS outside the
    outages), so the ratio is not the measure there: the smoothed error must stay below 1 m
    and inside 3 smoothed sigma."""
    scen, sim = simulate("car-consumer.yaml", 3, gnss={"outages": [[180, 210], [480, 510]]})
    layout = StateLayout.from_options(accel_scale=True, gyro_scale=True, accel_cross_coupling=True,
                                      gyro_cross_coupling=True, sideslip=sideslip)
    s = FilterSettings(spec=load_grade("consumer"), layout=layout, l_ba_b=scen.gnss.l_ba_b,
                       init_sigma_r_n=(1.5,) * 3, init_sigma_v_n=(0.1,) * 3,
                       init_sigma_euler=tuple(np.radians([1.0, 1.0, 3.0])), nhc=True)
    res, ep, tr = forward_and_smoothed(sim, s)
    t = sim.truth.time
    f_dr = errors(res.trajectory, sim.truth)[0]
    s_dr = errors(tr, sim.truth)[0]
    for a, b in scen.gnss.outages:
        w = (t >= a) & (t <= b)
        f_max = np.hypot(f_dr[w, 0], f_dr[w, 1]).max()
        s_max = np.hypot(s_dr[w, 0], s_dr[w, 1]).max()
        if sideslip:
            assert s_max <= 1.0
            assert np.all(np.abs(s_dr[w, :2]) < 3 * tr.sigma_r_n[w, :2])
        else:
            assert s_max <= 0.30 * f_max, (a, f_max, s_max)
