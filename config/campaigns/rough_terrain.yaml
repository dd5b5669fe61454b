# The reference campaign: compensation ON against OFF over 60 sampled terrains (rough ground on
# straights and on arcs of either direction, one-sided and oblique obstacles, obstacles on
# arcs, rocks on rough ground), three plant seeds each, the realistic default sensors: 360
# runs of 25-30 s simulated. Run: scripts/run.sh campaign run rough_terrain --output
# results/rough_terrain --jobs 2 (docs/campaigns.md).
name: rough_terrain
description: >
  Roll compensation ON vs OFF over 60 sampled terrains of five families, 3 plant seeds each,
  mems_vn100 sensors.
seed: 2026
seeds: 3
modes: [on, off]
run_time_limit: 300
metrics: [final_heading_error_deg, final_lateral_offset_cm, max_lateral_offset_cm,
          final_steer_misalignment_deg, odom_drift_pct]
cases:
  # Rough ground on a straight at the paper's gain (kp 0.1, from rough_straight).
  - family: heightfield
    name: rough_straight
    count: 16
    base: rough_straight
    speed: 0.3
    duration: 30
    rms_height: [0.01, 0.05]
    correlation_length: [0.4, 1.5]
    half_width: 2.0
    friction: [0.6, 1.0]
  # Rough ground on arcs of 4-10 m, left and right, at Zoe's gain (kp 1.0, from rough_arc).
  - family: heightfield
    name: rough_arc
    count: 12
    base: rough_arc
    speed: 0.3
    duration: 30
    path: {type: arc, radius: [4.0, 10.0], direction: both}
    rms_height: [0.01, 0.04]
    correlation_length: [0.5, 1.5]
    half_width: 1.5
    friction: [0.6, 1.0]
  # One-sided and oblique ramps and bumps under either wheel track, straight, kp 0.1.
  - family: obstacles
    name: one_sided
    count: 12
    base: flat
    speed: 0.3
    duration: 25
    obstacles:
      - {type: ramp, height: [0.05, 0.15], up_length: [0.4, 0.8], top_length: [0.0, 0.8],
         down_length: [0.4, 0.8], side: {choice: [right, left]}, yaw: [-0.5, 0.5]}
      - {type: bump, count: [0, 1], height: [0.03, 0.08], length: [0.4, 0.8],
         side: {choice: [right, left]}}
  # Ramps, bumps and low boxes on arcs of 4-10 m, either direction, kp 1.0.
  - family: obstacles
    name: obstacle_arcs
    count: 10
    base: arc_over_obstacle
    speed: 0.3
    duration: 30
    path: {type: arc, radius: [4.0, 10.0], direction: both}
    obstacles:
      - {type: ramp, count: [0, 1], height: [0.05, 0.12], up_length: 0.6, top_length: [0.0, 0.6],
         down_length: 0.6, side: {choice: [right, left]}, yaw: [-0.3, 0.3]}
      - {type: bump, count: [1, 2], height: [0.03, 0.08], length: [0.4, 0.8],
         side: {choice: [right, left]}}
      - {type: box, count: [0, 1], height: [0.02, 0.04], length: [0.4, 0.8], width: 0.5,
         side: {choice: [right, left]}, yaw: [-0.5, 0.5]}
  # Rocks (bumps and low boxes) anywhere across both tracks on mild rough ground, kp 0.1.
  - family: heightfield
    name: rocks_on_rough
    count: 10
    base: rough_straight
    speed: 0.3
    duration: 30
    rms_height: [0.005, 0.02]
    correlation_length: [0.5, 1.2]
    half_width: 2.0
    obstacles:
      - {type: bump, count: [1, 3], height: [0.03, 0.08], length: [0.4, 0.8], width: [0.3, 0.6],
         y: [-0.7, 0.7]}
      - {type: box, count: [0, 2], height: [0.02, 0.05], length: [0.3, 0.6], width: [0.3, 0.6],
         side: {choice: [right, left]}, yaw: [-0.8, 0.8]}
