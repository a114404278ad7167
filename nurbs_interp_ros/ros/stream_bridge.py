"""A lower feed override made by the node itself (issue 14): the running windowed job slows down
from a setpoint a few periods ahead of the stream at once, as a feed hold does
(ros.stream_hold), instead of after a round trip to the planning process.

:func:`bridge_in_node` takes the row the streamer will publish just before curve setpoint ``i0``
(``SetupEstimate`` ahead of what it has read) and makes the node's own rows from its state:

- the **velocity change**: Ruckig on s from (s, v, a) to the new feed cap with the document's
  tangential acceleration and jerk, stretched to whole periods;
- the **cruise** at the new cap, for ``BRIDGE_AFTER`` setpoints after the one the planning
  process is asked to re-time from (``ask_index``, the process's lead ahead of the stream);
- the jerk-limited **stop** from the cruise, which the stream reaches only if the planning
  process never answers: the job then holds there (FeedControl reports it).

The bridge is taken only where every one of its rows is no faster than the running plan at the
same arc length (``v(s) <= v_old(s)``, from the plan's rows), over the whole bridge and the
stop at its end: it never passes a junction the plan brakes for, so what follows it can brake
as the plan did. Each row is checked before the take-over as the core planner checks every
sample (tangential acceleration, jerk, centripetal acceleration ``v^2 kappa``, the chord error
of each step), and each batch's joints as the planning process checks them
(robot.ik.check_continuation: position, velocity, acceleration, manipulability) before the
streamer can take it. The batches are solved on a thread of their own, a few ahead of the
stream; once the rows reach ``ask_index`` the planning process re-times the job from that
row's state (ChunkFeed.ask_after: v = the cap, a = 0) and its chunks replace the bridge's rest
when they come. Where no bridge fits (faster than the plan somewhere, or too few rows ahead),
it returns None and the caller re-times through the planning process as for any change.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np

from .realtime import PERIOD
from .stream_hold import SetupEstimate, _hand_on, take_over_ahead

__all__ = ["BridgeRows", "BridgeStart", "bridge_in_node", "warm_up", "BRIDGE_AFTER", "BRIDGE_AHEAD"]

# Cruise setpoints after the planning process's ask (it answers in 9-40 ms here; once in a
# while in 170 ms): its chunks usually replace the bridge long before the stop at its end.
BRIDGE_AFTER = 150
MIN_AFTER = 40                 # fewer than this: no bridge (the rows ahead are too few)
BRIDGE_AHEAD = 40              # rows solved ahead of the stream once the process is asked
_SPEED_TOLERANCE = 1e-6        # of the feedrate: v(s) <= v_old(s) + this (interpolated v_old)
_LIMIT_TOLERANCE = 1e-9        # core.verify.LIMIT_TOLERANCE


@dataclass(frozen=True)
class BridgeStart:
    """Where a bridge made in the node starts: its first curve setpoint ``index`` (the first
    changed one), its generation, the velocity change's length and the node's rows in all
    (setpoints), the setpoint the planning process re-times after, u at ``index`` - 1, and the
    plan's own rows it starts with (the change departs after them)."""

    index: int
    gen: int
    setpoints: int
    rows: int
    ask_index: int
    u: float
    kept: int = 0                  # the plan's own rows it starts with (below the cap already)
    lead: int = 0
    setup_s: float = 0.0
    tries: int = 1


