"""``insproc check``: the run's physical and input checks alone, on the logs read as the run
reads them, as a table or JSON; exit 0 clean, 1 findings, 2 what the run refuses."""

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
    World Magnetic Model's, incomplete or malformed lines, and an IMU slower than its
    platform needs.  CONFIG and the options are those of `insproc run` (CONFIG may be the
    log itself: a CSV IMU log, MCAP, ROS bag); the logs are read as the run reads them
    (RTKLIB .pos, NMEA, MCAP, bags, CSV with a column map).  What a run would leave out or
    bridge is also said on stderr as the run says it (one line per kind, with the file and
    line).  What the run refuses is refused here in the same line: the config's checks
    (`insproc config validate`), unreadable logs, and physically impossible ones (an
    accelerometer that is not gravity in m/s^2, a gyro in deg/s, time not in seconds, fewer
    than two IMU samples, bad GNSS sigmas, GNSS off the IMU's span).  Exit status: 0 clean
    (at most notes), 1 warnings or errors found, 2 unusable input.
    """
    from insproc.cli.common import finding_line, load_run_config, readdress_key
    from insproc.cli.logs import log_argument
    from insproc.errors import ConfigError
    from insproc.cli.common import validate_before_data

    overrides, origin = collect_overrides(params)
    config = log_argument(config, overrides, origin)    # `insproc check log.bag`: the log
    cfg = load_run_config(config, overrides, origin)
    try:
        validate_before_data(cfg)              # what run refuses before it reads the logs
    except ConfigError as exc:
        raise readdress_key(exc, config, origin) from None
    report, findings = check_logs(cfg)
    if report.verdict != "clean":
        for finding in findings:
            click.echo(finding_line(finding), err=True)
    status = EXIT_STATUS[report.verdict]
    record = report.to_dict(max_per_kind=None if all_events else report.thresholds.max_events_per_kind)
    record["exit_status"] = status
    if as_json:
        click.echo(json.dumps(record, allow_nan=False))
    else:
        click.echo(format_report(record))
    ctx.exit(status)


def check_logs(cfg):
    """The configured logs read and checked as ``insproc run`` reads and checks them ->
    ``(InputCheckReport, findings)``.

    The logs go through the run's readers and repair (:func:`insproc.cli.logs.read_logs`:
    CSV with or without a column map, RTKLIB ``.pos``, NMEA, MCAP, ROS bags), the physical
    checks of the run (:func:`insproc.integrity.physical.check_physical`: what the run
    refuses raises here too, what it flags is an event of the report) and the run's input
    checks (:func:`insproc.cli.logs.checked_logs`); ``findings`` are what the run would say
    of them on stderr, with the file and line.

    Parameters
    ----------
    cfg : RunConfig
        The run's configuration (inputs, column maps, IMU grade/errors, GNSS sigmas,
        magnetometer calibration, time window, date, platform).

    Raises
    ------
    InsprocError
        No input log, or an input the run refuses (unreadable, or physically implausible).
    """
    from insproc.cli.logs import checked_logs, read_logs
    from insproc.errors import ConfigError
    from insproc.pipeline.run import input_checks

    if cfg.imu.file is None and cfg.gnss.file is None and cfg.mag.file is None:
        raise ConfigError("no input log given", source="imu.file",
                          hint="set imu.file, gnss.file or mag.file in the config, or pass "
                               "--imu/--gnss/--mag PATH")
    logs = read_logs(cfg)                   # the physical checks included
    logs.events += _reader_notes(logs)
    checked = checked_logs(logs)
    report = checked.checks
    if report is None:              # integrity.input_checks: false: the checks report alone
        imu = logs.imu
        if imu is not None and (cfg.start is not None or cfg.end is not None):
            imu = imu.between(cfg.start, cfg.end)
        report = input_checks(logs.cfg, imu, logs.gnss, logs.mag, tuple(logs.events))
    return report, checked.findings


def _reader_notes(logs) -> list:
    """The notes (severity info: lines skipped by the column map, ...) of the CSV logs the
    run's reader read as they are: they change no verdict, the run does not say them, but
    the check's report lists them (a repaired log's events are in ``logs.events`` already)."""
    from insproc.errors import InsprocError
    from insproc.io.mcap_input import is_mcap
    from insproc.io.rawcsv import read_gnss_raw, read_imu_raw, read_mag_raw

    repaired = {e.sensor for e in logs.events if e.type == "repaired"}
    notes = []
    for name, reader in (("imu", read_imu_raw), ("gnss", read_gnss_raw), ("mag", read_mag_raw)):
        section = getattr(logs.cfg, name)
        if section.file is None or str(section.file) == "-" or is_mcap(section.file) or \
                name in repaired or getattr(logs, name) is None:
            continue
        try:
            raw = reader(section.file, section.format)
        except InsprocError:                # not a CSV log (RTKLIB .pos, NMEA): no notes
            continue
        notes += [e for e in raw.events if e.severity == "info"]
    return notes


def _imu_spec(cfg):
    """The IMU spec of imu.grade / imu.errors (ranges, quantization), or None without one."""
    from insproc.errors import ConfigError
    from insproc.pipeline.run import imu_spec

    if cfg.imu_grade is None and not cfg["imu.errors"]:
        return None
    try:
        return imu_spec(cfg)
    except ConfigError as exc:
        if exc.source == "imu.grade":       # no noise model: none needed for the checks
            return None
        raise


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
