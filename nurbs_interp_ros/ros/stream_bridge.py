"""A feed override change made by the node itself (issue 14): the running windowed job changes
speed from a setpoint a few periods ahead of the stream at once, as a feed hold does
(ros.stream_hold), instead of after a round trip to the planning process; the planning
process's re-timing takes over a little later.

:func:`bridge_in_node` takes the row the streamer will publish just before curve setpoint ``i0``
(``SetupEstimate`` ahead of what it has read) and makes the node's own rows, the *bridge*:

- the running plan's own rows while the change need not start yet (braking towards a slow
  junction below the new cap: ``kept``);
- the **velocity change**: Ruckig on s to the new cap with the document's tangential
  acceleration and jerk, stretched to whole periods (higher: part of the way, HIGHER_PARTS,
  where a stop from the cap would not fit before the curvature ahead);
- the **cruise** there, up to ``BRIDGE_AFTER`` setpoints after the one the planning process is
  asked to re-time from (``ask_index``: the change's end, or as far ahead of the stream as the
  process needs, ChunkFeed.lead; not within the change: from there, with a != 0 near the cap, a
  jerk-limited transition into the re-timed plan may not exist);
- the jerk-limited **stop** from the cruise, which the stream reaches only if the planning
  process never answers: the job then holds there (FeedControl reports it).

Every row lies below a ceiling along the arc length: for a lower override the running plan's
own speed (``v(s) <= v_old(s)``: the bridge never passes a junction the plan brakes for), for a
higher one the speed the curvature at the plan's rows allows (centripetal acceleration, a
step's chord error), the stop included. The joints' velocity and acceleration along it are
predicted from the plan's joints (dq/ds, d2q/ds2) within ``JOINT_MARGIN`` of their limits (the
planning process caps an override the joints cannot follow). Each row is checked before the
take-over as the core planner checks every sample (tangential acceleration, jerk, centripetal
acceleration ``v^2 kappa``, the chord error of each step) at u's first guess
(:class:`HermiteU`), with a 1e-3 margin on the u-dependent limits; batch by batch, before the
streamer can take them, u is refined on the arc length, the rows are checked again there, and
their joints are solved (from the plan's joints interpolated at their s) and checked as the
planning process checks them (robot.ik.check_continuation: position, velocity, acceleration,
manipulability). The first batch is made at once, the rest on a thread of their own, a few
ahead of the stream; once the rows reach ``ask_index`` the planning process re-times the job
from that row's state (ChunkFeed.ask_after) and its chunks replace the bridge's rest when they
come. Where no bridge fits, :func:`bridge_in_node` returns None and the caller re-times through
the planning process as for any change.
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
# while in 170 ms, and with 150 the nodes held at a bridge's end in 2 of 36 runs of
# test_nodes_override's steps in session 11): its chunks usually replace the bridge long before
# the stop at its end.
BRIDGE_AFTER = 300
MIN_AFTER = 40                 # fewer than this: no bridge (the rows ahead are too few)
BRIDGE_AHEAD = 120             # rows solved ahead of the stream once the process is asked (a late
                               # answer is asked for again within them: ChunkFeed._splice)
BRIDGE_BATCH = 20              # rows per batch after the first (ros.stream_hold.FIRST_BATCH)
_SPEED_TOLERANCE = 1e-6        # of the feedrate: v(s) <= v_old(s) + this (interpolated v_old)
JOINT_MARGIN = 0.8             # of the joints' velocity and acceleration limits, predicted
HIGHER_PARTS = (1.0, 0.5)      # of a higher override's change the bridge goes to, the first whose
                               # cruise and stop fit below the curvature ahead (a fifth or a
                               # twentieth fit before tight corners, and core.retime goes on from
                               # their rows, but their cruise there is short: under load the
                               # planning process's answer came too late for it, 3 of ~50 node runs
                               # held at the bridge's end, session 11)
_CHECK_MARGIN = 1e-3           # of each limit, kept free where the bridge is decided (at u's first
                               # guess: the chord error there is off by up to ~6e-5 of the limit)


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
    v_to: float = 0.0              # the speed the change goes to [document units]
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
        self.v_to = float(v_cap)


class HermiteU:
    """u(s) [document units] between the running plan's rows: the cubic Hermite interpolant of
    their (s, u) with du/ds = 1 / |C'(u)| (:meth:`guess`: off by up to ~1e-6 of the length
    unit where the rows are close and |C'| changes fast), refined by Newton on the arc length
    from the row before (:meth:`refine`, core.arclength.u_of_s_near, to 1e-12 of the length)."""

    def __init__(self, curve, u: np.ndarray, s: np.ndarray):
        keep = _moving(s)
        self.curve, self.u, self.s = curve, u[keep], s[keep]
        self.du = 1.0 / curve.speed(self.u, extrapolate=True)
        self.total_length = float(self.s[-1])

    def guess(self, s) -> np.ndarray:
        s = np.atleast_1d(np.asarray(s, float))
        return np.clip(_hermite(self.s, self.u[:, None], self.du[:, None], s)[:, 0], 0.0, 1.0)

    def refine(self, s, guess) -> np.ndarray:
        from nurbs_interp_ros.core.arclength import u_of_s_near
        s = np.atleast_1d(np.asarray(s, float))
        j = _segment(self.s, s)
        return u_of_s_near(self.curve, self.u[j], self.s[j], s, 1e-12 * max(self.total_length, 1.0), guess=guess)

    def u_of_s(self, s) -> np.ndarray:
        return self.refine(s, self.guess(s))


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
    ``solve(i)`` (IK warm-started from the row before) and their feed rows. u(s) from the
    running plan's rows (:class:`HermiteU`): its first guess for every row at once (for the
    checks that decide the bridge, :meth:`violation` with a margin), refined batch by batch
    before the rows are solved (:meth:`prepare`, which checks them again at the refined u)."""

    def __init__(self, job, profile: BridgeProfile, table: HermiteU, u_before: float, ik, placement, q0, i0: int,
                 joints=None):
        import pinocchio as pin
        self.job, self.p, self.ik, self.n, self.table, self.placement = job, profile, ik, profile.n, table, placement
        self.u = table.guess(profile.s)
        self.targets = np.empty((self.n, 3))  # (per batch at the refined u: prepare)
        self.u_before, self.i0 = float(u_before), int(i0)
        self.q_prev, self._se3 = np.array(q0, float), pin.SE3
        self._joints = joints                  # (s, q, dq/ds) of the plan's rows: the IK's first guesses
        self._guess = np.empty((self.n, len(q0)))

    def _targets(self, u):
        from nurbs_interp_ros.robot.curve import to_base
        return to_base(self.job.plan.curve(u), self.job.scale, self.placement)

    def violation(self, lim, b: int = 0, e: int | None = None, margin: float = 0.0):
        """The first of rows b .. e - 1 over a limit (core.verify's checks of every sample;
        ``margin``: a fraction of each limit kept free) as (row, name, value, limit), or None."""
        from nurbs_interp_ros.core.verify import (LIMIT_TOLERANCE, centripetal_acceleration, chord_errors,
                                                  sample_curvature)
        e = self.n if e is None else e
        p, tol, curve = self.p, 1.0 + LIMIT_TOLERANCE, self.job.plan.curve
        u = self.u[b:e]
        kappa = sample_curvature(curve, u)
        chord = chord_errors(curve, np.concatenate([[self.u[b - 1] if b else self.u_before], u]))
        checks = (("tangential acceleration", np.abs(p.a[b:e]), lim.max_tangential_acceleration, 0.0),
                  ("jerk", np.abs(p.j[b:e]), lim.max_jerk, 0.0),          # (u-dependent: with the margin)
                  ("centripetal acceleration", centripetal_acceleration(p.v[b:e], kappa, lim.feedrate),
                   lim.max_centripetal_acceleration, margin),
                  ("chord error", chord, lim.chord_error, margin))
        for name, value, limit, free in checks:
            bad = np.flatnonzero(~(value <= limit * tol * (1.0 - free)))
            if bad.size:
                k = int(bad[0])
                return b + k, name, float(value[k]), float(limit)
        return None

    def prepare(self, b: int, e: int) -> None:
        """Rows b .. e - 1 at u refined on the arc length, checked again there (PlanRejected
        if one is over a limit: the job stops on its path before it)."""
        from nurbs_interp_ros.robot.ik import PlanRejected
        self.u[b:e] = self.table.refine(self.p.s[b:e], self.u[b:e])
        self.targets[b:e] = self._targets(self.u[b:e])
        if self._joints is not None:
            self._guess[b:e] = _hermite(*self._joints, self.p.s[b:e])
        bad = self.violation(self.job.doc.limits, b, e)
        if bad is not None:
            k, name, value, limit = bad
            raise PlanRejected(self.i0 + k, (self.i0 + k) * PERIOD, None, f"{name} (the override's bridge)",
                               value, limit)

    def solve(self, i: int):
        """Row i's IK from the plan's joints interpolated at its s (the plan's rows are 1 ms
        apart: within the IK's tolerance or a Newton step of it), else from the row before."""
        from .setpoints import solve_on_path
        q0 = self._guess[i] if self._joints is not None else self.q_prev
        res = solve_on_path(self.ik, self._se3(self.job.rotation, self.targets[i]), q0)
        self.q_prev = res.q
        sc, p = self.job.scale, self.p
        return res, np.array([self.u[i], p.s[i] * sc, p.v[i] * sc, p.a[i] * sc, p.j[i] * sc])


