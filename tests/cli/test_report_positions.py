"""Positions-only references: a simulated run, RTK-like fixes written from its truth (5 Hz,
2 cm noise, a 20 s gap in a turn, at the antenna), compared by `insproc report --truth`
and `insproc run --truth`, against the errors the full truth gives at the same epochs."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from insproc import earth
from insproc.cli.main import cli
from insproc.io.csv import read_trajectory
from insproc.report.metrics import compare, interpolate_trajectory, ned_position_error
from insproc.timeseries import GnssData
from tests.cli.test_run_cli import assert_one_line_error

SCENARIO = """\
name: report-positions
seed: 7
start: {position: [47.3, 8.5, 420], heading: 10 deg}
imu: {rate: 50 Hz, kind: rate}
gnss: {rate: 1 Hz, sigma: 0.3 m, lever_arm: [0.5, -0.3, -1.2]}
segments:
  - stationary: {duration: 3 s}
  - accelerate: {speed: 8 m/s, acceleration: 2 m/s^2}
  - cruise: {duration: 10 s}
  - turn: {angle: 120 deg, rate: 6 deg/s}
  - cruise: {duration: 10 s}
  - turn: {angle: -90 deg, rate: 9 deg/s}
  - cruise: {duration: 12 s}
"""
LEVER_ARM_B_M = np.array([0.5, -0.3, -1.2])   # IMU -> reference antenna, body FRD [m]
GAP_S = (20.0, 40.0)                          # no reference fixes here (inside the 120 deg turn)
NOISE_M = 0.02                                # reference noise per axis, 1 sigma [m]
REF_STEP = 10                                 # every 10th truth sample (5 Hz) ...
REF_FIRST = 5                                 # ... half-way between the 10 Hz solution epochs
SOLUTION_STEP = 5                             # the report gets the solution at 10 Hz
TOL_M = 2e-3                                  # interpolation of the 10 Hz solution, CSV decimals


def _antenna(truth, k, noise_n):
    """Antenna positions (exact lever arm through the truth attitude) plus NED noise."""
    r_e = earth.llh_to_ecef(truth.L_b[k], truth.lambda_b[k], truth.h_b[k])
    C_n_e = np.swapaxes(earth.C_e_n(truth.L_b[k], truth.lambda_b[k]), -1, -2)
    d_n = truth.C_b_n[k] @ LEVER_ARM_B_M + noise_n
    return earth.ecef_to_llh(r_e + np.einsum("nij,nj->ni", C_n_e, d_n))


def _write_positions(path, time, L, lam, h, header=("time", "lat", "lon", "height"), sep=","):
    rows = [sep.join(header)]
    rows += [sep.join((f"{t:.3f}", f"{np.degrees(a):.10f}", f"{np.degrees(b):.10f}", f"{c:.4f}"))
             for t, a, b, c in zip(time, L, lam, h)]
    path.write_text("\n".join(rows) + "\n")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """simulate -> run; the solution thinned to 10 Hz; RTK-like references from the truth."""
    root = tmp_path_factory.mktemp("positions")
    (root / "scenario.yaml").write_text(SCENARIO)
    runner = CliRunner()
    res = runner.invoke(cli, ["simulate", str(root / "scenario.yaml"), "-o", str(root / "sim"),
                              "--quiet"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(cli, ["run", "--imu", str(root / "sim" / "imu.csv"),
                              "--gnss", str(root / "sim" / "gnss.csv"),
                              "--lever-arm", "0.5,-0.3,-1.2", "--init-att", "0,0,10",
                              "--imu-grade", "tactical", "--no-plots", "--quiet",
                              "-o", str(root / "run")])
    assert res.exit_code in (0, 1), res.output
    truth = read_trajectory(root / "sim" / "truth.csv")
    solution = read_trajectory(root / "run" / "trajectory.csv")
    assert np.allclose(solution.time, truth.time)
    from insproc.io.csv import write_trajectory

    thin = solution.take(slice(0, None, SOLUTION_STEP))
    write_trajectory(thin, root / "solution.csv")

    k = np.arange(REF_FIRST, len(truth), REF_STEP)
    k = k[~((truth.time[k] > GAP_S[0]) & (truth.time[k] < GAP_S[1]))]
    noise_n = np.random.default_rng(3).normal(0.0, NOISE_M, (k.size, 3))
    L_a, lam_a, h_a = _antenna(truth, k, noise_n)
    _write_positions(root / "rtk.csv", truth.time[k], L_a, lam_a, h_a)
    # the known error at the reference epochs: full solution minus truth, minus the noise
    known = ned_position_error(solution.L_b[k], solution.lambda_b[k], solution.h_b[k],
                               truth.L_b[k], truth.lambda_b[k], truth.h_b[k]) - noise_n
    return {"root": root, "truth": truth, "solution": solution, "thin": thin, "k": k,
            "known": known, "noise": noise_n, "L_a": L_a, "lam_a": lam_a, "h_a": h_a}


def invoke(args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def _horizontal_rms(e):
    return float(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)))


def test_statistics_against_the_known_truth_error(run, tmp_path):
    res = invoke(["report", run["root"] / "solution.csv", "--truth", run["root"] / "rtk.csv",
                  "--lever-arm", "0.5,-0.3,-1.2", "-o", tmp_path / "rep", "--format", "json",
                  "--no-plots"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    comp, known = data["comparison"], run["known"]
    st, info = comp["stats"], comp["info"]
    assert info["reference_kind"] == "positions" and info["lever_arm_attitude"] == "solution"
    assert info["compared_epochs"] == run["k"].size
    hor = np.hypot(known[:, 0], known[:, 1])
    assert st["position"]["horizontal"]["rms_m"] == pytest.approx(_horizontal_rms(known), abs=TOL_M)
    assert st["position"]["horizontal"]["max_m"] == pytest.approx(hor.max(), abs=TOL_M)
    assert st["position"]["horizontal"]["cep95_m"] == pytest.approx(np.percentile(hor, 95), abs=TOL_M)
    for i, axis in enumerate(("north", "east", "down")):
        assert st["position"][axis]["rms_m"] == pytest.approx(
            float(np.sqrt(np.mean(known[:, i] ** 2))), abs=TOL_M)
    assert st["position"]["3d"]["rms_m"] == pytest.approx(
        float(np.sqrt(np.mean(np.sum(known ** 2, axis=1)))), abs=TOL_M)
    # velocity and attitude: omitted with the reason, never zero-filled
    assert st["velocity"] is None and st["attitude"] is None
    assert "positions only" in st["omitted"]["velocity"]
    assert "positions only" in st["omitted"]["attitude"]
    assert st["consistency"]["velocity"] is None and st["consistency"]["attitude"] is None
    assert st["consistency"]["position"] is not None       # the solution's sigmas, interpolated
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "Velocity and attitude errors are omitted" in md
    assert "velocity north" not in md and "attitude yaw" not in md
    assert "recognised" in data["info"]["reference_layout"] or \
        "canonical positions" in data["info"]["reference_layout"]


def test_the_reference_gap_is_not_bridged(run):
    """No epoch inside the 20 s gap is compared; interpolating the reference across it would
    be off by metres in the turn (checked against the truth), the comparison is not."""
    ref = GnssData(time=run["truth"].time[run["k"]], L_a=run["L_a"], lambda_a=run["lam_a"],
                   h_a=run["h_a"], source="rtk")
    comp = compare(run["thin"], ref, l_ba_b=LEVER_ARM_B_M)
    assert not np.any((comp.time > GAP_S[0]) & (comp.time < GAP_S[1]))
    (a, b), = comp.info["reference_gaps_s"]
    assert a == pytest.approx(GAP_S[0], abs=0.2) and b == pytest.approx(GAP_S[1], abs=0.2)
    assert comp.stats["position"]["horizontal"]["max_m"] < np.hypot(
        run["known"][:, 0], run["known"][:, 1]).max() + TOL_M
    # the power of the check: a straight line across the gap misses the truth by metres
    i = np.searchsorted(ref.time, GAP_S[0])
    truth = run["truth"]
    mid = np.searchsorted(truth.time, 0.5 * sum(GAP_S))
    u = (truth.time[mid] - ref.time[i - 1]) / (ref.time[i] - ref.time[i - 1])
    chord = ned_position_error(
        ref.L_a[i - 1] + u * (ref.L_a[i] - ref.L_a[i - 1]),
        ref.lambda_a[i - 1] + u * (ref.lambda_a[i] - ref.lambda_a[i - 1]),
        ref.h_a[i - 1], truth.L_b[mid:mid + 1], truth.lambda_b[mid:mid + 1], truth.h_b[mid:mid + 1])
    assert np.hypot(chord[0, 0], chord[0, 1]) > 10.0
    # the coverage counts the gap out: the trajectory epochs inside it are not covered
    inside = np.mean((run["thin"].time > GAP_S[0]) & (run["thin"].time < GAP_S[1]))
    assert comp.info["overlap_fraction"] == pytest.approx(1.0 - inside, abs=0.01)


def test_lever_arm_through_the_solution_attitude(run):
    """The antenna fixes moved to the IMU through the solution's attitude give the known IMU
    error to the solution's attitude error times the lever arm (mm); without it, ~1.3 m."""
    ref = GnssData(time=run["truth"].time[run["k"]], L_a=run["L_a"], lambda_a=run["lam_a"],
                   h_a=run["h_a"], source="rtk")
    with_arm = compare(run["thin"], ref, l_ba_b=LEVER_ARM_B_M)
    truth_at = run["truth"].take(run["k"])
    sol_at = interpolate_trajectory(run["thin"], truth_at.time)
    from insproc.attitude import dcm_to_rotvec

    att_err = np.linalg.norm(dcm_to_rotvec(np.swapaxes(truth_at.C_b_n, -1, -2) @ sol_at.C_b_n), axis=1)
    bound = att_err * np.linalg.norm(LEVER_ARM_B_M) + TOL_M
    resid = np.linalg.norm(with_arm.dr_n - run["known"], axis=1)
    assert np.all(resid <= bound), float(np.max(resid - bound))
    without = compare(run["thin"], ref)
    offset = np.linalg.norm(without.dr_n - run["known"], axis=1)
    assert np.all(np.abs(offset - np.linalg.norm(LEVER_ARM_B_M)) < 0.01)


