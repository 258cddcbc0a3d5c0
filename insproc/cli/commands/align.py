"""``insproc align``: initial attitude from the log, written to OUTDIR/alignment.json."""

from __future__ import annotations

import json

import click

from insproc.cli.options import collect_overrides, input_options


@click.command("align")
@click.argument("config", required=False, type=click.Path())
@click.option("-o", "--output-dir", "output_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for alignment.json.")
@input_options
@click.option("--overwrite", is_flag=True, help="Replace an existing alignment.json.")
@click.option("--json", "as_json", is_flag=True, help="Print the alignment as JSON on stdout.")
@click.pass_context
def align_command(ctx: click.Context, config: str | None, output_dir: str, overwrite: bool,
                  as_json: bool, **params) -> None:
    """Align the INS from the log: levelling, gyrocompassing, magnetic heading or the GNSS track heading.

    With no heading source (gyrocompassing refused, no usable magnetometer, no GNSS track)
    roll and pitch still go to alignment.json, yaw is null with what each method lacked, one
    line goes to stderr and the exit status is 1.

    CONFIG is a run config or the log itself (a CSV IMU log, MCAP, ROS bag).  The logs are read and checked
    as `insproc run` reads them; what the checks leave out is said on stderr, one line per
    kind, and the exit status is then 1.
    """
    import numpy as np

    from insproc.cli.common import finish_with_findings, load_run_config, require_imu
    from insproc.cli.logs import OWN_FIELD_TEST, checked_logs, log_argument, read_logs
    from insproc.errors import ConfigError
    from insproc.io.outputs import OutputDir, config_inputs
    from insproc.pipeline.align import align, alignment_findings
    from insproc.pipeline.run import imu_spec

    overrides, origin = collect_overrides(params)
    config = log_argument(config, overrides, origin)    # `insproc align log.bag`: the log
    cfg = load_run_config(config, overrides, origin)
    require_imu(cfg)
    out = OutputDir(output_dir, overwrite=overwrite)
    out.check_free("alignment.json")
    out.refuse_inputs(config, *config_inputs(cfg))
    logs = read_logs(cfg)
    cfg = logs.cfg
    checked = checked_logs(logs, ignore=OWN_FIELD_TEST)     # its own anomaly test
    imu = checked.imu.between(cfg.start, cfg.end)
    gnss = checked.gnss
    if cfg.init.has_position:
        L_b = cfg.init.L_b
    elif gnss is not None and len(gnss):
        L_b = float(gnss.L_a[int(np.argmin(np.abs(gnss.time - imu.time[0])))])
    else:
        raise ConfigError("the latitude is needed for gyrocompassing", source="init.position",
                          hint="give init.position or a GNSS log")
    mag = checked.mag
    record = align(cfg, imu, gnss, imu_spec(cfg), L_b, mag=mag, require_heading=False)
    with out:
        with open(out.stage("alignment.json"), "w", encoding="utf-8") as fh:
            json.dump(record, fh, indent=2)
            fh.write("\n")
    if as_json:
        click.echo(json.dumps(record))
    else:
        yaw = "null" if record["yaw_deg"] is None else f"{record['yaw_deg']:.3f}"
        click.echo(f"roll {record['roll_deg']:.3f}, pitch {record['pitch_deg']:.3f}, "
                   f"yaw {yaw} deg ({'; '.join(record['method'])})")
    finish_with_findings(ctx, checked.findings + list(alignment_findings(record, cfg.raw.get("platform"))))
