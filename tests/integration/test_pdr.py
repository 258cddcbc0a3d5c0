"""PDR on simulated walks of a body-worn consumer IMU with known steps (acceptance).

ACCEPTANCE (tutorial sec. VIII): steps detected >= 99 % with <= 1 % false detections;
distance error <= 3 % with step-length coefficients fitted from (simulated) GNSS, about
10 % with a fixed step length.  The coefficients are fitted on one walk and applied to
another walk of the same walker (another seed: other per-step variation, other sensor
errors), as a user calibrates once and then walks without GNSS.
"""

from pathlib import Path

import numpy as np
import pytest
import yaml

from insproc import earth
from insproc.cli.common import scenario_error_loader
from insproc.pipeline.config import resolve_config
from insproc.pipeline.pdr import run_pdr
from insproc.pipeline.scenario import resolve_scenario, run_scenario

SCENARIO = Path(__file__).resolve().parents[2] / "configs" / "scenarios" / "pedestrian-body-walk.yaml"
PLATFORM = Path(__file__).resolve().parents[2] / "configs" / "platforms" / "pedestrian-body.yaml"
#: acceptance bounds
MIN_DETECTED = 0.99
MAX_FALSE = 0.01
MAX_DISTANCE_ERROR_CALIBRATED = 0.03
FIXED_DISTANCE_ERROR = (0.05, 0.15)   # "about 10 %"


def simulate(seed):
    scen = resolve_scenario(yaml.safe_load(SCENARIO.read_text()))
    return run_scenario(scen, seed, load_errors=scenario_error_loader)


def config(**pdr):
    data = yaml.safe_load(PLATFORM.read_text())
    data["imu"] = {"grade": "consumer"}
    data["mag"] = {"declination": "0.5 deg"}
    data["init"] = {"position": [52.2, 0.12, 20.0]}       # the known start point of the walks
    if pdr:
        data["pdr"] = pdr
    return resolve_config(data)


def match(truth_t, truth_f, detected_t):
    """One-to-one nearest matching within 40 % of a step period: (detected share of the
    truth, false share of the detections, the detected time of each matched truth step)."""
    used = np.zeros(detected_t.size, bool)
    got = np.full(truth_t.size, np.nan)
    for i in np.argsort(truth_t):
        tol = 0.4 / truth_f[i]
        k = np.searchsorted(detected_t, truth_t[i])
        best, best_d = None, tol
        for j in (k - 1, k):
            if 0 <= j < detected_t.size and not used[j] and abs(detected_t[j] - truth_t[i]) < best_d:
                best, best_d = j, abs(detected_t[j] - truth_t[i])
        if best is not None:
            used[best] = True
            got[i] = detected_t[best]
    found = np.isfinite(got)
    return found.mean(), 1.0 - used.sum() / max(detected_t.size, 1), got


@pytest.fixture(scope="module")
def walks():
    return simulate(21), simulate(22)


@pytest.fixture(scope="module")
def calibrated(walks):
    a, _ = walks
    res = run_pdr(config(), a.imu, a.gnss, a.mag)
    assert res.info["calibration"]["fitted"]
    return res


def true_distance(sim):
    return float(sim.steps.length.sum() + sim.steps.closing_distance.sum())


def test_steps_detected(walks, calibrated):
    figures = []
    for sim in walks:
        res = run_pdr(config(calibrate="none"), sim.imu, None, sim.mag,
                      heading=None) if sim is walks[1] else calibrated
        detected, false, got = match(sim.steps.time, sim.steps.frequency, res.steps.time)
        figures.append((detected, false))
        assert detected >= MIN_DETECTED, figures
        assert false <= MAX_FALSE, figures
        # the detected step is the heel strike (the peak of the trunk's upward deceleration)
        lag = got[np.isfinite(got)] - sim.steps.time[np.isfinite(got)]
        assert abs(np.median(lag)) < 0.02 and np.percentile(np.abs(lag), 95) < 0.06


