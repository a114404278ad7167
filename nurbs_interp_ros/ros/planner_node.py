"""planner_node: curve documents in, 1 ms joint setpoints out.

Subscribes ``nurbs_curve`` (std_msgs/String: a curve document as JSON, optional ``id``),
``cancel`` (std_msgs/String: a job id, or empty for the running job), and from sim_node
``joint_states`` (start of the approach), ``tool_pose`` (contour error of the drawn curve) and
``drive_status`` (the sim's play delay, CiA 402 state, fault and counters). Publishes, one of
each per 1 ms setpoint:

* ``joint_setpoints`` (sensor_msgs/JointState): position [rad], velocity [rad/s],
  ``header.stamp`` = the time the setpoint is meant for;
* ``tool_setpoint`` (geometry_msgs/PoseStamped): pen-tip target in the base frame [m] (FK of
  the approach setpoints; orientation: the pen-down orientation of the curve);
* ``feed`` (std_msgs/Float64MultiArray, curve and stop setpoints only): ``data = [u, s, v, a, j]``
  with u the curve parameter and s [m], v [m/s], a [m/s^2], j [m/s^3] along the path
  (``layout.dim[0].label == "u,s,v,a,j"``);

``planner_status`` (std_msgs/String JSON ``{"job", "state", "seq", ...}``, state one of
accepted | rejected | started | done | cancelled | failed; ``seq``, ``diagnostics``: the node's
planner_status and /diagnostics messages sent, up to ``stamp_ns``) and ``/diagnostics`` (the job
state, ros.diagnostics) every ``diagnostics_period`` and on every status.

The node watches its robot (ros.watch): a job fails, and streaming stops at once, when
joint_states stop (``feedback_timeout``) or the drive faults or leaves operation_enabled; it is
``done`` only when the sim confirms it (ros.jobreport.end_of_job). New jobs are rejected while
the drive is not operation_enabled.

This module is the node: parameters, subscriptions, the planning worker and the streaming thread,
status. The worker plans a job (ros.planning: whole, or as it streams for a long curve, with a
problem found ahead ending it by a stop along the path, 'failed'); ros.jobs.JobQueue queues it;
it streams on absolute ``perf_counter_ns`` deadlines (ros.realtime) from ros.setpoints' sources:
a Ruckig joint-space approach from the measured joint state (ros.feedback), then the curve.
Cancel stops along the path (1-DOF Ruckig on s, through u(s) and IK per setpoint). A
DocumentError, PlanningError, InfeasibleProfile or PlanRejected is 'rejected' with its message;
any other exception is 'failed', with its traceback in the log.
"""
from __future__ import annotations

import gc
import json
import sys
import threading
import time
import traceback
from typing import Any

import numpy as np

from ..config import node_defaults
from .feedback import Feedback
from .jobreport import StreamRecord, end_of_job
from .feed_control import FeedControl
from .jobs import SHUTDOWN, Cancel, JobQueue
from .latency import StartLatency
from .realtime import PERIOD, PERIOD_NS, set_normal_scheduling, set_realtime, sleep_until, stamp_msg
from .setpoints import approach, approach_setpoints, curve_setpoints, make_stop
from .stream_msgs import stream_messages
from .shutdown import parameter_descriptor, run_node
from .stream_feed import ChunkFeed
from .planning import Job, plan_stream_job  # noqa: F401 - Job: the streamer's job type
from .stream_worker import shut_down_servers, warm_up
from .transport import rclpy_api
from .watch import RobotWatch, drive_refusal

ros = rclpy_api()
DEFAULTS: dict[str, Any] = node_defaults("planner_node")   # config/planner.yaml (+ method)


