# Parameters of the duaxel_sim node (ros2 run duaxel_control duaxel_sim
#   --ros-args --params-file config/duaxel_sim.yaml). Descriptions: docs/plant.md.
# The rover geometry is not here: it lives in urdf/duaxel.urdf (checked against
# config/duaxel_controller.yaml by test/test_urdf.py).
duaxel_sim:
  ros__parameters:
    scenario: ""                  # scenario YAML; "" = shipped config/scenarios/ramp_right.yaml
    physics_rate: 240.0           # [Hz] fixed physics step 1/physics_rate
    publish_rate: 50.0            # [Hz, simulated] joint_states / imu / odom
    real_time_factor: 1.0         # free-run pacing; 0 = as fast as possible
    lockstep: false               # true: physics only advances through advance() (tests, runner)
    seed: 0                       # IMU noise seed
    imu_noise_orientation: 0.0          # [rad] stddev
    imu_noise_angular_velocity: 0.0     # [rad/s] stddev
    imu_noise_linear_acceleration: 0.0  # [m/s^2] stddev
    command_timeout: 0.5          # [s, simulated] zero the wheels when commands stop; 0 = never
    gui: false                    # pybullet GUI (needs a display)
    wheel_torque_limit: 30.0      # [N m] per wheel motor
    joint_damping: 0.5            # [N m s/rad] passive steer and roll joints
