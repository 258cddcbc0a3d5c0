"""The IMU time offset of a run: configured (``imu.time_offset``) and, with
``imu.estimate_time_offset``, estimated from the motion against the GNSS velocities and
positions (:func:`insproc.sensors.clock.imu_time_offset`, the estimator ``insproc inspect``
uses too; offsets up to ``imu.time_offset_search`` are searched) and added to it when its
correlation peak is decided and it is significant (beyond :data:`SIGNIFICANCE` sigma of the
configured offset, the prior).

The offset is added to the IMU times after their column map (``t = t_mapped + offset``);
the magnetometer and odometry logs keep their own times.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from insproc.errors import ConfigError
from insproc.sensors.clock import OFFSET_DECIDED, gnss_velocity_latency, imu_time_offset
from insproc.timeseries import GnssData, ImuData

__all__ = ["SIGNIFICANCE", "apply_imu_time_offset", "velocity_latency"]

#: An estimated offset is added to the configured one only beyond this many sigmas of it
#: (and when its correlation peak is decided): the configured value is the prior.
SIGNIFICANCE = 3.0


def apply_imu_time_offset(config, imu: ImuData, gnss: GnssData | None) -> tuple[ImuData, dict | None]:
    """The IMU record shifted by the configured and estimated offsets, and what was done
    (None when neither is set)."""
    offset = float(config["imu.time_offset"] or 0.0)
    estimate = bool(config["imu.estimate_time_offset"])
    if offset == 0.0 and not estimate:
        return imu, None
    record: dict = {"configured_s": offset}
    if estimate:
        if gnss is None or len(gnss) == 0:
            raise ConfigError("needs a GNSS log (gnss.file)",
                              source="imu.estimate_time_offset")
        keep = np.ones(len(gnss), bool)
        for a, b in config["gnss.outages"] or ():     # evaluation outages: not even for this
            keep &= ~((gnss.time >= a) & (gnss.time <= b))
        f_b, w_b = imu.as_rates()
        t = np.asarray(imu.time, dtype=float) + offset
        if imu.kind == "increment" and t.size > 1:   # an increment's mean rate: mid-interval
            t = t - 0.5 * float(np.median(np.diff(t)))
        v = None if gnss.v_ea_n is None else gnss.v_ea_n[keep]
        search = config["imu.time_offset_search"]
        est = imu_time_offset(t, w_b, f_b, gnss.time[keep], gnss.L_a[keep], gnss.lambda_a[keep],
                              v, max_shift=None if search is None else float(search),
                              velocity_latency=float(config["gnss.velocity_latency"] or 0.0))
        record.update(estimated_s=est.offset, sigma_s=est.sigma, correlation=est.correlation,
                      confidence=est.confidence, second_peak=est.second, peak_z=est.z,
                      gnss_epochs=est.epochs, source=est.source, min_speed_m_s=est.min_speed,
                      method=f"motion against the GNSS {est.source or 'track'}: yaw rate "
                             "against course rate, then heading against course"
                             + (" and horizontal force against track acceleration"
                                if est.method == "heading and horizontal force" else "")
                             if est.method.startswith("heading") else
                             f"motion correlation against the GNSS {est.source or 'track'}")
        if est.offset is None:
            record["note"] = f"not estimated: {est.note}; the configured offset is used"
        elif est.confidence < OFFSET_DECIDED:
            record["note"] = (f"not applied: the correlation peak is not decided (confidence "
                              f"{est.confidence:.2f}); the configured offset is used")
        elif abs(est.offset) <= SIGNIFICANCE * est.sigma:
            record["note"] = (f"not applied: {est.offset:+.4f} s is within {SIGNIFICANCE:g} "
                              f"sigma ({est.sigma:.4f} s) of the configured offset, which is "
                              "used")
        else:
            offset += est.offset
    record["applied_s"] = offset
    if offset != 0.0:
        imu = replace(imu, time=np.asarray(imu.time, dtype=float) + offset)
    return imu, record


def velocity_latency(config, gnss: GnssData | None) -> tuple[float, dict | None]:
    """The GNSS velocity latency of a run: ``gnss.velocity_latency``, or with
    ``gnss.estimate_velocity_latency`` the estimate from the positions' slope
    (:func:`insproc.sensors.clock.gnss_velocity_latency`; epochs inside evaluation outages
    left out), and what was done (None when neither is set)."""
    latency = float(config["gnss.velocity_latency"] or 0.0)
    if not config["gnss.estimate_velocity_latency"]:
        return latency, ({"configured_s": latency} if latency else None)
    record: dict = {"configured_s": latency, "method": "reported velocity against the positions' slope"}
    if gnss is None or gnss.v_ea_n is None:
        record["note"] = "not estimated: the GNSS log has no velocities"
        return latency, record
    keep = np.ones(len(gnss), bool)
    for a, b in config["gnss.outages"] or ():
        keep &= ~((gnss.time >= a) & (gnss.time <= b))
    est = gnss_velocity_latency(gnss.time[keep], gnss.L_a[keep], gnss.lambda_a[keep],
                                gnss.v_ea_n[keep])
    record.update(estimated_s=est.offset, explained=est.correlation, gnss_epochs=est.epochs)
    if est.offset is None:
        record["note"] = f"not estimated: {est.note}; the configured latency is used"
    else:
        latency = est.offset
    record["applied_s"] = latency
    return latency, record
