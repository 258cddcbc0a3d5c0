"""Batch reprocessing: what a batch of logs is, which logs need work, their metrics, the
comparison with an earlier batch, and the engines that run the per-log jobs.

A batch is a list of :class:`LogSpec` (one log each: its name, its config layers and
overrides, an optional reference trajectory).  Every log is processed on its own, as
``insproc run`` would, into ``OUTROOT/<name>/``; its record (``batch.json``) keeps a
*fingerprint*: the SHA-256 of every input file, of the reference and of the effective config
dict, the insproc version and the output options.  A rerun skips a log whose record shows the
same fingerprint and complete outputs (:func:`decide`).

The per-log computation is deterministic, so the results do not depend on the engine or on the
number of workers.  Two engines (:func:`execute`):

``processes``
    a ``concurrent.futures.ProcessPoolExecutor`` of N spawned processes on this machine; when
    a worker process dies (a crash, the kernel's out-of-memory killer) the logs it was running
    are run again, each alone in a fresh process, and one that dies again is recorded as an
    error;
``dask``
    a ``dask.distributed`` cluster: a ``LocalCluster`` of N single-threaded worker processes
    (scheduler ``local``) or an existing cluster (``tcp://host:port``), whose workers read the
    logs and write the outputs on shared storage.

The local workers (processes, LocalCluster) run with one BLAS/OpenMP/polars thread each
(:data:`WORKER_ENV`): the parallelism is across logs; the workers of a running cluster are
started by whoever runs it (Dask's nanny sets the same BLAS/OpenMP variables by default).  Nothing here opens a file: the caller passes the per-log job (a module-level
function of a :class:`LogJob`, returning the record as a dict) and receives the records.

This module imports only the standard library and :mod:`insproc.errors` at load time, so that
a worker process can set :data:`WORKER_ENV` before NumPy is imported.
"""

from __future__ import annotations

import math
import os
import time
import uuid
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Sequence

from insproc.errors import ConfigError

__all__ = [
    "LogSpec", "BatchOptions", "LogJob", "Metric", "METRICS", "COMPARED_METRICS",
    "STATUS_OK", "STATUS_SUSPECT", "STATUS_FAILED", "STATUS_ERROR", "FINISHED", "SUMMARY_COLUMNS",
    "WORKER_ENV",
    "DEFAULT_TOLERANCE", "decide", "trajectory_metrics", "filter_metrics", "reference_metrics",
    "summary_row", "batch_statistics", "Finding", "compare_with_baseline", "parse_tolerances",
    "Progress", "execute", "default_workers", "check_scheduler",
]

#: The log was processed and its outputs are complete.
STATUS_OK = "ok"
#: The log was processed and its outputs are complete, but its own checks doubt the solution
#: (findings of severity error, as `insproc run` exits with 1): deterministic, not retried.
STATUS_SUSPECT = "suspect"
#: The log could not be processed (bad data or config): deterministic, not retried on a rerun.
STATUS_FAILED = "failed"
#: Something unexpected happened (a bug, a dead worker, a full disk): retried on a rerun.
STATUS_ERROR = "error"
#: The statuses of a log whose outputs are all written.
FINISHED = (STATUS_OK, STATUS_SUSPECT)

#: Environment of a worker process: one thread per numerical library, parallelism is by log.
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
              "POLARS_MAX_THREADS": "1"}

#: Relative change of a metric that counts as a regression against a baseline (10 %).
DEFAULT_TOLERANCE = 0.10
#: Absolute slack of the baseline comparison (rounding of the printed values) [metric unit].
BASELINE_ATOL = 1e-9


# ---------------------------------------------------------------------------------------------
# what a batch is

@dataclass(frozen=True)
class LogSpec:
    """One log of a batch.

    Attributes
    ----------
    name : str
        Name of its output folder ``OUTROOT/<name>`` (a plain file name, checked by the io layer).
    origin : str
        Where the log came from (a path, or ``manifest.yaml:12``), for messages.
    configs : tuple of str
        Run config files, lowest priority first (``--config``, a manifest's ``config``, the
        log's own config); each file's relative paths are relative to its own folder.
    overrides : mapping of str -> object
        Dotted config keys over the files (manifest columns or ``set:``, the input files of a
        folder); file paths absolute.
    overrides_origin : str, optional
        Where the overrides were written, for messages.
    reference : str, optional
        Reference trajectory (``trajectory.csv`` layout, at the IMU) for the error metrics.
    """

    name: str
    origin: str
    configs: tuple[str, ...] = ()
    overrides: Mapping[str, Any] = field(default_factory=dict)
    overrides_origin: str | None = None
    reference: str | None = None

    @property
    def config(self) -> str | None:
        """The top config file (the one ``run.json`` names), if any."""
        return self.configs[-1] if self.configs else None


