"""One processing run: the only place that knows the order of the steps.

Current steps: select the time window, establish the initial state (configured, or from the
first GNSS fix through the lever arm), integrate the strapdown equations, decimate to the
output rate.  Knows nothing of files: inputs arrive as containers, results leave as a
:class:`RunResult`.
"""

from __future__ import annotations

import time as _time
from types import MappingProxyType
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Callable

import numpy as np

from insproc import earth
from insproc.attitude import euler_to_dcm
from insproc.errors import ConfigError, DataError
from insproc.integrity.physical import check_imu_samples, check_physical
from insproc.nav.mechanization import NavState, strapdown
from insproc.pipeline.clock import apply_imu_time_offset, velocity_latency
from insproc.pipeline.config import IMU_GRADES, RunConfig
from insproc.timeseries import GnssData, ImuData, MagData, Trajectory

if TYPE_CHECKING:  # pragma: no cover
    from insproc.estimation.forward import FilterSettings

__all__ = ["RunInputs", "RunResult", "run", "initial_state"]

#: A GNSS fix used for the initial position must lie this close to the first IMU epoch [s].
INIT_FIX_TOLERANCE = 1.0


@dataclass(frozen=True)
class RunInputs:
    """The loaded inputs of a run (SI, FRD body, NED)."""

    imu: ImuData
    gnss: GnssData | None = None
    mag: MagData | None = None
    #: wheel odometry (timeseries.OdometryData), used with odometry.enabled
    odometry: object = None
    #: findings of the readers (insproc.integrity.events.IntegrityEvent), e.g. records left out
    events: tuple = ()


@dataclass
class RunResult:
    """What a run produced: trajectory plus ``info`` (what was done) and ``stats`` (numbers).

    With the filter, ``epochs`` holds the estimated states at the filter epochs and
    ``innovations`` one row per measurement component (see estimation.forward).  With the
    smoother, ``trajectory`` and ``epochs`` are the smoothed ones and ``forward`` is the
    forward filter's trajectory.  ``integrity`` (see :func:`integrity_record`) holds the
    input and solution checks' events and the ``status`` function of the output epochs.
    ``forward_epochs``: with the smoother, the forward filter's epochs (for the forward
    solution's protection levels).  ``findings``: what a user must see of the run
    (:func:`integrity_record`): one IntegrityEvent per kind of left-out, bridged or erroneous
    input, and the guard's (insproc.integrity.guard) and solution checks' errors; any of
    severity ``error`` makes the run suspect.
    """

    trajectory: Trajectory
    info: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)
    epochs: dict | None = None
    innovations: dict | None = None
    forward: Trajectory | None = None
    integrity: dict | None = None
    forward_epochs: dict | None = None
    findings: list = field(default_factory=list)


def _antenna_to_body(L_a: float, lambda_a: float, h_a: float, C_b_n: np.ndarray,
                     l_ba_b: np.ndarray) -> tuple[float, float, float]:
    """IMU position from an antenna position and the lever arm (Groves book eq. 14.115 inverse)."""
    d_n = C_b_n @ l_ba_b
    R_N, R_E = earth.radii_of_curvature(L_a)
    L_b = L_a - d_n[0] / (R_N + h_a)
    lambda_b = lambda_a - d_n[1] / ((R_E + h_a) * np.cos(L_a))
    h_b = h_a + d_n[2]
    return float(L_b), float(lambda_b), float(h_b)


def initial_state(config: RunConfig, imu: ImuData, gnss: GnssData | None) -> tuple[NavState, dict]:
    """The navigation state at ``imu.time[0]`` and a record of where each part came from.

    Raises
    ------
    ConfigError
        When a part of the state is neither configured nor derivable from the inputs.
    """
    t0 = float(imu.time[0])
    cfg = config.init
    if cfg.euler is None:
        raise ConfigError(
            "initial attitude not given", source="init.attitude",
            hint="set init.attitude: [roll, pitch, yaw] in degrees, or --init-att R,P,Y")
    C_b_n = euler_to_dcm(np.asarray(cfg.euler))
    record: dict = {"time": t0, "attitude": "config"}

    fix = None
    if gnss is not None and len(gnss):
        k = int(np.argmin(np.abs(gnss.time - t0)))
        if abs(gnss.time[k] - t0) <= INIT_FIX_TOLERANCE:
            fix = k
    if cfg.has_position:
        L_b, lambda_b, h_b = cfg.L_b, cfg.lambda_b, cfg.h_b
        record["position"] = "config"
    elif fix is not None:
        L_b, lambda_b, h_b = _antenna_to_body(
            gnss.L_a[fix], gnss.lambda_a[fix], gnss.h_a[fix], C_b_n, np.asarray(config.l_ba_b))
        record["position"] = f"GNSS fix at t = {gnss.time[fix]:.3f} s through the lever arm"
    else:
        raise ConfigError(
            "initial position not given and no GNSS fix within "
            f"{INIT_FIX_TOLERANCE:g} s of the first IMU epoch (t = {t0:.3f} s)",
            source="init.position", hint="set init.position: [lat_deg, lon_deg, height_m] or --init-pos")
    if cfg.v_eb_n is not None:
        v_eb_n = np.asarray(cfg.v_eb_n, dtype=float)
        record["velocity"] = "config"
    elif fix is not None and gnss.v_ea_n is not None and np.all(np.isfinite(gnss.v_ea_n[fix])):
        v_eb_n = np.array(gnss.v_ea_n[fix], dtype=float)
        record["velocity"] = f"GNSS velocity at t = {gnss.time[fix]:.3f} s"
    else:
        v_eb_n = np.zeros(3)
        record["velocity"] = "zero (not configured, no GNSS velocity at the start)"
    state = NavState(time=t0, L_b=L_b, lambda_b=lambda_b, h_b=h_b, v_eb_n=v_eb_n, C_b_n=C_b_n)
    record.update(
        lat_deg=float(np.degrees(L_b)), lon_deg=float(np.degrees(lambda_b)), height_m=float(h_b),
        velocity_ned_m_s=[float(v) for v in v_eb_n],
        roll_pitch_yaw_deg=[float(np.degrees(a)) for a in cfg.euler],
    )
    return state, record


def _output_every(imu: ImuData, rate: float | None) -> tuple[int, float]:
    """Decimation factor for the requested output rate, and the rate it gives."""
    imu_rate = 1.0 / imu.sample_interval if len(imu) > 1 else float("nan")
    if rate is None or len(imu) < 2:
        return 1, imu_rate
    if rate > imu_rate * 1.0001:
        raise ConfigError(f"output rate {rate:g} Hz is above the IMU rate ({imu_rate:.6g} Hz)",
                          source="output.rate")
    every = max(1, int(round(imu_rate / rate)))
    return every, imu_rate / every


