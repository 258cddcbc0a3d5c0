"""The report of a trajectory: statistics, figures and the documents (Markdown, HTML, JSON).

:func:`build_report` takes finished results (a trajectory, optionally a reference, outage
windows, the filter's states and innovations, GNSS fixes, integrity events and free-form run
information) and returns a :class:`Report`: JSON-ready sections, the comparison with the
reference, and the figures as PNG bytes.  The report renders itself as

- ``report.md``   Markdown, figures referenced as ``figures/<name>.png``;
- ``report.html`` one self-contained page (inline CSS, figures embedded as base64 PNG, no
  script, no external resource);
- ``report.json`` every number of the report (``allow_nan=False``: missing values are null).

Nothing here opens a file: :func:`insproc.io.report_files.write_report` writes the documents
and the figures into an output folder.
"""

from __future__ import annotations

import base64
import html as _html
import json
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from insproc import __version__
from insproc.errors import DataError
from insproc.report.metrics import (
    DEFAULT_MIN_OVERLAP, EXPECTED_INSIDE, SIGMA_LEVELS, Comparison, compare, finite_or_none,
    ReferencePieces, normalise_windows,
)
from insproc.report.summary import (
    BIAS_GROUPS, SEVERITIES, bias_summary, gnss_summary, innovation_summary, normalise_events,
    trajectory_summary,
)
from insproc.timeseries import Trajectory

__all__ = ["ReportFigure", "Report", "build_report", "FIGURE_DIR", "TrajectoryDigest",
           "digest_trajectory", "THIN_SAMPLES"]

#: Folder (inside the output folder) of the figure PNG files.
FIGURE_DIR = "figures"
#: Integrity events listed in the Markdown and HTML (report.json has all).
MAX_EVENT_ROWS = 200


@dataclass(frozen=True)
class ReportFigure:
    """One figure of a report: file stem, title, caption and PNG bytes."""

    name: str
    title: str
    caption: str
    png: bytes = field(repr=False)

    @property
    def file(self) -> str:
        """Path of the PNG relative to the output folder."""
        return f"{FIGURE_DIR}/{self.name}.png"


