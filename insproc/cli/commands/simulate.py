"""``insproc simulate``: a scenario -> imu.csv, gnss.csv, mag.csv, odometry.csv, truth.csv,
scenario.json
(and steps_truth.csv for a walk with a gait; stance_truth.csv, the rests of a foot-mounted
IMU)."""

from __future__ import annotations

import json

import click

from insproc.cli.options import progress_bar, progress_enabled


@click.command("simulate")
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option("-o", "--output-dir", "output_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for the simulated logs.")
@click.option("--seed", type=click.IntRange(min=0), default=None,
              help="Random seed (overrides the scenario's); the same seed gives the same files.")
@click.option("--overwrite", is_flag=True, help="Replace existing outputs.")
@click.option("--quiet", is_flag=True, help="No progress bar or summary.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON on stdout.")
@click.pass_context
def simulate_command(ctx: click.Context, scenario: str, output_dir: str, seed: int | None,
                     overwrite: bool, quiet: bool, as_json: bool) -> None:
    """Simulate the sensor logs of SCENARIO (YAML; see configs/scenarios/)."""
    from insproc import __version__
    from insproc.cli.common import readdress, scenario_error_loader
    from insproc.errors import ConfigError
    from insproc.io.configfile import load_config_file
    from insproc.io.csv import (write_gnss, write_imu, write_mag, write_odometry, write_table,
                                write_trajectory)
    from insproc.io.outputs import OutputDir
    from insproc.pipeline.scenario import resolve_scenario, run_scenario

    data, lines = load_config_file(scenario)
    try:
        scen = resolve_scenario(data)
        if scen.imu_errors is not None:
            scenario_error_loader(scen.imu_errors)  # validate the error spec before any work
    except ConfigError as exc:
        raise readdress(exc, scenario, lines) from None
    names = ["imu.csv", "truth.csv", "scenario.json"]
    if scen.gnss is not None:
        names.append("gnss.csv")
    if scen.mag is not None:
        names.append("mag.csv")
    if scen.odometry is not None:
        names.append("odometry.csv")
    if scen.gait is not None:
        names.append("steps_truth.csv")
        if scen.gait.mount == "foot":
            names.append("stance_truth.csv")
    out = OutputDir(output_dir, overwrite=overwrite)
    out.check_free(*names)
    out.refuse_inputs(scenario)
    with progress_bar(progress_enabled(ctx, quiet), "simulate") as on_progress:
        result = run_scenario(scen, seed, load_errors=scenario_error_loader, on_progress=on_progress)
    result.record["insproc_version"] = __version__
    result.record["scenario"] = scen.raw
    with out:
        write_imu(result.imu, out.stage("imu.csv"))
        write_trajectory(result.truth, out.stage("truth.csv"))
        if result.gnss is not None:
            write_gnss(result.gnss, out.stage("gnss.csv"))
        if result.mag is not None:
            write_mag(result.mag, out.stage("mag.csv"))
        if result.odometry is not None:
            write_odometry(result.odometry, out.stage("odometry.csv"))
        if result.steps is not None:
            write_table(out.stage("steps_truth.csv"), result.steps.columns())
            if result.steps.stance is not None:
                write_table(out.stage("stance_truth.csv"), {"start": result.steps.stance[:, 0],
                                                            "end": result.steps.stance[:, 1]})
        with open(out.stage("scenario.json"), "w", encoding="utf-8") as fh:
            json.dump(result.record, fh, indent=2, default=str)
            fh.write("\n")
    summary = {"output_dir": str(out.root), "seed": result.record["seed"],
               "duration_s": result.truth.duration, "imu_samples": len(result.imu),
               "gnss_epochs": 0 if result.gnss is None else len(result.gnss),
               "mag_samples": 0 if result.mag is None else len(result.mag),
               "odometry_samples": 0 if result.odometry is None else len(result.odometry)}
    if as_json:
        click.echo(json.dumps(summary))
    elif not quiet:
        click.echo(f"wrote {out.root}: {summary['imu_samples']} IMU samples over "
                   f"{summary['duration_s']:.1f} s, {summary['gnss_epochs']} GNSS epochs, "
                   f"{summary['mag_samples']} magnetometer samples (seed {summary['seed']})")