def test_recognised_headers_and_column_map(run, tmp_path):
    """Inertial Explorer-style, `latitude_deg,longitude_deg,altitude_m`, whitespace with a
    comment preamble, and a foreign layout through the config's truth.format: the same
    statistics as the canonical positions file."""
    t, L, lam, h = run["truth"].time[run["k"]], run["L_a"], run["lam_a"], run["h_a"]
    files = {
        "ie.csv": (("GPSTime [s]", "Latitude [deg]", "Longitude [deg]", "H-Ell [m]"), ","),
        "px4.csv": (("time", "latitude_deg", "longitude_deg", "altitude_m"), ","),
        "tab.txt": (("t", "lat", "lng", "alt"), "\t"),
    }
    base = ["--lever-arm", "0.5,-0.3,-1.2", "--format", "json", "--no-plots"]
    ref = json.loads(invoke(["report", run["root"] / "solution.csv", "--truth",
                             run["root"] / "rtk.csv", "-o", tmp_path / "canon"] + base).stdout)
    expected = ref["comparison"]["stats"]["position"]
    for name, (header, sep) in files.items():
        _write_positions(tmp_path / name, t, L, lam, h, header, sep)
        res = invoke(["report", run["root"] / "solution.csv", "--truth", tmp_path / name,
                      "-o", tmp_path / name.replace(".", "_")] + base)
        assert res.exit_code == 0, (name, res.output)
        got = json.loads(res.stdout)
        assert got["comparison"]["stats"]["position"] == expected, name
        assert got["info"]["reference_layout"].startswith("recognised header"), name
    # a layout no tool writes: ms, ';', other names -> truth.format in the run's config
    rows = ["epoch_ms;phi;lam;hgt"] + [f"{1000 * a:.0f};{np.degrees(b):.10f};{np.degrees(c):.10f};{d:.4f}"
                                       for a, b, c, d in zip(t, L, lam, h)]
    (tmp_path / "odd.csv").write_text("\n".join(rows) + "\n")
    args = ["report", run["root"] / "solution.csv", "--truth", tmp_path / "odd.csv"]
    assert_one_line_error(invoke(args + ["-o", tmp_path / "odd0"] + base), "truth.format")
    (tmp_path / "run.yaml").write_text(
        "truth:\n  format:\n    columns: {time: epoch_ms, lat: phi, lon: lam, height: hgt}\n"
        "    units: {time: ms}\n    delimiter: ';'\n")
    res = invoke(args + ["--config", tmp_path / "run.yaml", "-o", tmp_path / "odd1"] + base)
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)["comparison"]["stats"]["position"]
    for group in ("north", "east", "down", "horizontal", "3d"):
        assert got[group] == pytest.approx(expected[group], abs=1e-9), group


