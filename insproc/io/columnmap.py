"""Column maps: how a foreign CSV layout maps onto the canonical fields of the data contract.

A column map is part of a run's YAML config (``imu.format``, ``gnss.format``, ``mag.format``,
``odometry.format``)::

    imu:
      format:
        columns: {time: 0, gyro_x: 1, gyro_y: 2, gyro_z: 3, accel_x: 4, accel_y: 5, accel_z: 6}
        header: false
        units: {time: ms, gyro: deg/s, accel: g}
        axes: FLU                  # or [[1,0,0],[0,-1,0],[0,0,-1]] or {euler_deg: [180, 0, 0]}
        delimiter: whitespace      # , ; | \\t tab whitespace
        comment: "#"
        skip_rows: 1
        time: {scale: 1.0, offset: 18 s}

:meth:`ColumnMap.from_dict` validates such a mapping (a :class:`~insproc.errors.ConfigError`
names the key path, e.g. ``imu.format.units.gyro``, and the nearest valid key).  The map is
then a pure data transformation: :meth:`ColumnMap.to_imu`, :meth:`~ColumnMap.to_gnss` and
:meth:`~ColumnMap.to_mag` turn raw columns (canonical field name -> array in file units) into
the SI, FRD-body containers of :mod:`insproc.timeseries`.  Finding the columns in a file is the
job of :mod:`insproc.io.csv`.

Keys
----
columns
    canonical field -> header name (str) or 0-based column index (int).  Fields not listed are
    looked up under their canonical name.  With ``header: false`` every needed field must be
    given by index.
units
    unit group or single field -> unit expression (see :mod:`insproc.units`).  Groups and the
    units they default to: ``time`` s, ``gyro`` rad/s, ``accel`` m/s^2, ``dtheta`` rad,
    ``dvel`` m/s, ``mag`` uT, ``position`` deg (lat, lon), ``height`` m, ``velocity`` m/s,
    ``sigma`` m, ``sigma_vel`` m/s, ``temp`` degC.  A field key (``gyro_z``) overrides its group.
    Odometry fields: ``vel_x/y/z`` are ``velocity``, ``sigma_vel_x/y/z`` ``sigma_vel`` and
    ``rate_x/y/z`` ``gyro``.
kind
    ``rate`` (gyro_*, accel_*) or ``increment`` (dtheta_*, dvel_*); default: from the columns.
axes
    Sensor-to-body transformation ``C_s_b`` (``v_b = C_s_b v_s``), b = FRD.  Either a name of
    three letters saying where the sensor x, y, z axes point (F/B forward/back, R/L right/left,
    D/U down/up; N, E, S, W are read as F, R, B, L so that ``NED`` = ``FRD``, ``ENU`` = ``RFU``),
    e.g. ``FRD`` (identity), ``FLU``, ``RFU``, ``RDF``; or a 3x3 matrix (rows of ``C_s_b``,
    orthonormal with determinant +1 to 1e-6); or ``{euler_deg: [roll, pitch, yaw]}``, meaning
    ``C_s_b = euler_to_dcm(radians(angles)).T``: the body axes are the sensor axes rotated by
    these angles, built as Groves' ``Euler_to_CTM`` builds ``C_n_b`` from Euler angles.  The
    rotation applies to gyro, accel, dtheta, dvel and mag vectors and to the odometry's
    velocity, rate and sigmas (the odometry frame to the vehicle's FRD); GNSS velocities and
    sigmas are already NED.
delimiter, comment, header, skip_rows, skip_last_rows
    Field separator (default ``,``); comment-line prefix (default none); whether the first
    non-comment line is a header (default true); data rows to drop at the start and end.
time
    ``{scale, offset}``: ``t = offset + scale * (raw time converted by units.time)`` [s];
    scale must be positive (default 1), offset in seconds (a number or ``"18 s"``; default 0).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from insproc.attitude import euler_to_dcm, orthonormalize
from insproc.errors import ConfigError, DataError
from insproc.timeseries import GnssData, ImuData, MagData, OdometryData
from insproc.units import check_unit, parse_quantity, to_si

__all__ = [
    "ColumnMap",
    "IMU_RATE_FIELDS",
    "IMU_INCREMENT_FIELDS",
    "IMU_FIELDS",
    "GNSS_FIELDS",
    "MAG_FIELDS",
    "ODOMETRY_FIELDS",
    "FIELD_GROUP",
    "DEFAULT_UNITS",
    "parse_axes",
    "FrozenMap",
]

IMU_RATE_FIELDS = ("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")
IMU_INCREMENT_FIELDS = ("dtheta_x", "dtheta_y", "dtheta_z", "dvel_x", "dvel_y", "dvel_z")
IMU_FIELDS = ("time", *IMU_RATE_FIELDS, *IMU_INCREMENT_FIELDS, "temp")
GNSS_FIELDS = (
    "time", "lat", "lon", "height",
    "sigma_n", "sigma_e", "sigma_d",
    "vel_n", "vel_e", "vel_d",
    "sigma_vn", "sigma_ve", "sigma_vd",
    "num_sats", "fix",
)
MAG_FIELDS = ("time", "mag_x", "mag_y", "mag_z")
#: wheel odometry: the vehicle frame's velocity, its 1-sigma and angular rate (vehicle FRD)
ODOMETRY_FIELDS = ("time", "vel_x", "vel_y", "vel_z", "sigma_vel_x", "sigma_vel_y",
                   "sigma_vel_z", "rate_x", "rate_y", "rate_z")
ALL_FIELDS = tuple(dict.fromkeys(IMU_FIELDS + GNSS_FIELDS + MAG_FIELDS + ODOMETRY_FIELDS))

#: canonical field -> unit group (fields without a group, num_sats and fix, have no unit)
FIELD_GROUP: dict[str, str] = {"time": "time", "temp": "temp", "height": "height"}
for _axis in "xyz":
    for _group in ("gyro", "accel", "dtheta", "dvel", "mag"):
        FIELD_GROUP[f"{_group}_{_axis}"] = _group
for _f in ("lat", "lon"):
    FIELD_GROUP[_f] = "position"
for _c in "ned":
    FIELD_GROUP[f"sigma_{_c}"] = "sigma"
    FIELD_GROUP[f"vel_{_c}"] = "velocity"
    FIELD_GROUP[f"sigma_v{_c}"] = "sigma_vel"
for _axis in "xyz":
    FIELD_GROUP[f"vel_{_axis}"] = "velocity"
    FIELD_GROUP[f"sigma_vel_{_axis}"] = "sigma_vel"
    FIELD_GROUP[f"rate_{_axis}"] = "gyro"

#: unit group -> unit of the canonical file layout (data contract)
DEFAULT_UNITS: dict[str, str] = {
    "time": "s", "gyro": "rad/s", "accel": "m/s^2", "dtheta": "rad", "dvel": "m/s",
    "mag": "uT", "position": "deg", "height": "m", "velocity": "m/s", "sigma": "m",
    "sigma_vel": "m/s", "temp": "degC",
}
#: unit group -> SI unit of the containers (the dimension a configured unit must have)
SI_UNITS: dict[str, str] = {
    "time": "s", "gyro": "rad/s", "accel": "m/s^2", "dtheta": "rad", "dvel": "m/s",
    "mag": "T", "position": "rad", "height": "m", "velocity": "m/s", "sigma": "m",
    "sigma_vel": "m/s", "temp": "degC",
}
#: vector groups resolved in the sensor frame, rotated into b by C_s_b
SENSOR_GROUPS = ("gyro", "accel", "dtheta", "dvel", "mag")

KINDS = ("rate", "increment")
DELIMITERS = {",": ",", ";": ";", "|": "|", "\t": "\t", "tab": "\t",
              "whitespace": "whitespace", "space": "whitespace", " ": "whitespace"}
TOP_KEYS = ("columns", "units", "kind", "axes", "delimiter", "comment", "header",
            "skip_rows", "skip_last_rows", "time")
#: tolerance of the orthonormality and determinant checks of an axes matrix
AXES_TOLERANCE = 1e-6

_LETTER_AXIS = {
    "F": (1, 0, 0), "B": (-1, 0, 0), "R": (0, 1, 0), "L": (0, -1, 0), "D": (0, 0, 1),
    "U": (0, 0, -1), "N": (1, 0, 0), "S": (-1, 0, 0), "E": (0, 1, 0), "W": (0, -1, 0),
}


def _nearest(name: str, choices: tuple[str, ...] | list[str]) -> str | None:
    close = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return close[0] if close else None


def _unknown_key(name: Any, choices: tuple[str, ...] | list[str], path: str) -> ConfigError:
    near = _nearest(str(name), choices)
    hint = f"did you mean {near!r}? " if near else ""
    hint += "valid keys are " + ", ".join(choices)
    return ConfigError(f"unknown key {name!r}", f"{path}.{name}", hint=hint)


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_number(value: Any) -> bool:
    return _is_int(value) or isinstance(value, (float, np.floating))


# --------------------------------------------------------------------------------------------
# axes


def _axes_from_name(name: str, path: str) -> np.ndarray:
    letters = name.strip().upper()
    if len(letters) != 3 or any(c not in _LETTER_AXIS for c in letters):
        raise ConfigError(
            f"axes {name!r} is not a three-letter axis convention", path,
            hint="name where the sensor x, y, z axes point with F/B, R/L, D/U (e.g. FRD, FLU, "
                 "RFU), or give a 3x3 matrix or {euler_deg: [roll, pitch, yaw]}",
        )
    C_s_b = np.array([_LETTER_AXIS[c] for c in letters], dtype=float).T
    if not np.allclose(np.abs(C_s_b).sum(axis=1), 1.0):
        raise ConfigError(f"axes {name!r} uses a direction twice", path,
                          hint="each of forward/back, right/left, down/up must appear once")
    if np.linalg.det(C_s_b) < 0:
        raise ConfigError(f"axes {name!r} is a left-handed frame", path,
                          hint="flip one axis (e.g. FLU instead of FLD)")
    return C_s_b


def _axes_from_matrix(value: Any, path: str) -> np.ndarray:
    rows = value
    if (not isinstance(rows, (list, tuple)) or len(rows) != 3
            or any(not isinstance(r, (list, tuple)) or len(r) != 3 for r in rows)
            or any(not _is_number(x) for r in rows for x in r)):
        raise ConfigError("axes matrix must be 3 rows of 3 numbers", path,
                          hint="e.g. [[1, 0, 0], [0, -1, 0], [0, 0, -1]] (rows of C_s_b)")
    C = np.array(rows, dtype=float)
    if not np.all(np.isfinite(C)):
        raise ConfigError("axes matrix holds a non-finite number", path)
    with np.errstate(over="ignore", invalid="ignore"):
        err = float(np.max(np.abs(C @ C.T - np.eye(3))))
    if err > AXES_TOLERANCE:
        raise ConfigError(
            f"axes matrix is not orthonormal (|C C^T - I| = {err:.3g} > {AXES_TOLERANCE:g})", path,
            hint="give a rotation matrix C_s_b with v_b = C_s_b v_s",
        )
    det = float(np.linalg.det(C))
    if abs(det - 1.0) > AXES_TOLERANCE:
        raise ConfigError(f"axes matrix has determinant {det:.6g}, not +1 (a reflection)", path,
                          hint="flip the sign of one row to make the frame right-handed")
    if np.all(np.isin(C, (-1.0, 0.0, 1.0))):
        return C
    return orthonormalize(C)


def _axes_from_euler(value: Any, path: str) -> np.ndarray:
    if (not isinstance(value, (list, tuple)) or len(value) != 3
            or any(not _is_number(x) or not math.isfinite(float(x)) for x in value)):
        raise ConfigError("euler_deg must be three finite numbers [roll, pitch, yaw] in degrees",
                          path)
    euler = to_si(np.array(value, dtype=float), "deg")
    return np.ascontiguousarray(euler_to_dcm(euler).T)


def parse_axes(value: Any, path: str = "axes") -> tuple[str, np.ndarray]:
    """Sensor-to-body matrix ``C_s_b`` from an ``axes`` config value.

    Parameters
    ----------
    value : str, list of lists, or dict
        A three-letter convention (``"FLU"``), a 3x3 matrix (rows of ``C_s_b``), or
        ``{"euler_deg": [roll, pitch, yaw]}`` (``C_s_b = euler_to_dcm(radians(a)).T``) or
        ``{"matrix": [[...], [...], [...]]}``.
    path : str
        Config key path for errors.

    Returns
    -------
    label : str
        Canonical description (``"FLU"``, ``"euler_deg [180.0, -6.79, 185.35]"``).
    C_s_b : (3, 3) ndarray
        ``v_b = C_s_b @ v_s``, b = forward-right-down.
    """
    if value is None:
        return "FRD", np.eye(3)
    if isinstance(value, str):
        return value.strip().upper(), _axes_from_name(value, path)
    if isinstance(value, Mapping):
        if len(value) != 1 or next(iter(value)) not in ("euler_deg", "matrix"):
            keys = [k for k in value if k not in ("euler_deg", "matrix")]
            if keys:
                raise _unknown_key(keys[0], ("euler_deg", "matrix"), path)
            raise ConfigError("give one of euler_deg or matrix", path)
        (name, inner), = value.items()
        if name == "euler_deg":
            C = _axes_from_euler(inner, f"{path}.euler_deg")
            return f"euler_deg {[float(x) for x in inner]}", C
        C = _axes_from_matrix(inner, f"{path}.matrix")
        return f"matrix {C.tolist()!r}", C
    if isinstance(value, (list, tuple)):
        C = _axes_from_matrix(value, path)
        return f"matrix {C.tolist()!r}", C
    raise ConfigError(
        f"axes must be a name, a 3x3 matrix or {{euler_deg: [...]}}, not {type(value).__name__}",
        path,
    )


def _signed_permutation(C: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(index, sign) with ``(C @ v)[i] == sign[i] * v[index[i]]``, when C is one."""
    if not np.all(np.isin(C, (-1.0, 0.0, 1.0))) or not np.all(np.abs(C).sum(axis=1) == 1):
        return None
    index = np.argmax(np.abs(C), axis=1)
    return index, C[np.arange(3), index]


