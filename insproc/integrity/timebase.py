"""The time base of a log: raw stamps made into a monotonic time, and a record of what was done.

A logger's time stamps can break in four ways, each handled here on plain arrays:

tick counter wrap
    A counter of ``2^k`` ticks (k = 16, 24, 32, 64) of a unit (1 ns, 1 us, 1 ms, 1 s) steps
    back by its modulus less one sample interval: a u32 microsecond counter every
    4294.967296 s, a u16 millisecond counter every 65.536 s.  A step back that equals a
    modulus within ``wrap_intervals`` sample intervals is unwrapped: the modulus is added to
    every later stamp (exactly: stamps in whole ticks stay whole ticks).
reset
    Any other step back of more than ``min_back_intervals`` sample intervals (a logger
    restarted, a clock set).  The log is continued: the records from the break on are
    shifted so that the first of them follows the last before it by the nominal interval.
    Whether that shift is right is decided across the logs by :func:`reconcile` (every
    sensor stepping back together: the IMU's shift for all; the IMU alone: confirmed with
    the motion against the GNSS, :func:`insproc.sensors.clock.imu_time_offset`).
gap
    A step forward longer than ``max_bridge`` seconds: no repair, the filter cannot carry
    its covariance across it (Groves book sec. 14.3: free-inertial errors grow with time
    cubed); the run restarts there from a new alignment (a segment).
absurd stamp
    At most :data:`MAX_OUTLIER_RUN` records far (more than ``far`` seconds) off a time base
    that continues around them, or at an end of the log beyond such a step (a stamp of
    1e300): bad records, excluded.

A command applies them in two steps: :func:`repair_raw_time` on each log its strict reader
refuses (wraps unwrapped, resets continued, absurd stamps out), then :func:`settle` once every
log is read (resets decided across the logs by :func:`reconcile`; absurd stamps of every log
out; records of an aiding log that a jump of its clock puts outside the IMU log's span out,
:func:`drop_beyond_imu`).  The segments after gaps and unrelated breaks are
:mod:`insproc.pipeline.run`'s.

Steps back smaller than ``min_back_intervals``, and those after which the log returns to
its earlier time within :data:`CONFIRM_RECORDS` records (records out of order), are left to the
input checks (:mod:`insproc.integrity.inputs`), which exclude what is not after the latest time.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from insproc.integrity.events import IntegrityEvent

__all__ = ["runs_of", "sort_order", "MODULI", "MAX_OUTLIER_RUN", "TimeBreak", "TimeBase", "repair_time", "unwrap",
           "shift_after", "reconcile", "outlier_mask", "segment_starts", "repair_raw_time",
           "drop_time_outliers", "drop_beyond_imu", "settle", "base_events"]

#: Moduli of the tick counters tried [s]: 2^16, 2^24, 2^32, 2^64 ticks of 1 ns, 1 us, 1 ms, 1 s.
MODULI = tuple(sorted(float(2 ** k) * unit for k in (16, 24, 32, 64) for unit in (1e-9, 1e-6, 1e-3, 1.0)))
#: Longest run of records with absurd stamps excluded as bad records.
MAX_OUTLIER_RUN = 3


@dataclass(frozen=True)
class TimeBreak:
    """One break of a log's time base.

    Attributes
    ----------
    index : int
        First record after the break (index into the stamps given).
    kind : str
        ``"wrap"``, ``"reset"`` or ``"gap"``.
    t_before, t_after : float
        Repaired time of the last record before and the first after the break [s].
    step : float
        Raw stamp difference across the break [s] (negative: back).
    shift : float
        Added to the stamps of the records from ``index`` on by this break [s].
    modulus : float or None
        The counter's modulus of a wrap [s].
    """

    index: int
    kind: str
    t_before: float
    t_after: float
    step: float
    shift: float = 0.0
    modulus: float | None = None


@dataclass(frozen=True)
class TimeBase:
    """A log's repaired time base (:func:`repair_time`).

    Attributes
    ----------
    time : (n,) ndarray
        Repaired stamps [s]; excluded and non-finite records keep their raw stamp.
    excluded : (n,) bool ndarray
        Records with absurd stamps.
    breaks : list of TimeBreak
    nominal : float
        Nominal (median) sample interval [s].
    """

    time: np.ndarray
    excluded: np.ndarray
    breaks: list = field(default_factory=list)
    nominal: float = float("nan")

    @property
    def changed(self) -> bool:
        """True when a stamp was changed or a record excluded."""
        return bool(self.excluded.any()) or any(b.kind in ("wrap", "reset") for b in self.breaks)



def runs_of(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First and last index (inclusive) of each run of True in a 1-D boolean array."""
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        empty = np.empty(0, dtype=np.int64)
        return empty, empty
    d = np.diff(m.astype(np.int8), prepend=np.int8(0), append=np.int8(0))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1

