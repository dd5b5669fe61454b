# A wide ramp turned 0.5 rad (29 deg) across the path, so its slope runs diagonally under the
# rover: the left wheels meet each edge 0.55 m before the right ones, and the body rolls and
# pitches at once. The ramp's up-slope edge passes through (2.0, 0.0); along its own direction
# it rises 0.12 m over 0.8 m, stays up for 0.8 m and comes down over 0.8 m; 5 m wide, so the
# wheels never reach its sides. Its down-slope edge crosses the right wheel track at x = 5.0;
# 90 s at 0.1 m/s ends at body x = 9.0, rear wheels ~3.4 m past it.
name: oblique_ramp
description: >
  Straight path, 0.1 m/s, Kp = 0.1, a 0.12 m ramp (0.8 m up, 0.8 m top, 0.8 m down), 5 m wide,
  turned 0.5 rad across the path.
ground: {friction: 1.0, restitution: 0.0}
start: {x: 0.0, y: 0.0, yaw: 0.0}
path: {type: straight, heading: 0.0}
drive: {linear: 0.1, angular: 0.0, duration: 90.0}
controller: {kp: 0.1}
sensors: {profile: mems_vn100}
obstacles:
  - {type: ramp, x: 2.0, y: 0.0, up_length: 0.8, top_length: 0.8, down_length: 0.8,
     height: 0.12, width: 5.0, yaw: 0.5}
