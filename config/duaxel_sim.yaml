# Parameters of the duaxel_sim node (ros2 run duaxel_control duaxel_sim --ros-args
#   --params-file $(ros2 pkg prefix --share duaxel_control)/config/duaxel_sim.yaml).
# Every parameter's meaning, unit and range: duaxel_sim --help.
# The rover geometry is not here: it lives in urdf/duaxel.urdf (the package's tests check it
# against config/duaxel_controller.yaml).
# /**/duaxel_sim: the node of that name in any namespace.
/**/duaxel_sim:
  ros__parameters:
    scenario: ""                  # scenario YAML or shipped name (ramp_left); "" = ramp_right
    physics_rate: 240.0           # [Hz] fixed physics step 1/physics_rate
    publish_rate: 50.0            # [Hz, simulated] joint_states / imu / ground_truth/odom
    real_time_factor: 1.0         # free-run pacing; 0 = as fast as possible
    lockstep: false               # true: physics only advances through advance() (tests, runner)
    seed: 0                       # sensor noise seed
    # Sensor model: the scenario's sensors: section (default: the realistic mems_vn100
    # profile). "" / -1 keep the scenario's; a profile ("ideal" = noiseless) replaces it.
    sensors:
      profile: ""                 # "" | ideal | mems_vn100
      imu_orientation_noise: -1.0         # [rad] white, 1 sigma per axis
      imu_orientation_bias: -1.0          # [rad] slowly varying bias, 1 sigma
      imu_angular_velocity_noise: -1.0    # [rad/s] white, 1 sigma
      gyro_bias: -1.0                     # [rad/s] slowly varying bias, 1 sigma
      imu_linear_acceleration_noise: -1.0 # [m/s^2] white, 1 sigma
      accelerometer_bias: -1.0            # [m/s^2] slowly varying bias, 1 sigma
      bias_correlation_time: -1.0         # [s] Gauss-Markov time constant of the biases
      joint_position_resolution: -1.0     # [rad] steer / roll encoder step
      wheel_speed_noise: -1.0             # [rad/s] white, 1 sigma
      wheel_position_resolution: -1.0     # [rad] wheel encoder step
    command_timeout: 0.5          # [s, simulated] zero the wheels when commands stop; 0 = never
    gui: false                    # pybullet GUI (needs a display)
    wheel_torque_limit: 30.0      # [N m] per wheel motor
    joint_damping: 0.5            # [N m s/rad] passive steer and roll joints
