# A CCW arc of radius 5 m (V = 0.1 m/s, omega = V / R = 0.02 rad/s) whose right wheel track
# (radius R + d/2 = 5.5 m about the centre (0, 5)) crosses a rounded bump.
# The bump sits at arc angle 0.5 rad on the right track:
#   x = 5.5 sin(0.5) = 2.637, y = 5 - 5.5 cos(0.5) = 0.173, its direction along the tangent
#   (yaw 0.5). The rear wheels are past it at arc angle ~0.5 + (1.2 + 0.3 + 0.25) / 5.5 = 0.82 rad
#   (wheelbase + half the bump + a wheel radius). 90 s * 0.02 rad/s = 1.8 rad of arc, so the
#   rover ends about 1 rad (5 m of track) past the bump with all wheels on flat ground.
name: arc_over_obstacle
description: >
  CCW arc of radius 5 m at 0.1 m/s, Kp = 1.0 (Zoe's gain, so the Axels settle on the arc's
  steer quickly from the straight start); the right wheels cross a 0.08 m rounded bump.
ground: {friction: 1.0}
start: {x: 0.0, y: 0.0, yaw: 0.0}
path: {type: arc, radius: 5.0}
drive: {linear: 0.1, angular: 0.02, duration: 100.0}
controller: {kp: 1.0}
obstacles:
  - {type: bump, x: 2.637, y: 0.173, length: 0.6, width: 0.5, height: 0.08, yaw: 0.5}
