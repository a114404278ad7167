# planner_node parameters (ROS 2 params-file format). The interpolator settings and limits come
# from config/interpolator.yaml (or the curve document's own `limits`); the node's `method`
# parameter defaults to interpolator.yaml's (override: -p method:=paper). The robot (model, IK,
# plan checks) comes from config/robot.yaml. The node's parameter defaults are read from this
# file (config.node_defaults); each line's comment is the parameter's description, unit in
# brackets (`planner_node --help`, `ros2 param describe`).
/**:
  ros__parameters:
    queue_size: 4                  # curves waiting (planned or being planned) besides the running one
    robot_config: ""               # robot params file; "" = config/robot.yaml
    frame_id: base_link            # frame of tool_setpoint
    approach:
      velocity_scale: 0.5          # approach speed: fraction of the URDF joint velocity limits
      acceleration_scale: 0.5      # approach acceleration: fraction of robot.yaml limits.acceleration
      jerk: [60.0, 60.0, 60.0, 100.0, 100.0, 100.0]   # approach jerk limit per joint [rad/s^3]
    stream:
      lead: 0.005                  # first setpoint stamp = stream start + lead [s]
      spin: 0.0002                 # busy-wait this long before each deadline [s]
      windowed_above_s: 0.0        # curves longer than this at the feedrate (control polygon) are planned as they stream (0: every curve; a first setpoint within 0.5 s whatever the length); shorter ones are planned whole first (e.g. 1e9: always whole) [s]
    override:
      max: 1.5                     # feed_override above this is refused (a fraction of the document's feedrate; 0 = hold)
      initial: 1.0                 # feed override at start-up (a fraction of the document's feedrate)
      reaction_setpoints: 20       # a feed_override / feed_hold re-times the path after the setpoint this many periods ahead of the stream
    realtime_priority: 0           # >0: SCHED_FIFO priority of the node's threads (planning worker excepted) if permitted
    state_timeout: 10.0            # wait this long for joint_states and a joint_setpoints subscriber [s]
    feedback_settle: 0.3           # tool_pose collected after the last setpoint stamp [s]
    feedback_timeout: 1.0          # a job fails (robot feedback lost) when joint_states stop this long (a loaded shared machine stalls the sim's loop for up to ~0.5 s; real-time: 0.05) [s]
    confirm_timeout: 1.0           # wait at most this long beyond feedback_settle, on the sim's clock, for the sim to confirm the last setpoint [s]
    end_tolerance: 0.0001          # done only if the measured pen tip ends within this distance of C(1) [m]
    diagnostics_period: 1.0        # /diagnostics period (also published on every status) [s]
    shutdown_timeout: 4.0          # on SIGINT/SIGTERM: the running job's stop and its status within this (below launch's 5 s sigterm_timeout), else the job fails and the exit code is 1 [s]
