# Hand-held device (a phone or a hand-held IMU) carried by a walker: ZUPT only when standing
# still, no vehicle constraints, as body-worn.  The device's yaw against the walking
# direction is not known: held in front (texting) its x axis points along the walk, but
# swinging in the hand or in a pocket it points anywhere, so the GNSS course does not give
# its heading (alignment.course_heading: unknown).  The heading then comes from the
# magnetometer (mag.file), the orientation in the IMU messages, or init.attitude (yaw); a
# device known to be held in front may set alignment.course_heading: forward.  Levelling
# over 1 s at rest, or in motion over 4 s of walking (whole strides).
zupt: {enabled: true, zaru: false, window: 0.5 s, accel_threshold: 0.2 m/s^2, gyro_threshold: 2 deg/s, sigma: 0.05 m/s}
nhc: {enabled: false}
# With a magnetometer log the filter takes magnetic heading updates as well (without one the
# key does nothing): the course does not tell the device's heading, and on a straight walk
# the GNSS velocity hardly observes it, so the heading of the alignment would otherwise
# wander with the gyros.  Sigma 5 deg: the levelling of the compass (eq. 62) carries the
# INS tilt error into the heading with tan(inclination), 2.4 at 67 deg, and a consumer
# accelerometer's 10 mg bias leaves the tilt unknown by about 0.6 deg.
mag: {heading: true, sigma: 5 deg}
alignment: {min_static: 1 s, course_heading: unknown, track_min_speed: 0.5 m/s, track_window: 10 s,
            track_straightness: 15 deg, level_window: 4 s}