def _nominal(t: np.ndarray) -> float:
    d = np.diff(t)
    d = d[np.isfinite(d) & (d > 0)]
    return float(np.median(d)) if d.size else float("nan")


def outlier_mask(t: np.ndarray, nominal: float, far: float) -> np.ndarray:
    """Records whose stamps are absurd: runs of at most :data:`MAX_OUTLIER_RUN` finite stamps
    more than ``far`` [s] off their neighbours while the neighbours continue each other
    (within ``run + 1`` nominal intervals, times 2), or beyond a step of more than ``far``
    at an end of the log.

    Parameters
    ----------
    t : (n,) array_like
        Stamps [s] (NaN allowed, ignored).
    nominal : float
        Nominal sample interval [s].
    far : float
        Smallest offset of an absurd stamp [s].

    Returns
    -------
    (n,) bool ndarray
    """
    t = np.asarray(t, dtype=np.float64)
    out = np.zeros(t.size, dtype=bool)
    idx = np.flatnonzero(np.isfinite(t))
    if idx.size < MAX_OUTLIER_RUN + 2 or not np.isfinite(nominal):
        return out
    tf = t[idx]
    with np.errstate(over="ignore", invalid="ignore"):
        jump = np.abs(np.diff(tf)) > far          # jump[k]: between tf[k] and tf[k + 1]
    big = np.flatnonzero(jump)
    n = tf.size
    for k in big:
        s = k + 1                                   # a run starting after the jump
        for length in range(1, MAX_OUTLIER_RUN + 1):
            e = s + length - 1
            if e >= n:
                break
            if e == n - 1:                          # at the end of the log
                out[idx[s:]] = True
                break
            if jump[e]:                             # a jump back out of the run
                gap = tf[e + 1] - tf[k]
                if 0 < gap <= 2.0 * (length + 1) * nominal:
                    out[idx[s:e + 1]] = True
                    break
    if jump[:MAX_OUTLIER_RUN].any():                # at the start of the log
        e = int(np.flatnonzero(jump[:MAX_OUTLIER_RUN])[-1])
        if not out[idx[e + 1]]:
            out[idx[:e + 1]] = True
    return out


#: Records after a step back that must all stay before the latest stamp before it (or the log
#: ends): otherwise the step is a record out of order, left to the input checks.
CONFIRM_RECORDS = 5


def _lasting(t: np.ndarray, backs: np.ndarray) -> np.ndarray:
    """The steps back (``t[k + 1] < t[k]`` at each ``k`` of ``backs``) after which the next
    :data:`CONFIRM_RECORDS` records (or all to the end) stay before every earlier stamp."""
    if backs.size == 0:
        return backs
    latest = np.maximum.accumulate(t)
    keep = [k for k in backs
            if np.all(t[k + 1:k + 1 + CONFIRM_RECORDS] < latest[k])]
    return np.asarray(keep, dtype=np.int64)


