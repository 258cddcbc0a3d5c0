"""insproc benchmarks: speed and memory, written to benchmarks/results.json.

Each case runs in its own Python process so that its peak resident memory (ru_maxrss of the
child) belongs to it alone.  Times are wall-clock, best of ``--repeat`` runs, with the numba
kernels already compiled (a warm-up call per process; the on-disk cache makes it cheap).

Cases
-----
strapdown   NED strapdown only, 1 h at 200 Hz (720,000 epochs), from an ImuData in memory
csv_read    reading the same log from its canonical CSV (MB/s)
run_cli     the whole `insproc run` process on that CSV: read, integrate, write trajectory.csv
simulate    a 1-hour 200 Hz car scenario with tactical-grade IMU errors and 1 Hz GNSS
forward     the forward filter on that log, 15 and 21 states, GNSS position and velocity
run_filter_cli  the whole `insproc run` process with the filter on that log as CSV files
                (forward filter only, --no-smooth)
smoother    4 h at 200 Hz, 10 Hz filter epochs, 21 states: forward pass into the disk store,
            RTS backward pass and the smoothed IMU-rate trajectory made chunk by chunk (and
            written to CSV, timed apart); peak RSS of the whole process
batch       the whole `insproc batch` process on 50 simulated 26-s car logs (100 Hz, 1 Hz GNSS,
            RTS, truth as the reference, --no-plots), on 1 and 2 local worker processes:
            logs/min and the scaling efficiency (rate with 2 / (2 x rate with 1))
run_4h_truth  the whole `insproc run` process on the 4-hour log as CSV files (imu, gnss,
            truth of `insproc simulate`), RTS, --truth and the report with figures; and the
            same with --no-plots: wall time and peak RSS (figures_/no_plots_peak_rss_mb)
bombs       `insproc run`, `check` and `inspect` on each hostile input (tests/bombs.py): exit
            status and peak RSS of each process (the bound: 200 MB)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DATA = HERE / "data"
RESULTS = HERE / "results.json"
RATE_HZ = 200.0
DURATION_S = 3600.0


def synthetic_imu(n: int):
    """A 200 Hz IMU record of a vehicle at 45 deg latitude: gravity, Earth rate, manoeuvres."""
    import numpy as np

    from insproc.timeseries import ImuData

    rng = np.random.default_rng(1)
    t = 243000.0 + np.arange(n) / RATE_HZ
    w = 0.05 * np.sin(2 * np.pi * t[:, None] / np.array([37.0, 53.0, 71.0])) + rng.normal(0, 1e-3, (n, 3))
    f = 0.5 * np.sin(2 * np.pi * t[:, None] / np.array([29.0, 41.0, 61.0])) + rng.normal(0, 1e-2, (n, 3))
    f[:, 2] -= 9.806
    return ImuData(time=t, gyro=w, accel=f, kind="rate")


def ensure_log() -> Path:
    from insproc.io.csv import write_imu

    DATA.mkdir(exist_ok=True)
    path = DATA / "imu_1h_200hz.csv"
    if not path.exists():
        write_imu(synthetic_imu(int(RATE_HZ * DURATION_S) + 1), path)
    return path


def case_strapdown(repeat: int) -> dict:
    import numpy as np

    from insproc.nav.mechanization import NavState, strapdown

    imu = synthetic_imu(int(RATE_HZ * DURATION_S) + 1)
    init = NavState(imu.time[0], np.radians(45.0), 0.1, 100.0, np.zeros(3), np.eye(3))
    strapdown(imu.take(slice(0, 1000)), init)  # compile / load the cache
    best = min(_timed(lambda: strapdown(imu, init)) for _ in range(repeat))
    return {"epochs": len(imu) - 1, "seconds": best, "epochs_per_s": (len(imu) - 1) / best}


def case_csv_read(repeat: int) -> dict:
    from insproc.io.csv import read_imu

    path = ensure_log()
    size = path.stat().st_size
    best = min(_timed(lambda: read_imu(path)) for _ in range(repeat))
    return {"bytes": size, "seconds": best, "mb_per_s": size / 1e6 / best}


def case_run_cli(repeat: int) -> dict:
    import numpy as np  # noqa: F401  (imported to match the other cases' baseline)

    path = ensure_log()
    out = DATA / "run_out"
    cmd = [sys.executable, "-m", "insproc.cli.main", "run", "--imu", str(path), "-o", str(out),
           "--init-pos", "45,5.7,100", "--init-att", "0,0,0", "--overwrite", "--quiet"]
    subprocess.run(cmd, check=True, capture_output=True)  # warm the numba cache
    best = min(_timed(lambda: subprocess.run(cmd, check=True, capture_output=True)) for _ in range(repeat))
    return {"seconds": best, "epochs": int(RATE_HZ * DURATION_S), "epochs_per_s": RATE_HZ * DURATION_S / best}


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def case_simulate(repeat: int) -> dict:
    """1 h at 200 Hz: the car-15min scenario driven four times, tactical IMU errors, GNSS."""
    import yaml

    from insproc.cli.common import scenario_error_loader
    from insproc.pipeline.scenario import resolve_scenario, run_scenario

    data = yaml.safe_load((HERE.parent / "configs" / "scenarios" / "car-15min.yaml").read_text())
    data["segments"] = data["segments"] * 4
    data["gnss"]["outages"] = []
    scen = resolve_scenario(data)
    run_scenario(resolve_scenario({**data, "segments": data["segments"][:2]}),
                 load_errors=scenario_error_loader)  # compile
    timings = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = run_scenario(scen, load_errors=scenario_error_loader)
        timings.append(time.perf_counter() - t0)
    return {"seconds": min(timings), "epochs": len(res.imu), "duration_s": res.truth.duration,
            "epochs_per_s": len(res.imu) / min(timings)}


def _hour_scenario():
    import yaml

    from insproc.cli.common import scenario_error_loader
    from insproc.pipeline.scenario import resolve_scenario, run_scenario

    data = yaml.safe_load((HERE.parent / "configs" / "scenarios" / "car-15min.yaml").read_text())
    data["segments"] = data["segments"] * 4
    data["gnss"]["outages"] = []
    scen = resolve_scenario(data)
    return scen, run_scenario(scen, load_errors=scenario_error_loader)


def case_forward(repeat: int) -> dict:
    """Forward filter, 1 h at 200 Hz with 1 Hz GNSS: 15 states and 21 (+ scale factors)."""
    from insproc.estimation.forward import FilterSettings, run_forward
    from insproc.estimation.states import StateLayout
    from insproc.nav.mechanization import NavState
    from insproc.sensors.grades import load_grade

    scen, sim = _hour_scenario()
    tr = sim.truth
    init = NavState(tr.time[0], tr.L_b[0], tr.lambda_b[0], tr.h_b[0], tr.v_eb_n[0], tr.C_b_n[0])
    out = {"epochs": len(sim.imu), "gnss_epochs": len(sim.gnss)}
    for name, layout in (("15", StateLayout.from_options()),
                         ("21", StateLayout.from_options(accel_scale=True, gyro_scale=True))):
        s = FilterSettings(spec=load_grade("tactical"), layout=layout, l_ba_b=scen.gnss.l_ba_b)
        run_forward(sim.imu.take(slice(0, 2000)), init, s, gnss=sim.gnss)  # compile
        best = min(_timed(lambda: run_forward(sim.imu, init, s, gnss=sim.gnss)) for _ in range(repeat))
        out[f"states_{name}_seconds"] = best
        out[f"states_{name}_epochs_per_s"] = len(sim.imu) / best
    return out


def case_run_filter_cli(repeat: int) -> dict:
    """The whole `insproc run` process with the filter on the 1-hour log (CSV in and out)."""
    from insproc.io.csv import write_gnss, write_imu

    imu_path, gnss_path = DATA / "sim_imu_1h.csv", DATA / "sim_gnss_1h.csv"
    scen, sim = _hour_scenario()
    if not imu_path.exists() or not gnss_path.exists():
        write_imu(sim.imu, imu_path)
        write_gnss(sim.gnss, gnss_path)
    tr = sim.truth
    import numpy as np

    e = np.degrees(tr.euler()[0])
    out = DATA / "run_filter_out"
    cmd = [sys.executable, "-m", "insproc.cli.main", "run", "--imu", str(imu_path), "--gnss", str(gnss_path),
           "--imu-grade", "tactical", "--lever-arm", ",".join(str(x) for x in scen.gnss.l_ba_b),
           "--init-pos", f"{np.degrees(tr.L_b[0])},{np.degrees(tr.lambda_b[0])},{tr.h_b[0]}",
           "--init-att", ",".join(str(x) for x in e), "-o", str(out), "--overwrite", "--quiet",
           "--no-smooth"]
    subprocess.run(cmd, check=True, capture_output=True)
    best = min(_timed(lambda: subprocess.run(cmd, check=True, capture_output=True)) for _ in range(repeat))
    return {"seconds": best, "epochs": len(sim.imu), "epochs_per_s": len(sim.imu) / best}


def _four_hour_log() -> Path:
    """The 4-hour scenario (car-15min driven 16 times), simulated once in its own process."""
    path = DATA / "sim_4h.npz"
    if not path.exists():
        DATA.mkdir(exist_ok=True)
        code = (
            "import sys, yaml, numpy as np\n"
            "from insproc.cli.common import scenario_error_loader\n"
            "from insproc.pipeline.scenario import resolve_scenario, run_scenario\n"
            f"data = yaml.safe_load(open({str(HERE.parent / 'configs' / 'scenarios' / 'car-15min.yaml')!r}).read())\n"
            "data['segments'] = data['segments'] * 16\n"
            "data['gnss']['outages'] = []\n"
            "data['imu']['rate'] = '200 Hz'\n"
            "scen = resolve_scenario(data)\n"
            "sim = run_scenario(scen, 1, load_errors=scenario_error_loader)\n"
            "tr, g = sim.truth, sim.gnss\n"
            "np.savez(sys.argv[1], t=sim.imu.time, gyro=sim.imu.gyro, accel=sim.imu.accel,\n"
            "         kind=sim.imu.kind, gt=g.time, L=g.L_a, lam=g.lambda_a, h=g.h_a, sr=g.sigma_r_n,\n"
            "         v=g.v_ea_n, sv=g.sigma_v_n, l_ba=np.array(scen.gnss.l_ba_b),\n"
            "         init=np.r_[tr.time[0], tr.L_b[0], tr.lambda_b[0], tr.h_b[0], tr.v_eb_n[0],\n"
            "                    tr.C_b_n[0].ravel()])\n")
        subprocess.run([sys.executable, "-c", code, str(path)], check=True)
    return path


def case_smoother(repeat: int) -> dict:
    """Forward pass into the disk store, RTS, smoothed trajectory: 4 h at 200 Hz, 21 states."""
    import shutil

    import numpy as np

    from insproc.estimation.forward import FilterSettings, run_forward
    from insproc.estimation.states import StateLayout
    from insproc.io.csv import write_trajectory
    from insproc.io.store import DiskStore
    from insproc.nav.mechanization import NavState
    from insproc.pipeline.run import smooth_run
    from insproc.sensors.grades import load_grade
    from insproc.timeseries import GnssData, ImuData

    z = np.load(_four_hour_log())
    imu = ImuData(time=z["t"], gyro=z["gyro"], accel=z["accel"], kind=str(z["kind"]))
    gnss = GnssData(time=z["gt"], L_a=z["L"], lambda_a=z["lam"], h_a=z["h"], sigma_r_n=z["sr"],
                    v_ea_n=z["v"], sigma_v_n=z["sv"])
    i = z["init"]
    init = NavState(i[0], i[1], i[2], i[3], i[4:7].copy(), i[7:16].reshape(3, 3).copy())
    layout = StateLayout.from_options(accel_scale=True, gyro_scale=True)
    s = FilterSettings(spec=load_grade("tactical"), layout=layout, l_ba_b=tuple(z["l_ba"]),
                       interval=0.1)
    folder = DATA / "store_4h"
    warm = DiskStore(folder)
    run_forward(imu.take(slice(0, 4000)), init, s, gnss=gnss, store=warm, keep_trajectory=False)
    smooth_run(warm, imu.take(slice(0, 4000)), layout, coning_sculling=True, hold_height=False)
    best = {}
    traj = stats = None
    for _ in range(max(1, min(repeat, 2))):
        del traj, stats
        shutil.rmtree(folder, ignore_errors=True)
        store = DiskStore(folder)
        t0 = time.perf_counter()
        res = run_forward(imu, init, s, gnss=gnss, store=store, keep_trajectory=False)
        t1 = time.perf_counter()
        _, traj, stats, _ = smooth_run(store, imu, layout, coning_sculling=True, hold_height=False,
                                       increments=res.increments)
        del res
        n_out = sum(len(c) for c in traj.chunks())
        t2 = time.perf_counter()
        for key, value in (("forward_s", t1 - t0), ("smoother_s", t2 - t1),
                           ("backward_s", stats["backward_s"])):
            best[key] = min(best.get(key, np.inf), value)
    t3 = time.perf_counter()
    write_trajectory(traj, DATA / "smoothed_4h.csv")
    best["write_csv_s"] = time.perf_counter() - t3
    store_bytes = sum(p.stat().st_size for p in folder.iterdir())
    shutil.rmtree(folder, ignore_errors=True)
    (DATA / "smoothed_4h.csv").unlink()
    return {**best, "epochs": len(imu), "filter_epochs": stats["epochs"], "states": layout.size,
            "trajectory_samples": n_out, "store_mb": store_bytes / 2**20,
            "forward_epochs_per_s": len(imu) / best["forward_s"],
            "smoother_over_forward": best["smoother_s"] / best["forward_s"]}


def _four_hour_csv() -> Path:
    """The 4-hour log of case_smoother as `insproc simulate` writes it (imu.csv, gnss.csv,
    truth.csv at 200 Hz), made once."""
    import yaml

    folder = DATA / "sim_4h_csv"
    if (folder / "truth.csv").exists():
        return folder
    DATA.mkdir(exist_ok=True)
    data = yaml.safe_load((HERE.parent / "configs" / "scenarios" / "car-15min.yaml").read_text())
    data["segments"] = data["segments"] * 16
    data["gnss"]["outages"] = []
    data["imu"]["rate"] = "200 Hz"

    class _NoAliases(yaml.SafeDumper):     # run configs refuse YAML aliases
        def ignore_aliases(self, _data):
            return True

    scenario = DATA / "car-4h.yaml"
    scenario.write_text(yaml.dump(data, Dumper=_NoAliases))
    subprocess.run([sys.executable, "-m", "insproc.cli.main", "simulate", str(scenario), "-o",
                    str(folder), "--seed", "1", "--overwrite", "--quiet"], check=True)
    return folder


def _child_peak(cmd: list[str]) -> tuple[float, float]:
    """Wall time [s] and peak RSS [MB] of a command (ru_maxrss of the largest process of its
    tree, measured in a wrapper so that no other child of this process counts)."""
    code = ("import resource, subprocess, sys, time\n"
            "t0 = time.perf_counter()\n"
            "subprocess.run(sys.argv[1:], check=True, capture_output=True)\n"
            "print(time.perf_counter() - t0, "
            "resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0)\n")
    proc = subprocess.run([sys.executable, "-c", code, *cmd], check=True, capture_output=True,
                          text=True)
    seconds, peak = (float(x) for x in proc.stdout.split())
    return seconds, peak


def case_run_4h_truth(repeat: int) -> dict:
    """`insproc run` on the 4-hour 200 Hz log with RTS and --truth: the report with figures,
    and the same with --no-plots (wall time and peak RSS of each; one run each)."""
    import shutil

    folder = _four_hour_csv()
    out = DATA / "run_4h_out"
    cmd = [sys.executable, "-m", "insproc.cli.main", "run", "--imu", str(folder / "imu.csv"),
           "--gnss", str(folder / "gnss.csv"), "--imu-grade", "tactical",
           "--lever-arm", "0.5,-0.3,-1.2", "--truth", str(folder / "truth.csv"),
           "-o", str(out), "--overwrite", "--quiet"]
    seconds, peak = _child_peak(cmd)
    with open(out / "trajectory.csv", "rb") as fh:
        rows = sum(1 for _ in fh) - 1
    no_plots_s, no_plots_peak = _child_peak(cmd + ["--no-plots"])
    shutil.rmtree(out, ignore_errors=True)
    return {"seconds": seconds, "figures_peak_rss_mb": peak, "no_plots_seconds": no_plots_s,
            "no_plots_peak_rss_mb": no_plots_peak, "trajectory_rows": rows,
            "duration_s": 4 * 3600.0}


BATCH_LOGS = 50
BATCH_SCENARIO = """\
name: batch-car
seed: 1
start: {time: 0 s, position: [51.5, -0.1, 50], heading: 30 deg, speed: 0 m/s}
platform: car
imu: {rate: 100 Hz, kind: increment, grade: tactical}
gnss: {rate: 1 Hz, lever_arm: [0.5, -0.3, -1.2], sigma: [0.02, 0.02, 0.04], velocity_sigma: 0.02 m/s}
segments:
  - stationary: {duration: 8 s}
  - accelerate: {speed: 8 m/s, acceleration: 1.0 m/s^2}
  - turn: {angle: 90 deg, rate: 15 deg/s}
  - cruise: {duration: 3 s}
