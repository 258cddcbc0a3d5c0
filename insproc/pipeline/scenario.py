"""Simulation scenarios: YAML dict -> validated, SI :class:`Scenario`, and running one.

A scenario describes a trajectory as a start state and a list of motion segments, the
platform (which sets how the attitude follows the motion), and the sensors to simulate with
their errors.  Every value may carry units (``15 m/s``, ``90 deg``, ``0.02 m``); unknown keys
are errors that name the key path and the nearest valid key.  See ``configs/scenarios/``.

::

    name: car-15min
    seed: 1
    start: {time: 0 s, position: [51.5, -0.1, 50], heading: 30 deg, speed: 0 m/s}
    platform: car
    imu: {rate: 200 Hz, kind: increment, grade: tactical}
    gnss: {rate: 1 Hz, lever_arm: [0.5, 0, -1], sigma: 0.02 m, outages: [[300, 360]]}
    mag: {rate: 10 Hz, declination: 2 deg, inclination: 66 deg, intensity: 48 uT}
    odometry: {rate: 10 Hz, sigma: 0.05 m/s, scale_factor: 0}   # wheel speed (odometry.csv)
    segments:
      - stationary: {duration: 60 s}
      - accelerate: {speed: 15 m/s, acceleration: 1.5 m/s^2}
      - turn: {angle: 90 deg, rate: 10 deg/s}
      - stop: {acceleration: 2 m/s^2}

A pedestrian scenario may add a ``gait`` block (platform ``pedestrian``): the IMU is then
body-worn (``mount: body``), on the right foot (``mount: foot``) or a phone in the hand or a
pocket (``mount: texting | swinging | pocket``) of a walker whose steps the simulator times
(:mod:`insproc.sensors.gait`); the segments ``walk``, ``run``, ``stairs`` and ``stand``
change the gait, and the true steps come back in ``SimulationResult.steps``::

    platform: pedestrian
    gait: {mount: foot, step_length: 0.72 m, step_frequency: 1.85 Hz, cadence_variation: 3 %}
    segments:
      - stationary: {duration: 20 s}
      - walk: {duration: 60 s}
      - turn: {angle: 90 deg, rate: 45 deg/s}
      - stairs: {height: 3 m, step_height: 0.17 m}
      - walk: {steps: 40, step_length: 0.8 m, step_frequency: 2 Hz}
      - stand: {duration: 10 s}
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from insproc.errors import ConfigError
from insproc.sensors.gait import MOUNTS, GaitSpec, StepTruth
from insproc.sensors.simulate import (
    PLATFORMS, SEGMENT_TYPES, AttitudeModel, GnssSimSpec, MagSimSpec, OdometrySimSpec, Segment,
    build_gait_profile, build_profile, simulate_gnss, simulate_imu, simulate_mag, simulate_odometry,
)
from insproc.timeseries import GnssData, ImuData, MagData, OdometryData, Trajectory
from insproc.units import DEG, parse_quantity, parse_vector

__all__ = ["Scenario", "resolve_scenario", "run_scenario", "SimulationResult"]


@dataclass(frozen=True)
class Scenario:
    """A validated scenario in SI units (see the module docstring for the YAML form)."""

    name: str
    seed: int
    t0: float
    L0: float
    lambda0: float
    h0: float
    heading0: float
    speed0: float
    segments: tuple[Segment, ...]
    attitude: AttitudeModel
    imu_rate: float
    imu_kind: str
    imu_errors: dict | None       # grade name and overrides, parsed by sensors.grades
    gnss: GnssSimSpec | None
    gnss_outlier_count: int
    gnss_outlier_magnitude: float
    mag: MagSimSpec | None
    gait: GaitSpec | None = None
    raw: dict = field(default_factory=dict, compare=False)
    odometry: OdometrySimSpec | None = None


@dataclass
class SimulationResult:
    """What a simulation gives: truth, sensor logs, the record of what was injected and, for a
    walk with a gait, the true steps (times, lengths, kinds; the foot's stance intervals)."""

    truth: Trajectory
    imu: ImuData
    gnss: GnssData | None
    mag: MagData | None
    record: dict
    steps: StepTruth | None = None
    odometry: OdometryData | None = None


def _nearest(key: str, options) -> str | None:
    m = difflib.get_close_matches(key, list(options), n=1, cutoff=0.5)
    return m[0] if m else None


def _check_keys(d: Any, allowed, path: str) -> dict:
    if d is None:
        return {}
    if not isinstance(d, dict):
        raise ConfigError("expected a mapping", source=path or None)
    for k in d:
        if k not in allowed:
            near = _nearest(str(k), allowed)
            full = f"{path}.{k}" if path else str(k)
            raise ConfigError(f"unknown key '{full}'", source=full,
                              hint=f"did you mean '{near}'?" if near else "keys are " + ", ".join(allowed))
    return d


#: Largest simulated log: the simulator holds about 1.6 kB per IMU sample (truth, sub-steps,
#: sensor outputs) at once, so 5 million samples (7 h at 200 Hz) need about 8 GB.
MAX_IMU_SAMPLES = 5_000_000
#: Upper bounds of the scenario's quantities (beyond any real sensor or drive; they keep a
#: typing error such as ``1e8 s`` from asking for terabytes before any check can run).
MOST = {"duration": 1e6, "rate_Hz": {"imu": 10_000.0, "gnss": 100.0, "mag": 1000.0,
                                     "odometry": 1000.0}, "count": 1_000_000}


def _q(d: dict, key: str, path: str, expect: str, default=None, positive=False, nonneg=False,
       most: float | None = None):
    value = d.get(key, default)
    if value is None:
        return None
    full = f"{path}.{key}"
    x = parse_quantity(value, expect=expect, default_unit=expect, key=full)
    if not np.isfinite(x):
        raise ConfigError(f"must be a finite number, got {value!r}", source=full)
    if most is not None and x > most:
        raise ConfigError(f"{value!r} is beyond the largest the simulator takes "
                          f"({most:g} {expect})", source=full)
    if positive and not x > 0:
        raise ConfigError(f"must be > 0, got {value!r}", source=full)
    if nonneg and x < 0:
        raise ConfigError(f"must be >= 0, got {value!r}", source=full)
    return x


def _v(d: dict, key: str, path: str, expect: str, default=None, length=3):
    value = d.get(key, default)
    if value is None:
        return None
    return tuple(float(x) for x in parse_vector(value, expect=expect, default_unit=expect,
                                                 key=f"{path}.{key}", length=length))


def _vec_or_scalar(d: dict, key: str, path: str, expect: str, default=None):
    value = d.get(key, default)
    if value is None:
        return None
    if isinstance(value, (int, float)) or (isinstance(value, str) and "," not in value
                                           and not value.strip().startswith("[")):
        x = parse_quantity(value, expect=expect, default_unit=expect, key=f"{path}.{key}")
        return (x, x, x)
    return _v(d, key, path, expect)


SEGMENT_KEYS = {
    "stationary": ("duration",),
    "cruise": ("duration",),
    "accelerate": ("speed", "acceleration", "duration"),
    "stop": ("acceleration", "duration"),
    "turn": ("angle", "rate", "radius", "transition"),
    "climb": ("height", "rate", "transition"),
    "figure_of_eight": ("rate", "radius", "loops", "transition"),
    "walk": ("duration", "steps", "step_length", "step_frequency", "transition"),
    "run": ("duration", "steps", "step_length", "step_frequency", "transition"),
    "stairs": ("height", "steps", "step_height", "step_length", "step_frequency", "transition"),
    "stand": ("duration", "transition"),
}
#: gait keys: (unit, default from GaitSpec)
GAIT_KEYS = {
    "step_length": "m", "step_frequency": "Hz", "cadence_variation": "1",
    "length_variation": "1", "length_cadence_slope": "1", "bounce": "1/m", "stair_bounce": "m",
    "surge": "m", "lateral": "m", "roll_sway": "deg", "pitch_sway": "deg", "yaw_sway": "deg",
    "stance_fraction": "1", "run_stance_fraction": "1", "stair_stance_fraction": "1",
    "foot_lift": "m", "foot_pitch": "deg", "foot_offset": "m",
    "arm_swing": "deg", "thigh_swing": "deg", "device_yaw": "deg",
}


def _segment(item: Any, i: int) -> Segment:
    path = f"segments[{i}]"
    if not isinstance(item, dict) or len(item) != 1:
        raise ConfigError("each segment is a one-key mapping such as {turn: {angle: 90 deg, rate: 10 deg/s}}",
                          source=path)
    (kind, params), = item.items()
    if kind not in SEGMENT_TYPES:
        near = _nearest(str(kind), SEGMENT_TYPES)
        raise ConfigError(f"unknown segment type '{kind}'", source=path,
                          hint=f"did you mean '{near}'?" if near else "types are " + ", ".join(SEGMENT_TYPES))
    p = f"{path}.{kind}"
    params = _check_keys(params or {}, SEGMENT_KEYS[kind], p)
    rate_unit = "m/s" if kind == "climb" else "rad/s"
    loops = params.get("loops", 1)
    if not isinstance(loops, int) or isinstance(loops, bool) or not 1 <= loops <= MOST["count"]:
        raise ConfigError(f"loops must be a whole number >= 1, got {loops!r}", source=f"{p}.loops")
    steps = params.get("steps")
    if steps is not None and (not isinstance(steps, int) or isinstance(steps, bool)
                              or not 1 <= steps <= MOST["count"]):
        raise ConfigError(f"steps must be a whole number >= 1, got {steps!r}", source=f"{p}.steps")
    return Segment(
        type=kind,
        duration=_q(params, "duration", p, "s", positive=True, most=MOST["duration"]),
        speed=_q(params, "speed", p, "m/s", nonneg=True),
        acceleration=_q(params, "acceleration", p, "m/s^2", positive=True),
        angle=_q(params, "angle", p, "deg") if "angle" in params else None,
        rate=_q(params, "rate", p, rate_unit, positive=True),
        radius=_q(params, "radius", p, "m", positive=True),
        height=_q(params, "height", p, "m"),
        transition=_q(params, "transition", p, "s", default=1.0, positive=True),
        loops=loops,
        step_length=_q(params, "step_length", p, "m", positive=True),
        step_frequency=_q(params, "step_frequency", p, "Hz", positive=True),
        step_height=_q(params, "step_height", p, "m") if "step_height" in params else None,
        steps=steps,
    )


TOP_KEYS = ("name", "seed", "start", "platform", "attitude_model", "gait", "imu", "gnss", "mag",
            "odometry", "segments")


def _gait(data: Any, platform: str) -> GaitSpec | None:
    """The ``gait`` block -> GaitSpec (SI)."""
    if data is None:
        return None
    g = _check_keys(data, ("mount",) + tuple(GAIT_KEYS), "gait")
    if platform != "pedestrian":
        raise ConfigError("a gait needs platform: pedestrian", source="gait")
    mount = g.get("mount", "body")
    if mount not in MOUNTS:
        raise ConfigError(f"mount must be one of {', '.join(MOUNTS)}, got {mount!r}",
                          source="gait.mount")
    values = {}
    for key, unit in GAIT_KEYS.items():
        if key in g:
            values[key] = _q(g, key, "gait", unit)
    try:
        return GaitSpec(mount=mount, **values)
    except ValueError as exc:
        raise ConfigError(str(exc), source="gait") from None


def resolve_scenario(data: dict) -> Scenario:
    """Validate a scenario dict (from YAML) and convert it to SI.

    Raises
    ------
    ConfigError
        With the key path (``segments[3].turn.rate``) as source.
    """
    data = _check_keys(data, TOP_KEYS, "")
    name = str(data.get("name", "scenario"))
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ConfigError(f"seed must be a whole number >= 0, got {seed!r}", source="seed")
    start = _check_keys(data.get("start"), ("time", "position", "heading", "speed"), "start")
    pos = parse_vector(start.get("position", [45.0, 0.0, 0.0]), expect="1", default_unit="1",
                       key="start.position", length=3)
    if not -90 < pos[0] < 90:
        raise ConfigError(f"latitude {pos[0]:g} deg must be inside (-90, 90)", source="start.position")
    platform = data.get("platform", "car")
    if platform not in PLATFORMS:
        raise ConfigError(f"unknown platform {platform!r}", source="platform",
                          hint="platforms are " + ", ".join(PLATFORMS))
    am = _check_keys(data.get("attitude_model"), (
        "roll_per_lat_accel", "pitch_per_long_accel", "sideslip_per_lat_accel", "angle_of_attack",
        "wave_roll", "wave_pitch", "wave_period", "mounting"), "attitude_model")
    base = AttitudeModel(platform=platform)
    per_acc = "rad/(m/s^2)"
    attitude = AttitudeModel(
        platform=platform,
        roll_per_lat_accel=_q(am, "roll_per_lat_accel", "attitude_model", per_acc, base.roll_per_lat_accel),
        pitch_per_long_accel=_q(am, "pitch_per_long_accel", "attitude_model", per_acc, base.pitch_per_long_accel),
        sideslip_per_lat_accel=_q(am, "sideslip_per_lat_accel", "attitude_model", per_acc,
                                  base.sideslip_per_lat_accel),
        angle_of_attack=_q(am, "angle_of_attack", "attitude_model", "rad", base.angle_of_attack),
        wave_roll=_q(am, "wave_roll", "attitude_model", "rad", base.wave_roll),
        wave_pitch=_q(am, "wave_pitch", "attitude_model", "rad", base.wave_pitch),
        wave_period=_q(am, "wave_period", "attitude_model", "s", base.wave_period, positive=True),
        mounting=_v(am, "mounting", "attitude_model", "deg", default=[0.0, 0.0, 0.0]),
    )

    imu = _check_keys(data.get("imu"), ("rate", "kind", "grade", "errors"), "imu")
    kind = imu.get("kind", "increment")
    if kind not in ("increment", "rate"):
        raise ConfigError(f"kind must be increment or rate, got {kind!r}", source="imu.kind")
    grade = imu.get("grade", "none")
    errors = None
    if grade not in (None, "none") or imu.get("errors"):
        errors = {"grade": None if grade in (None, "none") else grade, "overrides": imu.get("errors") or {}}

    gnss = None
    count, magnitude = 0, 0.0
    if data.get("gnss") is not None:
        g = _check_keys(data["gnss"], ("rate", "time_offset", "lever_arm", "sigma", "velocity_sigma",
                                       "velocity", "outages", "outliers", "fix", "num_sats"), "gnss")
        outages = []
        for i, w in enumerate(g.get("outages") or []):
            key = f"gnss.outages[{i}]"
            if not isinstance(w, (list, tuple)) or len(w) != 2:
                raise ConfigError("an outage is [start, end]", source=key)
            a = parse_quantity(w[0], "s", "s", key)
            b = parse_quantity(w[1], "s", "s", key)
            if b <= a:
                raise ConfigError("outage end is not after its start", source=key)
            outages.append((a, b))
        outliers = []
        out = g.get("outliers") or []
        if isinstance(out, dict):
            o = _check_keys(out, ("count", "magnitude"), "gnss.outliers")
            count = o.get("count", 0)
            if not isinstance(count, int) or count < 0:
                raise ConfigError("count must be a whole number >= 0", source="gnss.outliers.count")
            magnitude = _q(o, "magnitude", "gnss.outliers", "m", default=50.0, positive=True)
        else:
            for i, item in enumerate(out):
                p = f"gnss.outliers[{i}]"
                item = _check_keys(item, ("time", "offset"), p)
                outliers.append((_q(item, "time", p, "s"), _v(item, "offset", p, "m")))
        fix = g.get("fix", 4)
        if fix not in (0, 1, 2, 4, 5):
            raise ConfigError(f"fix must be 0, 1, 2, 4 or 5, got {fix!r}", source="gnss.fix")
        gnss = GnssSimSpec(
            rate=_q(g, "rate", "gnss", "Hz", 1.0, positive=True, most=MOST["rate_Hz"]["gnss"]),
            time_offset=_q(g, "time_offset", "gnss", "s", 0.0),
            l_ba_b=_v(g, "lever_arm", "gnss", "m", default=[0.0, 0.0, 0.0]),
            sigma_r_n=_vec_or_scalar(g, "sigma", "gnss", "m", default=0.02),
            sigma_v_n=_vec_or_scalar(g, "velocity_sigma", "gnss", "m/s", default=0.02),
            outages=tuple(outages),
            outliers=tuple(outliers),
            fix=fix,
            num_sats=int(g.get("num_sats", 12)),
            velocity=bool(g.get("velocity", True)),
        )
    mag = None
    if data.get("mag") is not None:
        m = _check_keys(data["mag"], ("rate", "declination", "inclination", "intensity", "hard_iron",
                                      "soft_iron", "noise", "anomalies"), "mag")
        anomalies = []
        for i, item in enumerate(m.get("anomalies") or []):
            p = f"mag.anomalies[{i}]"
            item = _check_keys(item, ("start", "end", "field"), p)
            anomalies.append((_q(item, "start", p, "s"), _q(item, "end", p, "s"), _v(item, "field", p, "uT")))
        soft = m.get("soft_iron", [[0, 0, 0], [0, 0, 0], [0, 0, 0]])
        try:
            soft_arr = np.asarray(soft, dtype=float).reshape(3, 3)
        except (TypeError, ValueError):
            raise ConfigError("soft_iron is a 3x3 matrix of numbers", source="mag.soft_iron") from None
        mag = MagSimSpec(
            rate=_q(m, "rate", "mag", "Hz", 10.0, positive=True, most=MOST["rate_Hz"]["mag"]),
            declination=_q(m, "declination", "mag", "deg", 0.0),
            inclination=_q(m, "inclination", "mag", "deg", 60.0),
            intensity=_q(m, "intensity", "mag", "uT", 50.0, positive=True),
            hard_iron=_v(m, "hard_iron", "mag", "uT", default=[0.0, 0.0, 0.0]),
            soft_iron=tuple(map(tuple, soft_arr)),
            noise=_q(m, "noise", "mag", "uT", 0.1, nonneg=True),
            anomalies=tuple(anomalies),
        )
    odometry = None
    if data.get("odometry") is not None:
        o = _check_keys(data["odometry"], ("rate", "sigma", "scale_factor"), "odometry")
        odometry = OdometrySimSpec(
            rate=_q(o, "rate", "odometry", "Hz", 10.0, positive=True,
                    most=MOST["rate_Hz"]["odometry"]),
            sigma=_q(o, "sigma", "odometry", "m/s", 0.05, nonneg=True),
            scale_factor=_q(o, "scale_factor", "odometry", "1", 0.0),
        )
    gait = _gait(data.get("gait"), platform)
    segs = data.get("segments")
    if not isinstance(segs, list) or not segs:
        raise ConfigError("a scenario needs a non-empty list of segments", source="segments")
    segments = tuple(_segment(item, i) for i, item in enumerate(segs))
    scen = Scenario(
        name=name, seed=seed,
        t0=_q(start, "time", "start", "s", 0.0),
        L0=float(pos[0]) * DEG, lambda0=float(pos[1]) * DEG, h0=float(pos[2]),
        heading0=_q(start, "heading", "start", "deg", 0.0),
        speed0=_q(start, "speed", "start", "m/s", 0.0, nonneg=True),
        segments=segments, attitude=attitude,
        imu_rate=_q(imu, "rate", "imu", "Hz", 100.0, positive=True, most=MOST["rate_Hz"]["imu"]),
        imu_kind=kind, imu_errors=errors, gnss=gnss, gnss_outlier_count=count,
        gnss_outlier_magnitude=magnitude, mag=mag, gait=gait, raw=data, odometry=odometry,
    )
    try:
        if gait is not None:
            if scen.speed0 != 0.0:
                raise ValueError("a walk with a gait starts at rest (start.speed: 0)")
            profile, _ = build_gait_profile(list(segments), gait, None, scen.t0, scen.heading0)
        else:
            profile = build_profile(list(segments), scen.t0, scen.speed0, scen.heading0)
    except ValueError as exc:
        msg = str(exc)
        idx = msg.split(" ", 2)[1] if msg.startswith("segment ") else None
        raise ConfigError(msg, source=f"segments[{idx}]" if idx is not None else "segments") from None
    duration = profile.t_end - profile.t0
    samples = duration * scen.imu_rate
    if samples > MAX_IMU_SAMPLES:
        raise ConfigError(
            f"the scenario lasts {duration:.6g} s: {samples:.3g} IMU samples at "
            f"{scen.imu_rate:g} Hz, more than the simulator holds ({MAX_IMU_SAMPLES:,}, about "
            f"{MAX_IMU_SAMPLES * 1.6e3 / 1e9:.0f} GB)", source="segments",
            hint="simulate a shorter scenario, or a lower imu.rate")
    return scen


def run_scenario(
    scen: Scenario,
    seed: int | None = None,
    *,
    load_errors: Callable[[dict], Any] | None = None,
    on_progress: Callable[[int, int], None] | None = None,
) -> SimulationResult:
    """Simulate a scenario: truth, IMU (with errors), GNSS, magnetometer and wheel odometry.

    Parameters
    ----------
    scen : Scenario
    seed : int, optional
        Overrides the scenario's seed.  The same seed gives the same outputs bit for bit.
    load_errors : callable(dict) -> ImuErrorSpec, optional
        Turns ``scen.imu_errors`` (grade name and overrides) into an error spec.
    """
    seed = scen.seed if seed is None else seed
    rng = np.random.default_rng(seed)
    rng_imu, rng_gnss, rng_mag = rng.spawn(3)
    gait = None
    if scen.gait is not None:
        rng_gait, = rng.spawn(1)
        profile, gait = build_gait_profile(list(scen.segments), scen.gait, rng_gait, scen.t0,
                                           scen.heading0)
    else:
        profile = build_profile(list(scen.segments), scen.t0, scen.speed0, scen.heading0)
    truth, imu = simulate_imu(profile, scen.attitude, scen.L0, scen.lambda0, scen.h0,
                              scen.imu_rate, scen.imu_kind, on_progress=on_progress, gait=gait)
    record: dict = {"name": scen.name, "seed": seed, "duration_s": truth.duration,
                    "imu": {"rate_hz": scen.imu_rate, "kind": scen.imu_kind, "samples": len(imu)}}
    steps = None
    if gait is not None:
        steps = gait.steps
        kinds, counts = np.unique(steps.kind.astype(str), return_counts=True)
        record["gait"] = {"mount": scen.gait.mount, "steps": len(steps),
                          "step_distance_m": float(steps.length.sum()),
                          "closing_distance_m": float(steps.closing_distance.sum()),
                          "bouts": int(steps.bouts.shape[0]),
                          "kinds": {str(k): int(c) for k, c in zip(kinds, counts)}}
        if steps.stance is not None:
            record["gait"]["stance_phases"] = int(steps.stance.shape[0])
    if scen.imu_errors is not None:
        from insproc.sensors.imu_model import apply_errors, realise_errors

        if load_errors is None:
            raise ConfigError("IMU errors are configured but no error-spec loader was given",
                              source="imu.errors")
        spec = load_errors(scen.imu_errors)
        errors = realise_errors(spec, rng_imu)
        imu, injected = apply_errors(imu, spec, errors, rng_imu)
        record["imu"]["errors"] = injected
        record["imu"]["grade"] = scen.imu_errors.get("grade")
    else:
        record["imu"]["errors"] = None
    gnss = None
    if scen.gnss is not None:
        spec_g = scen.gnss
        if scen.gnss_outlier_count:
            times = np.sort(rng_gnss.uniform(truth.time[0], truth.time[-1], scen.gnss_outlier_count))
            az = rng_gnss.uniform(0, 2 * np.pi, scen.gnss_outlier_count)
            extra = tuple((float(t), (scen.gnss_outlier_magnitude * np.cos(a),
                                      scen.gnss_outlier_magnitude * np.sin(a), 0.0))
                          for t, a in zip(times, az))
            from dataclasses import replace
            spec_g = replace(spec_g, outliers=spec_g.outliers + extra)
        gnss, record["gnss"] = simulate_gnss(truth, spec_g, rng_gnss)
        record["gnss"]["lever_arm_m"] = list(spec_g.l_ba_b)
    mag = None
    if scen.mag is not None:
        mag, record["mag"] = simulate_mag(truth, scen.mag, rng_mag)
    odometry = None
    if scen.odometry is not None:       # its own stream, after the others: theirs unchanged
        rng_odo, = rng.spawn(1)
        odometry, record["odometry"] = simulate_odometry(truth, scen.odometry, rng_odo,
                                                         scen.attitude.mounting)
    return SimulationResult(truth=truth, imu=imu, gnss=gnss, mag=mag, record=record, steps=steps,
                            odometry=odometry)
