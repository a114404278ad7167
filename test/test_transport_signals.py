"""Signals on the embedded transport behave as rclpy's (Jazzy signal_handler.cpp): rclpy.init
installs SIGINT and SIGTERM handlers whatever the inherited disposition; a signal shuts the
contexts down (spin raises ExternalShutdownException; Python's own SIGINT handler, when it was
installed, still raises KeyboardInterrupt); a publish after that raises RCLError "publisher's
context is invalid"; signal_handler_options=NO leaves the signals alone."""
import signal
import subprocess
import sys
import textwrap

import pytest

from nurbs_interp_ros.ros.transport import rclpy_api
from nurbs_interp_ros.ros.transport.discovery import loopback_env
from nurbs_interp_ros.ros.transport.testing import test_domain_id

CHILD = textwrap.dedent("""
    import signal, sys, threading, time
    from nurbs_interp_ros.ros.transport import rclpy_api
    ros = rclpy_api(); rclpy = ros.rclpy
    options = sys.argv[1]
    names = {signal.SIG_IGN: "ignored", signal.SIG_DFL: "default"}
    print("INHERITED_SIGINT", names.get(signal.getsignal(signal.SIGINT), "python"), flush=True)
    if options == "default":
        rclpy.init(args=[])
    else:
        rclpy.init(args=[], signal_handler_options=ros.SignalHandlerOptions.NO)
    node = rclpy.node.Node("signal_child")
    pub = node.create_publisher(ros.std_msgs.msg.String, "chatter", 10)
    stream_error = []

    def stream():                     # a 1 kHz publishing thread, like sim_node's loop
        msg = ros.std_msgs.msg.String(data="x")
        while True:
            try:
                pub.publish(msg)
            except ros.RCLError as exc:
                stream_error.append(f"{type(exc).__name__}: {exc}")
                return
            time.sleep(0.001)

    th = threading.Thread(target=stream, daemon=True)
    th.start()
    outcome = "returned"
    try:
        print("READY", flush=True)    # inside the try: the parent signals as soon as it reads it
        if options == "default":
            rclpy.spin(node)
        else:                         # no handler: wait for Python's (KeyboardInterrupt) or "go"
            go = threading.Event()
            threading.Thread(target=lambda: sys.stdin.readline() == "go\\n" and go.set(),
                             daemon=True).start()
            while not go.wait(0.05):
                pass
    except ros.ExternalShutdownException:
        outcome = "ExternalShutdownException"
    except KeyboardInterrupt:
        outcome = "KeyboardInterrupt"
    print("OUTCOME", outcome, rclpy.ok(), flush=True)
    try:
        pub.publish(ros.std_msgs.msg.String(data="after"))
        print("PUBLISH ok", flush=True)
    except ros.RCLError as exc:
        print("PUBLISH", f"{type(exc).__name__}: {exc}", flush=True)
    rclpy.try_shutdown()              # stops the streaming thread if the signal did not
    th.join()
    print("STREAM", stream_error[0], flush=True)
    node.destroy_node()
""")


