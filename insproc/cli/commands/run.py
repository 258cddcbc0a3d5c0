"""``insproc run``: process one log into a trajectory."""

from __future__ import annotations

import json
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import click

from insproc.cli.options import collect_overrides, input_options, progress_bar, progress_enabled


@click.command("run")
@click.argument("config", required=False, type=click.Path())
@click.option("-o", "--output-dir", "output_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for trajectory.csv and run.json.")
@input_options
@click.option("--mechanization", type=click.Choice(["ned", "eci"]), default=None,
              help="Strapdown equations (overrides nav.mechanization).")
@click.option("--gnss-outage", "gnss_outages", multiple=True, metavar="START,END",
              help="Remove GNSS inside this window [s] (repeatable; for evaluation).")
@click.option("--smooth/--no-smooth", default=None,
              help="RTS smoother after the forward filter (overrides smoother.method; default on): "
                   "trajectory.csv is the smoothed solution, forward.csv the forward one.")
@click.option("--autotune/--no-autotune", "autotune", default=None,
              help="Tune the GNSS/NHC/magnetometer sigma scales and the IMU noise scale by "
                   "maximising the forward filter's innovation likelihood, then run with them "
                   "(overrides filter.autotune; the chosen factors go to run.json and the report).")
@click.option("--keep-store", is_flag=True,
              help="Keep the forward filter's per-epoch history in OUTPUT_DIR/store "
                   "(for `insproc smooth OUTPUT_DIR` later).")
@click.option("--plots/--no-plots", default=True, show_default=True,
              help="Figures of the report (OUTPUT_DIR/figures, embedded in report.html).")
@click.option("--truth", "truth_path", type=click.Path(dir_okay=False), default=None,
              help="Reference trajectory (canonical trajectory CSV) for the report's error "
                   "statistics.")
