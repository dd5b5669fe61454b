# A ramp under both wheel tracks: the front Axel climbs it with both wheels, then the rear one,
# so the body pitches while the front roll stays near zero (the four contacts stay coplanar,
# but they are not on the ground plane the rest of the rover stands on).
# Rover at the origin: front wheels at x = +0.6, rear wheels at x = -0.6. The ramp (2 m wide,
# centred on the path) starts at x = 2.1 and ends at x = 4.1; the rear wheels leave it when the
# body is at x = 4.7. 80 s at 0.1 m/s ends at body x = 8.0, rear wheels ~3.3 m past it.
name: full_width_ramp
description: >
  Straight path, 0.1 m/s, Kp = 0.1, a 0.12 m ramp (0.6 m up, 0.8 m top, 0.6 m down) 2 m wide,
  under both wheel tracks.
ground: {friction: 1.0, restitution: 0.0}
start: {x: 0.0, y: 0.0, yaw: 0.0}
path: {type: straight, heading: 0.0}
drive: {linear: 0.1, angular: 0.0, duration: 80.0}
controller: {kp: 0.1}
sensors: {profile: mems_vn100}
obstacles:
  - {type: ramp, x: 2.1, y: 0.0, up_length: 0.6, top_length: 0.8, down_length: 0.6,
     height: 0.12, width: 2.0}
