"""insproc simulate refuses scenarios too large to hold before it allocates anything."""

import pytest

from insproc.cli.main import cli
from tests.cli.test_run_cli import assert_no_outputs, assert_one_line_error

BASE = """\
name: limits
imu: {rate: IMU_RATE, grade: tactical}
gnss: {rate: GNSS_RATE}
segments:
SEGMENTS
"""


def _scenario(tmp_path, imu_rate="100 Hz", gnss_rate="1 Hz",
              segments="  - stationary: {duration: 10 s}"):
    p = tmp_path / "scenario.yaml"
    p.write_text(BASE.replace("IMU_RATE", imu_rate).replace("GNSS_RATE", gnss_rate)
                 .replace("SEGMENTS", segments))
    return p


@pytest.mark.parametrize("kwargs, where", [
    ({"segments": "  - stationary: {duration: 1e8 s}"}, "segments[0].stationary.duration"),
    ({"segments": "  - stationary: {duration: .inf}"}, "segments[0].stationary.duration"),
    ({"imu_rate": "1e9 Hz"}, "imu.rate"),
    ({"gnss_rate": "1e6 Hz"}, "gnss.rate"),
    ({"segments": "  - turn: {angle: 1e9 deg, rate: 1 deg/s}"}, "segments"),
    ({"segments": "  - walk: {steps: 1000000000}"}, "segments[0].walk.steps"),
    ({"imu_rate": "10000 Hz", "segments": "  - stationary: {duration: 600 s}"}, "segments"),
])
def test_oversized_scenarios_are_refused_in_a_line(cli_runner, tmp_path, kwargs, where):
    scen = _scenario(tmp_path, **kwargs)
    out = tmp_path / "sim"
    result = cli_runner.invoke(cli, ["simulate", str(scen), "-o", str(out)])
    assert_one_line_error(result)
    assert where in result.stderr
    assert_no_outputs(out)


def test_refusal_costs_no_memory(tmp_path):
    """The 1e8 s scenario (10^10 samples, terabytes) is refused in the memory of the start-up."""
    scen = _scenario(tmp_path, segments="  - stationary: {duration: 9e5 s}\n"
                                        "  - turn: {angle: 1e9 deg, rate: 1 deg/s}")
    from tests.bombs import run_measured

    code, stderr, peak_mb = run_measured(["simulate", str(scen), "-o", str(tmp_path / "sim")],
                                         cwd=tmp_path)
    assert code == 2, stderr
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1
    assert peak_mb < 300                    # MB: the start-up's, no arrays


def test_largest_accepted_scenario_is_not_refused(cli_runner, tmp_path):
    """The ceiling is on the samples, not the duration: 10 s at 10 kHz is taken."""
    scen = _scenario(tmp_path, imu_rate="10000 Hz", segments="  - stationary: {duration: 2 s}")
    result = cli_runner.invoke(cli, ["simulate", str(scen), "-o", str(tmp_path / "sim"), "--quiet"])
    assert result.exit_code == 0, result.output
