"""Checks of a finished solution and of the filter that made it (Groves 2015 sec. IX).

- Operational envelope (:func:`check_envelope`): speed, angular rate and height against the
  platform's limits (a car does not do 100 m/s or climb 5 km): a solution outside them has
  diverged or is fed wrong data.
- Sensor errors against the spec (:func:`check_biases`): an estimated accelerometer or gyro
  bias beyond ``k`` times what the spec allows (run-to-run sigma plus the in-run random walk
  grown over the run) is a sensor fault, or a slowly growing one (a ramping bias).
- Innovation statistics (:func:`check_nis_windows`): per measurement type, the sum of the
  squared normalised innovations over a window against the chi-square distribution of that
  many components; a window above the ``1 - p`` quantile says the filter's model no longer
  fits (a slowly growing fault that the per-update gate lets through).
- Covariance health (:func:`check_covariance`): negative or non-finite variances.

:func:`status_bits` makes the ``status`` column of trajectory.csv; its bits are documented in
:data:`STATUS_BITS`.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from insproc.integrity.events import IntegrityEvent
from insproc.stats import chi2_isf

__all__ = ["ENVELOPES", "PLATFORM_ENVELOPES", "STATUS_BITS", "check_envelope", "bias_spec_sigma", "check_biases",
           "check_nis_windows", "check_covariance", "status_bits"]

#: Operational envelope per platform: max speed [m/s], max angular rate [rad/s], height band [m].
ENVELOPES: dict[str, dict[str, float]] = {
    "car": {"speed": 70.0, "rate": np.radians(180.0), "h_min": -500.0, "h_max": 6000.0},
    "pedestrian": {"speed": 12.0, "rate": np.radians(1000.0), "h_min": -500.0, "h_max": 9000.0},
    "ship": {"speed": 30.0, "rate": np.radians(60.0), "h_min": -100.0, "h_max": 200.0},
    "aircraft": {"speed": 350.0, "rate": np.radians(360.0), "h_min": -500.0, "h_max": 20000.0},
    "any": {"speed": 1000.0, "rate": np.radians(2000.0), "h_min": -1.0e4, "h_max": 1.0e5},
}

#: The envelope of each platform preset (the others: "any").
PLATFORM_ENVELOPES: dict[str, str] = {"car": "car", "pedestrian-foot": "pedestrian",
                                      "pedestrian-body": "pedestrian", "ship": "ship",
                                      "aircraft": "aircraft"}

#: Bits of the status column (an integer; 0 = nothing to report).
STATUS_BITS: dict[int, str] = {
    1: "no GNSS update accepted within the last 2 s (GNSS outage or all rejected): coasting",
    2: "inside the span of an input-integrity event whose samples were excluded or bridged",
    4: "a measurement was rejected by the innovation gate at the nearest filter epoch",
    8: "outside the platform's operational envelope (speed, angular rate or height)",
    16: "inside a window whose innovation statistics (NIS) failed their chi-square test",
    32: "the protection level's GNSS-fault term is limited (insproc.integrity.protection "
        "MAX_SIGMA): the level may not bound a faulty fix at the integrity risk",
}


def _spans(mask: np.ndarray) -> list[tuple[int, int]]:
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1))


def check_envelope(time: np.ndarray, v_eb_n: np.ndarray, h_b: np.ndarray, omega_ib_b=None,
                   platform: str = "any") -> list[IntegrityEvent]:
    """Spans where speed, angular rate or height leave the platform's envelope."""
    env = ENVELOPES.get(platform, ENVELOPES["any"])
    t = np.asarray(time, dtype=float)
    out = []
    speed = np.linalg.norm(np.asarray(v_eb_n, dtype=float), axis=1)
    tests = [("speed", speed > env["speed"], speed, env["speed"], "m/s"),
             ("height", (h_b < env["h_min"]) | (h_b > env["h_max"]), np.asarray(h_b, float),
              (env["h_min"], env["h_max"]), "m")]
    if omega_ib_b is not None:
        rate = np.linalg.norm(np.asarray(omega_ib_b, dtype=float), axis=1)
        tests.append(("angular_rate", rate > env["rate"], np.degrees(rate), np.degrees(env["rate"]), "deg/s"))
    for name, bad, value, limit, unit in tests:
        for a, b in _spans(bad):
            worst = float(np.max(np.abs(value[a:b + 1])))
            out.append(IntegrityEvent(
                sensor="solution", channel=name, t_start=float(t[a]), t_end=float(t[b]),
                type="envelope", severity="error", action="flagged", samples=int(b - a + 1),
                detail=f"{name} up to {worst:.4g} {unit}, beyond the {platform} envelope {limit} {unit}"))
    return out


