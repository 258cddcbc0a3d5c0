"""Stress test of interruption: ``insproc run`` and ``insproc batch`` killed with SIGINT,
SIGTERM and SIGKILL at random moments, and the invariants checked after every kill.

Invariants (the acceptance of "whole-or-nothing results" and "signals")
----------------------------------------------------------------------
- the output folder (of the run; of every log of the batch) holds a complete set -- run.json
  there and every output it names matching its SHA-256 (insproc.io.outputs.manifest_problems)
  -- or nothing visible; a complete set is the old one (run.json unchanged) or the new one;
- SIGINT and SIGTERM: exit 130 and 143 (0 or 1 when the command had finished), one last line
  ``insproc: interrupted`` / ``insproc: terminated``, no traceback, no hidden left-over; a
  signal in the interpreter's own start-up (before insproc's first line runs, about 0.2 s)
  gets Python's default behaviour and is counted apart;
- SIGKILL: left-overs allowed, and removed by the next command into the folder (checked by a
  complete run at the end);
- no process the command started (batch workers, their children) survives it.

Steps: one simulated 26 s car log (100 Hz IMU, 1 Hz GNSS) and a fleet of 4 copies; a complete
run and batch to time them (T); then for each command and signal, 20 kills at moments drawn
uniformly in [0, 1.1 T] (seed 20260124); the runs alternate between two GNSS-outage windows so
that the new set differs from the old one; the batches are forced (every log redone).  Counts go to stdout and benchmarks/kill_test.json.

Run: ``.venv/bin/python benchmarks/kill_test.py`` (or ``make kill-test``; about 10 minutes on
two cores).  Not part of ``make test``.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import psutil

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from insproc.io.outputs import manifest_problems  # noqa: E402

# the console script, as users start it (its signal handlers are set from its first moments)
_SCRIPT = Path(sys.executable).parent / "insproc"
INSPROC = [str(_SCRIPT)] if _SCRIPT.is_file() else \
    [sys.executable, "-c", "from insproc.cli.main import cli; cli(prog_name='insproc')"]
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
SCENARIO = """\
name: kill-test-car
seed: 5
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
CONFIG = "imu: {file: imu.csv, grade: tactical}\ngnss: {file: gnss.csv, lever_arm: [0.5, -0.3, -1.2]}\n"
BASE = "imu: {grade: tactical}\ngnss: {lever_arm: [0.5, -0.3, -1.2]}\n"
SIGNALS = {"SIGINT": (signal.SIGINT, 130, "insproc: interrupted"),
           "SIGTERM": (signal.SIGTERM, 143, "insproc: terminated"),
           "SIGKILL": (signal.SIGKILL, -9, None)}
N_LOGS = 4


