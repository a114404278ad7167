"""The drive (robot.drive) without DDS: CiA 402 states, command checks, watchdog, stop ramps.

Oracles: the CiA 402 transition list written out below; numpy backward differences of the
command sequences; closed-form time-optimal stop times; analytic derivative bounds of the
generated trajectories. Time is simulated (ns integers passed in).
"""
import json
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

from nurbs_interp_ros.robot.drive import (COMMANDS, DRIVE_PARAMS, STATES, STREAM_LOST, Drive,
                                          DriveConfig, DriveLimits, MotionState, apply_command,
                                          continuation, plan_stop)

T_NS = 1_000_000
T = 1e-3
NAMES = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
         "wrist_2_joint", "wrist_3_joint")
LIM = DriveLimits(NAMES, [-6.0, -6.0, -3.1, -6.0, -6.0, -6.0], [6.0, 6.0, 3.1, 6.0, 6.0, 6.0],
                  [3.15, 3.15, 3.14, 3.2, 3.2, 3.2], [15.0, 15.0, 15.0, 25.0, 25.0, 25.0],
                  [5000.0, 5000.0, 5000.0, 7500.0, 7500.0, 7500.0])
Q0 = np.array([0.0, -1.2, 1.5, -1.6, -1.5, 0.0])

# CiA 402 (IEC 61800-7-201) transitions by controlword command: (number, from, command, to)
STANDARD = [
    (2, "switch_on_disabled", "shutdown", "ready_to_switch_on"),
    (3, "ready_to_switch_on", "switch_on", "switched_on"),
    (4, "switched_on", "enable_operation", "operation_enabled"),
    (5, "operation_enabled", "disable_operation", "switched_on"),
    (6, "switched_on", "shutdown", "ready_to_switch_on"),
    (7, "ready_to_switch_on", "disable_voltage", "switch_on_disabled"),
    (7, "ready_to_switch_on", "quick_stop", "switch_on_disabled"),
    (8, "operation_enabled", "shutdown", "ready_to_switch_on"),
    (9, "operation_enabled", "disable_voltage", "switch_on_disabled"),
    (10, "switched_on", "disable_voltage", "switch_on_disabled"),
    (10, "switched_on", "quick_stop", "switch_on_disabled"),
    (11, "operation_enabled", "quick_stop", "quick_stop_active"),
    (12, "quick_stop_active", "disable_voltage", "switch_on_disabled"),
    (15, "fault", "fault_reset", "switch_on_disabled"),
    (16, "quick_stop_active", "enable_operation", "operation_enabled"),
]
ENABLE = {"switch_on_disabled": (2, 3, 4), "ready_to_switch_on": (3, 4), "switched_on": (4,),
          "quick_stop_active": (16,)}


def make(auto_enable=True, tol=0.01, watchdog_ns=20_000_000, buffer_ns=3_000_000, q0=Q0, **kw):
    cfg = DriveConfig(LIM, T_NS, buffer_ns, watchdog_ns, tol, auto_enable=auto_enable, **kw)
    return Drive(cfg, q0)


def diffs(q):
    """Backward v, a, j of a (N, n) sequence at rest before its first sample; row k = sample k."""
    p = np.vstack([q[:1]] * 3 + [q])
    return (np.diff(p, axis=0)[2:] / T, np.diff(p, 2, axis=0)[1:] / T ** 2,
            np.diff(p, 3, axis=0) / T ** 3)


def stream(drv, q, stamps=None, t0_ns=0, measured=None):
    """Play (N, n) setpoints one per cycle; cycle k at stamp k + buffer. Outputs per cycle."""
    stamps = np.arange(len(q)) * T_NS + t0_ns if stamps is None else stamps
    outs, meas = [], q[0] if measured is None else measured
    for k in range(len(q)):
        o = drv.cycle(int(stamps[k]) + drv.cfg.jitter_buffer_ns, meas, (int(stamps[k]), q[k]))
        outs.append(o)
        meas = o.q_cmd
    return outs


def accelerating(n, acc=5.0):
    """From rest at Q0, every joint at ``acc`` [rad/s^2]; (n, 6)."""
    return Q0 + 0.5 * acc * (np.arange(n) * T)[:, None] ** 2 * np.ones(6)


