"""IK and the plan check ahead of the stream.

:class:`JointStream` turns the windowed planner's sample chunks (``core.lookahead``) into joint
setpoint chunks. Every setpoint is solved and checked with the rules of the whole-plan path
(:meth:`PenIk.solve_path`: the first setpoint from home with ``first_max_iterations``, then warm
started, one harder retry; :func:`check_plan`: position limits, velocity by backward differences,
acceleration by second differences with rest before the first and after the last setpoint,
manipulability), and a chunk is handed on only when every setpoint up to ``horizon`` beyond its
last one has been solved and checked, and at least ``horizon_distance`` of arc length beyond it
(:func:`stop_horizon` gives both for a path stop plus a margin) - or, with ``own_stop`` (a job's
plan, robot.stream_job), once the check covers the path stop from the chunk's own last setpoint
plus a margin. So while a consumer streams what it was given, the check is always at least that
far ahead of it: a problem found ahead raises :class:`PlanRejected` (index, time, joint, reason
of the first offending setpoint) with room for a path stop before it, and a problem within the
first chunk plus that stop and margin is raised before the first chunk is handed on, i.e.
before any motion.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from .config import LimitsConfig, PlacementConfig
from .curve import to_base
from .ik import PenIk, PlanRejected, first_violation
from .model import RobotModel

__all__ = ["JointChunk", "JointStream", "StopHorizon", "stop_horizon"]

INTERRUPT_EVERY = 10


@dataclass(frozen=True)
class StopHorizon:
    """How far the check must run ahead of the stream: ``setpoints`` and arc length ``distance``
    (document units), each the bound for a jerk-limited path stop from any state within the
    limits plus the margin."""

    setpoints: int
    distance: float
    stop_time: float


def stop_horizon(limits, margin_s: float = 0.25) -> StopHorizon:
    """Bound of a time-optimal path stop from a planned state (v, a): the S-curves keep
    v + a^2/(2J) <= V while accelerating, so jerking a to 0 (<= A/J) and then the S-curve from
    <= V to rest (2 sqrt(V/J), or V/A + A/J when A is reached) is a stop within the limits whose
    speed never exceeds V; the time-optimal one is no longer and covers at most V x its time.
    ``limits``: the curve document's (feedrate, max_tangential_acceleration, max_jerk, period)."""
    v, a, j = limits.feedrate, limits.max_tangential_acceleration, limits.max_jerk
    change = 2.0 * np.sqrt(v / j) if v <= a * a / j else v / a + a / j
    t_stop = a / j + change
    return StopHorizon(setpoints=int(np.ceil((t_stop + margin_s) / limits.period)),
                       distance=v * (t_stop + margin_s), stop_time=float(t_stop))


def path_stop_distance(v: float, a: float, a_max: float, j_max: float, period: float) -> float:
    """Path length of the time-optimal jerk-limited stop from (v, a) to rest (Ruckig, as the
    node's stop along the path), plus two periods at v for its period grid; inf if none is found."""
    return path_stop_extent(v, a, a_max, j_max, period)[0]


def path_stop_extent(v: float, a: float, a_max: float, j_max: float, period: float) -> tuple[float, int]:
    """(:func:`path_stop_distance`, the stop's duration in setpoints, rounded up, plus the two
    periods); (inf, a large count) if no stop is found."""
    from ..core.jerk_motion import ruckig_motion
    if v <= 0.0 and a <= 0.0:
        return 0.0, 0
    m = ruckig_motion(max(v, 0.0), a, a_max, j_max, 0.0, 2.0 * max(v, 0.0) + 1.0)
    if m is None:
        return np.inf, np.iinfo(np.int64).max
    return (float(m.s_end) + 2.0 * max(v, 0.0) * period,
            int(np.ceil(float(m.duration) / period - 1e-9)) + 2)


