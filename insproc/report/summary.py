"""Summaries of finished results for a report: inputs, GNSS, filter measurements, biases, events.

Each function takes data already in memory (containers of :mod:`insproc.timeseries` or the
columnar dicts that ``insproc run`` writes as states.csv and innovations.csv) and returns a
JSON-ready dict, with the unit in every key.
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping

import numpy as np

from insproc.errors import DataError
from insproc.report.metrics import finite_or_none
from insproc.units import from_si

__all__ = [
    "FIX_LABELS",
    "SEVERITIES",
    "BIAS_GROUPS",
    "GAP_FACTOR",
    "series_summary",
    "trajectory_summary",
    "gnss_summary",
    "innovation_summary",
    "states_columns",
    "bias_summary",
    "normalise_events",
]

#: GNSS fix quality codes of the data contract.
FIX_LABELS = {0: "no fix", 1: "single", 2: "DGNSS", 4: "RTK fixed", 5: "RTK float"}
#: Integrity event severities, mildest first.
SEVERITIES = ("info", "warning", "error")
#: (states column prefix, SI unit, display unit) of the estimated sensor biases.
BIAS_GROUPS = (("accel_bias", "m/s^2", "mg"), ("gyro_bias", "rad/s", "deg/h"))
#: An interval longer than this many median intervals is a gap.
GAP_FACTOR = 2.0
_MAX_GAPS_LISTED = 20
_MISSING = object()


def series_summary(time: np.ndarray, gap_factor: float = GAP_FACTOR) -> dict:
    """Epochs, span, median rate and the gaps (intervals above ``gap_factor`` median ones)."""
    t = np.asarray(time, dtype=float)
    n = int(t.size)
    out: dict[str, Any] = {"epochs": n, "start_s": finite_or_none(t[0]) if n else None,
                           "end_s": finite_or_none(t[-1]) if n else None,
                           "duration_s": float(t[-1] - t[0]) if n else 0.0}
    if n < 2:
        out.update(rate_hz=None, gaps=0, longest_gap_s=None, gap_list=[])
        return out
    dt = np.diff(t)
    med = float(np.median(dt))
    big = np.flatnonzero(dt > gap_factor * med)
    out.update(
        rate_hz=1.0 / med,
        gaps=int(big.size),
        longest_gap_s=float(dt[big].max()) if big.size else None,
        gap_list=[{"start_s": float(t[i]), "end_s": float(t[i + 1]), "duration_s": float(dt[i])}
                  for i in big[np.argsort(-dt[big])][:_MAX_GAPS_LISTED]],
    )
    out["gap_list"].sort(key=lambda g: g["start_s"])
    return out


def trajectory_summary(trajectory) -> dict:
    """A trajectory's epochs, rate, gaps and which 1-sigma columns it carries; for a
    positions-only reference (GnssData) ``kind`` is ``"positions"`` and only the position
    sigmas can be there."""
    out = series_summary(trajectory.time)
    out["source"] = trajectory.source
    # (the class first: a reference in pieces would assemble its attitude to answer)
    positions_only = not (hasattr(type(trajectory), "C_b_n") or hasattr(trajectory, "C_b_n"))
    if positions_only:
        out["kind"] = "positions"
    out["sigmas"] = {"position": trajectory.sigma_r_n is not None,
                     "velocity": not positions_only and trajectory.sigma_v_n is not None,
                     "attitude": getattr(trajectory, "sigma_euler", None) is not None}
    return out


def gnss_summary(gnss, outages: Iterable[tuple[float, float]] = ()) -> dict:
    """GNSS availability and fix quality.

    Availability is the number of epochs over the number a gap-free log of the median rate
    would have over the same span.
    """
    out = series_summary(gnss.time)
    out["source"] = gnss.source
    n = len(gnss)
    if n >= 2 and out["rate_hz"]:
        expected = out["duration_s"] * out["rate_hz"] + 1.0
        out["availability"] = min(1.0, n / expected)
    else:
        out["availability"] = None
    fix_counts: dict[str, int] = {}
    if gnss.fix is None:
        fix_counts["not given"] = n
    else:
        f = gnss.fix
        for code in np.unique(f[np.isfinite(f)]):
            label = FIX_LABELS.get(int(code), f"fix {int(code)}") if code == int(code) else f"fix {code}"
            fix_counts[label] = int(np.sum(f == code))
        missing = int(np.sum(~np.isfinite(f)))
        if missing:
            fix_counts["not given"] = missing
    out["fix"] = fix_counts
    if gnss.num_sats is not None and np.any(np.isfinite(gnss.num_sats)):
        s = gnss.num_sats[np.isfinite(gnss.num_sats)]
        out["num_sats"] = {"min": float(s.min()), "median": float(np.median(s)), "max": float(s.max())}
    out["epochs_in_outages"] = [int(np.sum((gnss.time >= a) & (gnss.time <= b))) for a, b in outages]
    return out


def _check_columns(table: Mapping[str, Any], names: Iterable[str], what: str) -> None:
    missing = [n for n in names if n not in table]
    if missing:
        raise DataError(f"{what} lacks the column(s) {', '.join(missing)}",
                        hint="columns are " + ", ".join(table))


def innovation_summary(innovations: Mapping[str, Any]) -> dict:
    """Per measurement type: epochs, accepted and rejected, and the normalised innovations.

    The normalised innovation of a component (innovation over its predicted sigma) of a
    consistent filter is N(0, 1): the mean of its square over N accepted components is
    expected to be 1, inside the chi-square(N)/N band, and 0.27 % of them beyond 3.
    """
    from insproc.stats import chi2_ppf

    _check_columns(innovations, ("time", "type", "component", "normalised", "accepted"), "innovations")
    time = np.asarray(innovations["time"], dtype=float)
    kind = np.asarray(innovations["type"]).astype(str)
    comp = np.asarray(innovations["component"]).astype(str)
    nu = np.asarray(innovations["normalised"], dtype=float)
    acc = np.asarray(innovations["accepted"]).astype(bool)
    out: dict[str, Any] = {}
    for name in dict.fromkeys(kind.tolist()):
        m = kind == name
        t, a, v = time[m], acc[m], nu[m]
        epochs, first = np.unique(t, return_index=True)
        accepted_epochs = int(np.sum(a[first]))
        ok = a & np.isfinite(v)
        n_ok = int(ok.sum())
        entry: dict[str, Any] = {
            "components": list(dict.fromkeys(comp[m].tolist())),
            "rows": int(m.sum()),
            "epochs": int(epochs.size),
            "accepted_epochs": accepted_epochs,
            "rejected_epochs": int(epochs.size - accepted_epochs),
        }
        if n_ok:
            lo, hi = (float(x) / n_ok for x in chi2_ppf([0.025, 0.975], n_ok))
            entry.update(mean_square_normalised=float(np.mean(v[ok] ** 2)), expected_mean_square=1.0,
                         band_95=[lo, hi], fraction_beyond_3=float(np.mean(np.abs(v[ok]) > 3.0)),
                         expected_fraction_beyond_3=1.0 - math.erf(3.0 / math.sqrt(2.0)),
                         max_abs_normalised=float(np.abs(v[ok]).max()))
        else:
            entry.update(mean_square_normalised=None, expected_mean_square=1.0, band_95=None,
                         fraction_beyond_3=None, expected_fraction_beyond_3=None,
                         max_abs_normalised=None)
        out[name] = entry
    return out


def states_columns(states: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """Bias columns in the states.csv layout, from that layout or from the filter-epoch dict
    of ``insproc run`` (``time``, ``b_a``, ``b_g``, ``sigma_b_a``, ``sigma_b_g``; (n, 3) each)."""
    if "b_a" in states and "accel_bias_x" not in states:
        cols = {"time": np.asarray(states["time"], dtype=float)}
        for prefix, key in (("accel_bias", "b_a"), ("gyro_bias", "b_g")):
            for i, a in enumerate("xyz"):
                cols[f"{prefix}_{a}"] = np.asarray(states[key], dtype=float)[:, i]
                if f"sigma_{key}" in states:
                    cols[f"sigma_{prefix}_{a}"] = np.asarray(states[f"sigma_{key}"], dtype=float)[:, i]
        return cols
    _check_columns(states, ("time",), "states")
    return {k: np.asarray(v, dtype=float) for k, v in states.items()
            if np.asarray(v).dtype.kind in "fiub"}


def bias_summary(states: Mapping[str, Any]) -> dict:
    """Initial and final estimated biases with their final 1-sigma, SI and display units."""
    cols = states_columns(states)
    out: dict[str, Any] = {"epochs": int(cols["time"].size)}
    for prefix, si_unit, shown in BIAS_GROUPS:
        group = {}
        for a in "xyz":
            name = f"{prefix}_{a}"
            if name not in cols or cols[name].size == 0:
                continue
            v = cols[name]
            s = cols.get(f"sigma_{name}")
            entry = {"initial": finite_or_none(v[0]), "final": finite_or_none(v[-1]),
                     "final_sigma": None if s is None else finite_or_none(s[-1])}
            key_si = si_unit.replace("/", "_per_").replace("^2", "2")
            key_shown = shown.replace("/", "_per_")
            group[a] = {f"{k}_{key_si}": val for k, val in entry.items()}
            group[a].update({f"{k}_{key_shown}": (None if val is None else float(from_si(val, shown)))
                             for k, val in entry.items()})
        if group:
            out[prefix] = group
    return out


def normalise_events(events: Iterable[Any]) -> list[dict]:
    """Integrity events as a list of ``{sensor, type, t_start, t_end, severity, channel,
    detail}``, in time order.

    Each event is a mapping or an object with those attributes (such as
    :class:`insproc.integrity.events.IntegrityEvent`).  ``t_end`` may be missing or None (an
    instant event); ``t_start`` None means the time is unknown (such events are listed, not
    drawn); ``severity`` is one of :data:`SEVERITIES` (default "warning").
    """
    out = []
    for k, e in enumerate(events):
        def get(name: str, default: Any = None) -> Any:
            if isinstance(e, Mapping):
                return e.get(name, default)
            return getattr(e, name, default)

        sensor, kind, t0 = get("sensor"), get("type"), get("t_start", _MISSING)
        if sensor is None or kind is None or t0 is _MISSING:
            raise DataError(f"integrity event {k}: needs sensor, type and t_start")
        try:
            t0 = None if t0 is None else float(t0)
            t1 = get("t_end")
            t1 = t0 if t1 is None else float(t1)
        except (TypeError, ValueError):
            raise DataError(f"integrity event {k}: t_start and t_end must be numbers (s)") from None
        severity = str(get("severity") or "warning")
        if severity not in SEVERITIES:
            raise DataError(f"integrity event {k}: severity {severity!r} is not one of "
                            f"{', '.join(SEVERITIES)}")
        if t0 is not None and (not (math.isfinite(t0) and math.isfinite(t1)) or t1 < t0):
            raise DataError(f"integrity event {k}: t_start {t0} and t_end {t1} are not a time span")
        out.append({"sensor": str(sensor), "type": str(kind), "t_start": t0, "t_end": t1,
                    "severity": severity, "channel": str(get("channel") or ""),
                    "detail": str(get("detail") or "")})
    out.sort(key=lambda e: (-math.inf if e["t_start"] is None else e["t_start"], e["sensor"]))
    return out