def unwrap(t: np.ndarray, moduli=MODULI, *, nominal: float | None = None,
           wrap_intervals: float = 3.0) -> tuple[np.ndarray, list]:
    """Tick-counter wraps undone: every step back whose size is a modulus less at most
    ``wrap_intervals`` nominal intervals (and more than nothing) adds that modulus to the
    stamps after it.

    Parameters
    ----------
    t : (n,) array_like
        Finite stamps [s] in file order.
    moduli : sequence of float
        Candidate moduli [s]; only those longer than 10 nominal intervals are tried.
    nominal : float, optional
        Nominal interval [s]; default: the median of the positive intervals.
    wrap_intervals : float
        Tolerance of the wrap test, in nominal intervals.

    Returns
    -------
    time : (n,) ndarray
        Stamps with the wraps undone (exact for stamps in whole ticks of the modulus' unit
        below 2^53 ticks).
    breaks : list of TimeBreak
        One per wrap (kind ``"wrap"``).
    """
    t = np.asarray(t, dtype=np.float64)
    dt_nom = _nominal(t) if nominal is None else float(nominal)
    if t.size < 2 or not np.isfinite(dt_nom):
        return t.copy(), []
    d = np.diff(t)
    cands = np.asarray([m for m in moduli if m > 10.0 * dt_nom], dtype=np.float64)
    add = np.zeros(t.size)
    breaks = []
    for k in _lasting(t, np.flatnonzero(d < 0)):
        back = -d[k]
        rest = cands - back                 # the true interval across the wrap
        ok = np.flatnonzero((rest > 0) & (rest <= wrap_intervals * dt_nom))
        if ok.size:
            m = float(cands[ok[0]])
            add[k + 1] += m
            breaks.append(TimeBreak(index=int(k + 1), kind="wrap", t_before=0.0, t_after=0.0,
                                    step=float(d[k]), shift=m, modulus=m))
    offset = np.cumsum(add)
    out = t + offset
    return out, [replace(b, t_before=float(out[b.index - 1]), t_after=float(out[b.index]))
                 for b in breaks]


def repair_time(time: np.ndarray, *, max_bridge: float = 60.0, moduli=MODULI,
                min_back_intervals: float = 2.0, wrap_intervals: float = 3.0,
                far: float | None = None) -> TimeBase:
    """A log's raw stamps made into a monotonic time base (see the module docstring).

    Parameters
    ----------
    time : (n,) array_like
        Raw stamps [s] in file order (NaN allowed: left as they are).
    max_bridge : float
        Longest step forward the run bridges [s]; longer ones are breaks of kind ``"gap"``.
    moduli : sequence of float
        Tick-counter moduli tried [s].
    min_back_intervals : float
        A step back of more nominal intervals than this is a break (wrap or reset).
    wrap_intervals : float
        Tolerance of the wrap test (:func:`unwrap`).
    far : float, optional
        Smallest offset of an absurd stamp [s]; default ``max(max_bridge, 1000 nominal)``.

    Returns
    -------
    TimeBase
    """
    t = np.asarray(time, dtype=np.float64).copy()
    n = t.size
    excluded = np.zeros(n, dtype=bool)
    finite = np.isfinite(t)
    nominal = _nominal(t[finite])
    if np.count_nonzero(finite) < 2 or not np.isfinite(nominal):
        return TimeBase(t, excluded, [], nominal)
    far = max(max_bridge, 1000.0 * nominal) if far is None else float(far)
    excluded = outlier_mask(t, nominal, far)
    use = np.flatnonzero(finite & ~excluded)
    nominal = _nominal(t[use]) if use.size >= 2 else nominal
    tu, wraps = unwrap(t[use], moduli, nominal=nominal, wrap_intervals=wrap_intervals)
    breaks = [replace(b, index=int(use[b.index])) for b in wraps]
    d = np.diff(tu)
    add = np.zeros(tu.size)
    resets = _lasting(tu, np.flatnonzero(d < -min_back_intervals * nominal))
    for k in resets:
        add[k + 1] = nominal - d[k]
    tu2 = tu + np.cumsum(add)
    for k in resets:
        breaks.append(TimeBreak(index=int(use[k + 1]), kind="reset", t_before=float(tu2[k]),
                                t_after=float(tu2[k + 1]), step=float(d[k]), shift=float(add[k + 1])))
    for k in np.flatnonzero(d > max_bridge):
        breaks.append(TimeBreak(index=int(use[k + 1]), kind="gap", t_before=float(tu2[k]),
                                t_after=float(tu2[k + 1]), step=float(d[k])))
    t[use] = tu2
    breaks.sort(key=lambda b: b.index)
    return TimeBase(t, excluded, breaks, nominal)


