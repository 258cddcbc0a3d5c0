"""``insproc inspect``: what an IMU log of unknown layout holds, and the column map to read it."""

from __future__ import annotations

import json

import click

#: Order of the findings in the report.
ORDER = ("roles", "time_unit", "sample_rate", "jitter", "time_base", "time_tag", "kind",
         "accel_units",
         "gyro_units", "mag_units", "down", "forward", "axes", "stationary", "gnss_time_offset",
         "gps_utc")


@click.command("inspect")
@click.argument("log", type=click.Path(allow_dash=True))
@click.option("--gnss", "gnss_file", type=click.Path(dir_okay=False), default=None,
              help="GNSS solutions of the same drive (canonical CSV, RTKLIB .pos or NMEA): "
                   "for the time offset, the forward axis and the gyro units.")
@click.option("--rate", "rate_hz", type=click.FloatRange(min=0.0, min_open=True), default=None,
              help="The IMU sample rate [Hz], when known.")
@click.option("--tag", "tag_file", type=click.Path(dir_okay=False, exists=True), default=None,
              help="RTKLIB time-tag file of the log (default: LOG.tag when it lies beside "
                   "it): the tick clock's map to GPS time.")
@click.option("--json", "as_json", is_flag=True, help="Print the findings as JSON on stdout.")
def inspect_command(log: str, gnss_file: str | None, rate_hz: float | None,
                    tag_file: str | None, as_json: bool) -> None:
    """Detect the layout of the IMU log LOG (CSV with or without header, MCAP or ROS bag).

    Reports, each with a confidence and its evidence: the column roles, the sample rate and
    its jitter, the time unit and base (tick clock, GPS seconds of week, Unix time; with
    --gnss the offset to GNSS time and the GPS-UTC leap seconds), rates or increments, the
    accelerometer and gyro units, the down and forward axes and the axis convention, and the
    rest periods.  Then prints the `imu:` config section (column map) that `insproc run`
    needs to read the log, and says what it could not decide.
    """
    from pathlib import Path

    from insproc.errors import DataError
    from insproc.io import sniff
    from insproc.sensors import inspect as ins

    gnss_motion = gnss_base = gnss_check = None
    gnss_data = None
    if gnss_file is not None:
        from insproc.io.csv import read_gnss

        gnss_data = read_gnss(gnss_file)
    mcap = sniff.is_message_log(log)
    kind = "csv"
    if mcap:
        from insproc.io.mcap_stream import is_mcap

        kind = "mcap" if Path(log).is_file() and is_mcap(log) else "rosbag"
    if not mcap and log != "-" and Path(log).is_dir():
        raise DataError(f"{log!r} is a directory, not a log", source=log,
                        hint="give a CSV log, an MCAP file or a ROS bag")
    table = None
    convention = None
    if mcap:
        imu, mcap_gnss, info = sniff.read_mcap_imu(log)
        if imu is None or len(imu) < 2:
            raise DataError("no IMU messages to inspect (sensor_msgs/Imu)" if imu is None else
                            f"{len(imu)} IMU message(s): too few to inspect", source=log,
                            hint="record the IMU topic (sensor_msgs/Imu) with the log"
                            if imu is None else "record a longer log")
        convention = sniff.message_convention(info)
        if gnss_data is None and mcap_gnss is not None:
            gnss_data = mcap_gnss
    if gnss_data is not None:
        gnss_motion = ins.gnss_motion(gnss_data.time, gnss_data.L_a, gnss_data.lambda_a,
                                      gnss_data.h_a, gnss_data.v_ea_n)
        if gnss_data.v_ea_n is not None:           # a cross-check: velocities may lag
            gnss_check = ins.gnss_motion(gnss_data.time, gnss_data.L_a, gnss_data.lambda_a,
                                         gnss_data.h_a, None)
        gnss_base = ins.time_base(float(gnss_data.time[0]), float(gnss_data.time[-1]), False,
                                  "s")
    try:
        if mcap:
            result = ins.inspect_imu(imu.time, imu.gyro, imu.accel, rate_hz=rate_hz,
                                     gnss=gnss_motion, gnss_time_base=gnss_base,
                                     gnss_check=gnss_check, convention=convention)
        else:
            table = sniff.read_table(log)
            roles, hints = sniff.name_roles(table.names)
            result = ins.inspect_table(table.values, name_roles=roles, names=table.names,
                                       hints=hints, rate_hz=rate_hz, gnss=gnss_motion,
                                       gnss_time_base=gnss_base, gnss_check=gnss_check)
            result = sniff.with_time_tag(log, table, result, tag_file)
    except DataError as exc:
        if exc.source is None:
            raise DataError(exc.message, source=log, hint=exc.hint) from None
        raise
    imu_path = log if log == "-" else str(Path(log).resolve())
    gnss_path = None if gnss_file is None else str(Path(gnss_file).resolve())
    fmt = sniff.imu_format(table, result)
    mag_fmt = sniff.mag_format(table, result)
    snippet = sniff.config_snippet(imu_path, fmt, result, gnss_path=gnss_path, mcap=mcap,
                                   mag_fmt=mag_fmt)
    ok, verified = (True, "standard input: not read twice") if log == "-" else \
        sniff.verify_format(log, fmt, mcap=mcap, mag_fmt=mag_fmt)
    record = {
        "source": log, "format": kind,
        "table": None if table is None else {
            "rows": int(table.values.shape[0]), "columns": int(table.values.shape[1]),
            "names": table.names, "header": table.header, "delimiter": table.delimiter,
            "comment": table.comment, "skip_rows": table.skip_rows,
            "skip_last_rows": table.skip_last_rows, "notes": table.notes},
        "gnss": gnss_file,
        **result.to_dict(),
        "config": {"imu": {"file": imu_path, "format": fmt},
                   **({"gnss": {"file": gnss_path}} if gnss_path else {}),
                   **({"mag": {"file": imu_path, "format": mag_fmt}} if mag_fmt else {})},
        "snippet": snippet,
        "verified": {"ok": ok, "detail": verified},
    }
    if as_json:
        click.echo(json.dumps(record, allow_nan=False))
        return
    click.echo(format_report(record))


