"""The per-log job of ``insproc batch``: one log processed as ``insproc run`` does, into
``OUTROOT/<name>/``, in a worker process.

:func:`process_log` takes a :class:`insproc.pipeline.batch.LogJob` and returns the log's record
(the content of its ``batch.json``).  The log's layered config is resolved and validated here,
then the ``run`` command itself processes the log, called as a function in this process (no
subprocess), so a log's folder holds exactly what ``insproc run CONFIG -o DIR --truth REF``
writes (the trajectory byte for byte), plus ``batch.json``; whatever ``run`` learns to write, a
batch writes too.  Everything goes into a staging folder that replaces ``OUTROOT/<name>`` only
when the log is done.

It never raises for a problem of the log: a bad input or config gives status ``failed`` and
the one-line message ``insproc run`` would print; a log that ``insproc run`` finishes with
findings of severity error (it would exit with 1: a suspect solution, records with NaN left
out) gives status ``suspect``, its findings in the record (the lines ``run`` would print on
stderr are not printed: they are in the record, run.json and the summary); anything
unexpected gives status ``error`` with the exception, and a traceback in the record.  Either
way the rest of the batch goes on.
"""

from __future__ import annotations

import json
import logging
import time
import traceback
from datetime import datetime, timezone
from pathlib import Path

from insproc import __version__
from insproc.errors import ConfigError, InsprocError
from insproc.pipeline.batch import (STATUS_ERROR, STATUS_FAILED, STATUS_OK, STATUS_SUSPECT,
                                    LogJob, LogSpec)

__all__ = ["process_log", "load_log_config"]

#: Warnings kept per log in its record.
MAX_WARNINGS = 50