# --------------------------------------------------------------------------------------------
# the map


class FrozenMap(dict):
    """A read-only, hashable, picklable dict (the ``columns`` and ``units`` of a map)."""

    def _readonly(self, *args: Any, **kwargs: Any) -> None:
        raise TypeError("a ColumnMap is immutable; build a new one with dataclasses.replace")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _readonly
    __ior__ = _readonly  # type: ignore[assignment]

    def __hash__(self) -> int:  # type: ignore[override]
        return hash(tuple(sorted(self.items())))

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (dict(self),))

    def __copy__(self) -> "FrozenMap":
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> "FrozenMap":
        return self


def _freeze(mapping: Mapping[str, Any] | None) -> FrozenMap:
    return FrozenMap(mapping or {})


@dataclass(frozen=True)
class ColumnMap:
    """How a CSV layout maps onto canonical fields (see the module docstring).

    Build it from config with :meth:`from_dict`; ``ColumnMap()`` is the canonical layout.

    Attributes
    ----------
    columns : mapping of str -> str or int
        Canonical field -> header name or 0-based column index.
    units : mapping of str -> str
        Unit group or field -> unit expression of the file.
    kind : {"rate", "increment"} or None
        IMU sample kind; None: decided by the columns present.
    axes : str
        Description of the sensor axes (``"FRD"``, ``"FLU"``, ``"matrix [...]"``).
    C_s_b : (3, 3) ndarray
        Sensor-to-body matrix, ``v_b = C_s_b @ v_s`` (read-only).
    delimiter : str
        ``","``, ``";"``, ``"|"``, ``"\\t"`` or ``"whitespace"`` (runs of spaces and tabs).
    comment : str or None
        Prefix of comment lines (after leading whitespace).
    header : bool
        The first non-comment line is a header row.
    skip_rows, skip_last_rows : int
        Data rows dropped at the start and at the end.
    time_scale, time_offset : float
        ``t = time_offset + time_scale * t_file`` [s], ``t_file`` already in seconds.
    time_tag : str or None
        An RTKLIB time-tag file (``time: {tag: FILE}``; relative to the log's folder): the
        map to GPS time fitted from the rows' receive times replaces scale and offset
        (:mod:`insproc.io.timetag`).
    key : str
        Config key path of this map, for messages (``"imu.format"``).
    """

    columns: Mapping[str, str | int] = field(default_factory=dict)
    units: Mapping[str, str] = field(default_factory=dict)
    kind: str | None = None
    axes: str = "FRD"
    C_s_b: np.ndarray = field(default_factory=lambda: np.eye(3), compare=False, repr=False)
    delimiter: str = ","
    comment: str | None = None
    header: bool = True
    skip_rows: int = 0
    skip_last_rows: int = 0
    time_scale: float = 1.0
    time_offset: float = 0.0
    time_tag: str | None = None
    key: str = field(default="imu.format", compare=False)

    def __hash__(self) -> int:
        return hash((self.columns, self.units, self.kind, self.axes, self.delimiter,
                     self.comment, self.header, self.skip_rows, self.skip_last_rows,
                     self.time_scale, self.time_offset, self.time_tag))

    # ---------------------------------------------------------------- construction

    def __post_init__(self) -> None:
        key = self.key
        set_ = object.__setattr__
        set_(self, "columns", _freeze(self.columns))
        set_(self, "units", _freeze(self.units))

        if not isinstance(self.header, (bool, np.bool_)):
            raise ConfigError(f"header must be true or false, not {self.header!r}",
                              f"{key}.header")
        seen: dict[Any, str] = {}
        for name, col in self.columns.items():
            path = f"{key}.columns.{name}"
            if name not in ALL_FIELDS:
                raise _unknown_key(name, ALL_FIELDS, f"{key}.columns")
            if isinstance(col, str):
                if not col.strip():
                    raise ConfigError("column name is empty", path)
                ident: Any = col.strip()
            elif _is_int(col):
                if col < 0:
                    raise ConfigError(f"column index {col} is negative", path,
                                      hint="column indices are 0-based")
                ident = int(col)
            else:
                raise ConfigError(
                    f"expected a header name or a 0-based column index, got {col!r}", path)
            if not self.header and not isinstance(ident, int):
                raise ConfigError(
                    f"column {col!r} is a name but {key}.header is false", path,
                    hint="give 0-based column indices when the file has no header row")
            if ident in seen:
                raise ConfigError(f"{seen[ident]} and {name} both read column {col!r}", path)
            seen[ident] = name
        if not self.header and not self.columns:
            raise ConfigError(f"{key}.header is false but no columns are given", f"{key}.columns",
                              hint="list the 0-based column index of every field")
        set_(self, "columns", FrozenMap(
            {k: (v.strip() if isinstance(v, str) else int(v)) for k, v in self.columns.items()}))

        for name, unit in self.units.items():
            path = f"{key}.units.{name}"
            group = name if name in SI_UNITS else FIELD_GROUP.get(name)
            if group is None:
                choices = tuple(SI_UNITS) + tuple(FIELD_GROUP)
                raise _unknown_key(name, choices, f"{key}.units")
            if not isinstance(unit, str):
                raise ConfigError(f"unit must be a string like {DEFAULT_UNITS[group]!r}, "
                                  f"not {unit!r}", path)
            check_unit(unit, SI_UNITS[group], path)

        if self.kind is not None and self.kind not in KINDS:
            near = _nearest(str(self.kind), KINDS)
            raise ConfigError(f"kind {self.kind!r} is not one of {', '.join(KINDS)}",
                              f"{key}.kind", hint=f"did you mean {near!r}?" if near else None)

        C = np.array(self.C_s_b, dtype=float)
        if C.shape != (3, 3) or not np.all(np.isfinite(C)):
            raise ConfigError("C_s_b must be a finite 3x3 matrix", f"{key}.axes")
        if (np.max(np.abs(C @ C.T - np.eye(3))) > AXES_TOLERANCE
                or abs(np.linalg.det(C) - 1.0) > AXES_TOLERANCE):
            raise ConfigError("C_s_b is not a rotation matrix", f"{key}.axes")
        C.flags.writeable = False
        set_(self, "C_s_b", C)

        if not isinstance(self.delimiter, str) or self.delimiter not in DELIMITERS:
            raise ConfigError(
                f"delimiter {self.delimiter!r} is not supported", f"{key}.delimiter",
                hint="use one of ',', ';', '|', tab, whitespace")
        set_(self, "delimiter", DELIMITERS[self.delimiter])

        if self.comment is not None:
            c = self.comment
            if (not isinstance(c, str) or not 1 <= len(c) <= 5 or any(ch.isspace() for ch in c)
                    or c[0] in "0123456789+-.\"" or c[0] == self.delimiter):
                raise ConfigError(f"comment prefix {c!r} is not usable", f"{key}.comment",
                                  hint="use a short prefix such as '#' or '%'")
        for name in ("skip_rows", "skip_last_rows"):
            value = getattr(self, name)
            if not _is_int(value) or value < 0:
                raise ConfigError(f"{name} must be a non-negative integer, not {value!r}",
                                  f"{key}.{name}")
        if not _is_number(self.time_scale) or not (0 < self.time_scale < math.inf):
            raise ConfigError(f"time scale must be a positive finite number, not "
                              f"{self.time_scale!r}", f"{key}.time.scale")
        if not _is_number(self.time_offset) or not math.isfinite(self.time_offset):
            raise ConfigError(f"time offset must be a finite number of seconds, not "
                              f"{self.time_offset!r}", f"{key}.time.offset")
        set_(self, "time_scale", float(self.time_scale))
        set_(self, "time_offset", float(self.time_offset))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None, key: str = "imu.format") -> "ColumnMap":
        """Validate a config mapping and build the map.

        Parameters
        ----------
        d : mapping or None
            The ``format`` section of an input (None or empty: the canonical layout).
        key : str
            Its config key path, used in messages (``"imu.format"``).

        Returns
        -------
        ColumnMap

        Raises
        ------
        ConfigError
            Unknown key (with the nearest valid one), wrong type, unknown or mismatched unit,
            improper axes, inconsistent header/columns.
        """
        try:
            return cls._from_dict(d, key)
        except (OverflowError, RecursionError):
            raise ConfigError("a value is too large or nested too deeply", key) from None

    @classmethod
    def _from_dict(cls, d: Mapping[str, Any] | None, key: str) -> "ColumnMap":
        if d is None:
            return cls(key=key)
        if not isinstance(d, Mapping):
            raise ConfigError(f"expected a mapping, got {type(d).__name__}", key)
        for name in d:
            if name not in TOP_KEYS:
                raise _unknown_key(name, TOP_KEYS, key)
        kwargs: dict[str, Any] = {"key": key}
        for name in ("columns", "units"):
            value = d.get(name)
            if value is None:
                continue
            if not isinstance(value, Mapping):
                raise ConfigError(f"expected a mapping, got {type(value).__name__}",
                                  f"{key}.{name}")
            kwargs[name] = dict(value)
        if d.get("kind") is not None:
            kwargs["kind"] = d["kind"]
        if "axes" in d:
            kwargs["axes"], kwargs["C_s_b"] = parse_axes(d["axes"], f"{key}.axes")
        if d.get("delimiter") is not None:
            kwargs["delimiter"] = d["delimiter"]
        if d.get("comment") is not None:
            kwargs["comment"] = d["comment"]
        for name in ("header", "skip_rows", "skip_last_rows"):
            if d.get(name) is not None:
                kwargs[name] = d[name]
        time = d.get("time")
        if time is not None:
            if not isinstance(time, Mapping):
                raise ConfigError(f"expected a mapping {{scale, offset}}, got {time!r}",
                                  f"{key}.time")
            for name in time:
                if name not in ("scale", "offset", "tag"):
                    raise _unknown_key(name, ("scale", "offset", "tag"), f"{key}.time")
            if time.get("tag") is not None:
                if not isinstance(time["tag"], str) or not time["tag"].strip():
                    raise ConfigError(f"expected the path of an RTKLIB .tag file, got "
                                      f"{time['tag']!r}", f"{key}.time.tag")
                if time.get("scale") is not None or time.get("offset") is not None:
                    raise ConfigError("the time tag is the whole time map: give tag alone, "
                                      "without scale or offset", f"{key}.time")
                kwargs["time_tag"] = time["tag"]
            if time.get("scale") is not None:
                kwargs["time_scale"] = parse_quantity(time["scale"], "1", "1",
                                                      f"{key}.time.scale")
            if time.get("offset") is not None:
                kwargs["time_offset"] = parse_quantity(time["offset"], "s", "s",
                                                       f"{key}.time.offset")
        return cls(**kwargs)

    # ---------------------------------------------------------------- lookup

    def column_for(self, name: str) -> str | int | None:
        """Header name or 0-based index of a canonical field (None: not locatable)."""
        if name in self.columns:
            return self.columns[name]
        return name if self.header else None

    def unit_for(self, name: str) -> str | None:
        """Unit expression of a field in the file (None for unitless num_sats/fix)."""
        group = FIELD_GROUP.get(name)
        if group is None:
            return None
        return self.units.get(name) or self.units.get(group) or DEFAULT_UNITS[group]

    def check_fields(self, allowed: tuple[str, ...], what: str) -> None:
        """ConfigError when ``columns`` or ``units`` name fields that ``what`` data lack."""
        for name in self.columns:
            if name not in allowed:
                raise ConfigError(
                    f"{name} is not a field of {what} data", f"{self.key}.columns.{name}",
                    hint=f"{what} fields are " + ", ".join(allowed))
        groups = {FIELD_GROUP[f] for f in allowed if f in FIELD_GROUP}
        for name in self.units:
            group = name if name in SI_UNITS else FIELD_GROUP.get(name)
            if (name in FIELD_GROUP and name not in allowed) or group not in groups:
                raise ConfigError(
                    f"{name} does not apply to {what} data", f"{self.key}.units.{name}",
                    hint=f"{what} unit groups are " + ", ".join(sorted(groups)))

    # ---------------------------------------------------------------- transformation

    def convert(self, raw: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Raw columns (file units) to SI, before any rotation.

        Parameters
        ----------
        raw : mapping of str -> (n,) array_like
            Canonical field -> values in the units of the file.

        Returns
        -------
        dict of str -> (n,) float64 ndarray
            Same keys, SI; ``time`` with the scale and offset applied [s].
        """
        out: dict[str, np.ndarray] = {}
        for name, values in raw.items():
            unit = self.unit_for(name)
            arr = np.asarray(values, dtype=np.float64)
            out[name] = arr.copy() if unit is None else to_si(arr, unit)
        if "time" in out and (self.time_scale != 1.0 or self.time_offset != 0.0):
            with np.errstate(over="ignore", invalid="ignore"):
                out["time"] = self.time_offset + self.time_scale * out["time"]
        return out

    def sensor_to_body(self, v_s: np.ndarray) -> np.ndarray:
        """Resolve sensor-frame vectors in the body frame: ``v_b = C_s_b v_s``.

        Parameters
        ----------
        v_s : (n, 3) array_like

        Returns
        -------
        v_b : (n, 3) ndarray
            Exact (sign flips and swaps only) when ``C_s_b`` is a signed permutation.
        """
        v_s = np.asarray(v_s, dtype=np.float64)
        perm = _signed_permutation(self.C_s_b)
        if perm is not None:
            index, sign = perm
            if np.array_equal(index, [0, 1, 2]) and np.all(sign == 1):
                return v_s.copy()
            return v_s[:, index] * sign
        with np.errstate(over="ignore", invalid="ignore"):
            return v_s @ self.C_s_b.T

    def _vector(self, si: Mapping[str, np.ndarray], group: str, axes: str = "xyz",
                prefix: str | None = None) -> np.ndarray | None:
        names = [f"{prefix or group + '_'}{a}" for a in axes]
        if not all(n in si for n in names):
            return None
        v = np.column_stack([si[n] for n in names])
        return self.sensor_to_body(v) if group in SENSOR_GROUPS else v

    def build_imu(self, si: Mapping[str, np.ndarray], source: str | None = None) -> ImuData:
        """ImuData from SI columns (output of :meth:`convert`), rotated into b."""
        rate = all(f in si for f in IMU_RATE_FIELDS)
        incr = all(f in si for f in IMU_INCREMENT_FIELDS)
        kind = self.kind or ("rate" if rate and not incr else "increment" if incr and not rate
                             else None)
        if kind is None or (kind == "rate" and not rate) or (kind == "increment" and not incr):
            raise DataError("need either gyro_*/accel_* (rates) or dtheta_*/dvel_* (increments)",
                            source)
        g, a = ("gyro", "accel") if kind == "rate" else ("dtheta", "dvel")
        time = si["time"] if self.time_tag is None else self.tag_time_map(si["time"], source).apply(si["time"])
        return ImuData(
            time=time, gyro=self._vector(si, g), accel=self._vector(si, a), kind=kind,
            temp=si.get("temp"), source=source,
        )

    def tag_time_map(self, t_file: np.ndarray, source: str | None):
        """The :class:`~insproc.io.timetag.TimeMap` of the log ``source`` from
        :attr:`time_tag` (its data rows: the lines whose first cell is a number, less
        ``skip_rows`` and ``skip_last_rows``)."""
        import os

        from insproc.io.timetag import numeric_rows, time_map

        if source is None or source == "-" or not os.path.isfile(source):
            raise DataError("a time tag needs the log as a file (not standard input)", source)
        tag_path = self.time_tag
        if not os.path.isabs(tag_path):
            tag_path = os.path.join(os.path.dirname(os.path.abspath(source)), tag_path)
        is_row = numeric_rows(self.delimiter, self.comment)
        return time_map(source, tag_path, t_file, is_row, self.skip_rows, self.skip_last_rows)

    def build_gnss(self, si: Mapping[str, np.ndarray], source: str | None = None) -> GnssData:
        """GnssData from SI columns (output of :meth:`convert`)."""
        return GnssData(
            time=si["time"], L_a=si["lat"], lambda_a=si["lon"], h_a=si["height"],
            sigma_r_n=self._vector(si, "sigma", "ned", "sigma_"),
            v_ea_n=self._vector(si, "velocity", "ned", "vel_"),
            sigma_v_n=self._vector(si, "sigma_vel", "ned", "sigma_v"),
            num_sats=si.get("num_sats"), fix=si.get("fix"), source=source,
        )

    def build_mag(self, si: Mapping[str, np.ndarray], source: str | None = None) -> MagData:
        """MagData from SI columns (output of :meth:`convert`), rotated into b."""
        return MagData(time=si["time"], m_b=self._vector(si, "mag"), source=source)

    def build_odometry(self, si: Mapping[str, np.ndarray],
                       source: str | None = None) -> OdometryData:
        """OdometryData from SI columns (output of :meth:`convert`), rotated into the vehicle
        frame: ``v_b = C_s_b v_s``, the rate alike, the sigmas as the square roots of the
        diagonal of ``C_s_b diag(sigma_s^2) C_s_b^T`` (exact for axes that swap and flip).
        Absent components (``vel_y``, ``vel_z``, a sigma) are NaN (a general rotation, not a
        swap-and-flip, then makes every component NaN); a rate or sigma group with no column
        at all is None."""
        n = si["time"].size

        def group(prefix: str) -> np.ndarray | None:
            if not any(f"{prefix}{a}" in si for a in "xyz"):
                return None
            return np.column_stack([si.get(f"{prefix}{a}", np.full(n, np.nan)) for a in "xyz"])

        v_s = group("vel_")
        v_b = self.sensor_to_body(v_s if v_s is not None else np.full((n, 3), np.nan))
        rate = group("rate_")
        sigma = group("sigma_vel_")
        return OdometryData(
            time=si["time"], v_b=v_b,
            sigma_v_b=None if sigma is None else self.odometry_sigma_to_body(sigma),
            omega_b=None if rate is None else self.sensor_to_body(rate), source=source)

    def odometry_sigma_to_body(self, sigma_s: np.ndarray) -> np.ndarray:
        """1-sigma per axis resolved in the body: ``sqrt(diag(C_s_b diag(s^2) C_s_b^T))``."""
        sigma_s = np.asarray(sigma_s, dtype=np.float64)
        perm = _signed_permutation(self.C_s_b)
        if perm is not None:
            return sigma_s[:, perm[0]].copy()
        with np.errstate(over="ignore", invalid="ignore"):
            return np.sqrt(sigma_s**2 @ (self.C_s_b**2).T)

    def to_imu(self, raw: Mapping[str, np.ndarray], source: str | None = None) -> ImuData:
        """ImuData (SI, FRD) from raw columns in file units and sensor axes."""
        return self.build_imu(self.convert(raw), source)

    def to_gnss(self, raw: Mapping[str, np.ndarray], source: str | None = None) -> GnssData:
        """GnssData (SI) from raw columns in file units."""
        return self.build_gnss(self.convert(raw), source)

    def to_mag(self, raw: Mapping[str, np.ndarray], source: str | None = None) -> MagData:
        """MagData (SI, FRD) from raw columns in file units and sensor axes."""
        return self.build_mag(self.convert(raw), source)
