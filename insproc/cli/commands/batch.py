"""``insproc batch``: many logs, each processed as ``insproc run`` would, on local processes or a
Dask cluster, with resumption, a summary and a comparison with an earlier batch."""

from __future__ import annotations

import json
import logging
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import click

from insproc.cli.options import progress_enabled


@click.command("batch")
@click.argument("sources", nargs=-1, required=True)
@click.option("-o", "--output-dir", "outroot", required=True, type=click.Path(file_okay=False),
              help="OUTROOT: one folder per log (OUTROOT/<name>/), summary.csv, summary.json.")
@click.option("--config", "config", default=None, type=click.Path(dir_okay=False),
              help="Run config under every log's own (grade, aiding, ...).")
@click.option("-j", "--jobs", type=click.IntRange(min=1), default=None,
              help="Worker processes [default: the cores of this machine]; ignored for a "
                   "remote scheduler.")
@click.option("--scheduler", default=None, metavar="ADDRESS|local",
              help="Run on Dask: 'local' starts a LocalCluster of --jobs workers, tcp://HOST:PORT "
                   "uses a running cluster (its workers must see the same paths). Default: "
                   "local processes.")
@click.option("--force", is_flag=True, help="Redo every log, even when its outputs are complete "
                                            "and its inputs and config unchanged.")
@click.option("--baseline", default=None, type=click.Path(file_okay=False),
              help="OUTROOT of an earlier batch: compare every metric; exit status 1 when one "
                   "got worse than its tolerance.")
@click.option("--tolerance", "tolerances", multiple=True, metavar="[METRIC=]VALUE",
              help="Relative tolerance of the baseline comparison, e.g. 10% or 0.1 (every "
                   "metric), or max_sigma_h_m=20% (one metric); repeatable [default: 10%].")
@click.option("--plots/--no-plots", default=True, show_default=True,
              help="Draw the report figures of every log (as `insproc run`).")
