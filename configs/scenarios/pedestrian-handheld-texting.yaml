# A 3-minute walk with a phone held in front of the chest for reading (screen up, top raised 30 deg, device yaw = walking direction +- 3 deg):
# normal, brisk and slow walking, turns, a stop.  Consumer IMU at 100 Hz, phone-grade GNSS at
# 4 Hz with a 30 s outage, a magnetometer.  The true steps come with the simulation
# (`insproc simulate` writes them to steps_truth.csv).
name: pedestrian-handheld-texting
seed: 41
start: {position: [52.2, 0.12, 20], heading: 30 deg}
platform: pedestrian
gait: {mount: texting, step_length: 0.72 m, step_frequency: 1.8 Hz, cadence_variation: 3 %,
       length_variation: 2 %}
imu: {rate: 100 Hz, kind: rate, grade: consumer}
gnss: {rate: 4 Hz, sigma: [3, 3, 6], velocity_sigma: 0.2 m/s, fix: 1, outages: [[100, 130]]}
mag: {rate: 20 Hz, declination: 0.5 deg, inclination: 67 deg, intensity: 49 uT, noise: 0.5 uT}
segments:
  - stationary: {duration: 2 s}
  - walk: {duration: 50 s}
  - turn: {angle: 90 deg, rate: 45 deg/s}
  - walk: {duration: 40 s, step_length: 0.82 m, step_frequency: 2.0 Hz}
  - turn: {angle: -90 deg, rate: 45 deg/s}
  - walk: {duration: 30 s, step_length: 0.6 m, step_frequency: 1.6 Hz}
  - stand: {duration: 8 s}
  - walk: {duration: 30 s}
  - turn: {angle: 180 deg, rate: 60 deg/s}
  - walk: {duration: 20 s}
  - stand: {duration: 5 s}
