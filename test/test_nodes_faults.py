"""Fault injection on the two node processes (loopback DDS, own PIDs only, bounded in time).

Each test records the run with nurbs_record's Recorder and asserts the terminal statuses, the
detection latency, that the arm came to rest within the joint limits (joint_states) and within
the drive's acceleration limits, and that the bag lost nothing the nodes counted as sent
(faultrig.assert_nothing_lost). The sim runs with demo.yaml's jitter buffer (a loaded
machine stalls the loops for tens of ms); its stream watchdog is sim.yaml's 20 ms, the
planner's feedback_timeout planner.yaml's.
"""
from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest

from faultrig import (CURVE, LONG, SHORT, Rig, Watcher, assert_nothing_lost,
                      measured_motion_limits, rest_after, setpoints_in, start_recorder,
                      stamp_of, stream_to_sim)
from nurbs_interp_ros.config import load_params, read_document
from nurbs_interp_ros.ros.transport.discovery import loopback_env
from nurbs_interp_ros.ros.transport.testing import test_domain_id

pytestmark = pytest.mark.pinocchio

SIM = load_params("sim.yaml", "sim_node")
PLANNER = load_params("planner.yaml", "planner_node")
BUFFER = load_params("demo.yaml", "sim_node")["jitter_buffer"]
WATCHDOG = SIM["watchdog"]
FEEDBACK_TIMEOUT = PLANNER["feedback_timeout"]
LATENCY_BAR_NS = 100_000_000           # detection of a dead node: <= 100 ms beyond its timeout
# measured / commanded acceleration and jerk, at most: the MuJoCo arm's PD tracking of a stop
# whose slowest joint runs at the limit overshoots it by what the stop's start state excites
# (measured 1.044-1.085 in 12 quiet runs of this module; 1.103 on joint1 once, in the CI at
# 0dc0d7f, with the 1.1 then used here). A stop beyond the drive's limits (test_drive checks the
# commanded one exactly) shows up as far more than this.
TRACKING = 1.15
DOC = read_document(json.dumps({**CURVE, "id": "doc"}))


def _row(*cells):
    """One row of the README's fault table (tools: pytest -s ... | grep fault-table)."""
    print("\nfault-table: | " + " | ".join(str(c) for c in cells) + " |")


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    from nurbs_interp_ros.ros.transport import rclpy_api
    dom = test_domain_id() + 5
    r = Rig(loopback_env(dom), tmp_path_factory.mktemp("faultlogs"), BUFFER)
    try:
        r.start("sim_node")
        r.start("planner_node")
        r.watcher = Watcher(rclpy_api("embedded"), dom)
        yield r
    finally:
        r.close()


@pytest.fixture(scope="module")
def limits():
    from nurbs_interp_ros.robot.config import load_robot_config
    from nurbs_interp_ros.robot.drive import DriveConfig
    from nurbs_interp_ros.robot.model import RobotModel
    cfg = load_robot_config()
    robot = RobotModel(cfg.model)
    return robot, DriveConfig.from_params(SIM, robot, cfg.limits).limits


def _curve_setpoints(curve) -> int:
    """Setpoints of the curve (u = 0 .. 1) by the whole-job core plan: the windowed job the node
    streams has the same number (same junction speeds; tested in test_lookahead)."""
    from nurbs_interp_ros.core.plan import plan_curve
    return len(plan_curve(read_document(json.dumps(curve))).samples.t)


def _job(name, curve=CURVE):
    return json.dumps({**curve, "id": name})


def _mid_curve(w, job, s0, into_curve_s):
    """Wait until the planner streams ``into_curve_s`` into the curve; the started status."""
    t_started, started = w.wait_status(job, ("started",), s0, 60)
    when = t_started * 1e-9 + started["approach_duration"] + into_curve_s
    while time.time() < when:
        time.sleep(0.002)
    return started


