"""Physical plausibility of a log's quantities before a run: is it an accelerometer on Earth?

An IMU on or near the Earth's surface measures a specific force whose magnitude is close to
gravity most of the time: at rest exactly so, and moving with a land vehicle, a walker, a
ship or an aircraft in ordinary flight within a few tenths of g of it (Groves 2015 sec.
II: the specific force is the acceleration less gravity).  The median magnitude over the
log is therefore within [0.5 g, 2 g] for any real log, and a median outside is not a
navigation log in SI units: an accelerometer in g read as m/s^2 (the median is 1), in
mg (1000), or no accelerometer data at all (zero).  The run refuses such a log with one
line naming the file and the likely cause, instead of failing later inside the alignment
or producing a trajectory from a wrong scale.
"""

from __future__ import annotations

import numpy as np

from insproc.errors import DataError
from insproc.timeseries import ImuData
from insproc.units import G0

__all__ = ["SPECIFIC_FORCE_RANGE", "check_specific_force"]

#: The median specific-force magnitude of a real log, as a range in units of G0.
SPECIFIC_FORCE_RANGE = (0.5, 2.0)
#: Units a median outside the range may come from: (name, one unit in m/s^2).
_LIKELY_UNITS = (("g", G0), ("mg", G0 * 1e-3), ("Gal", 0.01))


def check_specific_force(imu: ImuData) -> float:
    """The median specific-force magnitude of ``imu`` [m/s^2]; DataError when it is no
    accelerometer's on Earth in m/s^2 (outside SPECIFIC_FORCE_RANGE times G0).

    Raises
    ------
    DataError
        With the median, and the unit it would be gravity in (``imu.format`` units: accel),
        or that the accelerometer reads zero.
    """
    f_b, _ = imu.as_rates()
    norm = np.linalg.norm(f_b, axis=1)
    norm = norm[np.isfinite(norm)]
    if norm.size == 0:
        raise DataError("the IMU log has no finite specific force", source=imu.source)
    median = float(np.median(norm))
    lo, hi = SPECIFIC_FORCE_RANGE
    if lo * G0 <= median <= hi * G0:
        return median
    if median < 1e-6:
        cause = "the accelerometer reads zero (no accelerometer data in these columns?)"
        hint = "check the accelerometer columns of imu.format"
    else:
        fits = [name for name, unit in _LIKELY_UNITS
                if lo * G0 <= median * unit <= hi * G0]
        cause = (f"gravity in {' or '.join(fits)} ({median:.4g} {fits[0]} = "
                 f"{median * dict(_LIKELY_UNITS)[fits[0]]:.3g} m/s^2)" if fits
                 else "no unit makes it gravity")
        hint = (f"set imu.format units: {{accel: {fits[0]}}}" if fits
                else "check the accelerometer columns and their unit (imu.format)")
    raise DataError(f"the median specific force is {median:.4g} m/s^2, not gravity "
                    f"({G0:.2f} m/s^2 within {lo:g}..{hi:g} g): {cause}",
                    source=imu.source, hint=hint)
