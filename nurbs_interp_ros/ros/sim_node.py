"""sim_node: the MuJoCo arm (robot.sim.DriveSim) in real time at 1 kHz.

Subscribes ``joint_setpoints`` (sensor_msgs/JointState) and hands each setpoint to the drive
(robot.drive.Drive: CiA 402 states, command checks, watchdog, jerk-limited stop) at
``header.stamp + jitter_buffer`` on its own absolute-deadline cycle grid (the newest due one;
older due ones count as ``skipped_late``). The drive plays setpoints only in operation_enabled
(others are counted as refused); a cycle without a due setpoint coasts or holds, counted as
``held_cycles`` inside a stream. ``drive_command`` (std_msgs/String: ``enable``, ``disable``,
``quick_stop``, ``fault_reset`` or a CiA 402 controlword command) drives the state machine;
``auto_enable`` enables it at start-up and after fault_reset.

Publishes ``joint_states`` (measured q [rad], qd [rad/s], effort = drive torque [N m]),
``tool_pose`` (geometry_msgs/PoseStamped, measured pen tip in the base frame [m]), both stamped
with the cycle's time, ``drive_status`` (std_msgs/String JSON: CiA 402 ``state``, ``fault``,
counters, following error, latency, the counts of what it published) every ``status_period``
and at once on every state or fault change, and ``/diagnostics`` (the robot and each joint
drive, ros.diagnostics) every ``diagnostics_period`` and on every change.

The loop runs on absolute perf_counter_ns deadlines (ros.realtime.sleep_until: sleep, then
spin) and chooses each cycle's setpoint by its stamp against the cycle's nominal system time.
With ``max_lag`` > 0 the drives keep real time: a loop that wakes more than ``max_lag`` after a
cycle's deadline (a loaded machine) simulates every cycle up to now at once - each plays its due
setpoint, every drive check and the physics run - and publishes the feedback of the last one
only (counted as ``feedback_skipped``); no cycle of the drive is ever skipped. With 0 (the
default) a late loop runs its cycles one by one, behind real time, each with its feedback.

On SIGINT/SIGTERM (ros.shutdown.run_node) the sim first plays a running stream out (the
planner's stop, which the same signal started) until no setpoint is due for ``stream_gap``, at
most ``shutdown_timeout``; then the loop stops and a last drive_status (``"final": true``) goes
out before the node and the context go.
"""
from __future__ import annotations

import collections
import gc
import json
import sys
import threading
import time
import traceback
from typing import Any

import numpy as np

from ..config import node_defaults
from .realtime import (PERIOD, PERIOD_NS, last_cycle_due, percentiles, set_realtime, sleep_until,
                       stamp_msg, stamp_ns)
from .shutdown import parameter_descriptor, run_node, wait_for_acks
from .transport import rclpy_api

ros = rclpy_api()
# A setpoint stamped more than jitter_buffer + this far ahead of the sim's clock is rejected.
MAX_STAMP_LEAD_S = 1.0
DEFAULTS: dict[str, Any] = node_defaults("sim_node")   # config/sim.yaml


