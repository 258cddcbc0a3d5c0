"""``insproc report``: statistics and figures of a trajectory, against a reference if given."""

from __future__ import annotations

from pathlib import Path

import click

from insproc.cli.options import INPUT_OVERRIDES

_LEVER_ARM_HELP = next(h for o, _k, h in INPUT_OVERRIDES if o == "--lever-arm")


def _windows(values: tuple[str, ...]) -> list[tuple[float, float]]:
    """--outages values: each a file of windows or START,END [s] (units allowed: ``10 min``)."""
    from insproc.errors import ConfigError
    from insproc.io.report_files import read_outages
    from insproc.units import parse_quantity

    windows: list[tuple[float, float]] = []
    for text in values:
        if Path(text).expanduser().is_file():
            windows += read_outages(Path(text).expanduser())
            continue
        parts = [p.strip() for p in text.split(",")]
        if len(parts) != 2:
            raise ConfigError(f"{text!r} is neither a file nor START,END", source="--outages",
                              hint="give START,END in seconds, or a file of windows")
        a, b = (parse_quantity(p, "s", "s", key="--outages") for p in parts)
        if not b > a:
            raise ConfigError(f"{text!r}: the end must be after the start", source="--outages")
        windows.append((a, b))
    return windows


def reference_format(config: str | None):
    """The reference's column map (``truth.format``) of a run config file, or None."""
    if config is None:
        return None
    from insproc.cli.common import load_run_config

    return load_run_config(config, {}, {}).values.get("truth.format")


@click.command("report")
@click.argument("trajectory", type=click.Path(dir_okay=False))
@click.option("--truth", "truth", default=None, type=click.Path(dir_okay=False),
              help="Reference to compute the errors against: a trajectory (trajectory.csv "
                   "layout), or positions only (RTK fixes with gaps, RTKLIB .pos, NMEA, a CSV "
                   "of time, lat, lon, height under known header names or with the config's "
                   "truth.format): then position errors at the reference epochs only.")
@click.option("--config", "config", default=None, type=click.Path(dir_okay=False),
              help="The run's config (YAML): its truth.format column map reads --truth.")
@click.option("--outages", "outages", multiple=True, metavar="FILE|START,END",
              help="GNSS outage window [s], or a file of them (JSON list, scenario.json, run.json, "
                   "or START,END lines); repeatable.")
@click.option("--states", "states_path", default=None, type=click.Path(dir_okay=False),
              help="states.csv of the run (estimated biases and their sigmas).")
@click.option("--innovations", "innovations_path", default=None, type=click.Path(dir_okay=False),
              help="innovations.csv of the run (normalised innovations per measurement type).")
@click.option("--run", "run_path", default=None, type=click.Path(dir_okay=False),
              help="run.json of the run: its filter statistics (accepted and rejected updates "
                   "per measurement) make the tuning diagnostics as specific as the run's own.")
@click.option("--gnss", "gnss_path", default=None, type=click.Path(dir_okay=False),
              help="GNSS fixes (gnss.csv layout): availability, fix quality, track map.")
@click.option("--lever-arm", "lever_arm", default=None, metavar="X,Y,Z",
              help=_LEVER_ARM_HELP + " The reference positions are then the antenna's and are "
                   "moved to the IMU through the reference attitude, or through the solution's "
                   "attitude when the reference has positions only.")
@click.option("--min-overlap", "min_overlap", type=click.FloatRange(0.0, 1.0), default=None,
              help="Smallest fraction of the trajectory's epochs the reference must cover "
                   "[default: 0.5].")
@click.option("--plots/--no-plots", default=True, show_default=True,
              help="Draw the figures (figures/*.png, embedded in report.html).")
@click.option("-o", "--output-dir", "output_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for report.md, report.html, report.json and figures/.")
@click.option("--overwrite", is_flag=True, help="Replace existing outputs.")
@click.option("--format", "fmt", type=click.Choice(["text", "json"]), default="text",
              show_default=True, help="Summary on stdout: a few lines, or the report.json content.")
@click.option("--quiet", is_flag=True, help="No summary (text format).")
def report_command(trajectory: str, truth: str | None, config: str | None,
                   outages: tuple[str, ...],
                   states_path: str | None, innovations_path: str | None, run_path: str | None,
                   gnss_path: str | None,
                   lever_arm: str | None, min_overlap: float | None, plots: bool, output_dir: str,
                   overwrite: bool, fmt: str, quiet: bool) -> None:
    """Report on TRAJECTORY (trajectory.csv layout): errors against --truth with the outage
    windows and consistency, GNSS, filter measurements and biases, figures."""
    from insproc.io.csv import read_gnss, read_trajectory
    from insproc.io.reference import read_reference
    from insproc.io.outputs import OutputDir
    from insproc.io.report_files import (REPORT_OUTPUTS, read_filter_stats, read_innovations,
                                         read_states, write_report)
    from insproc.report.document import build_report
    from insproc.report.metrics import DEFAULT_MIN_OVERLAP
    from insproc.units import parse_vector

    l_ba_b = None if lever_arm is None else parse_vector(lever_arm, "m", "m", key="--lever-arm")
    windows = _windows(outages)
    out = OutputDir(output_dir, overwrite=overwrite)
    out.check_free(*REPORT_OUTPUTS)
    out.refuse_inputs(trajectory, truth, states_path, innovations_path, run_path, gnss_path, config)

    traj = read_trajectory(trajectory)
    reference, layout = None, None
    if truth is not None:
        reference, layout = read_reference(truth, reference_format(config))
    states = read_states(states_path) if states_path is not None else None
    innovations = read_innovations(innovations_path) if innovations_path is not None else None
    gnss = read_gnss(gnss_path) if gnss_path is not None else None
    filter_stats = read_filter_stats(run_path) if run_path is not None else None
    files = {name: str(p) for name, p in (("trajectory", trajectory), ("reference", truth),
                                          ("states", states_path), ("innovations", innovations_path),
                                          ("run", run_path), ("gnss", gnss_path),
                                          ("config", config)) if p is not None}
    info: dict = {"command": "insproc report", "files": files}
    if layout is not None:
        info["reference_layout"] = layout.description
    report = build_report(traj, reference, windows, states=states, innovations=innovations,
                          gnss=gnss, info=info,
                          l_ba_b=l_ba_b,
                          min_overlap=DEFAULT_MIN_OVERLAP if min_overlap is None else min_overlap,
                          title=f"insproc report: {Path(trajectory).name}", figures=plots,
                          filter_stats=filter_stats)
    with out:
        write_report(out, report)

    if fmt == "json":
        click.echo(report.json_text(), nl=False)
    elif not quiet:
        click.echo(f"wrote {out.root / 'report.html'} ({len(report.figures)} figures)")
        for line in report.summary_lines():
            click.echo(line)
