"""``insproc smooth``: RTS-smooth a forward run stored by ``insproc run --keep-store``."""

from __future__ import annotations

import json
from pathlib import Path

import click


@click.command("smooth")
@click.argument("run_dir", type=click.Path(file_okay=False))
@click.option("-o", "--output-dir", "output_dir", default=None, type=click.Path(file_okay=False),
              help="Folder for smoothed.csv, smoothed_states.csv and smooth.json [default: RUN_DIR].")
@click.option("--overwrite", is_flag=True, help="Replace existing outputs.")
@click.option("--quiet", is_flag=True, help="No summary on stderr.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON on stdout.")
@click.pass_context
def smooth_command(ctx: click.Context, run_dir: str, output_dir: str | None, overwrite: bool,
                   quiet: bool, as_json: bool) -> None:
    """Smooth a stored forward run: RUN_DIR/store (from `insproc run --keep-store`) and the
    IMU log it names (checked against its SHA-256) give the smoothed trajectory.

    The stored run's findings (those `insproc run` printed) hold for the smoothed solution too
    and are said again, one stderr line each (also with --quiet), with the guard's test of
    the smoothed solution against the forward one (forward and smoothed positions many
    forward sigmas apart over much of the run); smooth.json carries the verdict.

    \b
    Exit status:
      0  finished, no finding of severity error
      1  finished, everything written, with findings of severity error: one stderr line each
      2  unusable store, log or output folder: one line naming the file and the problem
    """
    from insproc.cli.common import finish_with_findings, sha256_of
    from insproc.cli.commands.run import Located, _states_table, verdict_line
    from insproc.integrity.guard import verdict_of
    from insproc.errors import DataError
    from insproc.io.columnmap import ColumnMap
    from insproc.io.csv import read_imu, write_table, write_trajectory
    from insproc.io.outputs import OutputDir
    from insproc.io.store import open_store
    from insproc.pipeline.run import smooth_findings, smooth_stored

    store = open_store(Path(run_dir) / "store")
    imu_meta = store.meta.get("imu")
    if not isinstance(imu_meta, dict) or not isinstance(imu_meta.get("file"), str):
        raise DataError("the store does not name its IMU log", source=str(Path(run_dir) / "store" / "store.json"))
    imu_path = Path(imu_meta["file"])
    if not imu_path.is_file():
        raise DataError("IMU log of the stored run not found", source=str(imu_path))
    if sha256_of(imu_path) != imu_meta.get("sha256"):
        raise DataError("the IMU log has changed since the run (SHA-256 differs)", source=str(imu_path))
    fmt = imu_meta.get("format")
    imu = read_imu(imu_path, ColumnMap.from_dict(fmt, key="imu.format") if fmt else None)

    out = OutputDir(output_dir if output_dir is not None else run_dir, overwrite=overwrite)
    out.check_free("smoothed.csv", "smoothed_states.csv", "smooth.json")
    out.refuse_inputs(imu_path)     # the store is read, never replaced
    epochs, traj, stats = smooth_stored(store, imu)
    guard = store.meta.get("guard")
    try:
        findings = [Located.from_dict(d) for d in (guard or {}).get("findings") or ()]
    except (KeyError, TypeError, ValueError, AttributeError):
        raise DataError("invalid guard record in the store description",
                        source=str(Path(run_dir) / "store" / "store.json")) from None
    try:
        found = smooth_findings(guard, epochs)
    except DataError as exc:
        raise DataError(exc.message, source=str(Path(run_dir) / "store" / "store.json")) from None
    findings += [Located(f.sensor, f.type, f.severity, f.detail, t_start=f.t_start, t_end=f.t_end)
                 for f in found]
    status_inputs = store.meta.get("status")
    status = columns = None
    if isinstance(status_inputs, dict):     # the run's status column (pipeline.run.status_from)
        from insproc.pipeline.run import status_from

        try:
            status_from(status_inputs, traj.time[:1])
        except (TypeError, ValueError, KeyError, AttributeError):
            from insproc.errors import DataError

            raise DataError("invalid status record in the store description",
                            source=str(Path(run_dir) / "store" / "store.json")) from None

        def status(t):
            return status_from(status_inputs, t)
    protection_inputs = store.meta.get("protection")
    if isinstance(protection_inputs, dict) and "P_r_n" in epochs:
        # the run's hpl, vpl columns, from the smoothed covariance (pipeline.run.protection_columns)
        from insproc.pipeline.run import protection_columns

        try:
            columns = protection_columns(protection_inputs, epochs, smoothed=True)
            columns(traj.time[:1])
        except (TypeError, ValueError, KeyError, IndexError, AttributeError):
            raise DataError("invalid protection-level record in the store description",
                            source=str(Path(run_dir) / "store" / "store.json")) from None
    if status is not None or columns is not None:
        from insproc.cli.commands.run import WithStatus

        traj = WithStatus(traj, status, columns)
    with out:
        write_trajectory(traj, out.stage("smoothed.csv"))
        write_table(out.stage("smoothed_states.csv"), _states_table(epochs))
        with open(out.stage("smooth.json"), "w", encoding="utf-8") as fh:
            json.dump({"run_dir": str(Path(run_dir).resolve()), "imu": imu_meta, "smoother": stats,
                       "verdict": verdict_of(findings),
                       "findings": [f.to_dict() for f in findings]}, fh, indent=2)
            fh.write("\n")
    summary = {"output_dir": str(out.root), "trajectory": str(out.root / "smoothed.csv"),
               "epochs": len(traj), "filter_epochs": stats["epochs"],
               "verdict": verdict_of(findings), "findings": [f.to_dict() for f in findings]}
    if as_json:
        click.echo(json.dumps(summary))
    elif not quiet:
        click.echo(f"wrote {summary['trajectory']} ({summary['epochs']} epochs, "
                   f"{summary['filter_epochs']} filter epochs smoothed)")
        click.echo("  " + verdict_line(findings))
    finish_with_findings(ctx, findings)