def run(
    config: RunConfig,
    inputs: RunInputs,
    *,
    on_progress: Callable[[int, int], None] | None = None,
    store=None,
    _autotune: dict | None = None,
    _segment: bool = False,
) -> RunResult:
    """Process one log.

    Parameters
    ----------
    config : RunConfig
    inputs : RunInputs
    on_progress : callable(done, total), optional
        Progress of the strapdown integration, in IMU intervals.
    store : optional
        Where the forward filter's per-epoch history goes (a history store, see
        estimation.history); default: in memory when the smoother runs, else none.
    _autotune : dict, optional
        Internal: the record of the earlier rounds of ``filter.autotune``
        (insproc.pipeline.autotune), when a round repeats the run with its tuned GNSS sigma.
    _segment : bool
        Internal: the run of one segment of a log with breaks (:func:`_run_segments`).

    Returns
    -------
    RunResult
    """
    timings: dict[str, float] = {}
    t_start = _time.perf_counter()
    if not _segment:                    # absurd time stamps out (insproc.integrity.timebase)
        inputs = _time_outliers(config, inputs)
    given = (config, inputs)            # as called: an autotune round may repeat the run
    # units, gravity, Earth rate, GNSS sigmas and overlap: refused here; a slow IMU a finding
    physical = tuple(physical_checks(config, inputs.imu, inputs.gnss, mag=inputs.mag))
    clock_imu, clock_record = apply_imu_time_offset(config, inputs.imu, inputs.gnss)
    if clock_record is not None:
        inputs = replace(inputs, imu=clock_imu)
        if store is not None:           # insproc smooth re-reads the log: the same shift
            store.meta["imu_time_offset_s"] = clock_record["applied_s"]
    imu = check_imu_samples(inputs.imu, start=config.start, end=config.end)
    inputs = replace(inputs, events=tuple(inputs.events) + physical)
    checks = None
    checked = inputs                    # what the input checks see (autotune repeats them)
    left_out: dict = {}                 # per input: [records, records left out]
    if config["integrity.input_checks"]:
        checks = input_checks(config, imu, inputs.gnss, inputs.mag, inputs.events)
        all_imu = imu
        imu, gnss_checked, mag_checked = _exclude(checks, imu, inputs.gnss, inputs.mag)
        left_out = _left_out(inputs.events, ("imu", all_imu, imu), ("gnss", inputs.gnss, gnss_checked),
                             ("mag", inputs.mag, mag_checked))
        if store is not None and len(imu) != len(all_imu):
            # insproc smooth re-reads the log: it leaves out the same samples
            store.meta["imu_excluded_times"] = np.setdiff1d(all_imu.time, imu.time).tolist()
        inputs = RunInputs(imu=inputs.imu, gnss=gnss_checked, mag=mag_checked,
                           odometry=inputs.odometry, events=inputs.events)
    starts = [] if _segment else _segment_starts(config, imu, inputs.events)
    if starts:                          # breaks the filter cannot bridge: one run per segment
        return _run_segments(config, inputs, imu, starts, checks, left_out, given[1].events,
                             on_progress)
    # GNSS outages (for evaluation) are removed first: neither the alignment nor the initial
    # state may use the epochs inside them
    gnss = inputs.gnss
    outage_record = []
    if gnss is not None and config["gnss.outages"]:
        keep = np.ones(len(gnss), bool)
        for a, b in config["gnss.outages"]:
            inside = (gnss.time >= a) & (gnss.time <= b)
            outage_record.append({"start": a, "end": b, "epochs_removed": int(inside.sum())})
            keep &= ~inside
        gnss = gnss.take(keep)
    alignment = None
    has_gnss = gnss is not None and len(gnss) > 0
    if config.init.euler is None and (has_gnss or config.init.has_position) and \
            (config.imu_grade is not None or config["imu.errors"]):
        config, imu, alignment = _align_from_log(config, imu, gnss if has_gnss else None, inputs.mag,
                                                 odometry=inputs.odometry)
    elif config.init.euler is None:
        lacks = [w for w, ok in (("no GNSS log (gnss.file) and no init.position for the latitude",
                                  has_gnss or config.init.has_position),
                                 ("no IMU noise model (imu.grade or imu.errors) for its sigmas",
                                  config.imu_grade is not None or config["imu.errors"])) if not ok]
        raise ConfigError("initial attitude not given, and the log cannot be aligned: "
                          + "; ".join(lacks), source="init.attitude",
                          hint="set " + " and ".join(["gnss.file" if "GNSS" in w else "imu.grade"
                                                      for w in lacks]) + ", or init.attitude")
    init, init_record = initial_state(config, imu, gnss)
    if clock_record is not None:
        init_record["imu_time_offset"] = clock_record
    v_latency, latency_record = velocity_latency(config, gnss)
    if latency_record is not None:
        init_record["gnss_velocity_latency"] = latency_record
        if v_latency != float(config["gnss.velocity_latency"] or 0.0):
            config = replace(config, values=MappingProxyType(
                {**config.values, "gnss.velocity_latency": v_latency}))
    if alignment is not None:
        init_record["attitude"] = "alignment (" + "; ".join(alignment["method"]) + ")"
        init_record["alignment"] = alignment
    every, out_rate = _output_every(imu, config.output_rate)
    timings["prepare_s"] = _time.perf_counter() - t_start
    use_filter = config["filter.enabled"]
    if use_filter is None:
        use_filter = (gnss is not None and len(gnss) > 0) or config["zupt.enabled"] or \
            config["nhc.enabled"] or (config["mag.heading"] and inputs.mag is not None)
    if use_filter:
        autotune = None
        if config["filter.autotune"]:
            from insproc.pipeline.autotune import MAX_ROUNDS, tune_config

            t0 = _time.perf_counter()
            kept = None if inputs.gnss is None else len(inputs.gnss)
            again, config, autotune = tune_config(given[0], config, imu, init, gnss, inputs.mag,
                                                  inputs.odometry, previous=_autotune,
                                                  gnss_epochs=kept)
            timings["autotune_s"] = _time.perf_counter() - t0
            # the input checks' GNSS outlier test uses the sigma: with the tuned one they may
            # keep other epochs; then the run is repeated from them (and searched again)
            if checks is not None and kept is not None and \
                    len(autotune["rounds"]) < MAX_ROUNDS and _gnss_kept(again, checked) != kept:
                return run(again, given[1], on_progress=on_progress, store=store,
                           _autotune=autotune)
        result = _run_filter(config, imu, init, init_record, gnss, inputs.mag, every, out_rate,
                             timings, outage_record, on_progress, store, odometry=inputs.odometry)
        if autotune is not None:
            result.info["autotune"] = autotune
        result.stats["inputs_left_out"] = left_out
        result.integrity = integrity_record(config, checks, result, imu, inputs.events)
        result.findings = result.integrity["findings"]
        return result
    if config["filter.autotune"]:
        raise ConfigError("autotune needs the Kalman filter, and this run has no aiding",
                          source="filter.autotune",
                          hint="give GNSS, or enable zupt, nhc or mag.heading")

    t1 = _time.perf_counter()
    traj = strapdown(imu, init, mechanization=config.mechanization,
                     coning_sculling=config.coning_sculling,
                     vertical_channel=config.vertical_channel, output_every=every,
                     on_progress=on_progress)
    timings["strapdown_s"] = _time.perf_counter() - t1

    info = {
        "mode": "INS only (strapdown from the initial state; no aiding applied)",
        "mechanization": config.mechanization,
        "coning_sculling": config.coning_sculling,
        "vertical_channel": config.vertical_channel,
        "imu_kind": imu.kind,
        "initial_state": init_record,
        "window": {"start": float(imu.time[0]), "end": float(imu.time[-1])},
    }
    stats = {
        "imu_samples": len(imu),
        "imu_rate_hz": 1.0 / imu.sample_interval,
        "gnss_epochs": 0 if inputs.gnss is None else len(inputs.gnss),
        "mag_samples": 0 if inputs.mag is None else len(inputs.mag),
        "output_epochs": len(traj),
        "output_rate_hz": out_rate,
        "duration_s": imu.duration,
        "epochs_per_s": (len(imu) - 1) / timings["strapdown_s"] if timings["strapdown_s"] > 0 else None,
        "timings": timings,
    }
    result = RunResult(trajectory=traj, info=info, stats={**stats, "inputs_left_out": left_out})
    result.integrity = integrity_record(config, checks, result, imu, inputs.events)
    result.findings = result.integrity["findings"]
    return result


