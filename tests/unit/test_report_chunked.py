"""A report built from a trajectory in pieces (the smoother's rendered trajectory, read in one
pass by report.document.digest_trajectory) has the statistics of the same trajectory whole:
the comparison with the truth, the consistency, the tuning diagnostics and the protection
section agree to the bit, also against a truth that covers part of the run and has a gap."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import yaml

from insproc.pipeline.scenario import resolve_scenario, run_scenario
from insproc.report.document import THIN_SAMPLES, build_report, digest_trajectory
from insproc.timeseries import Trajectory

SCENARIO = """\
name: report-chunked
seed: 5
start: {position: [48, 11, 500], heading: 60 deg}
platform: car
imu: {rate: 100 Hz, kind: increment, grade: tactical}
gnss: {rate: 1 Hz, sigma: [0.05, 0.05, 0.1], lever_arm: [0.4, 0.2, -1.0], outages: [[40, 55]]}
segments:
  - stationary: {duration: 10 s}
  - accelerate: {speed: 10 m/s, acceleration: 1.5 m/s^2}
  - turn: {angle: 90 deg, rate: 12 deg/s}
  - cruise: {duration: 25 s}
  - turn: {angle: -120 deg, radius: 40 m}
  - cruise: {duration: 20 s}
"""
OUTAGES = ((40.0, 55.0),)
PIECE_SAMPLES = 777         # pieces of unequal length that do not line up with anything


class Protected:
    """A trajectory in pieces with hpl and vpl columns (as the run's report gets it)."""

    def __init__(self, traj) -> None:
        self.traj = traj

    def __len__(self) -> int:
        return len(self.traj)

    def chunks(self):
        for piece in self.traj.chunks():
            t = piece.time
            yield replace(piece, extra={**piece.extra, "hpl": 1.0 + 0.01 * (t - t[0]) % 3.0,
                                        "vpl": 2.0 + np.sin(t)})


@pytest.fixture(scope="module")
def run_result():
    from insproc.cli.common import load_run_config, scenario_error_loader
    from insproc.pipeline.run import RunInputs, run

    scen = resolve_scenario(yaml.safe_load(SCENARIO))
    sim = run_scenario(scen, load_errors=scenario_error_loader)
    truth = sim.truth
    cfg = load_run_config(None, {
        "imu.grade": "tactical", "gnss.lever_arm": list(scen.gnss.l_ba_b),
        "init.position": [float(np.degrees(truth.L_b[0])), float(np.degrees(truth.lambda_b[0])),
                          float(truth.h_b[0])],
        "init.attitude": [float(x) for x in np.degrees(truth.euler()[0])],
        "smoother.method": "rts", "gnss.outages": [list(w) for w in OUTAGES]}, {})
    res = run(cfg, RunInputs(imu=sim.imu, gnss=sim.gnss))
    assert hasattr(res.trajectory, "chunks") and not isinstance(res.trajectory, Trajectory)
    res.trajectory.chunk_samples = PIECE_SAMPLES
    return res, truth


def _reports(res, reference, **kw):
    pieces = Protected(res.trajectory)
    whole = Trajectory.concatenate(list(pieces.chunks()))
    assert len(list(res.trajectory.chunks())) > 5
    args = dict(reference=reference, outages=OUTAGES, states=res.epochs,
                innovations=res.innovations, figures=False, **kw)
    return build_report(pieces, **args), build_report(whole, **args), whole


def test_pieces_give_the_statistics_of_the_whole(run_result):
    res, truth = run_result
    chunked, whole, traj = _reports(res, truth)
    for key in ("comparison", "diagnostics", "protection", "inputs", "biases", "innovations"):
        assert chunked.sections[key] == whole.sections[key], key
    st = chunked.sections["comparison"]["stats"]
    assert chunked.sections["comparison"]["info"]["compared_epochs"] == len(traj)
    # the figures and numbers are of a real solution: decimetres against the truth
    assert 0.0 < st["position"]["horizontal"]["rms_m"] < 1.0
    assert st["consistency"]["position_nees"]["epochs"] == len(traj)
    # the float32 sigmas (figures only) agree with the float64 ones to float32 precision
    assert chunked.comparison.sigma_r_n.dtype == np.float32
    np.testing.assert_allclose(chunked.comparison.sigma_r_n, whole.comparison.sigma_r_n,
                               rtol=1e-7)
    np.testing.assert_array_equal(chunked.comparison.dr_n, whole.comparison.dr_n)


def test_partial_truth_with_a_gap(run_result):
    """A truth that starts late, ends early and has a 5 s gap: the pieces compare the same
    epochs as the whole, with the same figures."""
    res, truth = run_result
    t = truth.time
    keep = (t > t[0] + 7.3) & (t < t[-1] - 11.1) & ~((t > 30.0) & (t < 35.0))
    part = truth.take(np.flatnonzero(keep))
    chunked, whole, traj = _reports(res, part)
    assert chunked.sections["comparison"] == whole.sections["comparison"]
    info = chunked.sections["comparison"]["info"]
    assert 0.5 < info["overlap_fraction"] < 0.9
    assert info["compared_epochs"] < len(traj)


def test_digest_keeps_every_epoch_and_a_thin_copy(run_result):
    res, truth = run_result
    dig = digest_trajectory(res.trajectory, truth, motion=True)
    n = len(res.trajectory)
    assert dig.time.size == n and dig.motion.yaw.size == n
    np.testing.assert_array_equal(dig.time, res.trajectory.time)
    assert dig.thin.time[0] == dig.time[0] and dig.thin.time[-1] == dig.time[-1]
    assert len(dig.thin) <= THIN_SAMPLES + 2


def test_pieces_compared_in_slices(run_result, monkeypatch):
    """Pieces longer than the comparison's slice are compared slice by slice, to the bit."""
    import insproc.report.document as D

    res, truth = run_result
    monkeypatch.setattr(D, "_COMPARE_SAMPLES", 100)
    chunked, whole, _ = _reports(res, truth)
    assert chunked.sections["comparison"] == whole.sections["comparison"]


def test_protection_summary_in_pieces(run_result, monkeypatch):
    """integrity.json's protection-level numbers computed a slice of output times at a time
    are those of all at once."""
    import insproc.pipeline.run as P

    res, _ = run_result
    inputs = res.integrity["protection"]["inputs"]
    t = np.asarray(res.trajectory.time)
    whole = P.protection_summary(inputs, res.epochs, t, smoothed=True)
    monkeypatch.setattr(P, "PROTECTION_SUMMARY_STEP", 97)
    assert P.protection_summary(inputs, res.epochs, t, smoothed=True) == whole
    assert whole["epochs"] == t.size and 0.0 < whole["hpl_m"]["median"] < whole["hpl_m"]["max"]


def test_trajectory_csv_in_pieces_is_the_whole(run_result, tmp_path, monkeypatch):
    """write_trajectory of the pieces, formatted a few rows at a time, writes the bytes of the
    whole trajectory written at once."""
    import insproc.io.csv as C

    res, _ = run_result
    whole = Trajectory.concatenate(list(res.trajectory.chunks()))
    C.write_trajectory(whole, tmp_path / "whole.csv")
    monkeypatch.setattr(C, "WRITE_ROWS", 333)
    C.write_trajectory(res.trajectory, tmp_path / "pieces.csv")
    data = (tmp_path / "pieces.csv").read_bytes()
    assert data == (tmp_path / "whole.csv").read_bytes()
    assert data.count(b"\n") == len(whole) + 1 and data.startswith(b"time,lat,lon,")
    C.write_trajectory(whole.take(slice(0, 0)), tmp_path / "empty.csv")
    assert (tmp_path / "empty.csv").read_bytes().startswith(b"time,lat,lon,")
