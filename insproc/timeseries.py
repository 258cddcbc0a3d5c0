"""Time series containers: columnar float64 arrays on one clock.

Each container is a frozen dataclass of NumPy arrays, validated once on construction:
float64, C-contiguous, the documented shapes, finite where required, and ``time`` strictly
increasing.  Inputs are copied only when they are not already float64 C-contiguous arrays;
the containers never mutate what they were given (arrays are marked read-only).

Frames and units follow the package glossary (:mod:`insproc`): body frame b is
forward-right-down, navigation frame n is north-east-down, everything is SI.

Classes
-------
ImuData     IMU samples: rates (omega_ib_b, f_ib_b) or increments (dtheta, dv)
GnssData    GNSS antenna positions, optional velocities, sigmas and fix quality
MagData     magnetometer flux density in b
Trajectory  navigation solution: position, velocity, attitude, optional sigmas
OdometryData  vehicle-frame velocity from wheel odometry
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from insproc.errors import DataError

__all__ = [
    "moving_mean",
    "ImuData",
    "GnssData",
    "MagData",
    "Trajectory",
    "OdometryData",
    "first_invalid_row",
]

IMU_KINDS = ("rate", "increment")


def first_invalid_row(
    time: np.ndarray, columns: dict[str, np.ndarray], allow_nan: tuple[str, ...] = ()
) -> tuple[int, str] | None:
    """Locate the first sample that breaks the container rules.

    Parameters
    ----------
    time : (n,) float64
        Sample times [s].
    columns : dict of str -> (n,) or (n, k) float64
        Named data columns, keyed by the name to use in messages.
    allow_nan : tuple of str
        Column names in which NaN means "not available at this epoch".

    Returns
    -------
    (row, problem) or None
        0-based row index and a short description, or None when all rows are valid.
    """
    bad_rows = []
    if time.size and not np.all(np.isfinite(time)):
        r = int(np.flatnonzero(~np.isfinite(time))[0])
        bad_rows.append((r, "time is not a finite number"))
    if time.size > 1:
        dt = np.diff(time)
        nonincr = np.flatnonzero(~(dt > 0))
        if nonincr.size:
            r = int(nonincr[0]) + 1
            kind = "repeats" if dt[r - 1] == 0 else "goes backwards"
            bad_rows.append(
                (r, f"time {kind} ({time[r]!r} s after {time[r - 1]!r} s); "
                    "times must be strictly increasing")
            )
    for name, col in columns.items():
        finite = np.isfinite(col)
        if finite.all():
            continue
        if name in allow_nan:
            finite |= np.isnan(col)
        if col.ndim > 1:
            finite = finite.all(axis=1)
        if not finite.all():
            r = int(np.flatnonzero(~finite)[0])
            bad_rows.append((r, f"{name} is not a finite number"))
    if not bad_rows:
        return None
    return min(bad_rows, key=lambda item: item[0])


def _f64(value: Any, name: str, shape: tuple[int | None, ...], source: str | None) -> np.ndarray:
    """Convert to a read-only float64 C-contiguous array of the given shape (None = any)."""
    try:
        arr = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{name} is not numeric: {exc}", source) from None
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise DataError(f"{name} has shape {arr.shape}, expected {want}", source)
    # A read-only view: the container never writes, and the caller's array is left as it was.
    arr = arr.view()
    arr.flags.writeable = False
    return arr


class _Series:
    """Shared behaviour of the time series containers (validation, slicing)."""

    #: names of (n, ...) array fields that may be None
    _optional: tuple[str, ...] = ()
    #: names of optional fields in which NaN means "absent at this epoch"
    _nan_ok: tuple[str, ...] = ()
    #: expected trailing shape of each array field (beyond the leading n)
    _shapes: dict[str, tuple[int, ...]] = {}

    time: np.ndarray
    source: str | None

    def _validate(self) -> None:
        src = self.source
        object.__setattr__(self, "time", _f64(self.time, "time", (None,), src))
        n = self.time.shape[0]
        cols: dict[str, np.ndarray] = {}
        for name, trailing in self._shapes.items():
            value = getattr(self, name)
            if value is None:
                if name not in self._optional:
                    raise DataError(f"{name} is missing", src)
                continue
            arr = _f64(value, name, (n, *trailing), src)
            object.__setattr__(self, name, arr)
            cols[name] = arr
        bad = first_invalid_row(self.time, cols, allow_nan=self._nan_ok)
        if bad is not None:
            row, problem = bad
            raise DataError(f"sample {row}: {problem}", src)

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s] (0 for fewer than two samples)."""
        return float(self.time[-1] - self.time[0]) if len(self) > 1 else 0.0

    def take(self, index: np.ndarray | slice) -> Any:
        """A new container with the samples selected by ``index`` (slice, bool mask or indices)."""
        changes = {"time": self.time[index]}
        for name in self._shapes:
            value = getattr(self, name)
            if value is not None:
                changes[name] = value[index]
        return replace(self, **changes)

    def between(self, start: float | None = None, end: float | None = None) -> Any:
        """Samples with ``start <= time <= end`` (either bound may be None)."""
        lo = 0 if start is None else int(np.searchsorted(self.time, start, side="left"))
        hi = len(self) if end is None else int(np.searchsorted(self.time, end, side="right"))
        return self.take(slice(lo, hi))



