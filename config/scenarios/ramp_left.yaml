# The paper's experiment (Aucone & McGarey, Sec. 4): drive straight (desired heading 0) at 0.1 m/s
# with Kp = 0.1 while the left wheels cross a ramp. Rover at the origin: front wheels touch the
# ground at x = +0.6, rear wheels at x = -0.6. The ramp's up-slope starts 1.5 m ahead of the front
# wheels (x = 2.1) and it ends at x = 4.1; the rear wheels leave it when the body is at x = 4.7. 80
# s at 0.1 m/s (after the 10 s the controller holds the wheels for its gyro calibration) brings the
# body to x = 8.0, so the rear wheels end ~3.3 m past the ramp with all wheels on flat ground.
name: ramp_left
description: >
  Straight path, 0.1 m/s, Kp = 0.1, a 0.12 m ramp (0.6 m up, 0.8 m top, 0.6 m down) under the
  left wheel track.
ground: {friction: 1.0, restitution: 0.0}
start: {x: 0.0, y: 0.0, yaw: 0.0}
path: {type: straight, heading: 0.0}
drive: {linear: 0.1, angular: 0.0, duration: 90.0}
controller: {kp: 0.1}
obstacles:
  - type: ramp
    side: left
    x: 2.1
    up_length: 0.6
    top_length: 0.8
    down_length: 0.6
    height: 0.12
    width: 0.5