def test_distance_with_calibrated_coefficients(walks, calibrated):
    """Coefficients fitted from walk A's GNSS, used on walk B without GNSS."""
    a, b = walks
    coef = {k: list(v) for k, v in calibrated.model.coefficients.items()}
    res_b = run_pdr(config(coefficients=coef, calibrate="none"), b.imu, None, b.mag)
    assert not res_b.info["calibration"]["fitted"]
    err_b = res_b.stats["distance_m"] / true_distance(b) - 1.0
    err_a = calibrated.stats["distance_m"] / true_distance(a) - 1.0
    assert abs(err_b) <= MAX_DISTANCE_ERROR_CALIBRATED, (err_a, err_b)
    assert abs(err_a) <= MAX_DISTANCE_ERROR_CALIBRATED, (err_a, err_b)
    # the prior (uncalibrated) model is worse than the fitted one on this walker
    res_prior = run_pdr(config(calibrate="none"), b.imu, None, b.mag)
    err_prior = res_prior.stats["distance_m"] / true_distance(b) - 1.0
    assert abs(err_prior) > 1.5 * abs(err_b)


def test_distance_with_a_fixed_step_length(walks):
    _, b = walks
    res = run_pdr(config(step_model="fixed", step_length="0.7 m"), b.imu, b.gnss, b.mag)
    assert not res.info["calibration"]["fitted"]
    err = abs(res.stats["distance_m"] / true_distance(b) - 1.0)
    assert FIXED_DISTANCE_ERROR[0] <= err <= FIXED_DISTANCE_ERROR[1]


def test_track_follows_the_truth_within_its_sigma(walks, calibrated):
    a, _ = walks
    res = calibrated
    tr = a.truth
    t = res.steps.time
    L, lam = np.interp(t, tr.time, tr.L_b), np.interp(t, tr.time, tr.lambda_b)
    L0, lam0, h0 = res.start
    ned = earth.llh_to_ned_offset(L, lam, np.full(t.size, h0), L0, lam0, h0)
    dn = res.track.north - ned[:, 0]
    de = res.track.east - ned[:, 1]
    err = np.hypot(dn, de)
    sig = np.hypot(res.track.sigma_n, res.track.sigma_e)
    assert err[-1] < 0.03 * true_distance(a)
    late = t > t[0] + 60.0
    assert np.median(err[late] / sig[late]) < 2.0
    assert np.all(err[late] < 4.0 * sig[late] + 2.0)


def test_motion_types(walks, calibrated):
    """Running by frequency; stairs only with a height source (here a barometer-like height:
    the truth with 0.1 m noise, smoothed)."""
    a, _ = walks
    res = calibrated
    _, _, got = match(a.steps.time, a.steps.frequency, res.steps.time)
    k = np.searchsorted(res.steps.time, got[np.isfinite(got)])
    truth_kind = a.steps.kind[np.isfinite(got)]
    est = res.steps.kind[k]
    run = truth_kind == "running"
    assert np.mean(est[run] == "running") > 0.95
    assert np.mean(est[truth_kind == "walking"] == "walking") > 0.99
    rng = np.random.default_rng(3)
    t = a.truth.time[::10]
    h = a.truth.h_b[::10] + 0.1 * rng.normal(size=t.size)
    h = np.convolve(h, np.ones(21) / 21, mode="same")
    res_h = run_pdr(config(), a.imu, a.gnss, a.mag, height=(t, h))
    _, _, got_h = match(a.steps.time, a.steps.frequency, res_h.steps.time)
    ok = np.isfinite(got_h)
    k = np.searchsorted(res_h.steps.time, got_h[ok])
    stairs = a.steps.kind[ok] == "stairs"
    assert np.mean(res_h.steps.kind[k][stairs] == "stairs") > 0.7
    assert np.mean(res_h.steps.kind[k][~stairs] == "stairs") < 0.02


HANDHELD = Path(__file__).resolve().parents[2] / "configs" / "scenarios"
#: acceptance of the hand-held walks (issue 21): steps found, extra, distance error
HANDHELD_MIN_DETECTED = 0.97
HANDHELD_MAX_FALSE = 0.03
HANDHELD_MAX_DISTANCE_ERROR = 0.03


