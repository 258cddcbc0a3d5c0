"""Run configuration: a plain dict (from YAML or the command line) -> frozen, validated, SI.

Every key is declared once in :data:`OPTIONS` with its default, the unit it is given in and a
help text; ``configs/defaults.yaml`` and ``insproc config show`` are generated from that table.
Values may carry units (``lever_arm: 0, -5, 0 cm`` or ``{value: [0, -5, 0], unit: cm}``,
``start: 10 s``); they are converted
to SI here and nowhere else.  An unknown or misspelt key is an error that names the key path
and the nearest valid key.

Input file paths are resolved relative to the config file's folder.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping

from insproc.errors import ConfigError
from insproc.sensors.grades import GRADES
from insproc.units import DEG, parse_quantity, parse_vector

__all__ = [
    "Option",
    "OPTIONS",
    "IMU_GRADES",
    "RunConfig",
    "InputConfig",
    "InitConfig",
    "resolve_config",
    "defaults_yaml",
    "merge_overrides",
    "check_before_data",
]

#: IMU grade names (Groves Table 1); the presets are configs/imu/<name>.yaml.
IMU_GRADES = GRADES
MECHANIZATIONS = ("ned", "eci")


@dataclass(frozen=True)
class Option:
    """One config key.

    Attributes
    ----------
    key : str
        Dotted key path (``gnss.lever_arm``).
    default : object
        Default value as written in YAML (None = not set).
    help : str
        One-line description, with the unit a bare number is taken in.
    kind : str
        ``path``, ``format``, ``choice``, ``bool``, ``quantity``, ``vector``, ``llh``, ``text``.
    unit : str, optional
        For quantities and vectors: the unit a bare number is in; also fixes the dimension.
    choices : tuple of str
        For ``choice``.
    minimum, maximum : float, optional
        Inclusive bounds in the option's unit.
    """

    key: str
    default: Any
    help: str
    kind: str
    unit: str | None = None
    choices: tuple[str, ...] = ()
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False


OPTIONS: tuple[Option, ...] = (
    Option("imu.file", None, "IMU log (CSV per the data contract, or any CSV with imu.format, or an MCAP: then GNSS and magnetometer come from it too unless given)", "path"),
    Option("imu.format", None, "column map for a foreign IMU CSV layout (columns, units, axes, time)", "format"),
    Option("imu.topic", None, "MCAP input: topic of the IMU messages (sensor_msgs/msg/Imu); null: the one topic of that type", "text"),
    Option("imu.grade", None, "IMU grade preset (noise model of the filter): " + ", ".join(IMU_GRADES), "choice", choices=IMU_GRADES),
    Option("imu.errors", None, "IMU error spec in datasheet units (accelerometer:/gyroscope: sections), overriding the grade", "mapping"),
    Option("imu.time_offset", 0.0, "added to the IMU times after their column map [s] (a logger's latency)", "quantity", unit="s"),
    Option("imu.estimate_time_offset", False, "estimate the IMU clock offset against GNSS time from the motion (yaw rate against course rate, horizontal specific force against track acceleration; from the GNSS velocities and positions, the more precise) and add it to imu.time_offset when decided and beyond 3 sigma of it; reported in run.json", "bool"),
    Option("imu.time_offset_search", 10.0, "imu.estimate_time_offset searches offsets up to this size [s]; null: every offset the logs' overlap allows", "quantity", unit="s", minimum=0.0, exclusive_minimum=True),
    Option("imu.coning_sculling", True, "apply coning and sculling compensation to the increments", "bool"),
    Option("gnss.velocity_latency", 0.0, "the GNSS velocities describe the motion this long before their time stamp [s] (a receiver's filtered velocity lags its position)", "quantity", unit="s"),
    Option("gnss.estimate_velocity_latency", False, "estimate gnss.velocity_latency from the reported velocities against the positions' slope; reported in run.json", "bool"),
    Option("gnss.file", None, "GNSS solutions (CSV per the data contract, or with gnss.format)", "path"),
    Option("gnss.format", None, "column map for a foreign GNSS CSV layout", "format"),
    Option("gnss.topic", None, "MCAP input: topic of the GNSS fixes (sensor_msgs/msg/NavSatFix or foxglove.LocationFix); null: the one topic of such a type; none: no GNSS from the MCAP", "text"),
    Option("gnss.velocity_topic", None, "MCAP input: topic of the GNSS velocities (geometry_msgs/msg/TwistWithCovarianceStamped, ENU), matched to the fixes by time stamp; null: none", "text"),
    Option("gnss.lever_arm", [0.0, 0.0, 0.0], "antenna position from the IMU, body FRD [m]", "vector", unit="m"),
    Option("gnss.position", True, "use GNSS positions in the filter", "bool"),
    Option("gnss.velocity", True, "use GNSS velocities in the filter (when the file has them)", "bool"),
    Option("gnss.sigma", [1.0, 1.0, 2.0], "position sigma N, E, D where the file has none [m]", "vector", unit="m", minimum=0.0, exclusive_minimum=True),
    Option("gnss.velocity_sigma", [0.1, 0.1, 0.2], "velocity sigma N, E, D where the file has none [m/s]", "vector", unit="m/s", minimum=0.0, exclusive_minimum=True),
    Option("gnss.sigma_scale", 1.0, "factor on every GNSS sigma (receivers' sigmas are often optimistic)", "float", minimum=0.0, exclusive_minimum=True),
    Option("gnss.velocity_sigma_scale", 1.0, "factor on the GNSS velocity sigmas, on top of gnss.sigma_scale", "float", minimum=0.0, exclusive_minimum=True),
    Option("gnss.outages", [], "GNSS removed inside these [start, end] windows [s] (evaluation)", "windows"),
    Option("mag.file", None, "magnetometer log (CSV per the data contract, or with mag.format)", "path"),
    Option("mag.format", None, "column map for a foreign magnetometer CSV layout", "format"),
    Option("mag.topic", None, "MCAP input: topic of the magnetometer messages (sensor_msgs/msg/MagneticField); null: the one topic of that type; none: no magnetometer from the MCAP", "text"),
    Option("mag.heading", False, "use magnetic heading updates in the filter", "bool"),
    Option("mag.declination", 0.0, "magnetic declination [deg], east positive", "quantity", unit="deg"),
    Option("mag.sigma", 2.0, "magnetic heading sigma [deg]", "quantity", unit="deg", minimum=0.0, exclusive_minimum=True),
    Option("mag.hard_iron", None, "hard-iron offset b of the magnetometer, body FRD [uT]; calibration m = (I + S)^-1 (m_meas - b); null: none", "vector", unit="uT"),
    Option("mag.soft_iron", None, "soft-iron matrix S of the magnetometer, 3x3 or 9 numbers row by row [-] (m_meas = (I + S) m + b); null: none", "matrix", unit="1"),
    Option("mag.declination_source", "auto", "declination of the magnetic heading: wmm (World Magnetic Model at the position and time.date), config (mag.declination), auto (wmm when time.date is given, else config)", "choice", choices=("auto", "wmm", "config")),
    Option("mag.intensity_tolerance", 0.05, "alignment anomaly test: largest relative difference of the measured field magnitude from the model's [-] (0.05 = 5 %)", "quantity", unit="1", minimum=0.0, exclusive_minimum=True),
    Option("mag.dip_tolerance", 3.0, "alignment anomaly test: largest difference of the measured dip from the model's inclination [deg]", "quantity", unit="deg", minimum=0.0, exclusive_minimum=True),
    Option("integrity.input_checks", True, "input checks before the run (insproc check): faulty samples are excluded (the strapdown bridges the IMU's), the findings go to integrity.json", "bool"),
    Option("integrity.protection_levels", True, "horizontal and vertical protection levels (hpl, vpl columns of trajectory.csv and forward.csv) from the filter's covariance and a GNSS-fault hypothesis bounded by the innovation gate (insproc.integrity.protection); written when the filter runs", "bool"),
    Option("integrity.risk", 1e-3, "integrity risk of the protection levels, per output epoch: the probability that the error at an epoch exceeds its protection level [-]", "quantity", unit="1", minimum=0.0, exclusive_minimum=True, maximum=0.5),
    Option("integrity.max_bridge", 60.0, "longest step forward of the IMU time stamps the run bridges with free inertial [s]; after a longer one (or a break of the time base that cannot be related) the run restarts from a new alignment, a segment (insproc.integrity.timebase)", "quantity", unit="s", minimum=0.0, exclusive_minimum=True, maximum=3600.0),
    Option("integrity.guard", True, "the guard against suspect solutions (insproc.integrity.guard): a finished run whose own checks doubt it (most updates of an aiding type rejected, NIS far outside its band, biases far beyond the spec, forward and smoothed solutions apart) prints one line per finding and exits with status 1", "bool"),
    Option("integrity.guard_min_updates", 20, "guard: fewest updates of an aiding type for its rejection test", "float", minimum=1.0),
    Option("integrity.guard_rejected_share", 0.5, "guard: an aiding type with more than this share of its updates rejected by the innovation gate is a finding [-]", "float", minimum=0.0, exclusive_minimum=True, maximum=1.0),
    Option("integrity.guard_nis_share", 0.5, "guard: share of a type's 30 s NIS windows outside the chi-square band, with its sigma far off by the tuning diagnostics, that is a finding [-]", "float", minimum=0.0, exclusive_minimum=True, maximum=1.0),
    Option("integrity.guard_sigma_too_small", 3.0, "guard: sigma factor of the tuning diagnostics (measurement sigma too small) that, with the NIS windows, is a finding [-]", "float", minimum=1.0),
    Option("integrity.guard_sigma_too_large", 30.0, "guard: the same for a sigma too large [-] (ZUPT and NHC sigmas 3-11x too large are usual and only make the solution conservative)", "float", minimum=1.0),
    Option("integrity.guard_bias_sigmas", 15.0, "guard: an estimated bias beyond this many sigmas of the IMU spec (run-to-run plus in-run growth) is a finding [-]", "float", minimum=0.0, exclusive_minimum=True),
    Option("integrity.guard_bias_share", 0.1, "guard: ... when it is so on at least this share of the filter epochs, or at the end [-]", "float", minimum=0.0, exclusive_minimum=True, maximum=1.0),
    Option("integrity.guard_scale_sigmas", 15.0, "guard: an estimated scale factor beyond this many *_scale_sd of the IMU spec is a finding [-] (where the filter has the states)", "float", minimum=0.0, exclusive_minimum=True),
    Option("integrity.guard_smoother_sigmas", 5.0, "guard: forward-smoothed horizontal separation, in forward sigmas (d^T P_forward^-1 d), that counts a filter epoch [-]", "float", minimum=0.0, exclusive_minimum=True),
    Option("integrity.guard_smoother_share", 0.5, "guard: share of the filter epochs so counted that is a finding [-]", "float", minimum=0.0, exclusive_minimum=True, maximum=1.0),
    Option("alignment.fine", True, "fine alignment after the coarse one: a quasi-stationary Kalman filter with zero-velocity, zero-position and zero-angular-rate updates over the stationary start refines roll, pitch, heading and the biases", "bool"),
    Option("alignment.min_static", 5.0, "shortest rest levelled over: at the start of the log, else the first such quasi-static window within alignment.search of it (the run then starts there) [s]", "quantity", unit="s", minimum=0.0, exclusive_minimum=True),
    Option("alignment.search", 60.0, "a quasi-static window for the levelling is searched for this long from the start of the log [s]", "quantity", unit="s", minimum=0.0),
    Option("alignment.track_min_speed", 5.0, "lowest GNSS speed whose course over ground gives the heading [m/s] (its sigma: velocity sigma / speed, averaged over the stretch)", "quantity", unit="m/s", minimum=0.0, exclusive_minimum=True),
    Option("alignment.track_window", 10.0, "GNSS track epochs averaged for the heading, from the first one [s]", "quantity", unit="s", minimum=0.0, exclusive_minimum=True),
    Option("alignment.track_straightness", None, "largest heading change the gyros integrate over the averaged track stretch [deg]; a stretch that turns more is cut there, and one shorter than half alignment.track_window is passed over for the next; null: no limit", "quantity", unit="deg", minimum=0.0, exclusive_minimum=True),
    Option("alignment.level_window", 2.0, "in-motion levelling: the specific force (rotated by the gyros into the body frame of the alignment epoch) and the GNSS acceleration are averaged over this long [s]; at walking speed several strides, so that the gait's accelerations average out", "quantity", unit="s", minimum=0.0, exclusive_minimum=True),
    Option("alignment.course_heading", "forward", "how the body's x axis lies against the GNSS course: forward (along it on average: vehicles, a body-worn IMU, a hand-held device held in front, texting) or unknown (a device swinging in the hand or in a pocket: the course says nothing of its heading, which then comes from the magnetometer, the IMU messages' orientation or init.attitude)", "choice", choices=("forward", "unknown")),
    Option("alignment.reported_sigma", 10.0, "yaw 1-sigma of the orientation in the IMU messages (ROS sensor_msgs/Imu) where they declare no covariance [deg]", "quantity", unit="deg", minimum=0.0, exclusive_minimum=True),
    Option("init.position", None, "initial latitude, longitude [deg] and height [m]; default: first GNSS fix", "llh"),
    Option("init.velocity", None, "initial velocity north, east, down [m/s]; default: GNSS velocity or 0", "vector", unit="m/s"),
    Option("init.attitude", None, "initial roll, pitch, yaw [deg]", "vector", unit="deg"),
    Option("init.sigma_position", [1.0, 1.0, 1.0], "initial position sigma N, E, D [m]", "vector", unit="m"),
    Option("init.sigma_velocity", [0.1, 0.1, 0.1], "initial velocity sigma N, E, D [m/s]", "vector", unit="m/s"),
    Option("init.sigma_attitude", [1.0, 1.0, 5.0], "initial roll, pitch, yaw sigma [deg]", "vector", unit="deg"),
    Option("time.start", None, "process from this time on [s, the logs' time base]", "quantity", unit="s"),
    Option("time.end", None, "process up to this time [s]", "quantity", unit="s"),
    Option("time.date", None, "UTC date of the log (YYYY-MM-DD, or a decimal year such as 2025.5) for the World Magnetic Model; the IMU time (GPS seconds of week) carries no date", "date"),
    Option("nav.mechanization", "ned", "strapdown equations: ned (precision, local frame) or eci (inertial frame)", "choice", choices=MECHANIZATIONS),
    Option("nav.vertical_channel", "free", "free: integrate height (unstable without aiding); hold: keep the initial height (external height aiding)", "choice", choices=("free", "hold")),
    Option("filter.enabled", None, "run the Kalman filter; default: when there is aiding (GNSS, ZUPT, NHC, magnetometer)", "bool"),
    Option("filter.interval", 0.1, "filter epoch interval: covariance propagation and constraints [s]", "quantity", unit="s", minimum=0.0, exclusive_minimum=True),
    Option("filter.gate", 0.9999, "chi-square innovation gate probability (null: accept all)", "float", minimum=0.0, exclusive_minimum=True, maximum=1.0),
    Option("filter.accel_errors", False, "estimate accelerometer scale factors and cross-couplings (9 extra states)", "bool"),
    Option("filter.gyro_errors", False, "estimate gyro scale factors and cross-couplings (9 extra states)", "bool"),
    Option("filter.lever_arm", False, "estimate the GNSS antenna lever arm (3 extra states)", "bool"),
    Option("filter.mounting", False, "estimate the IMU-to-vehicle mounting (boresight) angles for NHC and odometry (3 extra states; roll only where observable)", "bool"),
    Option("filter.mounting_sigma", [0.5, 3.0, 3.0], "initial 1-sigma of the mounting states (roll, pitch, yaw) about nhc.mounting [deg]: pitch and yaw cover a hand-mounted IMU; the roll, which the NHC observes only at second order, is held near its configured value", "vector", unit="deg", minimum=0.0, exclusive_minimum=True),
    Option("filter.g_sensitivity", False, "estimate the gyro g-dependent bias matrix (9 extra states)", "bool"),
    Option("filter.sideslip", False, "estimate a land vehicle's tyre-sideslip coefficient for the lateral NHC (1 extra state)", "bool"),
    Option("filter.suspension_pitch", False, "estimate a land vehicle's suspension pitch per m/s^2 of longitudinal acceleration for the vertical NHC (1 extra state; v_z = k v_x a_x)", "bool"),
    Option("filter.vibration_noise", False, "scale the gyro noise PSD by the vibration power of the angular rates relative to the log's median, never below 1 (rough stretches of a land vehicle's ride)", "bool"),
    Option("filter.noise_scale", 1.0, "factor on the IMU noise PSDs of the system noise", "float", minimum=0.0, exclusive_minimum=True),
    Option("filter.autotune", False, "tune the noise scales before the run (GNSS sigma scale, the GNSS velocity sigma on its own where it is off by another factor, NHC, magnetic-heading, odometry or PDR step-speed and ZUPT sigmas, IMU noise PSD scale) by maximising the forward filter's innovation log-likelihood; the chosen factors go to run.json and the report", "bool"),
    Option("filter.autotune_span", 600.0, "autotune: the search runs the forward filter over the first this many seconds of the run [s] (null: all of it)", "quantity", unit="s", minimum=0.0, exclusive_minimum=True),
    Option("filter.autotune_max_factor", 10.0, "autotune: every factor stays within [1 / this, this] x its configured value", "float", minimum=1.0, exclusive_minimum=True),
    Option("filter.noise_floor", True, "raise every declared measurement sigma (the log's own or the config's) that is below the physical floor of its aiding type to it (insproc.estimation.noise_floor: GNSS position 5 mm, velocity 5 mm/s, odometry 0.02 m/s or 0.2 % of the speed, PDR 5 % of the speed, ZUPT 5 mm/s, magnetic heading 0.5 deg); counted in run.json", "bool"),
    Option("filter.adaptive", True, "adaptive measurement noise: per aiding type (GNSS position and velocity, odometry and PDR, ZUPT, magnetic heading), a window whose robust NIS ratio (all innovations, the gated-out ones too) says the declared sigma is too small scales that type's R for the following updates, back to 1 when consistent again; windows and factors in run.json (off, with filter.noise_floor off: the filter of before)", "bool"),
    Option("filter.adaptive_window", 10.0, "adaptive noise: length of a window [s] (at least 20 innovation components)", "quantity", unit="s", minimum=0.0, exclusive_minimum=True),
    Option("filter.adaptive_threshold", 4.0, "adaptive noise: robust NIS ratio, median(nu^2 / S) / median(chi2(1)), above which a type's R is scaled (4: its sigma 2x too small)", "float", minimum=1.0, exclusive_minimum=True),
    Option("filter.adaptive_max_factor", 10.0, "adaptive noise: largest factor on a type's declared sigma (R at most its square)", "float", minimum=1.0),
    Option("zupt.enabled", False, "zero-velocity updates while stationary (eqs. 94-95)", "bool"),
    Option("zupt.zaru", False, "zero-angular-rate updates while stationary (eqs. 98-99)", "bool"),
    Option("zupt.zero_position", False, "zero-position updates over long stationary periods (eqs. 96-97)", "bool"),
    Option("zupt.window", 0.5, "stationary-detector window [s] (vehicles 0.5 s, foot-mounted 0.2 s)", "quantity", unit="s", minimum=0.0, exclusive_minimum=True),
    Option("zupt.accel_threshold", 0.05, "detector threshold on the specific-force spread [m/s^2]", "quantity", unit="m/s^2", minimum=0.0, exclusive_minimum=True),
    Option("zupt.gyro_threshold", 0.5, "detector threshold on the angular rate [deg/s]", "quantity", unit="deg/s", minimum=0.0, exclusive_minimum=True),
    Option("zupt.max_speed", 1.0, "stationary updates only while the solution is slower than this [m/s]", "quantity", unit="m/s", minimum=0.0, exclusive_minimum=True),
    Option("zupt.sigma", 0.01, "zero-velocity measurement sigma [m/s]", "quantity", unit="m/s", minimum=0.0, exclusive_minimum=True),
    Option("zupt.zaru_gyro_threshold", None, "ZARU's extra test: zero-angular-rate updates only while the mean angular rate w.r.t. the Earth over the filter interval is below this [deg/s] (a foot rolling over its toes is at rest in position, not in attitude); null: at every stationary epoch", "quantity", unit="deg/s", minimum=0.0, exclusive_minimum=True),
    Option("pedestrian.heading", "off", "foot-mounted INS: heading constraint at the start of each stance phase while the last strides are straight: straight (the course held at the start of the straight stretch), grid (the nearest of pedestrian.grid_directions dominant directions) or off", "choice", choices=("off", "straight", "grid")),
    Option("pedestrian.heading_sigma", 1.0, "sigma of one heading constraint [deg]", "quantity", unit="deg", minimum=0.0, exclusive_minimum=True),
    Option("pedestrian.straight_tolerance", 5.0, "the last strides are straight when all their courses are within this of their mean [deg]", "quantity", unit="deg", minimum=0.0, exclusive_minimum=True),
    Option("pedestrian.straight_strides", 3, "strides that must be straight (and flat, for the height)", "float", minimum=1.0),
    Option("pedestrian.grid_directions", 4, "number of dominant directions of the grid heading mode (4: corridors at right angles)", "float", minimum=1.0),
    Option("pedestrian.grid_offset", None, "direction of the grid [deg]; null: the course of the first straight stretch", "quantity", unit="deg"),
    Option("pedestrian.grid_tolerance", 15.0, "grid mode: constrain only when the course is within this of a grid direction [deg]", "quantity", unit="deg", minimum=0.0, exclusive_minimum=True),
    Option("pedestrian.height", False, "foot-mounted INS: hold the stance height on flat floors (the last strides each changed the height by less than pedestrian.floor_tolerance)", "bool"),
    Option("pedestrian.height_sigma", 0.05, "sigma of one height constraint [m]", "quantity", unit="m", minimum=0.0, exclusive_minimum=True),
    Option("pedestrian.floor_tolerance", 0.1, "largest height change of a stride on a flat floor [m]", "quantity", unit="m", minimum=0.0, exclusive_minimum=True),
    Option("pedestrian.min_stride", 0.3, "shorter moves between stance phases are not strides [m]", "quantity", unit="m", minimum=0.0),
    Option("nhc.enabled", False, "land-vehicle non-holonomic constraints (eqs. 100-101)", "bool"),
    Option("nhc.lever_arm", [0.0, 0.0, 0.0], "vehicle reference point (rear axle) from the IMU, body FRD [m]", "vector", unit="m"),
    Option("nhc.mounting", [0.0, 0.0, 0.0], "IMU roll, pitch, yaw relative to the vehicle [deg]", "vector", unit="deg"),
    Option("nhc.sigma_lateral", 0.1, "lateral velocity sigma [m/s]", "quantity", unit="m/s", minimum=0.0, exclusive_minimum=True),
    Option("nhc.sigma_vertical", 0.1, "vertical velocity sigma [m/s] (covers suspension pitch)", "quantity", unit="m/s", minimum=0.0, exclusive_minimum=True),
    Option("nhc.yaw_rate_threshold", 2.865, "skip the lateral constraint above this yaw rate [deg/s] (tyres slip in turns)", "quantity", unit="deg/s", minimum=0.0),
    Option("nhc.turn_sigma", None, "instead of skipping the lateral constraint in turns, raise its sigma by this much per m/s^2 of lateral acceleration [s]", "quantity", unit="s", minimum=0.0),
    Option("nhc.min_speed", 0.5, "no constraint below this speed [m/s]", "quantity", unit="m/s", minimum=0.0),
    Option("odometry.file", None, "wheel odometry (CSV: time, vel_x [m/s] forward speed of the vehicle frame; optional vel_y, vel_z, sigma_vel_x/y/z [m/s], rate_x/y/z [rad/s], FRD; as `insproc convert` writes it from a ROS log and `insproc simulate` writes it), or with odometry.format; overrides the odometry of an MCAP or bag", "path"),
    Option("odometry.format", None, "column map for a foreign odometry CSV layout (columns, units: velocity, sigma_vel, gyro; axes: the odometry frame to FRD; time)", "format"),
    Option("odometry.enabled", None, "wheel-odometry velocity updates (the vehicle frame's forward speed at nhc.lever_arm); null: when the log has odometry", "bool"),
    Option("odometry.sigma", 0.05, "odometry forward-speed sigma where the messages give none [m/s]", "quantity", unit="m/s", minimum=0.0, exclusive_minimum=True),
    Option("odometry.sigma_scale", 1.0, "factor on the odometry messages' own sigmas (wheel-odometry covariances are often optimistic)", "quantity", unit="1", minimum=0.0, exclusive_minimum=True),
    Option("odometry.scale_factor", 0.0, "odometer scale-factor error k (the odometry reads (1 + k) times the speed): the known value, or the start of its estimate with odometry.estimate_scale_factor", "float"),
    Option("odometry.estimate_scale_factor", False, "estimate the odometer scale-factor error (1 extra state, used with wheel odometry)", "bool"),
    Option("odometry.scale_factor_sigma", 0.02, "initial 1-sigma of the estimated odometer scale-factor error [-]", "float", minimum=0.0, exclusive_minimum=True),
    Option("odometry.topic", None, "MCAP input: topic of the wheel odometry (nav_msgs/msg/Odometry); null: the one topic of that type; none: not read", "text"),
    Option("mcap.gnss_covariance", "message", "MCAP input: GNSS sigmas from the messages' covariances (message; an absent or all-zero covariance gives gnss.sigma) or always from the config (ignore: gnss.sigma, gnss.velocity_sigma)", "choice", choices=("message", "ignore")),
    Option("mcap.time", "header", "MCAP input: sensor time from the messages' header.stamp (header) or from the MCAP log time (log) [s, Unix time]", "choice", choices=("header", "log")),
    Option("input.max_bytes", None, "ceiling on the bytes one input may give once read or decompressed [bytes]; null: the environment variable INSPROC_INPUT_MAX_BYTES, else 8 GiB. A text log also gives at most 200 x the bytes it takes on disk (at least 16 MiB), an MCAP or ROS 1 chunk at most 256 MiB: a compression bomb or a sparse file is refused in one line", "float", minimum=1.0),
    Option("truth.format", None, "column map of the reference (report --truth, run --truth) when its header is not recognised: the gnss.format layout (columns time, lat, lon, height; units, delimiter, ...); the reference is then positions only", "format"),
    Option("output.rate", None, "trajectory output rate [Hz]; default: the IMU rate", "quantity", unit="Hz", minimum=0.0, exclusive_minimum=True),
    Option("smoother.method", "rts", "backward pass after the forward filter: rts (Rauch-Tung-Striebel; trajectory.csv is then the smoothed solution, forward.csv the forward one) or none", "choice", choices=("rts", "none")),
    Option("pdr.aiding", False, "insproc run: the PDR strides' speeds (two steps' length over their duration) against the INS velocity averaged over each stride, and zero speed across the walking direction once its offset from the device's yaw is learned while GNSS is good (any way of carrying the device)", "bool"),
    Option("pdr.step_model", "model", "insproc pdr: step length from the model of eq. 102 (model: c0 + cf f + cs var(f) + ch |dh| per motion type) or one fixed length (fixed: pdr.step_length)", "choice", choices=("model", "fixed")),
    Option("pdr.step_length", 0.7, "insproc pdr: the fixed step length [m]", "quantity", unit="m", minimum=0.0, exclusive_minimum=True),
    Option("pdr.coefficients", None, "insproc pdr: step-length coefficients per motion type, e.g. {walking: [c0 m, cf m/Hz, cs m/(m/s^2)^2, ch m/m]} (from an earlier pdr.json); null: the prior", "mapping"),
    Option("pdr.calibrate", "auto", "insproc pdr: fit the step-length coefficients and the heading offset by least squares from the GNSS velocities (auto: when the GNSS log has velocities; gnss: required; none: never)", "choice", choices=("auto", "gnss", "none")),
    Option("pdr.calibration_window", 10.0, "insproc pdr: length of the GNSS windows of the step-length fit [s]", "quantity", unit="s", minimum=2.0),
    Option("pdr.peak_threshold", 0.6, "insproc pdr: step detection, specific-force peak above g [m/s^2]", "quantity", unit="m/s^2", minimum=0.0, exclusive_minimum=True),
    Option("pdr.valley_threshold", 0.3, "insproc pdr: step detection, fall below g between steps [m/s^2]", "quantity", unit="m/s^2", minimum=0.0),
    Option("pdr.window", 0.15, "insproc pdr: recognition window, +- around a peak [s]", "quantity", unit="s", minimum=0.0, exclusive_minimum=True),
    Option("pdr.min_step_interval", 0.25, "insproc pdr: shortest step [s]", "quantity", unit="s", minimum=0.0, exclusive_minimum=True),
    Option("pdr.max_step_interval", 1.5, "insproc pdr: a longer pause between steps is standing [s]", "quantity", unit="s", minimum=0.0, exclusive_minimum=True),
    Option("pdr.run_frequency", 2.4, "insproc pdr: motion type running above this step frequency [Hz]", "quantity", unit="Hz", minimum=0.0, exclusive_minimum=True),
    Option("pdr.heading_offset", None, "insproc pdr: walking direction minus the device's yaw [deg] (a phone in a swinging right hand about -30, in a right trouser pocket about +60); null: learned from the GNSS (pdr.calibrate), 0 without it", "quantity", unit="deg"),
    Option("pdr.heading_tau", 20.0, "insproc pdr: time constant of the pull of the gyro heading to the magnetic heading [s]", "quantity", unit="s", minimum=0.0, exclusive_minimum=True),
    Option("pdr.track_rate", 10.0, "insproc pdr: rate of track.csv [Hz]", "quantity", unit="Hz", minimum=0.0, exclusive_minimum=True),
)

_BY_KEY = {o.key: o for o in OPTIONS}
_SECTIONS = sorted({o.key.split(".")[0] for o in OPTIONS})


@dataclass(frozen=True)
class InputConfig:
    """One input log: its path and optional column map (parsed by the io layer)."""

    file: Path | None = None
    format: Any = None


@dataclass(frozen=True)
class InitConfig:
    """Initial state as configured (SI; None = not given)."""

    L_b: float | None = None
    lambda_b: float | None = None
    h_b: float | None = None
    v_eb_n: tuple[float, float, float] | None = None
    euler: tuple[float, float, float] | None = None

    @property
    def has_position(self) -> bool:
        return self.L_b is not None


@dataclass(frozen=True)
class RunConfig:
    """The validated configuration of one run, in SI units.

    ``raw`` keeps the merged input dict (as the user wrote it, after command-line overrides)
    so the effective config can be written next to the outputs.
    """

    imu: InputConfig
    gnss: InputConfig
    mag: InputConfig
    imu_grade: str | None
    coning_sculling: bool
    l_ba_b: tuple[float, float, float]
    init: InitConfig
    start: float | None
    end: float | None
    mechanization: str
    vertical_channel: str
    output_rate: float | None
    values: Mapping[str, Any] = field(default_factory=dict, compare=False)
    raw: dict = field(default_factory=dict, compare=False)

    def __getitem__(self, key: str) -> Any:
        """Any resolved option by its dotted key (SI units), e.g. ``config["zupt.sigma"]``."""
        return self.values[key]


def _nearest(key: str, candidates: list[str]) -> str | None:
    match = difflib.get_close_matches(key, candidates, n=1, cutoff=0.5)
    return match[0] if match else None


def _flatten(data: dict, prefix: str = "") -> dict[str, Any]:
    """Flatten nested sections to dotted keys, stopping at ``format`` blocks (column maps)."""
    flat: dict[str, Any] = {}
    for k, v in data.items():
        if not isinstance(k, str):
            raise ConfigError(f"key {k!r} is not a string", source=prefix.rstrip(".") or None)
        path = prefix + k
        if path not in _BY_KEY and isinstance(v, dict) and not path.endswith(".format"):
            if not prefix and k not in _SECTIONS:
                near = _nearest(k, _SECTIONS)
                raise ConfigError(
                    f"unknown section '{k}'", source=path,
                    hint=f"did you mean '{near}'?" if near else "sections are " + ", ".join(_SECTIONS))
            flat.update(_flatten(v, path + "."))
        else:
            flat[path] = v
    return flat


def merge_overrides(data: dict, overrides: dict[str, Any]) -> dict:
    """A copy of ``data`` with dotted-key ``overrides`` (e.g. from the command line) applied."""
    merged = _deep_copy(data)
    for key, value in overrides.items():
        node = merged
        parts = key.split(".")
        for part in parts[:-1]:
            child = node.get(part)
            if not isinstance(child, dict):
                child = {}
                node[part] = child
            node = child
        node[parts[-1]] = value
    return merged


def _deep_copy(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: _deep_copy(v) for k, v in d.items()}
    if isinstance(d, list):
        return [_deep_copy(v) for v in d]
    return d


def _check_bounds(opt: Option, value: float) -> None:
    if not math.isfinite(value):
        raise ConfigError(f"value {value!r} is not a finite number", source=opt.key)
    lo, hi = opt.minimum, opt.maximum
    if lo is not None and (value < lo or (opt.exclusive_minimum and value <= lo)):
        op = ">" if opt.exclusive_minimum else ">="
        raise ConfigError(f"value {value:g} is out of range", source=opt.key,
                          hint=f"must be {op} {lo:g} {opt.unit or ''}".strip())
    if hi is not None and value > hi:
        raise ConfigError(f"value {value:g} is out of range", source=opt.key,
                          hint=f"must be <= {hi:g} {opt.unit or ''}".strip())


def _convert(opt: Option, value: Any, base_dir: Path | None, parse_format=None) -> Any:
    """Validate one value and convert it to SI."""
    try:
        return _convert_value(opt, value, base_dir, parse_format)
    except (OverflowError, RecursionError):
        raise ConfigError("the value is too large or nested too deeply", source=opt.key) from None


def _convert_value(opt: Option, value: Any, base_dir: Path | None, parse_format=None) -> Any:
    if value is None:
        return None
    key = opt.key
    if opt.kind == "path":
        if not isinstance(value, (str, Path)) or not str(value).strip():
            raise ConfigError(f"expected a file path, got {value!r}", source=key)
        p = Path(str(value)).expanduser()
        if str(value) != "-" and not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        return p
    if opt.kind == "format":
        if not isinstance(value, dict):
            raise ConfigError("expected a mapping (columns, units, axes, ...)", source=key)
        return value if parse_format is None else parse_format(value, key)
    if opt.kind == "choice":
        if not isinstance(value, str) or value not in opt.choices:
            near = _nearest(str(value), list(opt.choices))
            raise ConfigError(
                f"{value!r} is not one of {', '.join(opt.choices)}", source=key,
                hint=f"did you mean '{near}'?" if near else None)
        return value
    if opt.kind == "text":
        if not isinstance(value, str) or not value.strip():
            raise ConfigError(f"expected a name, got {value!r}", source=key)
        return value.strip()
    if opt.kind == "mapping":
        if not isinstance(value, dict):
            raise ConfigError("expected a mapping", source=key)
        return value
    if opt.kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"expected a number, got {value!r}", source=key)
        _check_bounds(opt, float(value))
        return float(value)
    if opt.kind == "windows":
        if isinstance(value, (list, tuple)) and len(value) == 2 and not isinstance(value[0], (list, tuple)):
            value = [value]
        if not isinstance(value, (list, tuple)):
            raise ConfigError("expected a list of [start, end] windows", source=key)
        out = []
        for i, w in enumerate(value):
            if not isinstance(w, (list, tuple)) or len(w) != 2:
                raise ConfigError("a window is [start, end]", source=f"{key}[{i}]")
            a = parse_quantity(w[0], expect="s", default_unit="s", key=f"{key}[{i}]")
            b = parse_quantity(w[1], expect="s", default_unit="s", key=f"{key}[{i}]")
            if not b > a:
                raise ConfigError(f"window end {b:g} s is not after its start {a:g} s", source=f"{key}[{i}]")
            out.append((a, b))
        return tuple(out)
    if opt.kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"expected true or false, got {value!r}", source=key)
        return value
    if opt.kind == "quantity":
        si = parse_quantity(value, expect=opt.unit, default_unit=opt.unit, key=key)
        _check_bounds(opt, si / parse_quantity(1.0, expect=opt.unit, default_unit=opt.unit, key=key))
        return float(si)

    if opt.kind == "vector":
        vec = parse_vector(value, expect=opt.unit, default_unit=opt.unit, key=key, length=3)
        if opt.minimum is not None or opt.maximum is not None:
            unit = parse_quantity(1.0, expect=opt.unit, default_unit=opt.unit, key=key)
            for x in vec:
                _check_bounds(opt, float(x) / unit)
        return tuple(float(x) for x in vec)
    if opt.kind == "matrix":
        # a 3x3 matrix: three rows of three, or nine numbers row by row (-> tuple of rows)
        if isinstance(value, (list, tuple)) and any(isinstance(r, (list, tuple)) for r in value):
            if len(value) != 3 or not all(isinstance(r, (list, tuple)) and len(r) == 3 for r in value):
                raise ConfigError("expected a 3x3 matrix (three rows of three) or nine numbers", source=key)
            value = [x for r in value for x in r]
        vec = parse_vector(value, expect=opt.unit, default_unit=opt.unit, key=key, length=9)
        return tuple(tuple(float(x) for x in vec[3 * i:3 * i + 3]) for i in range(3))
    if opt.kind == "date":
        # a calendar date (YAML date, ISO string) or a decimal year -> decimal year
        from insproc.geomagnetic import decimal_year

        try:
            return decimal_year(value)
        except ValueError as exc:
            raise ConfigError(str(exc), source=key, hint="write the date as YYYY-MM-DD") from None
    if opt.kind == "llh":
        vec = parse_vector(value, expect="1", default_unit="1", key=key, length=3)
        lat_deg, lon_deg, h = (float(x) for x in vec)
        if not -90.0 <= lat_deg <= 90.0:
            raise ConfigError(f"latitude {lat_deg:g} deg is outside [-90, 90]", source=key)
        if not -360.0 <= lon_deg <= 360.0:
            raise ConfigError(f"longitude {lon_deg:g} deg is outside [-360, 360]", source=key)
        if not -1.0e4 <= h <= 1.0e8:
            raise ConfigError(f"height {h:g} m is outside [-1e4, 1e8] m", source=key)
        return (lat_deg * DEG, lon_deg * DEG, h)
    raise AssertionError(f"unhandled option kind {opt.kind}")


def resolve_config(
    data: dict | None,
    base_dir: Path | None = None,
    parse_format: Callable[[dict, str], Any] | None = None,
) -> RunConfig:
    """Validate a config dict and convert it to a :class:`RunConfig`.

    Parameters
    ----------
    data : dict or None
        Nested sections as loaded from YAML (None or {} = all defaults).
    base_dir : Path, optional
        Folder against which relative input paths are resolved.
    parse_format : callable(dict, key) -> column map, optional
        Validates ``*.format`` blocks (the io layer's ``ColumnMap.from_dict``); without it
        they are kept as dicts.  Injected so that this layer does not import io.

    Raises
    ------
    ConfigError
        With ``source`` = the dotted key path of the offending key.
    """
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError("a config must be a mapping of sections (imu, gnss, ...)")
    flat = _flatten(data)
    values: dict[str, Any] = {}
    for key, value in flat.items():
        opt = _BY_KEY.get(key)
        if opt is None:
            near = _nearest(key, list(_BY_KEY))
            raise ConfigError(f"unknown key '{key}'", source=key,
                              hint=f"did you mean '{near}'?" if near else None)
        values[key] = _convert(opt, value, base_dir, parse_format)
    for opt in OPTIONS:
        if opt.key not in values:
            values[opt.key] = _convert(opt, opt.default, base_dir, parse_format)

    pos = values["init.position"]
    start, end = values["time.start"], values["time.end"]
    if values["nav.vertical_channel"] == "hold" and values["nav.mechanization"] != "ned":
        raise ConfigError("vertical_channel: hold needs mechanization: ned", source="nav.vertical_channel")
    if start is not None and end is not None and end <= start:
        raise ConfigError(f"end ({end:g} s) is not after start ({start:g} s)", source="time.end")
    return RunConfig(
        imu=InputConfig(values["imu.file"], values["imu.format"]),
        gnss=InputConfig(values["gnss.file"], values["gnss.format"]),
        mag=InputConfig(values["mag.file"], values["mag.format"]),
        imu_grade=values["imu.grade"],
        coning_sculling=values["imu.coning_sculling"],
        l_ba_b=values["gnss.lever_arm"],
        init=InitConfig(
            L_b=None if pos is None else pos[0],
            lambda_b=None if pos is None else pos[1],
            h_b=None if pos is None else pos[2],
            v_eb_n=values["init.velocity"],
            euler=None if values["init.attitude"] is None else values["init.attitude"],
        ),
        start=start,
        end=end,
        mechanization=values["nav.mechanization"],
        vertical_channel=values["nav.vertical_channel"],
        output_rate=values["output.rate"],
        values=MappingProxyType(values),
        raw=_deep_copy(data),
    )


def defaults_yaml() -> str:
    """The documented defaults as YAML text (``configs/defaults.yaml``, ``insproc config show``)."""
    lines = [
        "# insproc run configuration: every key, its default and its meaning.",
        "# Generated from insproc/pipeline/config.py (`insproc config show`); do not edit by hand.",
        "# Values may carry units (`lever_arm: 0, -5, 0 cm`, `start: 10 s`);",
        "# a bare number is taken in the unit given in the comment.",
    ]
    section = None
    for opt in OPTIONS:
        sec, name = opt.key.split(".", 1)
        if sec != section:
            lines.append(f"{sec}:")
            section = sec
        lines.append(f"  # {opt.help}")
        lines.append(f"  {name}: {_yaml_scalar(opt.default)}")
    return "\n".join(lines) + "\n"


def _yaml_scalar(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_yaml_scalar(v) for v in value) + "]"
    return str(value)


def check_before_data(config: RunConfig, *, message_log: bool = False) -> None:
    """Every check of ``insproc run`` that needs the config alone, before any log is read:
    ``insproc config validate``, ``check`` and ``run`` call it, so that a config one accepts
    the others do not refuse for its keys later.

    Checked: the input files exist and are files or bags (imu, gnss, mag, odometry; ``-``
    is stdin); the IMU error
    spec of imu.grade / imu.errors parses (the nested datasheet block, units included); the
    step-length coefficients (pdr.coefficients) parse; a run that will filter (filter.enabled,
    or by default with a GNSS log, zupt, nhc or a magnetic heading) has the NED mechanization
    and an IMU noise model with accelerometer and gyro noise on every axis (without it the
    process noise is zero and the smoother's covariance singular); imu.estimate_time_offset has a GNSS log; filter.autotune has the
    filter; pdr.aiding is not given with wheel odometry from a CSV.

    ``message_log``: the IMU file is an MCAP or ROS bag (which may bring its own GNSS: whether
    the run filters is then not decided here); the caller sniffs it (insproc.io.mcap_input).

    Raises
    ------
    ConfigError
        With ``source`` the key path (or the file that does not exist).
    """
    for key in ("imu.file", "gnss.file", "mag.file", "odometry.file"):
        path = config[key]
        if path is None or str(path) == "-":
            continue
        if not Path(path).exists():
            raise ConfigError(f"file '{path}' not found", source=key,
                              hint="check the path (relative to the config file's folder)")
        if Path(path).is_dir() and not (Path(path) / "metadata.yaml").is_file():  # ROS 2 bag
            raise ConfigError(f"'{path}' is a directory, not a log file", source=key,
                              hint="give the path of a log file (CSV, MCAP, ROS bag)")
    spec = None
    if config.imu_grade is not None or config["imu.errors"]:
        from insproc.pipeline.run import imu_spec

        spec = imu_spec(config)
    if config["pdr.coefficients"] is not None:
        from insproc.pipeline.pdr import step_model_from_config

        step_model_from_config(config)
    has_gnss = config.gnss.file is not None
    will_filter = config["filter.enabled"]
    if will_filter is None and not message_log:   # a message log may bring GNSS: undecided
        will_filter = has_gnss or config["zupt.enabled"] or config["nhc.enabled"] or \
            bool(config["mag.heading"] and config.mag.file is not None)
    if will_filter and config.imu.file is not None:
        if config.mechanization != "ned":
            raise ConfigError("the filter runs on the NED mechanization",
                              source="nav.mechanization",
                              hint="nav.mechanization: ned, or filter.enabled: false")
        if spec is None and config.init.euler is None:       # the run's words for it
            raise ConfigError("initial attitude not given, and the log cannot be aligned: no "
                              "IMU noise model (imu.grade or imu.errors) for its sigmas",
                              source="init.attitude", hint="set imu.grade, or init.attitude")
        if spec is None:
            raise ConfigError("the filter needs the IMU's noise model", source="imu.grade",
                              hint="set imu.grade (" + ", ".join(IMU_GRADES) + ") or imu.errors")
        import numpy as np

        for triad, psd in (("accelerometer", spec.accel_noise_psd),
                           ("gyroscope", spec.gyro_noise_psd)):
            if not np.all(np.asarray(psd, dtype=float) > 0):
                raise ConfigError(f"the filter needs the {triad} noise on every axis (its "
                                  "process noise), and imu.errors gives none",
                                  source=f"imu.errors.{triad}.noise",
                                  hint="give imu.errors " + triad + " noise, or an imu.grade "
                                       "(imu.errors then overrides its values)")
    if config["imu.estimate_time_offset"] and not has_gnss and not message_log:
        raise ConfigError("needs a GNSS log (gnss.file)", source="imu.estimate_time_offset")
    if config["filter.autotune"] and config["filter.enabled"] is False:
        raise ConfigError("autotune needs the Kalman filter, and filter.enabled is false",
                          source="filter.autotune")
    if config["pdr.aiding"] and config["odometry.file"] is not None:
        raise ConfigError("pdr.aiding and wheel odometry both give the forward speed: "
                          "choose one", source="pdr.aiding")
