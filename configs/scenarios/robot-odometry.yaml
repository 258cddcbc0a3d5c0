# A small wheeled robot (1 m/s) with a consumer IMU and a GNSS at 4 Hz (0.5 m, velocities
# 0.05 m/s) and wheel odometry (forward speed, 10 Hz, 5 cm/s; odometry.csv, for
# `insproc run --odometry odometry.csv`).  5 s at rest, then it drives off (platform preset robot).
name: robot-odometry
seed: 41
start: {time: 0 s, position: [48.1, 11.6, 520], heading: 120 deg, speed: 0 m/s}
platform: car
imu: {rate: 100 Hz, kind: rate, grade: consumer}
gnss: {rate: 4 Hz, sigma: [0.5, 0.5, 1.0], velocity_sigma: 0.05 m/s, fix: 2}
odometry: {rate: 10 Hz, sigma: 0.05 m/s, scale_factor: 0}
segments:
  - stationary: {duration: 5 s}
  - accelerate: {speed: 1 m/s, acceleration: 0.5 m/s^2}
  - cruise: {duration: 25 s}
  - turn: {angle: 90 deg, rate: 15 deg/s}
  - cruise: {duration: 20 s}
  - turn: {angle: -90 deg, rate: 15 deg/s}
  - cruise: {duration: 20 s}
