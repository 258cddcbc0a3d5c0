"""Pedestrian gait in the simulator: error-free body and foot IMUs integrate back to the truth,
stance phases are at rest, the step truth is consistent with the configuration and the motion."""

import numpy as np
import pytest
import yaml

from insproc import earth
from insproc.attitude import dcm_to_rotvec
from insproc.errors import ConfigError
from insproc.nav.mechanization import NavState, strapdown
from insproc.pipeline.scenario import resolve_scenario, run_scenario
from insproc.sensors.gait import GaitSpec, evaluate_channel
from insproc.sensors.motion import Channel
from insproc.sensors.simulate import (AttitudeModel, Segment, _interp_truth, build_gait_profile,
                                      simulate_imu)

D = np.radians
L0, LAM0, H0 = D(52.2), D(0.12), 20.0
#: error-free round trip through the precision strapdown [m], [rad]
ATOL_POS_BODY_M = 0.01
ATOL_POS_FOOT_M = 0.05
ATOL_ATT_RAD = 1e-5

WALK = [Segment("stationary", duration=3.0),
        Segment("walk", duration=8.0, step_length=0.75, step_frequency=1.85),
        Segment("turn", angle=D(90), rate=D(45)),
        Segment("walk", duration=6.0, step_length=0.62, step_frequency=1.6),
        Segment("run", duration=5.0),
        Segment("walk", duration=3.0),
        Segment("stairs", height=1.7, step_height=0.17),
        Segment("walk", duration=3.0),
        Segment("stand", duration=3.0)]


def walk(mount, rate=200.0, kind="increment", seed=1, segments=WALK, **spec):
    prof, gait = build_gait_profile(segments, GaitSpec(mount=mount, **spec),
                                    np.random.default_rng(seed), course0=D(30))
    truth, imu = simulate_imu(prof, AttitudeModel("pedestrian"), L0, LAM0, H0, rate, kind,
                              gait=gait)
    return prof, gait, truth, imu


def ins_errors(truth, imu):
    init = NavState(truth.time[0], truth.L_b[0], truth.lambda_b[0], truth.h_b[0],
                    truth.v_eb_n[0], truth.C_b_n[0])
    out = strapdown(imu, init)
    ned = earth.llh_to_ned_offset(out.L_b, out.lambda_b, out.h_b, truth.L_b, truth.lambda_b,
                                  truth.h_b)
    att = np.linalg.norm(dcm_to_rotvec(out.C_b_n @ np.swapaxes(truth.C_b_n, 1, 2)), axis=1)
    return np.abs(ned).max(), att.max()


@pytest.fixture(scope="module")
def body():
    return walk("body")


@pytest.fixture(scope="module")
def foot():
    return walk("foot")


def test_evaluate_channel_is_channel_evaluate(rng):
    ch = Channel(base=0.3)
    for start in np.sort(rng.uniform(0.0, 50.0, 40)):
        ch.add(float(start), float(rng.uniform(0.1, 3.0)), float(rng.normal()))
    t = rng.uniform(-5.0, 60.0, 2000)                      # unsorted, before, inside, after
    for a, b in zip(evaluate_channel(ch, t, 0.0), ch.evaluate(t, 0.0)):
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("mount", ["body", "foot"])
def test_error_free_imu_integrates_back_to_the_truth(mount, body, foot):
    """Exact increments of the smooth truth: what is left is the strapdown's own algorithm
    error at 200 Hz, which falls with the sample rate (checked against 400 Hz)."""
    _, gait, truth, imu = body if mount == "body" else foot
    pos, att = ins_errors(truth, imu)
    assert pos < (ATOL_POS_BODY_M if mount == "body" else ATOL_POS_FOOT_M)
    assert att < ATOL_ATT_RAD
    _, _, truth4, imu4 = walk(mount, rate=400.0)
    pos4, att4 = ins_errors(truth4, imu4)
    assert pos4 < pos / 3.0


@pytest.fixture(scope="module")
def handheld():
    return {m: walk(m) for m in ("texting", "swinging", "pocket")}


@pytest.mark.parametrize("mount", ["texting", "swinging", "pocket"])
def test_handheld_imu_integrates_back_to_the_truth(mount, handheld):
    """The hand-held device's rates and accelerations are those of its truth trajectory."""
    _, _, truth, imu = handheld[mount]
    pos, att = ins_errors(truth, imu)
    assert pos < ATOL_POS_BODY_M
    assert att < ATOL_ATT_RAD