def test_ambiguous_header_is_refused(run, tmp_path):
    t, L, lam, h = run["truth"].time[run["k"]], run["L_a"], run["lam_a"], run["h_a"]
    _write_positions(tmp_path / "two.csv", t, L, lam, h, ("GPSTime", "Latitude", "Longitude", "H-Ell"))
    text = (tmp_path / "two.csv").read_text().splitlines()
    text = [text[0] + ",altitude"] + [r + ",1.0" for r in text[1:]]
    (tmp_path / "two.csv").write_text("\n".join(text) + "\n")
    res = invoke(["report", run["root"] / "solution.csv", "--truth", tmp_path / "two.csv",
                  "-o", tmp_path / "rep", "--no-plots"])
    assert_one_line_error(res, "height twice", "truth.format")


def test_report_with_figures_and_run_truth(run, tmp_path):
    """The figures without velocity/attitude error panels; `insproc run --truth` with the
    positions (at the IMU: the run's report applies no lever arm) gives the same statistics
    as `insproc report`."""
    res = invoke(["report", run["root"] / "solution.csv", "--truth", run["root"] / "rtk.csv",
                  "--lever-arm", "0.5,-0.3,-1.2", "-o", tmp_path / "rep"])
    assert res.exit_code == 0, res.output
    assert "velocity and attitude errors omitted" in res.stdout
    names = {p.name for p in (tmp_path / "rep" / "figures").iterdir()}
    assert {"track.png", "horizontal_error.png", "position_error.png"} <= names
    assert not names & {"velocity_error.png", "attitude_error.png"}

    truth = run["truth"]
    k = run["k"]
    _write_positions(tmp_path / "imu_rtk.csv", truth.time[k], truth.L_b[k], truth.lambda_b[k],
                     truth.h_b[k])
    root = run["root"]
    res = invoke(["run", "--imu", root / "sim" / "imu.csv", "--gnss", root / "sim" / "gnss.csv",
                  "--lever-arm", "0.5,-0.3,-1.2", "--init-att", "0,0,10", "--imu-grade",
                  "tactical", "--no-plots", "--quiet", "--truth", tmp_path / "imu_rtk.csv",
                  "-o", tmp_path / "run"])
    assert res.exit_code in (0, 1), res.output
    st = json.loads((tmp_path / "run" / "report.json").read_text())["comparison"]["stats"]
    known = ned_position_error(run["solution"].L_b[k], run["solution"].lambda_b[k],
                               run["solution"].h_b[k], truth.L_b[k], truth.lambda_b[k], truth.h_b[k])
    assert st["position"]["horizontal"]["rms_m"] == pytest.approx(_horizontal_rms(known), abs=1e-3)
    assert st["attitude"] is None