def bridge_in_node(feed, ik, robot, robot_cfg, feed_scale: float, process_lead: int,
                   estimates: dict | None = None, started=None):
    """Slow the job of ``feed`` (a ChunkFeed) to ``feed_scale`` x the feedrate at once (see the
    module docstring). ``process_lead``: setpoints ahead of the stream the planning process
    needs (ChunkFeed.lead); ``ik``: a PenIk of this bridge's own (an earlier bridge's thread
    may still solve its last batch); ``estimates``: {higher: SetupEstimate} of the set-up
    times seen per direction (updated; a higher change searches more); ``started(BridgeStart)``
    is called once the bridge is decided. Returns (BridgeStart, the thread solving its batches, or None if its first batch
    failed: the job stops, ChunkFeed.fail), or None if no bridge fits (the caller re-times
    through the planning process)."""
    higher = _higher(feed_scale, feed.scale_streamed)
    estimate = estimates[higher] if estimates is not None else SetupEstimate()
    out = take_over_ahead(feed, estimate, lambda i0, f1, q1, ahead, lead: _make(
        feed, ik, robot, robot_cfg, feed_scale, i0, f1, q1, ahead, max(process_lead - lead, 1)), feed_scale)
    if out is None:
        return None
    (rows, ask_off), (i0, gen, (q1, f1), q2, _), lead, took, tries, t0 = out
    start = BridgeStart(index=i0, gen=gen, setpoints=rows.p.change, rows=rows.n, ask_index=i0 + ask_off,
                        u=float(f1[0]), kept=rows.p.kept, v_to=rows.p.v_to, lead=lead, setup_s=took, tries=tries)
    if started is not None:
        started(start)
    steps = _hand_on(feed, rows, i0, (q2, q1), robot, robot_cfg.limits,
                     lambda: estimate.seen(time.perf_counter() - t0), gen=gen, batch=BRIDGE_BATCH)

    def run():                                 # the rest, a few ahead of the stream
        try:
            asked = False
            for done in steps:                 # rows 0 .. done - 1 are out
                if not asked and done > ask_off:   # (the stream got there first: at the last row out)
                    asked = any(feed.ask_after(i, feed_scale, gen) is not None
                                for i in (i0 + ask_off, i0 + done - 1))
                if asked and not feed.wait_room(gen, BRIDGE_AHEAD):
                    return                     # replaced

        except Exception as exc:  # noqa: BLE001 - PlanRejected: a problem; else a bug (its traceback)
            feed.fail(exc, gen)                # (unless replaced: those rows never stream)
    try:
        next(steps, None)                      # the first batch now, before the stream gets there
    except Exception as exc:  # noqa: BLE001 - as in run()
        feed.fail(exc, gen)
        return start, None
    thread = threading.Thread(target=run, name="override_bridge", daemon=True)
    thread.start()
    return start, thread