def moving_mean(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving mean of a series over ``n`` samples along axis 0 ((m,) or (m, k)),
    by cumulative sums; the windows are cut short at the ends."""
    x = np.asarray(x, dtype=float)
    m = x.shape[0]
    n = max(1, min(int(n), m))
    c = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)], axis=0)
    i = np.arange(m)
    lo = np.clip(i - n // 2, 0, m)
    hi = np.clip(i - n // 2 + n, 0, m)
    width = (hi - lo).reshape((m,) + (1,) * (x.ndim - 1))
    return (c[hi] - c[lo]) / width

@dataclass(frozen=True, eq=False)
class ImuData(_Series):
    """IMU samples in the body frame (FRD).

    Parameters
    ----------
    time : (n,) float64
        End of each sample interval [s].
    gyro : (n, 3) float64
        ``kind="rate"``: angular rate omega_ib_b [rad/s];
        ``kind="increment"``: attitude increment over (time[k-1], time[k]] [rad].
    accel : (n, 3) float64
        ``kind="rate"``: specific force f_ib_b [m/s^2] (level and at rest: z ~ -9.8);
        ``kind="increment"``: specific-force (velocity) increment [m/s].
    kind : {"rate", "increment"}
        What ``gyro`` and ``accel`` hold.
    temp : (n,) float64, optional
        Sensor temperature [deg C].
    source : str, optional
        Where the data came from, for messages.
    euler_reported : (n, 3) float64, optional
        The attitude the sensor itself reports (a ROS ``sensor_msgs/Imu`` orientation, its
        driver's filter): roll, pitch, yaw [rad] of the body frame (FRD) w.r.t. NED; NaN
        where a sample carries none.
    sigma_euler_reported : (n, 3) float64, optional
        1-sigma of ``euler_reported`` [rad] from the message's covariance; NaN where it
        declares none.
    """

    time: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    kind: str = "rate"
    temp: np.ndarray | None = None
    source: str | None = field(default=None, compare=False)
    euler_reported: np.ndarray | None = None
    sigma_euler_reported: np.ndarray | None = None

    _optional = ("temp", "euler_reported", "sigma_euler_reported")
    _nan_ok = ("temp", "euler_reported", "sigma_euler_reported")
    _shapes = {"gyro": (3,), "accel": (3,), "temp": (), "euler_reported": (3,),
               "sigma_euler_reported": (3,)}

    def __post_init__(self) -> None:
        if self.kind not in IMU_KINDS:
            raise DataError(f"IMU kind {self.kind!r} is not one of {IMU_KINDS}", self.source)
        self._validate()

    @property
    def sample_interval(self) -> float:
        """Median interval between samples [s] (NaN for fewer than two samples)."""
        return float(np.median(np.diff(self.time))) if len(self) > 1 else float("nan")

    def as_rates(self) -> tuple[np.ndarray, np.ndarray]:
        """Specific force f_ib_b [m/s^2] and angular rate omega_ib_b [rad/s], (n, 3) each.

        Increments are divided by their interval (the first by the median interval).
        """
        if self.kind == "rate":
            return self.accel, self.gyro
        dt = np.diff(self.time, prepend=self.time[0] - self.sample_interval)[:, None]
        return self.accel / dt, self.gyro / dt


@dataclass(frozen=True, eq=False)
class GnssData(_Series):
    """GNSS antenna solutions.

    Parameters
    ----------
    time : (n,) float64
        Measurement time [s].
    L_a, lambda_a : (n,) float64
        Geodetic latitude and longitude of the antenna [rad] (WGS84).
    h_a : (n,) float64
        Ellipsoidal height of the antenna [m].
    sigma_r_n : (n, 3) float64, optional
        1-sigma position uncertainty north, east, down [m]; NaN where absent.
    v_ea_n : (n, 3) float64, optional
        Antenna velocity w.r.t. Earth, NED [m/s]; NaN where absent.
    sigma_v_n : (n, 3) float64, optional
        1-sigma velocity uncertainty [m/s]; NaN where absent.
    num_sats : (n,) float64, optional
        Satellites used.
    fix : (n,) float64, optional
        Fix quality: 0 none, 1 single, 2 DGNSS, 4 RTK fixed, 5 RTK float.
    source : str, optional
        Where the data came from, for messages.
    """

    time: np.ndarray
    L_a: np.ndarray
    lambda_a: np.ndarray
    h_a: np.ndarray
    sigma_r_n: np.ndarray | None = None
    v_ea_n: np.ndarray | None = None
    sigma_v_n: np.ndarray | None = None
    num_sats: np.ndarray | None = None
    fix: np.ndarray | None = None
    source: str | None = field(default=None, compare=False)

    _optional = ("sigma_r_n", "v_ea_n", "sigma_v_n", "num_sats", "fix")
    _nan_ok = _optional
    _shapes = {
        "L_a": (), "lambda_a": (), "h_a": (),
        "sigma_r_n": (3,), "v_ea_n": (3,), "sigma_v_n": (3,), "num_sats": (), "fix": (),
    }

    def __post_init__(self) -> None:
        self._validate()
        if len(self) and np.any(np.abs(self.L_a) > np.pi / 2):
            row = int(np.flatnonzero(np.abs(self.L_a) > np.pi / 2)[0])
            raise DataError(f"sample {row}: latitude outside [-90, 90] deg", self.source)


@dataclass(frozen=True, eq=False)
class MagData(_Series):
    """Magnetometer samples.

    Parameters
    ----------
    time : (n,) float64
        Measurement time [s].
    m_b : (n, 3) float64
        Magnetic flux density resolved in the body frame [T]; with ``direction_only`` unit
        vectors along it [-].
    source : str, optional
        Where the data came from, for messages.
    direction_only : bool
        The samples give the field's direction only (a driver that publishes unit vectors):
        usable for a magnetic heading and the dip, not for a test of the field magnitude or a
        hard-iron calibration.
    """

    time: np.ndarray
    m_b: np.ndarray
    source: str | None = field(default=None, compare=False)
    direction_only: bool = False

    _shapes = {"m_b": (3,)}

    def __post_init__(self) -> None:
        self._validate()

    def with_intensity(self, intensity: float) -> "MagData":
        """The samples' directions with the magnitude ``intensity`` [T] (a model's, for the
        computations that weigh a direction-only field as flux density); still
        ``direction_only``: the magnitude was not measured."""
        norm = np.linalg.norm(self.m_b, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            m_b = np.where(norm > 0.0, self.m_b / norm, 0.0) * float(intensity)
        return replace(self, m_b=m_b, direction_only=True)


@dataclass(frozen=True, eq=False)
class Trajectory(_Series):
    """A navigation solution (or a reference) at the body-frame origin.

    Parameters
    ----------
    time : (n,) float64
        Epochs [s].
    L_b, lambda_b : (n,) float64
        Geodetic latitude and longitude [rad].
    h_b : (n,) float64
        Ellipsoidal height [m].
    v_eb_n : (n, 3) float64
        Velocity w.r.t. Earth, NED [m/s].
    C_b_n : (n, 3, 3) float64
        Body-to-NED coordinate transformation matrices.
    sigma_r_n, sigma_v_n : (n, 3) float64, optional
        1-sigma position [m] and velocity [m/s] uncertainty, NED.
    sigma_euler : (n, 3) float64, optional
        1-sigma roll, pitch, yaw uncertainty [rad].
    extra : dict of str -> (n,) float64
        Further columns (biases, status), SI, written under their key.
    source : str, optional
        Where the data came from, for messages.
    """

    time: np.ndarray
    L_b: np.ndarray
    lambda_b: np.ndarray
    h_b: np.ndarray
    v_eb_n: np.ndarray
    C_b_n: np.ndarray
    sigma_r_n: np.ndarray | None = None
    sigma_v_n: np.ndarray | None = None
    sigma_euler: np.ndarray | None = None
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    source: str | None = field(default=None, compare=False)

    _optional = ("sigma_r_n", "sigma_v_n", "sigma_euler")
    _nan_ok = _optional
    _shapes = {
        "L_b": (), "lambda_b": (), "h_b": (), "v_eb_n": (3,), "C_b_n": (3, 3),
        "sigma_r_n": (3,), "sigma_v_n": (3,), "sigma_euler": (3,),
    }

    def __post_init__(self) -> None:
        self._validate()
        if len(self) and np.any(np.abs(self.L_b) > np.pi / 2):
            row = int(np.flatnonzero(np.abs(self.L_b) > np.pi / 2)[0])
            raise DataError(f"sample {row}: latitude outside [-90, 90] deg", self.source)
        n = len(self)
        extra = {}
        for key, value in self.extra.items():
            extra[key] = _f64(value, key, (n,), self.source)
        object.__setattr__(self, "extra", extra)

    def take(self, index: np.ndarray | slice) -> "Trajectory":
        changes = {"time": self.time[index], "extra": {k: v[index] for k, v in self.extra.items()}}
        for name in self._shapes:
            value = getattr(self, name)
            if value is not None:
                changes[name] = value[index]
        return replace(self, **changes)

    @classmethod
    def concatenate(cls, parts: list["Trajectory"]) -> "Trajectory":
        """One trajectory from pieces in time order (same optional fields and extras)."""
        if not parts:
            raise ValueError("nothing to concatenate")
        first = parts[0]
        fields = {"time": np.concatenate([p.time for p in parts])}
        for name in cls._shapes:
            if getattr(first, name) is not None:
                fields[name] = np.concatenate([getattr(p, name) for p in parts])
        fields["extra"] = {k: np.concatenate([p.extra[k] for p in parts]) for k in first.extra}
        return cls(source=first.source, **fields)

    def euler(self) -> np.ndarray:
        """Roll, pitch, yaw of b w.r.t. n [rad], shape (n, 3) (Groves eq. 33)."""
        from insproc.attitude import dcm_to_euler

        return dcm_to_euler(self.C_b_n)


def field_names(cls: type) -> list[str]:
    """Names of a container's dataclass fields (for generic I/O code)."""
    return [f.name for f in fields(cls)]


@dataclass(frozen=True, eq=False)
class OdometryData(_Series):
    """Vehicle odometry: the velocity of the vehicle frame, resolved in it (FRD).

    Parameters
    ----------
    time : (n,) float64
        Measurement time [s].
    v_b : (n, 3) float64
        Velocity of the vehicle reference point w.r.t. Earth, resolved in the vehicle's
        forward-right-down axes [m/s]; a wheel-speed source fills forward only (right and
        down NaN).
    sigma_v_b : (n, 3) float64, optional
        1-sigma of ``v_b`` [m/s]; NaN where absent.
    omega_b : (n, 3) float64, optional
        Angular rate of the vehicle frame, FRD [rad/s]; NaN where absent.
    source : str, optional
        Where the data came from, for messages.
    """

    time: np.ndarray
    v_b: np.ndarray
    sigma_v_b: np.ndarray | None = None
    omega_b: np.ndarray | None = None
    source: str | None = field(default=None, compare=False)

    _optional = ("sigma_v_b", "omega_b")
    _nan_ok = ("v_b", "sigma_v_b", "omega_b")
    _shapes = {"v_b": (3,), "sigma_v_b": (3,), "omega_b": (3,)}

    def __post_init__(self) -> None:
        self._validate()