# ------------------------------------------------------------------ feasible trajectories
@hs.composite
def feasible(draw, n_min=50, n_max=400):
    """Samples of q0 + s sum_i c_i (1 - cos w_i t)^2 per joint: at rest (C^2) at t = 0, scaled so
    that max |q'|, |q''|, |q'''| (analytic, fine grid) are a fraction <= 0.9999 of the limits."""
    n = draw(hs.integers(n_min, n_max))
    frac = draw(hs.floats(0.3, 0.9999))
    t = np.arange(n) * T
    tf = np.linspace(0.0, n * T, 40 * n)
    q = np.empty((n, 6))
    for j in range(6):
        w = np.array(draw(hs.lists(hs.floats(3.0, 80.0), min_size=1, max_size=3)))
        c = np.array(draw(hs.lists(hs.floats(-1.0, 1.0), min_size=len(w), max_size=len(w))))
        c = np.where(np.abs(c) < 0.05, 0.05, c)

        def deriv(tt, k):
            wt = np.outer(tt, w)
            terms = [1.5 - 2 * np.cos(wt) + 0.5 * np.cos(2 * wt),
                     2 * w * np.sin(wt) - w * np.sin(2 * wt),
                     2 * w ** 2 * np.cos(wt) - 2 * w ** 2 * np.cos(2 * wt),
                     -2 * w ** 3 * np.sin(wt) + 4 * w ** 3 * np.sin(2 * wt)]
            return terms[k] @ c
        peak = [np.abs(deriv(tf, k)).max() for k in range(4)]
        room = 0.4 * min(Q0[j] - LIM.lower[j], LIM.upper[j] - Q0[j])
        s = frac * min(room / peak[0], LIM.velocity[j] / peak[1], LIM.acceleration[j] / peak[2],
                       LIM.jerk[j] / peak[3])
        q[:, j] = Q0[j] + s * deriv(t, 0)
    return q


# ------------------------------------------------------------------ CiA 402 states
def test_transition_table_is_the_standard():
    table = {(f, c): (to, num) for num, f, c, to in STANDARD}
    for state in STATES:
        for cmd in COMMANDS:
            tr = apply_command(state, cmd)
            if cmd == "enable":
                want = (("operation_enabled", ENABLE[state]) if state in ENABLE else None)
            elif cmd == "disable":
                hit = table.get((state, "disable_voltage"))
                want = None if hit is None else (hit[0], (hit[1],))
            else:
                hit = table.get((state, cmd))
                want = None if hit is None else (hit[0], (hit[1],))
            if want is None:
                assert not tr.accepted and tr.state == state and tr.path == ()
                assert tr.reason.startswith(f"{cmd} refused in {state}: "), tr.reason
            else:
                assert tr.accepted and (tr.state, tr.path) == want, (state, cmd)


def test_unknown_command_and_state_are_errors():
    with pytest.raises(ValueError, match="command: unknown drive command 'start'"):
        apply_command("operation_enabled", "start")
    with pytest.raises(ValueError, match="state: unknown CiA 402 state"):
        apply_command("running", "enable")


def test_refusal_reasons_are_specific():
    assert apply_command("fault", "enable").reason == \
        "enable refused in fault: the drive is in fault; send fault_reset first"
    assert apply_command("operation_enabled", "fault_reset").reason == \
        "fault_reset refused in operation_enabled: there is no fault to reset"
    assert "fault reaction (stop) is running" in \
        apply_command("fault_reaction_active", "disable").reason
    assert apply_command("switched_on", "switch_on").reason == \
        "switch_on refused in switched_on: legal only in ready_to_switch_on"


def test_start_up_with_and_without_auto_enable():
    drv = make(auto_enable=True)
    assert drv.status().state == "not_ready_to_switch_on"
    o = drv.cycle(0, Q0)
    assert o.state == "operation_enabled" and o.changed
    assert not drv.cycle(T_NS, Q0).changed
    drv = make(auto_enable=False)
    o = drv.cycle(0, Q0)
    assert o.state == "switch_on_disabled" and o.changed
    # setpoints outside operation_enabled are counted and refused; the output holds
    o = drv.cycle(T_NS, Q0, (0, Q0 + 1e-5))
    assert o.played_stamp_ns is None and np.array_equal(o.q_cmd, Q0)
    s = drv.status()
    assert s.counters.refused == 1 and s.counters.played == 0
    assert s.last_refusal == "setpoint refused: state switch_on_disabled"
    for cmd, state in [("shutdown", "ready_to_switch_on"), ("switch_on", "switched_on"),
                       ("enable_operation", "operation_enabled")]:
        assert drv.command(cmd, 2 * T_NS).state == state
    assert drv.cycle(2 * T_NS, Q0).changed
    assert drv.cycle(3 * T_NS, Q0, (T_NS, Q0)).played_stamp_ns == T_NS


