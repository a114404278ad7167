"""The embedded rclpy surface in one process (LOCALHOST discovery, private domain)."""
import sys
import threading
import time

import pytest

from nurbs_interp_ros.ros.transport import rclpy_api
from nurbs_interp_ros.ros.transport.testing import test_domain_id


@pytest.fixture(autouse=True)
def _loopback(monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.delenv("CYCLONEDDS_URI", raising=False)
    monkeypatch.delenv("ROS_STATIC_PEERS", raising=False)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(test_domain_id()))
    monkeypatch.setenv("NURBS_ROS_TRANSPORT", "embedded")


@pytest.fixture
def ros():
    api = rclpy_api()
    # Each test starts as a fresh process would: no initialized default context. (One left by
    # an earlier test module would fail test_api_shape: that module has to clean up.)
    assert not api.rclpy.ok(), "an earlier test left the default context initialized"
    yield api
    api.rclpy.try_shutdown()


def test_api_shape(ros):
    r = ros.rclpy
    assert ros.embedded
    for name in ("init", "ok", "spin", "spin_once", "try_shutdown", "shutdown",
                 "ExternalShutdownException", "QoSProfile", "qos_profile_sensor_data"):
        assert hasattr(r, name), name
    assert r.executors.ExternalShutdownException is r.ExternalShutdownException
    assert r.qos.ReliabilityPolicy.BEST_EFFORT == r.qos_profile_sensor_data.reliability
    assert ros.get_message("sensor_msgs/msg/JointState") is ros.sensor_msgs.msg.JointState
    assert not r.ok()
    assert ros.Node is r.node.Node and ros.qos is r.qos
    assert ros.ExternalShutdownException is r.executors.ExternalShutdownException


def test_parameters_from_command_line(ros, tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    limits:\n      feedrate: 100.0\n"
                 "    method: paper\n")
    r = ros.rclpy
    r.init(args=["prog", "--ros-args", "--params-file", str(f), "-p", "method:=corrected",
                 "-p", "rate:=1000", "-r", "__ns:=/robot"])
    node = r.node.Node("interp")
    assert node.get_namespace() == "/robot"
    assert node.declare_parameter("limits.feedrate", 1.0).value == 100.0
    assert node.declare_parameter("method", "x").value == "corrected"
    assert node.declare_parameter("rate", 250).value == 1000
    assert node.declare_parameter("untouched", [0.5, 1.5]).value == [0.5, 1.5]
    assert node.get_parameter("rate").value == 1000
    assert set(node.get_parameters_by_prefix("limits")) == {"feedrate"}
    with pytest.raises(r.exceptions.InvalidParameterTypeException):
        # rclpy does not turn an int override into a float parameter
        r.node.Node("other", cli_args=["-p", "gain:=1"]).declare_parameter("gain", 1.0)
    with pytest.raises(r.exceptions.ParameterNotDeclaredException):
        node.get_parameter("nope")
    with pytest.raises(r.exceptions.ParameterAlreadyDeclaredException):
        node.declare_parameter("rate", 1)
    node.destroy_node()


def test_pubsub_timer_clock_and_cross_thread_publish(ros):
    r = ros.rclpy
    JointState = ros.sensor_msgs.msg.JointState
    r.init(args=[])
    node = r.node.Node("t", namespace="ns")
    try:
        got, ticks = [], []
        sub = node.create_subscription(JointState, "~/js", got.append, 100)
        pub = node.create_publisher(JointState, "/ns/t/js", 100)
        assert sub.topic_name == pub.topic_name == "/ns/t/js"
        node.create_timer(0.01, lambda: ticks.append(time.monotonic()))
        spin_thread = []

        def streamer():
            msg = JointState()
            msg.name = ["a", "b"]
            for i in range(50):
                msg.header.stamp = node.get_clock().now().to_msg()
                msg.position = [float(i), 2.0 * i]
                pub.publish(msg)
                time.sleep(0.001)

        th = threading.Thread(target=streamer)
        th.start()
        end = time.time() + 5
        while (len(got) < 50 or len(ticks) < 5) and time.time() < end:
            r.spin_once(node, timeout_sec=0.05)
            spin_thread.append(threading.get_ident())
        th.join()
        assert [m.position[0] for m in got] == [float(i) for i in range(50)]
        assert got[-1].header.stamp.sec > 1_600_000_000
        # A 10 ms timer skips the periods it missed (like rcl, re-aligned to its grid): it never fires
        # more often than the periods elapsed. (No bound on lateness: the shared 2 cores may stall.)
        assert len(ticks) >= 5
        assert len(ticks) <= (ticks[-1] - ticks[0]) / 0.01 + 2, ticks
        assert set(spin_thread) == {threading.get_ident()}
        before = time.time_ns()
        now = node.get_clock().now()
        assert before <= now.nanoseconds <= time.time_ns()      # ROS time is the system clock
    finally:                      # a failed assertion must not leak the node into later tests
        node.destroy_node()


