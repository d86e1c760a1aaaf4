# Parameters of the pegtube action node: pegtube ros2-serve --params-file docs/ros2/params.yaml
# Every field of pegtube.robots.ros2.Ros2Config (lengths mm, angles deg, times s), its link limits
# under limits (every field of pegtube.robots.GuardLimits, the same as [robot.limits] in a cell
# file; the names limits.max_step_mm, ... with -p), and the cell's safety limits under safety
# (every field of pegtube.control.SafetyConfig): a goal may only tighten these. A parameter the
# node does not have is refused in one line: before the limits had their own table they were
# top-level names (max_step_mm, track_lag_cycles, ...), and the node says where each one is now.
pegtube:
  ros__parameters:
    action_name: insert
    log_dir: ""                            # each goal's episode logged in MCAP here (docs/logs.md); "" none
    pose_topic: /pegtube/tcp_pose          # geometry_msgs/PoseStamped: the TCP (peg cap centre) in base_frame
    wrench_topic: /pegtube/wrench          # geometry_msgs/WrenchStamped, in base_frame or tool_frame
    target_topic: /pegtube/target_pose     # geometry_msgs/PoseStamped: the Cartesian controller's target
    base_frame: base_link
    tool_frame: tool0
    rate_hz: 83.333                        # the target's rate (the controller's cycle)
    vertical_quat_xyzw: [1.0, 0.0, 0.0, 0.0]   # TCP orientation with the peg vertical (tool down)
    force_sign: 1.0
    reliable: true
    qos_depth: 10
    timeout_s: 0.5
    connect_timeout_s: 10.0
    discovery_settle_s: 1.0                # publishers are counted this long after the first pose
    limits:                                # the link's limits (pegtube.robots.GuardLimits)
      max_step_mm: 0.5                     # per cycle
      max_speed_mm_s: 50.0
      max_tilt_deg: 20.0
      workspace_mm: 60.0                   # half-size of the box around the start pose
      track_tol_mm: 1.0
      track_lag_s: 0.06                    # how far the pose may lag the targets (whole cycles)
      track_grace_s: 0.032                 # off track this long: the link stops
    safety:                                # the cell's limits (pegtube.control.SafetyConfig)
      force_limit_n: 40.0
      jam_force_n: 25.0
      max_wrench_age_s: 0.05
      require_sensor_noise: true
      workspace_radius_mm: 30.0
