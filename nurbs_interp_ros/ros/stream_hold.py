"""A feed hold made by the node itself (issue 14): the running windowed job stops on its path
from a setpoint a few periods ahead of the stream, at once, instead of after a round trip to the
planning process.

:func:`hold_in_node` takes the row the streamer will publish just before curve setpoint ``i``
(a few setpoints ahead of what it has read: the stop's set-up time, ``SetupEstimate``), makes the
jerk-limited stop along the path from its state (ros.setpoints.PathStop: Ruckig on s with the
document's v/a/j limits, u(s) over the checked path ahead), and hands it to the streamer through
the job's ChunkFeed in batches of ``HOLD_BATCH`` setpoints, each solved (IK warm-started from the
one before) and checked as the planning process checks every setpoint (joint position,
velocity, acceleration, manipulability: robot.ik.check_continuation) before the streamer can
take it. The stop lies on path the plan has checked already: every chunk the streamer has was
handed on only once the check covered the path stop from its own last setpoint plus a margin
(robot.stream_ik, ``own_stop``), and a stop from an earlier setpoint is no longer. The planning
process is told to plan no more of the old plan (``pause``); a resume re-times the job from the
held rest state as before (ChunkFeed.retime). A problem in the stop's own rows fails the job
(ChunkFeed.fail: the streamer goes on with the stop along the path from the last setpoint it
published, the same motion). A stop that would pass the curve's end returns None: the caller
asks the planning process instead (its hold ends there, at u = 1).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .realtime import PERIOD

__all__ = ["HoldStart", "LocalTable", "RowTable", "SetupEstimate", "hold_in_node", "HOLD_LEAD", "HOLD_BATCH"]

# The stop starts after the setpoint at least this many periods ahead of what the streamer has
# read, and 1.5 x the stop's set-up time seen (SetupEstimate: Ruckig, u(s) over the stop from the
# rows: 1.2-2 ms on a quiet machine here, with an arc-length table 2.5-3.9 ms) plus 3 (the first
# batch's IK; 8 at first): it must be ready before the streamer gets there, else it is made again
# further ahead.
HOLD_LEAD = 3
HOLD_BATCH = 10
FIRST_BATCH = 3                # the first batch is short: the streamer needs it first; the next
                               # ones double up to the batch size (each ready before the stream
                               # has taken the one before: the IK solves ~3 rows per period)
_TRIES = 3


@dataclass
class SetupEstimate:
    """The set-up time of a hold's stop as seen [s] (max of the latest and a running mean), and
    the lead it asks for."""

    seconds: float = 0.003

    def lead(self) -> int:
        return max(HOLD_LEAD, int(np.ceil(1.5e3 * self.seconds)) + 3)

    def seen(self, took: float) -> None:
        self.seconds = max(took, 0.7 * self.seconds + 0.3 * took)


@dataclass(frozen=True)
class HoldStart:
    """Where a hold made in the node starts: its first curve setpoint ``index`` (the first
    changed one), the feed's generation of the node's rows, and the stop's length in setpoints
    (0: at rest already, held at ``index`` - 1)."""

    index: int
    gen: int
    setpoints: int
    lead: int = 0                  # setpoints ahead of the stream it was made at
    setup_s: float = 0.0           # the set-up of the stop that went out [s]
    tries: int = 1


def hold_in_node(feed, ik, robot, robot_cfg, estimate: SetupEstimate | None = None,
                 started=None) -> HoldStart | None:
    """Stop the job of ``feed`` (a ChunkFeed) on its path at once and hold it (see the module
    docstring); None if no stop along the path fits before the curve's end or the feed has no
    row that far ahead (the job is ending, stopping, or already held). ``estimate``: the set-up
    times seen so far (updated); ``started(HoldStart)`` is called once the stop is decided,
    before its rows are solved (the streamer may publish the first while the rest are)."""
    estimate = estimate if estimate is not None else SetupEstimate()
    out = take_over_ahead(feed, estimate, lambda i0, f1, q1, blocks, lead: _stop(
        feed, ik, robot_cfg.placement, i0, f1, q1, blocks))
    if out is None:
        return None                            # (a stop that would pass the curve's end, too)
    stop, (i0, gen, (q1, f1), q2, _), lead, took, tries, t0 = out
    getattr(feed.job, "pause", lambda gen: None)(gen)
    start = HoldStart(index=i0, gen=gen, setpoints=stop.n, lead=lead, setup_s=took, tries=tries)
    try:
        if started is not None:
            started(start)
        for _ in _hand_on(feed, stop, i0, (q2, q1), robot, robot_cfg.limits,
                          lambda: estimate.seen(time.perf_counter() - t0), gen=gen):   # (a resume may come first)
            pass
    except Exception as exc:  # noqa: BLE001 - PlanRejected: a problem; else a bug (its traceback)
        feed.fail(exc, gen)                    # either way the streamer stops the job on its path
                                               # (unless a resume replaced the rows: they never stream)
    return start


class LocalTable:
    """u(s) for global arc lengths s in [s0, s0 + distance] from a table of the curve on
    [u0, u1] (grown until it is that long, or to the curve's end); ``total_length`` is the global
    s where it ends, as the stop along the path reads it (``PathStop.fits``)."""

    def __init__(self, curve, u0: float, s0: float, distance: float, du: float):
        from nurbs_interp_ros.core.arclength import ArcLengthTable
        u1 = min(1.0, u0 + max(du, 1e-9))
        while True:
            table = ArcLengthTable(curve, interval=(u0, u1))
            if table.total_length >= distance or u1 >= 1.0:
                break
            u1 = min(1.0, u0 + 2.0 * (u1 - u0))
        self.table, self.s0 = table, float(s0)
        self.total_length = self.s0 + table.total_length

    def u_of_s(self, s) -> np.ndarray:
        return self.table.u_of_s(np.asarray(s, float) - self.s0)


class RowTable:
    """u(s) [document units] along the feed's rows from the stop's start on: Newton from the row
    at or before each s (core.arclength.u_of_s_near: their u and s are the plan's, to its own
    ~1e-13), no arc-length table to build. ``total_length``: the last row's s (a stop that ends
    beyond it gets a table of the curve instead, ChunkFeed.path_stop)."""

    def __init__(self, curve, u: np.ndarray, s: np.ndarray):
        self.curve, self.u, self.s = curve, u, s
        self.total_length = float(s[-1])

    def u_of_s(self, s) -> np.ndarray:
        from nurbs_interp_ros.core.arclength import u_of_s_near
        s = np.atleast_1d(np.asarray(s, float))
        j = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.s.size - 1)
        return u_of_s_near(self.curve, self.u[j], self.s[j], s, 1e-14 * max(self.total_length, 1.0))


def take_over_ahead(feed, estimate: SetupEstimate, make, scale: float | None = None):
    """Peek ``estimate.lead()`` setpoints ahead (ChunkFeed.peek), ``make(i0, feed row and q of
    i0 - 1, blocks, lead)`` the node's rows from there (None: none fit), take the feed over at i0;
    again further ahead if the streamer got there first. (rows, (i0, the node's generation,
    (q1, f1), q2, blocks), lead, set-up [s], tries, t0), or None."""
    for tries in range(1, _TRIES + 1):
        t0 = time.perf_counter()
        lead = estimate.lead()
        seen = feed.peek(lead)
        if seen is None:
            return None
        i0, gen_seen, first, q2, blocks = seen
        made = make(i0, first[1], first[0], blocks, lead)
        took = time.perf_counter() - t0
        estimate.seen(took)
        if made is None:
            return None
        gen = feed.take_over(i0, gen_seen, scale)
        if gen is not None:
            return made, (i0, gen, first, q2, blocks), lead, took, tries, t0
    return None


def _stop(feed, ik, placement, i0: int, f1, q1, blocks):
    """The PathStop from curve setpoint i0 - 1 (feed row ``f1``, joints ``q1``) through u(s) on
    the feed's rows (:class:`RowTable`), or on a table of the curve (ChunkFeed.path_stop) where
    it would end beyond them; None if it passes the curve's end."""
    rows = np.concatenate([f[max(i0 - 1 - k0, 0):] for k0, f, _ in blocks if k0 + len(f) >= i0])
    table = RowTable(feed.job.curve, rows[:, 0], rows[:, 1] / feed.job.scale)
    stop = feed.path_stop(ik, placement, feed.start + i0, f1, q1, table)   # (u(s) only if it fits)
    return stop if stop is not None else feed.path_stop(ik, placement, feed.start + i0, f1, q1)