def warm_up(feed, robot_cfg, estimates: dict | None = None, lead: int = 50) -> None:
    """Make (and drop) bridges to half and 1.5 x the streamed feed scale from the feed's rows,
    so that the first one asked for does not pay for first calls (imports, Ruckig, the curve's
    evaluators); the second set-up time of each goes into ``estimates[higher]`` (the first
    bridge's lead: a higher one searches more, SetupEstimate per direction)."""
    for higher in (False, True):
        scale = feed.scale_streamed * (1.5 if higher else 0.5)
        for _ in range(2):
            seen = feed.peek(lead)
            if seen is None:
                return
            t0 = time.perf_counter()
            i0, _, (q1, f1), _, ahead = seen
            _make(feed, None, None, robot_cfg, scale, i0, f1, q1, ahead, 20)
        if estimates is not None:
            estimates[higher].seen(time.perf_counter() - t0)


def _make(feed, ik, robot, robot_cfg, feed_scale: float, i0: int, f1, q1, ahead, ask_want: int):
    """(BridgeRows from curve setpoint i0 on, the row index the planning process is asked to
    re-time after), or None where no bridge fits (see the module docstring). ``ahead``: the
    feed's rows [(k0, feed rows, q)]; ``robot`` None: no joint prediction (a warm-up)."""
    job = feed.job
    lim = job.doc.limits
    keep, old = _plan_rows(job, i0, ahead)
    s_old, v_old, a_old = old[:, 1], old[:, 2], old[:, 3]
    v_cap = float(feed_scale) * lim.feedrate
    tol = _SPEED_TOLERANCE * lim.feedrate
    if not _higher(feed_scale, feed.scale_streamed):   # no faster than the plan (its junctions ahead)
        return _make_at(job, ik, robot, robot_cfg, i0, f1, q1, keep, old, v_cap, v_old + tol, ask_want)
    # faster: only below what the curvature allows (centripetal acceleration, a step's chord error
    # ~ kappa L^2 / 8), towards the new cap or, where a stop from it would not fit, part of the way
    # (the planning process's re-timing goes on from there to the cap)
    ceiling = _curvature_speed(job.plan.curve, old[:, 0], lim)
    for part in HIGHER_PARTS:
        v_to = v_old[0] + part * (v_cap - v_old[0])
        if v_to > v_old[0] + tol:
            made = _make_at(job, ik, robot, robot_cfg, i0, f1, q1, keep, old, v_to, ceiling, ask_want, 5)
            if made is not None:
                return made
    return None


