# A field of rounded rocks alternating under the right and the left wheel track: ten bumps
# (0.5 m long, 0.4 m wide, 5-8 cm high) every 0.9 m from x = 2.0 to x = 10.1, so one Axel is
# often on a rock of one side while the other Axel is on a rock of the other. The rear wheels
# leave the last one at body x ~ 11.2; 130 s at 0.1 m/s ends at body x = 13.0.
name: rock_field
description: >
  Straight path, 0.1 m/s, Kp = 0.1, ten rounded rocks (5-8 cm) alternating under the right and
  the left wheel track, one every 0.9 m.
ground: {friction: 1.0, restitution: 0.0}
start: {x: 0.0, y: 0.0, yaw: 0.0}
path: {type: straight, heading: 0.0}
drive: {linear: 0.1, angular: 0.0, duration: 130.0}
controller: {kp: 0.1}
sensors: {profile: mems_vn100}
obstacles:
  - {type: bump, x: 2.0, side: right, length: 0.5, width: 0.4, height: 0.05}
  - {type: bump, x: 2.9, side: left, length: 0.5, width: 0.4, height: 0.07}
  - {type: bump, x: 3.8, side: right, length: 0.5, width: 0.4, height: 0.06}
  - {type: bump, x: 4.7, side: left, length: 0.5, width: 0.4, height: 0.08}
  - {type: bump, x: 5.6, side: right, length: 0.5, width: 0.4, height: 0.05}
  - {type: bump, x: 6.5, side: left, length: 0.5, width: 0.4, height: 0.07}
  - {type: bump, x: 7.4, side: right, length: 0.5, width: 0.4, height: 0.06}
  - {type: bump, x: 8.3, side: left, length: 0.5, width: 0.4, height: 0.08}
  - {type: bump, x: 9.2, side: right, length: 0.5, width: 0.4, height: 0.05}
  - {type: bump, x: 10.1, side: left, length: 0.5, width: 0.4, height: 0.07}
