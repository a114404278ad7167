"""planner_node's robot watch and end confirmation (ros.watch) against a scripted feedback."""
from __future__ import annotations

import time

import numpy as np

from nurbs_interp_ros.ros.watch import RobotWatch, confirm_end, drive_refusal


class FakeFeedback:
    def __init__(self, drive=None, tip=None):
        self.drive = drive if drive is not None else {"state": "operation_enabled", "fault": None}
        self.state_rx_ns = time.monotonic_ns()
        self.tip = tip

    def last_tool_point(self):
        return self.tip


def test_fault_and_states_are_failures_with_their_reason():
    fb = FakeFeedback()
    w = RobotWatch(fb, 0.25)
    assert w.check() is None
    fb.drive = {"state": "fault_reaction_active",
                "fault": {"reason": "setpoint_stream_lost: next setpoint overdue"}}
    assert w.check() == "drive fault: setpoint_stream_lost: next setpoint overdue"
    fb.drive = {"state": "quick_stop_active", "fault": None}
    assert w.check() == "drive quick_stop_active: not operation_enabled"
    assert drive_refusal(fb.drive) == "drive is in quick_stop_active, not operation_enabled"
    assert drive_refusal({}) is None                        # no sim heard yet: not refused
    assert "fault" in drive_refusal({"state": "fault", "fault": {"reason": "x"}})


def test_silent_joint_states_are_lost_after_the_timeout_only():
    fb = FakeFeedback()
    w = RobotWatch(fb, 0.05)
    w.start()
    t0 = time.monotonic_ns()
    why = None
    while why is None and time.monotonic_ns() - t0 < 1e9:
        why = w.check()
        time.sleep(0.001)
    waited = (time.monotonic_ns() - t0) * 1e-9
    assert why is not None and why.startswith("robot feedback lost: no joint_states for"), why
    assert waited >= 0.05


def test_a_pause_of_the_checker_itself_is_not_feedback_loss():
    fb = FakeFeedback()
    w = RobotWatch(fb, 0.05)
    w.start()
    time.sleep(0.12)              # this process did not run (as under SIGSTOP)
    assert w.check() is None      # the receive thread gets its chance first
    fb.state_rx_ns = time.monotonic_ns()          # ... and delivered fresh joint_states
    assert w.check() is None


def test_done_only_when_the_last_setpoint_was_played_and_the_tip_is_at_c1():
    c1 = np.array([0.5, 0.05, 0.45])
    fb = FakeFeedback(tip=c1 + [0.00005, 0, 0])
    fb.drive["last_played_stamp_ns"] = 1000
    now = time.time_ns()
    ok = confirm_end(fb, RobotWatch(fb, 1.0), 1000, now, 100_000_000, c1, 1e-4)
    assert ok.failure is None and abs(ok.end_error_m - 5e-5) < 1e-12
    short = confirm_end(fb, RobotWatch(fb, 1.0), 2000, now, 50_000_000, c1, 1e-4)
    assert short.failure.startswith("not confirmed: the sim's last played setpoint is stamped 1000")
    fb.tip = c1 + [0.001, 0, 0]
    far = confirm_end(fb, RobotWatch(fb, 1.0), 1000, now, 50_000_000, c1, 1e-4)
    assert far.failure.startswith("not confirmed: the measured pen tip ends 1.000 mm from C(1)")
    fb.drive = {"state": "fault", "fault": {"reason": "r"}, "last_played_stamp_ns": 1000}
    assert confirm_end(fb, RobotWatch(fb, 1.0), 1000, now, 50_000_000, c1, 1e-4).failure == \
        "drive fault: r"


def _confirm_beside_a_sim(fb, lag_ns: int, play_at_ns: int, settle_until_ns: int, timeout_ns: int,
                          c1=None, stop_clock_at_ns: int | None = None):
    """confirm_end (last stamp 1000) beside a sim thread whose clock runs ``lag_ns`` behind the
    system clock (published_through_ns, as in drive_status), which plays stamp 1000 when its own
    clock reaches ``play_at_ns`` and whose clock stands still from ``stop_clock_at_ns`` (sim time)
    on. Returns (the confirmation, seconds waited)."""
    import threading
    done = threading.Event()

    def run():
        while not done.is_set():
            sim = time.time_ns() - lag_ns
            if stop_clock_at_ns is not None:
                sim = min(sim, stop_clock_at_ns)
            d = dict(fb.drive, published_through_ns=sim)
            if sim >= play_at_ns:
                d["last_played_stamp_ns"] = 1000
            fb.drive = d
            time.sleep(0.002)
    th = threading.Thread(target=run, daemon=True)
    th.start()
    try:
        t0 = time.monotonic_ns()
        conf = confirm_end(fb, RobotWatch(fb, 5.0), 1000, settle_until_ns, timeout_ns, c1, 1e-4)
        return conf, (time.monotonic_ns() - t0) * 1e-9
    finally:
        done.set()
        th.join()


def test_a_sim_that_runs_late_is_waited_for_on_its_own_clock():
    c1 = np.array([0.5, 0.05, 0.45])
    fb = FakeFeedback(tip=c1)
    fb.drive["last_played_stamp_ns"] = 900
    now = time.time_ns()
    # the sim's clock is 300 ms behind; it plays the last setpoint at settle + 100 ms (its time),
    # i.e. 400 ms after settle on the system clock: beyond a wall deadline of 150 ms
    conf, waited = _confirm_beside_a_sim(fb, 300_000_000, now + 100_000_000, now, 150_000_000, c1)
    assert conf.failure is None and conf.last_played_stamp_ns == 1000
    assert waited >= 0.35


def test_a_late_sim_that_passes_the_deadline_on_its_clock_is_not_confirmed():
    fb = FakeFeedback(tip=np.zeros(3))
    fb.drive["last_played_stamp_ns"] = 900
    now = time.time_ns()
    conf, waited = _confirm_beside_a_sim(fb, 200_000_000, now + 10_000_000_000, now, 100_000_000)
    assert conf.failure.startswith("not confirmed: the sim's last played setpoint is stamped 900")
    assert "stood still" not in conf.failure
    assert waited >= 0.28                     # 100 ms timeout + 200 ms lag on the sim's clock


def test_a_sim_clock_that_stands_still_ends_the_wait():
    fb = FakeFeedback(tip=np.zeros(3))
    fb.drive["last_played_stamp_ns"] = 900
    now = time.time_ns()
    conf, _ = _confirm_beside_a_sim(fb, 0, now + 10_000_000_000, now, 100_000_000,
                                    stop_clock_at_ns=now - 50_000_000)
    assert conf.failure.startswith("not confirmed: the sim's last played setpoint is stamped 900")
    assert "the sim's clock stood still for 0.1 s" in conf.failure


def test_a_sim_that_shut_down_after_playing_the_last_setpoint_is_confirmed():
    # its clock stops (no more drive_status) before settle_until: the wall clock settles it
    fb = FakeFeedback(tip=np.zeros(3))
    now = time.time_ns()
    conf, _ = _confirm_beside_a_sim(fb, 0, now - 100_000_000, now + 100_000_000, 100_000_000,
                                    stop_clock_at_ns=now - 50_000_000)
    assert conf.failure is None and conf.last_played_stamp_ns == 1000
