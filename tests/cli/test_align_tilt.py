"""A land platform that levels on its side: the IMU's axes are not the vehicle's (a finding)."""

import json

import pytest

from insproc.cli.main import cli
from insproc.pipeline.align import LAND_TILT_DEG, tilt_findings
from tests.cli.test_align_cli import static_logs  # noqa: F401  (module fixture)


def _on_its_side(src, dst):
    """The IMU rotated +90 deg about its x axis: its y axis along the vehicle's down."""
    import polars as pl

    t = pl.read_csv(src)
    t = t.with_columns(dtheta_y=t["dtheta_z"], dtheta_z=-t["dtheta_y"],
                       dvel_y=t["dvel_z"], dvel_z=-t["dvel_y"])
    t.write_csv(dst)
    return dst


@pytest.mark.parametrize("platform, finding", [("car", True), ("robot", True),
                                               ("pedestrian-handheld", False)])
def test_imu_on_its_side_is_named(cli_runner, static_logs, tmp_path, platform, finding):  # noqa: F811
    imu = _on_its_side(static_logs["aviation"] / "imu.csv", tmp_path / "side.csv")
    r = cli_runner.invoke(cli, ["align", "--imu", str(imu), "--imu-grade", "aviation",
                                "--platform", platform, "--init-pos", "51.5,-0.13,30",
                                "-o", str(tmp_path / "a")])
    rec = json.loads((tmp_path / "a" / "alignment.json").read_text())
    assert abs(rec["roll_deg"]) == pytest.approx(90.0, abs=3.0)   # the simulated 1 deg roll + 90
    lines = [ln for ln in r.stderr.splitlines() if "levels at roll" in ln]
    if finding:
        assert len(lines) == 1 and "axis points down" in lines[0] and "imu.format.axes" in lines[0]
        assert "+y axis" in lines[0] or "-y axis" in lines[0]
    else:
        assert not lines


def test_upright_imu_has_no_finding(cli_runner, static_logs, tmp_path):  # noqa: F811
    r = cli_runner.invoke(cli, ["align", "--imu", str(static_logs["aviation"] / "imu.csv"),
                                "--imu-grade", "aviation", "--platform", "car",
                                "--init-pos", "51.5,-0.13,30", "-o", str(tmp_path / "a")])
    assert r.exit_code == 0 and "levels at roll" not in r.stderr


@pytest.mark.parametrize("roll, pitch, axis", [(90, 0, "+y"), (-90, 0, "-y"), (0, 89, "-x"),
                                               (0, -89, "+x"), (180, 0, "-z")])
def test_the_down_axis_is_named(roll, pitch, axis):
    rec = {"roll_deg": roll, "pitch_deg": pitch, "window": (0.0, 5.0)}
    found = tilt_findings(rec, "car", constrained=True)
    assert len(found) == 1 and found[0].severity == "error" and f"{axis} axis" in found[0].detail


def test_a_steep_ramp_is_not_a_mounting():
    rec = {"roll_deg": 10.0, "pitch_deg": LAND_TILT_DEG - 1, "window": (0.0, 5.0)}
    assert tilt_findings(rec, "robot") == []
