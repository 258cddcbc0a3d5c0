"""PDR strides as a measurement of the integrated filter (pdr.aiding,
insproc.estimation.pedestrian): a body-worn consumer IMU on a 10-minute walk with two 60 s
GNSS outages, and 200 s walks of a body-worn, a texting, a swinging-hand and a pocket
phone with a 30 s outage.  GNSS alone leaves ~70-85 m at the end of the long outages and
20-30 m on the short ones; the stride speeds (and, once the walking direction relative to
the device is learned, the zero speed across it) never make an outage worse."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from insproc import earth
from insproc.cli.common import load_run_config, scenario_error_loader
from insproc.pipeline.run import RunInputs, run
from insproc.pipeline.scenario import resolve_scenario, run_scenario

SCENARIO = Path(__file__).resolve().parents[2] / "configs" / "scenarios" / "pedestrian-body-walk.yaml"
OUTAGES = [(180.0, 240.0), (400.0, 460.0)]


@pytest.fixture(scope="module")
def walk():
    scen = resolve_scenario(yaml.safe_load(SCENARIO.read_text()))
    return run_scenario(scen, 22, load_errors=scenario_error_loader)


def _outage_maxima(sim, **changes):
    truth = sim.truth
    base = {"imu.grade": "consumer", "zupt.enabled": True, "zupt.window": 0.5,
            "zupt.accel_threshold": 0.2, "zupt.gyro_threshold": 2.0, "zupt.sigma": 0.05,
            "init.position": [52.2, 0.12, 20.0],
            "init.attitude": [float(x) for x in np.degrees(truth.euler()[0])],
            "smoother.method": "none", "gnss.outages": [list(w) for w in OUTAGES],
            "integrity.input_checks": False}
    cfg = load_run_config(None, {**base, **changes}, {})
    res = run(cfg, RunInputs(imu=sim.imu, gnss=sim.gnss, mag=sim.mag))
    traj = res.trajectory
    t = traj.time
    R_N, R_E = earth.radii_of_curvature(truth.L_b[0])
    dn = (traj.L_b - np.interp(t, truth.time, truth.L_b)) * R_N
    de = (traj.lambda_b - np.interp(t, truth.time, truth.lambda_b)) * R_E * np.cos(truth.L_b[0])
    e_h = np.hypot(dn, de)
    return [float(e_h[(t >= a) & (t <= b)].max()) for a, b in OUTAGES], res


def test_step_speeds_bound_the_outages(walk):
    walker = {"nhc.enabled": True, "nhc.sigma_lateral": 0.3, "nhc.sigma_vertical": 0.3,
              "nhc.min_speed": 0.3}
    gnss_only, _ = _outage_maxima(walk)
    aided, res = _outage_maxima(walk, **walker, **{"pdr.aiding": True})
    for g, a in zip(gnss_only, aided):
        assert a <= 25.0 and a <= 0.35 * g, (gnss_only, aided)
    odo = res.stats["filter"]["measurements"]["odometry"]
    # one update per stride (two steps): ~1030 steps
    assert odo["accepted"] > 400 and odo["rejected"] < 0.15 * odo["accepted"]


def test_pdr_aiding_with_wheel_odometry_is_refused(walk):
    from insproc.errors import ConfigError
    from insproc.timeseries import OdometryData

    cfg = load_run_config(None, {"imu.grade": "consumer", "init.position": [52.2, 0.12, 20.0],
                                 "init.attitude": [0.0, 0.0, 30.0], "pdr.aiding": True,
                                 "smoother.method": "none"}, {})
    odo = OdometryData(time=walk.truth.time[::100], v_b=np.zeros((len(walk.truth.time[::100]), 3)))
    with pytest.raises(ConfigError, match="pdr.aiding"):
        run(cfg, RunInputs(imu=walk.imu, gnss=walk.gnss, odometry=odo))


HANDHELD = Path(__file__).resolve().parents[2] / "configs" / "scenarios" / \
    "pedestrian-handheld-texting.yaml"
#: the scenario's GNSS outage [s]
HANDHELD_OUTAGE = (100.0, 130.0)
#: aided / GNSS-only outage error: at most (measured 0.06-0.15)
MAX_AIDED_SHARE = 0.5


@pytest.fixture(scope="module", params=["body", "texting", "swinging", "pocket"])
def handheld_walk(request):
    data = yaml.safe_load(HANDHELD.read_text())
    data["gait"]["mount"] = request.param
    return request.param, run_scenario(resolve_scenario(data), 22,
                                       load_errors=scenario_error_loader)


def _handheld_outage(sim, **changes):
    truth = sim.truth
    base = {"imu.grade": "consumer", "zupt.enabled": True, "zupt.window": 0.5,
            "zupt.accel_threshold": 0.2, "zupt.gyro_threshold": 2.0, "zupt.sigma": 0.05,
            "init.position": [52.2, 0.12, 20.0],
            "init.attitude": [float(x) for x in np.degrees(truth.euler()[0])],
            "smoother.method": "none", "integrity.input_checks": False}
    res = run(load_run_config(None, {**base, **changes}, {}),
              RunInputs(imu=sim.imu, gnss=sim.gnss, mag=sim.mag))
    traj = res.trajectory
    ned = earth.llh_to_ned_offset(traj.L_b, traj.lambda_b, traj.h_b,
                                  np.interp(traj.time, truth.time, truth.L_b),
                                  np.interp(traj.time, truth.time, truth.lambda_b),
                                  np.interp(traj.time, truth.time, truth.h_b))
    a, b = HANDHELD_OUTAGE
    sel = (traj.time >= a) & (traj.time <= b)
    return float(np.hypot(ned[sel, 0], ned[sel, 1]).max()), res


def test_step_speeds_never_worsen_a_handheld_outage(handheld_walk):
    """However the phone is carried, the stride speeds (a speed magnitude: the device's
    forward axis is not the walking direction in a hand or a pocket) bound the outage."""
    mode, sim = handheld_walk
    gnss_only, _ = _handheld_outage(sim)
    aided, res = _handheld_outage(sim, **{"pdr.aiding": True})
    assert aided <= MAX_AIDED_SHARE * gnss_only, (mode, gnss_only, aided)
    odo = res.stats["filter"]["measurements"]["odometry"]
    assert odo["accepted"] > 120 and odo["rejected"] < 0.05 * odo["accepted"], (mode, odo)
