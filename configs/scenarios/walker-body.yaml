# A walk with a body-worn (waist) consumer IMU and a GNSS receiver at 4 Hz (1.5 m, velocities
# 0.1 m/s), 2 s at rest before it sets off, no magnetometer: alignment at walking speed
# (platform preset pedestrian-body: the heading from the course of a straight stretch
# carried back to the start by the gyros).  Without the first segment it starts walking.
name: walker-body
seed: 12
start: {position: [52.2, 0.12, 20], heading: 30 deg}
platform: pedestrian
gait: {mount: body, step_length: 0.75 m, step_frequency: 1.85 Hz, cadence_variation: 3 %,
       length_variation: 2 %}
imu: {rate: 100 Hz, kind: rate, grade: consumer}
gnss: {rate: 4 Hz, sigma: [1.5, 1.5, 3], velocity_sigma: 0.1 m/s, fix: 1}
segments:
  - stationary: {duration: 2 s}
  - walk: {duration: 40 s}
  - turn: {angle: 90 deg, rate: 45 deg/s}
  - walk: {duration: 25 s}
  - turn: {angle: -120 deg, rate: 45 deg/s}
  - walk: {duration: 20 s}
