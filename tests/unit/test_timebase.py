"""The time base of a log (insproc.integrity.timebase): wraps of tick counters unwrapped to
the stamps they stand for, resets continued, absurd stamps found, long gaps reported; a
record out of order is not a break (the input checks exclude it)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from insproc.integrity.timebase import (MODULI, outlier_mask, reconcile, repair_time,
                                      segment_starts, unwrap)
from insproc.timeseries import GnssData, ImuData

DT = 0.01       # 100 Hz


def _ticks(n: int, start: int, step: int, rng) -> np.ndarray:
    """Monotonic tick counts with a jitter of a quarter step."""
    jitter = rng.integers(-step // 4, step // 4 + 1, n)
    jitter[0] = 0
    return start + step * np.arange(n, dtype=np.int64) + jitter


def test_u32_microsecond_counter_wraps_every_4294_967296_s(rng):
    ticks = _ticks(20000, 2**32 - 50_000_000, 10_000, rng)        # wraps after 50 s
    raw = (ticks % 2**32) * 1e-6
    base = repair_time(raw)
    assert [b.kind for b in base.breaks] == ["wrap"]
    assert base.breaks[0].modulus == 2**32 * 1e-6 == 4294.967296
    assert np.max(np.abs(base.time - ticks * 1e-6)) < 1e-9
    assert np.all(np.diff(base.time) > 0)


def test_u16_millisecond_counter_wraps_every_65_536_s(rng):
    ticks = _ticks(30000, 1_000_000, 10, rng)                     # 300 s: four wraps
    raw = (ticks % 2**16) * 1e-3
    base = repair_time(raw)
    assert [b.kind for b in base.breaks] == ["wrap"] * 4
    assert {b.modulus for b in base.breaks} == {65.536}
    unwrapped = base.time - base.time[0] + raw[0]
    assert np.max(np.abs(unwrapped - (ticks - ticks[0]) * 1e-3 - raw[0])) < 1e-9


@settings(max_examples=60, deadline=None)
@given(k=st.sampled_from([16, 24, 32]), n=st.integers(50, 3000),
       step=st.integers(1, 2**12), seed=st.integers(0, 2**32 - 1),
       start=st.integers(0, 2**40))
def test_any_monotonic_log_wrapped_modulo_2_to_the_k_is_restored_exactly(k, n, step, seed, start):
    """Ticks of any regular monotonic log (jitter up to a quarter interval), wrapped modulo
    2^k, come back exactly, up to the whole wraps before the first record."""
    modulus = 2**k
    step = min(step, modulus // 16)          # a counter wraps after many samples, not every one
    rng = np.random.default_rng(seed)
    ticks = _ticks(n, start, max(step, 4), rng)
    raw = (ticks % modulus).astype(np.float64)
    restored, breaks = unwrap(raw, moduli=(float(modulus),))
    expected = (ticks - (ticks[0] - ticks[0] % modulus)).astype(np.float64)
    assert np.array_equal(restored, expected)
    assert len(breaks) == int(ticks[-1] // modulus - ticks[0] // modulus)


def test_a_reset_is_continued_by_the_nominal_interval():
    t = 1000.0 + DT * np.arange(20000)
    raw = t.copy()
    raw[8000:] -= 800.0
    base = repair_time(raw)
    (b,) = base.breaks
    assert (b.kind, b.index) == ("reset", 8000)
    assert b.shift == pytest.approx(800.0, abs=1e-9)
    assert np.max(np.abs(base.time - t)) < 1e-9


def test_a_record_out_of_order_is_no_break():
    t = 1000.0 + DT * np.arange(5000)
    raw = t.copy()
    raw[800] -= 0.5                   # one stamp in the past, the log goes on as before
    base = repair_time(raw)
    assert base.breaks == [] and not base.changed


def test_absurd_stamps_are_outliers_in_the_middle_and_at_the_ends():
    t = 1000.0 + DT * np.arange(5000)
    for where in ([0], [2500], [2500, 2501], [4999], [4998, 4999]):
        raw = t.copy()
        raw[where] = 1e300
        assert np.flatnonzero(outlier_mask(raw, DT, 60.0)).tolist() == where
        base = repair_time(raw)
        assert np.flatnonzero(base.excluded).tolist() == where
        assert base.breaks == []
    raw = t.copy()
    raw[2500] = -1e300
    assert np.flatnonzero(repair_time(raw).excluded).tolist() == [2500]
    assert not outlier_mask(t, DT, 60.0).any()


def test_a_3_h_gap_is_a_segment_break_not_an_outlier():
    t = 1000.0 + DT * np.arange(20000)
    t[9000:] += 3 * 3600.0
    base = repair_time(t, max_bridge=60.0)
    assert [(b.kind, b.index) for b in base.breaks] == [("gap", 9000)]
    assert not base.changed and not base.excluded.any()
    assert segment_starts(t, 60.0).tolist() == [9000]
    assert segment_starts(t, 2e4).tolist() == []


def _imu(t):
    n = t.size
    return ImuData(time=t, gyro=np.zeros((n, 3)), accel=np.tile([0.0, 0.0, -9.81], (n, 1)))


def _gnss(t):
    n = t.size
    return GnssData(time=t, L_a=np.full(n, 0.8), lambda_a=np.full(n, 0.2), h_a=np.zeros(n))


def test_a_logger_reset_of_every_sensor_continues_each_by_the_imus_shift():
    t_imu = 1000.0 + DT * np.arange(20000)
    t_gnss = 1000.0 + np.arange(200.0)
    raw_imu, raw_gnss = t_imu.copy(), t_gnss.copy()
    raw_imu[t_imu >= 1080.0] -= 500.0
    raw_gnss[t_gnss >= 1080.0] -= 500.0
    bases = {"imu": repair_time(raw_imu), "gnss": repair_time(raw_gnss)}
    # alone, the GNSS is continued by its own interval: 1 s, here right by chance
    logs = {"imu": _imu(bases["imu"].time), "gnss": _gnss(bases["gnss"].time)}
    logs, events = reconcile(bases, logs)
    assert [(e.type, e.action) for e in events] == [("clock_reset", "shifted")]
    assert np.max(np.abs(logs["imu"].time - t_imu)) < 1e-9
    assert np.max(np.abs(logs["gnss"].time - t_gnss)) < 1e-9
    # GNSS epochs lost at the reset: its own continuation is wrong, the IMU's shift is not
    keep = (t_gnss < 1080.0) | (t_gnss >= 1083.0)
    raw_gnss2 = raw_gnss[keep]
    bases = {"imu": repair_time(raw_imu), "gnss": repair_time(raw_gnss2)}
    logs = {"imu": _imu(bases["imu"].time), "gnss": _gnss(bases["gnss"].time)}
    logs, events = reconcile(bases, logs)
    assert np.max(np.abs(logs["gnss"].time - t_gnss[keep])) < 1e-9


def test_an_imu_reset_without_gnss_cannot_be_related():
    t = 1000.0 + DT * np.arange(20000)
    raw = t.copy()
    raw[8000:] -= 800.0
    bases = {"imu": repair_time(raw)}
    logs, events = reconcile(bases, {"imu": _imu(bases["imu"].time), "gnss": None})
    assert [(e.type, e.action) for e in events] == [("time_break", "flagged")]
    assert events[0].t_end == pytest.approx(1080.0)


def test_moduli_are_powers_of_two_of_the_usual_ticks():
    assert 4294.967296 in MODULI and 65.536 in MODULI and 16.777216 in MODULI


def test_aiding_records_a_clock_jump_puts_beyond_the_imu_are_left_out():
    from insproc.integrity.timebase import settle

    t_imu = 1000.0 + DT * np.arange(20000)           # 1000 .. 1200 s
    t_gnss = 1000.0 + np.arange(200.0)
    t_gnss[100:] += 3 * 3600.0                         # the GNSS clock jumps 3 h
    logs, events = settle({}, {"imu": _imu(t_imu), "gnss": _gnss(t_gnss)})
    assert len(logs["gnss"]) == 100 and logs["gnss"].time[-1] == 1099.0
    assert [(e.sensor, e.type, e.action, e.samples) for e in events] == [
        ("gnss", "time_break", "excluded", 100)]
    # an outage inside the IMU's span is no jump
    t_gnss = np.r_[1000.0 + np.arange(50.0), 1150.0 + np.arange(50.0)]
    logs, events = settle({}, {"imu": _imu(t_imu), "gnss": _gnss(t_gnss)})
    assert events == [] and len(logs["gnss"]) == 100


def test_the_input_checks_name_a_wrap_and_a_reset():
    from insproc.integrity.inputs import check_time

    t = 1000.0 + DT * np.arange(20000)
    wrapped = (np.round(t * 1000).astype(np.int64) % 2**16) / 1000.0
    reset = t.copy()
    reset[8000:] -= 800.0
    out_of_order = t.copy()
    out_of_order[500] -= 0.5
    for stamps, words in ((wrapped, "tick counter's wrap (modulus 65.536 s)"),
                          (reset, "clock reset"), (out_of_order, "sort the log by time")):
        back = [e for e in check_time(stamps) if e.type == "time_backwards"]
        assert back and all(words in e.detail for e in back), [e.detail for e in back]


def test_two_logger_resets_in_a_row_are_both_continued():
    t_imu = 1000.0 + DT * np.arange(30000)
    t_gnss = 1000.0 + np.arange(300.0)
    raw_imu, raw_gnss = t_imu.copy(), t_gnss.copy()
    for at, back in ((1080.0, 500.0), (1200.0, 90.0)):
        raw_imu[t_imu >= at] -= back
        raw_gnss[t_gnss >= at] -= back
    keep = (t_gnss < 1080.0) | (t_gnss >= 1082.0)          # two GNSS epochs lost at the first
    bases = {"imu": repair_time(raw_imu), "gnss": repair_time(raw_gnss[keep])}
    logs, events = reconcile(bases, {"imu": _imu(bases["imu"].time),
                                     "gnss": _gnss(bases["gnss"].time)})
    assert [(e.type, e.action) for e in events] == [("clock_reset", "shifted")] * 2
    assert np.max(np.abs(logs["imu"].time - t_imu)) < 1e-9
    assert np.max(np.abs(logs["gnss"].time - t_gnss[keep])) < 1e-9


def test_a_log_written_out_of_order_is_sorted_and_a_reset_is_not():
    from insproc.integrity.timebase import sort_order

    rng = np.random.default_rng(2)
    t = np.arange(500) * 0.01
    shuffled = t.copy()
    rng.shuffle(shuffled)
    order = sort_order(shuffled)
    assert order is not None and np.array_equal(shuffled[order], t)
    # buffered writer: blocks of 8 records written in reverse
    blocks = np.concatenate([b[::-1] for b in np.split(t, 500 // 10)])
    assert np.array_equal(blocks[sort_order(blocks)], t)
    # a clock reset: two monotonic stretches (sorted they interleave): left to the reset logic
    reset = np.r_[t[:300], t[:200] + 0.003]
    assert sort_order(reset) is None
    # two swapped pairs: a few backward steps, excluded by the input checks
    few = t.copy()
    few[[10, 11]] = few[[11, 10]]
    few[[40, 41]] = few[[41, 40]]
    assert sort_order(few) is None
    assert sort_order(t) is None