class SimNode(ros.rclpy.node.Node):
    """The simulated arm (see the module docstring)."""

    def __init__(self, node_name: str = "sim_node", **node_kwargs):
        super().__init__(node_name, **node_kwargs)
        p = {k: self.declare_parameter(k, v, parameter_descriptor(ros, "sim_node", k)).value
             for k, v in DEFAULTS.items()}
        self.params = p
        import mujoco

        from nurbs_interp_ros.robot.config import load_robot_config
        from nurbs_interp_ros.robot.model import PEN_FRAME
        from nurbs_interp_ros.robot.sim import DriveSim
        from nurbs_interp_ros.robot.drive import Drive, DriveConfig
        self._mj = mujoco
        cfg = load_robot_config(p["robot_config"] or None)
        self.sim = DriveSim(cfg)
        self.drive = Drive(DriveConfig.from_params(p, self.sim.robot, cfg.limits),
                           self.sim.robot.home)
        if abs(self.sim.period - PERIOD) > 1e-12:
            raise ValueError(f"robot sim.timestep must be {PERIOD:g} s, not {self.sim.period}")
        self._site = mujoco.mj_name2id(self.sim.model, mujoco.mjtObj.mjOBJ_SITE, PEN_FRAME)
        self.names = list(self.sim.robot.joint_names)
        qos = ros.rclpy.qos.QoSProfile
        fast = qos(depth=1000)
        self.pub_js = self.create_publisher(ros.sensor_msgs.msg.JointState, "joint_states", fast)
        self.pub_tool = self.create_publisher(ros.geometry_msgs.msg.PoseStamped, "tool_pose", fast)
        self.pub_status = self.create_publisher(ros.std_msgs.msg.String, "drive_status", qos(depth=50))
        self.pub_diag = self.create_publisher(ros.diagnostic_msgs.msg.DiagnosticArray,
                                              "/diagnostics", qos(depth=50))
        self.create_subscription(ros.sensor_msgs.msg.JointState, "joint_setpoints",
                                 self._on_setpoint, fast)
        self.create_subscription(ros.std_msgs.msg.String, "drive_command", self._on_command,
                                 qos(depth=20))
        self.create_timer(float(p["status_period"]), self.publish_status)
        self.create_timer(float(p["diagnostics_period"]), self.publish_diagnostics)

        self._buf: collections.deque = collections.deque()
        self._last_rx = -1
        self.received = self.out_of_order = self.rejected = 0
        self.skipped_late = self.idle_cycles = self.feedback_skipped = 0
        self.published = {"drive_status": 0, "diagnostics": 0}
        self._pub_lock = threading.Lock()      # drive_status / diagnostics from two threads
        self._pub_mark = (0, 0, None)          # joint_states, tool_pose sent; the last's stamp
        self._q_meas = np.array(self.sim.robot.home, float)
        self._last_state = None
        self.cycles = self.overruns = 0
        self.max_lateness_ns = 0
        self.fe_now = np.zeros(6)
        self.fe_max = np.zeros(6)
        self.faults: list[dict] = []
        self._late_ring = np.zeros(10_000)      # start lateness of the last 10 s of cycles [ms]
        self._busy_ring = np.zeros(10_000)      # compute time of the last 10 s of cycles [ms]
        self._latency = collections.deque(maxlen=10_000)   # last 10 s of setpoints
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._guarded_loop, name="sim-1kHz", daemon=True)
        self._thread.start()
        sched = set_realtime(int(p["realtime_priority"]))
        self.get_logger().info(f"simulating {cfg.model.name} at 1 kHz, jitter buffer "
                               f"{p['jitter_buffer'] * 1e3:g} ms, {sched}")

    # ------------------------------------------------------------------ input
    def _on_setpoint(self, msg) -> None:
        """Queue a setpoint by its stamp; malformed ones are counted, logged and dropped."""
        now = time.time_ns()
        st = stamp_ns(msg.header.stamp)
        if list(msg.name) == self.names and len(msg.position) == len(self.names):
            q = np.array(msg.position, float)
        else:
            pos = dict(zip(msg.name, msg.position))
            try:
                q = np.array([pos[n] for n in self.names], float)
            except KeyError:
                q = None
        if q is None or not np.all(np.isfinite(q)):
            self.rejected += 1
            self.get_logger().warning(f"setpoint rejected: needs a finite position for each of "
                                      f"{self.names}, got names {list(msg.name)} and "
                                      f"{len(msg.position)} positions", throttle_duration_sec=1.0)
            return
        horizon = int((float(self.params["jitter_buffer"]) + MAX_STAMP_LEAD_S) * 1e9)
        if st > now + horizon:
            # a stamp far in the future would block every later setpoint as out of order
            self.rejected += 1
            self.get_logger().warning(f"setpoint rejected: stamp {(st - now) * 1e-9:.3f} s ahead "
                                      f"of this clock (at most {horizon * 1e-9:.3f} s)",
                                      throttle_duration_sec=1.0)
            return
        self.received += 1
        self._latency.append(now - st)
        if st <= self._last_rx:
            self.out_of_order += 1
            return
        self._last_rx = st
        self._buf.append((st, q))

    def _on_command(self, msg) -> None:
        """A drive command; a refused or unknown one is logged (the node keeps running)."""
        name = msg.data.strip()
        try:
            tr = self.drive.command(name, time.time_ns())
        except ValueError as exc:
            self.get_logger().warning(f"drive_command {name!r} ignored: {exc}")
            return
        if tr.accepted:
            self.get_logger().info(f"drive_command {name}: {tr.state} (transitions "
                                   f"{', '.join(map(str, tr.path))})")
        else:
            self.get_logger().warning(f"drive_command {tr.reason}")
            self.publish_status()           # the refusal (last_refusal) at once

    # ------------------------------------------------------------------ 1 kHz loop
    def _guarded_loop(self) -> None:
        """The 1 kHz loop; if it ever fails, the drive faults and the node shuts down (a sim
        whose loop died must not keep looking alive through its status timer)."""
        try:
            self._loop()
        except Exception as exc:  # noqa: BLE001 - any bug ends the drive: reported, then exit
            if isinstance(exc, ros.RCLError) and not ros.rclpy.ok(context=self.context):
                # not an error: the context went away (a shutdown that timed out)
                self.get_logger().info("sim loop ended: the context is shut down")
                return
            self.faults.append({"stamp_ns": time.time_ns(), "fault": f"sim loop died: "
                                f"{type(exc).__name__}: {exc}"})
            self.get_logger().error("sim loop died: " + "".join(
                traceback.format_exception(type(exc), exc, exc.__traceback__)))
            try:
                self.publish_status()
            finally:
                ros.rclpy.try_shutdown()

    def _loop(self) -> None:
        p = self.params
        spin_ns = int(float(p["spin"]) * 1e9)
        max_lag_ns = int(float(p["max_lag"]) * 1e9)
        js_every = max(1, int(p["joint_states_every"]))
        tool_every = max(1, int(p["tool_pose_every"]))
        cycle, publish = self._cycle_fn(), self._feedback_fn()
        t0 = time.perf_counter_ns()
        wall_off = time.time_ns() - t0      # system clock - perf counter
        n = 0
        while not self._stop.is_set():
            deadline = t0 + n * PERIOD_NS
            sleep_until(deadline, spin_ns)
            woke = time.perf_counter_ns()
            late = woke - deadline
            if late > self.max_lateness_ns:
                self.max_lateness_ns = late
            if late > PERIOD_NS:
                self.overruns += 1
            # follow system-clock slew/steps: low-pass (~1 s) of clean offset reads, so read
            # noise cannot move the stamp/cycle phase; a step of > 50 ms is taken at once
            a, w, b = time.perf_counter_ns(), time.time_ns(), time.perf_counter_ns()
            if b - a < 20_000:
                err = w - (a + b) // 2 - wall_off
                wall_off += err if abs(err) > 50_000_000 else err // 1024
            # the drives keep real time: a loop more than max_lag late simulates every cycle up
            # to now and sends the feedback of the last one only
            last = last_cycle_due(n, woke, t0, max_lag_ns)
            for k in range(n, last + 1):
                s = cycle(t0 + k * PERIOD_NS + wall_off)     # the cycle's nominal system time
            self.feedback_skipped += last - n
            publish(s, t0 + last * PERIOD_NS + wall_off, last // js_every > (n - 1) // js_every,
                    last // tool_every > (n - 1) // tool_every)
            busy = (time.perf_counter_ns() - woke) * 1e-6
            for k in range(n, last + 1):       # per cycle: its start's lateness, a share of the work
                self._late_ring[k % 10_000] = (late - (k - n) * PERIOD_NS) * 1e-6
                self._busy_ring[k % 10_000] = busy / (last - n + 1)
            n = last + 1

    def _cycle_fn(self):
        """One drive + MuJoCo cycle at system time ``wall``: the due setpoint (the newest; older
        due ones count as skipped_late), the drive, the physics, the following error; returns
        the sim state."""
        p, sim, drive = self.params, self.sim, self.drive
        buffer_ns = int(float(p["jitter_buffer"]) * 1e9)
        gap_ns = int(float(p["stream_gap"]) * 1e9)
        fe_limit = float(p["following_error_limit"])
        last_played = None

        def cycle(wall: int):
            nonlocal last_played
            due, count = None, 0
            buf = self._buf
            while buf and buf[0][0] <= wall - buffer_ns:
                due = buf.popleft()
                count += 1
            if due is None:
                self.idle_cycles += 1
            else:
                self.skipped_late += count - 1
            out = drive.cycle(wall, self._q_meas, due)
            if out.played_stamp_ns is not None:
                if last_played is None or out.played_stamp_ns - last_played > gap_ns:
                    self.fe_max = np.zeros(6)  # a new stream: following-error max restarts
                last_played = out.played_stamp_ns
            sim.push_setpoint(out.q_cmd, wall * 1e-9)
            s = sim.step()
            self._q_meas = s.q
            self.cycles += 1
            fe = np.abs(s.q_cmd - s.q)
            self.fe_now = fe
            np.maximum(self.fe_max, fe, out=self.fe_max)
            if fe.max() > fe_limit and (not self.faults or
                                        wall - self.faults[-1]["stamp_ns"] > 1_000_000_000):
                j = int(np.argmax(fe))
                self.faults.append({"stamp_ns": wall, "fault": "following error", "joint":
                                    self.names[j], "value_rad": float(fe[j]), "limit_rad": fe_limit})
                del self.faults[:-20]
            if out.changed:
                self._state_changed()
            return s
        return cycle

    def _feedback_fn(self):
        """Publish a cycle's joint_states and/or tool_pose, stamped ``wall``."""
        mj, sim = self._mj, self.sim
        js, tool = ros.sensor_msgs.msg.JointState(), ros.geometry_msgs.msg.PoseStamped()
        js.name = list(self.names)
        tool.header.frame_id = self.params["frame_id"]
        quat = np.zeros(4)
        n_js = n_tool = 0

        def publish(s, wall: int, joint_states: bool, tool_pose: bool) -> None:
            nonlocal n_js, n_tool
            stamp = stamp_msg(ros, wall)
            if joint_states:
                js.header.stamp = stamp
                js.position, js.velocity, js.effort = s.q.tolist(), s.qd.tolist(), s.torque.tolist()
                self.pub_js.publish(js)
                n_js += 1
            if tool_pose:
                tool.header.stamp = stamp
                tool.pose.position.x, tool.pose.position.y, tool.pose.position.z = (
                    float(s.pen[0]), float(s.pen[1]), float(s.pen[2]))
                mj.mju_mat2Quat(quat, sim.data.site_xmat[self._site])
                o = tool.pose.orientation
                o.w, o.x, o.y, o.z = (float(v) for v in quat)
                self.pub_tool.publish(tool)
                n_tool += 1
            self._pub_mark = (n_js, n_tool, wall)         # one assignment: read consistently
        return publish

    # ------------------------------------------------------------------ status
    def _state_changed(self) -> None:
        """A drive state or fault change: logged, drive_status and /diagnostics at once."""
        st = self.drive.status()
        if st.state != self._last_state:
            log = self.get_logger()
            if st.state in ("fault_reaction_active", "fault") and st.fault is not None:
                stop = st.last_stop
                log.error(f"drive {st.state}: {st.fault.reason}" + (
                    f" (stop ramp {stop.duration_s * 1e3:.1f} ms)" if stop else ""))
            else:
                log.info(f"drive {st.state}")
            self._last_state = st.state
        self.publish_status()
        self.publish_diagnostics()

    def status_dict(self) -> dict:
        drive = self.drive.status().as_dict()
        c = drive["counters"]
        return {
            "cycles": self.cycles, "received": self.received, "played": c["played"],
            "held_cycles": c["held"], "skipped_late": self.skipped_late,
            "out_of_order": self.out_of_order, "rejected": self.rejected, "idle_cycles": self.idle_cycles,
            "overruns": self.overruns, "feedback_skipped": self.feedback_skipped,
            "max_lateness_ms": self.max_lateness_ns * 1e-6,
            "following_error_rad": self.fe_now.tolist(),
            "following_error_max_rad": self.fe_max.tolist(),
            "cycle_lateness_ms": percentiles(self._late_ring[:min(self.cycles, 10_000)]),
            "cycle_compute_ms": percentiles(self._busy_ring[:min(self.cycles, 10_000)]),
            "latency_ms": percentiles(np.array(self._latency, float) * 1e-6),
            "buffered": len(self._buf),
            "play_delay_ms": float(self.params["jitter_buffer"]) * 1e3,
            "faults": list(self.faults), "position_rad": self._q_meas.tolist(),
            "watchdog_ms": float(self.params["watchdog"]) * 1e3,
            **drive,                 # state, fault, motion, counters, last_played_stamp_ns, ...
        }

    def publish_status(self, final: bool = False) -> None:
        """drive_status (``final``: the last one, at shutdown); ``published`` counts what this
        node sent: joint_states and tool_pose up to the stamp ``published_through_ns``,
        drive_status (this one included) and diagnostics (stamped) up to ``stamp_ns``."""
        m = ros.std_msgs.msg.String()
        with self._pub_lock:
            d = self.status_dict()
            self.published["drive_status"] += 1
            n_js, n_tool, through = self._pub_mark
            d["published"] = {"joint_states": n_js, "tool_pose": n_tool, **self.published}
            d["published_through_ns"], d["stamp_ns"] = through, time.time_ns()
            if final:
                d["final"] = True
            m.data = json.dumps(d)
            self.pub_status.publish(m)

    def publish_diagnostics(self) -> None:
        from .diagnostics import drive_diagnostics, to_msg
        with self._pub_lock:
            d = self.status_dict()
            diags = drive_diagnostics(d, self.names, float(self.params["following_error_limit"]))
            self.pub_diag.publish(to_msg(ros, diags, stamp_msg(ros, time.time_ns())))
            self.published["diagnostics"] += 1

    # ------------------------------------------------------------------ shutdown
    def stream_running(self) -> bool:
        """A setpoint is buffered, or the newest one was due less than stream_gap ago."""
        due = self._last_rx + int(float(self.params["jitter_buffer"]) * 1e9)
        return bool(self._buf) or (self._last_rx >= 0 and time.time_ns() - due <
                                   int(float(self.params["stream_gap"]) * 1e9))

    def shutdown(self, spin) -> bool:
        """The orderly stop (module docstring); ``spin(seconds)`` runs the callbacks (setpoints
        keep arriving). True if the loop ended; the final drive_status is published."""
        if self._thread is None:
            return True
        end = time.monotonic() + float(self.params["shutdown_timeout"])
        while ros.rclpy.ok(context=self.context) and self.stream_running() and \
                time.monotonic() < end:
            spin(min(0.02, max(end - time.monotonic(), 0.0)))
        if self.stream_running():
            self.get_logger().warning(f"shutdown: a stream still running after shutdown_timeout "
                                      f"({len(self._buf)} setpoints buffered); stopping")
        self._stop.set()
        self._thread.join(timeout=1.0)
        stopped = not self._thread.is_alive()
        self._thread = None
        if ros.rclpy.ok(context=self.context):
            self.publish_status(final=True)
            wait_for_acks(ros, self.pub_status, 0.5)
        return stopped

    def destroy_node(self) -> None:
        self.shutdown(lambda seconds: time.sleep(seconds))
        super().destroy_node()


def main(args=None) -> int:
    """Run the node until SIGINT/SIGTERM, then stop in order (ros.shutdown.run_node; exit code
    0); ``--help``: the parameters."""
    from .node_help import print_help_if_asked
    if print_help_if_asked("sim_node", __doc__, args):
        return 0
    sys.setswitchinterval(2e-4)       # the 1 kHz thread gets the GIL back quickly

    def make_node():
        node = SimNode()
        gc.freeze()                    # long-lived objects out of the collector's way
        return node
    return run_node(ros, make_node, args)


if __name__ == "__main__":
    sys.exit(main())
