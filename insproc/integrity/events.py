"""Integrity events: what a check found, where, how bad, and what is done with the data.

Every integrity finding of insproc, from the input checks (:mod:`insproc.integrity.inputs`)
to the solution checks, is one :class:`IntegrityEvent`: the sensor and channel, the time span
[t_start, t_end] on the logs' clock, the type of fault, a severity and the action taken.  The
list of events is the core of ``integrity.json`` (:func:`events_summary` gives its
JSON-ready form).  Groves (2015, sec. IX) divides integrity monitoring into fault detection,
identification and exclusion; the event records the first two (type, sensor, channel, span)
and the ``action`` the third.

Severities
----------
info
    worth knowing, the data are fine to use (a skipped header line, timestamp jitter).
warning
    suspect data that are handled (a gap bridged by the strapdown, an outlier excluded, a fix
    quality drop flagged).
error
    data that are wrong for a span and cannot be trusted there (NaN, a stuck or saturated
    sensor, time going backwards, a malformed line).

Actions
-------
excluded
    the samples in the span are not to be used (dropped; for the IMU the strapdown bridges
    the interval they leave).
bridged
    no samples are missing from the file's point of view but the span has none (a gap): the
    solution is carried across it.
flagged
    the samples are kept and the span is marked (saturation, a jump, a fix-quality drop).
unwrapped, shifted
    the time stamps were repaired (a tick counter's wrap; a clock reset continued,
    insproc.integrity.timebase).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

__all__ = [
    "SEVERITIES",
    "ACTIONS",
    "EVENT_TYPES",
    "IntegrityEvent",
    "counts_by_type",
    "counts_by_severity",
    "worst_severity",
    "verdict",
    "cap_events",
    "events_summary",
]

#: Severities, mildest first.
SEVERITIES = ("info", "warning", "error")
#: What is done with the samples of an event's span.
ACTIONS = ("excluded", "bridged", "flagged", "unwrapped", "shifted", "sorted")

#: Event types of the input checks and their meaning (the documentation of ``type``).
EVENT_TYPES: dict[str, str] = {
    "nan": "a value (or the time) is NaN, infinite or empty where a number is required",
    "gap": "no samples for more than gap_factor x the nominal interval",
    "duplicate_time": "a time stamp repeats the previous one",
    "time_backwards": "time goes backwards (out-of-order or reset time stamps)",
    "time_order": "records written out of time order, sorted (a regular log once sorted)",
    "rate_change": "the sample interval differs from the nominal one over a stretch",
    "time_jitter": "the sample intervals scatter around the nominal one",
    "out_of_range": "a value beyond the sensor's operating range (impossible for it)",
    "saturation": "a value clipped at the range limit",
    "stuck": "a channel repeats exactly the same value for too long",
    "repeated_sample": "whole records repeat the previous one far more often than chance",
    "zero_output": "a sensor triad outputs exact zeros (null output)",
    "gnss_outlier": "GNSS positions off the track given by the neighbouring epochs",
    "gnss_jump": "a GNSS position step inconsistent with the velocity or motion envelope",
    "fix_drop": "GNSS fix quality below the log's usual quality, or too few satellites",
    "mag_field": "magnetometer field magnitude outside the model's bounds",
    "incomplete_line": "a first or last line of a log that looks cut short",
    "malformed_line": "a line that cannot be read as a row of numbers",
    "skipped_line": "a line skipped by the column map (skip_rows, skip_last_rows)",
    "time_wrap": "a tick counter's wrap in the time stamps (unwrapped)",
    "clock_reset": "the time stamps step back at a clock reset (continued, or left out)",
    "time_break": "a break of the time base the run cannot bridge: a new segment, re-aligned",
    "time_outlier": "absurd time stamps far outside the rest of the log (left out)",
    "dropped_message": "messages of a message log (MCAP, ROS bag) the reader cannot use and drops "
                       "(NaN or all-zero fields, no fix, another frame, malformed, repeated stamps)",
}

_RANK = {s: i for i, s in enumerate(SEVERITIES)}


def _finite_or_none(value: float | None) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class IntegrityEvent:
    """One finding of an integrity check.

    Parameters
    ----------
    sensor : str
        ``"imu"``, ``"gnss"``, ``"mag"`` (or another input's name).
    channel : str
        The channel concerned (``"gyro_x"``, ``"accel"`` for a triad, ``"time"``,
        ``"position"``, ``"fix"``, ``"field"``, ``"line"``, ``"*"`` for a whole record).
    t_start, t_end : float or None
        Time span on the logs' clock [s], ``t_start <= t_end``; None when unknown (a bad
        line before the first readable time).
    type : str
        One of :data:`EVENT_TYPES` (other modules may add their own).
    severity : str
        One of :data:`SEVERITIES`.
    action : str
        One of :data:`ACTIONS`.
    detail : str
        One sentence for a person: the values, the limits, the fix.
    samples : int
        Samples (or lines, epochs) concerned.
    line : int or None
        1-based physical line in the input file, for line-level events.
    """

    sensor: str
    channel: str
    t_start: float | None
    t_end: float | None
    type: str
    severity: str
    action: str
    detail: str
    samples: int = 0
    line: int | None = None

    def __post_init__(self) -> None:
        if self.severity not in SEVERITIES:
            raise ValueError(f"severity {self.severity!r} is not one of {SEVERITIES}")
        if self.action not in ACTIONS:
            raise ValueError(f"action {self.action!r} is not one of {ACTIONS}")
        t0, t1 = _finite_or_none(self.t_start), _finite_or_none(self.t_end)
        if t0 is not None and t1 is not None and t1 < t0:
            t0, t1 = t1, t0
        object.__setattr__(self, "t_start", t0)
        object.__setattr__(self, "t_end", t1)
        object.__setattr__(self, "samples", int(self.samples))
        object.__setattr__(self, "detail", " ".join(str(self.detail).split()))

    @property
    def is_finding(self) -> bool:
        """True for warnings and errors (what makes ``insproc check`` exit with 1)."""
        return self.severity != "info"

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (non-finite times become None)."""
        return {
            "sensor": self.sensor, "channel": self.channel,
            "t_start": self.t_start, "t_end": self.t_end,
            "type": self.type, "severity": self.severity, "action": self.action,
            "detail": self.detail, "samples": self.samples, "line": self.line,
        }


