"""pyins' own closed-loop filter on insproc's simulated car logs, beside insproc's forward filter.

The peer figures of issue 13 were measured on a "comparable" log; this script puts pyins
(python-ins 1.0.1, import name ``pyins``, a test extra) on the very logs the forward-filter
tests use, so the comparison is made on the same data.

Logs (simulated exactly as tests/integration/test_forward.py does, through
tests/integration/filter_harness.simulate):

- ``car-consumer.yaml``, seeds 1..8: consumer MEMS IMU (rates, 100 Hz), 1 Hz GNSS at
  1.5 / 1.5 / 3 m and 0.1 m/s with a (0.5, -0.3, -1.2) m lever arm, two 60 s outages in turns
  (the simulator has already removed the GNSS epochs inside them);
- ``car-15min.yaml``, seed 1: tactical IMU (increments, 200 Hz), GNSS at 2 cm, same outages.

Filters, each started from the truth at the first IMU epoch with the initial sigmas of
test_forward.py (consumer: 1.5 m, 0.1 m/s, roll/pitch 1 deg, yaw 3 deg; tactical: 0.1 m,
0.05 m/s, 0.1 / 0.1 / 0.5 deg), GNSS position and velocity at every epoch after the start:

- ``pyins-15``: ``pyins.filters.run_feedback_filter`` with bias states only (9 + 3 + 3);
- ``pyins-33``: the same plus pyins' 3x3 scale-factor/misalignment matrix per triad
  (9 + 12 + 12: the diagonal is the scale factor, the off-diagonal the cross-coupling, the
  same 18 extra states as insproc's);
- ``insproc-15`` / ``insproc-33``: ``insproc.estimation.forward.run_forward`` with
  ``StateLayout.from_options()`` and with accelerometer and gyro scale factors and
  cross-couplings (as the "gnss" variant of test_consumer_car_with_vehicle_constraints_and_
  magnetometer), product defaults otherwise (0.1 s filter interval, chi-square gate).

Sensor models given to pyins, from the grade insproc uses (``load_grade``), in pyins' units
(SI root PSDs): white noise ``sqrt(noise_psd + q^2 dt / 12)`` (insproc's
``effective_noise_spec``: quantization folded into the noise), bias random constant of
``sqrt(bias_sd^2 + bias_gm_sd^2)``, bias random walk ``sqrt(bias_psd)`` (both grades have
random-walk in-run biases, which pyins models exactly; a Gauss-Markov axis would be given the
random walk ``sqrt(2 sigma^2 / tau)``), scale-factor sd on the diagonal and the largest
misalignment sd off the diagonal (what insproc's initial covariance uses).  GNSS sigmas are the
simulated ones (constant per log), set as pyins' diagonal R.

Conversions: insproc's ImuData (rates, or increments over (t[k-1], t[k]]) becomes pyins' Imu
frame with the same columns and ``pyins.strapdown.compute_increments_from_imu(imu, kind)``
(both use linearly varying rates between samples, or two-sample coning/sculling for
increments; both drop the first sample).  Both use NED and body FRD, and pyins'
``mat_from_rph`` (scipy 'xyz' extrinsic) is C_b_n, so attitudes pass through
``transform.mat_to_rph`` / ``mat_from_rph``; latitude and longitude are degrees in pyins.
The lever arm is pyins' ``imu_to_antenna_b`` (body frame, IMU to antenna), as insproc's l_ba_b.

Validation before the runs (recorded under ``validation`` in the JSON):

1. error-free IMU data of both logs (``imu.grade: none``): pyins' Integrator and insproc's
   strapdown from the truth over the first 60 s (at rest) and the first 180 s (start,
   acceleration, cruise and a 90 deg turn), against each other and against the truth;
2. noiseless GNSS (sigmas 0) on the same error-free logs: pyins' Position and NedVelocity
   innovations at the true state (with the lever arm and the IMU rate) must vanish.

Figures per log and filter: max horizontal error in each outage, horizontal RMS outside the
outages (excluding the 2 s after each, as test_forward.py), states, IMU epochs/s of the filter
call alone (wall clock; the machine is shared, so rates vary).

pyins is slow: its filter loop works on pandas rows once per propagation step, about 200 IMU
epochs/s on the consumer log at its default 0.1 s step (some 450 s per run on this 2-core
machine).  To keep the whole script within ~15 minutes, pyins propagates its covariance every
``--pyins-step`` seconds (default 1.0 s, the GNSS interval; pyins' documentation allows up to
about 1 s): 2,500-5,500 epochs/s on the consumer log and 6,000-11,000 on the tactical one,
so all eight consumer seeds and the tactical log take about 8 minutes on an idle machine
(``--pyins-seeds 1-4`` halves the pyins part when the machine is shared).  The step hardly
matters to pyins: pyins-33 on consumer seed 3 gives 19.55 / 55.01 m and 0.556 m RMS at
0.1 s, 19.43 / 55.02 m and 0.557 m at 1 s.  insproc runs on every seed, also with the same
1 s interval (``insproc-*-1s``, the like-for-like partner of ``pyins-*``) and with its
chi-square gate off (``insproc-*-nogate``; pyins has no gate), to show what those two
settings change.

Run: ``.venv/bin/python benchmarks/peers_pyins.py`` (writes benchmarks/peers_pyins.json,
prints the tables).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))

import pandas as pd
from pyins import error_model as p_error_model
from pyins import filters as p_filters
from pyins import inertial_sensor as p_sensor
from pyins import measurements as p_meas
from pyins import strapdown as p_strapdown
from pyins import transform as p_transform
from pyins.util import ACCEL_COLS, GYRO_COLS, RATE_COLS, TRAJECTORY_COLS

import insproc
from insproc import earth
from insproc.attitude import dcm_to_rotvec
from insproc.estimation.forward import FilterSettings, effective_noise_spec, run_forward
from insproc.estimation.states import StateLayout
from insproc.nav.mechanization import strapdown
from insproc.sensors.grades import load_grade
from tests.integration.filter_harness import outside, simulate, true_init

RESULTS = HERE / "peers_pyins.json"

LAYOUTS = {
    "15": StateLayout.from_options(),
    "33": StateLayout.from_options(accel_scale=True, gyro_scale=True, accel_cross_coupling=True,
                                   gyro_cross_coupling=True),
}

# initial sigmas of tests/integration/test_forward.py: position [m], velocity [m/s],
# roll/pitch [deg], yaw [deg]
INIT = {
    "consumer": (1.5, 0.1, 1.0, 3.0),
    "tactical": (0.1, 0.05, 0.1, 0.5),
}

LOGS = {"consumer": ("car-consumer.yaml", "consumer"), "tactical": ("car-15min.yaml", "tactical")}

EXCLUDE_AFTER_OUTAGE = 2.0   # s: the first two GNSS epochs after an outage pull the solution back


# ------------------------------------------------------------------------------------------
# conversions insproc <-> pyins


def pyins_imu(imu) -> pd.DataFrame:
    """insproc ImuData -> pyins Imu frame (same units, body FRD, indexed by time)."""
    return pd.DataFrame(np.hstack([imu.gyro, imu.accel]), index=pd.Index(imu.time, name="time"),
                        columns=GYRO_COLS + ACCEL_COLS)


def pyins_increments(imu) -> pd.DataFrame:
    return p_strapdown.compute_increments_from_imu(pyins_imu(imu), imu.kind)


def pyins_pva(traj, i: int = 0) -> pd.Series:
    """Row i of an insproc Trajectory as a pyins Pva (degrees, NED, roll/pitch/heading)."""
    rph = p_transform.mat_to_rph(traj.C_b_n[i])
    values = np.r_[np.degrees(traj.L_b[i]), np.degrees(traj.lambda_b[i]), traj.h_b[i],
                   traj.v_eb_n[i], rph]
    return pd.Series(values, index=TRAJECTORY_COLS, name=float(traj.time[i]))


def from_pyins(frame: pd.DataFrame) -> dict:
    """pyins Trajectory -> time and curvilinear position [rad, rad, m], NED velocity, C_b_n."""
    return {"time": frame.index.values.astype(float),
            "L": np.radians(frame["lat"].values), "lam": np.radians(frame["lon"].values),
            "h": frame["alt"].values, "v": frame[["VN", "VE", "VD"]].values,
            "C": p_transform.mat_from_rph(frame[["roll", "pitch", "heading"]].values)}


def constant_sigma(sig, what: str) -> np.ndarray:
    sig = np.asarray(sig, dtype=float)
    if not np.all(sig == sig[0]):
        raise SystemExit(f"{what}: the GNSS sigmas vary from epoch to epoch; pyins takes one R")
    return sig[0]


def pyins_gnss(scen, gnss, t_start: float) -> list:
    """pyins Position and NedVelocity measurements (GNSS epochs after the start)."""
    sel = gnss.time > t_start                       # as insproc: no update at the first epoch
    t = pd.Index(gnss.time[sel], name="time")
    pos = pd.DataFrame({"lat": np.degrees(gnss.L_a[sel]), "lon": np.degrees(gnss.lambda_a[sel]),
                        "alt": gnss.h_a[sel]}, index=t)
    vel = pd.DataFrame(gnss.v_ea_n[sel], index=t, columns=["VN", "VE", "VD"])
    lever = np.asarray(scen.gnss.l_ba_b, dtype=float)
    mp = p_meas.Position(pos, 1.0, lever)
    mp.R = np.diag(constant_sigma(gnss.sigma_r_n[sel], "position") ** 2)
    mv = p_meas.NedVelocity(vel, 1.0, lever)
    mv.R = np.diag(constant_sigma(gnss.sigma_v_n[sel], "velocity") ** 2)
    return [mp, mv]


def pyins_sensor_models(spec, dt: float, full: bool):
    """pyins EstimationModels (gyro, accel) from an insproc ImuErrorSpec."""
    eff = effective_noise_spec(spec, dt)
    out, record = [], {}
    for triad in ("gyro", "accel"):
        def g(name: str, source=spec, triad=triad) -> np.ndarray:
            return np.asarray(getattr(source, f"{triad}_{name}"), dtype=float)

        gm_sd, tau = g("bias_gm_sd"), g("bias_tau")
        gm = (gm_sd > 0) & np.isfinite(tau)
        walk_psd = np.where(gm, 2 * gm_sd ** 2 / np.where(gm, tau, 1.0), g("bias_psd"))
        kw = {"bias_sd": np.sqrt(g("bias_sd") ** 2 + gm_sd ** 2),
              "noise": np.sqrt(g("noise_psd", eff)),
              "bias_walk": np.sqrt(walk_psd)}
        if full:
            sm = np.full((3, 3), max(float(np.max(g("misalignment_sd"))), 1e-6))
            np.fill_diagonal(sm, np.maximum(g("scale_sd"), 1e-6))
            kw["scale_misal_sd"] = sm
        out.append(p_sensor.EstimationModel(**kw))
        record[triad] = {k: np.asarray(v).tolist() for k, v in kw.items()}
    return out[0], out[1], record


# ------------------------------------------------------------------------------------------
# figures


def horizontal_error(sol: dict, truth) -> np.ndarray:
    if sol["time"].shape != truth.time.shape or np.abs(sol["time"] - truth.time).max() > 1e-9:
        raise SystemExit("solution epochs differ from the truth epochs")
    dr = earth.llh_to_ned_offset(sol["L"], sol["lam"], sol["h"], truth.L_b, truth.lambda_b,
                                 truth.h_b)
    return np.hypot(dr[:, 0], dr[:, 1])


def figures(h: np.ndarray, t: np.ndarray, outages) -> dict:
    out = outside(t, [(a, b + EXCLUDE_AFTER_OUTAGE) for a, b in outages])
    return {"max_outage_m": [round(float(h[(t >= a) & (t <= b)].max()), 3) for a, b in outages],
            "rms_outside_m": round(float(np.sqrt(np.mean(h[out] ** 2))), 4)}


# ------------------------------------------------------------------------------------------
# the filters


def run_pyins(scen, sim, grade: str, full: bool, step: float) -> dict:
    spec = load_grade(grade)
    inc = pyins_increments(sim.imu)
    dt = float(np.median(np.diff(sim.imu.time)))
    gyro_model, accel_model, models = pyins_sensor_models(spec, dt, full)
    pos_sd, vel_sd, level_sd, az_sd = INIT[grade]
    pva0 = pyins_pva(sim.truth, 0)
    meas = pyins_gnss(scen, sim.gnss, sim.truth.time[0])
    n_states = 9 + gyro_model.n_states + accel_model.n_states
    t0 = time.perf_counter()
    res = p_filters.run_feedback_filter(pva0, pos_sd, vel_sd, level_sd, az_sd, inc,
                                        gyro_model, accel_model, meas, time_step=step)
    elapsed = time.perf_counter() - t0
    h = horizontal_error(from_pyins(res.trajectory), sim.truth)
    return {"states": n_states, **figures(h, sim.truth.time, scen.gnss.outages),
            "seconds": round(elapsed, 1), "epochs_per_s": round(len(inc) / elapsed),
            "time_step_s": step, "gating": False, "sensor_models": models,
            "gyro_estimate_end": res.gyro.iloc[-1].round(8).to_dict(),
            "accel_estimate_end": res.accel.iloc[-1].round(6).to_dict()}


def run_insproc(scen, sim, grade: str, layout: str, **kw) -> dict:
    pos_sd, vel_sd, level_sd, az_sd = INIT[grade]
    s = FilterSettings(spec=load_grade(grade), layout=LAYOUTS[layout], l_ba_b=scen.gnss.l_ba_b,
                       init_sigma_r_n=(pos_sd,) * 3, init_sigma_v_n=(vel_sd,) * 3,
                       init_sigma_euler=tuple(np.radians([level_sd, level_sd, az_sd])), **kw)
    t0 = time.perf_counter()
    res = run_forward(sim.imu, true_init(sim.truth), s, gnss=sim.gnss)
    elapsed = time.perf_counter() - t0
    tr = res.trajectory
    h = horizontal_error({"time": tr.time, "L": tr.L_b, "lam": tr.lambda_b, "h": tr.h_b},
                         sim.truth)
    m = res.stats["measurements"]
    return {"states": LAYOUTS[layout].size, **figures(h, sim.truth.time, scen.gnss.outages),
            "seconds": round(elapsed, 2), "epochs_per_s": round((len(sim.imu) - 1) / elapsed),
            "interval_s": s.interval, "gating": s.gate_probability is not None,
            "rejected": {k: m[k]["rejected"] for k in ("gnss_pos", "gnss_vel")}}


# ------------------------------------------------------------------------------------------
# validation of the conversions


def validate() -> dict:
    out = {}
    for key, (name, _grade) in LOGS.items():
        scen, sim = simulate(name, 1, imu={"grade": "none"},
                             gnss={"sigma": [0, 0, 0], "velocity_sigma": 0})
        assert sim.record["imu"]["errors"] is None
        truth, imu = sim.truth, sim.imu
        entry = {"imu": f"{imu.kind} at {1 / np.median(np.diff(imu.time)):.0f} Hz, error-free"}
        for span in (60.0, 180.0):
            n = int(np.searchsorted(truth.time, truth.time[0] + span, side="right"))
            part, ref = imu.take(slice(0, n)), truth.take(slice(0, n))
            ours = strapdown(part, true_init(ref))
            theirs = from_pyins(p_strapdown.Integrator(pyins_pva(ref, 0))
                                .integrate(pyins_increments(part)))
            if np.abs(theirs["time"] - ref.time).max() > 1e-9:
                raise SystemExit("pyins' integrator epochs differ from insproc's")
            d_pp = earth.llh_to_ned_offset(theirs["L"], theirs["lam"], theirs["h"],
                                           ours.L_b, ours.lambda_b, ours.h_b)
            d_pt = earth.llh_to_ned_offset(theirs["L"], theirs["lam"], theirs["h"],
                                           ref.L_b, ref.lambda_b, ref.h_b)
            d_it = earth.llh_to_ned_offset(ours.L_b, ours.lambda_b, ours.h_b,
                                           ref.L_b, ref.lambda_b, ref.h_b)
            att = np.linalg.norm(dcm_to_rotvec(theirs["C"] @ np.swapaxes(ours.C_b_n, 1, 2)), axis=1)
            entry[f"first_{span:.0f}s"] = {
                "pyins_vs_insproc_max_position_m": float(np.abs(d_pp).max()),
                "pyins_vs_insproc_max_horizontal_m": float(np.hypot(d_pp[:, 0], d_pp[:, 1]).max()),
                "pyins_vs_insproc_max_velocity_m_s": float(np.abs(theirs["v"] - ours.v_eb_n).max()),
                "pyins_vs_insproc_max_attitude_rad": float(att.max()),
                "pyins_vs_truth_max_position_m": float(np.abs(d_pt).max()),
                "insproc_vs_truth_max_position_m": float(np.abs(d_it).max()),
            }
        # GNSS measurement models of pyins at the true state, noiseless GNSS: z must vanish
        em = p_error_model.InsErrorModel(True)
        meas = pyins_gnss(scen, sim.gnss, truth.time[0])
        rate = imu.gyro if imu.kind == "rate" else imu.gyro / np.diff(imu.time, prepend=np.nan)[:, None]
        idx = np.searchsorted(truth.time, meas[0].data.index.values)
        if np.abs(truth.time[idx] - meas[0].data.index.values).max() > 1e-9:
            raise SystemExit("GNSS epochs are not IMU epochs")
        zp, zv, zp0 = [], [], []
        for i, tg in zip(idx, meas[0].data.index.values):
            pva = pd.concat([pyins_pva(truth, int(i)), pd.Series(rate[i], index=RATE_COLS)])
            zp.append(meas[0].compute_matrices(tg, pva, em)[0])
            zv.append(meas[1].compute_matrices(tg, pva, em)[0])
            zp0.append(p_transform.compute_lla_difference(pva[["lat", "lon", "alt"]],
                                                          meas[0].data.loc[tg]))
        entry["gnss_innovations_at_truth"] = {
            "epochs": len(idx),
            "position_max_m": float(np.abs(zp).max()),
            "velocity_max_m_s": float(np.abs(zv).max()),
            "position_max_without_lever_arm_m": float(np.abs(zp0).max()),
        }
        out[key] = entry
    worst = max(e[f"first_{s}s"]["pyins_vs_insproc_max_position_m"]
                for e in out.values() for s in (60, 180))
    worst_z = max(e["gnss_innovations_at_truth"]["position_max_m"] for e in out.values())
    worst_v = max(e["gnss_innovations_at_truth"]["velocity_max_m_s"] for e in out.values())
    out["passed"] = bool(worst < 0.01 and worst_z < 0.01 and worst_v < 0.01)
    return out


# ------------------------------------------------------------------------------------------


def parse_seeds(text: str) -> list[int]:
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if "-" in part:
            a, b = part.split("-")
            seeds.extend(range(int(a), int(b) + 1))
        else:
            seeds.append(int(part))
    return seeds


def fmt_row(label: str, r: dict | None) -> str:
    if r is None:
        return f"  {label:<20} {'(not run)':>32}"
    mx = " / ".join(f"{x:6.2f}" for x in r["max_outage_m"])
    return (f"  {label:<20} {r['states']:>3}  {mx:>17}  {r['rms_outside_m']:>8.3f}"
            f"  {r['epochs_per_s']:>9,}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-8", help="consumer-log seeds for insproc (default 1-8)")
    ap.add_argument("--pyins-seeds", default="1-8",
                    help="consumer-log seeds pyins runs on (default 1-8; 'none' for none)")
    ap.add_argument("--pyins-step", type=float, default=1.0,
                    help="pyins' covariance propagation step [s] (default 1.0; its own default 0.1)")
    ap.add_argument("--no-tactical", action="store_true", help="skip the tactical car-15min log")
    ap.add_argument("-o", "--output", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    seeds = parse_seeds(args.seeds)
    pyins_seeds = [] if args.pyins_seeds == "none" else parse_seeds(args.pyins_seeds)
    wall0 = time.perf_counter()

    print("validating the conversions (error-free logs) ...", flush=True)
    validation = validate()
    for key in LOGS:
        v = validation[key]
        print(f"  {key:<9} {v['imu']}: pyins vs insproc strapdown, max position difference "
              f"{v['first_60s']['pyins_vs_insproc_max_position_m']:.1e} m (60 s), "
              f"{v['first_180s']['pyins_vs_insproc_max_position_m']:.1e} m (180 s); "
              f"attitude {v['first_180s']['pyins_vs_insproc_max_attitude_rad']:.1e} rad; GNSS "
              f"innovations at the truth {v['gnss_innovations_at_truth']['position_max_m']:.1e} m, "
              f"{v['gnss_innovations_at_truth']['velocity_max_m_s']:.1e} m/s (without the lever arm "
              f"{v['gnss_innovations_at_truth']['position_max_without_lever_arm_m']:.2f} m)")
    if not validation["passed"]:
        print("validation FAILED: the conversions do not agree to centimetres", file=sys.stderr)
        return 1

    # warm insproc's compiled kernels (loaded from the cache) outside the timings
    scen, sim = simulate("car-consumer.yaml", 1)
    small = sim.imu.take(slice(0, 3000))
    run_forward(small, true_init(sim.truth), FilterSettings(spec=load_grade("consumer"),
                                                            layout=LAYOUTS["33"]), gnss=sim.gnss)

    jobs = [("consumer", s) for s in seeds]
    if not args.no_tactical:
        jobs.append(("tactical", 1))
    logs = []
    for key, seed in jobs:
        name, grade = LOGS[key]
        scen, sim = simulate(name, seed)
        entry = {"log": name, "seed": seed, "grade": grade, "imu_kind": sim.imu.kind,
                 "imu_epochs": len(sim.imu) - 1, "duration_s": float(sim.truth.duration),
                 "gnss_epochs": len(sim.gnss), "outages_s": [list(w) for w in scen.gnss.outages],
                 "gnss_removed_by_outages": sim.record["gnss"]["removed_by_outages"],
                 "filters": {}}
        for lay in ("15", "33"):
            entry["filters"][f"insproc-{lay}"] = run_insproc(scen, sim, grade, lay)
            entry["filters"][f"insproc-{lay}-nogate"] = run_insproc(scen, sim, grade, lay,
                                                                    gate_probability=None)
            entry["filters"][f"insproc-{lay}-1s"] = run_insproc(scen, sim, grade, lay,
                                                                interval=args.pyins_step)
        if key == "tactical" or seed in pyins_seeds:
            for lay, full in (("15", False), ("33", True)):
                print(f"  pyins-{lay} on {name} seed {seed} ...", flush=True)
                entry["filters"][f"pyins-{lay}"] = run_pyins(scen, sim, grade, full,
                                                             args.pyins_step)
        logs.append(entry)
        f = entry["filters"]
        print(f"{name} seed {seed}: " + ", ".join(
            f"{k} {'/'.join(f'{x:.1f}' for x in v['max_outage_m'])} m, rms {v['rms_outside_m']:.3f}"
            for k, v in f.items() if not k.endswith(("nogate", "1s"))), flush=True)

    # summary over the consumer seeds that every filter ran on
    summary = {}
    cons = [e for e in logs if e["grade"] == "consumer"]
    for fname in sorted({k for e in cons for k in e["filters"]}):
        rows = [e["filters"][fname] for e in cons if fname in e["filters"]]
        mx = np.array([r["max_outage_m"] for r in rows])
        summary[fname] = {"seeds": [e["seed"] for e in cons if fname in e["filters"]],
                          "median_max_outage_m": np.round(np.median(mx, axis=0), 3).tolist(),
                          "mean_max_outage_m": np.round(mx.mean(axis=0), 3).tolist(),
                          "median_rms_outside_m": round(float(np.median(
                              [r["rms_outside_m"] for r in rows])), 4)}
    common = sorted(set.intersection(*[set(v["seeds"]) for v in summary.values()])) if summary else []
    paired = {}
    for fname in summary:
        rows = [e["filters"][fname] for e in cons if e["seed"] in common]
        if rows:
            mx = np.array([r["max_outage_m"] for r in rows])
            paired[fname] = {"median_max_outage_m": np.round(np.median(mx, axis=0), 3).tolist(),
                             "median_rms_outside_m": round(float(np.median(
                                 [r["rms_outside_m"] for r in rows])), 4)}

    result = {
        "description": "pyins (python-ins) closed-loop filter vs insproc's forward filter on "
                       "insproc's simulated car logs (issue 13 peers); errors at the IMU, "
                       "max horizontal error in each GNSS outage and horizontal RMS outside the "
                       f"outages excluding {EXCLUDE_AFTER_OUTAGE:g} s after each",
        "command": "python benchmarks/peers_pyins.py " + " ".join(argv if argv is not None
                                                                  else sys.argv[1:]),
        "versions": {"insproc": getattr(insproc, "__version__", None),
                     "pyins": _dist_version("python-ins"), "numpy": np.__version__,
                     "pandas": pd.__version__, "python": platform.python_version()},
        "machine": {"cpus": os.cpu_count(), "load_average_at_end": list(os.getloadavg())},
        "settings": {"pyins_time_step_s": args.pyins_step, "pyins_seeds": pyins_seeds,
                     "insproc_seeds": seeds, "initial_sigmas": INIT,
                     "insproc_layouts": {k: [list(b) for b in v.blocks] for k, v in LAYOUTS.items()}},
        "validation": validation,
        "logs": logs,
        "summary_consumer": summary,
        "summary_consumer_common_seeds": {"seeds": common, "filters": paired},
        "wall_s": round(time.perf_counter() - wall0, 1),
    }
    args.output.write_text(json.dumps(result, indent=1) + "\n")

    print()
    print(f"  {'filter':<20} {'n':>3}  {'max in outages m':>17}  {'RMS out':>8}  {'epochs/s':>9}")
    order = ["pyins-15", "pyins-33", "insproc-15", "insproc-33", "insproc-15-nogate",
             "insproc-33-nogate", "insproc-15-1s", "insproc-33-1s"]
    for e in logs:
        print(f"{e['log']} seed {e['seed']} ({e['grade']}, {e['imu_kind']}, "
              f"{e['imu_epochs']:,} epochs)")
        for k in order:
            if k in e["filters"] or k.startswith("insproc"):
                print(fmt_row(k, e["filters"].get(k)))
    if common:
        print(f"consumer, median over the seeds every filter ran on ({common}):")
        for k in order:
            if k in paired:
                p = paired[k]
                print(f"  {k:<20}      {' / '.join(f'{x:6.2f}' for x in p['median_max_outage_m']):>17}"
                      f"  {p['median_rms_outside_m']:>8.3f}")
    for k in order:
        if k in summary and summary[k]["seeds"] != common:
            p = summary[k]
            print(f"  {k:<20} median over seeds {p['seeds']}: "
                  f"{' / '.join(f'{x:.2f}' for x in p['median_max_outage_m'])} m, "
                  f"RMS {p['median_rms_outside_m']:.3f} m")
    print(f"wrote {args.output.relative_to(REPO) if args.output.is_relative_to(REPO) else args.output}"
          f" ({result['wall_s']:.0f} s)")
    return 0


def _dist_version(name: str) -> str | None:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(name)
    except PackageNotFoundError:
        return None


if __name__ == "__main__":
    sys.exit(main())
