"""planner_node + sim_node as separate processes over the embedded DDS transport (loopback only).

Setpoint count of a job = approach setpoints (Ruckig move from the measured joint state to the
curve's first pose, k = 0 .. N_approach - 1, reported in the 'started' status) + the curve's
duration x 1000 + 1 (t = 0 .. duration inclusive).

The sim runs with config/demo.yaml's jitter buffer here (config/sim.yaml's is 3 ms): a busy
machine stalls even a bare 1 kHz MuJoCo loop for tens of ms now and then, and a 3 ms buffer
then holds/skips setpoints (counted, but the contour error is no longer the tracking figure).
"""
from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from nurbs_interp_ros.config import load_params
from nurbs_interp_ros.ros.transport.discovery import loopback_env
from nurbs_interp_ros.ros.transport.testing import (is_loopback_or_wildcard, multicast_groups,
                                                    test_domain_id, udp_sockets)

pytestmark = pytest.mark.pinocchio     # planner_node: Pinocchio IK; sim_node: the URDF model

ROOT = Path(__file__).resolve().parents[1]
BUTTERFLY = ROOT / "nurbs_interp_ros" / "data" / "butterfly.json"
JITTER_BUFFER = load_params("demo.yaml", "sim_node")["jitter_buffer"]   # the busy-machine override
NAMESPACE = "/e2e"                     # every node in a namespace: topics are relative
SHORT = {"id": "short", "units": "mm", "degree": 3,
         "control_points": [[533.2, 52.0], [534.3, 52.0], [534.8, 49.4], [535.5, 44.8]]}
TERMINAL = ("done", "cancelled", "failed", "rejected")


class Collector:
    """Test-side node: records statuses, setpoints and feed; publishes curves and cancels."""

    def __init__(self, ros, domain_id, namespace=NAMESPACE):
        self.ros = ros
        rclpy = ros.rclpy
        rclpy.init(args=[], domain_id=domain_id)
        self.node = rclpy.node.Node("e2e_collector", namespace=namespace)
        qos = rclpy.qos.QoSProfile(depth=1000)
        # the 1 kHz topics: 10 s of them (a test process stalled for over 1 s lost 290 feed rows
        # of a cancelled job behind a 1000-deep reader; faultrig's recorder holds 10 s too)
        fast = rclpy.qos.QoSProfile(depth=10_000)
        self.lock = threading.Lock()
        self.status, self.setpoints, self.feed, self.drive = [], [], [], {}
        n = self.node
        n.create_subscription(ros.std_msgs.msg.String, "planner_status", self._on_status, qos)
        n.create_subscription(ros.sensor_msgs.msg.JointState, "joint_setpoints", self._on_sp, fast)
        n.create_subscription(ros.std_msgs.msg.Float64MultiArray, "feed", self._on_feed, fast)
        n.create_subscription(ros.std_msgs.msg.String, "drive_status",
                              lambda m: self.drive.update(json.loads(m.data)), 10)
        self.pub_curve = n.create_publisher(ros.std_msgs.msg.String, "nurbs_curve", 10)
        self.pub_cancel = n.create_publisher(ros.std_msgs.msg.String, "cancel", 10)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        try:
            self.ros.rclpy.spin(self.node)
        except Exception:  # noqa: BLE001 - shutdown at teardown
            pass

    def _on_status(self, m):
        with self.lock:
            self.status.append(json.loads(m.data))

    def _on_sp(self, m):
        st = m.header.stamp
        with self.lock:
            self.setpoints.append((st.sec * 10**9 + st.nanosec, np.array(m.position)))

    def _on_feed(self, m):
        with self.lock:
            self.feed.append(np.array(m.data))

    def mark(self):
        with self.lock:
            return len(self.status), len(self.setpoints), len(self.feed)

    def send(self, topic_pub, text):
        m = self.ros.std_msgs.msg.String()
        m.data = text
        topic_pub.publish(m)

    def wait_published(self, k0, f0, published, timeout=10.0):
        """Until this node has every setpoint and feed row the planner says it published for the
        job (the terminal status's ``published``; other topics, no order) since mark() gave
        (_, k0, f0)."""
        want_k, want_f = int(published["joint_setpoints"]), int(published["feed"])
        end = time.time() + timeout
        while time.time() < end:
            with self.lock:
                got_k, got_f = len(self.setpoints) - k0, len(self.feed) - f0
            if got_k >= want_k and got_f >= want_f:
                assert (got_k, got_f) == (want_k, want_f), (got_k, got_f, published)
                return
            time.sleep(0.01)
        raise AssertionError(f"received {got_k} setpoints / {got_f} feed rows of {published}")

    def wait_status(self, job, states, start=0, timeout=60.0):
        end = time.time() + timeout
        while time.time() < end:
            with self.lock:
                for s in self.status[start:]:
                    if s["job"] == job and s["state"] in states:
                        return s
            time.sleep(0.02)
        raise AssertionError(f"no {states} for {job}; statuses: {self.status[start:]}")

    def close(self):
        self.node.destroy_node()
        self.ros.rclpy.try_shutdown()