def bias_spec_sigma(time: np.ndarray, spec) -> tuple[np.ndarray, np.ndarray]:
    """The 1-sigma an estimated bias may have by the spec at the filter epochs ``time``:
    run-to-run sigma, the in-run random walk grown over the run and the Gauss-Markov sigma,
    sqrt(bias_sd^2 + bias_psd (t - t_0) + bias_gm_sd^2) per axis (Groves book sec. 4.4.6).

    Returns ``(sigma_accel, sigma_gyro)``, each (N, 3) [m/s^2], [rad/s].
    """
    t = np.asarray(time, dtype=float)
    dt = (t - t[0])[:, None] if t.size else np.zeros((0, 1))
    out = []
    for sd, psd, gm in ((spec.accel_bias_sd, getattr(spec, "accel_bias_psd", 0.0),
                         getattr(spec, "accel_bias_gm_sd", 0.0)),
                        (spec.gyro_bias_sd, getattr(spec, "gyro_bias_psd", 0.0),
                         getattr(spec, "gyro_bias_gm_sd", 0.0))):
        sd, psd, gm = (np.broadcast_to(np.asarray(v, dtype=float), (3,)) for v in (sd, psd, gm))
        out.append(np.sqrt(sd ** 2 + psd * dt + gm ** 2))
    return out[0], out[1]


def check_biases(time: np.ndarray, b_a: np.ndarray, b_g: np.ndarray, spec, *, k: float = 4.0
                 ) -> list[IntegrityEvent]:
    """Estimated biases beyond k x the spec's 1-sigma (run-to-run plus in-run growth,
    :func:`bias_spec_sigma`).

    ``b_a``, ``b_g`` : (N, 3) estimates at the filter epochs [m/s^2], [rad/s]; ``spec`` an
    ImuErrorSpec (bias_sd, bias_psd or Gauss-Markov sd).
    """
    t = np.asarray(time, dtype=float)
    out = []
    sig_a, sig_g = bias_spec_sigma(t, spec)
    for name, est, sig, unit, scale in (
            ("accel", b_a, sig_a, "mg", 1e3 / 9.80665),
            ("gyro", b_g, sig_g, "deg/h", np.degrees(1.0) * 3600.0)):
        est = np.asarray(est, dtype=float)
        for i, axis in enumerate("xyz"):
            limit = k * sig[:, i]
            if not np.any(limit > 0):
                continue
            bad = np.abs(est[:, i]) > limit
            for a, b in _spans(bad):
                worst = float(np.max(np.abs(est[a:b + 1, i])))
                out.append(IntegrityEvent(
                    sensor="imu", channel=f"{name}_{axis}", t_start=float(t[a]), t_end=float(t[b]),
                    type="bias_beyond_spec", severity="warning", action="flagged",
                    samples=int(b - a + 1),
                    detail=f"estimated {name} bias {axis} up to {worst * scale:.4g} {unit}, beyond "
                           f"{k:g} x the spec's sigma ({limit[b] * scale:.4g} {unit} there): a "
                           "sensor fault, or a spec that is too optimistic"))
    return out