def _ignore_sigint():                 # what a shell does for a background job (`node &`)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_child(options, inherited, signum, go=False, timeout=60):
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, options], env=loopback_env(test_domain_id()),
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_ignore_sigint if inherited == "ignored" else None)
    try:
        lines = {}
        for _ in range(2):                                  # INHERITED_SIGINT, READY
            key, _, value = proc.stdout.readline().strip().partition(" ")
            lines[key] = value
        assert "READY" in lines, proc.communicate(timeout=timeout)
        proc.send_signal(signum)
        out, err = proc.communicate("go\n" if go else "", timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    for line in out.splitlines():
        key, _, value = line.partition(" ")
        lines[key] = value
    return proc.returncode, lines, err


@pytest.mark.parametrize("inherited, signum, outcome", [
    ("ignored", signal.SIGINT, "ExternalShutdownException"),    # background job: rclpy's too
    ("ignored", signal.SIGTERM, "ExternalShutdownException"),
    ("default", signal.SIGTERM, "ExternalShutdownException"),
    ("default", signal.SIGINT, "KeyboardInterrupt"),            # Python's handler is chained
])
def test_a_signal_shuts_the_context_down_whatever_the_inherited_disposition(inherited, signum,
                                                                           outcome):
    code, lines, err = _run_child("default", inherited, signum)
    assert code == 0, err
    # SIG_DFL at exec: Python installs its own SIGINT handler (KeyboardInterrupt)
    assert lines["INHERITED_SIGINT"] == {"ignored": "ignored", "default": "python"}[inherited]
    # rclpy.spin may also return (the signal between two spin_once); it cannot go on spinning
    assert lines["OUTCOME"] in (f"{outcome} False", "returned False"), lines
    if signum == signal.SIGINT and inherited == "default":
        assert lines["OUTCOME"] == "KeyboardInterrupt False"
    # the same error rclpy raises, in the main thread and in the streaming thread
    assert lines["PUBLISH"] == "RCLError: Failed to publish: publisher's context is invalid"
    assert lines["STREAM"] == lines["PUBLISH"]
    assert "Traceback" not in err


def test_signal_handler_options_no_leaves_sigint_to_python():
    code, lines, err = _run_child("no", "default", signal.SIGINT)
    assert code == 0, err
    assert lines["OUTCOME"] == "KeyboardInterrupt True"    # Python's handler; context still ok
    assert lines["PUBLISH"] == "ok"
    # the streaming thread ran until try_shutdown, then failed like rclpy's would
    assert lines["STREAM"] == "RCLError: Failed to publish: publisher's context is invalid"


def test_signal_handler_options_no_leaves_an_ignored_sigint_ignored():
    code, lines, err = _run_child("no", "ignored", signal.SIGINT, go=True)   # nothing else ends it
    assert code == 0, err
    assert lines["OUTCOME"] == "returned True" and lines["PUBLISH"] == "ok"


def test_signal_handler_options_no_leaves_sigterm_fatal():
    code, lines, err = _run_child("no", "default", signal.SIGTERM)
    assert code == -signal.SIGTERM, (code, lines, err)
    assert "OUTCOME" not in lines


# ------------------------------------------------------------------ in-process, no signal sent
@pytest.fixture
def rclpy(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(test_domain_id()))
    r = rclpy_api("embedded").rclpy
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    yield r
    r.try_shutdown()
    r.signals.uninstall_signal_handlers()
    assert {s: signal.getsignal(s) for s in before} == before


def test_init_installs_both_handlers_and_shutdown_restores_the_previous(rclpy):
    previous = signal.getsignal(signal.SIGTERM)
    rclpy.init(args=[])
    assert rclpy.signals.get_current_signal_handlers_options() == \
        rclpy.signals.SignalHandlerOptions.ALL
    assert signal.getsignal(signal.SIGTERM) is not previous
    rclpy.shutdown()
    assert rclpy.signals.get_current_signal_handlers_options() == \
        rclpy.signals.SignalHandlerOptions.NO
    assert signal.getsignal(signal.SIGTERM) is previous


def test_try_shutdown_keeps_the_handlers_like_rclpy(rclpy):
    rclpy.init(args=[], signal_handler_options=rclpy.SignalHandlerOptions.SIGTERM)
    assert rclpy.signals.get_current_signal_handlers_options() == \
        rclpy.SignalHandlerOptions.SIGTERM
    rclpy.try_shutdown()
    assert rclpy.signals.get_current_signal_handlers_options() == \
        rclpy.SignalHandlerOptions.SIGTERM
    rclpy.signals.uninstall_signal_handlers()
    assert rclpy.signals.get_current_signal_handlers_options() == rclpy.SignalHandlerOptions.NO


def test_init_with_no_handlers_changes_no_disposition(rclpy):
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=[], signal_handler_options=rclpy.SignalHandlerOptions.NO)
    assert {s: signal.getsignal(s) for s in before} == before
    rclpy.shutdown()


def test_publish_after_shutdown_and_shutdown_twice_raise_rclerror(rclpy):
    api = rclpy_api("embedded")
    rclpy.init(args=[], signal_handler_options=rclpy.SignalHandlerOptions.NO)
    node = rclpy.node.Node("after_shutdown")
    pub = node.create_publisher(api.std_msgs.msg.String, "chatter", 10)
    pub.publish(api.std_msgs.msg.String(data="before"))
    rclpy.shutdown()
    assert issubclass(api.RCLError, RuntimeError)
    with pytest.raises(api.RCLError, match="publisher's context is invalid"):
        pub.publish(api.std_msgs.msg.String(data="after"))
    with pytest.raises(api.RCLError, match="rcl_shutdown already called"):
        rclpy.shutdown()
    node.destroy_node()


ORDERLY = textwrap.dedent("""
    import signal, sys, threading, time
    from nurbs_interp_ros.ros.transport import rclpy_api
    ros = rclpy_api(); rclpy = ros.rclpy
    # the node takes over SIGINT/SIGTERM (same calls under rclpy): its handler only asks to stop,
    # taking no lock (an Event's set deadlocked when the second SIGINT came inside the first)
    rclpy.init(args=[], signal_handler_options=ros.SignalHandlerOptions.NO)
    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.append(1))
    node = rclpy.node.Node("orderly")
    pub = node.create_publisher(ros.std_msgs.msg.String, "status", 10)
    streaming, sent = threading.Event(), []

    def stream():                     # the node's own thread: ends before the context does
        while not stop:
            pub.publish(ros.std_msgs.msg.String(data="setpoint"))
            sent.append(1)
            streaming.set()
            time.sleep(0.001)

    th = threading.Thread(target=stream)
    th.start()
    streaming.wait()
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    print("READY", flush=True)
    while not stop:                   # a timeout: Python runs its handlers between the waits
        executor.spin_once(timeout_sec=0.1)
    th.join()
    pub.publish(ros.std_msgs.msg.String(data="final status"))   # the context is still valid
    print("FINAL", rclpy.ok(), len(sent) > 0, flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
""")


@pytest.mark.parametrize("inherited", ["ignored", "default"])
@pytest.mark.parametrize("signals", [[signal.SIGINT], [signal.SIGTERM],
                                     [signal.SIGINT, signal.SIGINT]])   # launch may repeat
def test_a_node_that_takes_over_the_signals_shuts_down_in_order(inherited, signals):
    proc = subprocess.Popen(
        [sys.executable, "-c", ORDERLY], env=loopback_env(test_domain_id()),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_ignore_sigint if inherited == "ignored" else None)
    try:
        assert proc.stdout.readline().strip() == "READY", proc.communicate(timeout=60)
        for signum in signals:
            proc.send_signal(signum)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert out.strip() == "FINAL True True" and "Traceback" not in err
