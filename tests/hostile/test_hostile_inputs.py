"""The hostile-input suite: every case of tests/hostile/cases.py through ``insproc run``,
``insproc check``, ``insproc inspect``, ``insproc config validate`` and ``insproc batch``.

Invariants of every command on every case: no traceback (no exception but SystemExit, no
"Traceback" in the output); exit status 0, 1 or 2; exit 2 with exactly one stderr line,
``insproc: error:`` naming the file, and the output folder absent or unchanged; nothing
written outside the output folder (inputs included).  Of run: exit 1 with at least one
``insproc: warning:`` line and a complete result set (run.json, trajectory.csv, no hidden
staging files), exit 0 without warning lines; its class (refuse 2, repair 1, clean 0) one
the case expects.  Of check: its verdict agrees with run's (run exit 2 <=> check exit 2; run
exit 0 <=> check exit 0).
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import pytest
from click.testing import CliRunner

from insproc.cli.main import cli
from tests.hostile.cases import CLEAN, REFUSE, REPAIR, Case, Ctx, Invocation, all_cases

CASES = all_cases()
BY_ID = {c.id: c for c in CASES}
TIMEOUT_S = 60
MAX_ERROR_CHARS = 1000
CLASS_OF_EXIT = {2: REFUSE, 1: REPAIR, 0: CLEAN}


@dataclass
class Outcome:
    """One command's exit status, output and escaped exception (None: none escaped)."""

    args: list[str]
    code: int | None
    stdout: str
    stderr: str
    exception: str | None

    def lines(self, prefix: str) -> list[str]:
        return [ln for ln in self.stderr.splitlines() if ln.startswith(prefix)]

    def show(self) -> str:
        return (f"exit {self.code}; exception: {self.exception}\n"
                f"stderr: {self.stderr[-1500:]!r}\nstdout: {self.stdout[-500:]!r}")


class _Timeout(Exception):
    pass


def _where(exc_info) -> str:
    """The exception, and the innermost insproc frame it came from (file:function)."""
    etype, exc, tb = exc_info
    frames = [f for f in traceback.extract_tb(tb) if "/insproc/" in f.filename]
    frame = frames[-1] if frames else traceback.extract_tb(tb)[-1]
    path = frame.filename.split("/insproc/", 1)[-1]
    return f"{etype.__name__}: {str(exc)[:200]} (insproc/{path}:{frame.lineno} in {frame.name})"


def invoke(args: list[str], cwd: Path) -> Outcome:
    """``insproc ARGS`` in process, in ``cwd``, stopped after TIMEOUT_S."""
    def alarm(_signum, _frame):
        raise _Timeout(f"no answer within {TIMEOUT_S} s")

    args = [str(a) for a in args]
    old_cwd, old_handler = os.getcwd(), signal.signal(signal.SIGALRM, alarm)
    signal.alarm(TIMEOUT_S)
    try:
        os.chdir(cwd)
        res = CliRunner().invoke(cli, args, catch_exceptions=True)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old_handler)
        os.chdir(old_cwd)
    exception = None
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        exception = _where(res.exc_info)
    return Outcome(args, res.exit_code, res.stdout, res.stderr, exception)


