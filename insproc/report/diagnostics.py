"""Tuning diagnostics from the innovations alone: no reference needed.

For a filter whose noise model is right, the normalised innovation of every measurement
component (innovation over its predicted sigma, the square root of the diagonal of
S = H P- H^T + R) is N(0, 1), white, and unbiased (Groves book ch. 3 on tuning; the
innovation-based consistency tests of Bar-Shalom, Li & Kirubarajan 2001, sec. 5.4; Mehra
1970).  Per measurement type and component this module measures, from a finished run's
innovations table and its filter statistics:

- the windowed NIS per component against its chi-square band over time;
- the RMS of the normalised innovations with its confidence band (a chi-square band for the
  effective number of independent samples, widened to at least ``1 / CONSISTENCY_FACTOR ..
  CONSISTENCY_FACTOR``: a real filter's model is never exact);
- the lag-1..k autocorrelation with a Ljung-Box whiteness test (Ljung & Box 1978),
  Q = n (n + 2) sum_k rho_k^2 / (n - k) against the chi-square(k) quantile;
- the mean (bias) of the normalised innovations, and, with the trajectory, their RMS and
  mean in and shortly after manoeuvres (turns, accelerations) against the rest;

and turns them into findings, plain sentences with an estimated factor.  How to read them:

- The predicted variance S of an innovation is the INS prediction H P- H^T plus the
  measurement noise R.  A wrong measurement sigma shows directly as a normalised RMS != 1
  only where R dominates S; the filter statistics give that share, R_ii / S_ii, per
  component.  Where the INS prediction dominates, a normalised RMS above 1 says as much
  about the IMU noise (the prediction is too confident) as about the measurement sigma (too
  small a sigma makes the filter follow the measurements and shrinks P with it); the
  finding says so rather than blaming one of them.  The GNSS position and velocity sigmas
  share one scale (``gnss.sigma_scale``): when both point the same way, the factor comes
  from the type whose predicted variance is most measurement noise.
- Innovations correlated in time (positive lag-1 autocorrelation) mean that the filter
  corrects its errors more slowly than they grow: IMU noise too low (or a measurement sigma
  too large, or an unmodelled slowly varying error).  Innovations that alternate in sign
  (negative autocorrelation) mean that it follows each measurement: IMU noise too high or
  the measurement sigma too small.  Innovations that grow or are biased after manoeuvres
  say that the errors the manoeuvres excite (accelerometer and gyro noise, scale factors,
  misalignments) grow faster than the filter's model lets them: IMU noise too low.
- Rejected (gated-out) updates count: with too small a sigma most of them are rejected, and
  leaving them out would hide it.  Gross outliers (beyond ``OUTLIER_SIGMAS`` robust sigmas)
  are left out of the RMS that gives the factor.

:func:`tuning_diagnostics` returns a JSON-ready dict; it reads finished results only.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, NamedTuple

import numpy as np

from insproc.stats import chi2_isf, chi2_ppf

__all__ = [
    "CONSISTENCY_FACTOR", "NOISE_DOMINATES", "WINDOW_S", "LAGS", "TYPE_LABELS",
    "autocorrelation", "ljung_box", "rms_band", "windowed_nis", "manoeuvre_mask",
    "Motion", "yaw_of",
    "tuning_diagnostics",
]

#: The normalised RMS band is at least [1 / this, this]: sigmas right within 20 % are fine.
CONSISTENCY_FACTOR = 1.2
#: Two-sided confidence of the RMS and NIS bands.
CONFIDENCE = 0.95
#: Share of the measurement noise in S above which a sigma error shows directly.
NOISE_DOMINATES = 0.5
#: NIS windows [s].
WINDOW_S = 30.0
#: Lags of the whiteness test; its false-alarm probability; the smallest |lag-1
#: autocorrelation| reported as a finding (a real filter's innovations are never quite white).
LAGS = 5
WHITENESS_P = 0.01
CORRELATION_MIN = 0.2
#: A mean normalised innovation is a bias when beyond this and BIAS_Z standard errors.
BIAS_MIN = 0.25
BIAS_Z = 3.0
#: Normalised innovations beyond this many robust sigmas are outliers (not in the RMS).
OUTLIER_SIGMAS = 5.0
#: Manoeuvres: yaw rate [rad/s] or horizontal acceleration [m/s^2] above these; the rows
#: during them and up to AFTER_MANOEUVRE_S after them are compared with the rest.
MANOEUVRE_YAW_RATE = math.radians(3.0)
MANOEUVRE_ACCEL = 1.0
AFTER_MANOEUVRE_S = 20.0
MANOEUVRE_RATIO = 1.5
#: A type's components whose normalised RMS differ by more than this factor are judged apart.
COMPONENT_SPREAD = 1.5
MIN_ROWS = 20

#: Names of the measurement types in sentences.
TYPE_LABELS = {"gnss_pos": "GNSS position", "gnss_vel": "GNSS velocity", "zupt": "ZUPT",
               "zaru": "ZARU", "zero_pos": "zero-position", "nhc": "NHC",
               "mag_heading": "magnetic heading", "odometry": "odometry"}


def _label(kind: str) -> str:
    return TYPE_LABELS.get(kind, kind)


def autocorrelation(x: np.ndarray, max_lag: int = LAGS) -> np.ndarray:
    """Sample autocorrelation rho_1 .. rho_max_lag of a series (mean removed; NaN if too short)."""
    x = np.asarray(x, dtype=float)
    n = x.size
    out = np.full(max_lag, np.nan)
    if n < max_lag + 2:
        return out
    d = x - x.mean()
    c0 = float(d @ d)
    if c0 <= 0.0:
        return out
    for k in range(1, max_lag + 1):
        out[k - 1] = float(d[:-k] @ d[k:]) / c0
    return out


def ljung_box(rho: np.ndarray, n: int) -> float:
    """Ljung-Box statistic Q = n (n + 2) sum_k rho_k^2 / (n - k); chi-square(len(rho)) if white."""
    rho = np.asarray(rho, dtype=float)
    k = np.arange(1, rho.size + 1)
    return float(n * (n + 2) * np.sum(rho ** 2 / (n - k)))


def _n_effective(n: int, rho1: float) -> float:
    """Independent samples worth of n squares of an AR(1) series with lag-1 correlation rho1."""
    r = float(np.clip(rho1 if np.isfinite(rho1) else 0.0, -0.95, 0.95))
    return max(1.0, n * (1.0 - r * r) / (1.0 + r * r))


def rms_band(n_effective: float, confidence: float = CONFIDENCE,
             factor: float = CONSISTENCY_FACTOR) -> tuple[float, float]:
    """Band of the RMS of N(0, 1) samples: the chi-square band of ``n_effective`` independent
    ones, widened to at least [1 / factor, factor]."""
    a = 0.5 * (1.0 - confidence)
    lo, hi = (math.sqrt(float(v) / n_effective) for v in chi2_ppf([a, 1.0 - a], n_effective))
    return min(lo, 1.0 / factor), max(hi, factor)


def _inliers(v: np.ndarray) -> np.ndarray:
    """False for the gross outliers: beyond OUTLIER_SIGMAS robust sigmas (1.4826 x the median
    absolute deviation) from the median."""
    if v.size == 0:
        return np.ones(0, bool)
    med = float(np.median(v))
    sigma = 1.4826 * float(np.median(np.abs(v - med)))
    if not sigma > 0.0:
        return np.ones(v.shape, bool)
    return np.abs(v - med) <= OUTLIER_SIGMAS * sigma


def _robust_rms(v: np.ndarray) -> tuple[float, int]:
    """RMS without the gross outliers (see :func:`_inliers`), and their count."""
    if v.size == 0:
        return math.nan, 0
    keep = _inliers(v)
    return float(np.sqrt(np.mean(v[keep] ** 2))), int(v.size - keep.sum())


def windowed_nis(time: np.ndarray, nu: np.ndarray, window_s: float = WINDOW_S,
                 confidence: float = CONFIDENCE) -> dict:
    """Mean NIS per component in consecutive windows, with each window's chi-square band.

    Parameters
    ----------
    time : (n,) [s]; nu : (n,) normalised innovations of one measurement type (all components)

    Returns
    -------
    dict of lists: ``start_s``, ``end_s``, ``components`` (rows in the window),
    ``nis_per_component``, ``band_low``, ``band_high``, ``outside`` (bool)
    """
    t = np.asarray(time, dtype=float)
    q = np.asarray(nu, dtype=float) ** 2
    if t.size == 0:
        return {"start_s": [], "end_s": [], "components": [], "nis_per_component": [],
                "band_low": [], "band_high": [], "outside": []}
    edges = np.arange(t[0], t[-1] + window_s, window_s)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, edges.size - 1)
    sums = np.bincount(idx, weights=q, minlength=edges.size)
    counts = np.bincount(idx, minlength=edges.size)
    used = counts > 0
    c = counts[used].astype(float)
    a = 0.5 * (1.0 - confidence)
    lo = chi2_ppf(a, c) / c
    hi = chi2_isf(a, c) / c
    mean = sums[used] / c
    end = np.minimum(edges[used] + window_s, max(float(t[-1]), float(edges[used][-1])))
    return {"start_s": edges[used].tolist(), "end_s": end.tolist(),
            "components": counts[used].astype(int).tolist(), "nis_per_component": mean.tolist(),
            "band_low": np.asarray(lo).tolist(), "band_high": np.asarray(hi).tolist(),
            "outside": ((mean < lo) | (mean > hi)).tolist()}


class Motion(NamedTuple):
    """What :func:`manoeuvre_mask` needs of a trajectory: epochs [s], yaw [rad, unwrapped]
    and the north and east velocity [m/s] (:meth:`of` a Trajectory; gathered piece by piece
    for a long one: yaw from :func:`yaw_of` of each piece, unwrapped when whole)."""

    time: np.ndarray
    yaw: np.ndarray
    v_north: np.ndarray
    v_east: np.ndarray

    @classmethod
    def of(cls, trajectory) -> "Motion":
        t = np.asarray(trajectory.time, dtype=float)
        v = np.asarray(trajectory.v_eb_n, dtype=float)
        return cls(t, np.unwrap(yaw_of(trajectory.C_b_n)), v[:, 0], v[:, 1])


def yaw_of(C_b_n: np.ndarray) -> np.ndarray:
    """Yaw [rad] of body-to-NED matrices, in (-pi, pi] (Groves eq. 33)."""
    C = np.asarray(C_b_n, dtype=float)
    return np.arctan2(C[:, 1, 0], C[:, 0, 0])


def manoeuvre_mask(trajectory, t_query: np.ndarray, after_s: float = AFTER_MANOEUVRE_S) -> np.ndarray:
    """True at the times ``t_query`` that fall in a manoeuvre of the trajectory (yaw rate above
    MANOEUVRE_YAW_RATE or horizontal acceleration above MANOEUVRE_ACCEL) or up to ``after_s``
    after one.  ``trajectory``: a Trajectory or its :class:`Motion`."""
    t = np.asarray(trajectory.time, dtype=float)
    tq = np.asarray(t_query, dtype=float)
    if t.size < 3:
        return np.zeros(tq.shape, bool)
    motion = trajectory if isinstance(trajectory, Motion) else Motion.of(trajectory)
    rate = np.abs(np.gradient(motion.yaw, t))
    acc = np.hypot(np.gradient(motion.v_north, t), np.gradient(motion.v_east, t))
    active = (rate > MANOEUVRE_YAW_RATE) | (acc > MANOEUVRE_ACCEL)
    if not active.any():
        return np.zeros(tq.shape, bool)
    d = np.diff(np.r_[0, active.astype(np.int8), 0])
    starts, ends = t[np.flatnonzero(d == 1)], t[np.flatnonzero(d == -1) - 1]
    k = np.searchsorted(starts, tq, side="right") - 1
    ok = k >= 0
    out = np.zeros(tq.shape, bool)
    out[ok] = tq[ok] <= ends[k[ok]] + after_s
    return out


def _pct(x: float) -> str:
    return f"{100.0 * x:.0f} %"


def _band_text(band) -> str:
    return f"band {band[0]:.2f}-{band[1]:.2f}"


def _component_stats(v_all: np.ndarray, share: float | None) -> dict:
    """Statistics of one component's normalised innovations (in time order); all but the
    plain RMS without the gross outliers."""
    v = v_all[_inliers(v_all)]
    n = int(v.size)
    rho = autocorrelation(v, LAGS)
    q = ljung_box(rho, n) if n > LAGS + 1 and np.all(np.isfinite(rho)) else math.nan
    limit = float(chi2_isf(WHITENESS_P, LAGS))
    rms = float(np.sqrt(np.mean(v * v))) if n else math.nan
    outliers = int(v_all.size - n)
    n_eff = _n_effective(n, rho[0])
    band = rms_band(n_eff) if n else (math.nan, math.nan)
    r1 = float(np.clip(rho[0], -0.95, 0.95)) if np.isfinite(rho[0]) else 0.0
    se = math.sqrt((1.0 + r1) / (1.0 - r1) / n) if n else math.nan
    mean = float(np.mean(v)) if n else math.nan
    n = int(v_all.size)
    return {"rows": n, "rms": rms,
            "rms_all": float(np.sqrt(np.mean(v_all * v_all))) if n else math.nan,
            "outliers": outliers, "rms_band": list(band), "mean": mean, "mean_se": se,
            "biased": bool(n >= MIN_ROWS and abs(mean) > max(BIAS_MIN, BIAS_Z * se)),
            "autocorrelation": rho.tolist(), "ljung_box_q": q, "ljung_box_limit": limit,
            "white": bool(not (q > limit)), "noise_share": share}


def tuning_diagnostics(innovations: Mapping[str, Any], *, measurements: Mapping | None = None,
                       trajectory=None, autotune: Mapping | None = None,
                       window_s: float = WINDOW_S) -> dict:
    """Innovation statistics per measurement type and component, and the findings.

    Parameters
    ----------
    innovations : mapping
        The innovations table (time, type, component, innovation, sigma, normalised,
        accepted), one row per measurement component.
    measurements : mapping, optional
        The forward filter's statistics per type (``stats["filter"]["measurements"]`` of a
        run): its ``noise_share`` per component (R_ii / S_ii) says how directly a sigma
        error shows.  Without it the findings name both possible causes.
    trajectory : Trajectory or Motion, optional
        The solution, for the manoeuvre comparison.
    autotune : mapping, optional
        The autotune record of the run (insproc.pipeline.autotune), reported first.
    window_s : float
        NIS window [s].

    Returns
    -------
    dict
        ``types``: per type ``components`` (per component: rows, rms, rms_band, mean,
        biased, autocorrelation, ljung_box_q and limit, white, noise_share), the pooled
        ``rms``, ``rms_band``, ``noise_share``, ``windows`` (:func:`windowed_nis`) and
        ``manoeuvres``; ``findings``: list of {kind, type, factor, direction, text};
        ``consistent``: no finding other than "consistent"; ``autotune``.

        Finding kinds: ``autotune`` (the run's autotune line), ``consistent``, ``gnss_sigma``
        (the common GNSS scale; ``factor`` >= 1 with ``direction`` "too small" or "too
        large"), ``measurement_sigma`` (a type's or a component's sigma, its noise share
        high or unknown), ``ambiguous`` (RMS off where the INS prediction dominates S),
        ``correlated`` and ``alternating`` (whiteness; ``direction`` is the IMU noise's:
        "too low" / "too high"), ``bias``, ``imu_noise_low`` (innovations grow or are
        biased after manoeuvres; ``factor`` the RMS ratio).
    """
    time = np.asarray(innovations["time"], dtype=float)
    kind = np.asarray(innovations["type"]).astype(str)
    comp = np.asarray(innovations["component"]).astype(str)
    nu = np.asarray(innovations["normalised"], dtype=float)
    accepted = np.asarray(innovations["accepted"]).astype(bool) if "accepted" in innovations \
        else np.ones(nu.shape, bool)
    measurements = measurements or {}
    moving = None
    if trajectory is not None and time.size:
        moving = manoeuvre_mask(trajectory, time)
    types: dict[str, Any] = {}
    per_type: list[dict] = []
    for name in dict.fromkeys(kind.tolist()):
        m = (kind == name) & np.isfinite(nu)
        if not m.any():
            continue
        order = np.argsort(time[m], kind="stable")
        t_m, v_m, c_m = time[m][order], nu[m][order], comp[m][order]
        shares = (measurements.get(name) or {}).get("noise_share") or {}
        comps = {}
        for c in dict.fromkeys(c_m.tolist()):
            s = shares.get(c)
            comps[c] = _component_stats(v_m[c_m == c], None if s is None else float(s))
        rms, outliers = _robust_rms(v_m)
        rho1 = np.nanmean([d["autocorrelation"][0] for d in comps.values()]) \
            if any(np.isfinite(d["autocorrelation"][0]) for d in comps.values()) else 0.0
        n_eff = sum(_n_effective(d["rows"], d["autocorrelation"][0]) for d in comps.values())
        known = [d["noise_share"] for d in comps.values() if d["noise_share"] is not None]
        entry = {"label": _label(name), "rows": int(v_m.size), "rms": rms, "outliers": outliers,
                 "rejected_fraction": float(np.mean(~accepted[m])),
                 "rms_band": list(rms_band(n_eff)), "lag1_autocorrelation": float(rho1),
                 "noise_share": float(np.mean(known)) if known else None,
                 "components": comps, "windows": windowed_nis(t_m, v_m, window_s)}
        if moving is not None:
            mv = moving[m][order]
            entry["manoeuvres"] = _manoeuvre_stats(v_m, mv)
        types[name] = entry
        per_type += _type_findings(name, entry)
    findings: list[dict] = []
    if autotune:
        findings.append({"kind": "autotune", "type": None, "factor": None, "direction": None,
                         "text": str(autotune.get("summary") or "autotune ran"),
                         "factors": dict(autotune.get("factors") or {})})
    tuned = [f for f in per_type if f["kind"] != "consistent"]
    if types and not tuned:
        findings.append({
            "kind": "consistent", "type": None, "factor": None, "direction": None,
            "text": "The innovations are consistent with the filter's noise model: normalised "
                    "RMS inside its band, white and unbiased for every measurement type; no "
                    "tuning change suggested."})
    findings += _combine_gnss(per_type, types) + per_type
    return {"types": types, "findings": findings, "consistent": bool(types) and not tuned,
            "autotune": _without_trace(autotune) if autotune else None,
            "settings": {"window_s": window_s, "consistency_factor": CONSISTENCY_FACTOR,
                         "confidence": CONFIDENCE, "lags": LAGS, "whiteness_p": WHITENESS_P,
                         "noise_dominates": NOISE_DOMINATES,
                         "after_manoeuvre_s": AFTER_MANOEUVRE_S}}



def _without_trace(record: Mapping) -> dict:
    """The autotune record without its per-evaluation traces (those stay in run.json)."""
    out = {k: v for k, v in record.items() if k != "trace"}
    if "rounds" in out:
        out["rounds"] = [{k: v for k, v in r.items() if k != "trace"} for r in out["rounds"]]
    return out


def _manoeuvre_stats(v: np.ndarray, moving: np.ndarray) -> dict:
    a, b = v[moving], v[~moving]
    out = {"rows_after": int(a.size), "rows_other": int(b.size), "rms_after": None,
           "rms_other": None, "mean_after": None, "mean_other": None}
    if a.size >= MIN_ROWS and b.size >= MIN_ROWS:
        out.update(rms_after=_robust_rms(a)[0], rms_other=_robust_rms(b)[0],
                   mean_after=float(a.mean()), mean_other=float(b.mean()))
    return out


def _type_findings(name: str, e: dict) -> list[dict]:
    """The findings of one measurement type (see the module docstring)."""
    label = e["label"]
    out: list[dict] = []
    r, band, share = e["rms"], e["rms_band"], e["noise_share"]
    extra = f"; {e['outliers']} outliers beyond {OUTLIER_SIGMAS:g} sigma left out" \
        if e["outliers"] else ""
    if e.get("rejected_fraction", 0.0) >= 0.05:
        extra += f"; {_pct(e['rejected_fraction'])} of them rejected by the innovation gate"

    def sigma_finding(what: str, r: float, band, share, where: str = "") -> dict:
        small = r > band[1]
        factor = r if small else 1.0 / r
        direction = "too small" if small else "too large"
        stat = f"normalised innovations{where} have RMS {r:.2f} ({_band_text(band)}{extra})"
        if share is None:
            text = (f"{what} sigma looks {factor:.1f}x {direction}: {stat}; or the INS prediction "
                    f"is {'too confident (IMU noise too low)' if small else 'too loose (IMU noise too high)'}"
                    ": the run's filter statistics, with the measurement-noise share of the "
                    "predicted variance, would tell which")
            k = "measurement_sigma"
        elif share >= NOISE_DOMINATES:
            text = (f"{what} sigma looks {factor:.1f}x {direction}: {stat}, and the measurement "
                    f"noise makes {_pct(share)} of their predicted variance")
            k = "measurement_sigma"
        else:
            text = (f"{what} innovations are {factor:.1f}x {'larger' if small else 'smaller'} than "
                    f"predicted: {stat}, but only {_pct(share)} of their predicted variance is "
                    f"measurement noise, so the INS prediction is as likely the cause: the IMU "
                    f"noise looks too {'low' if small else 'high'}, or the {what} sigma too "
                    f"{'small' if small else 'large'} (which {'shrinks' if small else 'inflates'} "
                    "the filter's covariance with it); compare the other measurement types, or "
                    "use --autotune")
            k = "ambiguous"
        return {"kind": k, "type": name, "factor": factor, "direction": direction, "text": text,
                "noise_share": share}

    side = {c: (1 if d["rms"] > d["rms_band"][1] else -1 if d["rms"] < d["rms_band"][0] else 0)
            for c, d in e["components"].items() if d["rows"] >= MIN_ROWS and np.isfinite(d["rms"])}
    rms_c = [e["components"][c]["rms"] for c in side]
    pooled_off = bool(np.isfinite(r) and (r > band[1] or r < band[0]))
    # the whole type when its components agree, else the components that are off
    agree = len(set(side.values())) == 1 or (
        pooled_off and len(set(side.values()) - {0}) == 1 and rms_c
        and max(rms_c) / max(min(rms_c), 1e-12) < COMPONENT_SPREAD)
    if pooled_off and agree:
        out.append(sigma_finding(label, r, band, share))
    else:
        for c, k in side.items():
            if k:
                d = e["components"][c]
                f = sigma_finding(f"{label} {c}", d["rms"], d["rms_band"], d["noise_share"])
                f["component"] = c
                out.append(f)
    # whiteness
    bad = {c: d for c, d in e["components"].items()
           if not d["white"] and np.isfinite(d["autocorrelation"][0])
           and abs(d["autocorrelation"][0]) >= CORRELATION_MIN}
    if bad:
        rho = float(np.mean([d["autocorrelation"][0] for d in bad.values()]))
        qs = ", ".join(f"{c} {d['autocorrelation'][0]:+.2f}" for c, d in bad.items())
        worst = max(bad.values(), key=lambda d: d["ljung_box_q"])
        test = (f"lag-1 autocorrelation {qs}; Ljung-Box Q {worst['ljung_box_q']:.1f} > "
                f"{worst['ljung_box_limit']:.1f} over {LAGS} lags")
        # after a sigma finding the correlation may be its consequence
        then = ("; this may follow from the sigma finding above (a filter that under-weights or "
                "rejects updates coasts between them): re-check once that is fixed") if out else ""
        if rho > 0:
            out.append({"kind": "correlated", "type": name, "factor": None,
                        "direction": "too low", "text":
                        f"{label} innovations are correlated in time ({test}): the filter corrects "
                        "its errors more slowly than they grow: the IMU noise looks too low, or "
                        f"the {label} sigma too large, or an error source is not modelled "
                        "(time-correlated measurement errors, a sensor error not in the state)"
                        + then})
        else:
            out.append({"kind": "alternating", "type": name, "factor": None,
                        "direction": "too high", "text":
                        f"{label} innovations alternate in sign ({test}): the filter follows each "
                        f"measurement: the {label} sigma looks too small or the IMU noise too high"
                        + then})
    # bias
    biased = {c: d for c, d in e["components"].items() if d["biased"]}
    if biased:
        means = ", ".join(f"{c} {d['mean']:+.2f}" for c, d in biased.items())
        out.append({"kind": "bias", "type": name, "factor": None, "direction": None, "text":
                    f"{label} innovations are biased (mean normalised innovation {means}): a "
                    "systematic error the filter does not model (lever arm, mounting, a sensor "
                    "error) or a wrong measurement model"})
    # manoeuvres
    mv = e.get("manoeuvres")
    if mv and mv["rms_after"] is not None and mv["rms_other"]:
        ratio = mv["rms_after"] / mv["rms_other"]
        n_a = mv["rows_after"]
        shift = abs(mv["mean_after"]) - abs(mv["mean_other"])
        se = math.sqrt(max(1.0 / n_a, 1e-12)) * mv["rms_after"]
        grows = ratio >= MANOEUVRE_RATIO
        skew = abs(mv["mean_after"]) >= BIAS_MIN and shift > BIAS_Z * se
        if grows or skew:
            what = []
            if grows:
                what.append(f"normalised RMS {mv['rms_after']:.2f} during and up to "
                            f"{AFTER_MANOEUVRE_S:g} s after turns and accelerations against "
                            f"{mv['rms_other']:.2f} elsewhere")
            if skew:
                what.append(f"mean {mv['mean_after']:+.2f} there against {mv['mean_other']:+.2f}")
            out.append({"kind": "imu_noise_low", "type": name, "factor": ratio if grows else None,
                        "direction": "too low", "text":
                        f"{label} innovations {'grow' if grows else 'are biased'} after manoeuvres "
                        f"({'; '.join(what)}): the errors that manoeuvres excite (accelerometer and "
                        "gyro noise, scale factors, misalignments) grow faster than the filter "
                        "predicts: the IMU noise looks too low"})
    if not out:
        out.append({"kind": "consistent", "type": name, "factor": None, "direction": None, "text":
                    f"{label}: consistent (normalised RMS {r:.2f}, {_band_text(band)}; white; "
                    "unbiased)"})
    return out


def _combine_gnss(findings: list[dict], types: dict) -> list[dict]:
    """One finding on the common GNSS sigma scale when position and velocity agree."""
    sig = {f["type"]: f for f in findings if f["kind"] in ("measurement_sigma", "ambiguous")
           and f["type"] in ("gnss_pos", "gnss_vel") and "component" not in f}
    if len(sig) != 2 or sig["gnss_pos"]["direction"] != sig["gnss_vel"]["direction"]:
        return []
    shares = {k: types[k]["noise_share"] for k in sig}
    if all(s is not None for s in shares.values()):
        main = max(sig, key=lambda k: shares[k])
        why = (f"from the {_label(main)} innovations, whose predicted variance is "
               f"{_pct(shares[main])} measurement noise")
    else:
        main = max(sig, key=lambda k: sig[k]["factor"])
        why = f"from the {_label(main)} innovations, the larger of the two deviations"
    other = "gnss_vel" if main == "gnss_pos" else "gnss_pos"
    f, d = sig[main]["factor"], sig[main]["direction"]
    return [{"kind": "gnss_sigma", "type": "gnss", "factor": f, "direction": d, "text":
             f"GNSS sigma (position and velocity: gnss.sigma_scale) looks {f:.1f}x {d}, {why} "
             f"(normalised RMS {types[main]['rms']:.2f}); {_label(other)}: "
             f"{sig[other]['factor']:.1f}x"}]
