"""Figures of a report: builders ``f(fig, data, ...) -> fig`` (Agg, never shown).

Each function draws on a :class:`matplotlib.figure.Figure` it is given, from finished results
only.  Lines are decimated to at most :data:`MAX_POINTS` points: the track by a stride (it is
smooth), time series by keeping the minimum and the maximum of each bucket (so that a spike
of one epoch in an hour at 200 Hz is still drawn).  Colours are the Okabe-Ito palette; every
axis carries its unit and every figure a title that says what it shows.  Times are plotted
from the first epoch of the trajectory (``t0``).

:func:`render_png` turns a figure into PNG bytes without touching matplotlib's global state.
"""

from __future__ import annotations

import io
from typing import Any, Mapping, Sequence

import numpy as np

from insproc import earth
from insproc.report.summary import (
    BIAS_GROUPS, FIX_LABELS, SEVERITIES, normalise_events, states_columns,
)
from insproc.units import from_si

#: Most points drawn per line (longer series are decimated, keeping their extremes).
MAX_POINTS = 5000
#: Colour-blind-safe palette (Okabe-Ito).
COLORS = ("#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9")

__all__ = [
    "MAX_POINTS",
    "COLORS",
    "decimate_index",
    "render_png",
    "track_map_figure",
    "navigation_figure",
    "track_extent",
    "error_figure",
    "horizontal_error_figure",
    "protection_level_figure",
    "bias_figure",
    "innovations_figure",
    "nis_windows_figure",
    "events_figure",
]

_RAD2DEG = 180.0 / np.pi
#: colour of each GNSS fix quality (Okabe-Ito), and of codes not in the contract
FIX_COLORS = {4: "#009E73", 5: "#56B4E9", 2: "#0072B2", 1: "#E69F00", 0: "#D55E00"}
_OTHER_FIX = "#999999"
_OUTAGE_TRACK = "#CC79A7"
_OUTAGE_SHADE = "#000000"
SEVERITY_COLORS = {"info": "#56B4E9", "warning": "#E69F00", "error": "#D55E00"}
_AXES_NED = ("north", "east", "down")
_AXES_EULER = ("roll", "pitch", "yaw")


def _stride(n: int, max_points: int = MAX_POINTS) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / max_points))))