@click.option("--quiet", is_flag=True, help="No progress or summary on stderr.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON on stdout.")
@click.pass_context
def batch_command(ctx: click.Context, sources: tuple[str, ...], outroot: str, config: str | None,
                  jobs: int | None, scheduler: str | None, force: bool, baseline: str | None,
                  tolerances: tuple[str, ...], plots: bool, quiet: bool, as_json: bool) -> None:
    """Process every log of SOURCES into OUTROOT/<name>/ as `insproc run` would.

    SOURCES are IMU CSV files, run configs (YAML naming their inputs), folders (a folder with
    imu.csv is one log, its gnss.csv, mag.csv and truth.csv come along), globs, and manifests
    (YAML with a `logs:` list, or CSV with an `imu` or `config` column: one log per row with
    its own config overrides).  A rerun skips the logs whose outputs are complete and whose
    inputs and config are unchanged (SHA-256 in OUTROOT/<name>/batch.json).  One bad log never
    stops the batch: its error is recorded in summary.csv and summary.json.  A log that
    `insproc run` finishes with findings of severity error is `suspect` (status column; its
    findings in the findings column and its batch.json).

    \b
    Exit status:
      0  finished, every log ok, no regression against --baseline
      1  finished, summaries written, with suspect or failed logs or regressions: one stderr
         line each
      2  unusable sources, config or output folder: one line naming the file and the problem
    """
    from insproc import __version__
    from insproc.cli.batch_job import process_log
    from insproc.errors import ConfigError
    from insproc.io.batch_files import (BatchLock, outputs_complete, read_record, read_summary,
                                        recover, write_summary)
    from insproc.io.outputs import remove_leftovers
    from insproc.pipeline.lifetime import deferred_signals
    from insproc.io.manifest import expand_sources, fingerprint
    from insproc.pipeline import batch as B

    log = logging.getLogger("insproc.batch")
    if scheduler is not None and scheduler != "local":
        B.check_scheduler(scheduler)
    default_tol, per_metric = B.parse_tolerances(tolerances)
    base_doc = read_summary(baseline) if baseline is not None else None
    specs = expand_sources(sources, base_config=config, outroot=outroot)
    root = Path(outroot)
    if root.exists() and not root.is_dir():
        raise ConfigError("output path exists and is not a folder", source=str(root))
    root.mkdir(parents=True, exist_ok=True)
    workers = jobs or B.default_workers()
    options = B.BatchOptions(outroot=str(root.resolve()), plots=plots, command=tuple(sys.argv))
    show = progress_enabled(ctx, quiet)
    say = (lambda text: None) if quiet or (ctx.find_root().obj or {}).get("quiet") else \
        (lambda text: click.echo(text, err=True))

    t0 = time.perf_counter()
    records: dict[str, tuple[dict, str]] = {}
    with BatchLock(root):
        recover(root)
        remove_leftovers(root, siblings=False)      # of runs in workers killed with a batch
        todo = []
        for spec in specs:
            record = read_record(root, spec.name)
            reason = "forced" if force else "new"
            if record is not None and not force:
                fp = fingerprint(spec, plots=plots)
                redo, reason = B.decide(record, fp, complete=outputs_complete(root, spec.name, record),
                                        force=False)
                if not redo:
                    records[spec.name] = (record, "reused")
                    log.info("%s: reused (%s)", spec.name, reason)
                    continue
            log.info("%s: to process (%s)", spec.name, reason)
            todo.append(B.LogJob(spec, options))
        progress = B.Progress(len(specs), reused=len(records))

        def report() -> None:
            if show:
                click.echo("\r\x1b[K" + progress.line(), err=True, nl=False)

        def on_result(job, record: dict) -> None:
            records[job.spec.name] = (record, "processed")
            progress.add(record.get("status") or B.STATUS_ERROR)
            report()

        def on_failure(job, message: str) -> None:
            on_result(job, {"name": job.spec.name, "origin": job.spec.origin,
                            "status": B.STATUS_ERROR, "error": message, "metrics": {}})

        engine = "processes" if scheduler is None else ("dask-local" if scheduler == "local" else scheduler)
        n_workers = min(workers, max(1, len(todo)))

        def finish(interrupted: bool):
            """Rows in the order of the sources, the baseline findings, the summary files."""
            rows = []
            for spec in specs:
                if spec.name in records:
                    record, action = records[spec.name]
                    rows.append(B.summary_row(record, action))
                else:  # only after an interrupt
                    rows.append(B.summary_row({"name": spec.name, "status": "interrupted"}, "none"))
            findings = [] if base_doc is None else B.compare_with_baseline(
                rows, base_doc["logs"], tolerance=default_tol, per_metric=per_metric)
            counts = {"logs": len(rows),
                      "ok": sum(r["status"] == B.STATUS_OK for r in rows),
                      "suspect": sum(r["status"] == B.STATUS_SUSPECT for r in rows),
                      "failed": sum(r["status"] == B.STATUS_FAILED for r in rows),
                      "error": sum(r["status"] not in (*B.FINISHED, B.STATUS_FAILED) for r in rows),
                      "processed": sum(r["action"] == "processed" for r in rows),
                      "reused": sum(r["action"] == "reused" for r in rows)}
            doc = {
                "insproc_version": __version__,
                "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                "command": list(sys.argv),
                "outroot": str(root.resolve()),
                "engine": {"scheduler": engine, "workers": None if engine not in
                           ("processes", "dask-local") else n_workers},
                "interrupted": interrupted,
                "counts": counts,
                "wall_s": time.perf_counter() - t0,
                "logs_per_min": progress.logs_per_min,
                "logs": rows,
                "statistics": B.batch_statistics(rows),
            }
            if base_doc is not None:
                doc["baseline"] = {
                    "outroot": str(Path(baseline).resolve()),
                    "tolerance": default_tol, "tolerances": per_metric,
                    "regressions": [f.as_dict() for f in findings if f.regression],
                    "notes": [f.as_dict() for f in findings if not f.regression],
                }
            csv_path, _ = write_summary(root, B.SUMMARY_COLUMNS, rows, doc)
            return rows, findings, doc, csv_path

        report()
        try:
            B.execute(process_log, todo, workers=n_workers, scheduler=scheduler,
                      on_result=on_result, on_failure=on_failure)
        except KeyboardInterrupt:     # Ctrl-C, SIGTERM: the workers have ended
            with deferred_signals():
                recover(root)                       # no staging folder of a stopped log stays
                remove_leftovers(root, siblings=False, say=False)
                finish(interrupted=True)
            raise
        finally:
            if show:
                click.echo("", err=True)
        rows, findings, doc, csv_path = finish(interrupted=False)

    regressions = [f for f in findings if f.regression]
    if as_json:
        click.echo(json.dumps(doc, default=str, allow_nan=False))
    counts = doc["counts"]
    rate = f" ({doc['logs_per_min']:.1f} logs/min)" if doc["logs_per_min"] else ""
    suspects = f"{counts['suspect']} suspect, " if counts["suspect"] else ""
    say(f"batch: {counts['logs']} logs: {counts['ok']} ok, {suspects}{counts['failed']} failed, "
        f"{counts['error']} errors; {counts['processed']} processed, {counts['reused']} "
        f"reused; {doc['wall_s']:.1f} s{rate}; summary in {csv_path}")
    suspect = [row for row in rows if row["status"] == B.STATUS_SUSPECT]
    for row in suspect:     # as the findings of `insproc run`: said also with --quiet
        click.echo(f"insproc: warning: {row['name']}: suspect: {row['findings']}", err=True)
    failed = [row for row in rows if row["status"] not in B.FINISHED]
    for row in failed:      # a log the batch could not process: a CI run must not be green
        click.echo(f"insproc: warning: {row['name']}: {row['status']}: {row['error']}", err=True)
    if base_doc is not None:
        if regressions:
            click.echo(f"insproc: {len(regressions)} regression(s) against {baseline}:", err=True)
            for f in regressions:
                click.echo(f"  {f.describe()}", err=True)
            ctx.exit(1)
        say(f"baseline {baseline}: no metric worse than its tolerance")
    if suspect or failed:
        ctx.exit(1)