def _log(logs) -> str:
    """The nodes' logs so far (for a failure message)."""
    out = []
    for name, f in logs.items():
        f.flush()
        f.seek(0)
        out.append(f"--- {name}\n{f.read()[-20000:]}")
    return "\n".join(out)


def _audit(pids):
    for pid in pids:
        socks = udp_sockets(pid)
        assert socks, f"no UDP sockets for pid {pid}"
        bad = [s for s in socks if not (is_loopback_or_wildcard(s.local)
                                        and is_loopback_or_wildcard(s.remote))]
        assert not bad, f"pid {pid}: UDP socket off loopback: {bad}"


@contextlib.contextmanager
def running_system(planner_args=()):
    """sim_node + planner_node (``planner_args``: extra ROS arguments) and a Collector."""
    from nurbs_interp_ros.ros.transport import rclpy_api
    dom = test_domain_id()
    env = loopback_env(dom)
    before = multicast_groups()
    procs, col, logs = [], None, {}
    try:
        for mod, cfg, extra in (
                ("sim_node", "sim.yaml", ["-p", f"jitter_buffer:={JITTER_BUFFER}"]),
                ("planner_node", "planner.yaml", list(planner_args))):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", f"nurbs_interp_ros.ros.{mod}", "--ros-args",
                 "--params-file", str(ROOT / "config" / cfg), "-r", f"__ns:={NAMESPACE}", *extra],
                # the log to a file: a pipe nobody reads fills up (64 KB) and blocks the node
                env=env, stdout=subprocess.DEVNULL, stderr=logs.setdefault(mod, tempfile.TemporaryFile("w+")),
                text=True))
        col = Collector(rclpy_api("embedded"), dom)
        end = time.time() + 60
        while time.time() < end and not (col.pub_curve.get_subscription_count() and col.drive):
            for p in procs:
                assert p.poll() is None, _log(logs)
            time.sleep(0.1)
        assert col.pub_curve.get_subscription_count() and col.drive, "nodes did not come up"
        time.sleep(0.5)                 # let the planner's readers match our writers as well
        assert col.pub_curve.topic_name == f"{NAMESPACE}/nurbs_curve"
        col.logs = logs
        yield col, procs, before
    finally:
        if col is not None:             # also when the nodes did not come up
            col.close()
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        for f in logs.values():
            f.close()


@pytest.fixture(scope="module")
def system():
    with running_system() as s:
        yield s


def _run_curve(col, text, job, timeout=60.0):
    s0, k0, f0 = col.mark()
    col.send(col.pub_curve, text)
    end = col.wait_status(job, TERMINAL, s0, timeout)
    time.sleep(0.3)
    with col.lock:
        return (end, [s for s in col.status[s0:] if s["job"] == job], col.setpoints[k0:],
                col.feed[f0:])