def _higher(feed_scale: float, streamed: float) -> bool:
    """A change to ``feed_scale`` from the ``streamed`` one is made as a higher one."""
    return not feed_scale < streamed


def _plan_rows(job, i0: int, ahead):
    """The feed's rows from curve setpoint i0 - 1 on: (the blocks [(offset into its rows, feed
    rows, q)], their feed rows (u, s, v, a, j) in one array [document units])."""
    sc = job.scale
    keep = [(max(i0 - 1 - k0, 0), f, q) for k0, f, q in ahead if k0 + len(f) >= i0]
    return keep, np.concatenate([f[m:] for m, f, _ in keep]) / [1, sc, sc, sc, sc]


def _make_at(job, ik, robot, robot_cfg, i0: int, f1, q1, keep, old, v_cap: float, ceiling, ask_want: int,
             tries: int = 20):
    """The bridge to the cruise speed ``v_cap`` below ``ceiling`` (per row of ``old``, the plan's
    rows [document units]) departing from one of the first ``tries`` candidate rows, or None (_make)."""
    lim = job.doc.limits
    s_old, v_old, a_old = old[:, 1], old[:, 2], old[:, 3]
    tol = _SPEED_TOLERANCE * lim.feedrate
    q_old = np.concatenate([q[m:] for m, _, q in keep])

    def below(s, v):
        return bool(np.all(v <= np.interp(s, s_old, ceiling)))
    stop = None
    for r in _departures(v_old, a_old, v_cap, tol, tries):
        change = _velocity_change(s_old[r], v_old[r], a_old[r], v_cap, lim)
        if not below(change[0], change[1]):
            continue                           # faster than allowed within the change
        stop = stop or _velocity_change(0.0, v_cap, 0.0, 0.0, lim)
        cruise_from = r + change[0].size
        ask_off = max(cruise_from - 1, ask_want)   # (at a = 0: a transition from the change's middle may not exist)
        least = max(0, ask_off + 1 + MIN_AFTER - cruise_from)
        cruise = max(least, ask_off + 1 + BRIDGE_AFTER - cruise_from)
        s_cf = change[0][-1] if change[0].size else s_old[r]
        s_cruise = s_cf + v_cap * PERIOD * np.arange(1, cruise + 1)
        slower = np.flatnonzero(v_cap > np.interp(s_cruise, s_old, ceiling))
        cruise = min(cruise, int(slower[0]) if slower.size else cruise)   # the cruise below the ceiling
        while cruise >= least and not (
                s_cf + cruise * v_cap * PERIOD + stop[0][-1] <= s_old[-1]
                and below(s_cf + cruise * v_cap * PERIOD + stop[0], stop[1])):
            cruise -= 10                       # its stop earlier: within the rows, below the ceiling
        if cruise < least:
            return None
        prefix = (s_old[1:r + 1], v_old[1:r + 1], a_old[1:r + 1])
        profile = BridgeProfile(a_old[0], prefix, change, v_cap, cruise, stop, s_cf)
        w = min(int(np.searchsorted(s_old, profile.s[-1], side="right")) + 2, s_old.size)   # the rows it spans
        joints = _joint_slopes(s_old[:w], q_old[:w])
        if robot is not None and (joints is None or not _joints_follow(profile, *joints, robot, robot_cfg.limits)):
            return None                        # (the planning process caps such an override)
        rows = BridgeRows(job, profile, HermiteU(job.curve, old[:w, 0], s_old[:w]), float(f1[0]), ik,
                          robot_cfg.placement, q1, i0, joints)
        if rows.violation(lim, margin=_CHECK_MARGIN) is not None:
            return None                        # (below the ceiling, yet over a limit between its samples)
        return rows, ask_off
    return None


