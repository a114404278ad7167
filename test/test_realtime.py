"""ros.realtime (deadline waits, stamps, percentiles) and ros.setpoints' Ruckig-on-the-grid
sources, checked against numpy, finite differences and Ruckig's own unstretched profile."""
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nurbs_interp_ros.ros.realtime import (PERIOD, PERIOD_NS, percentiles, set_realtime,
                                           sleep_until, stamp_ns)


def test_period_constants_agree():
    assert PERIOD_NS == 1_000_000 and PERIOD == PERIOD_NS * 1e-9 == 1e-3


def test_sleep_until_never_returns_before_its_deadline():
    t0 = time.perf_counter_ns() + PERIOD_NS
    early = []
    for k in range(200):                       # absolute deadlines t0 + k * period
        deadline = t0 + k * PERIOD_NS
        sleep_until(deadline, 200_000)
        early.append(deadline - time.perf_counter_ns())
    assert max(early) <= 0
    past = time.perf_counter_ns() - 10 * PERIOD_NS   # a missed deadline: no wait at all
    sleep_until(past, 200_000)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6), max_size=300))
def test_percentiles_match_numpy(xs):
    got = percentiles(xs)
    if not xs:
        assert got == {"p50": None, "p99": None, "max": None}
        return
    assert got == {"p50": float(np.percentile(xs, 50)), "p99": float(np.percentile(xs, 99)),
                   "max": max(xs)}


def test_stamps_round_trip():
    from nurbs_interp_ros.ros.realtime import stamp_msg
    from nurbs_interp_ros.ros.transport import rclpy_api
    ros = rclpy_api("embedded")
    for ns in (0, 999_999_999, 1_000_000_000, 1_765_000_000_123_456_789):
        st_ = stamp_msg(ros, ns)
        assert 0 <= st_.nanosec < 1_000_000_000 and stamp_ns(st_) == ns


def test_realtime_priority_zero_leaves_the_scheduler_alone():
    assert set_realtime(0) == "normal scheduling"


# ------------------------------------------------------------------------------ setpoints
def _joint_limits():
    return np.full(6, 1.5), np.full(6, 4.0), np.full(6, 60.0)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6))
def test_approach_lands_on_the_grid_at_rest_within_limits(dq):
    from ruckig import InputParameter, Ruckig, Trajectory

    from nurbs_interp_ros.ros.setpoints import approach
    q0 = np.array([0.1, -1.2, 1.0, -1.4, -1.57, 0.0])
    q1 = q0 + np.asarray(dq)
    vmax, amax, jmax = _joint_limits()
    m = approach(q0, q1, vmax, amax, jmax)
    if np.max(np.abs(q1 - q0)) < 1e-9:
        assert len(m) == 0
        return
    # the unstretched time-optimal profile, straight from Ruckig
    inp = InputParameter(6)
    inp.current_position, inp.target_position = list(q0), list(q1)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(vmax), list(amax), list(jmax)
    traj = Trajectory(6)
    Ruckig(6).calculate(inp, traj)
    n = len(m)
    assert traj.duration - 1e-9 <= n * PERIOD < traj.duration + PERIOD + 1e-9
    np.testing.assert_allclose(m.q[0], q0, atol=1e-12)
    np.testing.assert_allclose(m.qd[0], 0.0, atol=1e-12)
    # the next setpoint (k = n) is the curve's first: one period after the last sample, at q1
    step = m.q[-1] + m.qd[-1] * PERIOD
    np.testing.assert_allclose(step, q1, atol=1e-6)
    tol = 1 + 1e-9
    assert (np.abs(m.qd) <= vmax * tol).all() and (np.abs(m.qdd) <= amax * tol).all()
    fd = np.diff(m.q, axis=0) / PERIOD                    # finite differences agree with qd
    assert np.abs(fd - 0.5 * (m.qd[1:] + m.qd[:-1])).max() <= 0.01 * vmax.max() + 1e-9