def test_butterfly_streams_every_setpoint(system):
    from nurbs_interp_ros.config import load_document
    from nurbs_interp_ros.robot.config import load_robot_config
    from nurbs_interp_ros.robot.curve import BaseFrameCurve
    from nurbs_interp_ros.robot.model import RobotModel
    col, procs, before = system
    s0, _, _ = col.mark()
    col.send(col.pub_curve, BUTTERFLY.read_text())
    col.wait_status("butterfly", ("started",), s0, 60)
    _audit(p.pid for p in procs)                      # while streaming
    end = col.wait_status("butterfly", TERMINAL, s0, 60)
    time.sleep(0.3)
    with col.lock:
        seq = [s for s in col.status[s0:] if s["job"] == "butterfly"]
        sps = list(col.setpoints)
    _audit(p.pid for p in procs)
    off_lo = {g for g in multicast_groups() - before if g[0] != "lo"}
    assert not off_lo, f"multicast joined off loopback: {off_lo}"
    assert not {g for g in multicast_groups() if g[1] == "239.255.0.1" and g[0] != "lo"}

    assert [s["state"] for s in seq] == ["accepted", "started", "done"], seq
    acc, started, done = seq
    # planned as it streams (stream.windowed_above_s 0): length and duration come with 'done';
    # the number of setpoints is the whole-job plan's (same junction speeds)
    assert acc["windowed"] and started["windowed"] and acc["horizon_setpoints"] > 0
    assert done["length"] == pytest.approx(0.3716, abs=1e-3)
    n_app, n_curve = started["approach_setpoints"], done["curve_setpoints"]
    from nurbs_interp_ros.core.plan import plan_curve
    assert n_curve == round(done["duration"] * 1000) + 1 == len(plan_curve(load_document(BUTTERFLY)).samples.t)
    assert started["latency"]["started"] < 5.0 and set(started["latency"]) >= {"parsed", "planned"}
    stamps = np.array([t for t, _ in sps], np.int64)
    assert len(sps) == n_app + n_curve == done["setpoints"], (len(sps), n_app, n_curve)
    assert np.all(np.diff(stamps) == 1_000_000), "setpoints not in order 1 ms apart by stamp"
    cfg = load_robot_config()
    doc = load_document(BUTTERFLY)
    c1 = BaseFrameCurve.from_document(doc, cfg.placement)(np.array([1.0]))[0]
    pen_last = RobotModel(cfg.model).pen_positions(sps[-1][1][None])[0]
    assert np.linalg.norm(pen_last - c1) < 1e-6
    assert done["u_end"] == 1.0 and abs(done["end_speed"]) < 1e-9
    assert done["sim_received"] == len(sps) and done["sim_held_cycles"] == 0
    assert done["contour_error_max_mm"] <= 0.05, done
    print("\nbutterfly done:", json.dumps(done))


def test_bad_curve_rejected_then_good_curve_runs(system):
    col, procs, _ = system
    s0, _, _ = col.mark()
    col.send(col.pub_curve, json.dumps({"id": "bad", "units": "mm",
                                        "control_points": [[0, 0], [1, 1]]}))
    rej = col.wait_status("bad", ("rejected",), s0, 20)
    assert "degree" in rej["reason"], rej
    col.send(col.pub_curve, "{not json")
    col.send(col.pub_curve, "[" * 100_000)                       # RecursionError in json
    col.send(col.pub_curve, '{"units": "mm", "degree": ' + "9" * 5000 + "}")   # int digit limit
    end, seq, sps, feed = _run_curve(col, json.dumps(SHORT), "short", 60)
    assert [s["state"] for s in seq] == ["accepted", "started", "done"], seq
    assert len(sps) == seq[1]["approach_setpoints"] + end["curve_setpoints"]
    assert end["u_end"] == 1.0
    assert all(p.poll() is None for p in procs)
    with col.lock:
        rejected = [s for s in col.status[s0:] if s["state"] == "rejected"]
    assert len(rejected) == 4 and "json" in rejected[1]["reason"].lower(), rejected
    assert "nested too deeply" in rejected[2]["reason"] and "JSON" in rejected[3]["reason"], rejected