def _jsonable(value: Any) -> Any:
    """Plain JSON types; NaN and inf become None."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return finite_or_none(value)
    if value is None or isinstance(value, str):
        return value
    return str(value)


# ============================================================================================
# formatting


def _num(x: Any, digits: int = 3) -> str:
    """A number for a table: fixed with ``digits`` decimals, exponent form when tiny."""
    if x is None:
        return "–"
    x = float(x)
    if not math.isfinite(x):
        return "–"
    if x == 0.0:
        return "0"
    if abs(x) >= 10 ** (-digits + 1) or abs(x) >= 1000:
        return f"{x:.{digits}f}"
    return f"{x:.2e}"


def _pct(x: Any) -> str:
    return "–" if x is None else f"{100.0 * float(x):.1f} %"


def _span(a: Any, b: Any) -> str:
    return "–" if a is None or b is None else f"{float(a):.3f} .. {float(b):.3f}"


# Document blocks: ("h1" | "h2" | "h3" | "p", text), ("ul", [text]), ("table", headers, rows),
# ("figure", ReportFigure).  Rendered to Markdown and to HTML by the two functions below.


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _to_markdown(blocks: list[tuple]) -> str:
    lines: list[str] = []
    for block in blocks:
        kind = block[0]
        if kind in ("h1", "h2", "h3"):
            lines += ["#" * int(kind[1]) + " " + block[1], ""]
        elif kind == "p":
            lines += [block[1], ""]
        elif kind == "ul":
            lines += [f"- {item}" for item in block[1]] + [""]
        elif kind == "table":
            headers, rows = block[1], block[2]
            lines.append("| " + " | ".join(_md_cell(h) for h in headers) + " |")
            lines.append("|" + "|".join("---" for _ in headers) + "|")
            lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
            lines.append("")
        elif kind == "figure":
            fig = block[1]
            lines += [f"![{fig.title}]({fig.file})", "", f"*{fig.caption}*", ""]
    return "\n".join(lines).rstrip() + "\n"


_CSS = """
body { font-family: -apple-system, "Segoe UI", Roboto, "DejaVu Sans", Arial, sans-serif;
       max-width: 1100px; margin: 2em auto; padding: 0 1em; color: #222; line-height: 1.45; }
h1 { border-bottom: 2px solid #0072B2; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #ccc; padding-bottom: .15em; margin-top: 1.8em; }
table { border-collapse: collapse; margin: .6em 0 1.2em; font-size: .92em; }
th, td { border: 1px solid #bbb; padding: .25em .6em; text-align: right; }
th { background: #eef3f8; }
td:first-child, th:first-child { text-align: left; }
figure { margin: 1.2em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: .9em; color: #444; }
"""


def _to_html(blocks: list[tuple], title: str) -> str:
    esc = _html.escape
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           f"<title>{esc(title)}</title>", f"<style>{_CSS}</style>", "</head>", "<body>"]
    for block in blocks:
        kind = block[0]
        if kind in ("h1", "h2", "h3", "p"):
            out.append(f"<{kind}>{esc(block[1])}</{kind}>")
        elif kind == "ul":
            out.append("<ul>" + "".join(f"<li>{esc(item)}</li>" for item in block[1]) + "</ul>")
        elif kind == "table":
            headers, rows = block[1], block[2]
            out.append("<table><thead><tr>" + "".join(f"<th>{esc(str(h))}</th>" for h in headers)
                       + "</tr></thead><tbody>")
            for row in rows:
                out.append("<tr>" + "".join(f"<td>{esc(str(c))}</td>" for c in row) + "</tr>")
            out.append("</tbody></table>")
        elif kind == "figure":
            fig = block[1]
            data = base64.b64encode(fig.png).decode("ascii")
            out.append(f'<figure id="fig-{esc(fig.name)}"><img alt="{esc(fig.title)}" '
                       f'src="data:image/png;base64,{data}"><figcaption>{esc(fig.caption)}'
                       "</figcaption></figure>")
    out += ["</body>", "</html>"]
    return "\n".join(out) + "\n"


# ============================================================================================
# the report


@dataclass(frozen=True, eq=False)
class Report:
    """A finished report: data first, then pictures.

    Attributes
    ----------
    title : str
    info : dict
        Free-form run information (shown as given), JSON-ready.
    sections : dict
        JSON-ready statistics: ``inputs``, ``comparison`` (info and stats, or None),
        ``gnss``, ``innovations``, ``biases`` (each None when not given), ``events`` and, with
        innovations, ``diagnostics`` (insproc.report.diagnostics: tuning findings).
    comparison : Comparison or None
        The error arrays against the reference.
    figures : tuple of ReportFigure
    created_utc : str
    """

    title: str
    info: dict
    sections: dict
    comparison: Comparison | None
    figures: tuple[ReportFigure, ...]
    created_utc: str

    def to_dict(self) -> dict:
        """The report.json content: every number of the report, no images."""
        return _jsonable({
            "insproc_version": __version__,
            "title": self.title,
            "created_utc": self.created_utc,
            "info": self.info,
            **self.sections,
            "figures": [{"name": f.name, "file": f.file, "title": f.title, "caption": f.caption}
                        for f in self.figures],
        })

    def json_text(self) -> str:
        return json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"

    def markdown(self) -> str:
        return _to_markdown(self._blocks())

    def html(self) -> str:
        return _to_html(self._blocks(), self.title)

    def documents(self) -> dict[str, bytes]:
        """``{"report.md": ..., "report.html": ..., "report.json": ...}`` as UTF-8 bytes."""
        return {"report.md": self.markdown().encode("utf-8"),
                "report.html": self.html().encode("utf-8"),
                "report.json": self.json_text().encode("utf-8")}

    def summary_lines(self) -> list[str]:
        """At most five lines for a terminal: the trajectory, the headline errors, the worst
        outage, the consistency, the filter measurements."""
        s = self.sections
        tr = s["inputs"]["trajectory"]
        lines = [f"trajectory: {tr['epochs']} epochs, {_span(tr['start_s'], tr['end_s'])} s"
                 + (f" at {tr['rate_hz']:.4g} Hz" if tr.get("rate_hz") else "")]
        comp = s.get("comparison")
        if comp is not None:
            st, inf = comp["stats"], comp["info"]
            h, v, a = st["position"]["horizontal"], st["position"]["vertical"], st["attitude"]
            lines.append(f"horizontal error: RMS {_num(h['rms_m'])} m, CEP50 {_num(h['cep50_m'])} m, "
                         f"CEP95 {_num(h['cep95_m'])} m, max {_num(h['max_m'])} m "
                         f"({inf['compared_epochs']} epochs, {_pct(inf['overlap_fraction'])} overlap)")
            if a is None:
                lines.append(f"vertical RMS {_num(v['rms_m'])} m; velocity and attitude errors "
                             "omitted (the reference has positions only)")
            else:
                lines.append(f"vertical RMS {_num(v['rms_m'])} m; roll/pitch/yaw RMS "
                             f"{_num(a['roll']['rms_deg'])}/{_num(a['pitch']['rms_deg'])}/"
                             f"{_num(a['yaw']['rms_deg'])} deg")
            worst = max((o for o in st["outages"] if o["epochs"]),
                        key=lambda o: o["horizontal"]["max_m"], default=None)
            if worst is not None:
                n_win = len(st["outages"])
                lines.append(f"outages: {n_win} window{'s' if n_win != 1 else ''}, worst max horizontal "
                             f"{_num(worst['horizontal']['max_m'])} m in {_span(worst['start_s'], worst['end_s'])} s")
            nees = st["consistency"]["position_nees"]
            if nees is not None and nees["mean"] is not None and len(lines) < 5:
                lines.append(f"position NEES mean {_num(nees['mean'])} (expected 3), "
                             f"{_pct(nees['fraction_inside_epoch_band'])} of epochs inside its 95 % band")
        if s.get("innovations") and len(lines) < 5:
            parts = [f"{k} {v['accepted_epochs']}/{v['epochs']}" for k, v in s["innovations"].items()]
            lines.append("measurements accepted: " + ", ".join(parts))
        if s.get("gnss") and len(lines) < 5:
            g = s["gnss"]
            lines.append(f"GNSS: {g['epochs']} fixes, availability {_pct(g['availability'])}, "
                         + ", ".join(f"{k} {n}" for k, n in g["fix"].items()))
        return lines[:5]

    # ----------------------------------------------------------------------------------------

    def _blocks(self) -> list[tuple]:
        s = self.sections
        b: list[tuple] = [("h1", self.title),
                          ("p", f"insproc {__version__}, {self.created_utc}. Errors are solution "
                                "minus reference; position errors north/east/down in metres, "
                                "angles in degrees.")]
        b += [("h2", "Summary"), ("ul", self.summary_lines())]
        b += _inputs_blocks(s["inputs"])
        if self.info:
            b += _info_blocks(self.info)
        if s.get("gnss"):
            b += _gnss_blocks(s["gnss"])
        if s.get("comparison") is not None:
            b += _comparison_blocks(s["comparison"])
        if s.get("protection"):
            b += _protection_blocks(s["protection"])
        if s.get("innovations"):
            b += _innovation_blocks(s["innovations"])
        if s.get("diagnostics"):
            b += _diagnostics_blocks(s["diagnostics"])
        if s.get("measurement_noise"):
            b += [("h2", "Measurement noise"),
                  ("p", "Declared sigmas the forward filter did not take as declared: raised to "
                        "the physical floor of their type (filter.noise_floor), or scaled where "
                        "windows of their innovations showed them too small "
                        "(filter.adaptive; factors on the sigma)."),
                  ("ul", s["measurement_noise"])]
        if s.get("biases"):
            b += _bias_blocks(s["biases"])
        b += _event_blocks(s.get("events") or [])
        if self.figures:
            b.append(("h2", "Figures"))
            b += [("figure", f) for f in self.figures]
        return b


def _inputs_blocks(inputs: dict) -> list[tuple]:
    rows = []
    for name, d in inputs.items():
        if d is None:
            continue
        rows.append([name, d.get("source") or "–", d.get("epochs", "–"),
                     _span(d.get("start_s"), d.get("end_s")),
                     _num(d.get("rate_hz")) if d.get("rate_hz") else "–",
                     d.get("gaps", "–")])
    return [("h2", "Inputs"),
            ("table", ["input", "source", "epochs", "span [s]", "rate [Hz]", "gaps"], rows)]


def _flat(prefix: str, value: Any, out: list, depth: int = 0) -> None:
    if isinstance(value, Mapping) and depth < 2:
        for k, v in value.items():
            _flat(f"{prefix}.{k}" if prefix else str(k), v, out, depth + 1)
    elif isinstance(value, (list, tuple)) and len(value) <= 6 and \
            all(isinstance(v, (int, float, str, bool)) or v is None for v in value):
        out.append([prefix, ", ".join(_num(v) if isinstance(v, float) else str(v) for v in value)])
    elif isinstance(value, float):
        out.append([prefix, _num(value, 6)])
    elif isinstance(value, (int, str, bool)) or value is None:
        out.append([prefix, "–" if value is None else str(value)])


def _info_blocks(info: dict) -> list[tuple]:
    rows: list = []
    _flat("", info, rows)
    return [("h2", "Run"), ("table", ["item", "value"], rows)] if rows else []


def _gnss_blocks(g: dict) -> list[tuple]:
    rows = [["fixes", g["epochs"]], ["rate [Hz]", _num(g["rate_hz"])],
            ["availability", _pct(g["availability"])],
            ["gaps (> 2 intervals)", g["gaps"]], ["longest gap [s]", _num(g["longest_gap_s"])]]
    rows += [[f"fix quality: {k}", n] for k, n in g["fix"].items()]
    if "num_sats" in g:
        ns = g["num_sats"]
        rows.append(["satellites min / median / max", f"{ns['min']:g} / {ns['median']:g} / {ns['max']:g}"])
    return [("h2", "GNSS availability and fix quality"), ("table", ["item", "value"], rows)]


def _comparison_blocks(comp: dict) -> list[tuple]:
    info, st = comp["info"], comp["stats"]
    b: list[tuple] = [("h2", "Errors against the reference")]
    lever = info["lever_arm_b_m"]
    positions_only = info.get("reference_kind") == "positions"
    through = "the solution's" if info.get("lever_arm_attitude") == "solution" else "the reference"
    point = ("the IMU" if info["reference_point"] == "imu"
             else f"the GNSS antenna, moved to the IMU through the lever arm {lever} m (body FRD) "
                  f"and {through} attitude")
    if positions_only:
        gaps = info.get("reference_gaps_s") or []
        b.append(("p", f"The reference has positions only ({info['reference_epochs']} epochs at "
                       f"{_num(info['reference_rate_hz'])} Hz, {len(gaps)} "
                       f"gap{'s' if len(gaps) != 1 else ''}), given at {point}: the solution is "
                       f"interpolated at {info['compared_epochs']} reference epochs "
                       f"({_span(*info['compared_span_s'])} s; the reference covers "
                       f"{_pct(info['overlap_fraction'])} of the trajectory's epochs), never "
                       "across a reference gap. Velocity and attitude errors are omitted: the "
                       "reference has neither."
                       + (f" {info['reference_fix']}." if info.get("reference_fix", "all epochs")
                          != "all epochs" else "")))
        if gaps:
            b.append(("p", "Reference gaps [s]: " + ", ".join(
                f"{_span(a, e)} ({_num(e - a, 1)} s)" for a, e in gaps[:20])
                + (", ..." if len(gaps) > 20 else "") + "."))
    else:
        b.append(("p", f"{info['compared_epochs']} of {info['trajectory_epochs']} trajectory epochs "
                       f"compared ({_pct(info['overlap_fraction'])}, "
                       f"{_span(*info['compared_span_s'])} s); the reference "
                       f"({info['reference_epochs']} epochs at {_num(info['reference_rate_hz'])} Hz) is "
                       f"given at {point} and interpolated at the trajectory epochs."))
    h = st["position"]["horizontal"]
    b.append(("table", ["horizontal position", "RMS [m]", "mean [m]", "CEP50 [m]", "CEP95 [m]", "max [m]"],
              [["horizontal", _num(h["rms_m"]), _num(h["mean_m"]), _num(h["cep50_m"]),
                _num(h["cep95_m"]), _num(h["max_m"])]]))
    d3 = st["position"]["3d"]
    b.append(("p", f"3D position error: RMS {_num(d3['rms_m'])} m, 50 % {_num(d3['cep50_m'])} m, "
                   f"95 % {_num(d3['cep95_m'])} m, max {_num(d3['max_m'])} m."))
    rows = []
    for group, unit, axes in (("position", "m", ("north", "east", "down", "vertical")),
                              ("velocity", "m_s", ("north", "east", "down")),
                              ("attitude", "deg", ("roll", "pitch", "yaw"))):
        shown = unit.replace("_", "/")
        if st[group] is None:
            continue
        for ax in axes:
            d = st[group][ax]
            label = "vertical (height)" if ax == "vertical" else ax
            rows.append([f"{group} {label} [{shown}]", _num(d[f"mean_{unit}"]), _num(d[f"std_{unit}"]),
                         _num(d[f"rms_{unit}"]), _num(d[f"max_abs_{unit}"])])
    if st["velocity"] is not None:
        vh = st["velocity"]["horizontal"]
        rows.append(["velocity horizontal [m/s]", _num(vh["mean_m_s"]), "–", _num(vh["rms_m_s"]),
                     _num(vh["max_m_s"])])
    b.append(("table", ["error", "mean", "std", "RMS", "max |.|"], rows))

    if st["outages"]:
        b.append(("h3", "GNSS outage windows"))
        rows = []
        for o in st["outages"]:
            ho = o["horizontal"]
            rows.append([o["index"], _num(o["start_s"]), _num(o["end_s"]), _num(o["duration_s"], 1),
                         o["epochs"], _num(ho["rms_m"]), _num(ho["cep95_m"]), _num(ho["max_m"]),
                         _num(o["horizontal_end_m"]), _num(o["vertical_max_abs_m"]),
                         _num(o["velocity_horizontal_max_m_s"]), _num(o["yaw_max_abs_deg"])])
        b.append(("table", ["#", "start [s]", "end [s]", "duration [s]", "epochs",
                            "horizontal RMS [m]", "CEP95 [m]", "max [m]", "at end [m]",
                            "vertical max [m]", "velocity max [m/s]", "yaw max [deg]"], rows))
        out = st["outside_outages"]
        if out is not None:
            b.append(("p", f"Outside the outages ({out['epochs']} epochs): horizontal RMS "
                           f"{_num(out['horizontal']['rms_m'])} m, max {_num(out['horizontal']['max_m'])} m; "
                           f"vertical RMS {_num(out['vertical']['rms_m'])} m."))

    cons = st["consistency"]
    groups = [g for g in ("position", "velocity", "attitude") if cons.get(g)]
    b.append(("h3", "Consistency"))
    if not groups:
        b.append(("p", "The trajectory has no 1-sigma columns: no consistency check."))
        return b
    rows = []
    for g in groups:
        for ax, d in cons[g].items():
            rows.append([f"{g} {ax}", d["epochs"]] + [_pct(d[f"within_{k}_sigma"]) for k in SIGMA_LEVELS])
    rows.append(["expected (normal errors)", "–"] + [_pct(EXPECTED_INSIDE[k]) for k in SIGMA_LEVELS])
    b.append(("table", ["axis", "epochs"] + [f"within {k}σ" for k in SIGMA_LEVELS], rows))
    nees = cons.get("position_nees")
    if nees is not None and nees["mean"] is not None:
        lo, hi = nees["epoch_band"]
        mlo, mhi = nees["mean_band_independent"]
        b.append(("p", f"Position NEES (diagonal covariance from the 1-sigma columns, 3 degrees of "
                       f"freedom): mean {_num(nees['mean'])}, median {_num(nees['median'])} "
                       f"(expected mean 3); {_pct(nees['fraction_inside_epoch_band'])} of epochs inside "
                       f"the per-epoch 95 % chi-square band [{_num(lo)}, {_num(hi)}], "
                       f"{_pct(nees['fraction_above_epoch_band'])} above it. The 95 % band of the mean "
                       f"of {nees['epochs']} independent epochs would be [{_num(mlo)}, {_num(mhi)}]; "
                       "successive filter epochs are correlated, so the mean spreads wider."))
    return b


def _innovation_blocks(innov: dict) -> list[tuple]:
    rows = []
    for name, d in innov.items():
        band = d["band_95"]
        rows.append([name, ", ".join(d["components"]), d["epochs"], d["accepted_epochs"],
                     d["rejected_epochs"], _num(d["mean_square_normalised"]),
                     "–" if band is None else f"[{_num(band[0])}, {_num(band[1])}]",
                     _pct(d["fraction_beyond_3"]), _num(d["max_abs_normalised"])])
    return [("h2", "Filter measurements"),
            ("p", "Normalised innovation = innovation / predicted sigma, N(0, 1) for a consistent "
                  "filter: mean square 1 (95 % band for the accepted components shown), "
                  "0.27 % beyond 3."),
            ("table", ["type", "components", "epochs", "accepted", "rejected", "mean square",
                       "95 % band", "beyond 3", "max |ν|"], rows)]


def _fixed(x: Any, spec: str) -> str:
    return "–" if x is None or not math.isfinite(float(x)) else format(float(x), spec)


def _diagnostics_blocks(diag: dict) -> list[tuple]:
    """The tuning diagnostics (insproc.report.diagnostics): findings, then the statistics."""
    b: list[tuple] = [
        ("h2", "Tuning diagnostics"),
        ("p", "From the innovations alone (no reference): per measurement type the normalised "
              "innovations' RMS against its band (1 for a well-tuned filter), their whiteness "
              "(lag-1 autocorrelation, Ljung-Box test over "
              f"{diag['settings']['lags']} lags) and mean, and the NIS over "
              f"{diag['settings']['window_s']:g} s windows against its 95 % chi-square band "
              "(figure nis_windows). The predicted innovation variance is the INS prediction plus "
              "the measurement noise: a measurement sigma shows directly only where its noise "
              "share is high."),
        ("ul", [f["text"] for f in diag["findings"]] or ["no measurements"])]
    rows = []
    for d in diag["types"].values():
        for c, e in d["components"].items():
            band = e["rms_band"]
            rho = e["autocorrelation"][0]
            rows.append([d["label"], c, e["rows"], _num(e["rms"]),
                         f"{_num(band[0], 2)}-{_num(band[1], 2)}", _fixed(e["mean"], "+.3f"),
                         _fixed(rho, "+.2f"),
                         f"{_fixed(e['ljung_box_q'], '.1f')} / {_fixed(e['ljung_box_limit'], '.1f')}",
                         "–" if e["noise_share"] is None else _pct(e["noise_share"])])
    if rows:
        b.append(("table", ["type", "component", "rows", "normalised RMS", "band", "mean",
                            "lag-1 ρ", "Ljung-Box Q / limit", "noise share R/S"], rows))
    tuned = diag.get("autotune")
    if tuned and tuned.get("factors"):
        labels = tuned.get("labels") or {}
        b.append(("table", ["autotune", "value"],
                  [[f"{labels.get(k, k)}: factor on the configured value", _num(v)]
                   for k, v in tuned["factors"].items()]
                  + [[f"{k} used", _num(v, 6)] for k, v in (tuned.get("values") or {}).items()]))
    return b


def measurement_noise_lines(filter_stats: Mapping[str, Any] | None) -> list[str]:
    """One line per aiding type whose declared noise the forward filter changed: sigmas
    raised to the type's physical floor (``filter_stats["noise_floor"]``,
    insproc.estimation.noise_floor) and sigmas scaled by the adaptive measurement noise
    (``filter_stats["adaptive"]``, insproc.estimation.adaptive).  Empty when neither changed
    anything."""
    from insproc.report.diagnostics import TYPE_LABELS

    labels = {**TYPE_LABELS, "pdr": "PDR step speed"}

    def g(x) -> str:
        return "–" if x is None else f"{float(x):.3g}"

    stats = filter_stats or {}
    lines = []
    for kind, f in (stats.get("noise_floor") or {}).items():
        if not f.get("raised"):
            continue
        deg = f.get("unit") == "rad"
        unit = "deg" if deg else f.get("unit", "")
        floor = "/".join(g(math.degrees(v) if deg else v) for v in f["floor"]) + f" {unit}"
        if f.get("speed_fraction"):
            floor += f" or {g(100.0 * f['speed_fraction'])} % of the speed"
        lines.append(f"{labels.get(kind, kind)}: the declared sigma was below its physical floor "
                     f"({floor}) in {f['raised']} of {f['updates']} updates, down to "
                     f"{g(f['smallest_ratio'])}x the floor: raised to it")
    adaptive = stats.get("adaptive") or {}
    for kind, a in (adaptive.get("summary") or {}).items():
        if not a.get("scaled_windows"):
            continue
        lines.append(f"{labels.get(kind, kind)}: sigma scaled by the adaptive noise in "
                     f"{a['scaled_windows']} of {a['windows']} windows ({g(a['scaled_s'])} s), "
                     f"up to x {g(a['max_factor'])}, x {g(a['final_factor'])} at the end "
                     "(the declared sigma looked that much too small)")
    return lines


def _with_diagnostics_figure(specs: list, diag: dict | None, traj) -> list[tuple]:
    """The figure specs with the windowed-NIS figure after the innovations one."""
    if not diag or not diag["types"]:
        return specs
    from insproc.report import figures as F

    t0 = float(traj.time[0])
    n = min(len(diag["types"]), 6)
    spec = ("nis_windows", "NIS per measurement type", "Mean NIS per component over "
            f"{diag['settings']['window_s']:g} s windows per measurement type, against its 95 % "
            "chi-square band (shaded; 1 expected for a well-tuned filter); windows outside it "
            "marked.", (11, 1.8 + 1.9 * n), lambda f: F.nis_windows_figure(f, diag, t0))
    names = [s[0] for s in specs]
    k = names.index("innovations") + 1 if "innovations" in names else len(specs)
    return specs[:k] + [spec] + specs[k:]


def _bias_blocks(biases: dict) -> list[tuple]:
    rows = []
    for prefix, _si, shown in BIAS_GROUPS:
        key = shown.replace("/", "_per_")
        for a, d in (biases.get(prefix) or {}).items():
            rows.append([f"{prefix.replace('_', ' ')} {a} [{shown}]", _num(d[f"initial_{key}"]),
                         _num(d[f"final_{key}"]), _num(d[f"final_sigma_{key}"])])
    if not rows:
        return []
    return [("h2", "Estimated sensor biases"),
            ("p", f"Body axes FRD, over {biases['epochs']} filter epochs."),
            ("table", ["bias", "first epoch", "last epoch", "last 1σ"], rows)]


def _event_blocks(events: list[dict]) -> list[tuple]:
    b: list[tuple] = [("h2", "Integrity events")]
    if not events:
        b.append(("p", "No integrity events were reported."))
        return b
    counts = {sev: sum(e["severity"] == sev for e in events) for sev in SEVERITIES}
    b.append(("p", f"{len(events)} events: " + ", ".join(f"{n} {sev}" for sev, n in counts.items())
              + "."))
    rows = [[e["sensor"], e["channel"] or "–", e["type"], e["severity"], _num(e["t_start"]),
             _num(e["t_end"]), e["detail"] or "–"] for e in events[:MAX_EVENT_ROWS]]
    b.append(("table", ["sensor", "channel", "type", "severity", "start [s]", "end [s]", "detail"],
              rows))
    if len(events) > MAX_EVENT_ROWS:
        b.append(("p", f"The first {MAX_EVENT_ROWS} events are listed; report.json has all of them."))
    return b


# ============================================================================================
# building


def _materialise(trajectory: Any) -> Trajectory:
    if isinstance(trajectory, Trajectory):
        return trajectory
    if hasattr(trajectory, "chunks"):   # a trajectory rendered on demand (the smoother's)
        return Trajectory.concatenate(list(trajectory.chunks()))
    raise TypeError(f"not a trajectory: {type(trajectory).__name__}")


#: Samples kept of a long trajectory for the track and navigation figures.
THIN_SAMPLES = 20000
#: Epochs compared with the reference at a time.
_COMPARE_SAMPLES = 2**15
#: Extra columns of a trajectory the report uses at every epoch (protection levels).
_FULL_RATE_EXTRAS = ("hpl", "vpl")


@dataclass(frozen=True, eq=False)
class TrajectoryDigest:
    """What a report needs of a trajectory given in pieces (``chunks()``), gathered in one
    pass so that the trajectory is never whole in memory.

    Attributes
    ----------
    time : (n,) float64
        Every epoch [s].
    extra : dict
        The protection levels ``hpl``, ``vpl`` at every epoch, when the pieces carry them.
    thin : Trajectory
        Every k-th epoch (and the last), about :data:`THIN_SAMPLES`: the track and
        navigation figures.
    motion : insproc.report.diagnostics.Motion or None
        Yaw and horizontal velocity at every epoch, for the tuning diagnostics.
    comparison : Comparison or None
        The comparison with the reference (:class:`~insproc.report.metrics.ComparisonBuilder`).
    """

    time: np.ndarray
    extra: dict
    thin: Trajectory
    motion: Any = None
    comparison: Comparison | None = None
    #: ``stats_of(comparison)``: the comparison with its statistics (computed by the caller
    #: after it let the reference go; :meth:`ComparisonBuilder.stats_of`)
    stats_of: Any = None

    @property
    def source(self) -> str | None:
        return self.thin.source

    # which 1-sigma columns the trajectory carries (insproc.report.summary.trajectory_summary)
    @property
    def C_b_n(self) -> np.ndarray:
        return self.thin.C_b_n

    @property
    def sigma_r_n(self):
        return self.thin.sigma_r_n

    @property
    def sigma_v_n(self):
        return self.thin.sigma_v_n

    @property
    def sigma_euler(self):
        return self.thin.sigma_euler

    def __len__(self) -> int:
        return int(self.time.size)


def digest_trajectory(trajectory: Any, reference: Trajectory | None = None, *,
                      outages: Iterable[Sequence[float]] = (),
                      l_ba_b: Sequence[float] | None = None,
                      min_overlap: float = DEFAULT_MIN_OVERLAP, max_gap_s: float | None = None,
                      motion: bool = True, stats: bool = True) -> TrajectoryDigest:
    """One pass over the pieces of a long trajectory (``chunks()``): its epochs, a thinned
    copy, the protection levels and motion at every epoch and, with a full ``reference``, the
    comparison (the sigmas kept as float32 for the figures; every statistic from float64).
    ``stats=False``: the comparison without its statistics, which ``stats_of(comparison)``
    of the digest adds (after the caller let the reference go: their temporaries then do
    not come on top of it).

    Memory: about 8 bytes x 9 per epoch for the errors, 4 x 9 for the sigmas, 8 x (4 + 2)
    for time, NEES, motion and protection levels; the pieces one at a time."""
    from insproc.report.diagnostics import Motion, yaw_of
    from insproc.report.metrics import ComparisonBuilder

    n = len(trajectory)
    k = max(1, n // THIN_SAMPLES)
    builder = None
    if reference is not None:
        builder = ComparisonBuilder(reference, n, outages=outages, l_ba_b=l_ba_b,
                                    min_overlap=min_overlap, max_gap_s=max_gap_s,
                                    sigma_dtype=np.float32)
    time = np.empty(n)
    extra: dict[str, np.ndarray] = {}
    yaw = v_n = v_e = None
    if motion:
        yaw, v_n, v_e = np.empty(n), np.empty(n), np.empty(n)
    thin: list[Trajectory] = []
    a = 0
    for piece in trajectory.chunks():
        m = len(piece)
        if m == 0:
            continue
        b = a + m
        if b > n:
            raise ValueError(f"the trajectory's pieces hold more than its {n} epochs")
        time[a:b] = piece.time
        for name in _FULL_RATE_EXTRAS:
            if name in piece.extra:
                extra.setdefault(name, np.empty(n))[a:b] = piece.extra[name]
        if motion:
            yaw[a:b] = yaw_of(piece.C_b_n)
            v_n[a:b], v_e[a:b] = piece.v_eb_n[:, 0], piece.v_eb_n[:, 1]
        j = np.arange(a, b)
        keep = (j % k == 0) | (j == n - 1)
        if keep.any():
            thin.append(piece.take(keep))
        if builder is not None:         # in slices: the interpolation's temporaries stay small
            for s0 in range(0, m, _COMPARE_SAMPLES):
                builder.add(piece if m <= _COMPARE_SAMPLES else
                            piece.take(slice(s0, s0 + _COMPARE_SAMPLES)))
        a, last = b, piece
    if a == 0:
        raise DataError("the trajectory has no epochs")
    if a != n:                                  # fewer epochs than announced
        time = time[:a]
        extra = {key: v[:a] for key, v in extra.items()}
        if motion:
            yaw, v_n, v_e = yaw[:a], v_n[:a], v_e[:a]
        if (a - 1) % k:
            thin.append(last.take(slice(-1, None)))
    thin_traj = Trajectory.concatenate(thin)
    moved = Motion(time, np.unwrap(yaw), v_n, v_e) if motion else None
    comparison = stats_of = None
    if builder is not None:
        comparison = builder.finish(stats=stats)
        builder.reference = builder.ref = None
        stats_of = None if stats else builder.stats_of
    return TrajectoryDigest(time=time, extra=extra, thin=thin_traj, motion=moved,
                            comparison=comparison, stats_of=stats_of)


def _track_points(reference: Trajectory) -> Trajectory:
    """The epochs of ``reference`` that the track map draws (its own stride), as copies."""
    from insproc.report.figures import _stride

    step = _stride(len(reference)).step
    if step == 1 and isinstance(reference, Trajectory):
        return reference
    return reference.take(slice(None, None, step))


def _track_size(traj) -> tuple[float, float]:
    """Figure size [in] of the track map: 10 in wide, the height following the track's shape."""
    from insproc.report.figures import track_extent

    east, north = track_extent(traj)
    ratio = (north + 1.0) / (east + 1.0)
    return (10.0, float(np.clip(10.0 * ratio + 0.8, 5.0, 10.0)))


def _figure_specs(traj, reference, comparison, outages, states, innovations, gnss, events):
    """(name, title, caption, size [in], builder(fig)) of each figure that has data."""
    from insproc.report import figures as F

    t0 = float(traj.time[0])
    specs = [("track", "Track map", "Local east/north of the solution from its first epoch"
              + ((", the reference fixes dotted" if not hasattr(reference, "C_b_n")
                  else ", the reference dashed") if reference is not None else "")
              + (", GNSS antenna fixes coloured by fix quality" if gnss is not None else "")
              + (", outage spans highlighted" if outages else "") + "; start and end marked.",
              _track_size(traj), lambda f: F.track_map_figure(f, traj, gnss, outages, reference)),
             ("navigation", "Navigation solution", "Position from the start, velocity and "
              "attitude of the solution against time; GNSS outages shaded.",
              (11, 10), lambda f: F.navigation_figure(f, traj, outages))]
    if comparison is not None:
        specs += [("horizontal_error", "Horizontal error", "Horizontal position error against time "
                   "with its CEP50 and CEP95; GNSS outages shaded.",
                   (11, 4.5), lambda f: F.horizontal_error_figure(f, comparison, t0)),
                  ("position_error", "Position error", "North, east and down position error with "
                   "the solution's ±3σ envelope; GNSS outages shaded.",
                   (11, 8.5), lambda f: F.error_figure(f, comparison, "position", t0))]
    if comparison is not None and comparison.dv_n is not None:
        specs += [("velocity_error", "Velocity error", "North, east and down velocity error with "
                   "the solution's ±3σ envelope; GNSS outages shaded.",
                   (11, 8.5), lambda f: F.error_figure(f, comparison, "velocity", t0)),
                  ("attitude_error", "Attitude error", "Roll, pitch and yaw error (yaw wrapped to "
                   "±180°) with the solution's ±3σ envelope; GNSS outages shaded.",
                   (11, 8.5), lambda f: F.error_figure(f, comparison, "attitude", t0))]
    if states is not None:
        specs.append(("biases", "Estimated biases", "Estimated accelerometer and gyro biases per "
                      "body axis with ±3σ bands; GNSS outages shaded.",
                      (13, 7), lambda f: F.bias_figure(f, states, outages, t0)))
    if innovations is not None:
        n_types = len(set(np.asarray(innovations["type"]).astype(str).tolist()))
        specs.append(("innovations", "Normalised innovations", "Normalised innovations per "
                      "measurement type and component; rejected measurements crossed.",
                      (11, 2.2 + 2.0 * min(max(n_types, 1), 6)),
                      lambda f: F.innovations_figure(f, innovations, t0)))
    if events:
        specs.append(("events", "Integrity events", "Integrity events by sensor on a timeline, "
                      "coloured by severity.", (11, 2.5 + 0.5 * len({e['sensor'] for e in events})),
                      lambda f: F.events_figure(f, events, (t0, float(traj.time[-1])), t0)))
    return specs


def build_report(
    trajectory: Any,
    reference: Trajectory | None = None,
    outages: Iterable[Sequence[float]] = (),
    states: Mapping[str, Any] | None = None,
    innovations: Mapping[str, Any] | None = None,
    gnss: Any = None,
    events: Iterable[Mapping[str, Any]] = (),
    info: Mapping[str, Any] | None = None,
    *,
    l_ba_b: Sequence[float] | None = None,
    filter_stats: Mapping[str, Any] | None = None,
    min_overlap: float = DEFAULT_MIN_OVERLAP,
    max_gap_s: float | None = None,
    title: str = "insproc report",
    figures: bool = True,
    dpi: int = 100,
) -> Report:
    """Statistics, figures and documents of a finished trajectory.

    Parameters
    ----------
    trajectory : Trajectory
        The solution (or an object with ``len()`` and ``chunks()`` yielding Trajectory pieces
        in time order, such as the smoother's rendered trajectory: read in one pass by
        :func:`digest_trajectory`, never whole in memory; the track and navigation figures
        then draw a thinned copy, every statistic is that of every epoch).
    reference : Trajectory, optional
        Truth or a better solution; enables the error statistics, the outage table and the
        consistency checks.
    outages : iterable of (start, end)
        GNSS outage windows [s].
    states : mapping, optional
        Estimated biases at the filter epochs: states.csv columns (time, accel_bias_x,
        sigma_accel_bias_x, ...) or the filter-epoch dict of a run (time, b_a, b_g,
        sigma_b_a, sigma_b_g).
    innovations : mapping, optional
        innovations.csv columns: time, type, component, innovation, sigma, normalised,
        accepted.
    gnss : GnssData, optional
        GNSS antenna fixes (availability, fix quality, the track map).
    events : iterable of mapping
        Integrity events ``{sensor, type, t_start, t_end, severity[, detail]}``; may be empty.
    info : mapping, optional
        Run information shown as given (for example run.json's ``info``), JSON-ready; a
        ``files`` entry ``{"states": path, "innovations": path}`` names those inputs.
    l_ba_b : (3,) array_like, optional
        The reference positions are the GNSS antenna's: lever arm IMU -> antenna, body FRD [m].
    filter_stats : mapping, optional
        The forward filter's statistics (``RunResult.stats["filter"]``): their per-type
        measurement-noise shares sharpen the tuning diagnostics (computed whenever
        ``innovations`` are given; an ``autotune`` entry of ``info`` is reported there too).
    min_overlap : float
        Smallest fraction of the trajectory's epochs the reference must cover.
    max_gap_s : float, optional
        Widest reference gap interpolated across [s].
    title : str
    figures : bool
        Draw the figures (False: statistics and documents only).
    dpi : int
        Resolution of the PNG figures.

    Returns
    -------
    Report

    Raises
    ------
    DataError
        Reference and trajectory do not overlap enough, bad outage windows or events, or
        tables without their columns.
    """
    windows = normalise_windows(outages)
    files = dict((info or {}).get("files") or {})
    event_list = normalise_events(events)
    comparison = None
    full = isinstance(reference, (Trajectory, ReferencePieces))
    if isinstance(trajectory, Trajectory) or not hasattr(trajectory, "chunks") or \
            (reference is not None and not full):
        # a trajectory in memory, or a positions-only reference (compared at its own epochs)
        traj = plotted = motion = _materialise(trajectory)
        if reference is not None:
            comparison = compare(traj, reference, outages=windows, l_ba_b=l_ba_b,
                                 min_overlap=min_overlap, max_gap_s=max_gap_s)
    else:       # in pieces (the smoother's rendered trajectory): one pass, never whole
        if reference is not None:       # before the pass, which may let the reference go
            reference_summary = trajectory_summary(reference)
            track_reference = _track_points(reference)
        traj = digest_trajectory(trajectory, reference, outages=windows, l_ba_b=l_ba_b,
                                 min_overlap=min_overlap, max_gap_s=max_gap_s,
                                 motion=innovations is not None, stats=False)
        plotted, motion, comparison = traj.thin, traj.motion, traj.comparison
    inputs: dict[str, Any] = {"trajectory": trajectory_summary(traj)}
    if reference is not None and isinstance(traj, TrajectoryDigest):
        # compared: the track map's points are all it needs now (a caller that passes it
        # on, not keeping it, frees the whole reference here)
        inputs["reference"], reference = reference_summary, track_reference
    elif reference is not None:
        inputs["reference"] = trajectory_summary(reference)
    if isinstance(traj, TrajectoryDigest) and traj.stats_of is not None:
        comparison = traj.stats_of(comparison)
    if gnss is not None:
        inputs["gnss"] = {k: v for k, v in gnss_summary(gnss).items() if k in
                          ("source", "epochs", "start_s", "end_s", "duration_s", "rate_hz", "gaps")}
    if states is not None:
        t = np.asarray(states["time"], dtype=float)
        inputs["states"] = {"source": files.get("states"), "epochs": int(t.size),
                            "start_s": finite_or_none(t[0]) if t.size else None,
                            "end_s": finite_or_none(t[-1]) if t.size else None}
    if innovations is not None:
        t = np.asarray(innovations["time"], dtype=float)
        inputs["innovations"] = {"source": files.get("innovations"),
                                 "epochs": int(np.unique(t).size),
                                 "start_s": finite_or_none(t[0]) if t.size else None,
                                 "end_s": finite_or_none(t[-1]) if t.size else None}
    sections = {
        "inputs": inputs,
        "outage_windows_s": [list(w) for w in windows],
        "comparison": None if comparison is None else comparison.to_dict(),
        "gnss": None if gnss is None else gnss_summary(gnss, windows),
        "innovations": None if innovations is None else innovation_summary(innovations),
        "biases": None if states is None else bias_summary(states),
        "events": event_list,
    }
    if innovations is not None:
        from insproc.report.diagnostics import tuning_diagnostics

        sections["diagnostics"] = tuning_diagnostics(
            innovations, measurements=(filter_stats or {}).get("measurements"), trajectory=motion,
            autotune=(info or {}).get("autotune"))
    noise = measurement_noise_lines(filter_stats)
    if noise:
        sections["measurement_noise"] = noise
    if "hpl" in traj.extra and "vpl" in traj.extra:
        sections["protection"] = _protection_section(traj, comparison)
    rendered: list[ReportFigure] = []
    if figures:
        from matplotlib.figure import Figure

        from insproc.report.figures import render_png

        specs = _figure_specs(plotted, reference, comparison, windows, states, innovations,
                              gnss, event_list)
        specs += _protection_figure_specs(traj, comparison, windows)
        for name, fig_title, caption, size, build in _with_diagnostics_figure(
                specs, sections.get("diagnostics"), traj):
            fig = build(Figure(figsize=size, dpi=dpi))
            rendered.append(ReportFigure(name, fig_title, caption, render_png(fig, dpi=dpi)))
    return Report(title=title, info=_jsonable(dict(info or {})), sections=_jsonable(sections),
                  comparison=comparison, figures=tuple(rendered),
                  created_utc=datetime.now(timezone.utc).isoformat(timespec="seconds"))


# ============================================================================================
# protection levels (the hpl, vpl columns of a trajectory: insproc.integrity.protection)


def _protection_section(traj: Trajectory, comparison: Comparison | None) -> dict:
    """Statistics of the trajectory's protection levels and, with a reference, the epochs
    where the error exceeds them (misleading information)."""
    from insproc.integrity.protection import misleading_information

    hpl = np.asarray(traj.extra["hpl"], dtype=float)
    vpl = np.asarray(traj.extra["vpl"], dtype=float)

    def spread(a):
        a = a[np.isfinite(a)]
        return {"median_m": float(np.median(a)) if a.size else None,
                "p95_m": float(np.percentile(a, 95)) if a.size else None,
                "max_m": float(a.max()) if a.size else None}

    out: dict[str, Any] = {"epochs": int(hpl.size), "hpl": spread(hpl), "vpl": spread(vpl),
                           "misleading_information": None}
    if comparison is not None and len(comparison):
        tc = comparison.time
        out["misleading_information"] = misleading_information(
            comparison.horizontal_m, np.interp(tc, traj.time, hpl),
            comparison.dr_n[:, 2], np.interp(tc, traj.time, vpl))
    return out


def _protection_blocks(p: dict) -> list[tuple]:
    b: list[tuple] = [("h2", "Protection levels"),
                      ("p", "Horizontal and vertical protection levels (hpl, vpl columns): bounds "
                            "that the error exceeds at an epoch with at most the run's integrity "
                            "risk (integrity.risk, per epoch), from the solution's covariance and "
                            "a GNSS-fault hypothesis bounded by the filter's innovation gate "
                            "(insproc.integrity.protection; integrity.json has the allocation)."),
                      ("table", ["level", "median [m]", "95 % [m]", "max [m]"],
                       [[name.upper(), _num(p[name]["median_m"]), _num(p[name]["p95_m"]),
                         _num(p[name]["max_m"])] for name in ("hpl", "vpl")])]
    mi = p.get("misleading_information")
    if mi is None:
        b.append(("p", "No reference: the errors cannot be compared with the levels."))
        return b
    rows = [[name, mi[name]["epochs"], mi[name]["above"], _pct(mi[name]["fraction_above"]),
             _num(mi[name]["max_error_to_pl"])] for name in ("horizontal", "vertical")]
    b.append(("p", "Misleading information: epochs where the error against the reference "
                   "exceeds the protection level."))
    b.append(("table", ["error", "epochs", "above the level", "fraction", "max error / level"],
              rows))
    return b


def _protection_figure_specs(traj: Trajectory, comparison: Comparison | None,
                             outages) -> list[tuple]:
    """The protection-level figure's spec (none without hpl, vpl columns)."""
    if "hpl" not in traj.extra or "vpl" not in traj.extra:
        return []
    from insproc.report import figures as F

    t0 = float(traj.time[0])
    hpl, vpl = traj.extra["hpl"], traj.extra["vpl"]
    caption = ("Horizontal and vertical protection levels against time (log scale)"
               + (", with the horizontal error and the magnitude of the vertical error; epochs "
                  "where the error exceeds the level crossed" if comparison is not None else "")
               + "; GNSS outages shaded.")
    return [("protection_levels", "Protection levels", caption, (11, 7),
             lambda f: F.protection_level_figure(f, traj.time, hpl, vpl, comparison, outages, t0))]
