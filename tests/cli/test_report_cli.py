"""insproc report: simulate -> offset copy of the truth -> report; outputs, --format json,
error cases, and the HTML in a headless browser."""

from __future__ import annotations

import io
import json
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from insproc import earth
from insproc.attitude import euler_to_dcm
from insproc.cli.main import cli
from insproc.io.csv import read_trajectory, write_trajectory
from tests.cli.test_run_cli import assert_no_outputs, assert_one_line_error

ATOL_OFFSET_M = 1e-6        # 1 um, after a CSV round trip (shortest round-trip decimals)
ATOL_OFFSET_DEG = 1e-9
MIN_PNG_BYTES = 10_000

SCENARIO = """\
name: report-cli
seed: 21
start: {position: [51.5, -0.1, 50], heading: 30 deg}
imu: {rate: 50 Hz, kind: rate}
gnss: {rate: 1 Hz, sigma: 0.5 m, lever_arm: [0.5, -0.3, -1.2], outages: [[8 s, 14 s], [22 s, 27 s]]}
segments:
  - stationary: {duration: 3 s}
  - accelerate: {speed: 8 m/s, acceleration: 2 m/s^2}
  - turn: {angle: 120 deg, rate: 12 deg/s}
  - cruise: {duration: 12 s}
"""
OUTAGES = [(8.0, 14.0), (22.0, 27.0)]


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    """`insproc simulate` output and a copy of its truth moved 1 m north and 0.5 deg in yaw."""
    root = tmp_path_factory.mktemp("report")
    scen = root / "scenario.yaml"
    scen.write_text(SCENARIO)
    result = CliRunner().invoke(cli, ["simulate", str(scen), "-o", str(root / "sim"), "--quiet"])
    assert result.exit_code == 0, result.output
    truth = read_trajectory(root / "sim" / "truth.csv")
    R_N, _ = earth.radii_of_curvature(truth.L_b)
    euler = truth.euler()
    euler[:, 2] += np.radians(0.5)
    moved = replace(truth, L_b=truth.L_b + 1.0 / (R_N + truth.h_b), C_b_n=euler_to_dcm(euler))
    write_trajectory(moved, root / "trajectory.csv")
    return root


def invoke(args):
    return CliRunner().invoke(cli, [str(a) for a in args])


def png_ok(path) -> None:
    from matplotlib.image import imread

    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > MIN_PNG_BYTES, path
    grey = imread(io.BytesIO(data))[..., :3].mean(axis=2)
    assert grey.std() > 0.05 and np.mean(grey < 0.9) > 0.01, path


