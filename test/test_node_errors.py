"""Rejections vs failures in planner_node, and JSON status callbacks that survive bad messages."""
import json
import threading
import time
from types import SimpleNamespace

import pytest

from nurbs_interp_ros.core.document import DocumentError
from nurbs_interp_ros.core.plan import PlanningError
from nurbs_interp_ros.core.scurve import InfeasibleProfile
from nurbs_interp_ros.robot.ik import PlanRejected
from nurbs_interp_ros.robot.job import REJECTIONS
from nurbs_interp_ros.ros.feedback import json_callback

from conftest import RecordingLog


def _node_stub():
    """What PlannerNode.job_error uses of the node: its rejection types, status and log."""
    statuses = []
    return SimpleNamespace(rejections=REJECTIONS, log=RecordingLog(), statuses=statuses,
                           status=lambda job, state, **kw: statuses.append((job, state, kw)))


def _raised(exc):
    try:
        raise exc
    except Exception as caught:   # noqa: BLE001 - the test hands it on with its traceback
        return caught


@pytest.mark.parametrize("exc", [
    DocumentError("limits.period", "must be 0.001 s", 0.002),
    PlanningError("no plan keeps the limits"),
    InfeasibleProfile("block too short"),
    PlanRejected(3, 0.003, "elbow_joint", "joint position above upper limit", 3.2, 3.1),
])
def test_expected_errors_are_rejections_with_their_message(exc):
    from nurbs_interp_ros.ros.planner_node import PlannerNode
    node = _node_stub()
    PlannerNode.job_error(node, "j1", _raised(exc))
    (job, state, kw), = node.statuses
    assert (job, state) == ("j1", "rejected") and str(exc) in kw["reason"]
    assert not node.log.lines                          # no traceback for a user's mistake


def _buggy_planner():
    return {}["missing key"]


def test_any_other_exception_is_a_failure_with_its_traceback_in_the_log():
    from nurbs_interp_ros.ros.planner_node import PlannerNode
    node = _node_stub()
    try:
        _buggy_planner()
    except KeyError as exc:
        PlannerNode.job_error(node, "j2", exc)
    (job, state, kw), = node.statuses
    assert (job, state) == ("j2", "failed") and kw["reason"].startswith("KeyError")
    (level, text), = node.log.lines
    assert level == "error" and "Traceback" in text and "_buggy_planner" in text


@pytest.mark.parametrize("data", ["{not json", "[" * 100_000, "[1, 2]", '"done"', "null"])
def test_json_callback_logs_and_ignores_what_is_not_a_json_object(data):
    got, log = [], RecordingLog()
    cb = json_callback(got.append, log)
    cb(SimpleNamespace(data=data))
    assert got == [] and len(log.lines) == 1 and log.lines[0][0] == "warning"
    cb(SimpleNamespace(data='{"job": "a", "state": "done"}'))
    assert got == [{"job": "a", "state": "done"}]


def test_bad_status_json_does_not_end_the_spin_thread(monkeypatch):
    """Over the embedded DDS transport (loopback): a bad message, then a good one, both reach
    a nurbs_demo-style subscription spun in a thread; the thread lives and gets the good one."""
    from nurbs_interp_ros.ros.tools import spin_until
    from nurbs_interp_ros.ros.transport import rclpy_api
    from nurbs_interp_ros.ros.transport.testing import test_domain_id
    monkeypatch.setenv("ROS_DOMAIN_ID", str(test_domain_id() + 2))
    ros = rclpy_api("embedded")
    rclpy = ros.rclpy
    rclpy.init(args=[])
    stop = threading.Event()
    thread = None
    try:
        node = rclpy.node.Node("status_listener")
        got, warned = [], []
        log = SimpleNamespace(warning=warned.append)
        node.create_subscription(ros.std_msgs.msg.String, "planner_status",
                                 json_callback(got.append, log), 100)
        pub = node.create_publisher(ros.std_msgs.msg.String, "planner_status", 100)
        thread = threading.Thread(target=spin_until, args=(rclpy, node, stop), daemon=True)
        thread.start()
        end = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            time.sleep(0.01)
        assert pub.get_subscription_count() > 0
        m = ros.std_msgs.msg.String()
        good = {"job": "x", "state": "done"}
        end = time.monotonic() + 30
        while not got and time.monotonic() < end:      # volatile: resend until matched both ways
            m.data = "{not json"
            pub.publish(m)
            m.data = json.dumps(good)
            pub.publish(m)
            time.sleep(0.05)
        assert thread.is_alive()
        assert got and all(g == good for g in got)
        assert warned and all("not a JSON object" in w for w in warned)
    finally:
        stop.set()
        if thread is not None:
            thread.join(timeout=10)
        rclpy.try_shutdown()
    assert not thread.is_alive()