@dataclass(frozen=True)
class BatchOptions:
    """Options of the whole batch that every per-log job needs."""

    outroot: str
    plots: bool = True
    command: tuple[str, ...] = ()


@dataclass(frozen=True)
class LogJob:
    """What a worker receives: one log and the batch options (picklable)."""

    spec: LogSpec
    options: BatchOptions


def decide(record: Mapping[str, Any] | None, fingerprint: Mapping[str, Any], *, complete: bool,
           force: bool) -> tuple[bool, str]:
    """Whether a log needs processing, and why.

    Parameters
    ----------
    record : mapping or None
        The log's earlier ``batch.json`` (None: none, or unreadable).
    fingerprint : mapping
        Its fingerprint now (input and config checksums, version, options).
    complete : bool
        Every output the record lists exists with its recorded size.
    force : bool
        Redo whatever the record says.

    Returns
    -------
    (process, reason) : (bool, str)
    """
    if force:
        return True, "forced"
    if record is None:
        return True, "new"
    old = record.get("fingerprint") or {}
    if old.get("insproc") != fingerprint.get("insproc"):
        return True, "insproc version changed"
    if old.get("config_sha256") != fingerprint.get("config_sha256"):
        return True, "config changed"
    if old.get("inputs") != fingerprint.get("inputs"):
        return True, "inputs changed"
    if old != dict(fingerprint):
        return True, "options changed"
    status = record.get("status")
    if status == STATUS_ERROR:
        return True, "retrying an unexpected error"
    if status not in (*FINISHED, STATUS_FAILED):
        return True, "earlier record incomplete"
    if not complete:
        return True, "outputs incomplete"
    return False, "unchanged"


# ---------------------------------------------------------------------------------------------
# metrics

@dataclass(frozen=True)
class Metric:
    """A number of the summary: its column name, meaning and whether it is compared with a
    baseline (all compared metrics are better when lower)."""

    name: str
    help: str
    compared: bool = True


METRICS: tuple[Metric, ...] = (
    Metric("epochs", "trajectory epochs written", compared=False),
    Metric("duration_s", "IMU log duration [s]", compared=False),
    Metric("final_sigma_h_m", "horizontal position 1-sigma at the last epoch [m]"),
    Metric("max_sigma_h_m", "largest horizontal position 1-sigma [m]"),
    Metric("final_sigma_v_m", "vertical position 1-sigma at the last epoch [m]"),
    Metric("final_sigma_yaw_deg", "yaw 1-sigma at the last epoch [deg]"),
    Metric("filter_epochs", "filter epochs", compared=False),
    Metric("accepted", "measurements accepted by the filter", compared=False),
    Metric("rejected", "measurements rejected by the innovation gate", compared=False),
    Metric("rejected_fraction", "rejected / (accepted + rejected) [-]"),
    Metric("max_nis_ratio", "largest mean NIS / expected NIS over the measurement types [-]",
           compared=False),
    Metric("nis_inconsistency", "largest |ln(mean NIS / expected NIS)| over the measurement "
                                "types [-] (0: the filter's own sigmas fit its innovations)"),
    Metric("rms_h_m", "horizontal RMS error against the reference [m]"),
    Metric("max_h_m", "largest horizontal error against the reference [m]"),
    Metric("rms_v_m", "vertical RMS error against the reference [m]"),
    Metric("rms_yaw_deg", "yaw RMS error against the reference [deg]"),
)
COMPARED_METRICS = tuple(m.name for m in METRICS if m.compared)

#: Columns of summary.csv, in order.
#: ``findings``: those of severity error of a suspect log, "; "-separated ("sensor: detail").
SUMMARY_COLUMNS = ("name", "status", "action", "error", "findings", "wall_s",
                   *(m.name for m in METRICS), "mode", "output")