@click.option("--overwrite", is_flag=True, help="Replace existing outputs.")
@click.option("--quiet", is_flag=True, help="No progress bar or summary on stderr.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON on stdout.")
@click.pass_context
def run_command(ctx: click.Context, config: str | None, output_dir: str, mechanization: str | None,
                gnss_outages: tuple[str, ...], smooth: bool | None, keep_store: bool, plots: bool,
                truth_path: str | None, overwrite: bool, quiet: bool, as_json: bool,
                **params) -> None:
    """Process a log: align, filter, smooth; the trajectory goes to OUTPUT_DIR/trajectory.csv.

    CONFIG is a YAML run config (see `insproc config show`); every input can also be given,
    or overridden, on the command line.
    """
    from insproc.cli.common import (json_text, load_run_config, readdress_key, require_imu,
                                    run_record, sha256_of)
    from insproc.errors import ConfigError
    from insproc.io.csv import (read_gnss, read_imu, read_mag, read_trajectory, write_table,
                                write_trajectory)
    from insproc.io.mcap_input import is_mcap, mcap_readers, message_drop_events
    from insproc.io.outputs import OutputDir
    from insproc.io.report_files import REPORT_OUTPUTS, write_report
    from insproc.io.store import DiskStore
    from insproc.pipeline.run import RunInputs, run

    overrides, origin = collect_overrides(params)
    if config is not None and is_mcap(config):     # `insproc run log.mcap`: the log is the input
        overrides.setdefault("imu.file", config)
        origin.setdefault("imu.file", "CONFIG")
        config = None
    if mechanization is not None:
        overrides["nav.mechanization"] = mechanization
        origin["nav.mechanization"] = "--mechanization"
    if gnss_outages:
        windows = []
        for text in gnss_outages:
            parts = [p.strip() for p in text.split(",")]
            if len(parts) != 2:
                raise ConfigError(f"{text!r} is not START,END", source="--gnss-outage")
            windows.append(parts)
        overrides["gnss.outages"] = windows
        origin["gnss.outages"] = "--gnss-outage"
    if smooth is not None:
        overrides["smoother.method"] = "rts" if smooth else "none"
        origin["smoother.method"] = "--smooth" if smooth else "--no-smooth"
    if params.get("autotune") is not None:
        overrides["filter.autotune"] = params["autotune"]
        origin["filter.autotune"] = "--autotune" if params["autotune"] else "--no-autotune"
    cfg = load_run_config(config, overrides, origin)
    require_imu(cfg)

    out = OutputDir(output_dir, overwrite=overwrite)
    out.check_free("trajectory.csv", "run.json", "states.csv", "innovations.csv",
                   "forward.csv", "store", "integrity.json", *REPORT_OUTPUTS)

    from insproc.io.csv import load_engine
    from insproc.nav import warmup

    load_engine()           # imported before the warm-up thread competes for the interpreter

    t0 = time.perf_counter()
    warmup.start()          # numba's one-time set-up runs while polars reads the inputs
    read_events: list = []
    cfg, read_imu, read_gnss, read_mag, odometry = mcap_readers(cfg, read_imu, read_gnss, read_mag)
    read_events += message_drop_events(cfg)
    imu = _read_or_repair(read_imu, "imu", cfg.imu, read_events)
    gnss = _read_or_repair(read_gnss, "gnss", cfg.gnss, read_events) if cfg.gnss.file is not None else None
    mag = read_mag(cfg.mag.file, cfg.mag.format) if cfg.mag.file is not None else None
    truth = read_trajectory(truth_path) if truth_path is not None else None
    t_read = time.perf_counter() - t0

    inputs = {}
    for name, section, data in (("imu", cfg.imu, imu), ("gnss", cfg.gnss, gnss), ("mag", cfg.mag, mag)):
        if section.file is not None:
            inputs[name] = {"file": str(section.file), "sha256": sha256_of(section.file),
                            "samples": len(data)}
    with out:
        store_dir = out.stage("store") if keep_store else out.scratch("store")
        store = DiskStore(store_dir, spill_bytes=0 if keep_store else 64 * 2**20)
        if "imu" in inputs:
            store.meta["imu"] = {**inputs["imu"], "file": str(Path(cfg.imu.file).resolve()),
                                 "format": (cfg.raw.get("imu") or {}).get("format")}
        try:
            with progress_bar(progress_enabled(ctx, quiet), "filter") as on_progress:
                wanted = keep_store or cfg["smoother.method"] == "rts"
                try:
                    result = run(cfg, RunInputs(imu=imu, gnss=gnss, mag=mag, odometry=odometry,
                                                events=tuple(read_events)),
                                 on_progress=on_progress, store=store if wanted else None)
                except ConfigError as exc:      # a key the run found wrong: where it was set
                    raise readdress_key(exc, config, origin) from None
            if keep_store:
                if result.integrity is not None:
                    store.meta["status"] = result.integrity["status_inputs"]
                    if result.integrity.get("protection") is not None:
                        store.meta["protection"] = result.integrity["protection"]["inputs"]
                if store.n_epochs == 0:
                    raise ConfigError("--keep-store needs the filter (there is no aiding)",
                                      source="--keep-store")
                store.save()
        finally:
            if not keep_store:
                store.discard()
        status = (result.integrity or {}).get("status")
        if result.integrity is not None:
            with open(out.stage("integrity.json"), "w", encoding="utf-8") as fh:
                fh.write(json_text(result.integrity["record"]))
        if not keep_store:
            out.remove_stale("store")
        protection = (result.integrity or {}).get("protection") or {}
        tables = {"trajectory.csv": _with_status(result.trajectory, status,
                                                 protection.get("trajectory"))}
        if result.forward is not None:
            tables["forward.csv"] = _with_status(result.forward, status, protection.get("forward"))
        else:
            out.remove_stale("forward.csv")
        if result.epochs is not None:
            tables["states.csv"] = _states_table(result.epochs)
            tables["innovations.csv"] = result.innovations
        else:
            out.remove_stale("states.csv", "innovations.csv")
        staged = {name: out.stage(name) for name in tables}
        # The CSV files are written on a second thread while the report's figures are drawn:
        # polars formats and writes without holding the interpreter lock.
        with ThreadPoolExecutor(max_workers=1) as pool:
            t2 = time.perf_counter()
            child = _ForkedCall(_report, result, gnss, truth, cfg, plots) if plots else None
            writing = pool.submit(_write_tables, tables, staged, write_trajectory, write_table)
            report = child.result() if child is not None else None
            if report is None:
                report = _report(result, gnss, truth, cfg, plots)
            write_report(out, report)
            out.remove_stale("track.png", "sigma.png")    # the figures are in figures/ now
            result.stats["timings"]["report_s"] = time.perf_counter() - t2
            result.stats["timings"]["write_tables_s"] = writing.result()
        result.stats["timings"]["read_s"] = t_read
        with open(out.stage("run.json"), "w", encoding="utf-8") as fh:
            fh.write(run_record(config, cfg, inputs, result.info, result.stats))

    traj = result.trajectory
    summary = {
        "output_dir": str(out.root),
        "trajectory": str(out.root / "trajectory.csv"),
        "epochs": len(traj),
        "start": float(traj.time[0]),
        "end": float(traj.time[-1]),
        "mode": result.info["mode"],
    }
    if as_json:
        click.echo(json.dumps(summary))
    elif not quiet:
        click.echo(f"wrote {summary['trajectory']} ({summary['epochs']} epochs, "
                   f"{summary['start']:.3f} .. {summary['end']:.3f} s): {summary['mode']}")
        for line in report.summary_lines():
            click.echo("  " + line)
        if result.info.get("autotune"):
            click.echo("  " + result.info["autotune"]["summary"])


def _states_table(epochs: dict) -> dict:
    """states.csv columns: time, biases and their 1-sigma (SI, body axes)."""
    cols = {"time": epochs["time"]}
    for name, key in (("accel_bias", "b_a"), ("gyro_bias", "b_g")):
        for i, a in enumerate("xyz"):
            cols[f"{name}_{a}"] = epochs[key][:, i]
            cols[f"sigma_{name}_{a}"] = epochs[f"sigma_{key}"][:, i]
    return cols