def test_a_message_is_taken_from_its_own_reader_only(ros):
    """spin_once takes from the readers whose read condition triggered (dds_waitset_wait says
    which), not from every reader of the node each time one topic wakes it: planner_node, a dozen
    readers, beside sim_node's 1 kHz joint_states and tool_pose, spent 41 % of a core in its
    executor thread idle, 28 % with this (per-thread CPU from /proc, 5 s)."""
    r = ros.rclpy
    String = ros.std_msgs.msg.String
    r.init(args=[])
    node = r.node.Node("many")
    try:
        got = {i: [] for i in range(8)}
        subs = [node.create_subscription(String, f"t{i}", got[i].append, 10) for i in range(8)]
        pub = node.create_publisher(String, "t3", 10)
        end = time.time() + 10
        while subs[3].get_publisher_count() < 1 and time.time() < end:
            time.sleep(0.01)
        taken = {i: 0 for i in range(8)}
        for i, sub in enumerate(subs):
            def counting(orig=sub._dispatch, i=i):
                n = orig()
                taken[i] += 1
                return n
            sub._dispatch = counting
        for k in range(3):
            pub.publish(String(data=f"m{k}"))
        while len(got[3]) < 3 and time.time() < end:
            r.spin_once(node, timeout_sec=0.05)
        assert [m.data for m in got[3]] == ["m0", "m1", "m2"]
        assert taken[3] >= 1
        assert all(taken[i] == 0 for i in range(8) if i != 3), taken
    finally:
        node.destroy_node()


def test_shutdown_from_other_thread_raises_external_shutdown(ros, monkeypatch):
    r = ros.rclpy
    r.init(args=[])
    node = r.node.Node("spinner")
    # The executor waits in slices (for KeyboardInterrupt); make them longer than the test's
    # bound, so that only the shutdown's wake-up of the waitset can end the spin in time.
    monkeypatch.setattr(r.executors.Executor, "_SLICE_NS", 3600 * 10**9)
    ex = r.get_global_executor()
    ex.add_node(node)
    spinning, result = threading.Event(), []

    def spin():
        node.create_timer(0.01, spinning.set)       # fires once the executor runs
        try:
            ex.spin()
        except r.ExternalShutdownException as exc:
            result.append(exc)

    # The shutdown must come while the executor waits (one that comes between two spin_once
    # calls ends spin() without the exception, as in rclpy): seen by the executor's long wait.
    waiting, wait = threading.Event(), r.executors.Executor._wait

    def watched(waitset, timeout_ns):
        if timeout_ns >= 3600 * 10**9:              # the wait nothing but the shutdown ends
            waiting.set()
        return wait(waitset, timeout_ns)
    monkeypatch.setattr(r.executors.Executor, "_wait", staticmethod(watched))
    th = threading.Thread(target=spin, daemon=True)
    th.start()
    assert spinning.wait(30)
    node.destroy_timer(node.timers[0])              # nothing left to wake the executor...
    assert waiting.wait(30)
    r.shutdown()                                    # ...but the shutdown
    th.join(30)
    assert not th.is_alive(), "spin did not notice the shutdown"
    assert len(result) == 1
    node.destroy_node()
    r.try_shutdown()
    assert not r.ok()


def test_spin_returns_after_shutdown_and_reinit_works(ros):
    r = ros.rclpy
    for i in range(2):
        r.init(args=[])
        node = r.node.Node(f"n{i}")
        pub = node.create_publisher(ros.std_msgs.msg.String, "chatter", 10)
        pub.publish(ros.std_msgs.msg.String(data="x"))
        with pytest.raises(TypeError):
            pub.publish("not a message")
        node.destroy_node()
        r.try_shutdown()


