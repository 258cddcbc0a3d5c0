"""``insproc check``: the input checks alone, as a table or JSON; exit 0 clean, 1 findings."""

from __future__ import annotations

import json

import click

from insproc.cli.options import collect_overrides, input_options

#: exit status per verdict (2, unusable input, comes from the one-line error path)
EXIT_STATUS = {"clean": 0, "warnings": 1, "errors": 1}


@click.command("check")
@click.argument("config", required=False, type=click.Path())
@input_options
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON on stdout.")
@click.option("--all-events", is_flag=True,
              help="List every event (by default at most 50 per sensor, channel and type).")
@click.pass_context
def check_command(ctx: click.Context, config: str | None, as_json: bool, all_events: bool,
                  **params) -> None:
    """Check the input logs for faults without processing them.

    Reports values beyond the IMU's range or at its limit, stuck channels, null output,
    repeated records, NaN, time-stamp gaps, duplicates, time going backwards, rate changes,
    GNSS jumps and outliers, fix-quality drops, magnetometer field magnitudes beyond the
    World Magnetic Model's, and incomplete or malformed lines.  CONFIG and the options are
    those of `insproc run` (CONFIG may be the log itself: a CSV IMU log, MCAP, ROS bag).  What a run would
    leave out or bridge is also said on stderr as the run says it (one line per kind, with
    the file and line).  Exit status: 0 clean (at most notes), 1 warnings or errors found,
    2 unusable input.
    """
    from insproc.cli.common import finding_line, load_run_config
    from insproc.cli.logs import log_argument

    overrides, origin = collect_overrides(params)
    config = log_argument(config, overrides, origin)    # `insproc check log.bag`: the log
    cfg = load_run_config(config, overrides, origin)
    report = input_check_report(cfg)
    if report.verdict != "clean":
        for finding in run_findings_of(cfg):
            click.echo(finding_line(finding), err=True)
    status = EXIT_STATUS[report.verdict]
    record = report.to_dict(max_per_kind=None if all_events else report.thresholds.max_events_per_kind)
    record["exit_status"] = status
    if as_json:
        click.echo(json.dumps(record, allow_nan=False))
    else:
        click.echo(format_report(record))
    ctx.exit(status)


def input_check_report(cfg):
    """Read the configured logs as they are and run the input checks -> InputCheckReport.

    Parameters
    ----------
    cfg : RunConfig
        The run's configuration (inputs, column maps, IMU grade/errors, GNSS sigmas,
        magnetometer calibration, time window, date).

    Raises
    ------
    InsprocError
        No input log, or an input that cannot be read at all.
    """
    import numpy as np

    from insproc.errors import ConfigError
    from insproc.integrity.inputs import check_inputs
    from insproc.io.rawcsv import read_gnss_raw, read_imu_raw, read_mag_raw
    from insproc.pipeline.align import log_date

    if cfg.imu.file is None and cfg.gnss.file is None and cfg.mag.file is None:
        raise ConfigError("no input log given", source="imu.file",
                          hint="set imu.file, gnss.file or mag.file in the config, or pass "
                               "--imu/--gnss/--mag PATH")
    from insproc.io.mcap_input import is_mcap

    start, end = cfg.start, cfg.end
    if any(f is not None and is_mcap(f) for f in (cfg.imu.file, cfg.gnss.file, cfg.mag.file)):
        return _message_log_report(cfg)
    imu = read_imu_raw(cfg.imu.file, cfg.imu.format) if cfg.imu.file is not None else None
    gnss = read_gnss_raw(cfg.gnss.file, cfg.gnss.format) if cfg.gnss.file is not None else None
    mag = read_mag_raw(cfg.mag.file, cfg.mag.format) if cfg.mag.file is not None else None
    extra = []
    for log in (imu, gnss, mag):
        if log is not None:
            extra += list(log.events)
    if start is not None or end is not None:
        imu, gnss, mag = (None if x is None else x.between(start, end) for x in (imu, gnss, mag))
    position = None
    if cfg.init.has_position:
        position = (cfg.init.L_b, cfg.init.lambda_b, cfg.init.h_b)
    hard = soft = None
    if mag is not None:
        # calibration of the config is in the body frame: express it in the sensor axes
        C = mag.C_s_b
        if cfg["mag.hard_iron"] is not None:
            hard = C.T @ np.asarray(cfg["mag.hard_iron"], dtype=float)          # [T]
        if cfg["mag.soft_iron"] is not None:
            soft = C.T @ np.asarray(cfg["mag.soft_iron"], dtype=float) @ C
    return check_inputs(
        imu, gnss, mag, imu_spec=_imu_spec(cfg), position=position,
        decimal_year=log_date(cfg, None if imu is None else imu.time)[0],
        mag_hard_iron_b=hard, mag_soft_iron=soft,
        gnss_sigma_scale=cfg["gnss.sigma_scale"], gnss_default_sigma_r_n=cfg["gnss.sigma"],
        gnss_default_sigma_v_n=cfg["gnss.velocity_sigma"], extra_events=extra)