def segment_starts(time: np.ndarray, max_bridge: float) -> np.ndarray:
    """Indices of the records that start a new segment: after a step forward longer than
    ``max_bridge`` [s] (strictly increasing stamps)."""
    t = np.asarray(time, dtype=np.float64)
    return np.flatnonzero(np.diff(t) > max_bridge) + 1


def shift_after(data, t_from: float, delta: float):
    """A container (``time`` and ``take``; ImuData, GnssData, ...) with ``delta`` [s] added to
    the stamps at and after ``t_from``, less the records that would then not be after the
    ones before them (returned as the second value, a count)."""
    t = np.asarray(data.time, dtype=np.float64)
    new = np.where(t >= t_from, t + delta, t)
    before = np.maximum.accumulate(np.r_[-np.inf, new[:-1]])
    keep = new > before
    return replace(data.take(keep), time=new[keep]), int(np.count_nonzero(~keep))


def _event(sensor, t0, t1, kind, severity, action, detail, samples=0):
    return IntegrityEvent(sensor=sensor, channel="time", t_start=t0, t_end=t1, type=kind,
                          severity=severity, action=action, detail=detail, samples=samples)


def base_events(base: TimeBase, sensor: str, source: str | None = None) -> list:
    """The events of a log's own repairs: one ``time_wrap`` (``unwrapped``) per wrap and one
    ``time_outlier`` (``excluded``) per run of absurd stamps.  Resets are said by
    :func:`reconcile`, which decides them."""
    where = f"{source}: " if source else ""
    out = []
    for b in base.breaks:
        if b.kind == "wrap":
            out.append(_event(sensor, b.t_before, b.t_after, "time_wrap", "error", "unwrapped",
                              f"the time stamps step back by {-b.step:.9g} s after "
                              f"t={b.t_before:.6f} s: a tick counter's wrap (modulus "
                              f"{b.modulus:.9g} s); unwrapped", 1))
    raw = np.asarray(base.time)
    for s, e in zip(*runs_of(base.excluded)):
        count = int(e - s + 1)
        bad = ", ".join(f"{v:.6g}" for v in raw[s:e + 1])
        out.append(_event(sensor, None, None, "time_outlier", "error", "excluded",
                          f"{where}{count} record{'s' if count != 1 else ''} (record {s + 1}) "
                          f"with absurd time stamps ({bad} s) far outside the rest of the log: "
                          "left out", count))
    return out