#: device yaw minus the walking direction [deg] (mean, range while walking straight)
HANDHELD_YAW = {"texting": (0.0, 3.5), "swinging": (32.0, 3.0), "pocket": (-63.0, 4.0)}


@pytest.mark.parametrize("mount", ["texting", "swinging", "pocket"])
def test_handheld_geometry(mount, handheld, body):
    """The device hangs on its limb: the hand stays 0.6 m from the shoulder (swinging), the
    pocket 0.21 m from the hip; the device yaw keeps its offset from the walking direction."""
    prof, gait, truth, imu = handheld[mount]
    _, _, trunk, _ = body                                  # the same walker (seed), the trunk
    d = earth.llh_to_ned_offset(truth.L_b, truth.lambda_b, truth.h_b, trunk.L_b,
                                trunk.lambda_b, trunk.h_b)
    hm = gait.spec.hand_mount()
    # at the start (standing) the device is at pivot + radius from the trunk point; the
    # horizontal positions start together, the height is the device's own
    o0 = np.asarray(hm.pivot) + np.asarray(hm.radius)
    o0[2] = 0.0
    chi0 = D(30)
    R0 = np.array([[np.cos(chi0), -np.sin(chi0), 0], [np.sin(chi0), np.cos(chi0), 0], [0, 0, 1]])
    rel = d + R0 @ o0                                       # device - trunk point, NED
    if mount != "texting":
        # pivot in NED: rotate the W-frame pivot with the course of the path
        chi = prof.course0 + evaluate_channel(prof.turn_rate, truth.time, prof.t0)[3]
        c, s = np.cos(chi), np.sin(chi)
        px, py, pz = hm.pivot
        pivot = np.stack([c * px - s * py, s * px + c * py, np.full_like(c, pz)], -1)
        r = np.linalg.norm(rel - pivot, axis=1)
        np.testing.assert_allclose(r, np.linalg.norm(hm.radius), atol=2e-3)
    # yaw against the course of the path while walking straight
    k = evaluate_channel(prof.speed, truth.time, prof.t0)[0]
    r_t = evaluate_channel(prof.turn_rate, truth.time, prof.t0)[0]
    chi = prof.course0 + evaluate_channel(prof.turn_rate, truth.time, prof.t0)[3]
    walking = (k > 1.0) & (np.abs(r_t) < 1e-6)
    dyaw = np.degrees(np.angle(np.exp(1j * (truth.euler()[walking, 2] - chi[walking]))))
    mean, half = HANDHELD_YAW[mount]
    assert abs(np.mean(dyaw) - mean) < 1.5
    assert np.abs(dyaw - mean).max() < half + 1.0
    if mount == "swinging":                                # a pendulum at the stride frequency
        w = np.linalg.norm(imu.gyro, axis=1) * 200.0
        assert np.degrees(w.max()) > 120.0


def test_foot_stance_phases_are_at_rest(foot):
    """Inside the stance intervals the foot does not move: zero velocity, level, the IMU sees
    gravity and the Earth rate only; in between it swings."""
    prof, gait, truth, _ = foot
    _, imu = simulate_imu(prof, AttitudeModel("pedestrian"), L0, LAM0, H0, 200.0, "rate",
                          gait=gait)
    stance = gait.steps.stance
    inside = np.zeros(len(truth), bool)
    for a, b in stance:
        inside |= (truth.time >= a) & (truth.time <= b)
    assert 0.35 < inside.mean() < 0.75
    assert np.all(truth.v_eb_n[inside] == 0.0)
    assert np.abs(np.diff(truth.L_b)[inside[1:] & inside[:-1]]).max() == 0.0
    g = np.linalg.norm(earth.gravity_ned(truth.L_b[inside], truth.h_b[inside]), axis=1)
    np.testing.assert_allclose(np.linalg.norm(imu.accel[inside], axis=1), g, rtol=1e-12)
    w_ie_b = np.einsum("nji,nj->ni", truth.C_b_n[inside], earth.earth_rate_ned(truth.L_b[inside]))
    np.testing.assert_allclose(imu.gyro[inside], w_ie_b, atol=1e-15)
    # the swings: a foot moving at up to several m/s and rotating fast
    speed = np.linalg.norm(truth.v_eb_n[~inside], axis=1)
    assert speed.max() > 3.0
    assert np.degrees(np.abs(imu.gyro[~inside, 1]).max()) > 200.0
    assert np.degrees(np.abs(truth.euler()[:, 1]).max()) == pytest.approx(25.0, abs=0.1)
    # realistic stance phases while walking (not the rests before, between and after bouts)
    dur = np.diff(stance, axis=1)[:, 0]
    walking = dur[(dur < 2.0)]
    assert 0.25 < np.median(walking) < 0.7 and walking.min() >= 0.1


