"""Feed override and feed hold on the nodes (planner_node + sim_node as processes, loopback DDS):
override steps mid-curve, hold + resume, hold + cancel, an override at the end of the curve and
bad values. Each job is checked on what the planner streamed: the feed rows (u, s, v, a, j)
within the document's limits at every setpoint (v within the largest override asked), the path
unchanged (the FK of every streamed joint setpoint on the curve), the exact end (u = 1, v = 0)."""
from __future__ import annotations

import json
import os
import time

import numpy as np
import pytest

from test_nodes_e2e import BUTTERFLY, TERMINAL, _log, running_system

pytestmark = pytest.mark.pinocchio
TOL = 1.0 + 1e-6


@pytest.fixture(scope="module")
def system():
    """The nodes (test_nodes_e2e.running_system); NURBS_PLANNER_ARGS: extra ROS arguments of the
    planner node, e.g. "-p realtime_priority:=40" to measure the reactions with SCHED_FIFO."""
    with running_system(tuple(os.environ.get("NURBS_PLANNER_ARGS", "").split())) as s:
        col = s[0]
        ros = col.ros
        col.pub_override = col.node.create_publisher(ros.std_msgs.msg.Float64, "feed_override", 10)
        col.pub_hold = col.node.create_publisher(ros.std_msgs.msg.Bool, "feed_hold", 10)
        end = time.time() + 20
        while time.time() < end and not (col.pub_override.get_subscription_count()
                                         and col.pub_hold.get_subscription_count()):
            time.sleep(0.05)
        assert col.pub_override.get_subscription_count() and col.pub_hold.get_subscription_count()
        col.pub_command = col.node.create_publisher(ros.std_msgs.msg.String, "drive_command", 10)
        yield s
        override(col, 1.0)                     # leave the knob where the other modules expect it


def override(col, value):
    m = col.ros.std_msgs.msg.Float64()
    m.data = float(value)
    col.pub_override.publish(m)


def hold(col, on):
    m = col.ros.std_msgs.msg.Bool()
    m.data = bool(on)
    col.pub_hold.publish(m)


def wait_feed(col, f0, n, timeout=30.0):
    end = time.time() + timeout
    while time.time() < end:
        with col.lock:
            if len(col.feed) - f0 >= n:
                return
        time.sleep(0.002)
    from test_nodes_e2e import _log
    raise AssertionError(f"fewer than {n} feed rows; statuses {col.status[-6:]}\n{_log(col.logs)}")


def wait_override(col, job, s0, n_seen, timeout=10.0):
    """Until the job's next 'override' status (a refusal fails the test with its reason)."""
    end = time.time() + timeout
    while time.time() < end:
        with col.lock:
            mine = [s for s in col.status[s0:] if s["job"] == job]
        refused = [s for s in mine if s["state"] == "override_refused"]
        assert not refused, refused
        if len([s for s in mine if s["state"] == "override"]) > n_seen:
            return n_seen + 1
        time.sleep(0.005)
    raise AssertionError(f"no override status for {job}:\n{_log(col.logs)}")


def enabled(col, timeout=10.0):
    """A drive left in fault by an earlier test's failure is reset, so each test stands alone
    (its own failure, not a 'drive is in fault' rejection): operation_enabled before a job."""
    with col.lock:
        state = col.drive.get("state")
    if state in (None, "operation_enabled"):
        return
    m = col.ros.std_msgs.msg.String()
    m.data = "fault_reset" if state == "fault" else "enable"
    col.pub_command.publish(m)
    end = time.time() + timeout
    while time.time() < end:
        with col.lock:
            if col.drive.get("state") == "operation_enabled":
                return
        time.sleep(0.01)
    raise AssertionError(f"drive not operation_enabled after {m.data}: {col.drive.get('state')}")


def start(col, job):
    enabled(col)
    override(col, 1.0)                         # each test from the knob at 1.0 (it persists)
    time.sleep(0.1)
    text = json.loads(BUTTERFLY.read_text())
    text["id"] = job
    s0, k0, f0 = col.mark()
    col.send(col.pub_curve, json.dumps(text))
    col.wait_status(job, ("started",), s0, 60)
    return s0, k0, f0


