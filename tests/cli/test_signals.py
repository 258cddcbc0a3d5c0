"""Interrupting real `insproc run` and `insproc batch` processes: SIGKILL at random moments
leaves the old set, the new set or nothing; SIGTERM and SIGINT exit with 143 and 130 after
cleaning up; the next run removes what a killed one left; no worker outlives its batch."""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.cli.test_whole_or_nothing import CONFIG, SCENARIO, hidden_beside, snapshot

psutil = pytest.importorskip("psutil")

# the console script, as users start it (its signal handlers are set from its first moments)
_SCRIPT = Path(sys.executable).parent / "insproc"
INSPROC = [str(_SCRIPT)] if _SCRIPT.is_file() else \
    [sys.executable, "-c", "from insproc.cli.main import cli; cli(prog_name='insproc')"]
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
SEED = 20260124
N_LOGS = 3


def start(args: list[str], cwd: Path) -> subprocess.Popen:
    """``insproc ARGS`` in its own process group, with the default SIGINT handler (a shell's
    background job would ignore it)."""
    return subprocess.Popen(INSPROC + args, cwd=cwd, env=ENV, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def wait_for(predicate, timeout: float = 60.0, step: float = 0.002) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return False


def staging_of(out: Path) -> list[Path]:
    return [p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.insproc-")]


def complete_or_absent(out: Path) -> str:
    """``absent``, or ``complete`` (run.json there, every output it names with its SHA-256);
    fails the test otherwise."""
    from insproc.io.outputs import manifest_problems

    if not out.exists() or not any(p for p in out.iterdir() if not p.name.startswith(".")):
        return "absent"
    problems = manifest_problems(out)
    assert problems == [], problems
    return "complete"


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    root = tmp_path_factory.mktemp("signals")
    (root / "scenario.yaml").write_text(SCENARIO)
    subprocess.run(INSPROC + ["simulate", "scenario.yaml", "-o", "sim"], cwd=root, env=ENV,
                   check=True, capture_output=True)
    (root / "sim" / "run.yaml").write_text(CONFIG)
    return root / "sim"


@pytest.fixture(scope="module")
def first(log, tmp_path_factory):
    """A complete run (its folder, and the seconds a run takes as a subprocess)."""
    out = tmp_path_factory.mktemp("first") / "out"
    t0 = time.monotonic()
    subprocess.run(INSPROC + ["run", str(log / "run.yaml"), "-o", str(out), "--no-plots", "--quiet"],
                   env=ENV, check=True, capture_output=True)
    return out, time.monotonic() - t0


def run_args(log: Path, out: Path) -> list[str]:
    return ["run", str(log / "run.yaml"), "-o", str(out), "--no-plots", "--quiet", "--overwrite",
            "--gnss-outage", "12,18"]


def test_sigkill_at_random_moments_leaves_old_new_or_nothing(log, first, tmp_path):
    """Kill at a random moment, and once at the commit (the staged run.json written); then a
    complete run leaves no left-over."""
    old, seconds = first
    out = tmp_path / "out"
    shutil.copytree(old, out)
    rng = random.Random(SEED)
    seen = []
    for k in range(2):
        proc = start(run_args(log, out), tmp_path)
        if k == 1:          # the moment of the swap
            wait_for(lambda: any((s / "run.json").exists() for s in staging_of(out)), 2 * seconds + 30)
        else:
            time.sleep(rng.uniform(0.3, 1.1 * seconds))
        proc.kill()
        proc.communicate()
        seen.append(complete_or_absent(out))
    proc = start(run_args(log, out), tmp_path)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode in (0, 1), err
    assert complete_or_absent(out) == "complete"
    assert hidden_beside(out) == []
    assert "Traceback" not in err


@pytest.mark.parametrize("sig,code,line", [(signal.SIGTERM, 143, "insproc: terminated"),
                                           (signal.SIGINT, 130, "insproc: interrupted")])
def test_sigterm_and_sigint_clean_up_and_say_it(log, first, tmp_path, sig, code, line):
    old, seconds = first
    out = tmp_path / "out"
    shutil.copytree(old, out)
    before = snapshot(out)
    proc = start(run_args(log, out), tmp_path)
    assert wait_for(lambda: bool(staging_of(out)), 2 * seconds + 30)
    time.sleep(0.2)
    os.killpg(proc.pid, sig) if sig == signal.SIGINT else proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert err.strip().splitlines()[-1] == line and "Traceback" not in err
    assert snapshot(out) == before
    assert hidden_beside(out) == []


# ---------------------------------------------------------------------------------------------
# batch

@pytest.fixture(scope="module")
def fleet(log, tmp_path_factory):
    root = tmp_path_factory.mktemp("fleet")
    for k in range(N_LOGS):
        folder = root / f"log{k}"
        folder.mkdir()
        for name in ("imu.csv", "gnss.csv"):
            shutil.copy(log / name, folder / name)
    (root / "base.yaml").write_text("imu: {grade: tactical}\ngnss: {lever_arm: [0.5, -0.3, -1.2]}\n")
    return root


def batch_args(fleet: Path, outroot: Path) -> list[str]:
    return ["batch", *(str(fleet / f"log{k}") for k in range(N_LOGS)), "--config", str(fleet / "base.yaml"),
            "-o", str(outroot), "-j", "2", "--no-plots", "--quiet"]


def workers_of(pid: int) -> list:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def alive(procs) -> list:
    out = []
    for p in procs:
        try:
            if p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


def check_outroot(outroot: Path) -> None:
    for folder in outroot.iterdir():
        if folder.is_dir() and not folder.name.startswith("."):
            assert complete_or_absent(folder) == "complete", folder


@pytest.mark.parametrize("sig,code", [(signal.SIGKILL, -9), (signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_stopped_batch_leaves_no_worker(fleet, tmp_path, sig, code):
    outroot = tmp_path / "batch"
    proc = start(batch_args(fleet, outroot), tmp_path)
    assert wait_for(lambda: outroot.is_dir() and any(p.name.endswith(".staging")
                                                     for p in outroot.iterdir()), 60)
    workers = workers_of(proc.pid)
    assert workers
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)            # a terminal's Ctrl-C reaches the whole group
    else:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert wait_for(lambda: not alive(workers), 10, 0.05), alive(workers)
    check_outroot(outroot)
    if sig != signal.SIGKILL:       # stopped in a line, tidied up
        assert err.strip().splitlines()[-1] in ("insproc: terminated", "insproc: interrupted")
        assert "Traceback" not in err
        assert [p.name for p in outroot.iterdir() if p.name.startswith(".")] == [".batch.lock"]
        return
    again = start(batch_args(fleet, outroot), tmp_path)
    _, err = again.communicate(timeout=120)
    assert again.returncode == 0, err
    check_outroot(outroot)
    assert sorted(p.name for p in outroot.iterdir() if p.is_dir()) == [f"log{k}" for k in range(N_LOGS)]
    assert [p.name for p in outroot.iterdir() if p.name.startswith(".")] == [".batch.lock"]
