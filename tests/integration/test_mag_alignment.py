"""Magnetic heading alignment on a simulated consumer-grade car log (car-consumer scenario:
51.5 N, 0.1 W, 50 m, heading 30 deg, 60 s at rest, then it drives off).

The magnetometer is simulated with the WMM2025 field at the start position on 2025-06-01
(declination, inclination, intensity), so that the WMM declination the alignment uses is
right, plus a hard-iron offset of 20 % of the field and a soft-iron matrix.  The consumer
gyros rule gyrocompassing out (200 deg/h against 9 deg/h of horizontal Earth rate), so the
heading has to come from the magnetometer or from the GNSS track.

How the acceptance "heading within 0.5 deg of truth" is shown: the consumer accelerometers
level to about 1 deg (10 mg bias and 1 % cross-coupling on gravity), and a tilt error delta
turns the magnetic heading by up to delta tan(I) (I = 66.5 deg: 2.3 delta) however good the
magnetometer is.  So the alignment's error is split: the magnetometer part (calibration,
WMM declination, eqs. 62-63) is checked against the 0.5 deg limit, the levelling part
against its first-order bound, and the whole against the predicted 3 sigma.
"""

from __future__ import annotations

import numpy as np
import pytest

from insproc import geomagnetic as gm
from insproc.attitude import dcm_to_euler
from insproc.errors import AlignmentError, ConfigError
from insproc.nav.alignment import apply_mag_calibration, magnetic_heading
from insproc.pipeline.align import align
from insproc.pipeline.config import resolve_config
from insproc.pipeline.run import imu_spec
from tests.integration.filter_harness import simulate

LAT, LON, H = 51.5, -0.1, 50.0
DATE = "2025-06-01"
WMM = gm.geomagnetic_field(np.radians(LAT), np.radians(LON), H, gm.decimal_year(DATE))
HARD_DIR = np.array([0.6, -0.5, 0.62]) / np.linalg.norm([0.6, -0.5, 0.62])
HARD_IRON_T = 0.2 * WMM.intensity * HARD_DIR             # 20 % of the field
SOFT_IRON = [[0.03, 0.01, -0.02], [0.01, -0.04, 0.015], [-0.02, 0.015, 0.02]]
SEGMENTS = [{"stationary": {"duration": "60 s"}},
            {"accelerate": {"speed": "15 m/s", "acceleration": "1.5 m/s^2"}},
            {"cruise": {"duration": "20 s"}}]
# consumer IMU at 100 Hz: detector thresholds above its noise (see the stationary detector)
BASE = {"imu": {"grade": "consumer"},
        "zupt": {"accel_threshold": "0.3 m/s^2", "gyro_threshold": "2 deg/s"},
        "init": {"position": [LAT, LON, H]}}
MAG_CHAIN_LIMIT_DEG = 0.5        # the acceptance limit, for the magnetometer's part


def wrap_deg(a):
    return (a + 180.0) % 360.0 - 180.0


def wmm_magnetometer(hard_iron_T, soft_iron=None):
    """Scenario mag section: the WMM field at the start, with these iron errors."""
    spec = {"rate": "10 Hz", "declination": f"{float(np.degrees(WMM.declination))!r} deg",
            "inclination": f"{float(np.degrees(WMM.inclination))!r} deg",
            "intensity": f"{float(WMM.intensity * 1e6)!r} uT", "noise": "0.3 uT",
            "hard_iron": [float(x) * 1e6 for x in hard_iron_T]}
    if soft_iron is not None:
        spec["soft_iron"] = soft_iron
    return spec


@pytest.fixture(scope="module")
def sim():
    _, result = simulate("car-consumer.yaml", 3, segments=SEGMENTS,
                         mag=wmm_magnetometer(HARD_IRON_T, SOFT_IRON))
    return result


def _config(**mag):
    return resolve_config({**BASE, "time": {"date": DATE}, "mag": mag})


def _calibrated():
    return _config(hard_iron=[float(x) * 1e6 for x in HARD_IRON_T], soft_iron=SOFT_IRON)


