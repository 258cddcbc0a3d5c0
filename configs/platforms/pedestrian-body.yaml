# Body-worn IMU: ZUPT only when standing still (0.5 s window); no vehicle constraints.
zupt: {enabled: true, zaru: false, window: 0.5 s, accel_threshold: 0.2 m/s^2, gyro_threshold: 2 deg/s, sigma: 0.05 m/s}
nhc: {enabled: false}
# Alignment at walking speed: levelled over 1 s at rest (or a quasi-static window in the
# first minute), the heading from the course at or above 0.5 m/s averaged over 10 s of a
# straight stretch (the gyros turn less than 15 deg over it), carried back to the start.
alignment: {min_static: 1 s, track_min_speed: 0.5 m/s, track_window: 10 s,
            track_straightness: 15 deg, level_window: 4 s}
