"""sim_node keeps real time on a loaded machine: a loop later than max_lag simulates every
cycle up to now (drive and physics) and publishes the feedback of the last one only."""
import threading
import time

import pytest
from hypothesis import given
from hypothesis import strategies as st

from nurbs_interp_ros.ros.realtime import PERIOD_NS, last_cycle_due
from nurbs_interp_ros.ros.transport.testing import test_domain_id


@given(st.integers(0, 10**6), st.integers(0, 10**9), st.integers(0, 10**8),
       st.integers(-1, 50_000_000))
def test_last_cycle_due_is_the_newest_cycle_begun_once_the_loop_is_too_late(n, t0, late, max_lag):
    woke = t0 + n * PERIOD_NS + late
    last = last_cycle_due(n, woke, t0, max_lag)
    if max_lag <= 0 or late <= max_lag:
        assert last == n
    else:
        assert last >= n
        assert t0 + last * PERIOD_NS <= woke < t0 + (last + 1) * PERIOD_NS


def _spin(executor, done):
    while not done.is_set():
        executor.spin_once(timeout_sec=0.05)


@pytest.fixture
def sim_node(monkeypatch):
    """Make a SimNode(max_lag) in this process whose joint_states publish costs 1.5 ms (the
    loop cannot keep 1 kHz with feedback on every cycle); its executor spins in a thread."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.delenv("CYCLONEDDS_URI", raising=False)
    monkeypatch.setenv("NURBS_ROS_TRANSPORT", "embedded")
    from nurbs_interp_ros.ros import sim_node as sn
    r = sn.ros.rclpy
    made = []

    def make(max_lag):
        ctx = r.context.Context()
        r.init(args=[], domain_id=test_domain_id() + 6, context=ctx)
        node = sn.SimNode(f"sim_lag_{len(made)}", context=ctx, parameter_overrides=[
            r.parameter.Parameter("max_lag", value=float(max_lag))])
        stamps, publish = [], node.pub_js.publish

        def slow(msg):
            end = time.perf_counter() + 0.0015
            while time.perf_counter() < end:
                pass
            stamps.append(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            publish(msg)

        node.pub_js.publish = slow
        ex = r.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        done = threading.Event()
        spinner = threading.Thread(target=_spin, args=(ex, done), daemon=True)
        spinner.start()
        made.append((node, ex, ctx, done, spinner))
        return node, stamps

    yield make
    for node, ex, ctx, done, spinner in made:      # as ros.shutdown.run_node ends a node
        node.shutdown(time.sleep)
        done.set()
        spinner.join(10)
        ex.shutdown()
        node.destroy_node()
        r.try_shutdown(context=ctx)


def _run(make, max_lag, seconds=2.0):
    """Run a sim for ``seconds``; returns (how far its clock is behind the system clock at the
    stop [ns], its status, the joint_states stamps it published)."""
    node, stamps = make(max_lag)
    time.sleep(seconds)
    behind = time.time_ns() - node._pub_mark[2]
    loop = node._thread
    node.shutdown(time.sleep)
    loop.join(30)                      # (shutdown waits 1 s for it; a loaded machine may take longer)
    assert not loop.is_alive()
    d = node.status_dict()
    # every cycle ran the drive and the physics; each one's feedback went out or was counted
    # (the node's own count: its loop starts in __init__, a cycle or two before the wrapper)
    assert d["cycles"] == node._pub_mark[0] + d["feedback_skipped"], d
    assert 0 <= node._pub_mark[0] - len(stamps) < 50 and node._pub_mark[2] == stamps[-1]
    # whole cycles apart (the stamps follow the system clock's slew: a few ns per cycle)
    cycles = [round((b - a) / PERIOD_NS) for a, b in zip(stamps, stamps[1:])]
    assert min(cycles) >= 1
    assert max(abs(b - a - k * PERIOD_NS) for a, b, k in zip(stamps, stamps[1:], cycles)) < 20_000
    return behind, d, stamps


@pytest.mark.pinocchio
def test_a_loop_too_slow_for_its_feedback_keeps_real_time_by_skipping_feedback(sim_node):
    behind, d, stamps = _run(sim_node, 0.0)
    # the premise: feedback on every cycle cannot keep 1 kHz (seconds behind after a while)
    assert d["feedback_skipped"] == 0 and behind > 0.3e9, (behind, d["cycles"])
    keeping, d_keep, stamps_keep = _run(sim_node, 0.005)
    print(f"\nsim clock behind after 2 s: max_lag 0: {behind * 1e-6:.0f} ms ({d['cycles']} "
          f"cycles), max_lag 5 ms: {keeping * 1e-6:.1f} ms ({d_keep['cycles']} cycles, "
          f"{d_keep['feedback_skipped']} without feedback)")
    # keeping real time: behind by the lag bound and a batch, not by a growing backlog
    assert d_keep["feedback_skipped"] > 0 and keeping < 0.1e9, (keeping, d_keep["cycles"])
    assert d_keep["cycles"] > d["cycles"]
