"""Timing helpers of the 1 kHz threads: the period (the drive's, from robot.drive.cycle),
absolute-deadline waits, scheduling, stamps, percentiles. Used by planner_node, sim_node, the
tools and the bench (no ROS node in here)."""
from __future__ import annotations

import os
import time

import numpy as np

from ..robot.drive.cycle import PERIOD, PERIOD_NS  # noqa: F401 - re-exported for the nodes


def sleep_until(deadline_ns: int, spin_ns: int) -> None:
    """Sleep to ``spin_ns`` before the deadline, then busy-wait (perf_counter_ns)."""
    now = time.perf_counter_ns()
    if deadline_ns - now > spin_ns:
        time.sleep((deadline_ns - now - spin_ns) * 1e-9)
    while time.perf_counter_ns() < deadline_ns:
        pass


def last_cycle_due(n: int, woke_ns: int, t0_ns: int, max_lag_ns: int) -> int:
    """The last cycle a loop that woke at ``woke_ns`` for cycle ``n`` (deadline ``t0_ns + n *
    PERIOD_NS``) runs now: ``n`` itself, or, when it woke more than ``max_lag_ns`` after that
    deadline, the newest cycle whose deadline has come (its clock back on real time); ``max_lag_ns
    <= 0``: always ``n`` (a late loop runs its cycles one by one, behind real time)."""
    if max_lag_ns <= 0 or woke_ns - (t0_ns + n * PERIOD_NS) <= max_lag_ns:
        return n
    return max(n, (woke_ns - t0_ns) // PERIOD_NS)


def set_realtime(priority: int, threads: str = "process", exclude=()) -> str:
    """SCHED_FIFO ``priority`` for every thread of this process (``"process"``) but the native
    thread ids in ``exclude``, or the calling thread (``"thread"``); 0 = leave the scheduler
    alone. Returns what happened (for the log)."""
    if priority <= 0:
        return "normal scheduling"
    tids = [0] if threads == "thread" else [int(t) for t in os.listdir("/proc/self/task")
                                            if int(t) not in set(exclude)]
    try:
        for tid in tids:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(int(priority)))
    except (OSError, AttributeError) as exc:
        return f"SCHED_FIFO {priority} not permitted ({exc}); normal scheduling"
    return f"SCHED_FIFO priority {priority}"


def set_normal_scheduling() -> None:
    """Back to SCHED_OTHER for the calling thread (e.g. a CPU-heavy worker)."""
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):
        pass


def stamp_msg(ros, ns: int):
    """builtin_interfaces/Time for ``ns`` nanoseconds (``ros``: the rclpy-shaped API)."""
    t = ros.builtin_interfaces.msg.Time()
    t.sec, t.nanosec = int(ns // 1_000_000_000), int(ns % 1_000_000_000)
    return t


def stamp_ns(stamp) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def percentiles(x) -> dict:
    """``{"p50", "p99", "max"}`` of ``x`` (None each when empty)."""
    x = np.asarray(x, float)
    if x.size == 0:
        return {"p50": None, "p99": None, "max": None}
    return {"p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)),
            "max": float(x.max())}