class BridgeProfile:
    """s, v, a, j [document units] of the node's rows after the state a0 (the acceleration of
    the row before them): the running plan's own rows ``prefix`` ((s, v, a) arrays, where it is
    no faster than the new cap), the velocity ``change`` to ``v_cap`` from the last of them
    ((s, v, a), :func:`_velocity_change`), ``cruise`` setpoints at the cap, and the ``stop``
    from there ((s from 0, v, a)); each part's last sample is exactly its target."""

    def __init__(self, a0: float, prefix, change, v_cap: float, cruise: int, stop, s_cruise: float):
        self.kept, self.change = prefix[0].size, change[0].size
        s_c = s_cruise + v_cap * PERIOD * np.arange(1, cruise + 1)     # (s_cruise: the change's end)
        s_stop = (s_c[-1] if cruise else s_cruise) + stop[0]
        self.s = np.concatenate([prefix[0], change[0], s_c, s_stop])
        self.v = np.concatenate([prefix[1], change[1], np.full(cruise, v_cap), stop[1]])
        self.a = np.concatenate([prefix[2], change[2], np.zeros(cruise), stop[2]])
        self.j = np.diff(np.concatenate([[a0], self.a])) / PERIOD      # piecewise-constant jerk
        self.n = self.s.size
        self.cruise_from = self.kept + self.change                     # the first cruise row


class HermiteU:
    """u(s) [document units] between the running plan's rows: the cubic Hermite interpolant of
    their (s, u) with du/ds = 1 / |C'(u)| as Newton's first guess on the arc length from the row
    before (core.arclength.u_of_s_near, to 1e-12 of the length: the interpolant alone is off by
    up to ~1e-6 where the rows are close and |C'| changes fast)."""

    def __init__(self, curve, u: np.ndarray, s: np.ndarray):
        keep = np.concatenate([[True], np.diff(s) > 0.0])     # (rows at rest repeat their s)
        self.curve, self.u, self.s = curve, u[keep], s[keep]
        self.du = 1.0 / curve.speed(self.u, extrapolate=True)
        self.total_length = float(self.s[-1])

    def u_of_s(self, s) -> np.ndarray:
        s = np.atleast_1d(np.asarray(s, float))
        j = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.s.size - 2)
        h = self.s[j + 1] - self.s[j]
        t = (s - self.s[j]) / h
        t2, t3 = t * t, t * t * t
        u = ((2 * t3 - 3 * t2 + 1) * self.u[j] + (t3 - 2 * t2 + t) * h * self.du[j]
             + (-2 * t3 + 3 * t2) * self.u[j + 1] + (t3 - t2) * h * self.du[j + 1])
        from nurbs_interp_ros.core.arclength import u_of_s_near
        return u_of_s_near(self.curve, self.u[j], self.s[j], s, 1e-12 * max(self.total_length, 1.0),
                           guess=np.clip(u, 0.0, 1.0))


def _velocity_change(s0, v0, a0, v1, lim):
    """Ruckig's profile from (s0, v0, a0) to v = v1, a = 0 within the tangential limits, on the
    period grid: (s, v, a) at 1 .. n periods, the last exactly (., v1, 0)."""
    from ruckig import ControlInterface, InputParameter

    from .setpoints import grid_samples, ruckig_on_grid
    inp = InputParameter(1)
    inp.control_interface = ControlInterface.Velocity
    inp.current_position, inp.current_velocity, inp.current_acceleration = [s0], [v0], [a0]
    inp.target_velocity, inp.target_acceleration = [v1], [0.0]
    inp.max_velocity = [lim.feedrate * 10.0]
    inp.max_acceleration, inp.max_jerk = [lim.max_tangential_acceleration], [lim.max_jerk]
    traj, n = ruckig_on_grid(inp)
    g = grid_samples(traj, 1, n)
    s, v, a = g.p[:, 0], g.v[:, 0], g.a[:, 0]
    if n:
        v[-1], a[-1] = v1, 0.0
    return s, v, a