def finish(col, job, s0, k0, f0, caps=1.0, state="done"):
    from nurbs_interp_ros.config import load_document
    from nurbs_interp_ros.robot.config import load_robot_config
    from nurbs_interp_ros.robot.curve import BaseFrameCurve, contour_errors
    from nurbs_interp_ros.robot.model import RobotModel
    end = col.wait_status(job, TERMINAL, s0, 90)
    assert end["state"] == state, end
    col.wait_published(k0, f0, end["published"])
    with col.lock:
        feed = np.array(col.feed[f0:])
        sps = [q for _, q in col.setpoints[k0:]]
        statuses = [s for s in col.status[s0:] if s["job"] == job]
    doc = load_document(BUTTERFLY)
    lim, sc = doc.limits, 1e-3
    u, s, v, a, j = feed.T
    assert np.all(v <= caps * lim.feedrate * sc * TOL) and np.all(v >= -1e-12)
    assert np.all(np.abs(a) <= lim.max_tangential_acceleration * sc * TOL)
    assert np.all(np.abs(j) <= lim.max_jerk * sc * TOL)
    assert np.all(np.diff(s) >= -1e-12)
    v_fd = np.diff(s) / 1e-3                   # no jump at a splice
    assert np.max(np.abs(v_fd - 0.5 * (v[1:] + v[:-1]))) < 0.01 * lim.feedrate * sc
    cfg = load_robot_config()
    pen = RobotModel(cfg.model).pen_positions(np.array(sps[-len(feed):])[::5])
    assert np.max(contour_errors(BaseFrameCurve.from_document(doc, cfg.placement), pen)) < 1e-6
    if state == "done":
        assert u[-1] == 1.0 and v[-1] == 0.0 and end["u_end"] == 1.0
    return end, statuses, feed


def test_a_hold_in_the_approach_holds_in_joint_space_then_resumes(system):
    col = system[0]
    s0, k0, f0 = start(col, "hold-approach")   # the first job: from home, a 0.59 s approach
    time.sleep(0.15)
    hold(col, True)
    held = col.wait_status("hold-approach", ("held",), s0, 10)
    time.sleep(0.4)
    with col.lock:
        n_feed = len(col.feed) - f0
        at_rest = [q for _, q in col.setpoints[-300:]]
    started = [s for s in col.status[s0:] if s["state"] == "started"][0]
    assert started["approach_setpoints"] > 400, started   # (the first job of the module)
    assert n_feed == 0 and held["approach"]                 # the curve has not begun
    assert np.ptp(np.array(at_rest), axis=0).max() == 0.0   # at rest in joint space
    hold(col, False)
    end, statuses, feed = finish(col, "hold-approach", s0, k0, f0)
    states = [s["state"] for s in statuses]
    assert states.index("holding") < states.index("held") < states.index("resumed"), states
    with col.lock:
        q = np.array([q for _, q in col.setpoints[k0:]])
    qdd = np.diff(q, 2, axis=0) / 1e-6         # the stop, the rest and the new approach
    from nurbs_interp_ros.robot.config import load_robot_config
    assert np.all(np.abs(qdd) <= np.asarray(load_robot_config().limits.acceleration) * 1.01)


def test_override_steps_mid_curve(system):
    col = system[0]
    s0, k0, f0 = start(col, "ov-steps")
    n_seen = 0
    for n, value in ((800, 0.5), (1800, 1.5), (2600, 0.2), (3400, 1.0)):
        wait_feed(col, f0, n)
        override(col, value)
        n_seen = wait_override(col, "ov-steps", s0, n_seen)   # each change in before the next
    end, statuses, feed = finish(col, "ov-steps", s0, k0, f0, caps=1.5)
    changes = [s for s in statuses if s["state"] == "override"]
    assert [c["override"] for c in changes] == [0.5, 1.5, 0.2, 1.0], statuses
    # (that each cap holds between the changes is checked on the pipeline in one process:
    # test_stream_override.py; here the limits at every setpoint, the statuses and the end)
    assert len(end["retimings"]) == 4 and all(r["reaction_ms"] > 0 for r in end["retimings"])
    assert all(isinstance(r["late_ms"], float) for r in end["retimings"])   # the streamer's, at that setpoint
    print("\noverride reactions [ms]:", [r["reaction_ms"] for r in end["retimings"]], "tries:", [r.get("tries") for r in end["retimings"]], "stages:", [r.get("stages_ms") for r in end["retimings"]],
          "plan_s:", [c.get("plan_s") for c in changes], "by:", [(r.get("by"), r.get("first_out_ms"), r.get("late_ms")) for r in end["retimings"]], "node:", [(c.get("lead"), c.get("setup_ms"), c.get("tries"), c.get("index")) for c in changes])


