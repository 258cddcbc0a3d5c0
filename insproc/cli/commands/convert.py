"""``insproc convert``: canonical CSV <-> MCAP, ROS MCAP / bag -> CSV, trajectory exports."""

from __future__ import annotations

import json
from pathlib import Path

import click


@click.command("convert")
@click.argument("inputs", nargs=-1, required=True, type=click.Path())
@click.argument("output", type=click.Path())
@click.option("--config", "config_path", default=None, type=click.Path(dir_okay=False),
              help="Run config giving the topics (imu.topic, ...), mcap.time and the sensor "
                   "axes (imu.format.axes) for reading a ROS log (MCAP or bag).")
@click.option("--origin", default=None, metavar="LAT,LON,H",
              help="Origin of the local ENU frame of TUM, KITTI and MCAP poses [deg, deg, m] "
                   "(default: the first epoch); give the same one to a solution and its "
                   "reference.")
@click.option("--overwrite", is_flag=True, help="Replace existing outputs.")
@click.option("--json", "as_json", is_flag=True, help="Print what was written as JSON on stdout.")
def convert_command(inputs: tuple[str, ...], output: str, config_path: str | None,
                    origin: str | None, overwrite: bool, as_json: bool) -> None:
    """Convert logs and results between formats, chosen by the file names.

    \b
    CSV... -> OUT.mcap       canonical CSVs (IMU, GNSS, magnetometer, trajectory) to MCAP
                             (json; Foxglove LocationFix, PoseInFrame, FrameTransform)
    IN.mcap -> OUT.csv|DIR   the tables of an insproc MCAP back to CSV (bit for bit); a ROS 2
                             log's IMU, GNSS, magnetometer and odometry (imu.csv, ...)
    IN.bag|IN.db3|BAGDIR -> DIR   the same from a ROS 1 bag or a ROS 2 bag (a magnetometer
                             of unit vectors as mag_direction.csv: time, dir_x/y/z)
    TRAJ.csv -> OUT.tum|.kitti|.geojson|.kml|.gpx   trajectory exports
    """
    from insproc.errors import ConfigError, DataError
    from insproc.io.exports import EXPORT_FORMATS
    from insproc.io.mcap_input import is_mcap

    out = Path(output)
    suffix = out.suffix.lower()
    origin_rad = _origin(origin) if origin is not None else None
    written: list[str] = []
    if suffix == ".mcap":
        _refuse_existing(out, overwrite)
        _csv_to_mcap(inputs, out, origin_rad)
        written.append(str(out))
    elif suffix in EXPORT_FORMATS or suffix == ".geojson":
        if len(inputs) != 1:
            raise ConfigError(f"an export takes one trajectory, not {len(inputs)} inputs",
                              source="INPUTS")
        _refuse_existing(out, overwrite)
        from insproc.io.exports import write_export

        write_export(_trajectory(inputs[0]), out, origin=origin_rad)
        written.append(str(out))
    elif len(inputs) == 1 and is_mcap(inputs[0]):
        written += _mcap_to_csv(inputs[0], out, config_path, overwrite)
    else:
        raise DataError(f"cannot convert to {output!r}", source=output,
                        hint="the output is an .mcap, a .csv or folder (from an MCAP or a ROS "
                             "bag), or a .tum, .kitti, .geojson, .kml or .gpx export of a "
                             "trajectory")
    if as_json:
        click.echo(json.dumps({"written": written}))


def _origin(text: str):
    from insproc.errors import ConfigError
    from insproc.units import parse_vector

    lat, lon, h = (float(x) for x in parse_vector(text, expect="1", default_unit="1",
                                                   key="--origin", length=3))
    if not -90.0 <= lat <= 90.0:
        raise ConfigError(f"latitude {lat:g} deg is outside [-90, 90]", source="--origin")
    import math

    return (math.radians(lat), math.radians(lon), h)


