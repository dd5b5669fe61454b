# Tuning example: the steering gain kp and the fused tilt's time constant, searched by Optuna
# (TPE) to minimise the 95th percentile of the final lateral offset with compensation ON over a
# training set of 12 terrains (rough ground and one-sided obstacles, 25 s drives), then judged
# against the shipped defaults on 12 held-out terrains it never saw.
# Run: scripts/run.sh campaign tune tune_gains --output results/tune_gains --trials 12 --jobs 2
name: tune_gains
description: >
  kp and tilt_time_constant against the p95 final lateral offset, compensation ON.
seed: 7
seeds: 1
modes: [on]
run_time_limit: 300
metrics: [final_lateral_offset_cm, final_heading_error_deg, max_lateral_offset_cm]
tune:
  parameters:
    controller.kp: {log: [0.1, 3.0]}
    controller.tilt_time_constant: {log: [1.0, 20.0]}
  objective: {metric: final_lateral_offset_cm, statistic: p95}
  mode: on
  seed: 0
cases:
  - family: heightfield
    name: train_rough
    count: 6
    base: rough_straight
    speed: 0.3
    duration: 25
    rms_height: [0.01, 0.04]
    correlation_length: [0.5, 1.5]
  - family: obstacles
    name: train_ramps
    count: 6
    base: flat
    speed: 0.3
    duration: 25
    obstacles:
      - {type: ramp, height: [0.05, 0.15], up_length: [0.4, 0.8], top_length: [0.0, 0.8],
         down_length: [0.4, 0.8], side: {choice: [right, left]}, yaw: [-0.5, 0.5]}
held_out:
  - family: heightfield
    name: held_rough
    count: 6
    base: rough_straight
    speed: 0.3
    duration: 25
    rms_height: [0.01, 0.04]
    correlation_length: [0.5, 1.5]
  - family: obstacles
    name: held_ramps
    count: 6
    base: flat
    speed: 0.3
    duration: 25
    obstacles:
      - {type: ramp, height: [0.05, 0.15], up_length: [0.4, 0.8], top_length: [0.0, 0.8],
         down_length: [0.4, 0.8], side: {choice: [right, left]}, yaw: [-0.5, 0.5]}
