"""Declared noise taken on faith, checked: a matrix of short simulated runs in which one declared
sigma is 10x too small or 10x too large, or the wheels slip for a stretch.

Two scenarios, each trimmed to about five minutes with a 60 s GNSS outage in which the
dead-reckoning aids matter:

- ``car``: the consumer car (configs/scenarios/car-consumer.yaml, its first 308 s: 60 s at
  rest, 15 m/s, three turns; outage 175-235 s), car platform preset (NHC, ZUPT at rest,
  mounting, sideslip, suspension-pitch and sensor-error states), magnetic heading, and a
  10 Hz wheel speed with 5 cm/s noise whose sigma the data declares (as a ROS odometry
  message does);
- ``walk``: the body-worn consumer IMU on a walk (pedestrian-body-walk.yaml, its first
  309 s; outage 180-240 s), pedestrian-body preset (ZUPT while standing), PDR step speeds as a
  measurement (pdr.aiding) with the walker's loose NHC, magnetic heading.

Each case is a run through pipeline.run, forward only.  Its findings are what ``insproc run``
prints on stderr (one line each, cli.common.finding_line) and its exit status 1 when one has
severity error (cli.common.finish_with_findings).  The acceptance: in every case either the
horizontal RMS is within 2x of the correctly declared run's, or the run exits 1 naming the
cause; and no case exits 0 with an RMS above 3x.

Run ``python -m tests.integration.test_noise_matrix`` for the table (case, RMS correct, RMS
case, ratio, exit status, findings).
"""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache

import numpy as np
import pytest
import yaml

from insproc import earth
from tests.integration.filter_harness import SCENARIOS, simulate

pytestmark = pytest.mark.slow

#: The acceptance: RMS within this factor of the correct run's, or exit status 1 ...
WITHIN = 2.0
#: ... and never exit 0 above this factor.
NEVER_SILENT_ABOVE = 3.0

ODOMETRY_NOISE = 0.05            # m/s, the wheel speed's simulated noise
CAR_MAG_SIGMA = 1.0              # deg: 0.3 uT on a 19.6 uT horizontal field ~ 0.9 deg
WALK_MAG_SIGMA = 1.5             # deg: 0.5 uT on 19 uT
CAR_OUTAGE = (175.0, 235.0)
WALK_OUTAGE = (180.0, 240.0)

#: (scenario, case, what is changed): gnss_r / gnss_v scale the GNSS file's sigmas, odometry
#: the odometry data's, config entries the config; slip = (factor, start, end) on the wheel
#: speed.
CASES = [
    ("car", "gnss_pos_small", {"gnss_r": 0.1}),
    ("car", "gnss_pos_large", {"gnss_r": 10.0}),
    ("car", "gnss_vel_small", {"gnss_v": 0.1}),
    ("car", "gnss_vel_large", {"gnss_v": 10.0}),
    ("car", "odometry_small", {"odometry": 0.1}),
    ("car", "odometry_large", {"odometry": 10.0}),
    ("car", "slip_30pc_40s_outage", {"slip": (1.3, 185.0, 225.0)}),
    ("car", "slip_50pc_30s_outage", {"slip": (1.5, 190.0, 220.0)}),
    ("car", "slip_20pc_60s_outage", {"slip": (1.2, 175.0, 235.0)}),
    ("car", "slip_40pc_45s_gnss", {"slip": (1.4, 100.0, 145.0)}),
    ("car", "zupt_small", {"config": {"zupt.sigma": 0.002}}),
    ("car", "zupt_large", {"config": {"zupt.sigma": 0.2}}),
    ("car", "mag_small", {"config": {"mag.sigma": 0.1 * CAR_MAG_SIGMA}}),
    ("car", "mag_large", {"config": {"mag.sigma": 10.0 * CAR_MAG_SIGMA}}),
    ("walk", "pdr_small", {"config": {"odometry.sigma_scale": 0.1}}),
    ("walk", "pdr_large", {"config": {"odometry.sigma_scale": 10.0}}),
    ("walk", "gnss_pos_small", {"gnss_r": 0.1}),
    ("walk", "gnss_pos_large", {"gnss_r": 10.0}),
    ("walk", "gnss_vel_small", {"gnss_v": 0.1}),
    ("walk", "gnss_vel_large", {"gnss_v": 10.0}),
    ("walk", "zupt_small", {"config": {"zupt.sigma": 0.005}}),
    ("walk", "zupt_large", {"config": {"zupt.sigma": 0.5}}),
    ("walk", "mag_small", {"config": {"mag.sigma": 0.1 * WALK_MAG_SIGMA}}),
    ("walk", "mag_large", {"config": {"mag.sigma": 10.0 * WALK_MAG_SIGMA}}),
]