def test_graph_sees_nodes_and_topics(ros):
    r = ros.rclpy
    r.init(args=["p", "--ros-args", "-r", "chatter:=talk"])
    a, b = r.node.Node("alpha"), r.node.Node("beta", namespace="/grp")
    a.create_publisher(ros.std_msgs.msg.String, "chatter", 10)
    assert ("alpha", "/") in b.get_node_names_and_namespaces()
    assert ("/talk", ["std_msgs/msg/String"]) in b.get_topic_names_and_types()
    infos = b.get_publishers_info_by_topic("/talk")
    assert [(i.node_name, i.topic_type) for i in infos] == [("alpha", "std_msgs/msg/String")]
    a.destroy_node()
    b.destroy_node()


def test_transient_local_keeps_depth_samples_for_a_late_reader(ros):
    """rmw_cyclonedds sets Cyclone's durability-service history to the history QoS: a late
    transient-local reader gets the last `depth` samples, not just the last one."""
    r = ros.rclpy
    r.init(args=[], signal_handler_options=r.SignalHandlerOptions.NO)
    node = r.node.Node("latched")
    try:
        qos = r.qos.QoSProfile(depth=5, durability=r.qos.DurabilityPolicy.TRANSIENT_LOCAL)
        pub = node.create_publisher(ros.std_msgs.msg.String, "latched", qos)
        for i in range(7):
            pub.publish(ros.std_msgs.msg.String(data=str(i)))
        got = []
        node.create_subscription(ros.std_msgs.msg.String, "latched",
                                 lambda m: got.append(m.data), qos)
        end = time.monotonic() + 10
        while len(got) < 5 and time.monotonic() < end:
            r.spin_once(node, timeout_sec=0.05)
        assert got == ["2", "3", "4", "5", "6"]
    finally:
        node.destroy_node()


def test_log_lines_go_to_rosout_like_rcl(ros, capsys):
    r = ros.rclpy
    r.init(args=[], signal_handler_options=r.SignalHandlerOptions.NO)
    talker, listener = r.node.Node("talker", namespace="/ns"), r.node.Node("listener")
    try:
        def log_here():
            talker.get_logger().warning("job rejected: bad knots")
            return sys._getframe().f_lineno - 1
        line = log_here()
        talker.get_logger().debug("below the level: not published")
        got = []
        Log = ros.get_message("rcl_interfaces/msg/Log")
        qos = r.qos.QoSProfile(depth=1000, durability=r.qos.DurabilityPolicy.TRANSIENT_LOCAL)
        listener.create_subscription(Log, "/rosout", got.append, qos)   # late: history
        end = time.monotonic() + 10
        while not got and time.monotonic() < end:
            r.spin_once(listener, timeout_sec=0.05)
        assert [(m.name, m.msg, m.level, m.function, m.line) for m in got] == \
            [("ns.talker", "job rejected: bad knots", Log.WARN, "log_here", line)]
        assert got[0].file == __file__ and got[0].stamp.sec > 1_600_000_000
        assert "[WARN]" in capsys.readouterr().err
        qos_offered = talker.get_publishers_info_by_topic("/rosout")[0].qos_profile
        assert (qos_offered.depth, qos_offered.durability) == (
            1000, r.qos.DurabilityPolicy.TRANSIENT_LOCAL)
    finally:
        talker.destroy_node()
        listener.destroy_node()
    talker.get_logger().info("after destroy_node: stderr only, no error")


def test_two_contexts_on_one_domain_outlive_each_other(ros):
    """The first context's end must not take the second's participant with it (the Domain of
    a config is shared by the process: it goes with the last context on it)."""
    r = ros.rclpy
    String = ros.std_msgs.msg.String
    first, second = r.context.Context(), r.context.Context()
    r.init(args=[], context=first, domain_id=test_domain_id())
    r.init(args=[], context=second, domain_id=test_domain_id())
    a = r.node.Node("a", context=first)
    b = r.node.Node("b", context=second)
    got = []
    b.create_subscription(String, "chatter", got.append, 10)
    pub = b.create_publisher(String, "chatter", 10)
    a.destroy_node()
    r.try_shutdown(context=first)
    ex = r.executors.SingleThreadedExecutor(context=second)
    ex.add_node(b)
    try:
        pub.publish(String(data="after the first context"))   # raised DDSException before
        end = time.monotonic() + 10
        while not got and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        assert [m.data for m in got] == ["after the first context"]
    finally:
        ex.shutdown()
        b.destroy_node()
        r.try_shutdown(context=second)
