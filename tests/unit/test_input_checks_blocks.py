"""The IMU input checks taken block by block (insproc.integrity.inputs._BLOCK): the same
events as in one block, on a log with faults across block boundaries."""

from __future__ import annotations

import numpy as np
import pytest

import insproc.integrity.inputs as inputs
from insproc.integrity import check_imu
from insproc.sensors.grades import load_grade
from tests.unit.test_input_checks import SCENARIO


@pytest.fixture(scope="module")
def faulty():
    from insproc.cli.common import scenario_error_loader
    from insproc.pipeline.scenario import resolve_scenario, run_scenario

    imu = run_scenario(resolve_scenario(SCENARIO), load_errors=scenario_error_loader).imu
    t, g, a = imu.time.copy(), imu.gyro.copy(), imu.accel.copy()
    k = int(np.searchsorted(t, 150.0))
    g[k - 333:k + 667, 1] = g[k - 333, 1] + 1e-7          # stuck for 5 s, across 1000s
    z = int(np.searchsorted(t, 145.0))
    g[z - 40:z + 60], a[z - 40:z + 60] = 0.0, 0.0         # a null output
    n = int(np.searchsorted(t, 135.0))
    a[n - 1:n + 2, 2] = np.nan
    r = np.flatnonzero((t > 160.0) & (t < 170.0))[::4]   # stale records: 1 in 4 for 10 s
    g[r], a[r] = g[r - 1], a[r - 1]
    d = int(np.searchsorted(t, 120.0))
    rows = np.r_[0:d + 1, d, d + 1:t.size]                # sample d twice, identical
    return t[rows], g[rows], a[rows]


def test_blocks_give_the_events_of_one_block(faulty, monkeypatch):
    t, g, a = faulty
    assert t.size < inputs._BLOCK                         # one block by default
    spec = load_grade("tactical")
    whole = check_imu(t, g, a, kind="increment", spec=spec)
    monkeypatch.setattr(inputs, "_BLOCK", 1000)
    blocks = check_imu(t, g, a, kind="increment", spec=spec)
    kinds = {e.type for e in whole}
    assert {"stuck", "zero_output", "nan", "duplicate_time", "repeated_sample"} <= kinds, kinds
    assert blocks == whole


def test_same_of_several_arrays_is_their_columns_side_by_side(monkeypatch):
    rng = np.random.default_rng(2)
    x = np.round(rng.normal(size=(5003, 3)), 1)
    y = np.round(rng.normal(size=(5003, 2)), 1)
    y[100:300] = np.nan
    monkeypatch.setattr(inputs, "_BLOCK", 64)
    both = inputs._same(x, y)
    expected = np.abs(np.diff(np.hstack([x, y]), axis=0)) <= 1e-12 * np.maximum(
        np.abs(np.hstack([x, y])[1:]), np.abs(np.hstack([x, y])[:-1]))
    assert both.shape == (5002, 5) and np.array_equal(both, expected) and both.any()
    assert np.array_equal(inputs._same(x[:, 0]), expected[:, 0])