def test_explicit_disable_is_kept_and_fault_reset_auto_enables():
    drv = make()
    drv.cycle(0, Q0)
    assert drv.command("disable", 0).state == "switch_on_disabled"
    for k in range(1, 5):
        assert drv.cycle(k * T_NS, Q0).state == "switch_on_disabled"
    assert drv.command("enable", 5 * T_NS).path == (2, 3, 4)
    # a start-position fault at rest: fault_reaction_active -> fault within the cycle
    o = drv.cycle(6 * T_NS, Q0, (3 * T_NS, Q0 + [0, 0, 2e-4, 0, 0, 0]))
    assert o.state == "fault" and o.changed
    f = drv.status().fault
    assert f.reason == "start_position_violation: elbow_joint 0.0002 rad > 0.0001"
    assert (f.joint, f.setpoint_stamp_ns, f.stamp_ns) == ("elbow_joint", 3 * T_NS, 6 * T_NS)
    fault = json.loads(json.dumps(drv.status().as_dict()))["fault"]
    assert {k: fault[k] for k in ("reason", "joint", "value", "limit", "stamp_ns")} == {
        "reason": f.reason, "joint": "elbow_joint", "value": pytest.approx(2e-4), "limit": 1e-4,
        "stamp_ns": 6 * T_NS}
    assert not drv.command("enable", 7 * T_NS).accepted
    tr = drv.command("fault_reset", 7 * T_NS)
    assert tr.accepted and tr.state == "operation_enabled" and tr.path == (15, 2, 3, 4)
    assert drv.status().fault is None and drv.status().counters.faults == 1
    assert drv.cycle(8 * T_NS, Q0).changed
    doc = json.loads(json.dumps(drv.status().as_dict()))
    assert doc["state"] == "operation_enabled" and doc["fault"] is None
    assert doc["counters"] == {"played": 0, "refused": 0, "held": 0, "faults": 1}


def test_quick_stop_ramps_then_stays_until_enable_or_disable():
    q = accelerating(200)
    drv = make()
    stream(drv, q)
    assert drv.status().motion == "streaming"
    tr = drv.command("quick_stop", 202 * T_NS)
    assert tr.state == "quick_stop_active" and tr.path == (11,)
    outs = [drv.cycle((203 + k) * T_NS, q[-1], (int((200 + k) * T_NS), q[-1])) for k in range(100)]
    assert all(o.state == "quick_stop_active" and o.played_stamp_ns is None for o in outs)
    assert outs[0].motion == "stopping" and outs[-1].motion == "at_rest"
    assert drv.status().counters.refused == 100
    assert drv.status().last_stop.cause == "quick_stop" and drv.status().last_stop.duration_s > 0
    assert drv.command("fault_reset", 0).reason.startswith(
        "fault_reset refused in quick_stop_active")
    assert drv.command("enable", 303 * T_NS).path == (16,)
    # a new stream starts with the start check against the measured position
    o = drv.cycle(304 * T_NS, outs[-1].q_cmd, (301 * T_NS, outs[-1].q_cmd))
    assert o.played_stamp_ns == 301 * T_NS and drv.status().state == "operation_enabled"
    assert drv.command("quick_stop", 305 * T_NS).state == "quick_stop_active"
    assert drv.command("disable", 305 * T_NS).path == (12,)


def test_commands_refused_during_fault_reaction():
    drv = make()
    q = accelerating(100)
    stream(drv, q)
    o = drv.cycle(103 * T_NS, Q0, (100 * T_NS, q[-1] + 0.01))        # a jump: fault
    assert o.state == "fault_reaction_active" and o.motion == "stopping" and o.changed
    for cmd in COMMANDS:
        tr = drv.command(cmd, 103 * T_NS)
        assert not tr.accepted and tr.state == "fault_reaction_active"
    k = 104
    while drv.cycle(k * T_NS, Q0).state == "fault_reaction_active":
        k += 1
    assert drv.status().state == "fault" and drv.status().motion == "at_rest"


# ------------------------------------------------------------------ command checks
@pytest.mark.parametrize("tol", [0.0, 0.01])
@settings(max_examples=25, deadline=None)
@given(q=feasible(), drops=hs.lists(hs.integers(1, 10_000), max_size=8))
def test_feasible_streams_never_fault(q, drops, tol):
    """Within the limits => no fault, even with tolerance 0 and with setpoints missing."""
    keep = np.ones(len(q), bool)
    keep[[d % (len(q) - 1) + 1 for d in drops]] = False      # never the first
    drv = make(tol=tol)
    meas = q[0]
    for k in range(len(q)):
        o = drv.cycle(k * T_NS + 3_000_000, meas, (k * T_NS, q[k]) if keep[k] else None)
        assert o.state == "operation_enabled", drv.status().fault
        meas = o.q_cmd
    c = drv.status().counters
    last = int(np.flatnonzero(keep)[-1])
    assert c.played == keep.sum() and c.faults == 0
    assert c.held == (~keep[:last]).sum()         # gaps that the stream resumed after


