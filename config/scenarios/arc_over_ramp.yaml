# A clockwise arc of radius 5 m (V = 0.1 m/s, omega = -0.02 rad/s) whose left wheel track
# (radius R + d/2 = 5.5 m about the centre (0, -5)) crosses the paper's ramp.
# The ramp's up-slope starts on that track at arc angle 0.4 rad, (5.5 sin 0.4, -5 + 5.5 cos 0.4)
# = (2.142, 0.066), and runs along the chord of the 2 m of track it covers (yaw -0.582, the
# track's heading at its middle); the track bows 9 cm into the ramp's 0.6 m width at the
# middle. The rear wheels leave it at arc angle ~1.03 rad; 90 s * 0.02 rad/s = 1.8 rad of arc,
# so the rover ends ~4 m of track past it with all wheels on flat ground.
name: arc_over_ramp
description: >
  Clockwise arc of radius 5 m at 0.1 m/s, Kp = 1.0; the left (outer) wheels cross a 0.12 m
  ramp (0.6 m up, 0.8 m top, 0.6 m down).
ground: {friction: 1.0, restitution: 0.0}
start: {x: 0.0, y: 0.0, yaw: 0.0}
path: {type: arc, radius: -5.0}
drive: {linear: 0.1, angular: -0.02, duration: 90.0}
controller: {kp: 1.0}
sensors: {profile: mems_vn100}
obstacles:
  - {type: ramp, x: 2.142, y: 0.066, up_length: 0.6, top_length: 0.8, down_length: 0.6,
     height: 0.12, width: 0.6, yaw: -0.582}