def start(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(INSPROC + args, cwd=cwd, env=ENV, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def hidden(folder: Path) -> list[str]:
    """Hidden entries beside and inside an output folder (the batch's lock apart)."""
    near = [p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}.")]
    inside = [p.name for p in folder.iterdir() if p.name.startswith(".") and p.name != ".batch.lock"] \
        if folder.is_dir() else []
    return near + inside


def state(folder: Path, old_record: bytes | None) -> tuple[str, bytes | None]:
    """``absent``, ``old``, ``new`` or ``broken: ...`` and the run.json bytes."""
    if not folder.is_dir() or not [p for p in folder.iterdir() if not p.name.startswith(".")]:
        return "absent", None
    problems = manifest_problems(folder)
    if problems:
        return "broken: " + "; ".join(problems), None
    record = (folder / "run.json").read_bytes()
    return ("old" if record == old_record else "new"), record


def kill_at(args: list[str], cwd: Path, delay: float, sig: int) -> tuple[int, str, list]:
    """Start ``insproc ARGS``, signal it after ``delay`` s; its exit status, stderr and every
    process it started (seen while it ran)."""
    proc = start(args, cwd)
    seen: dict[int, psutil.Process] = {}
    end = time.monotonic() + delay
    while time.monotonic() < end and proc.poll() is None:
        try:
            for child in psutil.Process(proc.pid).children(recursive=True):
                seen.setdefault(child.pid, child)
        except psutil.NoSuchProcess:
            break
        time.sleep(0.02)
    if proc.poll() is None:
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)        # a terminal's Ctrl-C: the whole group
        else:
            proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    return proc.returncode, err, list(seen.values())


def survivors(procs, grace_s: float = 10.0) -> list[int]:
    end = time.monotonic() + grace_s
    while True:
        left = []
        for p in procs:
            try:
                if p.status() != psutil.STATUS_ZOMBIE:
                    left.append(p.pid)
            except psutil.NoSuchProcess:
                pass
        if not left or time.monotonic() > end:
            return left
        time.sleep(0.1)


def check_one(kind: str, name: str, rc: int, err: str, procs, folders: list[Path],
              before: dict[Path, bytes | None]) -> dict:
    sig, code, line = SIGNALS[name]
    out = {"rc": rc, "states": [], "problems": []}
    finished = rc in (0, 1)
    # died of the signal itself (the shell's status 128 + N) where there is nothing to clean
    # up: before the command began (Python's start-up) or after it ended
    out["default_death"] = rc == -int(sig) and sig != signal.SIGKILL
    # in Python's own start-up, before insproc's first line ran (the site module, the
    # script's import line): Python's default behaviour, nothing written yet
    out["startup"] = sig != signal.SIGKILL and rc in (-int(sig), 1) and (
        not err.strip() or "init_import_site" in err or
        ('bin/insproc", line' in err and "insproc/cli/main.py" not in err))
    if out["default_death"] or out["startup"]:
        finished = True
    if "Traceback" in err and not out["startup"]:
        out["stderr"] = err[-1500:]
    if rc != code and not finished:
        out["problems"].append(f"exit {rc}, expected {code}")
    if "Traceback" in err and not out["startup"]:
        if sig == signal.SIGKILL:   # not the batch's: a worker that lost its parent in start-up
            out["worker_traceback"] = True
        else:
            out["problems"].append("traceback on stderr")
    if line is not None and not finished:
        last = err.strip().splitlines()[-1] if err.strip() else ""
        if last != line:
            out["problems"].append(f"last stderr line {last!r}")
    left = survivors(procs)
    if left:
        out["problems"].append(f"{len(left)} process(es) survived: {left}")
        for pid in left:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
    for folder in folders:
        s, record = state(folder, before.get(folder))
        out["states"].append(s)
        if s.startswith("broken"):
            out["problems"].append(f"{folder.name}: {s}")
        if record is not None:
            before[folder] = record
    root = folders[0].parent
    leftovers = [n for f in folders for n in hidden(f)]
    if kind == "batch":
        leftovers += [p.name for p in root.iterdir() if p.name.startswith(".") and p.name != ".batch.lock"]
    out["leftovers"] = len(set(leftovers))
    if sig != signal.SIGKILL and not finished and leftovers:
        out["problems"].append(f"left-overs after {name}: {sorted(set(leftovers))}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=REPO / "benchmarks" / "data" / "kill_test")
    ap.add_argument("--kills", type=int, default=20, help="kills per command and signal")
    ap.add_argument("--seed", type=int, default=20260124)
    ap.add_argument("--json", type=Path, default=REPO / "benchmarks" / "kill_test.json")
    args = ap.parse_args(argv)

    work = args.work
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    (work / "scenario.yaml").write_text(SCENARIO)
    subprocess.run(INSPROC + ["simulate", "scenario.yaml", "-o", "sim"], cwd=work, env=ENV,
                   check=True, capture_output=True)
    (work / "sim" / "run.yaml").write_text(CONFIG)
    fleet = work / "fleet"
    for k in range(N_LOGS):
        (fleet / f"log{k}").mkdir(parents=True)
        for name in ("imu.csv", "gnss.csv"):
            shutil.copy(work / "sim" / name, fleet / f"log{k}" / name)
    (fleet / "base.yaml").write_text(BASE)

    out = work / "out"
    outroot = work / "batch"

    def run_args(k: int) -> list[str]:
        window = "12,18" if k % 2 else "14,20"
        return ["run", str(work / "sim" / "run.yaml"), "-o", str(out), "--quiet", "--overwrite",
                "--gnss-outage", window]

    def batch_args(k: int) -> list[str]:
        return ["batch", *(str(fleet / f"log{i}") for i in range(N_LOGS)), "--config",
                str(fleet / "base.yaml"), "-o", str(outroot), "-j", "2", "--quiet",
                "--no-plots", "--force"]

    timing = {}
    for kind, make in (("run", run_args), ("batch", batch_args)):
        t0 = time.monotonic()
        done = subprocess.run(INSPROC + make(0), cwd=work, env=ENV, capture_output=True, text=True)
        timing[kind] = time.monotonic() - t0
        if done.returncode not in (0, 1):
            print(done.stderr, file=sys.stderr)
            return 2

    rng = random.Random(args.seed)
    results: dict = {"seed": args.seed, "kills_per_case": args.kills, "seconds": timing, "cases": {}}
    ok = True
    for kind, make in (("run", run_args), ("batch", batch_args)):
        folders = [out] if kind == "run" else [outroot / f"log{i}" for i in range(N_LOGS)]
        before = {f: state(f, None)[1] for f in folders}
        for name, (sig, _code, _line) in SIGNALS.items():
            tally: Counter = Counter()
            problems = []
            exits: Counter = Counter()
            leftovers = 0
            stderr_samples: list[str] = []
            for k in range(args.kills):
                delay = rng.uniform(0.0, 1.1 * timing[kind])
                rc, err, procs = kill_at(make(k + 1), work, delay, sig)
                got = check_one(kind, name, rc, err, procs, folders, before)
                exits[str(rc)] += 1
                if got["startup"]:
                    tally["signalled in Python's start-up"] += 1
                elif got["default_death"]:
                    tally["died of the signal outside the command"] += 1
                if got.get("worker_traceback"):
                    tally["a worker's start-up traceback after the batch died"] += 1
                if "stderr" in got:
                    stderr_samples.append(got["stderr"])
                tally.update(got["states"])
                leftovers += got["leftovers"] > 0
                problems += [f"kill {k} at {delay:.2f} s: {p}" for p in got["problems"]]
            # the next complete command cleans what the kills left
            done = subprocess.run(INSPROC + make(1), cwd=work, env=ENV, capture_output=True, text=True)
            after = check_one(kind, name, done.returncode, done.stderr, [], folders, before)
            if done.returncode not in (0, 1):
                problems.append(f"the run after the kills exited {done.returncode}")
            if after["leftovers"]:
                problems.append(f"{after['leftovers']} left-over(s) after the next complete {kind}")
            problems += after["problems"]
            ok &= not problems
            results["cases"][f"{kind} {name}"] = {"exits": dict(exits), "states": dict(tally),
                                                  "kills_with_leftovers": leftovers,
                                                  "problems": problems,
                                                  "tracebacks": stderr_samples[:3]}
            states = ", ".join(f"{v} {k}" for k, v in sorted(tally.items()))
            print(f"{kind:5s} {name:7s}: {args.kills} kills; exits {dict(exits)}; folders: {states}; "
                  f"left-overs after {leftovers} kills, none after the next {kind}: "
                  f"{'yes' if not after['leftovers'] else 'NO'}; problems: {len(problems)}")
            for p in problems[:10]:
                print("    " + p)
    results["ok"] = ok
    args.json.write_text(json.dumps(results, indent=2) + "\n")
    print(f"{'all invariants held' if ok else 'INVARIANTS BROKEN'}; details in {args.json}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
