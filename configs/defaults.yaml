# insproc run configuration: every key, its default and its meaning.
# Generated from insproc/pipeline/config.py (`insproc config show`); do not edit by hand.
# Values may carry units (`lever_arm: 0, -5, 0 cm`, `start: 10 s`);
# a bare number is taken in the unit given in the comment.
imu:
  # IMU log (CSV per the data contract, or any CSV with imu.format, or an MCAP: then GNSS and magnetometer come from it too unless given)
  file: null
  # column map for a foreign IMU CSV layout (columns, units, axes, time)
  format: null
  # MCAP input: topic of the IMU messages (sensor_msgs/msg/Imu); null: the one topic of that type
  topic: null
  # IMU grade preset (noise model of the filter): marine, aviation, intermediate, tactical, consumer
  grade: null
  # IMU error spec in datasheet units (accelerometer:/gyroscope: sections), overriding the grade
  errors: null
  # added to the IMU times after their column map [s] (a logger's latency)
  time_offset: 0.0
  # estimate the IMU clock offset against GNSS time from the motion (yaw rate against course rate, horizontal specific force against track acceleration; from the GNSS velocities and positions, the more precise) and add it to imu.time_offset when decided and beyond 3 sigma of it; reported in run.json
  estimate_time_offset: false
  # imu.estimate_time_offset searches offsets up to this size [s]; null: every offset the logs' overlap allows
  time_offset_search: 10.0
  # apply coning and sculling compensation to the increments
  coning_sculling: true
gnss:
  # the GNSS velocities describe the motion this long before their time stamp [s] (a receiver's filtered velocity lags its position)
  velocity_latency: 0.0
  # estimate gnss.velocity_latency from the reported velocities against the positions' slope; reported in run.json
  estimate_velocity_latency: false
  # GNSS solutions (CSV per the data contract, or with gnss.format)
  file: null
  # column map for a foreign GNSS CSV layout
  format: null
  # MCAP input: topic of the GNSS fixes (sensor_msgs/msg/NavSatFix or foxglove.LocationFix); null: the one topic of such a type; none: no GNSS from the MCAP
  topic: null
  # MCAP input: topic of the GNSS velocities (geometry_msgs/msg/TwistWithCovarianceStamped, ENU), matched to the fixes by time stamp; null: none
  velocity_topic: null
  # antenna position from the IMU, body FRD [m]
  lever_arm: [0.0, 0.0, 0.0]
  # use GNSS positions in the filter
  position: true
  # use GNSS velocities in the filter (when the file has them)
  velocity: true
  # position sigma N, E, D where the file has none [m]
  sigma: [1.0, 1.0, 2.0]
  # velocity sigma N, E, D where the file has none [m/s]
  velocity_sigma: [0.1, 0.1, 0.2]
  # factor on every GNSS sigma (receivers' sigmas are often optimistic)
  sigma_scale: 1.0
  # factor on the GNSS velocity sigmas, on top of gnss.sigma_scale
  velocity_sigma_scale: 1.0
  # GNSS removed inside these [start, end] windows [s] (evaluation)
  outages: []
mag:
  # magnetometer log (CSV per the data contract, or with mag.format)
  file: null
  # column map for a foreign magnetometer CSV layout
  format: null
  # MCAP input: topic of the magnetometer messages (sensor_msgs/msg/MagneticField); null: the one topic of that type; none: no magnetometer from the MCAP
  topic: null
  # use magnetic heading updates in the filter
  heading: false
  # magnetic declination [deg], east positive
  declination: 0.0
  # magnetic heading sigma [deg]
  sigma: 2.0
  # hard-iron offset b of the magnetometer, body FRD [uT]; calibration m = (I + S)^-1 (m_meas - b); null: none
  hard_iron: null
  # soft-iron matrix S of the magnetometer, 3x3 or 9 numbers row by row [-] (m_meas = (I + S) m + b); null: none
  soft_iron: null
  # declination of the magnetic heading: wmm (World Magnetic Model at the position and time.date), config (mag.declination), auto (wmm when time.date is given, else config)
  declination_source: auto
  # alignment anomaly test: largest relative difference of the measured field magnitude from the model's [-] (0.05 = 5 %)
  intensity_tolerance: 0.05
  # alignment anomaly test: largest difference of the measured dip from the model's inclination [deg]
  dip_tolerance: 3.0
integrity:
  # input checks before the run (insproc check): faulty samples are excluded (the strapdown bridges the IMU's), the findings go to integrity.json
  input_checks: true
  # horizontal and vertical protection levels (hpl, vpl columns of trajectory.csv and forward.csv) from the filter's covariance and a GNSS-fault hypothesis bounded by the innovation gate (insproc.integrity.protection); written when the filter runs
  protection_levels: true
  # integrity risk of the protection levels, per output epoch: the probability that the error at an epoch exceeds its protection level [-]
  risk: 0.001
  # longest step forward of the IMU time stamps the run bridges with free inertial [s]; after a longer one (or a break of the time base that cannot be related) the run restarts from a new alignment, a segment (insproc.integrity.timebase)
  max_bridge: 60.0
  # the guard against suspect solutions (insproc.integrity.guard): a finished run whose own checks doubt it (most updates of an aiding type rejected, NIS far outside its band, biases far beyond the spec, forward and smoothed solutions apart) prints one line per finding and exits with status 1
  guard: true
  # guard: fewest updates of an aiding type for its rejection test
  guard_min_updates: 20
  # guard: an aiding type with more than this share of its updates rejected by the innovation gate is a finding [-]
  guard_rejected_share: 0.5
  # guard: share of a type's 30 s NIS windows outside the chi-square band, with its sigma far off by the tuning diagnostics, that is a finding [-]
  guard_nis_share: 0.5
  # guard: sigma factor of the tuning diagnostics (measurement sigma too small) that, with the NIS windows, is a finding [-]
  guard_sigma_too_small: 3.0
  # guard: the same for a sigma too large [-] (ZUPT and NHC sigmas 3-11x too large are usual and only make the solution conservative)
  guard_sigma_too_large: 30.0
  # guard: an estimated bias beyond this many sigmas of the IMU spec (run-to-run plus in-run growth) is a finding [-]
  guard_bias_sigmas: 15.0
  # guard: ... when it is so on at least this share of the filter epochs, or at the end [-]
  guard_bias_share: 0.1
  # guard: an estimated scale factor beyond this many *_scale_sd of the IMU spec is a finding [-] (where the filter has the states)
  guard_scale_sigmas: 15.0
  # guard: forward-smoothed horizontal separation, in forward sigmas (d^T P_forward^-1 d), that counts a filter epoch [-]
  guard_smoother_sigmas: 5.0
  # guard: share of the filter epochs so counted that is a finding [-]
  guard_smoother_share: 0.5
alignment:
  # fine alignment after the coarse one: a quasi-stationary Kalman filter with zero-velocity, zero-position and zero-angular-rate updates over the stationary start refines roll, pitch, heading and the biases
  fine: true
  # shortest rest levelled over: at the start of the log, else the first such quasi-static window within alignment.search of it (the run then starts there) [s]
  min_static: 5.0
  # a quasi-static window for the levelling is searched for this long from the start of the log [s]
  search: 60.0
  # lowest GNSS speed whose course over ground gives the heading [m/s] (its sigma: velocity sigma / speed, averaged over the stretch)
  track_min_speed: 5.0
  # GNSS track epochs averaged for the heading, from the first one [s]
  track_window: 10.0
  # largest heading change the gyros integrate over the averaged track stretch [deg]; a stretch that turns more is cut there, and one shorter than half alignment.track_window is passed over for the next; null: no limit
  track_straightness: null
  # in-motion levelling: the specific force (rotated by the gyros into the body frame of the alignment epoch) and the GNSS acceleration are averaged over this long [s]; at walking speed several strides, so that the gait's accelerations average out
  level_window: 2.0
  # how the body's x axis lies against the GNSS course: forward (along it on average: vehicles, a body-worn IMU, a hand-held device held in front, texting) or unknown (a device swinging in the hand or in a pocket: the course says nothing of its heading, which then comes from the magnetometer, the IMU messages' orientation or init.attitude)
  course_heading: forward
  # yaw 1-sigma of the orientation in the IMU messages (ROS sensor_msgs/Imu) where they declare no covariance [deg]
  reported_sigma: 10.0
init:
  # initial latitude, longitude [deg] and height [m]; default: first GNSS fix
  position: null
  # initial velocity north, east, down [m/s]; default: GNSS velocity or 0
  velocity: null
  # initial roll, pitch, yaw [deg]
  attitude: null
  # initial position sigma N, E, D [m]
  sigma_position: [1.0, 1.0, 1.0]
  # initial velocity sigma N, E, D [m/s]
  sigma_velocity: [0.1, 0.1, 0.1]
  # initial roll, pitch, yaw sigma [deg]
  sigma_attitude: [1.0, 1.0, 5.0]
time:
  # process from this time on [s, the logs' time base]
  start: null
  # process up to this time [s]
  end: null
  # UTC date of the log (YYYY-MM-DD, or a decimal year such as 2025.5) for the World Magnetic Model; the IMU time (GPS seconds of week) carries no date
  date: null
nav:
  # strapdown equations: ned (precision, local frame) or eci (inertial frame)
  mechanization: ned
  # free: integrate height (unstable without aiding); hold: keep the initial height (external height aiding)
  vertical_channel: free
filter:
  # run the Kalman filter; default: when there is aiding (GNSS, ZUPT, NHC, magnetometer)
  enabled: null
  # filter epoch interval: covariance propagation and constraints [s]
  interval: 0.1
  # chi-square innovation gate probability (null: accept all)
  gate: 0.9999
  # estimate accelerometer scale factors and cross-couplings (9 extra states)
  accel_errors: false
  # estimate gyro scale factors and cross-couplings (9 extra states)
  gyro_errors: false
  # estimate the GNSS antenna lever arm (3 extra states)
  lever_arm: false
  # estimate the IMU-to-vehicle mounting (boresight) angles for NHC and odometry (3 extra states; roll only where observable)
  mounting: false
  # initial 1-sigma of the mounting states (roll, pitch, yaw) about nhc.mounting [deg]: pitch and yaw cover a hand-mounted IMU; the roll, which the NHC observes only at second order, is held near its configured value
  mounting_sigma: [0.5, 3.0, 3.0]
  # estimate the gyro g-dependent bias matrix (9 extra states)
  g_sensitivity: false
  # estimate a land vehicle's tyre-sideslip coefficient for the lateral NHC (1 extra state)
  sideslip: false
  # estimate a land vehicle's suspension pitch per m/s^2 of longitudinal acceleration for the vertical NHC (1 extra state; v_z = k v_x a_x)
  suspension_pitch: false
  # scale the gyro noise PSD by the vibration power of the angular rates relative to the log's median, never below 1 (rough stretches of a land vehicle's ride)
  vibration_noise: false
  # factor on the IMU noise PSDs of the system noise
  noise_scale: 1.0
  # tune the noise scales before the run (GNSS sigma scale, the GNSS velocity sigma on its own where it is off by another factor, NHC, magnetic-heading, odometry or PDR step-speed and ZUPT sigmas, IMU noise PSD scale) by maximising the forward filter's innovation log-likelihood; the chosen factors go to run.json and the report
  autotune: false
  # autotune: the search runs the forward filter over the first this many seconds of the run [s] (null: all of it)
  autotune_span: 600.0
  # autotune: every factor stays within [1 / this, this] x its configured value
  autotune_max_factor: 10.0
  # raise every declared measurement sigma (the log's own or the config's) that is below the physical floor of its aiding type to it (insproc.estimation.noise_floor: GNSS position 5 mm, velocity 5 mm/s, odometry 0.02 m/s or 0.2 % of the speed, PDR 5 % of the speed, ZUPT 5 mm/s, magnetic heading 0.5 deg); counted in run.json
  noise_floor: true
  # adaptive measurement noise: per aiding type (GNSS position and velocity, odometry and PDR, ZUPT, magnetic heading), a window whose robust NIS ratio (all innovations, the gated-out ones too) says the declared sigma is too small scales that type's R for the following updates, back to 1 when consistent again; windows and factors in run.json (off, with filter.noise_floor off: the filter of before)
  adaptive: true
  # adaptive noise: length of a window [s] (at least 20 innovation components)
  adaptive_window: 10.0
  # adaptive noise: robust NIS ratio, median(nu^2 / S) / median(chi2(1)), above which a type's R is scaled (4: its sigma 2x too small)
  adaptive_threshold: 4.0
  # adaptive noise: largest factor on a type's declared sigma (R at most its square)
  adaptive_max_factor: 10.0