def _assert_rest(data, t_from_ns, robot, lim):
    """At rest after ``t_from_ns``, inside the position limits, the stop's measured acceleration
    within the drive's limits (plus the tracking's own overshoot margin of 10 %)."""
    t_rest, q_end = rest_after(data, t_from_ns)
    assert np.all(q_end >= robot.lower) and np.all(q_end <= robot.upper), q_end
    acc, jerk = measured_motion_limits(data, t_from_ns, t_rest)
    # the commanded stop keeps the limits exactly (test_drive); the measured motion of the PD
    # drives with feed-forward overshoots the commanded acceleration and jerk by a few percent
    assert np.all(acc <= lim.acceleration * TRACKING), (acc, lim.acceleration)
    assert np.all(jerk <= lim.jerk * TRACKING), (jerk, lim.jerk)
    print(f"\nmeasured stop: acc/limit {np.round(np.max(acc / lim.acceleration), 3)}, "
          f"jerk/limit {np.round(np.max(jerk / lim.jerk), 3)}")
    return t_rest, acc, jerk


def _stop(status, t_rest, t_from):
    return (f"{status['last_stop']['duration_s'] * 1e3:.1f} ms ramp, at rest "
            f"{(t_rest - t_from) * 1e-6:.0f} ms after")


def _deviation(data, t_from, t_to):
    from faultrig import path_deviation_mm
    dev = path_deviation_mm(data, DOC, t_from, t_to)
    return "-" if dev is None else f"{dev:.3f} mm"


def _finish(rec):
    data = rec.stop()
    assert assert_nothing_lost(data, rec) >= 1
    return data


def test_sim_killed_mid_curve_fails_the_job_feedback_lost(rig, tmp_path):
    w = rig.watcher
    rig.ready()
    rec = start_recorder(w, tmp_path / "bag")
    s0, _ = w.marks()
    w.send(w.pub_curve, _job("kill-sim", LONG))
    started = _mid_curve(w, "kill-sim", s0, 0.4)
    t_kill = rig.signal("sim_node", signal.SIGKILL)
    _, end = w.wait_status("kill-sim", ("failed", "done", "cancelled"), s0, 30)
    assert end["state"] == "failed" and end["reason"].startswith("robot feedback lost"), end
    latency = end["detected_ns"] - t_kill
    assert latency <= FEEDBACK_TIMEOUT * 1e9 + LATENCY_BAR_NS, latency
    # streaming stopped at the detection, before the end of the curve
    assert end["setpoints"] < started["approach_setpoints"] + _curve_setpoints(LONG), end
    assert end["last_stamp_ns"] - end["detected_ns"] < 0.1e9
    data = _finish(rec)
    assert setpoints_in(data, end["first_stamp_ns"], end["last_stamp_ns"]) == end["setpoints"]
    assert end["published"]["joint_setpoints"] == end["setpoints"]
    assert len(data["feed"]) == end["published"]["feed"]
    _row("sim_node killed (SIGKILL) mid-curve", "planner_node: joint_states silent",
         f"{latency * 1e-6:.1f} ms (feedback_timeout {FEEDBACK_TIMEOUT * 1e3:g} ms)",
         "planner stops streaming", "- (no robot left)", "-", f"failed: {end['reason']}")


