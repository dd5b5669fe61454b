# A small campaign for the tests and a first try: one terrain of each family and a shipped
# scenario, ON and OFF, one plant seed, short drives (8 runs, about a minute on 2 cores).
name: smoke
description: >
  One rough patch, one obstacle set on an arc and the flat scenario, compensation ON and OFF.
seed: 1
seeds: 1
modes: [on, off]
run_time_limit: 120
metrics: [final_heading_error_deg, final_lateral_offset_cm, max_lateral_offset_cm]
cases:
  - scenario: flat
    duration: 4
  - family: heightfield
    name: rough
    count: 1
    base: rough_straight
    speed: 0.4
    duration: 10
    rms_height: [0.01, 0.03]
    correlation_length: [0.5, 1.0]
    half_width: 1.5
  - family: obstacles
    name: ramps_on_arc
    count: 2
    base: flat
    speed: 0.3
    duration: 12
    path: {type: arc, radius: [4.0, 8.0], direction: both}
    obstacles:
      - {type: ramp, height: [0.05, 0.1], up_length: 0.5, top_length: [0.0, 0.4],
         down_length: 0.5, side: {choice: [right, left]}, yaw: [-0.3, 0.3]}