def test_hold_then_resume(system):
    col = system[0]
    s0, k0, f0 = start(col, "hold-resume")
    wait_feed(col, f0, 1500)
    hold(col, True)
    held = col.wait_status("hold-resume", ("held",), s0, 10)
    time.sleep(0.5)
    hold(col, False)
    end, statuses, feed = finish(col, "hold-resume", s0, k0, f0)
    states = [s["state"] for s in statuses]
    assert states.index("holding") < states.index("held") < states.index("resumed"), states
    u, s, v = feed[:, 0], feed[:, 1], feed[:, 2]
    rest = np.flatnonzero((v == 0.0) & (u > 0.0) & (u < 1.0))
    assert rest.size >= 400 and np.ptp(s[rest]) == 0.0        # held 0.5 s on the path, at rest
    assert held["s"] == pytest.approx(s[rest[0]], abs=1e-12) and 0.0 < held["u"] < 1.0
    # the hold was made in the node (ros.stream_hold): its stop began at the setpoint it named
    holding = [x for x in statuses if x["state"] == "holding"][0]
    holds = [r for r in end["retimings"] if r["kind"] == "hold"]
    assert holding["by"] == "node" and len(holds) == 1 and holds[0]["by"] == "node", end["retimings"]
    assert holds[0]["spliced_at"] == holding["index"] - 1 and holds[0]["reaction_ms"] > 0
    print("\nhold (in the node) / resume reactions [ms]:",
          end["retimings"], "holding:", holding)


def test_hold_then_cancel(system):
    col = system[0]
    s0, k0, f0 = start(col, "hold-cancel")
    wait_feed(col, f0, 1200)
    hold(col, True)
    col.wait_status("hold-cancel", ("held",), s0, 10)
    time.sleep(0.2)
    col.send(col.pub_cancel, "")
    end, statuses, feed = finish(col, "hold-cancel", s0, k0, f0, state="cancelled")
    assert feed[-1, 2] == 0.0 and feed[-1, 0] < 1.0


def test_an_override_at_the_end_and_bad_values_refused_the_job_goes_on(system):
    col = system[0]
    s0, k0, f0 = start(col, "ov-end")
    wait_feed(col, f0, 500)
    for bad in (-0.5, float("nan"), 2.0):
        override(col, bad)
    wait_feed(col, f0, 4835)                   # 16 setpoints before the end (4851)
    override(col, 0.5)
    end, statuses, feed = finish(col, "ov-end", s0, k0, f0)
    refused = [s for s in statuses if s["state"] == "override_refused"]
    assert len(refused) >= 3 and all("feed_override" in r["reason"] for r in refused[:3]), refused
    assert ">= 0" in refused[0]["reason"] and "NaN" in refused[1]["reason"] and "override.max" in refused[2]["reason"]
    override(col, 1.0)


def test_override_zero_stops_on_the_path_and_a_later_override_resumes(system):
    """feed_override 0 mid-curve: the stop is made in the node (``override`` by node), the job
    comes to rest on the path and stays alive; 0.8 resumes it to the exact end (finish: the
    limits at every setpoint, the path, u = 1)."""
    col = system[0]
    s0, k0, f0 = start(col, "ov-zero")
    wait_feed(col, f0, 1200)
    override(col, 0.0)
    wait_override(col, "ov-zero", s0, 0)
    with col.lock:
        ov = [s for s in col.status[s0:] if s["job"] == "ov-zero" and s["state"] == "override"][-1]
    assert ov["override"] == 0.0 and ov["by"] == "node", ov
    end_wait = time.time() + 10
    while time.time() < end_wait:              # at rest on the path for 0.3 s
        with col.lock:
            v = [r[2] for r in col.feed[-300:]]
        if len(v) == 300 and max(v) == 0.0:
            break
        time.sleep(0.02)
    assert max(v) == 0.0, "not at rest after feed_override 0"
    override(col, 0.8)
    end, statuses, feed = finish(col, "ov-zero", s0, k0, f0)
    u, s, v, a, j = feed.T
    assert np.count_nonzero((v == 0.0) & (u > 0.0) & (u < 1.0)) >= 300
    print("\noverride 0 reactions [ms]:", [(r.get("by"), r["reaction_ms"]) for r in end.get("retimings", [])])
