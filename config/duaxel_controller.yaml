# Parameters of the duaxel_controller node (ros2 run duaxel_control duaxel_controller
#   --ros-args --params-file config/duaxel_controller.yaml).
# Geometry must match urdf/duaxel.urdf (test_geometry_consistency checks it).
duaxel_controller:
  ros__parameters:
    # --- geometry [m] (paper Table 1) ---
    wheelbase: 1.2          # L, between the two steering joints
    wheel_separation: 1.0   # d, between the wheel centres of one Axel
    wheel_radius: 0.25      # r
    axle_drop: 0.15         # b, steering joint height above the wheel axis
