"""ros.shutdown.run_node, the nodes' main loop, with a small node in a child process: it takes
SIGINT/SIGTERM over (also when SIGINT starts ignored), keeps spinning while the node stops its
1 kHz publishing thread, lets the node publish a final message into a valid context, logs a
repeated signal instead of cutting the stop, and returns the documented exit codes."""
import signal
import subprocess
import sys
import textwrap

import pytest

from nurbs_interp_ros.ros.transport.discovery import loopback_env
from nurbs_interp_ros.ros.transport.testing import test_domain_id

CHILD = textwrap.dedent("""
    import sys, threading, time
    from nurbs_interp_ros.ros.transport import rclpy_api
    from nurbs_interp_ros.ros.shutdown import run_node
    ros = rclpy_api(); rclpy = ros.rclpy
    mode = sys.argv[1]

    class Small(rclpy.node.Node):
        def __init__(self):
            super().__init__("small")
            self.pub = self.create_publisher(ros.std_msgs.msg.String, "chatter", 10)
            self.stop, self.sent, self.ticks = threading.Event(), 0, 0
            self.create_timer(0.01, self.tick)
            self.th = threading.Thread(target=self.loop, daemon=True)
            self.th.start()
            print("READY", flush=True)

        def tick(self):
            self.ticks += 1

        def loop(self):                  # like the sim's 1 kHz loop
            while not self.stop.is_set():
                self.pub.publish(ros.std_msgs.msg.String(data="x"))
                self.sent += 1
                if mode == "die" and self.sent == 50:
                    rclpy.try_shutdown()   # as the sim does when its loop dies
                    return
                time.sleep(0.001)

        def shutdown(self, spin):
            print("STOPPING", flush=True)
            ticks, end = self.ticks, time.monotonic() + 0.5
            while time.monotonic() < end:
                spin(end - time.monotonic())    # callbacks go on while the node stops
            self.stop.set()
            self.th.join()
            self.pub.publish(ros.std_msgs.msg.String(data="final"))   # the context is valid
            print("FINAL", rclpy.ok(), self.ticks > ticks, self.sent > 0, flush=True)
            return mode != "late"

    sys.exit(run_node(ros, Small, ["small"]))
""")


def _ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run(mode, signals, ignored):
    proc = subprocess.Popen([sys.executable, "-c", CHILD, mode],
                            env=loopback_env(test_domain_id()), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=_ignore_sigint if ignored else None)
    try:
        assert proc.stdout.readline().strip() == "READY", proc.communicate(timeout=60)
        if signals:
            proc.send_signal(signals[0])
            assert proc.stdout.readline().strip() == "STOPPING", proc.communicate(timeout=60)
            for signum in signals[1:]:          # during the stop
                proc.send_signal(signum)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, out, err


@pytest.mark.parametrize("signals, ignored", [
    ([signal.SIGINT], True), ([signal.SIGINT], False), ([signal.SIGTERM], False),
    ([signal.SIGINT, signal.SIGINT], False), ([signal.SIGINT, signal.SIGTERM], True)])
def test_a_signal_stops_the_node_in_order_and_exits_0(signals, ignored):
    code, out, err = _run("ok", signals, ignored)
    assert code == 0, err
    assert out.strip() == "FINAL True True True" and "Traceback" not in err, (out, err)
    first = signal.Signals(signals[0]).name
    assert f"[small]: {first}: shutting down" in err, err
    for signum in signals[1:]:
        assert f"{signal.Signals(signum).name} again while shutting down: the stop goes on" in err


def test_a_stop_that_reports_failure_exits_1():
    code, out, err = _run("late", [signal.SIGINT], False)
    assert code == 1 and "FINAL True" in out and "Traceback" not in err, (code, out, err)


def test_a_context_shut_down_under_the_node_exits_1_without_a_traceback():
    code, out, err = _run("die", [], False)
    assert code == 1, (code, out, err)
    assert "the context was shut down under the node" in err and "Traceback" not in err, err


def _reentered_at_every_opcode(handler, *args) -> list[int]:
    """Run ``handler(*args)`` once per opcode position k, a second call of it entered at the
    k-th opcode of the first (as Python runs a signal handler again when a second signal comes
    while the first one's handler runs); returns the positions where the pair did not finish
    within 2 s (a deadlock on a lock the first call holds)."""
    import threading
    hung, k = [], 0
    while True:
        state = {"n": 0, "entered": False}

        def tracer(frame, event, arg):
            frame.f_trace_opcodes = True
            if event == "opcode" and not state["entered"]:
                state["n"] += 1
                if state["n"] > k:
                    state["entered"] = True
                    handler(*args)
            return tracer

        def run():
            sys.settrace(tracer)
            try:
                handler(*args)
            finally:
                sys.settrace(None)

        t = threading.Thread(target=run, daemon=True)
        t.start()
        t.join(2.0)
        if t.is_alive():
            hung.append(k)
        elif not state["entered"]:
            return hung                       # k passed the first call's last opcode
        k += 1
        if len(hung) > 3:
            return hung


def test_a_second_signal_inside_the_first_handler_cannot_deadlock():
    """launch and shells send SIGINT twice: the handlers must take no lock (a threading.Event's
    set did: the second handler waited for the lock the first one held, for ever)."""
    from nurbs_interp_ros.ros.shutdown import StopFlag, StopRequest
    req = StopRequest()
    assert _reentered_at_every_opcode(req._handler, signal.SIGINT, None) == []
    assert req.event.is_set() and req.received[:2] == [signal.SIGINT, signal.SIGINT]
    flag = StopFlag()
    assert _reentered_at_every_opcode(lambda: flag.set()) == [] and flag.is_set()
    # the check itself finds the deadlock of an Event's set (the handler used before)
    import threading
    assert _reentered_at_every_opcode(threading.Event().set) != []
