"""Redundant (skewed) inertial sensors: sensing-axis geometry and simulated outputs with faults.

Groves (2015) sec. IX; book sec. 17.5: an IMU with m > 3 accelerometers or gyros whose
sensing axes are skewed measures ``y = H x + b + w`` with ``x`` the body-frame specific force
or angular rate (3,), ``H`` the (m, 3) matrix whose rows are the unit sensing axes (body FRD),
``b`` the sensor biases and ``w`` the noise.  Four sensors can detect a fault of one, five can
also say which (insproc.integrity.redundant).

:func:`cone_axes` is the usual symmetric layout: m axes equally spaced in azimuth on a cone
about the body z axis with half-angle 54.7356 deg (cos^2 = 1/3, which makes H^T H = (m/3) I:
every body axis measured equally well).  :func:`skewed_outputs` turns error-free body-frame
values into the m sensor outputs with noise, biases, scale factors and injected faults:
``step`` (a constant offset from ``start``), ``ramp`` (an offset growing at ``magnitude`` per
second from ``start``) and ``stuck`` (the output frozen at its value at ``start``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MAGIC_CONE_ANGLE", "cone_axes", "SensorFault", "skewed_outputs"]

#: Cone half-angle that makes H^T H isotropic, acos(1/sqrt(3)) [rad].
MAGIC_CONE_ANGLE = float(np.arccos(1.0 / np.sqrt(3.0)))


def cone_axes(m: int, half_angle: float = MAGIC_CONE_ANGLE, azimuth0: float = 0.0) -> np.ndarray:
    """(m, 3) unit sensing axes equally spaced in azimuth on a cone about body z.

    Parameters
    ----------
    m : int
        Number of sensors (>= 3).
    half_angle : float
        Angle of every axis from body z [rad].
    azimuth0 : float
        Azimuth of the first axis from body x towards y [rad].
    """
    if m < 3:
        raise ValueError("a skewed IMU needs at least three sensors")
    az = azimuth0 + 2.0 * np.pi * np.arange(m) / m
    s, c = np.sin(half_angle), np.cos(half_angle)
    return np.column_stack([s * np.cos(az), s * np.sin(az), np.full(m, c)])


@dataclass(frozen=True)
class SensorFault:
    """A fault of one sensor of a skewed set.

    index : which sensor (row of H); kind : "step", "ramp" or "stuck";
    start : time the fault begins [s]; magnitude : step size [unit] or ramp rate [unit/s]
    (unused for "stuck"); end : time it stops [s] (None: to the end).
    """

    index: int
    kind: str
    start: float
    magnitude: float = 0.0
    end: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("step", "ramp", "stuck"):
            raise ValueError(f"fault kind must be step, ramp or stuck, not {self.kind!r}")


def skewed_outputs(time: np.ndarray, x_b: np.ndarray, H: np.ndarray, rng: np.random.Generator, *,
                   noise_sd, bias_sd=0.0, scale_sd=0.0, faults: tuple[SensorFault, ...] = ()
                   ) -> tuple[np.ndarray, dict]:
    """Outputs of skewed sensors from error-free body-frame values.

    Parameters
    ----------
    time : (n,) sample times [s]
    x_b : (n, 3) error-free specific force [m/s^2] or angular rate [rad/s], body FRD
    H : (m, 3) unit sensing axes
    rng : numpy Generator (the only source of randomness)
    noise_sd : float or (m,)
        White-noise 1-sigma per sample [unit].
    bias_sd, scale_sd : float or (m,)
        1-sigma of each sensor's fixed bias [unit] and scale-factor error [-], drawn once.
    faults : SensorFault, ...

    Returns
    -------
    y : (n, m) sensor outputs
    record : dict
        The biases and scale factors drawn and the faults injected (for reports and tests).
    """
    t = np.asarray(time, dtype=float)
    x = np.asarray(x_b, dtype=float)
    H = np.asarray(H, dtype=float)
    n, m = t.size, H.shape[0]
    bias = rng.normal(size=m) * np.broadcast_to(np.asarray(bias_sd, dtype=float), (m,))
    scale = rng.normal(size=m) * np.broadcast_to(np.asarray(scale_sd, dtype=float), (m,))
    y = (x @ H.T) * (1.0 + scale) + bias
    y += rng.normal(size=(n, m)) * np.broadcast_to(np.asarray(noise_sd, dtype=float), (m,))
    for f in faults:
        if not 0 <= f.index < m:
            raise ValueError(f"fault on sensor {f.index}, there are {m}")
        on = (t >= f.start) & (t < (np.inf if f.end is None else f.end))
        if f.kind == "step":
            y[on, f.index] += f.magnitude
        elif f.kind == "ramp":
            y[on, f.index] += f.magnitude * (t[on] - f.start)
        elif on.any():
            y[on, f.index] = y[np.argmax(on), f.index]
    record = {"bias": bias.tolist(), "scale_factor": scale.tolist(),
              "faults": [{"index": f.index, "kind": f.kind, "start_s": f.start,
                          "magnitude": f.magnitude, "end_s": f.end} for f in faults]}
    return y, record