def invoke_process(args: list[str], cwd: Path) -> Outcome:
    """``insproc ARGS`` in a process of its own session (a batch starts workers), killed
    with its workers after TIMEOUT_S."""
    args = [str(a) for a in args]
    proc = subprocess.Popen([sys.executable, "-m", "insproc.cli.main", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    try:
        stdout, stderr = proc.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        stdout, stderr = proc.communicate()
        return Outcome(args, None, stdout, stderr, f"no answer within {TIMEOUT_S} s")
    return Outcome(args, proc.returncode, stdout, stderr, None)


def snapshot(root: Path, skip: Path | None = None) -> dict[str, str]:
    """Every entry under ``root`` (``root`` itself if a file) with its content's SHA-256."""
    if root.is_symlink() or (root.exists() and not root.is_dir()):
        return {".": hashlib.sha256(root.read_bytes()).hexdigest() if root.is_file() else "special"}
    if not root.is_dir():
        return {}
    found = {}
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        if skip is not None and (here == skip or skip in here.parents):
            dirnames[:] = []
            continue
        for name in dirnames:
            if skip is None or here / name != skip:
                found[str((here / name).relative_to(root))] = "dir"
        for name in filenames:
            p = here / name
            if skip is not None and p == skip:
                continue
            if p.is_symlink():
                found[str(p.relative_to(root))] = "link"
            elif not p.is_file():                     # a FIFO: never opened
                found[str(p.relative_to(root))] = "special"
            else:
                found[str(p.relative_to(root))] = hashlib.sha256(p.read_bytes()).hexdigest()
    return found


@dataclass
class Record:
    case: Case
    inv: Invocation
    folder: Path
    run: Outcome | None = None
    run_outside_changed: list | None = None
    out_changed: bool = False
    check: Outcome | None = None
    check_changed: list | None = None
    inspect: Outcome | None = None
    inspect_changed: list | None = None
    validate: Outcome | None = None
    batch: Outcome | None = None


_RECORDS: dict[str, Record] = {}


def _diff(a: dict, b: dict) -> list[str]:
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def record(case: Case, env: dict) -> Record:
    """Build the case and run every command on it once per session."""
    if case.id in _RECORDS:
        return _RECORDS[case.id]
    folder = env["cases"] / case.id
    folder.mkdir()
    inv = case.build(Ctx(folder, env["sim"], env["clean_out"]))
    rec = Record(case, inv, folder)
    out = inv.out
    inside = out if out == folder or folder in out.parents else None
    if inv.batch is not None:
        before = snapshot(folder, skip=inside)
        rec.batch = invoke_process(["batch", *inv.batch], folder)
        rec.run_outside_changed = _diff(before, snapshot(folder, skip=inside))
        _RECORDS[case.id] = rec
        return rec
    before, before_out = snapshot(folder, skip=inside), snapshot(out)
    rec.run = invoke(["run", *inv.inputs, "-o", str(out), "--no-plots", "--quiet",
                      *inv.run_extra], folder)
    rec.run_outside_changed = _diff(before, snapshot(folder, skip=inside))
    rec.out_changed = _diff(before_out, snapshot(out))
    for name, args in (("check", ["check", *inv.inputs]),
                       ("inspect", ["inspect", *inv.inspect] if inv.inspect else None),
                       ("validate", ["config", "validate", str(inv.validate)]
                        if inv.validate else None)):
        if args is None:
            continue
        before = snapshot(folder)
        setattr(rec, name, invoke(args, folder))
        if name != "validate":
            setattr(rec, f"{name}_changed", _diff(before, snapshot(folder)))
    _RECORDS[case.id] = rec
    return rec


# ------------------------------------------------------------------------------------------
# the invariants


def assert_no_traceback(o: Outcome) -> None:
    assert o.exception is None, f"{o.args[0]}: escaped {o.exception}\n{o.show()}"
    assert "Traceback" not in o.stderr + o.stdout, o.show()
    assert o.code in (0, 1, 2), f"{o.args[0]}: exit {o.code}\n{o.show()}"


def assert_refusal_line(o: Outcome, names: str | tuple[str, ...] | None) -> None:
    lines = [ln for ln in o.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("insproc: error: "), \
        f"{o.args[0]}: a refusal is one 'insproc: error:' line\n{o.show()}"
    assert len(lines[0]) <= MAX_ERROR_CHARS, f"error line of {len(lines[0])} characters"
    if names:
        names = (names,) if isinstance(names, str) else names
        assert any(n in lines[0] for n in names), \
            f"{o.args[0]}: the error does not name {' or '.join(names)}: {lines[0]!r}"


def assert_complete_set(out: Path) -> None:
    assert out.is_dir(), f"no output folder {out}"
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    hidden = [n for n in names if any(part.startswith(".") for part in Path(n).parts)]
    assert not hidden, f"left-over hidden files in the output: {hidden}"
    assert "run.json" in names and "trajectory.csv" in names, f"incomplete set: {names}"
    doc = json.loads((out / "run.json").read_text())
    listed = doc.get("outputs")
    if isinstance(listed, dict):            # name -> SHA-256 of every file of the set
        files = [n for n in names if n != "run.json"]
        assert sorted(listed) == files, f"run.json names {sorted(listed)}, the folder holds {files}"
        wrong = [n for n in files
                 if hashlib.sha256((out / n).read_bytes()).hexdigest() != listed[n]]
        assert not wrong, f"checksums in run.json do not match {wrong}"


def run_class(o: Outcome) -> str:
    return CLASS_OF_EXIT.get(o.code, f"exit {o.code}")


def params(aspect: str, select) -> list:
    out = []
    for case in CASES:
        if not select(case):
            continue
        marks = []
        if aspect in case.xfail:
            marks.append(pytest.mark.xfail(strict=True, reason=case.xfail[aspect]))
        out.append(pytest.param(case.id, id=case.id, marks=marks))
    return out


# ------------------------------------------------------------------------------------------
# the tests


def test_the_suite_has_at_least_100_cases():
    assert len(CASES) >= 100, len(CASES)


@pytest.mark.parametrize("case_id", params("run", lambda c: not c.id.startswith("batch-")))
def test_run(case_id, hostile_env):
    rec = record(BY_ID[case_id], hostile_env)
    o, inv = rec.run, rec.inv
    assert_no_traceback(o)
    assert not rec.run_outside_changed, f"written outside the output folder: {rec.run_outside_changed}"
    if o.code == 2:
        assert_refusal_line(o, inv.names)
        assert not rec.out_changed, f"a refusal changed the output folder: {rec.out_changed}"
    elif o.code == 1:
        assert o.lines("insproc: warning: "), f"exit 1 without a warning line\n{o.show()}"
        assert_complete_set(inv.out)
    else:
        assert not o.lines("insproc: warning: "), f"warnings with exit 0 (a repair exits 1)\n{o.show()}"
        assert_complete_set(inv.out)
    assert run_class(o) in rec.case.expect, \
        f"run: {run_class(o)}, expected {' or '.join(rec.case.expect)}\n{o.show()}"


@pytest.mark.parametrize("case_id", params("check", lambda c: not c.id.startswith("batch-")))
def test_check_agrees_with_run(case_id, hostile_env):
    rec = record(BY_ID[case_id], hostile_env)
    o = rec.check
    assert_no_traceback(o)
    assert not rec.check_changed, f"check wrote {rec.check_changed}"
    if o.code == 2:
        assert_refusal_line(o, None)
    if not rec.case.agree:
        return
    if rec.run.exception is not None:       # exit 0 only where run succeeds
        assert o.code != 0, f"check exit 0 where run crashed: {rec.run.exception}"
        return
    run_refused, run_clean = rec.run.code == 2, rec.run.code == 0
    assert (o.code == 2) == run_refused, \
        f"check exit {o.code}, run exit {rec.run.code}\ncheck {o.show()}\nrun {rec.run.show()}"
    assert (o.code == 0) == run_clean, \
        f"check exit {o.code}, run exit {rec.run.code}\ncheck {o.show()}\nrun {rec.run.show()}"


@pytest.mark.parametrize("case_id", params("inspect", lambda c: not c.id.startswith(
    ("batch-", "config-", "output-", "cli-")) and not c.id.startswith("mag-")))
def test_inspect(case_id, hostile_env):
    rec = record(BY_ID[case_id], hostile_env)
    if rec.inspect is None:
        pytest.skip("no log to inspect")
    o = rec.inspect
    assert_no_traceback(o)
    assert not rec.inspect_changed, f"inspect wrote {rec.inspect_changed}"
    if o.code == 2:
        assert_refusal_line(o, None)


@pytest.mark.parametrize("case_id", params("validate", lambda c: c.id.startswith("config-")))
def test_config_validate_agrees_with_run(case_id, hostile_env):
    rec = record(BY_ID[case_id], hostile_env)
    o = rec.validate
    if o is None:
        pytest.skip("run's refusal needs what the command line may add")
    assert_no_traceback(o)
    if o.code == 2:
        assert_refusal_line(o, None)
    assert (o.code == 2) == (rec.run.code == 2), \
        f"config validate exit {o.code}, run exit {rec.run.code}\n{o.show()}\nrun {rec.run.show()}"


@pytest.mark.parametrize("case_id", params("batch", lambda c: c.id.startswith("batch-")))
def test_batch(case_id, hostile_env):
    rec = record(BY_ID[case_id], hostile_env)
    o = rec.batch
    assert_no_traceback(o)
    assert not rec.run_outside_changed, f"written outside the output folder: {rec.run_outside_changed}"
    if o.code == 2:
        assert_refusal_line(o, rec.inv.names)
        assert not rec.inv.out.exists() or not any(rec.inv.out.iterdir())
    elif o.code == 1:
        assert o.lines("insproc: warning: ") or o.stderr.strip(), o.show()
    assert run_class(o) in rec.case.expect, \
        f"batch: {run_class(o)}, expected {' or '.join(rec.case.expect)}\n{o.show()}"


def test_run_json_names_every_output(hostile_env):
    """A complete set is recognisable: run.json names every file of the run and its SHA-256."""
    out = hostile_env["clean_out"]
    assert isinstance(json.loads((out / "run.json").read_text()).get("outputs"), dict)
    assert_complete_set(out)
