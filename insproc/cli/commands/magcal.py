"""``insproc magcal``: hard- and soft-iron calibration from a swinging magnetometer log."""

from __future__ import annotations

import json

import click

from insproc.cli.options import collect_overrides, input_options


@click.command("magcal")
@click.argument("config", required=False, type=click.Path())
@click.option("-o", "--output", "output", required=True, type=click.Path(dir_okay=False),
              help="Calibration YAML to write (mag.hard_iron, mag.soft_iron: a config fragment).")
@input_options
@click.option("--intensity", type=float, default=None, metavar="UT",
              help="Field intensity [uT]; default: the World Magnetic Model at init.position "
                   "(or the first GNSS fix) and time.date.")
@click.option("--overwrite", is_flag=True, help="Replace an existing output.")
@click.option("--json", "as_json", is_flag=True, help="Print the calibration as JSON on stdout.")
@click.pass_context
def magcal_command(ctx: click.Context, config: str | None, output: str, intensity: float | None, overwrite: bool,
                   as_json: bool, **params) -> None:
    """Fit the magnetometer's hard iron and soft iron to a log turned through many attitudes.

    CONFIG is a run config or the log itself (a CSV magnetometer log; MCAP, ROS bag: its
    magnetometer messages).  The logs are read and checked as `insproc run` reads them; what
    the checks leave out is said on stderr, one line per kind, and the exit status is then 1."""
    from pathlib import Path

    import numpy as np
    import yaml

    from insproc import geomagnetic
    from insproc.cli.common import finish_with_findings, load_run_config
    from insproc.cli.logs import OWN_FIELD_TEST, checked_logs, log_argument, read_logs
    from insproc.errors import ConfigError, DataError
    from insproc.io.outputs import OutputDir, config_inputs
    from insproc.pipeline.align import FIELD_CHECK_YEAR
    from insproc.sensors.magcal import calibrate

    overrides, origin = collect_overrides(params)
    config = log_argument(config, overrides, origin, key="mag.file")    # `magcal log.bag`
    cfg = load_run_config(config, overrides, origin)
    if cfg.mag.file is None:
        raise ConfigError("no magnetometer log given", source="mag.file", hint="--mag FILE")
    target = Path(output)
    out = OutputDir(target.parent if str(target.parent) else ".", overwrite=overwrite,
                    mode="files")
    out.check_free(target.name)
    out.refuse_inputs(config, *config_inputs(cfg))
    need_gnss = intensity is None and not cfg.init.has_position
    logs = read_logs(cfg, imu=False, gnss=need_gnss)
    cfg = logs.cfg
    checked = checked_logs(logs, ignore=OWN_FIELD_TEST)     # the field is uncalibrated
    if checked.mag.direction_only:
        raise DataError("the magnetometer gives unit vectors (the field's direction only): "
                        "there is no magnitude to calibrate", source=checked.mag.source)
    mag = checked.mag.between(cfg.start, cfg.end)
    F, where = None, "--intensity"
    if intensity is not None:
        F = intensity * 1e-6
    else:
        pos = None
        if cfg.init.has_position:
            pos = (cfg.init.L_b, cfg.init.lambda_b, cfg.init.h_b)
        elif checked.gnss is not None and len(checked.gnss):
            g = checked.gnss
            pos = (float(g.L_a[0]), float(g.lambda_a[0]), float(g.h_a[0]))
        if pos is not None:
            year = cfg["time.date"] if cfg["time.date"] is not None else FIELD_CHECK_YEAR
            wmm = geomagnetic.geomagnetic_field(*pos, year)
            F, where = float(wmm.intensity), f"{wmm.model} at the log's position"
    try:
        cal = calibrate(mag.m_b, intensity=F)
    except ValueError as exc:
        raise DataError(str(exc), source=mag.source) from None
    record = {
        "samples": cal.samples, "intensity_uT": cal.intensity * 1e6,
        "intensity_from": where if F is not None else "none (scale: det(I + S) = 1)",
        "hard_iron_uT": [float(v) * 1e6 for v in cal.hard_iron],
        "soft_iron": [[float(v) for v in row] for row in cal.soft_iron],
        "residual_percent": 100.0 * cal.residual,
        "coverage_eigenvalues": [float(v) for v in cal.coverage],
    }
    text = ("# magnetometer calibration from `insproc magcal` of " + str(mag.source) + "\n"
            f"# {cal.samples} samples, field {record['intensity_uT']:.3f} uT ({record['intensity_from']}),"
            f" residual {record['residual_percent']:.2f} %, coverage "
            + ", ".join(f"{v:.3f}" for v in cal.coverage) + "\n"
            + yaml.safe_dump({"mag": {"hard_iron": [round(v, 6) for v in record["hard_iron_uT"]],
                                      "soft_iron": [[round(v, 8) for v in row] for row in record["soft_iron"]]}},
                             sort_keys=False, default_flow_style=None))
    with out:
        with open(out.stage(target.name), "w", encoding="utf-8") as fh:
            fh.write(text)
    if as_json:
        click.echo(json.dumps(record))
    else:
        click.echo(f"hard iron {np.round(record['hard_iron_uT'], 3).tolist()} uT; soft iron "
                   f"{np.round(cal.soft_iron, 4).tolist()}; residual {record['residual_percent']:.2f} %")
    finish_with_findings(ctx, checked.findings)
