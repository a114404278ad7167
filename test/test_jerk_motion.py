"""core.jerk_motion against Ruckig's own trajectory (the oracle): JerkMotion.evaluate at times,
and speed_at_distance at distances, where the time of a distance is found here by bisection on
Ruckig's at_time position."""
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from nurbs_interp_ros.core.jerk_motion import ruckig_motion

A, J = 2000.0, 20000.0


def ruckig_trajectory(v0, a0, v_target, v_max, distance):
    """Ruckig's own trajectory of the same motion (the oracle: its at_time, not JerkMotion's phases)."""
    import ruckig
    inp = ruckig.InputParameter(1)
    fields = dict(current_position=0.0, current_velocity=v0, current_acceleration=a0, target_velocity=v_target,
                  target_acceleration=0.0, max_velocity=v_max, min_velocity=0.0, max_acceleration=A, max_jerk=J,
                  target_position=0.0 if distance is None else distance)
    for name, value in fields.items():
        setattr(inp, name, [value])
    if distance is None:
        inp.control_interface = ruckig.ControlInterface.Velocity
    traj = ruckig.Trajectory(1)
    ruckig.Ruckig(1).calculate(inp, traj)
    return traj


def speed_where(traj, s: float) -> float:
    """Ruckig's speed at the first time its position reaches s (bisection in time)."""
    lo, hi = 0.0, traj.duration
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if traj.at_time(mid)[0][0] < s:
            lo = mid
        else:
            hi = mid
    return traj.at_time(hi)[1][0]


MOTIONS = dict(v0=st.floats(0.0, 200.0), a0=st.floats(-A, A), v_target=st.floats(0.0, 150.0),
               distance=st.none() | st.floats(0.5, 60.0), where=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=6))


@settings(max_examples=150, deadline=None)
@given(**MOTIONS)
def test_speed_at_distance_matches_ruckigs_trajectory(v0, a0, v_target, distance, where):
    assume(v0 + a0 * abs(a0) / (2 * J) >= 0.0)                # a state that can stop without reversing
    v_max = max(v0 + max(a0, 0.0) ** 2 / (2 * J), v_target, 150.0) * 1.01
    m = ruckig_motion(v0, a0, A, J, v_target, v_max, distance)
    assume(m is not None)
    traj = ruckig_trajectory(v0, a0, v_target, v_max, distance)
    s = np.array(where) * m.s_end
    got = m.speed_at_distance(s)
    want = np.array([speed_where(traj, x) for x in s])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6 * max(v_max, 1.0))
    t = np.linspace(0.0, traj.duration, 7)
    ev = m.evaluate(t)
    ref = np.array([[traj.at_time(x)[k][0] for k in range(3)] for x in t])
    np.testing.assert_allclose(np.column_stack(ev[:3]), ref, rtol=0, atol=1e-6 * max(v_max, 1.0))


@pytest.mark.parametrize("where", [[0.1, 0.5, 0.9], [0.2], [0.999, 0.001, 0.5]])
def test_speed_at_distance_of_points_found_at_different_steps(where):
    """Points whose Newton search ends at different steps (one exactly, others still open): each
    keeps the point it found (before session 11 such a point was bisected away again and came
    back only by the 40th step, right but 40 steps every time: 2 ms a call in a re-timing)."""
    m = ruckig_motion(55.0, 0.0, A, J, 30.0, 150.0, 17.43)
    traj = ruckig_trajectory(55.0, 0.0, 30.0, 150.0, 17.43)
    s = np.array(where) * m.s_end
    np.testing.assert_allclose(m.speed_at_distance(s), [speed_where(traj, x) for x in s], rtol=0, atol=1e-7)