@settings(max_examples=40, deadline=None)
@given(q=feasible(n_min=30, n_max=200), at=hs.floats(0.0, 1.0), joint=hs.integers(0, 5),
       size=hs.floats(2.5, 3000.0), sign=hs.sampled_from([-1.0, 1.0]),
       tol=hs.sampled_from([0.0, 0.01]))
def test_an_injected_jump_faults_at_its_setpoint(q, at, joint, size, sign, tol):
    k = 1 + int(at * (len(q) - 2))
    q = q.copy()
    q[k:, joint] += sign * size * LIM.jerk[joint] * T ** 3          # a step of >= 2.5 J T^3
    # oracle: numpy differences, first quantity over its limit in the documented order
    v, a, j = diffs(q)
    order = [("joint_velocity_violation", "rad/s", v, LIM.velocity),
             ("joint_acceleration_violation", "rad/s^2", a, LIM.acceleration),
             ("joint_jerk_violation", "rad/s^3", j, LIM.jerk)]
    over = [np.abs(x) / lim > 1 + tol for _, _, x, lim in order]
    first = min(int(np.argmax(m.any(axis=1))) for m in over if m.any())
    assert first == k
    code, unit, x, lim = next(o for o, m in zip(order, over) if m[k].any())
    jj = int(np.argmax(np.abs(x[k]) / lim))
    drv = make(tol=tol)
    outs = stream(drv, q)
    assert all(o.state == "operation_enabled" for o in outs[:k])
    assert outs[k].state in ("fault_reaction_active", "fault") and outs[k].changed
    assert outs[k].played_stamp_ns is None and drv.status().counters.played == k
    f = drv.status().fault
    assert (f.code, f.joint, f.setpoint_stamp_ns) == (code, NAMES[jj], k * T_NS)
    assert f.value == pytest.approx(x[k, jj], rel=1e-6)
    assert f.limit == np.copysign(lim[jj], x[k, jj])
    m = re.fullmatch(rf"{code}: {NAMES[jj]} (\S+) {re.escape(unit)} ([<>]) (\S+)", f.reason)
    assert m, f.reason
    assert float(m.group(1)) == pytest.approx(x[k, jj], rel=1e-3)
    assert m.group(2) == (">" if x[k, jj] > 0 else "<")
    assert float(m.group(3)) == pytest.approx(np.copysign(lim[jj], x[k, jj]), rel=1e-3)
    assert all(o.played_stamp_ns is None for o in outs[k + 1:])       # refused from then on


def test_reason_strings_exactly():
    lim = DriveLimits(NAMES, LIM.lower, LIM.upper, [3.15, 3.15, 3.14, 3.2, 3.2, 3.2],
                      LIM.acceleration, LIM.jerk)
    cases = [([0, 0, 3.41e-3, 0, 0, 0], "joint_velocity_violation: elbow_joint 3.41 rad/s > 3.14"),
             ([0, -3.2e-3, 0, 0, 0, 0],
              "joint_velocity_violation: shoulder_lift_joint -3.2 rad/s < -3.15"),
             ([0, 0, 0, 0, 1e-5, 0], "joint_jerk_violation: wrist_2_joint 10000 rad/s^3 > 7500"),
             ([0, 0, 0, 0, 3e-5, 0],
              "joint_acceleration_violation: wrist_2_joint 30 rad/s^2 > 25"),
             ([0, 0, 3.1001 - Q0[2], 0, 0, 0],
              "joint_position_violation: elbow_joint 3.1001 rad > 3.1")]
    for dq, reason in cases:
        drv = Drive(DriveConfig(lim, watchdog_ns=20_000_000), Q0)
        drv.cycle(3 * T_NS, Q0, (0, Q0))
        drv.cycle(4 * T_NS, Q0, (T_NS, Q0 + dq))
        assert drv.status().fault.reason == reason


