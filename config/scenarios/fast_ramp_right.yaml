# The paper's ramp experiment three times faster (0.3 m/s): the velocity scaling and the dynamics
# of the passive joints matter more. Rover at the origin: front wheels touch the ground at x =
# +0.6, rear wheels at x = -0.6. The ramp's up-slope starts 1.5 m ahead of the front wheels (x =
# 2.1) and it ends at x = 4.1; the rear wheels leave it when the body is at x = 4.7. 27 s at 0.3
# m/s (after the 10 s the controller holds the wheels for its gyro calibration) brings the body to
# x = 8.1, so the rear wheels end ~3.4 m past the ramp with all wheels on flat ground.
name: fast_ramp_right
description: >
  Straight path, 0.3 m/s, Kp = 0.1, a 0.12 m ramp (0.6 m up, 0.8 m top, 0.6 m down) under the
  right wheel track.
ground: {friction: 1.0, restitution: 0.0}
start: {x: 0.0, y: 0.0, yaw: 0.0}
path: {type: straight, heading: 0.0}
drive: {linear: 0.3, angular: 0.0, duration: 37.0}
controller: {kp: 0.1}
obstacles:
  - type: ramp
    side: right
    x: 2.1
    up_length: 0.6
    top_length: 0.8
    down_length: 0.6
    height: 0.12
    width: 0.5