class _Collect(logging.Handler):
    """Keeps the warnings of one log for its record."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        if len(self.messages) < MAX_WARNINGS:
            self.messages.append(record.getMessage())


def load_log_config(spec: LogSpec):
    """The RunConfig of a log: its config layers (``insproc.io.manifest.config_data``), the
    platform preset under them, validated as ``insproc run`` does; a bad value is addressed to
    the file (and line) or the manifest row that set it."""
    from insproc.cli.common import _merge_under, load_platform, readdress
    from insproc.io.columnmap import ColumnMap
    from insproc.io.manifest import config_data
    from insproc.pipeline.config import resolve_config

    merged, files = config_data(spec)
    top = files[0][0] if files else None
    platform = merged.pop("platform", None)
    if platform is not None:
        where = spec.overrides_origin if "platform" in spec.overrides else \
            next((p for p, lines in files if "platform" in lines), top or spec.origin)
        merged = _merge_under(load_platform(platform, where or spec.origin), merged)
    base_dir = Path(top).parent if top else Path.cwd()
    try:
        cfg = resolve_config(merged, base_dir=base_dir, parse_format=ColumnMap.from_dict)
    except ConfigError as exc:
        key = exc.source or ""
        if any(key == k or key.startswith(k + ".") for k in spec.overrides):
            raise ConfigError(exc.message, source=spec.overrides_origin or spec.origin,
                              hint=exc.hint) from None
        for path, lines in files:
            if key and any(key == k or key.startswith((k + ".", k + "[")) for k in lines):
                raise readdress(exc, path, lines) from None
        if files:
            raise readdress(exc, files[0][0], files[0][1]) from None
        raise ConfigError(exc.message if key in exc.message or not key else f"{key}: {exc.message}",
                          source=spec.origin, hint=exc.hint) from None
    if platform is not None:
        cfg.raw["platform"] = platform
    for section in (cfg.imu, cfg.gnss, cfg.mag):
        if section.file is not None and str(section.file) == "-":
            raise ConfigError("standard input cannot be a batch input", source=spec.origin)
    return cfg


def _run(spec: LogSpec, staging: Path, plots: bool, command: tuple[str, ...]) -> dict:
    """``insproc run`` into ``staging``; returns the record's mode, metrics, ``findings`` (of
    run.json) and ``status`` (ok, or suspect when ``run`` finished with exit status 1).

    The log's layered config is validated first (a bad value is addressed to the user's file or
    manifest row), then handed to the ``run`` command itself, in this process, as one config
    file (a hidden scratch file in the staging folder, removed afterwards), with the reference
    as ``--truth``; so the folder holds exactly what ``insproc run`` writes.  ``run.json`` then
    names the log's own config file and the batch's command line.
    """
    import contextlib
    import io

    import click
    import yaml

    from insproc.cli.commands.run import run_command
    from insproc.cli.common import require_imu
    from insproc.io.csv import read_trajectory
    from insproc.io.manifest import config_data
    from insproc.pipeline.batch import filter_metrics, reference_metrics, trajectory_metrics

    cfg = load_log_config(spec)
    require_imu(cfg)
    data, _ = config_data(spec)
    scratch = staging / ".config.yaml"
    scratch.write_text(yaml.safe_dump(data, sort_keys=False, allow_unicode=True), encoding="utf-8")
    args = [str(scratch), "-o", str(staging), "--quiet", "--plots" if plots else "--no-plots"]
    if spec.reference is not None:
        args += ["--truth", spec.reference]
    try:
        with contextlib.redirect_stderr(io.StringIO()):     # the findings' lines: in the record
            code = run_command.main(args=args, prog_name="insproc run", standalone_mode=False)
    except click.exceptions.Abort:
        raise KeyboardInterrupt from None
    except click.exceptions.ClickException as exc:  # pragma: no cover - the arguments are ours
        raise ConfigError(exc.format_message(), source=spec.origin) from None
    except InsprocError as exc:     # a key of the hidden copy: where the user wrote the log
        if exc.source is not None and Path(str(exc.source)).name == scratch.name:
            exc.source, exc.line = spec.origin, None
        raise
    finally:
        scratch.unlink(missing_ok=True)

    run_json = staging / "run.json"
    record = json.loads(run_json.read_text(encoding="utf-8"))
    record["config_file"] = None if spec.config is None else str(Path(spec.config).resolve())
    record["command"] = list(command)
    run_json.write_text(json.dumps(record, indent=2, allow_nan=False, default=str) + "\n",
                        encoding="utf-8")

    written = read_trajectory(staging / "trajectory.csv")
    metrics = trajectory_metrics(len(written), written.sigma_r_n, written.sigma_euler)
    metrics.update(filter_metrics(record.get("stats") or {}))
    findings = record.get("findings") or []
    suspect = code == 1 or record.get("verdict") == "suspect"
    facts: dict = {"mode": (record.get("info") or {}).get("mode"), "reference_error": None,
                   "status": STATUS_SUSPECT if suspect else STATUS_OK, "findings": findings}
    comparison = None
    if spec.reference is not None:
        from insproc.io.reference import read_reference
        from insproc.report.metrics import compare

        try:
            reference = read_reference(spec.reference, cfg.values.get("truth.format"))[0]
            comparison = compare(written, reference,
                                 outages=cfg["gnss.outages"]).stats
        except InsprocError as exc:
            facts["reference_error"] = str(exc)
    metrics.update(reference_metrics(comparison))
    facts["metrics"] = metrics
    return facts


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def process_log(job: LogJob) -> dict:
    """Process one log into ``OUTROOT/<name>/``; returns its record (also its batch.json).

    The record: ``name``, ``origin``, ``status`` (ok, suspect, failed, error), ``error`` (one
    line), ``findings`` (those of run.json: sensor, type, severity, detail, source, line),
    ``fingerprint``, ``outputs`` (name -> size [bytes]), ``metrics``, ``mode``, ``wall_s``,
    ``warnings``, ``insproc_version``, ``created_utc``; ``traceback`` for an error.
    """
    from insproc.io.batch_files import LogFolder, output_sizes, write_record
    from insproc.io.manifest import fingerprint

    t0 = time.perf_counter()
    spec, opts = job.spec, job.options
    record: dict = {"name": spec.name, "origin": spec.origin, "status": None, "error": None,
                    "reference": spec.reference, "insproc_version": __version__}
    collect = _Collect()
    logger = logging.getLogger("insproc")
    logger.addHandler(collect)
    folder = LogFolder(opts.outroot, spec.name)
    try:
        record["fingerprint"] = fingerprint(spec, plots=opts.plots)
        try:
            staging = folder.open()
        except InsprocError as exc:  # the target is unsafe: nothing is written
            record.update(status=STATUS_FAILED, error=_one_line(exc), outputs={}, metrics={},
                          wall_s=time.perf_counter() - t0, warnings=collect.messages)
            return record
        try:
            try:
                record.update(_run(spec, staging, opts.plots, opts.command))
            except InsprocError as exc:
                record.update(status=STATUS_FAILED, error=_one_line(exc), metrics={})
                folder.clear()
            except MemoryError:
                record.update(status=STATUS_ERROR, error="out of memory", metrics={})
                folder.clear()
            except OSError as exc:
                where = f"{exc.filename}: " if exc.filename else ""
                record.update(status=STATUS_ERROR, error=_one_line(f"{where}{exc.strerror or exc}"),
                              metrics={})
                folder.clear()
            except Exception as exc:  # a bug: recorded, the batch goes on
                record.update(status=STATUS_ERROR, error=_one_line(f"{type(exc).__name__}: {exc}"),
                              traceback=traceback.format_exc(), metrics={})
                folder.clear()
            record["outputs"] = output_sizes(staging)
            record["wall_s"] = time.perf_counter() - t0
            record["warnings"] = collect.messages
            record["created_utc"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
            write_record(staging, record)
            folder.commit()
        except BaseException:
            folder.abort()
            raise
    finally:
        logger.removeHandler(collect)
    return record
