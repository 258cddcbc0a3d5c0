"""``insproc run``: process one log into a trajectory."""

from __future__ import annotations

import json
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import click

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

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
              help="Reference for the report's error statistics: a trajectory (canonical "
                   "trajectory CSV) or positions only (as `insproc report --truth` reads them, "
                   "truth.format for a foreign layout).")
@click.option("--overwrite", is_flag=True, help="Replace existing outputs.")
@click.option("--quiet", is_flag=True, help="No progress bar or summary on stderr.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON on stdout.")
@click.pass_context
def run_command(ctx: click.Context, config: str | None, output_dir: str, mechanization: str | None,
                gnss_outages: tuple[str, ...], smooth: bool | None, keep_store: bool, plots: bool,
                truth_path: str | None, overwrite: bool, quiet: bool, as_json: bool,
                **params) -> None:
    """Process a log: align, filter, smooth; the trajectory goes to OUTPUT_DIR/trajectory.csv.

    CONFIG is a YAML run config (see `insproc config show`) or the log itself (a CSV IMU log,
    MCAP, ROS bag); every input can also be given, or overridden, on the command line.

    Records the input checks leave out or bridge (NaN, repeated or backward time stamps,
    unreadable lines, gaps) are said on stderr, one line per kind with the file, the first
    line and the count; so is every finding of the guard against suspect solutions (most
    updates of an aiding type rejected, innovations far from their sigmas, biases far beyond
    the spec, forward and smoothed solutions apart; integrity.guard*), also with --quiet.
    run.json and integrity.json carry the verdict and the findings.

    \b
    Exit status:
      0  finished, no finding of severity error
      1  finished, everything written, with findings of severity error (a suspect solution,
         records with NaN or times out of order left out): one stderr line each
      2  unusable input or config: one line naming the file, line and problem; nothing written
    """
    _fixed_mmap_threshold()
    from insproc.cli.common import (finish_with_findings, json_text, load_run_config,
                                    readdress_key, require_imu, run_record, sha256_of)
    from insproc.cli.logs import log_argument
    from insproc.errors import ConfigError
    from insproc.io.csv import (read_gnss, read_imu, read_mag, read_odometry, write_table,
                                write_trajectory)
    from insproc.io.mcap_input import mcap_readers, message_drop_events
    from insproc.io.outputs import OutputDir
    from insproc.io.report_files import REPORT_OUTPUTS, write_report
    from insproc.io.store import DiskStore
    from insproc.integrity.guard import verdict_of
    from insproc.pipeline.run import RunInputs, guard_store_record, run

    overrides, origin = collect_overrides(params)
    config = log_argument(config, overrides, origin)    # `insproc run log.mcap`: the log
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
    from insproc.cli.common import validate_before_data

    try:
        validate_before_data(cfg)      # those of `insproc config validate`, before any log is read
    except ConfigError as exc:
        raise readdress_key(exc, config, origin) from None

    out = OutputDir(output_dir, overwrite=overwrite, manifest="run.json")
    out.check_free("trajectory.csv", "run.json", "states.csv", "innovations.csv",
                   "forward.csv", "store", "integrity.json", *REPORT_OUTPUTS)
    out.refuse_inputs(config, cfg.imu.file, cfg.gnss.file, cfg.mag.file, cfg["odometry.file"],
                      truth_path)

    from insproc.io.csv import load_engine
    from insproc.nav import warmup

    load_engine()           # imported before the warm-up thread competes for the interpreter

    t0 = time.perf_counter()
    warmup.start()          # numba's one-time set-up runs while polars reads the inputs
    read_events: list = []
    cfg, read_imu, read_gnss, read_mag, odometry = mcap_readers(cfg, read_imu, read_gnss, read_mag)
    read_events += message_drop_events(cfg)
    rows: dict = {}                 # per CSV input, the lines of its records (for the findings)
    bases: dict = {}                # per repaired log, its time base (sensors.timebase)
    tb = {"bases": bases, "max_bridge": float(cfg["integrity.max_bridge"])}
    imu = _read_or_repair(read_imu, "imu", cfg.imu, read_events, rows, **tb)
    gnss = _read_or_repair(read_gnss, "gnss", cfg.gnss, read_events, rows, **tb) \
        if cfg.gnss.file is not None else None
    mag = _read_or_repair(read_mag, "mag", cfg.mag, read_events, rows, **tb) \
        if cfg.mag.file is not None else None
    odometry_in = _odometry_input(cfg)
    if odometry_in.file is not None:        # a CSV replaces the odometry of a message log
        odometry = _read_or_repair(read_odometry, "odometry", odometry_in, read_events, rows, **tb)
    from insproc.integrity.timebase import settle

    # clock resets decided across the logs; absurd time stamps: bad records, left out
    logs, more = settle(bases, {"imu": imu, "gnss": gnss, "mag": mag, "odometry": odometry},
                        max_bridge=tb["max_bridge"])
    imu, gnss, mag, odometry = (logs[k] for k in ("imu", "gnss", "mag", "odometry"))
    read_events += more
    from insproc.pipeline.run import physical_checks

    physical_checks(cfg, imu, gnss, rows=rows, mag=mag)   # refused with file and line (run() again: findings)
    if truth_path is not None:      # its layout now, its rows just before the report
        from insproc.io.reference import reference_layout

        reference_layout(truth_path, cfg.values.get("truth.format"))
    t_read = time.perf_counter() - t0

    inputs = {}
    for name, section, data in (("imu", cfg.imu, imu), ("gnss", cfg.gnss, gnss), ("mag", cfg.mag, mag),
                                ("odometry", odometry_in, odometry)):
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
            findings = _located(result, {"imu": imu, "gnss": gnss, "mag": mag,
                                         "odometry": odometry}, rows)
            imu = logs = None   # the rendered trajectories keep what they need of it
            if keep_store:
                if result.integrity is not None:
                    store.meta["status"] = result.integrity["status_inputs"]
                    if result.integrity.get("protection") is not None:
                        store.meta["protection"] = result.integrity["protection"]["inputs"]
                guard = guard_store_record(cfg, result)
                if guard is not None:   # for insproc smooth: the findings and the test it repeats
                    store.meta["guard"] = {**guard, "findings": [f.to_dict() for f in findings]}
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
            # the reference, not held during the run: in a box that the report empties (its
            # arrays freed once compared)
            truth = [] if truth_path is None else [_read_truth(truth_path, cfg)]
            _release_freed_memory()     # the report's child starts from these pages
            # (with a reference also without figures: the comparison's arrays stay apart
            # from the CSV writer's pieces)
            child = _ForkedCall(_report, result, gnss, truth, cfg, plots) \
                if plots or truth else None
            if child is not None and child.pid is not None:
                truth.clear()           # the child's: not the CSV writer's
            writing = pool.submit(_write_tables, tables, staged, write_trajectory, write_table)
            report = child.result() if child is not None else None
            if report is None:
                if truth_path is not None and not truth:
                    truth.append(_read_truth(truth_path, cfg))
                report = _report(result, gnss, truth, cfg, plots)
            write_report(out, report)
            out.remove_stale("track.png", "sigma.png")    # the figures are in figures/ now
            result.stats["timings"]["report_s"] = time.perf_counter() - t2
            result.stats["timings"]["write_tables_s"] = writing.result()
        result.stats["timings"]["read_s"] = t_read
        with open(out.stage("run.json"), "w", encoding="utf-8") as fh:
            fh.write(run_record(config, cfg, inputs, result.info, result.stats,
                                findings=[f.to_dict() for f in findings]))

    traj = result.trajectory
    summary = {
        "output_dir": str(out.root),
        "trajectory": str(out.root / "trajectory.csv"),
        "epochs": len(traj),
        "start": float(traj.time[0]),
        "end": float(traj.time[-1]),
        "mode": result.info["mode"],
        "verdict": verdict_of(findings),
        "findings": [f.to_dict() for f in findings],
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
        click.echo("  " + verdict_line(findings))
    finish_with_findings(ctx, findings)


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


def _odometry_input(cfg):
    """The wheel-odometry CSV of the config (``odometry.file``, ``odometry.format``)."""
    from insproc.pipeline.config import InputConfig

    return InputConfig(cfg["odometry.file"], cfg["odometry.format"])


def _read_or_repair(reader, name: str, section, events: list, rows: dict, bases=None,
                    max_bridge: float = 60.0):
    """A log read by the strict reader; one it refuses for bad records (NaN, repeated or
    decreasing times, unreadable lines) is read again as it is, those records left out and
    recorded as integrity events (io.rawcsv.repaired_*), with the line of their first record
    where the reader does not give one.  A log that cannot be repaired raises the strict
    reader's error.  ``rows[name]``: the lines of the records read (a CSV file's).  With
    ``bases`` (a dict), a repaired log's time base first (insproc.integrity.timebase:
    ``bases[name]`` its TimeBase, None when its stamps needed nothing)."""
    from insproc.errors import DataError
    from insproc.io.mcap_input import is_mcap
    from insproc.io.rawcsv import (read_gnss_raw, read_imu_raw, read_mag_raw, repaired_gnss,
                                   repaired_imu, repaired_mag)
    from insproc.io.rawodometry import read_odometry_raw, repaired_odometry

    try:
        data = reader(section.file, section.format)
    except DataError as first:
        if str(section.file) == "-":
            raise
        repair = {"imu": repaired_imu, "gnss": repaired_gnss, "mag": repaired_mag,
                  "odometry": repaired_odometry}[name]
        try:
            raw = {"imu": read_imu_raw, "gnss": read_gnss_raw, "mag": read_mag_raw,
                   "odometry": read_odometry_raw}[name](section.file, section.format)
            more: list = []
            if bases is not None:   # wraps unwrapped, resets continued, absurd stamps out
                from insproc.integrity.timebase import repair_raw_time

                raw, bases[name], more = repair_raw_time(raw, name, max_bridge=max_bridge)
            data, found = repair(section.file, section.format, raw=raw)
        except DataError:
            raise first from None
        events.extend(more)
        lines = _LogLines(section.file, section.format, name, raw.time, found)
        found, kept = lines.left_out(found, raw, data)
        events.extend(found)
        if kept is not None:
            rows[name] = kept
        return data
    if not is_mcap(section.file) and str(section.file) != "-":
        rows[name] = _LogLines(section.file, section.format, name, data.time)
    return data


class _LogLines:
    """The physical line of each record of a CSV log, for findings that know the record's
    time only.  Lines are counted as the readers do (insproc.io.csv: blank and comment lines
    are not records); the lines the reader could not read (the ``malformed_line`` and
    ``incomplete_line`` events) are not records either.  Made on demand (the file is read
    again only when a finding needs a line)."""

    def __init__(self, path, fmt, name: str, time, reader_events=(), lines=None) -> None:
        import numpy as np

        self.path, self.fmt, self.name = path, fmt, name
        self.time = np.asarray(time, dtype=float)
        self.unread = {e.line: max(1, e.samples) for e in reader_events
                       if e.type in ("malformed_line", "incomplete_line") and e.line is not None}
        self._lines = lines

    def lines(self) -> np.ndarray | None:
        """Line of each record (None when the count does not match the records read)."""
        if self._lines is None:
            self._lines = self._count()
        return self._lines if self._lines.size == self.time.size else None

    def _count(self) -> np.ndarray:
        from insproc.io.csv import record_lines

        return record_lines(self.path, self.fmt, self.name, self.unread)

    def line_at(self, t: float) -> int | None:
        """The line of the record nearest to time ``t`` (on the file's clock) when it is
        within half a sample interval of it."""
        import numpy as np

        lines = self.lines()
        ok = np.isfinite(self.time)
        if lines is None or not ok.any() or not np.isfinite(t):
            return None
        d = np.abs(np.where(ok, self.time, np.inf) - t)
        k = int(np.argmin(d))
        dt = np.diff(self.time[ok])
        tol = 0.5 * float(np.median(dt[dt > 0])) if np.any(dt > 0) else 0.0
        return int(lines[k]) if d[k] <= max(tol, 1e-9 * max(1.0, abs(t))) else None

    def left_out(self, found: list, raw, data):
        """The reader's events of a repaired log with the line of their first record, and the
        lines of the records it kept (a :class:`_LogLines` of ``data``; None when the counts
        do not match).  A record is left out as the reader does (io.rawcsv.repaired_*): its
        time or a value not finite, or its time not after every earlier kept one."""
        from dataclasses import replace

        import numpy as np

        t = self.time
        values = np.column_stack([raw.gyro, raw.accel]) if self.name == "imu" else \
            raw.m_b if self.name == "mag" else raw.v_x[:, None] if self.name == "odometry" \
            else np.column_stack([raw.L_a, raw.lambda_a, raw.h_a])
        finite = np.isfinite(t) & np.isfinite(values).all(axis=1)
        before = np.maximum.accumulate(np.r_[-np.inf, np.where(finite, t, -np.inf)[:-1]])
        masks = {"nan": ~finite,
                 "duplicate_time": finite & (t == before),
                 "time_backwards": finite & (t < before)}
        lines = self.lines()
        out = []
        for e in found:
            mask = masks.get(e.type)
            if e.line is None and mask is not None and lines is not None:
                lo = -np.inf if e.t_start is None else e.t_start
                hi = np.inf if e.t_end is None else e.t_end
                inside = mask & (~np.isfinite(t) | ((t >= lo) & (t <= hi)))
                k = np.flatnonzero(inside if inside.any() else mask)
                if k.size:
                    e = replace(e, line=int(lines[k[0]]))
            out.append(e)
        keep = finite & (t > before)
        kept = None
        if lines is not None and np.count_nonzero(keep) == len(data):
            kept = _LogLines(self.path, self.fmt, self.name, t[keep], lines=lines[keep])
        return out, kept


@dataclass(frozen=True)
class Located:
    """A finding as the command says it: with the file (``source``) and line of an input's."""

    sensor: str
    type: str
    severity: str
    detail: str
    source: str | None = None
    line: int | None = None
    t_start: float | None = None
    t_end: float | None = None

    def to_dict(self) -> dict:
        return {"sensor": self.sensor, "type": self.type, "severity": self.severity,
                "detail": self.detail, "source": self.source, "line": self.line,
                "t_start": self.t_start, "t_end": self.t_end}

    @classmethod
    def from_dict(cls, d: dict) -> "Located":
        """The inverse of :meth:`to_dict` (ValueError, KeyError, TypeError for a dict that is
        not one)."""
        from insproc.integrity.events import SEVERITIES

        if d["severity"] not in SEVERITIES:
            raise ValueError(f"severity {d['severity']!r}")
        line, t0, t1 = d.get("line"), d.get("t_start"), d.get("t_end")
        return cls(str(d["sensor"]), str(d["type"]), d["severity"], " ".join(str(d["detail"]).split()),
                   None if d.get("source") is None else str(d["source"]),
                   None if line is None else int(line), None if t0 is None else float(t0),
                   None if t1 is None else float(t1))


def _located(result, data: dict, rows: dict) -> list[Located]:
    """The run's findings (RunResult.findings) with the file and first line of the input
    findings: the line the event knows, else that of its first record (from its time, on
    the file's clock: the IMU's without the run's clock offset)."""
    from insproc.integrity.events import EVENT_TYPES

    offset = float(((result.info.get("initial_state") or {}).get("imu_time_offset") or {})
                   .get("applied_s") or 0.0)
    out = []
    for f in result.findings:
        source = line = None
        if f.type in EVENT_TYPES or f.type == "inputs_left_out":
            log = data.get(f.sensor) if f.sensor in data else data.get("imu")
            source = getattr(log, "source", None)
            line = f.line
            if line is None and f.sensor in rows and f.t_start is not None:
                line = rows[f.sensor].line_at(f.t_start - (offset if f.sensor == "imu" else 0.0))
        out.append(Located(f.sensor, f.type, f.severity, f.detail, source, line, f.t_start,
                            f.t_end))
    return out


def verdict_line(findings) -> str:
    """The summary's last line: the verdict and what it rests on."""
    errors = [f for f in findings if f.severity == "error"]
    if not errors:
        return "verdict: ok (no finding of severity error)"
    names = ", ".join(dict.fromkeys(f"{f.sensor} {f.type}" for f in errors))
    return f"verdict: suspect ({len(errors)} finding{'s' if len(errors) != 1 else ''}: {names})"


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


def _read_truth(truth_path, cfg):
    """The reference of ``--truth`` (insproc.io.reference), None without one; a full
    trajectory in pieces that the report's comparison lets go as it passes them."""
    if truth_path is None:
        return None
    from insproc.io.reference import read_reference, reference_layout

    fmt = cfg.values.get("truth.format")
    if reference_layout(truth_path, fmt).reader == "trajectory":
        from insproc.io.csv import read_trajectory_pieces
        from insproc.report.metrics import ReferencePieces

        return ReferencePieces(read_trajectory_pieces(truth_path))
    return read_reference(truth_path, fmt)[0]


def _report(result, gnss, truth: list, cfg, figures: bool):
    """The run's report (insproc.report): statistics, figures, documents; ``truth``: [the
    reference] or [], emptied (the report then holds the reference's only reference)."""
    import numpy as np

    from insproc.report.document import build_report

    traj = result.trajectory
    if not truth:      # no error statistics: ~20,000 points are plenty for the figures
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
    from dataclasses import replace

    report = build_report(traj, reference=truth.pop() if truth else None, outages=outages,
                          states=result.epochs,
                          innovations=result.innovations, gnss=gnss, info=result.info,
                          events=events, l_ba_b=None, figures=figures, title="insproc run",
                          filter_stats=result.stats.get("filter"))
    return replace(report, comparison=None)     # its error arrays: not written, not sent


def _fixed_mmap_threshold(nbytes: int = 128 * 1024) -> None:
    """Large arrays from their own mappings, returned to the system when freed (glibc
    ``mallopt(M_MMAP_THRESHOLD)``; nothing elsewhere).  Its default threshold grows to the
    size of each mapped block freed (up to 32 MB), after which the many 1-30 MB arrays of a
    long log come from the heap, where a freed one leaves a hole that still counts: the
    report's child of the 4 h log freed 226 of its reference's 374 MB, now all of them."""
    import ctypes
    import ctypes.util

    try:
        ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").mallopt(-3, nbytes)
    except (OSError, AttributeError):
        pass


def _release_freed_memory() -> None:
    """Give the heap's free pages back to the system (glibc ``malloc_trim``; nothing
    elsewhere), so that a forked child does not start with them counted in its memory."""
    import ctypes
    import ctypes.util
    import gc

    gc.collect()
    try:
        ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass
