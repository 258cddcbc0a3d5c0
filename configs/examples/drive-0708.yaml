# The whole real car drive in ../shared/data/drive-0708 (549 s; consumer MEMS IMU at 100 Hz in
# its raw logger format, u-blox RTK at 4 Hz as RTKLIB's .pos file), read as recorded:
#   insproc run configs/examples/drive-0708.yaml -o out-drive
# The same settings as the shipped sample (configs/examples/drive-0708-sample.yaml, its first
# 120 s; tests/unit/test_example_configs.py keeps the two equal but for the files).  The GNSS
# outage evaluation (benchmarks/real_drive.py, `make real-drive`) runs this config.
# Paths are relative to this file.
imu:
  file: ../../../shared/data/drive-0708/imu_1934.csv
  format:
    header: false
    skip_rows: 1                      # the first line is an incomplete recording
    skip_last_rows: 1                 # and so is the last
    columns: {accel_x: 0, accel_y: 1, accel_z: 2, gyro_x: 3, gyro_y: 4, gyro_z: 5, time: 6}
    units: {accel: g, gyro: deg/s, time: ms}
    # IMU tick clock -> GPS seconds of week (drift and the -0.125 s latency included)
    time: {scale: 1.000291666797, offset: 242999.736608 s}
    # sensor-to-body (FRD) mounting, built as Groves' Euler_to_CTM
    axes: {euler_deg: [180, -6.79, 185.35]}
  grade: consumer
  # the map above puts the IMU ~0.1 s late against the GNSS positions on this log (its -0.125 s
  # latency was found against the receiver's velocities, which lag the positions): the offset
  # is estimated from the motion of both and added (run.json: initial_state.imu_time_offset);
  # on the whole drive the smoothed error with all GNSS drops from 0.020 to 0.013 m RMS
  estimate_time_offset: true
  # White-noise PSDs for the filter from this IMU's vibration with the engine running (about
  # 0.15 m/s^2 RMS at 100 Hz: 0.15 / sqrt(50 Hz) = 2000 ug/sqrt(Hz)); the gyro figure covers
  # the part of its ~3 deg/s RMS vibration that does not average out over a filter interval.
  # On the whole drive (benchmarks/real_drive.py) these halve the smoothed error with GNSS
  # (0.034 -> 0.020 m RMS) and the 30 s outage maxima, against the consumer grade's noise.
  errors:
    accelerometer: {noise: 2000 ug/sqrt(Hz)}
    gyroscope: {noise: 3 deg/sqrt(h)}
gnss:
  file: ../../../shared/data/drive-0708/gnss_1934_sf.pos   # RTKLIB solution
  # RTKLIB's velocities (its Kalman filter's) lag its positions by ~0.13 s on this log: the
  # latency is estimated from the positions' slope and the velocities predicted accordingly
  estimate_velocity_latency: true
  lever_arm: [0, -0.05, 0]            # m, body FRD
  sigma_scale: 3                      # RTKLIB's ~1 cm sigmas are optimistic
  velocity_sigma: [0.1, 0.1, 0.2]
platform: car                         # NHC while moving, ZUPT at rest
filter:
  # the gyro noise PSD follows the ride: on this log the body bounce (gyro y) doubles on the
  # fastest stretch, where the sampled rates mis-integrate the bumps; with the PSD scaled by
  # the vibration power the 30 s outage there drops from 49 to 13 m forward, 2.0 to 1.2 m
  # smoothed (benchmarks/real_drive.py)
  vibration_noise: true
zupt:
  # this MEMS IMU reads ~3 deg/s RMS and 0.15 m/s^2 of vibration with the engine running
  gyro_threshold: 5 deg/s
  accel_threshold: 0.4 m/s^2
init:
  # position from the first RTK fix (through the lever arm); the car is at rest.
  velocity: [0, 0, 0]
  # roll and pitch levelled from the first 30 s of specific force; yaw is the GNSS course
  # when the car starts to move forward 37 s later.
  attitude: [-1.17, -0.04, -1.5]      # deg
nav:
  mechanization: ned