class _ForkedCall:
    """``fn(*args)`` in a forked child process, its result pickled back through a pipe.

    The report's figures are pure-Python matplotlib work that would otherwise share the
    interpreter lock with the thread writing the CSV files; a child process draws them on the
    other core.  ``result()`` is None when the child failed or fork is unavailable: the
    caller then calls ``fn`` itself (the same result, only slower)."""

    def __init__(self, fn, *args) -> None:
        import os

        self.pid = None
        if not hasattr(os, "fork"):
            return
        try:
            r, w = os.pipe()
            pid = os.fork()
        except OSError:
            return
        if pid == 0:                            # the child: compute, send, leave at once
            code = 1
            try:
                import pickle

                os.close(r)
                data = pickle.dumps(fn(*args), protocol=pickle.HIGHEST_PROTOCOL)
                with os.fdopen(w, "wb") as fh:
                    fh.write(data)
                code = 0
            finally:
                os._exit(code)
        os.close(w)
        self.pid, self.fd = pid, r

    def result(self):
        import os
        import pickle

        if self.pid is None:
            return None
        with os.fdopen(self.fd, "rb") as fh:
            data = fh.read()
        _, status = os.waitpid(self.pid, 0)
        if status != 0 or not data:
            return None
        try:
            return pickle.loads(data)
        except Exception:
            return None


def _write_tables(tables: dict, staged: dict, write_trajectory, write_table) -> float:
    """Write the run's CSV files to their staged paths; returns the seconds it took."""
    t0 = time.perf_counter()
    for name, table in tables.items():
        if name in ("trajectory.csv", "forward.csv"):
            write_trajectory(table, staged[name])
        else:
            write_table(staged[name], table)
    return time.perf_counter() - t0


def _read_or_repair(reader, name: str, section, events: list):
    """A log read by the strict reader; one it refuses for bad records (NaN, repeated or
    decreasing times, unreadable lines) is read again as it is, those records left out and
    recorded as integrity events (io.rawcsv.repaired_*).  A log that cannot be repaired
    raises the strict reader's error."""
    from insproc.errors import DataError
    from insproc.io.rawcsv import repaired_gnss, repaired_imu

    try:
        return reader(section.file, section.format)
    except DataError as first:
        if str(section.file) == "-":
            raise
        repair = {"imu": repaired_imu, "gnss": repaired_gnss}[name]
        try:
            data, found = repair(section.file, section.format)
        except DataError:
            raise first from None
        events.extend(found)
        return data


class WithStatus:
    """A trajectory whose pieces carry the ``status`` column (insproc.integrity.solution)
    and further columns: ``columns(time) -> {name: values}`` (the protection levels ``hpl``,
    ``vpl`` of insproc.integrity.protection), each optional."""

    def __init__(self, traj, status, columns=None) -> None:
        self.traj, self.status, self.columns = traj, status, columns

    def __len__(self) -> int:
        return len(self.traj)

    def chunks(self):
        from dataclasses import replace

        pieces = self.traj.chunks() if hasattr(self.traj, "chunks") else [self.traj]
        for piece in pieces:
            extra = dict(piece.extra)
            if self.status is not None:
                extra["status"] = self.status(piece.time)
            if self.columns is not None:
                cols = dict(self.columns(piece.time))
                bits = cols.pop("_status", None)
                extra.update(cols)
                if bits is not None and "status" in extra:
                    extra["status"] = extra["status"] | bits
            yield replace(piece, extra=extra)


def _with_status(traj, status, columns=None):
    return traj if status is None and columns is None else WithStatus(traj, status, columns)


def _report(result, gnss, truth, cfg, figures: bool):
    """The run's report (insproc.report): statistics, figures, documents."""
    import numpy as np

    from insproc.report.document import build_report

    traj = result.trajectory
    if truth is None:      # no error statistics: ~20,000 points are plenty for the figures
        k = max(1, len(traj) // 20000)
        if hasattr(traj, "thin"):
            traj = traj.thin(k * traj.every)
        elif k > 1:
            traj = traj.take(slice(0, None, k))
    outages = cfg["gnss.outages"] or ()
    if gnss is not None and outages:               # the fixes the filter had
        keep = np.ones(len(gnss), bool)
        for a, b in outages:
            keep &= ~((gnss.time >= a) & (gnss.time <= b))
        gnss = gnss.take(keep)
    events = [e for e in (result.integrity or {}).get("events", ()) if e.severity != "info"]
    columns = ((result.integrity or {}).get("protection") or {}).get("trajectory")
    if columns is not None:         # hpl, vpl for the report's protection-level section
        traj = _with_status(traj, None, columns)
    return build_report(traj, reference=truth, outages=outages, states=result.epochs,
                        innovations=result.innovations, gnss=gnss, info=result.info,
                        events=events, l_ba_b=None, figures=figures, title="insproc run",
                        filter_stats=result.stats.get("filter"))
