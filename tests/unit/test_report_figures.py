"""report.figures and report.document: figures render, are not blank and are decimated; the
documents carry every figure and number; an hour-long log is decimated in every figure."""

from __future__ import annotations

import io
import json
import re

import numpy as np
import pytest
from matplotlib.figure import Figure

from insproc import earth
from insproc.attitude import euler_to_dcm
from insproc.report import figures as F
from insproc.report.document import build_report
from insproc.report.metrics import compare
from insproc.timeseries import GnssData, Trajectory

MIN_PNG_BYTES = 10_000          # a figure with axes, lines and text is tens of kB
MIN_PIXEL_STD = 0.05            # grey-level standard deviation (0..1) of a drawn figure
MIN_INK_FRACTION = 0.01         # fraction of pixels that are not background
#: points a decimated line may carry: MAX_POINTS, the ends and the last bucket
MAX_LINE_POINTS = F.MAX_POINTS + 4


def circle_trajectory(duration_s: float, rate_hz: float, *, radius_m=400.0, speed_m_s=10.0,
                      t0=1000.0, sigmas=True) -> Trajectory:
    """A level circular drive (clockwise seen from above) at 45 deg latitude."""
    n = int(round(duration_s * rate_hz)) + 1
    t = t0 + np.arange(n) / rate_hz
    w = speed_m_s / radius_m
    a = w * (t - t0)
    north, east = radius_m * np.sin(a), radius_m * (1.0 - np.cos(a))
    L0, lam0, h0 = np.radians(45.0), np.radians(7.0), 100.0
    R_N, R_E = earth.radii_of_curvature(L0)
    L = L0 + north / (R_N + h0)
    lam = lam0 + east / ((R_E + h0) * np.cos(L0))
    v = np.column_stack([speed_m_s * np.cos(a), speed_m_s * np.sin(a), np.zeros(n)])
    yaw = (a + np.pi) % (2 * np.pi) - np.pi
    C = euler_to_dcm(np.column_stack([np.zeros(n), np.zeros(n), yaw]))
    extra = {}
    if sigmas:
        s = 0.02 + 0.01 * np.sin(a)[:, None] ** 2 * np.ones((1, 3))
        extra = dict(sigma_r_n=s, sigma_v_n=s / 10, sigma_euler=np.radians(s))
    return Trajectory(time=t, L_b=L, lambda_b=lam, h_b=np.full(n, h0), v_eb_n=v, C_b_n=C, **extra)


def perturbed(traj: Trajectory, rng, scale_m=0.02) -> Trajectory:
    """The trajectory with seeded random-walk position, velocity and attitude errors."""
    from dataclasses import replace

    n = len(traj)
    walk = np.cumsum(rng.normal(size=(n, 3)), axis=0) * scale_m / np.sqrt(n)
    R_N, R_E = earth.radii_of_curvature(traj.L_b)
    euler = traj.euler() + walk * 0.01
    return replace(traj, L_b=traj.L_b + walk[:, 0] / (R_N + traj.h_b),
                   lambda_b=traj.lambda_b + walk[:, 1] / ((R_E + traj.h_b) * np.cos(traj.L_b)),
                   h_b=traj.h_b - walk[:, 2], v_eb_n=traj.v_eb_n + walk * 0.1,
                   C_b_n=euler_to_dcm(euler))


def gnss_along(traj: Trajectory, rate_hz=1.0, outages=()) -> GnssData:
    step = max(1, int(round(1.0 / (rate_hz * np.median(np.diff(traj.time))))))
    g = traj.take(slice(None, None, step))
    keep = np.ones(len(g), bool)
    for a, b in outages:
        keep &= ~((g.time >= a) & (g.time <= b))
    g = g.take(keep)
    fix = np.where(np.arange(len(g)) % 7 == 0, 5.0, 4.0)
    fix[::23] = 1.0
    return GnssData(time=g.time, L_a=g.L_b, lambda_a=g.lambda_b, h_a=g.h_b, fix=fix,
                    num_sats=np.full(len(g), 12.0))


