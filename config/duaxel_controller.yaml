# Parameters of the duaxel_controller node (ros2 run duaxel_control duaxel_controller
#   --ros-args --params-file $(ros2 pkg prefix --share duaxel_control)/config/duaxel_controller.yaml).
# Every parameter's meaning, unit and range: duaxel_controller --help.
# Geometry must match urdf/duaxel.urdf (the package's tests check it).
# /**/duaxel_controller: the node of that name in any namespace (-r __ns:=/rover2 too); a section
# keyed duaxel_controller: would apply to /duaxel_controller only.
/**/duaxel_controller:
  ros__parameters:
    # --- geometry [m] (paper Table 1) ---
    wheelbase: 1.2          # L, between the two steering joints
    wheel_separation: 1.0   # d, between the wheel centres of one Axel
    wheel_radius: 0.25      # r
    axle_drop: 0.15         # b, steering joint height above the wheel axis

    # --- control law (paper Eqs. 2-3) ---
    kp: 1.0                   # steering feedback gain, (m/s)/rad; steer time constant d / (2 kp)
                              # = 0.5 s (the paper's 0.1 is 5 s: its scenarios set it)
    roll_compensation: true   # false = the 2D law of Eq. 2 (changeable at run time)
    steer_compensation: true  # Alg. 1 Psi_comp (with roll_compensation)
    velocity_scaling: true    # Alg. 2 s_comp (with roll_compensation)
    max_steer_angle: 0.785    # rad, |Psi| limit of the targets, in (0, pi/2)
    max_wheel_speed: 10.0     # rad/s per wheel; all four are scaled together above it

    # --- command limits (diff_drive_controller naming; magnitudes, symmetric fwd/rev) ---
    linear:
      x:
        max_velocity: 1.0       # m/s
        max_acceleration: 0.5   # m/s^2 while |V| grows
        max_deceleration: 1.0   # m/s^2 while |V| shrinks (also braking on cmd_vel timeout)
        max_jerk: 0.0           # m/s^3, 0 = no jerk limit
    angular:
      z:
        max_velocity: 1.0       # rad/s
        max_acceleration: 1.0   # rad/s^2
        max_deceleration: 2.0   # rad/s^2
        max_jerk: 0.0           # rad/s^3, 0 = no jerk limit

    # --- roll compensation solver (Alg. 1) and slope scaling (Alg. 2) ---
    newton_tolerance: 1.0e-10   # rad
    newton_max_iterations: 10
    newton_max_step: 0.5        # rad
    max_terrain_slope: 0.6      # rad, caps s_comp at 1/cos of it
    slope_min_travel: 0.005     # m of wheel travel per slope measurement
    slope_window: 0.1           # m of wheel travel over which each wheel's slope is fitted
    ground_reference: terrain   # terrain (the wheels' tracks) | contacts (the paper's)
    terrain_publish_rate: 2.0   # Hz, terrain/contact_points and terrain/surface; 0 = off (read-only)

    # --- timing and safety ---
    control_rate: 50.0          # Hz (read-only)
    control_trigger: timer      # timer | joint_states | manual (read-only)
    diagnostics_rate: 2.0       # Hz, /diagnostics (read-only)
    cmd_vel_timeout: 0.5        # s, then brake to zero through the deceleration limits
    sensor_timeout: 0.5         # s, then zero wheel commands at once + ERROR
    sensor_startup_grace: 5.0   # s after the first step: none received yet is a WARN, then ERROR
    sensor_freshness: stamp     # stamp | arrival (age of joint_states/imu by header stamp too)
    fault_hold_time: 0.5        # s, shortest stop after an unusable joint_states/imu
    max_tilt: 0.8               # rad, body tilt beyond which the rover stops (ERROR tipping)
    tilt_source: fused          # fused (gyro + accelerometer) | orientation (the AHRS's own)
    tilt_time_constant: 5.0     # s, accelerometer averaging of the fused tilt
    tilt_disagreement_warn: 0.1   # rad, two tilt sources further apart (filtered): WARN
    tilt_disagreement_stop: 0.3   # rad, ... this far apart: imu refused (stop + ERROR)
    tilt_check_time: 0.5        # s, low-pass of the tilt sources' differences
    accelerometer_gated_warn_time: 2.0  # s, accelerometer gated out this long: WARN
    wheel_tracking_tolerance: 1.0   # rad/s, measured vs commanded wheel speed
    wheel_tracking_warn_time: 0.4   # s not following -> WARN naming the wheel
    wheel_tracking_error_time: 0.8  # s not following -> ERROR naming the wheel
    max_message_size: 65536     # bytes, larger joint_states/imu/cmd_vel dropped unread (read-only)
    steer_joint_limit: 1.1      # rad, |steer| reading refused above it (joint range 1.0)
    roll_joint_limit: 0.6       # rad, |front roll| reading refused above it (joint range 0.5)
    steer_rate_limit: 10.0      # rad/s, a steer reading that moved faster is refused
    roll_rate_limit: 10.0       # rad/s, a front roll reading that moved faster is refused
    wheel_velocity_limit: 30.0  # rad/s, |wheel velocity| reading refused above it
    gyro_range: 34.9            # rad/s, imu refused with a rate beyond (2000 deg/s full scale)
    accelerometer_range: 156.9  # m/s^2, imu refused with an acceleration beyond (16 g)
    use_stamped_vel: false      # cmd_vel as TwistStamped (read-only)
    sensor_qos: reliable        # reliable | best_effort (joint_states, imu; read-only)

    # --- odometry (3D contact kinematics; REP-105 odom -> base_link) ---
    odom_frame_id: odom         # read-only
    base_frame_id: base_link    # read-only
    enable_odom_tf: false       # /tf needs tf2_msgs (a ROS install; not in the PyPI wheels)
    # added to the propagated covariances (odom carries the estimate's own; 0 = nothing added)
    pose_covariance_diagonal: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    twist_covariance_diagonal: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    odom_startup_calibration: true        # hold the wheels until the gyro is calibrated (read-only)
    odom_gyro_bias_tracking_time: 300.0   # s, z gyro bias follows the wheels; 0 = off (read-only)

    # --- joint names in joint_states (read-only) ---
    rear_steer_joint: rear_steer_joint
    front_steer_joint: front_steer_joint
    front_roll_joint: front_roll_joint
    wheel_joints: [rear_left_wheel_joint, rear_right_wheel_joint,
                   front_left_wheel_joint, front_right_wheel_joint]