def reconcile(bases: dict, logs: dict, *, offset_search: float = 30.0, max_bridge: float = 60.0):
    """Resets of the logs' clocks decided across the logs, the containers corrected.

    Each log was continued across its own resets by :func:`repair_time` (its nominal
    interval bridging each).  Here, for each reset of the IMU:

    - every other log with data at the moment stepped back there too (its last record
      before within its nominal interval and two of the IMU's of the IMU's last, and the
      IMU's shift continuing it within ``max_bridge``): a logger reset of all sensors; every
      one is continued by the IMU's shift (``clock_reset``, ``shifted``);
    - else, with a GNSS log: an IMU-only reset, the GNSS on its own clock; the IMU's
      shift is confirmed with :func:`insproc.sensors.clock.imu_time_offset` on the IMU after
      the reset against the GNSS (searched within ``offset_search`` s); an estimate that
      differs from zero by more than its sigma is added (``clock_reset``, ``shifted``);
    - else (no GNSS, or an estimate not decided): the break cannot be related; the IMU
      stays continued and the run restarts there from a new alignment (``time_break``).

    A reset of another log that the IMU does not share leaves that log's records after it
    out (``clock_reset``, ``excluded``): its clock cannot be related to the IMU's.

    Parameters
    ----------
    bases : dict of str -> TimeBase
        Per log (``imu``, ``gnss``, ``mag``, ``odometry``) its repair (logs without one:
        no resets).
    logs : dict of str -> container or None
        The logs as built from the repaired stamps (ImuData, GnssData, ...).
    offset_search : float
        Largest clock offset searched by the motion match [s].
    max_bridge : float
        Longest gap a shared reset may leave in another log [s].

    Returns
    -------
    logs : dict of str -> container
        The corrected logs.
    events : list of IntegrityEvent
    """
    from insproc.sensors.clock import OFFSET_DECIDED, imu_time_offset

    logs = dict(logs)
    events = []
    resets = {name: [b for b in base.breaks if b.kind == "reset"]
              for name, base in bases.items() if base is not None}
    imu_base = bases.get("imu")
    dt_imu = imu_base.nominal if imu_base is not None else 0.0
    used = {name: set() for name in resets}
    imu_resets = resets.get("imu", [])
    moved = {name: 0.0 for name in resets}     # shifts applied here to each log, so far
    for i, b in enumerate(imu_resets):
        # the stamps of this break as the log now has them
        b = replace(b, t_before=b.t_before + moved["imu"], t_after=b.t_after + moved["imu"])
        matched, others = [], []
        for name, brs in resets.items():
            if name == "imu" or logs.get(name) is None:
                continue
            tol = bases[name].nominal + 2.0 * dt_imu
            # the same moment, and the IMU's shift continues the log (records lost at the
            # reset are a gap of it, within max_bridge)
            now = [replace(o, t_before=o.t_before + moved[name], t_after=o.t_after + moved[name])
                   for o in brs]
            hit = [j for j, o in enumerate(now) if j not in used[name]
                   and abs(o.t_before - b.t_before) <= tol
                   and 0.0 < o.t_after - o.shift + b.shift - o.t_before <= max_bridge]
            if hit:
                matched.append((name, now[hit[0]]))
                used[name].add(hit[0])
            else:
                t = logs[name].time
                if len(t) and t[0] <= b.t_before and t[-1] >= b.t_after:
                    others.append(name)
        if matched and not others:
            for name, o in matched:
                delta = b.shift - o.shift
                logs[name], _ = shift_after(logs[name], o.t_after, delta)
                moved[name] += delta
            names = ", ".join(["imu"] + [m for m, _ in matched])
            events.append(_event("imu", b.t_before, b.t_after, "clock_reset", "error", "shifted",
                                 f"every log ({names}) steps back by {-b.step:.6g} s after "
                                 f"t={b.t_before:.3f} s: a logger reset; each continued by the "
                                 f"IMU's shift of {b.shift:+.6g} s", 1))
            continue
        gnss = logs.get("gnss")
        end = imu_resets[i + 1].t_before + moved["imu"] if i + 1 < len(imu_resets) else np.inf
        note = "no GNSS log to confirm the shift"
        if gnss is not None and len(gnss) and "gnss" not in [m for m, _ in matched]:
            imu = logs["imu"]
            seg = imu.between(b.t_after, end)
            g = gnss.between(b.t_after - offset_search, min(end, float(seg.time[-1])) + offset_search) \
                if len(seg) else gnss.take(slice(0, 0))
            est = None
            if len(seg) >= 100 and len(g) >= 40:
                f_b, w_b = seg.as_rates()
                est = imu_time_offset(seg.time, w_b, f_b, g.time, g.L_a, g.lambda_a, g.v_ea_n,
                                      max_shift=offset_search)
            decided = est is not None and est.offset is not None and est.sigma is not None \
                and est.confidence >= OFFSET_DECIDED
            extra = float(est.offset) if decided and abs(est.offset) > 3.0 * est.sigma else 0.0
            if decided and extra < -0.5 * dt_imu:
                # earlier than the continuation: into the records before the break
                decided = False
                note = (f"the motion against the GNSS puts the IMU after it {-extra:.4f} s "
                        "before its continuation, into the records before it")
            if decided:
                if extra:
                    logs["imu"], _ = shift_after(logs["imu"], b.t_after, extra)
                    moved["imu"] += extra
                events.append(_event(
                    "imu", b.t_before, b.t_after + extra, "clock_reset", "error", "shifted",
                    f"the IMU's time stamps step back by {-b.step:.6g} s after t={b.t_before:.3f} s, "
                    f"the GNSS's do not: an IMU clock reset; continued by {b.shift + extra:+.6g} s "
                    f"(its sample interval bridging the break"
                    + (f", plus {extra:+.4f} s from" if extra else "; confirmed by")
                    + f" the motion against the GNSS: offset {est.offset:+.4f} +- "
                    f"{est.sigma:.4f} s)", 1))
                continue
            if est is None or est.offset is None or est.sigma is None \
                    or est.confidence < OFFSET_DECIDED:
                note = ("the motion against the GNSS does not decide the IMU's clock offset "
                        "after it" + (f" ({est.note})" if est is not None and est.note else ""))
        elif others:
            note = f"{', '.join(others)} do not step back with it"
        events.append(_event(
            "imu", b.t_before, b.t_after, "time_break", "error", "flagged",
            f"the IMU's time stamps step back by {-b.step:.6g} s after t={b.t_before:.3f} s and "
            f"the break cannot be related ({note}): continued by {b.shift:+.6g} s, the run "
            "restarts there from a new alignment", 1))
    for name, brs in resets.items():
        if name == "imu" or logs.get(name) is None:
            continue
        for j, o in enumerate(brs):
            if j in used[name]:
                continue
            o = replace(o, t_before=o.t_before + moved[name], t_after=o.t_after + moved[name])
            data = logs[name]
            keep = np.asarray(data.time) < o.t_after
            lost = int(np.count_nonzero(~keep))
            logs[name] = data.take(keep) if keep.any() else None
            events.append(_event(
                name, o.t_after, float(np.asarray(data.time)[-1]), "clock_reset", "error", "excluded",
                f"the {name} time stamps step back by {-o.step:.6g} s after t={o.t_before:.3f} s "
                f"and the IMU's do not: its clock cannot be related to the IMU's; its {lost} "
                "records from there on left out", lost))
            break
    return logs, events