"""


def _batch_fleet() -> Path:
    """50 short simulated car logs (one folder each, as `insproc simulate` writes), made once."""
    import yaml

    from insproc.cli.common import scenario_error_loader
    from insproc.io.csv import write_gnss, write_imu, write_trajectory
    from insproc.pipeline.scenario import resolve_scenario, run_scenario

    root = DATA / "batch_logs"
    scen = resolve_scenario(yaml.safe_load(BATCH_SCENARIO))
    for k in range(BATCH_LOGS):
        folder = root / f"car-{k:02d}"
        if (folder / "truth.csv").exists():
            continue
        folder.mkdir(parents=True, exist_ok=True)
        sim = run_scenario(scen, k + 1, load_errors=scenario_error_loader)
        write_imu(sim.imu, folder / "imu.csv")
        write_gnss(sim.gnss, folder / "gnss.csv")
        write_trajectory(sim.truth, folder / "truth.csv")
    (DATA / "batch_base.yaml").write_text("imu: {grade: tactical}\ngnss: {lever_arm: [0.5, -0.3, -1.2]}\n")
    return root


def case_batch(repeat: int) -> dict:
    """`insproc batch` on 50 short logs with 1 and 2 worker processes (each run redoes every log)."""
    import shutil
    import statistics

    logs = _batch_fleet()
    out: dict = {"logs": BATCH_LOGS, "log_duration_s": 26.0, "cpus": os.cpu_count()}
    for workers in (1, 2):
        outroot = DATA / f"batch_out_{workers}"
        cmd = [sys.executable, "-m", "insproc.cli.main", "batch", str(logs), "--config",
               str(DATA / "batch_base.yaml"), "-o", str(outroot), "--jobs", str(workers),
               "--no-plots", "--force", "--quiet", "--json"]
        best, doc = None, None
        for _ in range(max(1, repeat)):
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, check=True, capture_output=True, text=True)
            seconds = time.perf_counter() - t0
            if best is None or seconds < best:
                best, doc = seconds, json.loads(proc.stdout)
        assert doc["counts"]["ok"] == BATCH_LOGS, doc["counts"]
        shutil.rmtree(outroot, ignore_errors=True)
        walls = [r["wall_s"] for r in doc["logs"]]
        out[f"workers_{workers}_seconds"] = best
        out[f"workers_{workers}_logs_per_min"] = 60.0 * BATCH_LOGS / best
        out[f"workers_{workers}_median_log_s"] = statistics.median(walls)
        out[f"workers_{workers}_first_log_s"] = max(walls)  # a fresh worker: imports, kernel cache
    out["scaling_efficiency"] = out["workers_2_logs_per_min"] / (2 * out["workers_1_logs_per_min"])
    return out


def case_bombs(repeat: int) -> dict:
    """Peak RSS [MB] and exit status of run, check and inspect on each hostile input of the
    issue (tests/bombs.py: gzip of blank lines, sparse 2 GiB, FIFO, /dev/zero, MCAP chunks
    declaring or inflating to 2 GiB), each in its own process (wait4)."""
    sys.path.insert(0, str(HERE.parent))
    from tests import bombs

    folder = DATA / "bombs"
    built = bombs.build(folder / "in")
    out: dict = {}
    for name, path in sorted(built.items()):
        for cmd in bombs.COMMANDS:
            t0 = time.perf_counter()
            rc, _err, peak = bombs.run_measured(bombs.command(cmd, path, folder / "out"), folder)
            out[f"{name}_{cmd}"] = {"exit": rc, "peak_rss_mb": round(peak, 1),
                                    "seconds": round(time.perf_counter() - t0, 2)}
    out["max_peak_rss_mb"] = max(v["peak_rss_mb"] for v in out.values())
    return out


CASES = {"strapdown": case_strapdown, "csv_read": case_csv_read, "run_cli": case_run_cli,
         "simulate": case_simulate, "forward": case_forward, "run_filter_cli": case_run_filter_cli,
         "smoother": case_smoother, "batch": case_batch,
         "bombs": case_bombs, "run_4h_truth": case_run_4h_truth}


def run_case_in_child(name: str, repeat: int) -> dict:
    """Run one case in a fresh interpreter; it reports its own peak RSS."""
    os.sync()  # flush the previous case's output files, so their write-back does not compete
    proc = subprocess.run([sys.executable, __file__, "--case", name, "--repeat", str(repeat)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"benchmark {name} failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--case", choices=sorted(CASES))
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    if args.case:
        result = CASES[args.case](args.repeat)
        # run_cli measures the insproc process it starts; the others measure themselves.
        who = resource.RUSAGE_CHILDREN if args.case in ("run_cli", "run_filter_cli", "batch") else resource.RUSAGE_SELF
        result["peak_rss_mb"] = resource.getrusage(who).ru_maxrss / 1024.0
        print(json.dumps(result))
        return

    ensure_log()
    results = {name: run_case_in_child(name, args.repeat) for name in CASES}
    results["_machine"] = {"python": platform.python_version(), "cpus": os.cpu_count(),
                           "platform": platform.platform(),
                           "date": time.strftime("%Y-%m-%d %H:%M:%S")}
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    print(f"{'case':<12} {'seconds':>9} {'rate':>22} {'peak RSS':>10}")
    s = results["strapdown"]
    print(f"{'strapdown':<12} {s['seconds']:9.3f} {s['epochs_per_s']:16,.0f} ep/s {s['peak_rss_mb']:8.0f} MB")
    c = results["csv_read"]
    print(f"{'csv_read':<12} {c['seconds']:9.3f} {c['mb_per_s']:18,.1f} MB/s {c['peak_rss_mb']:8.0f} MB")
    r = results["run_cli"]
    print(f"{'run_cli':<12} {r['seconds']:9.3f} {r['epochs_per_s']:16,.0f} ep/s {r['peak_rss_mb']:8.0f} MB")
    m = results["simulate"]
    print(f"{'simulate':<12} {m['seconds']:9.3f} {m['epochs_per_s']:16,.0f} ep/s {m['peak_rss_mb']:8.0f} MB")
    f = results["forward"]
    for k in ("15", "21"):
        print(f"{'forward ' + k:<12} {f[f'states_{k}_seconds']:9.3f} {f[f'states_{k}_epochs_per_s']:16,.0f} ep/s "
              f"{f['peak_rss_mb']:8.0f} MB")
    c2 = results["run_filter_cli"]
    print(f"{'run+filter':<12} {c2['seconds']:9.3f} {c2['epochs_per_s']:16,.0f} ep/s {c2['peak_rss_mb']:8.0f} MB")
    m = results["smoother"]
    print(f"{'forward 4 h':<12} {m['forward_s']:9.3f} {m['forward_epochs_per_s']:16,.0f} ep/s {m['peak_rss_mb']:8.0f} MB")
    print(f"{'smoother 4 h':<12} {m['smoother_s']:9.3f} {m['smoother_over_forward']:17.2f} x fwd "
          f"(backward {m['backward_s']:.2f} s; store {m['store_mb']:.0f} MB; CSV write {m['write_csv_s']:.1f} s)")
    b = results["batch"]
    print(f"{'batch 50':<12} {b['workers_1_seconds']:9.3f} {b['workers_1_logs_per_min']:14,.1f} logs/min "
          f"(1 worker); {b['workers_2_seconds']:.3f} s, {b['workers_2_logs_per_min']:,.1f} logs/min "
          f"(2 workers); scaling efficiency {b['scaling_efficiency']:.2f}")
    r4 = results["run_4h_truth"]
    print(f"{'run 4h truth':<12} {r4['seconds']:9.3f} {'with figures':>22} "
          f"{r4['figures_peak_rss_mb']:8.0f} MB (--no-plots {r4['no_plots_seconds']:.1f} s, "
          f"{r4['no_plots_peak_rss_mb']:.0f} MB; peak RSS of the insproc process tree)")
    print(f"(1 h at 200 Hz = {int(RATE_HZ * DURATION_S):,} epochs; CSV read / strapdown time = "
          f"{c['seconds'] / s['seconds']:.2f}; written to {RESULTS.relative_to(HERE.parent)})")


if __name__ == "__main__":
    main()