def _hand_on(feed, stop, i0: int, before: tuple, robot, limits, first_out, gen=None, batch: int = HOLD_BATCH):
    """Solve, check and hand the stop's setpoints to ``feed`` batch by batch (the first of
    FIRST_BATCH, the next ones twice as long up to ``batch``; ``first_out()`` once it is out);
    each batch's last row waits for its successor (its acceleration check and its
    central-difference qd). The first check covers setpoint
    i0 - 1 too: its acceleration with the stop's first setpoint after it. ``stop``: a
    ros.setpoints.PathStop, or rows with the same ``n``, ``solve``, ``targets``, ``ik`` and a
    ``prepare(b, e)`` before rows b .. e - 1 are solved (ros.stream_bridge); with ``gen`` the rows go only while that generation is streamed. A
    generator: it yields the rows handed on so far after each batch (the caller may go on with
    the rest on another thread)."""
    from nurbs_interp_ros.robot.ik import PlanRejected, check_continuation
    n = stop.n
    if n == 0:                                 # at rest already: held at i0 - 1
        feed.append_rows(None, held=True)
        return
    prepare = getattr(stop, "prepare", None)   # (the bridge's rows: u refined and checked per batch)
    q = np.empty((n, 6))
    man = np.empty(n)
    rows = np.empty((n, 5))
    done, e = 0, 0                             # rows handed on, rows solved
    while done < n:
        size = FIRST_BATCH if e == 0 else min(batch, 2 * size)
        b, e = e, min(e + size, n)
        if prepare is not None:
            prepare(b, e)
        for i in range(b, e):
            res, rows[i] = stop.solve(i)
            if not res.converged:
                raise PlanRejected(i0 + i, (i0 + i) * PERIOD, None, "unreachable: IK did not converge "
                                   "(the feed hold's stop)", res.position_error, stop.ik.cfg.residual_max)
            q[i], man[i] = res.q, res.manipulability
        last = e == n
        upto = n if last else e - 1            # rows done .. upto - 1 go now
        prev = before if done == 0 else (q[done - 2] if done >= 2 else before[1], q[done - 1])
        nxt = None if last else q[upto]
        if done == 0:                          # setpoint i0 - 1 with its new successor, too
            check_continuation(np.vstack([before[1], q[:upto]]), (before[0], before[0]), nxt,
                               np.concatenate([[np.inf], man[:upto]]), robot, limits, PERIOD, i0 - 1)
        else:
            check_continuation(q[done:upto], prev, nxt, man[done:upto], robot, limits, PERIOD, i0 + done)
        qp = np.vstack([prev[1], q[done:upto], q[upto - 1:upto] if last else q[upto:upto + 1]])
        qd = (qp[2:] - qp[:-2]) / (2.0 * PERIOD)
        if last:
            qd[-1] = 0.0                       # at rest
        if not feed.append_rows((i0 + done, q[done:upto].copy(), qd, stop.targets[done:upto].copy(),
                                 rows[done:upto].copy()), held=last, gen=gen):
            return                             # replaced (the planning process's re-timing came)
        if done == 0:
            first_out()
        done = upto
        yield done