def check_nis_windows(innovations: Mapping[str, np.ndarray], *, window_s: float = 30.0,
                      p: float = 1e-6, min_ratio: float = 2.0) -> tuple[list[IntegrityEvent], dict]:
    """Windowed NIS per measurement type against chi-square(number of components).

    A window fails when its NIS is above the ``1 - p`` quantile and its mean per component
    at least ``min_ratio`` (a real filter's model is never exact: NIS 20-50 % above the
    ideal in manoeuvres is tuning, not a fault).

    Returns the events and, per type, the statistics (windows tested, failed, mean NIS per
    component of the accepted updates and its expected value 1).
    """
    out: list[IntegrityEvent] = []
    summary: dict = {}
    if not innovations or len(innovations.get("time", ())) == 0:
        return out, summary
    t = np.asarray(innovations["time"], dtype=float)
    kind = np.asarray(innovations["type"]).astype(str)
    nu = np.asarray(innovations["normalised"], dtype=float)
    acc = np.asarray(innovations["accepted"], dtype=bool)
    for name in sorted(set(kind.tolist())):
        sel = (kind == name) & acc & np.isfinite(nu)
        if not np.any(sel):
            continue
        tt, q = t[sel], nu[sel] ** 2
        edges = np.arange(tt[0], tt[-1] + window_s, window_s)
        idx = np.searchsorted(edges, tt, side="right") - 1
        sums = np.bincount(idx, weights=q, minlength=edges.size)
        counts = np.bincount(idx, minlength=edges.size)
        tested = counts > 0
        limit = np.where(tested, chi2_isf(p, np.maximum(counts, 1)), np.inf)
        failed = tested & (sums > limit) & (sums >= min_ratio * np.maximum(counts, 1))
        summary[name] = {"windows": int(tested.sum()), "failed_windows": int(failed.sum()),
                         "window_s": window_s, "mean_nis_per_component": float(np.mean(q)),
                         "expected": 1.0}
        for w in np.flatnonzero(failed):
            out.append(IntegrityEvent(
                sensor="filter", channel=name, t_start=float(edges[w]),
                t_end=float(edges[w] + window_s), type="nis_window", severity="warning",
                action="flagged", samples=int(counts[w]),
                detail=f"{name}: NIS {sums[w]:.1f} over {counts[w]} components in {window_s:g} s, "
                       f"above the chi-square {1 - p:g} quantile {limit[w]:.1f}: the filter's model "
                       "does not fit these measurements (a growing sensor fault or wrong noise)"))
    return out, summary


def check_covariance(time: np.ndarray, P_diag: np.ndarray, labels: Sequence[str] = ()
                     ) -> list[IntegrityEvent]:
    """Negative or non-finite variances at the filter epochs."""
    t = np.asarray(time, dtype=float)
    P = np.asarray(P_diag, dtype=float)
    bad = ~np.isfinite(P) | (P < 0.0)
    out = []
    for a, b in _spans(bad.any(axis=1)):
        cols = np.flatnonzero(bad[a:b + 1].any(axis=0))
        names = [labels[c] if c < len(labels) else str(c) for c in cols]
        out.append(IntegrityEvent(
            sensor="filter", channel="covariance", t_start=float(t[a]), t_end=float(t[b]),
            type="covariance", severity="error", action="flagged", samples=int(b - a + 1),
            detail="negative or non-finite variance of " + ", ".join(names)))
    return out


def status_bits(time: np.ndarray, *, gnss_accepted_time: np.ndarray | None = None,
                rejected_time: np.ndarray | None = None, filter_interval: float = 0.1,
                spans: Mapping[int, Sequence[tuple[float, float]]] | None = None) -> np.ndarray:
    """The status column (see :data:`STATUS_BITS`) at the output times.

    gnss_accepted_time : times of accepted GNSS updates (None: no GNSS, bit 1 not used);
    rejected_time : times of gated-out measurements; spans : bit -> [(t0, t1)] spans (bits 2,
    8, 16 from the events).
    """
    t = np.asarray(time, dtype=float)
    s = np.zeros(t.size, dtype=np.int64)
    if gnss_accepted_time is not None:
        g = np.sort(np.asarray(gnss_accepted_time, dtype=float))
        k = np.searchsorted(g, t, side="right") - 1
        last = np.where(k >= 0, g[np.maximum(k, 0)], -np.inf)
        s |= np.where(t - last > 2.0, 1, 0)
    if rejected_time is not None and len(rejected_time):
        r = np.sort(np.asarray(rejected_time, dtype=float))
        k = np.clip(np.searchsorted(r, t), 1, r.size - 1) if r.size > 1 else np.zeros(t.size, int)
        near = np.minimum(np.abs(t - r[k - 1 if r.size > 1 else 0]), np.abs(t - r[k]))
        s |= np.where(near <= 0.5 * filter_interval, 4, 0)
    for bit, windows in (spans or {}).items():
        for a, b in windows:
            s[(t >= a) & (t <= b)] |= int(bit)
    return s