def test_a_missing_setpoint_is_no_false_jerk_violation():
    """Repeating the last setpoint for a missing one would read as a jerk far over the limit;
    the checks difference the played setpoints on their stamps instead."""
    t = np.arange(300) * T
    q = Q0 + np.outer(0.05 * (1 - np.cos(8.0 * t)) ** 2, np.ones(6))   # |a| <= 0.05 * 4 * 8^2
    v, a, j = diffs(q)
    assert np.all(np.abs(v) < LIM.velocity) and np.all(np.abs(a) < LIM.acceleration)
    assert np.all(np.abs(j) < LIM.jerk)
    k = int(np.argmax(np.abs(v[:, 0])))
    held = q.copy()
    held[k] = held[k - 1]                                              # the hold-last sequence
    assert np.abs(diffs(held)[2]).max() > 10 * LIM.jerk.max()
    drv = make(tol=0.0)
    for i in range(len(q)):
        o = drv.cycle(i * T_NS + 3_000_000, q[0], None if i == k else (i * T_NS, q[i]))
        assert o.state == "operation_enabled", drv.status().fault
    assert drv.status().counters.held == 1


def test_setpoint_stamps_must_increase():
    drv = make()
    stream(drv, accelerating(10))
    o = drv.cycle(13 * T_NS, Q0, (9 * T_NS, Q0))
    assert o.played_stamp_ns is None and o.state == "operation_enabled"
    assert drv.status().last_refusal == f"setpoint refused: stamp {9 * T_NS} not after the " \
                                        f"last played {9 * T_NS}"
    with pytest.raises(ValueError, match="setpoint needs 6 joint positions"):
        drv.cycle(14 * T_NS, Q0, (10 * T_NS, np.zeros(5)))


# ------------------------------------------------------------------ stops
def min_stop_time(v0, a_max, j_max):
    """Closed-form time-optimal jerk-limited stop from (v0, a0 = 0) to rest."""
    v0 = abs(v0)
    return v0 / a_max + a_max / j_max if v0 >= a_max ** 2 / j_max else 2.0 * np.sqrt(v0 / j_max)


def assert_within(seq, a_max, j_max, rel=1e-9, abs_a=1e-6, abs_j=1e-3):
    _, a, j = diffs(seq)
    assert np.all(np.abs(a[3:]) <= a_max * (1 + rel) + abs_a), np.abs(a).max(axis=0)
    assert np.all(np.abs(j[3:]) <= j_max * (1 + rel) + abs_j), np.abs(j).max(axis=0)


@settings(max_examples=60, deadline=None)
@given(v=hs.lists(hs.floats(-1.0, 1.0), min_size=6, max_size=6),
       a=hs.lists(hs.floats(-1.0, 1.0), min_size=6, max_size=6),
       sync=hs.sampled_from(["phase", "time", "none"]), zero_a=hs.booleans())