def wheel_speed(truth, noise: float, seed: int, every: int = 10, declared: float | None = None):
    """A wheel-speed log simulated from the truth: the body's forward speed at every
    ``every``-th epoch with white noise of ``noise`` [m/s] (y and z not measured), its sigma
    ``declared`` in the data where given (as a ROS odometry message declares one)."""
    from insproc.timeseries import OdometryData

    rng = np.random.default_rng(seed)
    k = np.arange(0, len(truth), every)
    fwd = np.einsum("nji,nj->ni", truth.C_b_n[k], truth.v_eb_n[k])[:, 0]
    nan = np.full(k.size, np.nan)
    sigma = None if declared is None else np.column_stack([np.full(k.size, declared), nan, nan])
    return OdometryData(time=truth.time[k],
                        v_b=np.column_stack([fwd + rng.normal(0.0, noise, k.size), nan, nan]),
                        sigma_v_b=sigma)


@lru_cache(maxsize=None)
def scenario(name: str):
    """(truth, imu, gnss, mag, odometry or None, base config overrides) of a scenario."""
    if name == "car":
        segments = yaml.safe_load((SCENARIOS / "car-consumer.yaml").read_text())["segments"][:9]
        scen, sim = simulate("car-consumer.yaml", 3, segments=segments,
                             gnss={"outages": [[f"{CAR_OUTAGE[0]} s", f"{CAR_OUTAGE[1]} s"]]})
        truth = sim.truth
        odo = wheel_speed(truth, ODOMETRY_NOISE, 17, declared=ODOMETRY_NOISE)
        base = {"platform": "car", "imu.grade": "consumer",
                "gnss.lever_arm": [float(v) for v in scen.gnss.l_ba_b],
                "mag.heading": True, "mag.declination": 0.5, "mag.sigma": CAR_MAG_SIGMA}
        return truth, sim.imu, sim.gnss, sim.mag, odo, base
    segments = yaml.safe_load((SCENARIOS / "pedestrian-body-walk.yaml").read_text())["segments"][:8]
    scen, sim = simulate("pedestrian-body-walk.yaml", 22, segments=segments,
                         gnss={"outages": [[f"{WALK_OUTAGE[0]} s", f"{WALK_OUTAGE[1]} s"]]})
    base = {"platform": "pedestrian-body", "imu.grade": "consumer", "pdr.aiding": True,
            "nhc.enabled": True, "nhc.sigma_lateral": 0.3, "nhc.sigma_vertical": 0.3,
            "nhc.min_speed": 0.3, "mag.heading": True, "mag.declination": 0.5,
            "mag.sigma": WALK_MAG_SIGMA}
    return sim.truth, sim.imu, sim.gnss, sim.mag, None, base


def case_config(name: str, change: dict):
    """The run config of a case (as ``insproc run`` makes it from the same keys)."""
    from insproc.cli.common import load_run_config

    truth, _, _, _, _, base = scenario(name)
    init = {"init.position": [float(np.degrees(truth.L_b[0])), float(np.degrees(truth.lambda_b[0])),
                              float(truth.h_b[0])],
            "init.attitude": [float(x) for x in np.degrees(truth.euler()[0])],
            "smoother.method": "none"}
    return load_run_config(None, {**base, **init, **change.get("config", {})}, {})


