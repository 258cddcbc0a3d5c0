"""Outputs committed whole: a failing commit leaves the old set, the other files of the folder
are carried into the new set, run.json names every output with its SHA-256, inputs that an
output would replace are refused, and the left-overs of dead runs are removed."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from insproc.cli.main import cli

# A 26 s car log at 100 Hz with 1 Hz GNSS: the smallest log the whole run (alignment,
# filter, smoother, report) accepts.
SCENARIO = """\
name: tiny-car
seed: 3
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


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def snapshot(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` (hidden ones too) -> its SHA-256."""
    return {p.relative_to(folder).as_posix(): sha(p) for p in sorted(folder.rglob("*")) if p.is_file()}


def hidden_beside(folder: Path) -> list[str]:
    """Staging folders and the like beside ``folder`` and inside it."""
    near = [p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}.")]
    inside = [p.name for p in folder.iterdir() if p.name.startswith(".")] if folder.is_dir() else []
    return near + inside


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    from click.testing import CliRunner

    root = tmp_path_factory.mktemp("whole")
    (root / "scenario.yaml").write_text(SCENARIO)
    result = CliRunner().invoke(cli, ["simulate", str(root / "scenario.yaml"), "-o", str(root / "sim")],
                                catch_exceptions=False)
    assert result.exit_code == 0, result.output
    (root / "sim" / "run.yaml").write_text(CONFIG)
    return root / "sim"


@pytest.fixture(scope="module")
def runner():
    from click.testing import CliRunner

    return CliRunner()


def run(runner, log: Path, out: Path, *extra: str):
    return runner.invoke(cli, ["run", str(log / "run.yaml"), "-o", str(out), "--no-plots", "--quiet",
                               *extra], catch_exceptions=False)


@pytest.fixture(scope="module")
def first(tmp_path_factory, log, runner):
    """A finished run into a folder; tests copy it."""
    out = tmp_path_factory.mktemp("first") / "out"
    result = run(runner, log, out)
    assert result.exit_code == 0, result.output
    return out


def copy_of(first: Path, tmp_path: Path) -> Path:
    import shutil

    out = tmp_path / "out"
    shutil.copytree(first, out)
    return out


def test_run_json_names_every_output_with_its_checksum(first):
    from insproc.io.outputs import manifest_problems

    record = json.loads((first / "run.json").read_text())
    on_disk = snapshot(first)
    assert set(record["outputs"]) == set(on_disk) - {"run.json"}
    for name, digest in record["outputs"].items():
        assert digest == on_disk[name], name
    assert manifest_problems(first) == []
    assert hidden_beside(first) == []


def test_a_failing_swap_leaves_the_old_set(first, log, runner, tmp_path, monkeypatch):
    import insproc.io.atomic as atomic

    out = copy_of(first, tmp_path)
    before = snapshot(out)

    def broken(a, b):
        raise OSError(5, "Input/output error", str(a))

    monkeypatch.setattr(atomic, "exchange", broken)
    result = run(runner, log, out, "--overwrite", "--gnss-outage", "12,18")
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith("insproc: error: ") and result.stderr.count("\n") == 1
    assert snapshot(out) == before
    assert hidden_beside(out) == []


def test_an_output_that_became_a_folder_leaves_the_old_set(first, log, runner, tmp_path):
    out = copy_of(first, tmp_path)
    (out / "innovations.csv").unlink()
    (out / "innovations.csv").mkdir()
    (out / "innovations.csv" / "notes.txt").write_text("a user's file\n")
    before = snapshot(out)
    result = run(runner, log, out, "--overwrite", "--gnss-outage", "12,18")
    assert result.exit_code == 2, result.output
    assert "innovations.csv" in result.stderr and "folder" in result.stderr
    assert snapshot(out) == before
    assert hidden_beside(out) == []


def test_the_fallback_rename_gives_the_new_set(first, log, runner, tmp_path, monkeypatch):
    """Without renameat2: the old folder renamed away, the new one in, the old removed."""
    import insproc.io.atomic as atomic
    from insproc.io.outputs import manifest_problems

    out = copy_of(first, tmp_path)
    old = (out / "trajectory.csv").read_bytes()
    monkeypatch.setattr(atomic, "exchange", lambda a, b: False)
    result = run(runner, log, out, "--overwrite", "--gnss-outage", "12,18")
    assert result.exit_code in (0, 1), result.output
    assert (out / "trajectory.csv").read_bytes() != old     # the outage changed the solution
    assert manifest_problems(out) == []
    assert hidden_beside(out) == []


def test_other_files_are_carried_into_the_new_set(first, log, runner, tmp_path):
    """A user's files and folders stay (hard links: the same inodes)."""
    from insproc.io.outputs import manifest_problems

    out = copy_of(first, tmp_path)
    (out / "notes").mkdir()
    (out / "notes" / "drive.txt").write_text("rain, 3 degC\n")
    inode = (out / "notes" / "drive.txt").stat().st_ino
    result = run(runner, log, out, "--overwrite")
    assert result.exit_code in (0, 1), result.output
    assert (out / "notes" / "drive.txt").read_text() == "rain, 3 degC\n"
    assert (out / "notes" / "drive.txt").stat().st_ino == inode
    assert manifest_problems(out) == []
    record = json.loads((out / "run.json").read_text())
    assert "notes/drive.txt" not in record["outputs"]


def test_a_log_inside_the_folder_being_overwritten_is_refused(first, log, runner, tmp_path):
    """--overwrite onto a folder that holds one of the inputs: one line, exit 2, nothing
    touched; the run's own products there (its trajectory for insproc report) are fine."""
    out = copy_of(first, tmp_path)
    imu_copy = out / "imu_copy.csv"
    imu_copy.write_bytes((log / "imu.csv").read_bytes())
    before = {p.name: sha(p) for p in out.iterdir() if p.is_file()}
    result = run(runner, log, out, "--overwrite", "--imu", str(imu_copy))
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "imu_copy.csv" in lines[0] and "inside the output folder" in lines[0]
    assert {p.name: sha(p) for p in out.iterdir() if p.is_file()} == before
    report = runner.invoke(cli, ["report", str(out / "trajectory.csv"), "-o", str(out),
                                 "--overwrite"])
    assert report.exit_code in (0, 1), report.output


@pytest.mark.parametrize("option,name", [("--imu", "states.csv"), ("--truth", "trajectory.csv"),
                                         ("--gnss", "innovations.csv")])
def test_an_input_an_output_would_replace_is_refused(first, log, runner, tmp_path, option, name):
    out = copy_of(first, tmp_path)
    before = snapshot(out)
    result = run(runner, log, out, "--overwrite", option, str(out / name))
    assert result.exit_code == 2, result.output
    text = result.stderr.strip()
    assert text.count("\n") == 0 and text.startswith("insproc: error: ") and name in text
    assert snapshot(out) == before
    assert hidden_beside(out) == []


def test_output_in_the_working_folder_commits_file_by_file(first, log, runner, tmp_path, monkeypatch):
    """``-o .``: the folder cannot be swapped (it is the working folder): one rename per file."""
    from insproc.io.outputs import manifest_problems

    out = copy_of(first, tmp_path)
    monkeypatch.chdir(out)
    result = run(runner, log, Path("."), "--overwrite", "--gnss-outage", "12,18")
    assert result.exit_code in (0, 1), result.output
    assert manifest_problems(out) == []
    assert [p for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    assert [p for p in out.iterdir() if p.name.startswith(".")] == []


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_leftovers_of_dead_runs_are_removed_and_live_ones_kept(first, log, runner, tmp_path):
    from insproc.io.outputs import manifest_problems

    out = copy_of(first, tmp_path)
    dead, live = dead_pid(), os.getpid()
    stale = [tmp_path / f".out.insproc-{dead}-0badc0de",                  # a staging folder
             out / f".trajectory.csv.tmp-insproc-{dead}-k2j4_x9a",        # atomic_write
             out / f".store.insproc-{dead}-12345678.scratch",             # a scratch store
             out / f".report.md.insproc-{dead}-12345678.tmp",
             out / ".forward.csv.1a2b3c4d.tmp"]                           # older scheme, 2 days
    kept = [tmp_path / f".out.insproc-{live}-feedf00d", out / f".states.csv.tmp-insproc-{live}-abcdefgh",
            out / ".innovations.csv.5e6f7a8b.tmp"]                        # older scheme, new
    for p in stale[:1] + stale[2:3] + kept[:1]:
        p.mkdir()
        (p / "chunk.bin").write_bytes(b"\0" * 100_000)
    for p in stale[1:2] + stale[3:] + kept[1:]:
        p.write_bytes(b"x" * 1000)
    two_days = os.stat(stale[-1]).st_mtime - 2 * 86400
    os.utime(stale[-1], (two_days, two_days))
    result = run(runner, log, out, "--overwrite")
    assert result.exit_code in (0, 1), result.output
    info = [line for line in result.stderr.splitlines() if line.startswith("insproc: info: ")]
    assert len(info) == 1 and "removed 5 left-overs" in info[0], result.stderr
    for p in stale:
        assert not p.exists(), p
    assert kept[0].exists()
    for p in kept[1:]:            # a live process's files inside the folder: carried over
        assert p.exists(), p
    assert manifest_problems(out) == []


def test_an_old_folder_caught_in_the_swap_is_put_back(first, tmp_path):
    """A run killed between renaming the old folder away and the new one in."""
    import shutil

    from insproc.io.outputs import manifest_problems, remove_leftovers

    aside = tmp_path / f".out.insproc-{dead_pid()}-abcdef01.old"
    shutil.copytree(first, aside)
    count, _ = remove_leftovers(tmp_path / "out", say=False)
    assert count == 0
    assert manifest_problems(tmp_path / "out") == [] and not aside.exists()


def test_single_file_commands_do_not_swap_their_folder(tmp_path):
    """mode="files": the folder keeps its identity (its inode) and its other files."""
    from insproc.io.outputs import OutputDir

    (tmp_path / "keep.txt").write_text("mine")
    inode = tmp_path.stat().st_ino
    with OutputDir(tmp_path, overwrite=True, mode="files") as out:
        out.stage("spec.yaml").write_text("a: 1\n")
        assert out.staging is None
    assert tmp_path.stat().st_ino == inode
    assert (tmp_path / "spec.yaml").read_text() == "a: 1\n" and (tmp_path / "keep.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt", "spec.yaml"]


def test_an_atomic_write_removes_what_a_killed_writer_of_its_target_left(tmp_path, capsys):
    from insproc.io.atomic import atomic_write_text

    dead = tmp_path / f".plot.png.tmp-insproc-{dead_pid()}-a1b2c3d4"
    live = tmp_path / f".plot.png.tmp-insproc-{os.getpid()}-e5f6a7b8"
    other = tmp_path / f".track.csv.tmp-insproc-{dead_pid()}-a1b2c3d4"
    for p in (dead, live, other):
        p.write_bytes(b"\0" * 4096)
    atomic_write_text(tmp_path / "plot.png", "png")
    assert not dead.exists() and live.exists() and other.exists()
    assert (tmp_path / "plot.png").read_text() == "png"
    assert "insproc: info: " in capsys.readouterr().err
