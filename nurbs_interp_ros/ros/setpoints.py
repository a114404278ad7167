"""Setpoint sources of a streamed job, one 1 ms setpoint per index k.

* ``ArraySeq``: precomputed setpoints (the approach, the curve);
* ``approach``: a synchronised jerk-limited joint move at rest -> at rest (Ruckig);
* ``PathStop``: a jerk-limited stop along the path (1-DOF Ruckig on s, through u(s) and IK);
* ``JointStop``: a jerk-limited, synchronised joint-space stop (a cancelled approach).

Each source's ``get(k)`` gives ``(q [rad], qd [rad/s], pen [m], feed row or None)`` for
``k < len(source)``; every Ruckig profile here ends on the period grid (``ruckig_on_grid``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .realtime import PERIOD


def ruckig_on_grid(inp) -> tuple[object, int]:
    """Ruckig's profile for ``inp`` (a ruckig.InputParameter), stretched to last a whole number
    of periods: returns (trajectory, n) with duration n * PERIOD."""
    from ruckig import Ruckig, Trajectory
    dofs = inp.degrees_of_freedom
    otg, traj = Ruckig(dofs), Trajectory(dofs)
    otg.calculate(inp, traj)
    n = int(math.ceil(traj.duration / PERIOD - 1e-9))
    inp.minimum_duration = n * PERIOD
    otg.calculate(inp, traj)
    return traj, n


@dataclass(frozen=True)
class GridSamples:
    """Position, velocity, acceleration (n, dofs) of a trajectory on the period grid."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray


def grid_samples(traj, first: int, n: int) -> GridSamples:
    """``traj`` at t = min(k * PERIOD, duration) for k = first .. first + n - 1: each degree of
    freedom's seven constant-jerk phases integrated at once (as Trajectory.at_time integrates
    them), or at_time sample by sample where a profile starts with a brake (a state beyond the
    limits) or has waypoints."""
    t = np.minimum(np.arange(first, first + n) * PERIOD, traj.duration)
    dofs = traj.degrees_of_freedom
    sections = traj.profiles
    if len(sections) == 1 and all(pr.brake.duration == 0.0 and pr.accel.duration == 0.0 for pr in sections[0]):
        out = [_phase_samples(pr, t) for pr in sections[0]]
        return GridSamples(*(np.column_stack([o[i] for o in out]).reshape(n, dofs) for i in range(3)))
    out = [traj.at_time(x) for x in t]
    return GridSamples(*(np.array([o[i] for o in out], float).reshape(n, dofs) for i in range(3)))


def _phase_samples(profile, t: np.ndarray):
    """(p, v, a) of a Ruckig profile (phase durations t, jerks j, start states p, v, a) at times t."""
    ends = np.cumsum(profile.t)
    k = np.minimum(np.searchsorted(ends, t, side="right"), 6)     # the phase each t falls in
    dt = t - np.concatenate([[0.0], ends])[k]
    j, a0, v0, p0 = (np.asarray(x, float)[k] for x in (profile.j, profile.a, profile.v, profile.p))
    return (p0 + dt * (v0 + dt * (a0 / 2.0 + dt * j / 6.0)),
            v0 + dt * (a0 + dt * j / 2.0),
            a0 + dt * j)


def _velocity_input(dofs: int, p0, v0, a0, vmax, amax, jmax):
    """Ruckig input: from (p0, v0, a0) to v = a = 0 (velocity control) within the limits."""
    from ruckig import ControlInterface, InputParameter
    inp = InputParameter(dofs)
    inp.control_interface = ControlInterface.Velocity
    inp.current_position, inp.current_velocity = list(p0), list(v0)
    inp.current_acceleration = list(a0)
    inp.target_velocity, inp.target_acceleration = [0.0] * dofs, [0.0] * dofs
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(vmax), list(amax), list(jmax)
    return inp


# ------------------------------------------------------------------------------ sources
class ArraySeq:
    """Precomputed setpoints: q, qd (N, 6), pen (N, 3) [m], feed (N, 5) SI or None rows."""

    def __init__(self, q, qd, pen, feed=None, start=0):
        self.q, self.qd, self.pen, self.feed, self.start = q, qd, pen, feed, start

    def __len__(self):
        return self.start + len(self.q)

    def get(self, k):
        i = k - self.start
        f = None if self.feed is None else self.feed[i]
        return self.q[i], self.qd[i], self.pen[i], f