def states_along(traj: Trajectory, rate_hz=10.0) -> dict:
    t = np.arange(traj.time[0], traj.time[-1], 1.0 / rate_hz)
    u = (t - t[0]) / max(t[-1] - t[0], 1.0)
    cols = {"time": t}
    for prefix, value, sigma in (("accel_bias", 0.01, 0.002), ("gyro_bias", 5e-5, 1e-5)):
        for k, a in enumerate("xyz"):
            cols[f"{prefix}_{a}"] = value * (k + 1) * (1 - np.exp(-5 * u))
            cols[f"sigma_{prefix}_{a}"] = sigma * (0.2 + np.exp(-5 * u))
    return cols


def innovations_along(traj: Trajectory, rng, rate_hz=1.0) -> dict:
    t = np.arange(traj.time[0], traj.time[-1], 1.0 / rate_hz)
    rows = {"time": [], "type": [], "component": [], "normalised": [], "accepted": []}
    for kind, comps in (("gnss_pos", "ned"), ("gnss_vel", "ned"), ("nhc", "yz")):
        for c in comps:
            nu = rng.normal(size=t.size)
            nu[::97] = 8.0                      # a few outliers, rejected
            rows["time"].append(t)
            rows["type"].append(np.full(t.size, kind, dtype=object))
            rows["component"].append(np.full(t.size, c, dtype=object))
            rows["normalised"].append(nu)
            rows["accepted"].append(np.abs(nu) < 5)
    order = np.argsort(np.concatenate(rows["time"]), kind="stable")
    out = {k: np.concatenate(v)[order] for k, v in rows.items()}
    out["innovation"] = out["normalised"] * 0.1
    out["sigma"] = np.full(out["time"].size, 0.1)
    return out


EVENTS = [
    {"sensor": "imu", "type": "gap", "t_start": 1010.0, "t_end": 1010.5, "severity": "warning"},
    {"sensor": "gnss", "type": "outlier", "t_start": 1030.0, "severity": "error"},
    {"sensor": "gnss", "type": "low satellites", "t_start": 1040.0, "t_end": 1055.0, "severity": "info"},
]


def assert_not_blank(png: bytes, name: str = "") -> None:
    from matplotlib.image import imread

    assert png[:8] == b"\x89PNG\r\n\x1a\n", name
    assert len(png) > MIN_PNG_BYTES, (name, len(png))
    img = imread(io.BytesIO(png))
    grey = img[..., :3].mean(axis=2)
    assert grey.std() > MIN_PIXEL_STD, (name, grey.std())
    assert np.mean(grey < 0.9) > MIN_INK_FRACTION, name