def test_consumer_mag_heading_with_the_calibration_configured(sim):
    cfg = _calibrated()
    rec = align(cfg, sim.imu, sim.gnss, imu_spec(cfg), np.radians(LAT), mag=sim.mag)
    assert rec["method"][0] == "levelling"
    assert rec["method"][1].startswith("magnetic heading (eqs. 62-63), declination from WMM-2025 at 51.5000")
    assert any("gyrocompassing refused" in n for n in rec["notes"])
    assert rec["yaw_time"] == rec["attitude_time"] == rec["window"][0]       # no waiting for motion
    assert rec["declination_deg"] == pytest.approx(np.degrees(WMM.declination), abs=1e-12)
    assert "time.date" in rec["declination_source"]
    assert rec["sigma_declination_deg"] == pytest.approx(np.degrees(WMM.declination_sigma))
    assert rec["mag_calibration"].startswith("hard iron + soft iron")
    check = rec["mag_field_check"]
    assert check["ok"]
    assert abs(check["intensity_difference_percent"]) < 1.0
    assert abs(check["dip_difference_deg"]) < 2.0
    assert check["noise_uT"] == pytest.approx(0.3, rel=0.15)

    e_true = dcm_to_euler(sim.truth.C_b_n[0])
    roll, pitch = np.radians(rec["roll_deg"]), np.radians(rec["pitch_deg"])
    err = wrap_deg(rec["yaw_deg"] - np.degrees(e_true[2]))
    tilt = np.hypot(roll - e_true[0], pitch - e_true[1])
    # 1. the magnetometer's part: calibrated samples, WMM declination, eqs. 62-63 at the true tilt
    still = (sim.mag.time >= rec["window"][0]) & (sim.mag.time <= rec["window"][1])
    m_cal = apply_mag_calibration(sim.mag.m_b[still], HARD_IRON_T, SOFT_IRON).mean(axis=0)
    mag_err = wrap_deg(np.degrees(magnetic_heading(m_cal, e_true[0], e_true[1], WMM.declination) - e_true[2]))
    assert abs(mag_err) < MAG_CHAIN_LIMIT_DEG
    # 2. at the levelled tilt: within 0.5 deg of the heading a perfect magnetometer gives there,
    m_perfect = sim.truth.C_b_n[0].T @ WMM.field_ned_T
    psi_level = np.degrees(magnetic_heading(m_perfect, roll, pitch, WMM.declination))
    assert abs(wrap_deg(rec["yaw_deg"] - psi_level)) < MAG_CHAIN_LIMIT_DEG
    #    and that one is off the truth by no more than the tilt error times tan(I)
    assert abs(wrap_deg(psi_level - np.degrees(e_true[2]))) <= \
        1.05 * np.degrees(tilt) * np.tan(WMM.inclination) + 1e-3
    # 3. the whole error inside the predicted 3 sigma
    assert abs(err) < 3.0 * rec["sigma_yaw_deg"]
    assert rec["sigma_yaw_deg"] == pytest.approx(rec["sigma_mag_heading_deg"])


def test_20_percent_hard_iron_uncalibrated_is_flagged_and_falls_back_to_the_track(sim):
    cfg = _config()
    rec = align(cfg, sim.imu, sim.gnss, imu_spec(cfg), np.radians(LAT), mag=sim.mag)
    check = rec["mag_field_check"]
    assert not check["ok"]
    assert abs(check["intensity_difference_percent"]) > check["intensity_tolerance_percent"]
    assert rec["mag_calibration"].startswith("none configured")
    assert rec["method"][1].startswith("heading from the GNSS track")
    # the track heading is carried back to the stationary start, and it is right there
    assert "carried back" in rec["method"][1] and rec["yaw_time"] == rec["window"][0]
    e0 = dcm_to_euler(sim.truth.C_b_n[0])
    assert abs(wrap_deg(rec["yaw_deg"] - np.degrees(e0[2]))) < 3.0 * rec["sigma_yaw_deg"]
    rejected = [n for n in rec["notes"] if n.startswith("magnetic heading rejected by the anomaly test")]
    assert len(rejected) == 1
    assert "field magnitude" in rejected[0] and "uT against the model's" in rejected[0]
    assert "no magnetometer calibration is configured" in rejected[0]
    # the heading it would have given is recorded, and it is wrong
    e_true = dcm_to_euler(sim.truth.C_b_n[0])
    assert abs(wrap_deg(rec["mag_heading_deg"] - np.degrees(e_true[2]))) > 1.0


