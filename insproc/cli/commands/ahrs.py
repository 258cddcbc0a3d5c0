"""``insproc ahrs``: attitude and heading of an IMU + magnetometer log (no GNSS)."""

from __future__ import annotations

import json

import click

from insproc.cli.options import collect_overrides, input_options

OUTPUTS = ("attitude.csv", "ahrs.json")


def _load_config(config_path: str | None, calibration: str | None, overrides: dict,
                 origin: dict[str, str]):
    """The run config and the ``ahrs:`` options of a config file (+ a magcal calibration +
    command-line overrides); errors re-addressed to the file and line or the option."""
    from insproc.cli.common import read_config_file, readdress, resolve_run_config
    from insproc.errors import ConfigError
    from insproc.io.configfile import load_config_file
    from insproc.pipeline.ahrs import resolve_ahrs_options
    from insproc.pipeline.config import resolve_config

    data, lines, base_dir = read_config_file(config_path)
    ahrs_section = data.pop("ahrs", None)
    if calibration is not None:
        cal, cal_lines = load_config_file(calibration)
        mag_cal = cal.get("mag")
        extra = sorted(k for k in cal if k != "mag")
        if not isinstance(mag_cal, dict):
            extra.append("no mag section")
        else:
            extra += sorted(f"mag.{k}" for k in mag_cal if k not in ("hard_iron", "soft_iron"))
        if extra:
            raise ConfigError("a calibration file holds mag.hard_iron and mag.soft_iron only "
                              f"(found {', '.join(extra)})", source=calibration,
                              hint="write it with `insproc magcal`")
        try:
            resolve_config({"mag": dict(mag_cal)})
        except ConfigError as exc:
            raise readdress(exc, str(calibration), cal_lines) from None
        data["mag"] = {**(data.get("mag") or {}), **mag_cal}
    try:
        options = resolve_ahrs_options(ahrs_section)
    except ConfigError as exc:
        if config_path is None:
            raise
        raise readdress(exc, str(config_path), lines) from None
    cfg = resolve_run_config(data, lines, base_dir, config_path, overrides, origin)
    if ahrs_section is not None:
        cfg.raw["ahrs"] = ahrs_section
    return cfg, options


@click.command("ahrs")
@click.argument("config", required=False, type=click.Path())
@click.option("-o", "--output-dir", "output_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for attitude.csv, ahrs.json and the report.")
@input_options
@click.option("--method", type=click.Choice(["kf", "complementary"]), default=None,
              help="AHRS filter (overrides ahrs.method; default kf).")
@click.option("--calibration", type=click.Path(dir_okay=False), default=None,
              help="Magnetometer calibration from `insproc magcal` (mag.hard_iron, mag.soft_iron), "
                   "applied over the config's.")
@click.option("--truth", "truth_path", type=click.Path(dir_okay=False), default=None,
              help="Reference trajectory (canonical trajectory CSV) for the attitude errors.")
@click.option("--plots/--no-plots", default=True, show_default=True,
              help="Figures of the report (OUTPUT_DIR/figures, embedded in report.html).")
@click.option("--overwrite", is_flag=True, help="Replace existing outputs.")
@click.option("--quiet", is_flag=True, help="No summary on stdout.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON on stdout.")
@click.pass_context
def ahrs_command(ctx: click.Context, config: str | None, output_dir: str, method: str | None,
                 calibration: str | None, truth_path: str | None, plots: bool, overwrite: bool,
                 quiet: bool, as_json: bool, **params) -> None:
    """Attitude and heading from the IMU and the magnetometer: levelling, magnetic heading,
    gyros in between (Groves 2015 sec. V.C-D); attitude.csv goes to OUTPUT_DIR.

    CONFIG is a YAML run config (imu/mag sections, column maps, calibration, and an optional
    ahrs: section; see insproc.pipeline.ahrs), or the log itself (a CSV IMU log, MCAP, ROS 1
    bag, ROS 2 bag folder or .db3); every input can also be given on the command line.  The logs are read
    and checked as `insproc run` reads them: records with NaN, repeated or backward times and
    unreadable lines are left out and said on stderr (one line per kind with the file and
    line), exit status 1.  An estimated bias far beyond the IMU's grade, and a complementary
    filter's heading that a gyro bias not measured at rest may have spoilt beyond
    ahrs.heading_limit (5 deg at 3 sigma), are findings too: one line on stderr, the verdict
    in ahrs.json, exit status 1 (everything is written).
    """
    from insproc.cli.common import finish_with_findings, require_imu, run_record, sha256_of
    from insproc.cli.logs import OWN_FIELD_TEST, checked_logs, log_argument, read_logs
    from insproc.integrity.guard import verdict_of
    from insproc.io.csv import read_trajectory, write_table
    from insproc.io.outputs import OutputDir, config_inputs
    from insproc.io.report_files import REPORT_OUTPUTS, write_report
    from insproc.pipeline.ahrs import attitude_report, attitude_table, run_ahrs_log, with_method

    overrides, origin = collect_overrides(params)
    config = log_argument(config, overrides, origin)    # `insproc ahrs log.bag`: the log
    cfg, options = _load_config(config, calibration, overrides, origin)
    options = with_method(options, method)
    require_imu(cfg)
    out = OutputDir(output_dir, overwrite=overwrite)
    out.check_free(*OUTPUTS, *REPORT_OUTPUTS)
    out.refuse_inputs(config, calibration, truth_path, *config_inputs(cfg))
    logs = read_logs(cfg, gnss=False)
    cfg = logs.cfg
    checked = checked_logs(logs, ignore=OWN_FIELD_TEST)     # its own field gate
    truth = read_trajectory(truth_path) if truth_path is not None else None
    run = run_ahrs_log(cfg, options, checked.imu, checked.mag)
    findings = checked.findings + list(run.findings)
    report = attitude_report(run, truth, figures=plots)
    inputs = {}
    for name, section, data in (("imu", cfg.imu, logs.imu), ("mag", cfg.mag, logs.mag)):
        if section.file is not None:
            inputs[name] = {"file": str(section.file), "sha256": sha256_of(section.file),
                            "samples": len(data)}
    if truth_path is not None:
        inputs["truth"] = {"file": truth_path, "sha256": sha256_of(truth_path), "samples": len(truth)}
    stats = {"errors": (report.sections.get("errors") or {}).get("stats")}
    with out:
        write_table(out.stage("attitude.csv"), attitude_table(run.result))
        write_report(out, report)
        with open(out.stage("ahrs.json"), "w", encoding="utf-8") as fh:
            fh.write(run_record(config, cfg, inputs, {**run.info, "ahrs_options": options}, stats,
                                findings=[f.to_dict() for f in findings]))
    res = run.result
    summary = {"output_dir": str(out.root), "attitude": str(out.root / "attitude.csv"),
               "epochs": int(res.time.size), "start": float(res.time[0]),
               "end": float(res.time[-1]), "method": options["method"],
               "errors": stats["errors"], "verdict": verdict_of(findings)}
    if as_json:
        click.echo(json.dumps(summary, allow_nan=False))
    elif not quiet:
        click.echo(f"wrote {summary['attitude']} ({summary['epochs']} epochs, "
                   f"{summary['start']:.3f} .. {summary['end']:.3f} s): {options['method']}")
        for line in report.summary_lines()[1:]:
            click.echo("  " + line)
    finish_with_findings(ctx, findings)
