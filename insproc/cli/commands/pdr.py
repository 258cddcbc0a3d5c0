"""``insproc pdr``: pedestrian dead reckoning of a body-worn IMU log."""

from __future__ import annotations

import json

import click

from insproc.cli.options import collect_overrides, input_options


@click.command("pdr")
@click.argument("config", required=False, type=click.Path())
@click.option("-o", "--output-dir", "output_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for steps.csv, track.csv and pdr.json.")
@input_options
@click.option("--step-model", type=click.Choice(["model", "fixed"]), default=None,
              help="Step length from the model of eq. 102 or fixed (overrides pdr.step_model).")
@click.option("--step-length", type=float, default=None, metavar="M",
              help="Fixed step length [m] (overrides pdr.step_length).")
@click.option("--calibrate", type=click.Choice(["auto", "gnss", "none"]), default=None,
              help="Fit the step-length coefficients from the GNSS (overrides pdr.calibrate).")
@click.option("--overwrite", is_flag=True, help="Replace existing outputs.")
@click.option("--quiet", is_flag=True, help="No summary on stderr.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON on stdout.")
@click.pass_context
def pdr_command(ctx: click.Context, config: str | None, output_dir: str, step_model: str | None,
                step_length: float | None, calibrate: str | None, overwrite: bool, quiet: bool,
                as_json: bool, **params) -> None:
    """Count steps, size them, head them: a 2-D track from a body-worn IMU.

    CONFIG is a YAML run config (imu/gnss/mag files, init.*, pdr.*, zupt.* of the rest
    detector; see `insproc config show`), or the log itself (a CSV IMU log, MCAP, ROS bag); every input can
    also be given on the command line.  Writes OUTPUT_DIR/steps.csv (one row per step),
    track.csv (pdr.track_rate) and pdr.json (model coefficients, calibration, counts).
    The logs are read and checked as `insproc run` reads them: records left out (NaN,
    repeated or backward times, unreadable lines) are said on stderr, one line per kind with
    the file and line, and the exit status is 1.
    """
    from insproc.cli.common import finish_with_findings, json_text, load_run_config, require_imu
    from insproc.cli.logs import OWN_FIELD_TEST, checked_logs, log_argument, read_logs
    from insproc.errors import ConfigError
    from insproc.io.csv import write_table
    from insproc.io.outputs import OutputDir, config_inputs
    from insproc.pipeline.pdr import run_pdr

    overrides, origin = collect_overrides(params)
    config = log_argument(config, overrides, origin)    # `insproc pdr log.bag`: the log
    for key, value, option in (("pdr.step_model", step_model, "--step-model"),
                               ("pdr.step_length", step_length, "--step-length"),
                               ("pdr.calibrate", calibrate, "--calibrate")):
        if value is not None:
            overrides[key] = value
            origin[key] = option
    cfg = load_run_config(config, overrides, origin)
    require_imu(cfg)
    out = OutputDir(output_dir, overwrite=overwrite)
    out.check_free("steps.csv", "track.csv", "pdr.json")
    out.refuse_inputs(config, *config_inputs(cfg))
    logs = read_logs(cfg)
    cfg = logs.cfg
    checked = checked_logs(logs, ignore=OWN_FIELD_TEST)
    try:
        result = run_pdr(cfg, checked.imu, checked.gnss, checked.mag)
    except ConfigError as exc:     # addressed to the option that set the key, if one did
        if exc.source in origin:
            raise ConfigError(exc.message, source=origin[exc.source], hint=exc.hint) from None
        raise
    with out:
        write_table(out.stage("steps.csv"), result.steps_table())
        write_table(out.stage("track.csv"), result.track_table(cfg["pdr.track_rate"]))
        with open(out.stage("pdr.json"), "w", encoding="utf-8") as fh:
            fh.write(json_text({"config": cfg.raw, "info": result.info, "stats": result.stats,
                                "findings": [f.to_dict() for f in
                                             list(checked.findings) + list(result.findings)]}))
    st = result.stats
    summary = {"output_dir": str(out.root), "steps": st["steps"], "distance_m": st["distance_m"],
               "motion": st["motion"], "calibrated": result.info["calibration"]["fitted"],
               "final_sigma_m": st["final_sigma_m"]}
    if as_json:
        click.echo(json.dumps(summary))
    elif not quiet:
        click.echo(f"wrote {out.root}: {st['steps']} steps, {st['distance_m']:.1f} m "
                   f"({', '.join(f'{k} {v}' for k, v in st['motion'].items())}); step lengths "
                   + ("fitted from GNSS" if summary["calibrated"] else cfg["pdr.step_model"]))
    finish_with_findings(ctx, list(checked.findings) + list(result.findings))
