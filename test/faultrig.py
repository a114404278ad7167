"""Fault-injection rig: sim_node + planner_node as processes (loopback), a test node that watches,
commands and records (nurbs_record's Recorder), and the checks on a recorded bag.

Used by test_nodes_faults.py and tools/measure_faults.py (the README's fault table).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
NAMESPACE = "/faults"
TERMINAL = ("done", "cancelled", "failed", "rejected")
# ~1.3 s, 115 mm at up to 100 mm/s: long enough to be mid-curve when a fault strikes
CURVE = {"units": "mm", "degree": 3, "control_points": [[533.2, 52.0], [550, 60], [570, 60],
                                                         [584, 45], [575, 25], [555, 15],
                                                         [535, 20]]}
# ~2.2 s, 210 mm: still streaming when a dead sim is detected (feedback_timeout 1 s)
LONG = {"units": "mm", "degree": 3, "control_points": CURVE["control_points"] + [
    [515, 30], [500, 45], [505, 60], [525, 64], [545, 58]]}
SHORT = {"units": "mm", "degree": 3,
         "control_points": [[533.2, 52.0], [534.3, 52.0], [534.8, 49.4], [535.5, 44.8]]}
TOPICS = {"joint_setpoints": "sensor_msgs/msg/JointState",
          "tool_setpoint": "geometry_msgs/msg/PoseStamped",
          "feed": "std_msgs/msg/Float64MultiArray",
          "planner_status": "std_msgs/msg/String", "joint_states": "sensor_msgs/msg/JointState",
          "tool_pose": "geometry_msgs/msg/PoseStamped", "drive_status": "std_msgs/msg/String"}


def stamp_of(st) -> int:
    return st.sec * 10**9 + st.nanosec


class Watcher:
    """Test-side node: statuses (with receive times), the latest joint state, publishers."""

    def __init__(self, ros, domain_id):
        self.ros = ros
        r = ros.rclpy
        self.ctx = r.init(args=[], domain_id=domain_id)
        self.node = r.node.Node("fault_watcher", namespace=NAMESPACE)
        qos = r.qos.QoSProfile(depth=1000)
        self.lock = threading.Lock()
        self.status, self.drive = [], []         # (receive time_ns, dict)
        self.js_raw = None
        self.heard: dict[str, int] = {}          # node -> receive time of its last /diagnostics
        n = self.node
        n.create_subscription(ros.diagnostic_msgs.msg.DiagnosticArray, "/diagnostics",
                              self._on_diag, 50)
        n.create_subscription(ros.std_msgs.msg.String, "planner_status",
                              lambda m: self._add(self.status, m), qos)
        n.create_subscription(ros.std_msgs.msg.String, "drive_status",
                              lambda m: self._add(self.drive, m), qos)
        best_effort = r.qos.QoSProfile(depth=10,
                                       reliability=r.qos.ReliabilityPolicy.BEST_EFFORT)
        n.create_subscription(ros.sensor_msgs.msg.JointState, "joint_states", self._on_js,
                              best_effort, raw=True)
        self.pub_curve = n.create_publisher(ros.std_msgs.msg.String, "nurbs_curve", 10)
        self.pub_command = n.create_publisher(ros.std_msgs.msg.String, "drive_command", 10)
        self.pub_setpoints = n.create_publisher(ros.sensor_msgs.msg.JointState, "joint_setpoints",
                                                qos)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        try:
            self.ros.rclpy.spin(self.node)
        except Exception:  # noqa: BLE001 - shutdown at teardown
            pass

    def _add(self, sink, m):
        with self.lock:
            sink.append((time.time_ns(), json.loads(m.data)))

    def _on_diag(self, m):
        for s in m.status:
            self.heard[s.name.split(":")[0]] = time.time_ns()

    def _on_js(self, data):
        self.js_raw = data

    def measured_q(self) -> np.ndarray:
        from nurbs_interp_ros.ros.transport import msgs
        msg = msgs.deserialize(self.js_raw, self.ros.sensor_msgs.msg.JointState)
        return np.array(msg.position, float)

    def send(self, pub, text):
        m = self.ros.std_msgs.msg.String()
        m.data = text
        pub.publish(m)

    def last_drive(self) -> dict:
        with self.lock:
            return self.drive[-1][1] if self.drive else {}

    def marks(self):
        with self.lock:
            return len(self.status), len(self.drive)

    def wait_status(self, job, states, start=0, timeout=60.0):
        end = time.time() + timeout
        while time.time() < end:
            with self.lock:
                for t, s in self.status[start:]:
                    if s["job"] == job and s["state"] in states:
                        return t, s
            time.sleep(0.005)
        raise AssertionError(f"no {states} for {job}; statuses: {self.status[start:]}")

    def wait_drive(self, pred, start=0, timeout=30.0, what="drive_status"):
        end = time.time() + timeout
        while time.time() < end:
            with self.lock:
                for t, d in self.drive[start:]:
                    if pred(d):
                        return t, d
            time.sleep(0.005)
        raise AssertionError(f"no {what}; last drive_status: {self.last_drive()}")

    def close(self):
        self.node.destroy_node()
        self.ros.rclpy.try_shutdown()


@dataclass
class Rig:
    """The two node processes (restartable) and the watcher."""

    env: dict
    logdir: Path
    jitter_buffer: float
    procs: dict = field(default_factory=dict)
    started_ns: dict = field(default_factory=dict)
    watcher: Watcher | None = None

    def start(self, name):
        cfg = {"sim_node": "sim.yaml", "planner_node": "planner.yaml"}[name]
        extra = ["-p", f"jitter_buffer:={self.jitter_buffer}"] if name == "sim_node" else []
        log = open(self.logdir / f"{name}-{len(self.procs)}-{time.time_ns()}.log", "w")
        self.procs[name] = subprocess.Popen(
            [sys.executable, "-m", f"nurbs_interp_ros.ros.{name}", "--ros-args",
             "--params-file", str(ROOT / "config" / cfg), "-r", f"__ns:={NAMESPACE}", *extra],
            env=self.env, stdout=log, stderr=subprocess.STDOUT)
        log.close()
        self.started_ns[name] = time.time_ns()

    def alive(self, name) -> bool:
        p = self.procs.get(name)
        return p is not None and p.poll() is None

    def signal(self, name, sig) -> int:
        """Send ``sig`` to our own node process; returns the time_ns just before."""
        t = time.time_ns()
        os.kill(self.procs[name].pid, sig)
        if sig == signal.SIGKILL:
            self.procs[name].wait(10)
        return t

    def ready(self, timeout=90.0):
        """Both nodes up, the drive operation_enabled, the planner hearing us."""
        for name in ("sim_node", "planner_node"):
            if not self.alive(name):
                self.start(name)
        w = self.watcher
        end = time.time() + timeout
        while time.time() < end:
            for name in self.procs:
                assert self.alive(name), f"{name} exited: {self.logs(name)}"
            d = w.last_drive()
            if d.get("state") in ("fault",):
                w.send(w.pub_command, "fault_reset")
            elif d.get("state") in ("quick_stop_active", "switch_on_disabled", "switched_on",
                                    "ready_to_switch_on"):
                w.send(w.pub_command, "enable")
            # each node (re)started has been heard since (its /diagnostics)
            heard = all(w.heard.get(n, 0) > self.started_ns[n] for n in self.procs)
            if (heard and d.get("state") == "operation_enabled" and d.get("motion") == "at_rest"
                    and w.pub_curve.get_subscription_count()
                    and w.pub_setpoints.get_subscription_count() >= 1):
                time.sleep(0.5)     # the planner's readers match ours, the arm settles
                return
            time.sleep(0.05)
        raise AssertionError(f"nodes not ready: {w.last_drive()}")

    def logs(self, name) -> str:
        return "\n".join(p.read_text()[-3000:] for p in sorted(self.logdir.glob(f"{name}-*.log")))

    def close(self):
        if self.watcher is not None:
            self.watcher.close()
        for p in self.procs.values():
            if p.poll() is None:
                try:
                    p.send_signal(signal.SIGCONT)
                except ProcessLookupError:
                    pass
                p.terminate()
        for p in self.procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)


# a sample that reaches the recorder more than this after it was sent counts as lost: a
# reliable sample whose UDP datagram the loaded machine dropped comes later, on the writer's
# next heartbeat
DELIVERY_S = 1.0


@dataclass
class Recording:
    """A Recorder of the nodes' topics and /diagnostics; what assert_nothing_lost checks is
    what the nodes sent between ``matched_ns`` (every writer has delivered to its reader) and
    ``cut_ns`` (set by stop)."""
    rec: object
    bag: Path
    heard: dict = field(default_factory=dict)     # node -> its first /diagnostics in the bag
    matched_ns: int = 0
    cut_ns: int = 0
    written: dict = field(default_factory=dict)   # topic -> samples the recorder wrote

    def stop(self):
        """Stop DELIVERY_S after now (the cut) and read the bag."""
        self.cut_ns = time.time_ns()
        time.sleep(DELIVERY_S)
        self.written = {k.removeprefix(NAMESPACE + "/"): v for k, v in self.rec.stop().items()}
        return bag_data(self.bag)


def start_recorder(watcher, bag, nodes=("sim_node", "planner_node")):
    """Record until every reader is matched at the nodes' side too: a reader knowing of a
    writer (its publisher count) does not mean the writer knows of the reader, and a sample
    sent before that is not in the bag (seen: a job's 'started' missing, its feed there; a
    /diagnostics missing between two recorded drive_status). Each node's /diagnostics reaching
    the recorder proves it: its readers are announced in creation order, /diagnostics last."""
    from nurbs_interp_ros.ros.record import Recorder, _typestore
    topics = {f"{NAMESPACE}/{t}": ty for t, ty in TOPICS.items()}
    topics["/diagnostics"] = "diagnostic_msgs/msg/DiagnosticArray"
    # readers that hold 10 s of the 1 kHz topics: this test process stalled for 2 s once under
    # CI load (a 1989 ms gap in the recorded joint_states), and a 1000-deep reader kept only the
    # newest of a job's setpoints
    rec = Recorder(watcher.node, topics, bag, ros=watcher.ros, depth=10_000)
    out = Recording(rec, Path(bag))
    store, record = _typestore(), rec._on_sample

    def on_sample(conn, topic, data):
        if topic == "/diagnostics":
            msg = store.deserialize_cdr(bytes(data), "diagnostic_msgs/msg/DiagnosticArray")
            out.heard.setdefault(msg.status[0].name.split(":")[0], time.time_ns())
        record(conn, topic, data)

    rec._on_sample = on_sample
    rec.start()
    end = time.time() + 30
    while time.time() < end and not all(n in out.heard for n in nodes):
        time.sleep(0.01)
    assert all(n in out.heard for n in nodes), (out.heard, rec.publisher_counts())
    out.matched_ns = time.time_ns()
    return out


# ------------------------------------------------------------------------- bag checks
def bag_data(bag):
    from nurbs_interp_ros.ros.record import read_bag
    raw = read_bag(bag)
    return {k.removeprefix(NAMESPACE + "/"): v for k, v in raw.items()}


def assert_nothing_lost(data, recording):
    """The bag against the nodes' own counters, for what they sent from
    ``recording.matched_ns`` to ``recording.cut_ns``: joint_states/tool_pose between two
    drive_status (their ``published`` counts up to ``published_through_ns``), /diagnostics
    between two drive_status or two planner_status, drive_status and planner_status numbered
    without a gap; returns the number of sim intervals checked."""
    # the bag holds every sample the recorder wrote (nurbs_record's Recorder and the MCAP file)
    for topic, n in recording.written.items():
        assert len(data.get(topic, [])) == n, ("written, in the bag", topic, n, len(data.get(topic, [])))

    def window(topic):
        return [d for d in (json.loads(m.data) for _, m in data[topic])
                if recording.matched_ns <= d["stamp_ns"] <= recording.cut_ns]

    ds = window("drive_status")
    js = np.array([stamp_of(m.header.stamp) for _, m in data["joint_states"]], np.int64)
    tp = np.array([stamp_of(m.header.stamp) for _, m in data["tool_pose"]], np.int64)
    checked = 0
    for a, b in zip(ds, ds[1:]):
        pa, pb = a["published"], b["published"]
        if pb["drive_status"] != pa["drive_status"] + 1:
            assert pb["drive_status"] == 1 or pb["drive_status"] < pa["drive_status"], (
                f"drive_status lost between {pa['drive_status']} and {pb['drive_status']}")
            continue                                   # a restarted sim
        lo, hi = a["published_through_ns"], b["published_through_ns"]
        for topic, stamps in (("joint_states", js), ("tool_pose", tp)):
            got = int(np.sum((stamps > lo) & (stamps <= hi)))
            assert got == pb[topic] - pa[topic], (topic, got, pb[topic] - pa[topic])
        checked += 1
    diag = {"sim_node": [], "planner_node": []}
    for _, m in data["/diagnostics"]:
        diag[m.status[0].name.split(":")[0]].append(stamp_of(m.header.stamp))
    diag = {k: np.array(v, np.int64) for k, v in diag.items()}

    def count_diagnostics(node, a, b):
        got = int(np.sum((diag[node] > a["stamp_ns"]) & (diag[node] <= b["stamp_ns"])))
        want = (b["published"]["diagnostics"] - a["published"]["diagnostics"] if node == "sim_node"
                else b["diagnostics"] - a["diagnostics"])
        assert got == want, (node, "diagnostics", got, want, a["stamp_ns"], b["stamp_ns"])

    for a, b in zip(ds, ds[1:]):
        if b["published"]["drive_status"] == a["published"]["drive_status"] + 1:
            count_diagnostics("sim_node", a, b)
    ps = window("planner_status")
    for a, b in zip(ps, ps[1:]):
        assert b["seq"] == a["seq"] + 1 or b["seq"] == 1, (
            f"planner_status lost between seq {a['seq']} and {b['seq']}")
        if b["seq"] == a["seq"] + 1:
            count_diagnostics("planner_node", a, b)
    # each job's setpoints and tool setpoints (by stamp), and the feed of all jobs
    ends = [s for s in ps if s["state"] in TERMINAL and s.get("published")]
    for end in ends:
        for topic in ("joint_setpoints", "tool_setpoint"):
            got = sum(end["first_stamp_ns"] <= stamp_of(m.header.stamp) <= end["last_stamp_ns"]
                      for _, m in data[topic])
            assert got == end["published"][topic], (
                end["job"], topic, got, end["published"], "job", end["first_stamp_ns"],
                end["last_stamp_ns"], "recording matched", recording.matched_ns, "cut",
                recording.cut_ns, "first recorded", min((t for t, _ in data[topic]), default=None),
                "written", recording.written.get(topic), "in the bag", len(data[topic]))
    starts = [s for s in ps if s["state"] == "started"]
    if len(starts) == len(ends):               # every job streamed in the bag ended in it
        assert len(data["feed"]) == sum(e["published"]["feed"] for e in ends)
    return checked


def setpoints_in(data, first_ns, last_ns):
    return sum(first_ns <= stamp_of(m.header.stamp) <= last_ns for _, m in data["joint_setpoints"])


def joint_states(data):
    """(stamps [ns], q (N, 6), qd (N, 6)) from the bag."""
    msgs = [m for _, m in data["joint_states"]]
    t = np.array([stamp_of(m.header.stamp) for m in msgs], np.int64)
    return t, np.array([m.position for m in msgs]), np.array([m.velocity for m in msgs])


def rest_after(data, t_from_ns, rest_velocity=2e-3):
    """Stamp where the arm is at rest for good after ``t_from_ns`` (every joint |qd| below
    ``rest_velocity`` from then on), and the final q; asserts the recording reaches rest."""
    t, q, qd = joint_states(data)
    moving = np.abs(qd).max(axis=1) > rest_velocity
    after = t >= t_from_ns
    idx = np.nonzero(moving & after)[0]
    k = (idx[-1] + 1) if len(idx) else int(np.argmax(after))
    assert k < len(t) - 50, "the arm was still moving when the recording ended"
    return int(t[k]), q[-1]


def measured_motion_limits(data, t_from_ns, t_to_ns):
    """Largest |joint acceleration| and |jerk| of the measured motion in the window, per joint:
    finite differences of joint_states velocity between samples one cycle apart (a sim that
    caught up with real time sent no feedback for the cycles between, sim_node max_lag)."""
    t, _, qd = joint_states(data)
    sel = (t >= t_from_ns) & (t <= t_to_ns)
    t, v = t[sel], qd[sel]
    step = np.abs(np.diff(t) - 1_000_000) < 20_000            # one cycle apart
    acc = np.diff(v, axis=0) / 1e-3
    jerk = np.diff(acc, axis=0) / 1e-3
    assert step.sum() >= 0.5 * len(step), "most joint_states are not one cycle apart"
    return (np.abs(acc[step]).max(axis=0),
            np.abs(jerk[step[1:] & step[:-1]]).max(axis=0))


def path_deviation_mm(data, doc, t_from_ns, t_to_ns):
    """Largest distance of the measured pen tip (tool_pose) in the window from the curve [mm]."""
    from nurbs_interp_ros.robot.config import load_robot_config
    from nurbs_interp_ros.robot.curve import BaseFrameCurve, contour_errors
    pts = np.array([(m.pose.position.x, m.pose.position.y, m.pose.position.z)
                    for _, m in data["tool_pose"]
                    if t_from_ns <= stamp_of(m.header.stamp) <= t_to_ns])
    if len(pts) == 0:
        return None
    ref = BaseFrameCurve.from_document(doc, load_robot_config().placement)
    return float(np.max(contour_errors(ref, pts)) * 1e3)


def stream_to_sim(watcher, q0, n, jump_at=None, jump=None, lead_s=0.1, amplitude=0.3,
                  joint=0):
    """Publish a smooth move of ``joint`` from ``q0`` (a cycloid: starts and ends at rest),
    ``n`` setpoints 1 ms apart, stamped from now + ``lead_s``; setpoint ``jump_at`` gets
    ``jump`` (6,) added. Paced: setpoint k goes out ~``lead_s`` before its stamp. Returns the
    stamps."""
    ros = watcher.ros
    js = ros.sensor_msgs.msg.JointState()
    js.name = [f"joint{i + 1}" for i in range(6)]
    T = (n - 1) * 1e-3
    t0 = time.time_ns() + int(lead_s * 1e9)
    stamps = []
    for k in range(n):
        t = k * 1e-3
        q = np.array(q0, float).copy()
        q[joint] += amplitude * (t / T - np.sin(2 * np.pi * t / T) / (2 * np.pi))
        if k == jump_at:
            q = q + np.asarray(jump, float)
        st = t0 + k * 1_000_000
        wait = (st - int(lead_s * 1e9) - time.time_ns()) * 1e-9
        if wait > 0:
            time.sleep(wait)
        js.header.stamp.sec, js.header.stamp.nanosec = divmod(st, 10**9)
        js.position = q.tolist()
        watcher.pub_setpoints.publish(js)
        stamps.append(st)
    return stamps