def _take_rows(raw, keep: np.ndarray):
    """A raw log (a dataclass of per-record arrays, as insproc.io.rawcsv's) with the records
    ``keep`` only."""
    from dataclasses import fields

    n = keep.size
    changes = {}
    for f in fields(raw):
        value = getattr(raw, f.name)
        if isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == n:
            changes[f.name] = value[keep]
        elif isinstance(value, dict) and all(isinstance(v, np.ndarray) and v.shape[:1] == (n,)
                                             for v in value.values()):
            changes[f.name] = {k: v[keep] for k, v in value.items()}
    return replace(raw, **changes)


#: A log is re-sorted when more than this many of its steps go back and, sorted, its
#: intervals are regular (fewer descents are a clock's resets or a few swapped records).
SORT_MIN_DESCENTS = 3


def sort_order(time: np.ndarray) -> np.ndarray | None:
    """The order that sorts a log written out of time order, or None.

    A log whose records were written out of order (a buffered or multi-threaded logger) has
    many steps back, and sorted it is a regular series: at least 95 % of its intervals within
    half the nominal one of it, no repeated time.  A clock reset has one step back per reset
    and, sorted, interleaves two stretches (half-length intervals): not re-sorted."""
    t = np.asarray(time, dtype=np.float64)
    if t.size < 4 or not np.all(np.isfinite(t)):
        return None
    if np.count_nonzero(np.diff(t) < 0) <= SORT_MIN_DESCENTS:
        return None
    order = np.argsort(t, kind="stable")
    d = np.diff(t[order])
    nominal = float(np.median(d))
    if not nominal > 0 or np.any(d <= 0):
        return None
    regular = np.abs(d / nominal - 1.0) <= 0.5
    return order if np.count_nonzero(regular) >= 0.95 * d.size else None


def repair_raw_time(raw, sensor: str, *, max_bridge: float = 60.0):
    """:func:`repair_time` of a raw log (any dataclass with ``time`` and per-record arrays,
    such as :class:`insproc.io.rawcsv.RawImu`): the log sorted when it was written out of
    time order (:func:`sort_order`), with the repaired stamps and without the records with
    absurd stamps, its :class:`TimeBase` (None when nothing changed) and the events of
    :func:`base_events` (and one ``time_order`` event for a sort)."""
    sort_events = []
    order = sort_order(raw.time)
    if order is not None:
        moved = int(np.count_nonzero(order != np.arange(order.size)))
        t_sorted = np.asarray(raw.time, dtype=np.float64)[order]
        raw = _take_rows(raw, order)
        sort_events.append(_event(
            sensor, float(t_sorted[0]), float(t_sorted[-1]), "time_order", "error", "sorted",
            f"{moved} of {order.size} records are out of time order (written out of order); "
            "the log is sorted by time", moved))
    base = repair_time(raw.time, max_bridge=max_bridge)
    if not base.changed:
        return raw, None, sort_events
    events = sort_events + base_events(base, sensor, getattr(raw, "source", None))
    out = replace(raw, time=base.time)
    if base.excluded.any():
        out = _take_rows(out, ~base.excluded)
        base = replace(base, time=base.time[~base.excluded], excluded=base.excluded[~base.excluded])
    return out, base, events


