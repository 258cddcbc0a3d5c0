"""Hostile inputs through `insproc run`, `check` and `inspect` in their own processes: each
bomb refused with exit 2 and one stderr line, at a peak RSS of at most 200 MB (measured by
wait4 for that process; within 50 MB of the command's start-up where that alone is above
150 MB, as in a freshly installed environment); a flipped byte in an MCAP chunk dropped and said with its offset."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests import bombs

PEAK_RSS_MB = 200.0
COMMANDS = bombs.COMMANDS


def run(args: list[str], cwd: Path) -> tuple[int, str, float]:
    rc, err, peak_mb = bombs.run_measured(args, cwd)
    if rc is None:
        pytest.fail(f"insproc {' '.join(args)} was still running after 60 s")
    return rc, err, peak_mb


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("bombs")


@pytest.fixture(scope="module")
def built(folder):
    return bombs.build(folder / "in")


WORDS = {"gzip_blank_lines": "blank lines", "sparse_2gb": "sparse",
         "fifo": "FIFO", "dev_zero": "character device",
         "mcap_lz4_declares_2gb": "declares 2147483648 bytes",
         "mcap_zstd_inflates_2gb": "inflates to more than"}


@pytest.mark.parametrize("cmd", COMMANDS)
@pytest.mark.parametrize("bomb", sorted(WORDS))
def test_bomb_is_refused_in_one_line_with_bounded_memory(built, folder, bomb, cmd):
    path = built[bomb]
    rc, err, peak_mb = run(bombs.command(cmd, path, folder / f"out-{bomb}"), folder)
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and lines[0].startswith("insproc: error: "), err
    assert WORDS[bomb] in lines[0] and path.name in lines[0]
    bombs.assert_bounded(peak_mb, cmd, folder, PEAK_RSS_MB, f"{bomb} {cmd}")
    assert not (folder / f"out-{bomb}" / "run.json").exists()


@pytest.fixture(scope="module")
def flipped(folder):
    ok = bombs.imu_mcap(folder / "ok.mcap", seconds=30.0)
    path = folder / "flipped.mcap"
    offset, lost = bombs.flip_in_chunk(ok, path, which=3)
    return path, offset, lost


@pytest.mark.parametrize("cmd", COMMANDS)
def test_flipped_byte_in_a_chunk_is_dropped_and_said(flipped, folder, cmd):
    path, offset, lost = flipped
    out = folder / f"out-flipped-{cmd}"
    rc, err, _ = run(bombs.command(cmd, path, out), folder)
    said = [line for line in err.splitlines() if f"corrupt_chunk_at_byte_{offset}" in line]
    assert said and all(str(path.name) in line for line in said), err
    assert "Traceback" not in err
    if cmd == "check":
        assert rc == 1, err
    else:
        assert rc in (0, 1), err
    if cmd == "run":
        events = json.loads((out / "integrity.json").read_text())
        text = json.dumps(events)
        assert f"corrupt chunk at byte {offset}" in text
        record = json.loads((out / "run.json").read_text())
        assert f"corrupt_chunk_at_byte_{offset}" in json.dumps(record)
        dropped = sum(v for k, v in _find_drops(record) if k == f"corrupt_chunk_at_byte_{offset}")
        assert dropped == lost


def _find_drops(node):
    """(reason, count) of every ``dropped`` mapping in a JSON tree."""
    if isinstance(node, dict):
        for k, v in node.items():
            if k == "dropped" and isinstance(v, dict):
                yield from ((r, c) for r, c in v.items() if isinstance(c, int))
            else:
                yield from _find_drops(v)
    elif isinstance(node, list):
        for v in node:
            yield from _find_drops(v)


def test_config_ceiling_refuses_a_larger_log(flipped, folder):
    """input.max_bytes of the config: a log above it refused in one line naming the key."""
    config = folder / "small.yaml"
    config.write_text("input:\n  max_bytes: 1000\n")
    csv = folder / "imu.csv"
    csv.write_text("time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n"
                   + "".join(f"{k / 100:.2f},0,0,0,0,0,-9.8\n" for k in range(100)))
    assert csv.stat().st_size > 1000
    rc, err, _ = run(["check", str(config), "--imu", str(csv)], folder)
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert "limit of 1000 bytes (input.max_bytes)" in err and csv.name in err