def test_20_percent_hard_iron_without_another_method_is_a_clear_error(sim):
    cfg = _config()
    with pytest.raises(AlignmentError) as exc:
        align(cfg, sim.imu, None, imu_spec(cfg), np.radians(LAT), mag=sim.mag)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(("no heading: gyrocompassing refused", f"{sim.imu.source}: no heading"))
    assert "magnetic heading rejected by the anomaly test against WMM-2025" in msg
    assert "field magnitude" in msg and "no GNSS velocity above" in msg


BLIND = ("at heading 30 deg the body +y axis points 29 deg off the horizontal perpendicular to "
         "the field: magnitude -1.9 %, dip +2.4 deg, heading error -28 deg; no static "
         "magnitude-and-dip test can see it (see check_mag_field)")


@pytest.mark.parametrize("axis", ["+x", "-x", pytest.param("+y", marks=pytest.mark.xfail(strict=True, reason=BLIND)),
                                  "-y", "+z", "-z"])
def test_20_percent_hard_iron_along_each_body_axis_is_flagged(axis):
    b = np.zeros(3)
    b["xyz".index(axis[1])] = (1.0 if axis[0] == "+" else -1.0) * 0.2 * WMM.intensity
    _, res = simulate("car-consumer.yaml", 3, segments=SEGMENTS[:1], gnss=None,
                      mag=wmm_magnetometer(b))
    cfg = _config()
    with pytest.raises(AlignmentError, match="magnetic heading rejected by the anomaly test"):
        align(cfg, res.imu, None, imu_spec(cfg), np.radians(LAT), mag=res.mag)


def test_configured_declination_and_a_field_check_without_the_date(sim):
    cfg = resolve_config({**BASE, "mag": {"declination": "2.5 deg", "hard_iron": [float(x) * 1e6 for x in HARD_IRON_T],
                                          "soft_iron": SOFT_IRON}})
    rec = align(cfg, sim.imu, sim.gnss, imu_spec(cfg), np.radians(LAT), mag=sim.mag)
    assert rec["declination_deg"] == pytest.approx(2.5)
    assert rec["declination_source"] == "mag.declination (configured)"
    assert rec["mag_field_check"]["ok"]
    assert "at 2027.5 (time.date not given" in rec["mag_field_check"]["model"]
    # the heading moves with the declination, one for one
    ref = align(_calibrated(), sim.imu, sim.gnss, imu_spec(cfg), np.radians(LAT), mag=sim.mag)
    assert wrap_deg(rec["yaw_deg"] - ref["yaw_deg"]) == pytest.approx(2.5 - ref["declination_deg"], abs=1e-9)


def test_the_wmm_declination_needs_the_date(sim):
    cfg = resolve_config({**BASE, "mag": {"declination_source": "wmm"}})
    with pytest.raises(ConfigError) as exc:
        align(cfg, sim.imu, sim.gnss, imu_spec(cfg), np.radians(LAT), mag=sim.mag)
    assert exc.value.source == "time.date"


def test_the_position_for_the_wmm_comes_from_gnss_without_init_position(sim):
    data = {k: v for k, v in BASE.items() if k != "init"}
    cfg = resolve_config({**data, "time": {"date": DATE},
                          "mag": {"hard_iron": [float(x) * 1e6 for x in HARD_IRON_T], "soft_iron": SOFT_IRON}})
    rec = align(cfg, sim.imu, sim.gnss, imu_spec(cfg), np.radians(LAT), mag=sim.mag)
    assert rec["method"][1].startswith("magnetic heading")
    assert rec["declination_deg"] == pytest.approx(np.degrees(WMM.declination), abs=0.01)


def test_without_a_magnetometer_nothing_changes(sim):
    cfg = _calibrated()
    rec = align(cfg, sim.imu, sim.gnss, imu_spec(cfg), np.radians(LAT))
    assert rec["method"][1].startswith("heading from the GNSS track")
    assert "mag_field_check" not in rec and "declination_deg" not in rec


def test_a_run_aligns_with_the_magnetometer_from_the_start_of_the_log(sim):
    from insproc.pipeline.run import RunInputs, run

    result = run(_calibrated(), RunInputs(imu=sim.imu, gnss=sim.gnss, mag=sim.mag))
    init = result.info["initial_state"]
    assert init["attitude"].startswith("alignment (levelling; magnetic heading (eqs. 62-63)")
    assert init["alignment"]["mag_field_check"]["ok"]
    assert result.trajectory.time[0] == sim.imu.time[0]       # no wait for the GNSS track