@pytest.fixture(scope="module", params=["texting", "swinging", "pocket"])
def handheld(request):
    scen = resolve_scenario(yaml.safe_load(
        (HANDHELD / f"pedestrian-handheld-{request.param}.yaml").read_text()))
    sim = run_scenario(scen, 22, load_errors=scenario_error_loader)
    return request.param, sim, run_pdr(config(), sim.imu, sim.gnss, sim.mag)


def test_handheld_steps_and_distance(handheld):
    """A phone held for texting, in a swinging hand, in a trouser pocket: >= 97 % of the true
    steps found, <= 3 % extra, distance within 3 % (coefficients fitted from the walk's
    GNSS, its 30 s outage included)."""
    mount, sim, res = handheld
    detected, false, _ = match(sim.steps.time, sim.steps.frequency, res.steps.time)
    err = res.stats["distance_m"] / true_distance(sim) - 1.0
    figures = (mount, detected, false, err)
    assert detected >= HANDHELD_MIN_DETECTED, figures
    assert false <= HANDHELD_MAX_FALSE, figures
    assert abs(err) <= HANDHELD_MAX_DISTANCE_ERROR, figures
    assert res.info["calibration"]["fitted"]


def test_handheld_gait_mode(handheld):
    """The swinging hand and the pocket are found as a swinging limb (two steps per swing,
    at its reversals: the heel strikes), the texting phone as the trunk's bounce."""
    mount, sim, res = handheld
    swing = np.mean(res.steps.mode.astype(str) == "swing")
    if mount == "texting":
        assert swing == 0.0
    else:
        assert swing > 0.95
        _, _, got = match(sim.steps.time, sim.steps.frequency, res.steps.time)
        lag = got[np.isfinite(got)] - sim.steps.time[np.isfinite(got)]
        assert abs(np.median(lag)) < 0.02


#: walking direction minus the device's yaw in the simulation (insproc.sensors.gait) [deg]
HANDHELD_WALK_MINUS_YAW = {"texting": 0.0, "swinging": -32.0, "pocket": 63.0}


def test_handheld_track_and_heading_offset(handheld):
    """The heading offset fitted from the GNSS course is the device's yaw on the walker, and
    the track (gyro-carried vertical, magnetometer) ends within 3 % of the distance."""
    mount, sim, res = handheld
    offset = res.info["calibration"]["heading_offset_deg"]
    assert abs(offset - HANDHELD_WALK_MINUS_YAW[mount]) < 5.0, (mount, offset)
    tr = sim.truth
    t = res.steps.time[-1:]
    L0, lam0, h0 = res.start
    ned = earth.llh_to_ned_offset(np.interp(t, tr.time, tr.L_b), np.interp(t, tr.time, tr.lambda_b),
                                  np.full(1, h0), L0, lam0, h0)
    err = float(np.hypot(res.track.north[-1] - ned[0, 0], res.track.east[-1] - ned[0, 1]))
    assert err < 0.03 * true_distance(sim), (mount, err)


@pytest.fixture(scope="module")
def body_coefficients():
    """Step-length coefficients fitted from GNSS on a body-worn walk of the same walker
    (another seed than the hand-held walks)."""
    data = yaml.safe_load((HANDHELD / "pedestrian-handheld-texting.yaml").read_text())
    data["gait"]["mount"] = "body"
    sim = run_scenario(resolve_scenario(data), 23, load_errors=scenario_error_loader)
    res = run_pdr(config(), sim.imu, sim.gnss, sim.mag)
    assert res.info["calibration"]["fitted"]
    return {k: list(v) for k, v in res.model.coefficients.items()}


def test_coefficients_carry_over_between_carrying_modes(handheld, body_coefficients):
    """A walker calibrated once with a body-worn device, then carrying the phone another way
    without GNSS: the step lengths (the cadence model; the specific-force variance term is
    the trunk's and a swinging limb's steps leave it out) stay within 3 %."""
    mount, sim, _ = handheld
    res = run_pdr(config(coefficients=body_coefficients, calibrate="none"), sim.imu, None,
                  sim.mag)
    err = res.stats["distance_m"] / true_distance(sim) - 1.0
    assert abs(err) <= HANDHELD_MAX_DISTANCE_ERROR, (mount, err)