def _refuse_existing(path: Path, overwrite: bool) -> None:
    from insproc.errors import DataError

    if path.exists() and not overwrite:
        raise DataError("output exists", source=str(path), hint="pass --overwrite to replace it")


def _csv_to_mcap(inputs, out: Path, origin) -> None:
    from insproc.errors import DataError
    from insproc.io.mcap_output import read_canonical_csv, write_tables

    tables, seen = [], {}
    for path in inputs:
        kind, cols = read_canonical_csv(path)
        if kind in seen:
            raise DataError(f"two {kind} tables ({seen[kind]} and {path})", source=path)
        seen[kind] = path
        tables.append((kind, cols))
    write_tables(out, tables, origin=origin)


def _trajectory(path: str):
    from insproc.io.csv import read_trajectory
    from insproc.io.mcap_stream import is_mcap

    if is_mcap(path):
        from insproc.errors import DataError
        from insproc.io.mcap_output import read_tables
        from insproc.io.mcap_output import trajectory_from_columns

        tables = [c for k, c in read_tables(path) if k == "trajectory"]
        if not tables:
            raise DataError("no insproc trajectory in this MCAP", source=path)
        return trajectory_from_columns(tables[0], path)
    return read_trajectory(path)


def _mcap_to_csv(path: str, out: Path, config_path: str | None, overwrite: bool) -> list[str]:
    from insproc.errors import DataError
    from insproc.io.csv import write_gnss, write_imu, write_mag, write_odometry, write_table
    from insproc.io.mcap_input import is_mcap_file
    from insproc.io.mcap_output import read_tables

    tables = read_tables(path) if is_mcap_file(path) else []
    targets: list[tuple[Path, object]] = []
    if tables:
        if out.suffix.lower() == ".csv":
            if len(tables) != 1:
                raise DataError(f"the MCAP holds {len(tables)} tables "
                                f"({', '.join(k for k, _ in tables)})", source=path,
                                hint="give a folder as the output")
            targets.append((out, lambda p, c=tables[0][1]: write_table(p, c)))
        else:
            for kind, cols in tables:
                targets.append((out / f"{kind}.csv", lambda p, c=cols: write_table(p, c)))
    else:
        if out.suffix.lower() == ".csv":
            raise DataError("a ROS log holds several inputs", source=path,
                            hint="give a folder as the output")
        from insproc.io.mcap_input import McapOptions, mcap_options, read_log

        opts = McapOptions()
        if config_path is not None:
            from insproc.cli.common import load_run_config

            opts = mcap_options(load_run_config(config_path, {}, {}), True, True, True)
        log = read_log(path, opts)
        if log.imu is not None:
            targets.append((out / "imu.csv", lambda p: write_imu(log.imu, p)))
        if log.gnss is not None:
            targets.append((out / "gnss.csv", lambda p: write_gnss(log.gnss, p)))
        if log.mag is not None and log.mag.direction_only:     # unit vectors: no uT to write
            m = log.mag
            cols = {"time": m.time, **{f"dir_{a}": m.m_b[:, i] for i, a in enumerate("xyz")}}
            targets.append((out / "mag_direction.csv", lambda p, c=cols: write_table(p, c)))
        elif log.mag is not None:
            targets.append((out / "mag.csv", lambda p: write_mag(log.mag, p)))
        if log.odometry is not None:     # read back by `insproc run --odometry`
            targets.append((out / "odometry.csv", lambda p: write_odometry(log.odometry, p)))
        if not targets:
            raise DataError("no IMU, GNSS, magnetometer or odometry messages in the log",
                            source=path)
    if out.suffix.lower() != ".csv":
        from insproc.io.outputs import OutputDir

        with OutputDir(out, overwrite=overwrite) as od:
            od.check_free(*[t.name for t, _ in targets])
            od.refuse_inputs(path, config_path)
            for target, write in targets:
                write(od.stage(target.name))
    else:
        _refuse_existing(out, overwrite)
        for target, write in targets:
            write(target)
    return [str(t) for t, _ in targets]