def check_cancel_mid_curve(col, job_id="bf-cancel"):
    """Cancel the butterfly 1.5 s into the curve: a stop along the path within the limits."""
    from nurbs_interp_ros.config import load_document
    lim = load_document(BUTTERFLY).limits
    scale = 1e-3
    vmax, amax, jmax = lim.feedrate * scale, lim.max_tangential_acceleration * scale, \
        lim.max_jerk * scale
    text = json.loads(BUTTERFLY.read_text())
    text["id"] = job_id
    s0, k0, f0 = col.mark()
    col.send(col.pub_curve, json.dumps(text))
    started = col.wait_status(job_id, ("started",), s0, 60)
    end = time.time() + 30
    while time.time() < end:
        with col.lock:
            n_feed = len(col.feed) - f0
        if n_feed >= 1500:                           # 1.5 s into the curve
            break
        time.sleep(0.01)
    col.send(col.pub_cancel, "")
    fin = col.wait_status(job_id, TERMINAL, s0, 30)
    assert fin["state"] == "cancelled", fin
    col.wait_published(k0, f0, fin["published"])          # every row it streamed, none lost
    with col.lock:
        feed = np.array(col.feed[f0:])
    u, s, v, a, j = feed.T
    assert u[-1] < 0.9 and abs(v[-1]) < 1e-9 and abs(a[-1]) < 1e-9
    assert len(feed) < 4851
    tol = 1 + 1e-6
    assert np.all(v <= vmax * tol) and np.all(v >= -1e-9)
    assert np.all(np.abs(a) <= amax * tol) and np.all(np.abs(j) <= jmax * tol)
    assert np.all(np.diff(s) >= -1e-12) and np.all(np.diff(u) >= -1e-12)
    # finite differences of the streamed s agree with the reported v (no jump at the cancel)
    v_fd = np.diff(s) / 1e-3
    assert np.max(np.abs(v_fd - 0.5 * (v[1:] + v[:-1]))) < 0.01 * vmax
    print("\ncancelled:", json.dumps(fin))
    return started, fin


def test_cancel_mid_curve_stops_within_limits(system):
    started, _ = check_cancel_mid_curve(system[0])
    assert started["windowed"], started


def test_unreachable_curve_rejected_by_plan_check(system):
    col, procs, _ = system
    s0, _, _ = col.mark()
    col.send(col.pub_curve, json.dumps({"id": "far", "units": "m", "degree": 1,
                                        "control_points": [[3.0, 0.0], [3.1, 0.0]]}))
    rej = col.wait_status("far", ("rejected", "accepted"), s0, 30)
    assert rej["state"] == "rejected" and "setpoint 0" in rej["reason"], rej
    assert "unreachable" in rej["reason"]


def test_queue_full_and_cancel_by_id(system):
    col, procs, _ = system
    s0, _, _ = col.mark()
    ids = [f"q{i}" for i in range(6)]
    col.send(col.pub_curve, json.dumps({**SHORT, "id": "q0"}))
    col.wait_status("q0", ("started",), s0, 30)
    for i in ids[1:]:           # q1 planning + q2..q4 waiting = queue_size 4: q5 is one too many
        col.send(col.pub_curve, json.dumps({**SHORT, "id": i}))
    full = col.wait_status("q5", ("rejected", "accepted"), s0, 30)
    assert full["state"] == "rejected" and "queue full" in full["reason"], full
    for i in ids[1:5]:
        col.send(col.pub_cancel, i)                 # queued (or still planning) jobs
    col.send(col.pub_cancel, "")                    # and the running one
    ends = {i: col.wait_status(i, TERMINAL, s0, 60)["state"] for i in ids}
    assert ends["q5"] == "rejected"
    assert all(ends[i] == "cancelled" for i in ids[1:5]), (ends, col.status[s0:])
    assert ends["q0"] in ("cancelled", "done"), ends   # it may finish before the cancel


def test_cancel_during_approach_stops_joints(system):
    col, procs, _ = system
    text = json.loads(BUTTERFLY.read_text())
    text["id"] = "bf-approach"
    s0, k0, f0 = col.mark()
    col.send(col.pub_curve, json.dumps(text))
    started = col.wait_status("bf-approach", ("started",), s0, 60)
    assert started["approach_setpoints"] > 100, started
    time.sleep(started["approach_setpoints"] * 0.4e-3)
    col.send(col.pub_cancel, "bf-approach")
    fin = col.wait_status("bf-approach", TERMINAL, s0, 30)
    time.sleep(0.3)
    assert fin["state"] == "cancelled", fin
    with col.lock:
        q = np.array([p for _, p in col.setpoints[k0:]])
        n_feed = len(col.feed) - f0
    assert n_feed == 0                               # the curve never started
    qd = np.diff(q, axis=0) / 1e-3
    assert np.abs(qd[-1]).max() < 1e-4               # at rest (last step ~ jerk dt^2 / 6)
    qdd = np.diff(qd, axis=0) / 1e-3
    assert np.abs(qdd).max() < 15.0                  # approach limits (0.5 x robot.yaml)