@dataclass(frozen=True)
class JointChunk:
    """Setpoints k0 .. k0 + len - 1: joints q (N, 6), pen targets (N, 3) [m], the planner's samples
    (``samples``, a core SampleChunk) and what the IK achieved."""

    k0: int
    t: np.ndarray
    q: np.ndarray
    targets: np.ndarray
    samples: object
    position_error: np.ndarray
    rotation_error: np.ndarray
    iterations: np.ndarray
    manipulability: np.ndarray
    last: bool
    gen: int = 0             # the plan's generation: one more per re-timing (robot.stream_job)
    held: bool = False       # the last chunk of a feed hold's stop (at rest on the path)

    def __len__(self) -> int:
        return int(self.t.size)


def _rows(chunk: JointChunk, a: int, b: int, last: bool) -> JointChunk:
    """Setpoints a .. b - 1 of ``chunk`` as a chunk of their own (its samples sliced alike)."""
    sm = chunk.samples
    samples = replace(sm, k0=sm.k0 + a, t=sm.t[a:b], u=sm.u[a:b], points=sm.points[a:b], s=sm.s[a:b],
                      v=sm.v[a:b], a=sm.a[a:b], j=sm.j[a:b], last=last)
    return replace(chunk, k0=chunk.k0 + a, t=chunk.t[a:b], q=chunk.q[a:b], targets=chunk.targets[a:b],
                   samples=samples, position_error=chunk.position_error[a:b],
                   rotation_error=chunk.rotation_error[a:b], iterations=chunk.iterations[a:b],
                   manipulability=chunk.manipulability[a:b], last=last)


class _Pending:
    """Solved setpoints not handed on yet (per sample chunk), and the check's progress."""

    def __init__(self):
        self.chunks: list[JointChunk] = []
        self.checked = 0            # global index of the first setpoint not checked yet
        self.solved = 0             # global index of the first setpoint not solved yet

    def arrays(self, name: str) -> np.ndarray:
        return np.concatenate([getattr(c, name) for c in self.chunks])


