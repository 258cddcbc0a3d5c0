# Small wheeled ground robot (0.3-2 m/s, differential drive) with wheel odometry: the
# rover's constraints and alignment, the odometry's forward speed as a velocity update
# (odometry.enabled: null, i.e. when the log has it), and its direction of travel in the
# alignment: the course is that of the body's x axis only while the wheels say it moves
# along it (reversed when driving backwards).  Levelled over 2 s at rest; the course at or
# above 0.3 m/s averaged over 10 s of a straight stretch.
zupt: {enabled: true, zaru: false, zero_position: false, window: 0.5 s, accel_threshold: 0.3 m/s^2,
       gyro_threshold: 1.0 deg/s, sigma: 0.02 m/s, max_speed: 0.1 m/s}
nhc: {enabled: true, sigma_lateral: 0.05 m/s, sigma_vertical: 0.05 m/s, yaw_rate_threshold: 10 deg/s,
      min_speed: 0.1 m/s}
filter: {accel_errors: true, gyro_errors: true}
alignment: {min_static: 2 s, track_min_speed: 0.3 m/s, track_window: 10 s,
            track_straightness: 5 deg, level_window: 3 s}
