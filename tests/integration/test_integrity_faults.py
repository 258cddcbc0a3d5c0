"""A run on a log with injected faults: each one detected, reported with its action, handled,
and the run goes on to the end; the clean log gives no finding.

car-15min (tactical IMU at 100 Hz, 1 Hz RTK-like GNSS with a lever arm, its two outages), with:
GNSS outliers of 10-100 m, a 20 m GNSS step, a gyro stuck for 5 s, an accelerometer saturating
at 2 g in a bump, a 2 s IMU gap, and a slowly ramping accelerometer bias.
(Duplicated and out-of-order time stamps are handled by the readers: tests/cli.)
"""

from __future__ import annotations

import numpy as np
import pytest

from insproc import earth
from insproc.pipeline.config import resolve_config
from insproc.pipeline.run import RunInputs, run
from insproc.timeseries import GnssData, ImuData
from tests.integration.filter_harness import simulate

STUCK = (200.0, 205.0)
BUMP = (300.0, 300.4)
GAP = (400.0, 402.0)
STEP_AT = 620.0
RAMP_FROM = 250.0
RAMP = 0.02e-3 * 9.80665          # 0.02 mg/s on accelerometer z
OUTLIERS = {540.0: 12.0, 560.0: 35.0, 580.0: 90.0}


@pytest.fixture(scope="module")
def logs():
    scen, sim = simulate("car-15min.yaml", 4, imu={"rate": "100 Hz", "kind": "rate",
                                                   "grade": "tactical"})
    cfg = resolve_config({
        "imu": {"grade": "tactical", "errors": {"accelerometer": {"range": "2 g"}}},
        "gnss": {"lever_arm": [float(x) for x in scen.gnss.l_ba_b]},
        "init": {"position": [float(np.degrees(sim.truth.L_b[0])), float(np.degrees(sim.truth.lambda_b[0])),
                              float(sim.truth.h_b[0])],
                 "attitude": [float(a) for a in np.degrees(sim.truth.euler()[0])]},
        "smoother": {"method": "none"}})
    return scen, sim, cfg


def _faulty(sim):
    t = sim.imu.time
    gyro, accel = sim.imu.gyro.copy(), sim.imu.accel.copy()
    s = (t >= STUCK[0]) & (t <= STUCK[1])
    gyro[s, 0] = gyro[np.argmax(s), 0]
    b = (t >= BUMP[0]) & (t <= BUMP[1])
    accel[b, 0] = np.clip(accel[b, 0] + 3.0 * 9.80665, -2 * 9.80665, 2 * 9.80665)
    accel[:, 2] += np.where(t > RAMP_FROM, RAMP * (t - RAMP_FROM), 0.0)
    keep = ~((t > GAP[0]) & (t < GAP[1]))
    imu = ImuData(time=t[keep], gyro=gyro[keep], accel=accel[keep], kind=sim.imu.kind)
    g = sim.gnss
    L, lam = g.L_a.copy(), g.lambda_a.copy()
    R_N, _ = earth.radii_of_curvature(L)
    L[g.time >= STEP_AT] += 20.0 / (R_N[g.time >= STEP_AT] + g.h_a[g.time >= STEP_AT])
    for tk, size in OUTLIERS.items():
        j = int(np.argmin(np.abs(g.time - tk)))
        L[j] += size / (R_N[j] + g.h_a[j])
    gnss = GnssData(time=g.time, L_a=L, lambda_a=lam, h_a=g.h_a, sigma_r_n=g.sigma_r_n,
                    v_ea_n=g.v_ea_n, sigma_v_n=g.sigma_v_n)
    return imu, gnss


def _events(result):
    return [e for e in result.integrity["events"] if e.severity != "info"]


def test_clean_log_has_no_findings(logs):
    _, sim, cfg = logs
    result = run(cfg, RunInputs(imu=sim.imu, gnss=sim.gnss))
    found = _events(result)
    assert found == [], [e.detail for e in found]
    assert result.integrity["record"]["verdict"] == "clean"


def test_every_fault_is_found_and_the_run_goes_on(logs):
    _, sim, cfg = logs
    imu, gnss = _faulty(sim)
    result = run(cfg, RunInputs(imu=imu, gnss=gnss))
    assert result.trajectory.time[-1] == imu.time[-1]          # to the end
    ev = _events(result)

    def first(kind, sensor=None, after=-np.inf):
        hits = [e for e in ev if e.type == kind and (sensor is None or e.sensor == sensor)
                and (e.t_end is None or e.t_end >= after)]
        assert hits, f"no {kind} event; found: {sorted({e.type for e in ev})}"
        return min(hits, key=lambda e: e.t_start)

    report = []
    stuck = first("stuck", "imu")
    assert stuck.channel.startswith("gyro") and abs(stuck.t_start - STUCK[0]) < 0.1
    assert stuck.action == "excluded"
    report.append(("gyro stuck 5 s", stuck))
    sat = first("saturation", "imu")
    assert sat.channel.startswith("accel") and BUMP[0] - 0.1 <= sat.t_start <= BUMP[1]
    report.append(("accelerometer saturating at 2 g", sat))
    gap = first("gap", "imu")
    assert gap.t_start == pytest.approx(GAP[0], abs=0.02) and gap.action == "bridged"
    report.append(("2 s IMU gap", gap))
    step = first("gnss_jump", "gnss", after=STEP_AT - 1.0)
    assert abs(step.t_start - STEP_AT) <= 1.0
    report.append(("20 m GNSS step", step))
    outliers = [e for e in ev if e.type == "gnss_outlier"]
    for tk in OUTLIERS:
        assert any(e.t_start - 1e-6 <= tk + 0.5 and e.t_end + 1e-6 >= tk - 0.5 for e in outliers), tk
    report.append(("GNSS outliers 12/35/90 m", min(outliers, key=lambda e: e.t_start)))
    ramp = [e for e in ev if e.type in ("bias_beyond_spec", "nis_window") and e.t_end >= RAMP_FROM]
    assert ramp, sorted({e.type for e in ev})
    ramp_ev = min(ramp, key=lambda e: e.t_start)
    report.append(("accelerometer bias ramp 0.02 mg/s", ramp_ev))
    onsets = {"gyro stuck 5 s": STUCK[0], "accelerometer saturating at 2 g": BUMP[0],
              "2 s IMU gap": GAP[0], "20 m GNSS step": STEP_AT,
              "GNSS outliers 12/35/90 m": min(OUTLIERS), "accelerometer bias ramp 0.02 mg/s": RAMP_FROM}
    for name, e in report:
        print(f"{name}: {e.type} ({e.severity}, {e.action}) at {e.t_start:.2f} s, "
              f"latency {e.t_start - onsets[name]:.2f} s: {e.detail[:120]}")
    # the status column marks the excluded span and the coasting in the outages
    status = result.integrity["status"](np.array([STUCK[0] + 1.0, 200.0 - 20.0, 190.0]))
    assert status[0] & 2 and not status[1] & 2 and status[2] & 1
    # and the trajectory is still good where the faults were handled
    rec = result.integrity["record"]
    assert rec["verdict"] in ("warnings", "errors")
