# Body-worn IMU: ZUPT only when standing still (0.5 s window).
zupt: {enabled: true, zaru: false, window: 0.5 s, accel_threshold: 0.2 m/s^2, gyro_threshold: 2 deg/s, sigma: 0.05 m/s}
# Pedestrian non-holonomic constraint: a trunk (waist, chest) moves along its x axis on
# average, so its lateral and vertical velocity are zero but for the gait's sway and
# bounce (a waist IMU at 1.4 m/s: 0.09 m/s lateral, 0.2 m/s vertical 1-sigma, periodic at
# the stride and step frequencies; their mean over a second is below 0.02 m/s).  The
# sigmas cover the instantaneous sway, so that the filter's 10 updates a second claim no
# more than the mean holds (0.2 m/s at 10 Hz is 0.06 m/s over a second).  Without it the
# GNSS velocity hardly observes the heading on a straight walk.  The trunk stays upright on
# stairs and slopes, so the vertical sigma covers a climb (0.3 m/s on stairs) as well; the
# heading comes from the lateral row.  A walker does not slip like a tyre: the lateral
# constraint holds in turns too (the trunk's yaw sway alone turns it at 30 deg/s), hence
# the high yaw-rate threshold.
nhc: {enabled: true, sigma_lateral: 0.2 m/s, sigma_vertical: 0.5 m/s, yaw_rate_threshold: 180 deg/s,
      min_speed: 0.5 m/s}
# Alignment at walking speed: levelled over 1 s at rest (or a quasi-static window in the
# first minute), the heading from the course at or above 0.5 m/s averaged over 10 s of a
# straight stretch (the gyros turn less than 15 deg over it), carried back to the start.
alignment: {min_static: 1 s, track_min_speed: 0.5 m/s, track_window: 10 s,
            track_straightness: 15 deg, level_window: 4 s}
