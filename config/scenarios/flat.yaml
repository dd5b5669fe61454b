# No obstacles: the baseline. Straight drive at 0.1 m/s for 60 s on level ground.
name: flat
description: Level ground, straight path, 0.1 m/s, Kp = 0.1.
ground: {friction: 1.0}
start: {x: 0.0, y: 0.0, yaw: 0.0}
path: {type: straight, heading: 0.0}
drive: {linear: 0.1, angular: 0.0, duration: 70.0}
controller: {kp: 0.1}
obstacles: []