def _finite(value: Any) -> float | None:
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def trajectory_metrics(n_epochs: int, sigma_r_n, sigma_euler) -> dict[str, float | None]:
    """Sigma metrics of a written trajectory.

    Parameters
    ----------
    n_epochs : int
    sigma_r_n : (n, 3) float64 or None
        1-sigma position north, east, down [m] (None: no sigma columns, INS only).
    sigma_euler : (n, 3) float64 or None
        1-sigma roll, pitch, yaw [rad].
    """
    import numpy as np

    out: dict[str, float | None] = {"epochs": int(n_epochs), "final_sigma_h_m": None,
                                    "max_sigma_h_m": None, "final_sigma_v_m": None,
                                    "final_sigma_yaw_deg": None}
    if sigma_r_n is not None and len(sigma_r_n):
        s = np.asarray(sigma_r_n, dtype=float)
        h = np.hypot(s[:, 0], s[:, 1])
        ok = np.isfinite(h)
        if ok.any():
            out["final_sigma_h_m"] = _finite(h[ok][-1])
            out["max_sigma_h_m"] = _finite(h[ok].max())
        out["final_sigma_v_m"] = _finite(s[-1, 2])
    if sigma_euler is not None and len(sigma_euler):
        out["final_sigma_yaw_deg"] = _finite(math.degrees(float(sigma_euler[-1, 2])))
    return out


def filter_metrics(stats: Mapping[str, Any]) -> dict[str, float | None]:
    """Metrics from a run's ``stats`` (run.json): duration, filter epochs, gate counts, NIS."""
    out: dict[str, float | None] = {"duration_s": _finite(stats.get("duration_s")),
                                    "filter_epochs": None, "accepted": None, "rejected": None,
                                    "rejected_fraction": None, "max_nis_ratio": None,
                                    "nis_inconsistency": None}
    flt = stats.get("filter")
    if not isinstance(flt, Mapping):
        return out
    out["filter_epochs"] = _finite(flt.get("filter_epochs"))
    accepted = rejected = 0
    ratios = []
    for m in (flt.get("measurements") or {}).values():
        if not isinstance(m, Mapping):
            continue
        accepted += int(m.get("accepted") or 0)
        rejected += int(m.get("rejected") or 0)
        nis, expected = _finite(m.get("mean_nis")), _finite(m.get("expected_nis"))
        if nis is not None and expected:
            ratios.append(nis / expected)
    out["accepted"], out["rejected"] = accepted, rejected
    if accepted + rejected:
        out["rejected_fraction"] = rejected / (accepted + rejected)
    if ratios:
        out["max_nis_ratio"] = max(ratios)
        logs = [abs(math.log(r)) for r in ratios if r > 0]
        out["nis_inconsistency"] = max(logs) if logs else None
    return out


def reference_metrics(stats: Mapping[str, Any] | None) -> dict[str, float | None]:
    """Error metrics from the statistics of a comparison with the reference
    (``insproc.report.metrics.error_stats``); all None without one."""
    if not stats:
        return {"rms_h_m": None, "max_h_m": None, "rms_v_m": None, "rms_yaw_deg": None}
    pos, att = stats.get("position") or {}, stats.get("attitude") or {}
    return {"rms_h_m": _finite((pos.get("horizontal") or {}).get("rms_m")),
            "max_h_m": _finite((pos.get("horizontal") or {}).get("max_m")),
            "rms_v_m": _finite((pos.get("vertical") or {}).get("rms_m")),
            "rms_yaw_deg": _finite((att.get("yaw") or {}).get("rms_deg"))}


def summary_row(record: Mapping[str, Any], action: str) -> dict[str, Any]:
    """One summary row of a log's record; ``action`` is ``processed`` or ``reused``."""
    metrics = record.get("metrics") or {}
    errors = [f for f in record.get("findings") or () if isinstance(f, Mapping)
              and f.get("severity") == "error"]
    row: dict[str, Any] = {"name": record.get("name"), "status": record.get("status"),
                           "action": action, "error": record.get("error"),
                           "findings": "; ".join(f"{f.get('sensor')}: {f.get('detail')}"
                                                 for f in errors) or None,
                           "wall_s": _finite(record.get("wall_s"))}
    for m in METRICS:
        row[m.name] = _finite(metrics.get(m.name))
    row["mode"] = record.get("mode")
    row["output"] = record.get("name") if record.get("status") in FINISHED else None
    return row


