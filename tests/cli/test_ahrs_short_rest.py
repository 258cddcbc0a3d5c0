"""A log that starts with exactly the AHRS's shortest rest (ahrs.bias_window, 2 s) then
walks: the stationary test flags a little less (its window ends the rest early), yet the rest
is long enough, and the gyro biases start from its mean rate, within the sigma given of the
simulated bias (turn-on bias plus g-sensitivity; the Earth rate is neglected).  A rest
shorter by a third of the window is not."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from insproc.cli.main import cli

SCENARIO = """\
name: short-rest
seed: 12
start: {{position: [52.2, 0.12, 20], heading: 40 deg}}
platform: pedestrian
gait: {{mount: body, step_length: 0.75 m, step_frequency: 1.85 Hz}}
imu: {{rate: 100 Hz, kind: rate, grade: consumer}}
segments:
  - stationary: {{duration: {rest} s}}
  - walk: {{duration: 12 s}}
"""


def start_of(tmp_path, rest: float) -> tuple[dict, np.ndarray]:
    (tmp_path / "s.yaml").write_text(SCENARIO.format(rest=rest))
    r = CliRunner().invoke(cli, ["simulate", str(tmp_path / "s.yaml"), "-o", str(tmp_path / "sim"),
                                 "--quiet"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(cli, ["ahrs", "--imu", str(tmp_path / "sim" / "imu.csv"),
                                 "--imu-grade", "consumer", "--platform", "pedestrian-body",
                                 "-o", str(tmp_path / "o"), "--no-plots"], catch_exceptions=False)
    assert r.exit_code in (0, 1), r.output
    info = json.loads((tmp_path / "o" / "ahrs.json").read_text())["info"]["gyro_bias_start"]
    errors = json.loads((tmp_path / "sim" / "scenario.json").read_text())["imu"]["errors"]["errors"]
    f_b = np.array([0.0, 0.0, -9.81])                  # at rest, level: FRD, z down
    b_g = np.asarray(errors["b_g_rad_per_s"]) + np.asarray(errors["G_g_rad_per_s_per_m_per_s2"]) @ f_b
    return info, np.degrees(b_g) * 3600.0


def test_a_rest_of_exactly_the_shortest_window_starts_the_biases(tmp_path):
    info, b_g = start_of(tmp_path, 2.0)
    assert info["verified"], info["reason"]
    assert info["window_s"][1] < 2.0                  # the test's flags end before the rest
    err = np.asarray(info["gyro_bias_deg_per_h"]) - b_g
    # 15 deg/h: the Earth rate the neglected-Earth-rate bias carries
    assert np.all(np.abs(err) < 3.0 * info["sigma_deg_per_h"] + 15.0), (err, info)


@pytest.mark.parametrize("rest", [1.6])
def test_a_shorter_rest_is_refused(tmp_path, rest):
    info, _ = start_of(tmp_path, rest)
    assert not info["verified"] and "s at rest (at least 2 s needed)" in info["reason"], info
