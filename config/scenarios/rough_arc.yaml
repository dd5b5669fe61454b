# A CCW arc of radius 6 m at 0.2 m/s (omega = V / R = 0.03333 rad/s) over the ground of
# rough_straight (seed 1, RMS 3 cm, correlation 0.8 m), here over x = 0.8 .. 7.5 m,
# y = -1.5 .. 9 m. The turn centre is (0, 6). The field begins 0.2 m ahead of the front wheels
# and the wheels leave it where the arc crosses y = 9 (arc angle ~2.15 rad); 78 s of driving
# is 15.6 m of arc (2.6 rad), so all wheels end ~2.4 m past it on flat ground.
name: rough_arc
description: >
  CCW arc of radius 6 m at 0.2 m/s, Kp = 1.0, over rough ground (RMS 3 cm, correlation
  0.8 m, seed 1) with the default realistic sensors.
ground: {friction: 1.0, restitution: 0.0}
start: {x: 0.0, y: 0.0, yaw: 0.0}
path: {type: arc, radius: 6.0}
drive: {linear: 0.2, angular: 0.033333333333, duration: 88.0}
controller: {kp: 1.0}
sensors: {profile: mems_vn100}
obstacles:
  - {type: heightfield, seed: 1, rms_height: 0.03, correlation_length: 0.8,
     extent: [0.8, 7.5, -1.5, 9.0], cell: 0.1}
