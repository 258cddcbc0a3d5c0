"""The clock offset of a slow robot with two turns (configs/scenarios/robot-odometry.yaml, 86 s,
1 m/s, GNSS velocities 0.05 m/s): few turns make the motion match's curvature bound too
small (seed 41 gave 0.062 +- 0.019 s for a true 0 with its 1 s span, the other spans
-0.005 .. -0.089 s); the sigma must cover the truth, and inspect must keep the 0 that two
clocks from 0 imply unless the estimate is significant."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from insproc.cli.main import cli

SCENARIO = Path(__file__).resolve().parents[2] / "configs" / "scenarios" / "robot-odometry.yaml"


def invoke(args):
    from click.testing import CliRunner

    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def _simulate(root: Path, seed: int) -> Path:
    text = SCENARIO.read_text().replace("seed: 41", f"seed: {seed}")
    (root / f"robot{seed}.yaml").write_text(text)
    res = invoke(["simulate", root / f"robot{seed}.yaml", "-o", root / f"sim{seed}", "--quiet"])
    assert res.exit_code == 0, res.output
    return root / f"sim{seed}"


@pytest.mark.parametrize("seed", [41, 42, 43])
def test_the_robots_offset_sigma_covers_the_truth(tmp_path, seed):
    from insproc.io.csv import read_gnss, read_imu
    from insproc.sensors.clock import imu_time_offset

    sim = _simulate(tmp_path, seed)
    imu, g = read_imu(sim / "imu.csv"), read_gnss(sim / "gnss.csv")
    f_b, w_b = imu.as_rates()
    est = imu_time_offset(imu.time, w_b, f_b, g.time, g.L_a, g.lambda_a, g.v_ea_n,
                          max_shift=None)
    assert est.offset is not None and est.sigma is not None
    assert abs(est.offset) < 3.0 * est.sigma, est
    assert est.sigma < 0.25


def test_inspect_keeps_the_zero_offset_of_two_clocks_from_zero(tmp_path):
    sim = _simulate(tmp_path, 41)
    raw = np.genfromtxt(sim / "imu.csv", delimiter=",", skip_header=1)
    np.savetxt(tmp_path / "v1.csv", raw, delimiter=",", fmt="%.6f",
               header="t,wx,wy,wz,ax,ay,az", comments="")
    res = invoke(["inspect", tmp_path / "v1.csv", "--gnss", sim / "gnss.csv", "--json"])
    assert res.exit_code == 0, res.output
    f = json.loads(res.stdout)["findings"]["gnss_time_offset"]
    assert f["decided"] and f["value"]["offset"] == 0.0, f["evidence"]


@pytest.mark.parametrize("shift", [0.0, 1.0])
def test_the_run_applies_only_a_significant_estimate(tmp_path, shift):
    from dataclasses import replace

    from insproc.cli.common import load_run_config
    from insproc.io.csv import read_gnss, read_imu
    from insproc.pipeline.clock import apply_imu_time_offset

    sim = _simulate(tmp_path, 41)
    imu, g = read_imu(sim / "imu.csv"), read_gnss(sim / "gnss.csv")
    early = replace(imu, time=imu.time - shift)           # t_gnss = t_imu + shift
    cfg = load_run_config(None, {"imu.estimate_time_offset": True}, {})
    out, rec = apply_imu_time_offset(cfg, early, g)
    if shift == 0.0:
        assert rec["applied_s"] == 0.0 and "not applied" in rec["note"], rec
        assert np.array_equal(out.time, early.time)
    else:
        assert rec["applied_s"] == rec["estimated_s"]
        assert abs(rec["applied_s"] - shift) < 3.0 * rec["sigma_s"], rec