class BridgeRows:
    """The bridge's rows for ros.stream_hold._hand_on: ``n``, ``targets`` (n, 3) [m, base],
    ``solve(i)`` (IK warm-started from the row before) and their feed rows; u(s) from the
    running plan's rows (:class:`HermiteU`)."""

    def __init__(self, job, profile: BridgeProfile, table: HermiteU, u_before: float, ik, placement, q0):
        import pinocchio as pin

        from nurbs_interp_ros.robot.curve import to_base
        self.job, self.p, self.ik, self.n = job, profile, ik, profile.n
        self.u = table.u_of_s(profile.s)
        self.points = job.plan.curve(self.u)
        self.targets = to_base(self.points, job.scale, placement)
        self.u_before = float(u_before)
        self.q_prev, self._se3 = np.array(q0, float), pin.SE3

    def violation(self, lim, i0: int) -> str | None:
        """The first limit a row exceeds (core.verify's checks of every sample), or None."""
        from nurbs_interp_ros.core.verify import centripetal_acceleration, chord_errors, sample_curvature
        p, tol = self.p, 1.0 + _LIMIT_TOLERANCE
        kappa = sample_curvature(self.job.plan.curve, self.u)
        chord = chord_errors(self.job.plan.curve, np.concatenate([[self.u_before], self.u]))
        checks = (("tangential acceleration", np.abs(p.a), lim.max_tangential_acceleration),
                  ("jerk", np.abs(p.j), lim.max_jerk),
                  ("centripetal acceleration", centripetal_acceleration(p.v, kappa, lim.feedrate),
                   lim.max_centripetal_acceleration),
                  ("chord error", chord, lim.chord_error))
        for name, value, limit in checks:
            bad = np.flatnonzero(~(value <= limit * tol))
            if bad.size:
                k = int(bad[0])
                return f"setpoint {i0 + k}: {name} {value[k]:.6g} > {limit:.6g}"
        return None

    def solve(self, i: int):
        from .setpoints import solve_on_path
        res = solve_on_path(self.ik, self._se3(self.job.rotation, self.targets[i]), self.q_prev)
        self.q_prev = res.q
        sc, p = self.job.scale, self.p
        return res, np.array([self.u[i], p.s[i] * sc, p.v[i] * sc, p.a[i] * sc, p.j[i] * sc])


def bridge_in_node(feed, ik, robot, robot_cfg, feed_scale: float, process_lead: int,
                   estimate: SetupEstimate | None = None, started=None, previous=None):
    """Slow the job of ``feed`` (a ChunkFeed) to ``feed_scale`` x the feedrate at once (see the
    module docstring). ``process_lead``: setpoints ahead of the stream the planning process
    needs (ChunkFeed.lead); ``started(BridgeStart)`` is called once the bridge is decided;
    ``previous``: the thread of an earlier bridge (joined after the take-over: it stops at its
    next batch). Returns (BridgeStart, the thread solving its batches), or None if no bridge
    fits (the caller re-times through the planning process)."""
    estimate = estimate if estimate is not None else SetupEstimate()
    out = take_over_ahead(feed, estimate, lambda i0, f1, q1, blocks, lead: _make(
        feed, ik, robot_cfg.placement, feed_scale, i0, f1, q1, blocks, max(process_lead - lead, 1)))
    if out is None:
        return None
    (rows, ask_off), (i0, gen, (q1, f1), q2, _), lead, took, tries, t0 = out
    start = BridgeStart(index=i0, gen=gen, setpoints=rows.p.change, rows=rows.n, ask_index=i0 + ask_off,
                        u=float(f1[0]), kept=rows.p.kept, lead=lead, setup_s=took, tries=tries)
    if previous is not None:
        previous.join()
    if started is not None:
        started(start)
    steps = _hand_on(feed, rows, i0, (q2, q1), robot, robot_cfg.limits,
                     lambda: estimate.seen(time.perf_counter() - t0), gen=gen)

    def run():                                 # the rest, a few ahead of the stream
        try:
            asked = False
            for done in steps:                 # rows 0 .. done - 1 are out
                if not asked and done > ask_off:
                    asked = True
                    if feed.ask_after(i0 + ask_off, feed_scale, gen) is None:
                        feed.ask_after(i0 + done - 1, feed_scale, gen)     # (the stream got there first)
                if asked and not feed.wait_room(gen, BRIDGE_AHEAD):
                    return                     # replaced
        except Exception as exc:  # noqa: BLE001 - PlanRejected: a problem; else a bug (its traceback)
            feed.fail(exc)
    try:
        next(steps, None)                      # the first batch now, before the stream gets there
    except Exception as exc:  # noqa: BLE001 - as in run()
        feed.fail(exc)
        return start, None
    thread = threading.Thread(target=run, name="override_bridge", daemon=True)
    thread.start()
    return start, thread