def test_step_truth_follows_the_segments(body):
    prof, gait, _, _ = body
    st = gait.steps
    assert len(st) > 50
    assert np.all(np.diff(st.time) > 0)
    assert np.all(st.foot[::2] == "right") and np.all(st.foot[1::2] == "left")
    # every step and the closing half steps add up to the distance walked
    distance = evaluate_channel(prof.speed, np.array([prof.t_end]), prof.t0)[3][0]
    assert st.length.sum() + st.closing_distance.sum() == pytest.approx(distance, rel=1e-12)
    # the kinds in their order, at the configured gaits
    kinds = [k for i, k in enumerate(st.kind) if i == 0 or k != st.kind[i - 1]]
    assert kinds == ["walking", "running", "walking", "stairs", "walking"]
    stairs = st.kind == "stairs"
    assert 10 <= stairs.sum() <= 13               # ten stairs, climbed in and out smoothly
    assert st.height_change.sum() == pytest.approx(1.7, abs=1e-9)
    assert st.height_change[stairs].sum() == pytest.approx(1.7, abs=1e-3)
    assert np.median(st.length[stairs]) == pytest.approx(0.3, rel=0.02)
    run = st.kind == "running"
    assert np.median(st.length[run]) == pytest.approx(1.1, rel=0.05)
    assert np.median(st.frequency[run]) == pytest.approx(2.8, rel=0.05)
    first = (st.time > 4.5) & (st.time < 11.0)
    assert np.mean(st.length[first]) == pytest.approx(0.75, rel=0.03)
    # step intervals are the inverse cadence
    dt = np.diff(st.time)[first[1:] & first[:-1]]
    f_mid = st.frequency[1:][first[1:] & first[:-1]]
    np.testing.assert_allclose(dt, 1.0 / f_mid, rtol=0.05)


def test_per_step_variation(body):
    """Cadence and length vary per step; a faster step is a longer one."""
    _, gait, _, _ = body
    st = gait.steps
    sel = (st.kind == "walking") & (st.time > 4.5) & (st.time < 11.0)
    L, f = st.length[sel], st.frequency[sel]
    assert 0.01 < np.std(L) / np.mean(L) < 0.06
    assert np.corrcoef(L, f)[0, 1] > 0.5
    _, g2 = build_gait_profile(WALK, GaitSpec(), np.random.default_rng(2), course0=D(30))
    _, g1 = build_gait_profile(WALK, GaitSpec(), np.random.default_rng(1), course0=D(30))
    assert np.array_equal(g1.steps.time, st.time)           # same seed, same steps
    assert not np.array_equal(g2.steps.length[:10], st.length[:10])
    _, g0 = build_gait_profile(WALK, GaitSpec(), None, course0=D(30))
    sel0 = (g0.steps.kind == "walking") & (g0.steps.time > 6.0) & (g0.steps.time < 11.0)
    np.testing.assert_allclose(g0.steps.length[sel0], 0.75, rtol=1e-6)


def test_body_is_on_the_path_at_step_events(body):
    """Surge and lateral sway are zero at the heel strikes: on straight stretches the chord
    between the body's positions at two events is the step length."""
    prof, gait, truth, _ = body
    st = gait.steps
    L, lam, h, _, _, _ = _interp_truth(truth, st.time)
    d = earth.llh_to_ned_offset(L[1:], lam[1:], h[1:], L[:-1], lam[:-1], h[:-1])
    chord = np.hypot(d[:, 0], d[:, 1])
    rate = np.abs(evaluate_channel(prof.turn_rate, st.time, prof.t0)[0])
    rate_prev = np.abs(evaluate_channel(prof.turn_rate, st.time[:-1], prof.t0)[0])
    straight = (rate[1:] == 0) & (rate_prev == 0) & (st.bout[1:] == st.bout[:-1])
    assert straight.sum() > 30
    np.testing.assert_allclose(chord[straight], st.length[1:][straight], atol=2e-4)
    # between the events the trunk bounces and sways
    assert np.ptp(truth.h_b[(truth.time > 5) & (truth.time < 10)]) > 0.03
    roll = truth.euler()[:, 0]
    assert np.degrees(np.abs(roll).max()) == pytest.approx(2.0, abs=0.1)