zupt:
  # zero-velocity updates while stationary (eqs. 94-95)
  enabled: false
  # zero-angular-rate updates while stationary (eqs. 98-99)
  zaru: false
  # zero-position updates over long stationary periods (eqs. 96-97)
  zero_position: false
  # stationary-detector window [s] (vehicles 0.5 s, foot-mounted 0.2 s)
  window: 0.5
  # detector threshold on the specific-force spread [m/s^2]
  accel_threshold: 0.05
  # detector threshold on the angular rate [deg/s]
  gyro_threshold: 0.5
  # stationary updates only while the solution is slower than this [m/s]
  max_speed: 1.0
  # zero-velocity measurement sigma [m/s]
  sigma: 0.01
  # ZARU's extra test: zero-angular-rate updates only while the mean angular rate w.r.t. the Earth over the filter interval is below this [deg/s] (a foot rolling over its toes is at rest in position, not in attitude); null: at every stationary epoch
  zaru_gyro_threshold: null
pedestrian:
  # foot-mounted INS: heading constraint at the start of each stance phase while the last strides are straight: straight (the course held at the start of the straight stretch), grid (the nearest of pedestrian.grid_directions dominant directions) or off
  heading: off
  # sigma of one heading constraint [deg]
  heading_sigma: 1.0
  # the last strides are straight when all their courses are within this of their mean [deg]
  straight_tolerance: 5.0
  # strides that must be straight (and flat, for the height)
  straight_strides: 3
  # number of dominant directions of the grid heading mode (4: corridors at right angles)
  grid_directions: 4
  # direction of the grid [deg]; null: the course of the first straight stretch
  grid_offset: null
  # grid mode: constrain only when the course is within this of a grid direction [deg]
  grid_tolerance: 15.0
  # foot-mounted INS: hold the stance height on flat floors (the last strides each changed the height by less than pedestrian.floor_tolerance)
  height: false
  # sigma of one height constraint [m]
  height_sigma: 0.05
  # largest height change of a stride on a flat floor [m]
  floor_tolerance: 0.1
  # shorter moves between stance phases are not strides [m]
  min_stride: 0.3
nhc:
  # land-vehicle non-holonomic constraints (eqs. 100-101)
  enabled: false
  # vehicle reference point (rear axle) from the IMU, body FRD [m]
  lever_arm: [0.0, 0.0, 0.0]
  # IMU roll, pitch, yaw relative to the vehicle [deg]
  mounting: [0.0, 0.0, 0.0]
  # lateral velocity sigma [m/s]
  sigma_lateral: 0.1
  # vertical velocity sigma [m/s] (covers suspension pitch)
  sigma_vertical: 0.1
  # skip the lateral constraint above this yaw rate [deg/s] (tyres slip in turns)
  yaw_rate_threshold: 2.865
  # instead of skipping the lateral constraint in turns, raise its sigma by this much per m/s^2 of lateral acceleration [s]
  turn_sigma: null
  # no constraint below this speed [m/s]
  min_speed: 0.5
