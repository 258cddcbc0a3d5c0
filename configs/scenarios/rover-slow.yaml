# A slow wheeled rover (0.5 m/s; the car's attitude model, whose roll and pitch at this
# speed barely move) with a consumer IMU and an RTK-grade GNSS at 2 Hz (2 cm, velocities
# 0.03 m/s), already crawling when the log starts: in-motion alignment at 0.5 m/s (platform
# preset rover).
name: rover-slow
seed: 31
start: {time: 0 s, position: [28.3, -16.5, 2300], heading: -50 deg, speed: 0.5 m/s}
platform: car
imu: {rate: 100 Hz, kind: rate, grade: consumer}
gnss: {rate: 2 Hz, sigma: [0.02, 0.02, 0.04], velocity_sigma: 0.03 m/s, fix: 4}
segments:
  - cruise: {duration: 40 s}
  - turn: {angle: 60 deg, rate: 5 deg/s}
  - cruise: {duration: 30 s}
  - turn: {angle: -90 deg, rate: 5 deg/s}
  - cruise: {duration: 30 s}