def format_report(record: dict) -> str:
    """The text report of an inspection record (the ``--json`` dict)."""
    lines = []
    t = record.get("table")
    if t:
        layout = (f"{t['rows']} rows, {t['columns']} columns, delimiter "
                  f"{t['delimiter']!r}, {'a header row' if t['header'] else 'no header'}")
        if t["comment"]:
            layout += f", comments {t['comment']!r}"
        lines.append(f"{record['source']}: {layout}")
        for note in t["notes"]:
            lines.append(f"  note: {note}")
    else:
        name = "MCAP" if record["format"] == "mcap" else "ROS bag"
        lines.append(f"{record['source']}: {name}, IMU messages in their own frame")
    findings = record["findings"]
    for name in ORDER:
        if name not in findings:
            continue
        f = findings[name]
        value = f["value"]
        if name == "sample_rate" and value is not None:
            value = f"{value:.6g} Hz"
        elif name == "jitter" and value is not None:
            value = f"{value * 1e3:.3g} ms"
        elif name == "stationary":
            value = f"{len(value)} periods"
        elif isinstance(value, dict) and name == "time_unit":
            value = value["unit"] + (f" x {value['scale']:.9g}" if value["scale"] != 1 else "")
        elif isinstance(value, dict) and name == "time_tag":
            value = (f"{value['file']}: t_gps = {value['offset']:.6f} s + "
                     f"{value['scale']:.9g} t_file (GPS week {value['week']})")
        elif isinstance(value, dict) and name == "gnss_time_offset":
            value = (f"t_gnss = {value['offset']:.4f} s + {value['scale']:.9g} t_imu")
        state = "" if f["decided"] else "   UNDECIDED"
        lines.append(f"{name}: {value} (confidence {f['confidence']:.2f}){state}")
        lines.append(f"    {f['evidence']}")
    undecided = record["undecided"]
    lines.append("")
    if undecided:
        lines.append("could not decide: " + ", ".join(undecided)
                     + " (the snippet holds the best guess, marked UNDECIDED)")
    else:
        lines.append("every finding is decided")
    lines.append(("verified: " if record["verified"]["ok"] else "NOT verified: ")
                 + record["verified"]["detail"])
    lines.append("")
    lines.append("config for `insproc run` (add init, platform, grade as needed):")
    lines.append(record["snippet"].rstrip("\n"))
    return "\n".join(lines)