odometry:
  # wheel odometry (CSV: time, vel_x [m/s] forward speed of the vehicle frame; optional vel_y, vel_z, sigma_vel_x/y/z [m/s], rate_x/y/z [rad/s], FRD; as `insproc convert` writes it from a ROS log and `insproc simulate` writes it), or with odometry.format; overrides the odometry of an MCAP or bag
  file: null
  # column map for a foreign odometry CSV layout (columns, units: velocity, sigma_vel, gyro; axes: the odometry frame to FRD; time)
  format: null
  # wheel-odometry velocity updates (the vehicle frame's forward speed at nhc.lever_arm); null: when the log has odometry
  enabled: null
  # odometry forward-speed sigma where the messages give none [m/s]
  sigma: 0.05
  # factor on the odometry messages' own sigmas (wheel-odometry covariances are often optimistic)
  sigma_scale: 1.0
  # odometer scale-factor error k (the odometry reads (1 + k) times the speed): the known value, or the start of its estimate with odometry.estimate_scale_factor
  scale_factor: 0.0
  # estimate the odometer scale-factor error (1 extra state, used with wheel odometry)
  estimate_scale_factor: false
  # initial 1-sigma of the estimated odometer scale-factor error [-]
  scale_factor_sigma: 0.02
  # MCAP input: topic of the wheel odometry (nav_msgs/msg/Odometry); null: the one topic of that type; none: not read
  topic: null
mcap:
  # MCAP input: GNSS sigmas from the messages' covariances (message; an absent or all-zero covariance gives gnss.sigma) or always from the config (ignore: gnss.sigma, gnss.velocity_sigma)
  gnss_covariance: message
  # MCAP input: sensor time from the messages' header.stamp (header) or from the MCAP log time (log) [s, Unix time]
  time: header
input:
  # ceiling on the bytes one input may give once read or decompressed [bytes]; null: the environment variable INSPROC_INPUT_MAX_BYTES, else 8 GiB. A text log also gives at most 200 x the bytes it takes on disk (at least 16 MiB), an MCAP or ROS 1 chunk at most 256 MiB: a compression bomb or a sparse file is refused in one line
  max_bytes: null
truth:
  # column map of the reference (report --truth, run --truth) when its header is not recognised: the gnss.format layout (columns time, lat, lon, height; units, delimiter, ...); the reference is then positions only
  format: null
output:
  # trajectory output rate [Hz]; default: the IMU rate
  rate: null
smoother:
  # backward pass after the forward filter: rts (Rauch-Tung-Striebel; trajectory.csv is then the smoothed solution, forward.csv the forward one) or none
  method: rts
pdr:
  # insproc run: the PDR strides' speeds (two steps' length over their duration) against the INS velocity averaged over each stride, and zero speed across the walking direction once its offset from the device's yaw is learned while GNSS is good (any way of carrying the device)
  aiding: false
  # insproc pdr: step length from the model of eq. 102 (model: c0 + cf f + cs var(f) + ch |dh| per motion type) or one fixed length (fixed: pdr.step_length)
  step_model: model
  # insproc pdr: the fixed step length [m]
  step_length: 0.7
  # insproc pdr: step-length coefficients per motion type, e.g. {walking: [c0 m, cf m/Hz, cs m/(m/s^2)^2, ch m/m]} (from an earlier pdr.json); null: the prior
  coefficients: null
  # insproc pdr: fit the step-length coefficients and the heading offset by least squares from the GNSS velocities (auto: when the GNSS log has velocities; gnss: required; none: never)
  calibrate: auto
  # insproc pdr: length of the GNSS windows of the step-length fit [s]
  calibration_window: 10.0
  # insproc pdr: step detection, specific-force peak above g [m/s^2]
  peak_threshold: 0.6
  # insproc pdr: step detection, fall below g between steps [m/s^2]
  valley_threshold: 0.3
  # insproc pdr: recognition window, +- around a peak [s]
  window: 0.15
  # insproc pdr: shortest step [s]
  min_step_interval: 0.25
  # insproc pdr: a longer pause between steps is standing [s]
  max_step_interval: 1.5
  # insproc pdr: motion type running above this step frequency [Hz]
  run_frequency: 2.4
  # insproc pdr: walking direction minus the device's yaw [deg] (a phone in a swinging right hand about -30, in a right trouser pocket about +60); null: learned from the GNSS (pdr.calibrate), 0 without it
  heading_offset: null
  # insproc pdr: time constant of the pull of the gyro heading to the magnetic heading [s]
  heading_tau: 20.0
  # insproc pdr: rate of track.csv [Hz]
  track_rate: 10.0
