# Slow wheeled rover (0.1-1 m/s; a planetary-rover test bed, a field robot): the car's
# non-holonomic constraints down to 0.1 m/s, no sideslip, suspension or mounting states (at
# these speeds they are barely observable: set filter.mounting and nhc.mounting for an IMU
# mounted askew); zero-velocity updates only while the solution is below
# 0.1 m/s, since at a steady crawl the IMU alone looks as still as at rest.  Alignment at
# its speed: levelled over 2 s at rest (or a quasi-static window in the first minute), the
# heading from the GNSS course at or above 0.2 m/s averaged over 20 s of a straight stretch
# (course sigma = velocity sigma / speed: 0.05 m/s at 0.5 m/s is 6 deg an epoch), carried
# back to the start by the gyros; in motion, levelled over 4 s.
zupt: {enabled: true, zaru: false, zero_position: false, window: 0.5 s, accel_threshold: 0.3 m/s^2,
       gyro_threshold: 1.0 deg/s, sigma: 0.02 m/s, max_speed: 0.1 m/s}
nhc: {enabled: true, sigma_lateral: 0.05 m/s, sigma_vertical: 0.05 m/s, yaw_rate_threshold: 10 deg/s,
      min_speed: 0.1 m/s}
filter: {accel_errors: true, gyro_errors: true}
alignment: {min_static: 2 s, track_min_speed: 0.2 m/s, track_window: 20 s,
            track_straightness: 5 deg, level_window: 4 s}