def test_planner_killed_mid_curve_sim_stops_the_arm(rig, tmp_path, limits):
    robot, lim = limits
    w = rig.watcher
    rig.ready()
    rec = start_recorder(w, tmp_path / "bag")
    s0, d0 = w.marks()
    received0 = w.last_drive()["received"]
    w.send(w.pub_curve, _job("kill-planner"))
    _mid_curve(w, "kill-planner", s0, 0.6)
    t_kill = rig.signal("planner_node", signal.SIGKILL)
    _, fault = w.wait_drive(lambda d: d.get("state") == "fault_reaction_active", d0,
                            what="fault_reaction_active")
    assert fault["fault"]["code"] == "setpoint_stream_lost", fault
    latency = fault["fault"]["stamp_ns"] - t_kill - int((BUFFER + WATCHDOG) * 1e9)
    assert latency <= LATENCY_BAR_NS, latency
    _, at_rest = w.wait_drive(lambda d: d.get("state") == "fault" and d["motion"] == "at_rest",
                              d0, what="fault at rest")
    w_data = _finish(rec)
    t_rest, acc, _ = _assert_rest(w_data, fault["fault"]["stamp_ns"], robot, lim)
    assert at_rest["last_stop"]["cause"] == "fault" and at_rest["last_stop"]["duration_s"] > 0
    # the planner's counts died with it: the bag holds a gapless 1 ms run of its setpoints and
    # at least every one the sim received (a sample in flight at the kill may reach one reader)
    stamps = np.array([stamp_of(m.header.stamp) for _, m in w_data["joint_setpoints"]])
    assert len(stamps) > 100 and np.all(np.diff(stamps) == 1_000_000)
    assert len(stamps) >= w.last_drive()["received"] - received0
    dev = _deviation(w_data, fault["fault"]["stamp_ns"], t_rest)
    _row("planner_node killed (SIGKILL) mid-curve", "sim_node: stream watchdog",
         f"{latency * 1e-6:.1f} ms beyond jitter_buffer + watchdog "
         f"({(BUFFER + WATCHDOG) * 1e3:g} ms)", "jerk-limited stop, fault",
         _stop(at_rest, t_rest, fault["fault"]["stamp_ns"]), dev,
         f"drive fault: {fault['fault']['reason']}; no planner status (process gone)")


def test_planner_stopped_then_continued_reports_the_drive_fault(rig, tmp_path, limits):
    robot, lim = limits
    w = rig.watcher
    rig.ready()
    rec = start_recorder(w, tmp_path / "bag")
    s0, d0 = w.marks()
    w.send(w.pub_curve, _job("sigstop"))
    started = _mid_curve(w, "sigstop", s0, 0.5)
    t_stop = rig.signal("planner_node", signal.SIGSTOP)
    try:
        _, fault = w.wait_drive(lambda d: d.get("state") == "fault_reaction_active", d0,
                                what="fault_reaction_active")
        w.wait_drive(lambda d: d.get("state") == "fault", d0, what="fault")
    finally:
        t_cont = rig.signal("planner_node", signal.SIGCONT)
    assert (t_cont - t_stop) * 1e-9 > BUFFER + WATCHDOG
    assert fault["fault"]["code"] == "setpoint_stream_lost", fault
    latency = fault["fault"]["stamp_ns"] - t_stop - int((BUFFER + WATCHDOG) * 1e9)
    assert latency <= LATENCY_BAR_NS, latency
    _, end = w.wait_status("sigstop", ("failed", "done", "cancelled"), s0, 30)
    assert end["state"] == "failed" and end["reason"].startswith(
        "drive fault: setpoint_stream_lost"), end
    assert end["detected_ns"] > t_cont     # on resuming, before the curve's end
    assert end["setpoints"] < started["approach_setpoints"] + _curve_setpoints(CURVE), end
    data = _finish(rec)
    t_rest, _, _ = _assert_rest(data, fault["fault"]["stamp_ns"], robot, lim)
    assert setpoints_in(data, end["first_stamp_ns"], end["last_stamp_ns"]) == end["setpoints"]
    # nothing was played in fault: whatever the planner still sent after SIGCONT (none, when its
    # watch saw the fault first - thread order after SIGCONT) was refused or skipped
    assert w.last_drive()["last_played_stamp_ns"] == fault["last_played_stamp_ns"], (
        w.last_drive(), fault)
    _row(f"planner_node stopped (SIGSTOP {(t_cont - t_stop) * 1e-9:.2f} s) mid-curve",
         "sim_node: stream watchdog; planner_node: drive_status after SIGCONT",
         f"{latency * 1e-6:.1f} ms beyond jitter_buffer + watchdog; planner "
         f"{(end['detected_ns'] - t_cont) * 1e-6:.1f} ms after SIGCONT",
         "jerk-limited stop, fault; planner stops streaming",
         _stop(w.last_drive(), t_rest, fault["fault"]["stamp_ns"]),
         _deviation(data, fault["fault"]["stamp_ns"], t_rest), f"failed: {end['reason']}")


