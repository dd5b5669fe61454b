# A long obstacle course for benchmarks/soak.py: 30 minutes straight at 0.1 m/s (180 m) over
# alternating one-sided ramps, bumps and low boxes under either wheel track, one every 3 m; the
# drive lasts 1850 s (185 m) so that the last obstacle (a bump at x = 179.5 m) is behind the
# rover and the final figures are taken on flat ground.
name: obstacle_course
description: 180 m straight, 60 obstacles alternating right/left (ramps, bumps, low boxes)
ground: {friction: 1.0, restitution: 0.0}
start: {x: 0.0, y: 0.0, yaw: 0.0}
path: {type: straight, heading: 0.0}
drive: {linear: 0.1, angular: 0.0, duration: 1860.0}
controller: {kp: 0.1}
obstacles:
  - {type: ramp, x: 2.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: ramp, x: 5.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: bump, x: 8.5, side: right, length: 0.8, width: 0.5, height: 0.08}
  - {type: bump, x: 11.5, side: left, length: 0.8, width: 0.5, height: 0.08}
  - {type: ramp, x: 14.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: ramp, x: 17.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: box, x: 20.6, y: -0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: box, x: 23.6, y: 0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: ramp, x: 26.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: ramp, x: 29.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: bump, x: 32.5, side: right, length: 0.8, width: 0.5, height: 0.08}
  - {type: bump, x: 35.5, side: left, length: 0.8, width: 0.5, height: 0.08}
  - {type: ramp, x: 38.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: ramp, x: 41.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: box, x: 44.6, y: -0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: box, x: 47.6, y: 0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: ramp, x: 50.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: ramp, x: 53.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: bump, x: 56.5, side: right, length: 0.8, width: 0.5, height: 0.08}
  - {type: bump, x: 59.5, side: left, length: 0.8, width: 0.5, height: 0.08}
  - {type: ramp, x: 62.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: ramp, x: 65.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: box, x: 68.6, y: -0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: box, x: 71.6, y: 0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: ramp, x: 74.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: ramp, x: 77.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: bump, x: 80.5, side: right, length: 0.8, width: 0.5, height: 0.08}
  - {type: bump, x: 83.5, side: left, length: 0.8, width: 0.5, height: 0.08}
  - {type: ramp, x: 86.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: ramp, x: 89.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: box, x: 92.6, y: -0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: box, x: 95.6, y: 0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: ramp, x: 98.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: ramp, x: 101.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: bump, x: 104.5, side: right, length: 0.8, width: 0.5, height: 0.08}
  - {type: bump, x: 107.5, side: left, length: 0.8, width: 0.5, height: 0.08}
  - {type: ramp, x: 110.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: ramp, x: 113.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: box, x: 116.6, y: -0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: box, x: 119.6, y: 0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: ramp, x: 122.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: ramp, x: 125.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: bump, x: 128.5, side: right, length: 0.8, width: 0.5, height: 0.08}
  - {type: bump, x: 131.5, side: left, length: 0.8, width: 0.5, height: 0.08}
  - {type: ramp, x: 134.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: ramp, x: 137.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: box, x: 140.6, y: -0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: box, x: 143.6, y: 0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: ramp, x: 146.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: ramp, x: 149.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: bump, x: 152.5, side: right, length: 0.8, width: 0.5, height: 0.08}
  - {type: bump, x: 155.5, side: left, length: 0.8, width: 0.5, height: 0.08}
  - {type: ramp, x: 158.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: ramp, x: 161.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.1}
  - {type: box, x: 164.6, y: -0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: box, x: 167.6, y: 0.5, length: 1.0, width: 0.5, height: 0.03}
  - {type: ramp, x: 170.1, side: right, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: ramp, x: 173.1, side: left, up_length: 0.6, top_length: 0.4, down_length: 0.6, height: 0.12}
  - {type: bump, x: 176.5, side: right, length: 0.8, width: 0.5, height: 0.08}
  - {type: bump, x: 179.5, side: left, length: 0.8, width: 0.5, height: 0.08}
