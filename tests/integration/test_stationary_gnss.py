"""The stationary detector beside the GNSS velocities: a gentle pull-away is motion.

A car at rest 20 s, then pulling away at 0.1 m/s^2 (consumer IMU at 100 Hz with its noise,
4 Hz RTK-like GNSS with velocities).  The specific force barely changes its spread when the
car creeps off, so the IMU detector with the car preset's thresholds keeps calling it
stationary; zero-velocity updates there would hold the solution back.  With the GNSS
velocities, no sample of the moving car is at rest, and the rest before it still is.
"""

from __future__ import annotations

import numpy as np
import pytest

from insproc.pipeline.align import STATIC_GNSS_SPEED, stationary_samples
from insproc.pipeline.config import resolve_config

SCENARIO = {
    "name": "pull-away", "seed": 3,
    "start": {"time": "100 s", "position": [40.1, -105.1, 1600], "heading": "0 deg"},
    "platform": "car",
    "imu": {"rate": "100 Hz", "kind": "rate", "grade": "consumer"},
    "gnss": {"rate": "4 Hz", "sigma": [0.02, 0.02, 0.04], "velocity_sigma": "0.03 m/s"},
    "segments": [
        {"stationary": {"duration": "20 s"}},
        {"accelerate": {"speed": "3 m/s", "acceleration": "0.1 m/s^2"}},
        {"cruise": {"duration": "5 s"}},
    ],
}


@pytest.fixture(scope="module")
def sim():
    from insproc.cli.common import scenario_error_loader
    from insproc.pipeline.scenario import resolve_scenario, run_scenario

    return run_scenario(resolve_scenario(SCENARIO), load_errors=scenario_error_loader)


def test_gnss_velocities_end_the_rest_the_imu_detector_keeps(sim):
    cfg = resolve_config({"zupt": {"window": "0.5 s", "accel_threshold": "0.3 m/s^2",
                                   "gyro_threshold": "1 deg/s"}})
    speed = np.interp(sim.imu.time, sim.truth.time, np.linalg.norm(sim.truth.v_eb_n, axis=1))
    imu_only = stationary_samples(cfg, sim.imu)
    with_gnss = stationary_samples(cfg, sim.imu, sim.gnss)
    moving = speed > 2 * STATIC_GNSS_SPEED
    rest = sim.imu.time < sim.imu.time[0] + 19.0
    print(f"moving samples called stationary: IMU alone {np.mean(imu_only[moving]):.0%}, "
          f"with GNSS {np.mean(with_gnss[moving]):.0%}")
    assert imu_only[moving].mean() > 0.5           # the failure this addresses
    assert not with_gnss[moving].any()
    assert with_gnss[rest].mean() > 0.95 and np.array_equal(with_gnss[rest], imu_only[rest])
    assert not (with_gnss & ~imu_only).any()         # GNSS only ever ends a rest
