"""The drive's own motion on the 1 ms grid: coasting through missing setpoints and the stop ramp.

Both continue the drive's output C^2-continuously, so the output's finite differences across the
junction stay within the acceleration and jerk limits: the state they start from is that of the
quadratic through the last three output samples q0 (newest), q1, q2 at the newest one,

    v = (q0 - q1) / T + a T / 2,   a = (q0 - 2 q1 + q2) / T^2,

and after it every joint's jerk is bounded by ``jerk`` and its acceleration by
``max(acceleration, |a|)``. The B-spline-kernel property of divided differences (see
``checks``) then bounds the second and third differences of the samples by the same numbers.

- ``Coast``: per joint, the acceleration ramps to zero at the jerk limit, then the velocity is
  kept (what the drive plays while a due setpoint is missing).
- ``plan_stop``: a time-optimal jerk-limited stop to v = 0, a = 0 with free position (Ruckig,
  velocity interface), optionally time- or phase-synchronised over the joints; sampled every T
  and held at its final position afterwards.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SYNCHRONIZATIONS = ("phase", "time", "none")


@dataclass(frozen=True)
class MotionState:
    """Joint position [rad], velocity [rad/s], acceleration [rad/s^2]; each shape (n,)."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


def continuation(q_hist: np.ndarray, period_s: float) -> MotionState:
    """State of the quadratic through the last three output samples, at the newest.

    Parameters
    ----------
    q_hist : ndarray, shape (3, n)
        Output samples, newest first, ``period_s`` apart.
    period_s : float
    """
    q0, q1, q2 = q_hist
    a = (q0 - 2.0 * q1 + q2) / period_s ** 2
    return MotionState(q0.copy(), (q0 - q1) / period_s + 0.5 * a * period_s, a)


class Coast:
    """Per joint: jerk ``-sign(a0) jerk`` until a = 0, then constant velocity (closed form).

    Parameters
    ----------
    start : MotionState
        State at t = 0.
    jerk : ndarray, shape (n,)
        Jerk limit [rad/s^3], > 0.
    """

    def __init__(self, start: MotionState, jerk: np.ndarray):
        self.start = start
        self._tau = np.abs(start.a) / jerk             # end of the ramp [s], (n,)
        self._j = -np.sign(start.a) * jerk

    def at(self, t: float) -> MotionState:
        """State at ``t`` >= 0 [s]."""
        s0, j = self.start, self._j
        tc = np.minimum(t, self._tau)
        q = s0.q + s0.v * tc + 0.5 * s0.a * tc ** 2 + j * tc ** 3 / 6.0
        v = s0.v + s0.a * tc + 0.5 * j * tc ** 2
        a = s0.a + j * tc
        rest = t - tc
        return MotionState(q + v * rest, v, np.where(rest > 0.0, 0.0, a))


@dataclass(frozen=True)
class StopTrajectory:
    """A jerk-limited stop to rest from ``start``; ``at(t)`` samples it, then holds.

    Attributes
    ----------
    start : MotionState
    duration_s : float
        Stopping time [s] (the slowest joint's, or the common one if synchronised).
    q_final : ndarray, shape (n,)
        Where it comes to rest [rad].
    """

    start: MotionState
    duration_s: float
    q_final: np.ndarray
    _traj: object

    def at(self, t: float) -> MotionState:
        """State at ``t`` >= 0 [s]; at rest at ``q_final`` from ``duration_s`` on."""
        if t >= self.duration_s:
            z = np.zeros_like(self.q_final)
            return MotionState(self.q_final.copy(), z, z.copy())
        q, v, a = self._traj.at_time(t)
        return MotionState(np.array(q), np.array(v), np.array(a))

    def samples(self, period_s: float, extra: int = 0) -> np.ndarray:
        """Positions at ``period_s, 2 period_s, ...`` up to the first at or after the end (at
        least one), plus ``extra`` held samples; shape (N, n)."""
        n = max(1, int(np.ceil(self.duration_s / period_s - 1e-12))) + extra
        return np.array([self.at(k * period_s).q for k in range(1, n + 1)])


def plan_stop(start: MotionState, acceleration: np.ndarray, jerk: np.ndarray,
              synchronization: str = "phase") -> StopTrajectory:
    """Time-optimal stop to v = 0, a = 0 within ``acceleration`` and ``jerk`` (each (n,)).

    From an acceleration beyond ``acceleration`` Ruckig first brings it back at the jerk limit.
    ``synchronization``: ``phase`` (all joints on proportional profiles where possible, else as
    ``time``), ``time`` (all joints stop together), ``none`` (each joint as fast as it can).

    Raises
    ------
    ValueError
        For an unknown ``synchronization``.
    RuntimeError
        If Ruckig fails (a bug: the stop always exists).
    """
    import ruckig  # noqa: PLC0415

    if synchronization not in SYNCHRONIZATIONS:
        raise ValueError(f"stop_synchronization: {synchronization!r} is not one of "
                         f"{', '.join(SYNCHRONIZATIONS)}")
    n = len(start.q)
    if not np.any(start.v) and not np.any(start.a):
        return StopTrajectory(start, 0.0, start.q.copy(), None)
    inp = ruckig.InputParameter(n)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.synchronization = {"phase": ruckig.Synchronization.Phase,
                           "time": ruckig.Synchronization.Time,
                           "none": ruckig.Synchronization.No}[synchronization]
    inp.current_position = start.q.tolist()
    inp.current_velocity = start.v.tolist()
    inp.current_acceleration = start.a.tolist()
    inp.target_velocity = [0.0] * n
    inp.target_acceleration = [0.0] * n
    inp.max_velocity = (np.abs(start.v) + 1e3).tolist()        # not used by the velocity interface
    inp.max_acceleration = np.asarray(acceleration, float).tolist()
    inp.max_jerk = np.asarray(jerk, float).tolist()
    traj = ruckig.Trajectory(n)
    result = _calculate(ruckig, inp, traj)
    if result is not True and synchronization != "none":
        inp.synchronization = ruckig.Synchronization.No        # each joint's own stop exists
        result = _calculate(ruckig, inp, traj)
    if result is not True:
        raise RuntimeError(f"ruckig stop failed ({result}) from v={start.v.tolist()} "
                           f"a={start.a.tolist()}")
    q_final = np.array(traj.at_time(traj.duration)[0])
    return StopTrajectory(start, float(traj.duration), q_final, traj)


def _calculate(ruckig, inp, traj):
    """True if Ruckig found the trajectory, else its result (codes this binding has no name for,
    such as -101 = trajectory duration beyond its numerical limits, as their number)."""
    try:
        result = ruckig.Ruckig(inp.degrees_of_freedom).calculate(inp, traj)
    except ValueError as e:                       # "-101 is not a valid Result"
        return str(e)
    return True if result in (ruckig.Result.Working, ruckig.Result.Finished) else result