def test_stop_from_random_states_keeps_the_limits(v, a, sync, zero_a):
    v0 = np.array(v) * LIM.velocity
    a0 = np.zeros(6) if zero_a else np.array(a) * LIM.acceleration
    hist = np.array([Q0 + v0 * t + 0.5 * a0 * t ** 2 for t in (0.0, -T, -2 * T)])  # on a quadratic
    start = continuation(hist, T)
    np.testing.assert_allclose(start.v, v0, atol=1e-9)
    np.testing.assert_allclose(start.a, a0, atol=1e-6)
    stop = plan_stop(start, LIM.acceleration, LIM.jerk, sync)
    seq = np.vstack([hist[::-1], stop.samples(T, extra=5)])
    assert_within(seq, LIM.acceleration, LIM.jerk)         # including the junction
    assert len(stop.samples(T)) == max(1, int(np.ceil(stop.duration_s / T - 1e-12)))
    v_end = np.diff(seq[-6:], axis=0)
    assert np.all(v_end == 0.0)                             # at rest, held exactly
    np.testing.assert_array_equal(seq[-1], stop.q_final)
    if zero_a:
        oracle = max(min_stop_time(x, am, jm) for x, am, jm in zip(v0, LIM.acceleration, LIM.jerk))
        assert stop.duration_s == pytest.approx(oracle, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("how", ["quick_stop", "watchdog", "jump", "shutdown"])
@settings(max_examples=12, deadline=None)
@given(q=feasible(n_min=60, n_max=300), cut=hs.floats(0.2, 1.0))
def test_every_stop_of_the_drive_keeps_the_limits(q, cut, how):
    """The whole output (stream, coast, stop, hold) within the acceleration and jerk limits."""
    k = max(2, int(cut * len(q)))
    drv = make(tol=0.0, watchdog_ns=10_000_000)
    outs = stream(drv, q[:k])
    now = (k - 1) * T_NS + 3_000_000
    if how in ("quick_stop", "shutdown"):
        drv.command(how, now)
    extra = 400
    for i in range(1, extra):
        sp = (k * T_NS, q[k - 1] + 1.0) if how == "jump" and i == 1 else None
        outs.append(drv.cycle(now + i * T_NS, outs[-1].q_cmd, sp))
    seq = np.array([o.q_cmd for o in outs])
    assert_within(seq, LIM.acceleration, LIM.jerk)
    assert np.all(np.diff(seq[-20:], axis=0) == 0.0) and outs[-1].motion == "at_rest"
    s = drv.status()
    want = {"quick_stop": "quick_stop_active", "watchdog": "fault", "jump": "fault",
            "shutdown": "ready_to_switch_on"}[how]
    if how == "watchdog" and s.state == "operation_enabled":       # it had come to rest
        i = k - 1 + (s.last_stop.started_ns - now) // T_NS         # the last output before it
        v_then = (seq[i] - seq[i - 1]) / T
        assert s.last_stop.cause == "stream_end"
        assert np.abs(v_then).max() <= drv.cfg.rest_velocity + drv.cfg.rest_acceleration * T
        want = "operation_enabled"
    assert s.state == want
    if want == "fault":
        assert s.fault.code == (STREAM_LOST if how == "watchdog" else "joint_velocity_violation")
        assert s.last_stop.cause == "fault"
    assert s.last_stop.duration_s >= 0.0


@settings(max_examples=30, deadline=None)
@given(q=feasible(n_min=120, n_max=400), cut=hs.floats(0.3, 0.7), gap=hs.integers(2, 19),
       played=hs.integers(1, 2))
def test_a_stream_resumed_after_a_gap_then_lost_stops_within_the_limits(q, cut, gap, played):
    """A gap (coasting), the stream resumes with the setpoint due then (the late ones skipped,
    as the sim does) for one or two cycles, then it is lost. The output steps where the coast
    was not on the stream; the stop after the watchdog starts from the checked stream's v and
    a, not from that step read as an acceleration (which gave stops of 24 s and a Ruckig
    failure, -101: duration beyond its numerical limits, in a node test)."""
    k = max(4, int(cut * len(q)))
    if k + gap + played >= len(q):
        return
    drv = make(tol=0.0)
    t0 = 1_797_893_767_709_421_968                # stamps as the nodes have them (ns since 1970)
    outs = stream(drv, q[:k], t0_ns=t0)
    now = lambda i: t0 + i * T_NS + 3_000_000       # noqa: E731 - cycle i's time
    i = k
    for _ in range(gap):
        outs.append(drv.cycle(now(i), outs[-1].q_cmd))
        i += 1
    for _ in range(played):
        outs.append(drv.cycle(now(i), outs[-1].q_cmd, (t0 + i * T_NS, q[i])))
        assert outs[-1].played_stamp_ns == t0 + i * T_NS
        i += 1
    resumed = len(outs)
    for _ in range(600):
        outs.append(drv.cycle(now(i), outs[-1].q_cmd))
        i += 1
    s = drv.status()
    assert s.state == "fault" and s.fault.code == STREAM_LOST and outs[-1].motion == "at_rest"
    v, a, _ = diffs(q)
    v_max, a_max = np.abs(v).max(axis=0), np.abs(a).max(axis=0)   # the stream's own
    # from |v| <= v_max, |a| <= a_max: at most a_max / j to a = 0, then the stop from
    # v_max + a_max^2 / 2j (the slowest joint; phase synchronisation stretches none beyond it)
    bound = max(am / jm + min_stop_time(vm + am ** 2 / (2 * jm), al, jm)
                for vm, am, al, jm in zip(v_max, a_max, LIM.acceleration, LIM.jerk))
    assert s.last_stop.duration_s <= bound + 2 * T
    seq = np.array([o.q_cmd for o in outs[resumed - 1:]])   # from the last played setpoint on
    assert_within(seq, np.maximum(LIM.acceleration, a_max) * 1.001, LIM.jerk * 1.001,
                  abs_a=1e-3, abs_j=20.0)


def test_stopping_time_is_reported_and_time_optimal_per_joint():
    q = accelerating(200)                       # v = 1 rad/s, a = 5 rad/s^2 on every joint
    drv = make(stop_synchronization="none")
    stream(drv, q)
    drv.command("quick_stop", 202 * T_NS)
    rep = drv.status().last_stop
    start = continuation(q[-3:][::-1], T)
    want = plan_stop(start, LIM.acceleration, LIM.jerk, "none").duration_s
    assert rep.cause == "quick_stop" and rep.started_ns == 202 * T_NS
    assert rep.duration_s == pytest.approx(want, rel=1e-12)
    # joint 0: from (v, a) = (1, 5) to rest: a -> -15 at the jerk limit, hold, back to 0
    assert 1.0 / 15.0 < rep.duration_s < 1.0 / 15.0 + 3 * 15.0 / 5000.0


# ------------------------------------------------------------------ watchdog
@pytest.mark.parametrize("buffer_ns, watchdog_ns, phase_ns",
                         [(3_000_000, 20_000_000, 0), (0, 5_000_000, 400_000),
                          (3_000_000, 0, 999_000), (2_000_000, 100_000_000, 1)])
def test_watchdog_fires_at_the_first_overdue_cycle(buffer_ns, watchdog_ns, phase_ns):
    q = accelerating(120)
    drv = make(buffer_ns=buffer_ns, watchdog_ns=watchdog_ns)
    now = lambda k: k * T_NS + buffer_ns + phase_ns        # noqa: E731 - cycle k's time
    for k in range(len(q)):
        assert drv.cycle(now(k), q[k], (k * T_NS, q[k])).played_stamp_ns == k * T_NS
    last = (len(q) - 1) * T_NS
    # oracle: the first cycle whose time minus the buffer is past last + T + watchdog
    k_fault = next(k for k in range(len(q), 10 ** 6)
                   if now(k) - buffer_ns - (last + T_NS) > watchdog_ns)
    k = len(q)
    while True:
        o = drv.cycle(now(k), q[-1])
        if k < k_fault:
            assert o.state == "operation_enabled" and o.motion == "coasting" and not o.changed
        else:
            break
        k += 1
    assert k == k_fault and o.changed and o.state == "fault_reaction_active"
    f = drv.status().fault
    assert f.code == STREAM_LOST and f.stamp_ns == now(k_fault) and f.joint is None
    assert f.reason.startswith(f"{STREAM_LOST}: next setpoint overdue ")
    assert f.value == pytest.approx((now(k_fault) - buffer_ns - last - T_NS) * 1e-9)
    assert f.limit == watchdog_ns * 1e-9
    assert drv.status().counters.held == 0       # the stream never resumed


def test_a_stream_that_ends_at_rest_just_ends():
    drv = make(watchdog_ns=10_000_000)
    stream(drv, Q0 + np.zeros((30, 6)))
    k = 30
    for _ in range(12):
        o = drv.cycle(k * T_NS + 3_000_000, Q0)
        assert o.state == "operation_enabled" and not o.changed
        k += 1
    s = drv.status()
    assert s.motion == "at_rest" and s.fault is None and s.last_stop.cause == "stream_end"
    assert s.last_stop.duration_s == 0.0
    # the next setpoint starts a new stream: checked against the measured position
    o = drv.cycle(k * T_NS + 3_000_000, Q0 + 5e-4, (k * T_NS, Q0))
    assert o.state == "fault" and drv.status().fault.code == "start_position_violation"


# ------------------------------------------------------------------ configuration
@pytest.mark.pinocchio          # the robot model (RobotModel)
def test_config_from_the_node_parameters():
    from nurbs_interp_ros.robot.config import RobotConfig
    from nurbs_interp_ros.robot.model import RobotModel
    cfg = RobotConfig()
    robot = RobotModel(cfg.model)
    dc = DriveConfig.from_params({"jitter_buffer": 0.004, "watchdog": 0.05,
                                  "drive.acceleration_scale": 2.0}, robot, cfg.limits)
    assert dc.limits.joint_names == tuple(robot.joint_names)
    np.testing.assert_array_equal(dc.limits.velocity, robot.velocity_limit)
    np.testing.assert_array_equal(dc.limits.upper, robot.upper)
    np.testing.assert_array_equal(dc.limits.acceleration, 2.0 * np.array(cfg.limits.acceleration))
    np.testing.assert_array_equal(dc.limits.jerk, DRIVE_PARAMS["drive.jerk"])
    assert (dc.jitter_buffer_ns, dc.watchdog_ns, dc.auto_enable) == (4_000_000, 50_000_000, True)
    assert dc.stop_synchronization == DRIVE_PARAMS["drive.stop_synchronization"]
    with pytest.raises(ValueError, match="stop_synchronization 'fast' is not one of"):
        DriveConfig.from_params({"drive.stop_synchronization": "fast"}, robot, cfg.limits)
    with pytest.raises(ValueError, match=r"drive limits: jerk needs 6 finite values"):
        DriveConfig.from_params({"drive.jerk": [1.0, 2.0]}, robot, cfg.limits)
    with pytest.raises(ValueError, match="drive limits: acceleration must be > 0"):
        DriveConfig.from_params({"drive.acceleration_scale": 0.0}, robot, cfg.limits)
    with pytest.raises(ValueError, match="q0 needs 6 finite joint positions"):
        Drive(dc, [0.0] * 5)


@pytest.mark.pinocchio          # the robot model (RobotModel)
def test_the_butterfly_plays_through_the_default_drive(tmp_path, butterfly_doc):
    """The planner's joint stream of the paper's curve passes the default checks and ends."""
    from nurbs_interp_ros.cli import write_plan_outputs
    from nurbs_interp_ros.config import planner_config
    from nurbs_interp_ros.core.plan import plan_curve
    from nurbs_interp_ros.robot.config import RobotConfig
    from nurbs_interp_ros.robot.model import RobotModel
    from nurbs_interp_ros.robot.pipeline import read_csv, run_robot
    plan = plan_curve(butterfly_doc, planner_config())
    write_plan_outputs(tmp_path, plan)
    run_robot(tmp_path, butterfly_doc, samples=plan.samples)
    js = read_csv(tmp_path / "joints.csv")
    q = np.column_stack([js[f"q{i}"] for i in range(1, 7)])
    cfg = RobotConfig()
    drv = Drive(DriveConfig.from_params(DRIVE_PARAMS, RobotModel(cfg.model), cfg.limits), q[0])
    outs = stream(drv, q)
    assert all(o.played_stamp_ns == k * T_NS for k, o in enumerate(outs))
    for k in range(len(q), len(q) + 30):
        o = drv.cycle(k * T_NS + drv.cfg.jitter_buffer_ns, q[-1])
        assert o.state == "operation_enabled"
    s = drv.status()
    assert s.counters.played == len(q) and s.fault is None and s.motion == "at_rest"
    assert s.last_played_stamp_ns == (len(q) - 1) * T_NS and s.last_stop.cause == "stream_end"
    assert np.abs(o.q_cmd - q[-1]).max() <= 1e-9          # ends where the stream ended


@settings(max_examples=40, deadline=None)
@given(a=hs.lists(hs.floats(-0.999, 0.999), min_size=6, max_size=6))
def test_holding_a_stream_that_ends_at_rest_keeps_the_limits(a):
    """The at-rest hold's bound (DriveConfig's check) near its worst: three setpoints from rest
    at acceleration a leave (v, a) = (2 a T, a), just inside rest_velocity 0.002,
    rest_acceleration 1; the bound is 0.002 / T + 1 / 2 rad/s^2, (0.002 / T + 1.5) / T rad/s^3."""
    drv = make(rest_velocity=0.002, rest_acceleration=1.0)
    acc = np.array(a)
    q = np.array([Q0 + 0.5 * acc * (k * T) ** 2 for k in range(3)])
    outs = stream(drv, q)
    seq = np.array([o.q_cmd for o in outs] +
                   [drv.cycle(k * T_NS + 3_000_000, Q0).q_cmd for k in range(3, 40)])
    assert np.all(seq[3:] == q[-1])                             # held exactly
    _, da, dj = diffs(seq)
    assert np.all(np.abs(da) <= 2.5 + 1e-6) and np.all(np.abs(dj) <= 3500.0 + 1e-3)
    assert drv.status().fault is None and drv.status().last_stop.cause == "stream_end"
    with pytest.raises(ValueError, match="rest_velocity 0.004 rad/s and rest_acceleration 1.0"):
        make(rest_velocity=0.004, rest_acceleration=1.0)


@pytest.mark.parametrize("t0", [0, 1_797_893_767_709_421_968])
def test_the_stream_state_is_the_quadratic_through_the_last_setpoints(t0):
    """Oracle: a quadratic sampled on the stamps (a gap between two); with stamps as the nodes
    have them (ns since 1970) too, where differences of float seconds would lose ~0.4 us."""
    from nurbs_interp_ros.robot.drive.checks import SetpointChecker
    v0, a0 = np.linspace(-2.0, 2.0, 6), np.linspace(5.0, -5.0, 6)
    chk = SetpointChecker(LIM)
    for k in (0, 1, 3):                                  # setpoint 2 missing
        t = k * T
        chk.accept(t0 + k * T_NS, Q0 + v0 * t + 0.5 * a0 * t * t)
    q, v, a = chk.state()
    np.testing.assert_allclose(v, v0 + a0 * 3 * T, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a, a0, rtol=0, atol=1e-6)