class PlannerNode(ros.rclpy.node.Node):
    """The planner node (see the module docstring)."""

    def __init__(self, node_name: str = "planner_node", **node_kwargs):
        super().__init__(node_name, **node_kwargs)
        node = self
        self.log = node.get_logger()
        p = {k: node.declare_parameter(k, v, parameter_descriptor(ros, "planner_node", k)).value
             for k, v in DEFAULTS.items()}
        self.params = p

        from nurbs_interp_ros.config import planner_config
        from nurbs_interp_ros.robot.config import load_robot_config
        from nurbs_interp_ros.robot.ik import PenIk
        from nurbs_interp_ros.robot.job import REJECTIONS
        from nurbs_interp_ros.robot.model import RobotModel, pen_down_rotation
        self.planner_cfg = planner_config(method=p["method"])
        self.robot_cfg = load_robot_config(p["robot_config"] or None)
        self.robot = RobotModel(self.robot_cfg.model)
        self.ik = PenIk(self.robot, self.robot_cfg.ik)
        self.rotation = pen_down_rotation(self.robot_cfg.placement)
        self.rejections = REJECTIONS
        lim = self.robot_cfg.limits
        self.vmax = self.robot.velocity_limit * lim.velocity_scale
        self.amax = np.asarray(lim.acceleration, float)
        self.app_v = self.vmax * float(p["approach.velocity_scale"])
        self.app_a = self.amax * float(p["approach.acceleration_scale"])
        self.app_j = np.asarray(p["approach.jerk"], float)
        self.names = list(self.robot.joint_names)
        self.feedback = fb = Feedback(ros, self.names, self.log)
        self.watch = RobotWatch(fb, float(p["feedback_timeout"]))
        self._status_lock = threading.Lock()
        self._seq, self._diag_sent, self._last_status = 0, 0, None

        qos = ros.rclpy.qos.QoSProfile
        fast = qos(depth=1000)
        msg = ros
        self.pub_js = node.create_publisher(msg.sensor_msgs.msg.JointState, "joint_setpoints", fast)
        self.pub_tool = node.create_publisher(msg.geometry_msgs.msg.PoseStamped, "tool_setpoint", fast)
        self.pub_feed = node.create_publisher(msg.std_msgs.msg.Float64MultiArray, "feed", fast)
        self.pub_status = node.create_publisher(msg.std_msgs.msg.String, "planner_status", qos(depth=100))
        self.pub_diag = node.create_publisher(msg.diagnostic_msgs.msg.DiagnosticArray,
                                              "/diagnostics", qos(depth=50))
        node.create_timer(float(p["diagnostics_period"]), self.publish_diagnostics)
        node.create_subscription(msg.std_msgs.msg.String, "nurbs_curve", self._on_curve, qos(depth=20))
        node.create_subscription(msg.std_msgs.msg.String, "cancel", self._on_cancel, qos(depth=20))
        self.feed_ctl = FeedControl(self.status, lambda: (self._job_id, self._feed, self._k_next), float(p["override.max"]),
                                    float(p["override.initial"]), int(p["override.reaction_setpoints"]), self.log,
                                    tools=lambda: (self.ik, self.robot, self.robot_cfg))
        node.create_subscription(msg.std_msgs.msg.Float64, "feed_override", self.feed_ctl.on_override, qos(depth=20))
        node.create_subscription(msg.std_msgs.msg.Bool, "feed_hold", self.feed_ctl.on_hold, qos(depth=20))
        # raw (CDR bytes): decoded only when needed, to keep the GIL free for the streamer
        # best effort: matches a reliable publisher (our sim) and a sensor-data one (a real
        # driver's qos_profile_sensor_data), which a reliable reader would not
        sensor = qos(depth=1000, reliability=ros.rclpy.qos.ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(msg.sensor_msgs.msg.JointState, "joint_states", fb.on_state,
                                 sensor, raw=True)
        node.create_subscription(msg.geometry_msgs.msg.PoseStamped, "tool_pose", fb.on_tool,
                                 sensor, raw=True)
        node.create_subscription(msg.std_msgs.msg.String, "drive_status", fb.on_drive,
                                 qos(depth=10))

        self.jobs = JobQueue(int(p["queue_size"]))
        self._cancel = self.jobs.cancel_requested      # set: the running job must stop
        self._stop = threading.Event()
        self._report = threading.RLock()   # a job's status vs. its report by the shutdown
        self._muted = False                # shutdown timed out: the streamer reports no more
        self._shut_down = False
        self._stopped_in_time = True
        self._feed = None                  # the running windowed job's ChunkFeed
        self._job_id, self._k_next = None, 0   # the running job and the stream index about to go out
        self._latency = StartLatency()     # where the time to the first setpoint goes
        self._threads = [threading.Thread(target=self._plan_loop, name="planner", daemon=True),
                         threading.Thread(target=self._stream_loop, name="streamer", daemon=True)]
        for t in self._threads:
            t.start()
        sched = set_realtime(int(p["realtime_priority"]), exclude=(self._threads[0].native_id,))
        self.log.info(f"ready: queue_size={p['queue_size']}, method={p['method']}, "
                      f"robot={self.robot_cfg.model.name}, {sched}")

    # ------------------------------------------------------------------ callbacks
    def status(self, job: str | None, state: str, **extra) -> None:
        m = ros.std_msgs.msg.String()
        with self._report:
            with self._status_lock:
                seq = self._seq + 1
                m.data = json.dumps({"job": job, "state": state, "seq": seq, **extra,
                                     "stamp_ns": time.time_ns(), "diagnostics": self._diag_sent},
                                    default=float)
            if self._muted:
                self.log.info(f"not published (shutdown timed out): {m.data}")
                return
            try:
                self.pub_status.publish(m)
            except ros.RCLError:
                if ros.rclpy.ok(context=self.context):
                    raise
                self.log.info(f"not published (the context is shut down): {m.data}")
                return
            with self._status_lock:
                self._seq, self._last_status = seq, {"job": job, "state": state, **extra}
        self.publish_diagnostics()
        # one severity per call site: rclpy's logger refuses a site that changes severity
        if state in ("rejected", "failed"):
            self.log.warning(m.data)
        else:
            self.log.info(m.data)

    def publish_diagnostics(self) -> None:
        """/diagnostics: the latest job's state; ``published_diagnostics`` counts them."""
        from .diagnostics import job_diagnostics, to_msg
        queued = len(self.jobs.waiting_ids()) + len(self.jobs.ready_ids())
        with self._status_lock:
            diags = job_diagnostics(self._last_status, queued)
            try:
                self.pub_diag.publish(to_msg(ros, diags, stamp_msg(ros, time.time_ns())))
            except ros.RCLError:
                if ros.rclpy.ok(context=self.context):
                    raise
                return                          # shutting down
            self._diag_sent += 1

    def job_error(self, job: str, exc: Exception) -> None:
        """An exception that ended a job: one of REJECTIONS is 'rejected' with its message;
        anything else is a bug: 'failed', with the traceback in the log."""
        reason = f"{type(exc).__name__}: {exc}"
        if isinstance(exc, self.rejections):
            self.status(job, "rejected", reason=reason)
            return
        self.log.error(f"job {job!r} failed: "
                       + "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))
        self.status(job, "failed", reason=reason)

    def _on_curve(self, msg) -> None:
        """Validate a curve document and queue it; a bad document is 'rejected', anything else
        'failed' (never an exception out of the callback: that would stop the node)."""
        from nurbs_interp_ros.config import read_document
        from nurbs_interp_ros.core.document import DocumentError, sent_id
        auto = self.jobs.next_id()
        t_rx = time.perf_counter()
        try:
            doc = read_document(msg.data)
        except DocumentError as exc:
            self.status(sent_id(msg.data) or auto, "rejected", reason=f"bad curve document: {exc}")
            return
        except Exception as exc:  # noqa: BLE001 - a bug, not the sender's mistake: 'failed'
            self.job_error(sent_id(msg.data) or auto, exc)
            return
        job_id = doc.id or auto
        if (busy := drive_refusal(self.feedback.drive)) is not None:
            self.status(job_id, "rejected", reason=busy)
            return
        self._latency.mark(job_id, "received", t_rx)
        self._latency.mark(job_id, "parsed")
        refusal = self.jobs.submit(job_id, doc)
        if refusal is not None and not refusal.duplicate:
            self._latency.drop(job_id)
        if refusal is not None and refusal.duplicate:
            # not under the live job's id: a client waiting for that job's terminal status
            # must not take this rejection for it
            self.status(f"{job_id}#{auto}", "rejected", reason=refusal.reason,
                        duplicate_of=job_id)
        elif refusal is not None:
            self.status(job_id, "rejected", reason=refusal.reason)

    def _on_cancel(self, msg) -> None:
        target = msg.data.strip()
        outcome = self.jobs.cancel(target)
        if outcome is Cancel.REMOVED:
            self.status(target, "cancelled", reason="cancelled before it started")
        elif outcome is Cancel.NOTHING_RUNNING:
            self.log.warning("cancel: no job running")
        elif outcome is Cancel.UNKNOWN:
            self.log.warning(f"cancel: no job {target!r}")

    # ------------------------------------------------------------------ planning
    def _plan_loop(self) -> None:
        set_normal_scheduling()
        warm_up(self.robot_cfg, self.planner_cfg, self.log)   # the planning process, a first plan
        while not self._stop.is_set():
            # Plan only while nothing streams: planning in this process competes with the
            # streamer for the GIL (measured: lateness p99 47 -> 219 ms on 2 shared vCPUs).
            item = self.jobs.next_to_plan()
            if item is None:
                return
            job_id, doc = item
            try:
                self._latency.mark(job_id, "planning")
                job = self.plan_job(job_id, doc)
                self._latency.mark(job_id, "planned")
            except Exception as exc:  # noqa: BLE001 - rejected or (a bug) failed: keep serving
                self._latency.drop(job_id)
                self.jobs.planning_failed()
                with self._report:     # a job the shutdown took over was reported cancelled
                    if not self.jobs.abandoned(job_id):
                        self.job_error(job_id, exc)
                continue
            # "accepted" goes out before the job is handed to the streamer, so it always
            # precedes "started"; the job stays planning (cancellable) until handed over.
            with self._report:
                if not self.jobs.abandoned(job_id):     # windowed: length, duration at the end
                    self.status(job_id, "accepted", **job.accepted_status())
            if not self.jobs.planned(job):
                self._latency.drop(job_id)
                with self._report:
                    if not self.jobs.abandoned(job_id):
                        self.status(job_id, "cancelled", reason=SHUTDOWN if self.jobs.closed
                                    else "cancelled before it started")

    def plan_job(self, job_id: str, doc) -> Job:
        return plan_stream_job(job_id, doc, self.planner_cfg, self.robot_cfg, self.robot, self.ik,
                               float(self.params["stream.windowed_above_s"]), self.feed_ctl.override)

    # ------------------------------------------------------------------ streaming
    def _stream_loop(self) -> None:
        while not self._stop.is_set():
            item = self.jobs.next_to_stream()
            if item is None:
                return
            job = item[1]
            try:
                self.run_job(job)
            except Exception as exc:  # noqa: BLE001 - a bug: 'failed', traceback in the log
                if isinstance(exc, ros.RCLError) and not ros.rclpy.ok(context=self.context):
                    # not an error: a shutdown that timed out took the context away
                    self.log.info(f"job {job.id!r}: streaming ended, the context is shut down")
                    return
                self.job_error(job.id, exc)
            finally:
                gc.enable()
                for end in (self._feed, job.stream):          # a windowed job's feed and process
                    getattr(end, "close", lambda: None)()
                self._feed = None
                self.feedback.collect(False)
                self.jobs.stream_ended()           # the planner may plan the next job now

    def run_job(self, job: Job) -> None:
        p = self.params
        why = self.watch.wait_ready(float(p["state_timeout"]), self.pub_js.get_subscription_count,
                                    self._stop, self._cancel)
        if self._cancel.is_set():              # cancelled while waiting for the sim: no motion yet
            if self.jobs.cancel_reason == SHUTDOWN:
                self.status(job.id, "cancelled", reason=SHUTDOWN,
                            note="before streaming started")
            else:
                self.status(job.id, "cancelled", reason="cancelled before streaming started")
            return
        if why:
            self.status(job.id, "failed", reason=why)
            return
        if (busy := drive_refusal(self.feedback.drive)) is not None:   # e.g. it faulted meanwhile
            self.status(job.id, "rejected", reason=busy)
            return
        q_now = self.feedback.measured_q()
        if q_now is None:
            self.status(job.id, "failed", reason=f"joint_states lacks some of {self.names}")
            return
        jj, sj = job.joints, job.stream
        doc, q_first = (sj.doc, sj.first.q[0]) if sj is not None else (jj.doc, jj.q[0])
        motion = approach(q_now, q_first, self.app_v, self.app_a, self.app_j)
        n_app = len(motion)
        seq_app = approach_setpoints(motion, self.robot)
        seq_curve = ChunkFeed(sj, start=n_app) if sj else curve_setpoints(jj, start=n_app)
        self.feed_ctl.job_started(job.id, sj, seq_curve if sj else None, n_app)
        self._job_id, self._feed, self._k_next = job.id, (seq_curve if sj else None), 0
        from nurbs_interp_ros.robot.curve import to_base
        curve = sj.curve if sj is not None else jj.plan.curve      # the job's own NurbsCurve
        c1 = to_base(curve(np.array([1.0])), float(doc.length_scale_to_m), self.robot_cfg.placement)[0]
        self.feedback.collect(True)
        self.watch.start()
        drive0 = dict(self.feedback.drive)
        self.status(job.id, "started", latency=self._latency.started(job.id), approach_setpoints=n_app,
                    approach_duration=n_app * PERIOD, curve_setpoints=None if sj else int(len(jj.q)),
                    start_q=q_now.tolist(), windowed=sj is not None)

        js, tool, feed = stream_messages(ros, self.names, p["frame_id"], self.rotation)

        gc.disable()                  # no collector pauses while streaming (enabled after)
        spin_ns = int(float(p["stream.spin"]) * 1e9)
        lead = int(float(p["stream.lead"]) * 1e9)
        t0 = time.perf_counter_ns() + lead
        w0 = time.time_ns() + lead
        seq = seq_app
        stop = None
        sent_at = []
        k = 0
        last = None
        cancelled = False
        ahead = None                  # a problem the check found ahead of the stream
        failure = detected_ns = None
        n_feed = 0
        watch = self.watch.check
        while True:
            failure = watch()
            if failure is not None:            # the drive stops the arm: stream no more
                detected_ns = time.time_ns()
                break
            if seq is seq_app:                 # a hold in the approach: a joint-space stop, then rest
                seq = seq_app = self.feed_ctl.in_approach(job.id, seq_app, k, last, motion.qdd, q_first, self)
                if k >= len(seq_app):
                    seq, n_app = seq_curve, len(seq_app)
                    seq_curve.start = n_app        # (later than planned after a hold)
            if seq is seq_curve and stop is None and ahead is None and k > 0 and sj is not None:
                ahead = seq_curve.trouble           # a problem found ahead of the stream: stop
                stop = self._make_stop(job, False, seq_curve, k, last, motion.qdd) if ahead else None
                seq = stop if stop is not None else seq
            if k >= len(seq):
                break
            if self._cancel.is_set() and stop is None and k > 0:
                cancelled = True
                stop = self._make_stop(job, seq is seq_app, seq_curve, k, last, motion.qdd)
                if stop is not None:
                    seq = stop
                    if k >= len(seq):
                        break
            qk, qdk, pen, fk = seq.get(k)
            self._k_next = k + 1
            sleep_until(t0 + k * PERIOD_NS, spin_ns)
            st = stamp_msg(ros, w0 + k * PERIOD_NS)
            js.header.stamp = st
            js.position, js.velocity = qk.tolist(), qdk.tolist()   # rclpy: list/array.array
            self.pub_js.publish(js)
            sent_at.append(time.perf_counter_ns())
            tool.header.stamp = st
            tool.pose.position.x, tool.pose.position.y, tool.pose.position.z = (
                float(pen[0]), float(pen[1]), float(pen[2]))
            self.pub_tool.publish(tool)
            if fk is not None:
                feed.data = fk.tolist()
                self.pub_feed.publish(feed)
                n_feed += 1
                if seq is seq_curve and sj is not None:
                    self.feed_ctl.streamed(job.id, seq_curve, k - n_app, fk, sent_at[-1] - t0 - k * PERIOD_NS)
            last = (k, qk, qdk, fk)
            k += 1
        rec = StreamRecord(sent_at, t0, w0, n_app, k, n_feed, last, cancelled)
        self._job_id = None
        state, fields = end_of_job(self, job, rec, c1, failure, detected_ns, drive0,
                                   stop is None, ahead)
        self.status(job.id, state, **fields, **({"retimings": r} if (r := self.feed_ctl.job_ended()) else {}))

    def _make_stop(self, job, in_approach: bool, seq_curve, k: int, last, approach_qdd):
        """The stop sequence from setpoint k - 1 (the last one published), or None if a stop
        along the path would pass the curve's end (windowed: u(s) from a table of the checked
        path ahead)."""
        if job.stream is not None and not in_approach:
            return seq_curve.path_stop(self.ik, self.robot_cfg.placement, k, last[3], last[1])
        return make_stop(job.joints, job.table, in_approach, seq_curve.start, k, last,
                         approach_qdd, (self.app_v, self.app_a, self.app_j), self)

    # ------------------------------------------------------------------ shutdown
    def shutdown(self, spin) -> bool:
        """The orderly stop (ros.planner_shutdown.stop_planner); True once done in time."""
        from .planner_shutdown import stop_planner
        if not self._shut_down:
            self._shut_down = True
            self._stopped_in_time = stop_planner(self, ros, spin)
        return self._stopped_in_time

    def destroy_node(self) -> None:
        self.shutdown(lambda seconds: time.sleep(seconds))
        self.jobs.close()
        # the streamer has ended; the planning worker ends at once unless it is in a plan the
        # shutdown abandoned (it reports nothing more; a daemon thread)
        for t, wait in zip(self._threads, (0.0 if self.jobs.planning else 0.5, 0.5)):
            t.join(timeout=wait)
        shut_down_servers()
        super().destroy_node()


def main(args=None) -> int:
    """Run the node until SIGINT/SIGTERM, then stop in order (ros.shutdown.run_node: exit code
    0, or 1 if the stop did not end within shutdown_timeout); ``--help``: the parameters."""
    from .node_help import print_help_if_asked
    if print_help_if_asked("planner_node", __doc__, args):
        return 0
    sys.setswitchinterval(2e-4)       # the streamer thread gets the GIL back quickly
    return run_node(ros, PlannerNode, args)


if __name__ == "__main__":
    sys.exit(main())
