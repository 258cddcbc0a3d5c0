"""The real drive (../shared/data/drive-0708): the vibration-scaled gyro noise on the roughest
stretch, the stale IMU records dropped, and the car's suspension pitch estimated.  The third 30 s outage of the 30 s / 90 s schedule is driven at 14.5 m/s with twice
the body bounce of the rest of the log; with a fixed gyro PSD the forward error there reaches
~49 m, with the PSD following the vibration power ~13 m."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data" / "drive-0708"

pytestmark = pytest.mark.skipif(not (SHARED / "imu_1934.csv").exists(),
                                reason="../shared/data/drive-0708 is not present")


def _real_drive():
    spec = importlib.util.spec_from_file_location("real_drive", ROOT / "benchmarks" / "real_drive.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("real_drive", module)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    rd = _real_drive()
    work = tmp_path_factory.mktemp("drive")
    gnss_csv = rd.convert_gnss(work)
    config = rd.write_configs(work)["hand"]
    t0, t1 = rd.imu_span()
    windows = rd.schedule_windows(t0, t1, 30.0, 90.0)
    return rd, work, config, windows, rd.read_csv(gnss_csv)


def _run_windows(drive, config: Path, tag: str, windows) -> list[dict]:
    """insproc run of ``config`` with GNSS removed in ``windows``: per window the forward and
    smoothed errors against the RTK fixes (benchmarks/real_drive.py's evaluation)."""
    from click.testing import CliRunner

    from insproc.cli.main import cli

    rd, work, _, _, gnss = drive
    out = work / f"out-{tag}"
    args = ["run", str(config), "-o", str(out), "--no-plots", "--quiet"]
    for a, b in windows:
        args += ["--gnss-outage", f"{a:.3f},{b:.3f}"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    return rd.evaluate(out, gnss, windows)["windows"]


def _third_window_max(drive, vibration: bool) -> tuple[float, float]:
    _, work, config, windows, _ = drive
    cfg = yaml.safe_load(config.read_text())
    cfg.setdefault("filter", {})["vibration_noise"] = vibration
    path = work / f"vib-{vibration}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    third = _run_windows(drive, path, f"vib-{vibration}", windows)[2]
    return third["forward"]["max_m"], third["smoothed"]["max_m"]


def test_vibration_scaled_gyro_noise_on_the_roughest_stretch(drive):
    fixed_fwd, fixed_smo = _third_window_max(drive, False)
    vib_fwd, vib_smo = _third_window_max(drive, True)
    assert fixed_fwd > 30.0                       # the failure this addresses
    assert vib_fwd < 20.0 and vib_fwd < 0.4 * fixed_fwd
    assert vib_smo <= 1.5 and vib_smo < fixed_smo
    assert np.isfinite([fixed_fwd, fixed_smo, vib_fwd, vib_smo]).all()


def test_dropping_the_stale_imu_records(drive, monkeypatch):
    """The logger re-sent 2 % of the IMU records stale (tests/cli/test_check_cli.py counts
    them); dropped, the trapezoid spans their neighbours.  60 s outages every 300 s, forward
    maxima: 39.9 / 8.8 m dropped against 53.3 / 12.5 m kept."""
    import insproc.integrity.inputs as inputs

    rd, _, config, _, _ = drive
    t0, t1 = rd.imu_span()
    windows = rd.schedule_windows(t0, t1, 60.0, 300.0)

    def maxima(tag):
        return [w["forward"]["max_m"] for w in _run_windows(drive, config, f"stale-{tag}", windows)]

    dropped = maxima("dropped")
    keep_all = inputs.exclusion_mask
    monkeypatch.setattr(inputs, "exclusion_mask",
                        lambda events, sensor, time, values=None: keep_all(events, sensor, time))
    kept = maxima("kept")
    print(f"forward maxima, stale records dropped {dropped}, kept {kept}")
    assert dropped[0] < 0.85 * kept[0] and dropped[1] < kept[1]


def test_suspension_pitch_state_on_the_real_drive(drive):
    """The car preset's suspension-pitch state: the drive's car pitches 0.23 deg per m/s^2
    (a passenger car's squat and dive: a few tenths of a degree per m/s^2), and the second
    60 s outage of the 60 s / 300 s schedule, which brakes to a stop and pulls away, drops
    from 14.1 m (state off) to 8.8 m forward."""
    rd, work, config, _, _ = drive
    t0, t1 = rd.imu_span()
    windows = rd.schedule_windows(t0, t1, 60.0, 300.0)
    found = {}
    for on in (False, True):
        cfg = yaml.safe_load(config.read_text())
        cfg.setdefault("filter", {})["suspension_pitch"] = on
        path = work / f"susp-{on}.yaml"
        path.write_text(yaml.safe_dump(cfg))
        rows = _run_windows(drive, path, f"susp-{on}", windows)
        found[on] = [w["forward"]["max_m"] for w in rows]
    stats = json.loads((work / "out-susp-True" / "run.json").read_text())["stats"]["filter"]
    k = stats["suspension_pitch_rad_per_m_s2"]
    print(f"suspension pitch {np.degrees(k):.3f} deg per m/s^2; forward maxima off {found[False]}, "
          f"on {found[True]}")
    assert np.radians(0.1) < k < np.radians(0.5)
    assert found[True][1] < 0.75 * found[False][1]
    assert found[True][0] < 1.05 * found[False][0]