def _segment(s: np.ndarray, x: np.ndarray) -> np.ndarray:
    """For each x, the row j of strictly increasing s with s[j] <= x < s[j + 1] (the first or
    the last interval beyond the ends)."""
    return np.clip(np.searchsorted(s, x, side="right") - 1, 0, s.size - 2)


def _moving(s: np.ndarray) -> np.ndarray:
    """The rows where s increases, the first one kept (rows at rest repeat their s)."""
    return np.concatenate([[True], np.diff(s) > 0.0])


def _hermite(s: np.ndarray, y: np.ndarray, dy: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The cubic Hermite interpolant of rows y (N, m) with slopes dy at strictly increasing s, at x."""
    j = _segment(s, x)
    h = (s[j + 1] - s[j])[:, None]
    t = (x - s[j])[:, None] / h
    t2, t3 = t * t, t * t * t
    return ((2 * t3 - 3 * t2 + 1) * y[j] + (t3 - 2 * t2 + t) * h * dy[j]
            + (-2 * t3 + 3 * t2) * y[j + 1] + (t3 - t2) * h * dy[j + 1])


def _curvature_speed(curve, u: np.ndarray, lim) -> np.ndarray:
    """The speed the curvature at the plan's rows allows (document units): centripetal
    acceleration, and a step's chord error ~ kappa (v T)^2 / 8; the bridge's own rows are then
    checked exactly (BridgeRows.violation)."""
    from nurbs_interp_ros.core.verify import sample_curvature
    kappa = np.maximum(sample_curvature(curve, u), 1e-300)
    return np.minimum(np.sqrt(lim.max_centripetal_acceleration / kappa),
                      np.sqrt(8.0 * lim.chord_error / kappa) / lim.period)


def _joint_slopes(s_old: np.ndarray, q_old: np.ndarray):
    """(s, q, dq/ds) of the plan's rows where s increases (rows at rest repeat their s), or None
    if fewer than 3."""
    keep = _moving(s_old)
    s, q = s_old[keep], q_old[keep]
    return None if s.size < 3 else (s, q, np.gradient(q, s, axis=0))


def _joints_follow(profile: BridgeProfile, s: np.ndarray, q: np.ndarray, d1: np.ndarray, robot, limits) -> bool:
    """Joint velocity dq/ds v and acceleration d2q/ds2 v^2 + dq/ds a along the bridge, from the
    plan's joints at its rows, within JOINT_MARGIN of the limits (the rows are then checked
    batch by batch, robot.ik.check_continuation)."""
    d2 = np.gradient(d1, s, axis=0)
    j = _segment(s, profile.s)                                # linear between rows
    w = np.clip((profile.s - s[j]) / (s[j + 1] - s[j]), 0.0, 1.0)[:, None]
    d1, d2 = ((1.0 - w) * d[j] + w * d[j + 1] for d in (d1, d2))
    v, a = profile.v[:, None], profile.a[:, None]           # (q per document unit of s: rad/s)
    vmax = robot.velocity_limit * limits.velocity_scale
    amax = np.asarray(limits.acceleration, float)
    return bool(np.all(np.abs(d1 * v) <= JOINT_MARGIN * vmax)
                and np.all(np.abs(d2 * v * v + d1 * a) <= JOINT_MARGIN * amax))


def _departures(v, a, v_cap: float, tol: float, tries: int = 20, stride: int = 4):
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