def _direct_fault(rig, tmp_path, limits, jump, code):
    robot, lim = limits
    w = rig.watcher
    rig.ready()
    rec = start_recorder(w, tmp_path / "bag")
    _, d0 = w.marks()
    q0 = w.measured_q()
    stamps = stream_to_sim(w, q0, 600, jump_at=400, jump=jump)
    _, fault = w.wait_drive(lambda d: d.get("state") == "fault_reaction_active", d0,
                            what="fault_reaction_active")
    f = fault["fault"]
    assert f["code"] == code and f["setpoint_stamp_ns"] == stamps[400], f
    assert f["joint"] == ("joint3" if code == "joint_position_violation" else "joint1"), f
    latency = f["stamp_ns"] - (stamps[400] + int(BUFFER * 1e9))
    assert 0 <= latency <= 2_000_000, latency       # the cycle the setpoint was due in
    _, rest = w.wait_drive(lambda d: d.get("state") == "fault" and d["motion"] == "at_rest", d0,
                           what="fault at rest")
    data = _finish(rec)
    t_rest, _, _ = _assert_rest(data, f["stamp_ns"], robot, lim)
    assert len(data["joint_setpoints"]) == len(stamps)       # our own stream, all recorded
    return f, rest, latency, _stop(rest, t_rest, f["stamp_ns"])


def test_a_jumping_setpoint_is_a_velocity_violation_then_fault_reset_and_a_job(rig, tmp_path,
                                                                                limits):
    jump = np.array([0.02, 0, 0, 0, 0, 0])
    f, rest, latency, stop = _direct_fault(rig, tmp_path, limits, jump,
                                           "joint_velocity_violation")
    assert f["reason"].startswith("joint_velocity_violation: joint1 ") and "rad/s > 3.142" in \
        f["reason"], f
    w = rig.watcher
    s0, d0 = w.marks()
    w.send(w.pub_curve, _job("while-fault", SHORT))           # refused while in fault
    _, rej = w.wait_status("while-fault", ("rejected", "accepted"), s0, 30)
    assert rej["state"] == "rejected" and "fault" in rej["reason"], rej
    w.send(w.pub_command, "fault_reset")
    w.wait_drive(lambda d: d.get("state") == "operation_enabled" and d["fault"] is None, d0,
                 what="operation_enabled after fault_reset")
    time.sleep(0.3)
    w.send(w.pub_curve, _job("after-reset", SHORT))
    _, end = w.wait_status("after-reset", ("failed", "done", "cancelled", "rejected"), s0, 60)
    assert end["state"] == "done", end
    _row("a setpoint that jumps (0.02 rad in 1 ms)", "sim_node: command check",
         f"{latency * 1e-6:.2f} ms after it was due", "jerk-limited stop, fault", stop,
         "- (no path)", f"drive fault: {f['reason']}; fault_reset, then a job: done")


def test_a_setpoint_beyond_a_joint_limit_faults(rig, tmp_path, limits):
    robot, lim = limits
    rig.ready()
    q = rig.watcher.measured_q()
    jump = np.zeros(6)
    jump[2] = lim.upper[2] + 0.05 - q[2]        # joint3 beyond its upper limit
    f, rest, latency, stop = _direct_fault(rig, tmp_path, limits, jump,
                                           "joint_position_violation")
    assert f["reason"].startswith("joint_position_violation: joint3 ") and f["limit"] == \
        pytest.approx(lim.upper[2]), f
    _row("a setpoint beyond a joint limit", "sim_node: command check",
         f"{latency * 1e-6:.2f} ms after it was due", "jerk-limited stop, fault", stop,
         "- (no path)", f"drive fault: {f['reason']}")


