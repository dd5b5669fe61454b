# Parameters of the duaxel_path_follower node (ros2 run duaxel_control duaxel_path_follower
#   --ros-args --params-file <share>/config/duaxel_path_follower.yaml, where <share> is
#   $(ros2 pkg prefix --share duaxel_control)).
# Every parameter's meaning, unit and range: duaxel_path_follower --help.
# The rover's geometry and steering gain must match config/duaxel_controller.yaml: they set the
# passive turn limit R_min = wheelbase / (2 tan(max_steer_angle)) and the steer settling time
# wheel_separation / (2 kp) that lengthens the lookahead.
# /**/duaxel_path_follower: the node of that name in any namespace.
/**/duaxel_path_follower:
  ros__parameters:
    # --- pursuit ---
    cruise_speed: 0.3               # m/s on a straight path
    lookahead: 0.4                  # m at standstill, + settling_lookahead * V * d / (2 kp)
    settling_lookahead: 0.5         # share of the steer settling distance in the lookahead
    goal_tolerance: 0.05            # m from the last waypoint: stop, goal reached
    min_speed: 0.05                 # m/s, slowest driving speed
    max_lateral_acceleration: 0.1   # m/s^2, slows the rover in turns (V^2 |kappa|)
    approach_deceleration: 0.2      # m/s^2, braking profile into the goal
    odom_timeout: 0.5               # s, older odometry stops the rover (ERROR)
    corner_radius: 1.0              # m, polyline corners rounded at this radius (or less)
    max_pose_jump: 0.25             # m beyond what cruise_speed covers: an odom jump, stop
    max_cross_track: 1.0            # m off the path: stop (ERROR) until a new plan
    max_path_poses: 2000            # waypoints; a longer plan is refused unread

    # --- the rover (as config/duaxel_controller.yaml) ---
    wheelbase: 1.2                  # L, m
    wheel_separation: 1.0           # d, m
    kp: 1.0                         # steering feedback gain, (m/s)/rad
    max_steer_angle: 0.785          # rad

    # --- timing and frames (read-only) ---
    rate: 20.0                      # Hz, cmd_vel on the node clock (use_sim_time capable)
    diagnostics_rate: 2.0           # Hz, /diagnostics
    odom_frame_id: odom             # plan and odom must be in this frame