#: Time-base events that are repairs, said one line each (insproc.integrity.timebase).
TIME_BASE_REPAIRS = ("time_wrap", "clock_reset", "time_break", "time_order")


def _time_outliers(config: RunConfig, inputs: RunInputs) -> RunInputs:
    """The inputs without the records whose time stamps are absurd (far outside the rest of
    their log; insproc.integrity.timebase.drop_time_outliers), each run of them an event."""
    from insproc.integrity.timebase import drop_time_outliers

    names = ("imu", "gnss", "mag", "odometry")
    logs, events = drop_time_outliers({k: getattr(inputs, k) for k in names},
                                      max_bridge=float(config["integrity.max_bridge"]))
    if not events:
        return inputs
    return replace(inputs, events=tuple(inputs.events) + tuple(events), **logs)


def _segment_starts(config: RunConfig, imu: ImuData, events) -> list[int]:
    """IMU samples that start a new segment: after a step forward longer than
    ``integrity.max_bridge``, or at a break of the time base that cannot be related (a
    ``time_break`` event of insproc.integrity.timebase)."""
    from insproc.integrity.timebase import segment_starts

    starts = set(int(k) for k in segment_starts(imu.time, float(config["integrity.max_bridge"])))
    for e in events:
        if e.type == "time_break" and e.sensor == "imu" and e.t_end is not None:
            k = int(np.searchsorted(imu.time, e.t_end - 1e-9))
            if 0 < k < len(imu):
                starts.add(k)
    return sorted(starts)


def _run_segments(config: RunConfig, inputs: RunInputs, imu: ImuData, starts: list[int], checks,
                  left_out: dict, reader_events, on_progress) -> RunResult:
    """A log with breaks of its time base processed as segments: each run on its own (the
    first from the configured initial state, the others re-aligned from the log), the
    results one trajectory with the breaks as gaps.  A segment that cannot be processed (too
    short to align) is left out: a ``segment`` finding of severity error."""
    from insproc.errors import AlignmentError, NumericalError
    from insproc.integrity.events import IntegrityEvent
    from insproc.pipeline.config import InitConfig

    values = {**config.values, "integrity.input_checks": False, "imu.time_offset": 0.0,
              "imu.estimate_time_offset": False}
    base = replace(config, values=MappingProxyType(values))
    bounds = [0, *starts, len(imu)]
    parts, lost, offsets = [], [], []
    first_error = None
    for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        seg = imu.take(slice(a, b))
        t0, t1 = float(seg.time[0]), float(seg.time[-1])

        def cut(data):
            return None if data is None else data.between(t0, t1)

        cfg = base if i == 0 else replace(base, init=InitConfig())
        try:
            if len(seg) < 2:
                raise DataError("fewer than two IMU samples")
            part = run(cfg, RunInputs(imu=seg, gnss=cut(inputs.gnss), mag=cut(inputs.mag),
                                      odometry=cut(inputs.odometry)),
                       on_progress=on_progress, _segment=True)
        except (DataError, ConfigError, AlignmentError, NumericalError, np.linalg.LinAlgError) as exc:
            first_error = first_error or exc
            lost.append(IntegrityEvent(
                sensor="imu", channel="time", t_start=t0, t_end=t1, type="segment",
                severity="error", action="excluded", samples=len(seg),
                detail=f"segment {i + 1} of {len(bounds) - 1} ({t0:.3f} .. {t1:.3f} s, {len(seg)} "
                       f"IMU samples) left out: it cannot be processed on its own "
                       f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})"))
            continue
        parts.append((i, part))
        offsets.append(a)
    if not parts:
        raise first_error
    result = _merged(parts, offsets)
    n = len(bounds) - 1
    result.stats["inputs_left_out"] = left_out
    result.stats["segments"] = {"count": n, "processed": len(parts), "left_out": n - len(parts)}
    result.info["segments"] = [
        {"segment": i + 1, "start": float(p.info["window"]["start"]),
         "end": float(p.info["window"]["end"]), "initial_state": p.info.get("initial_state")}
        for i, p in parts]
    if checks is not None:              # the gaps at the breaks are not bridged: segments
        cut = [(float(imu.time[k - 1]), float(imu.time[k])) for k in starts]
        checks = replace(checks, events=tuple(
            replace(e, action="flagged", detail=e.detail + "; not bridged: the run restarts "
                    "after it from a new alignment (a segment)")
            if e.sensor == "imu" and e.type == "gap" and e.action == "bridged" and any(
                e.t_start is not None and e.t_end is not None and e.t_start <= a + 1e-9
                and e.t_end >= b - 1e-9 for a, b in cut) else e for e in checks.events))
    result.integrity = integrity_record(config, checks, result, imu, reader_events)
    result.integrity["record"]["segments"] = result.stats["segments"]
    breaks = ", ".join(f"t={float(imu.time[k]):.3f} s" for k in starts)
    said = IntegrityEvent(
        sensor="imu", channel="time", t_start=float(imu.time[starts[0] - 1]),
        t_end=float(imu.time[starts[-1]]), type="segment", severity="error", action="flagged",
        samples=n, detail=f"the log is processed as {n} segments, each after a break of its time "
                          f"base re-aligned (breaks at {breaks}; integrity.max_bridge "
                          f"{float(config['integrity.max_bridge']):g} s); {len(parts)} processed")
    result.findings = [said, *lost, *result.integrity["findings"]]
    result.integrity["findings"] = result.findings
    result.integrity["record"]["guard"]["findings"] = [f.to_dict() for f in result.findings]
    return result


def _merged(parts: list, offsets: list[int]) -> RunResult:
    """One RunResult of the segments' (trajectories, epochs and innovations concatenated in
    time order; epoch indices counted over the whole IMU record)."""
    def whole(traj):
        return traj if traj is None or isinstance(traj, Trajectory) else traj.thin(traj.every)

    def joined(dicts, index_offsets=None):
        if any(d is None for d in dicts):
            return None
        out = {}
        for key, value in dicts[0].items():
            if isinstance(value, np.ndarray) and all(isinstance(d.get(key), np.ndarray) for d in dicts):
                arrays = [d[key] for d in dicts]
                if key == "index" and index_offsets is not None:
                    arrays = [a + o for a, o in zip(arrays, index_offsets)]
                try:
                    out[key] = np.concatenate(arrays)
                except ValueError:
                    out[key] = value
            else:
                out[key] = value
        return out

    results = [p for _, p in parts]
    first = results[0]
    forward = [whole(r.forward) for r in results]
    stats = dict(first.stats)
    for key in ("imu_samples", "gnss_epochs", "mag_samples"):
        stats[key] = sum(int(r.stats.get(key) or 0) for r in results)
    stats["timings"] = {k: sum(float((r.stats.get("timings") or {}).get(k) or 0.0) for r in results)
                        for k in (first.stats.get("timings") or {})}
    traj = Trajectory.concatenate([whole(r.trajectory) for r in results])
    stats["output_epochs"] = len(traj)
    if "final_bias" in results[-1].stats:           # the end of the log: the last segment's
        stats["final_bias"] = results[-1].stats["final_bias"]
    info = dict(first.info)
    info["window"] = {"start": float(traj.time[0]), "end": float(results[-1].info["window"]["end"])}
    return RunResult(
        trajectory=traj, info=info, stats=stats,
        epochs=joined([r.epochs for r in results], offsets),
        innovations=joined([r.innovations for r in results]),
        forward=None if any(f is None for f in forward) else Trajectory.concatenate(forward),
        forward_epochs=joined([r.forward_epochs for r in results], offsets))