def test_foot_strides_join_the_footfalls(foot):
    """The foot moves between its rest positions as the swings prescribe, and on straight
    stretches each swing covers the two steps since its last heel strike."""
    _, gait, truth, _ = foot
    st, sw, stance = gait.steps, gait.swings, gait.steps.stance
    assert stance.shape[0] == sw["t_a"].size + 1
    L, lam, h, _, _, _ = _interp_truth(truth, stance.mean(axis=1))
    d = earth.llh_to_ned_offset(L[1:], lam[1:], h[1:], L[:-1], lam[:-1], h[:-1])
    np.testing.assert_allclose(d[:, :2], sw["dP"], atol=2e-3)
    np.testing.assert_allclose(-d[:, 2], sw["h_b"] - sw["h_a"], atol=1e-6)
    stride = np.hypot(sw["dP"][:, 0], sw["dP"][:, 1])
    lands = np.searchsorted(st.time, sw["t_a"] + sw["T"] - 1e-9)   # the heel strike ending it
    rows = [(j, i) for j, i in enumerate(lands)
            if 0 < i < len(st) and abs(st.time[i] - sw["t_a"][j] - sw["T"][j]) < 1e-9
            and st.bout[i - 1] == st.bout[i] and sw["psi_b"][j] == sw["psi_a"][j]
            and st.kind[i] == st.kind[i - 1] == "walking"]
    assert len(rows) > 10
    two_steps = np.array([st.length[i] + st.length[i - 1] for _, i in rows])
    np.testing.assert_allclose(stride[[j for j, _ in rows]], two_steps, atol=1e-3)
    # stairs: the foot rises with the path
    assert truth.h_b[-1] - truth.h_b[0] == pytest.approx(1.7, abs=1e-6)


def scenario(text):
    return resolve_scenario(yaml.safe_load(text))


BASE = """
name: w
seed: 3
start: {position: [52, 0, 10], heading: 0 deg}
platform: pedestrian
imu: {rate: 100 Hz, kind: increment}
"""


def test_scenario_with_gait_returns_the_steps():
    scen = scenario(BASE + """gait: {mount: foot, step_length: 0.7 m, step_frequency: 1.8 Hz}
segments:
  - stationary: {duration: 2 s}
  - walk: {steps: 10}
  - stand: {duration: 2 s}
""")
    res = run_scenario(scen)
    assert res.steps is not None and 10 <= len(res.steps) <= 12
    assert res.record["gait"]["mount"] == "foot"
    assert res.record["gait"]["steps"] == len(res.steps)
    assert res.steps.stance[0, 0] == res.truth.time[0]
    again = run_scenario(scen)
    assert np.array_equal(again.imu.accel, res.imu.accel)


@pytest.mark.parametrize("text,source", [
    ("platform: car\nimu: {rate: 100 Hz}\ngait: {mount: body}\nsegments:\n  - walk: {duration: 5 s}\n",
     "gait"),
    (BASE + "gait: {mount: hand}\nsegments:\n  - walk: {duration: 5 s}\n", "gait.mount"),
    (BASE + "gait: {step_lenght: 0.7 m}\nsegments:\n  - walk: {duration: 5 s}\n", "gait.step_lenght"),
    (BASE + "gait: {stance_fraction: 1.5}\nsegments:\n  - walk: {duration: 5 s}\n", "gait"),
    (BASE + "gait: {mount: body}\nsegments:\n  - walk: {step_length: 0.7 m}\n", "segments[0]"),
    (BASE + "gait: {mount: body}\nsegments:\n  - walk: {steps: 2.5}\n", "segments[0].walk.steps"),
    (BASE + "gait: {mount: body}\nsegments:\n  - stairs: {step_height: 0.2 m}\n", "segments[0]"),
    (BASE + "gait: {mount: foot}\nsegments:\n  - walk: {duration: 5 s}\n", "segments"),
])
def test_bad_gait_scenarios(text, source):
    with pytest.raises(ConfigError) as err:
        scenario(text)
    assert err.value.source == source


def test_walk_segments_without_a_gait_follow_the_path_level():
    """Without a gait the pedestrian segments are speed changes of the path (level body)."""
    scen = scenario(BASE + "segments:\n  - walk: {duration: 5 s, step_length: 0.7 m, "
                    "step_frequency: 2 Hz}\n  - stand: {duration: 1 s}\n")
    res = run_scenario(scen)
    assert res.steps is None
    speed = np.hypot(res.truth.v_eb_n[:, 0], res.truth.v_eb_n[:, 1])
    assert speed.max() == pytest.approx(1.4, abs=1e-9)
    assert np.abs(res.truth.euler()[:, :2]).max() < 1e-12
