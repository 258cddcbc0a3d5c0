"""Magnetometer hard/soft-iron calibration by ellipsoid fit, on simulated swinging logs."""

import numpy as np
import pytest

from insproc import geomagnetic as gm
from insproc.attitude import euler_to_dcm
from insproc.nav.alignment import apply_mag_calibration, magnetic_heading
from insproc.sensors.magcal import calibrate

FIELD = gm.geomagnetic_field(np.radians(51.5), np.radians(-0.1), 50.0, 2025.5)
S_TRUE = np.array([[0.03, 0.01, -0.02], [0.01, -0.04, 0.015], [-0.02, 0.015, 0.02]])
B_TRUE = 0.2 * FIELD.intensity * np.array([0.6, -0.5, 0.62]) / np.linalg.norm([0.6, -0.5, 0.62])


def swing(rng, n, roll_max=180.0, pitch_max=90.0, noise=0.3e-6):
    euler = np.column_stack([rng.uniform(-roll_max, roll_max, n), rng.uniform(-pitch_max, pitch_max, n),
                             rng.uniform(-180, 180, n)])
    C = euler_to_dcm(np.radians(euler))
    u = np.einsum("nji,j->ni", C, FIELD.field_ned_T)            # C_n_b m_n
    m = u @ (np.eye(3) + S_TRUE).T + B_TRUE + rng.normal(size=(n, 3)) * noise
    return np.radians(euler), m


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_calibration_recovers_hard_and_soft_iron(seed):
    rng = np.random.default_rng(seed)
    _, m = swing(rng, 2000)
    cal = calibrate(m, intensity=FIELD.intensity)
    err_b = np.linalg.norm(cal.hard_iron - B_TRUE) / FIELD.intensity
    err_s = np.abs(cal.soft_iron - S_TRUE).max()
    print(f"hard iron error {100 * err_b:.3f} % of the field, soft iron max error {err_s:.4f}, "
          f"residual {cal.residual:.4f}, coverage {np.round(cal.coverage, 3)}")
    assert err_b < 0.02 and err_s < 0.02 * np.abs(S_TRUE).max() + 0.002
    # after calibration the magnetic heading (true tilt, noise-free probes: the calibration's
    # own share) is within 1 deg
    euler, m2 = swing(np.random.default_rng(seed + 10), 200, roll_max=20.0, pitch_max=20.0, noise=0.0)
    fixed = apply_mag_calibration(m2, cal.hard_iron, cal.soft_iron)
    psi = np.array([magnetic_heading(fixed[k], euler[k, 0], euler[k, 1], FIELD.declination)
                    for k in range(len(m2))])
    d = np.degrees(np.angle(np.exp(1j * (psi - euler[:, 2]))))
    print(f"heading error after calibration: max {np.abs(d).max():.3f} deg")
    assert np.abs(d).max() < 1.0
    raw = np.array([magnetic_heading(m2[k], euler[k, 0], euler[k, 1], FIELD.declination)
                    for k in range(len(m2))])
    assert np.abs(np.degrees(np.angle(np.exp(1j * (raw - euler[:, 2]))))).max() > 5.0


def test_a_log_without_enough_orientations_is_refused():
    rng = np.random.default_rng(4)
    _, m = swing(rng, 2000, roll_max=3.0, pitch_max=3.0)       # a level turn only
    with pytest.raises(ValueError, match="too few orientations"):
        calibrate(m, intensity=FIELD.intensity)


def test_magcal_cli_writes_a_calibration_that_configs_read(cli_runner, tmp_path):
    import json

    import yaml

    from insproc.cli.main import cli
    from insproc.io.csv import write_mag
    from insproc.pipeline.config import resolve_config
    from insproc.timeseries import MagData

    _, m = swing(np.random.default_rng(7), 1500)
    write_mag(MagData(time=np.arange(len(m)) * 0.1, m_b=m), tmp_path / "mag.csv")
    out = tmp_path / "cal.yaml"
    r = cli_runner.invoke(cli, ["magcal", "--mag", str(tmp_path / "mag.csv"), "--init-pos",
                                "51.5,-0.1,50", "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    rec = json.loads(r.stdout)
    assert rec["intensity_from"].startswith("WMM")
    cfg = resolve_config(yaml.safe_load(out.read_text()))
    np.testing.assert_allclose(cfg["mag.hard_iron"], B_TRUE, atol=0.02 * FIELD.intensity)
    np.testing.assert_allclose(np.asarray(cfg["mag.soft_iron"]), S_TRUE, atol=2e-3)
    # a level turn only: refused with the reason, nothing written
    _, flat = swing(np.random.default_rng(8), 800, roll_max=2.0, pitch_max=2.0)
    write_mag(MagData(time=np.arange(len(flat)) * 0.1, m_b=flat), tmp_path / "flat.csv")
    r = cli_runner.invoke(cli, ["magcal", "--mag", str(tmp_path / "flat.csv"), "--intensity", "48.9",
                                "-o", str(tmp_path / "flat.yaml")])
    assert r.exit_code == 2 and "too few orientations" in r.output
    assert not (tmp_path / "flat.yaml").exists()
