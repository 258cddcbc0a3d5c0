"""Integrity monitoring (Groves 2015, sec. IX): fault detection on the inputs and the solution.

Layer 4 (beside ``estimation``): pure functions on arrays and containers, no files.

Modules
-------
events   IntegrityEvent (sensor, channel, time span, type, severity, action, detail) and the
         JSON-ready summaries of ``integrity.json``
inputs   input checks of IMU, GNSS and magnetometer logs -> InputCheckReport
"""

from insproc.integrity.events import EVENT_TYPES, IntegrityEvent, events_summary
from insproc.integrity.inputs import (
    InputCheckReport,
    InputCheckThresholds,
    check_gnss,
    check_imu,
    check_inputs,
    check_mag,
    check_time,
    exclusion_mask,
)

__all__ = [
    "EVENT_TYPES",
    "IntegrityEvent",
    "events_summary",
    "InputCheckReport",
    "InputCheckThresholds",
    "check_gnss",
    "check_imu",
    "check_inputs",
    "check_mag",
    "check_time",
    "exclusion_mask",
]