def test_report_of_injected_offsets(sim, tmp_path):
    out = tmp_path / "rep"
    result = invoke(["report", sim / "trajectory.csv", "--truth", sim / "sim" / "truth.csv",
                     "--outages", sim / "sim" / "scenario.json", "--gnss", sim / "sim" / "gnss.csv",
                     "-o", out, "--format", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data == json.loads((out / "report.json").read_text())
    st = data["comparison"]["stats"]
    for key in ("rms_m", "cep50_m", "cep95_m", "max_m"):
        assert st["position"]["horizontal"][key] == pytest.approx(1.0, abs=ATOL_OFFSET_M)
    assert st["position"]["north"]["mean_m"] == pytest.approx(1.0, abs=ATOL_OFFSET_M)
    assert st["position"]["east"]["max_abs_m"] < ATOL_OFFSET_M
    assert st["attitude"]["yaw"]["mean_deg"] == pytest.approx(0.5, abs=ATOL_OFFSET_DEG)
    assert st["attitude"]["yaw"]["max_abs_deg"] == pytest.approx(0.5, abs=ATOL_OFFSET_DEG)
    assert st["attitude"]["roll"]["max_abs_deg"] < ATOL_OFFSET_DEG
    assert [(o["start_s"], o["end_s"]) for o in st["outages"]] == OUTAGES
    assert all(o["horizontal"]["max_m"] == pytest.approx(1.0, abs=ATOL_OFFSET_M) for o in st["outages"])
    assert data["gnss"]["epochs_in_outages"] == [0, 0]
    assert sorted(p.name for p in out.iterdir()) == ["figures", "report.html", "report.json", "report.md"]
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert figures == sorted(f["name"] + ".png" for f in data["figures"])
    assert {"track.png", "position_error.png", "attitude_error.png"} <= set(figures)
    for name in figures:
        png_ok(out / "figures" / name)
    md = (out / "report.md").read_text()
    assert "| 1 | 8.000 | 14.000 |" in md and "| 2 | 22.000 | 27.000 |" in md


def test_text_summary_and_overwrite(sim, tmp_path):
    out = tmp_path / "rep"
    args = ["report", sim / "trajectory.csv", "--truth", sim / "sim" / "truth.csv",
            "--outages", "8,14", "--outages", "22 s, 27 s", "-o", out]
    result = invoke(args)
    assert result.exit_code == 0, result.output
    lines = result.stdout.strip().splitlines()
    assert lines[0].startswith("wrote ") and 2 <= len(lines) <= 6
    assert "CEP95 1.000 m" in result.stdout
    before = (out / "report.json").read_text()
    again = invoke(args + ["--no-plots"])                  # outputs exist: refused, kept
    assert_one_line_error(again, "output exists", "--overwrite")
    assert (out / "report.json").read_text() == before
    assert (out / "figures").is_dir()
    assert invoke(args + ["--overwrite", "--quiet", "--no-plots"]).exit_code == 0
    assert not (out / "figures").exists()                  # no stale figures beside a new report
    assert sorted(p.name for p in out.iterdir()) == ["report.html", "report.json", "report.md"]


def test_without_reference(sim, tmp_path):
    out = tmp_path / "rep"
    result = invoke(["report", sim / "sim" / "truth.csv", "-o", out, "--format", "json", "--no-plots"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["comparison"] is None and data["figures"] == []
    assert "Errors against the reference" not in (out / "report.md").read_text()


def test_reference_at_the_antenna_via_lever_arm(sim, tmp_path):
    """A reference moved to the antenna; --lever-arm brings it back to the IMU."""
    truth = read_trajectory(sim / "sim" / "truth.csv")
    l = np.array([0.5, -0.3, -1.2])
    r_e = earth.llh_to_ecef(truth.L_b, truth.lambda_b, truth.h_b)
    C_n_e = np.swapaxes(earth.C_e_n(truth.L_b, truth.lambda_b), -1, -2)
    L_a, lambda_a, h_a = earth.ecef_to_llh(r_e + np.einsum("nij,nj->ni", C_n_e, truth.C_b_n @ l))
    write_trajectory(replace(truth, L_b=L_a, lambda_b=lambda_a, h_b=h_a), tmp_path / "antenna.csv")
    base = ["report", sim / "sim" / "truth.csv", "--truth", tmp_path / "antenna.csv", "--format", "json",
            "--no-plots"]
    at_imu = json.loads(invoke(base + ["--lever-arm", "0.5,-0.3,-1.2", "-o", tmp_path / "a"]).stdout)
    plain = json.loads(invoke(base + ["-o", tmp_path / "b"]).stdout)
    assert at_imu["comparison"]["stats"]["position"]["3d"]["max_m"] < 1e-5
    assert plain["comparison"]["stats"]["position"]["3d"]["max_m"] == pytest.approx(np.linalg.norm(l), rel=1e-6)
    assert at_imu["comparison"]["info"]["lever_arm_b_m"] == [0.5, -0.3, -1.2]


def shifted_truth(sim, tmp_path, dt):
    truth = read_trajectory(sim / "sim" / "truth.csv")
    path = tmp_path / "shifted.csv"
    write_trajectory(replace(truth, time=truth.time + dt), path)
    return path


@pytest.mark.parametrize("case,fragments", [
    ("no_overlap", ["shifted.csv", "do not overlap in time"]),
    ("little_overlap", ["shifted.csv", "less than the required 50 %"]),
    ("missing_column", ["truth_noyaw.csv", "yaw"]),
    ("bad_outage", ["--outages", "neither a file nor START,END"]),
    ("reversed_outage", ["--outages", "end must be after the start"]),
    ("bad_lever_arm", ["--lever-arm"]),
    ("states_without_time", ["states.csv", "'time'"]),
    ("innovations_bad_cell", ["innovations.csv:3", "normalised"]),
    ("missing_file", ["nowhere.csv", "not found"]),
    ("run_not_a_run", ["run.json", "not an insproc run.json"]),
    ("run_bad_json", ["run.json", "not valid JSON"]),
])
def test_bad_input_is_one_line_and_exit_2(sim, tmp_path, case, fragments):
    traj = sim / "trajectory.csv"
    truth = sim / "sim" / "truth.csv"
    extra: list = []
    if case == "no_overlap":
        extra = ["--truth", shifted_truth(sim, tmp_path, 1.0e4)]
    elif case == "little_overlap":
        extra = ["--truth", shifted_truth(sim, tmp_path, 25.0)]
    elif case == "missing_column":
        lines = truth.read_text().splitlines()
        p = tmp_path / "truth_noyaw.csv"
        p.write_text("\n".join(",".join(line.split(",")[:-1]) for line in lines) + "\n")
        extra = ["--truth", p]
    elif case == "bad_outage":
        extra = ["--truth", truth, "--outages", "12"]
    elif case == "reversed_outage":
        extra = ["--truth", truth, "--outages", "14,8"]
    elif case == "bad_lever_arm":
        extra = ["--truth", truth, "--lever-arm", "0.5,x,1"]
    elif case == "states_without_time":
        p = tmp_path / "states.csv"
        p.write_text("t,accel_bias_x\n0,1\n")
        extra = ["--states", p]
    elif case == "innovations_bad_cell":
        p = tmp_path / "innovations.csv"
        p.write_text("time,type,component,innovation,sigma,normalised,accepted\n"
                     "1,gnss_pos,n,0.1,1,0.1,1\n1,gnss_pos,e,0.1,1,abc,1\n")
        extra = ["--innovations", p]
    elif case == "missing_file":
        traj = tmp_path / "nowhere.csv"
    elif case in ("run_not_a_run", "run_bad_json"):
        p = tmp_path / "run.json"
        p.write_text('{"info": {}}' if case == "run_not_a_run" else '{"stats": ')
        extra = ["--run", p]
    out = tmp_path / "rep"
    result = invoke(["report", traj, *extra, "-o", out])
    assert_one_line_error(result, *fragments)
    assert_no_outputs(out)


def test_states_and_innovations_files_of_a_run(sim, tmp_path):
    """states.csv and innovations.csv in the layout `insproc run` writes them."""
    from insproc.io.csv import write_table

    t = np.arange(0.0, 30.0, 0.1)
    states = {"time": t}
    for name in ("accel_bias", "gyro_bias"):
        for a in "xyz":
            states[f"{name}_{a}"] = np.full(t.size, 1e-3)
            states[f"sigma_{name}_{a}"] = np.full(t.size, 1e-4)
    write_table(tmp_path / "states.csv", states)
    tg = np.repeat(np.arange(1.0, 30.0), 3)
    write_table(tmp_path / "innovations.csv", {
        "time": tg, "type": np.full(tg.size, "gnss_pos", dtype=object),
        "component": np.tile(np.array(["n", "e", "d"], dtype=object), tg.size // 3),
        "innovation": np.zeros(tg.size), "sigma": np.ones(tg.size),
        "normalised": np.where(np.arange(tg.size) % 2 == 0, 1.0, -1.0),
        "accepted": np.arange(tg.size) // 3 != 5})
    result = invoke(["report", sim / "trajectory.csv", "--states", tmp_path / "states.csv",
                     "--innovations", tmp_path / "innovations.csv", "-o", tmp_path / "rep",
                     "--format", "json", "--no-plots"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    g = data["innovations"]["gnss_pos"]
    assert (g["epochs"], g["accepted_epochs"], g["rejected_epochs"]) == (29, 28, 1)
    assert g["mean_square_normalised"] == 1.0
    assert data["biases"]["accel_bias"]["x"]["final_mg"] == pytest.approx(1e-3 / 9.80665 * 1e3)
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "| gnss_pos | n, e, d | 29 | 28 | 1 |" in md


def chromium() -> str | None:
    for name in ("chromium", "chromium-headless-shell", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


#: Appended to a copy of the page: after load, count the images that did not decode.
_CHECK = """<script>
window.addEventListener('load', () => {
  const imgs = [...document.images];
  const bad = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).length;
  document.body.setAttribute('data-images', imgs.length);
  document.body.setAttribute('data-broken', bad);
});
</script>"""


def dump_dom(browser: str, page) -> subprocess.CompletedProcess:
    return subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr",
         "--v=0", "--virtual-time-budget=5000", "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(chromium() is None, reason="chromium is not installed")
def test_html_opens_in_a_headless_browser(sim, tmp_path):
    out = tmp_path / "rep"
    result = invoke(["report", sim / "trajectory.csv", "--truth", sim / "sim" / "truth.csv",
                     "--outages", "8,14", "-o", out, "--quiet"])
    assert result.exit_code == 0, result.output
    n_figures = len(list((out / "figures").iterdir()))
    html = (out / "report.html").read_text()
    # a copy in an empty folder: the page cannot lean on the files beside it
    alone = tmp_path / "alone"
    alone.mkdir()
    page = alone / "report.html"
    page.write_text(html.replace("</body>", _CHECK + "\n</body>"))
    browser = chromium()
    run = dump_dom(browser, page)
    assert run.returncode == 0, run.stderr[-2000:]
    dom = run.stdout
    assert "Errors against the reference" in dom and "GNSS outage windows" in dom
    assert f'data-images="{n_figures}"' in dom, dom[-500:]
    assert 'data-broken="0"' in dom
    console = [line for line in run.stderr.splitlines() if "CONSOLE" in line or "Uncaught" in line]
    assert not console, console
    # the check can fail: a page with an image that does not load
    broken = alone / "broken.html"
    broken.write_text(html.replace('src="data:image/png;base64,', 'src="missing.png#', 1)
                      .replace("</body>", _CHECK + "\n</body>"))
    assert 'data-broken="1"' in dump_dom(browser, broken).stdout


@pytest.mark.parametrize("name,text", [
    ("windows.txt", "# GNSS outages\nstart,end\n8, 14\n\n22 27  # second\n"),
    ("windows.json", "[[8, 14], [22, 27]]"),
    ("run.json", json.dumps({"info": {"gnss_outages": [{"start": 8, "end": 14, "epochs_removed": 6},
                                                        {"start": 22, "end": 27, "epochs_removed": 5}]}})),
])
def test_outage_files(sim, tmp_path, name, text):
    (tmp_path / name).write_text(text)
    result = invoke(["report", sim / "trajectory.csv", "--truth", sim / "sim" / "truth.csv",
                     "--outages", tmp_path / name, "-o", tmp_path / "rep", "--format", "json",
                     "--no-plots"])
    assert result.exit_code == 0, result.output
    table = json.loads(result.stdout)["comparison"]["stats"]["outages"]
    assert [(o["start_s"], o["end_s"]) for o in table] == OUTAGES


def test_bad_outage_file_names_the_line(sim, tmp_path):
    p = tmp_path / "windows.txt"
    p.write_text("8,14\n22,27,30\n")
    result = invoke(["report", sim / "trajectory.csv", "--outages", p, "-o", tmp_path / "rep"])
    assert_one_line_error(result, "windows.txt:2", "START,END")


def test_run_json_gives_the_runs_own_tuning_diagnostics(tmp_path):
    """`insproc report` of a run's outputs with its run.json: the tuning diagnostics read as
    the run's own report (the accepted/rejected counts decide the wording)."""
    sample = Path(__file__).resolve().parents[2] / "configs" / "examples" / "drive-0708-sample.yaml"
    run = tmp_path / "run"
    result = invoke(["run", sample, "-o", run, "--no-plots", "--quiet", "--end", "243330"])
    assert result.exit_code == 0, result.output

    def diagnostics(folder):
        text = (folder / "report.md").read_text()
        return text[text.index("## Tuning diagnostics"):].split("\n## ", 1)[0]

    args = ["report", run / "trajectory.csv", "--states", run / "states.csv",
            "--innovations", run / "innovations.csv", "--no-plots", "--quiet"]
    assert invoke(args + ["--run", run / "run.json", "-o", tmp_path / "with"]).exit_code == 0
    assert invoke(args + ["-o", tmp_path / "without"]).exit_code == 0
    assert diagnostics(tmp_path / "with") == diagnostics(run)
    assert diagnostics(tmp_path / "without") != diagnostics(run)