@dataclass(frozen=True)
class JointMotion:
    """Joint setpoints (N, 6) with their velocities and accelerations."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    def __len__(self):
        return len(self.q)


def approach(q_from: np.ndarray, q_to: np.ndarray, vmax, amax, jmax) -> JointMotion:
    """Synchronised jerk-limited joint move at rest -> at rest, whole periods, sampled at
    k = 0 .. N-1 (k = 0 is ``q_from``; ``q_to`` is the curve's first setpoint, which follows)."""
    from ruckig import InputParameter
    if np.max(np.abs(q_to - q_from)) < 1e-9:
        return JointMotion(np.empty((0, 6)), np.empty((0, 6)), np.empty((0, 6)))
    inp = InputParameter(6)
    inp.current_position, inp.target_position = list(q_from), list(q_to)
    inp.max_velocity, inp.max_acceleration = list(vmax), list(amax)
    inp.max_jerk = list(jmax)
    traj, n = ruckig_on_grid(inp)
    g = grid_samples(traj, 0, n)
    return JointMotion(g.p, g.v, g.a)


def approach_setpoints(motion: JointMotion, robot) -> ArraySeq:
    """The approach as streamed: its joints and their pen positions (FK), no feed rows."""
    pen = robot.pen_positions(motion.q) if len(motion) else np.empty((0, 3))
    return ArraySeq(motion.q, motion.qd, pen)


def curve_setpoints(job, start: int) -> ArraySeq:
    """The curve of a robot.job.JointJob as streamed from index ``start`` (after the approach):
    its joints, velocities, pen targets and feed rows, unchanged."""
    return ArraySeq(job.q, job.qd, job.targets, job.feed, start=start)


def solve_on_path(ik, target, q_prev):
    """IK of a stop's (or an override bridge's) setpoint ``target`` (pin.SE3), warm started from
    ``q_prev``; not converged: retried harder from there, the best kept (it must go on; the
    caller checks ``converged``)."""
    res = ik.solve(target, q_prev)
    if not res.converged:
        res = ik.solve(target, res.q, ik.cfg.first_max_iterations)
    return res


class PathStop:
    """Jerk-limited stop along the path from (s, v, a) [doc units]: a 1-DOF Ruckig velocity
    profile to v = a = 0 with the path's v/a/j limits, through u(s); IK per setpoint in ``get``.

    ``job``: the robot.job.JointJob being streamed; ``table``: its curve's ArcLengthTable;
    ``ik``: the PenIk that solved it; ``placement``: the drawing plane (robot config)."""

    def __init__(self, job, table, ik, placement, k0: int, s0: float, v0: float, a0: float,
                 q0: np.ndarray):
        import pinocchio as pin

        from nurbs_interp_ros.robot.curve import to_base
        lim = job.doc.limits
        inp = _velocity_input(1, [s0], [v0], [a0], [lim.feedrate],
                              [lim.max_tangential_acceleration], [lim.max_jerk])
        traj, n = ruckig_on_grid(inp)
        self.n, self.k0, self.job, self.table, self.ik = n, k0, job, table, ik
        g = grid_samples(traj, 1, n)                       # sample i at i + 1 periods
        self.s, self.v, self.a = g.p[:, 0], g.v[:, 0], g.a[:, 0]
        if n:                                   # the last sample is the profile's target: at rest
            self.v[-1] = self.a[-1] = 0.0
        self.j = np.diff(np.concatenate([[a0], self.a])) / PERIOD   # piecewise-constant jerk
        self.s_end = float(self.s[-1]) if n else s0
        if self.fits() and n:
            self.u = table.u_of_s(self.s)
            self.targets = to_base(job.plan.curve(self.u), job.scale, placement)
        self.q_prev = np.array(q0, float)
        self._se3 = pin.SE3

    def fits(self) -> bool:
        return self.s_end <= self.table.total_length

    def __len__(self):
        return self.k0 + self.n

    def solve(self, i: int):
        """Setpoint i of the stop (0 = the first): its IK result (warm started from the one
        before; not converged: retried harder, the best kept - a stop must go on) and its feed
        row (u, s [m], v, a, j SI)."""
        res = solve_on_path(self.ik, self._se3(self.job.rotation, self.targets[i]), self.q_prev)
        self.q_prev = res.q
        sc = self.job.scale
        return res, np.array([self.u[i], self.s[i] * sc, self.v[i] * sc, self.a[i] * sc, self.j[i] * sc])

    def get(self, k):
        q_prev = self.q_prev
        res, row = self.solve(k - self.k0)
        return res.q, (res.q - q_prev) / PERIOD, self.targets[k - self.k0], row


class JointStop:
    """Jerk-limited, synchronised joint-space stop from (q, qd, qdd) (approach cancelled)."""

    def __init__(self, k0, q0, qd0, qdd0, vmax, amax, jmax, robot):
        inp = _velocity_input(6, q0, qd0, qdd0, vmax, amax, jmax)
        traj, self.n = ruckig_on_grid(inp)
        self.g = grid_samples(traj, 1, self.n)             # sample i at i + 1 periods
        self.k0, self.robot = k0, robot

    def __len__(self):
        return self.k0 + self.n

    def get(self, k):
        i = k - self.k0
        q = self.g.p[i]
        return q, self.g.v[i], self.robot.pen_positions(q[None])[0], None


def quat_xyzw(rot: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation matrix (3, 3) (the tool setpoints' orientation)."""
    import pinocchio as pin
    q = pin.Quaternion(np.asarray(rot, float))
    return float(q.x), float(q.y), float(q.z), float(q.w)


def make_stop(joints, table, in_approach: bool, curve_start: int, k: int, last, approach_qdd,
              approach_limits, node):
    """The stop sequence from setpoint k - 1 (the last one published: ``last = (k - 1, q, qd,
    feed)``), or None if a stop along the path would pass the curve's end. In the approach: a
    JointStop within ``approach_limits`` (v, a, j); on the curve: a PathStop (``node`` supplies
    ``robot``, ``ik``, ``robot_cfg.placement``)."""
    _, q, qd, _ = last
    if in_approach:
        qdd = approach_qdd[k - 1] if k - 1 < len(approach_qdd) else np.zeros(len(q))
        return JointStop(k, q, qd, qdd, *approach_limits, node.robot)
    i = max(k - 1 - curve_start, 0)       # -1: the approach just ended, at rest at s = 0
    sm = joints.samples
    stop = PathStop(joints, table, node.ik, node.robot_cfg.placement, k,
                    float(sm.s[i]), float(sm.v[i]), float(sm.a[i]), q)
    return stop if stop.fits() else None


class ApproachHold:
    """A feed hold during the approach: the jerk-limited joint-space stop from setpoint k - 1
    (``stop``, a JointStop), then the arm waits at rest (the last stop setpoint repeats) until
    ``resumed()``; then a new approach from there to the curve's first setpoint ``q_first``.
    ``rest_index``: the first held setpoint; ``end``: the stream index after the new approach
    (None while held): the curve starts there."""

    def __init__(self, stop, q_rest: np.ndarray, q_first: np.ndarray, approach_limits, robot, resumed):
        self.stop, self.q_first, self.limits, self.robot, self.resumed = stop, q_first, approach_limits, robot, resumed
        self.q_rest = np.array(q_rest, float)
        self.rest_index = len(stop)
        self.pen = robot.pen_positions(self.q_rest[None])[0]
        self.again, self.k_again, self.end = None, None, None

    def __len__(self):
        return self.end if self.end is not None else 1 << 62

    def get(self, k):
        if k < self.rest_index:
            return self.stop.get(k)
        if self.again is None and self.resumed():
            self.again = approach_setpoints(approach(self.q_rest, self.q_first, *self.limits), self.robot)
            self.k_again = k
            self.end = k + max(len(self.again.q), 1)    # (held at the curve's start: one more held)
        if self.again is None or k < self.k_again:
            return self.q_rest, np.zeros_like(self.q_rest), self.pen, None
        i = k - self.k_again
        if i >= len(self.again.q):
            return self.q_rest, np.zeros_like(self.q_rest), self.pen, None
        return self.again.q[i], self.again.qd[i], self.again.pen[i], None