def counts_by_type(events: Iterable[IntegrityEvent]) -> dict[str, int]:
    """Number of events per type, in the order of :data:`EVENT_TYPES`, then others sorted."""
    counts: dict[str, int] = {}
    for e in events:
        counts[e.type] = counts.get(e.type, 0) + 1
    order = [t for t in EVENT_TYPES if t in counts] + sorted(t for t in counts if t not in EVENT_TYPES)
    return {t: counts[t] for t in order}


def counts_by_severity(events: Iterable[IntegrityEvent]) -> dict[str, int]:
    """Number of events per severity (every severity present as a key)."""
    counts = {s: 0 for s in SEVERITIES}
    for e in events:
        counts[e.severity] += 1
    return counts


def worst_severity(events: Iterable[IntegrityEvent]) -> str | None:
    """The highest severity among the events (None when there are none)."""
    worst = None
    for e in events:
        if worst is None or _RANK[e.severity] > _RANK[worst]:
            worst = e.severity
    return worst


def verdict(events: Iterable[IntegrityEvent]) -> str:
    """``"clean"`` (no warning or error), ``"warnings"`` or ``"errors"``."""
    worst = worst_severity(events)
    return {None: "clean", "info": "clean", "warning": "warnings", "error": "errors"}[worst]


def cap_events(events: Sequence[IntegrityEvent], max_per_kind: int) -> list[IntegrityEvent]:
    """At most ``max_per_kind`` events per (sensor, channel, type); the rest merged into one.

    The merged event spans the first to the last of the events it replaces, has their
    highest severity and the sum of their samples, and says how many it stands for.

    Parameters
    ----------
    events : sequence of IntegrityEvent
        In the order to keep.
    max_per_kind : int
        Events kept per kind (>= 1).

    Returns
    -------
    list of IntegrityEvent
    """
    if max_per_kind < 1:
        raise ValueError("max_per_kind must be >= 1")
    kept: list[IntegrityEvent] = []
    overflow: dict[tuple[str, str, str], list[IntegrityEvent]] = {}
    seen: dict[tuple[str, str, str], int] = {}
    for e in events:
        key = (e.sensor, e.channel, e.type)
        seen[key] = seen.get(key, 0) + 1
        if seen[key] <= max_per_kind:
            kept.append(e)
        else:
            overflow.setdefault(key, []).append(e)
    for (sensor, channel, kind), rest in overflow.items():
        starts = [e.t_start for e in rest if e.t_start is not None]
        ends = [e.t_end for e in rest if e.t_end is not None]
        worst = max((e.severity for e in rest), key=_RANK.__getitem__)
        actions = {e.action for e in rest}
        kept.append(IntegrityEvent(
            sensor=sensor, channel=channel,
            t_start=min(starts) if starts else None, t_end=max(ends) if ends else None,
            type=kind, severity=worst,
            action=rest[0].action if len(actions) == 1 else "flagged",
            detail=f"{len(rest)} more {kind} events like the ones above (not listed one by one)",
            samples=sum(e.samples for e in rest),
            line=next((e.line for e in rest if e.line is not None), None),
        ))
    return kept


def events_summary(events: Sequence[IntegrityEvent], *, max_per_kind: int | None = None) -> dict:
    """The JSON-ready summary of a list of events (the ``integrity.json`` core).

    Parameters
    ----------
    events : sequence of IntegrityEvent
    max_per_kind : int, optional
        Cap the listed events per (sensor, channel, type) (:func:`cap_events`); the counts
        are always of all events.

    Returns
    -------
    dict
        ``{"verdict", "counts_by_type", "counts_by_severity", "events": [event dicts]}``.
    """
    listed = list(events) if max_per_kind is None else cap_events(events, max_per_kind)
    return {
        "verdict": verdict(events),
        "counts_by_type": counts_by_type(events),
        "counts_by_severity": counts_by_severity(events),
        "events": [e.to_dict() for e in listed],
    }