def physical_checks(config: RunConfig, imu: ImuData | None, gnss: GnssData | None = None, *,
                    rows: dict | None = None, mag: MagData | None = None) -> list:
    """The physical checks of the inputs (insproc.integrity.physical.check_physical) with
    the run config's IMU spec and stationary detector: what ``run``, ``check`` and the other
    commands reading an IMU refuse (raised) or flag (returned) before any filtering."""
    from insproc.pipeline.align import stationary_samples

    try:
        spec = imu_spec(config) if config is not None else None
    except ConfigError:
        spec = None

    def rest(part: ImuData, gyro_threshold: float):
        return stationary_samples(config, part, gnss, gyro_threshold=gyro_threshold)

    return check_physical(config, imu, gnss, rows=rows, mag=mag, spec=spec,
                          rest=rest if config is not None else None)


def input_checks(config: RunConfig, imu: ImuData | None, gnss: GnssData | None,
                 mag: MagData | None, extra: tuple = ()):
    """The input checks of insproc.integrity.inputs on the loaded logs (in the IMU's sensor
    axes, where a range, a saturation or a stuck channel belongs to one sensor axis)."""
    from types import SimpleNamespace

    from insproc.integrity.inputs import check_inputs
    from insproc.pipeline.align import log_date

    C_s_b = np.asarray(getattr(config.imu.format, "C_s_b", np.eye(3)), dtype=float)
    imu_s = None if imu is None else SimpleNamespace(
        time=imu.time, gyro=imu.gyro @ C_s_b, accel=imu.accel @ C_s_b, kind=imu.kind,
        source=imu.source, frame="sensor")
    try:
        spec = imu_spec(config)
    except ConfigError:
        spec = None
    position = (config.init.L_b, config.init.lambda_b, config.init.h_b) \
        if config.init.has_position else None
    hard = None if config["mag.hard_iron"] is None else np.asarray(config["mag.hard_iron"], float)
    soft = None if config["mag.soft_iron"] is None else np.asarray(config["mag.soft_iron"], float)
    if imu is not None and gnss is not None and len(gnss):
        g = gnss.between(float(imu.time[0]) - 1.0, float(imu.time[-1]) + 1.0)
        gnss = g if len(g) else None
    return check_inputs(imu_s, gnss, mag, imu_spec=spec, position=position,
                        decimal_year=log_date(config, None if imu is None else imu.time)[0],
                        mag_hard_iron_b=hard, mag_soft_iron=soft,
                        gnss_sigma_scale=config["gnss.sigma_scale"],
                        gnss_default_sigma_r_n=config["gnss.sigma"],
                        gnss_default_sigma_v_n=config["gnss.velocity_sigma"],
                        extra_events=tuple(extra))


def _gnss_kept(config: RunConfig, inputs: RunInputs) -> int | None:
    """GNSS epochs the input checks keep with this config (None: no GNSS)."""
    if inputs.gnss is None:
        return None
    imu = inputs.imu.between(config.start, config.end)
    checks = input_checks(config, imu, inputs.gnss, inputs.mag, inputs.events)
    _, gnss, _ = _exclude(checks, imu, inputs.gnss, inputs.mag)
    return None if gnss is None else len(gnss)


def _left_out(reader_events, *logs) -> dict:
    """Per input ``(name, before, after)`` of the input checks: ``[records, left out]``, the
    records the reader left out of a repaired log (its ``repaired`` event) included."""
    out = {}
    for name, before, after in logs:
        if before is None:
            continue
        dropped = sum(e.samples for e in reader_events if e.type == "repaired" and e.sensor == name)
        n = len(before) + dropped
        out[name] = [n, n - (len(after) if after is not None else 0)]
    return out


def _exclude(checks, imu: ImuData, gnss: GnssData | None, mag: MagData | None):
    """The logs without the samples the input checks exclude (the strapdown bridges the IMU's)."""
    from insproc.integrity.inputs import exclusion_mask

    drop = exclusion_mask(checks.events, "imu", imu.time, np.hstack([imu.gyro, imu.accel]))
    if drop.any() and np.count_nonzero(~drop) >= 2:
        imu = imu.take(~drop)
    if gnss is not None and len(gnss):
        drop = exclusion_mask(checks.events, "gnss", gnss.time)
        if drop.any():
            gnss = gnss.take(~drop)
    if mag is not None and len(mag):
        drop = exclusion_mask(checks.events, "mag", mag.time)
        if drop.any():
            mag = mag.take(~drop)
    return imu, gnss, mag