def warm_up(feed, placement, estimate: SetupEstimate | None = None, lead: int = 50) -> None:
    """Make (and drop) bridges to half the feedrate from the feed's rows, so that the first one
    asked for does not pay for first calls (imports, Ruckig, the curve's evaluators); the second
    one's set-up time goes into ``estimate`` (the first bridge's lead)."""
    for _ in range(2):
        seen = feed.peek(lead)
        if seen is None:
            return
        t0 = time.perf_counter()
        i0, _, (q1, f1), _, blocks = seen
        made = _make(feed, None, placement, 0.5, i0, f1, q1, blocks, 20)
    if made is not None and estimate is not None:
        estimate.seen(time.perf_counter() - t0)


def _make(feed, ik, placement, feed_scale: float, i0: int, f1, q1, blocks, ask_want: int):
    """(BridgeRows from curve setpoint i0 on, the row index the planning process is asked to
    re-time after), or None where no bridge fits (see the module docstring)."""
    job = feed.job
    lim, sc = job.doc.limits, job.scale
    old = np.concatenate([f[max(i0 - 1 - k0, 0):] for k0, f in blocks if k0 + len(f) >= i0]) / [1, sc, sc, sc, sc]
    s_old, v_old, a_old = old[:, 1], old[:, 2], old[:, 3]
    v_cap = float(feed_scale) * lim.feedrate
    tol = _SPEED_TOLERANCE * lim.feedrate

    def below_plan(s, v):
        return bool(np.all(v <= np.interp(s, s_old, v_old) + tol))
    stop = None
    for r in _departures(v_old, a_old, v_cap, tol):
        change = _velocity_change(s_old[r], v_old[r], a_old[r], v_cap, lim)
        if not below_plan(change[0], change[1]):
            continue                           # faster than the plan within the change
        stop = stop or _velocity_change(0.0, v_cap, 0.0, 0.0, lim)
        cruise_from = r + change[0].size
        ask_off = max(cruise_from - 1, ask_want)
        least, cruise = ask_off - cruise_from + 1 + MIN_AFTER, ask_off - cruise_from + 1 + BRIDGE_AFTER
        s_cf = change[0][-1] if change[0].size else s_old[r]
        s_cruise = s_cf + v_cap * PERIOD * np.arange(1, cruise + 1)
        slower = np.flatnonzero(v_cap > np.interp(s_cruise, s_old, v_old) + tol)
        cruise = min(cruise, int(slower[0]) if slower.size else cruise)   # the cruise below the plan
        while cruise >= least and not (
                s_cf + cruise * v_cap * PERIOD + stop[0][-1] <= s_old[-1]
                and below_plan(s_cf + cruise * v_cap * PERIOD + stop[0], stop[1])):
            cruise -= 10                       # its stop earlier: within the rows, below the plan
        if cruise < least:
            return None
        prefix = (s_old[1:r + 1], v_old[1:r + 1], a_old[1:r + 1])
        profile = BridgeProfile(a_old[0], prefix, change, v_cap, cruise, stop, s_cf)
        rows = BridgeRows(job, profile, HermiteU(job.curve, old[:, 0], s_old), float(f1[0]), ik, placement, q1)
        if rows.violation(lim, i0) is not None:
            return None                        # (below the plan, yet over a limit between its samples)
        return rows, ask_off
    return None


def _departures(v, a, v_cap: float, tol: float, tries: int = 40, stride: int = 4):
    """Rows of the plan (0: the one before the bridge) a velocity change to ``v_cap`` may start
    from: the first, then every ``stride``-th, leaving out those decelerating below the cap
    (towards a slower junction: the plan goes on below it there)."""
    n = 0
    for r in range(0, len(v) - 1, stride):
        if v[r] < v_cap - tol and a[r] < 0.0:
            continue
        yield r
        n += 1
        if n == tries:
            return