class JointStream:
    """Iterate for :class:`JointChunk` s; ``checks`` then holds check_plan's figures over the job."""

    def __init__(self, chunks, ik: PenIk, rotation: np.ndarray, robot: RobotModel, limits: LimitsConfig,
                 period: float, scale_to_m: float, placement: PlacementConfig, horizon: int,
                 q_start: np.ndarray | None = None, horizon_distance: float = 0.0,
                 start_index: int = 0, before: tuple | None = None, figures_from: "JointStream | None" = None,
                 trusted_s: float = -np.inf, stop_limits: tuple | None = None,
                 own_stop: tuple | None = None):
        if int(horizon) < 1:
            raise ValueError(f"horizon: must be >= 1 setpoint, got {horizon!r}")
        self.source, self.ik, self.rotation, self.robot = chunks, ik, np.asarray(rotation, float), robot
        self.limits, self.period, self.scale, self.placement = limits, float(period), float(scale_to_m), placement
        self.horizon, self.horizon_distance = int(horizon), float(horizon_distance)
        self.q_prev = np.array(robot.home if q_start is None else q_start, float)
        self.q_prev2 = self.q_prev.copy()     # the one before (the IK's warm start extrapolates)
        self.vmax = robot.velocity_limit * limits.velocity_scale
        self.amax = np.asarray(limits.acceleration, float)
        self._q_before = None         # the last checked setpoint (for the next differences)
        self._q_before2 = None
        self.start_index = int(start_index)
        # A re-timing (feed hold, override, resume) runs over a path the running plan has checked
        # up to ``trusted_s``: there every position-dependent check (reachability, joint position
        # limits, manipulability) has passed, so a chunk whose own setpoints are checked (joint
        # velocity and acceleration at the new timing too) may go out as long as the path stop
        # from its last setpoint stays within trusted_s, or within its own checks beyond it: a
        # problem found later still leaves room for the path stop before it. ``stop_limits``
        # (A, J of the path; given for a re-timing) make that the stop's actual distance
        # (:func:`path_stop_distance`, as ros.setpoints.PathStop stops); without them a chunk
        # waits for ``horizon`` setpoints and ``horizon_distance`` of checks beyond it.
        self.trusted_s, self.trusted_releases = float(trusted_s), 0
        self.released = 0             # chunks handed on
        self.stop_limits = stop_limits
        # ``own_stop`` (A, J of the path, margin setpoints), for a job's plan: a chunk is handed
        # on once the check reaches the path stop from the chunk's own last setpoint (Ruckig:
        # distance and duration) plus the margin beyond it, instead of the horizon's bound for a
        # stop from the feedrate. At the feedrate both are about the same; from rest and at low
        # speed far less IK is needed ahead: the first chunk (from rest) goes out after 500 IK
        # solves instead of 700 (the time to the first setpoint, issue 12), and the second does
        # not need 300 more while the first streams. A stop from an earlier setpoint never
        # reaches further: the time-optimal stop to rest is also the shortest, and following
        # the plan to the chunk's end and stopping there is a stop within the same A and J.
        self.own_stop = own_stop
        self.first_ahead = self.first_ahead_distance = None    # checked beyond the first chunk
        # the least margin left over the stop's needs at a hand-on (setpoints, length)
        self.min_slack, self.min_slack_distance = np.iinfo(np.int64).max, np.inf
        # called every INTERRUPT_EVERY setpoints of IK (ros.stream_worker: a message from the
        # node that re-times the job ends this stream's work at once by raising)
        self.interrupt = None
        self.checked_s = -np.inf
        if before is not None:        # a continuation (re-timing): the two setpoints before it
            self._q_before2, self._q_before = (np.array(q, float) for q in before)
            self.q_prev, self.q_prev2 = self._q_before.copy(), self._q_before2.copy()
        self._max_v = np.zeros(6)
        self._max_a = np.zeros(6)
        self._min_man, self._max_pe, self._max_re, self._its, self._n = np.inf, 0.0, 0.0, 0.0, 0
        if figures_from is not None:  # the figures over the job go on across a re-timing
            f = figures_from
            self._max_v, self._max_a = f._max_v.copy(), f._max_a.copy()
            self._min_man, self._max_pe, self._max_re, self._its, self._n = (
                f._min_man, f._max_pe, f._max_re, f._its, f._n)
        # the least checked beyond a chunk's last setpoint when it was handed on (setpoints, length)
        self.min_ahead, self.min_ahead_distance = np.iinfo(np.int64).max, np.inf
        self.checks: dict | None = None

    # -- IK ------------------------------------------------------------------------------------------
    def _solve(self, sc, k0: int, pending: _Pending) -> JointChunk:
        targets = to_base(sc.points, self.scale, self.placement)
        n = len(targets)
        qs, pe, re_ = np.empty((n, 6)), np.empty(n), np.empty(n)
        its, man = np.empty(n, int), np.empty(n)
        cfg = self.ik.cfg
        for i in range(n):
            if self.interrupt is not None and i % INTERRUPT_EVERY == 0:
                self.interrupt()                 # may raise: the caller drops this stream
            g = k0 + i
            target = pin.SE3(self.rotation, targets[i])
            res = self.ik.solve(target, 2.0 * self.q_prev - self.q_prev2,   # see PenIk.solve_path
                                cfg.first_max_iterations if g == 0 else None)
            if not res.converged and g > 0:      # retry harder before giving up
                res = self.ik.solve(target, res.q, cfg.first_max_iterations)
            if not res.converged:
                part = JointChunk(k0, sc.t[:i], qs[:i], targets[:i], sc, pe[:i], re_[:i], its[:i], man[:i], False)
                pending.chunks.append(part)
                self._check(pending, upto=g, rest_end=False)   # an earlier violation on the way wins
                raise PlanRejected(
                    g, sc.t[i], None, "unreachable: IK did not converge",
                    max(res.position_error, res.rotation_error), cfg.residual_max,
                    f"target {np.round(targets[i], 6).tolist()} m, residual "
                    f"{res.position_error:.3g} m / {res.rotation_error:.3g} rad")
            qs[i], pe[i], re_[i], its[i], man[i] = (res.q, res.position_error, res.rotation_error,
                                                      res.iterations, res.manipulability)
            self.q_prev2, self.q_prev = self.q_prev, res.q
        return JointChunk(k0, sc.t, qs, targets, sc, pe, re_, its, man, bool(sc.last))

    # -- the plan check ------------------------------------------------------------------------------
    def _check(self, pending: _Pending, upto: int, rest_end: bool) -> None:
        """Check setpoints pending.checked .. upto - 1 (each needs its successor, or the end)."""
        c = pending.checked
        if upto <= c or not pending.chunks:
            return
        q_all = pending.arrays("q")
        k_first = pending.chunks[0].k0
        q = q_all[c - k_first:]                          # setpoints c .. (solved - 1)
        n = upto - c
        prev = q[:1] if self._q_before is None else self._q_before[None, :]
        nxt = q[n:n + 1] if q.shape[0] > n else (q[n - 1:n] if rest_end else None)
        qp = np.vstack([prev, q[:n], nxt if nxt is not None else q[n - 1:n]])
        v = np.diff(np.vstack([prev, q[:n]]), axis=0) / self.period
        a = (qp[2:] - 2.0 * qp[1:-1] + qp[:-2]) / self.period ** 2
        if nxt is None and n > 1:                        # a prefix: no stop assumed after it
            a[-1] = a[-2]
        elif nxt is None:
            a[-1] = 0.0 if self._q_before2 is None else (
                (q[0] - 2.0 * self._q_before + self._q_before2) / self.period ** 2)
        man = pending.arrays("manipulability")[c - k_first:c - k_first + n]
        t = pending.arrays("t")[c - k_first:c - k_first + n]
        hit = first_violation(q[:n], v, a, man, self.robot, self.limits)
        if hit is not None:
            k, j, reason, val, lim, kinds = hit
            raise PlanRejected(c + k, t[k], None if j is None else self.robot.joint_names[j], reason, val, lim,
                               f"{kinds} kind(s) of violation ahead of the stream")
        self._max_v = np.maximum(self._max_v, np.abs(v).max(axis=0))
        self._max_a = np.maximum(self._max_a, np.abs(a).max(axis=0))
        self._min_man = min(self._min_man, float(man.min()))
        pe = pending.arrays("position_error")[c - k_first:c - k_first + n]
        re_ = pending.arrays("rotation_error")[c - k_first:c - k_first + n]
        its = pending.arrays("iterations")[c - k_first:c - k_first + n]
        self._max_pe, self._max_re = max(self._max_pe, float(pe.max())), max(self._max_re, float(re_.max()))
        self._its, self._n = self._its + float(its.sum()), self._n + n
        self._q_before2 = q[n - 2] if n >= 2 else self._q_before
        self._q_before = q[n - 1].copy()
        pending.checked = upto
        self.checked_s = self._s_at(pending, upto - 1)      # the path is checked up to here

    def _release(self, pending: _Pending, final: bool):
        """Hand on the chunks whose setpoints are checked ``horizon`` beyond their last one (a
        re-timing: a path stop's actual distance beyond it, or within ``trusted_s``; __init__).
        A re-timed plan's first chunk goes out without its last setpoint (whose check waits for
        the next chunk's first) when the stop from the one before lies within ``trusted_s``:
        the stream gets the change without waiting for the next chunk's plan and IK."""
        if not final and self.stop_limits is not None and self.released == 0:
            self._split_first(pending)
        while pending.chunks:
            head = pending.chunks[0]
            end = head.k0 + len(head)
            ahead = pending.checked - end          # setpoints checked beyond the chunk's last
            if not final:
                s_end = float(head.samples.s[-1])
                s_checked = self._s_at(pending, pending.checked - 1) if ahead >= 0 else -np.inf
                stop = self._stop_distance(head)
                if self.stop_limits is None and self.own_stop is not None:
                    a_max, j_max, margin = self.own_stop    # a job's plan: its chunk's own stop
                    sm = head.samples
                    d, n = path_stop_extent(float(sm.v[-1]), float(sm.a[-1]), a_max, j_max, self.period)
                    full = ahead >= n + int(margin) and s_checked - s_end >= d
                    if full:
                        self.min_slack = min(self.min_slack, ahead - n - int(margin))
                        self.min_slack_distance = min(self.min_slack_distance, s_checked - s_end - d)
                elif self.stop_limits is None:        # the horizon's bound
                    full = ahead >= self.horizon and s_checked - s_end >= stop
                else:                                 # a re-timed plan: the stop's own distance
                    full = ahead >= 0 and s_checked - s_end >= stop
                trusted = ahead >= 0 and s_end + stop <= self.trusted_s
                if not (full or trusted):
                    break
                if not full:
                    self.trusted_releases += 1
            pending.chunks.pop(0)
            if self.released == 0 and not final:
                self.first_ahead = ahead
                self.first_ahead_distance = s_checked - s_end
            self.released += 1
            if not final and ahead >= self.horizon:
                self.min_ahead = min(self.min_ahead, ahead)
                self.min_ahead_distance = min(self.min_ahead_distance,
                                              self._s_at(pending, pending.checked - 1) - float(head.samples.s[-1]))
            yield head

    def _split_first(self, pending: _Pending) -> None:
        """(see _release) The head chunk's checked setpoints as a chunk of their own when they
        are all but its last and the path stop from the last of them lies within trusted_s."""
        head = pending.chunks[0]
        m = pending.checked - head.k0                 # its setpoints checked
        if not (1 <= m < len(head)) or len(pending.chunks) > 1:
            return
        sm = head.samples
        stop = path_stop_distance(float(sm.v[m - 1]), float(sm.a[m - 1]), *self.stop_limits, self.period)
        if float(sm.s[m - 1]) + stop > self.trusted_s:
            return
        pending.chunks[:1] = [_rows(head, 0, m, last=False), _rows(head, m, len(head), last=head.last)]

    def _stop_distance(self, chunk) -> float:
        """Path length of the stop from the chunk's last setpoint (doc units), or the horizon's."""
        if self.stop_limits is None:
            return self.horizon_distance
        sm = chunk.samples
        return path_stop_distance(float(sm.v[-1]), float(sm.a[-1]), *self.stop_limits, self.period)

    @staticmethod
    def _s_at(pending: _Pending, k: int) -> float:
        for c in pending.chunks:
            if c.k0 <= k < c.k0 + len(c):
                return float(c.samples.s[k - c.k0])
        raise IndexError(k)

    def __iter__(self):
        pending = _Pending()
        pending.solved = pending.checked = self.start_index
        for sc in self.source:
            jc = self._solve(sc, pending.solved, pending)
            pending.chunks.append(jc)
            pending.solved += len(jc)
            last = bool(sc.last)
            self._check(pending, pending.solved if last else pending.solved - 1, rest_end=last)
            yield from self._release(pending, final=last)
        self.checks = {
            "max_abs_velocity": self._max_v.tolist(), "max_abs_acceleration": self._max_a.tolist(),
            "max_velocity_ratio": float((self._max_v / self.vmax).max()),
            "max_acceleration_ratio": float((self._max_a / self.amax).max()),
            "min_manipulability": self._min_man, "max_position_residual_m": self._max_pe,
            "max_rotation_residual_rad": self._max_re, "mean_iterations": self._its / max(self._n, 1),
        }