def integrity_record(config: RunConfig, checks, result: RunResult, imu: ImuData,
                     reader_events: tuple = ()) -> dict:
    """Input and solution checks of a finished run (insproc.integrity): the content of
    integrity.json, and ``status`` (output times -> the status column's values).
    ``reader_events``: the readers' (RunInputs.events), which stand for the input checks'
    when those are off (integrity.input_checks: false)."""
    from insproc.integrity.events import events_summary, verdict
    from insproc.integrity.solution import (ENVELOPES, PLATFORM_ENVELOPES, STATUS_BITS, check_biases,
                                            check_covariance, check_envelope, check_nis_windows)

    # without the input checks, the readers' events still say what they left out
    events = list(checks.events) if checks is not None else list(reader_events)
    platform = PLATFORM_ENVELOPES.get(str(config.raw.get("platform")), "any")
    traj = result.trajectory
    if hasattr(traj, "thin"):
        traj = traj.thin(max(1, len(traj) // 50000) * traj.every)
    solution = check_envelope(traj.time, traj.v_eb_n, traj.h_b, platform=platform)
    _, w_b = imu.as_rates()
    rate = np.linalg.norm(w_b, axis=1)
    if np.any(rate > ENVELOPES[platform]["rate"]):
        solution += check_envelope(imu.time, np.zeros((len(imu), 3)), np.zeros(len(imu)),
                                   omega_ib_b=w_b, platform=platform)
    nis: dict = {}
    ep = result.epochs
    if ep is not None:
        try:
            spec = imu_spec(config)
            solution += check_biases(ep["time"], ep["b_a"], ep["b_g"], spec)
        except ConfigError:
            pass
        if "P_diag" in ep:
            solution += check_covariance(ep["time"], ep["P_diag"], ep.get("labels", ()))
        nis_events, nis = check_nis_windows(result.innovations or {})
        solution += nis_events
    inn = result.innovations or {}
    accepted = rejected = None
    if inn and len(inn.get("time", ())):
        kind = np.asarray(inn["type"]).astype(str)
        ok = np.asarray(inn["accepted"], dtype=bool)
        t_inn = np.asarray(inn["time"], dtype=float)
        gnss_kind = np.char.startswith(kind, "gnss")
        accepted = t_inn[gnss_kind & ok] if gnss_kind.any() else None
        rejected = t_inn[~ok]
    spans = {2: [(e.t_start, e.t_end) for e in events if e.action in ("excluded", "bridged")
                 and e.severity != "info" and e.t_start is not None and e.t_end is not None],
             8: [(e.t_start, e.t_end) for e in solution if e.type == "envelope"],
             16: [(e.t_start, e.t_end) for e in solution if e.type == "nis_window"]}
    interval = float(config["filter.interval"])
    status_inputs = {"gnss_accepted_time": None if accepted is None else accepted.tolist(),
                     "rejected_time": None if rejected is None else rejected.tolist(),
                     "filter_interval": interval,
                     "spans": {str(k): [list(w) for w in v] for k, v in spans.items()}}

    def status(t: np.ndarray) -> np.ndarray:
        return status_from(status_inputs, t)

    all_events = events + solution
    findings = run_findings(config, result, events, solution)
    protection = _protection(config, result)
    record = {
        "verdict": verdict(all_events),
        "input": checks.to_dict(max_per_kind=50) if checks is not None else None,
        "solution": events_summary(solution),
        "nis_windows": nis,
        "measurements": (result.stats.get("filter") or {}).get("measurements"),
        "status_bits": {str(k): v for k, v in STATUS_BITS.items()},
        "protection_levels": None if protection is None else protection["summary"],
        "guard": guard_record(config, findings),
    }
    return {"record": record, "status": status, "events": all_events, "findings": findings,
            "status_inputs": status_inputs,
            "protection": protection}


def guard_thresholds(config: RunConfig):
    """The guard's thresholds (integrity.guard_*) of a run config."""
    from insproc.integrity.guard import GuardThresholds

    return GuardThresholds(
        min_updates=int(config["integrity.guard_min_updates"]),
        rejected_share=config["integrity.guard_rejected_share"],
        nis_share=config["integrity.guard_nis_share"],
        sigma_too_small=config["integrity.guard_sigma_too_small"],
        sigma_too_large=config["integrity.guard_sigma_too_large"],
        bias_sigmas=config["integrity.guard_bias_sigmas"],
        bias_share=config["integrity.guard_bias_share"],
        scale_sigmas=config["integrity.guard_scale_sigmas"],
        smoother_sigmas=config["integrity.guard_smoother_sigmas"],
        smoother_share=config["integrity.guard_smoother_share"])


def run_findings(config: RunConfig, result: RunResult, input_events, solution_events) -> list:
    """What a user must see of a finished run: one event per kind of left-out, bridged or
    erroneous input (insproc.integrity.guard.input_summaries), one per kind of the solution
    checks' errors (envelope, covariance), and the guard's findings (integrity.guard)."""
    from insproc.integrity.guard import check_left_out, guard_findings, input_summaries

    findings = input_summaries(e for e in input_events if e.type not in TIME_BASE_REPAIRS)
    findings += [e for e in input_events if e.type in TIME_BASE_REPAIRS]   # each its own line
    alignment = (result.info.get("initial_state") or {}).get("alignment")
    if alignment is not None:           # an IMU on its side: the vehicle's attitude is not it
        from insproc.pipeline.align import tilt_findings

        findings += tilt_findings(alignment, config.raw.get("platform"),
                                  constrained=bool(config["nhc.enabled"] or config.raw.get("odometry")))
    findings += check_left_out(result.stats.get("inputs_left_out") or {}, input_events,
                               thresholds=guard_thresholds(config)) if config["integrity.guard"] else []
    findings += input_summaries(e for e in solution_events if e.severity == "error")
    if not config["integrity.guard"] or result.epochs is None:
        return findings
    from insproc.report.diagnostics import tuning_diagnostics

    inn = result.innovations or {}
    filt = result.stats.get("filter") or {}
    diagnostics = tuning_diagnostics(inn, measurements=filt.get("measurements")) \
        if len(inn.get("time", ())) else None
    try:
        spec = imu_spec(config)
    except ConfigError:
        spec = None
    separation = None
    fwd = result.forward_epochs
    if fwd is not None and "dr_forward_minus_smoothed_n" in result.epochs and "P_r_n" in fwd:
        separation = forward_separation(result.epochs, fwd)
    findings += guard_findings(
        measurements=filt.get("measurements"), innovations=inn, diagnostics=diagnostics,
        epochs=result.epochs, spec=spec, scale_cross_coupling=filt.get("scale_cross_coupling"),
        separation=separation, noise_floor=filt.get("noise_floor"), adaptive=filt.get("adaptive"),
        thresholds=guard_thresholds(config))
    return findings


def forward_separation(smoothed: dict, forward: dict):
    """``(time, dr_n, P_r_n_forward)`` of the guard's forward-smoothed test: the smoothed
    epochs' forward-minus-smoothed positions and the forward covariance at the same epochs."""
    t_s = np.asarray(smoothed["time"], dtype=float)
    t_f = np.asarray(forward["time"], dtype=float)
    if t_f.size == 0:
        return t_s[:0], np.zeros((0, 3)), np.zeros((0, 3, 3))
    k = np.clip(np.searchsorted(t_f, t_s), 0, t_f.size - 1)
    same = np.abs(t_f[k] - t_s) <= 1e-9 * np.maximum(1.0, np.abs(t_s))
    P = np.asarray(forward["P_r_n"], dtype=float)[k[same]]
    return t_s[same], np.asarray(smoothed["dr_forward_minus_smoothed_n"])[same], P


def guard_record(config: RunConfig, findings: list) -> dict:
    """The guard's part of integrity.json: the verdict (``ok`` or ``suspect``: a finding of
    severity error), the findings and the thresholds."""
    from dataclasses import asdict

    from insproc.integrity.guard import verdict_of

    return {"verdict": verdict_of(findings), "enabled": bool(config["integrity.guard"]),
            "findings": [f.to_dict() for f in findings],
            "thresholds": asdict(guard_thresholds(config))}


def _protection(config: RunConfig, result: RunResult) -> dict | None:
    """Protection levels of a filtered run (insproc.integrity.protection), or None.

    Returns ``inputs`` (JSON-safe: the GNSS fixes' covariance reductions, risk, gate; kept
    with a stored run for ``insproc smooth``), ``trajectory`` and ``forward`` (output times
    -> ``{"hpl", "vpl"}`` columns of the run's trajectory and of its forward solution, None
    without the smoother) and ``summary`` (for integrity.json).  The trajectory's levels use
    its own covariance: the smoothed one when it is the smoothed solution.
    """
    from insproc.estimation.forward import REACQUIRE_AFTER_S, FilterSettings
    from insproc.integrity import protection as pl

    fwd = result.forward_epochs if result.forward_epochs is not None else result.epochs
    if not config["integrity.protection_levels"] or fwd is None or "P_r_n_prior" not in fwd:
        return None
    gate = config["filter.gate"]
    fix_time, gated = pl.gnss_fixes(result.innovations or {}, float(fwd["time"][0]),
                                    gate_probability=gate,
                                    max_rejections=FilterSettings.max_rejections,
                                    reacquire_after=REACQUIRE_AFTER_S)
    inputs = pl.fix_record(fwd["time"], fwd["P_r_n"], fwd["P_r_n_prior"], fix_time, gated,
                           threshold=pl.gate_threshold(gate), risk=config["integrity.risk"])
    smoothed = result.forward is not None
    if smoothed and "P_r_n" not in (result.epochs or {}):
        return None
    columns = protection_columns(inputs, result.epochs if smoothed else fwd, smoothed=smoothed)
    forward = protection_columns(inputs, fwd, smoothed=False) if smoothed else None
    summary = protection_summary(inputs, result.epochs if smoothed else fwd,
                                 np.asarray(result.trajectory.time), smoothed=smoothed)
    return {"inputs": inputs, "trajectory": columns, "forward": forward, "summary": summary}


def protection_columns(inputs: dict, epochs: dict, *, smoothed: bool):
    """Output times -> ``{"hpl": ..., "vpl": ..., "_status": ...}`` (levels [m]; bits for the
    status column, :data:`insproc.integrity.solution.STATUS_BITS` 32) from the JSON-safe record of
    :func:`_protection` (kept in a smoother store, so that ``insproc smooth`` writes the same
    columns) and the solution's epochs (``time``, ``P_r_n``; forward: ``P_r_n_prior``)."""
    from insproc.integrity.protection import levels_at

    te = np.asarray(epochs["time"], dtype=float)
    P = np.asarray(epochs["P_r_n"], dtype=float)
    prior = None if smoothed else np.asarray(epochs["P_r_n_prior"], dtype=float)

    def columns(t: np.ndarray) -> dict:
        lv = levels_at(t, te, P, prior, inputs, smoothed=smoothed)
        # "_status": bits for the status column (32: the fault term was limited)
        return {"hpl": lv["hpl"], "vpl": lv["vpl"],
                "_status": np.where(lv["limited"], 32, 0).astype(np.int64)}

    return columns


#: Output times whose protection levels :func:`protection_summary` computes at a time.
PROTECTION_SUMMARY_STEP = 2**18


def protection_summary(inputs: dict, epochs: dict, t: np.ndarray, *, smoothed: bool) -> dict:
    """The protection levels at the output times ``t`` in numbers (integrity.json)."""
    from insproc.integrity.protection import levels_at

    prior = None if smoothed else epochs["P_r_n_prior"]
    step = PROTECTION_SUMMARY_STEP      # the levels are epoch-wise: the same in pieces
    parts = [levels_at(t[i:i + step], epochs["time"], epochs["P_r_n"], prior, inputs,
                       smoothed=smoothed) for i in range(0, max(int(t.size), 1), step)]
    lv = {k: np.concatenate([part[k] for part in parts])
          for k in ("hpl", "vpl", "sigma_h", "limited")}
    del parts
    fixes = inputs["fixes"]

    def spread(a):
        a = a[np.isfinite(a)]
        if not a.size:
            return {"median": None, "p95": None, "max": None}
        return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
                "max": float(a.max())}

    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = lv["hpl"] / lv["sigma_h"]
    n = int(t.size)
    return {"solution": "smoothed" if smoothed else "forward", "epochs": n,
            "risk_per_epoch": inputs["risk"], "gnss_fault_prior": inputs["fault_prior"],
            "fault_free_share": inputs["fault_free_share"],
            "fault_term_limit_sigma": inputs["max_sigma"], "gate_threshold": inputs["threshold"],
            "gnss_fixes": len(fixes["epoch"]),
            "ungated_fixes": int(len(fixes["gated"]) - sum(bool(g) for g in fixes["gated"])),
            "hpl_m": spread(lv["hpl"]), "vpl_m": spread(lv["vpl"]),
            "hpl_over_sigma_major": spread(ratio),
            "fault_term_limited_epochs": int(np.count_nonzero(lv["limited"])),
            "fault_term_limited_fraction": float(np.count_nonzero(lv["limited"]) / n) if n else None}


def status_from(inputs: dict, t: np.ndarray) -> np.ndarray:
    """The status column at times ``t`` from the JSON-safe inputs of :func:`integrity_record`
    (kept in a smoother store, so that ``insproc smooth`` writes the same column)."""
    from insproc.integrity.solution import status_bits

    acc, rej = inputs.get("gnss_accepted_time"), inputs.get("rejected_time")
    return status_bits(t, gnss_accepted_time=None if acc is None else np.asarray(acc, float),
                       rejected_time=None if rej is None else np.asarray(rej, float),
                       filter_interval=float(inputs.get("filter_interval", 0.1)),
                       spans={int(k): [tuple(w) for w in v]
                              for k, v in (inputs.get("spans") or {}).items()})


def _align_from_log(config: RunConfig, imu: ImuData, gnss: GnssData | None,
                    mag: MagData | None = None, odometry=None):
    """Initial attitude from the log when none is configured (alignment: automatic).

    pipeline.align.align: levelling over the stationary start, then gyrocompassing, the
    magnetic heading or the GNSS track heading carried back to the start; the run starts at
    the start of the log with the initial attitude sigmas raised to the alignment's.  When
    the heading is that of a later GNSS epoch (a log that does not start at rest, or a first
    track epoch too late to carry back) the run starts at that epoch, with position and
    velocity from its fix; roll and pitch levelled at the start of the log then get their
    sigma raised to 2 deg.
    """
    from dataclasses import replace

    from insproc.pipeline.align import align

    if config.init.has_position:
        L_b = config.init.L_b
    else:
        L_b = float(gnss.L_a[int(np.argmin(np.abs(gnss.time - imu.time[0])))])
    rec = align(config, imu, gnss, imu_spec(config), L_b, mag=mag, odometry=odometry)
    euler = tuple(float(np.radians(rec[k])) for k in ("roll_deg", "pitch_deg", "yaw_deg"))
    sig = list(config["init.sigma_attitude"])
    for i, key in enumerate(("sigma_roll_deg", "sigma_pitch_deg", "sigma_yaw_deg")):
        sig[i] = max(sig[i], float(np.radians(rec[key])))
    init = replace(config.init, euler=euler)
    if rec["yaw_time"] > float(imu.time[0]) + 1e-6:
        t_start = rec["yaw_time"]
        imu = imu.between(t_start, None)
        if gnss is not None and len(gnss) and \
                float(np.min(np.abs(gnss.time - t_start))) <= INIT_FIX_TOLERANCE:
            init = replace(init, L_b=None, lambda_b=None, h_b=None, v_eb_n=None)
        else:       # no fix there: the configured start position is the best there is
            rec["notes"].append(f"the run starts at t = {t_start:.3f} s with the configured "
                                "initial position and velocity (no GNSS fix there)")
        if rec["attitude_time"] < t_start - 1e-6:
            sig[0] = max(sig[0], float(np.radians(2.0)))
            sig[1] = max(sig[1], float(np.radians(2.0)))
        rec["run_starts_at"] = float(imu.time[0])
    values = dict(config.values)
    values["init.sigma_attitude"] = tuple(sig)
    from types import MappingProxyType

    return replace(config, init=init, values=MappingProxyType(values)), imu, rec


def filter_settings(config: RunConfig, spec) -> "FilterSettings":
    """The forward filter's settings from a run config (SI values)."""
    from insproc.attitude import euler_to_dcm
    from insproc.estimation.forward import FilterSettings
    from insproc.estimation.states import StateLayout

    layout = StateLayout.from_options(
        accel_scale=config["filter.accel_errors"], accel_cross_coupling=config["filter.accel_errors"],
        gyro_scale=config["filter.gyro_errors"], gyro_cross_coupling=config["filter.gyro_errors"],
        lever_arm=config["filter.lever_arm"], mounting=config["filter.mounting"],
        sideslip=config["filter.sideslip"], g_sensitivity=config["filter.g_sensitivity"],
        suspension_pitch=config["filter.suspension_pitch"])
    return FilterSettings(
        spec=spec,
        layout=layout,
        interval=config["filter.interval"],
        gate_probability=config["filter.gate"],
        l_ba_b=config.l_ba_b,
        gnss_position=config["gnss.position"],
        gnss_velocity=config["gnss.velocity"],
        gnss_sigma_r_n=config["gnss.sigma"],
        gnss_sigma_v_n=config["gnss.velocity_sigma"],
        gnss_sigma_scale=config["gnss.sigma_scale"],
        gnss_velocity_sigma_scale=config["gnss.velocity_sigma_scale"],
        platform=config.raw.get("platform"),
        noise_floor=config["filter.noise_floor"],
        adaptive=config["filter.adaptive"],
        adaptive_window=config["filter.adaptive_window"],
        adaptive_threshold=config["filter.adaptive_threshold"],
        adaptive_max_factor=config["filter.adaptive_max_factor"],
        init_sigma_r_n=config["init.sigma_position"],
        init_sigma_v_n=config["init.sigma_velocity"],
        init_sigma_euler=config["init.sigma_attitude"],
        init_sigma_mounting=config["filter.mounting_sigma"],
        zupt=config["zupt.enabled"],
        zaru=config["zupt.zaru"],
        zero_position=config["zupt.zero_position"],
        zupt_sigma=config["zupt.sigma"],
        zupt_max_speed=config["zupt.max_speed"],
        nhc=config["nhc.enabled"],
        nhc_sigma_lateral=config["nhc.sigma_lateral"],
        nhc_sigma_vertical=config["nhc.sigma_vertical"],
        nhc_yaw_rate_threshold=config["nhc.yaw_rate_threshold"],
        nhc_turn_sigma=config["nhc.turn_sigma"],
        nhc_min_speed=config["nhc.min_speed"],
        l_bv_b=config["nhc.lever_arm"],
        C_b_v=tuple(map(tuple, euler_to_dcm(np.asarray(config["nhc.mounting"])))),  # C_b_v, as the simulator mounts it
        mag_heading=config["mag.heading"],
        declination=config["mag.declination"],
        mag_sigma=config["mag.sigma"],
        hold_height=config.vertical_channel == "hold",
        noise_scale=config["filter.noise_scale"],
        vibration_noise=config["filter.vibration_noise"],
        gnss_velocity_latency=float(config["gnss.velocity_latency"] or 0.0),
        coning_sculling=config.coning_sculling,
        zaru_gyro_threshold=config["zupt.zaru_gyro_threshold"],
        pedestrian=_pedestrian_settings(config),
    )


def _pedestrian_settings(config: RunConfig):
    """The stance-phase constraints of a foot-mounted INS (pedestrian.*), or None when off."""
    from insproc.estimation.pedestrian import PedestrianSettings

    if config["pedestrian.heading"] == "off" and not config["pedestrian.height"]:
        return None
    return PedestrianSettings(
        heading=config["pedestrian.heading"], heading_sigma=config["pedestrian.heading_sigma"],
        straight_tolerance=config["pedestrian.straight_tolerance"],
        straight_strides=int(config["pedestrian.straight_strides"]),
        grid_directions=int(config["pedestrian.grid_directions"]),
        grid_offset=config["pedestrian.grid_offset"],
        grid_tolerance=config["pedestrian.grid_tolerance"], height=config["pedestrian.height"],
        height_sigma=config["pedestrian.height_sigma"],
        floor_tolerance=config["pedestrian.floor_tolerance"],
        min_stride=config["pedestrian.min_stride"])


def imu_spec(config: RunConfig):
    """The IMU error spec of the run: grade preset with imu.errors overrides."""
    from insproc.sensors.grades import spec_from_dict

    errors = dict(config["imu.errors"] or {})
    if config.imu_grade is not None and "grade" not in errors:
        errors["grade"] = config.imu_grade
    if "grade" not in errors and not errors:
        raise ConfigError("the filter needs the IMU's noise model", source="imu.grade",
                          hint="set imu.grade (" + ", ".join(IMU_GRADES) + ") or imu.errors")
    return spec_from_dict(errors, key="imu.errors")


def filter_setup(config: RunConfig, imu: ImuData, odometry=None, gnss=None, mag=None):
    """The IMU spec, the forward filter's settings, the odometry it uses (None: none; with
    pdr.aiding the PDR step speeds, calibrated on ``gnss``) and the stationary mask (None: no
    stationary updates) of a run."""
    from insproc.pipeline.align import stationary_samples

    if config.mechanization != "ned":
        raise ConfigError("the filter runs on the NED mechanization", source="nav.mechanization")
    spec = imu_spec(config)
    settings = filter_settings(config, spec)
    if config["pdr.aiding"]:
        if odometry is not None and len(odometry):
            raise ConfigError("pdr.aiding and wheel odometry both give the forward speed: "
                              "choose one", source="pdr.aiding")
        from insproc.pipeline.pdr import step_speeds

        odometry = step_speeds(config, imu, gnss, mag)
    use_odometry = config["odometry.enabled"]
    if use_odometry is None:
        use_odometry = odometry is not None and len(odometry) > 0
    if use_odometry and odometry is not None and len(odometry):
        from dataclasses import replace as _replace

        settings = _replace(settings, odometry=True, odometry_sigma=config["odometry.sigma"],
                            odometry_scale_factor=float(config["odometry.scale_factor"]),
                            odometry_sigma_scale=float(config["odometry.sigma_scale"]),
                            odometry_source="pdr" if config["pdr.aiding"] else "wheel")
        if config["odometry.estimate_scale_factor"]:
            settings = _replace(settings, layout=settings.layout.with_block("odometer_scale"),
                                init_sigma_odometer_scale=float(config["odometry.scale_factor_sigma"]))
    else:
        odometry = None
    stationary = None
    if settings.zupt or settings.zaru or settings.zero_position:
        stationary = stationary_samples(config, imu, gnss)
    return spec, settings, odometry, stationary


def _run_filter(config, imu, init, init_record, gnss, mag, every, out_rate, timings,
                outage_record, on_progress, store=None, odometry=None) -> RunResult:
    from insproc.estimation.forward import run_forward
    from insproc.estimation.history import MemoryStore

    spec, settings, odometry, stationary = filter_setup(config, imu, odometry, gnss, mag)
    smooth = config["smoother.method"] == "rts"
    if smooth and store is None:
        store = MemoryStore()
    if store is not None:
        store.meta.update({"layout": [list(b) for b in settings.layout.blocks],
                           "window": [float(imu.time[0]), float(imu.time[-1])],
                           "imu_samples": len(imu)})
    t1 = _time.perf_counter()
    res = run_forward(imu, init, settings, gnss=gnss, mag=mag, stationary=stationary,
                      on_progress=on_progress, store=store, keep_trajectory=not smooth,
                      odometry=odometry)
    timings["filter_s"] = _time.perf_counter() - t1
    traj = res.trajectory
    epochs = res.epochs
    forward = None
    smoother_stats = None
    if smooth:
        t2 = _time.perf_counter()
        epochs, traj, smoother_stats, forward = smooth_run(
            store, imu, settings.layout, coning_sculling=settings.coning_sculling,
            hold_height=settings.hold_height, every=every, forward_epochs=res.epochs,
            increments=res.increments)
        timings["smoother_s"] = _time.perf_counter() - t2
    elif every > 1:
        traj = traj.take(slice(0, None, every))
    mode = f"forward Kalman filter (closed-loop error state, {settings.layout.size} states)"
    if smooth:
        mode = "RTS-smoothed " + mode
    info = {
        "mode": mode,
        "states": list(settings.layout.labels),
        "mechanization": "ned",
        "imu_grade": spec.name,
        "coning_sculling": config.coning_sculling,
        "vertical_channel": config.vertical_channel,
        "imu_kind": imu.kind,
        "initial_state": init_record,
        "window": {"start": float(imu.time[0]), "end": float(imu.time[-1])},
        "aiding": {
            "gnss_position": bool(gnss is not None and settings.gnss_position),
            "gnss_velocity": bool(gnss is not None and settings.gnss_velocity and gnss.v_ea_n is not None),
            "zupt": settings.zupt, "zaru": settings.zaru, "zero_position": settings.zero_position,
            "nhc": settings.nhc, "mag_heading": settings.mag_heading,
            "odometry": bool(settings.odometry),
        },
        "gnss_outages": outage_record,
    }
    stats = {
        "imu_samples": len(imu),
        "imu_rate_hz": 1.0 / imu.sample_interval,
        "gnss_epochs": 0 if gnss is None else len(gnss),
        "mag_samples": 0 if mag is None else len(mag),
        "stationary_fraction": None if stationary is None else float(np.mean(stationary)),
        "output_epochs": len(traj),
        "output_rate_hz": out_rate,
        "duration_s": imu.duration,
        "epochs_per_s": (len(imu) - 1) / timings["filter_s"] if timings["filter_s"] > 0 else None,
        "filter": res.stats,
        "smoother": smoother_stats,
        "final_bias": {"accel_m_s2": [float(v) for v in res.epochs["b_a"][-1]],
                       "gyro_rad_s": [float(v) for v in res.epochs["b_g"][-1]]},
        "timings": timings,
    }
    return RunResult(trajectory=traj, info=info, stats=stats, epochs=epochs,
                     innovations=res.innovations, forward=forward,
                     forward_epochs=res.epochs if smooth else None)


def smooth_run(store, imu: ImuData, layout, *, coning_sculling: bool, hold_height: bool,
               every: int = 1, forward_epochs: dict | None = None, increments=None):
    """RTS backward pass over a filled store; the trajectories it gives are made on demand.

    ``imu`` is the record the forward filter ran on (the same window).  Returns the smoothed
    epochs (keys of ForwardResult.epochs), the smoothed trajectory and stats, and, with
    ``forward_epochs`` (the forward filter's epochs, for its sigmas), the forward trajectory
    re-created from the store.  Both trajectories are estimation.smoother.RenderedTrajectory:
    written chunk by chunk, so memory does not grow with the log.  ``increments``: those of
    the forward pass (ForwardResult.increments), computed here when None.
    """
    from insproc.estimation import smoother
    from insproc.nav.increments import compute_increments

    t0 = _time.perf_counter()
    ep = smoother.rts(store)
    t1 = _time.perf_counter()
    if ep.index[-1] != len(imu) - 1:
        raise DataError(f"the store's epochs end at IMU sample {ep.index[-1]}, the IMU record "
                        f"has {len(imu)} samples", source=imu.source)
    inc = increments
    if inc is None or len(inc) != len(imu) - 1:
        inc = compute_increments(imu, coning_sculling=coning_sculling)
    traj = smoother.RenderedTrajectory(imu.time, inc, ep, layout, hold_height=hold_height,
                                       every=every)
    forward = None
    if forward_epochs is not None:
        sig = tuple(forward_epochs[k] for k in ("sigma_r_n", "sigma_v_n", "sigma_euler"))
        forward = smoother.RenderedTrajectory(imu.time, inc, ep, layout, hold_height=hold_height,
                                              smoothed=False, sigmas=sig, every=every)
    epochs = smoother.epochs_table(ep, layout)
    # forward minus smoothed position at the epochs: the smoothed errors of the forward
    # nominal (estimation.smoother.smoothed_nominal), for the guard
    from insproc.estimation.history import NOMINAL
    from insproc.integrity.guard import forward_minus_smoothed_ned

    pos = ep.nominal[:, NOMINAL["pos"]]
    epochs["dr_forward_minus_smoothed_n"] = forward_minus_smoothed_ned(
        pos[:, 0], pos[:, 2], ep.delta[:, layout.slices["pos"]])
    stats = {"method": "rts", "epochs": int(ep.index.size), "backward_s": t1 - t0,
             **smoother.constant_states(ep, layout)}
    return epochs, traj, stats, forward


def guard_store_record(config: RunConfig, result: RunResult) -> dict | None:
    """What ``insproc smooth`` needs of the guard to test the smoothed solution of a stored
    forward run against it (:func:`smooth_findings`): the thresholds and the forward
    horizontal position covariance at the filter epochs (JSON-safe; None without them)."""
    from dataclasses import asdict

    ep = result.forward_epochs if result.forward_epochs is not None else result.epochs
    if ep is None or "P_r_n" not in ep:
        return None
    P = np.asarray(ep["P_r_n"], dtype=float)
    return {"enabled": bool(config["integrity.guard"]),
            "thresholds": asdict(guard_thresholds(config)),
            "forward": {"time": np.asarray(ep["time"], dtype=float).tolist(),
                        "P_nn_ne_ee": np.column_stack([P[:, 0, 0], P[:, 0, 1],
                                                       P[:, 1, 1]]).tolist()}}


def smooth_findings(record: dict | None, epochs: dict) -> list:
    """The guard's test of a smoothed solution against its stored forward run
    (integrity.guard.check_smoother_separation), from :func:`guard_store_record`'s record and
    the smoothed epochs of :func:`smooth_stored`.

    Raises
    ------
    DataError
        A record that is not one.
    """
    from insproc.integrity.guard import GuardThresholds, check_smoother_separation

    if record is None or "dr_forward_minus_smoothed_n" not in epochs:
        return []
    try:
        if not record["enabled"]:
            return []
        thresholds = GuardThresholds.from_mapping(record["thresholds"])
        t = np.asarray(record["forward"]["time"], dtype=np.float64).ravel()
        c = np.asarray(record["forward"]["P_nn_ne_ee"], dtype=np.float64).reshape(t.size, 3)
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"invalid guard record in the store description ({exc})",
                        source="store.json") from None
    P = np.empty((t.size, 2, 2))
    P[:, 0, 0], P[:, 0, 1], P[:, 1, 0], P[:, 1, 1] = c[:, 0], c[:, 1], c[:, 1], c[:, 2]
    time, dr, P = forward_separation(epochs, {"time": t, "P_r_n": P})
    return check_smoother_separation(time, dr, P, thresholds=thresholds)