@pytest.mark.pinocchio          # the robot model (RobotModel)
def test_joint_stop_ends_at_rest_on_the_grid_within_limits():
    from nurbs_interp_ros.robot.config import RobotConfig
    from nurbs_interp_ros.robot.model import RobotModel
    from nurbs_interp_ros.ros.setpoints import JointStop
    robot = RobotModel(RobotConfig().model)
    vmax, amax, jmax = _joint_limits()
    q0 = np.array(robot.home, float)
    qd0 = np.array([0.8, -0.5, 0.3, 0.0, 0.2, -1.0])
    qdd0 = np.array([1.0, 0.0, -2.0, 0.5, 0.0, 3.0])
    stop = JointStop(100, q0, qd0, qdd0, vmax, amax, jmax, robot)
    rows = [stop.get(k) for k in range(100, len(stop))]
    q = np.array([r[0] for r in rows])
    qd = np.array([r[1] for r in rows])
    assert len(stop) - 100 == len(rows) > 0
    np.testing.assert_allclose(qd[-1], 0.0, atol=1e-9)
    assert (np.abs(qd) <= vmax * (1 + 1e-9)).all()
    # the first stop setpoint is one period on from (q0, qd0, qdd0)
    np.testing.assert_allclose(q[0], q0 + qd0 * PERIOD + 0.5 * qdd0 * PERIOD ** 2,
                               atol=jmax.max() * PERIOD ** 3)
    np.testing.assert_allclose(np.array([r[2] for r in rows[-1:]]),
                               robot.pen_positions(q[-1:]), atol=1e-12)
    assert all(r[3] is None for r in rows)


def test_grid_samples_clamp_at_the_end_of_the_profile():
    from ruckig import InputParameter

    from nurbs_interp_ros.ros.setpoints import grid_samples, ruckig_on_grid
    inp = InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [0.01]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [0.1], [1.0], [50.0]
    traj, n = ruckig_on_grid(inp)
    assert traj.duration == pytest.approx(n * PERIOD, abs=1e-12)
    g = grid_samples(traj, 0, n + 5)                     # past the end: held at the target
    assert g.p.shape == (n + 5, 1)
    np.testing.assert_allclose(g.p[n:, 0], 0.01, atol=1e-12)
    np.testing.assert_allclose(g.v[n:, 0], 0.0, atol=1e-12)
    assert grid_samples(traj, 0, 0).p.shape == (0, 1)


@settings(max_examples=150, deadline=None)
@given(st.integers(1, 3), st.booleans(), st.lists(st.floats(-1.0, 1.0), min_size=12, max_size=12))
def test_grid_samples_match_ruckigs_own_at_time(dofs, velocity_control, x):
    """grid_samples integrates each profile's phases at once; Ruckig's Trajectory.at_time (the
    oracle, sample by sample) gives the same p, v, a - also for a start beyond the velocity limit
    (a brake phase: at_time itself) and after the end."""
    from ruckig import ControlInterface, InputParameter

    from nurbs_interp_ros.ros.setpoints import grid_samples, ruckig_on_grid
    inp = InputParameter(dofs)
    if velocity_control:
        inp.control_interface = ControlInterface.Velocity
    x = np.asarray(x).reshape(4, 3)[:, :dofs]
    inp.current_position, inp.current_velocity, inp.current_acceleration = (list(5 * x[0]), list(80 * x[1]),
                                                                            list(300 * x[2]))
    inp.target_position, inp.target_velocity = list(5 * x[3]), list(10 * x[3])
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [60.0] * dofs, [500.0] * dofs, [5000.0] * dofs
    traj, n = ruckig_on_grid(inp)
    g = grid_samples(traj, 0, n + 3)
    ref = [traj.at_time(min(k * PERIOD, traj.duration)) for k in range(n + 3)]
    for got, i in ((g.p, 0), (g.v, 1), (g.a, 2)):
        want = np.array([r[i] for r in ref]).reshape(n + 3, dofs)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * max(1.0, np.abs(want).max()))