def line_sizes(fig) -> list[int]:
    sizes = []
    for ax in fig.axes:
        sizes += [len(line.get_xdata()) for line in ax.get_lines()]
        for coll in ax.collections:
            sizes += [len(p.vertices) // 2 for p in coll.get_paths()]
    return sizes


@pytest.fixture(scope="module")
def small():
    rng = np.random.default_rng(8)
    traj = circle_trajectory(120.0, 50.0)
    truth = circle_trajectory(120.0, 20.0, sigmas=False)
    outages = [(1030.0, 1045.0), (1080.0, 1090.0)]
    return dict(traj=perturbed(traj, rng), truth=truth, outages=outages,
                gnss=gnss_along(truth, 1.0, outages), states=states_along(traj),
                innovations=innovations_along(traj, rng))


def test_decimate_index_keeps_spikes_and_ends(rng):
    n = 720_001
    y = rng.normal(size=n)
    y[123_457] = 50.0
    y[654_321] = -50.0
    y[1000:1010] = np.nan
    i = F.decimate_index(y)
    assert i.size <= MAX_LINE_POINTS
    assert np.all(np.diff(i) > 0)
    assert {0, n - 1, 123_457, 654_321} <= set(i.tolist())
    assert np.array_equal(F.decimate_index(y[:100]), np.arange(100))


@pytest.mark.parametrize("name", ["track", "navigation", "position", "velocity", "attitude",
                                  "horizontal", "biases", "innovations", "events", "no_events"])
def test_each_figure_renders_and_is_not_blank(small, name):
    comp = compare(small["traj"], small["truth"], outages=small["outages"])
    build = {
        "track": lambda f: F.track_map_figure(f, small["traj"], small["gnss"], small["outages"],
                                              small["truth"]),
        "navigation": lambda f: F.navigation_figure(f, small["traj"], small["outages"]),
        "position": lambda f: F.error_figure(f, comp, "position"),
        "velocity": lambda f: F.error_figure(f, comp, "velocity"),
        "attitude": lambda f: F.error_figure(f, comp, "attitude"),
        "horizontal": lambda f: F.horizontal_error_figure(f, comp),
        "biases": lambda f: F.bias_figure(f, small["states"], small["outages"]),
        "innovations": lambda f: F.innovations_figure(f, small["innovations"]),
        "events": lambda f: F.events_figure(f, EVENTS, (1000.0, 1120.0)),
        "no_events": lambda f: F.events_figure(f, [], (1000.0, 1120.0)),
    }[name]
    fig = build(Figure(figsize=(10, 7), dpi=80))
    drawn = [ax for ax in fig.axes if ax.axison]
    assert drawn, name
    unit = re.compile(r"\[.+\]")
    for ax in drawn:
        assert unit.search(ax.get_ylabel()) or name in ("events", "no_events"), (name, ax.get_ylabel())
    assert any(unit.search(ax.get_xlabel()) for ax in drawn), name
    assert any(ax.get_title() for ax in fig.axes) or fig._suptitle is not None
    png = F.render_png(fig)
    assert_not_blank(png, name)


def test_the_track_shows_every_fix_quality(small):
    fig = F.track_map_figure(Figure(), small["traj"], small["gnss"], small["outages"])
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    for label in ("RTK fixed", "RTK float", "single", "GNSS outage", "start", "end"):
        assert any(label in x for x in labels), (label, labels)


def test_report_documents_carry_every_figure_and_number(small):
    rep = build_report(small["traj"], small["truth"], small["outages"], states=small["states"],
                       innovations=small["innovations"], gnss=small["gnss"], events=EVENTS,
                       info={"mode": "test run", "initial_state": {"attitude": "config"}})
    names = [f.name for f in rep.figures]
    assert names == ["track", "navigation", "horizontal_error", "position_error", "velocity_error",
                     "attitude_error", "biases", "innovations", "nis_windows", "events"]
    for fig in rep.figures:
        assert_not_blank(fig.png, fig.name)
    docs = rep.documents()
    html = docs["report.html"].decode()
    md = docs["report.md"].decode()
    data = json.loads(docs["report.json"])
    # self-contained HTML: every figure embedded, nothing fetched
    assert html.count('src="data:image/png;base64,') == len(rep.figures)
    assert not re.search(r'(?:src|href)="(?!data:)', html)
    assert "<script" not in html
    for fig in rep.figures:
        assert f"({fig.file})" in md
    # the numbers
    h = rep.comparison.stats["position"]["horizontal"]
    assert data["comparison"]["stats"]["position"]["horizontal"]["cep95_m"] == h["cep95_m"]
    assert f"{h['cep95_m']:.3f}" in md and f"{h['cep95_m']:.3f}" in html
    assert len(data["comparison"]["stats"]["outages"]) == 2
    assert data["innovations"]["gnss_pos"]["rejected_epochs"] > 0
    assert data["biases"]["gyro_bias"]["z"]["final_deg_per_h"] == pytest.approx(
        np.degrees(small["states"]["gyro_bias_z"][-1]) * 3600.0)
    assert [e["type"] for e in data["events"]] == ["gap", "outlier", "low satellites"]
    assert data["info"]["mode"] == "test run"
    assert data["gnss"]["fix"]["RTK fixed"] > data["gnss"]["fix"]["RTK float"] > 0
    assert "| initial_state.attitude | config |" in md
    assert 1 <= len(rep.summary_lines()) <= 5


def test_report_without_reference_or_events(small):
    rep = build_report(small["traj"])
    assert [f.name for f in rep.figures] == ["track", "navigation"]
    md = rep.markdown()
    assert "No integrity events were reported." in md and "Errors against the reference" not in md
    assert json.loads(rep.json_text())["comparison"] is None


def test_events_as_objects_and_without_a_time(small):
    from dataclasses import dataclass

    @dataclass
    class Event:                       # the attributes of an integrity finding
        sensor: str
        channel: str
        t_start: float | None
        t_end: float | None
        type: str
        severity: str
        detail: str

    events = [Event("imu", "gyro_x", 1020.0, 1021.0, "stuck", "error", "stuck at 0.1 rad/s"),
              Event("imu", "line", None, None, "malformed line", "warning", "line 7: 3 fields")]
    rep = build_report(small["traj"], events=events, figures=False)
    listed = rep.sections["events"]
    assert [e["type"] for e in listed] == ["malformed line", "stuck"]   # unknown time first
    assert listed[1]["channel"] == "gyro_x" and listed[0]["t_start"] is None
    md = rep.markdown()
    assert "| imu | gyro_x | stuck | error | 1020.000 | 1021.000 | stuck at 0.1 rad/s |" in md
    assert "2 events: 0 info, 1 warning, 1 error." in md
    fig = F.events_figure(Figure(), events, (1000.0, 1120.0))
    assert any("without a time" in t.get_text() for t in fig.axes[0].texts)


def test_bad_events_are_refused(small):
    from insproc.errors import DataError

    with pytest.raises(DataError, match="severity"):
        build_report(small["traj"], events=[{"sensor": "imu", "type": "gap", "t_start": 1.0,
                                             "severity": "fatal"}], figures=False)
    with pytest.raises(DataError, match="t_start"):
        build_report(small["traj"], events=[{"sensor": "imu", "type": "gap"}], figures=False)


def test_one_hour_log_is_decimated_in_every_figure(rng):
    """An hour at 20 Hz (72,001 epochs, 14x the points a line keeps): every figure renders
    and no line holds more than the decimation allows.  The time of the whole report on a
    longer log is measured in benchmarks/, not here."""
    traj = perturbed(circle_trajectory(3600.0, 20.0), rng)
    truth = circle_trajectory(3600.0, 10.0, sigmas=False)
    outages = [(1600.0, 1660.0), (3000.0, 3060.0)]
    rep = build_report(traj, truth, outages, states=states_along(traj), gnss=gnss_along(truth, 1.0, outages),
                       innovations=innovations_along(traj, rng))
    assert len(traj) == 72_001 and rep.comparison.info["compared_epochs"] == 72_001
    for fig in rep.figures:
        assert_not_blank(fig.png, fig.name)
    comp = rep.comparison
    for build in (lambda f: F.navigation_figure(f, traj, outages),
                  lambda f: F.error_figure(f, comp, "position"),
                  lambda f: F.error_figure(f, comp, "attitude"),
                  lambda f: F.track_map_figure(f, traj, None, outages, truth)):
        sizes = line_sizes(build(Figure()))
        assert sizes and max(sizes) <= 2 * MAX_LINE_POINTS + 2, max(sizes)


def test_a_trajectory_given_in_chunks_is_assembled(small):
    """The smoother's on-demand trajectory (an object with chunks()) is accepted as it is."""
    traj, truth = small["traj"], small["truth"]

    class Chunked:
        def __len__(self):
            return len(traj)

        def chunks(self):
            edges = [0, 1000, 3500, len(traj)]
            for a, b in zip(edges[:-1], edges[1:]):
                yield traj.take(slice(a, b))

    whole = build_report(traj, truth, small["outages"], figures=False)
    pieces = build_report(Chunked(), truth, small["outages"], figures=False)
    assert pieces.sections["comparison"] == whole.sections["comparison"]
    assert pieces.figures == () and pieces.sections["inputs"]["trajectory"]["epochs"] == len(traj)