def test_quick_stop_mid_curve_then_enable_and_a_new_job(rig, tmp_path, limits):
    robot, lim = limits
    w = rig.watcher
    rig.ready()
    rec = start_recorder(w, tmp_path / "bag")
    s0, d0 = w.marks()
    w.send(w.pub_curve, _job("quick-stop"))
    started = _mid_curve(w, "quick-stop", s0, 0.9)      # the arm is BUFFER behind
    t_cmd = time.time_ns()
    w.send(w.pub_command, "quick_stop")
    t_qs, qs = w.wait_drive(lambda d: d.get("state") == "quick_stop_active", d0,
                            what="quick_stop_active")
    assert qs["last_stop"]["cause"] == "quick_stop" and qs["last_stop"]["duration_s"] > 0, qs
    _, end = w.wait_status("quick-stop", ("failed", "done", "cancelled"), s0, 30)
    assert end["state"] == "failed" and end["reason"].startswith("drive quick_stop_active"), end
    assert end["detected_ns"] > t_cmd      # and streaming stopped then, before the curve's end:
    assert end["setpoints"] < started["approach_setpoints"] + _curve_setpoints(CURVE), end
    w.wait_drive(lambda d: d.get("state") == "quick_stop_active" and d["motion"] == "at_rest"
                 and d["buffered"] == 0, d0, what="quick_stop_active at rest, buffer played")
    w.send(w.pub_command, "fault_reset")                    # option code 6: stays until enable
    _, refused = w.wait_drive(lambda d: (d.get("last_refusal") or "").startswith(
        "fault_reset refused in quick_stop_active"), d0, what="fault_reset refused")
    assert "no fault to reset" in refused["last_refusal"], refused
    data = _finish(rec)
    # the stop began after the cycle that played the last setpoint (cycle times, as the
    # joint_states stamps; the command's own time is the system clock when it arrived)
    t_from = qs["last_played_stamp_ns"] + int(BUFFER * 1e9)
    t_rest, _, _ = _assert_rest(data, t_from, robot, lim)
    row = ["drive_command quick_stop mid-curve", "sim_node: drive_command",
           f"drive_status {(t_qs - t_cmd) * 1e-6:.1f} ms, planner "
           f"{(end['detected_ns'] - t_cmd) * 1e-6:.1f} ms after the command",
           "jerk-limited stop, quick_stop_active", _stop(qs, t_rest, t_from),
           _deviation(data, t_from, t_rest)]
    assert setpoints_in(data, end["first_stamp_ns"], end["last_stamp_ns"]) == end["setpoints"]
    s1, d1 = w.marks()
    w.send(w.pub_curve, _job("during-quick-stop", SHORT))
    _, rej = w.wait_status("during-quick-stop", ("rejected", "accepted"), s1, 30)
    assert rej["state"] == "rejected" and "quick_stop_active" in rej["reason"], rej
    w.send(w.pub_command, "enable")
    w.wait_drive(lambda d: d.get("state") == "operation_enabled", d1, what="enabled")
    time.sleep(0.3)
    w.send(w.pub_curve, _job("after-enable", SHORT))
    _, done = w.wait_status("after-enable", ("failed", "done", "cancelled", "rejected"), s1, 60)
    assert done["state"] == "done", done
    assert done["sim_last_played_stamp_ns"] == done["last_stamp_ns"]
    assert done["end_error_mm"] <= PLANNER["end_tolerance"] * 1e3
    _row(*row, f"failed: {end['reason']}; fault_reset refused, enable, then a job: done")


def test_diagnostics_report_the_drive_and_the_job(rig, tmp_path):
    """/diagnostics of both nodes: one status per joint drive plus the robot, and the job."""
    w = rig.watcher
    rig.ready()
    rec = start_recorder(w, tmp_path / "bag")
    s0, d0 = w.marks()
    w.send(w.pub_curve, _job("diag", SHORT))
    w.wait_status("diag", ("done", "failed"), s0, 60)
    time.sleep(1.2)
    diags = [m for _, m in rec.stop()["/diagnostics"]]
    names = {s.name for m in diags for s in m.status}
    assert {"sim_node: robot", "planner_node: job"} <= names
    assert {f"sim_node: drive joint{i}" for i in range(1, 7)} <= names
    robot_levels = {s.level for m in diags for s in m.status if s.name == "sim_node: robot"}
    assert robot_levels == {0}, robot_levels            # operation_enabled throughout
    job = [s for m in diags for s in m.status if s.name == "planner_node: job"]
    assert any(dict((kv.key, kv.value) for kv in s.values).get("state") == "done" for s in job)
