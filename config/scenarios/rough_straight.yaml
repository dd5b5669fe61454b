# Rough ground: 21 m straight at 0.2 m/s over a seeded Gaussian random height field
# (RMS 3 cm, correlation length 0.8 m) from x = 1 to 18 m, 4 m wide (y = -2 .. 2), fading to
# the flat ground over 0.8 m at its edges. The rover starts on flat ground (front wheels at
# x = 0.6) and ends with the rear wheels ~2.4 m past the field (body at x = 21).
name: rough_straight
description: >
  Straight path, 0.2 m/s, Kp = 0.1, 20 m over rough ground (RMS 3 cm, correlation 0.8 m,
  seed 1) with the default realistic sensors.
ground: {friction: 1.0, restitution: 0.0}
start: {x: 0.0, y: 0.0, yaw: 0.0}
path: {type: straight, heading: 0.0}
drive: {linear: 0.2, angular: 0.0, duration: 115.0}
controller: {kp: 0.1}
sensors: {profile: mems_vn100}
obstacles:
  - {type: heightfield, seed: 1, rms_height: 0.03, correlation_length: 0.8,
     extent: [1.0, 18.0, -2.0, 2.0], cell: 0.1}
