"""`insproc pdr` on a phone swinging in the hand (configs/scenarios/pedestrian-handheld-swinging:
device yaw = walking direction + 30..34 deg, 240 m): the heading offset between the device and
the walking direction must be learned from the GNSS or given (pdr.heading_offset); left at 0
the track runs off by that angle (65 m at the end without GNSS), and that is a finding
(severity error, exit 1, one stderr line).  A texting phone (yaw along the walk, trunk-mode
steps) needs no offset."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from insproc.cli.main import cli

ROOT = Path(__file__).resolve().parents[2]


def _simulate(tmp_path_factory, mode: str) -> Path:
    d = tmp_path_factory.mktemp(f"sim-{mode}") / "sim"
    scen = ROOT / "configs" / "scenarios" / f"pedestrian-handheld-{mode}.yaml"
    r = CliRunner().invoke(cli, ["simulate", str(scen), "-o", str(d), "--quiet"],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return d


@pytest.fixture(scope="module")
def swinging(tmp_path_factory):
    return _simulate(tmp_path_factory, "swinging")


@pytest.fixture(scope="module")
def texting(tmp_path_factory):
    return _simulate(tmp_path_factory, "texting")


def _columns(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = {}
    for k in rows[0]:
        try:
            out[k] = np.array([float(r[k]) for r in rows])
        except ValueError:
            out[k] = np.array([r[k] for r in rows])
    return out


def pdr_of(sim: Path, out: Path, *extra: str):
    r = CliRunner().invoke(cli, ["pdr", *extra, "--imu", str(sim / "imu.csv"), "--mag",
                                 str(sim / "mag.csv"), "--imu-grade", "consumer", "--init-pos",
                                 "52.2,0.12,20", "-o", str(out)], catch_exceptions=False)
    steps = _columns(out / "steps.csv")
    truth = _columns(sim / "truth.csv")
    k = int(np.searchsorted(truth["time"], steps["time"][-1]))
    L = math.radians(truth["lat"][k])
    dn = math.radians(steps["lat"][-1] - truth["lat"][k]) * 6378137.0
    de = math.radians(steps["lon"][-1] - truth["lon"][k]) * 6378137.0 * math.cos(L)
    doc = json.loads((out / "pdr.json").read_text())
    return r, float(math.hypot(dn, de)), doc


def _warnings(r) -> list[str]:
    return [line for line in r.stderr.splitlines() if line.startswith("insproc: warning:")]


def test_swinging_without_gnss_is_a_finding(swinging, tmp_path):
    r, end_error, doc = pdr_of(swinging, tmp_path / "o")
    assert end_error > 30.0                           # the offset's 30 deg over 240 m
    assert r.exit_code == 1, r.output
    lines = _warnings(r)
    assert len(lines) == 1 and "pdr.heading_offset" in lines[0] and "no GNSS" in lines[0], lines
    assert [f["type"] for f in doc["findings"]] == ["pdr_heading_offset"]


def test_swinging_with_the_offset_given(swinging, tmp_path):
    (tmp_path / "c.yaml").write_text("pdr:\n  heading_offset: -32 deg\n")
    r, end_error, doc = pdr_of(swinging, tmp_path / "o", str(tmp_path / "c.yaml"))
    assert r.exit_code == 0, r.output
    assert not _warnings(r)
    assert end_error < 15.0, end_error                # 9.0 m measured
    assert doc["info"]["calibration"]["heading_offset_from"].startswith("pdr.heading_offset")


def test_swinging_with_gnss_learns_the_offset(swinging, tmp_path):
    r, end_error, doc = pdr_of(swinging, tmp_path / "o", "--gnss", str(swinging / "gnss.csv"))
    assert r.exit_code == 0, r.output
    cal = doc["info"]["calibration"]
    assert -36.0 < cal["heading_offset_deg"] < -28.0, cal    # the simulated 30..34 deg
    assert end_error < 10.0, end_error                         # 5.5 m measured


def test_swinging_with_too_little_gnss_is_a_finding(swinging, tmp_path):
    lines = (swinging / "gnss.csv").read_text().splitlines()
    head = [lines[0]] + [ln for ln in lines[1:] if float(ln.split(",")[0]) <= 1.0]
    (tmp_path / "gnss.csv").write_text("\n".join(head) + "\n")
    r, end_error, doc = pdr_of(swinging, tmp_path / "o", "--gnss", str(tmp_path / "gnss.csv"))
    assert end_error > 30.0
    assert r.exit_code == 1, r.output
    lines = _warnings(r)
    assert len(lines) == 1 and "too little of the walk" in lines[0], lines


def test_texting_needs_no_offset(texting, tmp_path):
    r, end_error, doc = pdr_of(texting, tmp_path / "o")
    assert r.exit_code == 0, r.output
    assert end_error < 10.0, end_error                         # 5.4 m measured
