# sim_node parameters (ROS 2 params-file format). The arm, drives and MuJoCo settings come from
# config/robot.yaml (section sim). The node's parameter defaults are read from this file
# (config.node_defaults); config/demo.yaml overrides them for busy machines. Each line's comment
# is the parameter's description, unit in brackets (`sim_node --help`, `ros2 param describe`).
/**:
  ros__parameters:
    robot_config: ""               # robot params file; "" = config/robot.yaml
    frame_id: base_link            # frame of tool_pose
    jitter_buffer: 0.003           # a setpoint is played this long after its stamp [s]
    stream_gap: 0.5                # setpoints closer than this belong to one stream (held cycles count) [s]
    joint_states_every: 1          # publish joint_states every N cycles (1 = 1 kHz)
    tool_pose_every: 1             # publish tool_pose every N cycles
    status_period: 0.2             # drive_status period [s]
    following_error_limit: 0.05    # larger |q_cmd - q| on any joint is reported as a fault [rad]
    spin: 0.0002                   # busy-wait this long before each cycle deadline [s]
    max_lag: 0.0                   # >0: the drives keep real time - a loop this late simulates the cycles up to now at once, publishing the last one's feedback only; 0 = late cycles one by one, the sim behind real time (absorbs the planner's stalls on a shared machine) [s]
    realtime_priority: 0           # >0: SCHED_FIFO priority of the node's threads if permitted
    auto_enable: true              # walk the drive to operation_enabled at start-up and after fault_reset
    watchdog: 0.02                 # a stream whose next setpoint is overdue this long (beyond jitter_buffer) while the arm moves -> fault setpoint_stream_lost [s]
    diagnostics_period: 0.5        # /diagnostics period (also published on every drive state change) [s]
    drive:
      acceleration_scale: 1.0      # drive acceleration limit = robot.yaml limits.acceleration x this (checks and stop ramp)
      jerk: [5000.0, 5000.0, 5000.0, 7500.0, 7500.0, 7500.0]   # joint jerk limits (checks and stop ramp) [rad/s^3]
      limit_tolerance: 0.01        # relative allowance on the velocity, acceleration and jerk limits
      start_tolerance: 0.0001      # first setpoint of a stream = measured position within this [rad]
      rest_velocity: 0.001         # a stream may end without a fault at rest: below this joint velocity [rad/s]
      rest_acceleration: 0.5       # ... and below this joint acceleration [rad/s^2]
      stop_synchronization: phase  # stop ramp: phase | time | none (per joint)
    shutdown_timeout: 2.0          # on SIGINT/SIGTERM: keep playing a running stream (its stop) at most this long, then exit [s]
