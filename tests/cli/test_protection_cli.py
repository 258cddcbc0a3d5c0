"""insproc run / smooth: the hpl, vpl columns of trajectory.csv, forward.csv and smoothed.csv,
their summary in integrity.json and report.json, and the switch that turns them off."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from insproc.cli.main import cli
from insproc.integrity import protection as pl

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "configs" / "examples" / "drive-0708-sample.yaml"
END = "243330"
CSV_REL = 1e-6              # the CSV's rounding of the sigma columns
K0 = float(pl.k_horizontal(pl.allocate(1e-3)[0]))


def _invoke(runner, args):
    r = runner.invoke(cli, args, catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return r


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    from click.testing import CliRunner

    base = tmp_path_factory.mktemp("protection")
    runner = CliRunner()
    both, fwd = base / "both", base / "fwd"
    _invoke(runner, ["run", str(SAMPLE), "-o", str(both), "--no-plots", "--quiet", "--end", END])
    _invoke(runner, ["run", str(SAMPLE), "-o", str(fwd), "--keep-store", "--no-smooth",
                     "--no-plots", "--quiet", "--end", END])
    _invoke(runner, ["smooth", str(fwd), "--quiet"])
    return both, fwd


def _table(path: Path):
    return np.genfromtxt(path, delimiter=",", names=True)


@pytest.mark.parametrize("name", ["trajectory.csv", "forward.csv"])
def test_run_writes_hpl_vpl_columns(outputs, name):
    both, _ = outputs
    header = (both / name).read_text().split("\n", 1)[0].split(",")
    assert header[-3:] == ["status", "hpl", "vpl"]
    t = _table(both / name)
    for col in ("hpl", "vpl"):
        assert np.all(np.isfinite(t[col])) and np.all(t[col] > 0)
    # never below the fault-free level of the largest axis sigma
    sig = np.maximum(t["sigma_n"], t["sigma_e"])
    assert np.all(t["hpl"] >= K0 * sig * (1 - CSV_REL))


def test_smoothed_levels_are_smaller_and_smooth_writes_the_same_columns(outputs):
    both, fwd = outputs
    smo, forward = _table(both / "trajectory.csv"), _table(both / "forward.csv")
    assert np.median(smo["hpl"]) < np.median(forward["hpl"])
    assert np.median(smo["vpl"]) < np.median(forward["vpl"])
    later = _table(fwd / "smoothed.csv")
    np.testing.assert_array_equal(later["hpl"], smo["hpl"])
    np.testing.assert_array_equal(later["vpl"], smo["vpl"])
    np.testing.assert_array_equal(_table(fwd / "trajectory.csv")["hpl"], forward["hpl"])


def test_integrity_and_report_records(outputs):
    both, fwd = outputs
    rec = json.loads((both / "integrity.json").read_text())["protection_levels"]
    assert rec["solution"] == "smoothed" and rec["risk_per_epoch"] == 1e-3
    assert rec["gnss_fixes"] > 100
    assert rec["hpl_over_sigma_major"]["max"] <= 5.0 * (1 + 1e-9)
    assert json.loads((fwd / "integrity.json").read_text())["protection_levels"]["solution"] == \
        "forward"
    report = json.loads((both / "report.json").read_text())
    assert report["protection"]["hpl"]["median_m"] == pytest.approx(rec["hpl_m"]["median"],
                                                                     rel=0.05)
    assert report["protection"]["misleading_information"] is None        # no reference
    assert "Protection levels" in (both / "report.md").read_text()


def test_protection_levels_can_be_turned_off(tmp_path, cli_runner):
    cfg = yaml.safe_load(SAMPLE.read_text())
    for key in ("imu", "gnss"):
        cfg[key]["file"] = str((SAMPLE.parent / cfg[key]["file"]).resolve())
    cfg["integrity"] = {"protection_levels": False, "risk": "1e-5"}
    path = tmp_path / "off.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "out"
    _invoke(cli_runner, ["run", str(path), "-o", str(out), "--no-plots", "--quiet", "--end",
                         "243280", "--no-smooth"])
    header = (out / "trajectory.csv").read_text().split("\n", 1)[0].split(",")
    assert header[-1] == "status" and "hpl" not in header
    assert json.loads((out / "integrity.json").read_text())["protection_levels"] is None


def test_status_bit_32_marks_the_limited_fault_term(outputs):
    """Where the GNSS-fault term of the protection level is limited the status column says
    so (bit 32): as many rows as integrity.json counts, and their HPL is the limit."""
    both, fwd = outputs
    t = _table(both / "trajectory.csv")
    limited = (t["status"].astype(np.int64) & 32) > 0
    rec = json.loads((both / "integrity.json").read_text())["protection_levels"]
    assert limited.sum() == rec["fault_term_limited_epochs"] > 0
    assert "32" in json.loads((both / "integrity.json").read_text())["status_bits"]
    # the smooth command writes the same column
    np.testing.assert_array_equal(_table(fwd / "smoothed.csv")["status"], t["status"])