def run_findings_of(cfg) -> list:
    """What `insproc run` would say of the config's logs before it processes them: the
    findings of :func:`insproc.cli.logs.checked_logs` (records left out, gaps bridged), with
    the file and line; none when a log cannot be read as the run reads it (the report says
    why)."""
    from insproc.cli.logs import checked_logs, read_logs
    from insproc.errors import InsprocError

    try:
        return checked_logs(read_logs(cfg)).findings
    except InsprocError:
        return []


def _message_log_report(cfg):
    """The input checks of a config that reads an MCAP file or ROS bag: the logs read as the
    run reads them (messages decoded, the IMU in its log's axes and rotated back for the
    checks), the messages the readers dropped as ``dropped_message`` events."""
    from insproc.io.csv import read_gnss, read_imu, read_mag
    from insproc.io.mcap_input import mcap_readers, message_drop_events
    from insproc.pipeline.run import input_checks

    cfg, r_imu, r_gnss, r_mag, _ = mcap_readers(cfg, read_imu, read_gnss, read_mag)
    logs = [None if section.file is None else reader(section.file, section.format)
            for section, reader in ((cfg.imu, r_imu), (cfg.gnss, r_gnss), (cfg.mag, r_mag))]
    if cfg.start is not None or cfg.end is not None:
        logs = [None if x is None else x.between(cfg.start, cfg.end) for x in logs]
    return input_checks(cfg, *logs, tuple(message_drop_events(cfg)))


def _imu_spec(cfg):
    """The IMU spec of imu.grade / imu.errors (ranges, quantization), or None."""
    from insproc.sensors.grades import spec_from_dict

    errors = dict(cfg["imu.errors"] or {})
    if cfg.imu_grade is not None and "grade" not in errors:
        errors["grade"] = cfg.imu_grade
    if not errors:
        return None
    return spec_from_dict(errors, key="imu.errors")


def _time(value) -> str:
    return "-" if value is None else f"{value:.3f}"


def format_report(record: dict) -> str:
    """The text table of a report dict (:meth:`InputCheckReport.to_dict`)."""
    lines = []
    for name, s in record["sensors"].items():
        rate = f", {s['rate_hz']:.4g} Hz" if s.get("rate_hz") else ""
        frame = f", {s['frame']}" if s.get("frame") else ""
        used = "" if s["used_samples"] == s["samples"] else f" ({s['used_samples']} in time order)"
        lines.append(f"{name}: {s.get('source')}: {s['samples']} samples{used}, "
                     f"{_time(s['start'])} .. {_time(s['end'])} s{rate}{frame}")
        if s.get("model"):
            lines.append(f"  magnetic model: {s['model']}")
    events = record["events"]
    if events:
        head = ("severity", "sensor", "channel", "type", "t_start", "t_end", "samples", "action",
                "detail")
        rows = [(e["severity"], e["sensor"], e["channel"], e["type"], _time(e["t_start"]),
                 _time(e["t_end"]), str(e["samples"]), e["action"], e["detail"]) for e in events]
        width = [max(len(r[i]) for r in rows + [head]) for i in range(len(head) - 1)]
        fmt = "  ".join(f"{{:<{w}}}" for w in width) + "  {}"
        lines.append("")
        lines.append(fmt.format(*head))
        lines.extend(fmt.format(*r) for r in rows)
    counts = ", ".join(f"{k} {v}" for k, v in record["counts_by_type"].items()) or "none"
    sev = record["counts_by_severity"]
    lines.append("")
    lines.append(f"events: {counts} ({sev['error']} errors, {sev['warning']} warnings, "
                 f"{sev['info']} notes)")
    lines.append(f"verdict: {record['verdict']} (exit status {record['exit_status']})")
    return "\n".join(lines)