def decimate_index(y: np.ndarray, max_points: int = MAX_POINTS) -> np.ndarray:
    """Indices that keep the shape of a long series: the first and last sample and the minimum
    and maximum of each of ``max_points // 2`` buckets (NaN ignored).

    Parameters
    ----------
    y : (n,) array_like
    max_points : int
        Upper bound on the number of indices (plus at most four).

    Returns
    -------
    (k,) int ndarray, sorted, k <= max_points + 4
    """
    y = np.asarray(y, dtype=float)
    n = y.shape[0]
    if n <= max_points:
        return np.arange(n)
    size = int(np.ceil(n / max(1, max_points // 2)))
    rows = n // size
    head = y[: rows * size].reshape(rows, size)
    nan = np.isnan(head)
    start = np.arange(rows) * size
    i_min = np.argmin(np.where(nan, np.inf, head), axis=1) + start
    i_max = np.argmax(np.where(nan, -np.inf, head), axis=1) + start
    parts = [i_min, i_max, np.array([0, n - 1])]
    if rows * size < n:
        tail = y[rows * size:]
        if np.any(np.isfinite(tail)):
            parts.append(np.array([np.nanargmin(tail), np.nanargmax(tail)]) + rows * size)
    return np.unique(np.concatenate(parts))


def _layout(fig) -> None:
    """Fixed margins for the report's figures.  (tight_layout draws the whole figure once
    more to measure it: that doubled the time of a report.)"""
    fig.subplots_adjust(left=0.1, right=0.97, bottom=0.08, top=0.9, hspace=0.45, wspace=0.28)


def render_png(fig, dpi: int | None = None) -> bytes:
    """PNG bytes of a figure, drawn by the Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def _time_label(t0: float) -> str:
    return f"time since {t0:.3f} s [s]"


def _shade_outages(ax, outages: Sequence[tuple[float, float]], t0: float, label: bool = True) -> None:
    for k, (a, b) in enumerate(outages):
        ax.axvspan(a - t0, b - t0, color=_OUTAGE_SHADE, alpha=0.12, lw=0,
                   label="GNSS outage" if (label and k == 0) else None)


def _break_wraps(y: np.ndarray, period: float = 360.0) -> np.ndarray:
    """Insert NaN where an angle series wraps, so the line is not drawn across the plot."""
    y = np.asarray(y, dtype=float).copy()
    if y.size > 1:
        jump = np.flatnonzero(np.abs(np.diff(y)) > period / 2)
        y[jump + 1] = np.nan
    return y


def _with_gap_breaks(t: np.ndarray, *arrays: np.ndarray | None):
    """``t`` and the arrays with a NaN row inserted in every interval wider than
    :data:`insproc.report.metrics.GAP_FACTOR` median intervals, so that a plotted line does not
    bridge a gap of the compared epochs (a reference gap)."""
    from insproc.report.metrics import GAP_FACTOR

    if t.size < 3:
        return (t, *arrays)
    dt = np.diff(t)
    gaps = np.flatnonzero(dt > GAP_FACTOR * float(np.median(dt)))
    if gaps.size == 0:
        return (t, *arrays)
    out_t = np.insert(t, gaps + 1, 0.5 * (t[gaps] + t[gaps + 1]))
    out = [None if a is None else np.insert(np.asarray(a, dtype=float), gaps + 1, np.nan, axis=0)
           for a in arrays]
    return (out_t, *out)


def _plot_decimated(ax, t: np.ndarray, y: np.ndarray, **kwargs):
    i = decimate_index(y)
    if i.size < y.shape[0]:
        breaks = np.flatnonzero(np.isnan(y))
        if 0 < breaks.size <= MAX_POINTS // 10:   # keep the line breaks (angle wraps)
            i = np.union1d(i, breaks)
    return ax.plot(t[i], y[i], **kwargs)


# ============================================================================================
# track and navigation solution


def track_map_figure(fig, trajectory, gnss=None, outages: Sequence[tuple[float, float]] = (),
                     reference=None):
    """Local east/north track [m] from the trajectory's first epoch: the solution, the
    reference (if given), GNSS antenna fixes coloured by fix quality, outage spans of the
    solution highlighted, start and end marked."""
    ax = fig.add_subplot(1, 1, 1)
    L0, lam0, h0 = trajectory.L_b[0], trajectory.lambda_b[0], trajectory.h_b[0]
    s = _stride(len(trajectory))
    ned = earth.llh_to_ned_offset(trajectory.L_b[s], trajectory.lambda_b[s], trajectory.h_b[s],
                                  L0, lam0, h0)
    t = trajectory.time[s]
    if reference is not None and len(reference):
        r = _stride(len(reference))
        if hasattr(reference, "L_b"):
            rn = earth.llh_to_ned_offset(reference.L_b[r], reference.lambda_b[r],
                                         reference.h_b[r], L0, lam0, h0)
            ax.plot(rn[:, 1], rn[:, 0], color="#555555", lw=1.0, ls="--", label="reference",
                    zorder=3)
        else:                           # positions-only reference: its fixes, gaps unbridged
            rn = earth.llh_to_ned_offset(reference.L_a[r], reference.lambda_a[r],
                                         reference.h_a[r], L0, lam0, h0)
            ax.plot(rn[:, 1], rn[:, 0], ls="none", marker=".", ms=2.0, color="#555555",
                    label="reference", zorder=3)
    ax.plot(ned[:, 1], ned[:, 0], color=COLORS[0], lw=1.0, label="solution", zorder=3)
    for k, (a, b) in enumerate(outages):
        w = (t >= a) & (t <= b)
        if np.any(w):
            ax.plot(ned[w, 1], ned[w, 0], color=_OUTAGE_TRACK, lw=4.0, alpha=0.8, zorder=4,
                    label="GNSS outage" if k == 0 else None, solid_capstyle="butt")
    if gnss is not None and len(gnss):
        g = _stride(len(gnss))
        gn = earth.llh_to_ned_offset(gnss.L_a[g], gnss.lambda_a[g], gnss.h_a[g], L0, lam0, h0)
        if gnss.fix is None:
            ax.plot(gn[:, 1], gn[:, 0], ".", color="black", ms=3, alpha=0.5, zorder=2,
                    label="GNSS fixes (antenna, quality not given)")
        else:
            fix = gnss.fix[g]
            codes = np.unique(fix[np.isfinite(fix)])
            for code in codes:
                m = fix == code
                c = int(code) if code == int(code) else None
                label = FIX_LABELS.get(c, f"fix {code:g}")
                ax.plot(gn[m, 1], gn[m, 0], ".", color=FIX_COLORS.get(c, _OTHER_FIX), ms=5,
                        alpha=0.6, zorder=2, label=f"GNSS antenna: {label}")
    ax.plot(ned[0, 1], ned[0, 0], "o", color=COLORS[2], ms=9, mec="black", zorder=6, label="start")
    ax.plot(ned[-1, 1], ned[-1, 0], "s", color=COLORS[3], ms=9, mec="black", zorder=6, label="end")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title("Track: local east/north from the start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    _layout(fig)
    return fig


def navigation_figure(fig, trajectory, outages: Sequence[tuple[float, float]] = ()):
    """Position from the start (north, east, down [m]), velocity NED [m/s], roll and pitch
    [deg] and yaw [deg, wrapped to +-180] of the solution against time."""
    t0 = float(trajectory.time[0])
    t = trajectory.time - t0
    ned = earth.llh_to_ned_offset(trajectory.L_b, trajectory.lambda_b, trajectory.h_b,
                                  trajectory.L_b[0], trajectory.lambda_b[0], trajectory.h_b[0])
    euler = trajectory.euler() * _RAD2DEG
    panels = (("position from start [m]", ned, _AXES_NED, (0, 1, 2)),
              ("velocity [m/s]", trajectory.v_eb_n, _AXES_NED, (0, 1, 2)),
              ("roll, pitch [deg]", euler, _AXES_EULER[:2], (0, 1)),
              ("yaw [deg]", euler, _AXES_EULER[2:], (2,)))
    ax0 = None
    for row, (ylabel, data, names, cols) in enumerate(panels):
        ax = fig.add_subplot(len(panels), 1, row + 1, sharex=ax0)
        ax0 = ax0 or ax
        for name, i in zip(names, cols):
            y = data[:, i]
            if name in ("roll", "yaw"):
                y = _break_wraps(y)
            _plot_decimated(ax, t, y, color=COLORS[i], lw=1.0, label=name)
        _shade_outages(ax, outages, t0, label=row == 0)
        ax.set_ylabel(ylabel)
        if row == 0:
            ax.set_title("Position, velocity and attitude of the solution")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right", ncol=4)
    ax.set_xlabel(_time_label(t0))
    _layout(fig)
    return fig


def track_extent(trajectory) -> tuple[float, float]:
    """East and north extent of the track [m] (for choosing a figure size)."""
    s = _stride(len(trajectory), 2000)
    ned = earth.llh_to_ned_offset(trajectory.L_b[s], trajectory.lambda_b[s], trajectory.h_b[s],
                                  trajectory.L_b[0], trajectory.lambda_b[0], trajectory.h_b[0])
    return float(np.ptp(ned[:, 1])), float(np.ptp(ned[:, 0]))


# ============================================================================================
# errors against a reference


_ERROR_GROUPS = {
    "position": ("dr_n", "sigma_r_n", _AXES_NED, "m", 1.0, "Position error (solution - reference)"),
    "velocity": ("dv_n", "sigma_v_n", _AXES_NED, "m/s", 1.0, "Velocity error (solution - reference)"),
    "attitude": ("d_euler", "sigma_euler", _AXES_EULER, "deg", _RAD2DEG,
                 "Attitude error (solution - reference, roll and yaw wrapped)"),
}


def error_figure(fig, comparison, quantity: str = "position", t0: float | None = None):
    """Errors of one quantity ("position", "velocity" or "attitude") against time, one panel
    per axis, with the solution's +-3 sigma envelope (when it has sigmas) and the outage
    windows shaded."""
    key, sigma_key, names, unit, scale, title = _ERROR_GROUPS[quantity]
    err = getattr(comparison, key) * scale
    sig = getattr(comparison, sigma_key)
    sig = None if sig is None else sig * scale
    t0 = float(comparison.time[0]) if t0 is None else float(t0)
    t, err, sig = _with_gap_breaks(comparison.time - t0, err, sig)
    breaks = np.flatnonzero(np.isnan(err[:, 0]))
    ax0 = None
    for i, name in enumerate(names):
        ax = fig.add_subplot(3, 1, i + 1, sharex=ax0)
        ax0 = ax0 or ax
        idx = decimate_index(err[:, i])
        if 0 < breaks.size <= MAX_POINTS // 10:
            idx = np.union1d(idx, breaks)
        if sig is not None:
            # the envelope keeps its own extremes too
            j = np.union1d(idx, decimate_index(sig[:, i]))
            ax.fill_between(t[j], -3 * sig[j, i], 3 * sig[j, i], color=COLORS[5], alpha=0.3, lw=0,
                            label="±3σ (solution)")
        ax.plot(t[idx], err[idx, i], color=COLORS[i], lw=1.0, label=f"{name} error")
        ax.axhline(0.0, color="black", lw=0.6)
        _shade_outages(ax, comparison.outages, t0, label=True)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8, loc="upper right", ncol=3)
        if i == 0:
            ax.set_title(title)
    ax.set_xlabel(_time_label(t0))
    _layout(fig)
    return fig


def horizontal_error_figure(fig, comparison, t0: float | None = None):
    """Horizontal position error [m] against time, with its CEP50 and CEP95 over the whole
    comparison and the outage windows shaded."""
    ax = fig.add_subplot(1, 1, 1)
    t0 = float(comparison.time[0]) if t0 is None else float(t0)
    t, hor = _with_gap_breaks(comparison.time - t0, comparison.horizontal_m)
    _plot_decimated(ax, t, hor, color=COLORS[0], lw=1.0, label="horizontal error")
    stats = comparison.stats.get("position", {}).get("horizontal", {})
    for key, label, c, ls in (("cep50_m", "CEP50", COLORS[2], "--"), ("cep95_m", "CEP95", COLORS[3], ":")):
        if stats.get(key) is not None:
            ax.axhline(stats[key], color=c, ls=ls, lw=1.2, label=f"{label} = {stats[key]:.3g} m")
    _shade_outages(ax, comparison.outages, t0)
    ax.set_xlabel(_time_label(t0))
    ax.set_ylabel("horizontal error [m]")
    ax.set_title("Horizontal position error (solution - reference)")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    _layout(fig)
    return fig


def protection_level_figure(fig, time: np.ndarray, hpl: np.ndarray, vpl: np.ndarray,
                            comparison=None, outages: Sequence[tuple[float, float]] = (),
                            t0: float | None = None):
    """Horizontal and vertical protection levels [m] against time (log scale), with the
    horizontal error and the magnitude of the vertical error when a reference is given (the
    comparison), epochs where the error exceeds the level (misleading information) marked,
    and the outage windows shaded."""
    time = np.asarray(time, dtype=float)
    t0 = float(time[0]) if t0 is None else float(t0)
    panels = (("horizontal", np.asarray(hpl, float), "HPL", None),
              ("vertical", np.asarray(vpl, float), "VPL", 2))
    ax0 = None
    for row, (name, pl, label, axis) in enumerate(panels):
        ax = fig.add_subplot(2, 1, row + 1, sharex=ax0)
        ax0 = ax0 or ax
        floor = 1e-4
        _plot_decimated(ax, time - t0, np.maximum(pl, floor), color=COLORS[3], lw=1.2, label=label)
        if comparison is not None and len(comparison):
            err = comparison.horizontal_m if axis is None else np.abs(comparison.dr_n[:, axis])
            tc = comparison.time
            _plot_decimated(ax, tc - t0, np.maximum(err, floor), color=COLORS[0], lw=0.9,
                            label=f"{name} error" if axis is None else "|vertical error|")
            at = np.interp(tc, time, pl)
            mi = err > at
            if np.any(mi):
                k = np.flatnonzero(mi)[:: max(1, int(np.ceil(mi.sum() / MAX_POINTS)))]
                ax.plot(tc[k] - t0, err[k], "x", color="black", ms=5,
                        label=f"error > {label} ({int(mi.sum())} epochs)")
        _shade_outages(ax, outages, t0, label=row == 0)
        ax.set_yscale("log")
        ax.set_ylabel(f"{name} [m]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="upper right", ncol=3)
        if row == 0:
            ax.set_title("Protection levels" + (" and errors against the reference"
                                                if comparison is not None else ""))
    ax.set_xlabel(_time_label(t0))
    _layout(fig)
    return fig


# ============================================================================================
# filter by-products


def bias_figure(fig, states: Mapping[str, Any], outages: Sequence[tuple[float, float]] = (),
                t0: float | None = None):
    """Estimated accelerometer [mg] and gyro [deg/h] biases per body axis against time, with
    their +-3 sigma bands (states.csv columns, or the filter-epoch dict of a run)."""
    cols = states_columns(states)
    time = cols["time"]
    t0 = float(time[0]) if t0 is None else float(t0)
    t = time - t0
    ax0 = None
    for row, (prefix, _si, shown) in enumerate(BIAS_GROUPS):
        for i, a in enumerate("xyz"):
            ax = fig.add_subplot(2, 3, 3 * row + i + 1, sharex=ax0)
            ax0 = ax0 or ax
            name = f"{prefix}_{a}"
            if name not in cols:
                ax.text(0.5, 0.5, f"{name}: not estimated", ha="center", va="center",
                        transform=ax.transAxes)
            else:
                v = from_si(cols[name], shown)
                idx = decimate_index(v)
                s = cols.get(f"sigma_{name}")
                if s is not None:
                    s = from_si(s, shown)
                    ax.fill_between(t[idx], v[idx] - 3 * s[idx], v[idx] + 3 * s[idx], color=COLORS[5],
                                    alpha=0.3, lw=0, label="±3σ")
                ax.plot(t[idx], v[idx], color=COLORS[row], lw=1.1, label="estimate")
                _shade_outages(ax, outages, t0, label=False)
                ax.legend(fontsize=7, loc="upper right")
            kind = "accelerometer" if prefix == "accel_bias" else "gyro"
            ax.set_title(f"{kind} bias, {a} axis", fontsize=10)
            ax.set_ylabel(f"bias [{shown}]")
            ax.grid(True, alpha=0.3)
            if row == 1:
                ax.set_xlabel(_time_label(t0))
    fig.suptitle("Estimated IMU biases (body axes FRD) with ±3σ")
    _layout(fig)
    return fig


def _empty_figure(fig, title: str, text: str):
    """``fig`` as one blank panel saying ``text`` (a figure with nothing to draw)."""
    ax = fig.add_subplot(1, 1, 1)
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)
    ax.set_title(title)
    ax.set_axis_off()
    return fig


def innovations_figure(fig, innovations: Mapping[str, Any], t0: float | None = None,
                       max_types: int = 6):
    """Normalised innovations (innovation / predicted sigma, dimensionless) against time, one
    panel per measurement type and one colour per component; rejected measurements marked
    with a cross, +-3 shown."""
    time = np.asarray(innovations["time"], dtype=float)
    kind = np.asarray(innovations["type"]).astype(str)
    comp = np.asarray(innovations["component"]).astype(str)
    nu = np.asarray(innovations["normalised"], dtype=float)
    acc = np.asarray(innovations["accepted"]).astype(bool)
    types = list(dict.fromkeys(kind.tolist()))[:max_types]
    if not types:
        return _empty_figure(fig, "Normalised innovations", "no measurements")
    t0 = float(time[0]) if t0 is None else float(t0)
    ax0 = None
    for row, name in enumerate(types):
        ax = fig.add_subplot(len(types), 1, row + 1, sharex=ax0)
        ax0 = ax0 or ax
        m = kind == name
        for j, c in enumerate(dict.fromkeys(comp[m].tolist())):
            mc = m & (comp == c) & acc
            if np.any(mc):
                tt, vv = time[mc] - t0, nu[mc]
                idx = decimate_index(vv)
                ax.plot(tt[idx], vv[idx], ".", ms=2.5, color=COLORS[j % len(COLORS)], label=c)
        rej = m & ~acc
        if np.any(rej):
            ax.plot(time[rej] - t0, np.clip(nu[rej], -10, 10), "x", color="black", ms=5,
                    label=f"rejected ({int(np.unique(time[rej]).size)} epochs)")
        for y in (-3.0, 3.0):
            ax.axhline(y, color=COLORS[3], ls="--", lw=0.8)
        ax.set_ylabel(f"{name} [-]")
        ax.set_ylim(-6, 6)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=4, markerscale=2)
        if row == 0:
            ax.set_title("Normalised innovations (innovation / predicted sigma; ±3 dashed)")
    ax.set_xlabel(_time_label(t0))
    _layout(fig)
    return fig


def events_figure(fig, events: Sequence[Mapping[str, Any]], t_range: tuple[float, float] | None = None,
                  t0: float | None = None):
    """Integrity events on a timeline: one row per sensor, a bar per event from its start to
    its end (a diamond for an instant), coloured by severity.  ``events`` as accepted by
    :func:`insproc.report.summary.normalise_events` (``t_end`` and ``severity`` optional)."""
    listed = normalise_events(events)
    events = [e for e in listed if e["t_start"] is not None]
    ax = fig.add_subplot(1, 1, 1)
    if t0 is None:
        t0 = t_range[0] if t_range is not None else (events[0]["t_start"] if events else 0.0)
    sensors = list(dict.fromkeys(e["sensor"] for e in events))
    for e in events:
        y = sensors.index(e["sensor"])
        c = SEVERITY_COLORS.get(e["severity"], _OTHER_FIX)
        a, b = e["t_start"] - t0, e["t_end"] - t0
        if b > a:
            ax.barh(y, b - a, left=a, height=0.5, color=c, edgecolor="black", lw=0.5)
        else:
            ax.plot(a, y, "D", color=c, mec="black", ms=6)
        ax.annotate(e["type"], (a, y + 0.3), fontsize=7, ha="left", va="bottom")
    for sev in SEVERITIES:
        ax.plot([], [], "s", color=SEVERITY_COLORS[sev], label=sev)
    if t_range is not None:
        ax.set_xlim(t_range[0] - t0, t_range[1] - t0)
    if sensors:
        ax.set_yticks(range(len(sensors)), sensors)
        ax.set_ylim(-0.7, len(sensors) - 0.1)
    else:
        ax.set_yticks([])
        ax.text(0.5, 0.5, "no integrity events", ha="center", va="center", transform=ax.transAxes)
    if len(listed) > len(events):
        ax.text(0.01, 0.98, f"{len(listed) - len(events)} event(s) without a time not shown",
                ha="left", va="top", fontsize=8, transform=ax.transAxes)
    ax.set_xlabel(_time_label(t0))
    ax.set_ylabel("sensor")
    ax.set_title("Integrity events by sensor and severity")
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(fontsize=8, loc="upper right", ncol=3)
    _layout(fig)
    return fig


def nis_windows_figure(fig, diagnostics: Mapping[str, Any], t0: float | None = None,
                       max_types: int = 6):
    """Windowed NIS per component of each measurement type (dimensionless, log scale) against
    its 95 % chi-square band (insproc.report.diagnostics.windowed_nis), one panel per type;
    windows outside the band marked, 1 (the expected value) dashed."""
    types = list((diagnostics.get("types") or {}).items())[:max_types]
    if not types:
        return _empty_figure(fig, "NIS per measurement type", "no measurements")
    starts = [w for _, d in types for w in d["windows"]["start_s"]]
    t0 = (float(min(starts)) if starts else 0.0) if t0 is None else float(t0)
    ax0 = None
    for row, (name, d) in enumerate(types):
        ax = fig.add_subplot(len(types), 1, row + 1, sharex=ax0)
        ax0 = ax0 or ax
        w = d["windows"]
        if w["start_s"]:
            a = np.asarray(w["start_s"], float) - t0
            b = np.asarray(w["end_s"], float) - t0
            edges = np.r_[a, b[-1]]
            lo = np.asarray(w["band_low"], float)
            hi = np.asarray(w["band_high"], float)
            nis = np.maximum(np.asarray(w["nis_per_component"], float), 1e-3)
            ax.stairs(hi, edges, baseline=lo, fill=True, color=COLORS[2], alpha=0.25,
                      label="95 % band")
            ax.stairs(nis, edges, baseline=None, color=COLORS[0], lw=1.2, label="NIS / component")
            out = np.asarray(w["outside"], bool)
            if out.any():
                ax.plot(0.5 * (a + b)[out], nis[out], "o", ms=3.5, color=COLORS[3],
                        label=f"outside ({int(out.sum())} of {out.size})")
        ax.axhline(1.0, color="black", ls="--", lw=0.8)
        ax.set_yscale("log")
        ax.set_ylabel(f"{name} [-]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="best", ncol=3, framealpha=0.8)
        if row == 0:
            ax.set_title("Windowed NIS per component against its 95 % chi-square band")
    ax.set_xlabel(_time_label(t0))
    _layout(fig)
    return fig