def run_case(name: str, change: dict):
    """(horizontal RMS [m], exit status, stderr lines, RunResult) of one run."""
    from insproc.cli.common import finding_line
    from insproc.pipeline.run import RunInputs, run

    truth, imu, gnss, mag, odo, base = scenario(name)
    cfg = case_config(name, change)
    if "gnss_r" in change:
        gnss = replace(gnss, sigma_r_n=gnss.sigma_r_n * change["gnss_r"])
    if "gnss_v" in change:
        gnss = replace(gnss, sigma_v_n=gnss.sigma_v_n * change["gnss_v"])
    if odo is not None and "odometry" in change:
        odo = replace(odo, sigma_v_b=odo.sigma_v_b * change["odometry"])
    if odo is not None and "slip" in change:
        f, a, b = change["slip"]
        v = odo.v_b.copy()
        inside = (odo.time >= a) & (odo.time <= b)
        v[inside, 0] *= f
        odo = replace(odo, v_b=v)
    res = run(cfg, RunInputs(imu=imu, gnss=gnss, mag=mag, odometry=odo))
    traj = res.trajectory
    i = np.searchsorted(truth.time, traj.time)
    dr = earth.llh_to_ned_offset(traj.L_b, traj.lambda_b, traj.h_b, truth.L_b[i],
                                 truth.lambda_b[i], truth.h_b[i])
    rms = float(np.sqrt(np.mean(dr[:, 0] ** 2 + dr[:, 1] ** 2)))
    findings = list(res.findings)
    status = 1 if any(f.severity == "error" for f in findings) else 0
    return rms, status, [finding_line(f) for f in findings if f.severity == "error"], res


@lru_cache(maxsize=None)
def correct(name: str):
    return run_case(name, {})


#: Cases expected to fail the acceptance, with the figure that says why (xfail strict): none
#: since the magnetic-heading H is evaluated at the predicted field (measurements.
#: magnetic_heading) and a GNSS position sigma 10x too large fails the guard
#: (GuardThresholds.gnss_position_too_large).
NEEDS_GUARD: dict = {}


def _params():
    for s, c, change in CASES:
        marks = ()
        if (s, c) in NEEDS_GUARD:
            marks = pytest.mark.xfail(strict=True, reason=NEEDS_GUARD[(s, c)])
        yield pytest.param(s, c, change, marks=marks, id=f"{s}-{c}")


@pytest.mark.parametrize("scenario_name,case,change", list(_params()))
def test_declared_noise_wrong(scenario_name, case, change):
    ref_rms, ref_status, ref_lines, _ = correct(scenario_name)
    assert ref_status == 0, ref_lines               # the correctly declared run is clean
    rms, status, lines, res = run_case(scenario_name, change)
    ratio = rms / ref_rms
    if status == 1:                                  # suspect: it must say so, one line each
        assert lines and all(line.startswith("insproc: warning: ") for line in lines)
    else:
        assert ratio <= WITHIN, (case, rms, ref_rms, lines)
    assert not (status == 0 and ratio > NEVER_SILENT_ABOVE)


def table() -> list[tuple]:
    rows = []
    for s in dict.fromkeys(c[0] for c in CASES):
        rms, status, lines, _ = correct(s)
        rows.append((s, "correct", rms, rms, 1.0, status, "; ".join(lines)))
    for s, case, change in CASES:
        rms, status, lines, _ = run_case(s, change)
        ref = correct(s)[0]
        rows.append((s, case, ref, rms, rms / ref, status, "; ".join(lines)))
    return rows


if __name__ == "__main__":
    for row in table():
        print(f"{row[0]:5s} {row[1]:22s} {row[2]:8.3f} {row[3]:8.3f} {row[4]:6.2f}  exit {row[5]}  "
              f"{row[6][:300]}")


def test_odometry_declared_10x_too_small_is_scaled_and_recorded():
    """The car's wheel speed declared at 5 mm/s (10x too small): the floor raises it to
    0.02 m/s or 0.2 % of the speed, and the adaptive noise scales the rest, window by
    window, as run.json records (cli.common.run_record); the RMS is within 2x of the
    correctly declared run's."""
    import json

    from insproc.cli.common import run_record

    change = {"odometry": 0.1}
    rms, status, lines, res = run_case("car", change)
    ref_rms = correct("car")[0]
    assert rms <= WITHIN * ref_rms and status == 0, lines
    record = json.loads(run_record(None, case_config("car", change), {}, res.info, res.stats))
    filt = record["stats"]["filter"]
    floor = filt["noise_floor"]["odometry"]
    assert floor["raised"] == floor["updates"] and floor["smallest_ratio"] < 0.3
    windows = [w for w in filt["adaptive"]["windows"] if w["type"] == "odometry"]
    assert windows and all({"start", "end", "factor", "samples"} <= set(w) for w in windows)
    scaled = [w for w in windows if w["factor"] > 1.0]
    assert scaled and all(1.0 < w["factor"] <= 10.0 for w in scaled)
    assert filt["adaptive"]["summary"]["odometry"]["scaled_windows"] == len(scaled)
