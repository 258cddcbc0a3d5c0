"""The Earth's main magnetic field from the World Magnetic Model (WMM), in SI.

The WMM is the standard model of the geomagnetic main field for navigation and heading
reference systems (NOAA NCEI / BGS for the NGA and the DGC): a degree-12 spherical-harmonic
expansion of the field with a linear secular variation, published every five years
(WMM2025: epoch 2025.0, valid 2025.0 to 2030.0).  Magnetic heading (Groves 2015 eqs. 62-63)
needs its declination; the inclination and the intensity let the alignment reject local
anomalies (a magnetometer near iron measures another magnitude and dip than the model's).

The coefficients and the synthesis come from the ``pygeomag`` package (a pure-Python port of
NOAA's reference C code, tested by its authors against every official WMM test table; it
ships the WMM2010, 2015v2, 2020 and 2025 coefficients, so nothing is downloaded at run time).
This module is the only one in insproc that imports it; everything else calls the functions
below, which take and return SI units:

- position: geodetic latitude ``L_b`` and longitude ``lambda_b`` [rad], height above the
  WGS84 ellipsoid ``h_b`` [m] (the WMM is evaluated at ellipsoidal heights);
- date: a decimal year (``2025.5``; :func:`decimal_year` converts dates, UNIX and GPS times);
- field: tesla, resolved in NED (north X, east Y, down Z of the WMM report); angles in rad,
  declination east of true north positive, inclination (dip) downwards positive.

The model is chosen by the date: the WMM epoch whose five-year life span contains it.  Dates
outside every life span (before 2010.0, from 2030.0 on) are still computed with the nearest
model, extrapolating its secular variation, and the result says so
(:attr:`GeomagneticField.within_validity` is False and :attr:`GeomagneticField.warning`
explains); the error then grows by tens of nT per year.  The WMM does not model crustal or
local (vehicle, building) fields, nor the ionospheric and magnetospheric variations; its error
model gives a declination error of ``sqrt(0.26^2 + (5417 / H)^2)`` deg (WMM2025, H in nT),
about 0.3-0.5 deg at mid latitudes, and it degrades near the magnetic poles (caution zone
H < 6000 nT, blackout zone H < 2000 nT).
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

__all__ = [
    "GeomagneticField",
    "MODELS",
    "geomagnetic_field",
    "field_ned",
    "declination",
    "inclination",
    "intensity",
    "decimal_year",
    "decimal_year_from_unix",
    "decimal_year_from_gps",
]

#: Coefficient files shipped by pygeomag, by epoch (each valid for five years from it).
MODELS: tuple[tuple[float, str], ...] = (
    (2010.0, "wmm/WMM_2010.COF"),
    (2015.0, "wmm/WMM_2015v2.COF"),
    (2020.0, "wmm/WMM_2020.COF"),
    (2025.0, "wmm/WMM_2025.COF"),
)
#: Life span of one WMM [years].
LIFE_SPAN_YEARS = 5.0
#: Heights the WMM is specified for [m] (-1 km to 850 km above the ellipsoid).
MIN_HEIGHT_M, MAX_HEIGHT_M = -1.0e3, 850.0e3
#: Horizontal intensity below which the WMM declares a caution / blackout zone [T].
CAUTION_ZONE_T, BLACKOUT_ZONE_T = 6000e-9, 2000e-9

_NT = 1e-9
_GPS_EPOCH = _dt.datetime(1980, 1, 6, tzinfo=_dt.timezone.utc)
#: GPS - UTC since 2017-01-01 [s].
GPS_UTC_LEAP_SECONDS = 18


@dataclass(frozen=True)
class GeomagneticField:
    """The WMM main field at one place and date (SI).

    Attributes
    ----------
    field_ned_T : (3,) ndarray
        Flux density north, east, down [T] (the WMM's X, Y, Z).
    declination : float
        Angle from true north to the horizontal field, east positive [rad].
    inclination : float
        Dip of the field below the horizontal, down positive [rad].
    intensity : float
        Total intensity F [T].
    horizontal_intensity : float
        Horizontal intensity H [T].
    model : str
        Model name, e.g. ``"WMM-2025"``.
    valid_from, valid_to : float
        Life span of the model [decimal years]; valid for ``valid_from <= t < valid_to``.
    decimal_year : float
        The date evaluated [decimal years].
    within_validity : bool
        False when the date is outside the model's life span (extrapolated) or the height
        outside -1 km .. 850 km.
    warning : str or None
        Why the value is less trustworthy: outside the life span or the heights, or in the
        caution / blackout zone around a magnetic pole.  None otherwise.
    declination_sigma, inclination_sigma : float or None
        1-sigma of the WMM error model [rad] (for the models from 2015 on, inside their life
        span); None where no error model applies.
    intensity_sigma : float or None
        1-sigma of F from the WMM error model [T].
    """

    field_ned_T: np.ndarray
    declination: float
    inclination: float
    intensity: float
    horizontal_intensity: float
    model: str
    valid_from: float
    valid_to: float
    decimal_year: float
    within_validity: bool
    warning: str | None = None
    declination_sigma: float | None = None
    inclination_sigma: float | None = None
    intensity_sigma: float | None = None

    def describe(self) -> str:
        """One line for notes: model, date and the three angles/intensity in display units."""
        return (f"{self.model} at {self.decimal_year:.3f}: declination "
                f"{math.degrees(self.declination):.2f} deg, inclination "
                f"{math.degrees(self.inclination):.2f} deg, intensity {self.intensity * 1e6:.2f} uT")


@lru_cache(maxsize=None)
def _model(path: str):
    """A loaded pygeomag model (coefficients are read once per file and never change)."""
    from pygeomag import GeoMag

    gm = GeoMag(coefficients_file=path)
    gm.life_span  # noqa: B018 - loads the coefficients now, not on first use
    return gm


def _select(t: float) -> tuple[float, str]:
    chosen = MODELS[0]
    for epoch, path in MODELS:
        if t >= epoch:
            chosen = (epoch, path)
    return chosen


def geomagnetic_field(L_b: float, lambda_b: float, h_b: float, decimal_year: float) -> GeomagneticField:
    """The WMM main field at a geodetic position and date.

    Parameters
    ----------
    L_b, lambda_b : float
        Geodetic latitude and longitude [rad].
    h_b : float
        Height above the WGS84 ellipsoid [m].
    decimal_year : float
        Date as a decimal year (see :func:`decimal_year`).

    Returns
    -------
    GeomagneticField

    Raises
    ------
    ValueError
        A non-finite argument, or a latitude outside [-pi/2, pi/2].
    """
    L_b, lambda_b, h_b, t = (float(x) for x in (L_b, lambda_b, h_b, decimal_year))
    if not all(math.isfinite(x) for x in (L_b, lambda_b, h_b, t)):
        raise ValueError("position and date must be finite numbers")
    if abs(L_b) > math.pi / 2 + 1e-12:
        raise ValueError(f"latitude {math.degrees(L_b):g} deg is outside [-90, 90]")
    lat_deg = max(-90.0, min(90.0, math.degrees(L_b)))
    lon_deg = (math.degrees(lambda_b) + 180.0) % 360.0 - 180.0
    epoch, path = _select(t)
    gm = _model(path)
    valid_from, valid_to = gm.life_span
    res = gm.calculate(glat=lat_deg, glon=lon_deg, alt=h_b / 1000.0, time=t,  # km for pygeomag
                       allow_date_outside_lifespan=True, raise_in_warning_zone=False)
    m_n = np.array([res.x, res.y, res.z], dtype=float) * _NT          # nT -> T, NED
    H = float(math.hypot(m_n[0], m_n[1]))
    warnings: list[str] = []
    in_span = valid_from <= t < valid_to
    if not in_span:
        warnings.append(f"{t:.2f} is outside the life span of {gm.model} ({valid_from:.1f} to "
                        f"{valid_to:.1f}): the field is extrapolated and its error grows with the "
                        "distance in time")
    in_heights = MIN_HEIGHT_M <= h_b <= MAX_HEIGHT_M
    if not in_heights:
        warnings.append(f"height {h_b / 1000.0:g} km is outside the WMM's -1 km to 850 km")
    if H < BLACKOUT_ZONE_T:
        warnings.append(f"horizontal intensity {H * 1e9:.0f} nT is in the WMM blackout zone "
                        "(H < 2000 nT): the declination is unreliable")
    elif H < CAUTION_ZONE_T:
        warnings.append(f"horizontal intensity {H * 1e9:.0f} nT is in the WMM caution zone "
                        "(H < 6000 nT): the declination is degraded")
    sig_d = sig_i = sig_f = None
    if in_span:
        try:
            unc = res.calculate_uncertainty()
        except ValueError:       # no published error model for this epoch (WMM2010)
            unc = None
        if unc is not None:
            sig_d, sig_i, sig_f = math.radians(unc.d), math.radians(unc.i), unc.f * _NT
    return GeomagneticField(
        field_ned_T=m_n,
        declination=float(math.atan2(m_n[1], m_n[0])),
        inclination=float(math.atan2(m_n[2], H)),
        intensity=float(np.linalg.norm(m_n)),
        horizontal_intensity=H,
        model=str(gm.model),
        valid_from=float(valid_from),
        valid_to=float(valid_to),
        decimal_year=t,
        within_validity=in_span and in_heights,
        warning="; ".join(warnings) or None,
        declination_sigma=sig_d,
        inclination_sigma=sig_i,
        intensity_sigma=sig_f,
    )


def field_ned(L_b: float, lambda_b: float, h_b: float, decimal_year: float) -> np.ndarray:
    """WMM flux density north, east, down [T], shape (3,) (see :func:`geomagnetic_field`)."""
    return geomagnetic_field(L_b, lambda_b, h_b, decimal_year).field_ned_T.copy()


def declination(L_b: float, lambda_b: float, h_b: float, decimal_year: float) -> float:
    """WMM declination, east of true north positive [rad]."""
    return geomagnetic_field(L_b, lambda_b, h_b, decimal_year).declination


def inclination(L_b: float, lambda_b: float, h_b: float, decimal_year: float) -> float:
    """WMM inclination (dip), down positive [rad]."""
    return geomagnetic_field(L_b, lambda_b, h_b, decimal_year).inclination


def intensity(L_b: float, lambda_b: float, h_b: float, decimal_year: float) -> float:
    """WMM total intensity [T]."""
    return geomagnetic_field(L_b, lambda_b, h_b, decimal_year).intensity


def decimal_year(value: _dt.date | _dt.datetime | float | int | str) -> float:
    """A date as a decimal year, the WMM's time argument.

    ``year + (day of year - 1 + fraction of the day) / days in the year`` (NOAA's
    definition): 2025-01-01T00:00 is 2025.0, 2024-07-02 is 2024.5 (leap year).

    Parameters
    ----------
    value : datetime.date, datetime.datetime, str or float
        A date (midnight UTC), a datetime (naive = UTC; aware ones are converted to UTC), an
        ISO 8601 string (``"2025-06-01"``, ``"2025-06-01T12:00:00Z"``), or a number that is
        already a decimal year (returned as float).

    Raises
    ------
    ValueError
        An unparsable string, or a number that is not a plausible year (1900 to 2100).
    """
    if isinstance(value, bool):
        raise ValueError(f"not a date: {value!r}")
    if isinstance(value, (int, float, np.floating, np.integer)):
        t = float(value)
        if not (math.isfinite(t) and 1900.0 <= t <= 2100.0):
            raise ValueError(f"{value!r} is not a decimal year between 1900 and 2100")
        return t
    if isinstance(value, str):
        text = value.strip()
        try:
            value = _dt.datetime.fromisoformat(text.replace("Z", "+00:00")) if "T" in text or " " in text \
                else _dt.date.fromisoformat(text)
        except ValueError:
            raise ValueError(f"{text!r} is not an ISO date (YYYY-MM-DD) or date-time") from None
    if isinstance(value, _dt.datetime):
        if value.tzinfo is not None:
            value = value.astimezone(_dt.timezone.utc).replace(tzinfo=None)
        start = _dt.datetime(value.year, 1, 1)
        days = (_dt.datetime(value.year + 1, 1, 1) - start).days
        return value.year + (value - start).total_seconds() / (days * 86400.0)
    if isinstance(value, _dt.date):
        start_d = _dt.date(value.year, 1, 1)
        days = (_dt.date(value.year + 1, 1, 1) - start_d).days
        return value.year + (value - start_d).days / days
    raise ValueError(f"not a date: {value!r}")


def decimal_year_from_unix(t_unix: float) -> float:
    """Decimal year of a UNIX time [s since 1970-01-01T00:00 UTC, no leap seconds]."""
    when = _dt.datetime.fromtimestamp(float(t_unix), tz=_dt.timezone.utc)
    return decimal_year(when)


def decimal_year_from_gps(gps_week: int, seconds_of_week: float,
                          leap_seconds: int = GPS_UTC_LEAP_SECONDS) -> float:
    """Decimal year of a GPS time (full week number since 1980-01-06 and seconds of week).

    ``leap_seconds`` is GPS - UTC (18 s since 2017); it shifts the result by less than 1e-6
    year, far below what the WMM resolves, and is there for exactness only.
    """
    when = _GPS_EPOCH + _dt.timedelta(weeks=int(gps_week), seconds=float(seconds_of_week) - leap_seconds)
    return decimal_year(when)