def drop_time_outliers(logs: dict, *, max_bridge: float = 60.0):
    """Logs (containers with ``time`` and ``take``, strictly increasing stamps) without their
    records with absurd stamps (:func:`outlier_mask`, as :func:`repair_time` finds them), and
    one ``time_outlier`` event (``excluded``) per run of them.

    Parameters
    ----------
    logs : dict of str -> container or None
        Per log name (``imu``, ``gnss``, ...).
    max_bridge : float
        As :func:`repair_time` [s].

    Returns
    -------
    logs : dict of str -> container or None
    events : list of IntegrityEvent
    """
    out, events = dict(logs), []
    for name, data in logs.items():
        if data is None or len(data) < 2:
            continue
        base = repair_time(data.time, max_bridge=max_bridge)
        if base.excluded.any():
            events += [e for e in base_events(base, name, getattr(data, "source", None))
                       if e.type == "time_outlier"]
            out[name] = data.take(~base.excluded)
    return out, events


def settle(bases: dict, logs: dict, *, max_bridge: float = 60.0):
    """The last steps of a command's time bases, once every log is read: the resets of the
    repaired logs (``bases``: per log its :class:`TimeBase`, None when its stamps needed
    nothing) decided across the logs (:func:`reconcile`), then the absurd stamps of every
    log left out (:func:`drop_time_outliers`) -> ``(logs, events)``."""
    events: list = []
    if any(b is not None for b in bases.values()):
        logs, more = reconcile(bases, logs, max_bridge=max_bridge)
        events += more
    logs, more = drop_time_outliers(logs, max_bridge=max_bridge)
    events += more
    logs, more = drop_beyond_imu(logs, max_bridge=max_bridge)
    return logs, events + more


def drop_beyond_imu(logs: dict, *, max_bridge: float = 60.0):
    """The aiding logs (every log but ``imu``) without the records that a step of their
    stamps longer than ``max_bridge`` [s] puts outside the IMU log's span (a clock that
    jumped: nothing relates those records to the IMU's time), one ``time_break`` event
    (``excluded``) per step -> ``(logs, events)``."""
    imu = logs.get("imu")
    out, events = dict(logs), []
    if imu is None or len(imu) < 2:
        return out, events
    lo, hi = float(imu.time[0]), float(imu.time[-1])
    for name, data in logs.items():
        if name == "imu" or data is None or len(data) < 2:
            continue
        t = np.asarray(data.time, dtype=np.float64)
        d = np.diff(t)
        drop = np.zeros(t.size, dtype=bool)
        for k in np.flatnonzero(d > max_bridge):
            after = np.arange(t.size) > k
            if t[k] <= hi and t[k + 1] > hi:            # a jump past the IMU's end
                part = after & (t > hi)
            elif t[k] < lo and t[k + 1] >= lo:          # from before the IMU's start
                part = ~after & (t < lo)
            else:
                continue
            count = int(np.count_nonzero(part & ~drop))
            if not count:
                continue
            drop |= part
            events.append(_event(
                name, float(t[k]), float(t[k + 1]), "time_break", "error", "excluded",
                f"the {name} time stamps step {d[k]:.6g} s forward after t={t[k]:.3f} s: "
                f"{count} record{'s' if count != 1 else ''} outside the IMU log "
                f"({lo:.3f} .. {hi:.3f} s) left out", count))
        if drop.any():
            out[name] = data.take(~drop) if not drop.all() else None
    return out, events
