# A ramp under the right wheels, then one under the left wheels: the compensation has to swap the
# flatter side. Right ramp x = 2.1 .. 4.1, left ramp x = 6.0 .. 8.0; the rear wheels leave the
# second ramp at body x = 8.6, and 120 s at 0.1 m/s (after the 10 s gyro calibration hold) ends at
# body x = 12.0 (rear wheels ~3.4 m past it).
name: ramps_both_sides
description: Straight path, 0.1 m/s, a 0.12 m ramp under the right wheels then one under the left.
ground: {friction: 1.0}
start: {x: 0.0, y: 0.0, yaw: 0.0}
path: {type: straight, heading: 0.0}
drive: {linear: 0.1, angular: 0.0, duration: 130.0}
controller: {kp: 0.1}
obstacles:
  - {type: ramp, side: right, x: 2.1, up_length: 0.6, top_length: 0.8, down_length: 0.6,
     height: 0.12, width: 0.5}
  - {type: ramp, side: left, x: 6.0, up_length: 0.6, top_length: 0.8, down_length: 0.6,
     height: 0.12, width: 0.5}