def smooth_stored(store, imu: ImuData) -> tuple[dict, Trajectory, dict]:
    """Smooth a stored forward run (insproc smooth): the layout and strapdown options come
    from the store's description, the IMU record is cut to the window the run used."""
    from insproc.estimation.states import StateLayout

    meta = store.meta
    try:
        layout = StateLayout(tuple((str(n), int(m)) for n, m in meta["layout"]))
        t0, t1 = (float(v) for v in meta["window"])
        coning, hold = bool(meta["coning_sculling"]), bool(meta["hold_height"])
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"store description incomplete or invalid ({exc})", source="store.json") from None
    if layout.size != store.n_states:
        raise DataError(f"store layout has {layout.size} states, its arrays {store.n_states}",
                        source="store.json")
    shift = float(meta.get("imu_time_offset_s") or 0.0)
    if shift != 0.0:
        imu = replace(imu, time=np.asarray(imu.time, dtype=float) + shift)
    imu = imu.between(t0, t1)
    gone = meta.get("imu_excluded_times")
    if gone is not None:
        try:
            gone = np.asarray(gone, dtype=np.float64).ravel()
        except (TypeError, ValueError):
            raise DataError("invalid imu_excluded_times in the store description",
                            source="store.json") from None
        imu = imu.take(~np.isin(imu.time, gone))
    if len(imu) != meta.get("imu_samples"):
        raise DataError(f"the IMU log has {len(imu)} samples in the run's window, the run had "
                        f"{meta.get('imu_samples')}", source=imu.source)
    epochs, traj, stats, _ = smooth_run(store, imu, layout, coning_sculling=coning,
                                        hold_height=hold)
    return epochs, traj, stats