def batch_statistics(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per metric over the successful logs: count, min, median, max and the worst log."""
    out: dict[str, dict[str, Any]] = {}
    ok = [r for r in rows if r.get("status") == STATUS_OK]
    for m in METRICS:
        values = sorted((v, r["name"]) for r in ok if (v := _finite(r.get(m.name))) is not None)
        if not values:
            continue
        n = len(values)
        mid = (values[(n - 1) // 2][0] + values[n // 2][0]) / 2.0
        entry: dict[str, Any] = {"logs": n, "min": values[0][0], "median": mid,
                                 "max": values[-1][0]}
        if m.compared:
            entry["worst"] = values[-1][1]
        out[m.name] = entry
    return out


# ---------------------------------------------------------------------------------------------
# baseline comparison

@dataclass(frozen=True)
class Finding:
    """A difference from the baseline batch.

    ``kind``: ``worse`` (a metric grew by more than its tolerance), ``missing`` (a metric the
    baseline had is gone), ``status`` (a log that succeeded there does not here), ``new`` (a log
    the baseline lacks) or ``absent`` (a baseline log not in this batch).  The first three are
    regressions.
    """

    name: str
    kind: str
    metric: str | None = None
    baseline: Any = None
    current: Any = None
    tolerance: float | None = None

    @property
    def regression(self) -> bool:
        return self.kind in ("worse", "missing", "status")

    @property
    def change(self) -> float | None:
        """Relative change (current - baseline) / |baseline|, where defined."""
        b, c = _finite(self.baseline), _finite(self.current)
        if b is None or c is None or b == 0:
            return None
        return (c - b) / abs(b)

    def describe(self) -> str:
        if self.kind == "worse":
            rel = self.change
            how = f"{100 * rel:+.1f} %" if rel is not None else "up from 0"
            return (f"{self.name}: {self.metric} {self.baseline:.6g} -> {self.current:.6g} "
                    f"({how}, tolerance {100 * (self.tolerance or 0):g} %)")
        if self.kind == "missing":
            return f"{self.name}: {self.metric} {self.baseline:.6g} -> none"
        if self.kind == "status":
            return f"{self.name}: status {self.baseline} -> {self.current}"
        if self.kind == "new":
            return f"{self.name}: not in the baseline"
        return f"{self.name}: in the baseline, not in this batch"

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "metric": self.metric,
                "baseline": self.baseline, "current": self.current, "change": self.change,
                "tolerance": self.tolerance, "regression": self.regression}


def parse_tolerances(values: Iterable[str], where: str = "--tolerance") -> tuple[float, dict[str, float]]:
    """``10%``, ``0.1`` (every metric) or ``METRIC=VALUE`` (one metric) -> (default, per metric).

    Raises
    ------
    ConfigError
        A value that is not a non-negative fraction, or an unknown metric name.
    """
    from insproc.units import parse_quantity

    default, per_metric = DEFAULT_TOLERANCE, {}
    for text in values:
        metric, sep, value = str(text).partition("=")
        if not sep:
            metric, value = "", metric
        metric = metric.strip()
        if metric and metric not in COMPARED_METRICS:
            import difflib

            near = difflib.get_close_matches(metric, COMPARED_METRICS, n=1)
            raise ConfigError(f"unknown metric {metric!r}", source=where,
                              hint=f"did you mean {near[0]!r}?" if near else
                              "metrics are " + ", ".join(COMPARED_METRICS))
        tol = parse_quantity(value.strip(), "1", "1", key=where)
        if not tol >= 0.0:
            raise ConfigError(f"tolerance {value.strip()!r} is negative", source=where)
        if metric:
            per_metric[metric] = tol
        else:
            default = tol
    return default, per_metric


def compare_with_baseline(rows: Sequence[Mapping[str, Any]], baseline: Sequence[Mapping[str, Any]],
                          *, tolerance: float = DEFAULT_TOLERANCE,
                          per_metric: Mapping[str, float] | None = None) -> list[Finding]:
    """Compare every log's metrics with the same log of an earlier batch.

    A metric is worse when ``current > baseline + tol * |baseline| + BASELINE_ATOL`` (all
    compared metrics are better when lower); a metric that was a number and is now none
    (a failed log, a reference that no longer overlaps) is missing.

    Parameters
    ----------
    rows, baseline : sequences of summary rows (:func:`summary_row`)
    tolerance : float
        Relative tolerance of every metric [-] (0.1 = 10 %).
    per_metric : mapping, optional
        Tolerances of single metrics, over ``tolerance``.

    Returns
    -------
    list of Finding
        In the order of ``rows``, then the baseline logs absent from ``rows``.
    """
    per_metric = dict(per_metric or {})
    before = {r.get("name"): r for r in baseline}
    names = set()
    findings: list[Finding] = []
    for row in rows:
        name = row.get("name")
        names.add(name)
        old = before.get(name)
        if old is None:
            findings.append(Finding(name, "new"))
            continue
        if old.get("status") == STATUS_OK and row.get("status") != STATUS_OK:
            findings.append(Finding(name, "status", baseline=old.get("status"),
                                    current=row.get("status")))
            continue
        for metric in COMPARED_METRICS:
            b, c = _finite(old.get(metric)), _finite(row.get(metric))
            if b is None:
                continue
            tol = per_metric.get(metric, tolerance)
            if c is None:
                findings.append(Finding(name, "missing", metric, b, None, tol))
            elif c > b + tol * abs(b) + BASELINE_ATOL:
                findings.append(Finding(name, "worse", metric, b, c, tol))
    for name in before:
        if name not in names:
            findings.append(Finding(name, "absent"))
    return findings


# ---------------------------------------------------------------------------------------------
# progress

class Progress:
    """Counts of a running batch: done, suspect, failed, remaining, and the throughput."""

    def __init__(self, total: int, reused: int = 0, clock: Callable[[], float] = time.perf_counter):
        self.total, self.reused = total, reused
        self.processed = self.failed = self.suspect = 0
        self._clock = clock
        self._t0 = clock()

    def add(self, status: str) -> None:
        self.processed += 1
        if status == STATUS_SUSPECT:
            self.suspect += 1
        elif status != STATUS_OK:
            self.failed += 1

    @property
    def done(self) -> int:
        return self.reused + self.processed

    @property
    def remaining(self) -> int:
        return self.total - self.done

    @property
    def elapsed_s(self) -> float:
        return self._clock() - self._t0

    @property
    def logs_per_min(self) -> float | None:
        t = self.elapsed_s
        return 60.0 * self.processed / t if self.processed and t > 0 else None

    def line(self) -> str:
        rate = self.logs_per_min
        eta = ""
        if rate and self.remaining:
            eta = f", about {60.0 * self.remaining / rate:.0f} s left"
        return (f"batch: {self.done}/{self.total} done ({self.reused} reused), "
                + (f"{self.suspect} suspect, " if self.suspect else "") + f"{self.failed} failed, "
                f"{self.remaining} remaining" + (f", {rate:.1f} logs/min" if rate else "") + eta)


# ---------------------------------------------------------------------------------------------
# engines

def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def init_worker() -> None:
    """Initialiser of a local worker process: one thread per numerical library."""
    os.environ.update(WORKER_ENV)


def execute(fn: Callable[[Any], dict], jobs: Sequence[Any], *, workers: int,
            scheduler: str | None = None,
            on_result: Callable[[Any, dict], None],
            on_failure: Callable[[Any, str], None]) -> None:
    """Run ``fn(job)`` for every job on local processes or a Dask cluster.

    Parameters
    ----------
    fn : callable
        A module-level function (workers import it by name) that returns a dict and raises
        only on failures of the engine itself.
    jobs : sequence
        Picklable job descriptions.
    workers : int
        Local worker processes (``processes`` and ``local``); ignored for a remote cluster.
    scheduler : str, optional
        None: local processes; ``"local"``: a Dask LocalCluster; ``"tcp://host:port"`` (or any
        Dask address): an existing cluster.
    on_result : callable(job, dict)
        Called in this process as each job completes, in completion order.
    on_failure : callable(job, message)
        Called for a job the engine could not run (its worker died, the cluster lost it).

    Raises
    ------
    ConfigError
        The scheduler cannot be reached.
    KeyboardInterrupt
        After cancelling the jobs not yet started and ending every worker (local processes,
        a LocalCluster): when it propagates, no worker of the batch is running.
    """
    if not jobs:
        return
    if scheduler is None:
        _run_processes(fn, jobs, workers, on_result, on_failure)
    else:
        _run_dask(fn, jobs, workers, scheduler, on_result, on_failure)


def _run_processes(fn, jobs, workers, on_result, on_failure) -> None:
    """Jobs on a pool of spawned processes.  When a worker process dies, the pool breaks: the
    jobs that had started and not finished are suspects, each run again alone in a fresh
    process (one that dies again is recorded as a failure), then the jobs not yet started go on
    in a fresh pool."""
    queue = list(jobs)
    while queue:
        suspects, rest = _pool_round(fn, queue, workers, on_result, on_failure)
        if not suspects and len(rest) == len(queue):  # no job could even start
            for job in rest:
                on_failure(job, "the worker processes could not start")
            return
        queue = rest
        for job in suspects:
            again, _ = _pool_round(fn, [job], 1, on_result, on_failure)
            if again:
                on_failure(job, "the worker process died while processing this log")


_started = None  # in a worker process: the queue on which each job announces its start


def _init_process(started, parent: int | None = None) -> None:
    """A pool worker: dies with the batch (insproc.pipeline.lifetime), leaves Ctrl-C to it (a
    terminal's SIGINT reaches the whole process group; the batch ends its workers itself)."""
    import signal

    from insproc.pipeline.lifetime import die_with_parent

    global _started
    die_with_parent(parent)
    if hasattr(os, "register_at_fork"):     # the report's forked child dies with its worker
        os.register_at_fork(after_in_child=die_with_parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _started = started
    init_worker()


class _sigint_ignored:
    """SIGINT ignored while worker processes are spawned (they inherit it; their own start-up
    would print a traceback); the main thread only."""

    def __enter__(self):
        import signal
        import threading

        self.previous = None
        if threading.current_thread() is threading.main_thread():
            self.previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        return self

    def __exit__(self, *exc) -> None:
        import signal

        if self.previous is not None:
            signal.signal(signal.SIGINT, self.previous)


#: Seconds a worker has to end after SIGTERM before it is killed.
STOP_GRACE_S = 5.0


def _stop_workers(processes) -> None:
    """SIGTERM to every worker, SIGKILL to those still there after :data:`STOP_GRACE_S`;
    returns when all have ended (so that none writes after the batch tidied up)."""
    for process in processes:
        try:
            process.terminate()
        except (OSError, ValueError, AttributeError):
            pass
    deadline = time.monotonic() + STOP_GRACE_S
    for process in processes:
        try:
            process.join(max(0.0, deadline - time.monotonic()))
            if process.is_alive():
                process.kill()
                process.join(STOP_GRACE_S)
        except (OSError, ValueError, AttributeError, AssertionError):
            pass


def _tracked(fn, token: int, job):
    """Run ``fn(job)`` in a worker process after announcing ``token`` to the parent."""
    if _started is not None:
        _started.put(token)
    return fn(job)


def _pool_round(fn, jobs, workers, on_result, on_failure) -> tuple[list, list]:
    """One pool over ``jobs``; returns (started and unfinished, not started) if it broke."""
    import concurrent.futures as cf
    import multiprocessing
    from concurrent.futures.process import BrokenProcessPool

    context = multiprocessing.get_context("spawn")
    started_q = context.SimpleQueue()
    with _sigint_ignored():     # the workers start with Ctrl-C ignored (a terminal's reaches them)
        pool = cf.ProcessPoolExecutor(max_workers=max(1, min(workers, len(jobs))),
                                      mp_context=context, initializer=_init_process,
                                      initargs=(started_q, os.getpid()))
        futures = {pool.submit(_tracked, fn, k, job): k for k, job in enumerate(jobs)}
    started: set[int] = set()
    finished: set[int] = set()
    broken = False
    try:
        for fut in cf.as_completed(futures):
            k = futures[fut]
            try:
                value = fut.result()
            except BrokenProcessPool:
                broken = True
                continue
            except Exception as exc:  # pickling and the like: the engine, not the log
                on_failure(jobs[k], f"{type(exc).__name__}: {exc}")
            else:
                on_result(jobs[k], value)
            finished.add(k)
    except BaseException:  # an interrupt: stop the workers now, their logs are lost
        from insproc.pipeline.lifetime import deferred_signals

        with deferred_signals():        # a second Ctrl-C must not leave workers behind
            _stop_workers(list((getattr(pool, "_processes", None) or {}).values()))
            pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=not broken, cancel_futures=True)
    if not broken:
        return [], []
    while not started_q.empty():
        started.add(started_q.get())
    suspects = [jobs[k] for k in sorted(started - finished)]
    rest = [jobs[k] for k in range(len(jobs)) if k not in started and k not in finished]
    return suspects, rest


#: Address schemes of a Dask scheduler (distributed.comm).
DASK_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


def check_scheduler(scheduler: str) -> None:
    """Refuse (ConfigError) a ``--scheduler`` that is neither ``local`` nor an address of a
    known scheme, before anything is started."""
    if scheduler == "local":
        return
    scheme, sep, rest = scheduler.partition("://")
    if not sep:
        raise ConfigError(f"{scheduler!r} is not a scheduler address", source="--scheduler",
                          hint="give 'local' or tcp://HOST:PORT")
    if scheme not in DASK_SCHEMES or not rest:
        raise ConfigError(f"{scheduler!r} is not a scheduler address (scheme {scheme!r})",
                          source="--scheduler",
                          hint="give 'local' or " + ", ".join(f"{k}://HOST:PORT" for k in DASK_SCHEMES[:4]))


def _run_dask(fn, jobs, workers, scheduler, on_result, on_failure) -> None:
    import logging

    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:  # pragma: no cover - a dependency
        raise ConfigError("the Dask engine needs the 'distributed' package", source="--scheduler",
                          hint="pip install distributed") from None

    check_scheduler(scheduler)
    quiet_logs = logging.getLogger().getEffectiveLevel() >= logging.WARNING
    dask_logger = logging.getLogger("distributed")
    dask_level = dask_logger.level
    if quiet_logs:  # the cluster's own chatter, unless -v asked for it
        dask_logger.setLevel(logging.ERROR)
    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR,
                                   env=dict(WORKER_ENV))
            client = Client(cluster, set_as_default=False)
        else:
            try:
                client = Client(scheduler, timeout="10s", set_as_default=False)
            except (OSError, TimeoutError, ValueError) as exc:
                raise ConfigError(f"cannot connect to the Dask scheduler {scheduler!r}: {exc}",
                                  source="--scheduler",
                                  hint="give tcp://HOST:PORT of a running scheduler, or 'local'") from None
    except BaseException:
        if cluster is not None:
            cluster.close()
        dask_logger.setLevel(dask_level)
        raise
    token = uuid.uuid4().hex[:8]
    interrupted = False
    try:
        futures = {}
        for k, job in enumerate(jobs):
            name = getattr(getattr(job, "spec", None), "name", str(k))
            fut = client.submit(fn, job, key=f"insproc-log-{name}-{token}-{k}", pure=False)
            futures[fut.key] = (fut, job)
        try:
            for fut in as_completed([f for f, _ in futures.values()], loop=client.loop):
                job = futures[fut.key][1]
                try:
                    value = fut.result()
                except Exception as exc:  # KilledWorker, a lost connection: the engine
                    on_failure(job, f"{type(exc).__name__}: {exc}".splitlines()[0])
                else:
                    on_result(job, value)
                fut.release()
        except BaseException:
            interrupted = True
            client.cancel([f for f, _ in futures.values()])
            raise
    finally:
        from insproc.pipeline.lifetime import deferred_signals

        with deferred_signals():    # the cluster's workers end before the batch does
            if interrupted:         # the cluster's complaints about its stopped work: none
                for name in [n for n in logging.root.manager.loggerDict if n.startswith("distributed")]:
                    logging.getLogger(name).setLevel(logging.CRITICAL + 1)
                dask_logger.setLevel(logging.CRITICAL + 1)
            client.close()
            if cluster is not None:
                cluster.close()
            dask_logger.setLevel(dask_level)
